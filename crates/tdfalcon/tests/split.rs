//! State splitting (`split`): a new node covers every state, a node's box is cut where the TD
//! errors of its two parts differ, the nodes partition the state space, and what splitting
//! needs is checked.

mod q_table;

use tdfalcon::agent::{AgentFile, Format, TdFalcon, TdFalconParams, Transition};

const ALL: [bool; 2] = [true, true];

/// One numeric attribute, complement coded.
fn state(x: f32) -> [f32; 2] {
    [x, 1.0 - x]
}

/// Worked-out steps (`Q` becomes the target, discount 1) with splitting on: two bins (the
/// one candidate cut is the middle of a side), a test every 20 updates, statistic 3.
fn params() -> TdFalconParams {
    let mut p = q_table::unit_step_params();
    p.state.vigilance = 0.0;
    p.performance.coverage = 1.0;
    p.split.statistic = 3.0;
    p.split.bins = 2;
    p.split.interval = 20;
    p.split.narrowest = 0.01;
    p
}

/// A one-step episode at `s` taking `action` of an agent with `actions` actions (at most 2),
/// paying `reward`.
fn ending_of(s: &[f32; 2], actions: usize, action: usize, reward: f32) -> Transition<'_> {
    Transition {
        state: s,
        action,
        reward,
        next_state: s,
        next_mask: &ALL[..actions],
        terminated: true,
        next_action: None,
        decided_by: None,
    }
}

/// [`ending_of`] the single action.
fn ending(s: &[f32; 2], reward: f32) -> Transition<'_> {
    ending_of(s, 1, 0, reward)
}

/// Endings of action 0 at 0, 0.5, 0.025, 0.525, … (both halves alternately; the `k`-th for
/// `k` in `first..40`), paying `pay(x)`.
fn learn_endings_from(agent: &mut TdFalcon, first: usize, pay: impl Fn(f32) -> f32) {
    let actions = agent.action_count();
    for k in first..40 {
        let x = (k % 2) as f32 * 0.5 + (k / 2) as f32 * 0.025;
        let s = state(x);
        agent.learn(&ending_of(&s, actions, 0, pay(x))).unwrap();
    }
}

/// The 40 endings of [`learn_endings_from`].
fn learn_endings(agent: &mut TdFalcon, pay: impl Fn(f32) -> f32) {
    learn_endings_from(agent, 0, pay);
}

/// Worth 0 below the middle, 1 above.
fn halves(x: f32) -> f32 {
    if x < 0.5 { 0.0 } else { 1.0 }
}

fn box_of(agent: &TdFalcon, node: usize) -> (f32, f32) {
    let w = agent.network().weights(node, 0).unwrap();
    (w[0], 1.0 - w[1])
}

#[test]
fn a_new_node_covers_every_state() {
    let mut agent = TdFalcon::new(params(), 2, 1, 1).unwrap();
    let s = state(0.3);
    agent.learn(&ending(&s, 1.0)).unwrap();
    assert_eq!(agent.node_count(), 1);
    assert_eq!(box_of(&agent, 0), (0.0, 1.0));
    for x in [0.0, 0.3, 0.99, 1.0] {
        assert_eq!(agent.q_value(&state(x), 0).unwrap(), 1.0);
    }
}

#[test]
fn a_box_is_cut_where_the_values_of_its_parts_differ() {
    let mut p = params();
    p.td.learning_rate = 0.1;
    let mut agent = TdFalcon::new(p, 2, 1, 1).unwrap();
    // Worth 0 below the middle, 1 above: the 20 TD errors of each half differ.
    learn_endings(&mut agent, halves);
    assert_eq!(agent.node_count(), 2, "one cut");
    assert_eq!(box_of(&agent, 0), (0.0, 0.5));
    assert_eq!(box_of(&agent, 1), (0.5, 1.0));
    // Each part starts from the node's Q plus its side's mean TD error, then learns its own.
    let (low, high) = (
        agent.q_value(&state(0.2), 0).unwrap(),
        agent.q_value(&state(0.8), 0).unwrap(),
    );
    assert!(low < 0.2 && high > 0.8, "low {low}, high {high}");
    // Each state is answered and learned by the part that holds it alone.
    let s = state(0.9);
    let report = agent.learn(&ending(&s, 1.0)).unwrap();
    assert_eq!(report.node, 1);
    assert_eq!(agent.q_value(&state(0.2), 0).unwrap(), low);
}

