//! The paper's rules (Tables III, IV and our reconstruction of V) translate to the vectors of
//! docs/concepts/rules.md §3.3, checked element by element; plus the other forms of the language.

mod rules_support;

use rules_support::{load, minefield_schema, rules};
use tdfalcon::rules::{Role, Rule, Schema, TranslateError, TranslateOptions, parse_rules};

fn by_label<'a>(rules: &'a [Rule], label: &str) -> &'a Rule {
    rules
        .iter()
        .find(|r| r.label == label)
        .unwrap_or_else(|| panic!("no rule {label}"))
}

fn check(actual: &[f32], expected: &[f32], what: &str) {
    assert_eq!(actual.len(), expected.len(), "{what}: length");
    for (i, (a, e)) in actual.iter().zip(expected).enumerate() {
        assert_eq!(a, e, "{what}: element {i}");
    }
}

#[test]
fn the_rule_files_parse_completely() {
    assert_eq!(load("n.rules").len(), 5);
    assert_eq!(load("p1.rules").len(), 8);
    assert_eq!(load("p2.rules").len(), 8);
    let labels: Vec<String> = load("p1.rules").into_iter().map(|r| r.label).collect();
    assert_eq!(
        labels,
        [
            "P1R1", "P1R2", "P1R3", "P1R4", "P1R5", "P1R6", "P1R7", "P1R8"
        ]
    );
}

#[test]
fn p1r1_translates_as_the_paper_says() {
    let schema = minefield_schema();
    let p1 = load("p1.rules");
    let t = by_label(&p1, "P1R1").translate(&schema).unwrap();
    #[rustfmt::skip]
    let state = [
        0.0, 0.0, // LeftSonar: wildcard
        0.0, 0.0, // DiagonalLeftSonar
        0.0, 1.0, // FrontSonar != 1 → (0, 1)
        0.0, 0.0, // DiagonalRightSonar
        0.0, 0.0, // RightSonar
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, // TargetBearing = Front
    ];
    check(&t.state, &state, "P1R1 state");
    check(&t.action, &[0.0, 0.0, 1.0, 0.0, 0.0], "P1R1 action (Front)");
    check(&t.reward, &[1.0, 0.0], "P1R1 reward");
}

#[test]
fn p1r4_translates_as_the_paper_says() {
    let schema = minefield_schema();
    let p1 = load("p1.rules");
    let t = by_label(&p1, "P1R4").translate(&schema).unwrap();
    #[rustfmt::skip]
    let state = [
        0.0, 0.0,
        0.0, 0.0,
        0.0, 0.0,
        0.0, 0.0,
        0.0, 1.0, // RightSonar != 1
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, // TargetBearing = DiagonalBackRight
    ];
    check(&t.state, &state, "P1R4 state");
    check(&t.action, &[0.0, 0.0, 0.0, 0.0, 1.0], "P1R4 action (Right)");
    check(&t.reward, &[1.0, 0.0], "P1R4 reward");
}

#[test]
fn nr3_translates_as_the_paper_says() {
    let schema = minefield_schema();
    let n = load("n.rules");
    let t = by_label(&n, "NR3").translate(&schema).unwrap();
    #[rustfmt::skip]
    let state = [
        0.0, 0.0,
        0.0, 0.0,
        1.0, 0.0, // FrontSonar = 1 → (1, 0)
        0.0, 0.0,
        0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, // bearing: wildcard
    ];
    check(&t.state, &state, "NR3 state");
    check(&t.action, &[0.0, 0.0, 1.0, 0.0, 0.0], "NR3 action (Front)");
    check(&t.reward, &[0.0, 1.0], "NR3 reward");
}

#[test]
fn p2r1_translates_as_spec_5_says() {
    let schema = minefield_schema();
    let p2 = load("p2.rules");
    let t = by_label(&p2, "P2R1").translate(&schema).unwrap();
    #[rustfmt::skip]
    let state = [
        0.0, 0.0,
        0.0, 1.0, // DiagonalLeftSonar != 1
        1.0, 0.0, // FrontSonar = 1
        0.0, 0.0,
        0.0, 0.0,
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, // TargetBearing = Front
    ];
    check(&t.state, &state, "P2R1 state");
    check(
        &t.action,
        &[0.0, 1.0, 0.0, 0.0, 0.0],
        "P2R1 action (DiagonalLeft)",
    );
    check(&t.reward, &[1.0, 0.0], "P2R1 reward");
}

#[test]
fn the_papers_notation_parses_as_printed() {
    let schema = minefield_schema();
    // `≠`, no space before `(`, tabs, lower-case keywords, `REWARD p` without parentheses.
    let text = "P1R6:\tif LeftSonar ≠ 1 and TargetBearing = DiagonalBackLeft then Move Left(REWARD = 1)\n\
                IF LeftSonar != 1 AND TargetBearing = DiagonalBackLeft THEN Move = Left REWARD 1\n";
    let parsed = parse_rules(&schema, "t.rules", text).unwrap();
    assert_eq!(parsed.len(), 2);
    assert_eq!(parsed[1].label, "line 2");
    assert_eq!(
        parsed[0].translate(&schema).unwrap(),
        parsed[1].translate(&schema).unwrap()
    );
    assert_eq!(parsed[0].conditions, parsed[1].conditions);
}

