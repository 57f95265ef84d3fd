//! Any Gymnasium environment as a [`tdfalcon::env::Environment`], so that the library's one
//! agent loop ([`tdfalcon::agent::run_episode`]) runs Python environments too: Python's
//! `tdfalcon.run_episode` does not re-implement it.
//!
//! The environment's observations must be in [0, 1] (width = the agent's state width), its
//! rewards in [0, 1] when learning; `info["action_mask"]`, when present, gives the feasible
//! actions. A Python exception raised by `reset` or `step` (or a bad observation) stops the
//! episode and is raised again, unchanged, by the caller ([`PyEnv::take_error`]).

use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use tdfalcon::env::{EnvError, Environment, Observation, Step};

use crate::convert::{mask_into, unit_vector_into};

/// A step's or a reset's `info` dict.
#[derive(Clone)]
pub struct PyInfo(pub Arc<Py<PyAny>>);

impl std::fmt::Debug for PyInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("PyInfo")
    }
}

/// A Gymnasium environment driven from Rust.
pub struct PyEnv<'py> {
    env: Bound<'py, PyAny>,
    /// The seed passed to `env.reset(seed=...)` (`None`: the environment's own stream).
    seed: Option<u64>,
    width: usize,
    actions: usize,
    /// The first action of the environment's `Discrete(n, start)` action space: the agent's
    /// action `a` is `env.step(start + a)`.
    action_start: i64,
    /// The episode is truncated after this many steps (`None`: only the environment ends it).
    max_steps: Option<usize>,
    steps: usize,
    error: Option<PyErr>,
}

/// `env.action_space.start` when the environment has one (a Gymnasium `Discrete`), else 0.
pub fn action_start(env: &Bound<'_, PyAny>) -> PyResult<i64> {
    let Ok(space) = env.getattr("action_space") else {
        return Ok(0);
    };
    match space.getattr("start") {
        Ok(start) => start.call_method0("__int__")?.extract::<i64>().or(Ok(0)),
        Err(_) => Ok(0),
    }
}

impl<'py> PyEnv<'py> {
    /// Wrap `env` for an agent of `width` state elements and `actions` actions; episodes of at
    /// most `max_steps` steps.
    pub fn new(
        env: Bound<'py, PyAny>,
        seed: Option<u64>,
        (width, actions): (usize, usize),
        max_steps: Option<usize>,
    ) -> Self {
        Self {
            action_start: action_start(&env).unwrap_or(0),
            env,
            seed,
            width,
            actions,
            max_steps,
            steps: 0,
            error: None,
        }
    }

    /// The Python error that stopped the episode, if one did.
    pub fn take_error(&mut self) -> Option<PyErr> {
        self.error.take()
    }

    fn info_of(&self, info: &Bound<'py, PyAny>) -> PyInfo {
        PyInfo(Arc::new(info.clone().unbind()))
    }

    /// `info["action_mask"]` (every action feasible without one) into `out`.
    fn action_mask_into(&self, info: &Bound<'py, PyAny>, out: &mut Vec<bool>) -> PyResult<()> {
        let m = match info.cast::<PyDict>() {
            Ok(d) => d.get_item("action_mask")?,
            Err(_) => None,
        };
        mask_into(m.as_ref(), self.actions, "info['action_mask']", out)
    }

    fn try_reset(&self, obs: &mut Observation) -> PyResult<PyInfo> {
        let kwargs = PyDict::new(self.env.py());
        kwargs.set_item("seed", self.seed)?;
        let out = self.env.call_method("reset", (), Some(&kwargs))?;
        self.env.py().check_signals()?;
        let (state, info): (Bound<'py, PyAny>, Bound<'py, PyAny>) = out.extract()?;
        self.observe(&state, &info, obs)?;
        Ok(self.info_of(&info))
    }

