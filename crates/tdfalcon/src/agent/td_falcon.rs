//! The TD-FALCON agent: ε-greedy action selection over a fusion ART network, and TD learning
//! of Q values in its reward channel (docs/concepts/td-falcon.md §2).

use std::sync::OnceLock;

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::params::{AgentParamError, DecayUnit, TdFalconParams, ValidTdFalconParams};
use crate::art::network::{NetworkData, PrefixPass};
use crate::art::{ArtError, FusionArt, FusionArtParams, ParamError, PerfectMismatch};
pub use crate::channels::{ACTION, REWARD, STATE};
use crate::rules::RuleBase;

mod learn;
mod learning_state;
mod select;
mod split;

pub use learning_state::LearningState;
pub(crate) use learning_state::LearningStateV7;

/// Errors of the agent.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum AgentError {
    /// A channel parameter out of range.
    #[error("invalid network parameters: {0}")]
    Params(#[from] ParamError),
    /// A TD or exploration parameter out of range.
    #[error("invalid agent parameters: {0}")]
    AgentParams(#[from] AgentParamError),
    /// A bad state, or another network error.
    #[error(transparent)]
    Art(#[from] ArtError),
    /// An action index past the last action.
    #[error("action {action} is out of range: the agent has {count} actions")]
    Action {
        /// The action.
        action: usize,
        /// Number of actions.
        count: usize,
    },
    /// A feasibility mask of the wrong length.
    #[error("action mask has {got} entries, the agent has {expected} actions")]
    MaskLength {
        /// Number of actions.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// Every action masked out.
    #[error("no action is feasible")]
    NoFeasibleAction,
    /// A reward that is NaN or outside [0, 1].
    #[error("reward {0} is not in [0, 1]")]
    Reward(f32),
    /// The environment refused a step.
    #[error("environment: {0}")]
    Env(#[from] crate::env::EnvError),
}

/// How an action was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Choice {
    /// Uniformly at random (exploration).
    Explored,
    /// From the network; `node` is the node that gave the action.
    Exploited {
        /// The deciding node.
        node: usize,
    },
    /// Exploitation found no node answering for the state: [`TdFalcon::act`] then takes a
    /// random feasible action, [`TdFalcon::act_greedy`] the lowest feasible one.
    NoNode,
}

/// An action and how it was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decision {
    /// The action index.
    pub action: usize,
    /// How it was chosen.
    pub choice: Choice,
}

impl Decision {
    /// The node whose exploited decision chose the action (for [`Transition::decided_by`]).
    pub fn deciding_node(&self) -> Option<usize> {
        match self.choice {
            Choice::Exploited { node } => Some(node),
            Choice::Explored | Choice::NoNode => None,
        }
    }
}

/// The greedy action and the node that gave it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GreedyAction {
    /// The action index.
    pub action: usize,
    /// The deciding node.
    pub node: usize,
}

/// One transition to learn from.
#[derive(Debug, Clone, Copy)]
pub struct Transition<'a> {
    /// The state the action was taken in.
    pub state: &'a [f32],
    /// The action taken.
    pub action: usize,
    /// The reward received, in [0, 1].
    pub reward: f32,
    /// The next state.
    pub next_state: &'a [f32],
    /// Feasible actions in the next state.
    pub next_mask: &'a [bool],
    /// Whether the next state is terminal (absorbing).
    pub terminated: bool,
    /// The action taken next (SARSA); `None` for Q-learning, or after a time limit (SARSA then
    /// bootstraps from the greedy value).
    pub next_action: Option<usize>,
    /// The node whose exploited decision chose `action` ([`Decision::deciding_node`]): the
    /// node `learning.credit_deciding_node` credits. `None` when the action was explored, taken with no
    /// node answering, or not chosen by this agent.
    pub decided_by: Option<usize>,
}

/// The evidence of rule trust (`agent::trust`), saved with the agent (old files load with
/// none).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
pub struct TrustState {
    /// Per node, the sum of its labels so far (without the prior).
    pub labels: Vec<f32>,
    /// The rule nodes that decided in the running trial, once per exploited decision, as
    /// read from a file; the agent counts its own decisions per node (a list would grow with
    /// the trial), and saves both as this list.
    pub decisions: Vec<usize>,
    /// Per node, its exploited decisions in the running trial since the agent was made or
    /// loaded.
    #[serde(skip)]
    pub(crate) decision_counts: Vec<u32>,
    /// The reward of the running trial's absorbing transition, once it is learned.
    pub terminal_reward: Option<f32>,
}

