//! TD-FALCON: hand-computed action read-out and Q update, determinism, a toy task.

use tdfalcon::agent::{
    Mode, QUpdate, Selection, TdAlgorithm, TdFalcon, TdFalconParams, TerminalUpdate, Transition,
    run_episode,
};
use tdfalcon::env::{EnvError, Environment, Reset, Step};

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
    fn obs(&self) -> Vec<f32> {
        (0..self.len)
            .map(|i| if i == self.pos { 1.0 } else { 0.0 })
            .collect()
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
    fn reset(&mut self, seed: u64) -> Reset<usize> {
        self.pos = (seed as usize) % (self.len - 1);
        self.steps = 0;
        Reset {
            observation: self.obs(),
            action_mask: vec![self.pos > 0, true],
            info: self.pos,
        }
    }
    fn step(&mut self, action: usize) -> Result<Step<usize>, EnvError> {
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
        Ok(Step {
            observation: self.obs(),
            reward: if success { 1.0 } else { 0.0 },
            terminated: success,
            truncated: !success && self.steps >= 20,
            action_mask: vec![self.pos > 0, true],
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
        Some((1, 0))
    );
    // With action 1 masked, the feasible weights are 0 and 0: lowest index, action 0.
    assert_eq!(
        agent.greedy_action(&s, &[true, false, true]).unwrap(),
        Some((0, 0))
    );
    // For S = (0, 1): node 0 has state match 0 < 0.25, node 1 answers with action 0.
    assert_eq!(
        agent.greedy_action(&[0.0, 1.0], &[true; 3]).unwrap(),
        Some((0, 1))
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
    // keeps w₁ = min(0.618828, 0.4875) = 0.4875: the ratchet of SPEC 2.4 mechanism 1.
    assert!(!r.committed);
    close(agent.node_q(0).unwrap(), 0.4875);
    // The other update rules on the same first transition.
    for (rule, expected) in [
        (QUpdate::BoundedBothWays, 0.5 + 0.5 * -0.05 * 0.5),
        (QUpdate::UnboundedClamped, 0.5 + 0.5 * -0.05),
    ] {
        let mut p = TdFalconParams::paper();
        p.q_update = rule;
        let agent = TdFalcon::new(p, 2, 2, 1).unwrap();
        close(
            agent
                .td_target(&Transition {
                    reward: 0.0,
                    terminated: false,
                    ..t
                })
                .unwrap()
                .1,
            expected,
        );
    }
    // Direct terminal update: Q_new = r.
    let mut p = TdFalconParams::paper();
    p.terminal_update = TerminalUpdate::Direct;
    let agent = TdFalcon::new(p, 2, 2, 1).unwrap();
    close(agent.td_target(&t).unwrap().1, 1.0);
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
    variants[1].selection = Selection::DirectCodeAccess;
    let mut sarsa = TdFalconParams::paper();
    sarsa.algorithm = TdAlgorithm::Sarsa;
    variants.push(sarsa);
    let mut per_action = TdFalconParams::java_lineage();
    per_action.perfect_mismatch = tdfalcon::agent::MismatchLearning::CommitNode;
    variants.push(per_action);
    for mut p in variants {
        p.epsilon_decay = 0.002;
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
            p.selection,
            p.algorithm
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
