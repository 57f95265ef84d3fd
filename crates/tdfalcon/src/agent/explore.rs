//! The mechanisms that put inserted knowledge to use during learning (our designs after
//! Teng, Tan & Zurada, TNNLS 2015, and Teng & Tan, WI-IAT 2012, whose full texts we do not
//! have; docs/results/knowledge.md): vigilance adaptation for rule nodes, greedy exploitation,
//! knowledge-based exploration, each node's provenance, and (ours, from the Gymnasium tasks,
//! docs/results/gymnasium.md) rule refinement, a separate state learning rate for rule nodes and a
//! choice bonus for them. Each is a named variation point
//! of [`TdFalconParams`](super::TdFalconParams) that is off in every preset, so the paper's
//! and the project's numbers are unchanged unless a configuration asks for one.

use serde::{Deserialize, Serialize};

use super::params::{ExplorationChoice, RuleMatch};
use super::td_falcon::{ACTION, AgentError, GreedyAction, REWARD, RuleOffer, STATE, TdFalcon};
use crate::art::{SearchOptions, Winner};
use crate::rules::RuleRef;

/// The reward input `R = (1, 0)` of direct code access.
const SUCCESS: [f32; 2] = [1.0, 0.0];

/// Tolerance of the "state satisfies the antecedent" test (`coverage ≥ rule_coverage`).
const COVERAGE_TOLERANCE: f32 = 1e-6;

/// Where a node came from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Origin {
    /// Inserted from rules (every rule the node holds, in order of insertion).
    Rules(Vec<RuleRef>),
    /// Committed by learning.
    Learned,
}

/// A node's provenance: its origin and the trial it was created in (`None` for nodes of an
/// agent saved before provenance was recorded).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance {
    /// Rule or learned.
    pub origin: Origin,
    /// The number of trials finished when the node was created.
    pub since_trial: Option<u64>,
}

impl std::fmt::Display for Provenance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.origin {
            Origin::Rules(rules) => {
                let names: Vec<String> = rules.iter().map(|r| r.to_string()).collect();
                write!(f, "rule {}", names.join(", "))?;
            }
            Origin::Learned => f.write_str("learned")?,
        }
        match self.since_trial {
            Some(t) => write!(f, " (since trial {t})"),
            None => f.write_str(" (since: not recorded)"),
        }
    }
}

impl TdFalcon {
    /// The nodes holding a rule that is still in force (not superseded), in increasing order.
    pub fn rule_nodes(&self) -> Vec<usize> {
        self.rule_nodes_iter().collect()
    }

