//! Pieces shared by the subcommands: configuration, rule files, agent files with the task's
//! metadata, training runs, and writing to standard output.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::progress::progress_bar;
use anyhow::{Context, Result, anyhow, bail};
use minefield::{Minefield, MinefieldConfig, Move, Outcome};
use tdfalcon::agent::{
    AgentFile, FileProblem, Preset, TdFalcon, TdFalconParams, train as train_agent,
};
use tdfalcon::rules::{
    Contradictions, InsertOptions, Rule, RuleErrors, parse_rules_limited, rule_text,
};
use tdfalcon_experiment::config::{Config, read_text_file};
use tdfalcon_experiment::experiment::{agent_seed, field_seed, minefield_agent};

/// Metadata key: the environment an agent file was made for.
pub const META_ENVIRONMENT: &str = "environment";
/// Metadata key: the minefield configuration (compact JSON).
pub const META_MINEFIELD: &str = "minefield";
/// Metadata key: the preset the parameters started from.
pub const META_PRESET: &str = "preset";
/// Metadata key: the training seed.
pub const META_SEED: &str = "seed";
/// Metadata key: the rule files inserted.
pub const META_RULES: &str = "rules";
/// Metadata key: the command line that wrote the file.
pub const META_COMMAND: &str = "command";
/// Metadata key: how rules were translated and inserted (`InsertOptions`, compact JSON).
pub const META_INSERT: &str = "insert_options";

/// Write text to standard error, ignoring failures (a closed pipe, e.g. `2>&1 | head`):
/// `eprint!` would panic there, and an error report has nowhere else to go.
pub fn to_stderr(text: &str) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_all(text.as_bytes()).and_then(|()| err.flush());
}

/// `eprintln!` through [`to_stderr`]: never panics.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::common::to_stderr(&(format!($($arg)*) + "\n"))
    };
}

/// Write text to standard output; a closed pipe (e.g. `| head`) is not an error.
pub fn print(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other.context("cannot write to standard output"),
    }
}

/// The configuration from `--preset` and `--config` (the preset on the command line wins over
/// the file's own).
pub fn load_config(preset: Option<&str>, config: Option<&Path>) -> Result<Config> {
    let preset = preset.map(str::parse::<Preset>).transpose()?;
    Ok(match config {
        Some(path) => Config::load_limited(path, preset, crate::limits::get().max_text_file)?,
        None => Config::from_preset(preset.unwrap_or(Preset::Default)),
    })
}

/// Read and parse rule files against the minefield's schema; every error of a file is in the
/// message, with its place and a caret.
pub fn read_rule_files(paths: &[PathBuf]) -> Result<Vec<Rule>> {
    let schema = minefield::schema();
    let mut rules = Vec::new();
    for path in paths {
        let parsed = parse_rule_file(&schema, path)?.map_err(|e| anyhow!("{e}"))?;
        rules.extend(parsed);
    }
    Ok(rules)
}

/// Read one rule file and parse it under the command line's limits: the outer error is a
/// file that cannot be read, the inner one the file's problems (not UTF-8, over a limit, or
/// errors in rules).
pub fn parse_rule_file(
    schema: &tdfalcon::rules::Schema,
    path: &Path,
) -> Result<std::result::Result<Vec<Rule>, RuleErrors>> {
    let bytes = read_text_file("rule file", path, crate::limits::get().max_text_file)?;
    let name = path.display().to_string();
    Ok(rule_text(&name, &bytes)
        .and_then(|text| parse_rules_limited(schema, &name, text, &crate::limits::parse_limits())))
}

/// Insertion options: the configuration's, with `--later-wins` applied.
pub fn insert_options(base: InsertOptions, later_wins: bool) -> InsertOptions {
    InsertOptions {
        contradictions: if later_wins {
            Contradictions::LaterWins
        } else {
            base.contradictions
        },
        ..base
    }
}

