//! A rule's CONFIDENCE: parsed in either annotation form and order, shown, and read back.

mod rules_support;

use rules_support::minefield_schema;
use tdfalcon::rules::{RuleErrorKind, parse_rules};

#[test]
fn confidence_is_parsed_in_any_order_and_form_and_written_back() {
    let text = "A: IF FrontSonar = 0 THEN Move Front (REWARD = 0.5) (CONFIDENCE = 0.25)\n\
                B: IF FrontSonar = 0 THEN Move Front confidence 0.75 REWARD 1\n\
                C: IF FrontSonar = 0 THEN Move Front (CONFIDENCE 0.5)\n\
                D: IF FrontSonar = 0 THEN Move Front\n";
    let rules = parse_rules(&minefield_schema(), "c.rules", text).unwrap();
    let got: Vec<(f32, Option<f32>)> = rules.iter().map(|r| (r.reward, r.confidence)).collect();
    assert_eq!(
        got,
        [
            (0.5, Some(0.25)),
            (1.0, Some(0.75)),
            (1.0, Some(0.5)),
            (1.0, None)
        ]
    );
    assert_eq!(
        rules[1].to_string(),
        "B: IF FrontSonar = 0 THEN Move Front (REWARD = 1) (CONFIDENCE = 0.75)"
    );
    assert_eq!(
        rules[3].to_string(),
        "D: IF FrontSonar = 0 THEN Move Front (REWARD = 1)"
    );
    // What is written reads back to the same rules.
    let written: String = rules.iter().map(|r| format!("{r}\n")).collect();
    let again = parse_rules(&minefield_schema(), "c.rules", &written).unwrap();
    for (a, b) in rules.iter().zip(&again) {
        assert_eq!((a.reward, a.confidence), (b.reward, b.confidence));
        assert_eq!(a.conditions, b.conditions);
    }
}

#[test]
fn a_confidence_of_zero_one_or_beyond_is_out_of_range_and_named() {
    for bad in ["0", "1", "1.5", "-0.2"] {
        let text = format!("R: IF FrontSonar = 0 THEN Move Front (CONFIDENCE = {bad})");
        let e = parse_rules(&minefield_schema(), "c.rules", &text).unwrap_err();
        let first = &e.errors()[0];
        let message = first.to_string();
        assert_eq!(first.kind(), RuleErrorKind::OutOfRange, "{message}");
        assert!(
            message.contains(&format!("CONFIDENCE {bad} is outside (0, 1)")),
            "{message}"
        );
    }
}
