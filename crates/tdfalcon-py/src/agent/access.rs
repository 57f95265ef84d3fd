//! How a call reaches the agent: refused while `run_episode` has lent it out, and never
//! borrowed while Python code runs, so that calls from several threads get a clear answer.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

use super::PyTdFalcon;
use super::episode::StepInputs;
use crate::convert::{mask_into, unit_vector_into};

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
pub(super) fn busy() -> PyErr {
    PyRuntimeError::new_err(
        "agent in use by another thread: another call is running on it; give each thread its \
         own agent (agent.copy())",
    )
}

impl PyTdFalcon {
    /// `Ok` unless the agent is lent to an episode under way (see `lent_to`).
    pub(super) fn usable(&self) -> PyResult<()> {
        match self.lent_to {
            None => Ok(()),
            Some(thread) => Err(in_use(thread)),
        }
    }

    /// `read` a call's arguments into the step buffers with the agent not borrowed, then
    /// `work` with it borrowed. Reading may run Python code (a sequence's `__getitem__`, an
    /// object's `__float__`), and Python code may let other threads in: the agent is never
    /// borrowed meanwhile, so a call from another thread runs, or gets [`busy`], instead of
    /// pyo3's bare "Already borrowed". (`read` gets the action count; what it returns goes to
    /// `work`.)
    pub(super) fn read_then<T, R>(
        slf: &Bound<'_, Self>,
        read: impl FnOnce(&mut StepInputs, usize) -> PyResult<T>,
        work: impl FnOnce(&mut Self, T) -> PyResult<R>,
    ) -> PyResult<R> {
        let (mut inputs, count) = {
            let mut this = slf.try_borrow_mut().map_err(|_| busy())?;
            this.usable()?;
            let count = this.agent.action_count();
            (std::mem::take(&mut this.inputs), count)
        };
        let read = read(&mut inputs, count);
        let mut this = slf.try_borrow_mut().map_err(|_| busy())?;
        this.inputs = inputs;
        let read = read?;
        this.usable()?;
        work(&mut this, read)
    }
}

/// The `read` of [`PyTdFalcon::read_then`] for a call given a state and its feasibility mask
/// (`act`, `greedy`, `begin_episode`): both into the step buffers.
pub(super) fn read_obs_and_mask<'a, 'py>(
    obs: &'a Bound<'py, PyAny>,
    action_mask: Option<&'a Bound<'py, PyAny>>,
) -> impl FnOnce(&mut StepInputs, usize) -> PyResult<()> + 'a {
    move |inputs, count| {
        unit_vector_into(obs, "obs", &mut inputs.state)?;
        mask_into(action_mask, count, "action_mask", &mut inputs.mask)
    }
}
