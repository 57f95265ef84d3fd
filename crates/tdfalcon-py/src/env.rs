//! `tdfalcon._tdfalcon.Minefield`: the Rust minefield, wrapped thinly. The Gymnasium environment
//! `tdfalcon.MinefieldEnv` (pure Python) is built on it.

use minefield::{Minefield, MinefieldConfig, Outcome, RewardMode, TrialInfo};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tdfalcon::env::{Environment, Observation, Step};

use crate::errors::value_error;

/// What the native environment returns for an observation: the 18 float32 values, the
/// feasibility mask as int8 and the trial's information.
pub type Observed<'py> = (
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<i8>>,
    Bound<'py, PyDict>,
);

/// The outcome's name, as in `info["outcome"]`.
pub fn outcome_name(outcome: Option<Outcome>) -> Option<&'static str> {
    outcome.map(|o| match o {
        Outcome::Success => "success",
        Outcome::Mine => "mine",
        Outcome::Timeout => "timeout",
    })
}

/// A trial's information as a dict: outcome, steps, start_distance, turned_around.
pub fn info_dict<'py>(py: Python<'py>, info: &TrialInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("outcome", outcome_name(info.outcome))?;
    d.set_item("steps", info.steps)?;
    d.set_item("start_distance", info.start_distance)?;
    d.set_item("turned_around", info.turned_around)?;
    Ok(d)
}

fn mask_array<'py>(py: Python<'py>, mask: &[bool]) -> Bound<'py, PyArray1<i8>> {
    PyArray1::from_vec(py, mask.iter().map(|&m| i8::from(m)).collect())
}

/// Parse a reward mode name.
pub fn reward_mode(name: &str) -> PyResult<RewardMode> {
    match name {
        "delayed" => Ok(RewardMode::Delayed),
        "immediate" => Ok(RewardMode::Immediate),
        other => Err(PyValueError::new_err(format!(
            "unknown reward mode `{other}` (expected `delayed` or `immediate`)"
        ))),
    }
}

/// The minefield navigation task of Teng, Tan & Tan (2008), as the Rust crate `minefield`
/// implements it: a `width × height` field with `mines` mines, a target and a vehicle with
/// five sonars; five moves; a trial ends on the target (reward 1), on a mine (0), or after
/// `max_steps` steps (a time-out, truncated). `reward` is `"delayed"` (the paper's) or
/// `"immediate"`.
///
/// This is the thin native layer: `step` refuses an infeasible action with a `ValueError`.
/// Use `tdfalcon.MinefieldEnv` for the Gymnasium interface.
#[pyclass(name = "Minefield", module = "tdfalcon._tdfalcon")]
pub struct PyMinefield {
    /// The Rust environment.
    pub env: Minefield,
    /// What `reset` and `step` write, copied into the returned arrays.
    obs: Observation,
}

impl PyMinefield {
    fn observed<'py>(
        py: Python<'py>,
        state: &[f32],
        mask: &[bool],
        info: &TrialInfo,
    ) -> PyResult<Observed<'py>> {
        Ok((
            PyArray1::from_slice(py, state),
            mask_array(py, mask),
            info_dict(py, info)?,
        ))
    }
}

#[pymethods]
impl PyMinefield {
    /// A minefield; no trial runs until `reset`.
    #[new]
    #[pyo3(signature = (width=16, height=16, mines=10, max_steps=30, reward="delayed"))]
    fn new(
        width: usize,
        height: usize,
        mines: usize,
        max_steps: u32,
        reward: &str,
    ) -> PyResult<Self> {
        let config = MinefieldConfig {
            width,
            height,
            mines,
            max_steps,
            reward: reward_mode(reward)?,
        };
        let env = Minefield::new(config).map_err(value_error)?;
        let obs = Observation::for_env(&env);
        Ok(Self { env, obs })
    }