    /// [`TdFalcon::rule_nodes`] without a vector: the rule base's nodes in force, kept sorted
    /// by the agent, that the network holds.
    pub(super) fn rule_nodes_iter(&self) -> impl Iterator<Item = usize> + '_ {
        let nodes = self.node_count();
        self.rule_nodes_in_force()
            .iter()
            .copied()
            .filter(move |&n| n < nodes)
    }

    /// Whether `node` holds a rule still in force.
    pub fn is_rule_node(&self, node: usize) -> bool {
        self.rule_nodes_in_force().binary_search(&node).is_ok()
    }

    /// Where node `node` came from and since when; `None` past the last node.
    pub fn provenance(&self, node: usize) -> Option<Provenance> {
        if node >= self.node_count() {
            return None;
        }
        let rules: Vec<RuleRef> = self
            .rule_base()
            .rules_of(node)
            .map(|e| e.rule.reference())
            .collect();
        Some(Provenance {
            origin: if rules.is_empty() {
                Origin::Learned
            } else {
                Origin::Rules(rules)
            },
            since_trial: self.node_since(node),
        })
    }

    /// The share `|S ∧ w| / |w|` of node `node`'s state template that `state` satisfies (1 for
    /// an empty template: a rule without conditions holds everywhere).
    pub fn state_coverage(&self, state: &[f32], node: usize) -> Result<f32, AgentError> {
        let (overlap, norm) = self.network().overlap_and_norm(node, STATE, state)?;
        if norm <= 0.0 {
            return Ok(1.0);
        }
        Ok(overlap / norm)
    }

    /// Whether `state` satisfies the antecedent of rule node `node` (coverage at least
    /// `knowledge.rule_coverage`).
    fn satisfies_rule(&self, state: &[f32], node: usize) -> Result<bool, AgentError> {
        Ok(self.state_coverage(state, node)?
            >= self.params().knowledge.rule_coverage - COVERAGE_TOLERANCE)
    }

    /// Vigilance adaptation ([`RuleMatch::Constrained`]) in direct code access: a rule node
    /// whose antecedent the state satisfies passes the state vigilance whatever its match
    /// `|S ∧ w| / |S|`; it must still meet the action and reward performance vigilances. It
    /// wins over `winner` (the network's answer under the ordinary vigilances) when its
    /// choice value is larger.
    pub(super) fn adapt_rule_match(
        &self,
        state: &[f32],
        winner: Option<Winner>,
    ) -> Result<Option<Winner>, AgentError> {
        if self.params().knowledge.rule_match == RuleMatch::Input {
            return Ok(winner);
        }
        let vigilance = self.params().performance_vigilance();
        let input = [Some(state), Some(self.ones()), Some(&SUCCESS[..])];
        let actions = self.action_count() as f32;
        let mut best = winner;
        for node in self.rule_nodes_iter() {
            if Some(node) == winner.map(|w| w.node) || !self.satisfies_rule(state, node)? {
                continue;
            }
            let action_match = self.network().weights_iter(node, ACTION)?.sum::<f32>() / actions;
            let reward_match = self.network().weight(node, REWARD, 0)?.min(1.0);
            if action_match < vigilance[ACTION] || reward_match < vigilance[REWARD] {
                continue;
            }
            let choice = self.network().node_choice(node, &input, None)?;
            if best.is_none_or(|b| choice > b.choice) {
                best = Some(Winner { node, choice });
            }
        }
        Ok(best)
    }

    /// Rule refinement in learning (`knowledge.rule_learning_match = "constrained"`): the rule node that
    /// claims the learning presentation `(S, a, R)`, if any. A rule node claims it when `S`
    /// satisfies its antecedent (in place of the state vigilance) and it meets the action and
    /// reward vigilances; among several, the largest choice value (with the reward channel
    /// as `in_choice` says). `None` with the option off.
    pub(super) fn rule_claim(
        &self,
        input: &[Option<&[f32]>; 3],
        in_choice: &[bool],
    ) -> Result<Option<Winner>, AgentError> {
        if self.params().knowledge.rule_learning_match == RuleMatch::Input {
            return Ok(None);
        }
        let (Some(state), Some(a), Some(r)) = (input[STATE], input[ACTION], input[REWARD]) else {
            return Ok(None);
        };
        let vigilance = [
            self.params().action.vigilance,
            self.params().reward.vigilance,
        ];
        let mut best: Option<Winner> = None;
        for node in self.rule_nodes_iter() {
            if !self.satisfies_rule(state, node)?
                || self.network().channel_match(node, ACTION, a)? < vigilance[0]
                || self.network().channel_match(node, REWARD, r)? < vigilance[1]
            {
                continue;
            }
            let choice = self.network().node_choice(node, input, Some(in_choice))?;
            if best.is_none_or(|b| choice > b.choice) {
                best = Some(Winner { node, choice });
            }
        }
        Ok(best)
    }

    /// The rule claim against the learning search's resonance: the claiming rule node learns
    /// when the search found none, or one whose choice value is below the claim's raised by
    /// `knowledge.rule_choice_bonus` (the same prior as in direct code access: with a bonus of 1 a rule
    /// learns every transition of its action inside its box that its value admits, instead of
    /// the learned nodes beside it).
    pub(super) fn refine_rule(
        &self,
        input: &[Option<&[f32]>; 3],
        in_choice: &[bool],
        resonance: Option<Winner>,
    ) -> Result<Option<Winner>, AgentError> {
        let bonus = self.params().knowledge.rule_choice_bonus;
        Ok(match self.rule_claim(input, in_choice)? {
            Some(claim)
                if resonance
                    .is_none_or(|w| w.node == claim.node || claim.choice + bonus > w.choice) =>
            {
                Some(claim)
            }
            _ => resonance,
        })
    }

    /// The rule nodes' separate state learning rate (`knowledge.rule_state_learning_rate`): the rate
    /// override [`FusionArt::learn_at_rate`](crate::art::FusionArt::learn_at_rate) takes for
    /// node `node`, `None` for a learned node or with the option off.
    pub(super) fn state_rate_of(&self, node: usize) -> Option<(usize, f32)> {
        let rate = self.params().knowledge.rule_state_learning_rate?;
        self.is_rule_node(node).then_some((STATE, rate))
    }

    /// The rule choice bonus in direct code access (`knowledge.rule_choice_bonus`): every rule node that
    /// answers for `state` (it meets the performance vigilances and coverage, its state match
    /// as `knowledge.rule_match` says) competes with `winner` with its choice value raised by the
    /// bonus; the largest wins.
    pub(super) fn favour_rules(
        &self,
        state: &[f32],
        winner: Option<Winner>,
    ) -> Result<Option<Winner>, AgentError> {
        let bonus = self.params().knowledge.rule_choice_bonus;
        if bonus <= 0.0 {
            return Ok(winner);
        }
        let input = [Some(state), Some(self.ones()), Some(&SUCCESS[..])];
        // With rule trust, a rule is preferred as strongly as it is trusted.
        let rule_bonus = |node: usize| {
            if self.is_rule_node(node) {
                bonus * self.trust(node)
            } else {
                0.0
            }
        };
        let mut best = winner.map(|w| Winner {
            node: w.node,
            choice: w.choice + rule_bonus(w.node),
        });
        for node in self.rule_nodes_iter() {
            if Some(node) == winner.map(|w| w.node) || !self.rule_answers(state, node)? {
                continue;
            }
            let choice = self.network().node_choice(node, &input, None)? + rule_bonus(node);
            if best.is_none_or(|b| choice > b.choice) {
                best = Some(Winner { node, choice });
            }
        }
        Ok(best)
    }

    /// Whether rule node `node` answers for `state`: it meets the performance vigilances and
    /// coverage, its state match as `knowledge.rule_match` says.
    fn rule_answers(&self, state: &[f32], node: usize) -> Result<bool, AgentError> {
        let p = self.params();
        let vigilance = p.performance_vigilance();
        let network = self.network();
        let state_passes = match p.knowledge.rule_match {
            RuleMatch::Constrained => self.satisfies_rule(state, node)?,
            RuleMatch::Input => {
                network.channel_match(node, STATE, state)? >= vigilance[STATE]
                    && self.state_coverage(state, node)? >= p.performance.coverage
            }
        };
        Ok(state_passes
            && network.channel_match(node, ACTION, self.ones())? >= vigilance[ACTION]
            && network.channel_match(node, REWARD, &SUCCESS)? >= vigilance[REWARD])
    }

    /// The rule choice bonus in per-action evaluation (`knowledge.rule_choice_bonus`): among
    /// the trusted rule nodes that answer for `state` with a feasible action, the one of
    /// largest `Q + bonus`, as its decision, its Q and that score. The greedy action is its
    /// action when the score exceeds every action's Q (with a bonus of 1 always), and its Q
    /// counts in `max Q(s)`. A rule below the trust threshold offers nothing. `None` with no
    /// bonus.
    pub(super) fn rule_offer(
        &self,
        state: &[f32],
        mask: &[bool],
    ) -> Result<Option<RuleOffer>, AgentError> {
        let bonus = self.params().knowledge.rule_choice_bonus;
        if bonus <= 0.0 {
            return Ok(None);
        }
        let mut best: Option<RuleOffer> = None;
        for node in self.rule_nodes_iter() {
            if !self.trusted(node) || !self.rule_answers(state, node)? {
                continue;
            }
            let Some(GreedyAction { action, .. }) = self.greedy_of_node(Some(node), mask)? else {
                continue;
            };
            let q = self.node_q(node)?;
            let score = q + bonus * self.trust(node);
            if best.is_none_or(|b| score > b.score) {
                best = Some(RuleOffer {
                    decision: GreedyAction { action, node },
                    q,
                    score,
                });
            }
        }
        Ok(best)
    }

    /// Whether rule node `node` advises `action` in `state`: the state satisfies its
    /// antecedent (coverage at least `knowledge.rule_coverage`) and its action template holds
    /// `action`.
    pub fn advises(&self, state: &[f32], node: usize, action: usize) -> Result<bool, AgentError> {
        let holds_action = self
            .network()
            .weights_iter(node, ACTION)?
            .nth(action)
            .is_some_and(|w| w >= 1.0);
        Ok(holds_action && self.satisfies_rule(state, node)?)
    }

    /// Greedy exploitation: whether the greedy decision comes from a rule node with
    /// `Q ≥ greedy_exploitation_q`, to be followed without ε exploration.
    pub(super) fn follows_rule(&self, greedy: Option<GreedyAction>) -> Result<bool, AgentError> {
        match greedy {
            Some(g) if self.is_rule_node(g.node) && self.trusted(g.node) => {
                Ok(self.node_q(g.node)? >= self.params().exploration.greedy_exploitation_q)
            }
            _ => Ok(false),
        }
    }

    /// The Q the network predicts for each action in situations similar to `state`: the
    /// winner for `(S, e_a)` under the lowered state vigilance `exploration.state_vigilance`,
    /// the action vigilance 1 (it holds `a`) and the performance coverage, and every rule node
    /// whose antecedent `S` satisfies (the lower Q wins). `None`: untried (nothing answers).
    pub fn predicted_q(&self, state: &[f32]) -> Result<Vec<Option<f32>>, AgentError> {
        let mut predicted = Vec::new();
        self.fill_predicted_q(state, &mut predicted)?;
        Ok(predicted)
    }

    /// [`TdFalcon::predicted_q`] into `predicted` (its buffer reused).
    fn fill_predicted_q(
        &self,
        state: &[f32],
        predicted: &mut Vec<Option<f32>>,
    ) -> Result<(), AgentError> {
        let p = self.params();
        let vigilance = [p.exploration.state_vigilance, 1.0, 0.0];
        let coverage = [p.performance.coverage, 0.0, 0.0];
        let options = SearchOptions {
            vigilance: Some(&vigilance),
            coverage: Some(&coverage),
            ..SearchOptions::default()
        };
        predicted.clear();
        self.network().evaluate_one_hot_with(
            &[Some(state), None, None],
            ACTION,
            &options,
            |winners| -> Result<(), AgentError> {
                for w in winners {
                    predicted.push(w.map(|w| self.node_q(w.node)).transpose()?);
                }
                Ok(())
            },
        )??;
        for node in self.rule_nodes_iter() {
            if !self.trusted(node) || !self.satisfies_rule(state, node)? {
                continue;
            }
            let q = self.node_q(node)?;
            let action = self.network().weights_iter(node, ACTION)?;
            for (a, wa) in action.enumerate() {
                if wa >= 1.0 {
                    predicted[a] = Some(predicted[a].map_or(q, |p| p.min(q)));
                }
            }
        }
        Ok(())
    }

    /// The action of an exploring step, or of a step where no node answers, under
    /// `exploration.choice`. Draws exactly one random number, as uniform exploration does.
    pub(super) fn explore_action(
        &mut self,
        state: &[f32],
        mask: &[bool],
    ) -> Result<usize, AgentError> {
        match self.params().exploration.choice {
            ExplorationChoice::Uniform => Ok(self.random_feasible(mask)),
            ExplorationChoice::KnowledgeBased => {
                // The agent's buffer, so that a warm step allocates nothing.
                let mut predicted = self.take_predicted();
                let action = self
                    .fill_predicted_q(state, &mut predicted)
                    .map(|()| self.knowledge_based_pick(&predicted, mask));
                self.give_back_predicted(predicted);
                action
            }
        }
    }

    /// Knowledge-based exploration's draw: uniform among the feasible actions that are
    /// preferred (untried, or predicted at least `favourable_q`) and not predicted to fail;
    /// failing those, among the ones not predicted to fail; failing those, among all.
    fn knowledge_based_pick(&mut self, predicted: &[Option<f32>], mask: &[bool]) -> usize {
        let fail_q = self.params().exploration.fail_q;
        let favourable_q = self.params().exploration.favourable_q;
        // 2: preferred and safe, 1: safe, 0: predicted to fail.
        let rank = |a: usize| match predicted[a] {
            None => 2,
            Some(q) if q < fail_q => 0,
            Some(q) if favourable_q.is_some_and(|f| q >= f) => 2,
            Some(_) => 1,
        };
        let best = feasible(mask).map(rank).max().unwrap_or(0);
        let count = feasible(mask).filter(|&a| rank(a) >= best).count();
        let pick = self.draw_index(count);
        feasible(mask)
            .filter(|&a| rank(a) >= best)
            .nth(pick)
            .unwrap_or(0)
    }
}

/// The feasible actions of a mask, in increasing order.
fn feasible(mask: &[bool]) -> impl Iterator<Item = usize> + '_ {
    mask.iter().enumerate().filter(|(_, m)| **m).map(|(a, _)| a)
}
