//! Action selection: `Q(s, a)`, direct code access, the greedy action, `max Q(s')` and
//! ε-greedy choice (docs/concepts/td-falcon.md §2.2).

use rand::RngExt;

use super::{ACTION, AgentError, Choice, Decision, GreedyAction, RuleOffer, STATE, TdFalcon};
use crate::agent::params::{Exploration, Selection, UntriedActions};
use crate::art::{SearchOptions, arg_max};
use crate::channels::one_hot;

impl TdFalcon {
    /// `Q(s, a)`: the Q of the winner for `S` and one-hot `a`, reward left out, no vigilance
    /// test (but `selection.per_action_action_vigilance`); the initial Q when no node answers.
    pub fn q_value(&self, state: &[f32], action: usize) -> Result<f32, AgentError> {
        match self.q_node(state, action)? {
            Some(node) => self.node_q(node),
            None => Ok(self.state.params.td.initial_q),
        }
    }

    /// The node [`TdFalcon::q_value`] reads `Q(s, a)` from; `None` when no node answers.
    pub(super) fn q_node(&self, state: &[f32], action: usize) -> Result<Option<usize>, AgentError> {
        self.check_action(action)?;
        let built;
        let a = match self.inputs.one_hot(self.action_count(), action) {
            Some(a) => a,
            None => {
                built = one_hot(self.action_count(), action);
                &built[..]
            }
        };
        let vigilance = [
            0.0,
            self.state.params.selection.per_action_action_vigilance,
            0.0,
        ];
        let options = SearchOptions {
            vigilance: Some(&vigilance),
            ..SearchOptions::default()
        };
        match self
            .state
            .network
            .best_match(&[Some(state), Some(a), None], &options)?
        {
            Some(w) => Ok(Some(w.node)),
            None => Ok(None),
        }
    }

