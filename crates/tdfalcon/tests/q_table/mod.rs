//! Helpers for the tests of per-action options on a Q table: an agent whose network is one
//! node per one-hot cell and action, and the load check of an edited saved agent.
#![allow(dead_code)]

use tdfalcon::agent::{RewardLearning, Selection, TdFalcon, TdFalconParams};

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

/// The error of loading `json` with `from` replaced by `to` (which must occur in it).
pub fn load_error(json: &str, from: &str, to: &str) -> String {
    let bad = json.replace(from, to);
    assert_ne!(bad, json, "{from} is not in the saved agent");
    serde_json::from_str::<TdFalcon>(&bad)
        .unwrap_err()
        .to_string()
}
