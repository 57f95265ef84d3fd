//! Resource limits: sizes a user gives (runs, trials, threads) or that a file brings (rule
//! lines, rules, agent files) are checked up front against limits, so that a typo or a
//! hostile file is refused with a clear message instead of exhausting memory or time. Each
//! limit has a flag that raises it, named in the message. The agent file limit's default and
//! the network width limit are the library's ([`tdfalcon::limits`]), shared with the Python
//! package, so that an agent one of them saves the other loads.

use std::sync::OnceLock;

use anyhow::{Result, bail};
use clap::Args;
use tdfalcon::limits::MAX_AGENT_FILE_BYTES;
use tdfalcon::rules::ParseLimits;
use tdfalcon_experiment::config::MAX_TEXT_FILE_BYTES;

/// The limits, set once from the command line (the defaults until then).
static LIMITS: OnceLock<Limits> = OnceLock::new();

/// Resource limits (global options: they go before or after the subcommand).
#[derive(Args, Debug, Clone, PartialEq, Eq)]
#[command(next_help_heading = "Limits")]
pub struct Limits {
    /// Most runs per scheme `tdfalcon experiment` accepts.
    #[arg(long, global = true, value_name = "N", default_value_t = Limits::RUNS)]
    pub max_runs: usize,
    /// Most trials per run (experiment, train, rules refine) or evaluation trials (eval).
    #[arg(long, global = true, value_name = "N", default_value_t = Limits::TRIALS)]
    pub max_trials: usize,
    /// Most worker threads (`--threads`).
    #[arg(long, global = true, value_name = "N", default_value_t = Limits::THREADS)]
    pub max_threads: usize,
    /// Longest line of a rule file, in bytes.
    #[arg(long, global = true, value_name = "BYTES", default_value_t = ParseLimits::DEFAULT_LINE_BYTES)]
    pub max_rule_line: usize,
    /// Most rules in one rule file.
    #[arg(long, global = true, value_name = "N", default_value_t = ParseLimits::DEFAULT_RULES)]
    pub max_rules: usize,
    /// Largest agent file read, in bytes.
    #[arg(long, global = true, value_name = "BYTES", default_value_t = MAX_AGENT_FILE_BYTES)]
    pub max_agent_bytes: u64,
    /// Largest rule or configuration file read, in bytes.
    #[arg(long, global = true, value_name = "BYTES", default_value_t = MAX_TEXT_FILE_BYTES)]
    pub max_text_file: u64,
}

impl Limits {
    /// Default most runs per scheme: the library's ([`tdfalcon::limits::MAX_RUNS`]).
    pub const RUNS: usize = tdfalcon::limits::MAX_RUNS;
    /// Default most trials per run: 10 million ([`tdfalcon::limits::MAX_TRIALS`]).
    pub const TRIALS: usize = tdfalcon::limits::MAX_TRIALS;
    /// Default most threads.
    pub const THREADS: usize = 256;
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_runs: Self::RUNS,
            max_trials: Self::TRIALS,
            max_threads: Self::THREADS,
            max_rule_line: ParseLimits::DEFAULT_LINE_BYTES,
            max_rules: ParseLimits::DEFAULT_RULES,
            max_agent_bytes: MAX_AGENT_FILE_BYTES,
            max_text_file: MAX_TEXT_FILE_BYTES,
        }
    }
}

/// Set the limits for this process (once, from `main`).
pub fn set(limits: Limits) {
    let _ = LIMITS.set(limits);
}

/// The limits in force.
pub fn get() -> &'static Limits {
    LIMITS.get_or_init(Limits::default)
}

/// Refuse `value` over `limit`: `what` names the setting, `flag` the limit's flag.
fn within(what: &str, value: u64, limit: u64, flag: &str) -> Result<()> {
    if value > limit {
        bail!("{what} {value} is over the limit of {limit} (raise it with {flag} N)");
    }
    Ok(())
}

/// Check a number of runs per scheme.
pub fn runs(what: &str, value: usize) -> Result<()> {
    within(what, value as u64, get().max_runs as u64, "--max-runs")
}

/// Check a number of trials.
pub fn trials(what: &str, value: usize) -> Result<()> {
    within(what, value as u64, get().max_trials as u64, "--max-trials")
}

/// Check a number of threads.
pub fn threads(value: usize) -> Result<()> {
    within(
        "--threads",
        value as u64,
        get().max_threads as u64,
        "--max-threads",
    )
}

/// The rule parser's limits, naming their flags.
pub fn parse_limits() -> ParseLimits {
    ParseLimits {
        max_line_bytes: get().max_rule_line,
        max_rules: get().max_rules,
        line_bytes_setting: "--max-rule-line BYTES".into(),
        rules_setting: "--max-rules N".into(),
    }
}
