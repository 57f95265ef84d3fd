"""Every `tdfalcon` command line of the documentation names a subcommand and options that exist.

Command lines are taken from the shell blocks (```sh, ```bash, ```console) and the inline
code of every page of docs/ and of the README: `tdfalcon SUB ...`, `target/release/tdfalcon
SUB ...` and `cargo run --release -p tdfalcon-cli -- SUB ...`. Each option must appear in the
`--help` of its subcommand, as the binary prints it (the one `ci.sh` builds: $TDFALCON_BIN).
"""

import os
import pathlib
import re
import shlex
import subprocess

import pytest

from test_docs import pages

ROOT = pathlib.Path(__file__).resolve().parents[3]

SHELL_FENCE = re.compile(r"^```(?:sh|bash|console|shell)[^\n]*\n(.*?)^```", re.S | re.M)
INLINE = re.compile(r"`([^`\n]+)`")
CALL = re.compile(r"(?:^|[\s(])(?:target/(?:release|debug)/tdfalcon|tdfalcon|cargo run --release -p tdfalcon-cli --)\s+(.*)")
SUBCOMMANDS = {"experiment", "train", "eval", "rules", "replay", "bench"}
RULES_SUBCOMMANDS = {"check", "extract", "refine"}


def binary():
    given = os.environ.get("TDFALCON_BIN")
    if given:
        return given
    for profile in ("release", "debug"):
        path = ROOT / "target" / profile / "tdfalcon"
        if path.is_file():
            return str(path)
    pytest.skip("no tdfalcon binary: set TDFALCON_BIN (crates/tdfalcon-py/ci.sh does)")


def command_lines(text):
    """Every command line of a page: shell blocks (continuations joined) and inline code."""
    lines = []
    for block in SHELL_FENCE.findall(text):
        lines += block.replace("\\\n", " ").splitlines()
    lines += INLINE.findall(text)
    return lines


def calls(line):
    """(subcommand, options) of every `tdfalcon` call in a line."""
    found = []
    for match in CALL.finditer(line):
        rest = re.split(r"\s(?:\||>|2>|&&|;|#)\s?", " " + match.group(1))[0]
        try:
            words = shlex.split(rest, comments=True)
        except ValueError:
            words = rest.split()
        if not words or words[0] not in SUBCOMMANDS | {"--help"}:
            continue
        sub = [words[0]]
        if words[0] == "rules" and len(words) > 1 and words[1] in RULES_SUBCOMMANDS:
            sub.append(words[1])
        options = [w.split("=", 1)[0] for w in words if re.fullmatch(r"--?[a-z][a-z0-9-]*(=.*)?", w)]
        found.append((tuple(sub), options))
    return found


def documented_calls():
    found = {}
    for page in pages():
        for line in command_lines(page.read_text()):
            for sub, options in calls(line):
                if sub == ("--help",):
                    continue
                found.setdefault(sub, {}).update({o: page.name for o in options})
    return found


_HELP = {}


def help_text(sub):
    if sub not in _HELP:
        result = subprocess.run([binary(), *sub, "--help"], capture_output=True, text=True)
        assert result.returncode == 0, f"tdfalcon {' '.join(sub)} --help: {result.stderr}"
        _HELP[sub] = result.stdout
    return _HELP[sub]


def test_the_pages_name_every_subcommand():
    named = documented_calls()
    assert {s[0] for s in named} == SUBCOMMANDS
    assert {s[1] for s in named if len(s) == 2} == RULES_SUBCOMMANDS


@pytest.mark.parametrize("sub", sorted(documented_calls()), ids=" ".join)
def test_every_documented_option_exists(sub):
    text = help_text(sub)
    offered = set(re.findall(r"(?<![\w-])(--?[a-z][a-z0-9-]*)", text))
    missing = {o: page for o, page in documented_calls()[sub].items() if o not in offered}
    assert not missing, f"tdfalcon {' '.join(sub)} has no option " + ", ".join(
        f"{o} (in {page})" for o, page in sorted(missing.items())
    )


