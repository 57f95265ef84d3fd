//! `td.learning_rate_schedule`: α the same for every update (the default), or per node
//! `max(td.learning_rate, 1/n)`, `n` one more than its updates so far (`visits`) or than the
//! sign changes of its TD error so far (`sign-changes`).

mod q_table;

use q_table::load_error;
use tdfalcon::agent::{LearningRateSchedule, QUpdate, TdFalcon, TerminalUpdate, Transition};

/// A Q-table agent ([`q_table::q_table_params`]) over two one-hot cells and two actions with
/// the plain update `Q + α·TD` (clamped), TD targets at terminal transitions too, so that a
/// terminal reward `r` moves a node's Q by `α·(r − Q)`.
fn agent(schedule: LearningRateSchedule, learning_rate: f32) -> TdFalcon {
    let mut p = q_table::q_table_params();
    p.td.q_update = QUpdate::UnboundedClamped;
    p.td.terminal_update = TerminalUpdate::Td;
    p.td.initial_q = 0.0;
    p.td.learning_rate = learning_rate;
    p.td.learning_rate_schedule = schedule;
    TdFalcon::new(p, 2, 2, 3).unwrap()
}

const CELL: [f32; 2] = [1.0, 0.0];
const OTHER: [f32; 2] = [0.0, 1.0];
const BOTH: [bool; 2] = [true, true];

/// Learn that action 1 in CELL ends the episode with reward `r`; returns the new Q(CELL, 1).
fn outcome(agent: &mut TdFalcon, r: f32) -> f32 {
    agent
        .learn(&Transition {
            state: &CELL,
            action: 1,
            reward: r,
            next_state: &OTHER,
            next_mask: &BOTH,
            terminated: true,
            next_action: None,
            decided_by: None,
        })
        .unwrap();
    agent.q_value(&CELL, 1).unwrap()
}

#[test]
fn visits_with_no_floor_average_the_targets() {
    let mut agent = agent(LearningRateSchedule::Visits, 0.0);
    let rewards = [1.0, 0.0, 0.5, 0.25];
    let expected = [1.0, 0.5, 0.5, 0.4375]; // the running means
    for (n, (&r, &q)) in rewards.iter().zip(&expected).enumerate() {
        assert!(
            (outcome(&mut agent, r) - q).abs() < 1e-6,
            "update {}",
            n + 1
        );
    }
    assert_eq!(agent.node_count(), 1);
    assert_eq!(agent.rate_count(0), 4);
}

#[test]
fn visits_fall_to_the_learning_rate_and_no_lower() {
    // α: 1, then max(0.5, 1/2) = 0.5, then max(0.5, 1/3) = 0.5 (an average would give 1/3).
    let mut agent = agent(LearningRateSchedule::Visits, 0.5);
    let qs: Vec<f32> = [1.0, 0.0, 0.0]
        .iter()
        .map(|&r| outcome(&mut agent, r))
        .collect();
    assert_eq!(qs, [1.0, 0.5, 0.25]);
}

#[test]
fn constant_uses_the_learning_rate_from_the_first_update_and_counts_nothing() {
    let mut agent = agent(LearningRateSchedule::Constant, 0.5);
    let qs: Vec<f32> = [1.0, 0.0].iter().map(|&r| outcome(&mut agent, r)).collect();
    assert_eq!(qs, [0.5, 0.25]);
    assert_eq!(agent.rate_count(0), 0);
    let json = serde_json::to_string(&agent).unwrap();
    assert!(json.contains("\"rate_counts\":[]"), "{json}");
}

#[test]
fn the_counts_are_saved_and_a_loaded_agent_learns_on_at_the_same_rates() {
    let mut original = agent(LearningRateSchedule::Visits, 0.0);
    outcome(&mut original, 1.0);
    outcome(&mut original, 0.0);
    let json = serde_json::to_string(&original).unwrap();
    let mut loaded: TdFalcon = serde_json::from_str(&json).unwrap();
    assert_eq!(loaded.rate_count(0), 2);
    // The third update is at α = 1/3 in both: (1 + 0 + 1) / 3.
    let a = outcome(&mut original, 1.0);
    let b = outcome(&mut loaded, 1.0);
    assert_eq!(a, b);
    assert!((a - 2.0 / 3.0).abs() < 1e-6);
    // A count for a node the network does not have is refused.
    let e = load_error(&json, "\"rate_counts\":[2]", "\"rate_counts\":[2,5]");
    assert!(e.contains("2 learning-rate counts for 1 nodes"), "{e}");
}

#[test]
fn sign_changes_keep_the_rate_while_errors_keep_their_sign() {
    let mut agent = agent(LearningRateSchedule::SignChanges, 0.0);
    // Rising targets: every error positive, α stays 1 and Q follows the target.
    // Then alternating ones: α 1 at the first change (none counted yet), then 1/2, then 1/3.
    let rewards = [0.2, 0.4, 0.6, 0.0, 1.0, 0.0];
    let expected = [0.2, 0.4, 0.6, 0.0, 0.5, 1.0 / 3.0];
    for (n, (&r, &q)) in rewards.iter().zip(&expected).enumerate() {
        assert!(
            (outcome(&mut agent, r) - q).abs() < 1e-6,
            "update {}",
            n + 1
        );
    }
    assert_eq!(agent.rate_count(0), 3);
    let json = serde_json::to_string(&agent).unwrap();
    let e = load_error(&json, "\"td_signs\":[-1]", "\"td_signs\":[5]");
    assert!(e.contains("signs are -1, 0 or 1"), "{e}");
}
