//! The arguments of `TDFalcon`'s methods, checked and converted (each error naming the
//! argument), and the dicts its methods return.

use std::path::Path;

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use tdfalcon::agent::{
    ACTION, AgentError, AgentFileError, Choice, FileProblem, Preset, REWARD, STATE, TdFalconParams,
};
use tdfalcon::limits::MAX_NETWORK_WIDTH;

use crate::art::{art_error, py_index};
use crate::convert::{mask_into, py_to_json};
use crate::errors::{agent_file_error, value_error};

/// An agent error: a network error keeps its mapping, everything else is a `ValueError`.
pub(super) fn agent_error(e: AgentError) -> PyErr {
    match e {
        AgentError::Art(a) => art_error(a),
        other => value_error(other),
    }
}

/// A preset by name, with the names in the error.
pub(super) fn preset_by_name(name: &str) -> PyResult<Preset> {
    name.parse().map_err(value_error)
}

/// The preset's parameters with `overrides` merged in (nested dicts for the channels), by
/// the library's one override path ([`TdFalconParams::with_overrides`]): an unknown key or a
/// value of the wrong type is an error naming it.
pub(super) fn params_with(
    preset: Preset,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<TdFalconParams> {
    let mut params = preset.params();
    if let Some(overrides) = overrides {
        let over = py_to_json(overrides.as_any(), "")?;
        params = params.with_overrides(over).map_err(value_error)?;
    }
    params.check().map_err(value_error)?;
    Ok(params)
}

/// A TD-FALCON channel by index or by name (`"state"`, `"action"`, `"reward"`).
pub(super) fn channel_index(channel: &Bound<'_, PyAny>) -> PyResult<usize> {
    if let Ok(name) = channel.cast::<PyString>() {
        return match name.to_cow()?.as_ref() {
            "state" => Ok(STATE),
            "action" => Ok(ACTION),
            "reward" => Ok(REWARD),
            other => Err(PyValueError::new_err(format!(
                "unknown channel `{other}` (expected state, action or reward, or 0, 1, 2)"
            ))),
        };
    }
    let index: isize = channel.extract().map_err(|_| {
        PyTypeError::new_err("a channel is an index (0, 1, 2) or a name (state, action, reward)")
    })?;
    py_index(index, 3, "channel")
}

pub(super) fn choice_dict<'py>(py: Python<'py>, choice: Choice) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let (how, node) = match choice {
        Choice::Explored => (intern!(py, "explored"), None),
        Choice::Exploited { node } => (intern!(py, "exploited"), Some(node)),
        Choice::NoNode => (intern!(py, "no-node"), None),
    };
    d.set_item(intern!(py, "choice"), how)?;
    d.set_item(intern!(py, "node"), node)?;
    Ok(d)
}

/// Steps, total reward and success of an episode.
pub(super) struct EpisodeSummary {
    steps: usize,
    total_reward: f32,
    success: bool,
}

pub(super) fn episode_summary(steps: usize, total_reward: f32, success: bool) -> EpisodeSummary {
    EpisodeSummary {
        steps,
        total_reward,
        success,
    }
}

/// The dict `run_episode` returns; `normalized_step` is steps / start distance on a success.
pub(super) fn episode_dict<'py>(
    py: Python<'py>,
    e: &EpisodeSummary,
    terminated: bool,
    truncated: bool,
    (outcome, start): (Option<&str>, Option<u32>),
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("outcome", outcome)?;
    d.set_item("success", e.success)?;
    d.set_item("steps", e.steps)?;
    d.set_item("total_reward", f64::from(e.total_reward))?;
    d.set_item("terminated", terminated)?;
    d.set_item("truncated", truncated)?;
    d.set_item("start_distance", start)?;
    let normalized = start
        .filter(|&s| e.success && s > 0)
        .map(|s| e.steps as f64 / f64::from(s));
    d.set_item("normalized_step", normalized)?;
    Ok(d)
}

