//! `tdfalcon.TDFalcon`: the TD-FALCON agent, its rules and its files.

use std::path::{Path, PathBuf};

use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyString};
use tdfalcon::agent::fidelity::{SampledState, fidelity, node_decisions};
use tdfalcon::agent::{
    ACTION, AgentError, AgentFile, Choice, Decision, Format, Metadata, Mode, Outcome, Preset,
    REWARD, STATE, TdFalcon, TdFalconParams, Transition, learning_step, run_episode,
};
use tdfalcon::rules::{
    Contradictions, ExtractOptions, InsertOptions, SimplifyOptions, VerdictThresholds, parse_rules,
    render_refinement, render_rules, render_simplified, simplify,
};

use tdfalcon::agent::{AgentFileError, FileProblem};
use tdfalcon::limits::{MAX_AGENT_FILE_BYTES, MAX_NETWORK_WIDTH};

use crate::art::{PyFusionArt, art_error, py_index, weights_array};
use crate::convert::{
    json_to_py, mask, mask_into, py_to_json, shortest_f32, unit_vector, unit_vector_into,
};
use crate::env::{PyMinefield, outcome_name};
use crate::errors::{agent_file_error, io_error, located_rules_error, rules_error, value_error};
use crate::gym::{Interruptible, PyEnv};
use crate::schema::PySchema;

/// Metadata key: the preset the parameters started from (as the `tdfalcon` command writes it).
const META_PRESET: &str = "preset";

/// An agent error: a network error keeps its mapping, everything else is a `ValueError`.
fn agent_error(e: AgentError) -> PyErr {
    match e {
        AgentError::Art(a) => art_error(a),
        other => value_error(other),
    }
}

/// A preset by name, with the names in the error.
fn preset_by_name(name: &str) -> PyResult<Preset> {
    name.parse().map_err(value_error)
}

/// The preset's parameters with `overrides` merged in (nested dicts for the channels), by
/// the library's one override path ([`TdFalconParams::with_overrides`]): an unknown key or a
/// value of the wrong type is an error naming it.
fn params_with(preset: Preset, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<TdFalconParams> {
    let mut params = preset.params();
    if let Some(overrides) = overrides {
        let over = py_to_json(overrides.as_any(), "")?;
        params = params.with_overrides(over).map_err(value_error)?;
    }
    params.check().map_err(value_error)?;
    Ok(params)
}

/// A TD-FALCON channel by index or by name (`"state"`, `"action"`, `"reward"`).
fn channel_index(channel: &Bound<'_, PyAny>) -> PyResult<usize> {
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

fn choice_dict<'py>(py: Python<'py>, choice: Choice) -> PyResult<Bound<'py, PyDict>> {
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
struct EpisodeSummary {
    steps: usize,
    total_reward: f32,
    success: bool,
}

fn episode_summary(steps: usize, total_reward: f32, success: bool) -> EpisodeSummary {
    EpisodeSummary {
        steps,
        total_reward,
        success,
    }
}

/// The dict `run_episode` returns; `normalized_step` is steps / start distance on a success.
fn episode_dict<'py>(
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
pub fn int_arg<T: TryFrom<i128>>(obj: &Bound<'_, PyAny>, name: &str, range: &str) -> PyResult<T> {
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
pub fn bool_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<bool> {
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
fn file_error(path: &Path, problem: FileProblem) -> PyErr {
    agent_file_error(AgentFileError {
        path: path.to_path_buf(),
        problem,
    })
}

/// A channel width argument: an integer in `[1, MAX_NETWORK_WIDTH]`, checked before anything
/// is allocated (the limit agent files are read with, so that every agent made here loads).
fn width_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<usize> {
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
fn unit_reward(reward: f64) -> PyResult<f32> {
    if reward.is_finite() && (0.0..=1.0).contains(&reward) {
        Ok(reward as f32)
    } else {
        Err(PyValueError::new_err(format!(
            "reward {reward} is not in [0, 1]"
        )))
    }
}

/// The feasibility in the next state, into `out`: every action at a terminal state, where it
/// is not used (an all-false mask, as environments return there, is fine).
fn next_mask_into(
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

fn action_index(action: i64, count: usize) -> PyResult<usize> {
    usize::try_from(action)
        .ok()
        .filter(|&a| a < count)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "action {action} is out of range: the agent has {count} actions"
            ))
        })
}

/// Where rule text comes from: a file (path-like, or a string naming an existing file), or
/// the string itself.
pub(crate) fn rule_source(
    rules: &Bound<'_, PyAny>,
    name: Option<String>,
) -> PyResult<(String, String)> {
    let read = |path: &Path| -> PyResult<(String, String)> {
        let limit = tdfalcon_cli::config::MAX_TEXT_FILE_BYTES;
        let cannot = |e: std::io::Error| {
            io_error(&e, format!("cannot read rule file {}: {e}", path.display()))
        };
        // Only a regular file (a FIFO nobody writes would block for ever), and no further
        // than the limit (a file of comments would exhaust memory), as the command line does.
        crate::files::regular_file(path).map_err(cannot)?;
        let bytes = tdfalcon::persist::read_bounded(path, limit)
            .map_err(cannot)?
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "rule file {} is larger than the limit of {limit} bytes",
                    path.display()
                ))
            })?;
        let text = String::from_utf8(bytes)
            .map_err(|e| cannot(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))?;
        Ok((
            name.clone().unwrap_or_else(|| path.display().to_string()),
            text,
        ))
    };
    if let Ok(s) = rules.cast::<PyString>() {
        let s: String = s.extract()?;
        let s = s.as_str();
        let path = Path::new(s);
        let one_line = !s.contains('\n');
        if one_line && !s.is_empty() && path.is_file() {
            return read(path);
        }
        let looks_like_a_path = !s.trim().is_empty() && !s.trim().contains(char::is_whitespace);
        if one_line && (s.trim_end().ends_with(".rules") || looks_like_a_path) {
            // Looks like a file name (a rule always has spaces), but there is no such file:
            // say so rather than reporting a syntax error in "p1.rules".
            return read(path);
        }
        return Ok((name.unwrap_or_else(|| "<rules>".to_string()), s.to_string()));
    }
    if rules.hasattr("__fspath__")? {
        let path: PathBuf = rules.extract()?;
        return read(&path);
    }
    Err(PyTypeError::new_err(format!(
        "rules must be rule text, a path string or an os.PathLike, got {}",
        rules.get_type().name()?
    )))
}

