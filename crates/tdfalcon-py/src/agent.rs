//! `tdfalcon.TDFalcon`: the TD-FALCON agent, its rules and its files.

use std::path::PathBuf;

use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use tdfalcon::agent::{
    AgentFile, FileProblem, Format, LearnReport, Metadata, Preset, STATE, TdFalcon, Transition,
};
use tdfalcon::limits::{MAX_AGENT_FILE_BYTES, MAX_NETWORK_WIDTH};

use crate::art::{PyFusionArt, art_error, py_index, weights_array};
use crate::convert::{json_to_py, shortest_f32, unit_vector_into};
use crate::errors::{agent_file_error, value_error};
use crate::schema::PySchema;
use args::{
    action_index, agent_error, channel_index, choice_dict, file_error, int_arg, next_mask_into,
    params_with, preset_by_name, unit_reward, unit_value, width_arg,
};

mod access;
mod args;
mod episode;
mod knowledge;
mod loops;
mod vector;

use access::{busy, read_obs_and_mask};
use episode::{OpenEpisode, StepInputs};
pub use vector::PyVectorLoop;

/// Metadata key: the preset the parameters started from (as the `tdfalcon` command writes it).
const META_PRESET: &str = "preset";

/// A TD-FALCON agent (docs/concepts/td-falcon.md §2): a three-channel fusion ART network (state, action,
/// reward) that learns Q values by temporal differences and takes IF-THEN rules.
///
/// ```python
/// agent = tdfalcon.TDFalcon(preset="default", seed=1, terminal_update="direct",
///                         state={"vigilance": 0.2})
/// ```
///
/// `preset` is `"default"`, `"paper"`, `"java-lineage"`, `"knowledge"` or `"trust"`; any keyword overrides a field of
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

/// A transition as `learn` and `relearn` take it from Python, before it is read and checked.
struct GivenTransition<'a, 'py> {
    obs: &'a Bound<'py, PyAny>,
    action: i64,
    reward: f64,
    next_obs: &'a Bound<'py, PyAny>,
    terminated: bool,
    next_action_mask: Option<&'a Bound<'py, PyAny>>,
    next_action: Option<i64>,
}

/// How a given transition is learned.
#[derive(Clone, Copy)]
enum Learning {
    /// The step as it happens (`learn`), crediting `decided_by`; the step is then ended.
    Step { decided_by: Option<isize> },
    /// A stored transition learned again (`relearn`).
    Replay,
}

/// What `learn` and `relearn` return: `{"q_old", "q_new", "td_error", "node", "committed"}`.
fn learn_report_dict<'py>(py: Python<'py>, report: &LearnReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(intern!(py, "q_old"), report.q_old)?;
    d.set_item(intern!(py, "q_new"), report.q_new)?;
    d.set_item(intern!(py, "td_error"), report.td_error)?;
    d.set_item(intern!(py, "node"), report.node)?;
    d.set_item(intern!(py, "committed"), report.committed)?;
    Ok(d)
}

/// The preset an agent's metadata names, if any.
fn preset_of(metadata: &Metadata) -> Option<Preset> {
    metadata.get(META_PRESET).and_then(|n| Preset::from_name(n))
}

impl PyTdFalcon {
    /// `learn` or `relearn` (as `how` says) of a transition given from Python, its values read
    /// into the step buffers and checked.
    fn learn_given(
        slf: &Bound<'_, Self>,
        given: GivenTransition<'_, '_>,
        how: Learning,
    ) -> PyResult<LearnReport> {
        let GivenTransition {
            obs,
            action,
            reward,
            next_obs,
            terminated,
            next_action_mask,
            next_action,
        } = given;
        Self::read_then(
            slf,
            |inputs, count| {
                unit_vector_into(obs, "obs", &mut inputs.state)?;
                unit_vector_into(next_obs, "next_obs", &mut inputs.next_state)?;
                let action = action_index(action, count)?;
                let reward = unit_reward(reward)?;
                next_mask_into(next_action_mask, terminated, count, &mut inputs.next_mask)?;
                let next_action = next_action.map(|a| action_index(a, count)).transpose()?;
                Ok((action, reward, next_action))
            },
            |this, (action, reward, next_action)| {
                let decided_by = match how {
                    Learning::Step { decided_by } => decided_by
                        .map(|n| py_index(n, this.agent.node_count(), "decided_by"))
                        .transpose()?,
                    Learning::Replay => None,
                };
                let inputs = &this.inputs;
                let t = Transition {
                    state: &inputs.state,
                    action,
                    reward,
                    next_state: &inputs.next_state,
                    next_mask: &inputs.next_mask,
                    terminated,
                    next_action,
                    decided_by,
                };
                let report = match how {
                    Learning::Step { .. } => this.agent.learn(&t),
                    Learning::Replay => this.agent.relearn(&t),
                }
                .map_err(agent_error)?;
                if let Learning::Step { .. } = how {
                    this.agent.end_step();
                }
                Ok(report)
            },
        )
    }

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
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        action_mask: Option<&Bound<'py, PyAny>>,
        return_info: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let d = Self::read_then(slf, read_obs_and_mask(obs, action_mask), |this, ()| {
            let inputs = &this.inputs;
            this.agent
                .act(&inputs.state, &inputs.mask)
                .map_err(agent_error)
        })?;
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
        slf: &Bound<'_, Self>,
        obs: &Bound<'_, PyAny>,
        action_mask: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Option<usize>> {
        Self::read_then(slf, read_obs_and_mask(obs, action_mask), |this, ()| {
            let inputs = &this.inputs;
            this.agent
                .network()
                .check_channel(STATE, &inputs.state)
                .map_err(art_error)?;
            let g = this
                .agent
                .greedy_action(&inputs.state, &inputs.mask)
                .map_err(agent_error)?;
            Ok(g.map(|g| g.action))
        })
    }

