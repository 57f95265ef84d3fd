//! The agent configurations the allocation tests hold to zero: every preset, and on top of
//! the default preset every option of [`TdFalconParams`] that changes what a step computes
//! (each selection mode, each knowledge and trust mechanism, each variant of the TD update,
//! of learning and of the Q read-out). Options that only change numbers a step already
//! computes (rates, thresholds) are left at their presets' values.

use tdfalcon::agent::{
    Credit, DecayUnit, Exploration, ExplorationChoice, LearningRateSchedule, MismatchLearning,
    Preset, QReadout, QUpdate, RewardLearning, RuleMatch, Selection, TdAlgorithm, TdFalconParams,
    TerminalUpdate, TraceCut, TrustEvidence, UntriedActions,
};

/// One configuration: a name for messages and its parameters.
pub struct Configuration {
    /// Preset and option, e.g. `default + knowledge.rule_match = constrained`.
    pub name: String,
    /// The parameters.
    pub params: TdFalconParams,
}

/// A change of parameters.
type Change = fn(&mut TdFalconParams);

/// Every preset under every selection mode, then the default preset with one option changed
/// at a time, then every knowledge and trust mechanism at once.
pub fn configurations() -> Vec<Configuration> {
    let mut out = Vec::new();
    for preset in Preset::ALL {
        for mode in [
            Selection::DirectCodeAccess,
            Selection::DirectCodeAccessMatchTracking,
            Selection::PerActionEvaluation,
        ] {
            let mut params = preset.params();
            params.selection.mode = mode;
            out.push(Configuration {
                name: format!("{preset} + selection.mode = {mode:?}"),
                params,
            });
        }
    }
    for (option, change) in options() {
        let mut params = TdFalconParams::project_default();
        change(&mut params);
        out.push(Configuration {
            name: format!("default + {option}"),
            params,
        });
    }
    for mode in [Selection::DirectCodeAccess, Selection::PerActionEvaluation] {
        let mut params = TdFalconParams::trust();
        params.selection.mode = mode;
        params.knowledge.rule_match = RuleMatch::Constrained;
        params.knowledge.rule_learning_match = RuleMatch::Constrained;
        params.knowledge.rule_choice_bonus = 0.5;
        params.knowledge.rule_state_learning_rate = Some(0.0);
        params.learning.credit_deciding_node = Credit::Always;
        out.push(Configuration {
            name: format!("trust + every knowledge mechanism, {mode:?}"),
            params,
        });
    }
    out
}

/// The options that change a step's path, each as a change of the default preset.
fn options() -> Vec<(&'static str, Change)> {
    let mut out = knowledge_options();
    out.extend(learning_options());
    out.extend(rate_and_trace_options());
    out
}

/// The options of the knowledge mechanisms, exploration and trust.
fn knowledge_options() -> Vec<(&'static str, Change)> {
    vec![
        ("knowledge.rule_match = constrained", |p| {
            p.knowledge.rule_match = RuleMatch::Constrained;
        }),
        ("knowledge.credit_advising_rules = true", |p| {
            p.knowledge.credit_advising_rules = true;
        }),
        ("knowledge.rule_learning_match = constrained", |p| {
            p.knowledge.rule_learning_match = RuleMatch::Constrained;
        }),
        ("knowledge.rule_choice_bonus = 0.5", |p| {
            p.knowledge.rule_choice_bonus = 0.5;
        }),
        (
            "knowledge.rule_choice_bonus = 1 with rule_match = constrained",
            |p| {
                p.knowledge.rule_choice_bonus = 1.0;
                p.knowledge.rule_match = RuleMatch::Constrained;
            },
        ),
        ("knowledge.rule_state_learning_rate = 0", |p| {
            p.knowledge.rule_state_learning_rate = Some(0.0);
        }),
        ("exploration.choice = knowledge-based", |p| {
            p.exploration.choice = ExplorationChoice::KnowledgeBased;
        }),
        (
            "exploration.choice = knowledge-based, favourable_q = 0.5",
            |p| {
                p.exploration.choice = ExplorationChoice::KnowledgeBased;
                p.exploration.favourable_q = Some(0.5);
            },
        ),
        ("exploration.greedy_exploitation", |p| {
            p.exploration.greedy_exploitation = true;
        }),
        ("exploration.kind = epsilon-over-actions", |p| {
            p.exploration.kind = Exploration::EpsilonOverActions;
        }),
        ("exploration.epsilon_decay_unit = trial", |p| {
            p.exploration.epsilon_decay_unit = DecayUnit::Trial;
        }),
        ("trust.rule_trust", |p| p.trust.rule_trust = true),
        ("trust.evidence = td-error", |p| {
            p.trust.rule_trust = true;
            p.trust.evidence = TrustEvidence::TdError;
        }),
        (
            "trust.evidence = alternatives, rules kept in per-action evaluation",
            |p| {
                p.trust.rule_trust = true;
                p.trust.evidence = TrustEvidence::Alternatives;
                p.selection.mode = Selection::PerActionEvaluation;
                p.knowledge.rule_choice_bonus = 1.0;
                p.knowledge.rule_match = RuleMatch::Constrained;
            },
        ),
        ("trust.decision_tracking_rate = 0.05", |p| {
            p.trust.decision_tracking_rate = Some(0.05);
        }),
        ("trust.decision_tracking_rate = 0.05, rules excluded", |p| {
            p.trust.decision_tracking_rate = Some(0.05);
            p.trust.decision_tracking_rules = false;
        }),
    ]
}

