//! TD-FALCON: hand-computed action read-out and Q update, determinism, a toy task.

use tdfalcon::agent::{
    Choice, Credit, GreedyAction, Mode, Preset, QUpdate, Selection, TdAlgorithm, TdFalcon,
    TdFalconParams, TerminalUpdate, Transition, run_episode, train as train_agent,
};
use tdfalcon::env::{EnvError, Environment, Observation, Step};

fn close(a: f32, b: f32) {
    assert!((a - b).abs() < 1e-6, "{a} != {b}");
}

/// A corridor of `len` cells; state = one-hot position; actions 0 = left, 1 = right.
/// Reaching the right end gives 1 (terminal); 20 steps end the episode (truncated).
struct Corridor {
    len: usize,
    pos: usize,
    steps: usize,
}

impl Corridor {
    fn observe(&self, obs: &mut Observation) {
        obs.state.clear();
        obs.state
            .extend((0..self.len).map(|i| if i == self.pos { 1.0 } else { 0.0 }));
        obs.action_mask.clear();
        obs.action_mask.extend([self.pos > 0, true]);
    }
}

impl Environment for Corridor {
    type Info = usize;
    fn observation_width(&self) -> usize {
        self.len
    }
    fn action_count(&self) -> usize {
        2
    }
    fn reset(&mut self, seed: u64, obs: &mut Observation) -> Result<usize, EnvError> {
        self.pos = (seed as usize) % (self.len - 1);
        self.steps = 0;
        self.observe(obs);
        Ok(self.pos)
    }
    fn step(&mut self, action: usize, obs: &mut Observation) -> Result<Step<usize>, EnvError> {
        if action > 1 {
            return Err(EnvError::ActionOutOfRange { action, count: 2 });
        }
        self.steps += 1;
        self.pos = if action == 0 {
            self.pos.saturating_sub(1)
        } else {
            self.pos + 1
        };
        let success = self.pos == self.len - 1;
        self.observe(obs);
        Ok(Step {
            reward: if success { 1.0 } else { 0.0 },
            terminated: success,
            truncated: !success && self.steps >= 20,
            info: self.pos,
        })
    }
}

#[test]
fn direct_code_access_reads_the_action_out() {
    let mut agent = TdFalcon::new(TdFalconParams::paper(), 2, 3, 1).unwrap();
    let net = agent.network_mut();
    net.commit(&[Some(&[1.0, 0.0]), Some(&[0.0, 1.0, 0.0]), Some(&[0.9, 0.1])])
        .unwrap();
    net.commit(&[Some(&[0.0, 1.0]), Some(&[1.0, 0.0, 0.0]), Some(&[0.2, 0.8])])
        .unwrap();
    // S = (1, 0), A = (1,1,1), R = (1, 0); α = (0.1, 0.001, 0.001), γ = 1/3:
    // node 0: state 1/1.1 = 0.909091, action 1/1.001 = 0.999001, reward 0.9/1.001 = 0.899101
    //         → T = 0.935731; state match 1 ≥ 0.25.
    // node 1: state 0, action 0.999001, reward 0.2/1.001 = 0.199800 → T = 0.399600.
    let s = [1.0, 0.0];
    assert_eq!(agent.direct_access(&s).unwrap(), Some(0));
    // Read-out (1,1,1) ∧ w⁰ = (0, 1, 0): action 1.
    assert_eq!(
        agent.greedy_action(&s, &[true, true, true]).unwrap(),
        Some(GreedyAction { action: 1, node: 0 })
    );
    // With action 1 masked, the feasible weights are 0 and 0: lowest index, action 0.
    assert_eq!(
        agent.greedy_action(&s, &[true, false, true]).unwrap(),
        Some(GreedyAction { action: 0, node: 0 })
    );
    // For S = (0, 1): node 0 has state match 0 < 0.25, node 1 answers with action 0.
    assert_eq!(
        agent.greedy_action(&[0.0, 1.0], &[true; 3]).unwrap(),
        Some(GreedyAction { action: 0, node: 1 })
    );
    close(agent.max_q(&[0.0, 1.0], &[true; 3]).unwrap(), 0.2);
}

