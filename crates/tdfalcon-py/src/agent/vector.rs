//! One step of a Gymnasium vector environment's N copies in one call (`VectorLoop`): each copy
//! with its own open episode, the agent one, copy 0 learning first; observations raw (with a
//! `NativeEncoder`) or read as state vectors, rewards scaled as `tdfalcon.rewards` does.

use numpy::prelude::*;
use numpy::{PyArray1, PyUntypedArray};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tdfalcon::agent::{STATE, TdFalcon};

use super::args::{agent_error, unit_reward};
use super::loops::{
    RewardMap, Totals, check_encoder, parse_step, read_mask, read_state, type_name,
};
use super::{OpenEpisode, PyTdFalcon, StepInputs, busy};
use crate::convert::truthy_mask_into;
use crate::encode::{PyEncoder, Scratch, Source};

/// One copy of a vector environment: its open episode and the totals of the episode.
#[derive(Default)]
struct CopyState {
    episode: OpenEpisode,
    /// The copy's last step ended its episode: its next observation is the reset one (the
    /// autoreset of Gymnasium's next-step mode), which begins the next episode.
    starting: bool,
    totals: Totals,
}

/// The per-step loop of a Gymnasium vector environment of `n` copies (autoreset in the
/// next-step mode) for one agent: `begin` after `reset`, then `step` after every
/// `envs.step(actions)`, which acts for every copy and learns every copy's transition, copy
/// 0 first. Each copy keeps its own open episode (state and decision); the agent is one.
#[pyclass(name = "VectorLoop", module = "tdfalcon")]
pub struct PyVectorLoop {
    copies: Vec<CopyState>,
    encoder: Py<PyEncoder>,
    scaling: RewardMap,
    action_start: i64,
    max_episode_steps: Option<usize>,
    /// The actions of the next `envs.step` (the environment's, `action_start` added).
    actions: Py<PyArray1<i64>>,
    next_actions: Vec<i64>,
    inputs: StepInputs,
    scratch: Scratch,
    rewards: Vec<f64>,
    terminations: Vec<bool>,
    truncations: Vec<bool>,
    /// Every copy's observation and feasibility, read (and checked) before any is learned.
    states: Vec<f32>,
    masks: Vec<bool>,
    clipped: Vec<u64>,
    scaled: Vec<f32>,
    /// `infos["_action_mask"]`: which copies have a mask.
    has_mask: Vec<bool>,
}

/// A 1-D array of `n` values of a vector step's result, read into `out` through
/// `numpy.asarray(value, dtype=dtype)` unless it already is one of `T`.
fn batch_into<T: numpy::Element + Copy>(
    value: &Bound<'_, PyAny>,
    dtype: &str,
    n: usize,
    what: &str,
    out: &mut Vec<T>,
) -> PyResult<()> {
    out.clear();
    let read = |a: &Bound<'_, PyAny>, out: &mut Vec<T>| -> Option<()> {
        let a = a.cast::<PyArray1<T>>().ok()?;
        let ro = a.try_readonly().ok()?;
        out.extend_from_slice(ro.as_slice().ok()?);
        Some(())
    };
    if read(value, out).is_none() {
        if dtype == "bool" {
            let array = value.cast::<PyUntypedArray>().ok();
            if array.is_none_or(|a| a.dtype().kind() != b'b') {
                return Err(PyTypeError::new_err(format!(
                    "envs.step returned {what} of type {}, expected an array of bools",
                    type_name(value)
                )));
            }
        }
        let kwargs = PyDict::new(value.py());
        kwargs.set_item("dtype", dtype)?;
        let converted = value
            .py()
            .import("numpy")?
            .getattr("ascontiguousarray")?
            .call((value,), Some(&kwargs))?;
        read(&converted, out).ok_or_else(|| {
            PyValueError::new_err(format!("envs.step returned {what} that is not a 1-D array"))
        })?;
    }
    if out.len() != n {
        return Err(PyValueError::new_err(format!(
            "envs.step returned {} {what}, expected one per copy ({n})",
            out.len()
        )));
    }
    Ok(())
}

