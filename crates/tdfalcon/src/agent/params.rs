//! TD-FALCON's parameters and the variation points of docs/concepts/td-falcon.md §2.4, each a named option.
//!
//! Every field has a default through a preset ([`Preset`]); the struct (de)serializes with
//! unknown keys refused, so a TOML file can set any subset of it on top of a preset.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::art::{ChannelParams, FusionArtParams, ParamError, ValidFusionArtParams};
pub use crate::channels::QReadout;
use crate::overrides::{OverrideError, with_overrides};
use crate::rules::InsertOptions;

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

/// How `max_a' Q(s', a')` and the exploiting action are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Selection {
    /// Present `S`, `A = (1,…,1)`, `R = (1, 0)`; the winner meeting the performance vigilances
    /// gives the action (arg-max of its action weights) and its Q (the paper).
    DirectCodeAccess,
    /// Present `S` with each feasible one-hot action, read each winner's Q (no vigilance test),
    /// take the best (Tan, Lu & Xiao 2008).
    PerActionEvaluation,
    /// Direct code access as docs/concepts/fusion-art.md §1.6 reads it: the same presentation as
    /// [`Selection::DirectCodeAccess`], found by the full resonance search (nodes in
    /// decreasing choice; a node failing a performance vigilance or the coverage is reset and
    /// match tracking raises the state vigilance to `m + ε`; a perfect mismatch, or a
    /// vigilance above 1, means no node answers). [`Selection::DirectCodeAccess`] instead takes
    /// the best node meeting the fixed vigilances, with no match tracking: the two differ only
    /// when a reset node's state match exceeds that of a later qualifying node, which is rare
    /// (the project keeps the fixed form by default, for continuity of results).
    DirectCodeAccessMatchTracking,
}

/// The temporal-difference target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TdAlgorithm {
    /// Q-learning: bootstrap from `max_a' Q(s', a')`.
    QLearning,
    /// SARSA: bootstrap from the Q of the action actually taken next.
    Sarsa,
}

/// The Q update rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QUpdate {
    /// `Q + α·TD·(1 − Q)` (the paper's bounded rule; absorbing at Q = 1).
    Bounded,
    /// `Q + α·TD·(1 − Q)` when TD ≥ 0, `Q + α·TD·Q` when TD < 0 (stays in [0, 1], not absorbing).
    BoundedBothWays,
    /// `Q + α·TD`, clamped to [0, 1].
    UnboundedClamped,
}

/// The target of a terminal transition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TerminalUpdate {
    /// `max Q(s') = 0`, then the Q update rule (literal).
    Td,
    /// `Q_new = r` (α = 1 at terminal states).
    Direct,
}

/// What a learning presentation does after a perfect mismatch (docs/concepts/fusion-art.md §1.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MismatchLearning {
    /// Commit a new node (literal).
    CommitNode,
    /// Overwrite the failing node's reward weights when the reward channel failed; otherwise
    /// commit a new node.
    OverwriteReward,
    /// Overwrite the whole failing node with the input.
    OverwriteNode,
}

/// How the resonating node's reward weights learn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RewardLearning {
    /// Fuzzy AND with β, like every other channel (literal: Q can only fall under β = 1).
    FuzzyAnd,
    /// Set the reward weights to the new `R`, so the node's Q can rise as well as fall.
    Overwrite,
}

/// The form of ε-greedy exploration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Exploration {
    /// Explore (uniform feasible action) with probability ε (literal).
    Epsilon,
    /// Exploit with probability `1 − ε + ε/|A|`, otherwise a uniform feasible action (the Java
    /// lineage).
    EpsilonOverActions,
}

/// When the deciding node is credited with a transition's outcome.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Credit {
    /// Never (literal).
    #[default]
    Never,
    /// At terminal transitions (the outcome is known, not bootstrapped).
    Terminal,
    /// At every transition.
    Always,
}

/// When ε decreases by `epsilon_decay`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DecayUnit {
    /// After every trial (docs/concepts/td-falcon.md §2.2's reading of the paper).
    #[default]
    Trial,
    /// After every learning step (the paper does not say which; a variation point of ours).
    Step,
}

