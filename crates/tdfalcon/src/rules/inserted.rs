//! The record of one inserted rule: the rule, its vectors and the node that holds it. Kept
//! apart from insertion so that the indexes over the record (`insert_index`) and the
//! refinement report read it without importing the insertion itself.

use serde::{Deserialize, Serialize};

use super::rule::{Rule, RuleRef};
use super::translate::TranslatedRule;

/// A rule that was inserted, and where it went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InsertedRule {
    /// The rule as written.
    pub rule: Rule,
    /// Its vectors.
    pub translated: TranslatedRule,
    /// The node that holds it.
    pub node: usize,
    /// Whether inserting it committed that node (false: it joined an existing node).
    pub committed: bool,
    /// The later rule that replaced it ([`Contradictions::LaterWins`](super::Contradictions::LaterWins)), if any.
    pub superseded_by: Option<RuleRef>,
}
