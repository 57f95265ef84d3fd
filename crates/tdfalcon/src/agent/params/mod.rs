//! TD-FALCON's parameters and the variation points of docs/concepts/td-falcon.md §2.4, each a named option.
//!
//! Every field has a default through a preset ([`Preset`]); the struct (de)serializes with
//! unknown keys refused, so a TOML file can set any subset of it on top of a preset. The
//! parameters are grouped in sections ([`TdFalconParams`]); the flat names of agent file
//! format version 2 stay accepted as overrides ([`FLAT_KEYS`]).

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::art::{ChannelParams, FusionArtParams, ParamError, ValidFusionArtParams};
pub use crate::channels::QReadout;
use crate::overrides::{OverrideError, with_overrides};
use crate::rules::InsertOptions;

mod flat;
mod v4;
mod v5;
mod v6;
mod v7;
mod variants;

pub(crate) use flat::FlatParams;
pub use flat::{FLAT_KEYS, migrate_flat_keys};
pub(crate) use v4::ParamsV4;
pub(crate) use v5::ParamsV5;
pub(crate) use v6::ParamsV6;
pub(crate) use v7::ParamsV7;
pub use variants::{
    Credit, DecayUnit, Exploration, ExplorationChoice, LearningRateSchedule, MismatchLearning,
    QUpdate, RewardLearning, RuleMatch, Selection, TdAlgorithm, TerminalUpdate, TraceCut,
    TrustEvidence, UntriedActions,
};

/// The parameters of one FALCON channel (its width comes from the environment).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSettings {
    /// Choice parameter α > 0.
    pub alpha: f32,
    /// Learning rate β in [0, 1].
    pub beta: f32,
    /// Contribution γ in [0, 1]; the three sum to 1.
    pub gamma: f32,
    /// Baseline vigilance ρ̄ in [0, 1].
    pub vigilance: f32,
}

/// All of TD-FALCON's parameters, in sections that follow the concepts: the fusion ART
/// network's channels, then temporal difference, learning, selection, the performance
/// search, exploration, knowledge and trust.
///
/// Each search has its own state vigilance: `state.vigilance` is the baseline of the
/// learning search (resonance and match tracking, docs/concepts/fusion-art.md §1.4);
/// `performance.state_vigilance` that of direct code access in action selection and
/// `max Q(s')`; `exploration.state_vigilance` that of the "similar situations" query of
/// knowledge-based exploration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TdFalconParams {
    /// State channel (the tracked channel); its vigilance is the learning search's.
    pub state: ChannelSettings,
    /// Action channel.
    pub action: ChannelSettings,
    /// Reward channel.
    pub reward: ChannelSettings,
    /// Match-tracking increment ε.
    pub match_tracking_epsilon: f32,
    /// The temporal-difference update (docs/concepts/td-falcon.md §2.3).
    pub td: TdSettings,
    /// What a learning presentation changes in the network.
    pub learning: LearningSettings,
    /// How actions and `max Q(s')` are found (docs/concepts/td-falcon.md §2.2).
    pub selection: SelectionSettings,
    /// The performance search: which nodes may answer in action selection and `max Q(s')`.
    pub performance: PerformanceSettings,
    /// ε-greedy exploration and the knowledge-based mechanisms of choosing actions.
    pub exploration: ExplorationSettings,
    /// How inserted rules take part in selection and learning (docs/concepts/knowledge.md).
    pub knowledge: KnowledgeSettings,
    /// Trust that follows evidence, and decision tracking (docs/results/imperfect-knowledge.md).
    pub trust: TrustSettings,
    /// State splitting: boxes cut where the TD errors say their parts differ.
    #[serde(default)]
    pub split: SplitSettings,
}

