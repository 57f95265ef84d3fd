//! Rule trust and decision tracking (docs/results/imperfect-knowledge.md), checked on
//! hand-built minefield states with worked-out values.

use minefield::{Bearing, Move, encode_state};
use tdfalcon::agent::{
    Choice, Credit, Preset, RuleMatch, Selection, TdFalcon, TdFalconParams, Transition,
    TrustEvidence,
};
use tdfalcon::rules::parse_rules;

/// A fresh agent of the default preset with `change` applied and the rules `text` inserted.
fn agent_with(text: &str, change: impl FnOnce(&mut TdFalconParams)) -> TdFalcon {
    let schema = minefield::schema();
    let mut params = TdFalconParams::project_default();
    change(&mut params);
    let mut agent = TdFalcon::new(params, minefield::STATE_WIDTH, Move::COUNT, 3).unwrap();
    let rules = parse_rules(&schema, "t.rules", text).unwrap();
    agent
        .insert_rules(&schema, &rules, &Preset::Default.insert_options())
        .unwrap();
    agent
}

const ALL_FEASIBLE: [bool; Move::COUNT] = [true; Move::COUNT];
const FRONT_RULE: &str = "R: IF FrontSonar != 1 AND TargetBearing = Front THEN Move Right";

fn clear_front() -> [f32; minefield::STATE_WIDTH] {
    encode_state(&[0.1, 0.1, 0.1, 0.1, 0.1], Bearing::Front)
}

/// ε = 0 and greedy exploitation: the rule decides every step, no random draw needed.
fn greedy(p: &mut TdFalconParams) {
    p.exploration.epsilon_start = 0.0;
    p.exploration.epsilon_floor = 0.0;
    p.exploration.greedy_exploitation = true;
    p.trust.rule_trust = true;
}

/// A trial of `decisions` steps in `state`, each decided by the network, that ends in a
/// time limit (no absorbing transition: a failure for rule trust).
fn failed_trial(agent: &mut TdFalcon, state: &[f32], decisions: usize) {
    for _ in 0..decisions {
        let d = agent.act(state, &ALL_FEASIBLE).unwrap();
        assert!(matches!(d.choice, Choice::Exploited { .. }));
    }
    agent.end_trial();
}

#[test]
fn trust_is_policy_shapings_consistency_of_the_labels() {
    let mut agent = agent_with(FRONT_RULE, greedy);
    // Prior Δ = 2, C = 0.8: 0.8² / (0.8² + 0.2²) = 0.64 / 0.68.
    assert!((agent.trust(0) - 0.64 / 0.68).abs() < 1e-6);
    assert!(agent.trusted(0));
    // Three decisions in a failed trial: Δ = 2 − 3 = −1, trust 0.2 / (0.2 + 0.8) = 0.2.
    failed_trial(&mut agent, &clear_front(), 3);
    assert!((agent.trust(0) - 0.2).abs() < 1e-6);
    assert!(!agent.trusted(0));
    // A distrusted rule is not followed by greedy exploitation; with ε = 0 the step is the ε
    // draw's exploitation, which the rule still decides in direct code access (its Q is 1).
    let d = agent.act(&clear_front(), &ALL_FEASIBLE).unwrap();
    assert_eq!(d.choice, Choice::Exploited { node: 0 });
    // That decision's trial ends in success (an absorbing transition with reward 1): +1.
    let s = clear_front();
    agent
        .learn(&Transition {
            state: &s,
            action: Move::Right.index(),
            reward: 1.0,
            next_state: &s,
            next_mask: &ALL_FEASIBLE,
            terminated: true,
            next_action: None,
            decided_by: Some(0),
        })
        .unwrap();
    agent.end_trial();
    // Δ = −1 + 1 = 0: trust 1/2.
    assert!((agent.trust(0) - 0.5).abs() < 1e-6);
}

#[test]
fn learned_nodes_and_agents_without_rule_trust_are_fully_trusted() {
    let mut agent = agent_with(FRONT_RULE, |p| {
        greedy(p);
        p.trust.rule_trust = false;
    });
    failed_trial(&mut agent, &clear_front(), 5);
    assert_eq!(agent.trust(0), 1.0);
    let mut agent = agent_with(FRONT_RULE, greedy);
    let learned = agent
        .learn_value(&encode_state(&[0.2; 5], Bearing::Back), 0, 0.7)
        .unwrap();
    assert_eq!(agent.trust(learned.node), 1.0);
}

