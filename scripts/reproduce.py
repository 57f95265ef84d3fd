#!/usr/bin/env python3
"""Regenerate the stored results under docs/ from their recorded commands, or check that
they reproduce byte for byte.

Two kinds of stored result, each with its command recorded beside it:

- **Experiment folders**: every ``docs/**/report.md`` written by ``tdfalcon experiment``
  names the command that made it (its ``Command:`` line). The folder's ``curves.csv``,
  ``summary.csv`` and figures are that command's output; ``report.md`` too, apart from its
  wall-time and command lines.
- **Generated blocks**: a Markdown block between ``<!-- generated: COMMAND -->`` and
  ``<!-- end generated -->`` is COMMAND's standard output (run at the root); a stored file
  the command names (a figure it writes besides) is checked and rewritten with the block.
  Blocks are made from the
  experiment folders, so they are regenerated after them. ``<!-- generated, long: ... -->``
  marks a command that builds or runs an experiment itself; the sample leaves those out.

Usage (from anywhere; the commands run at the repository's root)::

    scripts/reproduce.py list                    # every stored result and its command
    scripts/reproduce.py check [NAME...]         # rerun into a scratch folder and compare
    scripts/reproduce.py check --sample          # the shortened sample CI runs
    scripts/reproduce.py write [NAME...]         # rerun and overwrite the stored results
    scripts/reproduce.py excerpt REPORT HEADING  # the first table under a report's heading

NAME selects results whose path contains it (``reproduction/default``, ``per-action``).
``--bin PATH`` names the ``tdfalcon`` binary (default ``target/release/tdfalcon``; build it
with ``cargo build --release -p tdfalcon-cli``). A full ``check`` or ``write`` reruns every
experiment at its recorded size: hours on two cores. ``--sample`` reruns one experiment per
preset and per selection mode, shortened to a few schemes and trials where the full one is
long, and compares the rows the shortened run produces (a run's first T trials do not depend
on how many follow, so those rows must match the stored ones exactly); the curves and
summaries of the rest are checked in full.

Standard library only.
"""

import argparse
import csv
import filecmp
import io
import re
import shlex
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"

# The shortened sample: (folder, schemes, trials); None keeps the recorded value. One per
# preset and selection mode: the default preset (direct code access), the paper's, the Java
# lineage's (per-action evaluation), the knowledge mechanisms, the trust preset, and the
# per-action configurations. X-AV is left out of shortened runs: its rules come from an
# agent trained for the run's whole length.
SAMPLE = [
    ("docs/reproduction/default", None, None),
    ("docs/reproduction/java-lineage", None, None),
    ("docs/reproduction/paper", "AV,P1-AV", 600),
    ("docs/knowledge/results/kbxf.s1", "AV,P1-AV,W-AV", 400),
    ("docs/knowledge/results/imperfect-trust.s1", "AV,P1-AV,W-AV,H-AV", 600),
    ("docs/knowledge/results/per-action.s1", "AV,P1-AV", 400),
    ("docs/knowledge/results/peract-av1.s1", "AV,P1W-AV", 400),
]

# Lines of report.md that differ between runs of the same command: the wall time and the
# command itself (its --out).
VOLATILE = re.compile(r"^(tdfalcon \S+ · .* wall time .*|Command: `.*`)$")
BLOCK = re.compile(
    r"(?P<start><!-- generated(?P<long>, long)?: (?P<command>.+?) -->\n)(?P<body>.*?)"
    r"(?P<end><!-- end generated -->)",
    re.S,
)


@dataclass
class Experiment:
    """A folder written by `tdfalcon experiment`, and the command recorded in its report."""

    folder: Path
    argv: list = field(default_factory=list)

    @property
    def name(self):
        return str(self.folder.relative_to(ROOT))

    def command(self, binary, out, schemes=None, trials=None):
        """The recorded command with `out` as its folder (and shortened if asked)."""
        argv, skip = [str(binary)], False
        for i, arg in enumerate(self.argv[1:], 1):
            if skip:
                skip = False
                continue
            if arg in ("--out", "--schemes", "--trials") and i + 1 < len(self.argv):
                if arg == "--schemes" and schemes is None:
                    argv += [arg, self.argv[i + 1]]
                if arg == "--trials" and trials is None:
                    argv += [arg, self.argv[i + 1]]
                skip = True
                continue
            if arg not in ("--force", "--quiet"):
                argv.append(arg)
        if schemes is not None:
            argv += ["--schemes", schemes]
        if trials is not None:
            argv += ["--trials", str(trials)]
        return argv + ["--out", str(out), "--force", "--quiet"]


