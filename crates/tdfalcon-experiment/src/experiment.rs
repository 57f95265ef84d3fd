//! The paper's experiment (docs/concepts/minefield.md §4.5): five rule-initialisation schemes, many independent runs
//! of TD-FALCON on the minefield, success rate / normalized step / node count per checkpoint.
//!
//! Reproducibility: every run draws its agent seed and the seed of each trial's field from the
//! experiment seed and the run index alone (SplitMix64), so run r of every scheme meets the
//! same sequence of fields (common random numbers, which sharpens the comparison between
//! schemes), and results do not depend on the thread count or on scheduling: runs are
//! collected in (scheme, run) order whatever order they finish in.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use minefield::{Minefield, MinefieldConfig, Outcome};
use rayon::prelude::*;
use tdfalcon::agent::fidelity::{evaluation_states, extract_and_simplify};
use tdfalcon::agent::{TdFalcon, TdFalconParams, train, train_while};
use tdfalcon::rules::{Contradictions, ExtractOptions, InsertOptions, Rule, SimplifyOptions};

use crate::config::Config;
pub use crate::scheme::Scheme;
pub use crate::seeds::derive_seed;

/// What an experiment runs.
#[derive(Debug, Clone)]
pub struct ExperimentSpec {
    /// Agent parameters.
    pub agent: TdFalconParams,
    /// How rules are inserted (translation options included).
    pub insert: InsertOptions,
    /// The task.
    pub minefield: MinefieldConfig,
    /// Schemes, in output order.
    pub schemes: Vec<Scheme>,
    /// Runs per scheme.
    pub runs: usize,
    /// Trials per run.
    pub trials: usize,
    /// Window length of a checkpoint.
    pub checkpoint: usize,
    /// Experiment seed.
    pub seed: u64,
}

/// The measures of one run at one checkpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Checkpoint {
    /// Trials done (the window is the `checkpoint` trials ending here).
    pub trial: usize,
    /// Successful trials in the window, as a fraction.
    pub success_rate: f64,
    /// Mean of steps / start distance over the window's successful trials (`None` without
    /// any).
    pub normalized_step: Option<f64>,
    /// Committed nodes at the checkpoint.
    pub nodes: usize,
}

/// One run of one scheme.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    /// The scheme.
    pub scheme: Scheme,
    /// Run index (0-based).
    pub run: usize,
    /// Nodes right after rule insertion.
    pub initial_nodes: usize,
    /// Its checkpoints.
    pub checkpoints: Vec<Checkpoint>,
}

/// All runs, in (scheme, run) order, and the wall time.
#[derive(Debug, Clone)]
pub struct ExperimentResult {
    /// The runs.
    pub runs: Vec<RunResult>,
    /// Wall time of the whole experiment.
    pub wall_time: Duration,
}

/// A new agent of the minefield's widths (18 state elements, [`minefield::Move::COUNT`] actions).
pub fn minefield_agent(params: TdFalconParams, seed: u64) -> Result<TdFalcon> {
    Ok(TdFalcon::new(
        params,
        minefield::STATE_WIDTH,
        minefield::Move::COUNT,
        seed,
    )?)
}

const STREAM_AGENT: u64 = 1;
const STREAM_FIELDS: u64 = 2;
/// X-AV's source agents, their training fields and the evaluation fields whose states rank
/// their rules: streams of their own, so a source agent never meets the fields of the runs
/// its rules are given to (`tdfalcon eval` uses stream 3).
const STREAM_SOURCE_AGENT: u64 = 16;
const STREAM_SOURCE_FIELDS: u64 = 17;
const STREAM_SOURCE_EVAL: u64 = 18;

/// States of evaluation episodes on which X-AV ranks and prunes a source agent's rules.
pub const SOURCE_STATES: usize = 10_000;

/// The seed of the agent of run `run`.
pub fn agent_seed(seed: u64, run: usize) -> u64 {
    derive_seed(seed, STREAM_AGENT, run as u64)
}

/// The seed of the field of trial `trial` (0-based) of run `run`.
pub fn field_seed(seed: u64, run: usize, trial: usize) -> u64 {
    derive_seed(
        derive_seed(seed, STREAM_FIELDS, run as u64),
        0,
        trial as u64,
    )
}

impl ExperimentSpec {
    /// The experiment a configuration describes (`tdfalcon experiment --config`, and the
    /// Python sweep's cells): its schemes by name, each at most once.
    pub fn from_config(config: &Config) -> Result<Self> {
        let e = &config.experiment;
        let schemes = e
            .schemes
            .iter()
            .map(|s| Scheme::from_name(s.trim()))
            .collect::<Result<Vec<_>>>()?;
        if schemes.is_empty() {
            bail!("--schemes is empty");
        }
        if let Some((i, s)) = schemes
            .iter()
            .enumerate()
            .find(|(i, s)| schemes[..*i].contains(s))
        {
            bail!(
                "scheme {} is given twice in the schemes ({}); give each once",
                s.name(),
                e.schemes[..=i].join(",")
            );
        }
        Ok(Self {
            agent: config.agent.clone(),
            insert: config.rules,
            minefield: config.minefield.clone(),
            schemes,
            runs: e.runs,
            trials: e.trials,
            checkpoint: e.checkpoint,
            seed: e.seed,
        })
    }

