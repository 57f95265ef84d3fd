//! The environment interface, shaped like Gymnasium's `Env`.
//!
//! `reset(seed, obs)` starts an episode from a seed; `step(action, obs)` takes an action and
//! returns the reward and two flags kept apart as in Gymnasium: `terminated` (the episode
//! reached an absorbing state, e.g. target or mine) and `truncated` (it was cut short, e.g. by
//! a step limit, and the state is *not* absorbing, so a learner must still bootstrap from it).
//!
//! Both write what the agent sees next into an [`Observation`] the caller owns: the encoded
//! state and the mask of feasible actions for the next decision (so an agent never has to
//! guess which moves are allowed). The caller keeps its buffers from step to step, so once
//! they have the environment's width a step allocates nothing; the agent loop
//! ([`run_episode`](crate::agent::run_episode)) keeps two and swaps them.

use thiserror::Error;

/// What the agent sees: the encoded state and the feasible actions in it.
///
/// The caller owns it and the environment overwrites it in [`Environment::reset`] and
/// [`Environment::step`]. Write with [`Observation::set`] (or `clear` and `extend` the
/// vectors): their capacity is kept, so refilling a buffer of the right width allocates
/// nothing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Observation {
    /// The encoded state, every value in [0, 1].
    pub state: Vec<f32>,
    /// `action_mask[a]` is true when action `a` may be taken now.
    pub action_mask: Vec<bool>,
}

impl Observation {
    /// An empty observation with room for `width` state values and `actions` mask entries,
    /// so that the first reset does not allocate either.
    pub fn with_capacity(width: usize, actions: usize) -> Self {
        Self {
            state: Vec::with_capacity(width),
            action_mask: Vec::with_capacity(actions),
        }
    }

    /// An empty observation with room for what `env` writes.
    pub fn for_env<E: Environment + ?Sized>(env: &E) -> Self {
        Self::with_capacity(env.observation_width(), env.action_count())
    }

    /// Replace the state and the mask by copies of `state` and `action_mask` (reusing the
    /// buffers' room).
    pub fn set(&mut self, state: &[f32], action_mask: &[bool]) {
        self.state.clear();
        self.state.extend_from_slice(state);
        self.action_mask.clear();
        self.action_mask.extend_from_slice(action_mask);
    }
}

/// What `step` returns besides the observation it writes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step<I> {
    /// The reward for the transition, in [0, 1] for the learners of this crate.
    pub reward: f32,
    /// The episode ended in an absorbing state (no bootstrapping from the observation).
    pub terminated: bool,
    /// The episode was cut short (a time limit); the observation is not absorbing.
    pub truncated: bool,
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
    /// The environment itself failed (e.g. a simulator or a Python environment raised an
    /// error); the message says how.
    #[error("the environment failed: {0}")]
    Failed(String),
}

/// A reinforcement-learning task with a fixed-width observation and a discrete action set.
///
/// A task writes what the agent sees into the caller's [`Observation`] and returns the rest:
///
/// ```
/// use tdfalcon::agent::{Mode, TdFalcon, TdFalconParams, run_episode};
/// use tdfalcon::env::{EnvError, Environment, Observation, Step};
///
/// /// Cells 0 to 4; the target is cell 4; actions 0 (left) and 1 (right); 20 steps at most.
/// struct Corridor {
///     at: u32,
///     steps: u32,
/// }
///
/// impl Corridor {
///     fn observe(&self, obs: &mut Observation) {
///         let x = self.at as f32 / 4.0;
///         obs.set(&[x, 1.0 - x], &[self.at > 0, true]);
///     }
/// }
///
/// impl Environment for Corridor {
///     type Info = u32;
///     fn observation_width(&self) -> usize {
///         2
///     }
///     fn action_count(&self) -> usize {
///         2
///     }
///     fn reset(&mut self, seed: u64, obs: &mut Observation) -> Result<u32, EnvError> {
///         (self.at, self.steps) = ((seed % 4) as u32, 0);
///         self.observe(obs);
///         Ok(self.at)
///     }
///     fn step(&mut self, action: usize, obs: &mut Observation) -> Result<Step<u32>, EnvError> {
///         self.at = match action {
///             0 => self.at.checked_sub(1).ok_or(EnvError::Infeasible { action })?,
///             1 => self.at + 1,
///             _ => return Err(EnvError::ActionOutOfRange { action, count: 2 }),
///         };
///         self.steps += 1;
///         self.observe(obs);
///         let terminated = self.at == 4;
///         Ok(Step {
///             reward: if terminated { 1.0 } else { 0.0 },
///             terminated,
///             truncated: !terminated && self.steps == 20,
///             info: self.at,
///         })
///     }
/// }
///
/// let mut agent = TdFalcon::new(TdFalconParams::default(), 2, 2, 1)?;
/// let mut env = Corridor { at: 0, steps: 0 };
/// let episode = run_episode(&mut agent, &mut env, 0, Mode::Learn, |_| {})?;
/// assert!(episode.terminated && episode.last_info == 4);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub trait Environment {
    /// Extra information returned with every observation (outcome, counters, ...).
    type Info: Clone + std::fmt::Debug;

    /// Width of the observation's state vector.
    fn observation_width(&self) -> usize;

    /// Number of discrete actions (the length of the action mask).
    fn action_count(&self) -> usize;

    /// Start a new episode and write its first observation into `obs`; the same seed gives
    /// the same episode.
    fn reset(&mut self, seed: u64, obs: &mut Observation) -> Result<Self::Info, EnvError>;

    /// Take `action` in the current state and write the next observation into `obs` (after a
    /// terminal step its mask may be all false).
    fn step(&mut self, action: usize, obs: &mut Observation) -> Result<Step<Self::Info>, EnvError>;
}