#[test]
fn trust_is_saved_with_the_agent_and_old_files_load_without_it() {
    let mut agent = agent_with(FRONT_RULE, greedy);
    failed_trial(&mut agent, &clear_front(), 3);
    let json = serde_json::to_string(&agent).unwrap();
    let back: TdFalcon = serde_json::from_str(&json).unwrap();
    assert_eq!(back.trust(0), agent.trust(0));
    // The evidence is the last field: an agent written before it existed ends before it.
    let cut = json.rfind(",\"trust\":").unwrap();
    let old: TdFalcon = serde_json::from_str(&format!("{}}}", &json[..cut])).unwrap();
    assert!((old.trust(0) - 0.64 / 0.68).abs() < 1e-6);
}

#[test]
fn decision_tracking_moves_the_deciding_nodes_q_towards_the_target() {
    // A learned node with Q 0.8 decides; the transition's target goes to another node.
    let mut agent = agent_with("", |p| {
        p.trust.decision_tracking_rate = Some(0.25);
    });
    let s = encode_state(&[0.1; 5], Bearing::Front);
    let decider = agent
        .learn_value(&s, Move::Front.index(), 0.8)
        .unwrap()
        .node;
    let other = encode_state(&[0.5, 0.5, 0.5, 0.5, 0.5], Bearing::Back);
    let t = Transition {
        state: &other,
        action: Move::Left.index(),
        reward: 0.0,
        next_state: &other,
        next_mask: &ALL_FEASIBLE,
        terminated: false,
        next_action: None,
        decided_by: Some(decider),
    };
    let report = agent.learn(&t).unwrap();
    assert_ne!(report.node, decider);
    // Q ← 0.8 + 0.25 (q_new − 0.8).
    let expected = 0.8 + 0.25 * (report.q_new - 0.8);
    assert!((agent.node_q(decider).unwrap() - expected).abs() < 1e-6);
    // Without the option the decider keeps its value (no terminal transition).
    let mut plain = agent_with("", |_| {});
    let decider = plain
        .learn_value(&s, Move::Front.index(), 0.8)
        .unwrap()
        .node;
    plain
        .learn(&Transition {
            decided_by: Some(decider),
            ..t
        })
        .unwrap();
    assert!((plain.node_q(decider).unwrap() - 0.8).abs() < 1e-6);
}

#[test]
fn trusted_rules_are_exempt_from_decision_tracking_when_asked() {
    let change = |p: &mut TdFalconParams| {
        greedy(p);
        p.trust.decision_tracking_rate = Some(0.5);
        p.trust.decision_tracking_rules = false;
    };
    let mut agent = agent_with(FRONT_RULE, change);
    let s = clear_front();
    let other = encode_state(&[0.5, 0.5, 0.5, 0.5, 0.5], Bearing::Back);
    let t = Transition {
        state: &other,
        action: Move::Left.index(),
        reward: 0.0,
        next_state: &other,
        next_mask: &ALL_FEASIBLE,
        terminated: false,
        next_action: None,
        decided_by: Some(0),
    };
    agent.learn(&t).unwrap();
    assert_eq!(agent.node_q(0).unwrap(), 1.0);
    // Once distrusted it is tracked like a learned node.
    failed_trial(&mut agent, &s, 3);
    let report = agent.learn(&t).unwrap();
    let expected = 1.0 + 0.5 * (report.q_new - 1.0);
    assert!((agent.node_q(0).unwrap() - expected).abs() < 1e-6);
}

#[test]
fn bad_trust_parameters_are_refused_by_name() {
    for (change, name) in [
        (
            Box::new(|p: &mut TdFalconParams| p.trust.consistency = 0.5)
                as Box<dyn Fn(&mut TdFalconParams)>,
            "trust.consistency",
        ),
        (Box::new(|p| p.trust.prior = f32::NAN), "trust.prior"),
        (Box::new(|p| p.trust.threshold = 1.5), "trust.threshold"),
        (
            Box::new(|p| p.trust.decision_tracking_rate = Some(-0.1)),
            "trust.decision_tracking_rate",
        ),
    ] {
        let mut p = TdFalconParams::project_default();
        change(&mut p);
        let err = p.check().unwrap_err().to_string();
        assert!(err.contains(name), "{err}");
    }
}