    /// Check the settings before spending time on them.
    pub fn check(&self) -> Result<()> {
        if self.schemes.is_empty() {
            bail!("no scheme to run");
        }
        if self.runs == 0 {
            bail!("--runs must be at least 1");
        }
        if self.checkpoint == 0 {
            bail!("the checkpoint window must be at least 1 trial");
        }
        if self.trials < self.checkpoint {
            bail!(
                "--trials {} is shorter than one checkpoint window ({})",
                self.trials,
                self.checkpoint
            );
        }
        self.agent.check()?;
        self.minefield.check()?;
        Ok(())
    }

    /// X-AV's rules for run `run`: an AV agent (its own seed) trained for `trials` trials on
    /// fields of its own stream, read out in the readable form (every node), its rules ranked
    /// by how often their node decided on [`SOURCE_STATES`] states of greedy episodes (fields
    /// of a third stream). Not pruned: the rules that never decide in greedy episodes cover
    /// the states exploration meets, and pruning them measurably hurts the new agent
    /// (docs/reference/rule-language.md).
    pub fn learned_rules(&self, run: usize) -> Result<Vec<Rule>> {
        let seed = |stream| derive_seed(self.seed, stream, run as u64);
        let mut source = minefield_agent(self.agent.clone(), seed(STREAM_SOURCE_AGENT))?;
        let mut env = Minefield::new(self.minefield.clone())?;
        let fields = seed(STREAM_SOURCE_FIELDS);
        train(
            &mut source,
            &mut env,
            self.trials,
            |t| derive_seed(fields, 0, t as u64),
            |_, _, _| {},
        )
        .with_context(|| format!("X-AV source agent of run {run}"))?;
        let eval = seed(STREAM_SOURCE_EVAL);
        let states = evaluation_states(&source, &mut env, SOURCE_STATES, 1_000_000, |t| {
            derive_seed(eval, 0, t as u64)
        })?;
        let simplify = SimplifyOptions::default();
        let rules = extract_and_simplify(
            &source,
            &minefield::schema(),
            &states,
            &ExtractOptions::default(),
            &simplify,
        )?;
        Ok(rules.into_iter().map(|r| r.rule).collect())
    }

    /// A new agent for `scheme`, run `run`, with its rules inserted.
    pub fn agent(&self, scheme: Scheme, run: usize) -> Result<TdFalcon> {
        let mut agent = minefield_agent(self.agent.clone(), agent_seed(self.seed, run))?;
        if scheme == Scheme::XAv {
            let rules = self.learned_rules(run)?;
            let options = InsertOptions {
                contradictions: Contradictions::LaterWins,
                ..self.insert
            };
            agent
                .insert_rules(&minefield::schema(), &rules, &options)
                .map_err(|e| anyhow!("X-AV: {e}"))?;
            return Ok(agent);
        }
        let rules = scheme.rules()?;
        if !rules.is_empty() {
            agent
                .insert_rules(&minefield::schema(), &rules, &self.insert)
                .map_err(|e| anyhow!("{}: {e}", scheme.name()))?;
        }
        Ok(agent)
    }

    /// Run one scheme's run `run`; `progress` is told after every trial, and may stop the run
    /// ([`ControlFlow::Break`], for example on Ctrl-C): the result is then an error saying
    /// after how many trials.
    pub fn run_one(
        &self,
        scheme: Scheme,
        run: usize,
        progress: &dyn Fn() -> ControlFlow<()>,
    ) -> Result<RunResult> {
        self.run_agent(self.agent(scheme, run)?, scheme, run, progress)
    }

