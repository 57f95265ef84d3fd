//! The TD-FALCON agent: ε-greedy action selection over a fusion ART network, and TD learning
//! of Q values in its reward channel (SPEC section 2).

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::params::{
    AgentParamError, Credit, DecayUnit, Exploration, MismatchLearning, QReadout, QUpdate,
    RewardLearning, Selection, TdAlgorithm, TdFalconParams, TerminalUpdate,
};
use crate::art::{ArtError, FusionArt, ParamError, PerfectMismatch, SearchOptions};
use crate::rules::RuleBase;

/// Channel indices of a TD-FALCON network.
pub const STATE: usize = 0;
/// The action channel.
pub const ACTION: usize = 1;
/// The reward channel.
pub const REWARD: usize = 2;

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
    /// Exploitation found no node answering for the state, so the action is random.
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
}

/// What a learning step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearnReport {
    /// `Q(s, a)` before the update.
    pub q_old: f32,
    /// The TD target learned, `Q_new`.
    pub q_new: f32,
    /// The node that learned.
    pub node: usize,
    /// Whether a new node was committed.
    pub committed: bool,
    /// A perfect mismatch met on the way.
    pub perfect_mismatch: Option<PerfectMismatch>,
}

/// A TD-FALCON agent. It owns its random generator (PCG-64 MCG, seeded), so the same seed
/// and the same transitions give the same network.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TdFalcon {
    params: TdFalconParams,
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
    /// All-ones action vector and `(1, 0)` reward vector, kept to avoid rebuilding them.
    #[serde(skip)]
    scratch: Scratch,
}

#[derive(Debug, Clone, Default)]
struct Scratch {
    one_hot: Vec<f32>,
    /// The last two decisions, `(state, action, deciding node if exploited)`, until the
    /// transitions they started are learned: the nodes `credit_deciding_node` credits. Two,
    /// because an episode loop chooses the next action before it learns the last transition.
    decided: Vec<(Vec<f32>, usize, Option<usize>)>,
}

impl TdFalcon {
    /// A new agent with an empty network for states of `state_width` and `action_count`
    /// actions.
    pub fn new(
        params: TdFalconParams,
        state_width: usize,
        action_count: usize,
        seed: u64,
    ) -> Result<Self, AgentError> {
        params.check()?;
        let art = params.art_params(state_width, action_count)?;
        Ok(Self::with_network(params, FusionArt::new(art), seed))
    }