/// How an exploring step (and a step where no node answers) picks among the feasible actions
/// (our design after Teng & Tan, WI-IAT 2012; docs/results/knowledge.md).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExplorationChoice {
    /// Uniformly among the feasible actions (the paper).
    #[default]
    Uniform,
    /// Knowledge-based: leave out the actions the network predicts to fail in similar
    /// situations (a node answering for `(S, e_a)` under the lowered state vigilance
    /// `exploration_state_vigilance`, or a rule node whose antecedent `S` satisfies, with
    /// `Q < exploration_fail_q`); among the rest, prefer the untried ones (no node answers)
    /// and, with `exploration_favourable_q`, the favourable ones (predicted `Q` at least
    /// that); then uniformly. When every feasible action is predicted to fail, uniformly
    /// among all.
    KnowledgeBased,
}

/// How a rule node's state match is computed in action selection (vigilance adaptation, our
/// design after Teng, Tan & Zurada, TNNLS 2015; docs/results/knowledge.md).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RuleMatch {
    /// Like every node: `|S ∧ w| / |S|` against the state vigilance (the paper).
    #[default]
    Input,
    /// Over the attributes the rule constrains: a rule node passes the state vigilance when
    /// `S` satisfies its antecedent, i.e. its coverage `|S ∧ w| / |w|` is at least
    /// `rule_coverage`, however few attributes it constrains. Learned nodes are unchanged.
    Constrained,
}

fn default_exploration_fail_q() -> f32 {
    0.2
}
fn default_exploration_state_vigilance() -> f32 {
    0.1
}
fn default_greedy_exploitation_q() -> f32 {
    0.5
}
fn default_rule_coverage() -> f32 {
    1.0
}
fn default_true() -> bool {
    true
}
fn default_rule_trust_consistency() -> f32 {
    0.8
}
fn default_rule_trust_prior() -> f32 {
    2.0
}
fn default_rule_trust_threshold() -> f32 {
    0.5
}
fn default_rule_trust_success_reward() -> f32 {
    0.5
}

