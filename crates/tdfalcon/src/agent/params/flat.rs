//! The flat parameter layout of agent file format version 2 and of the configurations of its
//! time: every parameter a key of its own at the top, e.g.
//! `learning_rate` for `td.learning_rate`. Files in it still load ([`FlatParams`]), and the
//! flat names stay accepted as overrides ([`FLAT_KEYS`], [`migrate_flat_keys`]).

use serde::Deserialize;
use serde_json::{Map, Value};

use super::{
    ChannelSettings, Credit, DecayUnit, Exploration, ExplorationChoice, ExplorationSettings,
    KnowledgeSettings, LearningRateSchedule, LearningSettings, MismatchLearning,
    PerformanceSettings, QReadout, QUpdate, RewardLearning, RuleMatch, Selection,
    SelectionSettings, SplitSettings, TdAlgorithm, TdFalconParams, TdSettings, TerminalUpdate,
    TraceCut, TrustSettings, UntriedActions,
};
use crate::overrides::OverrideError;

/// Every flat name with the `section.key` it stands for.
pub const FLAT_KEYS: [(&str, &str); 48] = [
    ("learning_rate", "td.learning_rate"),
    ("discount", "td.discount"),
    ("initial_q", "td.initial_q"),
    ("learning_rate_schedule", "td.learning_rate_schedule"),
    ("trace_decay", "td.trace_decay"),
    ("trace_cut", "td.trace_cut"),
    ("algorithm", "td.algorithm"),
    ("q_update", "td.q_update"),
    ("terminal_update", "td.terminal_update"),
    ("perfect_mismatch", "learning.perfect_mismatch"),
    ("reward_learning", "learning.reward_learning"),
    ("reward_in_learning_choice", "learning.reward_in_choice"),
    ("credit_deciding_node", "learning.credit_deciding_node"),
    ("selection", "selection.mode"),
    ("q_readout", "selection.q_readout"),
    (
        "per_action_action_vigilance",
        "selection.per_action_action_vigilance",
    ),
    ("untried_actions", "selection.untried_actions"),
    ("performance_vigilance_state", "performance.state_vigilance"),
    (
        "performance_vigilance_action",
        "performance.action_vigilance",
    ),
    (
        "performance_vigilance_reward",
        "performance.reward_vigilance",
    ),
    ("performance_coverage", "performance.coverage"),
    ("epsilon_start", "exploration.epsilon_start"),
    ("epsilon_decay", "exploration.epsilon_decay"),
    ("epsilon_floor", "exploration.epsilon_floor"),
    ("epsilon_decay_unit", "exploration.epsilon_decay_unit"),
    ("exploration", "exploration.kind"),
    ("exploration_choice", "exploration.choice"),
    ("exploration_fail_q", "exploration.fail_q"),
    ("exploration_favourable_q", "exploration.favourable_q"),
    ("exploration_state_vigilance", "exploration.state_vigilance"),
    ("greedy_exploitation", "exploration.greedy_exploitation"),
    ("greedy_exploitation_q", "exploration.greedy_exploitation_q"),
    ("rule_match", "knowledge.rule_match"),
    ("rule_coverage", "knowledge.rule_coverage"),
    ("rule_learning_match", "knowledge.rule_learning_match"),
    (
        "rule_state_learning_rate",
        "knowledge.rule_state_learning_rate",
    ),
    ("rule_choice_bonus", "knowledge.rule_choice_bonus"),
    ("credit_advising_rules", "knowledge.credit_advising_rules"),
    ("rule_trust", "trust.rule_trust"),
    ("rule_trust_consistency", "trust.consistency"),
    ("rule_trust_prior", "trust.prior"),
    ("rule_trust_threshold", "trust.threshold"),
    ("rule_trust_success_reward", "trust.success_reward"),
    ("decision_tracking_rate", "trust.decision_tracking_rate"),
    ("decision_tracking_rules", "trust.decision_tracking_rules"),
    ("rule_trust_evidence", "trust.evidence"),
    ("rule_trust_refutation_margin", "trust.refutation_margin"),
    ("rule_trust_refutation_rate", "trust.refutation_rate"),
];