/// State splitting (our design after adaptive tile coding, Whiteson, Taylor & Stone 2007;
/// docs/results/gymnasium-settings.md#state-splitting): a node's box is cut in two along one
/// numeric attribute where the TD errors of its learning presentations say that the two parts
/// are worth different amounts, so that resolution goes where the values differ. Each node
/// counts, per attribute and per bin of its box's side, its TD errors, their sum and their sum
/// of squares; every `interval` updates, the cut between bins with the largest Welch statistic
/// `|mean_low − mean_high| / sqrt(var_low / n_low + var_high / n_high)`, both sides with at
/// least `interval` updates, is made if the statistic exceeds `statistic`. The two halves keep
/// the node's action; each starts from the node's Q plus the mean TD error of its side.
///
/// The nodes then partition the state space: a new node covers every state, a node answers
/// and learns only for the states inside its box. That needs `state.vigilance` 0,
/// `performance.coverage` 1, per-action evaluation with `selection.per_action_action_vigilance`
/// 1, overwrite reward learning and `reward.vigilance` 0, and a state of complement-coded
/// numbers `(v, 1 − v)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SplitSettings {
    /// The Welch statistic a cut needs; 0 turns splitting off (the paper).
    pub statistic: f32,
    /// Candidate cuts per attribute: the inner boundaries of this many equal bins of a box's
    /// side (2 to 64).
    pub bins: u32,
    /// A node's cuts are tested after every this many of its TD updates, and each side of a
    /// cut needs at least as many.
    pub interval: u32,
    /// The narrowest bin, as a fraction of an attribute's range: a side narrower than `bins ×
    /// narrowest` is not cut.
    pub narrowest: f32,
}

impl Default for SplitSettings {
    fn default() -> Self {
        Self {
            statistic: 0.0,
            bins: 8,
            interval: 100,
            narrowest: 0.03,
        }
    }
}

impl SplitSettings {
    /// Whether state splitting is on.
    pub fn on(&self) -> bool {
        self.statistic > 0.0
    }
}

/// The temporal-difference update (docs/concepts/td-falcon.md §2.3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TdSettings {
    /// TD learning rate α in [0, 1].
    pub learning_rate: f32,
    /// Discount factor γ in [0, 1].
    pub discount: f32,
    /// Q of a state-action pair no node answers for.
    pub initial_q: f32,
    /// Q-learning or SARSA.
    pub algorithm: TdAlgorithm,
    /// The Q update rule.
    pub q_update: QUpdate,
    /// The target of terminal transitions.
    pub terminal_update: TerminalUpdate,
    /// Whether the learning rate is `learning_rate` for every update, or falls with a node's
    /// updates to that floor.
    #[serde(default)]
    pub learning_rate_schedule: LearningRateSchedule,
    /// λ of eligibility traces in [0, 1]: each TD error also moves the Q of the episode's
    /// earlier nodes, the one k steps back by `(γλ)^k` of it (0: no traces, the paper).
    #[serde(default)]
    pub trace_decay: f32,
    /// Where the traces are cut within an episode.
    #[serde(default)]
    pub trace_cut: TraceCut,
}

/// What a learning presentation of `(S, a, (Q_new, 1 − Q_new))` changes in the network.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearningSettings {
    /// Reaction to a perfect mismatch while learning.
    pub perfect_mismatch: MismatchLearning,
    /// How the reward channel learns.
    pub reward_learning: RewardLearning,
    /// Whether the reward channel counts in the choice function of learning presentations.
    pub reward_in_choice: bool,
    /// When the node that chose an exploited action also learns the TD target on its reward
    /// weights (a variation point of ours, docs/results/ablation.md). Literal (`never`): only
    /// the node that resonates with `(S, a, R)` learns, which may never be the node that keeps
    /// choosing `a` (a reward reset sends a target far from its value to another node), so an
    /// over-valued node, a wrong rule among them, can answer forever.
    pub credit_deciding_node: Credit,
}

/// How the exploiting action and `max_a' Q(s', a')` are found.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SelectionSettings {
    /// Direct code access (with or without match tracking) or per-action evaluation.
    pub mode: Selection,
    /// How Q is read from a node.
    pub q_readout: QReadout,
    /// Action-channel vigilance of per-action evaluation and of `Q(s, a)` reads: 1 makes the
    /// winner for `(S, e_a)` a node holding action `a`; 0 is the paper (no vigilance test).
    pub per_action_action_vigilance: f32,
    /// Per-action evaluation: whether the actions no node answers for compete at
    /// `td.initial_q` in the exploiting choice.
    #[serde(default)]
    pub untried_actions: UntriedActions,
}

