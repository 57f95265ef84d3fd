"""tdfalcon.Schema: any task's attributes, rules parsed and checked against them."""

import pickle

import numpy as np
import pytest

import tdfalcon

STATE = [("PoleAngle", (-0.25, 0.25)), ("Light", ["Red", "Green"]), ("Level", None)]


def schema():
    return tdfalcon.Schema(STATE, ["Left", "Right"], action_name="Push")


def test_layout_and_encoding():
    s = schema()
    assert s.state_width == 6 and s.action_count == 2
    assert s.names == ["PoleAngle", "Light", "Level"]
    assert s.actions == ["Left", "Right"] and s.action_name == "Push"
    assert [a["offset"] for a in s.state_attributes] == [0, 2, 4]
    np.testing.assert_array_equal(s.encode([0.125, "Green", 0.25]), [0.75, 0.25, 0, 1, 0.25, 0.75])
    with pytest.raises(ValueError, match=r"PoleAngle`: 0.5 is not in \[-0.25, 0.25\]"):
        s.encode([0.5, "Red", 0.0])


@pytest.mark.parametrize(
    "state, message",
    [
        ([("X", (1.0, 1.0))], r"bounds \[1, 1\] must be finite with low < high"),
        ([("X", (0.0, float("inf")))], "must be finite"),
        ([("X", None), ("X", None)], "declared twice"),
        ([("1X", None)], "not a valid name"),
        ([("C", [])], "at least one value"),
    ],
)
def test_bad_declarations_name_the_attribute(state, message):
    with pytest.raises(ValueError, match=message):
        tdfalcon.Schema(state, ["Go"])


def test_a_declaration_of_the_wrong_shape_is_a_type_error():
    with pytest.raises(TypeError, match="state attribute 0"):
        tdfalcon.Schema([("X", "numeric")], ["Go"])


def test_rules_in_the_attribute_units_translate():
    rules = schema().parse_rules("R1: IF PoleAngle >= 0.125 AND Light = Red THEN Push Right (REWARD 0.8)")
    (r,) = rules
    assert r["label"] == "R1" and r["line"] == 1
    np.testing.assert_array_equal(r["state"], [0.75, 0, 1, 0, 0, 0])
    np.testing.assert_array_equal(r["action"], [0, 1])
    np.testing.assert_allclose(r["reward"], [0.8, 0.2])


def test_errors_are_located_as_in_the_command():
    text = "IF PoleAngle >= 0.5 THEN Push Right\nIF Light = Blue THEN Push Up"
    with pytest.raises(tdfalcon.RulesError) as caught:
        schema().check_rules(text, name="pole.rules")
    e = caught.value
    assert str(e).startswith("pole.rules:1:17: value 0.5 for attribute `PoleAngle` is outside [-0.25, 0.25]")
    assert (e.file, e.line, e.column) == ("pole.rules", 1, 17)
    assert [(x["line"], x["column"], x["kind"]) for x in e.errors] == [
        (1, 17, "OutOfRange"),
        (2, 12, "UnknownValue"),
        (2, 27, "UnknownValue"),
    ]
    assert "3 errors in pole.rules" in str(e)


def test_a_missing_rule_file_is_a_file_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no-such.rules"):
        schema().check_rules(tmp_path / "no-such.rules")
    with pytest.raises(FileNotFoundError):
        schema().check_rules(str(tmp_path / "no-such.rules"))
    # Any one-word string is a path (rule text always has spaces), whatever its extension.
    with pytest.raises(FileNotFoundError, match="rules/cartpole.txt"):
        schema().check_rules("rules/cartpole.txt")
    path = tmp_path / "ok.rules"
    path.write_text("IF Level <= 0.5 THEN Push Left\n")
    assert schema().check_rules(path) == 1


def test_pickle_and_json_round_trip():
    s = schema()
    assert pickle.loads(pickle.dumps(s)) == s
    assert tdfalcon.Schema.from_json(s.to_json()) == s
    with pytest.raises(ValueError, match="not a schema"):
        tdfalcon.Schema.from_json("{}")


def test_rules_insert_into_an_agent_with_the_schema_and_extract_in_its_units():
    s = schema()
    agent = tdfalcon.agent_for(s, seed=3)
    report = agent.insert_rules("IF PoleAngle >= 0.125 THEN Push Right", schema=s)
    assert report["committed"] == 1
    assert "PoleAngle >= 0.125" in agent.extract_rules(schema=s, exact=True)
    # The readable form rounds in the attribute's units (2 decimals, ties to even).
    assert "PoleAngle >= 0.12 " in agent.extract_rules(schema=s)
    # The minefield's schema does not fit this agent: the library says so.
    with pytest.raises(ValueError, match="widths"):
        agent.extract_rules()