    /// Train `agent` as run `run` of the experiment (the run's fields, trials and
    /// checkpoints), recorded under `scheme`: [`ExperimentSpec::run_one`] with an agent made
    /// elsewhere, for example with rules of one's own.
    pub fn run_agent(
        &self,
        mut agent: TdFalcon,
        scheme: Scheme,
        run: usize,
        progress: &dyn Fn() -> ControlFlow<()>,
    ) -> Result<RunResult> {
        let initial_nodes = agent.node_count();
        let mut env = Minefield::new(self.minefield.clone())?;
        let mut checkpoints = Vec::with_capacity(self.trials / self.checkpoint);
        let (mut successes, mut step_sum, mut step_count) = (0usize, 0.0f64, 0usize);
        let seed_of = |trial| field_seed(self.seed, run, trial);
        let done = train_while(
            &mut agent,
            &mut env,
            self.trials,
            seed_of,
            |trial, episode, agent| {
                let info = &episode.last_info;
                if info.outcome == Some(Outcome::Success) {
                    successes += 1;
                    if let Some(n) = info.normalized_step() {
                        step_sum += n;
                        step_count += 1;
                    }
                }
                if (trial + 1) % self.checkpoint == 0 {
                    checkpoints.push(Checkpoint {
                        trial: trial + 1,
                        success_rate: successes as f64 / self.checkpoint as f64,
                        normalized_step: (step_count > 0).then(|| step_sum / step_count as f64),
                        nodes: agent.node_count(),
                    });
                    (successes, step_sum, step_count) = (0, 0.0, 0);
                }
                progress()
            },
        )
        .with_context(|| format!("{} run {run}", scheme.name()))?;
        if done < self.trials {
            bail!(
                "{} run {run}: interrupted after {done} trials",
                scheme.name()
            );
        }
        Ok(RunResult {
            scheme,
            run,
            initial_nodes,
            checkpoints,
        })
    }

    /// Run every scheme and run on `threads` threads (0: all cores); `observe` is told how far
    /// the experiment is every [`Progress::EVERY`] trials and after every run (from the worker
    /// threads, so it must be `Sync`; `&|_| {}` when nobody watches).
    pub fn run(
        &self,
        threads: usize,
        observe: &(dyn Fn(Progress) + Sync),
    ) -> Result<ExperimentResult> {
        self.check()?;
        // Fail on bad rules before starting the pool.
        for &s in &self.schemes {
            self.agent(s, 0)?;
        }
        let start = Instant::now();
        let jobs: Vec<(Scheme, usize)> = self
            .schemes
            .iter()
            .flat_map(|&s| (0..self.runs).map(move |r| (s, r)))
            .collect();
        let total_runs = jobs.len();
        let total_trials = (total_runs * self.trials) as u64;
        let done = AtomicU64::new(0);
        let runs_done = AtomicUsize::new(0);
        let progress = |trials| Progress {
            trials,
            total_trials,
            runs: runs_done.load(Ordering::Relaxed),
            total_runs,
        };
        observe(progress(0));
        let tick = || {
            let n = done.fetch_add(1, Ordering::Relaxed) + 1;
            if n.is_multiple_of(Progress::EVERY) {
                observe(progress(n));
            }
            ControlFlow::Continue(())
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .context("cannot start the thread pool")?;
        let runs: Result<Vec<RunResult>> = pool.install(|| {
            jobs.par_iter()
                .map(|&(s, r)| {
                    let result = self.run_one(s, r, &tick);
                    runs_done.fetch_add(1, Ordering::Relaxed);
                    observe(progress(done.load(Ordering::Relaxed)));
                    result
                })
                .collect()
        });
        Ok(ExperimentResult {
            runs: runs?,
            wall_time: start.elapsed(),
        })
    }
}

/// How far a running experiment is (see [`ExperimentSpec::run`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Trials done, over all runs.
    pub trials: u64,
    /// Trials of the whole experiment.
    pub total_trials: u64,
    /// Runs finished.
    pub runs: usize,
    /// Runs of the whole experiment.
    pub total_runs: usize,
}

impl Progress {
    /// Trials between two reports within a run.
    pub const EVERY: u64 = 50;
}

/// A CSV text: the header line, then one line per row (fields never hold commas or quotes:
/// scheme names and numbers).
fn csv(header: &str, rows: impl Iterator<Item = Vec<String>>) -> String {
    let mut out = format!("{header}\n");
    for row in rows {
        out += &row.join(",");
        out.push('\n');
    }
    out
}

/// A number with six decimals, or nothing (an empty CSV field).
fn fixed6(x: Option<f64>) -> String {
    x.map(|v| format!("{v:.6}")).unwrap_or_default()
}

/// Two-sided 95 % Student t quantile for `df` degrees of freedom.
pub fn t_quantile_95(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::NAN,
        1..=30 => TABLE[df - 1],
        31..=60 => 2.042 - (df - 30) as f64 * (2.042 - 2.000) / 30.0,
        61..=120 => 2.000 - (df - 60) as f64 * (2.000 - 1.980) / 60.0,
        _ => 1.960,
    }
}

/// Mean and 95 % confidence half-width (Student t) of a sample; the half-width is 0 for a
/// single value.
pub fn mean_ci95(values: &[f64]) -> Option<(f64, f64)> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return Some((mean, 0.0));
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    Some((mean, t_quantile_95(n - 1) * (var / n as f64).sqrt()))
}