/// The performance search of direct code access (action selection and `max Q(s')`): its
/// vigilances and the coverage a node needs to answer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerformanceSettings {
    /// The state vigilance of direct code access; `None`: the state channel's baseline
    /// vigilance (`state.vigilance`, the learning search's).
    pub state_vigilance: Option<f32>,
    /// The action vigilance of direct code access.
    pub action_vigilance: f32,
    /// The reward vigilance of direct code access (0.5: only nodes predicting success count).
    pub reward_vigilance: f32,
    /// Least coverage `|S ∧ w| / |w|` of a node's state template for it to answer in action
    /// selection and `max Q(s')`, in either selection mode (a variation point of ours,
    /// docs/results/ablation.md): 0 is the paper (any node may answer, however little of its
    /// box the state lies in); 1 lets a node answer only for states inside its box, so a rule
    /// answers only where its conditions hold.
    pub coverage: f32,
}

/// ε-greedy exploration, and the knowledge-based ways of choosing an action (our design after
/// Teng & Tan, WI-IAT 2012; docs/results/knowledge.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplorationSettings {
    /// ε at the first trial.
    pub epsilon_start: f32,
    /// ε decreases by this after every trial (or step).
    pub epsilon_decay: f32,
    /// ε never goes below this.
    pub epsilon_floor: f32,
    /// Whether ε decays after every trial or after every step.
    pub epsilon_decay_unit: DecayUnit,
    /// The form of ε-greedy.
    pub kind: Exploration,
    /// How exploring steps choose their action.
    pub choice: ExplorationChoice,
    /// Knowledge-based exploration: an action whose predicted Q is below this is avoided.
    pub fail_q: f32,
    /// Knowledge-based exploration: actions predicted at least this Q are preferred with the
    /// untried ones (`None`: only the untried are preferred).
    pub favourable_q: Option<f32>,
    /// Knowledge-based exploration: the state vigilance of its "similar situations" query
    /// (lower than the other searches', so that it generalises).
    pub state_vigilance: f32,
    /// Greedy exploitation (our design, docs/results/knowledge.md): while a rule node answers
    /// for the state with `Q ≥ greedy_exploitation_q`, follow it without ε exploration.
    pub greedy_exploitation: bool,
    /// The Q threshold of greedy exploitation.
    pub greedy_exploitation_q: f32,
}

/// How inserted rules take part in selection and learning (our design after Teng, Tan &
/// Zurada, TNNLS 2015; docs/results/knowledge.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KnowledgeSettings {
    /// How a rule node's state match is computed in direct code access (vigilance
    /// adaptation).
    pub rule_match: RuleMatch,
    /// The least coverage of a rule node's state template under [`RuleMatch::Constrained`]
    /// (1: the state satisfies the antecedent).
    pub rule_coverage: f32,
    /// How a rule node's state match is computed in learning presentations (rule
    /// refinement). With [`RuleMatch::Constrained`] a rule node whose antecedent the state
    /// satisfies passes the state vigilance of learning, so a transition inside a rule's
    /// region that takes the rule's action refines the rule (when its reward passes the
    /// reward vigilance) instead of committing a learned node beside it. Without it a rule
    /// leaving attributes open (match `|S ∧ w| / |S|` below the state vigilance) never learns
    /// at all.
    pub rule_learning_match: RuleMatch,
    /// The learning rate β of rule nodes' state templates (`None`: the state channel's β, as
    /// every node). 0 keeps a rule's box as inserted while its reward (its Q) is refined.
    pub rule_state_learning_rate: Option<f32>,
    /// Added to an answering rule node's choice value in direct code access (action selection
    /// and `max Q(s')`): a prior for inserted knowledge against the small, specific templates
    /// that learning commits, which the choice function favours. 0 is the paper; 1 or more
    /// gives any answering rule node precedence over every learned node (choice values are at
    /// most 1). A rule node whose Q fell below the reward performance vigilance no longer
    /// answers and gets no bonus. Under `knowledge.rule_learning_match = "constrained"` the rule node
    /// claiming a learning presentation gets it too against the learning search's winner.
    pub rule_choice_bonus: f32,
    /// At a terminal transition, every rule node whose antecedent the state satisfies and
    /// whose action was taken, besides the deciding and the learning node, is credited with
    /// the transition's target as `learning.credit_deciding_node` credits the decider (under
    /// fuzzy-AND reward learning its Q only falls). Our design
    /// (docs/results/imperfect-knowledge.md): a rule that never wins a decision but advises
    /// knowledge-based exploration, such as one moving into an adjacent mine, learns what its
    /// advice leads to. `false` is the paper.
    #[serde(default)]
    pub credit_advising_rules: bool,
}

