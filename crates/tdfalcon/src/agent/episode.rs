//! Running an agent on an environment: one episode (sense, act, learn), and a run of
//! training episodes. This is the one agent loop of the project: the `tdfalcon` command, its
//! examples and the Python binding all call it.

use std::ops::ControlFlow;

use thiserror::Error;

use super::td_falcon::{AgentError, Choice, Decision, TdFalcon, Transition};
use crate::env::{Environment, Observation};

/// Whether an episode learns or only follows the greedy policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// ε-greedy, learning every transition, ε decayed at the end.
    Learn,
    /// Greedy ([`TdFalcon::act_greedy`]: no random draw, no selection counted, the lowest
    /// feasible action where no node answers), no learning: the agent is left unchanged.
    Evaluate,
}

/// One step of an episode, for replays and diagnostics. It borrows the loop's buffers: copy
/// out what is to be kept.
#[derive(Debug, Clone)]
pub struct StepRecord<'a, I> {
    /// The state the action was taken in.
    pub state: &'a [f32],
    /// The action taken.
    pub action: usize,
    /// How it was chosen.
    pub choice: Choice,
    /// The reward received.
    pub reward: f32,
    /// The environment's information after the step.
    pub info: &'a I,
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
/// Allocates its two observation buffers; a run of episodes reuses them with
/// [`EpisodeRunner`] (as [`train`] does).
pub fn run_episode<E: Environment>(
    agent: &mut TdFalcon,
    env: &mut E,
    seed: u64,
    mode: Mode,
    on_step: impl FnMut(StepRecord<'_, E::Info>),
) -> Result<Episode<E::Info>, AgentError> {
    EpisodeRunner::new().run(agent, env, seed, mode, on_step)
}

/// The agent loop with its two observation buffers (the state acted in and the one the
/// environment writes next), swapped after every step and kept from episode to episode, so
/// that once they have the environment's width a step allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct EpisodeRunner {
    current: Observation,
    next: Observation,
}

impl EpisodeRunner {
    /// A runner with empty buffers (they take the environment's width at the first reset).
    pub fn new() -> Self {
        Self::default()
    }

    /// Run one episode from `seed` (see [`run_episode`]).
    pub fn run<E: Environment>(
        &mut self,
        agent: &mut TdFalcon,
        env: &mut E,
        seed: u64,
        mode: Mode,
        mut on_step: impl FnMut(StepRecord<'_, E::Info>),
    ) -> Result<Episode<E::Info>, AgentError> {
        let Self { current, next } = self;
        let first_info = env.reset(seed, current)?;
        let mut decision = choose(agent, current, mode)?;
        let mut steps = 0;
        let mut total_reward = 0.0;
        loop {
            let step = env.step(decision.action, next)?;
            steps += 1;
            total_reward += step.reward;
            let done = step.terminated || step.truncated;
            let next_decision = match mode {
                Mode::Learn => learning_step(
                    agent,
                    &current.state,
                    decision,
                    &Outcome {
                        reward: step.reward,
                        next_state: &next.state,
                        next_mask: &next.action_mask,
                        terminated: step.terminated,
                        truncated: step.truncated,
                    },
                )?,
                Mode::Evaluate if done => None,
                Mode::Evaluate => Some(agent.act_greedy(&next.state, &next.action_mask)?),
            };
            on_step(StepRecord {
                state: &current.state,
                action: decision.action,
                choice: decision.choice,
                reward: step.reward,
                info: &step.info,
            });
            match next_decision {
                Some(d) => {
                    decision = d;
                    std::mem::swap(current, next);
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
}

/// What the task answered to an action: the input of [`learning_step`].
#[derive(Debug, Clone, Copy)]
pub struct Outcome<'a> {
    /// The reward, in [0, 1].
    pub reward: f32,
    /// The state reached.
    pub next_state: &'a [f32],
    /// The actions feasible there (not read when `terminated`).
    pub next_mask: &'a [bool],
    /// The episode ended in an absorbing state (no bootstrapping).
    pub terminated: bool,
    /// The episode was cut short (a time limit): no next action, but bootstrapped.
    pub truncated: bool,
}

/// One step of the learning loop, after `decision` was taken in `state`: unless the episode
/// ends here, the ε-greedy decision in the state reached; then the transition is learned
/// (with that action as the next one, for SARSA, and the node that decided `decision`) and
/// the step ended. Returns the next decision, `None` when the episode has ended (the caller
/// then ends the trial). The one step of [`run_episode`] and of the Python binding's fused
/// `step`, so the two learn alike to the bit. A reward outside [0, 1] is refused before
/// anything changes.
pub fn learning_step(
    agent: &mut TdFalcon,
    state: &[f32],
    decision: Decision,
    outcome: &Outcome<'_>,
) -> Result<Option<Decision>, AgentError> {
    if !(0.0..=1.0).contains(&outcome.reward) {
        return Err(AgentError::Reward(outcome.reward));
    }
    let next = if outcome.terminated || outcome.truncated {
        None
    } else {
        Some(agent.act(outcome.next_state, outcome.next_mask)?)
    };
    let transition = Transition {
        state,
        action: decision.action,
        reward: outcome.reward,
        next_state: outcome.next_state,
        next_mask: outcome.next_mask,
        terminated: outcome.terminated,
        next_action: next.map(|d| d.action),
        decided_by: decision.deciding_node(),
    };
    // `act` checked the next state when it chose the next action.
    if next.is_some() {
        agent.learn_after_act(&transition)?;
    } else {
        agent.learn(&transition)?;
    }
    agent.end_step();
    Ok(next)
}

fn choose(agent: &mut TdFalcon, obs: &Observation, mode: Mode) -> Result<Decision, AgentError> {
    match mode {
        Mode::Learn => agent.act(&obs.state, &obs.action_mask),
        Mode::Evaluate => agent.act_greedy(&obs.state, &obs.action_mask),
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
    seed_of: impl FnMut(usize) -> u64,
    mut after: impl FnMut(usize, &Episode<E::Info>, &TdFalcon),
) -> Result<(), TrialError> {
    train_while(agent, env, trials, seed_of, |trial, episode, agent| {
        after(trial, episode, agent);
        ControlFlow::Continue(())
    })
    .map(|_| ())
}

/// [`train`] that `after` may stop early (for a caller that is interrupted or cancelled):
/// returns how many trials ran, `trials` unless `after` returned [`ControlFlow::Break`].
pub fn train_while<E: Environment>(
    agent: &mut TdFalcon,
    env: &mut E,
    trials: usize,
    mut seed_of: impl FnMut(usize) -> u64,
    mut after: impl FnMut(usize, &Episode<E::Info>, &TdFalcon) -> ControlFlow<()>,
) -> Result<usize, TrialError> {
    let mut runner = EpisodeRunner::new();
    for trial in 0..trials {
        let episode = runner
            .run(agent, env, seed_of(trial), Mode::Learn, |_| {})
            .map_err(|source| TrialError { trial, source })?;
        if after(trial, &episode, agent).is_break() {
            return Ok(trial + 1);
        }
    }
    Ok(trials)
}