/// [`TrustState`] as saved: the decisions one entry per decision.
#[derive(Serialize)]
#[serde(rename = "TrustState")]
struct SavedTrustState<'a> {
    labels: &'a [f32],
    decisions: Vec<usize>,
    terminal_reward: Option<f32>,
}

impl Serialize for TrustState {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let counted = self
            .decision_counts
            .iter()
            .enumerate()
            .flat_map(|(node, &count)| std::iter::repeat_n(node, count as usize));
        SavedTrustState {
            labels: &self.labels,
            decisions: self.decisions.iter().copied().chain(counted).collect(),
            terminal_reward: self.terminal_reward,
        }
        .serialize(serializer)
    }
}

/// The TD target of a transition (docs/concepts/td-falcon.md §2.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TdTarget {
    /// `Q(s, a)` before the update.
    pub q_old: f32,
    /// The target learned, `Q_new`, in [0, 1].
    pub q_new: f32,
    /// The TD error `r + γ·Q(s') − Q(s, a)` (`r − Q(s, a)` at a direct terminal update).
    pub td_error: f32,
}

/// What a learning presentation of `(S, a, (q, 1 − q))` did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Learned {
    /// The node that learned.
    pub node: usize,
    /// Whether a new node was committed.
    pub committed: bool,
    /// A perfect mismatch met on the way.
    pub perfect_mismatch: Option<PerfectMismatch>,
}

/// What a learning step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearnReport {
    /// `Q(s, a)` before the update.
    pub q_old: f32,
    /// The TD target learned, `Q_new`.
    pub q_new: f32,
    /// The TD error behind it.
    pub td_error: f32,
    /// The node that learned.
    pub node: usize,
    /// Whether a new node was committed.
    pub committed: bool,
    /// A perfect mismatch met on the way.
    pub perfect_mismatch: Option<PerfectMismatch>,
}

/// A TD-FALCON agent. It owns its random generator (PCG-64 MCG, seeded), so the same seed
/// and the same transitions give the same network. It (de)serializes as its
/// [`TdFalconData`]; deserializing checks that the agent holds together (as loading an agent
/// file does).
#[derive(Debug, Clone, Deserialize)]
#[serde(try_from = "RawAgentData")]
pub struct TdFalcon {
    state: TdFalconData,
    /// The one-hot action vector of the last learning step, kept to avoid reallocating it.
    one_hot: Vec<f32>,
    /// Inputs every query of a step uses, built once: `A = (1,…,1)` of direct code access and
    /// the one-hot action vectors (row `a` of an identity, for up to [`ONE_HOT_ROWS`] actions).
    inputs: FixedInputs,
    /// What [`TdFalcon::act`] last found for a state, for `max Q(s')` of the same state.
    greedy_cache: GreedyCache,
    /// The `(S, a)` pass of the last learning step, kept to avoid reallocating.
    sa_pass: PrefixPass,
    /// Nodes whose creation trial has been settled (recorded, or unknown because they came
    /// with a file saved before provenance was recorded); later nodes are recorded when noted.
    noted_nodes: usize,
    /// The rule base's nodes in force, sorted and once each: worked out on first use after
    /// the rule base changes, so that the knowledge mechanisms walk the rule nodes in order
    /// without building the list every step.
    rule_nodes: OnceLock<Vec<usize>>,
    /// Knowledge-based exploration's predicted Q per action, kept to avoid reallocating.
    predicted: Vec<Option<f32>>,
}

/// Up to this many actions, the one-hot vectors are kept (so `Q(s, a)` allocates nothing).
const ONE_HOT_ROWS: usize = 64;

#[derive(Debug, Clone, Default)]
struct FixedInputs {
    ones: Vec<f32>,
    identity: Vec<f32>,
}

impl FixedInputs {
    fn new(actions: usize) -> Self {
        let identity = if actions <= ONE_HOT_ROWS {
            (0..actions * actions)
                .map(|i| if i / actions == i % actions { 1.0 } else { 0.0 })
                .collect()
        } else {
            Vec::new()
        };
        Self {
            ones: vec![1.0; actions],
            identity,
        }
    }

    /// The one-hot vector of `action` among `actions`, if kept.
    fn one_hot(&self, actions: usize, action: usize) -> Option<&[f32]> {
        self.identity.get(action * actions..(action + 1) * actions)
    }
}

