//! TD-FALCON: reinforcement learning over a three-channel fusion ART network (docs/concepts/td-falcon.md §2).

pub mod episode;
mod explore;
pub mod fidelity;
pub mod file;
mod knowledge;
pub mod params;
pub mod td_falcon;
mod trust;

pub use episode::{
    Episode, EpisodeRunner, Mode, Outcome, StepRecord, TrialError, learning_step, run_episode,
    train, train_while,
};
pub use explore::{Origin, Provenance};
pub use file::{AgentFile, AgentFileError, FileProblem, Format, Metadata};
pub use params::{
    AgentParamError, ChannelSettings, Credit, DecayUnit, Exploration, ExplorationChoice,
    ExplorationSettings, KnowledgeSettings, LearningRateSchedule, LearningSettings,
    MismatchLearning, PerformanceSettings, Preset, QReadout, QUpdate, RewardLearning, RuleMatch,
    Selection, SelectionSettings, SplitSettings, TdAlgorithm, TdFalconParams, TdSettings,
    TerminalUpdate, TraceCut, TrustEvidence, TrustSettings, UnknownPreset, UntriedActions,
    ValidTdFalconParams,
};
pub use td_falcon::{
    ACTION, AgentError, Choice, Decision, GreedyAction, LearnReport, Learned, REWARD, STATE,
    TdFalcon, TdFalconData, TdTarget, Transition,
};
pub use td_falcon::{LearningState, TrustState};
