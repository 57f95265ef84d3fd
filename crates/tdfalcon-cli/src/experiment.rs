//! The paper's experiment (SPEC 4.5): five rule-initialisation schemes, many independent runs
//! of TD-FALCON on the minefield, success rate / normalized step / node count per checkpoint.
//!
//! Reproducibility: every run draws its agent seed and the seed of each trial's field from the
//! experiment seed and the run index alone (SplitMix64), so run r of every scheme meets the
//! same sequence of fields (common random numbers, which sharpens the comparison between
//! schemes), and results do not depend on the thread count or on scheduling: runs are
//! collected in (scheme, run) order whatever order they finish in.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use minefield::{Minefield, MinefieldConfig, Outcome, RuleSet};
use rayon::prelude::*;
use tdfalcon::agent::fidelity::{evaluation_states, extract_and_simplify};
use tdfalcon::agent::{TdFalcon, TdFalconParams, train};
use tdfalcon::rules::{
    Contradictions, ExtractOptions, InsertOptions, Rule, SimplifyOptions, parse_rules,
};

use crate::config::Config;
use crate::progress::progress_bar;

/// A rule-initialisation scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Scheme {
    /// No rules.
    Av,
    /// P1.
    P1Av,
    /// P1 + P2.
    P1P2Av,
    /// N.
    NAv,
    /// P1 + N.
    P1NAv,
    /// The wrong rules of `rules/w.rules` (the rule-integration benchmark).
    WAv,
    /// Half of P1 (`rules/h.rules`).
    HAv,
    /// P1 + the wrong rules.
    P1WAv,
    /// Our design: rules learned by another AV agent on other fields, extracted (readable),
    /// simplified and inserted ([`ExperimentSpec::learned_rules`]).
    XAv,
    /// The degradation benchmark: P1 with `k` of its rules corrupted, the `draw`-th seeded
    /// choice of which ([`corrupt_rules`]); named `P1-wrongK.D-AV` or `P1-dropK.D-AV`.
    Corrupted {
        /// Wrong actions or dropped rules.
        corruption: Corruption,
        /// How many of P1's rules, 0 to 8.
        k: u8,
        /// Which seeded draw, 1 to [`MAX_DRAW`].
        draw: u8,
    },
}

/// How the degradation benchmark corrupts a rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Corruption {
    /// Its action replaced by another one (drawn uniformly among the other moves).
    Wrong,
    /// The rule left out.
    Drop,
}

/// The most draws per corruption and `k` that scheme names can ask for.
pub const MAX_DRAW: u8 = 20;
/// Rules in P1 (the largest `k`).
const P1_RULES: u8 = 8;

/// The names of the degradation benchmark's schemes, built once (scheme names are `&'static`).
static CORRUPTED_NAMES: std::sync::LazyLock<Vec<String>> = std::sync::LazyLock::new(|| {
    let mut names = Vec::new();
    for corruption in ["wrong", "drop"] {
        for k in 0..=P1_RULES {
            for draw in 1..=MAX_DRAW {
                names.push(format!("P1-{corruption}{k}.{draw}-AV"));
            }
        }
    }
    names
});

/// The place of a corrupted scheme's name in [`CORRUPTED_NAMES`].
fn corrupted_index(corruption: Corruption, k: u8, draw: u8) -> usize {
    let per_kind = (P1_RULES as usize + 1) * MAX_DRAW as usize;
    let kind = match corruption {
        Corruption::Wrong => 0,
        Corruption::Drop => 1,
    };
    kind * per_kind + k as usize * MAX_DRAW as usize + (draw as usize - 1)
}

/// P1 with `k` of its rules corrupted, the `draw`-th seeded choice: which rules, and for
/// [`Corruption::Wrong`] which wrong move each gets (uniform among the other moves), come from
/// SplitMix64 draws of `(k, draw)` alone, so a scheme name always means the same rule set.
/// A corrupted rule keeps its conditions and reward; its label gets `_wrong`.
pub fn corrupt_rules(p1: &[Rule], corruption: Corruption, k: usize, draw: u64) -> Vec<Rule> {
    let seed = derive_seed(draw, STREAM_CORRUPTION, k as u64);
    // Fisher-Yates over the rule indices; the first k are corrupted.
    let mut order: Vec<usize> = (0..p1.len()).collect();
    for i in (1..order.len()).rev() {
        let j = (derive_seed(seed, 0, i as u64) % (i as u64 + 1)) as usize;
        order.swap(i, j);
    }
    let chosen = &order[..k.min(order.len())];
    let moves = minefield::Move::ALL.map(minefield::Move::name);
    let mut out = Vec::new();
    for (i, rule) in p1.iter().enumerate() {
        if !chosen.contains(&i) {
            out.push(rule.clone());
            continue;
        }
        if corruption == Corruption::Drop {
            continue;
        }
        let mut wrong = rule.clone();
        for c in &mut wrong.consequents {
            if let tdfalcon::rules::Value::Category(m) = &mut c.value {
                let others: Vec<&str> = moves.iter().copied().filter(|o| o != m).collect();
                let pick = derive_seed(seed, 1, i as u64) % others.len() as u64;
                *m = others[pick as usize].to_string();
            }
        }
        wrong.label = format!("{}_wrong", rule.label);
        wrong.source = wrong.to_string();
        out.push(wrong);
    }
    out
}