    /// Start a trial on the field drawn from `seed` (the same seed gives the same field as in
    /// the Rust library and the `tdfalcon` command). Returns `(observation, mask, info)`.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Observed<'py>> {
        let info = self.env.reset(seed, &mut self.obs).map_err(value_error)?;
        Self::observed(py, &self.obs.state, &self.obs.action_mask, &info)
    }

    /// Start a trial from a hand-drawn field (the text rendering's glyphs; see the `minefield`
    /// crate's `Layout`). The field's size and mine count replace the configuration's for
    /// later resets. Returns `(observation, mask, info)`.
    fn reset_layout<'py>(&mut self, py: Python<'py>, layout: &str) -> PyResult<Observed<'py>> {
        let config = self.env.config().clone();
        self.env = Minefield::parse(config, layout).map_err(value_error)?;
        let state = self.env.observation();
        let mask = self.env.action_mask();
        let info = self.env.info();
        Self::observed(py, &state, &mask, &info)
    }

    /// Take `action` (0 Left, 1 DiagonalLeft, 2 Front, 3 DiagonalRight, 4 Right). Returns
    /// `(observation, reward, terminated, truncated, mask, info)`. An infeasible or
    /// out-of-range action, or a step outside a trial, is a `ValueError` and changes nothing.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: i64,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyArray1<i8>>,
        Bound<'py, PyDict>,
    )> {
        let action = usize::try_from(action).map_err(|_| {
            PyValueError::new_err(format!(
                "action {action} is out of range: the environment has 5 actions"
            ))
        })?;
        let Step {
            reward,
            terminated,
            truncated,
            info,
        } = self.env.step(action, &mut self.obs).map_err(value_error)?;
        let (obs, mask, info) = Self::observed(py, &self.obs.state, &self.obs.action_mask, &info)?;
        Ok((obs, f64::from(reward), terminated, truncated, mask, info))
    }

    /// The current observation (18 float32 values).
    fn observation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, &self.env.observation())
    }

    /// The feasibility of each move from the current cell and heading (int8, 1 = feasible).
    fn action_mask<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i8>> {
        mask_array(py, &self.env.action_mask())
    }

    /// The current trial's information.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        info_dict(py, &self.env.info())
    }

    /// Whether a trial is running (`step` may be called).
    #[getter]
    fn running(&self) -> bool {
        self.env.is_running()
    }

    /// Steps taken in the current trial.
    #[getter]
    fn steps(&self) -> u32 {
        self.env.steps()
    }

    /// The configuration: width, height, mines, max_steps, reward.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.env.config();
        let d = PyDict::new(py);
        d.set_item("width", c.width)?;
        d.set_item("height", c.height)?;
        d.set_item("mines", c.mines)?;
        d.set_item("max_steps", c.max_steps)?;
        d.set_item(
            "reward",
            match c.reward {
                RewardMode::Delayed => "delayed",
                RewardMode::Immediate => "immediate",
            },
        )?;
        Ok(d)
    }

    /// The vehicle's cell `(x, y)` (x the column, y the row from the top).
    #[getter]
    fn vehicle(&self) -> (usize, usize) {
        let p = self.env.vehicle();
        (p.x, p.y)
    }

    /// The target's cell `(x, y)`.
    #[getter]
    fn target(&self) -> (usize, usize) {
        let p = self.env.target();
        (p.x, p.y)
    }

    /// The mines' cells `[(x, y), ...]`.
    #[getter]
    fn mines(&self) -> Vec<(usize, usize)> {
        self.env.mines().iter().map(|p| (p.x, p.y)).collect()
    }

    /// The vehicle's heading (`North`, `NorthEast`, ...).
    #[getter]
    fn heading(&self) -> String {
        format!("{:?}", self.env.heading())
    }

    /// The text rendering of the field.
    fn render(&self) -> String {
        self.env.render()
    }

    fn __repr__(&self) -> String {
        let c = self.env.config();
        format!(
            "Minefield(width={}, height={}, mines={}, max_steps={})",
            c.width, c.height, c.mines, c.max_steps
        )
    }
}