/// A rule node's offer in per-action evaluation ([`TdFalcon::rule_offer`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RuleOffer {
    /// The rule's action and node.
    pub decision: GreedyAction,
    /// The node's Q.
    pub q: f32,
    /// Its Q raised by the rule choice bonus (scaled by its trust).
    pub score: f32,
}

/// The selection query's result for one state, under the network as it was: the loop chooses
/// the action in `s'` (with [`TdFalcon::act`]) before it learns the transition into `s'`, and
/// nothing changes the network in between, so `max Q(s')` reads the same query's result
/// instead of repeating it. Any change of the network clears it.
#[derive(Debug, Clone, Default)]
struct GreedyCache {
    valid: bool,
    state: Vec<f32>,
    /// Direct code access: the node that answered.
    direct: Option<usize>,
    /// Per-action evaluation: per action, the deciding node and its Q.
    values: Vec<Option<(usize, f32)>>,
    /// Per-action evaluation: the offer of a rule (`knowledge.rule_choice_bonus`).
    rule: Option<RuleOffer>,
}

impl GreedyCache {
    /// Whether it holds the result for `state` (compared bit for bit).
    fn holds(&self, state: &[f32]) -> bool {
        // Without stopping at the first difference, so the comparison runs in vectors.
        self.valid
            && self.state.len() == state.len()
            && self
                .state
                .iter()
                .zip(state)
                .fold(true, |same, (a, b)| same & (a.to_bits() == b.to_bits()))
    }
}

/// Everything a [`TdFalcon`] is, in its serialized form: one layout for writing and reading.
/// An agent holds it with its parts checked and live (`TdFalconData` with its default
/// types); a file is read into the same layout with plain parts (`RawAgentData`), which
/// `TryFrom<RawAgentData> for TdFalcon` then checks as a whole.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TdFalconData<P = ValidTdFalconParams, N = FusionArt, R = Pcg64Mcg, L = LearningState> {
    pub(crate) params: P,
    pub(crate) network: N,
    pub(crate) rng: R,
    pub(crate) epsilon: f32,
    pub(crate) trials: u64,
    /// How many exploiting selections each node decided.
    pub(crate) selections: Vec<u64>,
    /// The rules inserted so far and their nodes (for the refinement report).
    #[serde(default)]
    pub(crate) rule_base: RuleBase,
    /// Per node, the trials finished when it was created (its provenance, with the rule
    /// base); `None` for nodes of an agent saved before this was recorded.
    #[serde(default)]
    pub(crate) node_since: Vec<Option<u64>>,
    /// The evidence of rule trust (`trust.rule_trust`).
    #[serde(default)]
    pub(crate) trust: TrustState,
    /// The learning-rate counts and eligibility traces (`td.learning_rate_schedule`,
    /// `td.trace_decay`); `()` in the layout of a version-2 binary file, which has none.
    #[serde(default)]
    pub(crate) learning_state: L,
}

/// A saved agent as read, nothing checked yet: parameters in layout `P` (the sections, or
/// the flat layout of format version 2), the network's saved form, the random generator's
/// state, and the learning state in layout `L`.
pub(crate) type RawAgentData<P = TdFalconParams, L = LearningState> =
    TdFalconData<P, NetworkData<FusionArtParams>, RngState, L>;

/// The random generator's saved state (a PCG-64 MCG state, odd in a valid file).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RngState {
    pub(crate) state: u128,
}

impl<P, L> RawAgentData<P, L> {
    /// The same data with its parameters and learning state converted (an older layout into
    /// this one).
    pub(crate) fn convert<Q, M>(
        self,
        params: impl FnOnce(P) -> Q,
        learning_state: impl FnOnce(L) -> M,
    ) -> RawAgentData<Q, M> {
        TdFalconData {
            params: params(self.params),
            network: self.network,
            rng: self.rng,
            epsilon: self.epsilon,
            trials: self.trials,
            selections: self.selections,
            rule_base: self.rule_base,
            node_since: self.node_since,
            trust: self.trust,
            learning_state: learning_state(self.learning_state),
        }
    }
}

impl Serialize for TdFalcon {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.state.serialize(serializer)
    }
}

impl TdFalcon {
    /// A new agent with an empty network for states of `state_width` and `action_count`
    /// actions; the parameters are checked first.
    pub fn new(
        params: TdFalconParams,
        state_width: usize,
        action_count: usize,
        seed: u64,
    ) -> Result<Self, AgentError> {
        Self::with_params(params.check()?, state_width, action_count, seed)
    }