/// Trust that follows evidence and decision tracking (docs/results/imperfect-knowledge.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrustSettings {
    /// Rule trust (our design after policy shaping's consistency estimate, Griffith et al.
    /// 2013): every exploited decision of a rule node is a label, positive when its trial
    /// ends in success, negative otherwise; the node's trust is `C^Δ / (C^Δ + (1 − C)^Δ)`
    /// with `Δ` the prior plus the labels' sum. A rule node whose trust is below `threshold`
    /// loses its say: greedy exploitation and knowledge-based exploration no longer follow
    /// it, its choice bonus is scaled by its trust, and decision tracking treats it as a
    /// learned node.
    pub rule_trust: bool,
    /// The consistency `C` in (0.5, 1) of rule trust: how much one label moves it.
    pub consistency: f32,
    /// The labels' sum a rule starts with (its author's confidence, in labels).
    pub prior: f32,
    /// The least trust for a rule node to have a say.
    pub threshold: f32,
    /// A trial is a success, for rule trust, when it ends in an absorbing state with at least
    /// this reward (a time limit or a lower final reward is a failure).
    pub success_reward: f32,
    /// Decision tracking (our design): at every transition that is not terminal, the node
    /// that chose the exploited action (when another node learned the target) moves its Q
    /// towards the TD target by this rate; `None` leaves it to
    /// `learning.credit_deciding_node`. The value a node answers with in direct code access is
    /// the `max Q(s')` of the transitions into the states it decides in, but the targets of its
    /// own decisions go to the nodes that resonate with `(S, a)`: without it a node deciding in
    /// a loop that ends in a time limit keeps its value forever.
    pub decision_tracking_rate: Option<f32>,
    /// Whether decision tracking also moves rule nodes (false: learned nodes only, so a rule
    /// keeps the value its author gave it until a terminal credit or rule trust says
    /// otherwise).
    pub decision_tracking_rules: bool,
    /// What rule trust's labels are: the trial's outcome, or the TD target of each decision
    /// against the rule's Q or against the other actions' values.
    #[serde(default)]
    pub evidence: TrustEvidence,
    /// Under `evidence = "td-error"` or `"alternatives"`: how far below its standard (the rule
    /// node's Q, or the best other action's) a decision's TD target must fall for the decision
    /// to be refuted.
    #[serde(default = "default_refutation_margin")]
    pub refutation_margin: f32,
    /// Under `evidence = "td-error"` or `"alternatives"`: the fraction of refuted decisions at which a rule's
    /// trust neither rises nor falls.
    #[serde(default = "default_refutation_rate")]
    pub refutation_rate: f32,
}

impl TrustSettings {
    /// Rule trust and decision tracking off, their parameters at their defaults.
    pub fn off() -> Self {
        Self {
            rule_trust: false,
            consistency: 0.8,
            prior: 2.0,
            threshold: 0.5,
            success_reward: 0.5,
            decision_tracking_rate: None,
            decision_tracking_rules: true,
            evidence: TrustEvidence::Outcome,
            refutation_margin: default_refutation_margin(),
            refutation_rate: default_refutation_rate(),
        }
    }
}

fn default_refutation_margin() -> f32 {
    0.5
}

fn default_refutation_rate() -> f32 {
    0.02
}

/// Named parameter sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// The literal reading of docs/concepts §1–§2 with the paper's parameters.
    Paper,
    /// The combination of the Java implementation of the authors' lineage (docs/concepts/td-falcon.md §2.4).
    JavaLineage,
    /// The project's defaults, settled by measurement (docs/results/ablation.md).
    Default,
    /// The defaults with inserted knowledge put to use (docs/results/knowledge.md): knowledge-based
    /// exploration (favourable and untried actions preferred) and greedy exploitation of rule
    /// nodes. Not the default: it lifts most cells but moves a few entries of the default
    /// table beyond their confidence intervals (docs/results/knowledge.md).
    Knowledge,
    /// The knowledge preset with trust that follows evidence
    /// (docs/results/imperfect-knowledge.md): learned nodes, and rules that lost their trust,
    /// track the targets of their decisions; greedy exploitation follows trusted rules only.
    Trust,
}