/// The `section.key` a flat name stands for.
fn grouped_name(flat: &str) -> Option<&'static str> {
    FLAT_KEYS.iter().find(|(f, _)| *f == flat).map(|(_, g)| *g)
}

/// Overrides with every flat key moved to its section (`{"learning_rate": 0.7}` becomes
/// `{"td": {"learning_rate": 0.7}}`); other keys are left as they are. `selection` and
/// `exploration` are flat names and sections both: a table is the section, anything else the
/// flat name (`selection = "per-action-evaluation"` is `selection.mode`). A parameter given
/// both ways is an error naming both. A value that is not an object is returned unchanged.
pub fn migrate_flat_keys(overrides: Value) -> Result<Value, OverrideError> {
    let Value::Object(object) = overrides else {
        return Ok(overrides);
    };
    let mut out = Map::new();
    let mut moved = Vec::new();
    for (key, value) in object {
        match grouped_name(&key).and_then(|g| g.split_once('.')) {
            // `selection` and `exploration` name a section too: a table is the section.
            Some((section, field)) if !(section == key && value.is_object()) => {
                moved.push((key, section, field, value));
            }
            _ => {
                out.insert(key, value);
            }
        }
    }
    for (flat, section, field, value) in moved {
        let entry = out
            .entry(section.to_string())
            .or_insert_with(|| Value::Object(Map::new()));
        let Value::Object(table) = entry else {
            return Err(OverrideError::Invalid {
                path: section.to_string(),
                message: format!(
                    "`{section}` is a section of parameters; `{flat}` sets its `{field}`"
                ),
            });
        };
        if table.contains_key(field) {
            return Err(OverrideError::Invalid {
                path: format!("{section}.{field}"),
                message: format!(
                    "given twice, as `{section}.{field}` and by its flat name `{flat}`"
                ),
            });
        }
        table.insert(field.to_string(), value);
    }
    Ok(Value::Object(out))
}

fn default_exploration_fail_q() -> f32 {
    0.2
}
fn default_exploration_state_vigilance() -> f32 {
    0.1
}
fn default_greedy_exploitation_q() -> f32 {
    0.5
}
fn default_rule_coverage() -> f32 {
    1.0
}
fn default_true() -> bool {
    true
}
fn default_rule_trust_consistency() -> f32 {
    0.8
}
fn default_rule_trust_prior() -> f32 {
    2.0
}
fn default_rule_trust_threshold() -> f32 {
    0.5
}
fn default_rule_trust_success_reward() -> f32 {
    0.5
}

/// The flat layout of format version 2, field for field (postcard, which the binary form
/// uses, reads fields by position): how files written in it are read. The serde defaults
/// are those of format version 1, whose JSON files lack the fields that version 2 added.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct FlatParams {
    state: ChannelSettings,
    action: ChannelSettings,
    reward: ChannelSettings,
    match_tracking_epsilon: f32,
    learning_rate: f32,
    discount: f32,
    initial_q: f32,
    algorithm: TdAlgorithm,
    q_update: QUpdate,
    terminal_update: TerminalUpdate,
    q_readout: QReadout,
    perfect_mismatch: MismatchLearning,
    reward_learning: RewardLearning,
    reward_in_learning_choice: bool,
    #[serde(default)]
    credit_deciding_node: Credit,
    selection: Selection,
    performance_vigilance_state: Option<f32>,
    performance_vigilance_action: f32,
    performance_vigilance_reward: f32,
    #[serde(default)]
    performance_coverage: f32,
    epsilon_start: f32,
    epsilon_decay: f32,
    epsilon_floor: f32,
    #[serde(default)]
    epsilon_decay_unit: DecayUnit,
    exploration: Exploration,
    #[serde(default)]
    exploration_choice: ExplorationChoice,
    #[serde(default = "default_exploration_fail_q")]
    exploration_fail_q: f32,
    #[serde(default)]
    exploration_favourable_q: Option<f32>,
    #[serde(default = "default_exploration_state_vigilance")]
    exploration_state_vigilance: f32,
    #[serde(default)]
    greedy_exploitation: bool,
    #[serde(default = "default_greedy_exploitation_q")]
    greedy_exploitation_q: f32,
    #[serde(default)]
    rule_match: RuleMatch,
    #[serde(default = "default_rule_coverage")]
    rule_coverage: f32,
    #[serde(default)]
    per_action_action_vigilance: f32,
    #[serde(default)]
    rule_learning_match: RuleMatch,
    #[serde(default)]
    rule_state_learning_rate: Option<f32>,
    #[serde(default)]
    rule_choice_bonus: f32,
    #[serde(default)]
    rule_trust: bool,
    #[serde(default = "default_rule_trust_consistency")]
    rule_trust_consistency: f32,
    #[serde(default = "default_rule_trust_prior")]
    rule_trust_prior: f32,
    #[serde(default = "default_rule_trust_threshold")]
    rule_trust_threshold: f32,
    #[serde(default = "default_rule_trust_success_reward")]
    rule_trust_success_reward: f32,
    #[serde(default)]
    decision_tracking_rate: Option<f32>,
    #[serde(default = "default_true")]
    decision_tracking_rules: bool,
}