def reference_sections():
    """(subcommand, options named in its section) of the CLI reference page, by heading."""
    text = (ROOT / "docs" / "reference" / "cli.md").read_text()
    parts = re.split(r"^## `tdfalcon ([a-z ]+)`\s*$", text, flags=re.M)
    sections = [((), parts[0])] + [
        (tuple(parts[i].split()), parts[i + 1]) for i in range(1, len(parts), 2)
    ]
    found = []
    for sub, body in sections:
        options = set()
        for code in INLINE.findall(body):
            if code.startswith(("cargo ", "RUSTFLAGS")):
                continue  # an option of cargo, not of tdfalcon
            options.update(re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", code))
        found.append((sub, sorted(options)))
    return found


def test_the_cli_reference_has_a_section_per_subcommand():
    subs = {sub for sub, _ in reference_sections()}
    assert subs == {(), *((s,) for s in SUBCOMMANDS - {"rules"}),
                    *(("rules", s) for s in RULES_SUBCOMMANDS)}


@pytest.mark.parametrize(
    "sub, options", reference_sections(), ids=[" ".join(s) or "intro" for s, _ in reference_sections()]
)
def test_every_option_of_the_cli_reference_exists(sub, options):
    if sub == ():
        # The introduction (limits, configuration) names options of every subcommand.
        text = "".join(help_text(s) for s, _ in reference_sections() if s) + help_text(())
    elif sub == ("rules", "refine"):
        # `rules refine` takes every option of `train` as well, and says so.
        text = help_text(sub) + help_text(("train",))
    else:
        text = help_text(sub)
    offered = set(re.findall(r"(?<![\w-])(--?[a-z][a-z0-9-]*)", text))
    assert not [o for o in options if o not in offered], (sub, sorted(set(options) - offered))


def section_text(sub):
    text = (ROOT / "docs" / "reference" / "cli.md").read_text()
    parts = re.split(r"^## `tdfalcon ([a-z ]+)`\s*$", text, flags=re.M)
    return parts[0] if not sub else parts[parts.index(" ".join(sub)) + 1]


@pytest.mark.parametrize(
    "sub", [s for s, _ in reference_sections()], ids=[" ".join(s) or "intro" for s, _ in reference_sections()]
)
def test_the_cli_reference_names_every_option(sub):
    """The other way round: every option of a subcommand's --help is in its section (the
    limits, which every subcommand takes, in the introduction; `rules refine` refers to
    `train` for the options they share)."""
    offered = set(re.findall(r"^\s+(?:-\w, )?(--[a-z][a-z0-9-]*)", help_text(sub), re.M))
    offered -= {"--help", "--version"}
    if sub:
        offered = {o for o in offered if not o.startswith("--max-")}
    if sub == ("rules", "refine"):
        offered -= set(re.findall(r"^\s+(?:-\w, )?(--[a-z][a-z0-9-]*)", help_text(("train",)), re.M))
    body = section_text(sub)
    assert not [o for o in sorted(offered) if f"`{o}" not in body and f" {o}" not in body]


def test_the_configuration_reference_shows_the_whole_default_set(tmp_path):
    """The page's full parameter set is what the command records for `--preset default`."""
    page = (ROOT / "docs" / "reference" / "configuration.md").read_text()
    shown = re.search(r"## The whole set.*?```toml\n(.*?)```", page, re.S).group(1)
    out = tmp_path / "out"
    subprocess.run([binary(), "experiment", "--runs", "1", "--trials", "200", "--schemes", "AV",
                    "--quiet", "--out", str(out)], check=True, capture_output=True)
    recorded = re.search(r"```toml\n(.*?)```", (out / "report.md").read_text(), re.S).group(1)
    # The page shows the experiment's defaults; this run was shortened.
    recorded = (recorded.replace('schemes = ["AV"]', 'schemes = ["AV", "P1-AV", "P1P2-AV", "N-AV", "P1N-AV"]')
                .replace("runs = 1\n", "runs = 30\n").replace("trials = 200\n", "trials = 3000\n"))
    assert shown == recorded
