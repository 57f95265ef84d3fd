//! `tdfalcon train`: one agent on the minefield, optionally with rules, saved to a file.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;

use crate::common::{
    META_PRESET, META_RULES, META_SEED, TrainSpec, Trained, insert_options, load_agent,
    load_config, percent, print, read_rule_files, save_agent, train,
};

/// Options of `tdfalcon train`.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// A rule file to insert before the first trial (repeatable; inserted in order).
    #[arg(long = "rules", value_name = "FILE")]
    pub rules: Vec<PathBuf>,
    /// Trials to run (0: only insert the rules) [default: the config's experiment.trials, 3000].
    #[arg(long)]
    pub trials: Option<usize>,
    /// Seed [default: the config's experiment.seed, 1]. The agent and the fields are those of
    /// run 1 of `tdfalcon experiment --seed S`.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Save the agent here: JSON for a `.json` path, the compact binary form otherwise.
    #[arg(long, value_name = "PATH")]
    pub save: Option<PathBuf>,
    /// Parameter preset: paper, java-lineage, default, knowledge or trust.
    #[arg(long)]
    pub preset: Option<String>,
    /// TOML file with any parameter (see docs/reference/cli.md, "Configuration").
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Continue training a saved agent (its parameters and task come from the file).
    #[arg(long, value_name = "AGENT", conflicts_with_all = ["preset", "config"])]
    pub from: Option<PathBuf>,
    /// When two rules contradict each other, the later one wins (default: refuse the rules).
    #[arg(long)]
    pub later_wins: bool,
    /// Window of the summary's success rate, in trials.
    #[arg(long, default_value_t = 200)]
    pub window: usize,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl TrainArgs {
    /// The training spec and the loaded agent (for `--from`), from the options.
    pub fn spec(&self) -> Result<(TrainSpec, Option<tdfalcon::agent::TdFalcon>, String)> {
        let rules = read_rule_files(&self.rules)?;
        if self.window == 0 {
            bail!("--window must be at least 1");
        }
        let (params, minefield, insert, preset, from, defaults) = match &self.from {
            Some(path) => {
                let loaded = load_agent(path)?;
                let preset = loaded
                    .file
                    .metadata
                    .get(META_PRESET)
                    .cloned()
                    .unwrap_or_else(|| "unknown".into());
                let defaults = tdfalcon_experiment::config::ExperimentSettings::default();
                (
                    loaded.agent.params().clone(),
                    loaded.minefield,
                    loaded.insert,
                    preset,
                    Some(loaded.agent),
                    defaults,
                )
            }
            None => {
                let config = load_config(self.preset.as_deref(), self.config.as_deref())?;
                (
                    config.agent,
                    config.minefield,
                    config.rules,
                    config.preset.name().to_string(),
                    None,
                    config.experiment,
                )
            }
        };
        let trials = self.trials.unwrap_or(defaults.trials);
        crate::limits::trials("--trials", trials)?;
        if let Some(path) = &self.save {
            tdfalcon::persist::check_writable(path)
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        let spec = TrainSpec {
            params,
            minefield,
            rules,
            insert: insert_options(insert, self.later_wins),
            trials,
            seed: self.seed.unwrap_or(defaults.seed),
            window: self.window,
            progress: !self.quiet,
        };
        Ok((spec, from, preset))
    }
}

/// The summary printed after training.
pub fn summary(spec: &TrainSpec, trained: &Trained) -> String {
    let agent = &trained.agent;
    let mut s = String::new();
    if spec.trials == 0 {
        s += &format!(
            "no trials: the agent holds {} node{} from {} inserted rule{}\n",
            agent.node_count(),
            plural(agent.node_count()),
            agent.rule_base().len(),
            plural(agent.rule_base().len()),
        );
        return s;
    }
    let last = &trained.last;
    s += &format!(
        "trained {} trial{} (seed {}): success rate {} over the last {} trial{} ({} successes, {} mines, {} time-outs)\n",
        spec.trials,
        plural(spec.trials),
        spec.seed,
        percent(last.success_rate()),
        last.trials,
        plural(last.trials),
        last.successes,
        last.mines,
        last.timeouts,
    );
    let step = last
        .normalized_step()
        .map_or("-".to_string(), |n| format!("{n:.3}"));
    s += &format!(
        "normalized step {step}; nodes {} ({} after rule insertion); epsilon {:.4}; all trials {}\n",
        agent.node_count(),
        trained.initial_nodes,
        agent.epsilon(),
        percent(trained.all.success_rate()),
    );
    s
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

/// Run `tdfalcon train`.
pub fn run(args: TrainArgs) -> Result<()> {
    let (spec, from, preset) = args.spec()?;
    let trained = train(&spec, from)?;
    let mut out = summary(&spec, &trained);
    if let Some(path) = &args.save {
        save(path, &args, &spec, &trained, preset)?;
        out += &format!("saved {}\n", path.display());
    }
    print(&out)
}

/// Save a trained agent with its metadata (preset, seed, rule files, task, command line).
pub fn save(
    path: &std::path::Path,
    args: &TrainArgs,
    spec: &TrainSpec,
    trained: &Trained,
    preset: String,
) -> Result<()> {
    let rules: Vec<String> = args.rules.iter().map(|p| p.display().to_string()).collect();
    save_agent(
        path,
        &trained.agent,
        &spec.minefield,
        &spec.insert,
        &[
            (META_PRESET, preset),
            (META_SEED, spec.seed.to_string()),
            (META_RULES, rules.join(", ")),
        ],
    )
}
