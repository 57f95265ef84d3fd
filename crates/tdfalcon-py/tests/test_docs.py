"""Every Python example of the documentation site and of the README runs, as written.

The fenced ```python (or ```py) blocks of each page of docs/ and of the repository's README.md
run in order, in one namespace per page, in a scratch folder holding a copy of `rules/` (the
examples read `rules/p1.rules` and write agent files where they stand). A block preceded by a
line `<!-- no-test: why -->` is not run (a sweep of many Ray tasks, say); the reason is
required. When the text right after a block says `It prints `...``, the block's first line of
output must be exactly that.
"""

import contextlib
import io
import pathlib
import re
import shutil
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
DOCS = ROOT / "docs"
# Stored experiment outputs under docs/ are data, not pages.
DATA = {"reproduction", "knowledge", "ablation", "gymnasium", "rules"}

FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```[ \t]*$", re.S | re.M)
NO_TEST = re.compile(r"<!--\s*no-test:\s*(.*?)\s*-->\s*$")
PRINTS = re.compile(r"\A\s*It prints `([^`]+)`")


def pages():
    found = [ROOT / "README.md"]
    for path in sorted(DOCS.rglob("*.md")):
        if path.relative_to(DOCS).parts[0] not in DATA:
            found.append(path)
    return found


def python_blocks(path):
    """(line, code, skip reason or None, expected first output line or None) per block."""
    text = path.read_text()
    blocks = []
    for match in FENCE.finditer(text):
        if match.group(1) not in ("python", "py"):
            continue
        before = text[: match.start()].rstrip("\n").rsplit("\n", 1)[-1]
        skip = NO_TEST.search(before)
        if skip:
            assert skip.group(1), f"{path}: a no-test marker needs a reason"
        expected = PRINTS.match(text[match.end():])
        blocks.append((
            text.count("\n", 0, match.start()) + 1,
            match.group(2),
            skip.group(1) if skip else None,
            expected.group(1) if expected else None,
        ))
    return blocks


PAGES = [p for p in pages() if any(skip is None for _, _, skip, _ in python_blocks(p))]


def test_the_site_has_python_examples():
    # A regular expression that stopped matching would make the test below vacuous.
    assert len(PAGES) >= 8
    assert sum(len(python_blocks(p)) for p in PAGES) >= 12


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_python_example_runs(page, tmp_path, monkeypatch):
    shutil.copytree(ROOT / "rules", tmp_path / "rules")
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__docs__"}
    ran = 0
    try:
        for line, code, skip, expected in python_blocks(page):
            if skip:
                continue
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                exec(compile(code, f"{page.relative_to(ROOT)}:{line}", "exec"), namespace)
            ran += 1
            if expected is not None:
                first = out.getvalue().splitlines()[:1]
                assert first == [expected], f"{page.name}:{line} printed {first}, the page says {expected!r}"
    finally:
        # A page's sweep leaves the local Ray it started running; the next tests start their own.
        ray = sys.modules.get("ray")
        if ray is not None and ray.is_initialized():
            ray.shutdown()
    assert ran


HISTORY = re.compile(
    r"\bissues? #?\d+|\bthis pass\b|\bprevious notes\b|\bsessions?\b|\bstart of (?:the|this) pass\b"
    r"|\b(?:first|second|third|fourth) pass\b|\bSPEC\b",
    re.I,
)


@pytest.mark.parametrize("page", pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_pages_describe_the_software_not_its_making(page):
    # The history of a result belongs in the commit log; the pages cite the concepts' sections
    # (the specification the code was written from is not part of the repository).
    found = [
        f"{page.name}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(0)}"
        for text in [page.read_text()]
        for m in HISTORY.finditer(text)
    ]
    assert not found, found
