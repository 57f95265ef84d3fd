//! The variation points of docs/concepts/td-falcon.md §2.4: each a named option, its literal
//! reading first.

use serde::{Deserialize, Serialize};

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

/// How per-action evaluation's exploiting choice treats the actions no node answers for (a
/// variation point of ours; docs/results/gymnasium-settings.md).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum UntriedActions {
    /// Left out: the best of the actions some node answers for, ties to the lowest (and no
    /// node answering is [`crate::agent::Choice::NoNode`]).
    #[default]
    Skipped,
    /// Counted at `td.initial_q`, as a Q table initialised to it, with ties among the best
    /// broken uniformly at random in `act` (to the lowest in `act_greedy`, which draws
    /// nothing). Without it a state where one action has been tried repeats that action
    /// whatever the others might be worth.
    InitialQ,
}

/// The learning rate of a TD update (a variation point of ours;
/// docs/results/gymnasium-settings.md).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LearningRateSchedule {
    /// `td.learning_rate` for every update (the paper).
    #[default]
    Constant,
    /// Per node: `max(td.learning_rate, 1 / n)`, `n` counting this update among the updates
    /// of the node whose Q it reads (an inserted rule's Q counts as one). A node's first
    /// targets are averaged, so one unlucky outcome of a stochastic task does not set its
    /// value, and `td.learning_rate` is the floor the rate falls to (the rate of a
    /// non-stationary target). A Q-learning table's visit-count rate.
    Visits,
    /// Per node: `max(td.learning_rate, 1 / n)`, `n` one more than the sign changes of the
    /// node's TD error so far (and one more for an inserted rule): Kesten's rule (1958). The
    /// rate stays at 1 while a node's errors keep their sign (a value still travelling to its
    /// target, as on a deterministic task) and falls only where they alternate (noise
    /// around it, as on a stochastic task).
    SignChanges,
}

/// Where eligibility traces are cut (`td.trace_cut`; docs/concepts/td-falcon.md §2.3).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TraceCut {
    /// Never within an episode: a TD error reaches back along the whole path, exploratory
    /// steps included (naive Q(λ)).
    #[default]
    Never,
    /// At every action that was not an exploited decision of the agent
    /// ([`Transition::decided_by`](crate::agent::Transition::decided_by) `None`): the
    /// earlier nodes' traces are dropped before the step's TD error moves them, so a random
    /// step's outcome is not credited to the greedy path that led to it (Watkins's Q(λ),
    /// Watkins 1989; Sutton & Barto 2018, §12.10).
    Watkins,
}

/// What a rule's trust labels are (`trust.evidence`; our design,
/// docs/results/imperfect-knowledge.md).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrustEvidence {
    /// Each exploited decision of a rule node is labelled once its trial ends: positive when
    /// the trial ends in success (`trust.success_reward`), negative otherwise. Needs a task
    /// whose trials end in a success or a failure.
    #[default]
    Outcome,
    /// Each exploited decision of a rule node is labelled at its own transition: **refuted**
    /// when the TD target `r + γ·max Q(s')` falls more than `trust.refutation_margin` below
    /// the rule node's Q (the value it claimed), confirmed otherwise. A confirmed decision
    /// adds `trust.refutation_rate` to the rule's evidence and a refuted one subtracts `1 −`
    /// that rate, so a rule's trust rises while fewer than that fraction of its decisions are
    /// refuted and falls otherwise. For tasks without a success signal (a balance kept until
    /// a time limit, a failure that ends an episode).
    TdError,
    /// As `TdError`, but a decision is refuted when its TD target falls more than
    /// `trust.refutation_margin` below the best Q of another action in the state (as
    /// per-action evaluation reads it; rule nodes' values left out), and it labels nothing
    /// while no other action has a value there. A state past saving then refutes no rule,
    /// since every action in it fails.
    Alternatives,
}
