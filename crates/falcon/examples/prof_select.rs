//! Profiling helper: repeated action selection on a 10 000-node network.
use falcon::agent::TdFalconParams;
use falcon::synthetic::{random_agent, random_state};
use rand::SeedableRng;
fn main() {
    let agent = random_agent(TdFalconParams::paper(), 10_000, 1).unwrap();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(2);
    let s = random_state(&mut rng);
    let t = std::time::Instant::now();
    let mut acc = 0;
    for _ in 0..2000 {
        acc += agent.greedy_action(&s, &[true; 5]).unwrap().unwrap().0;
    }
    println!("{acc} {:?} per call", t.elapsed() / 2000);
}
