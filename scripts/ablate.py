#!/usr/bin/env python3
"""Run ablation cells: each cell is a TOML config under docs/ablation/configs/, run as
`tdfalcon experiment --config CELL.toml` runs it, and summarised as one row (success % at 200
and at the last checkpoint per scheme, worst final run, collapsed runs below 80 %, nodes at
the end).

usage: scripts/ablate.py [--runs N] [--trials T] [--schemes S] [--address A] (--all | CELL ...)
       where CELL is a config name (docs/ablation/configs/CELL.toml)

By default the cells run on Ray through the Python package's sweep API (`tdfalcon.sweep`,
`pip install 'crates/tdfalcon-py[ray]'`): one task per (cell, scheme, run), on this machine,
or on a cluster with `--address auto` (a cluster started with `ray start`) or
`--address ray://HOST:10001`. `--engine cli` runs the cells one after another with the
`tdfalcon` binary instead (the same runs, byte for byte). Without `--runs`, a cell runs as
many runs as its last row in the results file says (the run counts of docs/results/ablation.md;
8 for a new cell), so `scripts/ablate.py --all` redoes the whole table.

Rows are appended to docs/ablation/results.jsonl (one JSON object per cell and run count);
scripts/ablation_table.py turns them into docs/results/ablation.md.
"""
import argparse, csv, collections, io, json, os, subprocess, sys, time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIGS = os.path.join(ROOT, "docs", "ablation", "configs")
RESULTS = os.path.join(ROOT, "docs", "ablation", "results.jsonl")
SCHEMES = "AV,P1-AV,P1P2-AV,N-AV,P1N-AV"


def summarise(curves_csv):
    """One row's `schemes` entry from a curves.csv text."""
    rows = list(csv.DictReader(io.StringIO(curves_csv)))
    by = collections.defaultdict(lambda: collections.defaultdict(list))
    nodes = collections.defaultdict(lambda: collections.defaultdict(list))
    for r in rows:
        by[r["scheme"]][int(r["trial"])].append(float(r["success_rate"]))
        nodes[r["scheme"]][int(r["trial"])].append(int(r["nodes"]))
    out = {}
    for s, t in by.items():
        first, last = min(t), max(t)
        fin = t[last]
        out[s] = {
            "first": 100 * sum(t[first]) / len(t[first]),
            "final": 100 * sum(fin) / len(fin),
            "min_final": 100 * min(fin),
            "collapsed": sum(f < 0.8 for f in fin),
            "runs": len(fin),
            "nodes": sum(nodes[s][last]) / len(nodes[s][last]),
            "finals": [round(100 * f) for f in fin],
        }
    return out


def recorded_runs(results):
    """Each cell's run count in its last row of the results file."""
    runs = {}
    if os.path.exists(results):
        for line in open(results):
            if line.strip():
                row = json.loads(line)
                runs[row["cell"]] = row["runs"]
    return runs


def run_cli(a, cells, runs_of):
    """Cells one after another with the binary; yields (cell, curves.csv text, seconds)."""
    for cell in cells:
        out = os.path.join(a.out, cell)
        cmd = [a.falcon, "experiment", "--config", os.path.join(CONFIGS, cell + ".toml"),
               "--runs", str(runs_of[cell]), "--trials", str(a.trials), "--schemes", a.schemes,
               "--out", out, "--force", "--quiet"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stderr=subprocess.DEVNULL)
        with open(os.path.join(out, "curves.csv")) as f:
            yield cell, f.read(), time.perf_counter() - t0


def run_ray(a, cells, runs_of):
    """All cells as one sweep; yields (cell, curves.csv text, None: cells overlap in time)."""
    from tdfalcon.sweep import sweep

    configs = {}
    for cell in cells:
        text = open(os.path.join(CONFIGS, cell + ".toml")).read()
        if "[experiment]" in text:
            sys.exit(f"{cell}: a cell config sets [experiment] itself; give its runs with --runs")
        # Each cell keeps its own run count, as --runs gives it to the command.
        configs[cell] = text + f"\n[experiment]\nruns = {runs_of[cell]}\n"
    runs = None
    result = sweep(configs, runs=runs, trials=a.trials, schemes=a.schemes.split(","),
                   address=a.address, out=a.out, force=True, progress=not a.quiet)
    print(f"sweep: {sum(len(v) for v in result.runs.values())} runs of {len(cells)} cells in "
          f"{result.wall_time:.1f} s on {result.workers} workers", file=sys.stderr)
    for cell in cells:
        yield cell, result.curves_csv(cell), None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, help="runs per scheme (default: each cell's recorded count)")
    ap.add_argument("--trials", type=int, default=3000)
    ap.add_argument("--schemes", default=SCHEMES)
    ap.add_argument("--engine", choices=["ray", "cli"], default="ray")
    ap.add_argument("--address", help="Ray cluster (auto, ray://HOST:PORT); default: this machine")
    ap.add_argument("--falcon", default=os.path.join(ROOT, "target", "release", "tdfalcon"),
                    help="the binary of --engine cli")
    ap.add_argument("--out", default="/tmp/tdfalcon-ablation")
    ap.add_argument("--results", default=RESULTS, help="JSON-lines file the rows are appended to")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument("--all", action="store_true", help="every cell of docs/ablation/configs")
    ap.add_argument("cells", nargs="*")
    a = ap.parse_args()
    cells = sorted(f[:-5] for f in os.listdir(CONFIGS) if f.endswith(".toml")) if a.all else a.cells
    if not cells:
        ap.error("give cells, or --all")
    for cell in cells:
        if not os.path.exists(os.path.join(CONFIGS, cell + ".toml")):
            ap.error(f"no config {os.path.join(CONFIGS, cell + '.toml')}")
    recorded = recorded_runs(a.results)
    runs_of = {c: a.runs or recorded.get(c, 8) for c in cells}
    t0 = time.perf_counter()
    engine = run_ray if a.engine == "ray" else run_cli
    for cell, curves, seconds in engine(a, cells, runs_of):
        res = summarise(curves)
        command = ["tdfalcon", "experiment", "--config", f"docs/ablation/configs/{cell}.toml",
                   "--runs", str(runs_of[cell]), "--trials", str(a.trials)]
        row = {"cell": cell, "runs": runs_of[cell], "trials": a.trials,
               "seconds": None if seconds is None else round(seconds, 1),
               "command": " ".join(command), "schemes": res}
        with open(a.results, "a") as f:
            f.write(json.dumps(row) + "\n")
        line = " | ".join(f"{s} {v['first']:.0f}->{v['final']:.0f} (min {v['min_final']:.0f}, c {v['collapsed']}, n {v['nodes']:.0f})"
                          for s, v in res.items())
        print(f"{cell:28s} {line}", flush=True)
    print(f"{len(cells)} cells in {time.perf_counter() - t0:.1f} s ({a.engine})", file=sys.stderr)


if __name__ == "__main__":
    main()
