//! `tdfalcon eval`: the greedy policy of a saved agent, without learning.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use minefield::Minefield;
use serde::Serialize;
use tdfalcon::agent::{EpisodeRunner, Mode};
use tdfalcon_experiment::experiment::derive_seed;

use crate::common::{Tally, load_agent, percent, print};

/// The seed stream of evaluation fields: trial t meets the field `derive_seed(seed, 3, t)`,
/// a stream no training run uses (training uses streams 1 and 2).
pub const EVAL_STREAM: u64 = 3;

/// Options of `tdfalcon eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// The agent file.
    pub agent: PathBuf,
    /// Trials to evaluate.
    #[arg(long, default_value_t = 1000)]
    pub trials: usize,
    /// Seed of the evaluation fields.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Report {
    agent: String,
    trials: usize,
    seed: u64,
    success_rate: f64,
    mine_rate: f64,
    timeout_rate: f64,
    normalized_step: Option<f64>,
    nodes: usize,
    trained_trials: u64,
}

/// Run `tdfalcon eval`.
pub fn run(args: EvalArgs) -> Result<()> {
    if args.trials == 0 {
        bail!("--trials must be at least 1");
    }
    crate::limits::trials("--trials", args.trials)?;
    let loaded = load_agent(&args.agent)?;
    let mut agent = loaded.agent;
    let mut env = Minefield::new(loaded.minefield)?;
    let mut tally = Tally::default();
    let mut runner = EpisodeRunner::new();
    for t in 0..args.trials {
        let episode = runner
            .run(
                &mut agent,
                &mut env,
                derive_seed(args.seed, EVAL_STREAM, t as u64),
                Mode::Evaluate,
                |_| {},
            )
            .with_context(|| format!("evaluation trial {}", t + 1))?;
        tally.add(&episode.last_info);
    }
    let report = Report {
        agent: args.agent.display().to_string(),
        trials: tally.trials,
        seed: args.seed,
        success_rate: tally.success_rate(),
        mine_rate: tally.mine_rate(),
        timeout_rate: tally.timeout_rate(),
        normalized_step: tally.normalized_step(),
        nodes: agent.node_count(),
        trained_trials: agent.trials(),
    };
    if args.json {
        return print(&(serde_json::to_string(&report)? + "\n"));
    }
    let step = report
        .normalized_step
        .map_or("-".to_string(), |n| format!("{n:.3}"));
    print(&format!(
        "{}: {} greedy trials (seed {}): success rate {}, mines {}, time-outs {}; mean normalized step {step}; {} nodes, trained for {} trials\n",
        report.agent,
        report.trials,
        report.seed,
        percent(report.success_rate),
        percent(report.mine_rate),
        percent(report.timeout_rate),
        report.nodes,
        report.trained_trials,
    ))
}
