//! The minefield experiment of `tdfalcon experiment`, one run at a time, for the Python sweep
//! (`tdfalcon.sweep`, which spreads runs over Ray workers).
//!
//! Everything here calls the experiment library (`tdfalcon_experiment`): the configuration path
//! ([`Config`]: preset plus overrides), [`ExperimentSpec::run_one`] for a run, and the report
//! writers for `curves.csv`, `summary.csv`, the plots and `report.md`. So a run made here is
//! the run `tdfalcon experiment` makes with the same configuration, seed and run index.

use std::cell::{Cell, RefCell};
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use tdfalcon_experiment::config::Config;
use tdfalcon_experiment::experiment::{
    Checkpoint, ExperimentResult, ExperimentSpec, RunResult, Scheme, agent_seed,
};
use tdfalcon_experiment::report::{ReportContext, write_all};

use crate::convert::py_to_json;
use crate::errors::value_error;

/// A configuration given as TOML text (what `--config` reads) or as a dictionary of the same
/// shape (`{"preset": "paper", "agent": {"state": {"vigilance": 0.2}}}`).
fn config_of(config: &Bound<'_, PyAny>) -> PyResult<Config> {
    let parsed = if let Ok(text) = config.extract::<String>() {
        Config::parse(&text, None)
    } else if config.is_instance_of::<PyDict>() {
        let json = py_to_json(config, "config")?;
        let table: toml::Table = serde_json::from_value(json)
            .map_err(|e| value_error(format!("config: not a TOML table: {e}")))?;
        Config::from_table(table, None)
    } else {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "config must be TOML text or a dict, got {}",
            config.get_type().name()?
        )));
    };
    parsed.map_err(|e| value_error(format!("config: {e:#}")))
}

/// Settings given beside the configuration, as `tdfalcon experiment --schemes --runs --trials
/// --seed` give them: they win over the configuration's `[experiment]` table.
#[derive(Default)]
struct Settings {
    schemes: Option<Vec<String>>,
    runs: Option<usize>,
    trials: Option<usize>,
    seed: Option<u64>,
}

/// [`config_of`] with `settings` applied.
fn config_with(config: &Bound<'_, PyAny>, settings: Settings) -> PyResult<Config> {
    let mut config = config_of(config)?;
    let e = &mut config.experiment;
    e.schemes = settings.schemes.unwrap_or(std::mem::take(&mut e.schemes));
    e.runs = settings.runs.unwrap_or(e.runs);
    e.trials = settings.trials.unwrap_or(e.trials);
    e.seed = settings.seed.unwrap_or(e.seed);
    Ok(config)
}

/// The experiment a configuration describes, checked as `tdfalcon experiment` checks it
/// (its runs and trials within the command's default limits, [`tdfalcon::limits`]).
fn spec_of(config: &Config) -> PyResult<ExperimentSpec> {
    use tdfalcon::limits::{MAX_RUNS, MAX_TRIALS};
    let spec = ExperimentSpec::from_config(config).map_err(|e| value_error(format!("{e:#}")))?;
    for (what, value, limit) in [
        ("runs", spec.runs, MAX_RUNS),
        ("trials", spec.trials, MAX_TRIALS),
    ] {
        if value > limit {
            return Err(value_error(format!(
                "{what} {value} is over the limit of {limit}"
            )));
        }
    }
    spec.check().map_err(|e| value_error(format!("{e:#}")))?;
    Ok(spec)
}

/// The whole configuration as TOML, presets and overrides resolved (what `report.md` records).
#[pyfunction]
#[pyo3(signature = (config, *, schemes=None, runs=None, trials=None, seed=None))]
pub fn minefield_config_toml(
    config: &Bound<'_, PyAny>,
    schemes: Option<Vec<String>>,
    runs: Option<usize>,
    trials: Option<usize>,
    seed: Option<u64>,
) -> PyResult<String> {
    let settings = Settings {
        schemes,
        runs,
        trials,
        seed,
    };
    config_with(config, settings)?
        .to_toml()
        .map_err(|e| value_error(format!("{e:#}")))
}

