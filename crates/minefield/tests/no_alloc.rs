//! The agent loop on the real minefield allocates nothing once warm: a counting global
//! allocator (this test binary's own) watches every trial of a `train` run, environment
//! resets and steps included, under the default and paper presets with both selection modes,
//! then greedy evaluation episodes through one `EpisodeRunner`. A trial that commits a node
//! may grow the weight store, so only trials that commit none are held to zero (most are,
//! once the network has its usual size of about 30 nodes).

use minefield::{Minefield, MinefieldConfig, Move, STATE_WIDTH};
use tdfalcon::agent::{EpisodeRunner, Mode, Selection, TdFalcon, TdFalconParams, train};
use tdfalcon_testkit::{CountingAllocator, allocations, take_count};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

struct Counts {
    /// Trials that committed no node, after the first few.
    warm_trials: usize,
    /// Allocations in them.
    allocated: u64,
    nodes: usize,
}

fn check(params: TdFalconParams, trials: usize) -> Counts {
    let mut agent = TdFalcon::new(params, STATE_WIDTH, Move::COUNT, 11).unwrap();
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
    for seed in 2..100 {
        let (episode, count) =
            allocations(|| runner.run(&mut agent, &mut env, seed, Mode::Evaluate, |_| {}));
        let steps = episode.unwrap().steps;
        assert_eq!(
            count, 0,
            "evaluation on field {seed}: {count} allocations in {steps} steps"
        );
    }
    Counts {
        warm_trials,
        allocated,
        nodes: agent.node_count(),
    }
}

#[test]
fn training_and_evaluating_on_the_minefield_allocate_nothing_once_warm() {
    for (name, preset) in [
        ("default", TdFalconParams::default()),
        ("paper", TdFalconParams::paper()),
    ] {
        for selection in [Selection::DirectCodeAccess, Selection::PerActionEvaluation] {
            let mut params = preset.clone();
            params.selection.mode = selection;
            let c = check(params, 400);
            assert!(
                c.warm_trials >= 300,
                "{name} {selection:?}: only {} of 400 trials without a new node ({} nodes)",
                c.warm_trials,
                c.nodes
            );
            assert_eq!(
                c.allocated, 0,
                "{name} {selection:?}: {} allocations in {} warm trials",
                c.allocated, c.warm_trials
            );
        }
    }
}

/// The counting allocator is installed and counts: otherwise every count above would be a
/// vacuous 0.
#[test]
fn the_counter_sees_an_allocation() {
    let ((), count) = allocations(|| drop(std::hint::black_box(vec![1u8; 16])));
    assert_eq!(count, 1);
}
