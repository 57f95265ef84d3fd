//! Shared helpers of the `rules_*` integration tests.
#![allow(dead_code)]

use tdfalcon::agent::{TdFalcon, TdFalconParams};
use tdfalcon::art::FusionArt;
use tdfalcon::rules::{Role, Rule, Schema, parse_rules};

/// The sonar attributes, in schema order.
pub const SONARS: [&str; 5] = [
    "LeftSonar",
    "DiagonalLeftSonar",
    "FrontSonar",
    "DiagonalRightSonar",
    "RightSonar",
];

/// Target bearings, in schema order.
pub const BEARINGS: [&str; 8] = [
    "Front",
    "DiagonalRight",
    "Right",
    "DiagonalBackRight",
    "Back",
    "DiagonalBackLeft",
    "Left",
    "DiagonalLeft",
];

/// Moves, in schema order.
pub const MOVES: [&str; 5] = ["Left", "DiagonalLeft", "Front", "DiagonalRight", "Right"];

/// The minefield's schema (docs/concepts/minefield.md §4.3): five numeric sonars, the categorical bearing, and the
/// categorical move. State width 18, action width 5.
pub fn minefield_schema() -> Schema {
    let mut b = Schema::builder();
    for s in SONARS {
        b = b.numeric(s, Role::State);
    }
    b.categorical("TargetBearing", Role::State, &BEARINGS)
        .categorical("Move", Role::Action, &MOVES)
        .build()
        .expect("the minefield schema is valid")
}

/// The text of a rule file of the repository's `rules/` folder.
pub fn rule_file(name: &str) -> String {
    let path = format!("{}/../../rules/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// Parse a rule file of `rules/` with the minefield schema.
pub fn load(name: &str) -> Vec<Rule> {
    parse_rules(&minefield_schema(), name, &rule_file(name))
        .unwrap_or_else(|e| panic!("{name} does not parse:\n{e}"))
}

/// Parse rule text with the minefield schema, panicking with the errors.
pub fn rules(text: &str) -> Vec<Rule> {
    parse_rules(&minefield_schema(), "test.rules", text).unwrap_or_else(|e| panic!("{e}"))
}

/// A TD-FALCON agent for the minefield with the paper's parameters.
pub fn agent() -> TdFalcon {
    TdFalcon::new(TdFalconParams::paper(), 18, 5, 7).expect("valid parameters")
}

/// An empty network for a schema, with the paper's channel parameters.
pub fn network(schema: &Schema) -> FusionArt {
    let art = TdFalconParams::paper()
        .art_params(schema.state_width(), schema.action_width())
        .expect("valid parameters");
    FusionArt::new(art)
}
