//! The mechanisms that put inserted knowledge to use (docs/results/knowledge.md): provenance,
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
    let adapted = agent_with(&["w"], |p| p.knowledge.rule_match = RuleMatch::Constrained);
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
        let mut agent = agent_with(&["p1"], |p| p.exploration.greedy_exploitation = greedy);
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
        let mut agent = agent_with(&["n"], |p| p.exploration.choice = choice);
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
        p.selection.mode = Selection::PerActionEvaluation;
        p.selection.per_action_action_vigilance = 1.0;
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
            p.exploration.choice = ExplorationChoice::KnowledgeBased;
            p.exploration.favourable_q = favourable;
        });
        agent.set_epsilon(1.0);
        (0..200)
            .map(|_| agent.act(&state, &ALL_FEASIBLE).unwrap().action)
            .collect::<Vec<_>>()
    };
    assert!(picks(Some(0.5)).contains(&Move::Front.index()));
    assert!(!picks(None).contains(&Move::Front.index()));
}

/// Rule refinement and the rule choice bonus (docs/results/gymnasium.md, "Keeping the rules"): a
/// CartPole-like task of four attributes in [0, 1] and two actions, a rule on two of them, and
/// the fine state vigilance of the continuous Gymnasium tasks (0.85), above the rule's match
/// `|S ∧ w| / |S|` = 1/4 wherever it holds.
mod keeping_rules {
    use tdfalcon::agent::{AgentParamError, REWARD, RuleMatch, STATE, TdFalcon, TdFalconParams};
    use tdfalcon::rules::{InsertOptions, Role, Schema, parse_rules};

    const RIGHT: usize = 1;
    const LEFT: usize = 0;
    const ALL: [bool; 2] = [true, true];

    fn pole(change: impl FnOnce(&mut TdFalconParams)) -> TdFalcon {
        let schema = Schema::builder()
            .numeric("A", Role::State)
            .numeric("B", Role::State)
            .numeric("C", Role::State)
            .numeric("D", Role::State)
            .categorical("Push", Role::Action, &["Left", "Right"])
            .build()
            .unwrap();
        let mut params = TdFalconParams::project_default();
        params.state.vigilance = 0.85;
        params.performance.state_vigilance = Some(0.0);
        change(&mut params);
        let mut agent = TdFalcon::new(params, schema.state_width(), 2, 7).unwrap();
        let rules = parse_rules(
            &schema,
            "pole.rules",
            "IF C >= 0.5 AND D >= 0.5 THEN Push Right\n",
        )
        .unwrap();
        agent
            .insert_rules(&schema, &rules, &InsertOptions::default())
            .unwrap();
        agent
    }

    /// Complement-coded `(a, b, c, d)`.
    fn state(x: [f32; 4]) -> Vec<f32> {
        x.iter().flat_map(|&v| [v, 1.0 - v]).collect()
    }

    #[test]
    fn a_rule_leaving_attributes_open_learns_only_when_refined() {
        let inside = state([0.3, 0.6, 0.7, 0.8]);
        // The paper's match: the rule fails the state vigilance, a learned node is committed
        // beside it and the rule never changes.
        let mut plain = pole(|_| {});
        let learned = plain.learn_value(&inside, RIGHT, 0.9).unwrap();
        assert!(learned.committed);
        assert!(!plain.is_rule_node(learned.node));
        assert_eq!(plain.node_q(0).unwrap(), 1.0);
        // Refined: the rule node itself learns the value (fuzzy-AND reward learning: its Q
        // falls to 0.9), no node is committed, and its box is the one inserted.
        let mut refined = pole(|p| p.knowledge.rule_learning_match = RuleMatch::Constrained);
        let box_before = refined.network().weights(0, STATE).unwrap();
        let learned = refined.learn_value(&inside, RIGHT, 0.9).unwrap();
        assert_eq!((learned.node, learned.committed), (0, false));
        assert_eq!(refined.node_count(), 1);
        assert!((refined.node_q(0).unwrap() - 0.9).abs() < 1e-6);
        assert_eq!(refined.network().weights(0, STATE).unwrap(), box_before);
        // The other action, or a value the reward vigilance (0.7) refuses, is not the rule's.
        for (action, q) in [(LEFT, 0.9), (RIGHT, 0.1)] {
            let learned = refined.learn_value(&inside, action, q).unwrap();
            assert!(learned.committed, "action {action}, Q {q}");
        }
        // Outside its box the rule does not learn.
        let outside = state([0.3, 0.6, 0.2, 0.8]);
        assert!(refined.learn_value(&outside, RIGHT, 0.9).unwrap().committed);
    }

