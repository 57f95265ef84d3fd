"""The results tables of the README and the site's front page are the stored results.

They are read from `docs/reproduction/default/` (the table of `report.md` and the runs of
`curves.csv`), which `tdfalcon experiment --preset default --out docs/reproduction/default`
writes and the digest tests pin; a table that drifted from them fails here.
"""

import csv
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
STORED = ROOT / "docs" / "reproduction" / "default"


def stored():
    """{(scheme, trial): (success "mean ± CI", nodes mean)} of report.md; final success per run."""
    report = (STORED / "report.md").read_text()
    rows = {}
    for scheme, trial, success, nodes in re.findall(
        r"^\| ([\w-]+) \| (\d+) \| ([\d.]+ ± [\d.]+) \| [^|]* \| [^|]* \| ([\d.]+) ±", report, re.M
    ):
        rows[(scheme, int(trial))] = (success, nodes)
    finals = {}
    for r in csv.DictReader(open(STORED / "curves.csv")):
        if int(r["trial"]) == 3000:
            finals.setdefault(r["scheme"], []).append(float(r["success_rate"]))
    return rows, finals


def table_rows(path):
    """The rows of the first table whose header starts with `| scheme |`."""
    text = path.read_text()
    table = re.search(r"^\| scheme \|.*?\n\|[-|]+\|\n((?:\|.*\|\n)+)", text, re.M)
    assert table, f"no results table in {path}"
    return [[c.strip() for c in line.strip().strip("|").split("|")] for line in table.group(1).splitlines()]


@pytest.mark.parametrize("page", ["README.md", "docs/index.md"])
def test_the_results_table_is_the_stored_experiment(page):
    summary, finals = stored()
    rows = table_rows(ROOT / page)
    assert [r[0].split()[0] for r in rows] == ["AV", "P1-AV", "P1P2-AV", "N-AV", "P1N-AV"]
    for row in rows:
        scheme = row[0].split()[0]
        assert row[1] == summary[(scheme, 200)][0], (page, scheme, 200)
        assert row[3] == summary[(scheme, 3000)][0], (page, scheme, 3000)
        if page == "README.md":
            assert row[5] == f"{100 * min(finals[scheme]):.1f}", (page, scheme, "worst run")
            assert row[6].split()[0] == summary[(scheme, 200)][1], (page, scheme, "nodes")
