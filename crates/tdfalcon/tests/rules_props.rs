//! Property tests of the rule language: the round trip insert → extract → translate on
//! random schemas and rule sets, and the parser fuzzed with arbitrary strings, token soups and
//! mutated rules. The case count is proptest's default (256) unless `PROPTEST_CASES` says
//! otherwise; a long campaign is `PROPTEST_CASES=1000000 cargo test --release --test
//! rules_props`.

mod rules_support;

use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::sample::subsequence;
use rules_support::{minefield_schema, network, rule_file};
use tdfalcon::agent::{ACTION, REWARD, STATE};
use tdfalcon::rules::{
    Condition, Consequent, Contradictions, ExtractOptions, InsertOptions, Role, Rule, Schema, Test,
    TranslateOptions, Value, extract_network, insert_rules, parse_rules, render_rules,
};

/// An attribute of a random schema: numeric, or categorical with this many values.
#[derive(Debug, Clone, Copy)]
enum Spec {
    Numeric,
    Categorical(usize),
}

fn spec() -> impl Strategy<Value = Spec> {
    prop_oneof![Just(Spec::Numeric), (1usize..6).prop_map(Spec::Categorical)]
}

fn values(n: usize) -> Vec<String> {
    (0..n).map(|i| format!("V{i}")).collect()
}

fn build_schema(state: &[Spec], action: &[Spec]) -> Schema {
    let mut b = Schema::builder();
    for (specs, role, prefix) in [(state, Role::State, "S"), (action, Role::Action, "A")] {
        for (i, s) in specs.iter().enumerate() {
            let name = format!("{prefix}{i}");
            b = match s {
                Spec::Numeric => b.numeric(&name, role),
                Spec::Categorical(n) => {
                    let v = values(*n);
                    let v: Vec<&str> = v.iter().map(String::as_str).collect();
                    b.categorical(&name, role, &v)
                }
            };
        }
    }
    b.build().expect("generated schemas are valid")
}

/// Numbers in [0, 1]: any f32, short decimals, and the ends.
fn unit() -> impl Strategy<Value = f32> {
    prop_oneof![
        0.0f32..=1.0,
        (0u32..=1000).prop_map(|k| k as f32 / 1000.0),
        Just(0.0f32),
        Just(1.0f32),
        Just(0.5f32),
    ]
}

fn numeric_test() -> impl Strategy<Value = Test> {
    prop_oneof![
        unit().prop_map(|v| Test::Is(Value::Number(v))),
        prop_oneof![Just(0.0f32), Just(1.0f32)].prop_map(|v| Test::IsNot(Value::Number(v))),
        (unit(), unit()).prop_map(|(a, b)| Test::Within {
            low: a.min(b),
            high: a.max(b),
        }),
        unit().prop_map(Test::AtMost),
        unit().prop_map(Test::AtLeast),
    ]
}

fn categorical_test(n: usize) -> impl Strategy<Value = Test> {
    let names = values(n);
    let one = (0..n).prop_map({
        let names = names.clone();
        move |i| Value::Category(names[i].clone())
    });
    prop_oneof![
        one.clone().prop_map(Test::Is),
        one.prop_map(Test::IsNot),
        subsequence(names.clone(), 1..=n).prop_map(Test::OneOf),
    ]
}

fn condition(i: usize, s: Spec) -> BoxedStrategy<Option<Condition>> {
    let test = match s {
        Spec::Numeric => numeric_test().boxed(),
        Spec::Categorical(n) => categorical_test(n).boxed(),
    };
    proptest::option::of(test.prop_map(move |test| Condition {
        attribute: format!("S{i}"),
        test,
    }))
    .boxed()
}

fn consequent(i: usize, s: Spec) -> BoxedStrategy<Consequent> {
    let value = match s {
        Spec::Numeric => unit().prop_map(Value::Number).boxed(),
        Spec::Categorical(n) => (0..n)
            .prop_map(|k| Value::Category(format!("V{k}")))
            .boxed(),
    };
    value
        .prop_map(move |value| Consequent {
            attribute: format!("A{i}"),
            value,
        })
        .boxed()
}

