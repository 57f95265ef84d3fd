#!/usr/bin/env python3
"""Run ablation cells: each cell is a TOML config under docs/ablation/configs/, run with
`tdfalcon experiment`, and summarised as one row (success % at 200 and at the last checkpoint
per scheme, worst final run, collapsed runs below 80 %, nodes at the end).

usage: scripts/ablate.py --runs N [--trials T] [--schemes S] [--falcon BIN] CELL [CELL ...]
       where CELL is a config name (docs/ablation/configs/CELL.toml)
Rows are appended to docs/ablation/results.jsonl (one JSON object per cell and run count);
scripts/ablation_table.py turns them into docs/ablation.md.
"""
import argparse, csv, collections, json, os, subprocess, sys, time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIGS = os.path.join(ROOT, "docs", "ablation", "configs")
RESULTS = os.path.join(ROOT, "docs", "ablation", "results.jsonl")


def summarise(curves):
    rows = list(csv.DictReader(open(curves)))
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--trials", type=int, default=3000)
    ap.add_argument("--schemes", default="AV,P1-AV,P1P2-AV,N-AV,P1N-AV")
    ap.add_argument("--falcon", default=os.path.join(ROOT, "target", "release", "tdfalcon"))
    ap.add_argument("--out", default="/tmp/tdfalcon-ablation")
    ap.add_argument("--results", default=RESULTS, help="JSON-lines file the rows are appended to")
    ap.add_argument("cells", nargs="+")
    a = ap.parse_args()
    for cell in a.cells:
        cfg = os.path.join(CONFIGS, cell + ".toml")
        out = os.path.join(a.out, cell)
        cmd = [a.falcon, "experiment", "--config", cfg, "--runs", str(a.runs),
               "--trials", str(a.trials), "--schemes", a.schemes, "--out", out, "--force", "--quiet"]
        t0 = time.time()
        subprocess.run(cmd, check=True, stderr=subprocess.DEVNULL)
        res = summarise(os.path.join(out, "curves.csv"))
        command = ["tdfalcon", "experiment", "--config", f"docs/ablation/configs/{cell}.toml",
                   "--runs", str(a.runs), "--trials", str(a.trials)]
        row = {"cell": cell, "runs": a.runs, "trials": a.trials, "seconds": round(time.time() - t0, 1),
               "command": " ".join(command), "schemes": res}
        with open(a.results, "a") as f:
            f.write(json.dumps(row) + "\n")
        line = " | ".join(f"{s} {v['first']:.0f}->{v['final']:.0f} (min {v['min_final']:.0f}, c {v['collapsed']}, n {v['nodes']:.0f})"
                          for s, v in res.items())
        print(f"{cell:28s} {line}", flush=True)


if __name__ == "__main__":
    main()
