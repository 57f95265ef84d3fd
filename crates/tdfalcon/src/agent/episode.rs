//! Running an agent on an environment for one episode (sense, act, learn).

use super::td_falcon::{AgentError, Choice, TdFalcon, Transition};
use crate::env::Environment;

/// Whether an episode learns or only follows the greedy policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// ε-greedy, learning every transition, ε decayed at the end.
    Learn,
    /// Greedy (random only where no node answers), no learning, ε untouched.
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
        let step = env.step(decision.0)?;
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
                action: decision.0,
                reward: step.reward,
                next_state: &step.observation,
                next_mask: &step.action_mask,
                terminated: step.terminated,
                next_action: next.map(|(a, _)| a),
            })?;
            agent.end_step();
        }
        on_step(StepRecord {
            state: std::mem::take(&mut state),
            action: decision.0,
            choice: decision.1,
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
) -> Result<(usize, Choice), AgentError> {
    match mode {
        Mode::Learn => agent.act(state, mask).map(|d| (d.action, d.choice)),
        Mode::Evaluate => {
            let saved = agent.epsilon();
            agent.set_epsilon(0.0);
            let d = agent.act(state, mask);
            agent.set_epsilon(saved);
            d.map(|d| (d.action, d.choice))
        }
    }
}
