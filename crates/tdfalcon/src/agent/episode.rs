//! Running an agent on an environment: one episode (sense, act, learn), and a run of
//! training episodes. This is the one agent loop of the project: the `tdfalcon` command, its
//! examples and the Python binding all call it.

use thiserror::Error;

use super::td_falcon::{AgentError, Choice, Decision, TdFalcon, Transition};
use crate::env::Environment;

/// Whether an episode learns or only follows the greedy policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// ε-greedy, learning every transition, ε decayed at the end.
    Learn,
    /// Greedy ([`TdFalcon::act_greedy`]: no random draw, no selection counted, the lowest
    /// feasible action where no node answers), no learning: the agent is left unchanged.
    Evaluate,
}

/// One step of an episode, for replays and diagnostics.
#[derive(Debug, Clone)]
pub struct StepRecord<I> {
    /// The state the action was taken in.
    pub state: Vec<f32>,
    /// The action taken.
    pub action: usize,
    /// How it was chosen.
    pub choice: Choice,
    /// The reward received.
    pub reward: f32,
    /// The environment's information after the step.
    pub info: I,
}

/// What an episode did.
#[derive(Debug, Clone)]
pub struct Episode<I> {
    /// Steps taken.
    pub steps: usize,
    /// Sum of rewards.
    pub total_reward: f32,
    /// Ended in an absorbing state.
    pub terminated: bool,
    /// Cut short by a time limit.
    pub truncated: bool,
    /// The environment's information at the start.
    pub first_info: I,
    /// The environment's information at the end.
    pub last_info: I,
}

/// Run one episode from `seed`. `on_step` sees every step (pass `|_| {}` when not needed).
pub fn run_episode<E: Environment>(
    agent: &mut TdFalcon,
    env: &mut E,
    seed: u64,
    mode: Mode,
    mut on_step: impl FnMut(StepRecord<E::Info>),
) -> Result<Episode<E::Info>, AgentError> {
    let reset = env.reset(seed);
    let first_info = reset.info.clone();
    let mut state = reset.observation;
    let mut decision = choose(agent, &state, &reset.action_mask, mode)?;
    let mut steps = 0;
    let mut total_reward = 0.0;
    loop {
        let step = env.step(decision.action)?;
        steps += 1;
        total_reward += step.reward;
        let done = step.terminated || step.truncated;
        let next = if done {
            None
        } else {
            Some(choose(agent, &step.observation, &step.action_mask, mode)?)
        };
        if mode == Mode::Learn {
            agent.learn(&Transition {
                state: &state,
                action: decision.action,
                reward: step.reward,
                next_state: &step.observation,
                next_mask: &step.action_mask,
                terminated: step.terminated,
                next_action: next.map(|d| d.action),
                decided_by: decision.deciding_node(),
            })?;
            agent.end_step();
        }
        on_step(StepRecord {
            state: std::mem::take(&mut state),
            action: decision.action,
            choice: decision.choice,
            reward: step.reward,
            info: step.info.clone(),
        });
        match next {
            Some(d) => {
                decision = d;
                state = step.observation;
            }
            None => {
                if mode == Mode::Learn {
                    agent.end_trial();
                }
                return Ok(Episode {
                    steps,
                    total_reward,
                    terminated: step.terminated,
                    truncated: step.truncated,
                    first_info,
                    last_info: step.info,
                });
            }
        }
    }
}

fn choose(
    agent: &mut TdFalcon,
    state: &[f32],
    mask: &[bool],
    mode: Mode,
) -> Result<Decision, AgentError> {
    match mode {
        Mode::Learn => agent.act(state, mask),
        Mode::Evaluate => agent.act_greedy(state, mask),
    }
}

/// A trial of a [`train`] run failed.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("trial {}: {source}", .trial + 1)]
pub struct TrialError {
    /// The trial's index in the run (0 for the first; the message counts from 1).
    pub trial: usize,
    /// What went wrong.
    #[source]
    pub source: AgentError,
}

/// Train for `trials` learning episodes: trial `t` (0-based) starts from `seed_of(t)`, and
/// `after(t, &episode, &agent)` sees each one as it ends (for tallies, checkpoints, progress).
pub fn train<E: Environment>(
    agent: &mut TdFalcon,
    env: &mut E,
    trials: usize,
    mut seed_of: impl FnMut(usize) -> u64,
    mut after: impl FnMut(usize, &Episode<E::Info>, &TdFalcon),
) -> Result<(), TrialError> {
    for trial in 0..trials {
        let episode = run_episode(agent, env, seed_of(trial), Mode::Learn, |_| {})
            .map_err(|source| TrialError { trial, source })?;
        after(trial, &episode, agent);
    }
    Ok(())
}