impl PyVectorLoop {
    /// Read every copy's observation (encoded) and feasibility into `states` / `masks` and
    /// their clipped counts into `clipped`: checked, all of them, before anything is learned.
    fn read_all(
        &mut self,
        py: Python<'_>,
        obs: &Bound<'_, PyAny>,
        infos: &Bound<'_, PyAny>,
        count: usize,
    ) -> PyResult<()> {
        let n = self.copies.len();
        let encoder = self.encoder.bind(py).get();
        let width = encoder.width();
        let infos = infos.cast::<PyDict>().map_err(|_| {
            PyTypeError::new_err(format!(
                "the vector environment returned infos of type {}, expected a dict",
                type_name(infos)
            ))
        })?;
        let masks = infos
            .get_item(intern!(py, "action_mask"))?
            .filter(|m| !m.is_none());
        let has_mask = match infos.get_item(intern!(py, "_action_mask"))? {
            Some(p) if masks.is_some() => {
                batch_into::<bool>(&p, "bool", n, "_action_mask", &mut self.has_mask)?;
                true
            }
            _ => false,
        };
        self.states.resize(n * width, 0.0);
        self.masks.resize(n * count, true);
        let inputs = &mut self.inputs;
        for i in 0..n {
            let prefix = |e: PyErr| {
                if e.value(py).to_string().starts_with("copy ") {
                    e
                } else {
                    let message = format!("copy {i}: {}", e.value(py));
                    if e.is_instance_of::<PyTypeError>(py) {
                        PyTypeError::new_err(message)
                    } else {
                        PyValueError::new_err(message)
                    }
                }
            };
            self.clipped[i] = encoder
                .encode_into(
                    obs,
                    Source::Row { row: i, n },
                    &mut inputs.state,
                    &mut self.scratch,
                )
                .map_err(prefix)?;
            self.states[i * width..(i + 1) * width].copy_from_slice(&inputs.state);
            match &masks {
                Some(m) if !has_mask || self.has_mask[i] => {
                    truthy_mask_into(m, Some(i), count, "action_mask", &mut inputs.mask)
                        .map_err(prefix)?;
                    self.masks[i * count..(i + 1) * count].copy_from_slice(&inputs.mask);
                }
                _ => self.masks[i * count..(i + 1) * count].fill(true),
            }
        }
        Ok(())
    }

    /// Copy `i`'s row of `states` / `masks` into the step's buffers (`next_` ones when `next`).
    fn load_copy(&mut self, i: usize, count: usize, next: bool) {
        let width = self.states.len() / self.copies.len();
        let (state, mask) = if next {
            (&mut self.inputs.next_state, &mut self.inputs.next_mask)
        } else {
            (&mut self.inputs.state, &mut self.inputs.mask)
        };
        state.clear();
        state.extend_from_slice(&self.states[i * width..(i + 1) * width]);
        mask.clear();
        mask.extend_from_slice(&self.masks[i * count..(i + 1) * count]);
    }

    /// Copy `i`'s next action (written to `actions` by [`Self::publish_actions`]).
    fn set_action(&mut self, _py: Python<'_>, i: usize, action: usize) -> PyResult<()> {
        self.next_actions[i] = self.action_start + action as i64;
        Ok(())
    }

    /// Write the copies' next actions into the `actions` array (once a call: numpy's borrow
    /// check of an array costs more than a copy's learning step).
    fn publish_actions(&self, py: Python<'_>) -> PyResult<()> {
        let actions = self.actions.bind(py);
        let mut rw = actions.try_readwrite()?;
        rw.as_slice_mut()?.copy_from_slice(&self.next_actions);
        Ok(())
    }

    /// Begin copy `i`'s episode in its row of `states`.
    fn begin_copy(&mut self, py: Python<'_>, agent: &mut TdFalcon, i: usize) -> PyResult<()> {
        self.load_copy(i, agent.action_count(), false);
        let copy = &mut self.copies[i];
        let action = copy.episode.begin(agent, &mut self.inputs)?;
        copy.starting = false;
        copy.totals = Totals {
            clipped: self.clipped[i],
            ..Totals::default()
        };
        self.set_action(py, i, action)
    }
}

#[pymethods]
impl PyVectorLoop {
    /// A loop over `n` copies whose observations `encoder` encodes, rewards scaled by
    /// `scaling` (as for `_train_episode`), actions offset by `action_start`; an episode is
    /// truncated after `max_episode_steps` steps.
    #[new]
    #[pyo3(signature = (n, encoder, scaling, action_start=0, max_episode_steps=None))]
    fn new(
        py: Python<'_>,
        n: usize,
        encoder: Bound<'_, PyEncoder>,
        scaling: &Bound<'_, PyAny>,
        action_start: i64,
        max_episode_steps: Option<usize>,
    ) -> PyResult<Self> {
        if n == 0 {
            return Err(PyValueError::new_err(
                "a vector environment has at least one copy",
            ));
        }
        Ok(Self {
            copies: (0..n).map(|_| CopyState::default()).collect(),
            encoder: encoder.unbind(),
            scaling: RewardMap::from_py(scaling)?,
            action_start,
            max_episode_steps,
            actions: PyArray1::from_vec(py, vec![action_start; n]).unbind(),
            next_actions: vec![action_start; n],
            inputs: StepInputs::default(),
            scratch: Scratch::default(),
            rewards: Vec::with_capacity(n),
            terminations: Vec::with_capacity(n),
            truncations: Vec::with_capacity(n),
            states: Vec::new(),
            masks: Vec::new(),
            clipped: vec![0; n],
            scaled: vec![0.0; n],
            has_mask: Vec::new(),
        })
    }

