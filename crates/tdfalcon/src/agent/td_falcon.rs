//! The TD-FALCON agent: ε-greedy action selection over a fusion ART network, and TD learning
//! of Q values in its reward channel (docs/concepts/td-falcon.md §2).

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::params::{
    AgentParamError, Credit, DecayUnit, Exploration, MismatchLearning, QUpdate, RewardLearning,
    Selection, TdAlgorithm, TdFalconParams, TerminalUpdate, ValidTdFalconParams,
};
use crate::art::network::PrefixPass;
use crate::art::{
    ArtError, FusionArt, ParamError, PerfectMismatch, SearchOptions, arg_max, arg_max_of,
};
use crate::channels::one_hot;
pub use crate::channels::{ACTION, REWARD, STATE};
use crate::rules::RuleBase;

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
    /// node `credit_deciding_node` credits. `None` when the action was explored, taken with no
    /// node answering, or not chosen by this agent.
    pub decided_by: Option<usize>,
}

/// The evidence of rule trust (`agent::trust`), saved with the agent (old files load with
/// none).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrustState {
    /// Per node, the sum of its labels so far (without the prior).
    pub labels: Vec<f32>,
    /// The rule nodes that decided in the running trial, once per exploited decision.
    pub decisions: Vec<usize>,
    /// The reward of the running trial's absorbing transition, once it is learned.
    pub terminal_reward: Option<f32>,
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
#[serde(try_from = "TdFalconData")]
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

