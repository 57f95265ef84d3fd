//! TD-FALCON: reinforcement learning over a three-channel fusion ART network (SPEC section 2).

pub mod episode;
pub mod params;
pub mod td_falcon;

pub use episode::{Episode, Mode, StepRecord, run_episode};
pub use params::{
    AgentParamError, ChannelSettings, Exploration, MismatchLearning, Preset, QReadout, QUpdate,
    RewardLearning, Selection, TdAlgorithm, TdFalconParams, TerminalUpdate,
};
pub use td_falcon::{
    ACTION, AgentError, Choice, Decision, LearnReport, REWARD, STATE, TdFalcon, Transition,
};
