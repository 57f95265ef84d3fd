//! The refinement report: what reinforcement learning did to the inserted rules.
//!
//! For every rule recorded in the agent's [`RuleBase`](super::RuleBase): the reward factor
//! as written, the current value of its node (the agent's Q read-out,
//! [`TdFalcon::node_q`](crate::agent::TdFalcon::node_q)), how many exploiting selections its
//! node decided ([`TdFalcon::selection_count`](crate::agent::TdFalcon::selection_count)), and
//! a verdict ([`refinement_row`]; the agent's
//! [`refinement_report`](crate::agent::TdFalcon::refinement_report) gives every row):
//!
//! | verdict | when (`d = Q − REWARD`, thresholds of [`VerdictThresholds`]) |
//! |---|---|
//! | superseded | a later rule replaced it at insertion ([`Contradictions::LaterWins`](super::Contradictions::LaterWins)) |
//! | overruled | the node's arg-max action is no longer the rule's, or `|d| ≥ overrule` (0.5) |
//! | strengthened | `d > tolerance` (0.1) |
//! | weakened | `d < −tolerance` |
//! | kept | `|d| ≤ tolerance` |
//!
//! Each row also lists the rule's **exceptions**: learned nodes whose state box lies inside
//! the rule's box as inserted and whose arg-max action is another one. In direct code access
//! a smaller box has the larger choice value, so such a node decides in its part of the rule's
//! box: it is where learning found another action better than the rule's
//! ([`TdFalcon::refinement_report`](crate::agent::TdFalcon::refinement_report)).

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::art::arg_max;

use super::inserted::InsertedRule;
use super::rule::RuleRef;

/// What learning did to a rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// Its node's value is still about the rule's reward.
    Kept,
    /// Learning raised the value.
    Strengthened,
    /// Learning lowered the value.
    Weakened,
    /// Learning now says the opposite (or the node now recommends another action).
    Overruled,
    /// A later contradicting rule replaced it when it was inserted.
    Superseded,
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Verdict::Kept => "kept",
            Verdict::Strengthened => "strengthened",
            Verdict::Weakened => "weakened",
            Verdict::Overruled => "overruled",
            Verdict::Superseded => "superseded",
        })
    }
}

/// Thresholds of the verdicts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VerdictThresholds {
    /// A change of the value up to this is "kept" (0.1).
    pub tolerance: f32,
    /// A change of at least this is "overruled" (0.5: a success rule now predicts failure or
    /// the reverse).
    pub overrule: f32,
}

impl Default for VerdictThresholds {
    fn default() -> Self {
        Self {
            tolerance: 0.1,
            overrule: 0.5,
        }
    }
}

impl VerdictThresholds {
    /// The verdict for a rule written with `reward` whose node now has value `q`.
    pub fn verdict(&self, reward: f32, q: f32) -> Verdict {
        let d = q - reward;
        if d.abs() >= self.overrule {
            Verdict::Overruled
        } else if d > self.tolerance {
            Verdict::Strengthened
        } else if d < -self.tolerance {
            Verdict::Weakened
        } else {
            Verdict::Kept
        }
    }
}

/// One row of the refinement report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefinementRow {
    /// The rule.
    pub rule: RuleRef,
    /// Its node.
    pub node: usize,
    /// The reward factor as written.
    pub reward: f32,
    /// The node's current value (the agent's Q read-out).
    pub q: f32,
    /// Exploiting selections the node decided.
    pub selections: u64,
    /// Whether the node's arg-max action is no longer the rule's consequent.
    pub action_changed: bool,
    /// The verdict.
    pub verdict: Verdict,
    /// Learned nodes inside the rule's box that choose another action, in node order.
    #[serde(default)]
    pub exceptions: Vec<usize>,
}

/// Whether the box of state template `inner` lies inside the box of `outer`: with complement
/// coding (and one-hot values, whose 0 means "any"), `inner ⊆ outer` exactly when every
/// element of `inner` is at least `outer`'s.
pub fn box_inside(inner: &[f32], outer: &[f32]) -> bool {
    inner.len() == outer.len() && inner.iter().zip(outer).all(|(i, o)| i >= o)
}

/// The row of one inserted rule, given its node's current value `q`, action weights and
/// selection count.
pub fn refinement_row(
    entry: &InsertedRule,
    q: f32,
    node_action: &[f32],
    selections: u64,
    thresholds: &VerdictThresholds,
) -> RefinementRow {
    let rule_action = &entry.translated.action;
    let best = arg_max(node_action.iter().copied().enumerate()).map(|(a, _)| a);
    let action_changed = node_action != &rule_action[..]
        && best.is_none_or(|a| rule_action.get(a).is_none_or(|&v| v < 1.0));
    let verdict = if entry.superseded_by.is_some() {
        Verdict::Superseded
    } else if action_changed {
        Verdict::Overruled
    } else {
        thresholds.verdict(entry.rule.reward, q)
    };
    RefinementRow {
        rule: entry.rule.reference(),
        node: entry.node,
        reward: entry.rule.reward,
        q,
        selections,
        action_changed,
        verdict,
        exceptions: Vec::new(),
    }
}

/// The report as a text table:
///
/// ```text
/// rule  where        node  REWARD  Q now  selected  verdict
/// P1R1  p1.rules:4   N1    1       0.953       412  kept
/// ```
pub fn render_refinement(rows: &[RefinementRow]) -> String {
    let header = [
        "rule",
        "where",
        "node",
        "REWARD",
        "Q now",
        "selected",
        "verdict",
        "exceptions",
    ];
    let mut table: Vec<[String; 8]> = vec![header.map(String::from)];
    for r in rows {
        let place = if r.rule.file.is_empty() {
            if r.rule.line == 0 {
                "-".to_string()
            } else {
                format!("line {}", r.rule.line)
            }
        } else {
            format!("{}:{}", r.rule.file, r.rule.line)
        };
        let mut verdict = r.verdict.to_string();
        if r.action_changed {
            verdict.push_str(" (action changed)");
        }
        table.push([
            r.rule.label.clone(),
            place,
            format!("N{}", r.node + 1),
            r.reward.to_string(),
            format!("{:.3}", r.q),
            r.selections.to_string(),
            verdict,
            r.exceptions
                .iter()
                .map(|n| format!("N{}", n + 1))
                .collect::<Vec<_>>()
                .join(" "),
        ]);
    }
    let mut widths = [0usize; 8];
    for row in &table {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let mut out = String::new();
    for row in &table {
        let mut line = String::new();
        for (i, (cell, w)) in row.iter().zip(widths).enumerate() {
            if i > 0 {
                line.push_str("  ");
            }
            // Numbers right-aligned, text left-aligned. Padded by hand: `format!`'s width
            // must stay below 65 536, and a label may be longer.
            let pad = " ".repeat(w.saturating_sub(cell.chars().count()));
            if (3..=5).contains(&i) {
                line.push_str(&pad);
                line.push_str(cell);
            } else {
                line.push_str(cell);
                line.push_str(&pad);
            }
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}
