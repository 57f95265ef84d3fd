"""The type stubs document every public name, and agree with the Rust library.

The first tests read the sources with `ast` only (no import): every name of `tdfalcon.__all__`
is defined with a docstring, in `_tdfalcon.pyi` for the native names and in its Python module
for the others, and every public method and property of a native class has one too (the
Python API reference is generated from them). The last tests hold the stubs' lists of presets,
rule sets and parameter keywords against what the built module accepts and names in its
errors.
"""

import ast
import pathlib
import re
import typing

import pytest

import tdfalcon

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "python" / "tdfalcon"
STUB = PACKAGE / "_tdfalcon.pyi"


def parsed(path):
    return ast.parse(path.read_text(), filename=str(path))


def exported_names():
    """`__all__` of `__init__.py`, and the module each name is imported from."""
    tree = parsed(PACKAGE / "__init__.py")
    source = {}
    names = None
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            for alias in node.names:
                source[alias.asname or alias.name] = node.module
        elif isinstance(node, ast.Import):
            continue
        elif isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets
        ):
            names = ast.literal_eval(node.value)
    # `from . import rewards` binds a module.
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module is None:
            for alias in node.names:
                source[alias.name] = alias.name
    assert names, "tdfalcon/__init__.py has no literal __all__"
    return names, source


def definitions(tree):
    found = {
        node.name: node
        for node in tree.body
        if isinstance(node, (ast.ClassDef, ast.FunctionDef))
    }
    # A constant (`NAME: int`) documented by the string literal after it, as Python and
    # mkdocstrings read attribute docstrings: kept as a module node with that docstring.
    for node, after in zip(tree.body, tree.body[1:] + [None]):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            doc = after if isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant) else None
            found[node.target.id] = ast.Module(body=[doc] if doc else [], type_ignores=[])
    return found


def test_every_exported_name_is_defined_with_a_docstring():
    names, source = exported_names()
    stub = definitions(parsed(STUB))
    missing = []
    for name in names:
        if name == "__version__":
            continue
        module = source.get(name)
        assert module is not None, f"{name} is in __all__ but not imported in __init__.py"
        if module == "_tdfalcon":
            node = stub.get(name)
            where = "_tdfalcon.pyi"
        elif module == name:  # a submodule, e.g. tdfalcon.rewards
            node = parsed(PACKAGE / f"{name}.py")
            where = f"{name}.py"
        else:
            node = definitions(parsed(PACKAGE / f"{module}.py")).get(name)
            where = f"{module}.py"
        if node is None:
            missing.append(f"{name}: not defined in {where}")
        elif not (ast.get_docstring(node) or "").strip():
            missing.append(f"{name}: no docstring in {where}")
    assert not missing, "\n".join(missing)


def test_every_public_member_of_a_native_class_has_a_docstring():
    missing = []
    for name, node in definitions(parsed(STUB)).items():
        if not isinstance(node, ast.ClassDef) or name.startswith("_"):
            continue
        body = node.body
        for i, member in enumerate(body):
            if isinstance(member, ast.FunctionDef):
                if member.name.startswith("_"):
                    continue
                overload = any(
                    isinstance(d, ast.Name) and d.id == "overload" for d in member.decorator_list
                )
                if overload:  # the implementation signature after the overloads carries it
                    continue
                if not ast.get_docstring(member):
                    missing.append(f"{name}.{member.name}")
            elif isinstance(member, ast.AnnAssign) and isinstance(member.target, ast.Name):
                attribute = member.target.id
                documented = (
                    i + 1 < len(body)
                    and isinstance(body[i + 1], ast.Expr)
                    and isinstance(body[i + 1].value, ast.Constant)
                    and isinstance(body[i + 1].value.value, str)
                )
                # The exception classes list their attributes in the class docstring.
                in_class_doc = attribute in (ast.get_docstring(node) or "")
                if not attribute.startswith("_") and not (documented or in_class_doc):
                    missing.append(f"{name}.{attribute}")
    assert not missing, "members without a docstring in _tdfalcon.pyi: " + ", ".join(missing)


def test_every_public_runtime_member_of_a_native_class_is_in_the_stubs():
    stub = definitions(parsed(STUB))
    missing = []
    for name in ["FusionART", "TDFalcon", "Minefield", "Schema"]:
        declared = set()
        for member in stub[name].body:
            if isinstance(member, ast.FunctionDef):
                declared.add(member.name)
            elif isinstance(member, ast.AnnAssign) and isinstance(member.target, ast.Name):
                declared.add(member.target.id)
        runtime = {m for m in dir(getattr(tdfalcon, name)) if not m.startswith("_")}
        missing += [f"{name}.{m}" for m in sorted(runtime - declared)]
    assert not missing, "in the module but not in _tdfalcon.pyi: " + ", ".join(missing)


def stub_literal(alias):
    """The values of a `Literal[...]` alias of the stub."""
    for node in parsed(STUB).body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == alias for t in node.targets
        ):
            return [ast.literal_eval(e) for e in node.value.slice.elts]
    raise AssertionError(f"no alias {alias} in _tdfalcon.pyi")


def expected_names(error):
    """The names an error message lists after `expected one of`."""
    match = re.search(r"expected one of ([^)]*)\)", str(error))
    assert match, f"the message names no alternatives: {error}"
    return [name.strip() for name in match.group(1).split(",")]


