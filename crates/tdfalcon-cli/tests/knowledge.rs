//! The mechanisms that put inserted knowledge to use (docs/knowledge.md): provenance,
//! vigilance adaptation, greedy exploitation, knowledge-based exploration and the action
//! vigilance of per-action evaluation, each checked on hand-built minefield states.

use minefield::{Bearing, Move, encode_state};
use tdfalcon::agent::{
    Choice, ExplorationChoice, Origin, Preset, RuleMatch, Selection, TdFalcon, TdFalconParams,
};
use tdfalcon::rules::parse_rules;

/// A fresh agent of the default preset with `params` changed by `change` and the built-in
/// rule sets `sets` inserted.
fn agent_with(sets: &[&str], change: impl FnOnce(&mut TdFalconParams)) -> TdFalcon {
    let schema = minefield::schema();
    let mut params = TdFalconParams::project_default();
    change(&mut params);
    let mut agent = TdFalcon::new(params, minefield::STATE_WIDTH, Move::COUNT, 3).unwrap();
    let mut rules = Vec::new();
    for name in sets {
        let set = minefield::rule_set(name).unwrap();
        rules.extend(parse_rules(&schema, set.file, set.text).unwrap());
    }
    agent
        .insert_rules(&schema, &rules, &Preset::Default.insert_options())
        .unwrap();
    agent
}

/// Left sonar touching an obstacle, the others clear, target straight ahead.
fn obstacle_left() -> [f32; minefield::STATE_WIDTH] {
    encode_state(&[1.0, 0.1, 0.1, 0.1, 0.1], Bearing::Front)
}

const ALL_FEASIBLE: [bool; Move::COUNT] = [true; Move::COUNT];

#[test]
fn every_node_knows_its_rule_or_that_it_was_learned() {
    let mut agent = agent_with(&["h"], |_| {});
    let first = agent.provenance(0).unwrap();
    match &first.origin {
        Origin::Rules(rules) => {
            assert_eq!(rules[0].label, "P1R1");
            assert_eq!(rules[0].file, "h.rules");
            assert_eq!(rules[0].line, 4);
        }
        Origin::Learned => panic!("node 0 holds rule P1R1"),
    }
    assert_eq!(first.since_trial, Some(0));
    assert!(agent.provenance(agent.node_count()).is_none());
    // A learned node: committed after two finished trials.
    agent.end_trial();
    agent.end_trial();
    let state = encode_state(&[0.2, 0.2, 0.2, 0.2, 0.2], Bearing::Back);
    let learned = agent.learn_value(&state, Move::Front.index(), 0.3).unwrap();
    assert!(learned.committed);
    let p = agent.provenance(learned.node).unwrap();
    assert_eq!(p.origin, Origin::Learned);
    assert_eq!(p.since_trial, Some(2));
    assert_eq!(p.to_string(), "learned (since trial 2)");
    // An agent saved before provenance was recorded loads, with the creation trial unknown.
    let json = serde_json::to_string(&agent).unwrap();
    let start = json.find(",\"node_since\":[").unwrap();
    let end = start + json[start..].find(']').unwrap() + 1;
    let old: TdFalcon =
        serde_json::from_str(&format!("{}{}", &json[..start], &json[end..])).unwrap();
    assert_eq!(old.provenance(0).unwrap().since_trial, None);
    assert!(matches!(
        old.provenance(0).unwrap().origin,
        Origin::Rules(_)
    ));
}