    /// The actions for the next `envs.step` (int64, one per copy; the same array every
    /// call, rewritten by `begin` and `step`).
    #[getter]
    fn actions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        self.actions.bind(py).clone()
    }

    /// Begin every copy's episode in the observations of `envs.reset` (ε-greedy actions
    /// into `actions`, copy 0 first).
    fn begin(
        &mut self,
        py: Python<'_>,
        agent: &Bound<'_, PyTdFalcon>,
        obs: &Bound<'_, PyAny>,
        infos: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let mut agent = agent.try_borrow_mut().map_err(|_| busy())?;
        agent.usable()?;
        check_encoder(Some(self.encoder.bind(py).get()), &agent.agent)?;
        let count = agent.agent.action_count();
        self.read_all(py, obs, infos, count)?;
        for i in 0..self.copies.len() {
            self.begin_copy(py, &mut agent.agent, i)?;
        }
        self.publish_actions(py)
    }

    /// After `envs.step(actions)`: every copy's transition learned and its next action
    /// chosen, copy 0 first. A copy whose episode ends here ends a trial (`end_trial`); its
    /// next observation begins its next episode. The loop stops after `stop_after` episodes
    /// have ended in this call, or after `steps_left` transitions, the last of which is
    /// truncated (the step budget is spent). Returns `(ended, transitions)`: the copies whose
    /// episodes ended, in order (their totals in `episode(i)`), and the transitions learned.
    #[pyo3(signature = (agent, obs, rewards, terminations, truncations, infos, steps_left=None, stop_after=None))]
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        py: Python<'_>,
        agent: &Bound<'_, PyTdFalcon>,
        obs: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
        terminations: &Bound<'_, PyAny>,
        truncations: &Bound<'_, PyAny>,
        infos: &Bound<'_, PyAny>,
        steps_left: Option<usize>,
        stop_after: Option<usize>,
    ) -> PyResult<(Vec<usize>, usize)> {
        let mut agent = agent.try_borrow_mut().map_err(|_| busy())?;
        agent.usable()?;
        let n = self.copies.len();
        let mut rewards_buf = std::mem::take(&mut self.rewards);
        let mut terminations_buf = std::mem::take(&mut self.terminations);
        let mut truncations_buf = std::mem::take(&mut self.truncations);
        let result = (|| {
            batch_into::<f64>(rewards, "float64", n, "rewards", &mut rewards_buf)?;
            batch_into::<bool>(
                terminations,
                "bool",
                n,
                "terminations",
                &mut terminations_buf,
            )?;
            batch_into::<bool>(truncations, "bool", n, "truncations", &mut truncations_buf)?;
            let count = agent.agent.action_count();
            // Everything is read and checked first: a refused step learns nothing.
            self.read_all(py, obs, infos, count)?;
            for i in 0..n {
                if !self.copies[i].starting {
                    let scaled = self.scaling.scale(py, rewards_buf[i], terminations_buf[i]);
                    self.scaled[i] = scaled
                        .and_then(unit_reward)
                        .map_err(|e| PyValueError::new_err(format!("copy {i}: {}", e.value(py))))?;
                }
            }
            let mut ended = Vec::new();
            let mut transitions = 0;
            for i in 0..n {
                if stop_after.is_some_and(|s| ended.len() >= s)
                    || steps_left.is_some_and(|s| transitions >= s)
                {
                    break;
                }
                if self.copies[i].starting {
                    self.begin_copy(py, &mut agent.agent, i)?;
                    continue;
                }
                let terminated = terminations_buf[i];
                self.load_copy(i, count, true);
                if terminated {
                    self.inputs.next_mask.fill(true);
                }
                transitions += 1;
                let copy = &mut self.copies[i];
                let t = &mut copy.totals;
                t.steps += 1;
                t.total += rewards_buf[i];
                t.clipped += self.clipped[i];
                t.terminated = terminated;
                t.truncated = truncations_buf[i]
                    || steps_left.is_some_and(|s| transitions >= s)
                    || self.max_episode_steps.is_some_and(|m| t.steps >= m);
                let (terminated, truncated) = (t.terminated, t.truncated);
                let reward = self.scaled[i];
                match copy.episode.advance(
                    &mut agent.agent,
                    &mut self.inputs,
                    reward,
                    terminated,
                    truncated,
                )? {
                    Some(a) => self.set_action(py, i, a)?,
                    None => {
                        agent.agent.end_trial();
                        copy.starting = true;
                        ended.push(i);
                        // Ignored by the environment, which resets the copy.
                        self.set_action(py, i, 0)?;
                    }
                }
            }
            self.publish_actions(py)?;
            Ok((ended, transitions))
        })();
        self.rewards = rewards_buf;
        self.terminations = terminations_buf;
        self.truncations = truncations_buf;
        result
    }

    /// `(return, length, terminated, truncated, clipped)` of copy `i`'s last (or current)
    /// episode: the raw return, as `train` records it.
    fn episode(&self, i: usize) -> PyResult<(f64, usize, bool, bool, u64)> {
        let t = self
            .copies
            .get(i)
            .ok_or_else(|| pyo3::exceptions::PyIndexError::new_err(format!("no copy {i}")))?
            .totals;
        Ok((t.total, t.steps, t.terminated, t.truncated, t.clipped))
    }

    /// The greedy action of every copy in `obs` into `actions`, learning nothing and drawing
    /// nothing; returns the copies where no node answered (their action is left to the
    /// caller's fallback).
    fn greedy(
        &mut self,
        py: Python<'_>,
        agent: &Bound<'_, PyTdFalcon>,
        obs: &Bound<'_, PyAny>,
        infos: &Bound<'_, PyAny>,
    ) -> PyResult<Vec<usize>> {
        let agent = agent.try_borrow().map_err(|_| busy())?;
        agent.usable()?;
        check_encoder(Some(self.encoder.bind(py).get()), &agent.agent)?;
        let count = agent.agent.action_count();
        self.read_all(py, obs, infos, count)?;
        let mut no_node = Vec::new();
        for i in 0..self.copies.len() {
            self.load_copy(i, count, false);
            match agent
                .agent
                .greedy_action(&self.inputs.state, &self.inputs.mask)
                .map_err(agent_error)?
            {
                Some(g) => self.set_action(py, i, g.action)?,
                None => {
                    no_node.push(i);
                    self.set_action(py, i, 0)?;
                }
            }
        }
        self.publish_actions(py)?;
        Ok(no_node)
    }
}

