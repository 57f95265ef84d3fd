//! Helpers for the tests of per-action options on a Q table: an agent whose network is one
//! node per one-hot cell and action, and the load check of an edited saved agent.
#![allow(dead_code)]

use tdfalcon::agent::{
    QUpdate, RewardLearning, Selection, TdFalcon, TdFalconParams, TerminalUpdate,
};

/// The `default` preset as a Q table: per-action evaluation with action vigilance 1, state
/// vigilance 1 (a node per one-hot cell and action), overwrite reward learning and no reward
/// vigilance, so a node's Q is the last target it learned.
pub fn q_table_params() -> TdFalconParams {
    let mut p = TdFalconParams::project_default();
    p.selection.mode = Selection::PerActionEvaluation;
    p.selection.per_action_action_vigilance = 1.0;
    p.state.vigilance = 1.0;
    p.reward.vigilance = 0.0;
    p.performance.reward_vigilance = 0.0;
    p.learning.reward_learning = RewardLearning::Overwrite;
    p
}

/// [`q_table_params`] with worked-out updates: `Q + α·TD` with α 1, discount 1, initial Q 0,
/// terminal targets learned as every other (so a step's Q is its target exactly).
pub fn unit_step_params() -> TdFalconParams {
    let mut p = q_table_params();
    p.td.q_update = QUpdate::UnboundedClamped;
    p.td.terminal_update = TerminalUpdate::Td;
    p.td.initial_q = 0.0;
    p.td.learning_rate = 1.0;
    p.td.discount = 1.0;
    p
}

/// The error of loading `json` with `from` replaced by `to` (which must occur in it).
pub fn load_error(json: &str, from: &str, to: &str) -> String {
    let bad = json.replace(from, to);
    assert_ne!(bad, json, "{from} is not in the saved agent");
    serde_json::from_str::<TdFalcon>(&bad)
        .unwrap_err()
        .to_string()
}
