//! `tdfalcon rules check | extract | refine`.

use std::fmt;
use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand};
use miette::{Diagnostic, GraphicalReportHandler, GraphicalTheme};
use tdfalcon::persist::write_atomically;
use tdfalcon::rules::{
    ExtractOptions, Role, RuleError, Schema, TranslatedRule, Verdict, VerdictThresholds,
    extract_network, parse_rules, render_refinement, render_rules,
};
use tdfalcon_cli::experiment::minefield_agent;

use crate::common::{insert, insert_options, load_agent, load_config, print, train};
use crate::train::{TrainArgs, summary};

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
    /// Numbers get at most this many decimals when that keeps the weight exact.
    #[arg(long, default_value_t = 3)]
    pub decimals: u32,
    /// Round numbers to `--decimals` even when that changes the weights (shorter rules; the
    /// round trip then holds only approximately).
    #[arg(long)]
    pub round: bool,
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

/// A rule error shown by miette: the message as the headline (the error's own `Display`
/// already draws the source line, which miette draws better).
struct Fancy<'a>(&'a RuleError);

impl fmt::Debug for Fancy<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.0, f)
    }
}

impl fmt::Display for Fancy<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.0.message())
    }
}

impl std::error::Error for Fancy<'_> {}

impl Diagnostic for Fancy<'_> {
    fn code<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        Diagnostic::code(self.0)
    }
    fn help<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        Diagnostic::help(self.0)
    }
    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        Diagnostic::source_code(self.0)
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = miette::LabeledSpan> + '_>> {
        Diagnostic::labels(self.0)
    }
}

fn render_fancy(errors: &[RuleError]) -> String {
    let color = std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none();
    let theme = if color {
        GraphicalTheme::unicode()
    } else {
        GraphicalTheme::unicode_nocolor()
    };
    let handler = GraphicalReportHandler::new_themed(theme).with_width(100);
    let mut out = String::new();
    for e in errors {
        let mut one = String::new();
        if handler.render_report(&mut one, &Fancy(e)).is_err() {
            // Fall back on the error's own rendering.
            one = format!("{e}\n");
        }
        out += &one;
        if !out.ends_with('\n') {
            out.push('\n');
        }
    }
    out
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
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read rule file {}", path.display()))?;
        match parse_rules(&schema, &path.display().to_string(), &text) {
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
                    report += &render_fancy(errors.errors());
                }
            }
        }
    }
    if error_count > 0 {
        eprint!("{report}");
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

fn extract(args: ExtractArgs) -> Result<()> {
    let loaded = load_agent(&args.agent)?;
    let schema = minefield::schema();
    let options = ExtractOptions {
        decimals: args.decimals,
        exact: !args.round,
        q_readout: loaded.agent.params().q_readout,
    };
    let rules = extract_network(loaded.agent.network(), &schema, &options)
        .map_err(|e| anyhow!("agent file {}: {e}", args.agent.display()))?;
    let text = render_rules(&rules);
    let inexact = rules.iter().filter(|r| !r.exact).count();
    if inexact > 0 {
        eprintln!(
            "warning: {inexact} of {} rules do not translate back to exactly their node's weights (marked `# inexact`); inserting them again gives other weights",
            rules.len()
        );
    }
    match &args.out {
        Some(path) => {
            write_atomically(path, text.as_bytes())
                .with_context(|| format!("cannot write {}", path.display()))?;
            eprintln!("wrote {} rules to {}", rules.len(), path.display());
            Ok(())
        }
        None => print(&text),
    }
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
