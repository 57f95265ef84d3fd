//! Every kind of error of the rule language, with its message pinned by a snapshot, and a
//! file with several errors reported at once.

mod rules_support;

use rules_support::minefield_schema;
use tdfalcon::rules::{RuleErrorKind, RuleErrors, parse_rules};

fn errors(file: &str, text: &str) -> RuleErrors {
    match parse_rules(&minefield_schema(), file, text) {
        Ok(r) => panic!("expected errors, got {} rules", r.len()),
        Err(e) => e,
    }
}

/// The one error of a one-line file: its kind and its full text.
fn single(text: &str) -> (RuleErrorKind, String) {
    let e = errors("p1.rules", text);
    assert_eq!(e.len(), 1, "{e}");
    let first = &e.errors()[0];
    (first.kind(), first.to_string())
}

macro_rules! error_case {
    ($name:ident, $kind:expr, $text:expr) => {
        #[test]
        fn $name() {
            let (kind, message) = single($text);
            assert_eq!(kind, $kind, "{message}");
            insta::assert_snapshot!(message);
        }
    };
}

error_case!(
    syntax_missing_then,
    RuleErrorKind::Syntax,
    "P1R1: IF FrontSonar != 1 AND TargetBearing = Front Move Front (REWARD = 1)"
);
error_case!(
    syntax_missing_value,
    RuleErrorKind::Syntax,
    "P1R1: IF FrontSonar != THEN Move Front"
);
error_case!(
    syntax_missing_if,
    RuleErrorKind::Syntax,
    "FrontSonar = 1 THEN Move Front"
);
error_case!(
    syntax_trailing_junk,
    RuleErrorKind::Syntax,
    "R: IF FrontSonar = 1 THEN Move Front (REWARD = 0) please"
);
error_case!(
    syntax_unclosed_reward,
    RuleErrorKind::Syntax,
    "R: IF FrontSonar = 1 THEN Move Front (REWARD = 0"
);
error_case!(
    unknown_attribute,
    RuleErrorKind::UnknownAttribute,
    "P1R1: IF FrontSonarr != 1 THEN Move Front"
);
error_case!(
    unknown_attribute_case,
    RuleErrorKind::UnknownAttribute,
    "P1R1: IF frontsonar != 1 THEN Move Front"
);
error_case!(
    unknown_action_attribute,
    RuleErrorKind::UnknownAttribute,
    "P1R1: IF FrontSonar != 1 THEN Go Front"
);
error_case!(
    unknown_value,
    RuleErrorKind::UnknownValue,
    "P1R1: IF FrontSonar != 1 AND TargetBearing = Fronts THEN Move Front (REWARD = 1)"
);
error_case!(
    unknown_value_case,
    RuleErrorKind::UnknownValue,
    "P1R1: IF FrontSonar != 1 AND TargetBearing = front THEN Move Front (REWARD = 1)"
);
error_case!(
    unknown_action_value,
    RuleErrorKind::UnknownValue,
    "P1R1: IF FrontSonar != 1 THEN Move Forward"
);
error_case!(
    syntax_value_with_a_space,
    RuleErrorKind::Syntax,
    "P1R2: IF DiagonalRightSonar != 1 AND TargetBearing = Diagonal Right THEN Move Diagonal Right"
);
error_case!(
    name_for_a_numeric_attribute,
    RuleErrorKind::UnknownValue,
    "R: IF FrontSonar = Far THEN Move Front"
);
error_case!(
    value_out_of_range,
    RuleErrorKind::OutOfRange,
    "R: IF FrontSonar = 1.5 THEN Move Front"
);
error_case!(
    negative_value,
    RuleErrorKind::OutOfRange,
    "R: IF FrontSonar >= -0.5 THEN Move Front"
);
error_case!(
    empty_range,
    RuleErrorKind::OutOfRange,
    "R: IF FrontSonar in [0.8, 0.2] THEN Move Front"
);
error_case!(
    reward_out_of_range,
    RuleErrorKind::RewardOutOfRange,
    "R: IF FrontSonar = 1 THEN Move Front (REWARD = 2)"
);
error_case!(
    state_attribute_after_then,
    RuleErrorKind::WrongChannel,
    "R: IF FrontSonar = 1 THEN Move Front AND TargetBearing Front"
);
error_case!(
    action_attribute_before_then,
    RuleErrorKind::WrongChannel,
    "R: IF Move = Front THEN Move Front"
);
error_case!(
    duplicate_condition,
    RuleErrorKind::DuplicateCondition,
    "R: IF FrontSonar >= 0.2 AND FrontSonar <= 0.8 THEN Move Front"
);
error_case!(
    duplicate_consequent,
    RuleErrorKind::DuplicateConsequent,
    "R: IF FrontSonar = 1 THEN Move Front AND Move Left"
);
error_case!(
    unsupported_numeric_not_equal,
    RuleErrorKind::Unsupported,
    "R: IF FrontSonar != 0.5 THEN Move Front"
);
error_case!(
    unsupported_box_on_categorical,
    RuleErrorKind::Unsupported,
    "R: IF TargetBearing <= 0.5 THEN Move Front"
);
error_case!(
    unsupported_strict_comparison,
    RuleErrorKind::Unsupported,
    "R: IF FrontSonar < 0.5 THEN Move Front"
);

