//! `TDFalcon`'s episodes: the fused loop of `begin_episode` / `step`, and `run_episode`, one
//! episode by the library's agent loop, natively on a minefield, through `reset` / `step` on
//! any other Gymnasium environment (the agent lent to the episode meanwhile, see
//! `PyTdFalcon::lent_to`).

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tdfalcon::agent::{
    Choice, Decision, Mode, Outcome, STATE, TdFalcon, TdFalconParams, learning_step, run_episode,
};

use super::args::{
    agent_error, bool_arg, episode_dict, episode_summary, int_arg, next_mask_into, unit_reward,
};
use super::{PyTdFalcon, busy, read_obs_and_mask};
use crate::convert::unit_vector_into;
use crate::env::{PyMinefield, outcome_name};
use crate::gym::{Interruptible, PyEnv};

/// Buffers `act`, `learn`, `begin_episode` and `step` copy their arrays into, kept with the
/// agent so that a warm step allocates nothing for its inputs.
#[derive(Default)]
pub(super) struct StepInputs {
    pub(super) state: Vec<f32>,
    pub(super) next_state: Vec<f32>,
    pub(super) mask: Vec<bool>,
    pub(super) next_mask: Vec<bool>,
}

/// The state and the last decision of `begin_episode` / `step`: the start of the transition
/// the next `step` learns (its node credited as `learn(decided_by=...)`).
#[derive(Clone)]
pub(super) struct OpenEpisode {
    /// `false` before `begin_episode` and once an episode has ended.
    pub(super) open: bool,
    /// The thread that began it: a `step` from another is refused, not mixed in.
    pub(super) thread: Option<std::thread::ThreadId>,
    pub(super) state: Vec<f32>,
    pub(super) decision: Decision,
}

impl Default for OpenEpisode {
    fn default() -> Self {
        Self {
            open: false,
            thread: None,
            state: Vec::new(),
            decision: Decision {
                action: 0,
                choice: Choice::NoNode,
            },
        }
    }
}