impl Preset {
    /// Every preset, for listings.
    pub const ALL: [Preset; 5] = [
        Preset::Paper,
        Preset::JavaLineage,
        Preset::Default,
        Preset::Knowledge,
        Preset::Trust,
    ];

    /// The preset's name as written on the command line and in config files.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::JavaLineage => "java-lineage",
            Preset::Default => "default",
            Preset::Knowledge => "knowledge",
            Preset::Trust => "trust",
        }
    }

    /// A preset by name (`None` for an unknown name; [`str::parse`] says which names exist).
    pub fn from_name(name: &str) -> Option<Preset> {
        Preset::ALL.into_iter().find(|p| p.name() == name)
    }

    /// How rules are translated and inserted under this preset: the paper's translation
    /// (`!= 1 → (0, 1)`) for `paper` and `java-lineage`; for the project's `default`, a `!=`
    /// margin of 0.5 (docs/results/ablation.md: it covers every reading below 1 of a sensor whose
    /// readings are 1 or at most 0.5, like the minefield's sonar).
    pub fn insert_options(self) -> InsertOptions {
        let mut options = InsertOptions::default();
        if matches!(self, Preset::Default | Preset::Knowledge | Preset::Trust) {
            options.translation.not_equal_margin = 0.5;
        }
        options
    }

    /// The parameters of the preset.
    pub fn params(self) -> TdFalconParams {
        match self {
            Preset::Paper => TdFalconParams::paper(),
            Preset::JavaLineage => TdFalconParams::java_lineage(),
            Preset::Default => TdFalconParams::project_default(),
            Preset::Knowledge => TdFalconParams::knowledge(),
            Preset::Trust => TdFalconParams::trust(),
        }
    }
}

/// An unknown preset name.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
#[error("unknown preset `{name}` (expected one of paper, java-lineage, default, knowledge, trust)")]
pub struct UnknownPreset {
    /// The name given.
    pub name: String,
}

impl std::str::FromStr for Preset {
    type Err = UnknownPreset;
    fn from_str(name: &str) -> Result<Self, UnknownPreset> {
        Preset::from_name(name).ok_or_else(|| UnknownPreset { name: name.into() })
    }
}

impl std::fmt::Display for Preset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Default for TdFalconParams {
    fn default() -> Self {
        Self::project_default()
    }
}

impl TdFalconParams {
    /// The paper's parameters read literally (docs/concepts §1, §2).
    pub fn paper() -> Self {
        let third = 1.0 / 3.0;
        Self {
            state: ChannelSettings {
                alpha: 0.1,
                beta: 1.0,
                gamma: third,
                vigilance: 0.25,
            },
            action: ChannelSettings {
                alpha: 0.001,
                beta: 1.0,
                gamma: third,
                vigilance: 0.2,
            },
            reward: ChannelSettings {
                alpha: 0.001,
                beta: 1.0,
                gamma: third,
                vigilance: 0.5,
            },
            match_tracking_epsilon: 0.001,
            td: TdSettings {
                learning_rate: 0.5,
                discount: 0.9,
                initial_q: 0.5,
                algorithm: TdAlgorithm::QLearning,
                q_update: QUpdate::Bounded,
                terminal_update: TerminalUpdate::Td,
                learning_rate_schedule: LearningRateSchedule::Constant,
                trace_decay: 0.0,
                trace_cut: TraceCut::Never,
            },
            learning: LearningSettings {
                perfect_mismatch: MismatchLearning::CommitNode,
                reward_learning: RewardLearning::FuzzyAnd,
                reward_in_choice: true,
                credit_deciding_node: Credit::Never,
            },
            selection: SelectionSettings {
                mode: Selection::DirectCodeAccess,
                q_readout: QReadout::First,
                per_action_action_vigilance: 0.0,
                untried_actions: UntriedActions::Skipped,
            },
            performance: PerformanceSettings {
                state_vigilance: None,
                action_vigilance: 0.0,
                reward_vigilance: 0.0,
                coverage: 0.0,
            },
            exploration: ExplorationSettings {
                epsilon_start: 0.5,
                epsilon_decay: 0.0005,
                epsilon_floor: 0.005,
                epsilon_decay_unit: DecayUnit::Trial,
                kind: Exploration::Epsilon,
                choice: ExplorationChoice::Uniform,
                fail_q: 0.2,
                favourable_q: None,
                state_vigilance: 0.1,
                greedy_exploitation: false,
                greedy_exploitation_q: 0.5,
            },
            knowledge: KnowledgeSettings {
                rule_match: RuleMatch::Input,
                rule_coverage: 1.0,
                rule_learning_match: RuleMatch::Input,
                rule_state_learning_rate: None,
                rule_choice_bonus: 0.0,
                credit_advising_rules: false,
            },
            trust: TrustSettings::off(),
            split: SplitSettings::default(),
        }
    }