#[test]
fn a_single_condition_rule_decides_only_under_vigilance_adaptation() {
    // WR1: IF LeftSonar = 1 THEN Move Left (REWARD = 1); its match is 1/6 < 0.2. No other
    // W rule holds with the target behind.
    let state = encode_state(&[1.0, 0.1, 0.1, 0.1, 0.1], Bearing::Back);
    let input = agent_with(&["w"], |_| {});
    assert_eq!(input.direct_access(&state).unwrap(), None);
    let adapted = agent_with(&["w"], |p| p.rule_match = RuleMatch::Constrained);
    let node = adapted.direct_access(&state).unwrap().unwrap();
    assert!(adapted.is_rule_node(node));
    let g = adapted
        .greedy_action(&state, &ALL_FEASIBLE)
        .unwrap()
        .unwrap();
    assert_eq!(g.action, Move::Left.index());
    // Where the antecedent does not hold (left sonar clear), the rule does not answer.
    let clear = encode_state(&[0.1, 0.1, 0.1, 0.1, 0.1], Bearing::Back);
    assert_eq!(adapted.direct_access(&clear).unwrap(), None);
}

#[test]
fn greedy_exploitation_follows_a_rule_node_whatever_epsilon() {
    let state = encode_state(&[0.1, 0.1, 0.1, 0.1, 0.1], Bearing::Front); // P1R1 holds
    let count_exploited = |greedy: bool| {
        let mut agent = agent_with(&["p1"], |p| p.greedy_exploitation = greedy);
        agent.set_epsilon(1.0);
        (0..50)
            .filter(|_| {
                let d = agent.act(&state, &ALL_FEASIBLE).unwrap();
                matches!(d.choice, Choice::Exploited { .. }) && d.action == Move::Front.index()
            })
            .count()
    };
    assert_eq!(count_exploited(true), 50);
    assert_eq!(count_exploited(false), 0);
}

#[test]
fn knowledge_based_exploration_avoids_the_predicted_failure() {
    let picks = |choice: ExplorationChoice| {
        let mut agent = agent_with(&["n"], |p| p.exploration_choice = choice);
        agent.set_epsilon(1.0);
        (0..200)
            .map(|_| agent.act(&obstacle_left(), &ALL_FEASIBLE).unwrap().action)
            .collect::<Vec<_>>()
    };
    let agent = agent_with(&["n"], |_| {});
    let predicted = agent.predicted_q(&obstacle_left()).unwrap();
    assert_eq!(predicted[Move::Left.index()], Some(0.0));
    assert_eq!(predicted[Move::Front.index()], None);
    let knowing = picks(ExplorationChoice::KnowledgeBased);
    assert!(!knowing.contains(&Move::Left.index()));
    for a in 1..Move::COUNT {
        assert!(knowing.contains(&a), "action {a} never explored");
    }
    assert!(picks(ExplorationChoice::Uniform).contains(&Move::Left.index()));
    // Same seed, same numbers.
    assert_eq!(knowing, picks(ExplorationChoice::KnowledgeBased));
}

#[test]
fn with_the_action_vigilance_each_action_is_answered_by_a_node_holding_it() {
    let agent = agent_with(&["p1", "n"], |p| {
        p.selection = Selection::PerActionEvaluation;
        p.per_action_action_vigilance = 1.0;
    });
    let values = agent.q_values(&obstacle_left()).unwrap();
    let mut answered = 0;
    for (a, v) in values.iter().enumerate() {
        if let Some((node, _)) = v {
            answered += 1;
            assert_eq!(agent.network().weight(*node, 1, a).unwrap(), 1.0);
        }
    }
    assert!(answered > 0);
}

#[test]
fn favourable_actions_are_explored_with_the_untried_ones() {
    let state = encode_state(&[0.1, 0.1, 0.1, 0.1, 0.1], Bearing::Front); // P1R1: Front, Q 1
    let picks = |favourable: Option<f32>| {
        let mut agent = agent_with(&["p1"], |p| {
            p.exploration_choice = ExplorationChoice::KnowledgeBased;
            p.exploration_favourable_q = favourable;
        });
        agent.set_epsilon(1.0);
        (0..200)
            .map(|_| agent.act(&state, &ALL_FEASIBLE).unwrap().action)
            .collect::<Vec<_>>()
    };
    assert!(picks(Some(0.5)).contains(&Move::Front.index()));
    assert!(!picks(None).contains(&Move::Front.index()));
}
