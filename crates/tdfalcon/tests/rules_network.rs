//! Rule insertion (docs/concepts/rules.md §3.4), extraction (3.5) and the refinement report, on the paper's
//! rule sets.

mod rules_support;

use rules_support::{agent, load, minefield_schema, network, rules};
use tdfalcon::agent::{ACTION, REWARD, STATE, TdFalcon};
use tdfalcon::art::FusionArt;
use tdfalcon::rules::{
    Contradictions, ExtractOptions, InsertError, InsertOptions, Role, Schema, Verdict,
    VerdictThresholds, extract_network, insert_rules, parse_rules, render_refinement, render_rules,
};

const LATER_WINS: InsertOptions = InsertOptions {
    contradictions: Contradictions::LaterWins,
    translation: tdfalcon::rules::TranslateOptions {
        not_equal_margin: 1.0,
    },
};

fn all_weights(net: &FusionArt) -> Vec<[Vec<f32>; 3]> {
    (0..net.node_count())
        .map(|j| {
            [STATE, ACTION, REWARD].map(|k| net.weights(j, k).expect("node and channel exist"))
        })
        .collect()
}

#[test]
fn p1_gives_8_nodes_p1_and_n_13_p1_twice_8() {
    let schema = minefield_schema();
    let mut a = agent();
    let report = a
        .insert_rules(&schema, &load("p1.rules"), &InsertOptions::default())
        .unwrap();
    assert_eq!(a.node_count(), 8);
    assert_eq!(report.committed, 8);
    assert_eq!(
        report.inserted.iter().map(|r| r.node).collect::<Vec<_>>(),
        (0..8).collect::<Vec<_>>()
    );

    let mut twice = a.clone();
    let report = twice
        .insert_rules(&schema, &load("p1.rules"), &InsertOptions::default())
        .unwrap();
    assert_eq!(twice.node_count(), 8, "identical rules share their nodes");
    assert_eq!(report.committed, 0);
    assert_eq!(all_weights(twice.network()), all_weights(a.network()));
    assert_eq!(twice.rule_base().len(), 16);
    assert_eq!(twice.rule_base().rules_of(0).count(), 2);

    a.insert_rules(&schema, &load("n.rules"), &InsertOptions::default())
        .unwrap();
    assert_eq!(a.node_count(), 13);

    let mut p1p2 = agent();
    p1p2.insert_rules(&schema, &load("p1.rules"), &InsertOptions::default())
        .unwrap();
    p1p2.insert_rules(&schema, &load("p2.rules"), &InsertOptions::default())
        .unwrap();
    assert_eq!(p1p2.node_count(), 16);
}

#[test]
fn inserted_nodes_hold_the_translated_rules() {
    let schema = minefield_schema();
    let mut net = network(&schema);
    let p1 = load("p1.rules");
    insert_rules(&mut net, &schema, &p1, &InsertOptions::default()).unwrap();
    for (j, rule) in p1.iter().enumerate() {
        let t = rule.translate(&schema).unwrap();
        assert_eq!(net.weights(j, STATE).unwrap(), t.state, "{}", rule.label);
        assert_eq!(net.weights(j, ACTION).unwrap(), t.action);
        assert_eq!(net.weights(j, REWARD).unwrap(), t.reward);
    }
}

const CONTRADICTION: &str = "\
# NR3 with another value
C1: IF FrontSonar = 1 THEN Move Front (REWARD = 0)
C2: IF FrontSonar = 1 THEN Move Front (REWARD = 0.8)
";