/// A TD-FALCON agent (SPEC section 2): a three-channel fusion ART network (state, action,
/// reward) that learns Q values by temporal differences and takes IF-THEN rules.
///
/// ```python
/// agent = tdfalcon.TDFalcon(preset="default", seed=1, terminal_update="direct",
///                         state={"vigilance": 0.2})
/// ```
///
/// `preset` is `"default"`, `"paper"`, `"java-lineage"` or `"knowledge"`; any keyword overrides a field of
/// the preset's parameters (nested dicts for the `state`, `action`, `reward` channels), as the
/// `[agent]` section of a `tdfalcon` config file does. Unknown keys and out-of-range values are a
/// `ValueError` naming them. `state_width` and `actions` size the network (18 and 5 for the
/// minefield); `seed` seeds the agent's own random generator (PCG-64).
#[pyclass(name = "TDFalcon", module = "tdfalcon")]
pub struct PyTdFalcon {
    agent: TdFalcon,
    /// The thread `run_episode` lent the agent to, while an episode of a Python environment
    /// runs without holding this object (so that the environment's Python code may let other
    /// threads in); `agent` holds a placeholder then, and every call is refused.
    lent_to: Option<std::thread::ThreadId>,
    metadata: Metadata,
    /// Where the per-step methods copy their arguments (not part of the agent).
    inputs: StepInputs,
    /// The transition `step` will learn (not part of the agent: not saved or pickled).
    episode: OpenEpisode,
}

/// Buffers `act`, `learn`, `begin_episode` and `step` copy their arrays into, kept with the
/// agent so that a warm step allocates nothing for its inputs.
#[derive(Default)]
struct StepInputs {
    state: Vec<f32>,
    next_state: Vec<f32>,
    mask: Vec<bool>,
    next_mask: Vec<bool>,
}

/// The state and the last decision of `begin_episode` / `step`: the start of the transition
/// the next `step` learns (its node credited as `learn(decided_by=...)`).
#[derive(Clone)]
struct OpenEpisode {
    /// `false` before `begin_episode` and once an episode has ended.
    open: bool,
    /// The thread that began it: a `step` from another is refused, not mixed in.
    thread: Option<std::thread::ThreadId>,
    state: Vec<f32>,
    decision: Decision,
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

/// The error of a call on an agent that `run_episode` is running an episode with.
fn in_use(thread: std::thread::ThreadId) -> PyErr {
    let whose = if thread == std::thread::current().id() {
        "this thread (a call from inside the environment's step or reset)"
    } else {
        "another thread"
    };
    PyRuntimeError::new_err(format!(
        "agent in use by {whose}: run_episode is running an episode with it; call again when \
         it returns (give each thread its own agent, e.g. agent.copy())"
    ))
}

/// The error of a call on an agent another call holds at the moment.
fn busy() -> PyErr {
    PyRuntimeError::new_err(
        "agent in use by another thread: another call is running on it; give each thread its \
         own agent (agent.copy())",
    )
}

/// The preset an agent's metadata names, if any.
fn preset_of(metadata: &Metadata) -> Option<Preset> {
    metadata.get(META_PRESET).and_then(|n| Preset::from_name(n))
}

impl PyTdFalcon {
    /// The schema rules are read against: the one given (`tdfalcon.Schema`), else the
    /// minefield's.
    /// (A schema that does not fit the agent's widths is refused by the library.)
    fn schema(&self, given: Option<&PySchema>) -> tdfalcon::rules::Schema {
        given.map_or_else(minefield::schema, |s| s.schema.clone())
    }

    fn from_file(file: AgentFile) -> Self {
        Self::with_agent(file.agent, file.metadata)
    }

    fn with_agent(agent: TdFalcon, metadata: Metadata) -> Self {
        Self {
            agent,
            lent_to: None,
            metadata,
            inputs: StepInputs::default(),
            episode: OpenEpisode::default(),
        }
    }

