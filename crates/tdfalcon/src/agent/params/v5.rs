//! The parameter layout of agent file format version 5, field for field: postcard (the
//! binary form) reads fields by position, so a version-5 binary file is read through this
//! layout. Version 6 added where eligibility traces are cut (`td.trace_cut`), version 7
//! `knowledge.credit_advising_rules`; a version-5 file takes their defaults.

use serde::Deserialize;

use super::v6::KnowledgeSettingsV6;
use super::{
    ChannelSettings, ExplorationSettings, LearningRateSchedule, LearningSettings,
    PerformanceSettings, QUpdate, SelectionSettings, SplitSettings, TdAlgorithm, TdFalconParams,
    TdSettings, TerminalUpdate, TraceCut, TrustSettings,
};

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub(crate) struct ParamsV5 {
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
    trust: TrustSettings,
}

/// The TD settings of versions 4 and 5.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub(super) struct TdSettingsV5 {
    learning_rate: f32,
    discount: f32,
    initial_q: f32,
    algorithm: TdAlgorithm,
    q_update: QUpdate,
    terminal_update: TerminalUpdate,
    learning_rate_schedule: LearningRateSchedule,
    trace_decay: f32,
}

impl From<TdSettingsV5> for TdSettings {
    fn from(td: TdSettingsV5) -> Self {
        Self {
            learning_rate: td.learning_rate,
            discount: td.discount,
            initial_q: td.initial_q,
            algorithm: td.algorithm,
            q_update: td.q_update,
            terminal_update: td.terminal_update,
            learning_rate_schedule: td.learning_rate_schedule,
            trace_decay: td.trace_decay,
            trace_cut: TraceCut::Never,
        }
    }
}

impl From<ParamsV5> for TdFalconParams {
    fn from(p: ParamsV5) -> Self {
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
            trust: p.trust,
            split: SplitSettings::default(),
        }
    }
}
