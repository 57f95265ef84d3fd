//! The loops of `tdfalcon.train` in Rust: a whole training episode of one environment in one
//! call (`TDFalcon._train_episode`; the vector environments' step is in `vector.rs`), with the
//! helpers both loops share. Both take the raw observations when given a `NativeEncoder`, scale rewards as `tdfalcon.rewards` does, and learn by the
//! same fused step as `begin_episode` / `step` ([`OpenEpisode`]), so the agent ends with the
//! same bytes as the Python loop of those calls.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyTuple};
use tdfalcon::agent::{STATE, TdFalcon, TdFalconParams};

use super::args::{agent_error, unit_reward};
use super::{OpenEpisode, PyTdFalcon, StepInputs, busy};
use crate::convert::{mask_into, truthy_mask_into, unit_vector_into};
use crate::encode::{PyEncoder, Scratch, Source};

/// How rewards reach [0, 1]: the scalings of `tdfalcon.rewards` computed here with Python's
/// float arithmetic (the same numbers and messages), any other by calling it.
pub(super) enum RewardMap {
    /// `rewards.Unit`.
    Unit,
    /// `rewards.MinMax`.
    MinMax { low: f64, high: f64 },
    /// `rewards.DiscountedMinMax` bound to a discount.
    Discounted { low: f64, high: f64, discount: f64 },
    /// Any other scaling, called with `(reward, terminated)`.
    Call(Py<PyAny>),
}

/// A float as Python writes it (`repr`), for messages that must read as the Python scalings'.
fn py_float(py: Python<'_>, v: f64) -> String {
    PyFloat::new(py, v)
        .repr()
        .map_or_else(|_| v.to_string(), |r| r.to_string())
}

impl RewardMap {
    /// From `training._native_scaling`'s description: `("unit",)`, `("minmax", low, high)`,
    /// `("discounted", low, high, discount)`, or a callable.
    pub(super) fn from_py(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(t) = obj.cast::<PyTuple>() {
            let kind: String = t.get_item(0)?.extract()?;
            return match (kind.as_str(), t.len()) {
                ("unit", 1) => Ok(Self::Unit),
                ("minmax", 3) => Ok(Self::MinMax {
                    low: t.get_item(1)?.extract()?,
                    high: t.get_item(2)?.extract()?,
                }),
                ("discounted", 4) => Ok(Self::Discounted {
                    low: t.get_item(1)?.extract()?,
                    high: t.get_item(2)?.extract()?,
                    discount: t.get_item(3)?.extract()?,
                }),
                _ => Err(PyValueError::new_err(format!(
                    "unknown reward scaling description {}",
                    obj.repr()?
                ))),
            };
        }
        if obj.is_callable() {
            return Ok(Self::Call(obj.clone().unbind()));
        }
        Err(PyTypeError::new_err(
            "reward scaling must be a tdfalcon.rewards.RewardScaling",
        ))
    }

    fn unit(py: Python<'_>, r: f64, low: f64, high: f64) -> PyResult<f64> {
        if low <= r && r <= high {
            Ok((r - low) / (high - low))
        } else {
            Err(PyValueError::new_err(format!(
                "reward {} is outside the declared bounds [{}, {}]",
                py_float(py, r),
                py_float(py, low),
                py_float(py, high)
            )))
        }
    }

    /// The reward the agent learns from.
    pub(super) fn scale(&self, py: Python<'_>, r: f64, terminated: bool) -> PyResult<f64> {
        match *self {
            Self::Unit => {
                if (0.0..=1.0).contains(&r) {
                    Ok(r)
                } else {
                    Err(PyValueError::new_err(format!(
                        "reward {} is not in [0, 1]: give train() a reward scaling \
                         (tdfalcon.rewards.MinMax or DiscountedMinMax)",
                        py_float(py, r)
                    )))
                }
            }
            Self::MinMax { low, high } => Self::unit(py, r, low, high),
            Self::Discounted {
                low,
                high,
                discount: g,
            } => {
                let mut scaled = (1.0 - g) * Self::unit(py, r, low, high)?;
                if terminated {
                    scaled += g * Self::unit(py, 0.0, low, high)?;
                }
                // Python's `min(1.0, scaled)`.
                Ok(if scaled < 1.0 { scaled } else { 1.0 })
            }
            Self::Call(ref f) => f.bind(py).call1((r, terminated))?.extract(),
        }
    }
}

/// What `env.step` returned, checked as `tdfalcon.train` checks it.
pub(super) struct StepResult<'py> {
    pub(super) obs: Bound<'py, PyAny>,
    pub(super) reward: f64,
    pub(super) terminated: bool,
    pub(super) truncated: bool,
    pub(super) info: Bound<'py, PyDict>,
}

pub(super) fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type()
        .name()
        .map_or_else(|_| "?".into(), |n| n.to_string())
}

