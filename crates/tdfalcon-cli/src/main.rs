//! `tdfalcon`: the paper's experiment, training, evaluation, rules, replay and benchmarks.
//!
//! Every subcommand is described in `docs/reference/cli.md`. Every failure prints `error: ...` on
//! standard error and exits with status 1 (2 for bad command-line arguments).

#[macro_use]
mod common;
mod bench;
mod eval;
mod limits;
mod progress;
mod replay;
mod rules_cmd;
mod train;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::{Args, Parser, Subcommand};
use tdfalcon_experiment::experiment::{ExperimentSpec, Progress};
use tdfalcon_experiment::report::{ReportContext, write_all};

#[derive(Parser)]
#[command(
    name = "tdfalcon",
    version,
    about = "TD-FALCON: fusion ART that learns by reinforcement and takes IF-THEN rules"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    #[command(flatten)]
    limits: limits::Limits,
}

#[derive(Subcommand)]
enum Command {
    /// Run the paper's experiment: five rule-initialisation schemes on the minefield.
    Experiment(ExperimentArgs),
    /// Train one agent on the minefield (optionally with rules) and save it.
    Train(train::TrainArgs),
    /// Evaluate a saved agent's greedy policy, without learning.
    Eval(eval::EvalArgs),
    /// Check rule files, extract an agent's network as rules, report their refinement.
    #[command(subcommand)]
    Rules(rules_cmd::RulesCommand),
    /// Replay one greedy episode of a saved agent, as text frames or an HTML page.
    Replay(replay::ReplayArgs),
    /// Time action selection, learning, environment steps and trials; report memory.
    Bench(bench::BenchArgs),
}

#[derive(Args)]
struct ExperimentArgs {
    /// Comma-separated schemes: the paper's AV, P1-AV, P1P2-AV, N-AV, P1N-AV (the default), the
    /// rule-integration benchmark's W-AV, H-AV, P1W-AV (docs/results/knowledge.md), and X-AV, whose rules
    /// are extracted from agents trained beforehand (docs/reference/rule-language.md).
    #[arg(long, value_delimiter = ',')]
    schemes: Option<Vec<String>>,
    /// Independent runs per scheme [default: 30].
    #[arg(long)]
    runs: Option<usize>,
    /// Trials per run [default: 3000].
    #[arg(long)]
    trials: Option<usize>,
    /// Experiment seed [default: 1].
    #[arg(long)]
    seed: Option<u64>,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Parameter preset: paper, java-lineage, default, knowledge or trust.
    #[arg(long)]
    preset: Option<String>,
    /// TOML file with any parameter (see docs/reference/cli.md, "Configuration").
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output folder (refused when it exists and is not empty, unless --force).
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Write into an existing, non-empty --out folder (replacing the files of a report).
    #[arg(long)]
    force: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn experiment(args: ExperimentArgs) -> Result<()> {
    let mut config = common::load_config(args.preset.as_deref(), args.config.as_deref())?;
    let e = &mut config.experiment;
    if let Some(s) = args.schemes {
        e.schemes = s;
    }
    if let Some(r) = args.runs {
        e.runs = r;
    }
    if let Some(t) = args.trials {
        e.trials = t;
    }
    if let Some(s) = args.seed {
        e.seed = s;
    }
    limits::runs("--runs", e.runs)?;
    limits::trials("--trials", e.trials)?;
    limits::threads(args.threads)?;
    prepare_out(&args.out, args.force)?;
    let spec = ExperimentSpec::from_config(&config)?;
    let threads = if args.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        args.threads
    };
    let total = (spec.schemes.len() * spec.runs * spec.trials) as u64;
    let bar = progress::progress_bar(total, !args.quiet, "{msg}  ");
    let result = spec.run(threads, &|p: Progress| {
        bar.set_position(p.trials);
        bar.set_message(format!("runs {}/{}", p.runs, p.total_runs));
    })?;
    bar.finish_and_clear();
    let command: Vec<String> = std::iter::once("tdfalcon".to_string())
        .chain(std::env::args().skip(1))
        .collect();
    let toml = config.to_toml()?;
    write_all(
        &result,
        &ReportContext {
            config_toml: &toml,
            command: &command.join(" "),
            threads,
        },
        &args.out,
    )?;
    let table: Vec<String> = spec
        .schemes
        .iter()
        .map(|&s| {
            let finals = result.finals(s);
            let mean = finals.iter().sum::<f64>() / finals.len().max(1) as f64;
            format!("{} {:.1} %", s.name(), mean * 100.0)
        })
        .collect();
    say!(
        "final success: {} ({:.1} s); wrote {}",
        table.join(", "),
        result.wall_time.as_secs_f64(),
        args.out.display()
    );
    Ok(())
}

/// Make sure the report can be written before the experiment runs: an existing folder with
/// files in it is only written into with `--force`, and the folder must take new files.
fn prepare_out(out: &std::path::Path, force: bool) -> Result<()> {
    use anyhow::Context;
    if let Ok(mut entries) = std::fs::read_dir(out)
        && entries.next().is_some()
        && !force
    {
        bail!(
            "the output folder {} exists and is not empty; give --force to write the report into it (its report files are replaced), or another --out",
            out.display()
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    for name in ["curves.csv", "summary.csv", "report.md"] {
        let path = out.join(name);
        tdfalcon::persist::check_writable(&path)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    limits::set(cli.limits.clone());
    let result = match cli.command {
        Command::Experiment(args) => experiment(args),
        Command::Train(args) => train::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Rules(command) => rules_cmd::run(command),
        Command::Replay(args) => replay::run(args),
        Command::Bench(args) => bench::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            say!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
