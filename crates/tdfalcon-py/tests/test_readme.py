"""The README's snippets run, in order, as written (and the training example learns)."""

import contextlib
import io
import pathlib
import re

import tdfalcon

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


def snippets():
    return re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


def test_every_readme_snippet_runs(tmp_path, monkeypatch):
    # The snippets read `rules/p1.rules` and write `agent.falcon` in the working directory.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "rules").mkdir()
    (tmp_path / "rules" / "p1.rules").write_text(tdfalcon.rules_text("p1"))
    namespace = {}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        for i, code in enumerate(snippets()):
            exec(compile(code, f"README.md snippet {i + 1}", "exec"), namespace)
    assert (tmp_path / "agent.falcon").is_file()
    first = out.getvalue().splitlines()[0]
    match = re.match(r"P1-AV: (\d+)% of the first 200 trials, (\d+)% of the last 200, (\d+) nodes", first)
    assert match, first
    assert int(match.group(2)) >= 50
