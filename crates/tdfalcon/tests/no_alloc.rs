//! A warm agent's `act` and `learn` allocate nothing: a counting global allocator (this test
//! binary's own, since a `#[global_allocator]` is per binary) watches steps of the agent loop
//! (act in `s'`, then learn the transition into it) under the default and paper presets, each
//! with direct code access and per-action evaluation; and whole episodes of the library's loop
//! (`train`, and `EpisodeRunner` evaluating), environment steps included, on a task that
//! itself allocates nothing (the minefield's own test does the same on the real task). Not covered: direct code access with
//! match tracking, and the knowledge mechanisms (`--preset knowledge`), whose exploring steps
//! allocate.
//! A step that commits a node may grow the weight store, so only steps that commit none are
//! held to zero; most steps are of that kind once the network has its usual size.

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use tdfalcon::agent::{EpisodeRunner, Mode, Selection, TdFalconParams, Transition, train};
use tdfalcon::env::{EnvError, Environment, Observation, Step};
use tdfalcon::synthetic::Shape;
use tdfalcon_testkit::{CountingAllocator, allocations, take_count};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

const SHAPE: Shape = Shape {
    readings: 5,
    categories: 8,
    actions: 5,
};

/// Runs the loop for `steps` steps and returns (steps checked, allocations in them).
fn check(params: TdFalconParams, nodes: usize) -> (usize, u64) {
    let mut agent = SHAPE.random_agent(params, nodes, 7).unwrap();
    let mut rng = Pcg64Mcg::seed_from_u64(9);
    let states: Vec<Vec<f32>> = (0..48).map(|_| SHAPE.random_state(&mut rng)).collect();
    let mask = [true, true, false, true, true];
    let mut state = 0usize;
    let mut decision = agent.act(&states[state], &mask).unwrap();
    let (mut checked, mut allocated) = (0, 0);
    for step in 0..3000 {
        let next = rng.random_range(0..states.len());
        let reward = [0.0, 0.5, 1.0][rng.random_range(0..3)];
        let terminated = rng.random_range(0..8) == 0;
        let before = agent.node_count();
        let ((), count) = allocations(|| {
            let next_decision = agent.act(&states[next], &mask).unwrap();
            agent
                .learn(&Transition {
                    state: &states[state],
                    action: decision.action,
                    reward,
                    next_state: &states[next],
                    next_mask: &mask,
                    terminated,
                    next_action: Some(next_decision.action),
                    decided_by: decision.deciding_node(),
                })
                .unwrap();
            decision = next_decision;
        });
        agent.end_step();
        if terminated {
            agent.end_trial();
        }
        state = next;
        // The first steps warm the per-thread buffers.
        if step >= 10 && agent.node_count() == before {
            checked += 1;
            allocated += count;
        }
    }
    (checked, allocated)
}

/// The default and paper presets, each with direct code access and per-action evaluation,
/// exploring half the time so that both the exploiting and the exploring `act` run.
fn configurations() -> Vec<(&'static str, Selection, TdFalconParams)> {
    let mut out = Vec::new();
    for (name, preset) in [
        ("default", TdFalconParams::default()),
        ("paper", TdFalconParams::paper()),
    ] {
        for selection in [Selection::DirectCodeAccess, Selection::PerActionEvaluation] {
            let mut params = preset.clone();
            params.selection.mode = selection;
            params.exploration.epsilon_start = 0.5;
            params.exploration.epsilon_decay = 0.0;
            params.exploration.epsilon_floor = 0.5;
            out.push((name, selection, params));
        }
    }
    out
}

#[test]
fn a_warm_agent_allocates_nothing_in_act_or_learn() {
    for (name, selection, params) in configurations() {
        let (checked, allocated) = check(params, 32);
        assert!(
            checked >= 500,
            "{name} {selection:?}: only {checked} steps checked"
        );
        assert_eq!(
            allocated, 0,
            "{name} {selection:?}: {allocated} allocations in {checked} warm steps"
        );
    }
}

/// A task on [`SHAPE`]'s states: each step jumps to a random one of a fixed set, rewards 0,
/// ½ or 1, ends in an absorbing state one time in eight, or after 30 steps. Writing a stored
/// state into the caller's buffer allocates nothing, so every allocation counted below is the
/// loop's or the agent's.
struct Jumps {
    states: Vec<Vec<f32>>,
    rng: Pcg64Mcg,
    steps: u32,
}