/// The options of learning, the TD update, selection and the performance search.
fn learning_options() -> Vec<(&'static str, Change)> {
    vec![
        ("learning.credit_deciding_node = never", |p| {
            p.learning.credit_deciding_node = Credit::Never;
        }),
        ("learning.credit_deciding_node = always", |p| {
            p.learning.credit_deciding_node = Credit::Always;
        }),
        ("learning.reward_learning = overwrite", |p| {
            p.learning.reward_learning = RewardLearning::Overwrite;
        }),
        ("learning.reward_in_choice = false", |p| {
            p.learning.reward_in_choice = false;
        }),
        ("learning.perfect_mismatch = overwrite-reward", |p| {
            p.learning.perfect_mismatch = MismatchLearning::OverwriteReward;
        }),
        ("learning.perfect_mismatch = overwrite-node", |p| {
            p.learning.perfect_mismatch = MismatchLearning::OverwriteNode;
        }),
        ("td.algorithm = sarsa", |p| {
            p.td.algorithm = TdAlgorithm::Sarsa
        }),
        ("td.q_update = bounded", |p| {
            p.td.q_update = QUpdate::Bounded
        }),
        ("td.q_update = bounded-both-ways", |p| {
            p.td.q_update = QUpdate::BoundedBothWays;
        }),
        ("td.terminal_update = td", |p| {
            p.td.terminal_update = TerminalUpdate::Td;
        }),
        ("selection.q_readout = box-centre", |p| {
            p.selection.q_readout = QReadout::BoxCentre;
        }),
        ("selection.per_action_action_vigilance = 1", |p| {
            p.selection.per_action_action_vigilance = 1.0;
        }),
        (
            "selection.per_action_action_vigilance = 1, per-action evaluation",
            |p| {
                p.selection.per_action_action_vigilance = 1.0;
                p.selection.mode = Selection::PerActionEvaluation;
            },
        ),
        (
            "selection.untried_actions = initial-q, per-action evaluation",
            |p| {
                p.selection.untried_actions = UntriedActions::InitialQ;
                p.selection.mode = Selection::PerActionEvaluation;
            },
        ),
        ("performance.state_vigilance = 0.5, coverage = 0", |p| {
            p.performance.state_vigilance = Some(0.5);
            p.performance.coverage = 0.0;
        }),
    ]
}

/// The options of the TD update's rates and traces, under per-action evaluation.
fn rate_and_trace_options() -> Vec<(&'static str, Change)> {
    vec![
        (
            "td.learning_rate_schedule = visits, per-action evaluation",
            |p| {
                p.td.learning_rate_schedule = LearningRateSchedule::Visits;
                p.selection.mode = Selection::PerActionEvaluation;
            },
        ),
        (
            "td.learning_rate_schedule = sign-changes, per-action evaluation",
            |p| {
                p.td.learning_rate_schedule = LearningRateSchedule::SignChanges;
                p.selection.mode = Selection::PerActionEvaluation;
            },
        ),
        (
            "td.trace_decay = 0.9, overwrite learning, per-action evaluation",
            |p| {
                p.td.trace_decay = 0.9;
                p.learning.reward_learning = RewardLearning::Overwrite;
                p.selection.mode = Selection::PerActionEvaluation;
            },
        ),
        (
            "td.trace_decay = 0.9, td.trace_cut = watkins, per-action evaluation",
            |p| {
                p.td.trace_decay = 0.9;
                p.td.trace_cut = TraceCut::Watkins;
                p.learning.reward_learning = RewardLearning::Overwrite;
                p.selection.mode = Selection::PerActionEvaluation;
            },
        ),
    ]
}