#[test]
fn duplicate_label() {
    let e = errors(
        "p1.rules",
        "P1R1: IF FrontSonar != 1 THEN Move Front\nP1R1: IF LeftSonar != 1 THEN Move Left\n",
    );
    assert_eq!(e.len(), 1);
    assert_eq!(e.errors()[0].kind(), RuleErrorKind::DuplicateLabel);
    assert_eq!(e.errors()[0].line(), 2);
    insta::assert_snapshot!(e.errors()[0].to_string());
}

#[test]
fn missing_consequent() {
    use tdfalcon::rules::Role;
    let schema = tdfalcon::rules::Schema::builder()
        .numeric("Distance", Role::State)
        .categorical("Turn", Role::Action, &["Left", "Right"])
        .numeric("Speed", Role::Action)
        .build()
        .unwrap();
    let e = parse_rules(
        &schema,
        "robot.rules",
        "R: IF Distance <= 0.2 THEN Turn Left",
    )
    .unwrap_err();
    assert_eq!(e.len(), 1);
    assert_eq!(e.errors()[0].kind(), RuleErrorKind::MissingConsequent);
    insta::assert_snapshot!(e.errors()[0].to_string());
}

#[test]
fn every_error_of_a_file_at_once() {
    let text = "\
# a file with several mistakes
P1R1: IF FrontSonar != 1 AND TargetBearing = Fronts THEN Move Front (REWARD = 1)
P1R2: IF DiagonalRightSonar != 1 AND TargetBearing = DiagonalRight THEN Move DiagonalRight (REWARD = 1)
P1R3: IF RightSonr != 1 AND TargetBearing = Right THEN Move Rigth (REWARD = 1.5)
P1R4  IF RightSonar != 1 AND TargetBearing = DiagonalBackRight THEN Move Right

P1R2: IF\tLeftSonar in [0.9, 0.1] THEN Move Left   # tabs keep the caret aligned
P1R6: IF LeftSonar != 1 AND TargetBearing = DiagonalBackLeft THEN Move Left (REWARD = 1)
";
    let e = errors("p1.rules", text);
    let places: Vec<(usize, usize, RuleErrorKind)> = e
        .errors()
        .iter()
        .map(|e| (e.line(), e.column(), e.kind()))
        .collect();
    assert_eq!(
        places,
        [
            (2, 46, RuleErrorKind::UnknownValue),
            (4, 10, RuleErrorKind::UnknownAttribute),
            (4, 61, RuleErrorKind::UnknownValue),
            (4, 77, RuleErrorKind::RewardOutOfRange),
            (5, 7, RuleErrorKind::Syntax),
            (7, 1, RuleErrorKind::DuplicateLabel),
            (7, 24, RuleErrorKind::OutOfRange),
        ]
    );
    insta::assert_snapshot!(e.to_string());
}

#[test]
fn errors_are_miette_diagnostics() {
    use miette::{Diagnostic, NarratableReportHandler};
    let e = errors(
        "p1.rules",
        "P1R1: IF FrontSonar != 1 AND TargetBearing = front THEN Move Front (REWARD = 1)",
    );
    let first = &e.errors()[0];
    assert!(first.source_code().is_some());
    assert_eq!(first.labels().map(|l| l.count()), Some(1));
    let mut out = String::new();
    NarratableReportHandler::new()
        .render_report(&mut out, first)
        .unwrap();
    insta::assert_snapshot!(out);
    assert_eq!(e.related().map(|r| r.count()), Some(1));
}

#[test]
fn unreadable_file() {
    let err = tdfalcon::rules::read_rules(&minefield_schema(), "/nonexistent/x.rules").unwrap_err();
    assert!(
        err.to_string()
            .starts_with("cannot read /nonexistent/x.rules")
    );
}

error_case!(
    confidence_out_of_range,
    RuleErrorKind::OutOfRange,
    "R: IF FrontSonar = 1 THEN Move Front (REWARD = 0) (CONFIDENCE = 1)"
);
error_case!(
    syntax_annotation_given_twice,
    RuleErrorKind::Syntax,
    "R: IF FrontSonar = 1 THEN Move Front (CONFIDENCE = 0.5) REWARD 0 (CONFIDENCE = 0.6)"
);