/// `terminated` / `truncated`: a bool or a numpy bool, else a `TypeError` naming it.
pub(super) fn flag(v: &Bound<'_, PyAny>, name: &str) -> PyResult<bool> {
    if let Ok(b) = v.cast::<PyBool>() {
        return Ok(b.is_true());
    }
    if !v.is_instance_of::<PyInt>() {
        if let Ok(b) = v.extract::<bool>() {
            return Ok(b);
        }
    }
    Err(PyTypeError::new_err(format!(
        "env.step returned {name} = {} of type {}, expected a bool",
        v.repr()?,
        type_name(v)
    )))
}

pub(super) fn parse_step<'py>(result: &Bound<'py, PyAny>) -> PyResult<StepResult<'py>> {
    let wrong_count = |n: usize| {
        PyValueError::new_err(format!(
            "env.step returned {n} values, expected 5 (obs, reward, terminated, truncated, info)"
        ))
    };
    let (obs, reward, terminated, truncated, info) = match result.cast::<PyTuple>() {
        Ok(t) if t.len() == 5 => (
            t.get_item(0)?,
            t.get_item(1)?,
            t.get_item(2)?,
            t.get_item(3)?,
            t.get_item(4)?,
        ),
        Ok(t) => return Err(wrong_count(t.len())),
        Err(_) => {
            let items: Vec<Bound<'py, PyAny>> = result.try_iter()?.collect::<PyResult<_>>()?;
            let [a, b, c, d, e] = <[_; 5]>::try_from(items).map_err(|v| wrong_count(v.len()))?;
            (a, b, c, d, e)
        }
    };
    let info = info.cast_into::<PyDict>().map_err(|e| {
        PyTypeError::new_err(format!(
            "env.step returned an info of type {}, expected a dict",
            type_name(e.into_inner().as_any())
        ))
    })?;
    let terminated = flag(&terminated, "terminated")?;
    let truncated = flag(&truncated, "truncated")?;
    let reward = reward.extract::<f64>().map_err(|_| {
        PyTypeError::new_err(format!(
            "env.step returned reward = {} of type {}, expected a number",
            reward.repr().map_or_else(|_| "?".into(), |r| r.to_string()),
            type_name(&reward)
        ))
    })?;
    Ok(StepResult {
        obs,
        reward,
        terminated,
        truncated,
        info,
    })
}

/// `int(info.get("clipped", 0))`.
pub(super) fn info_clipped(info: &Bound<'_, PyDict>) -> PyResult<u64> {
    match info.get_item(intern!(info.py(), "clipped"))? {
        None => Ok(0),
        Some(v) => match v.extract::<u64>() {
            Ok(n) => Ok(n),
            Err(_) => info.py().get_type::<PyInt>().call1((v,))?.extract(),
        },
    }
}

/// The observation into `out`: encoded natively (raw observation; returns the clipped count)
/// or read as a state vector in [0, 1].
pub(super) fn read_state(
    obs: &Bound<'_, PyAny>,
    encoder: Option<&PyEncoder>,
    what: &str,
    out: &mut Vec<f32>,
    scratch: &mut Scratch,
) -> PyResult<u64> {
    match encoder {
        Some(e) => e.encode_into(obs, Source::One, out, scratch),
        None => unit_vector_into(obs, what, out).map(|()| 0),
    }
}

/// `info["action_mask"]` into `out`: read as `FalconObservation` passes it on (any nonzero
/// feasible) when the observations are raw, else as `step` reads it.
pub(super) fn read_mask(
    info: &Bound<'_, PyDict>,
    raw: bool,
    count: usize,
    what: &str,
    out: &mut Vec<bool>,
) -> PyResult<()> {
    let mask = info
        .get_item(intern!(info.py(), "action_mask"))?
        .filter(|m| !m.is_none());
    match (mask, raw) {
        (Some(m), true) => truthy_mask_into(&m, None, count, what, out),
        (mask, _) => mask_into(mask.as_ref(), count, what, out),
    }
}

/// An episode's totals, as `train` records them.
#[derive(Clone, Copy, Default)]
pub(super) struct Totals {
    pub(super) total: f64,
    pub(super) steps: usize,
    pub(super) terminated: bool,
    pub(super) truncated: bool,
    pub(super) clipped: u64,
}

/// The encoder fits the agent, else a `ValueError` naming both widths.
pub(super) fn check_encoder(encoder: Option<&PyEncoder>, agent: &TdFalcon) -> PyResult<()> {
    match encoder {
        Some(e) if e.width() != agent.state_width() => Err(PyValueError::new_err(format!(
            "the observations encode to {} elements, but the agent's state_width is {}",
            e.width(),
            agent.state_width()
        ))),
        _ => Ok(()),
    }
}

/// The parts of a `TDFalcon` a training episode uses, lent to it.
struct Lent {
    agent: TdFalcon,
    inputs: StepInputs,
    episode: OpenEpisode,
}