def test_the_stubs_presets_are_the_librarys():
    presets = stub_literal("Preset")
    with pytest.raises(ValueError) as error:
        tdfalcon.TDFalcon.preset_params("no-such-preset")
    assert sorted(presets) == sorted(expected_names(error.value))
    for preset in presets:
        assert tdfalcon.TDFalcon(preset=preset).params == tdfalcon.TDFalcon.preset_params(preset)


def test_the_stubs_rule_sets_are_the_shipped_ones():
    shipped = sorted(p.stem for p in (PACKAGE.parents[3] / "rules").glob("*.rules"))
    assert sorted(stub_literal("RuleSetName")) == shipped
    for name in stub_literal("RuleSetName"):
        text = tdfalcon.rules_text(name)
        assert text == (PACKAGE.parents[3] / "rules" / f"{name}.rules").read_text()
        assert tdfalcon.rules_text(name.upper()) == text


def typed_dict_keys(name):
    for node in parsed(STUB).body:
        if isinstance(node, ast.ClassDef) and node.name == name:
            return [m.target.id for m in node.body if isinstance(m, ast.AnnAssign)]
    raise AssertionError(f"no TypedDict {name} in _tdfalcon.pyi")


SECTIONS = {
    "td": "TdOverrides",
    "learning": "LearningOverrides",
    "selection": "SelectionOverrides",
    "performance": "PerformanceOverrides",
    "exploration": "ExplorationOverrides",
    "knowledge": "KnowledgeOverrides",
    "trust": "TrustOverrides",
}
#: With the sections added after agent file format version 2, which have no flat names.
ALL_SECTIONS = dict(SECTIONS, split="SplitOverrides")


def test_the_stubs_keywords_are_the_agents_parameters():
    keys = typed_dict_keys("AgentOverrides")
    with pytest.raises(ValueError) as error:
        tdfalcon.TDFalcon(no_such_parameter=1)
    assert sorted(keys) == sorted(expected_names(error.value))
    sections = {"state": "ChannelOverrides", "action": "ChannelOverrides",
                "reward": "ChannelOverrides", **ALL_SECTIONS}
    assert sorted(k for k in keys if k != "match_tracking_epsilon") == sorted(sections)
    for section, typed_dict in sections.items():
        with pytest.raises(ValueError) as error:
            tdfalcon.TDFalcon(**{section: {"no_such_parameter": 1}})
        assert sorted(typed_dict_keys(typed_dict)) == sorted(expected_names(error.value)), section
    # Every key the stubs name is accepted with the preset's own value.
    params = tdfalcon.TDFalcon.preset_params("knowledge")
    for section, typed_dict in ALL_SECTIONS.items():
        for key in typed_dict_keys(typed_dict):
            tdfalcon.TDFalcon(preset="knowledge", **{section: {key: params[section][key]}})


def test_the_flat_names_are_aliases_of_the_section_keys():
    """Every flat name the library accepts sets its section's key, and the configuration
    reference lists it."""
    from tdfalcon import _tdfalcon

    flat = dict(_tdfalcon._FLAT_PARAMETER_NAMES)
    assert len(flat) == sum(len(typed_dict_keys(t)) for t in SECTIONS.values())
    page = (PACKAGE.parents[3] / "docs" / "reference" / "configuration.md").read_text()
    params = tdfalcon.TDFalcon.preset_params("default")
    for name, grouped in flat.items():
        section, key = grouped.split(".")
        assert key in typed_dict_keys(SECTIONS[section]), grouped
        assert f"| `{name}` | `{grouped}` |" in page, f"{name} is not in the configuration reference"
        value = tdfalcon.TDFalcon.preset_params("knowledge")[section][key]
        by_flat = tdfalcon.TDFalcon(preset="default", **{name: value}).params
        by_section = tdfalcon.TDFalcon(preset="default", **{section: {key: value}}).params
        assert by_flat == by_section, name
        assert by_flat[section][key] == value
    assert params["exploration"]["state_vigilance"] != params["state"]["vigilance"]


def test_the_stubs_enumerated_values_are_accepted_and_no_others():
    checked = 0
    for section, typed_dict in SECTIONS.items():
        for node in parsed(STUB).body:
            if isinstance(node, ast.ClassDef) and node.name == typed_dict:
                break
        for member in node.body:
            if not isinstance(member, ast.AnnAssign):
                continue
            annotation = member.annotation
            if isinstance(annotation, ast.Subscript) and getattr(annotation.value, "id", "") == "Literal":
                values = [ast.literal_eval(e) for e in annotation.slice.elts]
                for value in values:
                    tdfalcon.TDFalcon(**{section: {member.target.id: value}})
                with pytest.raises(ValueError):
                    tdfalcon.TDFalcon(**{section: {member.target.id: "no-such-value"}})
                checked += 1
    assert checked >= 12


def test_the_stubs_import_cleanly_as_python():
    # The stub is valid Python for a type checker: it parses, and its typing names exist.
    tree = parsed(STUB)
    imported = {
        alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and node.module == "typing"
        for alias in node.names
    }
    assert imported <= set(dir(typing)) | {"Unpack"}