/// Everything a [`TdFalcon`] is, in its serialized form (read before it is checked: the
/// agent file loader checks it, `TryFrom<TdFalconData> for TdFalcon`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TdFalconData {
    params: ValidTdFalconParams,
    network: FusionArt,
    #[serde(deserialize_with = "super::file::deserialize_rng")]
    rng: Pcg64Mcg,
    epsilon: f32,
    trials: u64,
    /// How many exploiting selections each node decided.
    selections: Vec<u64>,
    /// The rules inserted so far and their nodes (for the refinement report).
    #[serde(default)]
    rule_base: RuleBase,
    /// Per node, the trials finished when it was created (its provenance, with the rule
    /// base); `None` for nodes of an agent saved before this was recorded.
    #[serde(default)]
    node_since: Vec<Option<u64>>,
    /// The evidence of rule trust (`rule_trust`).
    #[serde(default)]
    trust: TrustState,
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
        Ok(Self::from_data(TdFalconData {
            epsilon: params.epsilon_start,
            params,
            network: FusionArt::new(art),
            rng: Pcg64Mcg::seed_from_u64(seed),
            trials: 0,
            selections: Vec::new(),
            rule_base: RuleBase::default(),
            node_since: Vec::new(),
            trust: Default::default(),
        }))
    }

    /// The agent a [`TdFalconData`] describes, unchecked (see `TryFrom` in `file.rs`).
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
        }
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

    /// Draw a uniform index into `candidates` (not empty) from the agent's generator.
    pub(super) fn pick_uniform(&mut self, candidates: &[usize]) -> usize {
        let pick = self.state.rng.random_range(0..candidates.len());
        candidates[pick]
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
        // Which nodes are rules changes direct code access (`rule_match = constrained`).
        self.greedy_cache.valid = false;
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

    /// End a trial; ε decreases linearly, never below its floor, when it decays per trial.
    pub fn end_trial(&mut self) {
        if self.state.params.rule_trust {
            self.label_trial();
            self.greedy_cache.valid = false;
        }
        self.state.trials += 1;
        if self.state.params.epsilon_decay_unit == DecayUnit::Trial {
            self.decay_epsilon();
        }
    }

    /// End a learning step; ε decreases when it decays per step.
    pub fn end_step(&mut self) {
        if self.state.params.epsilon_decay_unit == DecayUnit::Step {
            self.decay_epsilon();
        }
    }

    /// Decrease ε by its decay, never below its floor.
    pub fn decay_epsilon(&mut self) {
        self.state.epsilon = (self.state.epsilon - self.state.params.epsilon_decay)
            .max(self.state.params.epsilon_floor);
    }

    /// The Q value stored in a node's reward weights (the agent's [`QReadout`](crate::channels::QReadout)).
    #[inline]
    pub fn node_q(&self, node: usize) -> Result<f32, AgentError> {
        let mut w = self.state.network.weights_iter(node, REWARD)?;
        match (w.next(), w.next()) {
            (Some(w1), Some(w2)) => Ok(self.state.params.q_readout.q(w1, w2)),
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

    /// `Q(s, a)`: the Q of the winner for `S` and one-hot `a`, reward left out, no vigilance
    /// test; the initial Q when the network is empty.
    pub fn q_value(&self, state: &[f32], action: usize) -> Result<f32, AgentError> {
        self.check_action(action)?;
        let built;
        let a = match self.inputs.one_hot(self.action_count(), action) {
            Some(a) => a,
            None => {
                built = one_hot(self.action_count(), action);
                &built[..]
            }
        };
        let vigilance = [0.0, self.state.params.per_action_action_vigilance, 0.0];
        let options = SearchOptions {
            vigilance: Some(&vigilance),
            ..SearchOptions::default()
        };
        match self
            .state
            .network
            .best_match(&[Some(state), Some(a), None], &options)?
        {
            Some(w) => self.node_q(w.node),
            None => Ok(self.state.params.initial_q),
        }
    }

    /// `Q(s, a)` of every action in one pass (per-action evaluation): entry `a` holds the
    /// deciding node and its Q, or `None` when no node answers (an empty network, or none
    /// covering the state under `performance_coverage`).
    pub fn q_values(&self, state: &[f32]) -> Result<Vec<Option<(usize, f32)>>, AgentError> {
        let mut out = Vec::new();
        self.fill_q_values(state, &mut out)?;
        Ok(out)
    }

    /// [`TdFalcon::q_values`] into `out` (its buffer reused).
    fn fill_q_values(
        &self,
        state: &[f32],
        out: &mut Vec<Option<(usize, f32)>>,
    ) -> Result<(), AgentError> {
        out.clear();
        self.with_q_values(state, |values| {
            for v in values {
                out.push(v?);
            }
            Ok(())
        })
    }

    /// Hand `read` the per-action values of [`TdFalcon::q_values`], computed as it reads them,
    /// without a buffer of their own.
    fn with_q_values<R>(
        &self,
        state: &[f32],
        read: impl FnOnce(
            &mut dyn Iterator<Item = Result<Option<(usize, f32)>, AgentError>>,
        ) -> Result<R, AgentError>,
    ) -> Result<R, AgentError> {
        let vigilance = [0.0, self.state.params.per_action_action_vigilance, 0.0];
        let coverage = [self.state.params.performance_coverage, 0.0, 0.0];
        let options = SearchOptions {
            vigilance: Some(&vigilance),
            coverage: Some(&coverage),
            ..SearchOptions::default()
        };
        self.state.network.evaluate_one_hot_with(
            &[Some(state), None, None],
            ACTION,
            &options,
            |winners| {
                read(&mut winners.iter().map(|w| {
                    w.map(|w| self.node_q(w.node).map(|q| (w.node, q)))
                        .transpose()
                }))
            },
        )?
    }

    /// Direct code access: the winner for `S`, `A = (1,…,1)`, `R = (1, 0)` under the
    /// performance vigilances, or `None` when no node resonates. With
    /// [`Selection::DirectCodeAccess`] it is the best node meeting the fixed vigilances; with
    /// [`Selection::DirectCodeAccessMatchTracking`] the full resonance search of docs/concepts/fusion-art.md §1.6
    /// (match tracking on the state channel, ending at a perfect mismatch).
    pub fn direct_access(&self, state: &[f32]) -> Result<Option<usize>, AgentError> {
        self.state.network.check_channel(STATE, state)?;
        self.direct_access_of(state)
    }

    /// [`TdFalcon::direct_access`] of a state already checked: the agent's own inputs (`A`,
    /// `R`) and options are valid by construction, so nothing is checked twice.
    fn direct_access_of(&self, state: &[f32]) -> Result<Option<usize>, AgentError> {
        let ones = &self.inputs.ones[..];
        let reward = [1.0, 0.0];
        let vigilance = self.state.params.performance_vigilance();
        let coverage = [self.state.params.performance_coverage, 0.0, 0.0];
        let options = SearchOptions {
            vigilance: Some(&vigilance),
            coverage: Some(&coverage),
            ..SearchOptions::default()
        };
        let input = [Some(state), Some(ones), Some(&reward[..])];
        let winner = match self.state.params.selection {
            Selection::DirectCodeAccessMatchTracking => {
                self.state.network.search_with(&input, &options, |_| {})?.0
            }
            _ => self.state.network.best_match_unchecked(&input, &options)?,
        };
        let winner = self.adapt_rule_match(state, winner)?;
        Ok(self.favour_rules(state, winner)?.map(|w| w.node))
    }

    /// The greedy action among the feasible ones, with its deciding node; `None` when no node
    /// answers. Never learns, never draws random numbers.
    pub fn greedy_action(
        &self,
        state: &[f32],
        mask: &[bool],
    ) -> Result<Option<GreedyAction>, AgentError> {
        self.check_mask(mask)?;
        match self.state.params.selection {
            Selection::DirectCodeAccess | Selection::DirectCodeAccessMatchTracking => {
                let node = self.direct_access(state)?;
                self.greedy_of_node(node, mask)
            }
            Selection::PerActionEvaluation => self.with_q_values(state, |values| {
                let mut best: Option<((usize, usize), f32)> = None;
                for (a, v) in values.enumerate() {
                    if let (true, Some((node, q))) = (mask[a], v?)
                        && best.is_none_or(|(_, b)| q > b)
                    {
                        best = Some(((a, node), q));
                    }
                }
                Ok(best.map(|((action, node), _)| GreedyAction { action, node }))
            }),
        }
    }

    /// [`TdFalcon::greedy_action`], keeping the selection query's result for `max Q` of the
    /// same state ([`GreedyCache`]).
    fn greedy_action_cached(
        &mut self,
        state: &[f32],
        mask: &[bool],
    ) -> Result<Option<GreedyAction>, AgentError> {
        let mut cache = std::mem::take(&mut self.greedy_cache);
        cache.valid = false;
        let greedy = match self.state.params.selection {
            Selection::DirectCodeAccess | Selection::DirectCodeAccessMatchTracking => {
                cache.direct = self.direct_access_of(state)?;
                self.greedy_of_node(cache.direct, mask)?
            }
            Selection::PerActionEvaluation => {
                self.fill_q_values(state, &mut cache.values)?;
                Self::greedy_of_values(&cache.values, mask)
            }
        };
        cache.state.clear();
        cache.state.extend_from_slice(state);
        cache.valid = true;
        self.greedy_cache = cache;
        Ok(greedy)
    }

    /// Direct code access's action: the read-out `x ∧ w` with `x = (1,…,1)` is `w` itself, so
    /// the arg-max of the node's action weights among feasible actions, ties to the lowest.
    fn greedy_of_node(
        &self,
        node: Option<usize>,
        mask: &[bool],
    ) -> Result<Option<GreedyAction>, AgentError> {
        let Some(node) = node else {
            return Ok(None);
        };
        // The mask has one entry per action (checked), so it pairs with the weights.
        let weights = self.state.network.weights_iter(node, ACTION)?;
        let feasible = weights
            .zip(mask)
            .enumerate()
            .filter(|(_, (_, m))| **m)
            .map(|(a, (w, _))| (a, w));
        Ok(arg_max(feasible).map(|(action, _)| GreedyAction { action, node }))
    }

    /// Per-action evaluation's action: the feasible action of largest Q among those a node
    /// answers (ties to the lowest).
    fn greedy_of_values(values: &[Option<(usize, f32)>], mask: &[bool]) -> Option<GreedyAction> {
        let answered = (0..mask.len())
            .filter(|&a| mask[a])
            .filter_map(|a| values[a].map(|(node, q)| ((a, node), q)));
        arg_max(answered).map(|((action, node), _)| GreedyAction { action, node })
    }

    /// `max_a' Q(s', a')` as the selection variant computes it; the initial Q when no node
    /// answers.
    pub fn max_q(&self, state: &[f32], mask: &[bool]) -> Result<f32, AgentError> {
        self.check_mask(mask)?;
        let cached = self.greedy_cache.holds(state);
        match self.state.params.selection {
            Selection::DirectCodeAccess | Selection::DirectCodeAccessMatchTracking => {
                let node = if cached {
                    self.greedy_cache.direct
                } else {
                    self.direct_access(state)?
                };
                match node {
                    Some(node) => self.node_q(node),
                    None => Ok(self.state.params.initial_q),
                }
            }
            Selection::PerActionEvaluation => {
                let initial = self.state.params.initial_q;
                let value = |v: Option<(usize, f32)>| v.map_or(initial, |(_, q)| q);
                if cached {
                    Ok(self
                        .greedy_cache
                        .values
                        .iter()
                        .zip(mask)
                        .filter(|(_, m)| **m)
                        .map(|(v, _)| value(*v))
                        .fold(f32::NEG_INFINITY, f32::max))
                } else {
                    self.with_q_values(state, |values| {
                        let mut max = f32::NEG_INFINITY;
                        for (v, &m) in values.zip(mask) {
                            let v = v?;
                            if m {
                                max = max.max(value(v));
                            }
                        }
                        Ok(max)
                    })
                }
            }
        }
    }

    pub(super) fn random_feasible(&mut self, mask: &[bool]) -> usize {
        let count = mask.iter().filter(|&&m| m).count();
        let pick = self.state.rng.random_range(0..count);
        mask.iter()
            .enumerate()
            .filter(|(_, m)| **m)
            .nth(pick)
            .map_or(0, |(a, _)| a)
    }

    /// ε-greedy action selection among the feasible actions. Draws from the agent's random
    /// generator and counts the deciding node's selection (for the refinement report).
    pub fn act(&mut self, state: &[f32], mask: &[bool]) -> Result<Decision, AgentError> {
        self.check_mask(mask)?;
        self.state.network.check_channel(STATE, state)?;
        // With greedy exploitation the greedy query comes before the ε draw (a rule node may
        // override it); its result is then reused, not asked again, after the draw.
        let mut asked = None;
        if self.state.params.greedy_exploitation {
            let greedy = self.greedy_action_cached(state, mask)?;
            if let (true, Some(g)) = (self.follows_rule(greedy)?, greedy) {
                return Ok(self.exploited(g));
            }
            asked = Some(greedy);
        }
        let explore_probability = match self.state.params.exploration {
            Exploration::Epsilon => self.state.epsilon,
            Exploration::EpsilonOverActions => {
                self.state.epsilon * (1.0 - 1.0 / self.action_count() as f32)
            }
        };
        let u: f32 = self.state.rng.random();
        if u < explore_probability {
            let action = self.explore_action(state, mask)?;
            return Ok(Decision {
                action,
                choice: Choice::Explored,
            });
        }
        let greedy = match asked {
            Some(greedy) => greedy,
            None => self.greedy_action_cached(state, mask)?,
        };
        match greedy {
            Some(greedy) => Ok(self.exploited(greedy)),
            None => Ok(Decision {
                action: self.explore_action(state, mask)?,
                choice: Choice::NoNode,
            }),
        }
    }

    /// The exploited decision of `greedy`, its selection counted.
    fn exploited(&mut self, GreedyAction { action, node }: GreedyAction) -> Decision {
        if self.state.selections.len() <= node {
            self.state.selections.resize(node + 1, 0);
        }
        self.state.selections[node] += 1;
        self.note_decision(node);
        Decision {
            action,
            choice: Choice::Exploited { node },
        }
    }

    /// The greedy decision for evaluation: draws no random number, counts no selection and
    /// learns nothing, so evaluating an agent never changes what it does afterwards. When no
    /// node answers for the state, the action is the **lowest-indexed feasible action**
    /// (with [`Choice::NoNode`]), a fixed rule so that an evaluation is a function of the
    /// network alone.
    pub fn act_greedy(&self, state: &[f32], mask: &[bool]) -> Result<Decision, AgentError> {
        self.check_mask(mask)?;
        self.state.network.check_channel(STATE, state)?;
        Ok(match self.greedy_action(state, mask)? {
            Some(GreedyAction { action, node }) => Decision {
                action,
                choice: Choice::Exploited { node },
            },
            None => Decision {
                action: mask.iter().position(|&m| m).unwrap_or(0),
                choice: Choice::NoNode,
            },
        })
    }

    /// The TD target `Q_new` for a transition (docs/concepts/td-falcon.md §2.3 and the options of 2.4).
    pub fn td_target(&self, t: &Transition<'_>) -> Result<TdTarget, AgentError> {
        self.check_transition(t)?;
        let q = self.q_value(t.state, t.action)?;
        self.td_target_from(t, q)
    }

    fn check_transition(&self, t: &Transition<'_>) -> Result<(), AgentError> {
        self.check_transition_but_next(t)?;
        self.state.network.check_channel(STATE, t.next_state)?;
        Ok(())
    }

    /// [`TdFalcon::check_transition`] but for the values of the next state (its width is
    /// checked).
    fn check_transition_but_next(&self, t: &Transition<'_>) -> Result<(), AgentError> {
        self.check_action(t.action)?;
        if !(0.0..=1.0).contains(&t.reward) {
            return Err(AgentError::Reward(t.reward));
        }
        self.state.network.check_channel(STATE, t.state)?;
        if t.next_state.len() != self.state_width() {
            return Err(ArtError::Width {
                channel: STATE,
                expected: self.state_width(),
                got: t.next_state.len(),
            }
            .into());
        }
        Ok(())
    }

    /// The TD target of a checked transition whose `Q(s, a)` is `q`.
    fn td_target_from(&self, t: &Transition<'_>, q: f32) -> Result<TdTarget, AgentError> {
        if t.terminated && self.state.params.terminal_update == TerminalUpdate::Direct {
            return Ok(TdTarget {
                q_old: q,
                q_new: t.reward,
                td_error: t.reward - q,
            });
        }
        let next = if t.terminated {
            0.0
        } else {
            match self.state.params.algorithm {
                TdAlgorithm::QLearning => self.max_q(t.next_state, t.next_mask)?,
                // After a time limit no next action is taken: bootstrap from the greedy value.
                TdAlgorithm::Sarsa => match t.next_action {
                    Some(a) => self.q_value(t.next_state, a)?,
                    None => self.max_q(t.next_state, t.next_mask)?,
                },
            }
        };
        let td = t.reward + self.state.params.discount * next - q;
        let alpha = self.state.params.learning_rate;
        let q_new = match self.state.params.q_update {
            QUpdate::Bounded => q + alpha * td * (1.0 - q),
            QUpdate::BoundedBothWays if td >= 0.0 => q + alpha * td * (1.0 - q),
            QUpdate::BoundedBothWays => q + alpha * td * q,
            QUpdate::UnboundedClamped => q + alpha * td,
        };
        Ok(TdTarget {
            q_old: q,
            q_new: q_new.clamp(0.0, 1.0),
            td_error: td,
        })
    }

    /// Learn one transition: compute the TD target and present `(S, a, (Q_new, 1 − Q_new))`;
    /// then, with `credit_deciding_node`, credit [`Transition::decided_by`].
    ///
    /// `Q(s, a)` and the learning search present the same `(S, a)`, so one pass over the
    /// nodes serves both: its choice values give `Q(s, a)` (their arg-max) and, with the
    /// reward term added once the target is known, the search's candidates.
    pub fn learn(&mut self, t: &Transition<'_>) -> Result<LearnReport, AgentError> {
        self.check_transition(t)?;
        self.learn_checked(t)
    }

    /// [`TdFalcon::learn`] of a transition whose next state [`TdFalcon::act`] has just
    /// checked (the loop's step acts in `s'` before it learns the transition into it), so its
    /// values are not checked twice.
    pub(super) fn learn_after_act(
        &mut self,
        t: &Transition<'_>,
    ) -> Result<LearnReport, AgentError> {
        self.check_transition_but_next(t)?;
        self.learn_checked(t)
    }

    /// [`TdFalcon::learn`] of a checked transition.
    fn learn_checked(&mut self, t: &Transition<'_>) -> Result<LearnReport, AgentError> {
        let mut a = std::mem::take(&mut self.one_hot);
        a.clear();
        a.resize(self.action_count(), 0.0);
        a[t.action] = 1.0;
        let mut pass = std::mem::take(&mut self.sa_pass);
        let result = self.learn_sharing(t, &a, &mut pass);
        // Room for the network's size now (it grows only when this step committed a node),
        // so the next step's pass allocates nothing.
        pass.reserve(self.node_count());
        self.one_hot = a;
        self.sa_pass = pass;
        result
    }

    fn learn_sharing(
        &mut self,
        t: &Transition<'_>,
        a: &[f32],
        pass: &mut PrefixPass,
    ) -> Result<LearnReport, AgentError> {
        // The transition was checked (`learn`); the one-hot `a` is valid by construction.
        self.state
            .network
            .prefix_pass_unchecked(&[Some(t.state), Some(a), None], pass)?;
        // Q(s, a): with no vigilance the winner for (S, a) is the first arg-max of T_j; an
        // action vigilance (`per_action_action_vigilance`) can pass over it, so then the
        // plain query.
        let q_old = if self.state.params.per_action_action_vigilance > 0.0 {
            self.q_value(t.state, t.action)?
        } else {
            match arg_max_of(pass.choices()) {
                Some((node, _)) => self.node_q(node)?,
                None => self.state.params.initial_q,
            }
        };
        let target = self.td_target_from(t, q_old)?;
        if t.terminated {
            self.note_terminal(t.reward);
        }
        let r = [target.q_new, 1.0 - target.q_new];
        let learned = self.present(t.state, a, &r, Some(pass))?;
        self.note_new_nodes();
        self.credit_decision(t, target.q_new, learned.node)?;
        self.track_decision(t, target.q_new, learned.node)?;
        self.greedy_cache.valid = false;
        Ok(LearnReport {
            q_old: target.q_old,
            q_new: target.q_new,
            td_error: target.td_error,
            node: learned.node,
            committed: learned.committed,
            perfect_mismatch: learned.perfect_mismatch,
        })
    }

    /// With `credit_deciding_node`, the node that chose the transition's action
    /// ([`Transition::decided_by`]) also learns the new target when another node learned it:
    /// the node that claimed a value for the action is the one corrected by the outcome. Its
    /// reward weights become the point `(q, 1 − q)`, `q` the new target (under fuzzy-AND
    /// reward learning, the smaller of it and the node's value).
    fn credit_decision(
        &mut self,
        t: &Transition<'_>,
        q_new: f32,
        learner: usize,
    ) -> Result<(), AgentError> {
        let credit = match self.state.params.credit_deciding_node {
            Credit::Never => false,
            Credit::Terminal => t.terminated,
            Credit::Always => true,
        };
        if let (true, Some(node)) = (credit, t.decided_by)
            && node != learner
            && node < self.state.network.node_count()
        {
            // Keep the template a point (w₁ + w₂ = 1): a fuzzy AND with R would widen the
            // reward box and the node would stop matching any reward. Under fuzzy-AND reward
            // learning a node's value only falls, so the credit only lowers it.
            let q = match self.state.params.reward_learning {
                RewardLearning::FuzzyAnd => self.node_q(node)?.min(q_new),
                RewardLearning::Overwrite => q_new,
            };
            self.state.network.overwrite(node, REWARD, &[q, 1.0 - q])?;
        }
        Ok(())
    }

    /// Present `(S, one-hot a, (q, 1 − q))` for learning, with the variation points of
    /// docs/concepts/td-falcon.md §2.4 (reward in the choice, reward learning, perfect-mismatch handling).
    pub fn learn_value(
        &mut self,
        state: &[f32],
        action: usize,
        q: f32,
    ) -> Result<Learned, AgentError> {
        self.check_action(action)?;
        self.greedy_cache.valid = false;
        let mut a = std::mem::take(&mut self.one_hot);
        a.clear();
        a.resize(self.action_count(), 0.0);
        a[action] = 1.0;
        let r = [q, 1.0 - q];
        // `present` takes its input as checked.
        let result = match self
            .state
            .network
            .check_input(&[Some(state), Some(&a), Some(&r)])
        {
            Ok(()) => self.present(state, &a, &r, None),
            Err(e) => Err(e.into()),
        };
        self.one_hot = a;
        self.note_new_nodes();
        result
    }

    /// The learning presentation of an input whose values are checked; `sa_pass`, when
    /// given, is the pass over `(S, a)` alone (the one that gave `Q(s, a)`), which the search
    /// completes with the reward term instead of another pass.
    fn present(
        &mut self,
        state: &[f32],
        a: &[f32],
        r: &[f32; 2],
        sa_pass: Option<&mut PrefixPass>,
    ) -> Result<Learned, AgentError> {
        let input = [Some(state), Some(a), Some(&r[..])];
        let in_choice = [true, true, self.state.params.reward_in_learning_choice];
        let options = SearchOptions {
            in_choice: Some(&in_choice),
            ..SearchOptions::default()
        };
        let network = &self.state.network;
        let (resonance, perfect_mismatch) = match sa_pass {
            Some(pass) => {
                network.search_after_pass_unchecked(&input, &options, REWARD, pass, |_| {})?
            }
            None => network.search_with(&input, &options, |_| {})?,
        };
        let resonance = self.refine_rule(&input, &in_choice, resonance)?;
        let learned = |node, committed, perfect_mismatch| Learned {
            node,
            committed,
            perfect_mismatch,
        };
        if let Some(w) = resonance {
            let rate = self.state_rate_of(w.node);
            match self.state.params.reward_learning {
                RewardLearning::FuzzyAnd => self
                    .state
                    .network
                    .learn_at_rate_unchecked(w.node, &input, rate)?,
                RewardLearning::Overwrite => {
                    self.state.network.learn_at_rate_unchecked(
                        w.node,
                        &[Some(state), Some(a), None],
                        rate,
                    )?;
                    self.state.network.overwrite(w.node, REWARD, r)?;
                }
            }
            return Ok(learned(w.node, false, perfect_mismatch));
        }
        match (self.state.params.perfect_mismatch, perfect_mismatch) {
            // The reward channel alone failed (the state matches perfectly, the action too).
            (MismatchLearning::OverwriteReward, Some(pm)) if pm.failed.only() == Some(REWARD) => {
                self.state.network.overwrite(pm.node, REWARD, r)?;
                Ok(learned(pm.node, false, perfect_mismatch))
            }
            (MismatchLearning::OverwriteNode, Some(pm)) => {
                self.state.network.overwrite(pm.node, STATE, state)?;
                self.state.network.overwrite(pm.node, ACTION, a)?;
                self.state.network.overwrite(pm.node, REWARD, r)?;
                Ok(learned(pm.node, false, perfect_mismatch))
            }
            _ => {
                let node = self.state.network.commit(&input)?;
                // Room for the new node's selection count, so that `act` never allocates.
                let nodes = self.state.network.node_count();
                let selections = &mut self.state.selections;
                selections.reserve(nodes.saturating_sub(selections.len()));
                Ok(learned(node, true, perfect_mismatch))
            }
        }
    }
}