    /// The Java-lineage combination described in docs/concepts/td-falcon.md §2.4.
    pub fn java_lineage() -> Self {
        let mut p = Self::paper();
        p.state.vigilance = 0.2;
        p.state.alpha = 0.1;
        p.action.alpha = 0.1;
        p.reward.alpha = 0.1;
        p.learning.reward_in_choice = false;
        p.learning.perfect_mismatch = MismatchLearning::OverwriteNode;
        p.selection.mode = Selection::PerActionEvaluation;
        p.td.terminal_update = TerminalUpdate::Direct;
        p.exploration.kind = Exploration::EpsilonOverActions;
        p
    }

    /// The project's defaults, settled by the ablation in docs/results/ablation.md: the paper's
    /// parameters with a direct terminal update, the unbounded (clamped) Q update, reward
    /// vigilance 0.7, state vigilance 0.2 with slow learning (β = 0.5), ε decaying per step, a
    /// reward performance vigilance of 0.5, a state coverage of 0.9 for answering nodes, and
    /// the deciding node credited with terminal outcomes.
    /// Rules go with a `!=` margin of 0.5 ([`Preset::insert_options`]).
    pub fn project_default() -> Self {
        let mut p = Self::paper();
        p.td.terminal_update = TerminalUpdate::Direct;
        p.td.q_update = QUpdate::UnboundedClamped;
        p.reward.vigilance = 0.7;
        p.state.vigilance = 0.2;
        p.state.beta = 0.5;
        p.exploration.epsilon_decay_unit = DecayUnit::Step;
        p.performance.reward_vigilance = 0.5;
        p.performance.coverage = 0.9;
        p.learning.credit_deciding_node = Credit::Terminal;
        p
    }

    /// The project's defaults with inserted knowledge put to use (docs/results/knowledge.md):
    /// knowledge-based exploration preferring untried and favourable (predicted Q ≥ 0.5)
    /// actions and avoiding those predicted to fail (Q < 0.2 at state vigilance 0.1), and
    /// greedy exploitation of rule nodes with Q ≥ 0.5.
    pub fn knowledge() -> Self {
        let mut p = Self::project_default();
        p.exploration.choice = ExplorationChoice::KnowledgeBased;
        p.exploration.favourable_q = Some(0.5);
        p.exploration.greedy_exploitation = true;
        p
    }

    /// The knowledge preset with trust that follows evidence: rule trust (prior 2 labels,
    /// consistency 0.8, threshold 0.5), decision tracking at rate 0.05 for learned nodes
    /// and for rules whose trust fell below the threshold, and the credit of advising rules.
    pub fn trust() -> Self {
        let mut p = Self::knowledge();
        p.knowledge.credit_advising_rules = true;
        p.trust.rule_trust = true;
        p.trust.decision_tracking_rate = Some(0.05);
        p.trust.decision_tracking_rules = false;
        p
    }

    /// The fusion ART parameters for the given channel widths, checked.
    pub fn art_params(
        &self,
        state_width: usize,
        action_count: usize,
    ) -> Result<ValidFusionArtParams, ParamError> {
        let channel = |width: usize, c: &ChannelSettings| {
            ChannelParams::new(width)
                .alpha(c.alpha)
                .beta(c.beta)
                .gamma(c.gamma)
                .vigilance(c.vigilance)
        };
        FusionArtParams::new()
            .channel(channel(state_width, &self.state))
            .channel(channel(action_count, &self.action))
            .channel(channel(2, &self.reward))
            .tracked_channel(0)
            .match_tracking_epsilon(self.match_tracking_epsilon)
            .check()
    }