    /// `Q(s, a)` of every action by per-action evaluation (float32, one per action; the
    /// initial Q where no node answers).
    fn q_values<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let (q, initial) = Self::read_then(
            slf,
            |inputs, _| unit_vector_into(obs, "obs", &mut inputs.state),
            |this, ()| {
                let initial = this.agent.params().td.initial_q;
                let q = this
                    .agent
                    .q_values(&this.inputs.state)
                    .map_err(agent_error)?;
                Ok((q, initial))
            },
        )?;
        Ok(PyArray1::from_iter(
            py,
            q.into_iter().map(|v| v.map_or(initial, |(_, q)| q)),
        ))
    }

    /// Learn one transition (docs/concepts/td-falcon.md §2.3): the TD target from `reward` and `next_obs` (not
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
        slf: &Bound<'py, Self>,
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
        let given = GivenTransition {
            obs,
            action,
            reward,
            next_obs,
            terminated,
            next_action_mask,
            next_action,
        };
        let report = Self::learn_given(slf, given, Learning::Step { decided_by })?;
        learn_report_dict(py, &report)
    }

    /// Learn a stored transition again (experience replay): the TD target from the network
    /// as it is now and its learning presentation, counted in the learning node's rate. No
    /// eligibility trace, credit or trust label, and the step is not ended (ε does not
    /// decay). The arguments are `learn`'s, without `decided_by`. Returns `{"q_old",
    /// "q_new", "td_error", "node", "committed"}`.
    #[pyo3(signature = (obs, action, reward, next_obs, terminated, next_action_mask=None, next_action=None))]
    #[allow(clippy::too_many_arguments)]
    fn relearn<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        action: i64,
        reward: f64,
        next_obs: &Bound<'py, PyAny>,
        terminated: bool,
        next_action_mask: Option<&Bound<'py, PyAny>>,
        next_action: Option<i64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let given = GivenTransition {
            obs,
            action,
            reward,
            next_obs,
            terminated,
            next_action_mask,
            next_action,
        };
        let report = Self::learn_given(slf, given, Learning::Replay)?;
        learn_report_dict(py, &report)
    }

    /// Learn a given value: a learning presentation of `(obs, action, (q, 1 − q))`, as `learn`
    /// presents its TD target, for targets worked out by the caller (a Monte Carlo return, an
    /// n-step return, a value shared between agents). No TD target, traces, credit or trust
    /// label, and the step is not ended. `q` is in [0, 1]. Returns `{"node", "committed"}`.
    #[pyo3(signature = (obs, action, q))]
    fn learn_value<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        action: i64,
        q: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let learned = Self::read_then(
            slf,
            |inputs, count| {
                unit_vector_into(obs, "obs", &mut inputs.state)?;
                Ok((action_index(action, count)?, unit_value(q, "q")?))
            },
            |this, (action, q)| {
                let inputs = &this.inputs;
                this.agent
                    .learn_value(&inputs.state, action, q)
                    .map_err(agent_error)
            },
        )?;
        let d = PyDict::new(py);
        d.set_item(intern!(py, "node"), learned.node)?;
        d.set_item(intern!(py, "committed"), learned.committed)?;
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
        slf: &Bound<'_, Self>,
        obs: &Bound<'_, PyAny>,
        action_mask: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<usize> {
        Self::begin_episode_impl(slf, obs, action_mask)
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
        slf: &Bound<'_, Self>,
        reward: f64,
        next_obs: &Bound<'_, PyAny>,
        terminated: bool,
        truncated: bool,
        next_action_mask: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Option<usize>> {
        Self::step_impl(
            slf,
            reward,
            next_obs,
            terminated,
            truncated,
            next_action_mask,
        )
    }

    /// One training episode of `train` in one call: `begin_episode(obs, info's mask)`, then
    /// `step(start + action)` (the environment's bound `step`) and the fused `step` of the
    /// agent until the episode ends, with rewards scaled by `scaling` (`("unit",)`,
    /// `("minmax", low, high)`, `("discounted", low, high, discount)` or a callable) and the
    /// episode truncated after `max_steps` steps. With `encoder` (a `NativeEncoder`) the
    /// observations are raw and encoded here (masks read as `FalconObservation` passes them
    /// on). Returns `(return, length, terminated, truncated, clipped, last_info)`.
    #[pyo3(signature = (step, obs, info, encoder, scaling, action_start=0, max_steps=None))]
    #[allow(clippy::too_many_arguments)]
    fn _train_episode<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        step: &Bound<'py, PyAny>,
        obs: &Bound<'py, PyAny>,
        info: &Bound<'py, PyDict>,
        encoder: Option<&Bound<'py, crate::encode::PyEncoder>>,
        scaling: &Bound<'py, PyAny>,
        action_start: i64,
        max_steps: Option<usize>,
    ) -> PyResult<(f64, usize, bool, bool, u64, Bound<'py, PyDict>)> {
        Self::train_episode_impl(
            slf,
            py,
            step,
            obs,
            info,
            encoder,
            scaling,
            action_start,
            max_steps,
        )
    }

    /// One greedy episode of `evaluate` in one call: `greedy` in every state (where no node
    /// answers, the action `fallback(info's action_mask)` returns), `step(start + action)`
    /// until the episode ends or after `max_steps` steps; learns nothing, draws nothing.
    /// `encoder` as for `_train_episode`. Returns `(return, length, no_node_steps,
    /// last_info)`.
    #[pyo3(signature = (step, obs, info, encoder, fallback, action_start=0, max_steps=None))]
    #[allow(clippy::too_many_arguments)]
    fn _evaluate_episode<'py>(
        &mut self,
        py: Python<'py>,
        step: &Bound<'py, PyAny>,
        obs: &Bound<'py, PyAny>,
        info: &Bound<'py, PyDict>,
        encoder: Option<&Bound<'py, crate::encode::PyEncoder>>,
        fallback: &Bound<'py, PyAny>,
        action_start: i64,
        max_steps: Option<usize>,
    ) -> PyResult<(f64, usize, usize, Bound<'py, PyDict>)> {
        self.evaluate_episode_impl(
            py,
            step,
            obs,
            info,
            encoder,
            fallback,
            action_start,
            max_steps,
        )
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
        Self::run_episode_impl(slf, py, env, seed, learn, max_steps)
    }

    /// Insert IF-THEN rules (docs/concepts/rules.md §3.4) parsed against `schema` (a `tdfalcon.Schema`; the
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
        self.insert_rules_impl(py, rules, not_equal_margin, later_wins, name, schema)
    }

    /// Every node read back as a rule (docs/concepts/rules.md §3.5), as a rule file's text (`N1` is node 0).
    /// With `as_list=True`, a list of `{"node", "rule", "exact", "notes"}` instead (with
    /// `states`: `{"nodes", "rule", "decided"}`).
    ///
    /// The options are those of `tdfalcon rules extract` (docs/reference/rule-language.md): the readable form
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
        self.extract_rules_impl(
            py,
            as_list,
            exact,
            decimals,
            dont_care_tolerance,
            category_threshold,
            zero_below,
            widen_bounds,
            states,
            action_masks,
            prune,
            merge,
            merge_reward_tolerance,
            top,
            schema,
        )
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
        self.rule_fidelity_impl(py, rules, states, action_masks, schema)
    }

    /// What learning did to every inserted rule: a list of `{"rule", "file", "line", "node",
    /// "reward", "q", "selections", "action_changed", "verdict", "exceptions"}` (verdict:
    /// kept, strengthened, weakened, overruled, superseded; exceptions: the learned nodes
    /// inside the rule's box that choose another action), or the text table with
    /// `as_text=True`.
    #[pyo3(signature = (as_text=false))]
    fn refinement_report<'py>(
        &self,
        py: Python<'py>,
        as_text: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.refinement_report_impl(py, as_text)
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
