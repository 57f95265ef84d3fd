//! Synthetic networks of a chosen size, for benchmarks (`cargo bench`, `tdfalcon bench`).
//!
//! The core knows no task: the caller gives the [`Shape`] of the states (the minefield's is
//! `minefield::synthetic_shape()`).

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::agent::{AgentError, TdFalcon, TdFalconParams, Transition};
use crate::channels::one_hot;

/// The shape of synthetic states: `readings` complement-coded numbers followed by a one-hot
/// group of `categories`, and `actions` actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shape {
    /// Complement-coded readings (2 elements each).
    pub readings: usize,
    /// Width of the one-hot group.
    pub categories: usize,
    /// Number of actions.
    pub actions: usize,
}

impl Shape {
    /// Width of a state.
    pub fn state_width(&self) -> usize {
        2 * self.readings + self.categories
    }

    /// Bytes of the raw weights of `nodes` nodes (state, action and 2 reward floats each), the
    /// baseline for the memory target.
    pub fn raw_weight_bytes(&self, nodes: usize) -> usize {
        nodes * (self.state_width() + self.actions + 2) * std::mem::size_of::<f32>()
    }

    /// A random state: each reading uniform in [0, 1) with its complement, one category.
    pub fn random_state(&self, rng: &mut Pcg64Mcg) -> Vec<f32> {
        let mut s = Vec::with_capacity(self.state_width());
        for _ in 0..self.readings {
            let v: f32 = rng.random();
            s.push(v);
            s.push(1.0 - v);
        }
        let category = rng.random_range(0..self.categories.max(1));
        s.extend(one_hot(self.categories, category));
        s
    }

    /// A TD-FALCON agent with `nodes` random committed nodes of this shape.
    pub fn random_agent(
        &self,
        params: TdFalconParams,
        nodes: usize,
        seed: u64,
    ) -> Result<TdFalcon, AgentError> {
        let mut agent = TdFalcon::new(params, self.state_width(), self.actions, seed)?;
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x5eed);
        for _ in 0..nodes {
            let s = self.random_state(&mut rng);
            let a = one_hot(self.actions, rng.random_range(0..self.actions.max(1)));
            let q: f32 = rng.random();
            agent
                .network_mut()
                .commit(&[Some(&s), Some(&a), Some(&[q, 1.0 - q])])?;
        }
        Ok(agent)
    }

    /// The benchmarks' learning step `i`: from `states[i]` to `states[i + 1]` (cyclically)
    /// with action `i mod actions`, reward 0, not terminal, every action feasible (`mask`).
    pub fn transition<'a>(
        &self,
        states: &'a [Vec<f32>],
        i: usize,
        mask: &'a [bool],
    ) -> Transition<'a> {
        let n = states.len().max(1);
        Transition {
            state: &states[i % n],
            action: i % self.actions.max(1),
            reward: 0.0,
            next_state: &states[(i + 1) % n],
            next_mask: mask,
            terminated: false,
            next_action: None,
            decided_by: None,
        }
    }
}