/// The runs a configuration asks for, checked: `schemes` (names, in order), `runs`, `trials`,
/// `seed`, `checkpoint`.
#[pyfunction]
#[pyo3(signature = (config, *, schemes=None, runs=None, trials=None, seed=None))]
pub fn minefield_experiment<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    schemes: Option<Vec<String>>,
    runs: Option<usize>,
    trials: Option<usize>,
    seed: Option<u64>,
) -> PyResult<Bound<'py, PyDict>> {
    let settings = Settings {
        schemes,
        runs,
        trials,
        seed,
    };
    let spec = spec_of(&config_with(config, settings)?)?;
    let out = PyDict::new(py);
    out.set_item(
        "schemes",
        spec.schemes.iter().map(|s| s.name()).collect::<Vec<_>>(),
    )?;
    out.set_item("runs", spec.runs)?;
    out.set_item("trials", spec.trials)?;
    out.set_item("seed", spec.seed)?;
    out.set_item("checkpoint", spec.checkpoint)?;
    Ok(out)
}

/// How often a run without the interpreter lock lets Python check for Ctrl-C.
const SIGNAL_CHECK_INTERVAL: Duration = Duration::from_millis(50);

/// Run `run` (0-based) of `scheme` of the experiment `config` describes, exactly as
/// `tdfalcon experiment` runs it, and return its checkpoints as columns: `scheme`, `run`
/// (1-based, as in `curves.csv`), `initial_nodes`, and the lists `trial`, `success_rate`,
/// `normalized_step` (None for a window without a success), `nodes`.
/// `trials` and `seed` win over the configuration's, as the command's flags do.
#[pyfunction]
#[pyo3(signature = (config, scheme, run, *, trials=None, seed=None))]
pub fn minefield_run<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    scheme: &str,
    run: usize,
    trials: Option<usize>,
    seed: Option<u64>,
) -> PyResult<Bound<'py, PyDict>> {
    let settings = Settings {
        trials,
        seed,
        ..Settings::default()
    };
    let spec = spec_of(&config_with(config, settings)?)?;
    let scheme = Scheme::from_name(scheme).map_err(|e| value_error(format!("{e:#}")))?;
    let (result, interrupt) = py.detach(|| {
        // The run holds no interpreter lock, so Python cannot see Ctrl-C until it returns:
        // take the lock now and then to let it check, and stop the run if it was pressed.
        let interrupt = RefCell::new(None);
        let last_check = Cell::new(Instant::now());
        let result = spec.run_one(scheme, run, &|| {
            if last_check.get().elapsed() < SIGNAL_CHECK_INTERVAL {
                return ControlFlow::Continue(());
            }
            last_check.set(Instant::now());
            match Python::attach(|py| py.check_signals()) {
                Ok(()) => ControlFlow::Continue(()),
                Err(e) => {
                    *interrupt.borrow_mut() = Some(e);
                    ControlFlow::Break(())
                }
            }
        });
        (result, interrupt.into_inner())
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    let result = result.map_err(|e| value_error(format!("{e:#}")))?;
    let out = PyDict::new(py);
    out.set_item("scheme", scheme.name())?;
    out.set_item("run", result.run + 1)?;
    out.set_item("initial_nodes", result.initial_nodes)?;
    let cps = &result.checkpoints;
    out.set_item("trial", cps.iter().map(|c| c.trial).collect::<Vec<_>>())?;
    out.set_item(
        "success_rate",
        cps.iter().map(|c| c.success_rate).collect::<Vec<_>>(),
    )?;
    out.set_item(
        "normalized_step",
        cps.iter().map(|c| c.normalized_step).collect::<Vec<_>>(),
    )?;
    out.set_item("nodes", cps.iter().map(|c| c.nodes).collect::<Vec<_>>())?;
    Ok(out)
}

/// The seed of run `run` (0-based) of a sweep of a Gymnasium task with sweep seed `seed`
/// (`tdfalcon.sweep.gym_sweep`): the agent seed of run `run` of `tdfalcon experiment --seed
/// SEED` (SplitMix64 of the seed and the run index, nothing else), kept to 63 bits so that the
/// evaluation resets `seed + EVAL_SEED_OFFSET + k` stay valid `u64` and `int64` seeds.
#[pyfunction]
pub fn sweep_run_seed(seed: u64, run: usize) -> u64 {
    agent_seed(seed, run) >> 1
}

/// Runs as [`minefield_run`] returns them, back into the command's result, in the order given
/// (the caller sorts them in (scheme, run) order, as `tdfalcon experiment` collects them).
fn result_of(runs: &Bound<'_, PyList>, wall_time: f64) -> PyResult<ExperimentResult> {
    let mut out = Vec::with_capacity(runs.len());
    for (i, item) in runs.iter().enumerate() {
        let at = |key: &str| -> PyResult<Bound<'_, PyAny>> {
            item.get_item(key)
                .map_err(|_| value_error(format!("runs[{i}]: no `{key}`")))
        };
        let scheme = Scheme::from_name(&at("scheme")?.extract::<String>()?)
            .map_err(|e| value_error(format!("runs[{i}]: {e:#}")))?;
        let run: usize = at("run")?.extract()?;
        if run == 0 {
            return Err(value_error(format!("runs[{i}]: `run` counts from 1")));
        }
        let trial: Vec<usize> = at("trial")?.extract()?;
        let success: Vec<f64> = at("success_rate")?.extract()?;
        let steps: Vec<Option<f64>> = at("normalized_step")?.extract()?;
        let nodes: Vec<usize> = at("nodes")?.extract()?;
        if [success.len(), steps.len(), nodes.len()] != [trial.len(); 3] {
            return Err(value_error(format!(
                "runs[{i}]: the columns trial, success_rate, normalized_step and nodes differ in length"
            )));
        }
        let checkpoints = (0..trial.len())
            .map(|k| Checkpoint {
                trial: trial[k],
                success_rate: success[k],
                normalized_step: steps[k],
                nodes: nodes[k],
            })
            .collect();
        out.push(RunResult {
            scheme,
            run: run - 1,
            initial_nodes: at("initial_nodes")?.extract()?,
            checkpoints,
        });
    }
    Ok(ExperimentResult {
        runs: out,
        wall_time: Duration::try_from_secs_f64(wall_time.max(0.0)).unwrap_or_default(),
    })
}

