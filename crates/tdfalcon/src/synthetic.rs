//! Synthetic networks of a chosen size, for benchmarks (`cargo bench`, `tdfalcon bench`).

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::agent::{AgentError, TdFalcon, TdFalconParams};

/// The minefield's widths: 18 state elements (5 complement-coded sonars and an 8-way one-hot
/// bearing) and 5 actions.
pub const MINEFIELD_STATE_WIDTH: usize = 18;
/// The minefield's action count.
pub const MINEFIELD_ACTIONS: usize = 5;

/// A random minefield-shaped state: five complement-coded readings and a one-hot bearing.
pub fn random_state(rng: &mut Pcg64Mcg) -> Vec<f32> {
    let mut s = Vec::with_capacity(MINEFIELD_STATE_WIDTH);
    for _ in 0..5 {
        let v: f32 = rng.random();
        s.push(v);
        s.push(1.0 - v);
    }
    let bearing = rng.random_range(0..8);
    s.extend((0..8).map(|i| if i == bearing { 1.0 } else { 0.0 }));
    s
}

/// A TD-FALCON agent with `nodes` random committed nodes of the minefield's widths.
pub fn random_agent(
    params: TdFalconParams,
    nodes: usize,
    seed: u64,
) -> Result<TdFalcon, AgentError> {
    let mut agent = TdFalcon::new(params, MINEFIELD_STATE_WIDTH, MINEFIELD_ACTIONS, seed)?;
    let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x5eed);
    for _ in 0..nodes {
        let s = random_state(&mut rng);
        let mut a = vec![0.0; MINEFIELD_ACTIONS];
        a[rng.random_range(0..MINEFIELD_ACTIONS)] = 1.0;
        let q: f32 = rng.random();
        agent
            .network_mut()
            .commit(&[Some(&s), Some(&a), Some(&[q, 1.0 - q])])?;
    }
    Ok(agent)
}

/// Bytes of the raw weights of `nodes` minefield nodes (18 + 5 + 2 floats each), the baseline
/// for the memory target.
pub fn raw_weight_bytes(nodes: usize) -> usize {
    nodes * (MINEFIELD_STATE_WIDTH + MINEFIELD_ACTIONS + 2) * std::mem::size_of::<f32>()
}