def experiments():
    found = []
    for report in sorted(DOCS.rglob("report.md")):
        for line in report.read_text(encoding="utf-8").splitlines():
            m = re.fullmatch(r"Command: `(.+)`", line)
            if m:
                argv = shlex.split(m.group(1))
                if argv[:2] == ["tdfalcon", "experiment"] or argv[1:2] == ["experiment"]:
                    found.append(Experiment(report.parent, argv))
                break
    return found


def blocks(quick_only=False):
    """(page, command) of every generated block under docs/; with `quick_only`, not those
    marked `generated, long` (commands that build or run an experiment)."""
    found = []
    for page in sorted(DOCS.rglob("*.md")):
        for m in BLOCK.finditer(page.read_text(encoding="utf-8")):
            if not (quick_only and m.group("long")):
                found.append((page, m.group("command")))
    return found


def run(argv, **kwargs):
    result = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, **kwargs)
    if result.returncode != 0:
        raise SystemExit(f"command failed ({result.returncode}): {argv}\n{result.stderr}")
    return result.stdout


def rows(path, schemes, trials):
    """The CSV rows of `path` a run limited to `schemes` and `trials` produces."""
    with open(path, newline="", encoding="utf-8") as f:
        table = list(csv.DictReader(f))
    keep = [
        r for r in table
        if (schemes is None or r["scheme"] in schemes) and (trials is None or int(r["trial"]) <= trials)
    ]
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=list(table[0].keys()), lineterminator="\n")
    writer.writeheader()
    writer.writerows(keep)
    return out.getvalue()


def report_text(path):
    return [line for line in path.read_text(encoding="utf-8").splitlines() if not VOLATILE.match(line)]


def compare(stored, fresh, schemes=None, trials=None):
    """Problems found comparing a stored folder with a fresh run of its command."""
    problems = []
    shortened = schemes is not None or trials is not None
    wanted = set(schemes.split(",")) if schemes else None
    for path in sorted(stored.iterdir()):
        new = fresh / path.name
        if shortened:
            if path.suffix != ".csv":
                continue  # figures and the report describe the whole run
            if rows(path, wanted, trials) != rows(new, wanted, trials):
                problems.append(f"{path.name}: rows differ")
        elif not new.exists():
            problems.append(f"{path.name}: not written by the command")
        elif path.name == "report.md":
            if report_text(path) != report_text(new):
                problems.append("report.md differs (beyond its wall-time and command lines)")
        elif not filecmp.cmp(path, new, shallow=False):
            problems.append(f"{path.name} differs")
    return problems


def check_experiment(e, binary, schemes=None, trials=None):
    with tempfile.TemporaryDirectory(prefix="tdfalcon-reproduce-") as scratch:
        out = Path(scratch) / "out"
        run(e.command(binary, out, schemes, trials))
        return compare(e.folder, out, schemes, trials)


def files_named(command):
    """The stored files under docs/ that `command` names: what it writes besides its
    output (the degradation figure of `scripts/degradation_plot.py`, say) or reads."""
    return {ROOT / word for word in shlex.split(command)
            if word.startswith("docs/") and (ROOT / word).is_file()}


def generated_commands(patterns, quick_only=False):
    """Every command of a generated block whose page matches `patterns`: {command: (pages,
    files it names)}."""
    commands = {}
    for page, command in blocks(quick_only):
        if selected(str(page.relative_to(ROOT)), patterns):
            commands.setdefault(command, (set(), files_named(command)))[0].add(page)
    return commands


def body_of(page, command):
    for m in BLOCK.finditer(page.read_text(encoding="utf-8")):
        if m.group("command") == command:
            return m.group("body")
    raise SystemExit(f"{page}: no block of `{command}`")