#[test]
fn a_contradiction_is_refused_naming_both_rules() {
    let schema = minefield_schema();
    let mut a = agent();
    a.insert_rules(&schema, &load("p1.rules"), &InsertOptions::default())
        .unwrap();
    let before = all_weights(a.network());
    let set = parse_rules(&schema, "contra.rules", CONTRADICTION).unwrap();
    let err = a
        .insert_rules(&schema, &set, &InsertOptions::default())
        .unwrap_err();
    let InsertError::Contradictions(list) = &err else {
        panic!("{err}");
    };
    assert_eq!(list.len(), 1);
    assert_eq!(list[0].rule.label, "C2");
    assert_eq!(list[0].rule.line, 3);
    let earlier = list[0]
        .earlier
        .as_ref()
        .map(|(r, _)| (r.label.as_str(), r.line));
    assert_eq!(earlier, Some(("C1", 2)));
    insta::assert_snapshot!(err.to_string(), @r"
    1 contradiction (rules with the same antecedent and consequent but different rewards); nothing was inserted:
      rule `C2` (contra.rules:3) contradicts rule `C1` (contra.rules:2): same antecedent and consequent, REWARD 0.8 against 0 (node N9)
    ");
    // Atomic: C1 alone would have been fine, but nothing was inserted.
    assert_eq!(a.node_count(), 8);
    assert_eq!(all_weights(a.network()), before);
    assert_eq!(a.rule_base().len(), 8);
}

#[test]
fn later_wins_accepts_a_contradiction() {
    let schema = minefield_schema();
    let mut a = agent();
    let set = parse_rules(&schema, "contra.rules", CONTRADICTION).unwrap();
    let report = a.insert_rules(&schema, &set, &LATER_WINS).unwrap();
    assert_eq!(a.node_count(), 1);
    assert_eq!(report.superseded.len(), 1);
    assert_eq!(a.network().weights(0, REWARD).unwrap(), [0.8, 1.0 - 0.8]);
    let entries = a.rule_base().entries();
    assert_eq!(
        entries[0].superseded_by.as_ref().map(|r| r.label.as_str()),
        Some("C2")
    );
    assert_eq!(entries[1].superseded_by, None);
}

#[test]
fn contradictions_with_earlier_files_name_the_earlier_file() {
    let schema = minefield_schema();
    let mut a = agent();
    a.insert_rules(&schema, &load("n.rules"), &InsertOptions::default())
        .unwrap();
    let set = parse_rules(
        &schema,
        "mine.rules",
        "IF FrontSonar = 1 THEN Move Front (REWARD = 0.2)\nIF LeftSonar = 1 THEN Move Left (REWARD = 0.1)\n",
    )
    .unwrap();
    let err = a
        .insert_rules(&schema, &set, &InsertOptions::default())
        .unwrap_err();
    insta::assert_snapshot!(err.to_string(), @r"
    2 contradictions (rules with the same antecedent and consequent but different rewards); nothing was inserted:
      rule `line 1` (mine.rules:1) contradicts rule `NR3` (n.rules:5): same antecedent and consequent, REWARD 0.2 against 0 (node N3)
      rule `line 2` (mine.rules:2) contradicts rule `NR1` (n.rules:3): same antecedent and consequent, REWARD 0.1 against 0 (node N1)
    ");
}

#[test]
fn contradictions_are_found_even_when_the_search_meets_another_node_first() {
    // The node with another action ties with the contradicted node on the choice function
    // (0 + 1/(1 + α) either way) and comes first: the search alone would stop there with a
    // perfect mismatch on the action channel.
    let schema = minefield_schema();
    let mut net = network(&schema);
    let set = rules(
        "A: IF FrontSonar = 1 THEN Move Left (REWARD = 1)\n\
         B: IF FrontSonar = 1 THEN Move Front (REWARD = 0)\n\
         C: IF FrontSonar = 1 THEN Move Front (REWARD = 1)\n",
    );
    let err = insert_rules(&mut net, &schema, &set, &InsertOptions::default()).unwrap_err();
    assert!(
        err.to_string()
            .contains("rule `C` (test.rules:3) contradicts rule `B`"),
        "{err}"
    );
    assert_eq!(net.node_count(), 0);
}

#[test]
fn contradicting_a_node_without_record() {
    let schema = minefield_schema();
    let mut net = network(&schema);
    insert_rules(
        &mut net,
        &schema,
        &load("n.rules"),
        &InsertOptions::default(),
    )
    .unwrap();
    // No record of N is passed: the node itself is found.
    let set = rules("X: IF FrontSonar = 1 THEN Move Front (REWARD = 0.5)");
    let err = insert_rules(&mut net, &schema, &set, &InsertOptions::default()).unwrap_err();
    insta::assert_snapshot!(err.to_string(), @r"
    1 contradiction (rules with the same antecedent and consequent but different rewards); nothing was inserted:
      rule `X` (test.rules:1) contradicts node N3: same antecedent and consequent, REWARD 0.5 against the node's 0 (the node holds no rule with that value: it was learned)
    ");
    insert_rules(&mut net, &schema, &set, &LATER_WINS).unwrap();
    assert_eq!(net.node_count(), 5);
    assert_eq!(net.weights(2, REWARD).unwrap(), [0.5, 0.5]);
}

#[test]
fn another_action_in_the_same_situation_is_a_new_node() {
    let schema = minefield_schema();
    let mut a = agent();
    a.insert_rules(&schema, &load("n.rules"), &InsertOptions::default())
        .unwrap();
    // Same antecedent as NR3, another action: not a contradiction (docs/concepts/rules.md §3.4).
    let set = rules("IF FrontSonar = 1 THEN Move Left (REWARD = 0.7)");
    let report = a
        .insert_rules(&schema, &set, &InsertOptions::default())
        .unwrap();
    assert_eq!(report.inserted[0].node, 5);
    assert!(report.inserted[0].committed);
    assert_eq!(a.node_count(), 6);
}

#[test]
fn a_general_rule_absorbs_a_specific_one_and_not_the_reverse() {
    let schema = minefield_schema();
    let specific =
        rules("S: IF FrontSonar = 1 AND TargetBearing = Front THEN Move Front (REWARD = 0)");
    let general = rules("G: IF FrontSonar = 1 THEN Move Front (REWARD = 0)");

    let mut net = network(&schema);
    insert_rules(&mut net, &schema, &specific, &InsertOptions::default()).unwrap();
    let report = insert_rules(&mut net, &schema, &general, &InsertOptions::default()).unwrap();
    assert_eq!(
        net.node_count(),
        1,
        "the general rule joins the specific rule's node"
    );
    assert!(!report.inserted[0].committed);
    let g = general[0].translate(&schema).unwrap();
    assert_eq!(net.weights(0, STATE).unwrap(), g.state);

    let mut net = network(&schema);
    insert_rules(&mut net, &schema, &general, &InsertOptions::default()).unwrap();
    insert_rules(&mut net, &schema, &specific, &InsertOptions::default()).unwrap();
    assert_eq!(
        net.node_count(),
        2,
        "a more specific rule gets its own node"
    );

    // A general rule with another value than a specific one is not a contradiction.
    let mut net = network(&schema);
    insert_rules(&mut net, &schema, &specific, &InsertOptions::default()).unwrap();
    let other = rules("G: IF FrontSonar = 1 THEN Move Front (REWARD = 0.3)");
    insert_rules(&mut net, &schema, &other, &InsertOptions::default()).unwrap();
    assert_eq!(net.node_count(), 2);
}

#[test]
fn later_wins_keeps_absorbed_specific_rules_in_their_own_nodes() {
    let schema = minefield_schema();
    let mut a = agent();
    let set = rules(
        "S: IF FrontSonar = 1 AND TargetBearing = Front THEN Move Front (REWARD = 0)\n\
         G: IF FrontSonar = 1 THEN Move Front (REWARD = 0)\n\
         H: IF FrontSonar = 1 THEN Move Front (REWARD = 0.6)\n",
    );
    a.insert_rules(&schema, &set, &LATER_WINS).unwrap();
    // G replaced by H in node 0; S, which G had absorbed, still says 0 in a node of its own.
    assert_eq!(a.node_count(), 2);
    assert_eq!(a.network().weights(0, REWARD).unwrap(), [0.6, 1.0 - 0.6]);
    let entries = a.rule_base().entries();
    assert_eq!(entries[0].node, 1);
    assert_eq!(a.network().weights(1, REWARD).unwrap(), [0.0, 1.0]);
    assert!(entries[1].superseded_by.is_some());
}

#[test]
fn rules_can_be_inserted_during_learning() {
    let schema = minefield_schema();
    let mut a = agent();
    let mut state = vec![0.0; 18];
    for (k, v) in [0.5f32, 1.0, 0.25, 0.5, 0.2].iter().enumerate() {
        state[2 * k] = *v;
        state[2 * k + 1] = 1.0 - v;
    }
    state[10] = 1.0;
    a.learn_value(&state, 2, 0.3).unwrap();
    a.learn_value(&state, 0, 0.6).unwrap();
    let learned = a.node_count();
    assert!(learned >= 1);
    a.insert_rules(&schema, &load("p1.rules"), &InsertOptions::default())
        .unwrap();
    assert_eq!(a.node_count(), learned + 8);
    a.learn_value(&state, 2, 0.9).unwrap();
    assert!(a.node_count() >= learned + 8);
}

#[test]
fn a_schema_that_does_not_fit_is_refused() {
    let schema = Schema::builder()
        .numeric("X", Role::State)
        .categorical("Move", Role::Action, &["A", "B"])
        .build()
        .unwrap();
    let set = parse_rules(&schema, "x", "IF X = 1 THEN Move A").unwrap();
    let mut a = agent();
    let err = a
        .insert_rules(&schema, &set, &InsertOptions::default())
        .unwrap_err();
    assert!(matches!(err, InsertError::Schema(_)), "{err}");
    assert!(extract_network(a.network(), &schema, &ExtractOptions::exact()).is_err());
}

#[test]
fn extraction_gives_the_rules_back() {
    let schema = minefield_schema();
    let mut a = agent();
    a.insert_rules(&schema, &load("p1.rules"), &InsertOptions::default())
        .unwrap();
    a.insert_rules(&schema, &load("n.rules"), &InsertOptions::default())
        .unwrap();
    a.insert_rules(
        &schema,
        &rules("IF FrontSonar in [0.2, 0.7] AND LeftSonar <= 0.3 AND RightSonar >= 0.1 AND TargetBearing in {Front, Back} THEN Move Front (REWARD = 0.35)\nIF TargetBearing != Back THEN Move Left (REWARD = 0.123456)"),
        &InsertOptions::default(),
    )
    .unwrap();
    let extracted = a.extract_rules(&schema, &ExtractOptions::exact()).unwrap();
    assert!(extracted.iter().all(|r| r.exact && r.notes.is_empty()));
    let text = render_rules(&extracted);
    insta::assert_snapshot!(text);
    // Round trip on the weights.
    let again = parse_rules(&schema, "extracted.rules", &text).unwrap();
    assert_eq!(again.len(), a.node_count());
    for (j, rule) in again.iter().enumerate() {
        let t = rule.translate(&schema).unwrap();
        assert_eq!(t.state, a.network().weights(j, STATE).unwrap());
        assert_eq!(t.action, a.network().weights(j, ACTION).unwrap());
        assert_eq!(t.reward[..], a.network().weights(j, REWARD).unwrap()[..]);
    }
}

#[test]
fn extraction_of_learned_and_odd_nodes() {
    let schema = minefield_schema();
    let mut net = network(&schema);
    let mut state = vec![0.0; 18];
    // A box from learning, fractional bearing weights (slow learning), a non-one-hot action
    // and reward weights that are not complement coded.
    state[..10].copy_from_slice(&[0.1, 0.3, 0.0, 0.0, 0.5, 0.5, 0.7, 0.0, 0.0, 0.2]);
    state[10] = 0.4;
    state[11] = 0.9;
    net.commit(&[
        Some(&state),
        Some(&[0.0, 0.3, 0.6, 0.0, 0.0]),
        Some(&[0.25, 0.5]),
    ])
    .unwrap();
    let extracted = extract_network(&net, &schema, &ExtractOptions::exact()).unwrap();
    assert!(!extracted[0].exact);
    insta::assert_snapshot!(render_rules(&extracted));
    // The inexact rule still parses.
    parse_rules(&schema, "odd.rules", &render_rules(&extracted)).unwrap();

    // Rounding on request: shorter numbers, no longer exact.
    let mut net = network(&schema);
    let set = rules("IF FrontSonar = 0.123456 THEN Move Front (REWARD = 0.987654)");
    insert_rules(&mut net, &schema, &set, &InsertOptions::default()).unwrap();
    let exact = extract_network(&net, &schema, &ExtractOptions::exact()).unwrap();
    assert_eq!(
        exact[0].rule.to_string(),
        "N1: IF FrontSonar = 0.123456 THEN Move Front (REWARD = 0.987654)"
    );
    let options = ExtractOptions {
        all_digits: false,
        ..ExtractOptions::exact()
    };
    let rounded = extract_network(&net, &schema, &options).unwrap();
    assert_eq!(
        rounded[0].rule.to_string(),
        "N1: IF FrontSonar = 0.123 THEN Move Front (REWARD = 0.988)"
    );
    assert!(!rounded[0].exact);
    // The readable form (the default): 2 decimals.
    let readable = extract_network(&net, &schema, &ExtractOptions::default()).unwrap();
    assert_eq!(
        readable[0].rule.to_string(),
        "N1: IF FrontSonar = 0.12 THEN Move Front (REWARD = 0.99)"
    );
    assert!(readable[0].notes.is_empty());
}

#[test]
fn the_refinement_report() {
    let schema = minefield_schema();
    let mut a: TdFalcon = agent();
    a.insert_rules(&schema, &load("p1.rules"), &InsertOptions::default())
        .unwrap();
    a.insert_rules(&schema, &load("n.rules"), &InsertOptions::default())
        .unwrap();
    // What learning might have done: P1R2 weakened, P1R3 overruled, NR1 strengthened a bit,
    // NR2 overruled, P1R5 now recommends another action.
    let net = a.network_mut();
    net.overwrite(1, REWARD, &[0.7, 0.0]).unwrap();
    net.overwrite(2, REWARD, &[0.2, 0.0]).unwrap();
    net.overwrite(8, REWARD, &[0.15, 0.6]).unwrap();
    net.overwrite(9, REWARD, &[0.8, 0.0]).unwrap();
    net.overwrite(4, ACTION, &[0.0, 0.0, 0.0, 1.0, 0.0])
        .unwrap();
    // Exploit a few times with the target in front: P1R1's node decides.
    a.set_epsilon(0.0);
    let mut state = vec![0.0; 18];
    for k in 0..5 {
        state[2 * k] = 0.5;
        state[2 * k + 1] = 0.5;
    }
    state[10] = 1.0;
    for _ in 0..3 {
        a.act(&state, &[true; 5]).unwrap();
    }
    let rows = a.refinement_report(&VerdictThresholds::default()).unwrap();
    assert_eq!(rows.len(), 13);
    let verdicts: Vec<(&str, Verdict)> = rows
        .iter()
        .map(|r| (r.rule.label.as_str(), r.verdict))
        .collect();
    assert_eq!(verdicts[0], ("P1R1", Verdict::Kept));
    assert_eq!(verdicts[1], ("P1R2", Verdict::Weakened));
    assert_eq!(verdicts[2], ("P1R3", Verdict::Overruled));
    assert_eq!(verdicts[4], ("P1R5", Verdict::Overruled));
    assert_eq!(verdicts[8], ("NR1", Verdict::Strengthened));
    assert_eq!(verdicts[9], ("NR2", Verdict::Overruled));
    assert!(rows[4].action_changed);
    assert_eq!(rows[0].selections, 3);
    insta::assert_snapshot!(render_refinement(&rows));
}

#[test]
fn verdict_thresholds() {
    let t = VerdictThresholds::default();
    assert_eq!(t.verdict(1.0, 0.95), Verdict::Kept);
    assert_eq!(t.verdict(1.0, 0.85), Verdict::Weakened);
    assert_eq!(t.verdict(1.0, 0.5), Verdict::Overruled);
    assert_eq!(t.verdict(0.0, 0.2), Verdict::Strengthened);
    assert_eq!(t.verdict(0.0, 0.1), Verdict::Kept);
}

#[test]
fn the_rule_base_survives_serialization() {
    let schema = minefield_schema();
    let mut a = agent();
    a.insert_rules(&schema, &load("p1.rules"), &InsertOptions::default())
        .unwrap();
    let json = serde_json::to_string(&a).unwrap();
    let back: TdFalcon = serde_json::from_str(&json).unwrap();
    assert_eq!(back.rule_base(), a.rule_base());
}

#[test]
fn exceptions_are_learned_nodes_inside_a_rules_box_that_choose_another_action() {
    let schema = minefield_schema();
    let mut a: TdFalcon = agent();
    let rule = parse_rules(
        &schema,
        "e.rules",
        "R: IF FrontSonar <= 0.5 THEN Move Front",
    )
    .unwrap();
    a.insert_rules(&schema, &rule, &InsertOptions::default())
        .unwrap();
    // The rule's box: FrontSonar (elements 4, 5) coded (0, 1 − 0.5); everything else free.
    // Learned nodes at single points (complement-coded states, bearing Front):
    let point = |front: f32| {
        let mut s = vec![0.0; 18];
        for k in 0..5 {
            s[2 * k] = 0.5;
            s[2 * k + 1] = 0.5;
        }
        s[4] = front;
        s[5] = 1.0 - front;
        s[10] = 1.0;
        s
    };
    let left = [1.0, 0.0, 0.0, 0.0, 0.0];
    let front = [0.0, 0.0, 1.0, 0.0, 0.0];
    let net = a.network_mut();
    // Inside (0.3 ≥ 0 and 0.7 ≥ 0.5) choosing Left: an exception.
    let inside_left = net
        .commit(&[Some(&point(0.3)), Some(&left), Some(&[0.8, 0.2])])
        .unwrap();
    // Inside choosing the rule's own action: a refinement, not an exception.
    net.commit(&[Some(&point(0.2)), Some(&front), Some(&[0.9, 0.1])])
        .unwrap();
    // Outside (1 − 0.8 = 0.2 < 0.5) choosing Left: not the rule's business.
    net.commit(&[Some(&point(0.8)), Some(&left), Some(&[0.8, 0.2])])
        .unwrap();
    let rows = a.refinement_report(&VerdictThresholds::default()).unwrap();
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].exceptions, vec![inside_left]);
    assert_eq!(inside_left, 1);
    assert!(
        render_refinement(&rows)
            .lines()
            .nth(1)
            .unwrap()
            .ends_with("N2")
    );
}