#[test]
fn a_rules_confidence_is_its_trust_before_any_evidence_and_evidence_moves_it() {
    // CONFIDENCE 0.3 under C = 0.8: Δ = logit(0.3) / logit(0.8) = ln(3/7) / ln 4 ≈ −0.611,
    // and 1 / (1 + (1/4)^Δ) = 1 / (1 + 7/3) = 0.3: below the threshold 0.5 from the start.
    let doubtful = format!("{FRONT_RULE} (CONFIDENCE = 0.3)");
    let agent = agent_with(&doubtful, greedy);
    assert!((agent.trust(0) - 0.3).abs() < 1e-6, "{}", agent.trust(0));
    assert!(!agent.trusted(0));
    // CONFIDENCE 0.99: Δ₀ = ln 99 / ln 4; three failed decisions leave Δ₀ − 3, trust
    // 1 / (1 + (1/4)^(Δ₀ − 3)) ≈ 0.607, still above the threshold (the prior's 0.94 would
    // have fallen to 0.2, as in the test above).
    let sure = format!("{FRONT_RULE} (CONFIDENCE = 0.99)");
    let mut agent = agent_with(&sure, greedy);
    assert!((agent.trust(0) - 0.99).abs() < 1e-6, "{}", agent.trust(0));
    failed_trial(&mut agent, &clear_front(), 3);
    let delta = 99f32.ln() / 4f32.ln() - 3.0;
    let expected = 1.0 / (1.0 + 0.25f32.powf(delta));
    assert!(
        (agent.trust(0) - expected).abs() < 1e-5,
        "{} vs {expected}",
        agent.trust(0)
    );
    assert!((expected - 0.607).abs() < 1e-3);
    assert!(agent.trusted(0));
    // A rule without CONFIDENCE starts at the prior's trust.
    assert!((agent_with(FRONT_RULE, greedy).trust(0) - 0.64 / 0.68).abs() < 1e-6);
}

/// Rule trust from each decision's TD error (`trust.evidence = "td-error"`), greedy, ε 0.
/// No credit of the deciding node, so the rule keeps the Q its decisions are measured against.
fn td_error_evidence(p: &mut TdFalconParams) {
    greedy(p);
    p.trust.evidence = TrustEvidence::TdError;
    p.learning.credit_deciding_node = Credit::Never;
}

/// A state far from the front rule's box.
fn away() -> [f32; minefield::STATE_WIDTH] {
    encode_state(&[0.5, 0.5, 0.5, 0.5, 0.5], Bearing::Back)
}

/// The front rule's (node 0) decision to move right in `state`, with reward 0.
fn rule_step<'a>(state: &'a [f32], next: &'a [f32], terminated: bool) -> Transition<'a> {
    Transition {
        state,
        action: Move::Right.index(),
        reward: 0.0,
        next_state: next,
        next_mask: &ALL_FEASIBLE,
        terminated,
        next_action: None,
        decided_by: Some(0),
    }
}

/// The trust of evidence Δ under the consistency 0.8: 1 / (1 + (1/4)^Δ).
fn trust_at(delta: f32) -> f32 {
    1.0 / (1.0 + 0.25f32.powf(delta))
}