/// `curves.csv` of runs (as `tdfalcon experiment` writes it).
#[pyfunction]
pub fn minefield_curves_csv(runs: &Bound<'_, PyList>) -> PyResult<String> {
    Ok(result_of(runs, 0.0)?.curves_csv())
}

/// `summary.csv` of runs (as `tdfalcon experiment` writes it).
#[pyfunction]
pub fn minefield_summary_csv(runs: &Bound<'_, PyList>) -> PyResult<String> {
    Ok(result_of(runs, 0.0)?.summary_csv())
}

/// Write the report of `tdfalcon experiment` into `out`: `curves.csv`, `summary.csv`, the
/// plots `success.svg`, `steps.svg`, `nodes.svg`, and `report.md` (which records `config`,
/// `command`, the wall time and the worker count).
/// `settings` (a dict of `schemes`, `runs`, `trials`, `seed`, as [`minefield_experiment`]
/// returns it) are those the runs were made with.
#[pyfunction]
#[pyo3(signature = (config, runs, out, *, command, wall_time, workers, settings=None))]
pub fn minefield_report(
    config: &Bound<'_, PyAny>,
    runs: &Bound<'_, PyList>,
    out: PathBuf,
    command: &str,
    wall_time: f64,
    workers: usize,
    settings: Option<&Bound<'_, PyDict>>,
) -> PyResult<()> {
    let settings = match settings {
        None => Settings::default(),
        Some(d) => Settings {
            schemes: d.get_item("schemes")?.map(|v| v.extract()).transpose()?,
            runs: d.get_item("runs")?.map(|v| v.extract()).transpose()?,
            trials: d.get_item("trials")?.map(|v| v.extract()).transpose()?,
            seed: d.get_item("seed")?.map(|v| v.extract()).transpose()?,
        },
    };
    let toml = config_with(config, settings)?
        .to_toml()
        .map_err(|e| value_error(format!("{e:#}")))?;
    let result = result_of(runs, wall_time)?;
    write_all(
        &result,
        &ReportContext {
            config_toml: &toml,
            command,
            threads: workers,
        },
        &out,
    )
    .map_err(|e| {
        pyo3::exceptions::PyOSError::new_err(format!(
            "cannot write the report into {}: {e:#}",
            out.display()
        ))
    })
}