impl Scheme {
    /// The five schemes in the paper's order.
    pub const ALL: [Scheme; 5] = [
        Scheme::Av,
        Scheme::P1Av,
        Scheme::P1P2Av,
        Scheme::NAv,
        Scheme::P1NAv,
    ];

    /// Every scheme [`Scheme::from_name`] knows: the paper's five, the benchmark's, then the
    /// learned-rules scheme.
    pub const KNOWN: [Scheme; 9] = [
        Scheme::Av,
        Scheme::P1Av,
        Scheme::P1P2Av,
        Scheme::NAv,
        Scheme::P1NAv,
        Scheme::WAv,
        Scheme::HAv,
        Scheme::P1WAv,
        Scheme::XAv,
    ];

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Av => "AV",
            Scheme::P1Av => "P1-AV",
            Scheme::P1P2Av => "P1P2-AV",
            Scheme::NAv => "N-AV",
            Scheme::P1NAv => "P1N-AV",
            Scheme::WAv => "W-AV",
            Scheme::HAv => "H-AV",
            Scheme::P1WAv => "P1W-AV",
            Scheme::XAv => "X-AV",
            Scheme::Corrupted {
                corruption,
                k,
                draw,
            } => &CORRUPTED_NAMES[corrupted_index(corruption, k, draw)],
        }
    }

    /// A scheme by name.
    pub fn from_name(name: &str) -> Result<Scheme> {
        if let Some(s) = Scheme::KNOWN
            .into_iter()
            .find(|s| s.name().eq_ignore_ascii_case(name))
        {
            return Ok(s);
        }
        let index = CORRUPTED_NAMES
            .iter()
            .position(|n| n.eq_ignore_ascii_case(name))
            .ok_or_else(|| {
                anyhow!(
                    "unknown scheme `{name}` (expected one of {}, or P1-wrongK.D-AV / \
                     P1-dropK.D-AV with K from 0 to {P1_RULES} and D from 1 to {MAX_DRAW})",
                    Scheme::KNOWN.map(|s| s.name()).join(", ")
                )
            })?;
        let per_kind = (P1_RULES as usize + 1) * MAX_DRAW as usize;
        let corruption = if index < per_kind {
            Corruption::Wrong
        } else {
            Corruption::Drop
        };
        let rest = index % per_kind;
        Ok(Scheme::Corrupted {
            corruption,
            k: (rest / MAX_DRAW as usize) as u8,
            draw: (rest % MAX_DRAW as usize) as u8 + 1,
        })
    }

    /// The built-in rule sets it inserts ([`minefield::rule_sets`]), in order.
    pub fn rule_sources(self) -> Vec<&'static RuleSet> {
        self.rule_set_names()
            .iter()
            .map(|n| {
                minefield::rule_set(n).expect("every scheme names built-in rule sets (tested)")
            })
            .collect()
    }

    /// The names of the rule sets it inserts.
    fn rule_set_names(self) -> &'static [&'static str] {
        match self {
            Scheme::Av | Scheme::XAv => &[],
            Scheme::P1Av | Scheme::Corrupted { .. } => &["p1"],
            Scheme::P1P2Av => &["p1", "p2"],
            Scheme::NAv => &["n"],
            Scheme::P1NAv => &["p1", "n"],
            Scheme::WAv => &["w"],
            Scheme::HAv => &["h"],
            Scheme::P1WAv => &["p1", "w"],
        }
    }

    /// The parsed rules of the scheme.
    pub fn rules(self) -> Result<Vec<Rule>> {
        let schema = minefield::schema();
        let mut all = Vec::new();
        for set in self.rule_sources() {
            all.extend(parse_rules(&schema, set.file, set.text).map_err(|e| anyhow!("{e}"))?);
        }
        if let Scheme::Corrupted {
            corruption,
            k,
            draw,
        } = self
        {
            return Ok(corrupt_rules(&all, corruption, k.into(), draw.into()));
        }
        Ok(all)
    }
}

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

