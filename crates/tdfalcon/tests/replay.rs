//! `TdFalcon::relearn`: a stored transition learned again (experience replay) is the
//! transition's TD target and learning presentation alone, with no trace, credit or trust.

mod q_table;

use tdfalcon::agent::{AgentFile, Credit, Format, TdFalcon, Transition};

// A Q table over three one-hot cells and two actions whose steps set Q to the target
// (`q_table::unit_step_params`).
use q_table::unit_step_params as params;

const CELLS: [[f32; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
const BOTH: [bool; 2] = [true, true];

/// Cell `from` to cell `to` with action 0; reward 1 and the end when `to` is `None`.
fn move_from(from: usize, to: Option<usize>, decided_by: Option<usize>) -> Transition<'static> {
    Transition {
        state: &CELLS[from],
        action: 0,
        reward: if to.is_none() { 1.0 } else { 0.0 },
        next_state: &CELLS[to.unwrap_or(from)],
        next_mask: &BOTH,
        terminated: to.is_none(),
        next_action: None,
        decided_by,
    }
}

/// The agent's whole state, as its file holds it.
fn bytes(agent: &TdFalcon) -> Vec<u8> {
    AgentFile::new(agent.clone())
        .to_bytes(Format::Json)
        .unwrap()
}

/// Q of action 0 in A and B (the cells the tests learn in).
fn q_of_action_0(agent: &TdFalcon) -> Vec<f32> {
    CELLS[..2]
        .iter()
        .map(|c| agent.q_value(c, 0).unwrap())
        .collect()
}

#[test]
fn replaying_an_earlier_step_carries_a_later_value_back() {
    // A → B, then B → end: without replay only B knows the reward.
    let mut agent = TdFalcon::new(params(), 3, 2, 5).unwrap();
    agent.learn(&move_from(0, Some(1), None)).unwrap();
    agent.learn(&move_from(1, None, None)).unwrap();
    assert_eq!(q_of_action_0(&agent), [0.0, 1.0]);
    // A → B again, from the network as it is now: Q(A) = 0 + 1 · Q(B).
    let report = agent.relearn(&move_from(0, Some(1), None)).unwrap();
    assert_eq!((report.q_old, report.q_new), (0.0, 1.0));
    assert_eq!(q_of_action_0(&agent), [1.0, 1.0]);
}

#[test]
fn without_traces_or_credit_a_replay_is_the_step_learned_again() {
    let mut learned = TdFalcon::new(params(), 3, 2, 5).unwrap();
    learned.learn(&move_from(1, None, None)).unwrap();
    let mut replayed = learned.clone();
    let t = move_from(0, Some(1), None);
    let a = learned.learn(&t).unwrap();
    let b = replayed.relearn(&t).unwrap();
    assert_eq!(
        (a.q_old, a.q_new, a.td_error, a.node),
        (b.q_old, b.q_new, b.td_error, b.node)
    );
    assert_eq!(bytes(&learned), bytes(&replayed));
}

#[test]
fn a_replay_moves_no_trace() {
    // λ 1: a step's TD error reaches every earlier node of the episode; a replay's does not.
    let mut p = params();
    p.td.trace_decay = 1.0;
    let mut traced = TdFalcon::new(p, 3, 2, 5).unwrap();
    traced.learn(&move_from(0, Some(1), None)).unwrap();
    let mut replayed = traced.clone();
    traced.learn(&move_from(1, None, None)).unwrap();
    replayed.relearn(&move_from(1, None, None)).unwrap();
    assert_eq!(q_of_action_0(&traced), [1.0, 1.0]);
    assert_eq!(q_of_action_0(&replayed), [0.0, 1.0]);
}

#[test]
fn a_replay_credits_no_deciding_node() {
    // Node 0 holds action 0 in C at Q 0; with the credit always on, a step decided by it
    // sets its Q to the step's target, a replay naming it leaves it.
    let mut p = params();
    p.learning.credit_deciding_node = Credit::Always;
    let mut credited = TdFalcon::new(p, 3, 2, 5).unwrap();
    credited
        .learn(&Transition {
            reward: 0.0,
            ..move_from(2, None, None)
        })
        .unwrap();
    assert_eq!(credited.node_q(0).unwrap(), 0.0);
    let mut replayed = credited.clone();
    credited.learn(&move_from(1, None, Some(0))).unwrap();
    replayed.relearn(&move_from(1, None, Some(0))).unwrap();
    assert_eq!(credited.node_q(0).unwrap(), 1.0);
    assert_eq!(replayed.node_q(0).unwrap(), 0.0);
    assert_eq!(replayed.q_value(&CELLS[1], 0).unwrap(), 1.0);
}

#[test]
fn a_bad_transition_is_an_error_that_changes_nothing() {
    let mut agent = TdFalcon::new(params(), 3, 2, 5).unwrap();
    agent.learn(&move_from(1, None, None)).unwrap();
    let before = agent.clone();
    let bad = Transition {
        reward: f32::NAN,
        ..move_from(0, Some(1), None)
    };
    assert!(agent.relearn(&bad).is_err());
    assert_eq!(bytes(&agent), bytes(&before));
}