impl PyTdFalcon {
    pub(super) fn run_episode_impl<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        env: &Bound<'py, PyAny>,
        seed: Option<&Bound<'py, PyAny>>,
        learn: Option<&Bound<'py, PyAny>>,
        max_steps: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (seed, mode, max_steps) = episode_args(seed, learn, max_steps)?;
        // A bare minefield with a field seed runs natively; anything else (wrappers
        // included, which must see every step) through reset/step.
        let native = match env.cast::<PyMinefield>() {
            Ok(n) => Some(n.clone()),
            Err(_) => env
                .getattr("_native")
                .ok()
                .and_then(|n| n.cast_into::<PyMinefield>().ok()),
        };
        if let (Some(native), Some(seed)) = (native, seed) {
            let mut this = slf.try_borrow_mut().map_err(|_| busy())?;
            this.usable()?;
            let mut native = native.try_borrow_mut().map_err(|_| {
                PyRuntimeError::new_err("the minefield is in use by another call (another thread?)")
            })?;
            let mut env = Interruptible::new(py, &mut native.env, max_steps);
            let result = run_episode(&mut this.agent, &mut env, seed, mode, |_| {});
            if let Some(e) = env.take_error() {
                return Err(e);
            }
            let episode = result.map_err(agent_error)?;
            let info = episode.last_info;
            let success = info.outcome == Some(minefield::Outcome::Success);
            return episode_dict(
                py,
                &episode_summary(episode.steps, episode.total_reward, success),
                episode.terminated,
                episode.truncated,
                (outcome_name(info.outcome), Some(info.start_distance)),
            );
        }
        // The environment's Python code may let other threads in: lend the agent to the
        // episode rather than hold this object, so that their calls are refused clearly.
        let placeholder = TdFalcon::new(TdFalconParams::default(), 1, 1, 0).map_err(agent_error)?;
        let (mut agent, width, actions) = {
            let mut this = slf.try_borrow_mut().map_err(|_| busy())?;
            this.usable()?;
            let shape = (this.agent.state_width(), this.agent.action_count());
            this.lent_to = Some(std::thread::current().id());
            (
                std::mem::replace(&mut this.agent, placeholder),
                shape.0,
                shape.1,
            )
        };
        let mut gym = PyEnv::new(env.clone(), seed, (width, actions), max_steps);
        let result = run_episode(&mut agent, &mut gym, seed.unwrap_or(0), mode, |_| {});
        // Give it back (waiting out a call of another thread that holds this object for the
        // moment it takes to be refused).
        loop {
            match slf.try_borrow_mut() {
                Ok(mut this) => {
                    this.agent = agent;
                    this.lent_to = None;
                    break;
                }
                Err(_) => py.detach(std::thread::yield_now),
            }
        }
        if let Some(e) = gym.take_error() {
            return Err(e);
        }
        let episode = result.map_err(agent_error)?;
        let last = episode.last_info.0.bind(py).clone();
        let first = episode.first_info.0.bind(py).clone();
        let get = |d: &Bound<'py, PyAny>, key: &str| -> Option<Bound<'py, PyAny>> {
            d.cast::<PyDict>()
                .ok()?
                .get_item(key)
                .ok()
                .flatten()
                .filter(|v| !v.is_none())
        };
        let outcome: Option<String> = get(&last, "outcome").and_then(|o| o.extract().ok());
        let start: Option<u32> = get(&last, "start_distance")
            .or_else(|| get(&first, "start_distance"))
            .and_then(|s| s.extract().ok());
        let success = outcome.as_deref() == Some("success");
        episode_dict(
            py,
            &episode_summary(episode.steps, episode.total_reward, success),
            episode.terminated,
            episode.truncated,
            (outcome.as_deref(), start),
        )
    }

    pub(super) fn begin_episode_impl(
        slf: &Bound<'_, Self>,
        obs: &Bound<'_, PyAny>,
        action_mask: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<usize> {
        // Read into the step's buffers first: a refused call leaves the open episode as it was.
        Self::read_then(slf, read_obs_and_mask(obs, action_mask), |this, ()| {
            let action = this.episode.begin(&mut this.agent, &mut this.inputs)?;
            this.episode.thread = Some(std::thread::current().id());
            Ok(action)
        })
    }

    pub(super) fn step_impl(
        slf: &Bound<'_, Self>,
        reward: f64,
        next_obs: &Bound<'_, PyAny>,
        terminated: bool,
        truncated: bool,
        next_action_mask: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Option<usize>> {
        slf.try_borrow().map_err(|_| busy())?.step_allowed()?;
        let reward = unit_reward(reward)?;
        Self::read_then(
            slf,
            |inputs, count| {
                unit_vector_into(next_obs, "next_obs", &mut inputs.next_state)?;
                next_mask_into(next_action_mask, terminated, count, &mut inputs.next_mask)
            },
            |this, ()| {
                // The episode may have changed while the arguments were read.
                this.step_allowed()?;
                this.step_read(reward, terminated, truncated)
            },
        )
    }

    /// Whether `step` may go on: an episode is open, and this thread began it.
    fn step_allowed(&self) -> PyResult<()> {
        self.usable()?;
        if !self.episode.open {
            return Err(PyRuntimeError::new_err(
                "step: no episode is open: call begin_episode(obs, action_mask) first \
                 (an episode ends when step returns None)",
            ));
        }
        let here = std::thread::current().id();
        if self.episode.thread.is_some_and(|t| t != here) {
            return Err(PyRuntimeError::new_err(
                "step: agent in use by another thread: the open episode was begun by another \
                 thread (one agent runs one episode at a time; give each thread its own agent, \
                 e.g. agent.copy())",
            ));
        }
        Ok(())
    }

    /// The rest of `step`, its arguments read into the buffers.
    fn step_read(
        &mut self,
        reward: f32,
        terminated: bool,
        truncated: bool,
    ) -> PyResult<Option<usize>> {
        let here = std::thread::current().id();
        let inputs = &self.inputs;
        // Checked before `act` draws a random number, so that a bad width changes nothing
        // whether or not the episode ends here (the values were checked in reading; the
        // library's check, and message, only on a mismatch).
        if inputs.next_state.len() != self.agent.state_width() {
            self.agent
                .network()
                .check_channel(STATE, &inputs.next_state)
                .map_err(|e| PyValueError::new_err(format!("next_obs: {e}")))?;
        }
        self.episode.thread = Some(here);
        self.episode.advance(
            &mut self.agent,
            &mut self.inputs,
            reward,
            terminated,
            truncated,
        )
    }
}

impl OpenEpisode {
    /// Open an episode in `inputs.state` (read by the caller, with `inputs.mask`): the
    /// ε-greedy action there, remembered for the transition the next [`Self::advance`] learns.
    pub(super) fn begin(
        &mut self,
        agent: &mut TdFalcon,
        inputs: &mut StepInputs,
    ) -> PyResult<usize> {
        let d = agent
            .act(&inputs.state, &inputs.mask)
            .map_err(agent_error)?;
        std::mem::swap(&mut self.state, &mut inputs.state);
        self.open = true;
        self.decision = d;
        Ok(d.action)
    }

    /// The fused step into `inputs.next_state` (read by the caller, with
    /// `inputs.next_mask`): act there unless the episode ends, learn the transition from the
    /// remembered state and decision. The next action, or `None` when the episode has ended.
    pub(super) fn advance(
        &mut self,
        agent: &mut TdFalcon,
        inputs: &mut StepInputs,
        reward: f32,
        terminated: bool,
        truncated: bool,
    ) -> PyResult<Option<usize>> {
        let next = learning_step(
            agent,
            &self.state,
            self.decision,
            &Outcome {
                reward,
                next_state: &inputs.next_state,
                next_mask: &inputs.next_mask,
                terminated,
                truncated,
            },
        )
        .map_err(agent_error)?;
        Ok(match next {
            Some(d) => {
                std::mem::swap(&mut self.state, &mut inputs.next_state);
                self.decision = d;
                Some(d.action)
            }
            None => {
                self.open = false;
                None
            }
        })
    }
}

/// `run_episode`'s `seed`, `learn` and `max_steps`, checked: the seed, the mode, the step
/// limit.
fn episode_args(
    seed: Option<&Bound<'_, PyAny>>,
    learn: Option<&Bound<'_, PyAny>>,
    max_steps: Option<&Bound<'_, PyAny>>,
) -> PyResult<(Option<u64>, Mode, Option<usize>)> {
    let seed = seed
        .filter(|s| !s.is_none())
        .map(|s| int_arg::<u64>(s, "seed", "[0, 2**64)"))
        .transpose()?;
    let learn = learn.map_or(Ok(true), |l| bool_arg(l, "learn"))?;
    let max_steps = max_steps
        .filter(|s| !s.is_none())
        .map(|s| int_arg::<usize>(s, "max_steps", "[1, 2**64)"))
        .transpose()?;
    if max_steps == Some(0) {
        return Err(PyValueError::new_err(
            "max_steps = 0 must be an integer in [1, 2**64) (or None)",
        ));
    }
    Ok((
        seed,
        if learn { Mode::Learn } else { Mode::Evaluate },
        max_steps,
    ))
}