    #[test]
    fn a_rule_state_learning_rate_of_zero_keeps_the_rules_box() {
        // With a coverage below 1 the rule also learns from states partly outside its box,
        // which fuzzy-AND learning (β = 0.5) widens towards them; at rate 0 it stays.
        let partly = state([0.3, 0.6, 0.45, 0.8]);
        let refine = |rate: Option<f32>| {
            let mut agent = pole(|p| {
                p.knowledge.rule_learning_match = RuleMatch::Constrained;
                p.knowledge.rule_coverage = 0.9;
                p.knowledge.rule_state_learning_rate = rate;
            });
            let before = agent.network().weights(0, STATE).unwrap();
            let learned = agent.learn_value(&partly, RIGHT, 0.95).unwrap();
            assert_eq!((learned.node, learned.committed), (0, false));
            (before, agent.network().weights(0, STATE).unwrap())
        };
        let (before, kept) = refine(Some(0.0));
        assert_eq!(kept, before);
        let (before, widened) = refine(None);
        // C's lower bound 0.5 moves half-way to 0.45 (β = 0.5).
        assert!((widened[4] - 0.475).abs() < 1e-6, "{widened:?}");
        assert_eq!(widened[5], before[5]);
    }

    #[test]
    fn the_rule_choice_bonus_lets_an_answering_rule_decide_over_a_learned_node() {
        let s = state([0.3, 0.6, 0.7, 0.8]);
        let decide = |bonus: f32, rule_q: f32| {
            let mut agent = pole(|p| p.knowledge.rule_choice_bonus = bonus);
            agent
                .network_mut()
                .overwrite(0, REWARD, &[rule_q, 1.0 - rule_q])
                .unwrap();
            // A learned node at this very state holding the other action, Q = 1: its point
            // template beats the rule's open box in the choice function.
            let learned = agent.learn_value(&s, LEFT, 1.0).unwrap();
            assert!(learned.committed);
            let g = agent.greedy_action(&s, &ALL).unwrap().unwrap();
            (agent.is_rule_node(g.node), g.action)
        };
        assert_eq!(decide(0.0, 1.0), (false, LEFT));
        assert_eq!(decide(1.0, 1.0), (true, RIGHT));
        // A rule whose Q fell below the reward performance vigilance (0.5) does not answer,
        // bonus or not.
        assert_eq!(decide(1.0, 0.3), (false, LEFT));
        // max Q(s') reads the same decision: the rule's Q.
        let agent = {
            let mut agent = pole(|p| p.knowledge.rule_choice_bonus = 1.0);
            agent
                .network_mut()
                .overwrite(0, REWARD, &[0.8, 0.2])
                .unwrap();
            agent.learn_value(&s, LEFT, 1.0).unwrap();
            agent
        };
        assert!((agent.max_q(&s, &ALL).unwrap() - 0.8).abs() < 1e-6);
    }

    #[test]
    fn the_rule_options_are_checked() {
        let mut p = TdFalconParams::project_default();
        p.knowledge.rule_choice_bonus = -0.1;
        assert!(matches!(
            p.check(),
            Err(AgentParamError::NotNonNegative {
                name: "knowledge.rule_choice_bonus",
                ..
            })
        ));
        let mut p = TdFalconParams::project_default();
        p.knowledge.rule_state_learning_rate = Some(1.5);
        assert!(matches!(
            p.check(),
            Err(AgentParamError::OutOfRange {
                name: "knowledge.rule_state_learning_rate",
                ..
            })
        ));
    }
}
