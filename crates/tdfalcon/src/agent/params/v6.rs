//! The parameter layout of agent file format version 6, field for field: postcard (the
//! binary form) reads fields by position, so a version-6 binary file is read through this
//! layout. Version 7 added the credit of advising rules (`knowledge.credit_advising_rules`);
//! a version-6 file (and every older one) takes its default (false).

use serde::Deserialize;

use super::{
    ChannelSettings, ExplorationSettings, KnowledgeSettings, LearningSettings, PerformanceSettings,
    RuleMatch, SelectionSettings, SplitSettings, TdFalconParams, TdSettings, TrustSettings,
};

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub(crate) struct ParamsV6 {
    state: ChannelSettings,
    action: ChannelSettings,
    reward: ChannelSettings,
    match_tracking_epsilon: f32,
    td: TdSettings,
    learning: LearningSettings,
    selection: SelectionSettings,
    performance: PerformanceSettings,
    exploration: ExplorationSettings,
    knowledge: KnowledgeSettingsV6,
    trust: TrustSettings,
}

/// The knowledge settings of versions 4 to 6.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub(super) struct KnowledgeSettingsV6 {
    rule_match: RuleMatch,
    rule_coverage: f32,
    rule_learning_match: RuleMatch,
    rule_state_learning_rate: Option<f32>,
    rule_choice_bonus: f32,
}

impl From<KnowledgeSettingsV6> for KnowledgeSettings {
    fn from(k: KnowledgeSettingsV6) -> Self {
        Self {
            rule_match: k.rule_match,
            rule_coverage: k.rule_coverage,
            rule_learning_match: k.rule_learning_match,
            rule_state_learning_rate: k.rule_state_learning_rate,
            rule_choice_bonus: k.rule_choice_bonus,
            credit_advising_rules: false,
        }
    }
}

impl From<ParamsV6> for TdFalconParams {
    fn from(p: ParamsV6) -> Self {
        Self {
            state: p.state,
            action: p.action,
            reward: p.reward,
            match_tracking_epsilon: p.match_tracking_epsilon,
            td: p.td,
            learning: p.learning,
            selection: p.selection,
            performance: p.performance,
            exploration: p.exploration,
            knowledge: p.knowledge.into(),
            trust: p.trust,
            split: SplitSettings::default(),
        }
    }
}
