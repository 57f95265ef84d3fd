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
use tdfalcon::env::{EnvError, Environment, Reset, Step};

use crate::convert::{mask, unit_vector};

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
    error: Option<PyErr>,
}

impl<'py> PyEnv<'py> {
    /// Wrap `env` for an agent of `width` state elements and `actions` actions.
    pub fn new(env: Bound<'py, PyAny>, seed: Option<u64>, width: usize, actions: usize) -> Self {
        Self {
            env,
            seed,
            width,
            actions,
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

    fn action_mask(&self, info: &Bound<'py, PyAny>) -> PyResult<Vec<bool>> {
        let m = match info.cast::<PyDict>() {
            Ok(d) => d.get_item("action_mask")?,
            Err(_) => None,
        };
        mask(m.as_ref(), self.actions, "info['action_mask']")
    }

    fn try_reset(&self) -> PyResult<Reset<PyInfo>> {
        let kwargs = PyDict::new(self.env.py());
        kwargs.set_item("seed", self.seed)?;
        let out = self.env.call_method("reset", (), Some(&kwargs))?;
        let (obs, info): (Bound<'py, PyAny>, Bound<'py, PyAny>) = out.extract()?;
        Ok(Reset {
            observation: self.observation(&obs)?,
            action_mask: self.action_mask(&info)?,
            info: self.info_of(&info),
        })
    }

    fn try_step(&self, action: usize) -> PyResult<Step<PyInfo>> {
        let out = self.env.call_method1("step", (action,))?;
        let out = out.cast_into::<PyTuple>().map_err(PyErr::from)?;
        let (obs, reward, terminated, truncated, info): (
            Bound<'py, PyAny>,
            f64,
            bool,
            bool,
            Bound<'py, PyAny>,
        ) = out.extract()?;
        Ok(Step {
            observation: self.observation(&obs)?,
            reward: reward as f32,
            terminated,
            truncated,
            action_mask: self.action_mask(&info)?,
            info: self.info_of(&info),
        })
    }

    fn observation(&self, obs: &Bound<'py, PyAny>) -> PyResult<Vec<f32>> {
        let v = unit_vector(obs, "observation")?;
        if v.len() != self.width {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "observation: {} elements, the agent's state has {}",
                v.len(),
                self.width
            )));
        }
        Ok(v)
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

    fn reset(&mut self, _seed: u64) -> Reset<PyInfo> {
        match self.try_reset() {
            Ok(r) => r,
            Err(e) => {
                self.error = Some(e);
                // An empty observation: the agent refuses it and the episode stops at once.
                Reset {
                    observation: Vec::new(),
                    action_mask: vec![true; self.actions],
                    info: PyInfo(Arc::new(self.env.py().None())),
                }
            }
        }
    }

    fn step(&mut self, action: usize) -> Result<Step<PyInfo>, EnvError> {
        self.try_step(action).map_err(|e| {
            self.error = Some(e);
            EnvError::EpisodeOver
        })
    }
}