    /// `Ok` unless the agent is lent to an episode under way (see `lent_to`).
    fn usable(&self) -> PyResult<()> {
        match self.lent_to {
            None => Ok(()),
            Some(thread) => Err(in_use(thread)),
        }
    }

    /// Observations (and masks, or every action feasible) as states to decide in.
    fn sampled_states(
        &self,
        states: &Bound<'_, PyAny>,
        action_masks: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Vec<SampledState>> {
        let masks: Option<Vec<Bound<'_, PyAny>>> = action_masks
            .filter(|m| !m.is_none())
            .map(|m| m.try_iter()?.collect::<PyResult<_>>())
            .transpose()?;
        let mut out = Vec::new();
        for (i, obs) in states.try_iter()?.enumerate() {
            let state = unit_vector(&obs?, &format!("states[{i}]"))?;
            self.agent
                .network()
                .check_channel(STATE, &state)
                .map_err(|e| PyValueError::new_err(format!("states[{i}]: {e}")))?;
            let m = match &masks {
                Some(ms) => Some(ms.get(i).ok_or_else(|| {
                    PyValueError::new_err(format!(
                        "action_masks has {} entries, fewer than the states",
                        ms.len()
                    ))
                })?),
                None => None,
            };
            let mask = mask(m, self.agent.action_count(), &format!("action_masks[{i}]"))?;
            out.push(SampledState { state, mask });
        }
        if let Some(ms) = &masks
            && ms.len() != out.len()
        {
            return Err(PyValueError::new_err(format!(
                "action_masks has {} entries for {} states",
                ms.len(),
                out.len()
            )));
        }
        Ok(out)
    }

    fn file(&self) -> AgentFile {
        let mut file = AgentFile::new(self.agent.clone());
        file.metadata = self.metadata.clone();
        file
    }
}

#[pymethods]
impl PyTdFalcon {
    #[new]
    #[pyo3(signature = (preset="default", *, state_width=None, actions=None, seed=None, **overrides))]
    fn new(
        preset: &str,
        state_width: Option<&Bound<'_, PyAny>>,
        actions: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
        overrides: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let state_width =
            state_width.map_or(Ok(minefield::STATE_WIDTH), |w| width_arg(w, "state_width"))?;
        let actions = actions.map_or(Ok(minefield::Move::COUNT), |a| width_arg(a, "actions"))?;
        // The network's channels: state, action, reward (2).
        tdfalcon::limits::check_widths(&[state_width, actions, 2]).map_err(|_| {
            PyValueError::new_err(format!(
                "state_width + actions + 2 = {} is over the limit of {MAX_NETWORK_WIDTH} \
                 elements a node may have",
                state_width + actions + 2
            ))
        })?;
        let seed = seed.map_or(Ok(0), |s| int_arg::<u64>(s, "seed", "[0, 2**64)"))?;
        let p = preset_by_name(preset)?;
        let params = params_with(p, overrides)?;
        let agent = TdFalcon::new(params, state_width, actions, seed).map_err(agent_error)?;
        let mut metadata = Metadata::new();
        metadata.insert(META_PRESET.into(), p.name().into());
        Ok(Self::with_agent(agent, metadata))
    }

    /// The parameters of a preset as a dict (the starting point of the keyword overrides).
    #[staticmethod]
    fn preset_params<'py>(py: Python<'py>, preset: &str) -> PyResult<Bound<'py, PyAny>> {
        let mut value =
            serde_json::to_value(preset_by_name(preset)?.params()).map_err(value_error)?;
        shortest_f32(&mut value);
        json_to_py(py, &value)
    }

