#!/usr/bin/env python3
"""Draw the import graph of the workspace and fail on a circle or an arrow against the layers.

Two graphs are checked:

* crates, from the path dependencies of each Cargo.toml (`[dependencies]` only: a crate's
  tests may use anything), against CRATE_LAYERS: a crate may depend only on crates of a
  lower layer;
* modules within each crate, from `use crate::…`, `use super::…`, `use self::…` and the
  same paths written inside code. A module file (`mod.rs`, `lib.rs`) that only declares
  modules and re-exports them is a facade: an import through it counts as an import of the
  module that defines the name, so a facade never closes a circle. In the crates of
  MODULE_LAYERS, a top-level module may import only top-level modules of a lower layer.

Code after the first `#[cfg(test)]` of a file (its unit tests) and comments are not read.

It also checks that the workspace has one version number: every crate that is published, the
Python package (whose wheel takes the version of its Cargo.toml) and the versions given with
the workspace's own dependencies all carry `workspace.package.version`.

    python3 scripts/check_layers.py            # prints the graphs' problems, exit 1 if any
    python3 scripts/check_layers.py --verbose  # also prints every arrow

Standard library only.
"""

import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# Crate manifests, relative to the root (the Python package and the fuzz harness are their
# own workspaces, so they are listed here rather than found through the root's members).
CRATES = [
    "crates/tdfalcon",
    "crates/minefield",
    "crates/tdfalcon-experiment",
    "crates/tdfalcon-cli",
    "crates/tdfalcon-py",
    "crates/tdfalcon-testkit",
    "fuzz/support",
    "fuzz",
]

# The core, the tasks, the experiment, the front ends; a crate depends only on lower layers.
CRATE_LAYERS = {
    "tdfalcon": 0,
    # Test support (a dev-dependency of the core and the task): the allocation tests'
    # configurations are built from the core's parameters.
    "tdfalcon-testkit": 1,
    "tdfalcon-minefield": 1,
    "tdfalcon-experiment": 2,
    "tdfalcon-cli": 3,
    "tdfalcon-py": 3,
    "tdfalcon-fuzz-support": 3,
    "tdfalcon-fuzz": 4,
}

# Top-level modules of a crate in layers: art → channels → rules → agent in the core (the
# modules beside them, at layer 0, import nothing of the crate).
MODULE_LAYERS = {
    "tdfalcon": {
        "art": 1,
        "env": 0,
        "overrides": 0,
        "persist": 0,
        "limits": 0,
        "channels": 2,
        "rules": 3,
        "agent": 4,
        "synthetic": 5,
    },
    "tdfalcon-experiment": {
        "render": 0,
        "seeds": 0,
        "scheme": 1,
        "config": 2,
        "experiment": 3,
        "report": 4,
    },
}

# Circles known and left as they are, each with its reason; reported on every run.
KNOWN_CIRCLES = {
}

PATH_RE = re.compile(r"\b(crate|super|self)((?:::[A-Za-z_][A-Za-z0-9_]*)+)(::\{)?")


def code_of(path):
    """The file's code: comments, string literals and its unit tests left out."""
    text = path.read_text(encoding="utf-8")
    cut = re.search(r"^\s*#\[cfg\(test\)\]", text, re.M)
    if cut:
        text = text[: cut.start()]
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r"//[^\n]*", "", text)
    text = re.sub(r'"(?:\\.|[^"\\])*"', '""', text)
    return text


def modules_of(src):
    """Module path (a tuple, () for the crate root) -> file, for every file of `src`."""
    modules = {}
    for file in sorted(src.rglob("*.rs")):
        parts = list(file.relative_to(src).with_suffix("").parts)
        if parts[0] == "bin":
            continue
        if parts[-1] in ("mod", "lib", "main"):
            parts = parts[:-1]
        modules[tuple(parts)] = file
    return modules


def is_facade(code):
    """Whether a module only declares and re-exports modules."""
    code = re.sub(r"#!?\[[^\]]*\]", "", code)
    statements = [s.strip() for s in code.split(";") if s.strip()]
    allowed = re.compile(r"^(pub(\([a-z]+\))?\s+)?(mod|use)\b")
    return bool(statements) and all(allowed.match(s) for s in statements)


def reexports(code):
    """Name -> child module for each `pub use child::…` of a facade."""
    names = {}
    for m in re.finditer(r"pub(?:\([a-z]+\))?\s+use\s+(?:self::)?(\w+)::([^;]*);", code):
        child, rest = m.group(1), m.group(2)
        for name in re.findall(r"\b([A-Za-z_]\w*)\b", rest):
            if name not in ("self", "as"):
                names.setdefault(name, child)
    return names


def brace_items(text, start):
    """The comma-separated items of the `{…}` group opening at text[start] (one level)."""
    depth, item, items = 0, "", []
    for ch in text[start:]:
        if ch == "{":
            depth += 1
            if depth == 1:
                continue
        elif ch == "}":
            depth -= 1
            if depth == 0:
                items.append(item)
                break
        if depth == 1 and ch == ",":
            items.append(item)
            item = ""
        else:
            item += ch
    return [i.strip() for i in items if i.strip()]


def paths_in(code):
    """Every (anchor, [segments]) written in the code; `{…}` groups give one path per item."""
    found = []
    for m in PATH_RE.finditer(code):
        anchor, segments = m.group(1), m.group(2).split("::")[1:]
        if m.group(3):
            for item in brace_items(code, m.end() - 1):
                head = re.match(r"(?:self|[A-Za-z_]\w*)(?:::[A-Za-z_]\w*)*", item)
                if head:
                    tail = [s for s in head.group(0).split("::") if s != "self"]
                    found.append((anchor, segments + tail))
        else:
            found.append((anchor, segments))
    return found