    fn with_network(params: TdFalconParams, network: FusionArt, seed: u64) -> Self {
        Self {
            epsilon: params.epsilon_start,
            params,
            network,
            rng: Pcg64Mcg::seed_from_u64(seed),
            trials: 0,
            selections: Vec::new(),
            rule_base: RuleBase::default(),
            scratch: Scratch::default(),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &TdFalconParams {
        &self.params
    }

    /// The network.
    pub fn network(&self) -> &FusionArt {
        &self.network
    }

    /// The network, to insert rules into it.
    pub fn network_mut(&mut self) -> &mut FusionArt {
        &mut self.network
    }

    /// The rules inserted so far ([`TdFalcon::insert_rules`]) and the nodes holding them.
    pub fn rule_base(&self) -> &RuleBase {
        &self.rule_base
    }

    /// The record of inserted rules, to change it (e.g. to clear it).
    pub fn rule_base_mut(&mut self) -> &mut RuleBase {
        &mut self.rule_base
    }

    /// Width of the state channel.
    pub fn state_width(&self) -> usize {
        self.network.params().channels()[STATE].width
    }

    /// Number of actions.
    pub fn action_count(&self) -> usize {
        self.network.params().channels()[ACTION].width
    }

    /// Committed nodes.
    pub fn node_count(&self) -> usize {
        self.network.node_count()
    }

    /// The current exploration rate.
    pub fn epsilon(&self) -> f32 {
        self.epsilon
    }

    /// Set the exploration rate (e.g. 0 for evaluation).
    pub fn set_epsilon(&mut self, epsilon: f32) {
        self.epsilon = epsilon.clamp(0.0, 1.0);
    }

    /// Trials finished so far.
    pub fn trials(&self) -> u64 {
        self.trials
    }

    /// How many exploiting selections node `node` decided.
    pub fn selection_count(&self, node: usize) -> u64 {
        self.selections.get(node).copied().unwrap_or(0)
    }

    /// End a trial; ε decreases linearly, never below its floor, when it decays per trial.
    pub fn end_trial(&mut self) {
        self.trials += 1;
        if self.params.epsilon_decay_unit == DecayUnit::Trial {
            self.decay_epsilon();
        }
    }

    /// End a learning step; ε decreases when it decays per step.
    pub fn end_step(&mut self) {
        if self.params.epsilon_decay_unit == DecayUnit::Step {
            self.decay_epsilon();
        }
    }

    /// Decrease ε by its decay, never below its floor.
    pub fn decay_epsilon(&mut self) {
        self.epsilon = (self.epsilon - self.params.epsilon_decay).max(self.params.epsilon_floor);
    }

    /// The Q value stored in a node's reward weights.
    pub fn node_q(&self, node: usize) -> Result<f32, AgentError> {
        let w1 = self.network.weight(node, REWARD, 0)?;
        let w2 = self.network.weight(node, REWARD, 1)?;
        Ok(match self.params.q_readout {
            QReadout::First => w1,
            QReadout::BoxCentre => (w1 + 1.0 - w2) / 2.0,
        })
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

    fn one_hot(&mut self, action: usize) -> Vec<f32> {
        let mut v = std::mem::take(&mut self.scratch.one_hot);
        v.clear();
        v.resize(self.action_count(), 0.0);
        v[action] = 1.0;
        v
    }

    /// `Q(s, a)`: the Q of the winner for `S` and one-hot `a`, reward left out, no vigilance
    /// test; the initial Q when the network is empty.
    pub fn q_value(&self, state: &[f32], action: usize) -> Result<f32, AgentError> {
        self.check_action(action)?;
        let mut a = vec![0.0; self.action_count()];
        a[action] = 1.0;
        let zero = [0.0; 3];
        let options = SearchOptions {
            vigilance: Some(&zero),
            ..SearchOptions::default()
        };
        match self
            .network
            .best_match(&[Some(state), Some(&a), None], &options)?
        {
            Some(w) => self.node_q(w.node),
            None => Ok(self.params.initial_q),
        }
    }

    /// `Q(s, a)` of every action in one pass (per-action evaluation): entry `a` holds the
    /// deciding node and its Q, or `None` when no node answers (an empty network, or none
    /// covering the state under `performance_coverage`).
    pub fn q_values(&self, state: &[f32]) -> Result<Vec<Option<(usize, f32)>>, AgentError> {
        let zero = [0.0; 3];
        let coverage = [self.params.performance_coverage, 0.0, 0.0];
        let options = SearchOptions {
            vigilance: Some(&zero),
            coverage: Some(&coverage),
            ..SearchOptions::default()
        };
        let winners =
            self.network
                .evaluate_one_hot(&[Some(state), None, None], ACTION, &options)?;
        winners
            .into_iter()
            .map(|w| {
                w.map(|w| self.node_q(w.node).map(|q| (w.node, q)))
                    .transpose()
            })
            .collect()
    }

    /// Direct code access: the winner for `S`, `A = (1,…,1)`, `R = (1, 0)` under the
    /// performance vigilances, or `None` when no node resonates.
    pub fn direct_access(&self, state: &[f32]) -> Result<Option<usize>, AgentError> {
        let ones = vec![1.0; self.action_count()];
        let reward = [1.0, 0.0];
        let vigilance = self.params.performance_vigilance();
        let coverage = [self.params.performance_coverage, 0.0, 0.0];
        let options = SearchOptions {
            vigilance: Some(&vigilance),
            coverage: Some(&coverage),
            ..SearchOptions::default()
        };
        let winner = self
            .network
            .best_match(&[Some(state), Some(&ones), Some(&reward)], &options)?;
        Ok(winner.map(|w| w.node))
    }

    /// The greedy action among the feasible ones, with its deciding node; `None` when no node
    /// answers (the caller then acts at random). Never learns, never draws random numbers.
    pub fn greedy_action(
        &self,
        state: &[f32],
        mask: &[bool],
    ) -> Result<Option<(usize, usize)>, AgentError> {
        self.check_mask(mask)?;
        match self.params.selection {
            Selection::DirectCodeAccess => {
                let Some(node) = self.direct_access(state)? else {
                    return Ok(None);
                };
                // Read-out x ∧ w with x = (1,…,1) is w itself: the arg-max of the node's
                // action weights among feasible actions, ties to the lowest index.
                let mut best: Option<(usize, f32)> = None;
                for (a, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
                    let w = self.network.weight(node, ACTION, a)?;
                    if best.is_none_or(|(_, bw)| w > bw) {
                        best = Some((a, w));
                    }
                }
                Ok(best.map(|(a, _)| (a, node)))
            }
            Selection::PerActionEvaluation => {
                let values = self.q_values(state)?;
                let mut best: Option<(usize, usize, f32)> = None;
                for (a, v) in values.iter().enumerate() {
                    if let (true, Some((node, q))) = (mask[a], v)
                        && best.is_none_or(|(_, _, bq)| *q > bq)
                    {
                        best = Some((a, *node, *q));
                    }
                }
                Ok(best.map(|(a, node, _)| (a, node)))
            }
        }
    }

    /// `max_a' Q(s', a')` as the selection variant computes it; the initial Q when no node
    /// answers.
    pub fn max_q(&self, state: &[f32], mask: &[bool]) -> Result<f32, AgentError> {
        self.check_mask(mask)?;
        match self.params.selection {
            Selection::DirectCodeAccess => match self.direct_access(state)? {
                Some(node) => self.node_q(node),
                None => Ok(self.params.initial_q),
            },
            Selection::PerActionEvaluation => {
                let values = self.q_values(state)?;
                Ok(values
                    .iter()
                    .zip(mask)
                    .filter(|(_, m)| **m)
                    .map(|(v, _)| v.map_or(self.params.initial_q, |(_, q)| q))
                    .fold(f32::NEG_INFINITY, f32::max))
            }
        }
    }

    fn random_feasible(&mut self, mask: &[bool]) -> usize {
        let count = mask.iter().filter(|&&m| m).count();
        let pick = self.rng.random_range(0..count);
        mask.iter()
            .enumerate()
            .filter(|(_, m)| **m)
            .nth(pick)
            .map_or(0, |(a, _)| a)
    }

    /// ε-greedy action selection among the feasible actions.
    pub fn act(&mut self, state: &[f32], mask: &[bool]) -> Result<Decision, AgentError> {
        self.check_mask(mask)?;
        self.network.check_channel(STATE, state)?;
        let explore_probability = match self.params.exploration {
            Exploration::Epsilon => self.epsilon,
            Exploration::EpsilonOverActions => {
                self.epsilon * (1.0 - 1.0 / self.action_count() as f32)
            }
        };
        if self.scratch.decided.len() >= 2 {
            self.scratch.decided.remove(0);
        }
        let u: f32 = self.rng.random();
        if u < explore_probability {
            let action = self.random_feasible(mask);
            self.scratch.decided.push((state.to_vec(), action, None));
            return Ok(Decision {
                action,
                choice: Choice::Explored,
            });
        }
        match self.greedy_action(state, mask)? {
            Some((action, node)) => {
                if self.selections.len() <= node {
                    self.selections.resize(node + 1, 0);
                }
                self.selections[node] += 1;
                self.scratch
                    .decided
                    .push((state.to_vec(), action, Some(node)));
                Ok(Decision {
                    action,
                    choice: Choice::Exploited { node },
                })
            }
            None => {
                let action = self.random_feasible(mask);
                self.scratch.decided.push((state.to_vec(), action, None));
                Ok(Decision {
                    action,
                    choice: Choice::NoNode,
                })
            }
        }
    }

    /// The TD target `Q_new` for a transition (SPEC 2.3 and the options of 2.4).
    pub fn td_target(&self, t: &Transition<'_>) -> Result<(f32, f32), AgentError> {
        self.check_action(t.action)?;
        if !(0.0..=1.0).contains(&t.reward) {
            return Err(AgentError::Reward(t.reward));
        }
        self.network.check_channel(STATE, t.state)?;
        self.network.check_channel(STATE, t.next_state)?;
        let q = self.q_value(t.state, t.action)?;
        if t.terminated && self.params.terminal_update == TerminalUpdate::Direct {
            return Ok((q, t.reward));
        }
        let next = if t.terminated {
            0.0
        } else {
            match self.params.algorithm {
                TdAlgorithm::QLearning => self.max_q(t.next_state, t.next_mask)?,
                // After a time limit no next action is taken: bootstrap from the greedy value.
                TdAlgorithm::Sarsa => match t.next_action {
                    Some(a) => self.q_value(t.next_state, a)?,
                    None => self.max_q(t.next_state, t.next_mask)?,
                },
            }
        };
        let td = t.reward + self.params.discount * next - q;
        let alpha = self.params.learning_rate;
        let q_new = match self.params.q_update {
            QUpdate::Bounded => q + alpha * td * (1.0 - q),
            QUpdate::BoundedBothWays if td >= 0.0 => q + alpha * td * (1.0 - q),
            QUpdate::BoundedBothWays => q + alpha * td * q,
            QUpdate::UnboundedClamped => q + alpha * td,
        };
        Ok((q, q_new.clamp(0.0, 1.0)))
    }

    /// Learn one transition: compute the TD target and present `(S, a, (Q_new, 1 − Q_new))`;
    /// then, with `credit_deciding_node`, credit the node whose exploited decision took `a`.
    pub fn learn(&mut self, t: &Transition<'_>) -> Result<LearnReport, AgentError> {
        let (q_old, q_new) = self.td_target(t)?;
        let (node, committed, perfect_mismatch) = self.learn_value(t.state, t.action, q_new)?;
        let report = LearnReport {
            q_old,
            q_new,
            node,
            committed,
            perfect_mismatch,
        };
        self.credit_decision(t, &report)?;
        Ok(report)
    }

    /// With `credit_deciding_node`, the node that chose the transition's action (the last
    /// exploited [`TdFalcon::act`] for this state and action) also learns the new target
    /// when another node learned it: the node that claimed a value for the action is the one
    /// corrected by the outcome. Its reward weights become the point `(q, 1 − q)`, `q` the new
    /// target (under fuzzy-AND reward learning, the smaller of it and the node's value).
    fn credit_decision(
        &mut self,
        t: &Transition<'_>,
        report: &LearnReport,
    ) -> Result<(), AgentError> {
        let decided = &mut self.scratch.decided;
        let Some(i) = decided
            .iter()
            .position(|(s, a, _)| *a == t.action && s == t.state)
        else {
            return Ok(());
        };
        let node = decided[i].2;
        decided.drain(..=i);
        let credit = match self.params.credit_deciding_node {
            Credit::Never => false,
            Credit::Terminal => t.terminated,
            Credit::Always => true,
        };
        if let (true, Some(node)) = (credit, node)
            && node != report.node
            && node < self.network.node_count()
        {
            // Keep the template a point (w₁ + w₂ = 1): a fuzzy AND with R would widen the
            // reward box and the node would stop matching any reward. Under fuzzy-AND reward
            // learning a node's value only falls, so the credit only lowers it.
            let q = match self.params.reward_learning {
                RewardLearning::FuzzyAnd => self.node_q(node)?.min(report.q_new),
                RewardLearning::Overwrite => report.q_new,
            };
            self.network.overwrite(node, REWARD, &[q, 1.0 - q])?;
        }
        Ok(())
    }

    /// Present `(S, one-hot a, (q, 1 − q))` for learning, with the variation points of
    /// SPEC 2.4 (reward in the choice, reward learning, perfect-mismatch handling).
    pub fn learn_value(
        &mut self,
        state: &[f32],
        action: usize,
        q: f32,
    ) -> Result<(usize, bool, Option<PerfectMismatch>), AgentError> {
        self.check_action(action)?;
        let a = self.one_hot(action);
        let r = [q, 1.0 - q];
        let result = self.present(state, &a, &r);
        self.scratch.one_hot = a;
        result
    }

    fn present(
        &mut self,
        state: &[f32],
        a: &[f32],
        r: &[f32; 2],
    ) -> Result<(usize, bool, Option<PerfectMismatch>), AgentError> {
        let input = [Some(state), Some(a), Some(&r[..])];
        let in_choice = [true, true, self.params.reward_in_learning_choice];
        let options = SearchOptions {
            in_choice: Some(&in_choice),
            ..SearchOptions::default()
        };
        let search = self.network.search(&input, &options)?;
        let mismatch = search.perfect_mismatch;
        if let Some(w) = search.resonance {
            match self.params.reward_learning {
                RewardLearning::FuzzyAnd => self.network.learn(w.node, &input)?,
                RewardLearning::Overwrite => {
                    self.network.learn(w.node, &[Some(state), Some(a), None])?;
                    self.network.overwrite(w.node, REWARD, r)?;
                }
            }
            return Ok((w.node, false, mismatch));
        }
        match (self.params.perfect_mismatch, mismatch) {
            (MismatchLearning::OverwriteReward, Some(pm)) if pm.channel == REWARD => {
                self.network.overwrite(pm.node, REWARD, r)?;
                Ok((pm.node, false, mismatch))
            }
            (MismatchLearning::OverwriteNode, Some(pm)) => {
                self.network.overwrite(pm.node, STATE, state)?;
                self.network.overwrite(pm.node, ACTION, a)?;
                self.network.overwrite(pm.node, REWARD, r)?;
                Ok((pm.node, false, mismatch))
            }
            _ => Ok((self.network.commit(&input)?, true, mismatch)),
        }
    }
}