    fn try_step(&mut self, action: usize, obs: &mut Observation) -> PyResult<Step<PyInfo>> {
        // An environment written in C runs no bytecode, where Python would notice Ctrl-C.
        self.env.py().check_signals()?;
        let out = self
            .env
            .call_method1("step", (self.action_start + action as i64,))?;
        let out = out.cast_into::<PyTuple>().map_err(PyErr::from)?;
        let (state, reward, terminated, truncated, info): (
            Bound<'py, PyAny>,
            f64,
            bool,
            bool,
            Bound<'py, PyAny>,
        ) = out.extract()?;
        self.observe(&state, &info, obs)?;
        self.steps += 1;
        let out_of_steps = self.max_steps.is_some_and(|m| self.steps >= m);
        Ok(Step {
            reward: reward as f32,
            terminated,
            truncated: truncated || (out_of_steps && !terminated),
            info: self.info_of(&info),
        })
    }

    /// The observation `state` and the mask in `info`, checked, into `obs`.
    fn observe(
        &self,
        state: &Bound<'py, PyAny>,
        info: &Bound<'py, PyAny>,
        obs: &mut Observation,
    ) -> PyResult<()> {
        unit_vector_into(state, "observation", &mut obs.state)?;
        if obs.state.len() != self.width {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "observation: {} elements, the agent's state has {}",
                obs.state.len(),
                self.width
            )));
        }
        self.action_mask_into(info, &mut obs.action_mask)
    }

    /// Keep `e` for [`PyEnv::take_error`]; the loop stops on the returned error.
    fn fail(&mut self, e: PyErr) -> EnvError {
        let failed = EnvError::Failed(e.to_string());
        self.error = Some(e);
        failed
    }
}

impl Environment for PyEnv<'_> {
    type Info = PyInfo;

    fn observation_width(&self) -> usize {
        self.width
    }

    fn action_count(&self) -> usize {
        self.actions
    }

    fn reset(&mut self, _seed: u64, obs: &mut Observation) -> Result<PyInfo, EnvError> {
        self.steps = 0;
        self.try_reset(obs).map_err(|e| self.fail(e))
    }

    fn step(&mut self, action: usize, obs: &mut Observation) -> Result<Step<PyInfo>, EnvError> {
        self.try_step(action, obs).map_err(|e| self.fail(e))
    }
}

/// A Rust environment whose episodes Ctrl-C stops (before every step the interpreter's
/// signal handlers run; `KeyboardInterrupt` is kept for [`Interruptible::take_error`]) and
/// that truncates an episode after `max_steps` steps.
pub struct Interruptible<'a, 'py, E> {
    py: Python<'py>,
    env: &'a mut E,
    max_steps: Option<usize>,
    steps: usize,
    error: Option<PyErr>,
}

impl<'a, 'py, E> Interruptible<'a, 'py, E> {
    /// Wrap `env`.
    pub fn new(py: Python<'py>, env: &'a mut E, max_steps: Option<usize>) -> Self {
        Self {
            py,
            env,
            max_steps,
            steps: 0,
            error: None,
        }
    }

    /// The signal handler's error that stopped the episode, if one did.
    pub fn take_error(&mut self) -> Option<PyErr> {
        self.error.take()
    }
}

impl<E: Environment> Environment for Interruptible<'_, '_, E> {
    type Info = E::Info;

    fn observation_width(&self) -> usize {
        self.env.observation_width()
    }

    fn action_count(&self) -> usize {
        self.env.action_count()
    }

    fn reset(&mut self, seed: u64, obs: &mut Observation) -> Result<E::Info, EnvError> {
        self.steps = 0;
        self.env.reset(seed, obs)
    }

    fn step(&mut self, action: usize, obs: &mut Observation) -> Result<Step<E::Info>, EnvError> {
        if let Err(e) = self.py.check_signals() {
            let failed = EnvError::Failed(e.to_string());
            self.error = Some(e);
            return Err(failed);
        }
        let mut step = self.env.step(action, obs)?;
        self.steps += 1;
        if self.max_steps.is_some_and(|m| self.steps >= m) && !step.terminated {
            step.truncated = true;
        }
        Ok(step)
    }
}
