//! The agent loop on the real minefield allocates nothing once warm: a counting global
//! allocator (this test binary's own) watches every trial of a `train` run, environment
//! resets and steps included, then greedy evaluation episodes through one `EpisodeRunner`,
//! under every configuration of `tdfalcon_testkit::configurations` (every preset under every
//! selection mode, every option that changes a step's path), with the paper's rules P1, N and
//! P2 inserted so that the knowledge mechanisms have rule nodes to work with. A trial that
//! commits a node may grow the weight store, so only trials that commit none are held to zero
//! (most are, once the network has its usual size of about 30 nodes).

use minefield::{Minefield, MinefieldConfig, Move, STATE_WIDTH};
use tdfalcon::agent::{EpisodeRunner, Mode, Preset, TdFalcon, TdFalconParams, train};
use tdfalcon::rules::parse_rules;
use tdfalcon_testkit::{Configuration, CountingAllocator, allocations, take_count};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

struct Counts {
    /// Trials that committed no node, after the first few.
    warm_trials: usize,
    /// Allocations in them.
    allocated: u64,
    /// Steps of the evaluation episodes, and allocations in them.
    evaluation: (usize, u64),
    nodes: usize,
}

fn check(params: TdFalconParams, trials: usize) -> Counts {
    let mut agent = TdFalcon::new(params, STATE_WIDTH, Move::COUNT, 11).unwrap();
    let schema = minefield::schema();
    for name in ["p1", "n", "p2"] {
        let set = minefield::rule_set(name).unwrap();
        let rules = parse_rules(&schema, set.file, set.text).unwrap();
        agent
            .insert_rules(&schema, &rules, &Preset::Default.insert_options())
            .unwrap();
    }
    let mut env = Minefield::new(MinefieldConfig::default()).unwrap();
    let (mut warm_trials, mut allocated) = (0, 0);
    let mut nodes = agent.node_count();
    let ((), _) = allocations(|| {
        train(
            &mut agent,
            &mut env,
            trials,
            |t| 5000 + t as u64,
            |trial, _, agent| {
                // Read and restart the count: it covers this trial, `train`'s loop included.
                let count = take_count();
                if trial >= 5 && agent.node_count() == nodes {
                    warm_trials += 1;
                    allocated += count;
                }
                nodes = agent.node_count();
            },
        )
        .unwrap();
    });
    let mut runner = EpisodeRunner::new();
    runner
        .run(&mut agent, &mut env, 1, Mode::Evaluate, |_| {})
        .unwrap();
    let mut evaluation = (0, 0);
    for seed in 2..100 {
        let (episode, count) =
            allocations(|| runner.run(&mut agent, &mut env, seed, Mode::Evaluate, |_| {}));
        evaluation.0 += episode.unwrap().steps;
        evaluation.1 += count;
    }
    Counts {
        warm_trials,
        allocated,
        evaluation,
        nodes: agent.node_count(),
    }
}

#[test]
fn training_and_evaluating_on_the_minefield_allocate_nothing_once_warm() {
    let mut failures = Vec::new();
    for Configuration { name, params } in tdfalcon_testkit::configurations() {
        let c = check(params, 400);
        assert!(
            c.warm_trials >= 250,
            "{name}: only {} of 400 trials without a new node ({} nodes)",
            c.warm_trials,
            c.nodes
        );
        if c.allocated != 0 {
            failures.push(format!(
                "{name}: {} allocations in {} warm trials",
                c.allocated, c.warm_trials
            ));
        }
        let (steps, allocated) = c.evaluation;
        if allocated != 0 {
            failures.push(format!(
                "{name}: {allocated} allocations in {steps} evaluation steps"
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