/// Summary of one scheme at one checkpoint, over runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SummaryRow {
    /// The scheme.
    pub scheme: Scheme,
    /// The checkpoint.
    pub trial: usize,
    /// Mean success rate.
    pub success_mean: f64,
    /// Its 95 % half-width.
    pub success_ci95: f64,
    /// Mean normalized step over runs with a success in the window (`None` without any).
    pub normalized_step_mean: Option<f64>,
    /// Its 95 % half-width.
    pub normalized_step_ci95: Option<f64>,
    /// Mean node count.
    pub nodes_mean: f64,
    /// Its 95 % half-width.
    pub nodes_ci95: f64,
}

impl ExperimentResult {
    /// The runs of one scheme.
    pub fn runs_of(&self, scheme: Scheme) -> impl Iterator<Item = &RunResult> {
        self.runs.iter().filter(move |r| r.scheme == scheme)
    }

    /// The schemes present, in order of first appearance.
    pub fn schemes(&self) -> Vec<Scheme> {
        let mut out: Vec<Scheme> = Vec::new();
        for r in &self.runs {
            if !out.contains(&r.scheme) {
                out.push(r.scheme);
            }
        }
        out
    }

    /// Per scheme and checkpoint: means and confidence intervals over runs.
    pub fn summary(&self) -> Vec<SummaryRow> {
        let mut rows = Vec::new();
        for scheme in self.schemes() {
            let runs: Vec<&RunResult> = self.runs_of(scheme).collect();
            let Some(first) = runs.first() else { continue };
            for (i, c) in first.checkpoints.iter().enumerate() {
                let at = |f: &dyn Fn(&Checkpoint) -> Option<f64>| -> Vec<f64> {
                    runs.iter()
                        .filter_map(|r| r.checkpoints.get(i).and_then(f))
                        .collect()
                };
                let success = mean_ci95(&at(&|c| Some(c.success_rate))).unwrap_or((0.0, 0.0));
                let steps = mean_ci95(&at(&|c| c.normalized_step));
                let nodes = mean_ci95(&at(&|c| Some(c.nodes as f64))).unwrap_or((0.0, 0.0));
                rows.push(SummaryRow {
                    scheme,
                    trial: c.trial,
                    success_mean: success.0,
                    success_ci95: success.1,
                    normalized_step_mean: steps.map(|s| s.0),
                    normalized_step_ci95: steps.map(|s| s.1),
                    nodes_mean: nodes.0,
                    nodes_ci95: nodes.1,
                });
            }
        }
        rows
    }

    /// `curves.csv`: `scheme,run,trial,success_rate,normalized_step,nodes` (an empty
    /// normalized step when the window had no success).
    pub fn curves_csv(&self) -> String {
        let rows = self.runs.iter().flat_map(|r| {
            r.checkpoints.iter().map(move |c| {
                vec![
                    r.scheme.name().to_string(),
                    (r.run + 1).to_string(),
                    c.trial.to_string(),
                    format!("{:.6}", c.success_rate),
                    fixed6(c.normalized_step),
                    c.nodes.to_string(),
                ]
            })
        });
        csv("scheme,run,trial,success_rate,normalized_step,nodes", rows)
    }

    /// `summary.csv`: `scheme,trial,success_mean,success_ci95,normalized_step_mean,nodes_mean`.
    pub fn summary_csv(&self) -> String {
        let rows = self.summary().into_iter().map(|row| {
            vec![
                row.scheme.name().to_string(),
                row.trial.to_string(),
                format!("{:.6}", row.success_mean),
                format!("{:.6}", row.success_ci95),
                fixed6(row.normalized_step_mean),
                format!("{:.3}", row.nodes_mean),
            ]
        });
        csv(
            "scheme,trial,success_mean,success_ci95,normalized_step_mean,nodes_mean",
            rows,
        )
    }

    /// The area under one run's success curve over the first `trials` trials: its mean
    /// success rate over them (the checkpoint windows ending at or before `trials`).
    pub fn area_under_success(run: &RunResult, trials: usize) -> Option<f64> {
        let windows: Vec<f64> = run
            .checkpoints
            .iter()
            .filter(|c| c.trial <= trials)
            .map(|c| c.success_rate)
            .collect();
        (!windows.is_empty()).then(|| windows.iter().sum::<f64>() / windows.len() as f64)
    }

    /// Mean and 95 % CI over runs of [`ExperimentResult::area_under_success`] for `scheme`.
    pub fn area_under_success_ci(&self, scheme: Scheme, trials: usize) -> Option<(f64, f64)> {
        let areas: Vec<f64> = self
            .runs_of(scheme)
            .filter_map(|r| Self::area_under_success(r, trials))
            .collect();
        mean_ci95(&areas)
    }

    /// Final success rate of every run of `scheme`, in run order.
    pub fn finals(&self, scheme: Scheme) -> Vec<f64> {
        self.runs_of(scheme)
            .filter_map(|r| r.checkpoints.last().map(|c| c.success_rate))
            .collect()
    }
}