#[test]
fn a_state_beside_a_smaller_box_is_learned_by_the_box_that_holds_it() {
    let mut p = params();
    p.td.learning_rate = 0.1;
    let mut agent = TdFalcon::new(p, 2, 1, 1).unwrap();
    let pay = |x: f32| if x < 0.75 { 0.0 } else { 1.0 };
    learn_endings(&mut agent, pay);
    // Then the upper half alone: its quarters differ, so it is cut again.
    for k in 0..40 {
        let x = 0.50625 + (k % 2) as f32 * 0.25 + (k / 2) as f32 * 0.0125;
        let s = state(x);
        agent.learn(&ending(&s, pay(x))).unwrap();
    }
    assert_eq!(agent.node_count(), 3);
    assert_eq!(box_of(&agent, 0), (0.0, 0.5));
    assert_eq!(box_of(&agent, 1), (0.5, 0.75));
    // At 0.49 the smaller box [0.5, 0.75] has the higher choice value and fails coverage;
    // the reset must not raise the state vigilance past the match of [0, 0.5].
    let s = state(0.49);
    let report = agent.learn(&ending(&s, 0.0)).unwrap();
    assert_eq!((report.node, report.committed), (0, false));
    assert_eq!(agent.node_count(), 3);
}

#[test]
fn every_action_of_a_box_is_cut_with_it() {
    let mut p = params();
    p.td.learning_rate = 0.1;
    let mut agent = TdFalcon::new(p, 2, 2, 1).unwrap();
    // Action 1 learns once, at 0.6; then action 0's TD errors cut the box at the middle.
    let s = state(0.6);
    agent.learn(&ending_of(&s, 2, 1, 0.5)).unwrap();
    let q1 = agent.q_value(&s, 1).unwrap();
    learn_endings(&mut agent, halves);
    assert_eq!(agent.node_count(), 4, "both actions' nodes cut");
    for node in 0..4 {
        let (low, high) = box_of(&agent, node);
        assert!(
            (low, high) == (0.0, 0.5) || (low, high) == (0.5, 1.0),
            "node {node}: {low}..{high}"
        );
    }
    // Action 1's part below the cut had no TD error: it keeps the Q; the part above adds the
    // mean of its one TD error there, 0.5 (from the initial Q 0).
    assert_eq!(agent.q_value(&state(0.2), 1).unwrap(), q1);
    assert_eq!(agent.q_value(&state(0.8), 1).unwrap(), q1 + 0.5);
}

#[test]
fn a_node_of_the_box_that_never_had_a_td_error_is_cut_too() {
    let mut p = params();
    p.td.learning_rate = 0.1;
    let mut agent = TdFalcon::new(p, 2, 2, 1).unwrap();
    let s = state(0.1);
    agent.learn(&ending_of(&s, 2, 0, 0.0)).unwrap();
    // Action 1's node, made by a given value: it has no TD errors counted.
    agent.learn_value(&state(0.7), 1, 0.3).unwrap();
    assert_eq!(agent.node_count(), 2);
    // The first ending above stands for the series' first (k = 0), so the cut is due at 40.
    learn_endings_from(&mut agent, 1, halves);
    assert_eq!(agent.node_count(), 4);
    assert_eq!(agent.q_value(&state(0.2), 1).unwrap(), 0.3);
    assert_eq!(agent.q_value(&state(0.8), 1).unwrap(), 0.3);
}