#[test]
fn bounded_q_update_by_hand() {
    let mut agent = TdFalcon::new(TdFalconParams::paper(), 2, 2, 1).unwrap();
    let s = [1.0, 0.0];
    // Empty network: Q(s, a) = 0.5 and max Q(s') = 0.5 (the initial Q).
    // TD = 0 + 0.9·0.5 − 0.5 = −0.05; Q_new = 0.5 + 0.5·(−0.05)·(1 − 0.5) = 0.4875.
    let t = Transition {
        state: &s,
        action: 0,
        reward: 0.0,
        next_state: &s,
        next_mask: &[true, true],
        terminated: false,
        next_action: None,
        decided_by: None,
    };
    let r = agent.learn(&t).unwrap();
    close(r.q_old, 0.5);
    close(r.q_new, 0.4875);
    assert!(r.committed);
    assert_eq!(
        agent.network().weights(0, 2).unwrap(),
        vec![0.4875, 1.0 - 0.4875]
    );
    // A terminal success from the same state: Q(s,a) = 0.4875, TD = 1 − 0.4875 = 0.5125,
    // Q_new = 0.4875 + 0.5·0.5125·0.5125 = 0.618828.
    let t = Transition {
        reward: 1.0,
        terminated: true,
        ..t
    };
    let r = agent.learn(&t).unwrap();
    close(r.q_new, 0.4875 + 0.5 * 0.5125 * 0.5125);
    // Reward match (0.4875 + 0.381172)/1 = 0.868672 ≥ 0.5: the node resonates, and fuzzy AND
    // keeps w₁ = min(0.618828, 0.4875) = 0.4875: the ratchet of docs/concepts/td-falcon.md §2.4 mechanism 1.
    assert!(!r.committed);
    close(agent.node_q(0).unwrap(), 0.4875);
    // The other update rules on the same first transition.
    for (rule, expected) in [
        (QUpdate::BoundedBothWays, 0.5 + 0.5 * -0.05 * 0.5),
        (QUpdate::UnboundedClamped, 0.5 + 0.5 * -0.05),
    ] {
        let mut p = TdFalconParams::paper();
        p.td.q_update = rule;
        let agent = TdFalcon::new(p, 2, 2, 1).unwrap();
        close(
            agent
                .td_target(&Transition {
                    reward: 0.0,
                    terminated: false,
                    ..t
                })
                .unwrap()
                .q_new,
            expected,
        );
    }
    // Direct terminal update: Q_new = r.
    let mut p = TdFalconParams::paper();
    p.td.terminal_update = TerminalUpdate::Direct;
    let agent = TdFalcon::new(p, 2, 2, 1).unwrap();
    let target = agent.td_target(&t).unwrap();
    close(target.q_new, 1.0);
    // The TD error behind it: r − Q(s, a) = 1 − 0.5 (the initial Q of an empty network).
    close(target.td_error, 0.5);
}

#[test]
fn bad_transitions_are_errors() {
    let mut agent = TdFalcon::new(TdFalconParams::paper(), 2, 2, 1).unwrap();
    let s = [1.0, 0.0];
    let t = Transition {
        state: &[f32::NAN, 0.0],
        action: 0,
        reward: 0.0,
        next_state: &s,
        next_mask: &[true, true],
        terminated: false,
        next_action: None,
        decided_by: None,
    };
    assert!(agent.learn(&t).unwrap_err().to_string().contains("NaN"));
    assert!(
        agent
            .learn(&Transition {
                state: &s,
                action: 5,
                ..t
            })
            .is_err()
    );
    assert!(
        agent
            .learn(&Transition {
                state: &s,
                reward: 2.0,
                ..t
            })
            .is_err()
    );
    assert!(agent.act(&s, &[false, false]).is_err());
    assert!(agent.act(&s, &[true]).is_err());
    assert!(agent.act(&[0.5], &[true, true]).is_err());
    assert_eq!(agent.node_count(), 0);
}

