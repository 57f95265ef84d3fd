//! `tdfalcon rules check | extract | refine`.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand};
use minefield::Minefield;
use tdfalcon::agent::fidelity::{Fidelity, evaluation_states, fidelity, node_decisions};
use tdfalcon::persist::write_atomically;
use tdfalcon::rules::{
    Contradictions, ExtractOptions, InsertOptions, RefinementRow, Role, Rule, Schema,
    SimplifyOptions, TranslatedRule, Verdict, VerdictThresholds, render_refinement, render_rules,
    render_simplified, simplify,
};
use tdfalcon_experiment::experiment::{derive_seed, minefield_agent};

use crate::common::{
    insert, insert_options, load_agent, load_config, parse_rule_file, print, train,
};
use crate::eval::EVAL_STREAM;
use crate::train::{TrainArgs, summary};
use tdfalcon_experiment::render::render_fancy;

/// The `rules` subcommands.
#[derive(Subcommand, Debug)]
pub enum RulesCommand {
    /// Parse rule files against the minefield's schema and insert them into an empty network;
    /// report every error.
    Check(CheckArgs),
    /// Write a saved agent's network as rules, in the rule language (insertable again).
    Extract(ExtractArgs),
    /// What learning did to the inserted rules: a saved agent's, or train one first.
    Refine(RefineArgs),
}

/// Options of `tdfalcon rules check`.
#[derive(Args, Debug)]
pub struct CheckArgs {
    /// Rule files (checked together, as they would be inserted).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Print every rule with its translated vectors.
    #[arg(long, short)]
    pub verbose: bool,
    /// Print errors in the plain one-line-and-caret form instead of miette's.
    #[arg(long)]
    pub plain: bool,
    /// Parameter preset (only the rule translation matters here).
    #[arg(long)]
    pub preset: Option<String>,
    /// TOML config (its `[rules]` section sets the translation).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Check with "the later rule wins" instead of refusing contradictions.
    #[arg(long)]
    pub later_wins: bool,
}

/// Options of `tdfalcon rules extract`.
#[derive(Args, Debug)]
pub struct ExtractArgs {
    /// The agent file.
    pub agent: PathBuf,
    /// Write the rules to this file (atomically) instead of standard output.
    #[arg(long, short, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Today's exact form: every node, numbers exact (all digits when needed), nothing
    /// dropped, approximations noted.
    #[arg(long)]
    pub exact: bool,
    /// Decimals: readable form, bounds and REWARD rounded to this [default: 2]; exact form,
    /// at most this many when that keeps the weight exact [default: 3].
    #[arg(long)]
    pub decimals: Option<u32>,
    /// With --exact: round numbers to --decimals even when that changes the weights.
    #[arg(long, requires = "exact")]
    pub round: bool,
    /// Readable form: a bound within this of the range's end is left open; a condition open
    /// on both sides is dropped as "don't care".
    #[arg(long, default_value_t = 0.05)]
    pub dont_care_tolerance: f32,
    /// Readable form: a categorical weight at or above this reads as 1.
    #[arg(long, default_value_t = 0.5)]
    pub category_threshold: f32,
    /// Readable form: a weight below this (subnormal ones included) reads as 0.
    #[arg(long, default_value_t = 0.001)]
    pub zero_below: f32,
    /// Readable form: round bounds outwards (lower down, upper up) instead of to the nearest.
    #[arg(long)]
    pub widen_bounds: bool,
    /// States of greedy evaluation episodes on which fidelity and each node's decisions are
    /// measured (0: no fidelity report; then --prune, --merge and ranking are refused).
    #[arg(long, default_value_t = 10_000)]
    pub states: usize,
    /// Seed of the evaluation fields (the stream `tdfalcon eval` uses).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Drop the rules whose node never decided on those states.
    #[arg(long)]
    pub prune: bool,
    /// Merge rules with the same move whose boxes overlap or touch.
    #[arg(long)]
    pub merge: bool,
    /// Merging: REWARDs within this count as the same consequent.
    #[arg(long, default_value_t = 0.1)]
    pub merge_reward_tolerance: f32,
    /// Keep only the N most used rules.
    #[arg(long, value_name = "N")]
    pub top: Option<usize>,
    /// Keep node order instead of ranking by decisions, then REWARD (the exact form keeps node
    /// order unless --prune, --merge or --top is given).
    #[arg(long)]
    pub no_rank: bool,
}