    /// [`TdFalcon::new`] with parameters already checked.
    pub fn with_params(
        params: ValidTdFalconParams,
        state_width: usize,
        action_count: usize,
        seed: u64,
    ) -> Result<Self, AgentError> {
        let art = params.art_params(state_width, action_count)?;
        params.check_state_width(state_width)?;
        Ok(Self::from_data(TdFalconData {
            epsilon: params.exploration.epsilon_start,
            params,
            network: FusionArt::new(art),
            rng: Pcg64Mcg::seed_from_u64(seed),
            trials: 0,
            selections: Vec::new(),
            rule_base: RuleBase::default(),
            node_since: Vec::new(),
            trust: Default::default(),
            learning_state: LearningState::default(),
        }))
    }

    /// The agent a [`TdFalconData`] of checked parts describes; the whole is checked by the
    /// caller (`TryFrom<RawAgentData>` in `file/check.rs`).
    pub(super) fn from_data(state: TdFalconData) -> Self {
        // Unchecked data may lack an action channel: the check that follows refuses it.
        let actions = state
            .network
            .params()
            .channels()
            .get(ACTION)
            .map_or(0, |c| c.width);
        Self {
            noted_nodes: state.network.node_count(),
            state,
            one_hot: Vec::new(),
            inputs: FixedInputs::new(actions),
            greedy_cache: GreedyCache::default(),
            sa_pass: PrefixPass::default(),
            rule_nodes: OnceLock::new(),
            predicted: Vec::new(),
        }
    }

    /// The rule base's nodes in force (not superseded), sorted, once each; nodes past the
    /// network's last are not left out here.
    pub(super) fn rule_nodes_in_force(&self) -> &[usize] {
        self.rule_nodes.get_or_init(|| {
            let mut nodes: Vec<usize> = self
                .state
                .rule_base
                .entries()
                .iter()
                .filter(|e| e.superseded_by.is_none())
                .map(|e| e.node)
                .collect();
            nodes.sort_unstable();
            nodes.dedup();
            nodes
        })
    }

    /// `A = (1,…,1)` of direct code access.
    pub(super) fn ones(&self) -> &[f32] {
        &self.inputs.ones
    }

    /// The buffer of knowledge-based exploration's predictions, to fill (give it back with
    /// [`TdFalcon::give_back_predicted`]).
    pub(super) fn take_predicted(&mut self) -> Vec<Option<f32>> {
        std::mem::take(&mut self.predicted)
    }

    /// Give back the buffer [`TdFalcon::take_predicted`] lent.
    pub(super) fn give_back_predicted(&mut self, predicted: Vec<Option<f32>>) {
        self.predicted = predicted;
    }

    /// The evidence of rule trust.
    pub(super) fn trust_state(&self) -> &TrustState {
        &self.state.trust
    }

    /// The evidence of rule trust, to change it.
    pub(super) fn trust_state_mut(&mut self) -> &mut TrustState {
        &mut self.state.trust
    }

    /// The trials finished when node `node` was created, if recorded.
    pub fn node_since(&self, node: usize) -> Option<u64> {
        self.state.node_since.get(node).copied().flatten()
    }

    /// The running episode's eligibility traces: `(node, trace)`, oldest first.
    pub fn traces(&self) -> &[(usize, f32)] {
        &self.state.learning_state.traces
    }

    /// The learning-rate counts and eligibility traces, for the file loader's check.
    pub(super) fn learning_state(&self) -> &LearningState {
        &self.state.learning_state
    }

    /// Lengths of the per-node records as held: (selection counts, creation trials), for the
    /// file loader's check that they fit the nodes.
    pub(super) fn record_lengths(&self) -> (usize, usize) {
        (self.state.selections.len(), self.state.node_since.len())
    }

    /// Record the creation trial of nodes committed since the last call.
    pub(super) fn note_new_nodes(&mut self) {
        let nodes = self.state.network.node_count();
        if nodes > self.noted_nodes {
            // Nodes present before (a file saved without provenance): creation trial unknown.
            if self.state.node_since.len() < self.noted_nodes {
                self.state.node_since.resize(self.noted_nodes, None);
            }
            self.state.node_since.resize(nodes, Some(self.state.trials));
            self.noted_nodes = nodes;
        }
    }

    /// Draw a uniform index below `count` (at least 1) from the agent's generator.
    pub(super) fn draw_index(&mut self, count: usize) -> usize {
        self.state.rng.random_range(0..count)
    }