fn train(params: TdFalconParams, seed: u64, trials: u64) -> (TdFalcon, usize) {
    let mut env = Corridor {
        len: 6,
        pos: 0,
        steps: 0,
    };
    let mut agent = TdFalcon::new(params, 6, 2, seed).unwrap();
    let mut successes = 0;
    for trial in 0..trials {
        let e = run_episode(&mut agent, &mut env, trial, Mode::Learn, |_| {}).unwrap();
        if trial >= trials - 50 && e.terminated {
            successes += 1;
        }
    }
    (agent, successes)
}

#[test]
fn same_seed_same_network() {
    for preset in [TdFalconParams::paper(), TdFalconParams::java_lineage()] {
        let (a, _) = train(preset.clone(), 7, 100);
        let (b, _) = train(preset.clone(), 7, 100);
        assert_eq!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&b).unwrap()
        );
        let (c, _) = train(preset, 8, 100);
        assert_ne!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&c).unwrap()
        );
    }
}

#[test]
fn learns_the_corridor() {
    // A uniformly random feasible policy from cells 0-4 of a 6-cell corridor reaches the end
    // within 20 steps about 62 % of the time (simulated); each variant here learns to walk
    // right, greedily, in at least 45 of 50 episodes. (The Java-lineage
    // preset's whole-node overwrite on a perfect mismatch keeps one action per exact state,
    // which thrashes on this one-hot task, so per-action evaluation is tried with new nodes.)
    let mut variants = vec![TdFalconParams::paper(), TdFalconParams::java_lineage()];
    variants[1].selection.mode = Selection::DirectCodeAccess;
    let mut sarsa = TdFalconParams::paper();
    sarsa.td.algorithm = TdAlgorithm::Sarsa;
    variants.push(sarsa);
    let mut per_action = TdFalconParams::java_lineage();
    per_action.learning.perfect_mismatch = tdfalcon::agent::MismatchLearning::CommitNode;
    variants.push(per_action);
    for mut p in variants {
        p.exploration.epsilon_decay = 0.002;
        let (mut agent, _) = train(p.clone(), 3, 400);
        let mut env = Corridor {
            len: 6,
            pos: 0,
            steps: 0,
        };
        let wins = (0..50)
            .filter(|&s| {
                run_episode(&mut agent, &mut env, s, Mode::Evaluate, |_| {})
                    .unwrap()
                    .terminated
            })
            .count();
        assert!(
            wins >= 45,
            "{:?}/{:?}: {wins}/50 greedy successes",
            p.selection.mode,
            p.td.algorithm
        );
    }
}

#[test]
fn epsilon_decays_linearly_to_its_floor() {
    let mut agent = TdFalcon::new(TdFalconParams::paper(), 2, 2, 1).unwrap();
    close(agent.epsilon(), 0.5);
    agent.end_trial();
    close(agent.epsilon(), 0.4995);
    for _ in 0..2000 {
        agent.end_trial();
    }
    close(agent.epsilon(), 0.005);
}

fn corridor() -> Corridor {
    Corridor {
        len: 6,
        pos: 0,
        steps: 0,
    }
}

#[test]
fn greedy_evaluation_draws_nothing_and_records_nothing() {
    let (trained, _) = train(TdFalconParams::paper(), 3, 60);
    let mut evaluated = trained.clone();
    let mut env = corridor();
    for seed in 0..20 {
        run_episode(&mut evaluated, &mut env, seed, Mode::Evaluate, |_| {}).unwrap();
    }
    // The evaluations left the generator, ε, the trial count and the selection counts alone:
    // the agent is the very same, and goes on learning exactly as the untouched one.
    assert_eq!(
        serde_json::to_string(&evaluated).unwrap(),
        serde_json::to_string(&trained).unwrap()
    );
    let mut untouched = trained;
    for seed in 100..110 {
        let a = run_episode(&mut evaluated, &mut env, seed, Mode::Learn, |_| {}).unwrap();
        let b = run_episode(&mut untouched, &mut env, seed, Mode::Learn, |_| {}).unwrap();
        assert_eq!((a.steps, a.terminated), (b.steps, b.terminated));
    }
    assert_eq!(
        serde_json::to_string(&evaluated).unwrap(),
        serde_json::to_string(&untouched).unwrap()
    );
}

