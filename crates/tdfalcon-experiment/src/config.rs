//! The TOML configuration: a preset plus overrides of any agent or minefield parameter, and
//! the experiment's settings, so any ablation cell is one file.
//!
//! ```toml
//! preset = "paper"            # paper | java-lineage | default
//!
//! [agent]                     # any field of TdFalconParams
//! terminal_update = "direct"
//! state = { vigilance = 0.2 }
//!
//! [rules]                     # how rules are translated and inserted (InsertOptions)
//! translation = { not_equal_margin = 0.5 }
//!
//! [minefield]                 # any field of MinefieldConfig
//! mines = 10
//!
//! [experiment]
//! runs = 30
//! trials = 3000
//! ```
//!
//! Overrides are merged onto the preset's values by [`tdfalcon::overrides`] (the same path as
//! the Python keyword arguments): an unknown key or a value of the wrong type is an error
//! naming it.

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use minefield::MinefieldConfig;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use tdfalcon::agent::{
    ChannelSettings, ExplorationSettings, KnowledgeSettings, LearningSettings, PerformanceSettings,
    Preset, SelectionSettings, SplitSettings, TdFalconParams, TdSettings, TrustSettings,
};
use tdfalcon::overrides::with_overrides;
use tdfalcon::rules::InsertOptions;

/// Settings of `tdfalcon experiment` that a config file may set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExperimentSettings {
    /// Scheme names, e.g. `["AV", "P1-AV"]`.
    pub schemes: Vec<String>,
    /// Independent runs per scheme.
    pub runs: usize,
    /// Trials per run.
    pub trials: usize,
    /// The experiment seed.
    pub seed: u64,
    /// Trials per checkpoint window.
    pub checkpoint: usize,
}

impl Default for ExperimentSettings {
    fn default() -> Self {
        Self {
            schemes: crate::scheme::Scheme::ALL
                .iter()
                .map(|s| s.name().to_string())
                .collect(),
            runs: 30,
            trials: 3000,
            seed: 1,
            checkpoint: 200,
        }
    }
}

/// Everything a run needs: agent parameters, the task, the experiment settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// The preset the agent parameters started from.
    pub preset: Preset,
    /// The agent's parameters (preset plus overrides).
    pub agent: TdFalconParams,
    /// How rules are translated and inserted.
    pub rules: InsertOptions,
    /// The minefield.
    pub minefield: MinefieldConfig,
    /// The experiment settings.
    pub experiment: ExperimentSettings,
}

impl Config {
    /// The defaults of a preset.
    pub fn from_preset(preset: Preset) -> Self {
        Self {
            preset,
            agent: preset.params(),
            rules: preset.insert_options(),
            minefield: MinefieldConfig::default(),
            experiment: ExperimentSettings::default(),
        }
    }

    /// Read a TOML file; `preset` (from the command line) wins over the file's own `preset`.
    pub fn load(path: &Path, preset: Option<Preset>) -> Result<Self> {
        Self::load_limited(path, preset, MAX_TEXT_FILE_BYTES)
    }

    /// [`Config::load`], refusing a file of more than `max_bytes` bytes (read no further).
    pub fn load_limited(path: &Path, preset: Option<Preset>, max_bytes: u64) -> Result<Self> {
        let bytes = read_text_file("config file", path, max_bytes)?;
        let text = String::from_utf8(bytes)
            .map_err(|e| anyhow!("config file {} is not UTF-8: {e}", path.display()))?;
        Self::parse(&text, preset).with_context(|| format!("in config file {}", path.display()))
    }