    /// These parameters with `overrides` merged in: objects key by key (the channels and
    /// the sections are nested objects), anything else replaced. The flat names of
    /// [`FLAT_KEYS`] are read as the keys of their sections. A key these parameters do not
    /// have, or a value of the wrong type, is an error naming it; the result is not yet
    /// checked ([`TdFalconParams::check`]). The one override path of configuration files and
    /// of the Python keywords.
    pub fn with_overrides(&self, overrides: serde_json::Value) -> Result<Self, OverrideError> {
        with_overrides(self, migrate_flat_keys(overrides)?)
    }

    /// Check every parameter: each channel's (for any width) and the TD and exploration
    /// parameters.
    pub fn check(&self) -> Result<ValidTdFalconParams, AgentParamError> {
        self.art_params(1, 1)?;
        self.check_scalars()?;
        Ok(ValidTdFalconParams(self.clone()))
    }

    fn check_scalars(&self) -> Result<(), AgentParamError> {
        let (td, sel, perf, ex, kn, tr) = (
            &self.td,
            &self.selection,
            &self.performance,
            &self.exploration,
            &self.knowledge,
            &self.trust,
        );
        let unit = [
            ("td.learning_rate", td.learning_rate),
            ("td.discount", td.discount),
            ("td.initial_q", td.initial_q),
            ("td.trace_decay", td.trace_decay),
            ("performance.action_vigilance", perf.action_vigilance),
            ("performance.reward_vigilance", perf.reward_vigilance),
            ("performance.coverage", perf.coverage),
            ("exploration.epsilon_start", ex.epsilon_start),
            ("exploration.epsilon_decay", ex.epsilon_decay),
            ("exploration.epsilon_floor", ex.epsilon_floor),
            ("exploration.fail_q", ex.fail_q),
            ("exploration.state_vigilance", ex.state_vigilance),
            (
                "exploration.greedy_exploitation_q",
                ex.greedy_exploitation_q,
            ),
            ("knowledge.rule_coverage", kn.rule_coverage),
            ("trust.threshold", tr.threshold),
            ("trust.success_reward", tr.success_reward),
            ("trust.refutation_margin", tr.refutation_margin),
            ("trust.refutation_rate", tr.refutation_rate),
            (
                "selection.per_action_action_vigilance",
                sel.per_action_action_vigilance,
            ),
        ];
        for (name, value) in unit {
            if !(0.0..=1.0).contains(&value) {
                return Err(AgentParamError::OutOfRange { name, value });
            }
        }
        let optional = [
            ("performance.state_vigilance", perf.state_vigilance),
            ("exploration.favourable_q", ex.favourable_q),
            (
                "knowledge.rule_state_learning_rate",
                kn.rule_state_learning_rate,
            ),
            ("trust.decision_tracking_rate", tr.decision_tracking_rate),
        ];
        for (name, value) in optional {
            if let Some(value) = value
                && !(0.0..=1.0).contains(&value)
            {
                return Err(AgentParamError::OutOfRange { name, value });
            }
        }
        if !(kn.rule_choice_bonus.is_finite() && kn.rule_choice_bonus >= 0.0) {
            return Err(AgentParamError::NotNonNegative {
                name: "knowledge.rule_choice_bonus",
                value: kn.rule_choice_bonus,
            });
        }
        if !(tr.consistency > 0.5 && tr.consistency < 1.0) {
            return Err(AgentParamError::Consistency(tr.consistency));
        }
        if !tr.prior.is_finite() {
            return Err(AgentParamError::NotFinite {
                name: "trust.prior",
                value: tr.prior,
            });
        }
        self.check_split()?;
        if ex.epsilon_floor > ex.epsilon_start {
            return Err(AgentParamError::EpsilonFloor {
                floor: ex.epsilon_floor,
                start: ex.epsilon_start,
            });
        }
        Ok(())
    }

