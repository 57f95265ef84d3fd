//! The parameter layout of agent file format version 7, field for field: postcard (the
//! binary form) reads fields by position, so a version-7 binary file is read through this
//! layout. Version 8 added state splitting (`split`); a version-7 file (and every older one)
//! takes its defaults (off).

use serde::Deserialize;

use super::{
    ChannelSettings, ExplorationSettings, KnowledgeSettings, LearningSettings, PerformanceSettings,
    SelectionSettings, SplitSettings, TdFalconParams, TdSettings, TrustSettings,
};

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub(crate) struct ParamsV7 {
    state: ChannelSettings,
    action: ChannelSettings,
    reward: ChannelSettings,
    match_tracking_epsilon: f32,
    td: TdSettings,
    learning: LearningSettings,
    selection: SelectionSettings,
    performance: PerformanceSettings,
    exploration: ExplorationSettings,
    knowledge: KnowledgeSettings,
    trust: TrustSettings,
}

impl From<ParamsV7> for TdFalconParams {
    fn from(p: ParamsV7) -> Self {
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
            knowledge: p.knowledge,
            trust: p.trust,
            split: SplitSettings::default(),
        }
    }
}
