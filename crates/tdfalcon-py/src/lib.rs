//! Python bindings of the `tdfalcon` workspace: the native module `tdfalcon._tdfalcon`.
//!
//! - [`art`]: `FusionART`, a fusion ART network with any channels.
//! - [`agent`]: `TDFalcon`, the reinforcement learner with rule insertion and extraction.
//! - [`env`]: `Minefield`, the native minefield (the Gymnasium `MinefieldEnv` wraps it in
//!   Python).
//! - [`convert`]: numpy arrays and parameter dicts to Rust values, with their checks.
//! - [`encode`]: `NativeEncoder`, Gymnasium observations to state vectors in Rust.
//! - [`errors`]: Rust errors as Python exceptions.
//! - [`experiment`]: one run of the minefield experiment of `tdfalcon experiment`, and its
//!   report, for the Ray sweep (`tdfalcon.sweep`).
//! - [`files`]: rule text from a file or a string, and the check that a file to read is a
//!   regular one.
//! - [`gym`]: any Gymnasium environment as a Rust environment, for the library's agent loop.
//! - [`schema`]: `Schema`, the attributes of any task, for rules and state vectors.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

pub mod agent;
pub mod art;
pub mod convert;
pub mod encode;
pub mod env;
pub mod errors;
pub mod experiment;
pub mod files;
pub mod gym;
pub mod schema;

/// The text of a rule set shipped with the project: `"p1"` (Table IV of the paper, the best
/// action per bearing), `"n"` (Table III, the moves into an adjacent obstacle) or `"p2"` (our
/// reconstruction of the lost Table V, the second-best actions).
#[pyfunction]
fn rules_text(name: &str) -> PyResult<&'static str> {
    minefield::rule_set(&name.to_ascii_lowercase())
        .map(|set| set.text)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "unknown rule set `{name}` (expected one of p1, n, p2)"
            ))
        })
}

/// Complement coding (docs/concepts/fusion-art.md §1.1): `x` followed by `1 - x` (float32), the input form fuzzy ART
/// needs so that categories are boxes; `x` is a 1-D array of values in [0, 1].
#[pyfunction]
fn complement_code<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, numpy::PyArray1<f32>>> {
    let x = convert::unit_vector(x, "x")?;
    Ok(numpy::PyArray1::from_vec(
        py,
        tdfalcon::art::complement_code(&x),
    ))
}

/// The minefield's rule schema: `{"state": [(name, kind, values), ...], "action": [...]}`,
/// kind `"numeric"` (values `None`) or `"categorical"` (the value names in encoding order).
#[pyfunction]
fn minefield_schema<'py>(py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    use tdfalcon::rules::{Kind, Role};
    let schema = minefield::schema();
    let out = pyo3::types::PyDict::new(py);
    for (role, key) in [(Role::State, "state"), (Role::Action, "action")] {
        let attrs: Vec<(String, &str, Option<Vec<String>>)> = schema
            .attributes_of(role)
            .map(|a| match &a.kind {
                Kind::Numeric => (a.name.clone(), "numeric", None),
                Kind::Categorical(values) => (a.name.clone(), "categorical", Some(values.clone())),
            })
            .collect();
        out.set_item(key, attrs)?;
    }
    Ok(out)
}

/// The native part of the `tdfalcon` Python package.
#[pymodule]
fn _tdfalcon(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<art::PyFusionArt>()?;
    m.add_class::<agent::PyTdFalcon>()?;
    m.add_class::<env::PyMinefield>()?;
    m.add_class::<schema::PySchema>()?;
    m.add_class::<encode::PyEncoder>()?;
    m.add_class::<agent::PyVectorLoop>()?;
    m.add_function(wrap_pyfunction!(rules_text, m)?)?;
    m.add_function(wrap_pyfunction!(complement_code, m)?)?;
    m.add_function(wrap_pyfunction!(minefield_schema, m)?)?;
    m.add_function(wrap_pyfunction!(experiment::minefield_run, m)?)?;
    m.add_function(wrap_pyfunction!(experiment::sweep_run_seed, m)?)?;
    m.add_function(wrap_pyfunction!(experiment::minefield_config_toml, m)?)?;
    m.add_function(wrap_pyfunction!(experiment::minefield_experiment, m)?)?;
    m.add_function(wrap_pyfunction!(experiment::minefield_curves_csv, m)?)?;
    m.add_function(wrap_pyfunction!(experiment::minefield_summary_csv, m)?)?;
    m.add_function(wrap_pyfunction!(experiment::minefield_report, m)?)?;
    m.add("RulesError", py.get_type::<errors::RulesError>())?;
    m.add("AgentFileError", py.get_type::<errors::AgentFileError>())?;
    m.add("MAX_NETWORK_WIDTH", tdfalcon::limits::MAX_NETWORK_WIDTH)?;
    // The flat parameter names still accepted, with the `section.key` of each (stubs' test).
    m.add(
        "_FLAT_PARAMETER_NAMES",
        tdfalcon::agent::params::FLAT_KEYS.to_vec(),
    )?;
    m.add(
        "MAX_AGENT_FILE_BYTES",
        tdfalcon::limits::MAX_AGENT_FILE_BYTES,
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