/// One greedy episode of `evaluate`: the greedy action in every state (`fallback(mask)`,
/// Python's, where no node answers), `env.step` until the episode ends or `max_steps`.
#[allow(clippy::too_many_arguments)]
fn evaluation_steps<'py>(
    py: Python<'py>,
    agent: &TdFalcon,
    inputs: &mut StepInputs,
    step: &Bound<'py, PyAny>,
    obs: &Bound<'py, PyAny>,
    info: &Bound<'py, PyDict>,
    encoder: Option<&PyEncoder>,
    fallback: &Bound<'py, PyAny>,
    action_start: i64,
    max_steps: Option<usize>,
) -> PyResult<(f64, usize, usize, Bound<'py, PyDict>)> {
    check_encoder(encoder, agent)?;
    let raw = encoder.is_some();
    let count = agent.action_count();
    let mut scratch = Scratch::default();
    let (mut total, mut steps, mut no_node) = (0.0, 0, 0);
    let (mut obs, mut info) = (obs.clone(), info.clone());
    loop {
        py.check_signals()?;
        read_state(&obs, encoder, "obs", &mut inputs.state, &mut scratch)?;
        read_mask(&info, raw, count, "action_mask", &mut inputs.mask)?;
        agent
            .network()
            .check_channel(STATE, &inputs.state)
            .map_err(crate::art::art_error)?;
        let action = match agent
            .greedy_action(&inputs.state, &inputs.mask)
            .map_err(agent_error)?
        {
            Some(g) => g.action,
            None => {
                no_node += 1;
                let mask = info.get_item(intern!(py, "action_mask"))?;
                fallback.call1((mask,))?.extract::<usize>()?
            }
        };
        let result = step.call1((action_start + action as i64,))?;
        let s = parse_step(&result)?;
        total += s.reward;
        steps += 1;
        if s.terminated || s.truncated || max_steps.is_some_and(|m| steps >= m) {
            return Ok((total, steps, no_node, s.info));
        }
        obs = s.obs;
        info = s.info;
    }
}

impl PyTdFalcon {
    /// See `_evaluate_episode`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn evaluate_episode_impl<'py>(
        &mut self,
        py: Python<'py>,
        step: &Bound<'py, PyAny>,
        obs: &Bound<'py, PyAny>,
        info: &Bound<'py, PyDict>,
        encoder: Option<&Bound<'py, PyEncoder>>,
        fallback: &Bound<'py, PyAny>,
        action_start: i64,
        max_steps: Option<usize>,
    ) -> PyResult<(f64, usize, usize, Bound<'py, PyDict>)> {
        self.usable()?;
        evaluation_steps(
            py,
            &self.agent,
            &mut self.inputs,
            step,
            obs,
            info,
            encoder.map(Bound::get),
            fallback,
            action_start,
            max_steps,
        )
    }
}
