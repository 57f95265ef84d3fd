//! `selection.untried_actions`: per-action evaluation's exploiting choice with the actions no
//! node answers for left out (the default) or counted at `td.initial_q`.

mod q_table;

use tdfalcon::agent::{Choice, TdFalcon, TdFalconParams, Transition, UntriedActions};

/// A greedy (ε 0) Q-table agent ([`q_table::q_table_params`]) over two one-hot cells and
/// three actions.
fn agent(untried: UntriedActions, initial_q: f32) -> TdFalcon {
    let mut p = q_table::q_table_params();
    p.selection.untried_actions = untried;
    p.td.initial_q = initial_q;
    p.exploration.epsilon_start = 0.0;
    p.exploration.epsilon_floor = 0.0;
    TdFalcon::new(p, 2, 3, 7).unwrap()
}

const CELL: [f32; 2] = [1.0, 0.0];
const OTHER: [f32; 2] = [0.0, 1.0];
const ALL: [bool; 3] = [true, true, true];

/// Learn that action `a` in CELL ends the episode with reward `r` (so its node's Q is `r`).
fn try_action(agent: &mut TdFalcon, a: usize, r: f32) {
    agent
        .learn(&Transition {
            state: &CELL,
            action: a,
            reward: r,
            next_state: &OTHER,
            next_mask: &ALL,
            terminated: true,
            next_action: None,
            decided_by: None,
        })
        .unwrap();
}

#[test]
fn skipped_repeats_the_one_tried_action() {
    let mut agent = agent(UntriedActions::Skipped, 0.0);
    try_action(&mut agent, 1, 0.0);
    for _ in 0..50 {
        let d = agent.act(&CELL, &ALL).unwrap();
        assert_eq!(d.action, 1);
        assert!(matches!(d.choice, Choice::Exploited { .. }));
    }
}

#[test]
fn initial_q_ties_are_broken_at_random_and_untried_actions_are_no_node() {
    // The tried action's Q (0) equals the initial Q of the other two: a three-way tie.
    let mut agent = agent(UntriedActions::InitialQ, 0.0);
    try_action(&mut agent, 1, 0.0);
    let mut counts = [0usize; 3];
    for _ in 0..300 {
        let d = agent.act(&CELL, &ALL).unwrap();
        counts[d.action] += 1;
        match d.choice {
            Choice::Exploited { .. } => assert_eq!(d.action, 1),
            Choice::NoNode => assert_ne!(d.action, 1),
            Choice::Explored => panic!("ε is 0"),
        }
    }
    // Each of 300 uniform draws among 3: at least 60 of each (the chance of fewer is < 1e-4).
    assert!(counts.iter().all(|&c| c >= 60), "{counts:?}");
    // Evaluation draws nothing: ties to the lowest, the untried action 0.
    let d = agent.act_greedy(&CELL, &ALL).unwrap();
    assert_eq!((d.action, d.choice), (0, Choice::NoNode));
}

#[test]
fn initial_q_prefers_an_untried_action_over_a_worse_tried_one() {
    let mut agent = agent(UntriedActions::InitialQ, 0.5);
    try_action(&mut agent, 0, 0.2);
    try_action(&mut agent, 2, 0.4);
    for _ in 0..50 {
        let d = agent.act(&CELL, &ALL).unwrap();
        assert_eq!((d.action, d.choice), (1, Choice::NoNode));
    }
    // A tried action better than the initial Q wins, and is exploited.
    try_action(&mut agent, 2, 0.9);
    let d = agent.act(&CELL, &ALL).unwrap();
    assert_eq!(d.action, 2);
    assert!(matches!(d.choice, Choice::Exploited { .. }));
    assert_eq!(agent.act_greedy(&CELL, &ALL).unwrap().action, 2);
    // Infeasible actions never compete.
    let d = agent.act(&CELL, &[true, true, false]).unwrap();
    assert_eq!((d.action, d.choice), (1, Choice::NoNode));
}

#[test]
fn direct_code_access_ignores_the_option() {
    // One node, for action 1 at Q 0.9; the two untried actions would count at 0.95 and win
    // if the option reached direct code access.
    let decisions = |untried| {
        let mut p = TdFalconParams::project_default();
        p.selection.untried_actions = untried;
        p.selection.per_action_action_vigilance = 1.0;
        p.td.initial_q = 0.95;
        p.exploration.epsilon_start = 0.0;
        p.exploration.epsilon_floor = 0.0;
        let mut agent = TdFalcon::new(p, 2, 3, 7).unwrap();
        try_action(&mut agent, 1, 0.9);
        let mut out = vec![agent.act_greedy(&CELL, &ALL).unwrap()];
        out.extend((0..20).map(|_| agent.act(&CELL, &ALL).unwrap()));
        out
    };
    let skipped = decisions(UntriedActions::Skipped);
    assert!(skipped.iter().all(|d| d.action == 1), "{skipped:?}");
    assert_eq!(skipped, decisions(UntriedActions::InitialQ));
}
