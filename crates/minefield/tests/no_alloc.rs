//! The agent loop on the real minefield allocates nothing once warm: a counting global
//! allocator (this test binary's own) watches every trial of a `train` run, environment
//! resets and steps included, under the default and paper presets with both selection modes,
//! then greedy evaluation episodes through one `EpisodeRunner`. A trial that commits a node
//! may grow the weight store, so only trials that commit none are held to zero (most are,
//! once the network has its usual size of about 30 nodes).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use minefield::{Minefield, MinefieldConfig, Move, STATE_WIDTH};
use tdfalcon::agent::{EpisodeRunner, Mode, Selection, TdFalcon, TdFalconParams, train};

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // `try_with`: the thread-locals may be gone while a thread shuts down.
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        }
    });
}

// SAFETY: every call is passed on to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn allocations<T>(f: impl FnOnce() -> T) -> (T, u64) {
    ALLOCATIONS.with(|n| n.set(0));
    COUNTING.with(|on| on.set(true));
    let out = f();
    COUNTING.with(|on| on.set(false));
    (out, ALLOCATIONS.with(Cell::get))
}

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
                let count = ALLOCATIONS.with(|n| n.replace(0));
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
            params.selection = selection;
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
