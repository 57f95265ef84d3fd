#!/usr/bin/env python3
"""Rules alone against rules after learning, as frozen greedy policies on the minefield.

For each preset and rule set: 30 agents (seeds 1-30) get the rules; each is evaluated
greedily (`tdfalcon eval`, no learning, no exploration) for 1000 trials on fields of seed
1000 + s, once straight after insertion and once after 3000 training trials
(`tdfalcon train --seed s`). Prints one Markdown row per (preset, rule set): mean ± 95 % CI
of both, in how many runs learning ended above / below the rules alone, the worst run after
learning, and per rule file the exceptions learning carved in its rules' boxes (`tdfalcon
rules refine AGENT --json`): the fewest and most in a run, and in how many runs none.

usage: scripts/rules_alone.py [--bin target/release/tdfalcon] [--runs 30]
Standard library only.
"""

import argparse
import json
import math
import statistics
import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
T95 = {29: 2.045}
SETS = [["p1"], ["p1", "w"], ["w"]]


def tdfalcon(binary, *args):
    return subprocess.run([str(binary), *args], cwd=ROOT, check=True, capture_output=True, text=True).stdout


def greedy_success(binary, preset, rules, seed, trials, folder):
    """The greedy success rate of the agent trained `trials` trials, and the agent file."""
    path = Path(folder) / f"agent-{trials}.falcon"
    rule_args = [a for r in rules for a in ("--rules", f"rules/{r}.rules")]
    tdfalcon(binary, "train", "--preset", preset, *rule_args, "--trials", str(trials), "--seed", str(seed),
             "--save", str(path), "--quiet")
    out = tdfalcon(binary, "eval", str(path), "--trials", "1000", "--seed", str(1000 + seed), "--json")
    return json.loads(out)["success_rate"], path


def exceptions_by_file(binary, path):
    """The number of exceptions in the boxes of each rule file's rules, by file name."""
    counts = {}
    for line in tdfalcon(binary, "rules", "refine", str(path), "--json").splitlines():
        row = json.loads(line)
        name = Path(row["rule"]["file"]).stem.upper()
        counts[name] = counts.get(name, 0) + len(row["exceptions"])
    return counts


def mean_ci(values):
    m = statistics.mean(values)
    t = T95.get(len(values) - 1, 2.0)
    return 100 * m, 100 * t * statistics.stdev(values) / math.sqrt(len(values))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bin", default=str(ROOT / "target/release/tdfalcon"))
    parser.add_argument("--runs", type=int, default=30)
    args = parser.parse_args()
    print("| preset | rules | rules alone | after 3000 trials | runs above / below the rules alone "
          "| worst run after | exceptions per run (fewest–most; runs with none) |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for preset in ("default", "trust"):
            for rules in SETS:
                alone, learned, exceptions = [], [], []
                for seed in range(1, args.runs + 1):
                    alone.append(greedy_success(args.bin, preset, rules, seed, 0, folder)[0])
                    success, path = greedy_success(args.bin, preset, rules, seed, 3000, folder)
                    learned.append(success)
                    exceptions.append(exceptions_by_file(args.bin, path))
                above = sum(b > a for a, b in zip(alone, learned))
                below = sum(b < a for a, b in zip(alone, learned))
                name = " + ".join(r.upper() for r in rules)
                carved = "; ".join(
                    f"{r.upper()}: {min(c[r.upper()] for c in exceptions)}–{max(c[r.upper()] for c in exceptions)}; "
                    f"{sum(c[r.upper()] == 0 for c in exceptions)}"
                    for r in rules
                )
                print(f"| `{preset}` | {name} | {'%.1f ± %.1f' % mean_ci(alone)} | {'%.1f ± %.1f' % mean_ci(learned)} "
                      f"| {above} / {below} | {100 * min(learned):.1f} | {carved} |")


if __name__ == "__main__":
    main()
