//! The agent's side of the rules: inserting rules into its network with a record of them,
//! reading its nodes back as rules, and the refinement report. The rules layer knows FALCON
//! networks, not agents; the agent uses it (`rules ← agent`, never the reverse).

use super::td_falcon::{ACTION, AgentError, TdFalcon};
use crate::rules::{
    ExtractError, ExtractOptions, ExtractedRule, InsertError, InsertOptions, InsertReport,
    RefinementRow, Rule, Schema, VerdictThresholds, extract_network, refinement_row,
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
    /// insertion.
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
                Ok(refinement_row(e, q, &action, selections, thresholds))
            })
            .collect()
    }
}
