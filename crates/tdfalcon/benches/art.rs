//! Action selection and learning at growing network sizes, minefield widths (18, 5, 2).
//! Run: `cargo bench -p tdfalcon --bench art`.

use divan::Bencher;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use tdfalcon::agent::{Selection, TdFalconParams};
use tdfalcon::synthetic::Shape;

const SIZES: [usize; 5] = [10, 100, 1_000, 10_000, 100_000];

/// The minefield's shape (`minefield::synthetic_shape()`; the core cannot depend on the task):
/// five complement-coded sonars, an eight-way bearing, five moves.
const SHAPE: Shape = Shape {
    readings: 5,
    categories: 8,
    actions: 5,
};

fn main() {
    for nodes in SIZES {
        let agent = SHAPE
            .random_agent(TdFalconParams::paper(), nodes, 1)
            .unwrap();
        let ratio =
            agent.network().weight_heap_bytes() as f64 / SHAPE.raw_weight_bytes(nodes) as f64;
        println!("memory at {nodes:>6} nodes: {ratio:.3}x the raw weight bytes");
    }
    divan::main();
}

fn selection_params(selection: Selection) -> TdFalconParams {
    let mut p = TdFalconParams::paper();
    p.selection.mode = selection;
    p
}

fn bench_selection(bencher: Bencher, nodes: usize, selection: Selection) {
    let agent = SHAPE
        .random_agent(selection_params(selection), nodes, 1)
        .unwrap();
    let mut rng = Pcg64Mcg::seed_from_u64(2);
    let states: Vec<Vec<f32>> = (0..64).map(|_| SHAPE.random_state(&mut rng)).collect();
    let mask = [true; SHAPE.actions];
    let mut i = 0;
    bencher.bench_local(|| {
        i = (i + 1) % states.len();
        agent.greedy_action(&states[i], &mask).unwrap()
    });
}

/// One greedy action selection by direct code access (one pass over the nodes).
#[divan::bench(args = SIZES)]
fn select_direct_access(bencher: Bencher, nodes: usize) {
    bench_selection(bencher, nodes, Selection::DirectCodeAccess);
}

/// One greedy action selection by per-action evaluation (all five actions in one pass).
#[divan::bench(args = SIZES)]
fn select_per_action(bencher: Bencher, nodes: usize) {
    bench_selection(bencher, nodes, Selection::PerActionEvaluation);
}

/// One learning step: the TD target (two queries) and a learning presentation (search with
/// match tracking, then learn or commit). The agent is cloned per sample so it stays the
/// same size.
#[divan::bench(args = SIZES, sample_count = 20, sample_size = 20)]
fn learn(bencher: Bencher, nodes: usize) {
    let agent = SHAPE
        .random_agent(TdFalconParams::paper(), nodes, 1)
        .unwrap();
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    let states: Vec<Vec<f32>> = (0..64).map(|_| SHAPE.random_state(&mut rng)).collect();
    let mask = [true; SHAPE.actions];
    let mut i = 0;
    bencher
        .with_inputs(|| agent.clone())
        .bench_local_refs(|agent| {
            i = (i + 1) % (states.len() - 1);
            agent.learn(&SHAPE.transition(&states, i, &mask)).unwrap()
        });
}