#[test]
fn with_no_node_answering_the_greedy_act_takes_the_lowest_feasible_action() {
    let agent = TdFalcon::new(TdFalconParams::paper(), 2, 3, 1).unwrap();
    let d = agent.act_greedy(&[1.0, 0.0], &[false, true, true]).unwrap();
    assert_eq!((d.action, d.choice), (1, Choice::NoNode));
    assert!(agent.act_greedy(&[1.0, 0.0], &[false; 3]).is_err());
}

#[test]
fn the_credit_goes_to_the_node_named_by_the_transition() {
    // Node 0 claims action 1 is worth 0.9 in S = (1, 0); a terminal failure learned with
    // `decided_by: Some(0)` overwrites its reward weights with the target 0 (direct terminal
    // update), even though another node learns the transition.
    let mut p = TdFalconParams::paper();
    p.td.terminal_update = TerminalUpdate::Direct;
    p.learning.credit_deciding_node = Credit::Terminal;
    let mut agent = TdFalcon::new(p, 2, 3, 1).unwrap();
    agent
        .network_mut()
        .commit(&[Some(&[1.0, 0.0]), Some(&[0.0, 1.0, 0.0]), Some(&[0.9, 0.1])])
        .unwrap();
    let s = [1.0, 0.0];
    let t = Transition {
        state: &s,
        action: 2,
        reward: 0.0,
        next_state: &s,
        next_mask: &[true; 3],
        terminated: true,
        next_action: None,
        decided_by: None,
    };
    // Without a deciding node nothing is credited.
    let mut plain = agent.clone();
    plain.learn(&t).unwrap();
    close(plain.node_q(0).unwrap(), 0.9);
    let r = agent
        .learn(&Transition {
            decided_by: Some(0),
            ..t
        })
        .unwrap();
    assert_ne!(r.node, 0);
    close(agent.node_q(0).unwrap(), 0.0);
}

#[test]
fn the_library_training_loop_is_run_episode_in_sequence() {
    let mut looped = TdFalcon::new(TdFalconParams::paper(), 6, 2, 5).unwrap();
    let mut trained = looped.clone();
    let (mut env, mut env2) = (corridor(), corridor());
    let mut steps = Vec::new();
    for t in 0..30 {
        steps.push(
            run_episode(&mut looped, &mut env, 7 + t, Mode::Learn, |_| {})
                .unwrap()
                .steps,
        );
    }
    let mut seen = Vec::new();
    train_agent(
        &mut trained,
        &mut env2,
        30,
        |t| 7 + t as u64,
        |t, e, _| seen.push((t, e.steps)),
    )
    .unwrap();
    assert_eq!(seen, steps.into_iter().enumerate().collect::<Vec<_>>());
    assert_eq!(
        serde_json::to_string(&looped).unwrap(),
        serde_json::to_string(&trained).unwrap()
    );
}

#[test]
fn presets_parse_by_name() {
    assert_eq!(
        "java-lineage".parse::<Preset>().unwrap(),
        Preset::JavaLineage
    );
    let e = "papr".parse::<Preset>().unwrap_err().to_string();
    assert!(
        e.contains("unknown preset `papr`") && e.contains("java-lineage"),
        "{e}"
    );
    assert_eq!(
        Preset::Default
            .insert_options()
            .translation
            .not_equal_margin,
        0.5
    );
    assert_eq!(
        Preset::Paper.insert_options().translation.not_equal_margin,
        1.0
    );
}

#[test]
fn deserializing_an_agent_checks_it() {
    let agent = TdFalcon::new(TdFalconParams::paper(), 2, 2, 1).unwrap();
    let json = serde_json::to_string(&agent).unwrap();
    assert!(serde_json::from_str::<TdFalcon>(&json).is_ok());
    let bad = json.replace("\"learning_rate\":0.5", "\"learning_rate\":1.5");
    assert_ne!(bad, json);
    let e = serde_json::from_str::<TdFalcon>(&bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("learning_rate = 1.5"), "{e}");
    let bad = json.replace("\"epsilon\":0.5", "\"epsilon\":2.0");
    assert_ne!(bad, json);
    let e = serde_json::from_str::<TdFalcon>(&bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("epsilon 2 is not in [0, 1]"), "{e}");
}

