#!/usr/bin/env python3
"""Turn docs/ablation/results.jsonl (written by scripts/ablate.py) into the tables of
docs/results/ablation.md, between the markers <!-- tables --> and <!-- /tables -->.

Each cell shows, per scheme, the mean success % over runs at the first checkpoint (trial
200) → at the last (trial 3000), the worst run's final %, and how many runs ended below
80 % (collapsed), then the mean node count at the end. The newest row of a cell wins.
usage: scripts/ablation_table.py [--results FILE]
"""
import argparse, json, os, re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCHEMES = ["AV", "P1-AV", "P1P2-AV", "N-AV", "P1N-AV"]
GROUPS = [
    ("From the literal reading (`paper` preset), one factor at a time",
     lambda c: c == "lit" or c.startswith("lit+")),
    ("From the Java-lineage set (`java-lineage` preset), one factor at a time",
     lambda c: c == "java" or c.startswith("java+")),
    ("Combinations: terminal update × Q update × reward learning (`c.*`)", lambda c: c.startswith("c.")),
    ("Direct terminal + unbounded or both-ways update, one more factor (`g.*`)", lambda c: c.startswith("g.")),
    ("Towards the default: SARSA, reward vigilance, state β, ε schedule, margin, coverage (`k.*`, `t*`)",
     lambda c: c.startswith("k.") or re.match(r"t\d", c)),
    ("Around the per-step-ε candidate `d0`", lambda c: c.startswith("d0")),
    ("From the project default (`default` preset), one factor at a time", lambda c: c.startswith("def")),
]


def fmt(v):
    if v is None:
        return "–"
    mark = f", **{v['collapsed']} collapsed**" if v["collapsed"] else ""
    return f"{v['first']:.0f} → {v['final']:.0f} (min {v['min_final']:.0f}{mark})"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--results", default=os.path.join(ROOT, "docs", "ablation", "results.jsonl"))
    a = ap.parse_args()
    cells = {}
    for line in open(a.results):
        row = json.loads(line)
        cells[row["cell"]] = row
    out = []
    for title, member in GROUPS:
        names = [c for c in cells if member(c)]
        if not names:
            continue
        out.append(f"\n### {title}\n")
        out.append("| cell | runs | " + " | ".join(SCHEMES) + " | nodes at the end (AV / P1-AV) |")
        out.append("|---" * (len(SCHEMES) + 3) + "|")
        for c in names:
            r = cells[c]
            s = r["schemes"]
            nodes = " / ".join(f"{s[x]['nodes']:.0f}" for x in ["AV", "P1-AV"] if x in s)
            out.append(f"| [`{c}`](../ablation/configs/{c}.toml) | {r['runs']} | "
                       + " | ".join(fmt(s.get(x)) for x in SCHEMES) + f" | {nodes} |")
    doc = os.path.join(ROOT, "docs", "results", "ablation.md")
    text = open(doc).read()
    start, end = text.index("<!-- tables -->"), text.index("<!-- /tables -->")
    text = text[: start + len("<!-- tables -->")] + "\n" + "\n".join(out) + "\n\n" + text[end:]
    open(doc, "w").write(text)


if __name__ == "__main__":
    main()