/// An integer argument as `T`, the error naming the parameter: a `TypeError` for a non-integer
/// (a bool included), a `ValueError` for one out of `T`'s range (`range` says which).
pub(crate) fn int_arg<T: TryFrom<i128>>(
    obj: &Bound<'_, PyAny>,
    name: &str,
    range: &str,
) -> PyResult<T> {
    let type_error = || {
        let type_name = obj
            .get_type()
            .name()
            .map_or_else(|_| "?".to_string(), |n| n.to_string());
        PyTypeError::new_err(format!("{name} must be an integer, got {type_name}"))
    };
    if obj.is_instance_of::<pyo3::types::PyBool>() || !obj.is_instance_of::<pyo3::types::PyInt>() {
        return Err(type_error());
    }
    obj.extract::<i128>()
        .ok()
        .and_then(|v| T::try_from(v).ok())
        .ok_or_else(|| {
            PyValueError::new_err(format!("{name} = {obj} must be an integer in {range}"))
        })
}

/// A boolean argument: `bool` or `numpy.bool_` (not a string, a number or None), the error
/// naming it.
pub(crate) fn bool_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<bool> {
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        return obj.extract();
    }
    let type_name = obj.get_type().name()?.to_string();
    if type_name == "bool" || type_name == "bool_" {
        if let Ok(b) = obj.extract::<bool>() {
            return Ok(b);
        }
    }
    Err(PyTypeError::new_err(format!(
        "{name} must be a bool, got {} of type {type_name}",
        obj.repr()?
    )))
}

/// An agent file problem as the Python error `load` and `save` raise.
pub(super) fn file_error(path: &Path, problem: FileProblem) -> PyErr {
    agent_file_error(AgentFileError {
        path: path.to_path_buf(),
        problem,
    })
}

/// A channel width argument: an integer in `[1, MAX_NETWORK_WIDTH]`, checked before anything
/// is allocated (the limit agent files are read with, so that every agent made here loads).
pub(super) fn width_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<usize> {
    int_arg::<usize>(obj, name, &format!("[1, {MAX_NETWORK_WIDTH}]"))
        .and_then(|w| {
            if (1..=MAX_NETWORK_WIDTH).contains(&w) {
                Ok(w)
            } else {
                Err(PyValueError::new_err(""))
            }
        })
        .map_err(|e| {
            if e.is_instance_of::<PyTypeError>(obj.py()) {
                e
            } else {
                PyValueError::new_err(format!(
                    "{name} = {obj} must be an integer in [1, {MAX_NETWORK_WIDTH}] (the widest \
                     network channel an agent file holds)"
                ))
            }
        })
}

/// A reward as the agent takes it: finite, in [0, 1].
pub(super) fn unit_reward(reward: f64) -> PyResult<f32> {
    unit_value(reward, "reward")
}

/// A finite value in [0, 1] (a reward, a Q), or a `ValueError` naming it.
pub(super) fn unit_value(value: f64, name: &str) -> PyResult<f32> {
    if value.is_finite() && (0.0..=1.0).contains(&value) {
        Ok(value as f32)
    } else {
        Err(PyValueError::new_err(format!(
            "{name} {value} is not in [0, 1]"
        )))
    }
}

/// The feasibility in the next state, into `out`: every action at a terminal state, where it
/// is not used (an all-false mask, as environments return there, is fine).
pub(super) fn next_mask_into(
    next_action_mask: Option<&Bound<'_, PyAny>>,
    terminated: bool,
    count: usize,
    out: &mut Vec<bool>,
) -> PyResult<()> {
    if terminated {
        out.clear();
        out.resize(count, true);
        Ok(())
    } else {
        mask_into(next_action_mask, count, "next_action_mask", out)
    }
}

pub(super) fn action_index(action: i64, count: usize) -> PyResult<usize> {
    usize::try_from(action)
        .ok()
        .filter(|&a| a < count)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "action {action} is out of range: the agent has {count} actions"
            ))
        })
}