    /// The split settings' ranges and, with splitting on, the settings it needs
    /// ([`SplitSettings`]).
    fn check_split(&self) -> Result<(), AgentParamError> {
        let split = &self.split;
        if !(split.statistic.is_finite() && split.statistic >= 0.0) {
            return Err(AgentParamError::NotNonNegative {
                name: "split.statistic",
                value: split.statistic,
            });
        }
        if !(2..=64).contains(&split.bins) {
            return Err(AgentParamError::Split(format!(
                "split.bins = {} must be 2 to 64",
                split.bins
            )));
        }
        if !(1..=1_000_000).contains(&split.interval) {
            return Err(AgentParamError::Split(format!(
                "split.interval = {} must be 1 to 1000000",
                split.interval
            )));
        }
        if !(split.narrowest > 0.0 && split.narrowest <= 1.0) {
            return Err(AgentParamError::Split(format!(
                "split.narrowest = {} must be above 0 and at most 1",
                split.narrowest
            )));
        }
        if !split.on() {
            return Ok(());
        }
        let needs = [
            (self.state.vigilance == 0.0, "state.vigilance = 0"),
            (self.performance.coverage == 1.0, "performance.coverage = 1"),
            (
                self.selection.mode == Selection::PerActionEvaluation,
                "selection.mode = \"per-action-evaluation\"",
            ),
            (
                self.selection.per_action_action_vigilance == 1.0,
                "selection.per_action_action_vigilance = 1",
            ),
            (
                self.learning.reward_learning == RewardLearning::Overwrite,
                "learning.reward_learning = \"overwrite\"",
            ),
            (self.reward.vigilance == 0.0, "reward.vigilance = 0"),
        ];
        match needs.iter().find(|(met, _)| !met) {
            Some((_, need)) => Err(AgentParamError::Split(format!(
                "split.statistic = {} (state splitting) needs {need}: the nodes partition the state space",
                split.statistic
            ))),
            None => Ok(()),
        }
    }

    /// Whether a state of `width` elements suits these parameters: under state splitting, an
    /// even width (complement-coded pairs).
    pub fn check_state_width(&self, width: usize) -> Result<(), AgentParamError> {
        if self.split.on() && !width.is_multiple_of(2) {
            return Err(AgentParamError::Split(format!(
                "state splitting needs a state of complement-coded pairs (v, 1 - v): an even width, got {width}"
            )));
        }
        Ok(())
    }

    /// The performance vigilances `(state, action, reward)` used by direct code access.
    pub fn performance_vigilance(&self) -> [f32; 3] {
        [
            self.performance
                .state_vigilance
                .unwrap_or(self.state.vigilance),
            self.performance.action_vigilance,
            self.performance.reward_vigilance,
        ]
    }
}

/// Parameters that passed [`TdFalconParams::check`]; deserializing checks them again. They
/// read as the [`TdFalconParams`] they hold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TdFalconParams", into = "TdFalconParams")]
pub struct ValidTdFalconParams(TdFalconParams);

impl std::ops::Deref for ValidTdFalconParams {
    type Target = TdFalconParams;
    fn deref(&self) -> &TdFalconParams {
        &self.0
    }
}

impl TryFrom<TdFalconParams> for ValidTdFalconParams {
    type Error = AgentParamError;
    fn try_from(p: TdFalconParams) -> Result<Self, AgentParamError> {
        p.check()
    }
}

impl From<ValidTdFalconParams> for TdFalconParams {
    fn from(p: ValidTdFalconParams) -> Self {
        p.0
    }
}

/// A TD, exploration or channel parameter out of range.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum AgentParamError {
    /// A channel parameter (α, β, γ, vigilance) out of range.
    #[error(transparent)]
    Channel(#[from] ParamError),
    /// A value that must be in [0, 1].
    #[error("{name} = {value} must be in [0, 1]")]
    OutOfRange {
        /// The parameter's name (as in config files).
        name: &'static str,
        /// The value given.
        value: f32,
    },
    /// A value that must be finite and at least 0.
    #[error("{name} = {value} must be a finite number at least 0")]
    NotNonNegative {
        /// The parameter's name (as in config files).
        name: &'static str,
        /// The value given.
        value: f32,
    },
    /// A value that must be a finite number.
    #[error("{name} = {value} must be a finite number")]
    NotFinite {
        /// The parameter's name (as in config files).
        name: &'static str,
        /// The value given.
        value: f32,
    },
    /// A split setting out of range, or splitting with settings it cannot work under.
    #[error("{0}")]
    Split(String),
    /// The consistency of rule trust outside (0.5, 1).
    #[error("trust.consistency = {0} must be above 0.5 and below 1")]
    Consistency(f32),
    /// The ε floor above the start.
    #[error("exploration.epsilon_floor = {floor} is above exploration.epsilon_start = {start}")]
    EpsilonFloor {
        /// The floor.
        floor: f32,
        /// The start.
        start: f32,
    },
}
