//! TD learning: the target of a transition and the learning presentation that stores it
//! (docs/concepts/td-falcon.md §2.3, §2.4).

use super::learning_state::{TRACE_CUTOFF, trace_bound};
use super::{
    ACTION, AgentError, LearnReport, Learned, REWARD, STATE, TdFalcon, TdTarget, Transition,
};
use crate::agent::params::{
    Credit, LearningRateSchedule, MismatchLearning, QUpdate, RewardLearning, TdAlgorithm,
    TerminalUpdate, TraceCut,
};
use crate::art::network::PrefixPass;
use crate::art::{ArtError, MatchTracking, SearchOptions, arg_max_of};

/// What a learning presentation of a transition is part of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Presentation {
    /// The step as it happens ([`TdFalcon::learn`]): traces, credit and trust follow it.
    Step,
    /// A stored transition learned again ([`TdFalcon::relearn`]): the presentation alone.
    Replay,
}

impl TdFalcon {
    /// The TD target `Q_new` for a transition (docs/concepts/td-falcon.md §2.3 and the options of 2.4).
    pub fn td_target(&self, t: &Transition<'_>) -> Result<TdTarget, AgentError> {
        self.check_transition(t)?;
        let node = self.q_node(t.state, t.action)?;
        self.td_target_from(t, node)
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
        self.check_split_state(t.state)?;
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

    /// The TD target of a checked transition whose `Q(s, a)` is read from `node` (the
    /// initial Q when `None`).
    fn td_target_from(
        &self,
        t: &Transition<'_>,
        node: Option<usize>,
    ) -> Result<TdTarget, AgentError> {
        let q = match node {
            Some(node) => self.node_q(node)?,
            None => self.state.params.td.initial_q,
        };
        if t.terminated && self.state.params.td.terminal_update == TerminalUpdate::Direct {
            return Ok(TdTarget {
                q_old: q,
                q_new: t.reward,
                td_error: t.reward - q,
            });
        }
        let next = if t.terminated {
            0.0
        } else {
            match self.state.params.td.algorithm {
                TdAlgorithm::QLearning => self.max_q(t.next_state, t.next_mask)?,
                // After a time limit no next action is taken: bootstrap from the greedy value.
                TdAlgorithm::Sarsa => match t.next_action {
                    Some(a) => self.q_value(t.next_state, a)?,
                    None => self.max_q(t.next_state, t.next_mask)?,
                },
            }
        };
        let td = t.reward + self.state.params.td.discount * next - q;
        let alpha = self.learning_rate_of(node);
        let q_new = match self.state.params.td.q_update {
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

    /// The learning rate of an update of the Q read from `node` (`td.learning_rate_schedule`).
    fn learning_rate_of(&self, node: Option<usize>) -> f32 {
        let td = &self.state.params.td;
        match td.learning_rate_schedule {
            LearningRateSchedule::Constant => td.learning_rate,
            LearningRateSchedule::Visits | LearningRateSchedule::SignChanges => {
                // One more than the node's count, and one more for a rule (its inserted Q
                // counts as one update).
                let n = node.map_or(1, |j| {
                    self.rate_count(j) + u64::from(self.is_rule_node(j)) + 1
                });
                td.learning_rate.max(1.0 / n as f32)
            }
        }
    }

    /// Eligibility traces (`td.trace_decay`): every trace of the episode's earlier nodes
    /// decays by `γλ`, the TD error of this step moves their Q by `α·δ·e` (`e` the trace, `α`
    /// the node's learning rate), a trace below [`TRACE_CUTOFF`] is dropped, and `learner`,
    /// the node that learned this step, gets the trace 1. The episode's traces end with a
    /// terminal transition (and with [`TdFalcon::end_trial`]); with `td.trace_cut`
    /// `watkins`, also with an action that was not an exploited decision, before its TD
    /// error moves them.
    fn learn_traces(
        &mut self,
        t: &Transition<'_>,
        td_error: f32,
        learner: usize,
    ) -> Result<(), AgentError> {
        let td = &self.state.params.td;
        if td.trace_decay <= 0.0 {
            return Ok(());
        }
        let decay = td.discount * td.trace_decay;
        let bound = trace_bound(decay);
        let mut traces = std::mem::take(&mut self.state.learning_state.traces);
        if td.trace_cut == TraceCut::Watkins && t.decided_by.is_none() {
            traces.clear();
        }
        // Room for the longest list once, so that a warm step allocates nothing.
        traces.reserve(bound.saturating_sub(traces.len()));
        for (node, trace) in &mut traces {
            *trace *= decay;
            let (node, trace) = (*node, *trace);
            if node == learner {
                continue;
            }
            let q = self.node_q(node)?;
            let moved = q + self.learning_rate_of(Some(node)) * td_error * trace;
            self.set_node_q(node, moved.clamp(0.0, 1.0))?;
        }
        if t.terminated {
            traces.clear();
        } else {
            traces.retain(|&(node, trace)| trace >= TRACE_CUTOFF && node != learner);
            if traces.len() >= bound {
                // The oldest (the list is in the order the nodes learned).
                traces.remove(0);
            }
            traces.push((learner, 1.0));
        }
        self.state.learning_state.traces = traces;
        Ok(())
    }

    /// Learn one transition: compute the TD target and present `(S, a, (Q_new, 1 − Q_new))`;
    /// then, with `learning.credit_deciding_node`, credit [`Transition::decided_by`].
    ///
    /// `Q(s, a)` and the learning search present the same `(S, a)`, so one pass over the
    /// nodes serves both: its choice values give `Q(s, a)` (their arg-max) and, with the
    /// reward term added once the target is known, the search's candidates.
    pub fn learn(&mut self, t: &Transition<'_>) -> Result<LearnReport, AgentError> {
        self.check_transition(t)?;
        self.learn_checked(t, Presentation::Step)
    }

    /// Learn a stored transition again (experience replay, our design;
    /// docs/results/gymnasium-settings.md): its TD target from the network as it is now and
    /// the learning presentation that stores it, counted in the learning node's rate
    /// (`td.learning_rate_schedule`). Unlike [`TdFalcon::learn`] it moves no eligibility
    /// trace, credits no deciding or advising node, labels no rule's trust and notes no
    /// ending: those belong to the step as it happened. [`Transition::decided_by`] is ignored.
    pub fn relearn(&mut self, t: &Transition<'_>) -> Result<LearnReport, AgentError> {
        self.check_transition(t)?;
        self.learn_checked(t, Presentation::Replay)
    }

    /// [`TdFalcon::learn`] of a transition whose next state [`TdFalcon::act`] has just
    /// checked (the loop's step acts in `s'` before it learns the transition into it), so its
    /// values are not checked twice.
    pub(in crate::agent) fn learn_after_act(
        &mut self,
        t: &Transition<'_>,
    ) -> Result<LearnReport, AgentError> {
        self.check_transition_but_next(t)?;
        self.learn_checked(t, Presentation::Step)
    }

    /// [`TdFalcon::learn`] or [`TdFalcon::relearn`] of a checked transition.
    fn learn_checked(
        &mut self,
        t: &Transition<'_>,
        presentation: Presentation,
    ) -> Result<LearnReport, AgentError> {
        let mut a = std::mem::take(&mut self.one_hot);
        a.clear();
        a.resize(self.action_count(), 0.0);
        a[t.action] = 1.0;
        let mut pass = std::mem::take(&mut self.sa_pass);
        let result = self.learn_sharing(t, &a, &mut pass, presentation);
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
        presentation: Presentation,
    ) -> Result<LearnReport, AgentError> {
        // The transition was checked (`learn`); the one-hot `a` is valid by construction.
        self.state
            .network
            .prefix_pass(&[Some(t.state), Some(a), None], pass)?;
        // Q(s, a): with no vigilance the winner for (S, a) is the first arg-max of T_j; an
        // action vigilance (`selection.per_action_action_vigilance`) can pass over it, so then the
        // plain query.
        let read = if self.state.params.selection.per_action_action_vigilance > 0.0 {
            self.q_node(t.state, t.action)?
        } else {
            arg_max_of(pass.choices()).map(|(node, _)| node)
        };
        let target = self.td_target_from(t, read)?;
        let step = presentation == Presentation::Step;
        if step {
            if t.terminated {
                self.note_terminal(t.reward);
            }
            self.label_decision(t, &target)?;
        }
        let r = [target.q_new, 1.0 - target.q_new];
        let learned = self.present(t.state, a, &r, Some(pass))?;
        self.note_new_nodes();
        let schedule = self.state.params.td.learning_rate_schedule;
        self.state
            .learning_state
            .count_update(schedule, learned.node, target.td_error);
        self.count_for_split(learned.node, t.state, target.td_error)?;
        if step {
            self.learn_traces(t, target.td_error, learned.node)?;
            self.credit_decision(t, target.q_new, learned.node)?;
            self.credit_advisers(t, target.q_new, learned.node)?;
            self.track_decision(t, target.q_new, learned.node)?;
        }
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

    /// With `learning.credit_deciding_node`, the node that chose the transition's action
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
        let credit = match self.state.params.learning.credit_deciding_node {
            Credit::Never => false,
            Credit::Terminal => t.terminated,
            Credit::Always => true,
        };
        if let (true, Some(node)) = (credit, t.decided_by)
            && node != learner
            && node < self.state.network.node_count()
        {
            self.set_node_q(node, q_new)?;
        }
        Ok(())
    }

    /// `knowledge.credit_advising_rules`: at a terminal transition, every rule node that
    /// advised its action, besides the deciding and the learning node, is credited with the
    /// target as the decider is.
    fn credit_advisers(
        &mut self,
        t: &Transition<'_>,
        q_new: f32,
        learner: usize,
    ) -> Result<(), AgentError> {
        if !t.terminated || !self.state.params.knowledge.credit_advising_rules {
            return Ok(());
        }
        for i in 0..self.rule_nodes_in_force().len() {
            let node = self.rule_nodes_in_force()[i];
            if node != learner
                && Some(node) != t.decided_by
                && node < self.state.network.node_count()
                && self.advises(t.state, node, t.action)?
            {
                self.set_node_q(node, q_new)?;
            }
        }
        Ok(())
    }

    /// Set node `node`'s Q to `q` outside a learning presentation (the credit of the deciding
    /// node, eligibility traces). The reward template stays a point (w₁ + w₂ = 1): a fuzzy
    /// AND with R would widen the reward box and the node would stop matching any reward.
    /// Under fuzzy-AND reward learning a node's value only falls, so `q` only lowers it.
    fn set_node_q(&mut self, node: usize, q: f32) -> Result<(), AgentError> {
        let q = match self.state.params.learning.reward_learning {
            RewardLearning::FuzzyAnd => self.node_q(node)?.min(q),
            RewardLearning::Overwrite => q,
        };
        self.state.network.overwrite(node, REWARD, &[q, 1.0 - q])?;
        Ok(())
    }

    /// Room for the selection and decision counts and the learning state of every node, so
    /// that `act` and a warm step never allocate.
    pub(super) fn reserve_for_nodes(&mut self) {
        let nodes = self.state.network.node_count();
        let selections = &mut self.state.selections;
        selections.reserve(nodes.saturating_sub(selections.len()));
        let decisions = &mut self.state.trust.decision_counts;
        decisions.reserve(nodes.saturating_sub(decisions.len()));
        let schedule = self.state.params.td.learning_rate_schedule;
        self.state.learning_state.reserve(schedule, nodes);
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
        let checked = self
            .state
            .network
            .check_input(&[Some(state), Some(&a), Some(&r)])
            .map_err(AgentError::from)
            .and_then(|()| self.check_split_state(state));
        let result = match checked {
            Ok(()) => self.present(state, &a, &r, None),
            Err(e) => Err(e),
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
        let in_choice = [true, true, self.state.params.learning.reward_in_choice];
        // Under state splitting a node learns only the states inside its box, and a reset
        // (another action's node) raises no vigilance: the box holding the state, however
        // large, matches it.
        let split = self.state.params.split.on();
        let coverage = [1.0, 0.0, 0.0];
        let options = SearchOptions {
            in_choice: Some(&in_choice),
            coverage: split.then_some(&coverage[..]),
            match_tracking: if split {
                MatchTracking::Off
            } else {
                MatchTracking::On
            },
            ..SearchOptions::default()
        };
        let network = &self.state.network;
        let (resonance, perfect_mismatch) = match sa_pass {
            Some(pass) => network.search_after_pass(&input, &options, REWARD, pass, |_| {})?,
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
            match self.state.params.learning.reward_learning {
                RewardLearning::FuzzyAnd => self
                    .state
                    .network
                    .learn_at_rate_of_checked_values(w.node, &input, rate)?,
                RewardLearning::Overwrite => {
                    self.state.network.learn_at_rate_of_checked_values(
                        w.node,
                        &[Some(state), Some(a), None],
                        rate,
                    )?;
                    self.state.network.overwrite(w.node, REWARD, r)?;
                }
            }
            return Ok(learned(w.node, false, perfect_mismatch));
        }
        match (
            self.state.params.learning.perfect_mismatch,
            perfect_mismatch,
        ) {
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
                let node = if split {
                    // A new node covers every state (state weights 0); splitting cuts it up.
                    let whole = vec![0.0; state.len()];
                    self.state
                        .network
                        .commit(&[Some(&whole), Some(a), Some(&r[..])])?
                } else {
                    self.state.network.commit(&input)?
                };
                self.reserve_for_nodes();
                Ok(learned(node, true, perfect_mismatch))
            }
        }
    }
}
