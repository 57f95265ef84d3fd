//! The parameter layout of agent file format version 4, field for field: postcard (the
//! binary form) reads fields by position, so a version-4 binary file is read through this
//! layout. Version 5 added rule trust's TD-error evidence (`trust.evidence`,
//! `trust.refutation_margin`, `trust.refutation_rate`), version 6 `td.trace_cut`, version 7
//! `knowledge.credit_advising_rules`; a version-4 file takes their defaults.

use serde::Deserialize;

use super::v5::TdSettingsV5;
use super::v6::KnowledgeSettingsV6;
use super::{
    ChannelSettings, ExplorationSettings, LearningSettings, PerformanceSettings, SelectionSettings,
    SplitSettings, TdFalconParams, TrustSettings,
};

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub(crate) struct ParamsV4 {
    state: ChannelSettings,
    action: ChannelSettings,
    reward: ChannelSettings,
    match_tracking_epsilon: f32,
    td: TdSettingsV5,
    learning: LearningSettings,
    selection: SelectionSettings,
    performance: PerformanceSettings,
    exploration: ExplorationSettings,
    knowledge: KnowledgeSettingsV6,
    trust: TrustSettingsV4,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
struct TrustSettingsV4 {
    rule_trust: bool,
    consistency: f32,
    prior: f32,
    threshold: f32,
    success_reward: f32,
    decision_tracking_rate: Option<f32>,
    decision_tracking_rules: bool,
}

impl From<ParamsV4> for TdFalconParams {
    fn from(p: ParamsV4) -> Self {
        let t = p.trust;
        Self {
            state: p.state,
            action: p.action,
            reward: p.reward,
            match_tracking_epsilon: p.match_tracking_epsilon,
            td: p.td.into(),
            learning: p.learning,
            selection: p.selection,
            performance: p.performance,
            exploration: p.exploration,
            knowledge: p.knowledge.into(),
            trust: TrustSettings {
                rule_trust: t.rule_trust,
                consistency: t.consistency,
                prior: t.prior,
                threshold: t.threshold,
                success_reward: t.success_reward,
                decision_tracking_rate: t.decision_tracking_rate,
                decision_tracking_rules: t.decision_tracking_rules,
                ..TrustSettings::off()
            },
            split: SplitSettings::default(),
        }
    }
}