#[test]
fn td_error_evidence_labels_each_decision_by_its_target() {
    let mut agent = agent_with(FRONT_RULE, td_error_evidence);
    let (margin, rate) = (agent.params().trust.refutation_margin, 0.02);
    assert_eq!((margin, agent.params().trust.refutation_rate), (0.5, rate));
    let (s, elsewhere) = (clear_front(), away());
    // Into a state the rule answers for: target 0 + γ·1 = γ, within the margin of the rule's
    // Q of 1 (γ = 0.9): confirmed, +0.02.
    let gamma = agent.params().td.discount;
    assert!(gamma >= 1.0 - margin);
    agent.learn(&rule_step(&s, &s, false)).unwrap();
    let delta = 2.0 + rate;
    assert!((agent.trust(0) - trust_at(delta)).abs() < 1e-6);
    // A terminal transition with reward 0: target 0, more than 0.5 below 1: refuted, −0.98.
    agent.learn(&rule_step(&s, &elsewhere, true)).unwrap();
    let delta = delta + rate - 1.0;
    assert!((agent.trust(0) - trust_at(delta)).abs() < 1e-6);
    // The trial's end adds no outcome labels, and the trial's decisions count for nothing.
    for _ in 0..3 {
        agent.act(&s, &ALL_FEASIBLE).unwrap();
    }
    agent.end_trial();
    assert!((agent.trust(0) - trust_at(delta)).abs() < 1e-6);
    // A transition decided by no node, or by a learned node, labels nothing.
    let learned = agent
        .learn_value(&elsewhere, Move::Left.index(), 0.7)
        .unwrap()
        .node;
    for decided_by in [None, Some(learned)] {
        agent
            .learn(&Transition {
                decided_by,
                ..rule_step(&s, &elsewhere, true)
            })
            .unwrap();
        assert!((agent.trust(0) - trust_at(delta)).abs() < 1e-6);
    }
    // The learned node gathered no evidence either (trust() reads 1 for it regardless).
    // (The saved agent's random state is a u128, beyond serde_json's values: read the array.)
    let json = serde_json::to_string(&agent).unwrap();
    let at = json.rfind("\"trust\":{\"labels\":").unwrap() + "\"trust\":{\"labels\":".len();
    let end = at + json[at..].find(']').unwrap() + 1;
    let labels: Vec<f32> = serde_json::from_str(&json[at..end]).unwrap();
    assert!(labels.get(learned).is_none_or(|&l| l == 0.0), "{labels:?}");
    // Two more refutations: Δ = 1.04 − 1.96 < 0, the rule loses its say.
    agent.learn(&rule_step(&s, &elsewhere, true)).unwrap();
    agent.learn(&rule_step(&s, &elsewhere, true)).unwrap();
    assert!(agent.node_q(0).unwrap() > margin);
    assert!((agent.trust(0) - trust_at(delta + 2.0 * (rate - 1.0))).abs() < 1e-6);
    assert!(!agent.trusted(0));
}

#[test]
fn td_error_evidence_parameters_are_checked_by_name() {
    for (change, name) in [
        (
            Box::new(|p: &mut TdFalconParams| p.trust.refutation_margin = 1.5)
                as Box<dyn Fn(&mut TdFalconParams)>,
            "trust.refutation_margin",
        ),
        (
            Box::new(|p| p.trust.refutation_rate = f32::NAN),
            "trust.refutation_rate",
        ),
    ] {
        let mut p = TdFalconParams::project_default();
        change(&mut p);
        let err = p.check().unwrap_err().to_string();
        assert!(err.contains(name), "{err}");
    }
}

/// Per-action evaluation with the rule choice bonus 1, rules answering where their antecedent
/// holds, ε 0.
fn per_action_rules(p: &mut TdFalconParams) {
    td_error_evidence(p);
    p.exploration.greedy_exploitation = false;
    p.selection.mode = Selection::PerActionEvaluation;
    p.selection.per_action_action_vigilance = 1.0;
    p.knowledge.rule_choice_bonus = 1.0;
    p.knowledge.rule_match = RuleMatch::Constrained;
}

#[test]
fn per_action_evaluation_follows_a_trusted_rule_and_counts_its_q() {
    let mut agent = agent_with(FRONT_RULE, per_action_rules);
    let s = clear_front();
    // A learned value for another action in the rule's box, above the rule's own action's.
    let front = agent
        .learn_value(&s, Move::Front.index(), 0.9)
        .unwrap()
        .node;
    assert_ne!(front, 0);
    let d = agent.act_greedy(&s, &ALL_FEASIBLE).unwrap();
    assert_eq!(
        (d.action, d.choice),
        (Move::Right.index(), Choice::Exploited { node: 0 })
    );
    assert_eq!(
        agent.act(&s, &ALL_FEASIBLE).unwrap().action,
        Move::Right.index()
    );
    // max Q(s) counts the rule's Q of 1.
    assert_eq!(agent.max_q(&s, &ALL_FEASIBLE).unwrap(), 1.0);
    // Outside the rule's antecedent (an obstacle in front) the rule offers nothing.
    let blocked = encode_state(&[0.1, 0.1, 1.0, 0.1, 0.1], Bearing::Front);
    assert_ne!(
        agent.act_greedy(&blocked, &ALL_FEASIBLE).unwrap().choice,
        Choice::Exploited { node: 0 }
    );
    // Refuted three times, the rule loses its say: the learned action decides.
    let elsewhere = away();
    for _ in 0..3 {
        agent.learn(&rule_step(&s, &elsewhere, true)).unwrap();
    }
    assert!(!agent.trusted(0));
    let d = agent.act_greedy(&s, &ALL_FEASIBLE).unwrap();
    assert_eq!(d.action, Move::Front.index());
    assert_eq!(
        agent.max_q(&s, &ALL_FEASIBLE).unwrap(),
        agent.node_q(front).unwrap()
    );
}