#[test]
fn a_box_whose_parts_are_worth_the_same_is_not_cut() {
    let mut p = params();
    p.td.learning_rate = 0.1;
    let mut agent = TdFalcon::new(p, 2, 1, 1).unwrap();
    // Noisy, but the same on both sides of the middle.
    learn_endings(&mut agent, |x| {
        if ((x * 40.0) as u32).is_multiple_of(2) {
            0.0
        } else {
            1.0
        }
    });
    assert_eq!(agent.node_count(), 1);
}

#[test]
fn a_saved_agent_keeps_its_split_statistics() {
    let mut p = params();
    p.td.learning_rate = 0.1;
    p.split.interval = 30;
    let mut agent = TdFalcon::new(p, 2, 1, 1).unwrap();
    learn_endings(&mut agent, halves);
    assert_eq!(agent.node_count(), 1, "not yet tested");
    for form in [Format::Json, Format::Binary] {
        let bytes = AgentFile::new(agent.clone()).to_bytes(form).unwrap();
        let mut loaded = AgentFile::from_bytes(&bytes).unwrap().agent;
        let mut original = agent.clone();
        learn_endings(&mut loaded, halves);
        learn_endings(&mut original, halves);
        assert_eq!(loaded.node_count(), 2, "{form}: the counts went on");
        assert_eq!(
            AgentFile::new(loaded).to_bytes(Format::Json).unwrap(),
            AgentFile::new(original).to_bytes(Format::Json).unwrap()
        );
    }
}

#[test]
fn splitting_names_the_settings_it_needs() {
    let mut p = params();
    p.state.vigilance = 0.9;
    let e = TdFalcon::new(p, 2, 1, 1).unwrap_err().to_string();
    assert!(e.contains("needs state.vigilance = 0"), "{e}");
    let mut p = params();
    p.performance.coverage = 0.9;
    let e = TdFalcon::new(p, 2, 1, 1).unwrap_err().to_string();
    assert!(e.contains("needs performance.coverage = 1"), "{e}");
    let mut p = params();
    p.split.bins = 1;
    let e = TdFalcon::new(p, 2, 1, 1).unwrap_err().to_string();
    assert!(e.contains("split.bins = 1"), "{e}");
    let e = TdFalcon::new(params(), 3, 1, 1).unwrap_err().to_string();
    assert!(e.contains("even width, got 3"), "{e}");
}

#[test]
fn a_state_that_is_not_complement_coded_is_refused_and_nothing_learns() {
    let mut agent = TdFalcon::new(params(), 2, 1, 1).unwrap();
    let s = [0.3, 0.3];
    let e = agent.learn(&ending(&s, 1.0)).unwrap_err().to_string();
    assert!(e.contains("elements 0 and 1 are 0.3 and 0.3"), "{e}");
    assert_eq!(agent.node_count(), 0);
    let e = agent.learn_value(&s, 0, 0.5).unwrap_err().to_string();
    assert!(e.contains("complement-coded"), "{e}");
    assert_eq!(agent.node_count(), 0);
}

#[test]
fn a_corrupt_split_statistic_is_refused_on_loading() {
    let mut agent = TdFalcon::new(params(), 2, 1, 1).unwrap();
    let s = state(0.3);
    agent.learn(&ending(&s, 1.0)).unwrap();
    let json = serde_json::to_string_pretty(&agent).unwrap();
    // Statistics for two bins under parameters that say four.
    let e = q_table::load_error(&json, "\"bins\": 2", "\"bins\": 4");
    assert!(
        e.contains("node 0's split statistics have 2 bins; 1 attributes of 4 bins need 4"),
        "{e}"
    );
    let e = q_table::load_error(
        &json,
        "\"since_test\": 1",
        "\"since_test\": 1, \"extra\": 2",
    );
    assert!(e.contains("extra"), "{e}");
}