#[test]
fn numeric_boxes_and_sets() {
    let schema = minefield_schema();
    let r = rules(
        "IF LeftSonar in [0.25, 0.75] AND DiagonalLeftSonar <= 0.5 AND FrontSonar >= 0.5 \
         AND DiagonalRightSonar != 0 AND RightSonar = 0.5 \
         AND TargetBearing in {Front, Left} THEN Move Front (REWARD = 0.5)",
    );
    let t = r[0].translate(&schema).unwrap();
    #[rustfmt::skip]
    let state = [
        0.25, 0.25, // in [0.25, 0.75] → (a, 1 − b)
        0.0, 0.5,   // <= 0.5 → (0, 1 − b)
        0.5, 0.0,   // >= 0.5 → (a, 0)
        1.0, 0.0,   // != 0 → (1, 0)
        0.5, 0.5,   // = 0.5
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, // in {Front, Left}
    ];
    check(&t.state, &state, "boxes");
    check(&t.reward, &[0.5, 0.5], "reward");
}

#[test]
fn categorical_not_equal_sets_every_other_value() {
    let schema = minefield_schema();
    let r = rules("IF TargetBearing != Back THEN Move Front");
    let t = r[0].translate(&schema).unwrap();
    let mut bearing = [1.0f32; 8];
    bearing[4] = 0.0;
    check(&t.state[10..], &bearing, "!= Back");
    check(&t.reward, &[1.0, 0.0], "default reward is 1");
}

#[test]
fn an_empty_antecedent_is_written_true() {
    let schema = minefield_schema();
    let r = rules("ANY: IF TRUE THEN Move Front (REWARD = 0.5)");
    let t = r[0].translate(&schema).unwrap();
    assert!(t.state.iter().all(|&v| v == 0.0));
    assert_eq!(
        r[0].to_string(),
        "ANY: IF TRUE THEN Move Front (REWARD = 0.5)"
    );
}

#[test]
fn the_not_equal_margin_option() {
    let schema = minefield_schema();
    let r = rules("IF FrontSonar != 1 AND LeftSonar != 0 THEN Move Front");
    let options = TranslateOptions {
        not_equal_margin: 0.5,
    };
    let t = r[0].translate_with(&schema, &options).unwrap();
    check(&t.state[..6], &[0.5, 0.0, 0.0, 0.0, 0.0, 0.5], "margin 0.5");
    let bad = TranslateOptions {
        not_equal_margin: 2.0,
    };
    assert_eq!(
        r[0].translate_with(&schema, &bad),
        Err(TranslateError::Margin(2.0))
    );
}

#[test]
fn display_writes_the_language_back() {
    let schema = minefield_schema();
    for file in ["n.rules", "p1.rules", "p2.rules"] {
        for rule in load(file) {
            let text = rule.to_string();
            assert_eq!(text, rule.source, "canonical form of {}", rule.label);
            let again = parse_rules(&schema, "again", &text).unwrap();
            assert_eq!(again[0].conditions, rule.conditions);
            assert_eq!(again[0].translate(&schema), rule.translate(&schema));
        }
    }
}

#[test]
fn translation_checks_rules_built_in_code() {
    use tdfalcon::rules::{Condition, Consequent, Test, Value};
    let schema = minefield_schema();
    let front = Consequent {
        attribute: "Move".into(),
        value: Value::Category("Front".into()),
    };
    let cond = |attribute: &str, test: Test| Condition {
        attribute: attribute.into(),
        test,
    };
    let cases = [
        (
            Rule::new(
                "a",
                vec![cond("Nope", Test::AtMost(0.5))],
                vec![front.clone()],
                1.0,
            ),
            "unknown attribute `Nope`",
        ),
        (
            Rule::new(
                "b",
                vec![cond("FrontSonar", Test::AtMost(1.5))],
                vec![front.clone()],
                1.0,
            ),
            "value 1.5 for attribute `FrontSonar` is outside [0, 1]",
        ),
        (
            Rule::new("c", vec![], vec![front.clone()], f32::NAN),
            "REWARD NaN is outside [0, 1]",
        ),
        (
            Rule::new("d", vec![], vec![], 1.0),
            "no value for action attribute `Move`",
        ),
        (
            Rule::new(
                "e",
                vec![
                    cond("FrontSonar", Test::AtMost(0.5)),
                    cond("FrontSonar", Test::AtLeast(0.1)),
                ],
                vec![front.clone()],
                1.0,
            ),
            "attribute `FrontSonar` is tested twice",
        ),
        (
            Rule::new(
                "f",
                vec![cond("Move", Test::Is(Value::Category("Front".into())))],
                vec![front],
                1.0,
            ),
            "`Move` is an action attribute",
        ),
    ];
    for (rule, expected) in cases {
        let e = rule.translate(&schema).unwrap_err().to_string();
        assert!(e.starts_with(expected), "{}: {e}", rule.label);
    }
}

#[test]
fn several_action_attributes_and_numeric_consequents() {
    let schema = Schema::builder()
        .numeric("Distance", Role::State)
        .categorical("Turn", Role::Action, &["Left", "Right"])
        .numeric("Speed", Role::Action)
        .build()
        .unwrap();
    let r = parse_rules(
        &schema,
        "x",
        "IF Distance <= 0.2 THEN Turn Left AND Speed = 0.25 (REWARD = 0.75)\n\
         IF Distance >= 0.8 THEN Speed 1, Turn = Right\n",
    )
    .unwrap();
    let t = r[0].translate(&schema).unwrap();
    check(&t.action, &[1.0, 0.0, 0.25, 0.75], "two consequents");
    check(&t.reward, &[0.75, 0.25], "reward");
    let t = r[1].translate(&schema).unwrap();
    check(&t.action, &[0.0, 1.0, 1.0, 0.0], "either order");
}