    /// Parse TOML text (see the module docs).
    pub fn parse(text: &str, preset: Option<Preset>) -> Result<Self> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| anyhow!("{e}"))?;
        Self::from_table(table, preset)
    }

    /// The same configuration as [`Config::parse`], from an already parsed table (the Python
    /// sweep hands over a dictionary).
    pub fn from_table(mut table: toml::Table, preset: Option<Preset>) -> Result<Self> {
        for key in table.keys() {
            if !["preset", "agent", "rules", "minefield", "experiment"].contains(&key.as_str()) {
                bail!(
                    "unknown key `{key}` (expected preset, agent, rules, minefield or experiment)"
                );
            }
        }
        let file_preset = match table.remove("preset") {
            None => None,
            Some(toml::Value::String(name)) => Some(name.parse::<Preset>()?),
            Some(other) => bail!("`preset` must be a string, got {}", other.type_str()),
        };
        let preset = preset.or(file_preset).unwrap_or(Preset::Default);
        let mut config = Self::from_preset(preset);
        if let Some(over) = table.remove("agent") {
            let over = serde_json::to_value(over)?;
            config.agent = config
                .agent
                .with_overrides(over)
                .map_err(|e| anyhow!("[agent]: {e}"))?;
            config.agent.check().map_err(|e| anyhow!("[agent]: {e}"))?;
        }
        if let Some(over) = table.remove("rules") {
            config.rules = merged(&config.rules, over, "rules")?;
            config.rules.check().map_err(|e| anyhow!("[rules]: {e}"))?;
        }
        if let Some(over) = table.remove("minefield") {
            config.minefield = merged(&config.minefield, over, "minefield")?;
            config
                .minefield
                .check()
                .map_err(|e| anyhow!("[minefield]: {e}"))?;
        }
        if let Some(over) = table.remove("experiment") {
            config.experiment = merged(&config.experiment, over, "experiment")?;
        }
        Ok(config)
    }

    /// The whole configuration as TOML (what `report.md` records, and a template to edit).
    pub fn to_toml(&self) -> Result<String> {
        #[derive(Serialize)]
        struct Out<'a> {
            preset: &'a str,
            agent: AgentOut<'a>,
            rules: &'a InsertOptions,
            minefield: &'a MinefieldConfig,
            experiment: &'a ExperimentSettings,
        }
        Ok(toml::to_string(&Out {
            preset: self.preset.name(),
            agent: AgentOut::of(&self.agent),
            rules: &self.rules,
            minefield: &self.minefield,
            experiment: &self.experiment,
        })?)
    }
}

/// The agent's parameters as a configuration records them: every section, and state
/// splitting only when it is on (the minefield's one-hot attributes cannot be split, so
/// its experiments leave it off and their reports do not list it).
#[derive(Serialize)]
struct AgentOut<'a> {
    state: &'a ChannelSettings,
    action: &'a ChannelSettings,
    reward: &'a ChannelSettings,
    match_tracking_epsilon: f32,
    td: &'a TdSettings,
    learning: &'a LearningSettings,
    selection: &'a SelectionSettings,
    performance: &'a PerformanceSettings,
    exploration: &'a ExplorationSettings,
    knowledge: &'a KnowledgeSettings,
    trust: &'a TrustSettings,
    #[serde(skip_serializing_if = "Option::is_none")]
    split: Option<&'a SplitSettings>,
}

impl<'a> AgentOut<'a> {
    fn of(p: &'a TdFalconParams) -> Self {
        // Destructured, so that a new section of the parameters is not left out unnoticed.
        let TdFalconParams {
            state,
            action,
            reward,
            match_tracking_epsilon,
            td,
            learning,
            selection,
            performance,
            exploration,
            knowledge,
            trust,
            split,
        } = p;
        Self {
            state,
            action,
            reward,
            match_tracking_epsilon: *match_tracking_epsilon,
            td,
            learning,
            selection,
            performance,
            exploration,
            knowledge,
            trust,
            split: split.on().then_some(split),
        }
    }
}

/// `base` with the keys of `over` replaced ([`tdfalcon::overrides`]).
fn merged<T: Serialize + DeserializeOwned>(
    base: &T,
    over: toml::Value,
    section: &str,
) -> Result<T> {
    let over = serde_json::to_value(over)?;
    with_overrides(base, over).map_err(|e| anyhow!("[{section}]: {e}"))
}

/// Default largest rule or configuration file read: 256 MiB (`--max-text-file`).
pub const MAX_TEXT_FILE_BYTES: u64 = 256 << 20;

/// Read a rule or configuration file (`what` names it), refusing one of more than `max_bytes`
/// bytes without reading past the limit: a huge file, or a device that never ends
/// (`/dev/zero`), is an error, not exhausted memory.
pub fn read_text_file(what: &str, path: &Path, max_bytes: u64) -> Result<Vec<u8>> {
    tdfalcon::persist::read_bounded(path, max_bytes)
        .with_context(|| format!("cannot read {what} {}", path.display()))?
        .ok_or_else(|| {
            anyhow!(
                "{what} {} is larger than the limit of {max_bytes} bytes (raise it with \
                 --max-text-file BYTES)",
                path.display()
            )
        })
}