/// All of TD-FALCON's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TdFalconParams {
    /// State channel (the tracked channel).
    pub state: ChannelSettings,
    /// Action channel.
    pub action: ChannelSettings,
    /// Reward channel.
    pub reward: ChannelSettings,
    /// Match-tracking increment ε.
    pub match_tracking_epsilon: f32,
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
    /// How Q is read from a node.
    pub q_readout: QReadout,
    /// Reaction to a perfect mismatch while learning.
    pub perfect_mismatch: MismatchLearning,
    /// How the reward channel learns.
    pub reward_learning: RewardLearning,
    /// Whether the reward channel counts in the choice function of learning presentations.
    pub reward_in_learning_choice: bool,
    /// When the node that chose an exploited action also learns the TD target on its reward
    /// weights (a variation point of ours, docs/results/ablation.md). Literal (`never`): only the node
    /// that resonates with `(S, a, R)` learns, which may never be the node that keeps
    /// choosing `a` (a reward reset sends a target far from its value to another node), so an
    /// over-valued node, a wrong rule among them, can answer forever.
    #[serde(default)]
    pub credit_deciding_node: Credit,
    /// Direct code access or per-action evaluation.
    pub selection: Selection,
    /// Performance vigilance on the state channel for direct code access; `None`: the state
    /// channel's baseline vigilance.
    pub performance_vigilance_state: Option<f32>,
    /// Performance vigilance on the action channel.
    pub performance_vigilance_action: f32,
    /// Performance vigilance on the reward channel (0.5: only nodes predicting success count).
    pub performance_vigilance_reward: f32,
    /// Least coverage `|S ∧ w| / |w|` of a node's state template for it to answer in action
    /// selection and `max Q(s')` (a variation point of ours, docs/results/ablation.md): 0 is the
    /// paper (any node may answer, however little of its box the state lies in); 1 lets a
    /// node answer only for states inside its box, so a rule answers only where its
    /// conditions hold.
    #[serde(default)]
    pub performance_coverage: f32,
    /// ε at the first trial.
    pub epsilon_start: f32,
    /// ε decreases by this after every trial.
    pub epsilon_decay: f32,
    /// ε never goes below this.
    pub epsilon_floor: f32,
    /// Whether ε decays after every trial or after every step.
    #[serde(default)]
    pub epsilon_decay_unit: DecayUnit,
    /// The form of ε-greedy.
    pub exploration: Exploration,
    /// How exploring steps choose their action (our design, docs/results/knowledge.md).
    #[serde(default)]
    pub exploration_choice: ExplorationChoice,
    /// Knowledge-based exploration: an action whose predicted Q is below this is avoided.
    #[serde(default = "default_exploration_fail_q")]
    pub exploration_fail_q: f32,
    /// Knowledge-based exploration: actions predicted at least this Q are preferred with the
    /// untried ones (`None`: only the untried are preferred).
    #[serde(default)]
    pub exploration_favourable_q: Option<f32>,
    /// Knowledge-based exploration: the lowered state vigilance of the "similar situations"
    /// query.
    #[serde(default = "default_exploration_state_vigilance")]
    pub exploration_state_vigilance: f32,
    /// Greedy exploitation (our design, docs/results/knowledge.md): while a rule node answers for the
    /// state with `Q ≥ greedy_exploitation_q`, follow it without ε exploration.
    #[serde(default)]
    pub greedy_exploitation: bool,
    /// The Q threshold of greedy exploitation.
    #[serde(default = "default_greedy_exploitation_q")]
    pub greedy_exploitation_q: f32,
    /// How a rule node's state match is computed in direct code access (vigilance adaptation).
    #[serde(default)]
    pub rule_match: RuleMatch,
    /// The least coverage of a rule node's state template under [`RuleMatch::Constrained`]
    /// (1: the state satisfies the antecedent).
    #[serde(default = "default_rule_coverage")]
    pub rule_coverage: f32,
    /// Action-channel vigilance of per-action evaluation and of `Q(s, a)` reads: 1 makes the
    /// winner for `(S, e_a)` a node holding action `a`; 0 is the paper (no vigilance test).
    #[serde(default)]
    pub per_action_action_vigilance: f32,
    /// How a rule node's state match is computed in learning presentations (rule refinement,
    /// our design; docs/results/knowledge.md). With [`RuleMatch::Constrained`] a rule node whose
    /// antecedent the state satisfies passes the state vigilance of learning, so a transition
    /// inside a rule's region that takes the rule's action refines the rule (when its reward
    /// passes the reward vigilance) instead of committing a learned node beside it. Without it
    /// a rule leaving attributes open (match `|S ∧ w| / |S|` below the state vigilance) never
    /// learns at all.
    #[serde(default)]
    pub rule_learning_match: RuleMatch,
    /// The learning rate β of rule nodes' state templates (`None`: the state channel's β, as
    /// every node). 0 keeps a rule's box as inserted while its reward (its Q) is refined.
    #[serde(default)]
    pub rule_state_learning_rate: Option<f32>,
    /// Added to an answering rule node's choice value in direct code access (action selection
    /// and `max Q(s')`): a prior for inserted knowledge against the small, specific templates
    /// that learning commits, which the choice function favours. 0 is the paper; 1 or more
    /// gives any answering rule node precedence over every learned node (choice values are at
    /// most 1). A rule node whose Q fell below the reward performance vigilance no longer
    /// answers and gets no bonus. Under `rule_learning_match = "constrained"` the rule node
    /// claiming a learning presentation gets it too against the learning search's winner.
    #[serde(default)]
    pub rule_choice_bonus: f32,
    /// Trust that follows evidence (our design after policy shaping's consistency estimate,
    /// Griffith et al. 2013; docs/results/imperfect-knowledge.md): every exploited decision of
    /// a rule node is a label, positive when its trial ends in success, negative otherwise;
    /// the node's trust is `C^Δ / (C^Δ + (1 − C)^Δ)` with `Δ` the prior plus the labels' sum.
    /// A rule node whose trust is below `rule_trust_threshold` loses its say: greedy
    /// exploitation and knowledge-based exploration no longer follow it, its choice bonus is
    /// scaled by its trust, and decision tracking treats it as a learned node.
    #[serde(default)]
    pub rule_trust: bool,
    /// The consistency `C` in (0.5, 1) of rule trust: how much one label moves it.
    #[serde(default = "default_rule_trust_consistency")]
    pub rule_trust_consistency: f32,
    /// The labels' sum a rule starts with (its author's confidence, in labels).
    #[serde(default = "default_rule_trust_prior")]
    pub rule_trust_prior: f32,
    /// The least trust for a rule node to have a say.
    #[serde(default = "default_rule_trust_threshold")]
    pub rule_trust_threshold: f32,
    /// A trial is a success, for rule trust, when it ends in an absorbing state with at least
    /// this reward (a time limit or a lower final reward is a failure).
    #[serde(default = "default_rule_trust_success_reward")]
    pub rule_trust_success_reward: f32,
    /// Decision tracking (our design; docs/results/imperfect-knowledge.md): at every
    /// transition that is not terminal, the node that chose the exploited action (when
    /// another node learned the target) moves its Q towards the TD target by this rate; `None`
    /// leaves it to `credit_deciding_node`. The value a node answers with in direct code
    /// access is the `max Q(s')` of the transitions into the states it decides in, but the
    /// targets of its own decisions go to the nodes that resonate with `(S, a)`: without it a
    /// node deciding in a loop that ends in a time limit keeps its value forever.
    #[serde(default)]
    pub decision_tracking_rate: Option<f32>,
    /// Whether decision tracking also moves rule nodes (false: learned nodes only, so a
    /// rule keeps the value its author gave it until a terminal credit or rule trust says
    /// otherwise).
    #[serde(default = "default_true")]
    pub decision_tracking_rules: bool,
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
            learning_rate: 0.5,
            discount: 0.9,
            initial_q: 0.5,
            algorithm: TdAlgorithm::QLearning,
            q_update: QUpdate::Bounded,
            terminal_update: TerminalUpdate::Td,
            q_readout: QReadout::First,
            perfect_mismatch: MismatchLearning::CommitNode,
            reward_learning: RewardLearning::FuzzyAnd,
            reward_in_learning_choice: true,
            credit_deciding_node: Credit::Never,
            selection: Selection::DirectCodeAccess,
            performance_vigilance_state: None,
            performance_vigilance_action: 0.0,
            performance_vigilance_reward: 0.0,
            performance_coverage: 0.0,
            epsilon_start: 0.5,
            epsilon_decay: 0.0005,
            epsilon_floor: 0.005,
            epsilon_decay_unit: DecayUnit::Trial,
            exploration: Exploration::Epsilon,
            exploration_choice: ExplorationChoice::Uniform,
            exploration_fail_q: default_exploration_fail_q(),
            exploration_favourable_q: None,
            exploration_state_vigilance: default_exploration_state_vigilance(),
            greedy_exploitation: false,
            greedy_exploitation_q: default_greedy_exploitation_q(),
            rule_match: RuleMatch::Input,
            rule_coverage: default_rule_coverage(),
            per_action_action_vigilance: 0.0,
            rule_learning_match: RuleMatch::Input,
            rule_state_learning_rate: None,
            rule_choice_bonus: 0.0,
            rule_trust: false,
            rule_trust_consistency: default_rule_trust_consistency(),
            rule_trust_prior: default_rule_trust_prior(),
            rule_trust_threshold: default_rule_trust_threshold(),
            rule_trust_success_reward: default_rule_trust_success_reward(),
            decision_tracking_rate: None,
            decision_tracking_rules: true,
        }
    }

    /// The Java-lineage combination described in docs/concepts/td-falcon.md §2.4.
    pub fn java_lineage() -> Self {
        let mut p = Self::paper();
        p.state.vigilance = 0.2;
        p.state.alpha = 0.1;
        p.action.alpha = 0.1;
        p.reward.alpha = 0.1;
        p.reward_in_learning_choice = false;
        p.perfect_mismatch = MismatchLearning::OverwriteNode;
        p.selection = Selection::PerActionEvaluation;
        p.terminal_update = TerminalUpdate::Direct;
        p.exploration = Exploration::EpsilonOverActions;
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
        p.terminal_update = TerminalUpdate::Direct;
        p.q_update = QUpdate::UnboundedClamped;
        p.reward.vigilance = 0.7;
        p.state.vigilance = 0.2;
        p.state.beta = 0.5;
        p.epsilon_decay_unit = DecayUnit::Step;
        p.performance_vigilance_reward = 0.5;
        p.performance_coverage = 0.9;
        p.credit_deciding_node = Credit::Terminal;
        p
    }

    /// The project's defaults with inserted knowledge put to use (docs/results/knowledge.md):
    /// knowledge-based exploration preferring untried and favourable (predicted Q ≥ 0.5)
    /// actions and avoiding those predicted to fail (Q < 0.2 at state vigilance 0.1), and
    /// greedy exploitation of rule nodes with Q ≥ 0.5.
    pub fn knowledge() -> Self {
        let mut p = Self::project_default();
        p.exploration_choice = ExplorationChoice::KnowledgeBased;
        p.exploration_favourable_q = Some(0.5);
        p.greedy_exploitation = true;
        p
    }

    /// The knowledge preset with trust that follows evidence: rule trust (prior 2 labels,
    /// consistency 0.8, threshold 0.5) and decision tracking at rate 0.05 for learned nodes
    /// and for rules whose trust fell below the threshold.
    pub fn trust() -> Self {
        let mut p = Self::knowledge();
        p.rule_trust = true;
        p.decision_tracking_rate = Some(0.05);
        p.decision_tracking_rules = false;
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

    /// These parameters with `overrides` merged in: objects key by key (the channels are
    /// nested objects), anything else replaced. A key these parameters do not have, or a
    /// value of the wrong type, is an error naming it; the result is not yet checked
    /// ([`TdFalconParams::check`]).
    pub fn with_overrides(&self, overrides: serde_json::Value) -> Result<Self, OverrideError> {
        with_overrides(self, overrides)
    }

    /// Check every parameter: each channel's (for any width) and the TD and exploration
    /// parameters.
    pub fn check(&self) -> Result<ValidTdFalconParams, AgentParamError> {
        self.art_params(1, 1)?;
        self.check_scalars()?;
        Ok(ValidTdFalconParams(self.clone()))
    }

    fn check_scalars(&self) -> Result<(), AgentParamError> {
        let unit = [
            ("learning_rate", self.learning_rate),
            ("discount", self.discount),
            ("initial_q", self.initial_q),
            (
                "performance_vigilance_action",
                self.performance_vigilance_action,
            ),
            (
                "performance_vigilance_reward",
                self.performance_vigilance_reward,
            ),
            ("epsilon_start", self.epsilon_start),
            ("epsilon_decay", self.epsilon_decay),
            ("epsilon_floor", self.epsilon_floor),
            ("performance_coverage", self.performance_coverage),
            ("exploration_fail_q", self.exploration_fail_q),
            (
                "exploration_state_vigilance",
                self.exploration_state_vigilance,
            ),
            ("greedy_exploitation_q", self.greedy_exploitation_q),
            ("rule_coverage", self.rule_coverage),
            ("rule_trust_threshold", self.rule_trust_threshold),
            ("rule_trust_success_reward", self.rule_trust_success_reward),
            (
                "per_action_action_vigilance",
                self.per_action_action_vigilance,
            ),
        ];
        for (name, value) in unit {
            if !(0.0..=1.0).contains(&value) {
                return Err(AgentParamError::OutOfRange { name, value });
            }
        }
        let optional = [
            (
                "performance_vigilance_state",
                self.performance_vigilance_state,
            ),
            ("exploration_favourable_q", self.exploration_favourable_q),
            ("rule_state_learning_rate", self.rule_state_learning_rate),
            ("decision_tracking_rate", self.decision_tracking_rate),
        ];
        for (name, value) in optional {
            if let Some(value) = value
                && !(0.0..=1.0).contains(&value)
            {
                return Err(AgentParamError::OutOfRange { name, value });
            }
        }
        if !(self.rule_choice_bonus.is_finite() && self.rule_choice_bonus >= 0.0) {
            return Err(AgentParamError::NotNonNegative {
                name: "rule_choice_bonus",
                value: self.rule_choice_bonus,
            });
        }
        if !(self.rule_trust_consistency > 0.5 && self.rule_trust_consistency < 1.0) {
            return Err(AgentParamError::Consistency(self.rule_trust_consistency));
        }
        if !self.rule_trust_prior.is_finite() {
            return Err(AgentParamError::NotFinite {
                name: "rule_trust_prior",
                value: self.rule_trust_prior,
            });
        }
        if self.epsilon_floor > self.epsilon_start {
            return Err(AgentParamError::EpsilonFloor {
                floor: self.epsilon_floor,
                start: self.epsilon_start,
            });
        }
        Ok(())
    }

    /// The performance vigilances `(state, action, reward)` used by direct code access.
    pub fn performance_vigilance(&self) -> [f32; 3] {
        [
            self.performance_vigilance_state
                .unwrap_or(self.state.vigilance),
            self.performance_vigilance_action,
            self.performance_vigilance_reward,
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
    /// The consistency of rule trust outside (0.5, 1).
    #[error("rule_trust_consistency = {0} must be above 0.5 and below 1")]
    Consistency(f32),
    /// The ε floor above the start.
    #[error("epsilon_floor = {floor} is above epsilon_start = {start}")]
    EpsilonFloor {
        /// The floor.
        floor: f32,
        /// The start.
        start: f32,
    },
}