/// One training episode: `begin_episode(obs, mask)`, then `env.step` / `step` until the
/// episode ends, as `train`'s loop of those calls.
#[allow(clippy::too_many_arguments)]
fn train_steps<'py>(
    py: Python<'py>,
    lent: &mut Lent,
    step: &Bound<'py, PyAny>,
    obs: &Bound<'py, PyAny>,
    info: &Bound<'py, PyDict>,
    encoder: Option<&PyEncoder>,
    scaling: &RewardMap,
    action_start: i64,
    max_steps: Option<usize>,
) -> PyResult<(Totals, Bound<'py, PyDict>)> {
    let Lent {
        agent,
        inputs,
        episode,
    } = lent;
    check_encoder(encoder, agent)?;
    let raw = encoder.is_some();
    let count = agent.action_count();
    let mut scratch = Scratch::default();
    let mut totals = Totals {
        clipped: info_clipped(info)?,
        ..Totals::default()
    };
    totals.clipped += read_state(obs, encoder, "obs", &mut inputs.state, &mut scratch)?;
    read_mask(info, raw, count, "action_mask", &mut inputs.mask)?;
    let mut action = episode.begin(agent, inputs)?;
    loop {
        py.check_signals()?;
        let result = step.call1((action_start + action as i64,))?;
        let s = parse_step(&result)?;
        totals.steps += 1;
        totals.total += s.reward;
        totals.clipped += info_clipped(&s.info)?;
        totals.terminated = s.terminated;
        totals.truncated = s.truncated || max_steps.is_some_and(|m| totals.steps >= m);
        let reward = unit_reward(scaling.scale(py, s.reward, s.terminated)?)?;
        totals.clipped += read_state(
            &s.obs,
            encoder,
            "next_obs",
            &mut inputs.next_state,
            &mut scratch,
        )?;
        if s.terminated {
            inputs.next_mask.clear();
            inputs.next_mask.resize(count, true);
        } else {
            read_mask(
                &s.info,
                raw,
                count,
                "next_action_mask",
                &mut inputs.next_mask,
            )?;
        }
        if inputs.next_state.len() != agent.state_width() {
            agent
                .network()
                .check_channel(STATE, &inputs.next_state)
                .map_err(|e| PyValueError::new_err(format!("next_obs: {e}")))?;
        }
        match episode.advance(agent, inputs, reward, totals.terminated, totals.truncated)? {
            Some(a) => action = a,
            None => return Ok((totals, s.info)),
        }
    }
}

thread_local! {
    /// The placeholder an agent holds while lent to a training episode, kept for the next
    /// episode (making one costs more than a short episode's steps).
    static SPARE: std::cell::Cell<Option<TdFalcon>> = const { std::cell::Cell::new(None) };
}

impl PyTdFalcon {
    /// See `_train_episode` (the agent lent to the episode, as `run_episode` lends it).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn train_episode_impl<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        step: &Bound<'py, PyAny>,
        obs: &Bound<'py, PyAny>,
        info: &Bound<'py, PyDict>,
        encoder: Option<&Bound<'py, PyEncoder>>,
        scaling: &Bound<'py, PyAny>,
        action_start: i64,
        max_steps: Option<usize>,
    ) -> PyResult<(f64, usize, bool, bool, u64, Bound<'py, PyDict>)> {
        let scaling = RewardMap::from_py(scaling)?;
        let placeholder = match SPARE.with(|spare| spare.take()) {
            Some(p) => p,
            None => TdFalcon::new(TdFalconParams::default(), 1, 1, 0).map_err(agent_error)?,
        };
        let mut lent = {
            let mut this = slf.try_borrow_mut().map_err(|_| busy())?;
            this.usable()?;
            this.lent_to = Some(std::thread::current().id());
            Lent {
                agent: std::mem::replace(&mut this.agent, placeholder),
                inputs: std::mem::take(&mut this.inputs),
                episode: std::mem::take(&mut this.episode),
            }
        };
        lent.episode.thread = Some(std::thread::current().id());
        let encoder = encoder.map(Bound::get);
        let result = train_steps(
            py,
            &mut lent,
            step,
            obs,
            info,
            encoder,
            &scaling,
            action_start,
            max_steps,
        );
        // Give it back (waiting out a call of another thread that holds this object for the
        // moment it takes to be refused).
        loop {
            match slf.try_borrow_mut() {
                Ok(mut this) => {
                    let placeholder = std::mem::replace(&mut this.agent, lent.agent);
                    SPARE.with(|spare| spare.set(Some(placeholder)));
                    this.inputs = lent.inputs;
                    this.episode = lent.episode;
                    this.lent_to = None;
                    break;
                }
                Err(_) => py.detach(std::thread::yield_now),
            }
        }
        let (t, info) = result?;
        Ok((t.total, t.steps, t.terminated, t.truncated, t.clipped, info))
    }
}
