//! Numeric attributes with declared bounds: rules and observations written in the domain's
//! units, coded into [0, 1], and extracted back in those units.

use tdfalcon::agent::{Preset, TdFalcon};
use tdfalcon::rules::{
    AttrValue, ExtractOptions, InsertOptions, Role, Schema, SchemaError, parse_rules, render_rules,
};

fn pole_schema() -> Schema {
    Schema::builder()
        .numeric_within("PoleAngle", Role::State, -0.25, 0.25)
        .numeric("Unit", Role::State)
        .categorical("Push", Role::Action, &["Left", "Right"])
        .build()
        .unwrap()
}

#[test]
fn bounded_values_are_coded_into_the_unit_interval() {
    let schema = pole_schema();
    let x = schema
        .encode(
            Role::State,
            &[AttrValue::Numeric(0.125), AttrValue::Numeric(0.5)],
        )
        .unwrap();
    assert_eq!(x, [0.75, 0.25, 0.5, 0.5]);
    let err = schema
        .encode(
            Role::State,
            &[AttrValue::Numeric(0.3), AttrValue::Numeric(0.5)],
        )
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "attribute `PoleAngle`: 0.3 is not in [-0.25, 0.25]"
    );
}

#[test]
fn bad_bounds_are_refused() {
    for (low, high) in [
        (1.0, 1.0),
        (2.0, 1.0),
        (f32::NEG_INFINITY, 0.0),
        (0.0, f32::NAN),
    ] {
        let err = Schema::builder()
            .numeric_within("X", Role::State, low, high)
            .categorical("A", Role::Action, &["Go"])
            .build()
            .unwrap_err();
        assert!(
            matches!(err, SchemaError::BadBounds { .. }),
            "{low} {high}: {err}"
        );
    }
}

#[test]
fn rules_are_written_in_the_attribute_units() {
    let schema = pole_schema();
    let rules = parse_rules(
        &schema,
        "pole.rules",
        "IF PoleAngle >= 0.125 THEN Push Right\nIF PoleAngle in [-0.25, 0] THEN Push Left",
    )
    .unwrap();
    assert_eq!(
        rules[0].translate(&schema).unwrap().state,
        [0.75, 0.0, 0.0, 0.0]
    );
    assert_eq!(
        rules[1].translate(&schema).unwrap().state,
        [0.0, 0.5, 0.0, 0.0]
    );

    let err = parse_rules(&schema, "pole.rules", "IF PoleAngle >= 0.5 THEN Push Right")
        .unwrap_err()
        .to_string();
    assert!(err.contains("outside [-0.25, 0.25]"), "{err}");

    // Inserted, then extracted: the same rules, in the same units.
    let mut agent = TdFalcon::new(Preset::Default.params(), 4, 2, 0).unwrap();
    agent
        .insert_rules(&schema, &rules, &InsertOptions::default())
        .unwrap();
    // The readable form rounds in the attribute's units (0.125 → 0.12, ties to even), not on the unit scale
    // (where the bound is 0.75).
    let readable = render_rules(
        &agent
            .extract_rules(&schema, &ExtractOptions::default())
            .unwrap(),
    );
    assert!(readable.contains("PoleAngle >= 0.12"), "{readable}");
    assert!(readable.contains("PoleAngle <= 0"), "{readable}");
    let text = render_rules(
        &agent
            .extract_rules(&schema, &ExtractOptions::exact())
            .unwrap(),
    );
    assert!(text.contains("PoleAngle >= 0.125"), "{text}");
    assert!(text.contains("PoleAngle <= 0"), "{text}");
    let again = parse_rules(&schema, "extracted.rules", &text).unwrap();
    for (a, b) in again.iter().zip(&rules) {
        assert_eq!(a.translate(&schema).unwrap(), b.translate(&schema).unwrap());
    }
}

/// Rules in a bounded attribute's own units (here negative numbers) are recorded with the
/// agent: it must save and load again, in both formats, with the rules as inserted.
#[test]
fn an_agent_with_rules_in_bounded_units_saves_and_loads() {
    use tdfalcon::agent::{AgentFile, Format};
    let schema = pole_schema();
    let rules = parse_rules(
        &schema,
        "pole.rules",
        "IF PoleAngle in [-0.25, -0.1] THEN Push Left",
    )
    .unwrap();
    let mut agent = TdFalcon::new(Preset::Default.params(), 4, 2, 0).unwrap();
    agent
        .insert_rules(&schema, &rules, &InsertOptions::default())
        .unwrap();
    for format in [Format::Json, Format::Binary] {
        let bytes = AgentFile::new(agent.clone()).to_bytes(format).unwrap();
        let loaded = AgentFile::from_bytes(&bytes).unwrap().agent;
        assert_eq!(loaded.rule_base().entries().len(), 1, "{format:?}");
        assert_eq!(loaded.rule_base().entries()[0].rule, rules[0], "{format:?}");
    }
}
