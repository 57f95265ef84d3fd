//! A warm agent's `act` and `learn` allocate nothing: a counting global allocator (this test
//! binary's own, since a `#[global_allocator]` is per binary) watches steps of the agent loop
//! (act in `s'`, then learn the transition into it) and whole episodes of the library's loop
//! (`train`, and `EpisodeRunner` evaluating), environment steps included, on a task that
//! itself allocates nothing (the minefield's own test does the same on the real task). Every
//! configuration of `tdfalcon_testkit::configurations` is checked (every preset under every
//! selection mode, every option that changes a step's path), on an agent holding rules, so
//! that the knowledge mechanisms have rule nodes to work with.
//! A step that commits a node may grow the weight store, so only steps that commit none are
//! held to zero; most steps are of that kind once the network has its usual size.

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use tdfalcon::agent::{EpisodeRunner, Mode, Preset, TdFalcon, TdFalconParams, Transition, train};
use tdfalcon::env::{EnvError, Environment, Observation, Step};
use tdfalcon::rules::{Role, Schema, parse_rules};
use tdfalcon::synthetic::Shape;
use tdfalcon_testkit::{Configuration, CountingAllocator, allocations, take_count};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

const SHAPE: Shape = Shape {
    readings: 5,
    categories: 8,
    actions: 5,
};

/// Rules over [`SHAPE`]'s states (readings `R0`…`R4`, category `C`, action `M`): positive
/// ones for three categories, a negative one, and one whose antecedent random states seldom
/// satisfy, so that the rule nodes answer in some states and not in others.
const RULES: &str = "\
P0: IF R0 <= 0.6 AND C = c0 THEN M m0 (REWARD = 1)
P1: IF R1 >= 0.3 AND C = c1 THEN M m1 (REWARD = 1)
P3: IF C = c3 THEN M m3 (REWARD = 0.8)
N4: IF R4 >= 0.7 THEN M m4 (REWARD = 0)
S2: IF R2 <= 0.1 AND R3 >= 0.9 THEN M m0 (REWARD = 1)
";

/// [`SHAPE`]'s random agent of `nodes` nodes with [`RULES`] inserted.
fn agent_with_rules(params: TdFalconParams, nodes: usize) -> TdFalcon {
    let mut schema = Schema::builder();
    for r in 0..SHAPE.readings {
        schema = schema.numeric(&format!("R{r}"), Role::State);
    }
    let categories: Vec<String> = (0..SHAPE.categories).map(|c| format!("c{c}")).collect();
    let categories: Vec<&str> = categories.iter().map(String::as_str).collect();
    let actions: Vec<String> = (0..SHAPE.actions).map(|a| format!("m{a}")).collect();
    let actions: Vec<&str> = actions.iter().map(String::as_str).collect();
    let schema = schema
        .categorical("C", Role::State, &categories)
        .categorical("M", Role::Action, &actions)
        .build()
        .unwrap();
    assert_eq!(schema.state_width(), SHAPE.state_width());
    let mut agent = SHAPE.random_agent(params, nodes, 7).unwrap();
    let rules = parse_rules(&schema, "shape.rules", RULES).unwrap();
    agent
        .insert_rules(&schema, &rules, &Preset::Default.insert_options())
        .unwrap();
    assert!(!agent.rule_nodes().is_empty());
    agent
}

/// Runs the loop for `steps` steps and returns (steps checked, allocations in them).
fn check(params: TdFalconParams, nodes: usize) -> (usize, u64) {
    let mut agent = agent_with_rules(params, nodes);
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

/// Every configuration of the testkit, exploring half the time so that both the exploiting
/// and the exploring `act` run.
fn configurations() -> Vec<Configuration> {
    let mut out = tdfalcon_testkit::configurations();
    for c in &mut out {
        c.params.exploration.epsilon_start = 0.5;
        c.params.exploration.epsilon_decay = 0.0;
        c.params.exploration.epsilon_floor = 0.5;
    }
    out
}

#[test]
fn a_warm_agent_allocates_nothing_in_act_or_learn() {
    let mut failures = Vec::new();
    for Configuration { name, params } in configurations() {
        let (checked, allocated) = check(params, 32);
        assert!(checked >= 500, "{name}: only {checked} steps checked");
        if allocated != 0 {
            failures.push(format!(
                "{name}: {allocated} allocations in {checked} warm steps"
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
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

/// Per trial of a [`train`] run: (allocations in the trial, nodes before, nodes after); then
/// of greedy evaluation episodes through one warm runner: (steps, allocations).
type TrialCounts = (Vec<(u64, usize, usize)>, (usize, u64));

fn trial_allocations(params: TdFalconParams, trials: usize) -> TrialCounts {
    let mut agent = agent_with_rules(params, 32);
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
    let mut evaluation = (0, 0);
    for seed in 2..50 {
        let (episode, count) =
            allocations(|| runner.run(&mut agent, &mut env, seed, Mode::Evaluate, |_| {}));
        evaluation.0 += episode.unwrap().steps;
        evaluation.1 += count;
    }
    (trials_seen, evaluation)
}

#[test]
fn the_whole_agent_loop_allocates_nothing_once_warm() {
    let mut failures = Vec::new();
    for Configuration { name, params } in configurations() {
        let (trials, (steps, evaluation)) = trial_allocations(params, 600);
        // The first trials warm the buffers; a trial that commits a node may grow the
        // weight store.
        let warm: Vec<u64> = trials[5..]
            .iter()
            .filter(|(_, before, after)| before == after)
            .map(|&(count, _, _)| count)
            .collect();
        // Without the reward in the choice, most of these random transitions commit a node.
        assert!(
            warm.len() >= 50,
            "{name}: only {} trials without a new node",
            warm.len()
        );
        let allocated: u64 = warm.iter().sum();
        if allocated != 0 {
            failures.push(format!(
                "{name}: {allocated} allocations in {} warm trials",
                warm.len()
            ));
        }
        if evaluation != 0 {
            failures.push(format!(
                "{name}: {evaluation} allocations in {steps} evaluation steps"
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The counting allocator is installed and counts: otherwise every count above would be a
/// vacuous 0.
#[test]
fn the_counter_sees_an_allocation() {
    let ((), count) = allocations(|| drop(std::hint::black_box(vec![1u8; 16])));
    assert_eq!(count, 1);
}