/// Insert rules into an agent, naming the problem on failure.
pub fn insert(agent: &mut TdFalcon, rules: &[Rule], options: &InsertOptions) -> Result<()> {
    if rules.is_empty() {
        return Ok(());
    }
    agent
        .insert_rules(&minefield::schema(), rules, options)
        .map_err(|e| anyhow!("cannot insert the rules: {e}"))?;
    Ok(())
}

/// An agent loaded from a file, with the task it was made for.
pub struct LoadedAgent {
    /// The agent.
    pub agent: TdFalcon,
    /// The minefield it was trained on (the default one when the file does not say).
    pub minefield: MinefieldConfig,
    /// How its rules were inserted (the file's record, else its preset's, else the default).
    pub insert: InsertOptions,
    /// The file's metadata.
    pub file: AgentFile,
}

/// Load an agent file and check that it fits the minefield.
pub fn load_agent(path: &Path) -> Result<LoadedAgent> {
    let file =
        AgentFile::load_limited(path, crate::limits::get().max_agent_bytes).map_err(|e| match e
            .problem
        {
            FileProblem::TooLarge { .. } => {
                anyhow!("{e} (raise it with --max-agent-bytes BYTES)")
            }
            _ => e.into(),
        })?;
    let agent = file.agent.clone();
    if agent.state_width() != minefield::STATE_WIDTH || agent.action_count() != Move::COUNT {
        bail!(
            "agent file {}: the agent has {} state elements and {} actions; the minefield needs {} and {}",
            path.display(),
            agent.state_width(),
            agent.action_count(),
            minefield::STATE_WIDTH,
            Move::COUNT
        );
    }
    if let Some(env) = file.metadata.get(META_ENVIRONMENT)
        && env != "minefield"
    {
        bail!(
            "agent file {}: the agent was made for the environment `{env}`, not the minefield",
            path.display()
        );
    }
    let minefield = match file.metadata.get(META_MINEFIELD) {
        None => MinefieldConfig::default(),
        Some(json) => {
            let config: MinefieldConfig = serde_json::from_str(json).with_context(|| {
                format!(
                    "agent file {}: bad `{META_MINEFIELD}` metadata",
                    path.display()
                )
            })?;
            config.check().with_context(|| {
                format!(
                    "agent file {}: bad `{META_MINEFIELD}` metadata",
                    path.display()
                )
            })?;
            config
        }
    };
    let insert = match file.metadata.get(META_INSERT) {
        Some(json) => {
            let options: InsertOptions = serde_json::from_str(json).with_context(|| {
                format!(
                    "agent file {}: bad `{META_INSERT}` metadata",
                    path.display()
                )
            })?;
            let m = options.translation.not_equal_margin;
            if !(0.0..=1.0).contains(&m) {
                bail!(
                    "agent file {}: bad `{META_INSERT}` metadata: translation.not_equal_margin = {m} must be in [0, 1]",
                    path.display()
                );
            }
            options
        }
        None => file
            .metadata
            .get(META_PRESET)
            .and_then(|p| Preset::from_name(p))
            .map_or_else(InsertOptions::default, Preset::insert_options),
    };
    Ok(LoadedAgent {
        agent,
        minefield,
        insert,
        file,
    })
}

/// Save an agent with the minefield metadata (JSON for `.json`, binary otherwise).
pub fn save_agent(
    path: &Path,
    agent: &TdFalcon,
    minefield: &MinefieldConfig,
    insert: &InsertOptions,
    extra: &[(&str, String)],
) -> Result<()> {
    let mut file = AgentFile::new(agent.clone())
        .with_metadata(META_ENVIRONMENT, "minefield")
        .with_metadata(META_MINEFIELD, serde_json::to_string(minefield)?)
        .with_metadata(META_INSERT, serde_json::to_string(insert)?)
        .with_metadata(META_COMMAND, std::env::args().collect::<Vec<_>>().join(" "));
    for (k, v) in extra {
        file = file.with_metadata(*k, v.clone());
    }
    file.save(path)?;
    Ok(())
}