#[test]
fn alternatives_evidence_refutes_a_decision_only_against_a_better_other_action() {
    let mut agent = agent_with(FRONT_RULE, |p| {
        per_action_rules(p);
        p.trust.evidence = TrustEvidence::Alternatives;
    });
    let (s, elsewhere) = (clear_front(), away());
    let failure = rule_step(&s, &elsewhere, true);
    // No other action has a value in the state yet: no label, whatever the target.
    agent.learn(&failure).unwrap();
    assert!((agent.trust(0) - trust_at(2.0)).abs() < 1e-6);
    // Another action worth 0.3: the target 0 is within the margin 0.5 of it, confirmed.
    agent.learn_value(&s, Move::Left.index(), 0.3).unwrap();
    agent.learn(&failure).unwrap();
    assert!((agent.trust(0) - trust_at(2.02)).abs() < 1e-6);
    // Another worth 0.9: the target is more than 0.5 below it, refuted.
    agent.learn_value(&s, Move::Front.index(), 0.9).unwrap();
    agent.learn(&failure).unwrap();
    assert!((agent.trust(0) - trust_at(2.02 - 0.98)).abs() < 1e-6);
}

/// Two rules for a blocked front: node 0 moves into the obstacle, node 1 to the left.
const BLOCKED_FRONT_RULES: &str =
    "A: IF FrontSonar = 1 THEN Move Front\nB: IF FrontSonar = 1 THEN Move Left";

fn blocked_front() -> [f32; minefield::STATE_WIDTH] {
    encode_state(&[0.1, 0.1, 1.0, 0.1, 0.1], Bearing::Front)
}

/// A move to the front in `state` that no node decided, with reward 0.
fn front_step<'a>(state: &'a [f32], terminated: bool, decided_by: Option<usize>) -> Transition<'a> {
    Transition {
        state,
        action: Move::Front.index(),
        reward: 0.0,
        next_state: state,
        next_mask: &ALL_FEASIBLE,
        terminated,
        next_action: None,
        decided_by,
    }
}

/// Node 0's and node 1's Q after learning `t` under the default preset, with or without the
/// credit of advising rules (and the deciding node's credit off).
fn rule_qs_after(t: &Transition<'_>, credit_advisers: bool) -> (f32, f32) {
    let mut agent = agent_with(BLOCKED_FRONT_RULES, |p| {
        p.knowledge.credit_advising_rules = credit_advisers;
        p.learning.credit_deciding_node = Credit::Never;
    });
    agent.learn(t).unwrap();
    (agent.node_q(0).unwrap(), agent.node_q(1).unwrap())
}

#[test]
fn advising_rules_are_credited_with_a_terminal_target() {
    let inserted = agent_with(BLOCKED_FRONT_RULES, |_| {}).node_q(0).unwrap();
    assert!(
        inserted > 0.9,
        "an inserted rule claims a high Q: {inserted}"
    );
    let blocked = blocked_front();
    // A terminal move into the obstacle that no node decided: the direct terminal target is the
    // reward 0, and the rule advising the move takes it; the rule advising another move keeps
    // its Q, and without the option the learning presentation commits a learned node instead
    // (the target fails node 0's reward vigilance).
    assert_eq!(
        rule_qs_after(&front_step(&blocked, true, None), true),
        (0.0, inserted)
    );
    assert_eq!(
        rule_qs_after(&front_step(&blocked, true, None), false),
        (inserted, inserted)
    );
    // Not a terminal transition, or outside the rule's antecedent: no credit.
    assert_eq!(
        rule_qs_after(&front_step(&blocked, false, None), true),
        (inserted, inserted)
    );
    let clear = clear_front();
    assert_eq!(
        rule_qs_after(&front_step(&clear, true, None), true),
        (inserted, inserted)
    );
    // The deciding node is credited by `learning.credit_deciding_node` alone (off here).
    assert_eq!(
        rule_qs_after(&front_step(&blocked, true, Some(0)), true),
        (inserted, inserted)
    );
}
