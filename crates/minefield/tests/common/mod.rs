//! `Environment::reset` and `step` as the tests read them: each call writes into a fresh
//! [`Observation`] and hands it back with the rest of its results.

use minefield::{Minefield, TrialInfo};
use tdfalcon::env::{EnvError, Environment, Observation};

/// What a step returned, with the observation it wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Stepped {
    pub observation: Vec<f32>,
    pub action_mask: Vec<bool>,
    pub reward: f32,
    pub terminated: bool,
    pub truncated: bool,
    pub info: TrialInfo,
}

/// `Environment::reset` into a fresh buffer.
#[allow(dead_code)]
pub fn reset(env: &mut Minefield, seed: u64) -> (Observation, TrialInfo) {
    let mut obs = Observation::default();
    let info = env
        .reset(seed, &mut obs)
        .expect("a minefield always resets");
    (obs, info)
}

/// `Environment::step` into a fresh buffer.
#[allow(dead_code)]
pub fn step(env: &mut Minefield, action: usize) -> Result<Stepped, EnvError> {
    let mut obs = Observation::default();
    let s = Environment::step(env, action, &mut obs)?;
    Ok(Stepped {
        observation: obs.state,
        action_mask: obs.action_mask,
        reward: s.reward,
        terminated: s.terminated,
        truncated: s.truncated,
        info: s.info,
    })
}