/// Options of `tdfalcon rules refine`.
#[derive(Args, Debug)]
pub struct RefineArgs {
    /// A saved agent that had rules inserted before (or during) training.
    #[arg(conflicts_with = "rules")]
    pub agent: Option<PathBuf>,
    /// A change of value up to this is "kept".
    #[arg(long, default_value_t = 0.1)]
    pub tolerance: f32,
    /// A change of at least this is "overruled".
    #[arg(long, default_value_t = 0.5)]
    pub overrule: f32,
    /// Print the rows as JSON lines.
    #[arg(long)]
    pub json: bool,
    /// Without AGENT: train first, as `tdfalcon train` does with these options.
    #[command(flatten)]
    pub train: TrainArgs,
}

/// Run a `rules` subcommand.
pub fn run(command: RulesCommand) -> Result<()> {
    match command {
        RulesCommand::Check(args) => check(args),
        RulesCommand::Extract(args) => extract(args),
        RulesCommand::Refine(args) => refine(args),
    }
}

fn fmt_vector(v: &[f32]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

/// The state vector grouped by attribute: `LeftSonar (0 1) ... TargetBearing (1 0 0 ...)`.
fn fmt_state(schema: &Schema, t: &TranslatedRule) -> String {
    schema
        .attributes_of(Role::State)
        .map(|a| {
            let w = t
                .state
                .get(a.offset..a.offset + a.width())
                .unwrap_or_default();
            let note = if w.iter().all(|&x| x == 0.0) {
                " (any)"
            } else {
                ""
            };
            format!("{} [{}]{note}", a.name, fmt_vector(w))
        })
        .collect::<Vec<_>>()
        .join("  ")
}

fn check(args: CheckArgs) -> Result<()> {
    let config = load_config(args.preset.as_deref(), args.config.as_deref())?;
    let options = insert_options(config.rules, args.later_wins);
    let schema = minefield::schema();
    let mut rules = Vec::new();
    let mut error_count = 0;
    let mut report = String::new();
    let mut per_file = Vec::new();
    for path in &args.files {
        match parse_rule_file(&schema, path)? {
            Ok(parsed) => {
                per_file.push((path.display().to_string(), parsed.len()));
                rules.extend(parsed);
            }
            Err(errors) => {
                error_count += errors.len();
                if args.plain {
                    for e in errors.errors() {
                        report += &format!("{e}\n");
                    }
                } else {
                    let color =
                        std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none();
                    report += &render_fancy(errors.errors(), color);
                }
            }
        }
    }
    if error_count > 0 {
        crate::common::to_stderr(&report);
        bail!(
            "{error_count} error{} in {}",
            if error_count == 1 { "" } else { "s" },
            args.files
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let mut agent = minefield_agent(config.agent.clone(), 0)?;
    insert(&mut agent, &rules, &options)?;
    let mut out = String::new();
    for (file, n) in &per_file {
        out += &format!("{file}: {n} rule{} OK\n", if *n == 1 { "" } else { "s" });
    }
    out += &format!(
        "{} rule{} in all; inserted into an empty network they make {} node{}\n",
        rules.len(),
        if rules.len() == 1 { "" } else { "s" },
        agent.node_count(),
        if agent.node_count() == 1 { "" } else { "s" },
    );
    if args.verbose {
        for entry in agent.rule_base().entries() {
            let t = &entry.translated;
            out += &format!(
                "\n{} ({}:{}) -> node N{}{}\n  {}\n  state   {}\n  action  [{}]\n  reward  [{}]\n",
                entry.rule.label,
                entry.rule.file,
                entry.rule.line,
                entry.node + 1,
                if entry.committed {
                    ""
                } else {
                    " (shared with an earlier rule)"
                },
                entry.rule,
                fmt_state(&schema, t),
                fmt_vector(&t.action),
                fmt_vector(&t.reward),
            );
        }
    }
    print(&out)
}

/// The most evaluation episodes `rules extract` runs to collect its states.
const MAX_EVAL_EPISODES: usize = 1_000_000;

/// The exceptions of the agent's inserted rules as comment lines after extracted rules
/// (nothing when it has none), so the output still reads as a rule file.
fn exception_comments(agent: &tdfalcon::agent::TdFalcon) -> Result<String> {
    let rows = agent.refinement_report(&VerdictThresholds::default())?;
    let mut out = String::new();
    for row in rows.iter().filter(|r| !r.exceptions.is_empty()) {
        if out.is_empty() {
            out += "# exceptions: learned nodes (N…, the rules above) inside an inserted rule's box that choose another action\n";
        }
        let nodes: Vec<String> = row
            .exceptions
            .iter()
            .map(|n| format!("N{}", n + 1))
            .collect();
        out += &format!("#   {}: {}\n", row.rule.label, nodes.join(" "));
    }
    Ok(out)
}

/// Each rule's exceptions as the rules their nodes read back as, with how often they decided.
fn exception_lines(agent: &tdfalcon::agent::TdFalcon, rows: &[RefinementRow]) -> Result<String> {
    if rows.iter().all(|r| r.exceptions.is_empty()) {
        return Ok(
            "no exceptions (no learned node inside a rule's box chooses another action)\n".into(),
        );
    }
    let extracted = agent.extract_rules(&minefield::schema(), &ExtractOptions::default())?;
    let mut out = String::from(
        "exceptions (learned nodes inside a rule's box that choose another action; exploiting selections decided):\n",
    );
    for row in rows.iter().filter(|r| !r.exceptions.is_empty()) {
        out += &format!("  {}:\n", row.rule.label);
        for &node in &row.exceptions {
            out += &format!(
                "    {}; decided {}\n",
                extracted[node].rule,
                agent.selection_count(node)
            );
        }
    }
    Ok(out)
}

/// One line per rule node: its provenance and how many exploiting selections it decided.
fn provenance_lines(agent: &tdfalcon::agent::TdFalcon) -> String {
    let mut out = String::from("rule nodes (provenance; exploiting selections decided):\n");
    for node in agent.rule_nodes() {
        if let Some(p) = agent.provenance(node) {
            out += &format!(
                "  N{}: {p}; decided {}\n",
                node + 1,
                agent.selection_count(node)
            );
        }
    }
    out
}

/// The extraction and simplification options `rules extract` was given, checked.
fn extract_options(args: &ExtractArgs) -> Result<(ExtractOptions, SimplifyOptions)> {
    let base = if args.exact {
        ExtractOptions::exact()
    } else {
        ExtractOptions::default()
    };
    let options = ExtractOptions {
        decimals: args.decimals.unwrap_or(base.decimals),
        all_digits: !args.round,
        dont_care_tolerance: args.dont_care_tolerance,
        category_threshold: args.category_threshold,
        zero_below: args.zero_below,
        widen_bounds: args.widen_bounds,
        ..base
    };
    options.check().context("rules extract")?;
    let simplify_options = SimplifyOptions {
        prune_unused: args.prune,
        merge: args.merge,
        merge_reward_tolerance: args.merge_reward_tolerance,
        decimals: options.decimals,
        // The exact form keeps node order unless a simplification is asked for.
        rank: !args.no_rank
            && args.states > 0
            && (!args.exact || args.prune || args.merge || args.top.is_some()),
        top: args.top,
    };
    simplify_options.check().context("rules extract")?;
    Ok((options, simplify_options))
}

fn extract(args: ExtractArgs) -> Result<()> {
    let loaded = load_agent(&args.agent)?;
    let agent = &loaded.agent;
    let schema = minefield::schema();
    let (options, simplify_options) = extract_options(&args)?;
    if args.states == 0 && (args.prune || args.merge) {
        bail!("--prune and --merge count decisions on evaluation states: give --states N (N > 0)");
    }
    let extracted = agent
        .extract_rules(&schema, &options)
        .map_err(|e| anyhow!("agent file {}: {e}", args.agent.display()))?;
    let states = if args.states > 0 {
        let mut env = Minefield::new(loaded.minefield.clone())?;
        evaluation_states(agent, &mut env, args.states, MAX_EVAL_EPISODES, |t| {
            derive_seed(args.seed, EVAL_STREAM, t as u64)
        })?
    } else {
        Vec::new()
    };
    let decided = node_decisions(agent, &states)?;
    let simplified = simplify(&extracted, &decided, &schema, &simplify_options)?;
    let unsimplified = !args.prune && !args.merge && args.top.is_none();
    let mut text = if unsimplified && !simplify_options.rank {
        render_rules(&extracted)
    } else {
        render_simplified(&simplified)
    };
    text += &exception_comments(agent)?;
    if args.exact {
        let inexact = extracted.iter().filter(|r| !r.exact).count();
        if inexact > 0 {
            say!(
                "warning: {inexact} of {} rules do not translate back to exactly their node's weights (marked `# inexact`); inserting them again gives other weights",
                extracted.len()
            );
        }
    }
    if !states.is_empty() {
        let rules: Vec<Rule> = simplified.iter().map(|r| r.rule.clone()).collect();
        let insert = InsertOptions {
            contradictions: Contradictions::LaterWins,
            ..loaded.insert
        };
        let report = fidelity(agent, &schema, &rules, &insert, &states)?;
        crate::common::to_stderr(&render_fidelity(&report, args.seed));
    }
    match &args.out {
        Some(path) => {
            write_atomically(path, text.as_bytes())
                .with_context(|| format!("cannot write {}", path.display()))?;
            say!("wrote {} rules to {}", simplified.len(), path.display());
            Ok(())
        }
        None => print(&text),
    }
}

/// The fidelity report: agreement, then each rule's coverage.
fn render_fidelity(report: &Fidelity, seed: u64) -> String {
    let pct = |n: usize| 100.0 * n as f64 / report.states.max(1) as f64;
    let mut out = format!(
        "fidelity: the rules, inserted into a fresh agent, take the network's greedy action in {} of {} states ({:.2} %) of greedy evaluation episodes (seed {seed}); no rule answered in {} of them, no node of the network in {}\n",
        report.agreed,
        report.states,
        100.0 * report.agreement(),
        report.undecided,
        report.network_undecided,
    );
    out += "rule     decided  coverage  agrees\n";
    for r in &report.rules {
        out += &format!(
            "{:<8} {:>7}  {:>7.2}%  {:>6}\n",
            r.label,
            r.decided,
            pct(r.decided),
            if r.decided == 0 {
                "-".to_string()
            } else {
                format!("{:.1}%", 100.0 * r.agreed as f64 / r.decided as f64)
            }
        );
    }
    out
}

fn refine(args: RefineArgs) -> Result<()> {
    if !(0.0..=1.0).contains(&args.tolerance) || !(0.0..=1.0).contains(&args.overrule) {
        bail!("--tolerance and --overrule must be in [0, 1]");
    }
    if args.tolerance >= args.overrule {
        bail!(
            "--tolerance ({}) must be below --overrule ({})",
            args.tolerance,
            args.overrule
        );
    }
    let (agent, source, preamble) = match &args.agent {
        Some(path) => {
            if !args.train.rules.is_empty() || args.train.trials.is_some() {
                bail!("give either AGENT or --rules/--trials (to train first), not both");
            }
            (
                load_agent(path)?.agent,
                path.display().to_string(),
                String::new(),
            )
        }
        None => {
            if args.train.rules.is_empty() && args.train.from.is_none() {
                bail!("give a saved AGENT, or --rules FILE (and --trials N) to train one first");
            }
            let (spec, from, preset) = args.train.spec()?;
            let trained = train(&spec, from)?;
            let mut text = summary(&spec, &trained);
            if let Some(path) = &args.train.save {
                crate::train::save(path, &args.train, &spec, &trained, preset)?;
                text += &format!("saved {}\n", path.display());
            }
            (trained.agent, "the trained agent".to_string(), text)
        }
    };
    if agent.rule_base().is_empty() {
        bail!(
            "{source} holds no inserted rules, so there is nothing to report (train it with --rules FILE)"
        );
    }
    let thresholds = VerdictThresholds {
        tolerance: args.tolerance,
        overrule: args.overrule,
    };
    let rows = agent.refinement_report(&thresholds)?;
    let count = |v: Verdict| rows.iter().filter(|r| r.verdict == v).count();
    if args.json {
        let mut out = String::new();
        for row in &rows {
            out += &serde_json::to_string(row)?;
            out.push('\n');
        }
        return print(&out);
    }
    let mut out = preamble;
    if !out.is_empty() {
        out.push('\n');
    }
    out += &format!(
        "refinement of {} inserted rule{} after {} trial{} ({} nodes now):\n",
        rows.len(),
        if rows.len() == 1 { "" } else { "s" },
        agent.trials(),
        if agent.trials() == 1 { "" } else { "s" },
        agent.node_count()
    );
    out += &render_refinement(&rows);
    out += &exception_lines(&agent, &rows)?;
    out += &provenance_lines(&agent);
    out += &format!(
        "{} kept, {} strengthened, {} weakened, {} overruled, {} superseded\n",
        count(Verdict::Kept),
        count(Verdict::Strengthened),
        count(Verdict::Weakened),
        count(Verdict::Overruled),
        count(Verdict::Superseded)
    );
    print(&out)
}