/// SplitMix64: derives independent seeds from (seed, stream, index).
pub fn derive_seed(seed: u64, stream: u64, index: u64) -> u64 {
    let mut z = seed
        .wrapping_add(stream.wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add(index.wrapping_mul(0xD1B5_4A32_D192_ED03));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

const STREAM_AGENT: u64 = 1;
const STREAM_FIELDS: u64 = 2;
/// X-AV's source agents, their training fields and the evaluation fields whose states rank
/// their rules: streams of their own, so a source agent never meets the fields of the runs
/// its rules are given to (`tdfalcon eval` uses stream 3).
const STREAM_SOURCE_AGENT: u64 = 16;
const STREAM_SOURCE_FIELDS: u64 = 17;
const STREAM_SOURCE_EVAL: u64 = 18;
/// The degradation benchmark's choice of corrupted rules.
const STREAM_CORRUPTION: u64 = 19;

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
    /// (docs/rules.md).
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

    /// Run one scheme's run `run`; `progress` is told after every trial.
    pub fn run_one(&self, scheme: Scheme, run: usize, progress: &dyn Fn()) -> Result<RunResult> {
        let mut agent = self.agent(scheme, run)?;
        let initial_nodes = agent.node_count();
        let mut env = Minefield::new(self.minefield.clone())?;
        let mut checkpoints = Vec::with_capacity(self.trials / self.checkpoint);
        let (mut successes, mut step_sum, mut step_count) = (0usize, 0.0f64, 0usize);
        let seed_of = |trial| field_seed(self.seed, run, trial);
        train(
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
                progress();
                if (trial + 1) % self.checkpoint == 0 {
                    checkpoints.push(Checkpoint {
                        trial: trial + 1,
                        success_rate: successes as f64 / self.checkpoint as f64,
                        normalized_step: (step_count > 0).then(|| step_sum / step_count as f64),
                        nodes: agent.node_count(),
                    });
                    (successes, step_sum, step_count) = (0, 0.0, 0);
                }
            },
        )
        .with_context(|| format!("{} run {run}", scheme.name()))?;
        Ok(RunResult {
            scheme,
            run,
            initial_nodes,
            checkpoints,
        })
    }

    /// Run every scheme and run on `threads` threads (0: all cores), with a progress bar on
    /// stderr when it is a terminal and `show_progress` is set.
    pub fn run(&self, threads: usize, show_progress: bool) -> Result<ExperimentResult> {
        self.check()?;
        // Fail on bad rules before starting the pool.
        for &s in &self.schemes {
            self.agent(s, 0)?;
        }
        let start = Instant::now();
        let total = (self.schemes.len() * self.runs * self.trials) as u64;
        let bar = progress_bar(total, show_progress, "{msg}  ");
        let done = AtomicU64::new(0);
        let runs_done = AtomicU64::new(0);
        let tick = || {
            let n = done.fetch_add(1, Ordering::Relaxed) + 1;
            if n.is_multiple_of(50) {
                bar.set_position(n);
            }
        };
        let jobs: Vec<(Scheme, usize)> = self
            .schemes
            .iter()
            .flat_map(|&s| (0..self.runs).map(move |r| (s, r)))
            .collect();
        let total_runs = jobs.len();
        bar.set_message(format!("runs 0/{total_runs}"));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .context("cannot start the thread pool")?;
        let runs: Result<Vec<RunResult>> = pool.install(|| {
            jobs.par_iter()
                .map(|&(s, r)| {
                    let result = self.run_one(s, r, &tick);
                    let n = runs_done.fetch_add(1, Ordering::Relaxed) + 1;
                    bar.set_message(format!("runs {n}/{total_runs}"));
                    result
                })
                .collect()
        });
        bar.finish_and_clear();
        Ok(ExperimentResult {
            runs: runs?,
            wall_time: start.elapsed(),
        })
    }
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

#[cfg(test)]
mod tests {
    use super::Scheme;

    /// A corrupted scheme's name reads back as the same scheme, and its rule set has the
    /// corruption it names: k rules with another action than P1's, or k rules fewer.
    #[test]
    fn corrupted_schemes_round_trip_and_corrupt_k_rules() {
        let p1 = Scheme::P1Av.rules().unwrap();
        for name in [
            "P1-wrong0.1-AV",
            "P1-wrong2.3-AV",
            "P1-wrong8.20-AV",
            "P1-drop4.2-AV",
        ] {
            let scheme = Scheme::from_name(name).unwrap();
            assert_eq!(scheme.name(), name);
            let Scheme::Corrupted { corruption, k, .. } = scheme else {
                panic!("{name} is not a corrupted scheme");
            };
            let rules = scheme.rules().unwrap();
            match corruption {
                super::Corruption::Wrong => {
                    assert_eq!(rules.len(), p1.len());
                    let changed = rules
                        .iter()
                        .zip(&p1)
                        .filter(|(r, p)| r.consequents != p.consequents)
                        .count();
                    assert_eq!(changed, k as usize, "{name}");
                    for (r, p) in rules.iter().zip(&p1) {
                        assert_eq!(r.conditions, p.conditions);
                    }
                }
                super::Corruption::Drop => assert_eq!(rules.len(), p1.len() - k as usize),
            }
        }
        // Different draws choose different rules.
        let a = Scheme::from_name("P1-wrong1.1-AV")
            .unwrap()
            .rules()
            .unwrap();
        let b = Scheme::from_name("P1-wrong1.2-AV")
            .unwrap()
            .rules()
            .unwrap();
        assert_ne!(a, b);
        assert!(Scheme::from_name("P1-wrong9.1-AV").is_err());
        assert!(Scheme::from_name("P1-wrong1.0-AV").is_err());
    }

    /// Every scheme's rule sets are built in (`rule_sources` may then take them as given).
    #[test]
    fn every_scheme_names_built_in_rule_sets() {
        for scheme in Scheme::KNOWN {
            for name in scheme.rule_set_names() {
                assert!(
                    minefield::rule_set(name).is_some(),
                    "{}: no rule set `{name}`",
                    scheme.name()
                );
            }
        }
    }
}
