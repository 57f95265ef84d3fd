//! The refinement report: what reinforcement learning did to the inserted rules.
//!
//! For every rule recorded in the agent's [`RuleBase`](super::RuleBase): the reward factor
//! as written, the current value of its node (the agent's Q read-out,
//! [`TdFalcon::node_q`]), how many exploiting selections its node decided
//! ([`TdFalcon::selection_count`]), and a verdict:
//!
//! | verdict | when (`d = Q − REWARD`, thresholds of [`VerdictThresholds`]) |
//! |---|---|
//! | superseded | a later rule replaced it at insertion ([`Contradictions::LaterWins`](super::Contradictions::LaterWins)) |
//! | overruled | the node's arg-max action is no longer the rule's, or `|d| ≥ overrule` (0.5) |
//! | strengthened | `d > tolerance` (0.1) |
//! | weakened | `d < −tolerance` |
//! | kept | `|d| ≤ tolerance` |

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::agent::{ACTION, AgentError, TdFalcon};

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
}

fn argmax(w: &[f32]) -> Option<usize> {
    let mut best: Option<(usize, f32)> = None;
    for (i, &v) in w.iter().enumerate() {
        if best.is_none_or(|(_, b)| v > b) {
            best = Some((i, v));
        }
    }
    best.map(|(i, _)| i)
}

impl TdFalcon {
    /// The refinement report of every inserted rule (see the [module docs](self)), in order of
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
                let action_changed = action != e.translated.action
                    && argmax(&action)
                        .is_none_or(|a| e.translated.action.get(a).is_none_or(|&v| v < 1.0));
                let verdict = if e.superseded_by.is_some() {
                    Verdict::Superseded
                } else if action_changed {
                    Verdict::Overruled
                } else {
                    thresholds.verdict(e.rule.reward, q)
                };
                Ok(RefinementRow {
                    rule: e.rule.reference(),
                    node: e.node,
                    reward: e.rule.reward,
                    q,
                    selections: self.selection_count(e.node),
                    action_changed,
                    verdict,
                })
            })
            .collect()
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
        "rule", "where", "node", "REWARD", "Q now", "selected", "verdict",
    ];
    let mut table: Vec<[String; 7]> = vec![header.map(String::from)];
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
        ]);
    }
    let mut widths = [0usize; 7];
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