#[test]
fn direct_access_with_match_tracking_is_the_literal_search() {
    // Two nodes for S = (0.6, 0.4) (|S| = 1), A = (1, 1), R = (1, 0), performance vigilances
    // (ρˢ = 0.5, 0, ρʳ = 0.9); α = (0.1, 0.001, 0.001), γ = 1/3:
    //   node 0: wˢ = (0.6, 0.4) (mˢ = 1), wʳ = (0.85, 0.15) (mʳ = 0.85 < 0.9: fails);
    //           T = (1/1.1 + 1/1.001 + 0.85/1.001)/3 = 0.919
    //   node 1: wˢ = (0.5, 0) (mˢ = 0.5), wʳ = (0.9, 0.1) (mʳ = 0.9: qualifies);
    //           T = (0.5/0.6 + 1/1.001 + 0.9/1.001)/3 = 0.910
    // Fixed vigilances: node 1 answers. The literal search tries node 0 first and resets it
    // with mˢ = 1: a perfect mismatch, so no node answers.
    let mut p = TdFalconParams::paper();
    p.performance.state_vigilance = Some(0.5);
    p.performance.reward_vigilance = 0.9;
    let mut agent = TdFalcon::new(p.clone(), 2, 2, 1).unwrap();
    let net = agent.network_mut();
    net.commit(&[Some(&[0.6, 0.4]), Some(&[1.0, 0.0]), Some(&[0.85, 0.15])])
        .unwrap();
    net.commit(&[Some(&[0.5, 0.0]), Some(&[0.0, 1.0]), Some(&[0.9, 0.1])])
        .unwrap();
    let s = [0.6, 0.4];
    assert_eq!(agent.direct_access(&s).unwrap(), Some(1));
    p.selection.mode = Selection::DirectCodeAccessMatchTracking;
    let mut literal = TdFalcon::new(p, 2, 2, 1).unwrap();
    *literal.network_mut() = agent.network().clone();
    assert_eq!(literal.direct_access(&s).unwrap(), None);
    let d = literal.act_greedy(&s, &[true, true]).unwrap();
    assert_eq!(d.choice, Choice::NoNode);
}

/// `learning_step` (the step of `run_episode` and of the Python binding's fused `step`) is
/// `act` in the state reached, then `learn` with that action and the deciding node, then
/// `end_step`: the same agent, bit for bit, as those calls by hand; and a reward outside
/// [0, 1] is refused before anything changes (no random draw, no selection counted).
#[test]
fn learning_step_is_act_then_learn_and_refuses_a_bad_reward_first() {
    use tdfalcon::agent::{Outcome, learning_step};
    let mut by_step = TdFalcon::new(TdFalconParams::default(), 3, 2, 9).unwrap();
    let mut by_hand = by_step.clone();
    let (s0, s1) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
    let mask = [true, true];
    let bytes = |a: &TdFalcon| serde_json::to_vec(a).unwrap();
    for (reward, terminated, truncated) in
        [(0.5, false, false), (1.0, true, false), (0.2, false, true)]
    {
        let d = by_step.act(&s0, &mask).unwrap();
        assert_eq!(by_hand.act(&s0, &mask).unwrap(), d);
        let outcome = Outcome {
            reward,
            next_state: &s1,
            next_mask: &mask,
            terminated,
            truncated,
        };
        let before = bytes(&by_step);
        let bad = Outcome {
            reward: 1.5,
            ..outcome
        };
        assert!(learning_step(&mut by_step, &s0, d, &bad).is_err());
        assert_eq!(
            bytes(&by_step),
            before,
            "a refused reward changed the agent"
        );
        let next = learning_step(&mut by_step, &s0, d, &outcome).unwrap();
        let hand_next = (!terminated && !truncated).then(|| by_hand.act(&s1, &mask).unwrap());
        by_hand
            .learn(&Transition {
                state: &s0,
                action: d.action,
                reward,
                next_state: &s1,
                next_mask: &mask,
                terminated,
                next_action: hand_next.map(|d| d.action),
                decided_by: d.deciding_node(),
            })
            .unwrap();
        by_hand.end_step();
        assert_eq!(next, hand_next);
        assert_eq!(bytes(&by_step), bytes(&by_hand));
    }
}