fn rule(state: &[Spec], action: &[Spec]) -> impl Strategy<Value = Rule> + use<> {
    let conditions: Vec<_> = state
        .iter()
        .enumerate()
        .map(|(i, s)| condition(i, *s))
        .collect();
    let consequents: Vec<_> = action
        .iter()
        .enumerate()
        .map(|(i, s)| consequent(i, *s))
        .collect();
    (conditions, consequents, unit()).prop_map(|(conditions, consequents, reward)| {
        Rule::new(
            "R",
            conditions.into_iter().flatten().collect(),
            consequents,
            reward,
        )
    })
}

fn rule_set() -> impl Strategy<Value = (Vec<Spec>, Vec<Spec>, Vec<Rule>, f32)> {
    (
        proptest::collection::vec(spec(), 1..5),
        proptest::collection::vec(spec(), 1..3),
    )
        .prop_flat_map(|(state, action)| {
            let rules = proptest::collection::vec(rule(&state, &action), 1..12);
            let margin = prop_oneof![Just(1.0f32), Just(0.5f32), 0.0f32..=1.0];
            (Just(state), Just(action), rules, margin)
        })
}

/// The bit patterns of a vector: "the same weights" means bit for bit.
fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

proptest! {
    /// Insert random rules into an empty network, extract every node, write the rules out,
    /// parse them again and translate: the weights are the nodes' weights, bit for bit.
    #[test]
    fn insert_extract_translate_round_trip((state, action, rules, margin) in rule_set()) {
        let schema = build_schema(&state, &action);
        // Rules print and parse back to the same vectors.
        let text: String = rules
            .iter()
            .enumerate()
            .map(|(i, r)| format!("{}\n", r.to_string().replacen("R:", &format!("R{i}:"), 1)))
            .collect();
        let parsed = parse_rules(&schema, "random.rules", &text)
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        for (a, b) in parsed.iter().zip(&rules) {
            prop_assert_eq!(a.translate(&schema), b.translate(&schema));
        }
        let mut net = network(&schema);
        let options = InsertOptions {
            contradictions: Contradictions::LaterWins,
            translation: TranslateOptions { not_equal_margin: margin },
        };
        insert_rules(&mut net, &schema, &parsed, &options)
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        let extracted = extract_network(&net, &schema, &ExtractOptions::exact())
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(extracted.len(), net.node_count());
        for e in &extracted {
            prop_assert!(e.exact, "{}: {:?}", e.rule, e.notes);
        }
        let back = parse_rules(&schema, "extracted.rules", &render_rules(&extracted))
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(back.len(), net.node_count());
        for (j, r) in back.iter().enumerate() {
            let t = r.translate(&schema).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let weights = |k| net.weights(j, k).map(|w| bits(&w)).unwrap_or_default();
            prop_assert_eq!(bits(&t.state), weights(STATE), "node {} state: {}", j, r);
            prop_assert_eq!(bits(&t.action), weights(ACTION), "node {} action: {}", j, r);
            prop_assert_eq!(bits(&t.reward), weights(REWARD), "node {} reward: {}", j, r);
        }
    }
}

/// What every parse must satisfy, whatever the input: no panic (checked by reaching here),
/// bounded time, errors pointing into the text, and accepted rules that translate and print
/// back to the same vectors.
fn check_parse(text: &str) -> Result<(), TestCaseError> {
    let schema = minefield_schema();
    let start = Instant::now();
    let result = parse_rules(&schema, "fuzz.rules", text);
    prop_assert!(start.elapsed() < Duration::from_secs(5), "slow parse");
    let lines = text.split('\n').count();
    match result {
        Ok(rules) => {
            for r in &rules {
                prop_assert!(r.line >= 1 && r.line <= lines);
                let t = r.translate(&schema).map_err(|e| {
                    TestCaseError::fail(format!("accepted rule does not translate: {e}"))
                })?;
                let again = parse_rules(&schema, "again", &r.to_string()).map_err(|e| {
                    TestCaseError::fail(format!("printed rule does not parse: {e}"))
                })?;
                prop_assert_eq!(again.len(), 1);
                prop_assert_eq!(again[0].translate(&schema), Ok(t));
            }
        }
        Err(errors) => {
            prop_assert!(!errors.is_empty());
            for e in errors.errors() {
                prop_assert!(e.line() >= 1 && e.line() <= lines);
                prop_assert!(e.column() >= 1);
                let span = e.span();
                prop_assert!(span.offset() + span.len() <= text.len());
                prop_assert!(!e.to_string().is_empty());
            }
            prop_assert!(!errors.to_string().is_empty());
        }
    }
    Ok(())
}