const JUMPS_MASK: [bool; 5] = [true, true, false, true, true];

impl Environment for Jumps {
    type Info = u32;
    fn observation_width(&self) -> usize {
        SHAPE.state_width()
    }
    fn action_count(&self) -> usize {
        SHAPE.actions
    }
    fn reset(&mut self, seed: u64, obs: &mut Observation) -> Result<u32, EnvError> {
        self.rng = Pcg64Mcg::seed_from_u64(seed);
        self.steps = 0;
        let at = self.rng.random_range(0..self.states.len());
        obs.set(&self.states[at], &JUMPS_MASK);
        Ok(self.steps)
    }
    fn step(&mut self, action: usize, obs: &mut Observation) -> Result<Step<u32>, EnvError> {
        if !JUMPS_MASK.get(action).copied().unwrap_or(false) {
            return Err(EnvError::Infeasible { action });
        }
        self.steps += 1;
        let at = self.rng.random_range(0..self.states.len());
        let terminated = self.rng.random_range(0..8) == 0;
        obs.set(
            &self.states[at],
            if terminated { &[false; 5] } else { &JUMPS_MASK },
        );
        Ok(Step {
            reward: [0.0, 0.5, 1.0][self.rng.random_range(0..3)],
            terminated,
            truncated: !terminated && self.steps >= 30,
            info: self.steps,
        })
    }
}

/// Per trial of a [`train`] run: (allocations in the trial, nodes before, nodes after).
fn trial_allocations(params: TdFalconParams, trials: usize) -> Vec<(u64, usize, usize)> {
    let mut agent = SHAPE.random_agent(params, 32, 7).unwrap();
    let mut rng = Pcg64Mcg::seed_from_u64(9);
    let mut env = Jumps {
        states: (0..48).map(|_| SHAPE.random_state(&mut rng)).collect(),
        rng,
        steps: 0,
    };
    let mut trials_seen = Vec::with_capacity(trials);
    let mut nodes = agent.node_count();
    let ((), _) = allocations(|| {
        train(
            &mut agent,
            &mut env,
            trials,
            |t| 1000 + t as u64,
            |_, _, agent| {
                // Read and restart the count: it covers this trial, `train`'s loop included.
                let count = take_count();
                trials_seen.push((count, nodes, agent.node_count()));
                nodes = agent.node_count();
            },
        )
        .unwrap();
    });
    // Greedy evaluation episodes through one runner: nothing grows, so nothing may allocate
    // once the runner's buffers are warm.
    let mut runner = EpisodeRunner::new();
    runner
        .run(&mut agent, &mut env, 1, Mode::Evaluate, |_| {})
        .unwrap();
    for seed in 2..50 {
        let (episode, count) =
            allocations(|| runner.run(&mut agent, &mut env, seed, Mode::Evaluate, |_| {}));
        let steps = episode.unwrap().steps;
        assert_eq!(
            count, 0,
            "evaluation episode {seed}: {count} allocations in {steps} steps"
        );
    }
    trials_seen
}

#[test]
fn the_whole_agent_loop_allocates_nothing_once_warm() {
    for (name, selection, params) in configurations() {
        let trials = trial_allocations(params, 600);
        // The first trials warm the buffers; a trial that commits a node may grow the
        // weight store.
        let warm: Vec<u64> = trials[5..]
            .iter()
            .filter(|(_, before, after)| before == after)
            .map(|&(count, _, _)| count)
            .collect();
        assert!(
            warm.len() >= 300,
            "{name} {selection:?}: only {} trials without a new node",
            warm.len()
        );
        let allocated: u64 = warm.iter().sum();
        assert_eq!(
            allocated,
            0,
            "{name} {selection:?}: {allocated} allocations in {} warm trials",
            warm.len()
        );
    }
}

/// The counting allocator is installed and counts: otherwise every count above would be a
/// vacuous 0.
#[test]
fn the_counter_sees_an_allocation() {
    let ((), count) = allocations(|| drop(std::hint::black_box(vec![1u8; 16])));
    assert_eq!(count, 1);
}
