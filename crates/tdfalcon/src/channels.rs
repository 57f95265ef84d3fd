//! FALCON's three channels (state, action, reward), shared by the agent and the rules: their
//! indices in a network, how a node's Q value is read from its reward weights, and one-hot
//! action vectors.
//!
//! This module sits between [`art`](crate::art) and the two layers above it, so that
//! [`rules`](crate::rules) (which reads and writes FALCON nodes) and
//! [`agent`](crate::agent) (which owns a rule record) agree on the layout without importing
//! each other in both directions: `art ← channels ← rules ← agent`.

use serde::{Deserialize, Serialize};

/// The state channel (the tracked channel).
pub const STATE: usize = 0;
/// The action channel.
pub const ACTION: usize = 1;
/// The reward channel.
pub const REWARD: usize = 2;

/// How a node's Q value is read from its reward weights `(w₁, w₂)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QReadout {
    /// `w₁` (literal).
    First,
    /// The centre of the reward box, `(w₁ + 1 − w₂) / 2`.
    BoxCentre,
}

impl QReadout {
    /// The Q value of reward weights `(w1, w2)`.
    pub fn q(self, w1: f32, w2: f32) -> f32 {
        match self {
            QReadout::First => w1,
            QReadout::BoxCentre => (w1 + 1.0 - w2) / 2.0,
        }
    }
}

/// The one-hot vector `e_index` of `width` elements.
pub fn one_hot(width: usize, index: usize) -> Vec<f32> {
    let mut v = vec![0.0; width];
    if let Some(slot) = v.get_mut(index) {
        *slot = 1.0;
    }
    v
}
