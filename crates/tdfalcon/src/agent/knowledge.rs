//! The agent's side of the rules: inserting rules into its network with a record of them,
//! reading its nodes back as rules, and the refinement report. The rules layer knows FALCON
//! networks, not agents; the agent uses it (`rules ← agent`, never the reverse).

use super::td_falcon::{ACTION, AgentError, STATE, TdFalcon};
use crate::art::arg_max;
use crate::rules::{
    ExtractError, ExtractOptions, ExtractedRule, InsertError, InsertOptions, InsertReport,
    InsertedRule, RefinementRow, Rule, Schema, VerdictThresholds, box_inside, extract_network,
    refinement_row,
};

impl TdFalcon {
    /// Insert rules into the agent's network and record them in its
    /// [`RuleBase`](crate::rules::RuleBase) (for contradictions with later insertions and for
    /// the refinement report). Works before learning or at any point during it; a refused
    /// insertion changes nothing.
    pub fn insert_rules(
        &mut self,
        schema: &Schema,
        rules: &[Rule],
        options: &InsertOptions,
    ) -> Result<InsertReport, InsertError> {
        let mut base = std::mem::take(self.rule_base_mut());
        let result = base.insert(self.network_mut(), schema, rules, options);
        *self.rule_base_mut() = base;
        self.note_new_nodes();
        if let Ok(report) = &result {
            for entry in &report.inserted {
                if let Some(confidence) = entry.rule.confidence {
                    self.start_trust_at(entry.node, confidence);
                }
            }
        }
        result
    }

    /// Read every node of the agent's network back as a rule, written as `options` say
    /// ([`ExtractOptions::default`]: readable; [`ExtractOptions::exact`]), `REWARD` read with
    /// the agent's Q read-out (it replaces `options.q_readout`).
    pub fn extract_rules(
        &self,
        schema: &Schema,
        options: &ExtractOptions,
    ) -> Result<Vec<ExtractedRule>, ExtractError> {
        let options = ExtractOptions {
            q_readout: self.params().selection.q_readout,
            ..*options
        };
        extract_network(self.network(), schema, &options)
    }

    /// The refinement report of every inserted rule ([`crate::rules::refine`]), in order of
    /// insertion, with each rule's exceptions.
    pub fn refinement_report(
        &self,
        thresholds: &VerdictThresholds,
    ) -> Result<Vec<RefinementRow>, AgentError> {
        self.rule_base()
            .entries()
            .iter()
            .map(|e| {
                let q = self.node_q(e.node)?;
                let action = self.network().weights(e.node, ACTION)?;
                let selections = self.selection_count(e.node);
                let mut row = refinement_row(e, q, &action, selections, thresholds);
                row.exceptions = self.exceptions_of(e)?;
                Ok(row)
            })
            .collect()
    }

    /// The learned nodes whose state box lies inside `entry`'s box as inserted and whose
    /// arg-max action is not the rule's.
    fn exceptions_of(&self, entry: &InsertedRule) -> Result<Vec<usize>, AgentError> {
        let rule_action = arg_max(entry.translated.action.iter().copied().enumerate());
        let mut exceptions = Vec::new();
        for node in 0..self.node_count() {
            if self.is_rule_node(node) {
                continue;
            }
            let state = self.network().weights(node, STATE)?;
            let action = self.network().weights(node, ACTION)?;
            let best = arg_max(action.iter().copied().enumerate());
            if box_inside(&state, &entry.translated.state)
                && best.map(|(a, _)| a) != rule_action.map(|(a, _)| a)
            {
                exceptions.push(node);
            }
        }
        Ok(exceptions)
    }
}