    /// `Q(s, a)` of every action in one pass (per-action evaluation): entry `a` holds the
    /// deciding node and its Q, or `None` when no node answers (an empty network, or none
    /// covering the state under `performance.coverage`).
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
    pub(in crate::agent) fn with_q_values<R>(
        &self,
        state: &[f32],
        read: impl FnOnce(
            &mut dyn Iterator<Item = Result<Option<(usize, f32)>, AgentError>>,
        ) -> Result<R, AgentError>,
    ) -> Result<R, AgentError> {
        let vigilance = [
            0.0,
            self.state.params.selection.per_action_action_vigilance,
            0.0,
        ];
        let coverage = [self.state.params.performance.coverage, 0.0, 0.0];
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
        let coverage = [self.state.params.performance.coverage, 0.0, 0.0];
        let options = SearchOptions {
            vigilance: Some(&vigilance),
            coverage: Some(&coverage),
            ..SearchOptions::default()
        };
        let input = [Some(state), Some(ones), Some(&reward[..])];
        let winner = match self.state.params.selection.mode {
            Selection::DirectCodeAccessMatchTracking => {
                self.state.network.search_with(&input, &options, |_| {})?.0
            }
            _ => self
                .state
                .network
                .best_match_of_checked_values(&input, &options)?,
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
        match self.state.params.selection.mode {
            Selection::DirectCodeAccess | Selection::DirectCodeAccessMatchTracking => {
                let node = self.direct_access(state)?;
                self.greedy_of_node(node, mask)
            }
            Selection::PerActionEvaluation => {
                let best = self.with_q_values(state, |values| {
                    let mut best: Option<(GreedyAction, f32)> = None;
                    for (a, v) in values.enumerate() {
                        if let (true, Some((node, q))) = (mask[a], v?)
                            && best.is_none_or(|(_, b)| q > b)
                        {
                            best = Some((GreedyAction { action: a, node }, q));
                        }
                    }
                    Ok(best)
                })?;
                Ok(Self::prefer_offer(best, self.rule_offer(state, mask)?))
            }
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
        let greedy = match self.state.params.selection.mode {
            Selection::DirectCodeAccess | Selection::DirectCodeAccessMatchTracking => {
                cache.direct = self.direct_access_of(state)?;
                self.greedy_of_node(cache.direct, mask)?
            }
            Selection::PerActionEvaluation => {
                self.fill_q_values(state, &mut cache.values)?;
                cache.rule = self.rule_offer(state, mask)?;
                Self::prefer_offer(Self::greedy_of_values(&cache.values, mask), cache.rule)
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
    pub(in crate::agent) fn greedy_of_node(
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

    /// Per-action evaluation's action and its Q: the feasible action of largest Q among those
    /// a node answers (ties to the lowest).
    fn greedy_of_values(
        values: &[Option<(usize, f32)>],
        mask: &[bool],
    ) -> Option<(GreedyAction, f32)> {
        let answered = (0..mask.len())
            .filter(|&a| mask[a])
            .filter_map(|a| values[a].map(|(node, q)| ((a, node), q)));
        arg_max(answered).map(|((action, node), q)| (GreedyAction { action, node }, q))
    }

    /// The greedy decision of per-action evaluation given a rule's offer
    /// ([`TdFalcon::rule_offer`]): the offer when its score exceeds the best action's Q `best`
    /// (or no action is answered), else the best action.
    fn prefer_offer(
        best: Option<(GreedyAction, f32)>,
        offer: Option<RuleOffer>,
    ) -> Option<GreedyAction> {
        match (best, offer) {
            (Some((_, q)), Some(o)) if o.score > q => Some(o.decision),
            (None, Some(o)) => Some(o.decision),
            (best, _) => best.map(|(g, _)| g),
        }
    }

    /// Whether the exploiting choice counts the actions no node answers for at the initial Q
    /// (per-action evaluation with [`UntriedActions::InitialQ`]).
    fn counts_untried(&self) -> bool {
        let selection = &self.state.params.selection;
        selection.mode == Selection::PerActionEvaluation
            && selection.untried_actions == UntriedActions::InitialQ
    }

    /// The Q an action counts with in per-action evaluation: its answering node's, or
    /// `initial` when no node answers for it.
    fn counted_q(value: Option<(usize, f32)>, initial: f32) -> f32 {
        value.map_or(initial, |(_, q)| q)
    }

    /// Per-action evaluation's exploiting decision with [`UntriedActions::InitialQ`], from the
    /// state's values in the greedy cache: among the feasible actions of largest Q (an
    /// unanswered one at the initial Q), one drawn uniformly, the draw made only when there is
    /// a tie. `None` when no action is feasible.
    fn exploit_counting_untried(&mut self, mask: &[bool]) -> Option<Decision> {
        let initial = self.state.params.td.initial_q;
        let values = &self.greedy_cache.values;
        let feasible = || {
            values
                .iter()
                .enumerate()
                .zip(mask)
                .filter(|(_, m)| **m)
                .map(|((a, v), _)| (a, *v, Self::counted_q(*v, initial)))
        };
        let best = feasible().map(|(_, _, q)| q).reduce(f32::max)?;
        if let Some(offer) = self.greedy_cache.rule
            && offer.score > best
        {
            return Some(self.exploited(offer.decision));
        }
        let ties = feasible().filter(|&(_, _, q)| q == best).count();
        // The generator is a field apart from the cache, so `feasible` stays borrowed.
        let k = if ties > 1 {
            self.state.rng.random_range(0..ties)
        } else {
            0
        };
        let (action, value, _) = feasible().filter(|&(_, _, q)| q == best).nth(k)?;
        Some(match value {
            Some((node, _)) => self.exploited(GreedyAction { action, node }),
            None => Decision {
                action,
                choice: Choice::NoNode,
            },
        })
    }

    /// `max_a' Q(s', a')` as the selection variant computes it; the initial Q when no node
    /// answers.
    pub fn max_q(&self, state: &[f32], mask: &[bool]) -> Result<f32, AgentError> {
        self.check_mask(mask)?;
        let cached = self.greedy_cache.holds(state);
        match self.state.params.selection.mode {
            Selection::DirectCodeAccess | Selection::DirectCodeAccessMatchTracking => {
                let node = if cached {
                    self.greedy_cache.direct
                } else {
                    self.direct_access(state)?
                };
                match node {
                    Some(node) => self.node_q(node),
                    None => Ok(self.state.params.td.initial_q),
                }
            }
            Selection::PerActionEvaluation => {
                let initial = self.state.params.td.initial_q;
                let value = |v: Option<(usize, f32)>| Self::counted_q(v, initial);
                // An offering rule's Q counts among the actions' (it is the value of its
                // decision).
                let (max, offer) = if cached {
                    let max = self
                        .greedy_cache
                        .values
                        .iter()
                        .zip(mask)
                        .filter(|(_, m)| **m)
                        .map(|(v, _)| value(*v))
                        .fold(f32::NEG_INFINITY, f32::max);
                    (max, self.greedy_cache.rule)
                } else {
                    let max = self.with_q_values(state, |values| {
                        let mut max = f32::NEG_INFINITY;
                        for (v, &m) in values.zip(mask) {
                            let v = v?;
                            if m {
                                max = max.max(value(v));
                            }
                        }
                        Ok(max)
                    })?;
                    (max, self.rule_offer(state, mask)?)
                };
                Ok(offer.map_or(max, |o| max.max(o.q)))
            }
        }
    }

    pub(in crate::agent) fn random_feasible(&mut self, mask: &[bool]) -> usize {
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
        if self.state.params.exploration.greedy_exploitation {
            let greedy = self.greedy_action_cached(state, mask)?;
            if let (true, Some(g)) = (self.follows_rule(greedy)?, greedy) {
                return Ok(self.exploited(g));
            }
            asked = Some(greedy);
        }
        let explore_probability = match self.state.params.exploration.kind {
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
        // The greedy query filled the cache with this state's per-action values.
        if self.counts_untried()
            && let Some(decision) = self.exploit_counting_untried(mask)
        {
            return Ok(decision);
        }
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
    /// network alone. With [`UntriedActions::InitialQ`] (per-action evaluation) the actions no
    /// node answers for compete at the initial Q, ties to the lowest.
    pub fn act_greedy(&self, state: &[f32], mask: &[bool]) -> Result<Decision, AgentError> {
        self.check_mask(mask)?;
        self.state.network.check_channel(STATE, state)?;
        if self.counts_untried() {
            let initial = self.state.params.td.initial_q;
            // The best feasible action, an unanswered one at the initial Q, ties to the lowest.
            let best = self.with_q_values(state, |values| {
                let mut best: Option<(usize, Option<usize>, f32)> = None;
                for (a, v) in values.enumerate() {
                    let v = v?;
                    let q = Self::counted_q(v, initial);
                    if mask[a] && best.is_none_or(|(_, _, b)| q > b) {
                        best = Some((a, v.map(|(node, _)| node), q));
                    }
                }
                Ok(best)
            })?;
            if let Some(offer) = self.rule_offer(state, mask)?
                && best.is_none_or(|(_, _, q)| offer.score > q)
            {
                return Ok(Decision {
                    action: offer.decision.action,
                    choice: Choice::Exploited {
                        node: offer.decision.node,
                    },
                });
            }
            if let Some((action, node, _)) = best {
                return Ok(Decision {
                    action,
                    choice: node.map_or(Choice::NoNode, |node| Choice::Exploited { node }),
                });
            }
        }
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
}
