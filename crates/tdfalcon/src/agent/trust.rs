//! Evidence from how decisions turn out (our designs; docs/results/imperfect-knowledge.md):
//! rule trust (`trust.rule_trust`, after policy shaping's consistency estimate, Griffith et al.
//! 2013) and decision tracking (`trust.decision_tracking_rate`).
//!
//! **Rule trust.** A rule node's every exploited decision is a label on its rule: positive
//! when the trial it was made in ends in success, negative otherwise. With `Δ` the rule's
//! prior plus the sum of its labels and `C` the consistency, its trust is
//! `C^Δ / (C^Δ + (1 − C)^Δ)`, policy shaping's probability that the advice is right. A rule
//! node below the trust threshold loses its say: greedy exploitation and knowledge-based
//! exploration no longer follow it, its choice bonus is scaled by its trust, and decision
//! tracking treats it as a learned node.
//!
//! **Decision tracking.** In direct code access the node that decides in a state gives that
//! state's `max Q(s')`, but the TD target of its own decision goes to the node that resonates
//! with `(S, a)`, usually another one; only a terminal transition credits the decider. A node
//! that leads the agent round in a loop ending in a time limit is therefore never corrected
//! (docs/results/imperfect-knowledge.md traces such runs). With tracking, the decider of a
//! non-terminal transition moves its Q towards the target: a looping node's value decays
//! with the discount until it stops answering.

use super::params::TrustEvidence;
use super::td_falcon::{AgentError, REWARD, TdFalcon, TdTarget, Transition};

impl TdFalcon {
    /// The trust of node `node` in [0, 1]: 1 for a learned node or with `trust.rule_trust` off.
    pub fn trust(&self, node: usize) -> f32 {
        let p = self.params();
        if !p.trust.rule_trust || !self.is_rule_node(node) {
            return 1.0;
        }
        let labels = self.trust_state().labels.get(node).copied().unwrap_or(0.0);
        let delta = p.trust.prior + labels;
        let c = p.trust.consistency;
        // C^Δ / (C^Δ + (1 − C)^Δ) = 1 / (1 + ((1 − C) / C)^Δ), which cannot overflow to NaN.
        1.0 / (1.0 + ((1.0 - c) / c).powf(delta))
    }

    /// Whether node `node` has a say (a learned node always has).
    pub fn trusted(&self, node: usize) -> bool {
        self.trust(node) >= self.params().trust.threshold
    }

    /// Give rule node `node` the trust `confidence` before any decision (its rule's
    /// `CONFIDENCE`): its labels start at the evidence `Δ − prior` for which
    /// `C^Δ / (C^Δ + (1 − C)^Δ) = confidence`, `Δ = logit(confidence) / logit(C)`, so that
    /// later labels move it as they move any rule's trust. With the consistency C of the
    /// parameters at insertion.
    pub(super) fn start_trust_at(&mut self, node: usize, confidence: f32) {
        let p = self.params();
        let logit = |x: f32| (x / (1.0 - x)).ln();
        let evidence = logit(confidence) / logit(p.trust.consistency) - p.trust.prior;
        let nodes = self.node_count();
        let labels = &mut self.trust_state_mut().labels;
        if labels.len() < nodes {
            labels.resize(nodes, 0.0);
        }
        labels[node] = evidence;
    }

    /// Whether rule trust labels decisions by their trial's outcome.
    fn labels_outcomes(&self) -> bool {
        let trust = &self.params().trust;
        trust.rule_trust && trust.evidence == TrustEvidence::Outcome
    }

    /// Note an exploited decision of node `node` (a label once the trial ends).
    pub(super) fn note_decision(&mut self, node: usize) {
        if self.labels_outcomes() && self.is_rule_node(node) {
            let nodes = self.node_count();
            let counts = &mut self.trust_state_mut().decision_counts;
            if counts.len() < nodes {
                // Within the room reserved when the nodes were committed.
                counts.resize(nodes, 0);
            }
            counts[node] += 1;
        }
    }