    /// The agent's parameters as a dict.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.usable()?;
        let mut value = serde_json::to_value(self.agent.params()).map_err(value_error)?;
        shortest_f32(&mut value);
        json_to_py(py, &value)
    }

    /// The free-form metadata saved with the agent (a copy; `preset` is set at creation).
    #[getter]
    fn metadata(&self) -> Metadata {
        self.metadata.clone()
    }

    /// Committed nodes.
    #[getter]
    fn node_count(&self) -> PyResult<usize> {
        self.usable()?;
        Ok(self.agent.node_count())
    }

    /// Width of the state channel.
    #[getter]
    fn state_width(&self) -> PyResult<usize> {
        self.usable()?;
        Ok(self.agent.state_width())
    }

    /// Number of actions.
    #[getter]
    fn action_count(&self) -> PyResult<usize> {
        self.usable()?;
        Ok(self.agent.action_count())
    }

    /// Trials finished (`end_trial` calls).
    #[getter]
    fn trials(&self) -> PyResult<u64> {
        self.usable()?;
        Ok(self.agent.trials())
    }

    /// The exploration rate ε; settable (a value in [0, 1]).
    #[getter]
    fn epsilon(&self) -> PyResult<f32> {
        self.usable()?;
        Ok(self.agent.epsilon())
    }

    #[setter]
    fn set_epsilon(&mut self, epsilon: f32) -> PyResult<()> {
        self.usable()?;
        if !(0.0..=1.0).contains(&epsilon) {
            return Err(PyValueError::new_err(format!(
                "epsilon = {epsilon} must be in [0, 1]"
            )));
        }
        self.agent.set_epsilon(epsilon);
        Ok(())
    }

    /// ε-greedy action selection among the feasible actions (`action_mask`: one bool per
    /// action, `None` for all). Returns the action; with `return_info=True`, `(action,
    /// {"choice": "explored" | "exploited" | "no-node", "node": int | None})`.
    #[pyo3(signature = (obs, action_mask=None, return_info=false))]
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        action_mask: Option<&Bound<'py, PyAny>>,
        return_info: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.usable()?;
        let inputs = &mut self.inputs;
        unit_vector_into(obs, "obs", &mut inputs.state)?;
        mask_into(
            action_mask,
            self.agent.action_count(),
            "action_mask",
            &mut inputs.mask,
        )?;
        let d = self
            .agent
            .act(&inputs.state, &inputs.mask)
            .map_err(agent_error)?;
        if return_info {
            Ok((d.action, choice_dict(py, d.choice)?)
                .into_pyobject(py)?
                .into_any())
        } else {
            Ok(d.action.into_pyobject(py)?.into_any())
        }
    }

    /// The greedy action among the feasible ones, or `None` when no node answers for the
    /// state (an empty network, say). Draws no random number and learns nothing.
    #[pyo3(signature = (obs, action_mask=None))]
    fn greedy(
        &self,
        obs: &Bound<'_, PyAny>,
        action_mask: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Option<usize>> {
        self.usable()?;
        let state = unit_vector(obs, "obs")?;
        let mask = mask(action_mask, self.agent.action_count(), "action_mask")?;
        self.agent
            .network()
            .check_channel(STATE, &state)
            .map_err(art_error)?;
        let g = self
            .agent
            .greedy_action(&state, &mask)
            .map_err(agent_error)?;
        Ok(g.map(|g| g.action))
    }

    /// `Q(s, a)` of every action by per-action evaluation (float32, one per action; the
    /// initial Q where no node answers).
    fn q_values<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.usable()?;
        let state = unit_vector(obs, "obs")?;
        let initial = self.agent.params().initial_q;
        let q = self.agent.q_values(&state).map_err(agent_error)?;
        Ok(PyArray1::from_vec(
            py,
            q.into_iter()
                .map(|v| v.map_or(initial, |(_, q)| q))
                .collect(),
        ))
    }

    /// Learn one transition (SPEC 2.3): the TD target from `reward` and `next_obs` (not
    /// bootstrapped when `terminated`), then a learning presentation of `(obs, action,
    /// Q_new)`. `next_action_mask` is the feasibility in `next_obs` (`None`: all feasible);
    /// `next_action` is the action taken next, for SARSA. `decided_by` is the node whose
    /// exploited decision chose `action` (the `"node"` of `act(..., return_info=True)`), which
    /// `credit_deciding_node` credits; `None` credits nothing. Also ends the step (ε decays
    /// here when `epsilon_decay_unit` is `"step"`). Returns `{"q_old", "q_new", "td_error",
    /// "node", "committed"}`.
    #[pyo3(signature = (obs, action, reward, next_obs, terminated, next_action_mask=None, next_action=None, decided_by=None))]
    #[allow(clippy::too_many_arguments)]
    fn learn<'py>(
        &mut self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        action: i64,
        reward: f64,
        next_obs: &Bound<'py, PyAny>,
        terminated: bool,
        next_action_mask: Option<&Bound<'py, PyAny>>,
        next_action: Option<i64>,
        decided_by: Option<isize>,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.usable()?;
        let count = self.agent.action_count();
        let inputs = &mut self.inputs;
        unit_vector_into(obs, "obs", &mut inputs.state)?;
        unit_vector_into(next_obs, "next_obs", &mut inputs.next_state)?;
        let action = action_index(action, count)?;
        let reward = unit_reward(reward)?;
        next_mask_into(next_action_mask, terminated, count, &mut inputs.next_mask)?;
        let next_action = next_action.map(|a| action_index(a, count)).transpose()?;
        let decided_by = decided_by
            .map(|n| py_index(n, self.agent.node_count(), "decided_by"))
            .transpose()?;
        let report = self
            .agent
            .learn(&Transition {
                state: &inputs.state,
                action,
                reward,
                next_state: &inputs.next_state,
                next_mask: &inputs.next_mask,
                terminated,
                next_action,
                decided_by,
            })
            .map_err(agent_error)?;
        self.agent.end_step();
        let d = PyDict::new(py);
        d.set_item(intern!(py, "q_old"), report.q_old)?;
        d.set_item(intern!(py, "q_new"), report.q_new)?;
        d.set_item(intern!(py, "td_error"), report.td_error)?;
        d.set_item(intern!(py, "node"), report.node)?;
        d.set_item(intern!(py, "committed"), report.committed)?;
        Ok(d)
    }

    /// Start an episode of the fused step: `act(obs, action_mask)`, remembering the state,
    /// the action and the node that decided it for the `step` that follows. Returns the
    /// action. An episode still open is dropped (its last transition is not learned). The
    /// open episode is not part of the agent: `copy` keeps it, but a saved, pickled or loaded
    /// agent has none.
    ///
    /// ```python
    /// action = agent.begin_episode(obs, info.get("action_mask"))
    /// while action is not None:
    ///     obs, reward, terminated, truncated, info = env.step(action)
    ///     action = agent.step(reward, obs, terminated, truncated, info.get("action_mask"))
    /// agent.end_trial()
    /// ```
    ///
    /// This is the agent loop of `run_episode` (the library's) and of `train`, one call a
    /// step: the same actions, Q values and nodes as `act` in the next state followed by
    /// `learn(..., next_action_mask=..., next_action=..., decided_by=...)` of the transition
    /// into it, for less than half the binding work (each array is read once, and only the
    /// action is returned).
    #[pyo3(signature = (obs, action_mask=None))]
    fn begin_episode(
        &mut self,
        obs: &Bound<'_, PyAny>,
        action_mask: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<usize> {
        self.usable()?;
        let count = self.agent.action_count();
        let inputs = &mut self.inputs;
        // Read into the step's buffers first: a refused call leaves the open episode as it was.
        unit_vector_into(obs, "obs", &mut inputs.state)?;
        mask_into(action_mask, count, "action_mask", &mut inputs.mask)?;
        let d = self
            .agent
            .act(&inputs.state, &inputs.mask)
            .map_err(agent_error)?;
        let episode = &mut self.episode;
        std::mem::swap(&mut episode.state, &mut inputs.state);
        episode.open = true;
        episode.decision = d;
        episode.thread = Some(std::thread::current().id());
        Ok(d.action)
    }

    /// One step of the fused loop (see `begin_episode`): the transition from the episode's
    /// last state and action, with `reward`, into `next_obs`. Unless the episode ends here
    /// (`terminated` or `truncated`), first the ε-greedy action in `next_obs` among
    /// `next_action_mask` (`None`: all feasible; not read when `terminated`); then the
    /// transition is learned (not bootstrapped when `terminated`; with that action as the
    /// next one, for SARSA, and the node that decided the last action) and the step ended, as
    /// `learn` does. Returns the action to take next, or `None` when the episode has ended
    /// (call `end_trial` then). A bad argument is an error that changes nothing; `step`
    /// without an open episode is a `RuntimeError`.
    #[pyo3(signature = (reward, next_obs, terminated, truncated=false, next_action_mask=None))]
    fn step(
        &mut self,
        reward: f64,
        next_obs: &Bound<'_, PyAny>,
        terminated: bool,
        truncated: bool,
        next_action_mask: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Option<usize>> {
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
        let count = self.agent.action_count();
        let reward = unit_reward(reward)?;
        let inputs = &mut self.inputs;
        unit_vector_into(next_obs, "next_obs", &mut inputs.next_state)?;
        next_mask_into(next_action_mask, terminated, count, &mut inputs.next_mask)?;
        // Checked before `act` draws a random number, so that a bad width changes nothing
        // whether or not the episode ends here (the values were checked in reading; the
        // library's check, and message, only on a mismatch).
        if inputs.next_state.len() != self.agent.state_width() {
            self.agent
                .network()
                .check_channel(STATE, &inputs.next_state)
                .map_err(|e| PyValueError::new_err(format!("next_obs: {e}")))?;
        }
        let episode = &mut self.episode;
        episode.thread = Some(here);
        let next = learning_step(
            &mut self.agent,
            &episode.state,
            episode.decision,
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
                std::mem::swap(&mut episode.state, &mut inputs.next_state);
                episode.decision = d;
                Some(d.action)
            }
            None => {
                episode.open = false;
                None
            }
        })
    }

    /// Decrease ε by `epsilon_decay`, never below `epsilon_floor`.
    fn decay_epsilon(&mut self) -> PyResult<()> {
        self.usable()?;
        self.agent.decay_epsilon();
        Ok(())
    }

    /// End a trial: count it and, when ε decays per trial (the default), decay ε.
    fn end_trial(&mut self) -> PyResult<()> {
        self.usable()?;
        self.agent.end_trial();
        Ok(())
    }

    /// Run one episode by the Rust library's agent loop (`tdfalcon::agent::run_episode`):
    /// ε-greedy with learning and `end_trial` when `learn`, greedy otherwise (no random draw,
    /// nothing recorded: the agent is left unchanged; the lowest feasible action where no node
    /// answers). A minefield (`tdfalcon.MinefieldEnv` or the native `Minefield`) runs
    /// entirely in Rust from the field of `seed`; any other Gymnasium environment is driven
    /// through its `reset(seed=seed)` / `step` (observations in [0, 1], rewards in [0, 1],
    /// `info["action_mask"]` optional). Returns `{"outcome", "success", "steps",
    /// "total_reward", "terminated", "truncated", "start_distance", "normalized_step"}`
    /// (`outcome` and `start_distance` from the info when the environment gives them).
    #[pyo3(signature = (env, seed=None, learn=None, max_steps=None))]
    fn run_episode<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        env: &Bound<'py, PyAny>,
        seed: Option<&Bound<'py, PyAny>>,
        learn: Option<&Bound<'py, PyAny>>,
        max_steps: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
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
        let mode = if learn { Mode::Learn } else { Mode::Evaluate };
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

    /// Insert IF-THEN rules (SPEC 3.4) parsed against `schema` (a `tdfalcon.Schema`; the
    /// minefield's when `None`): `rules` is a
    /// path (an `os.PathLike`, or a string naming an existing file) or rule text. Every
    /// vigilance is 1 during insertion. `not_equal_margin` (in [0, 1]) sets how numeric
    /// `!= 1` / `!= 0` translate (`!= 1` → `(0, m)`); by default it is the preset's, as in the
    /// `tdfalcon` command (0.5 for `default`, the paper's 1 for `paper` and `java-lineage`); with `later_wins` a contradicting later rule
    /// replaces the earlier one instead of refusing the set. `name` names the text in messages.
    /// Errors (every problem of the text at once, with line, column and caret, or the
    /// contradictions) are a `tdfalcon.RulesError` (a `ValueError`); a refused insertion changes
    /// nothing. Returns `{"committed": int, "rules": [{"label", "file", "line", "node",
    /// "committed"}, ...], "superseded": [str, ...]}`.
    #[pyo3(signature = (rules, not_equal_margin=None, later_wins=false, name=None, schema=None))]
    fn insert_rules<'py>(
        &mut self,
        py: Python<'py>,
        rules: &Bound<'py, PyAny>,
        not_equal_margin: Option<f32>,
        later_wins: bool,
        name: Option<String>,
        schema: Option<PyRef<'py, PySchema>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.usable()?;
        let base =
            preset_of(&self.metadata).map_or_else(InsertOptions::default, Preset::insert_options);
        let mut translation = base.translation;
        if let Some(m) = not_equal_margin {
            translation.not_equal_margin = m;
        }
        let options = InsertOptions {
            contradictions: if later_wins {
                Contradictions::LaterWins
            } else {
                Contradictions::Refuse
            },
            translation,
        };
        options
            .check()
            .map_err(|e| PyValueError::new_err(format!("not_equal_margin: {e}")))?;
        let (file, text) = rule_source(rules, name)?;
        let schema = self.schema(schema.as_deref());
        let parsed = parse_rules(&schema, &file, &text).map_err(|e| located_rules_error(py, &e))?;
        let report = self
            .agent
            .insert_rules(&schema, &parsed, &options)
            .map_err(rules_error)?;
        let list = PyList::empty(py);
        for r in &report.inserted {
            let d = PyDict::new(py);
            d.set_item("label", &r.rule.label)?;
            d.set_item("file", &r.rule.file)?;
            d.set_item("line", r.rule.line)?;
            d.set_item("node", r.node)?;
            d.set_item("committed", r.committed)?;
            list.append(d)?;
        }
        let out = PyDict::new(py);
        out.set_item("committed", report.committed)?;
        out.set_item("rules", list)?;
        out.set_item(
            "superseded",
            report
                .superseded
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>(),
        )?;
        Ok(out)
    }

    /// Every node read back as a rule (SPEC 3.5), as a rule file's text (`N1` is node 0).
    /// With `as_list=True`, a list of `{"node", "rule", "exact", "notes"}` instead (with
    /// `states`: `{"nodes", "rule", "decided"}`).
    ///
    /// The options are those of `tdfalcon rules extract` (docs/rules.md): the readable form
    /// by default (`decimals` 2, `dont_care_tolerance`, `category_threshold`, `zero_below`,
    /// `widen_bounds`),
    /// the exact one with `exact=True` (`decimals` 3). Given `states` (observations, with
    /// `action_masks` or all actions feasible), the rules are ranked by how often their node
    /// gives the greedy decision there, then `prune` (drop the rules that never decided),
    /// `merge` (same move, REWARDs within `merge_reward_tolerance`, boxes that overlap or
    /// touch) and `top` (keep the first N) apply. `schema` names the attributes (a
    /// `tdfalcon.Schema`; the minefield's when `None`).
    #[pyo3(signature = (as_list=false, *, exact=false, decimals=None, dont_care_tolerance=0.05, category_threshold=0.5, zero_below=0.001, widen_bounds=false, states=None, action_masks=None, prune=false, merge=false, merge_reward_tolerance=0.1, top=None, schema=None))]
    #[allow(clippy::too_many_arguments)]
    fn extract_rules<'py>(
        &self,
        py: Python<'py>,
        as_list: bool,
        exact: bool,
        decimals: Option<u32>,
        dont_care_tolerance: f32,
        category_threshold: f32,
        zero_below: f32,
        widen_bounds: bool,
        states: Option<&Bound<'py, PyAny>>,
        action_masks: Option<&Bound<'py, PyAny>>,
        prune: bool,
        merge: bool,
        merge_reward_tolerance: f32,
        top: Option<usize>,
        schema: Option<PyRef<'py, PySchema>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.usable()?;
        let base = if exact {
            ExtractOptions::exact()
        } else {
            ExtractOptions::default()
        };
        let options = ExtractOptions {
            decimals: decimals.unwrap_or(base.decimals),
            dont_care_tolerance,
            category_threshold,
            zero_below,
            widen_bounds,
            ..base
        };
        options.check().map_err(value_error)?;
        let schema = self.schema(schema.as_deref());
        let rules = self
            .agent
            .extract_rules(&schema, &options)
            .map_err(value_error)?;
        let Some(states) = states else {
            if prune || merge || top.is_some() {
                return Err(PyValueError::new_err(
                    "prune, merge and top rank the rules by their decisions: give states",
                ));
            }
            if !as_list {
                return Ok(render_rules(&rules).into_pyobject(py)?.into_any());
            }
            let list = PyList::empty(py);
            for r in &rules {
                let d = PyDict::new(py);
                d.set_item("node", r.node)?;
                d.set_item("rule", r.rule.to_string())?;
                d.set_item("exact", r.exact)?;
                d.set_item("notes", r.notes.clone())?;
                list.append(d)?;
            }
            return Ok(list.into_any());
        };
        let sampled = self.sampled_states(states, action_masks)?;
        let simplify_options = SimplifyOptions {
            prune_unused: prune,
            merge,
            merge_reward_tolerance,
            decimals: options.decimals,
            rank: true,
            top,
        };
        let decided = node_decisions(&self.agent, &sampled).map_err(agent_error)?;
        let simplified =
            simplify(&rules, &decided, &schema, &simplify_options).map_err(value_error)?;
        if !as_list {
            return Ok(render_simplified(&simplified).into_pyobject(py)?.into_any());
        }
        let list = PyList::empty(py);
        for r in &simplified {
            let d = PyDict::new(py);
            d.set_item("nodes", r.nodes.clone())?;
            d.set_item("rule", r.rule.to_string())?;
            d.set_item("decided", r.decided)?;
            list.append(d)?;
        }
        Ok(list.into_any())
    }

    /// How faithfully `rules` (rule text or a rule file) reproduce this agent's greedy
    /// decisions on `states` (with `action_masks`, or every action feasible): the rules are
    /// inserted into a fresh agent with this agent's parameters (the later of two
    /// contradicting rules wins) and its greedy action is compared with this agent's.
    /// Returns `{"states", "agreed", "agreement", "undecided", "network_undecided", "rules":
    /// [{"label", "decided", "agreed"}, ...]}`. `schema` as for `insert_rules`.
    #[pyo3(signature = (rules, states, action_masks=None, *, schema=None))]
    fn rule_fidelity<'py>(
        &self,
        py: Python<'py>,
        rules: &Bound<'py, PyAny>,
        states: &Bound<'py, PyAny>,
        action_masks: Option<&Bound<'py, PyAny>>,
        schema: Option<PyRef<'py, PySchema>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.usable()?;
        let (file, text) = rule_source(rules, None)?;
        let schema = self.schema(schema.as_deref());
        let parsed = parse_rules(&schema, &file, &text).map_err(|e| located_rules_error(py, &e))?;
        let sampled = self.sampled_states(states, action_masks)?;
        let base =
            preset_of(&self.metadata).map_or_else(InsertOptions::default, Preset::insert_options);
        let options = InsertOptions {
            contradictions: Contradictions::LaterWins,
            ..base
        };
        let report =
            fidelity(&self.agent, &schema, &parsed, &options, &sampled).map_err(rules_error)?;
        let list = PyList::empty(py);
        for r in &report.rules {
            let d = PyDict::new(py);
            d.set_item("label", &r.label)?;
            d.set_item("decided", r.decided)?;
            d.set_item("agreed", r.agreed)?;
            list.append(d)?;
        }
        let out = PyDict::new(py);
        out.set_item("states", report.states)?;
        out.set_item("agreed", report.agreed)?;
        out.set_item("agreement", report.agreement())?;
        out.set_item("undecided", report.undecided)?;
        out.set_item("network_undecided", report.network_undecided)?;
        out.set_item("rules", list)?;
        Ok(out)
    }

    /// What learning did to every inserted rule: a list of `{"rule", "file", "line", "node",
    /// "reward", "q", "selections", "action_changed", "verdict"}` (verdict: kept,
    /// strengthened, weakened, overruled, superseded), or the text table with `as_text=True`.
    #[pyo3(signature = (as_text=false))]
    fn refinement_report<'py>(
        &self,
        py: Python<'py>,
        as_text: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.usable()?;
        let rows = self
            .agent
            .refinement_report(&VerdictThresholds::default())
            .map_err(agent_error)?;
        if as_text {
            return Ok(render_refinement(&rows).into_pyobject(py)?.into_any());
        }
        let list = PyList::empty(py);
        for r in &rows {
            let d = PyDict::new(py);
            d.set_item("rule", &r.rule.label)?;
            d.set_item("file", &r.rule.file)?;
            d.set_item("line", r.rule.line)?;
            d.set_item("node", r.node)?;
            d.set_item("reward", r.reward)?;
            d.set_item("q", r.q)?;
            d.set_item("selections", r.selections)?;
            d.set_item("action_changed", r.action_changed)?;
            d.set_item("verdict", r.verdict.to_string())?;
            list.append(d)?;
        }
        Ok(list.into_any())
    }

    /// A node's weights on a channel (an index or `"state"`, `"action"`, `"reward"`).
    fn weights<'py>(
        &self,
        py: Python<'py>,
        node: isize,
        channel: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.usable()?;
        let channel = channel_index(channel)?;
        let node = py_index(node, self.agent.node_count(), "node")?;
        let w = self
            .agent
            .network()
            .weights(node, channel)
            .map_err(art_error)?;
        Ok(PyArray1::from_vec(py, w))
    }

    /// Every node's weights on a channel, shape `(nodes, width)`.
    fn weights_array<'py>(
        &self,
        py: Python<'py>,
        channel: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.usable()?;
        let channel = channel_index(channel)?;
        weights_array(py, self.agent.network(), channel)
    }

    /// The Q value of a node (the agent's Q read-out).
    fn node_q(&self, node: isize) -> PyResult<f32> {
        self.usable()?;
        let node = py_index(node, self.agent.node_count(), "node")?;
        self.agent.node_q(node).map_err(agent_error)
    }

    /// Where a node came from: `(origin, rules, since_trial)`, `origin` `"rule"` or
    /// `"learned"`, `rules` the `(label, file, line)` of every rule the node holds, and
    /// `since_trial` the trials finished when it was created (`None` when not recorded).
    #[allow(clippy::type_complexity)]
    fn provenance(
        &self,
        node: isize,
    ) -> PyResult<(&'static str, Vec<(String, String, usize)>, Option<u64>)> {
        self.usable()?;
        let node = py_index(node, self.agent.node_count(), "node")?;
        let p = self
            .agent
            .provenance(node)
            .ok_or_else(|| pyo3::exceptions::PyIndexError::new_err("node out of range"))?;
        Ok(match p.origin {
            tdfalcon::agent::Origin::Learned => ("learned", Vec::new(), p.since_trial),
            tdfalcon::agent::Origin::Rules(rules) => (
                "rule",
                rules
                    .into_iter()
                    .map(|r| (r.label, r.file, r.line))
                    .collect(),
                p.since_trial,
            ),
        })
    }

    /// A copy of the agent's network as a `FusionART`.
    #[getter]
    fn network(&self) -> PyResult<PyFusionArt> {
        self.usable()?;
        Ok(PyFusionArt::from_network(self.agent.network().clone()))
    }

    /// Save the agent in the `tdfalcon` command's agent file format (JSON for a `.json` path,
    /// the checksummed binary form otherwise), atomically. `metadata` (str → str) is added to
    /// the agent's own.
    #[pyo3(signature = (path, metadata=None))]
    fn save(&self, path: PathBuf, metadata: Option<Metadata>) -> PyResult<()> {
        self.usable()?;
        let mut file = self.file();
        file.metadata.extend(metadata.unwrap_or_default());
        let failed = |problem| file_error(&path, problem);
        let bytes = file.to_bytes(Format::from_path(&path)).map_err(&failed)?;
        // What `load` would refuse is not written (the limit is the reader's).
        if bytes.len() as u64 > MAX_AGENT_FILE_BYTES {
            return Err(failed(FileProblem::Encode(format!(
                "the file would be {} bytes, over the limit of {MAX_AGENT_FILE_BYTES} bytes \
                 that load reads",
                bytes.len()
            ))));
        }
        tdfalcon::persist::write_atomically(&path, &bytes)
            .map_err(|e| failed(FileProblem::Write(e)))
    }

    /// Load an agent file written by `save` or by the `tdfalcon` command (either form). A file
    /// that cannot be read is an `OSError`; one whose content is wrong a
    /// `tdfalcon.AgentFileError` (a `ValueError`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        crate::files::regular_file(&path).map_err(|e| file_error(&path, FileProblem::Read(e)))?;
        AgentFile::load(&path)
            .map(Self::from_file)
            .map_err(agent_file_error)
    }

    /// The agent file's bytes (binary form, or JSON with `json=True`).
    #[pyo3(signature = (json=false))]
    fn to_bytes<'py>(&self, py: Python<'py>, json: bool) -> PyResult<Bound<'py, PyBytes>> {
        self.usable()?;
        let format = if json { Format::Json } else { Format::Binary };
        let bytes = self.file().to_bytes(format).map_err(value_error)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// An agent from `to_bytes`' bytes (either form, checked as `load` checks a file).
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Self> {
        AgentFile::from_bytes(data)
            .map(Self::from_file)
            .map_err(|p| crate::errors::AgentFileError::new_err(p.to_string()))
    }

    /// A copy of the agent (its random generator included: both go on identically, an
    /// episode of `begin_episode` / `step` included).
    fn copy(&self) -> PyResult<Self> {
        self.usable()?;
        Ok(Self {
            agent: self.agent.clone(),
            lent_to: None,
            metadata: self.metadata.clone(),
            inputs: StepInputs::default(),
            // The copy's episode goes on in whichever thread steps it first.
            episode: OpenEpisode {
                thread: None,
                ..self.episode.clone()
            },
        })
    }

    fn __copy__(&self) -> PyResult<Self> {
        self.copy()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyDict>) -> PyResult<Self> {
        self.copy()
    }

    /// Pickle support (through the binary agent file form).
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let py = slf.py();
        let bytes = slf.try_borrow().map_err(|_| busy())?.to_bytes(py, false)?;
        Ok((slf.get_type().getattr("from_bytes")?, (bytes,)))
    }

    fn __repr__(&self) -> PyResult<String> {
        self.usable()?;
        let preset = self
            .metadata
            .get(META_PRESET)
            .map_or("?", String::as_str)
            .to_string();
        Ok(format!(
            "TDFalcon(preset={preset:?}, state_width={}, actions={}, nodes={}, epsilon={})",
            self.agent.state_width(),
            self.agent.action_count(),
            self.agent.node_count(),
            self.agent.epsilon()
        ))
    }
}
