//! The environment interface, shaped like Gymnasium's `Env`.
//!
//! `reset(seed)` starts an episode from a seed and returns the first observation;
//! `step(action)` returns the next observation, the reward, and two flags kept apart as in
//! Gymnasium: `terminated` (the episode reached an absorbing state, e.g. target or mine) and
//! `truncated` (it was cut short, e.g. by a step limit, and the state is *not* absorbing, so a
//! learner must still bootstrap from it). Both carry the mask of feasible actions for the next
//! decision, so an agent never has to guess which moves are allowed.

use thiserror::Error;

/// What `reset` returns: the first observation of an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Reset<I> {
    /// The encoded state, every value in [0, 1].
    pub observation: Vec<f32>,
    /// `action_mask[a]` is true when action `a` may be taken now.
    pub action_mask: Vec<bool>,
    /// Environment-specific extra information.
    pub info: I,
}

/// What `step` returns.
#[derive(Debug, Clone, PartialEq)]
pub struct Step<I> {
    /// The encoded next state, every value in [0, 1].
    pub observation: Vec<f32>,
    /// The reward for the transition, in [0, 1] for the learners of this crate.
    pub reward: f32,
    /// The episode ended in an absorbing state (no bootstrapping from `observation`).
    pub terminated: bool,
    /// The episode was cut short (a time limit); `observation` is not absorbing.
    pub truncated: bool,
    /// Feasible actions in the next state.
    pub action_mask: Vec<bool>,
    /// Environment-specific extra information.
    pub info: I,
}

/// Errors an environment can report.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EnvError {
    /// The action index is not one of the environment's actions.
    #[error("action {action} is out of range: the environment has {count} actions")]
    ActionOutOfRange {
        /// The action asked for.
        action: usize,
        /// How many actions there are.
        count: usize,
    },
    /// The action is masked out in the current state.
    #[error("action {action} is not feasible in the current state")]
    Infeasible {
        /// The action asked for.
        action: usize,
    },
    /// `step` was called before `reset` or after the episode ended.
    #[error("the episode is over (or was never started): call reset first")]
    EpisodeOver,
}

/// A reinforcement-learning task with a fixed-width observation and a discrete action set.
pub trait Environment {
    /// Extra information returned with every observation (outcome, counters, ...).
    type Info: Clone + std::fmt::Debug;

    /// Width of the observation vector.
    fn observation_width(&self) -> usize;

    /// Number of discrete actions.
    fn action_count(&self) -> usize;

    /// Start a new episode; the same seed gives the same episode.
    fn reset(&mut self, seed: u64) -> Reset<Self::Info>;

    /// Take `action` in the current state.
    fn step(&mut self, action: usize) -> Result<Step<Self::Info>, EnvError>;
}