def check_generated(command, pages, files):
    """Run `command` and compare its output with its blocks and the files it writes (which
    are put back as they were)."""
    before = {f: f.read_bytes() for f in files}
    try:
        output = run(["bash", "-c", command])
        problems = [f"the block in {p.relative_to(ROOT)} differs" for p in sorted(pages)
                    if body_of(p, command) != output]
        problems += [f"{f.relative_to(ROOT)} differs" for f in sorted(files)
                     if f.read_bytes() != before[f]]
    finally:
        for f, data in before.items():
            f.write_bytes(data)
    return problems


def write_generated(command, pages):
    output = run(["bash", "-c", command])
    for page in pages:
        text = page.read_text(encoding="utf-8")
        page.write_text(BLOCK.sub(
            lambda m: m.group(0) if m.group("command") != command
            else m.group("start") + output + m.group("end"), text), encoding="utf-8")


def excerpt(report, heading):
    """The first table under the heading of `report` that starts with `heading`."""
    lines = Path(report).read_text(encoding="utf-8").splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith("#")
                  and line.lstrip("#").strip().startswith(heading)), None)
    if start is None:
        raise SystemExit(f"{report}: no heading starting with {heading!r}")
    table = []
    for line in lines[start + 1:]:
        if line.startswith("|"):
            table.append(line)
        elif table or line.startswith("#"):
            break
    return "\n".join(table) + "\n"


def selected(name, patterns):
    return not patterns or any(p in name for p in patterns)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("action", choices=["list", "check", "write", "excerpt"])
    parser.add_argument("names", nargs="*", help="results whose path contains one of these")
    parser.add_argument("--bin", default=str(ROOT / "target/release/tdfalcon"))
    parser.add_argument("--sample", action="store_true", help="the shortened sample (check only)")
    args = parser.parse_args()
    if args.action == "excerpt":
        if len(args.names) != 2:
            raise SystemExit("usage: reproduce.py excerpt REPORT HEADING")
        sys.stdout.write(excerpt(*args.names))
        return 0
    binary = Path(args.bin).resolve()
    found = experiments()
    if args.action == "list":
        for e in found:
            print(f"{e.name}: {shlex.join(e.argv)}")
        for page, command in blocks():
            print(f"{page.relative_to(ROOT)} (block): {command}")
        return 0
    if not binary.is_file():
        raise SystemExit(f"{binary}: no tdfalcon binary (cargo build --release -p tdfalcon-cli)")
    failed = 0
    if args.sample:
        if args.action != "check":
            raise SystemExit("--sample is for check only")
        by_name = {e.name: e for e in found}
        for folder, schemes, trials in SAMPLE:
            if folder not in by_name:
                raise SystemExit(f"{folder}: in the sample but has no recorded command")
            problems = check_experiment(by_name[folder], binary, schemes, trials)
            short = f" (schemes {schemes}, {trials} trials)" if schemes or trials else ""
            print(f"{'FAIL' if problems else 'ok  '} {folder}{short}" + "".join(f"\n     {p}" for p in problems))
            failed += bool(problems)
        for command, (pages, files) in generated_commands(args.names, quick_only=True).items():
            problems = check_generated(command, pages, files)
            print(f"{'FAIL' if problems else 'ok  '} {command}" + "".join(f"\n     {p}" for p in problems))
            failed += bool(problems)
        return 1 if failed else 0
    for e in found:
        if not selected(e.name, args.names):
            continue
        if args.action == "write":
            run(e.command(binary, e.folder.relative_to(ROOT)))
            print(f"wrote {e.name}")
        else:
            problems = check_experiment(e, binary)
            print(f"{'FAIL' if problems else 'ok  '} {e.name}" + "".join(f"\n     {p}" for p in problems))
            failed += bool(problems)
    for command, (pages, files) in generated_commands(args.names).items():
        if args.action == "write":
            write_generated(command, pages)
            print(f"wrote {command}")
        else:
            problems = check_generated(command, pages, files)
            print(f"{'FAIL' if problems else 'ok  '} {command}" + "".join(f"\n     {p}" for p in problems))
            failed += bool(problems)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