/// Counts over a run of trials.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Tally {
    /// Trials counted.
    pub trials: usize,
    /// Successes.
    pub successes: usize,
    /// Mines hit.
    pub mines: usize,
    /// Time-outs.
    pub timeouts: usize,
    /// Sum of the normalized steps of the successes.
    pub step_sum: f64,
}

impl Tally {
    /// Count one trial's final information.
    pub fn add(&mut self, info: &minefield::TrialInfo) {
        self.trials += 1;
        match info.outcome {
            Some(Outcome::Success) => {
                self.successes += 1;
                self.step_sum += info.normalized_step().unwrap_or(0.0);
            }
            Some(Outcome::Mine) => self.mines += 1,
            Some(Outcome::Timeout) | None => self.timeouts += 1,
        }
    }

    /// Fraction of successes (0 without trials).
    pub fn success_rate(&self) -> f64 {
        ratio(self.successes, self.trials)
    }

    /// Fraction of mines.
    pub fn mine_rate(&self) -> f64 {
        ratio(self.mines, self.trials)
    }

    /// Fraction of time-outs.
    pub fn timeout_rate(&self) -> f64 {
        ratio(self.timeouts, self.trials)
    }

    /// Mean normalized step of the successes.
    pub fn normalized_step(&self) -> Option<f64> {
        (self.successes > 0).then(|| self.step_sum / self.successes as f64)
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

/// What to train: one agent on the minefield, as `tdfalcon train` and `tdfalcon rules refine` do.
pub struct TrainSpec {
    /// Agent parameters (ignored when continuing a loaded agent).
    pub params: TdFalconParams,
    /// The task.
    pub minefield: MinefieldConfig,
    /// Rules to insert before the first trial (after loading, when continuing).
    pub rules: Vec<Rule>,
    /// How the rules are translated and inserted.
    pub insert: InsertOptions,
    /// Trials to run.
    pub trials: usize,
    /// The seed: the agent's generator is `agent_seed(seed, 0)` and trial t meets the field
    /// `field_seed(seed, 0, t)`, the same as run 1 of `tdfalcon experiment --seed S`.
    pub seed: u64,
    /// Window of the summary's success rate.
    pub window: usize,
    /// Show a progress bar (on a terminal).
    pub progress: bool,
}

/// What a training run did.
pub struct Trained {
    /// The agent.
    pub agent: TdFalcon,
    /// Nodes right after rule insertion.
    pub initial_nodes: usize,
    /// The last `window` trials (or fewer).
    pub last: Tally,
    /// Every trial.
    pub all: Tally,
}

/// Train a new agent (or `from`, a loaded one: its trials continue the field sequence).
pub fn train(spec: &TrainSpec, from: Option<TdFalcon>) -> Result<Trained> {
    let mut agent = match from {
        Some(agent) => agent,
        None => minefield_agent(spec.params.clone(), agent_seed(spec.seed, 0))?,
    };
    insert(&mut agent, &spec.rules, &spec.insert)?;
    let initial_nodes = agent.node_count();
    let mut env = Minefield::new(spec.minefield.clone())?;
    let bar = progress_bar(spec.trials as u64, spec.progress, "");
    let start = agent.trials() as usize;
    let window_start = spec.trials.saturating_sub(spec.window);
    let (mut last, mut all) = (Tally::default(), Tally::default());
    let seed_of = |t: usize| field_seed(spec.seed, 0, start.wrapping_add(t));
    train_agent(
        &mut agent,
        &mut env,
        spec.trials,
        seed_of,
        |t, episode, _| {
            all.add(&episode.last_info);
            if t >= window_start {
                last.add(&episode.last_info);
            }
            if t.is_multiple_of(20) {
                bar.set_position(t as u64);
            }
        },
    )
    .map_err(|e| {
        anyhow!(
            "trial {}: {}",
            start.wrapping_add(e.trial).wrapping_add(1),
            e.source
        )
    })?;
    bar.finish_and_clear();
    Ok(Trained {
        agent,
        initial_nodes,
        last,
        all,
    })
}

/// A percentage with one decimal.
pub fn percent(x: f64) -> String {
    format!("{:.1} %", x * 100.0)
}