class Crate:
    """The module graph of one crate."""

    def __init__(self, name, src):
        self.name = name
        self.modules = modules_of(src)
        self.code = {m: code_of(f) for m, f in self.modules.items()}
        self.facades = {m for m, c in self.code.items() if is_facade(c)}
        self.exports = {m: reexports(self.code[m]) for m in self.facades}

    def resolve(self, here, anchor, segments):
        """The module a path written in module `here` names, or None (an outside name)."""
        if anchor == "crate":
            base = ()
        elif anchor == "self":
            base = here
        else:
            base = here[:-1]
            while segments and segments[0] == "super":
                base, segments = base[:-1], segments[1:]
        target, i = base, 0
        while i < len(segments):
            seg = segments[i]
            if target + (seg,) in self.modules:
                target, i = target + (seg,), i + 1
            elif target in self.facades and seg in self.exports[target]:
                # A name the facade re-exports: look for it in the module it comes from.
                child = target + (self.exports[target][seg],)
                if child not in self.modules:
                    break
                target = child
            else:
                break
        return target if target in self.modules else None

    def edges(self):
        """(from, to) module arrows, facades' own re-exports left out."""
        arrows = set()
        for here, code in self.code.items():
            if here in self.facades:
                continue
            for anchor, segments in paths_in(code):
                there = self.resolve(here, anchor, segments)
                if there is not None and there != here and there[: len(here)] != here:
                    arrows.add((here, there))
        return arrows


def name_of(module):
    return "::".join(module) or "(root)"


def circles(nodes, arrows):
    """The strongly connected components of more than one node (Tarjan)."""
    succ = {n: [] for n in nodes}
    for a, b in arrows:
        succ.setdefault(a, []).append(b)
        succ.setdefault(b, [])
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in succ[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(succ):
        if v not in index:
            visit(v)
    return out


def check_crates(problems, verbose):
    manifests = {}
    for rel in CRATES:
        manifest = tomllib.loads((ROOT / rel / "Cargo.toml").read_text(encoding="utf-8"))
        manifests[manifest["package"]["name"]] = (rel, manifest)
    root = tomllib.loads((ROOT / "Cargo.toml").read_text(encoding="utf-8"))
    inherited = root["workspace"].get("dependencies", {})
    arrows = set()
    for name, (rel, manifest) in manifests.items():
        if name not in CRATE_LAYERS:
            problems.append(f"crate {name} ({rel}) has no layer in CRATE_LAYERS")
            continue
        for dep, spec in manifest.get("dependencies", {}).items():
            if isinstance(spec, dict) and spec.get("workspace") is True:
                spec = inherited.get(dep, spec)  # `dep = { workspace = true }`: the root's entry
            if isinstance(spec, dict) and "path" in spec:
                target = spec.get("package", dep)
                arrows.add((name, target))
                if verbose:
                    print(f"crate {name} -> {target}")
                if CRATE_LAYERS.get(target, 99) >= CRATE_LAYERS[name]:
                    problems.append(f"crate {name} depends on {target}, which is not below it")
    for comp in circles(manifests, arrows):
        problems.append("crate circle: " + " <-> ".join(comp))
    return manifests


def check_versions(manifests, problems):
    root = tomllib.loads((ROOT / "Cargo.toml").read_text(encoding="utf-8"))
    version = root["workspace"]["package"]["version"]
    for name, spec in root["workspace"].get("dependencies", {}).items():
        if isinstance(spec, dict) and "path" in spec and spec.get("version") != version:
            problems.append(f"workspace dependency {name} has version {spec.get('version')}, not {version}")
    for name, (rel, manifest) in manifests.items():
        package = manifest["package"]
        if package.get("publish", True) is False and name != "tdfalcon-py":
            continue
        own = package.get("version")
        if own != version and own != {"workspace": True}:
            problems.append(f"crate {name} ({rel}) has version {own}, not the workspace's {version}")


def check_modules(name, rel, problems, warnings, verbose):
    crate = Crate(name, ROOT / rel / ("src" if (ROOT / rel / "src").is_dir() else "fuzz_targets"))
    arrows = crate.edges()
    layers = MODULE_LAYERS.get(name)
    for a, b in sorted(arrows):
        if verbose:
            print(f"{name}: {name_of(a)} -> {name_of(b)}")
        if layers and a and b and a[0] != b[0]:
            la, lb = layers.get(a[0]), layers.get(b[0])
            if la is None or lb is None:
                problems.append(f"{name}: module {a[0] if la is None else b[0]} has no layer")
            elif lb >= la:
                problems.append(f"{name}: {name_of(a)} imports {name_of(b)}, which is not below it")
    for comp in circles(crate.modules, arrows):
        names = [name_of(m) for m in comp]
        reason = KNOWN_CIRCLES.get((name, frozenset(names)))
        if reason:
            warnings.append(f"{name}: known circle {' <-> '.join(names)} ({reason})")
        else:
            problems.append(f"{name}: module circle {' <-> '.join(names)}")


def main():
    verbose = "--verbose" in sys.argv[1:]
    problems, warnings = [], []
    manifests = check_crates(problems, verbose)
    check_versions(manifests, problems)
    for name, (rel, _) in manifests.items():
        check_modules(name, rel, problems, warnings, verbose)
    for w in warnings:
        print(f"warning: {w}")
    for p in problems:
        print(f"error: {p}")
    if problems:
        return 1
    print(f"layers: {len(manifests)} crates, no circle, every arrow one way, one version")
    return 0


if __name__ == "__main__":
    sys.exit(main())
