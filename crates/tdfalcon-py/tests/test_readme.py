"""The README's training example runs and learns."""

import contextlib
import io
import pathlib
import re

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


def test_readme_training_example():
    text = README.read_text()
    section = text.split("## Train with the P1 rules", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    first = out.getvalue().splitlines()[0]
    match = re.match(r"P1-AV: (\d+)% of the first 200 trials, (\d+)% of the last 200, (\d+) nodes", first)
    assert match, first
    assert int(match.group(2)) >= 50