const TOKENS: &[&str] = &[
    "IF",
    "if",
    "THEN",
    "then",
    "AND",
    "and",
    "REWARD",
    "reward",
    "TRUE",
    "in",
    "IN",
    "=",
    "==",
    "!=",
    "≠",
    "<>",
    "<=",
    ">=",
    "≤",
    "≥",
    "<",
    ">",
    "[",
    "]",
    "{",
    "}",
    "(",
    ")",
    ",",
    ":",
    "#",
    "P1R1",
    "NR3",
    "LeftSonar",
    "DiagonalLeftSonar",
    "FrontSonar",
    "DiagonalRightSonar",
    "RightSonar",
    "TargetBearing",
    "Move",
    "Front",
    "DiagonalRight",
    "Right",
    "DiagonalBackRight",
    "Back",
    "DiagonalBackLeft",
    "Left",
    "DiagonalLeft",
    "Diagonal",
    "front",
    "0",
    "1",
    "0.5",
    "1.5",
    "-0.5",
    ".25",
    "1.",
    "+1",
    "007",
    "1e5",
    "99999999999999999999999999999999999999999",
    "0.000000000000000000000000000000000000000000001",
    "é",
    "∞",
    "\u{0}",
    "\r",
    "\t",
    "-",
    "+",
    ".",
    "_",
    "x_1",
];

fn token_soup() -> impl Strategy<Value = String> {
    let token = proptest::sample::select(TOKENS);
    let sep = proptest::sample::select(&[" ", " ", " ", "", "\t", "\n", "  "][..]);
    proptest::collection::vec((token, sep), 0..40)
        .prop_map(|parts| parts.into_iter().flat_map(|(t, s)| [t, s]).collect())
}

fn paper_lines() -> Vec<String> {
    ["n.rules", "p1.rules", "p2.rules"]
        .iter()
        .flat_map(|f| rule_file(f).lines().map(String::from).collect::<Vec<_>>())
        .filter(|l| !l.starts_with('#'))
        .collect()
}

/// A paper rule with a few random edits: deletions, insertions of tokens or characters.
fn mutated_rule() -> impl Strategy<Value = String> {
    let lines = paper_lines();
    let edit = (
        0usize..3,
        any::<prop::sample::Index>(),
        0usize..6,
        proptest::sample::select(TOKENS),
        any::<char>(),
    );
    (
        proptest::sample::select(lines),
        proptest::collection::vec(edit, 1..5),
    )
        .prop_map(|(line, edits)| {
            let mut chars: Vec<char> = line.chars().collect();
            for (kind, at, len, token, c) in edits {
                let i = at.index(chars.len() + 1);
                match kind {
                    0 => {
                        let end = (i + len).min(chars.len());
                        chars.drain(i.min(end)..end);
                    }
                    1 => {
                        for (k, t) in token.chars().enumerate() {
                            chars.insert(i + k, t);
                        }
                    }
                    _ => chars.insert(i, c),
                }
            }
            chars.into_iter().collect()
        })
}

proptest! {
    /// Arbitrary strings (any characters).
    #[test]
    fn parser_survives_arbitrary_strings(text in any::<String>()) {
        check_parse(&text)?;
    }

    /// Strings built from the language's own tokens.
    #[test]
    fn parser_survives_token_soup(text in token_soup()) {
        check_parse(&text)?;
    }

    /// The paper's rules with random edits, several per file.
    #[test]
    fn parser_survives_mutated_rules(lines in proptest::collection::vec(mutated_rule(), 1..6)) {
        check_parse(&lines.join("\n"))?;
    }
}