    /// Note the reward of an absorbing transition (the trial's outcome).
    pub(super) fn note_terminal(&mut self, reward: f32) {
        if self.labels_outcomes() {
            self.trust_state_mut().terminal_reward = Some(reward);
        }
    }

    /// At the end of a trial: label every decision a rule node made in it.
    pub(super) fn label_trial(&mut self) {
        let nodes = self.node_count();
        let success_reward = self.params().trust.success_reward;
        let ts = self.trust_state_mut();
        let success = ts
            .terminal_reward
            .take()
            .is_some_and(|r| r >= success_reward);
        let label = if success { 1.0 } else { -1.0 };
        if ts.labels.len() < nodes {
            ts.labels.resize(nodes, 0.0);
        }
        // One label per decision, added one at a time (as many additions as decisions).
        for node in ts.decisions.drain(..) {
            if let Some(l) = ts.labels.get_mut(node) {
                *l += label;
            }
        }
        for (node, count) in ts.decision_counts.iter_mut().enumerate() {
            if let Some(l) = ts.labels.get_mut(node) {
                for _ in 0..*count {
                    *l += label;
                }
            }
            *count = 0;
        }
    }

    /// Under `trust.evidence = "td-error"` or `"alternatives"`: label the decision of the rule
    /// node that chose the transition's action by its TD target, refuted when the target falls
    /// more than `trust.refutation_margin` below the node's Q (`td-error`) or below the best
    /// learned Q of another action in the state (`alternatives`, which labels nothing while
    /// there is none). Called before the transition is learned, with the node's Q as it was
    /// claimed.
    pub(super) fn label_decision(
        &mut self,
        t: &Transition<'_>,
        target: &TdTarget,
    ) -> Result<(), AgentError> {
        let trust = self.params().trust;
        let Some(node) = t.decided_by else {
            return Ok(());
        };
        if !trust.rule_trust
            || trust.evidence == TrustEvidence::Outcome
            || node >= self.node_count()
            || !self.is_rule_node(node)
        {
            return Ok(());
        }
        // The target before the bounded update moves the read Q towards it.
        let target_value = target.q_old + target.td_error;
        let standard = match trust.evidence {
            TrustEvidence::Alternatives => {
                // The best other action's learned value, read without a buffer.
                let best_other = self.with_q_values(t.state, |values| {
                    let mut best: Option<f32> = None;
                    for (a, v) in values.enumerate() {
                        if let (true, Some((n, q))) = (a != t.action, v?)
                            && !self.is_rule_node(n)
                        {
                            best = Some(best.map_or(q, |b: f32| b.max(q)));
                        }
                    }
                    Ok(best)
                })?;
                match best_other {
                    Some(q) => q,
                    None => return Ok(()),
                }
            }
            _ => self.node_q(node)?,
        };
        let refuted = target_value < standard - trust.refutation_margin;
        let label = if refuted {
            trust.refutation_rate - 1.0
        } else {
            trust.refutation_rate
        };
        // Only as long as the rule node needs (rule nodes come first): a warm step that
        // committed a learned node allocates nothing here.
        let labels = &mut self.trust_state_mut().labels;
        if labels.len() <= node {
            labels.resize(node + 1, 0.0);
        }
        labels[node] += label;
        Ok(())
    }

    /// Decision tracking (`trust.decision_tracking_rate`): the deciding node of a non-terminal
    /// transition, when it is not the node that learned, moves its Q towards the target.
    pub(super) fn track_decision(
        &mut self,
        t: &Transition<'_>,
        q_new: f32,
        learner: usize,
    ) -> Result<(), AgentError> {
        let Some(rate) = self.params().trust.decision_tracking_rate else {
            return Ok(());
        };
        if let (false, Some(node)) = (t.terminated, t.decided_by)
            && node != learner
            && node < self.node_count()
            && (self.params().trust.decision_tracking_rules
                || !self.is_rule_node(node)
                || !self.trusted(node))
        {
            let q = self.node_q(node)?;
            let q = (q + rate * (q_new - q)).clamp(0.0, 1.0);
            self.network_mut().overwrite(node, REWARD, &[q, 1.0 - q])?;
        }
        Ok(())
    }
}