impl From<FlatParams> for TdFalconParams {
    fn from(p: FlatParams) -> Self {
        Self {
            state: p.state,
            action: p.action,
            reward: p.reward,
            match_tracking_epsilon: p.match_tracking_epsilon,
            td: TdSettings {
                learning_rate: p.learning_rate,
                discount: p.discount,
                initial_q: p.initial_q,
                algorithm: p.algorithm,
                q_update: p.q_update,
                terminal_update: p.terminal_update,
                learning_rate_schedule: LearningRateSchedule::Constant,
                trace_decay: 0.0,
                trace_cut: TraceCut::Never,
            },
            learning: LearningSettings {
                perfect_mismatch: p.perfect_mismatch,
                reward_learning: p.reward_learning,
                reward_in_choice: p.reward_in_learning_choice,
                credit_deciding_node: p.credit_deciding_node,
            },
            selection: SelectionSettings {
                mode: p.selection,
                q_readout: p.q_readout,
                per_action_action_vigilance: p.per_action_action_vigilance,
                untried_actions: UntriedActions::Skipped,
            },
            performance: PerformanceSettings {
                state_vigilance: p.performance_vigilance_state,
                action_vigilance: p.performance_vigilance_action,
                reward_vigilance: p.performance_vigilance_reward,
                coverage: p.performance_coverage,
            },
            exploration: ExplorationSettings {
                epsilon_start: p.epsilon_start,
                epsilon_decay: p.epsilon_decay,
                epsilon_floor: p.epsilon_floor,
                epsilon_decay_unit: p.epsilon_decay_unit,
                kind: p.exploration,
                choice: p.exploration_choice,
                fail_q: p.exploration_fail_q,
                favourable_q: p.exploration_favourable_q,
                state_vigilance: p.exploration_state_vigilance,
                greedy_exploitation: p.greedy_exploitation,
                greedy_exploitation_q: p.greedy_exploitation_q,
            },
            knowledge: KnowledgeSettings {
                rule_match: p.rule_match,
                rule_coverage: p.rule_coverage,
                rule_learning_match: p.rule_learning_match,
                rule_state_learning_rate: p.rule_state_learning_rate,
                rule_choice_bonus: p.rule_choice_bonus,
                credit_advising_rules: false,
            },
            trust: TrustSettings {
                rule_trust: p.rule_trust,
                consistency: p.rule_trust_consistency,
                prior: p.rule_trust_prior,
                threshold: p.rule_trust_threshold,
                success_reward: p.rule_trust_success_reward,
                decision_tracking_rate: p.decision_tracking_rate,
                decision_tracking_rules: p.decision_tracking_rules,
                ..TrustSettings::off()
            },
            split: SplitSettings::default(),
        }
    }
}
