//! `td.trace_decay`: eligibility traces carry each TD error back to the episode's earlier
//! nodes.

mod q_table;

use tdfalcon::agent::{Credit, TdFalcon, TdFalconParams, TraceCut, Transition};

/// A Q-table agent ([`q_table::unit_step_params`]) over three one-hot cells and two actions,
/// `Q + α·TD` with α 1, discount 1 and initial Q 0.
fn agent(trace_decay: f32) -> TdFalcon {
    TdFalcon::new(params(trace_decay), 3, 2, 5).unwrap()
}

fn params(trace_decay: f32) -> TdFalconParams {
    let mut p = q_table::unit_step_params();
    p.td.trace_decay = trace_decay;
    p
}

const CELLS: [[f32; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
const BOTH: [bool; 2] = [true, true];

/// One episode A → B → C → end, action 0 throughout, reward 1 at the end; the Q of action 0
/// in each cell afterwards.
fn episode(agent: &mut TdFalcon) -> Vec<f32> {
    episode_deciding(agent, [None; 3])
}

/// [`episode`] with `decided_by` of each step: `None` an explored action, `Some` an
/// exploited decision.
fn episode_deciding(agent: &mut TdFalcon, decided_by: [Option<usize>; 3]) -> Vec<f32> {
    for (i, cell) in CELLS.iter().enumerate() {
        let last = i == CELLS.len() - 1;
        agent
            .learn(&Transition {
                state: cell,
                action: 0,
                reward: if last { 1.0 } else { 0.0 },
                next_state: if last { cell } else { &CELLS[i + 1] },
                next_mask: &BOTH,
                terminated: last,
                next_action: None,
                decided_by: decided_by[i],
            })
            .unwrap();
    }
    agent.end_trial();
    CELLS.iter().map(|c| agent.q_value(c, 0).unwrap()).collect()
}

#[test]
fn without_traces_the_reward_reaches_only_the_last_cell() {
    assert_eq!(episode(&mut agent(0.0)), [0.0, 0.0, 1.0]);
}

#[test]
fn traces_carry_the_terminal_error_back_by_lambda_per_step() {
    // The terminal TD error 1 reaches B with the trace γλ = 0.5 and A with 0.25.
    assert_eq!(episode(&mut agent(0.5)), [0.25, 0.5, 1.0]);
    assert_eq!(episode(&mut agent(1.0)), [1.0, 1.0, 1.0]);
}

/// An agent with traces cut as `cut`, whose node 0 holds action 1 in C at Q 0 (a node for
/// the episodes' exploited decisions to name; no node is credited).
fn cutting_agent(cut: TraceCut) -> TdFalcon {
    let mut p = params(0.5);
    p.td.trace_cut = cut;
    p.learning.credit_deciding_node = Credit::Never;
    let mut a = TdFalcon::new(p, 3, 2, 5).unwrap();
    a.learn(&Transition {
        state: &CELLS[2],
        action: 1,
        reward: 0.0,
        next_state: &CELLS[2],
        next_mask: &BOTH,
        terminated: true,
        next_action: None,
        decided_by: None,
    })
    .unwrap();
    a.end_trial();
    a
}

#[test]
fn watkins_cut_drops_the_traces_at_an_explored_action() {
    let (exploited, explored) = (Some(0), None);
    // B's action explored: A's trace is dropped before C's terminal error, B's is not.
    let mixed = [exploited, explored, exploited];
    assert_eq!(
        episode_deciding(&mut cutting_agent(TraceCut::Watkins), mixed),
        [0.0, 0.5, 1.0]
    );
    // C's action explored: only C learns the reward.
    let last_explored = [exploited, exploited, explored];
    assert_eq!(
        episode_deciding(&mut cutting_agent(TraceCut::Watkins), last_explored),
        [0.0, 0.0, 1.0]
    );
    // The first action explored: there is nothing to drop yet.
    let first_explored = [explored, exploited, exploited];
    assert_eq!(
        episode_deciding(&mut cutting_agent(TraceCut::Watkins), first_explored),
        [0.25, 0.5, 1.0]
    );
    // Never cut: the same episodes as without decisions.
    assert_eq!(
        episode_deciding(&mut cutting_agent(TraceCut::Never), mixed),
        [0.25, 0.5, 1.0]
    );
}

#[test]
fn traces_end_with_the_episode_and_are_checked_on_load() {
    let mut a = agent(0.5);
    episode(&mut a);
    assert!(a.traces().is_empty());
    // Mid-episode the traces are saved with the agent and checked when read.
    a.learn(&Transition {
        state: &CELLS[0],
        action: 1,
        reward: 0.0,
        next_state: &CELLS[1],
        next_mask: &BOTH,
        terminated: false,
        next_action: None,
        decided_by: None,
    })
    .unwrap();
    assert_eq!(a.traces().len(), 1);
    let json = serde_json::to_string(&a).unwrap();
    let loaded: TdFalcon = serde_json::from_str(&json).unwrap();
    assert_eq!(loaded.traces(), a.traces());
    let node = a.traces()[0].0;
    let e = q_table::load_error(
        &json,
        &format!("\"traces\":[[{node},1.0]]"),
        "\"traces\":[[99,1.0]]",
    );
    assert!(e.contains("eligibility trace"), "{e}");
}