    /// The parameters.
    pub fn params(&self) -> &TdFalconParams {
        &self.state.params
    }

    /// The network.
    pub fn network(&self) -> &FusionArt {
        &self.state.network
    }

    /// The network, to insert rules into it.
    pub fn network_mut(&mut self) -> &mut FusionArt {
        self.greedy_cache.valid = false;
        &mut self.state.network
    }

    /// The rules inserted so far ([`TdFalcon::insert_rules`]) and the nodes holding them.
    pub fn rule_base(&self) -> &RuleBase {
        &self.state.rule_base
    }

    /// The record of inserted rules, to change it (e.g. to clear it).
    pub fn rule_base_mut(&mut self) -> &mut RuleBase {
        // Which nodes are rules changes direct code access (`knowledge.rule_match = constrained`).
        self.greedy_cache.valid = false;
        self.rule_nodes = OnceLock::new();
        &mut self.state.rule_base
    }

    /// Width of the state channel.
    pub fn state_width(&self) -> usize {
        self.state.network.params().channels()[STATE].width
    }

    /// Number of actions.
    pub fn action_count(&self) -> usize {
        self.state.network.params().channels()[ACTION].width
    }

    /// Committed nodes.
    pub fn node_count(&self) -> usize {
        self.state.network.node_count()
    }

    /// The current exploration rate.
    pub fn epsilon(&self) -> f32 {
        self.state.epsilon
    }

    /// Set the exploration rate (clamped to [0, 1]).
    pub fn set_epsilon(&mut self, epsilon: f32) {
        self.state.epsilon = epsilon.clamp(0.0, 1.0);
    }

    /// Trials finished so far.
    pub fn trials(&self) -> u64 {
        self.state.trials
    }

    /// How many exploiting selections node `node` decided.
    pub fn selection_count(&self, node: usize) -> u64 {
        self.state.selections.get(node).copied().unwrap_or(0)
    }

    /// The count node `node`'s learning rate falls with (`td.learning_rate_schedule`): its
    /// TD updates so far (`visits`) or its TD error's sign changes so far (`sign-changes`);
    /// 0 under `constant`.
    pub fn rate_count(&self, node: usize) -> u64 {
        self.state.learning_state.rate_count(node)
    }

    /// End a trial; ε decreases linearly, never below its floor, when it decays per trial.
    pub fn end_trial(&mut self) {
        self.state.learning_state.traces.clear();
        if self.state.params.trust.rule_trust {
            self.label_trial();
            self.greedy_cache.valid = false;
        }
        self.state.trials += 1;
        if self.state.params.exploration.epsilon_decay_unit == DecayUnit::Trial {
            self.decay_epsilon();
        }
    }

    /// End a learning step; ε decreases when it decays per step.
    pub fn end_step(&mut self) {
        if self.state.params.exploration.epsilon_decay_unit == DecayUnit::Step {
            self.decay_epsilon();
        }
    }

    /// Decrease ε by its decay, never below its floor.
    pub fn decay_epsilon(&mut self) {
        self.state.epsilon = (self.state.epsilon - self.state.params.exploration.epsilon_decay)
            .max(self.state.params.exploration.epsilon_floor);
    }

    /// The Q value stored in a node's reward weights (the agent's [`QReadout`](crate::channels::QReadout)).
    #[inline]
    pub fn node_q(&self, node: usize) -> Result<f32, AgentError> {
        let mut w = self.state.network.weights_iter(node, REWARD)?;
        match (w.next(), w.next()) {
            (Some(w1), Some(w2)) => Ok(self.state.params.selection.q_readout.q(w1, w2)),
            _ => Err(ArtError::Width {
                channel: REWARD,
                expected: self.state.network.params().channels()[REWARD].width,
                got: 2,
            }
            .into()),
        }
    }

    fn check_mask(&self, mask: &[bool]) -> Result<(), AgentError> {
        if mask.len() != self.action_count() {
            return Err(AgentError::MaskLength {
                expected: self.action_count(),
                got: mask.len(),
            });
        }
        if !mask.iter().any(|&m| m) {
            return Err(AgentError::NoFeasibleAction);
        }
        Ok(())
    }

    fn check_action(&self, action: usize) -> Result<(), AgentError> {
        if action < self.action_count() {
            Ok(())
        } else {
            Err(AgentError::Action {
                action,
                count: self.action_count(),
            })
        }
    }
}
