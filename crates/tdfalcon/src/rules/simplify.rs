//! Simplifying an extracted rule set: rank the rules by how often their node decided and by
//! their value, keep the first N, prune the rules whose node never decided, and merge rules
//! with the same consequent whose boxes overlap or touch. Every step is optional
//! ([`SimplifyOptions`]); how much each one costs in fidelity is measured by
//! [`crate::agent::fidelity`] (the rules layer does not run agents).
//!
//! How often a node *decided* is counted outside (on the states of evaluation episodes, as
//! [`crate::agent::fidelity::node_decisions`] does) and passed in, one count per node.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::extract::{ExtractedRule, round_decimals};
use super::rule::{Condition, Rule, Test, Value};
use super::schema::{Kind, Role, Schema};

/// Which simplification steps to apply, in this order: prune, merge, rank, top.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimplifyOptions {
    /// Drop the rules whose node never decided (false).
    pub prune_unused: bool,
    /// Merge rules with the same consequent whose boxes overlap or touch (false).
    pub merge: bool,
    /// Two rules have "the same consequent" for merging when their actions are equal and their
    /// `REWARD`s differ by at most this (0.1); the merged `REWARD` is the decision-weighted
    /// mean, rounded to [`SimplifyOptions::decimals`].
    pub merge_reward_tolerance: f32,
    /// Decimals of a merged rule's `REWARD` (2).
    pub decimals: u32,
    /// Sort the rules by decisions (most first), then by `REWARD` (highest first), then by
    /// node (true). Without it the rules stay in node order.
    pub rank: bool,
    /// Keep only the first `top` rules (after ranking when `rank` is set); `None` keeps all.
    pub top: Option<usize>,
}

impl Default for SimplifyOptions {
    fn default() -> Self {
        Self {
            prune_unused: false,
            merge: false,
            merge_reward_tolerance: 0.1,
            decimals: 2,
            rank: true,
            top: None,
        }
    }
}

/// Options out of range.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimplifyError {
    /// `merge_reward_tolerance` is not in [0, 1].
    #[error("merge_reward_tolerance must be in [0, 1], got {0}")]
    RewardTolerance(f32),
    /// `decimals` is above 6.
    #[error("decimals must be at most 6, got {0}")]
    Decimals(u32),
    /// `top` is 0.
    #[error("top must be at least 1 (leave it out to keep every rule)")]
    Top,
}

impl SimplifyOptions {
    /// Check the options.
    pub fn check(&self) -> Result<(), SimplifyError> {
        if !(0.0..=1.0).contains(&self.merge_reward_tolerance) {
            return Err(SimplifyError::RewardTolerance(self.merge_reward_tolerance));
        }
        if self.decimals > 6 {
            return Err(SimplifyError::Decimals(self.decimals));
        }
        if self.top == Some(0) {
            return Err(SimplifyError::Top);
        }
        Ok(())
    }
}

/// A rule of a simplified set: the rule, the nodes it stands for (more than one after a
/// merge) and how often those nodes decided.
#[derive(Debug, Clone, PartialEq)]
pub struct SimplifiedRule {
    /// The rule (a merged rule keeps the label of its most used part).
    pub rule: Rule,
    /// The nodes it was read from, most used first.
    pub nodes: Vec<usize>,
    /// Decisions of those nodes, summed.
    pub decided: u64,
}

/// A rule's box: per state attribute, an interval (numeric) or a set of value indices
/// (categorical); an attribute without condition spans everything.
#[derive(Debug, Clone, PartialEq)]
enum Extent {
    Interval(f32, f32),
    Values(Vec<bool>),
}

fn extents(rule: &Rule, schema: &Schema) -> Vec<Extent> {
    schema
        .attributes_of(Role::State)
        .map(|attr| {
            let test = rule
                .conditions
                .iter()
                .find(|c| c.attribute == attr.name)
                .map(|c| &c.test);
            match &attr.kind {
                Kind::Numeric => {
                    // In the attribute's own units: its range, [0, 1] unless bounds are declared.
                    let r = attr.range();
                    let (lo, hi) = match test {
                        Some(Test::Is(Value::Number(v))) => (*v, *v),
                        Some(Test::IsNot(Value::Number(v))) if *v == r.high => (r.low, r.low),
                        Some(Test::IsNot(Value::Number(v))) if *v == r.low => (r.high, r.high),
                        Some(Test::Within { low, high }) => (*low, *high),
                        Some(Test::AtMost(b)) => (r.low, *b),
                        Some(Test::AtLeast(a)) => (*a, r.high),
                        _ => (r.low, r.high),
                    };
                    Extent::Interval(lo, hi)
                }
                Kind::Categorical(values) => {
                    let index = |v: &str| values.iter().position(|x| x == v);
                    let mut set = vec![test.is_none(); values.len()];
                    match test {
                        Some(Test::Is(Value::Category(v))) => {
                            if let Some(i) = index(v) {
                                set[i] = true;
                            }
                        }
                        Some(Test::IsNot(Value::Category(v))) => {
                            set.iter_mut().for_each(|s| *s = true);
                            if let Some(i) = index(v) {
                                set[i] = false;
                            }
                        }
                        Some(Test::OneOf(vs)) => {
                            for v in vs {
                                if let Some(i) = index(v) {
                                    set[i] = true;
                                }
                            }
                        }
                        _ => set.iter_mut().for_each(|s| *s = true),
                    }
                    Extent::Values(set)
                }
            }
        })
        .collect()
}

/// Boxes overlap or touch: every numeric interval meets the other's (sharing a bound counts)
/// and every categorical set shares a value with the other's.
fn meet(a: &[Extent], b: &[Extent]) -> bool {
    a.iter().zip(b).all(|(x, y)| match (x, y) {
        (Extent::Interval(l1, h1), Extent::Interval(l2, h2)) => l1 <= h2 && l2 <= h1,
        (Extent::Values(s1), Extent::Values(s2)) => s1.iter().zip(s2).any(|(p, q)| *p && *q),
        _ => false,
    })
}

fn hull(a: &[Extent], b: &[Extent]) -> Vec<Extent> {
    a.iter()
        .zip(b)
        .map(|(x, y)| match (x, y) {
            (Extent::Interval(l1, h1), Extent::Interval(l2, h2)) => {
                Extent::Interval(l1.min(*l2), h1.max(*h2))
            }
            (Extent::Values(s1), Extent::Values(s2)) => {
                Extent::Values(s1.iter().zip(s2).map(|(p, q)| *p || *q).collect())
            }
            (x, _) => x.clone(),
        })
        .collect()
}

/// The conditions of a box: a full interval or a full set is no condition.
fn conditions(extents: &[Extent], schema: &Schema) -> Vec<Condition> {
    schema
        .attributes_of(Role::State)
        .zip(extents)
        .filter_map(|(attr, e)| {
            let test = match (e, &attr.kind) {
                (Extent::Interval(lo, hi), Kind::Numeric) => {
                    let r = attr.range();
                    match (*lo, *hi) {
                        (lo, hi) if lo <= r.low && hi >= r.high => return None,
                        (lo, hi) if lo == hi => Test::Is(Value::Number(lo)),
                        (lo, hi) if lo <= r.low => Test::AtMost(hi),
                        (lo, hi) if hi >= r.high => Test::AtLeast(lo),
                        (low, high) => Test::Within { low, high },
                    }
                }
                (Extent::Values(set), Kind::Categorical(values)) => {
                    let mut ones: Vec<String> = values
                        .iter()
                        .zip(set)
                        .filter(|(_, s)| **s)
                        .map(|(v, _)| v.clone())
                        .collect();
                    match ones.len() {
                        0 => return None,
                        n if n == values.len() => return None,
                        1 => Test::Is(Value::Category(ones.swap_remove(0))),
                        n if n + 1 == values.len() && values.len() >= 3 => {
                            let missing = values.iter().zip(set).find(|(_, s)| !**s)?.0;
                            Test::IsNot(Value::Category(missing.clone()))
                        }
                        _ => Test::OneOf(ones),
                    }
                }
                _ => return None,
            };
            Some(Condition {
                attribute: attr.name.clone(),
                test,
            })
        })
        .collect()
}

/// Simplify `rules` (extracted from a network, one per node) given `decided[node]`, how often
/// each node decided (missing entries count as 0). See [`SimplifyOptions`] for the steps.
pub fn simplify(
    rules: &[ExtractedRule],
    decided: &[u64],
    schema: &Schema,
    options: &SimplifyOptions,
) -> Result<Vec<SimplifiedRule>, SimplifyError> {
    options.check()?;
    let count = |node: usize| decided.get(node).copied().unwrap_or(0);
    let mut out: Vec<SimplifiedRule> = rules
        .iter()
        .filter(|r| !options.prune_unused || count(r.node) > 0)
        .map(|r| SimplifiedRule {
            rule: r.rule.clone(),
            nodes: vec![r.node],
            decided: count(r.node),
        })
        .collect();
    if options.merge {
        out = merge(out, schema, options);
    }
    if options.rank {
        out.sort_by(|a, b| {
            b.decided
                .cmp(&a.decided)
                .then(b.rule.reward.total_cmp(&a.rule.reward))
                .then(a.nodes.cmp(&b.nodes))
        });
    }
    if let Some(top) = options.top {
        out.truncate(top);
    }
    Ok(out)
}

/// Merge until no two rules with the same consequent meet: the most used rules first, so a
/// rule absorbs its less used neighbours.
fn merge(
    mut rules: Vec<SimplifiedRule>,
    schema: &Schema,
    options: &SimplifyOptions,
) -> Vec<SimplifiedRule> {
    rules.sort_by(|a, b| b.decided.cmp(&a.decided).then(a.nodes.cmp(&b.nodes)));
    loop {
        let boxes: Vec<Vec<Extent>> = rules.iter().map(|r| extents(&r.rule, schema)).collect();
        let pair = (0..rules.len()).find_map(|i| {
            (i + 1..rules.len())
                .find(|&j| {
                    let (a, b) = (&rules[i].rule, &rules[j].rule);
                    a.consequents == b.consequents
                        && (a.reward - b.reward).abs() <= options.merge_reward_tolerance
                        && meet(&boxes[i], &boxes[j])
                })
                .map(|j| (i, j))
        });
        let Some((i, j)) = pair else {
            return rules;
        };
        let absorbed = rules.remove(j);
        let keep = &mut rules[i];
        let total = keep.decided + absorbed.decided;
        let reward = if total == 0 {
            (keep.rule.reward + absorbed.rule.reward) / 2.0
        } else {
            (keep.rule.reward * keep.decided as f32
                + absorbed.rule.reward * absorbed.decided as f32)
                / total as f32
        };
        let merged_box = hull(&boxes[i], &boxes[j]);
        keep.rule = Rule::new(
            &keep.rule.label,
            conditions(&merged_box, schema),
            keep.rule.consequents.clone(),
            round_decimals(reward, options.decimals).clamp(0.0, 1.0),
        );
        keep.nodes.extend(absorbed.nodes);
        keep.decided = total;
    }
}

/// Write a simplified rule set as a rule file, each rule followed by a comment with its
/// nodes and decisions.
pub fn render_simplified(rules: &[SimplifiedRule]) -> String {
    let mut s = format!(
        "# {} rule{} (simplified extraction; N1 is node 0)\n",
        rules.len(),
        if rules.len() == 1 { "" } else { "s" }
    );
    for r in rules {
        let nodes: Vec<String> = r.nodes.iter().map(|n| format!("N{}", n + 1)).collect();
        s += &format!(
            "{}  # decided {}; node{} {}\n",
            r.rule,
            r.decided,
            if r.nodes.len() == 1 { "" } else { "s" },
            nodes.join(" ")
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rules::parse_rules;

    fn schema() -> Schema {
        Schema::builder()
            .numeric("S", Role::State)
            .categorical("B", Role::State, &["X", "Y", "Z"])
            .categorical("Move", Role::Action, &["L", "R"])
            .build()
            .unwrap()
    }

    fn extracted(text: &str) -> Vec<ExtractedRule> {
        extracted_in(&schema(), text)
    }

    /// The rules of `text`, as if extracted from nodes 0, 1, ... exactly.
    fn extracted_in(schema: &Schema, text: &str) -> Vec<ExtractedRule> {
        parse_rules(schema, "t", text)
            .unwrap()
            .into_iter()
            .enumerate()
            .map(|(node, rule)| ExtractedRule {
                node,
                rule,
                exact: true,
                notes: vec![],
            })
            .collect()
    }

    #[test]
    fn touching_boxes_with_the_same_consequent_merge_into_their_hull() {
        let rules = extracted(
            "A: IF S in [0.2, 0.4] AND B = X THEN Move L (REWARD 0.8)\n\
             B: IF S in [0.4, 0.7] AND B = X THEN Move L (REWARD 0.9)\n\
             C: IF S in [0.5, 0.9] AND B = Y THEN Move L (REWARD 0.9)\n\
             D: IF S in [0.1, 0.5] AND B = X THEN Move R (REWARD 0.9)\n",
        );
        let options = SimplifyOptions {
            merge: true,
            ..SimplifyOptions::default()
        };
        let out = simplify(&rules, &[1, 4, 6, 2], &schema(), &options).unwrap();
        // A and B touch at 0.4 (same bearing, same move): merged under B's label (B decided
        // more), REWARD the decision-weighted mean (0.8·1 + 0.9·4) / 5 = 0.88.
        let merged = out.iter().find(|r| r.nodes.len() == 2).unwrap();
        assert_eq!(merged.nodes, vec![1, 0]);
        assert_eq!(merged.decided, 5);
        assert_eq!(
            merged.rule.to_string(),
            "B: IF S in [0.2, 0.7] AND B = X THEN Move L (REWARD = 0.88)"
        );
        // C has another bearing (no overlap), D another move: both stay. Ranked by decisions.
        let order: Vec<&str> = out.iter().map(|r| r.rule.label.as_str()).collect();
        assert_eq!(order, ["C", "B", "D"]);
    }

    #[test]
    fn bounded_attributes_merge_in_their_own_range() {
        let schema = Schema::builder()
            .numeric_within("Angle", Role::State, -0.25, 0.25)
            .categorical("Move", Role::Action, &["L", "R"])
            .build()
            .unwrap();
        let rules = extracted_in(
            &schema,
            "A: IF Angle <= -0.15 THEN Move L (REWARD 0.5)\n\
             B: IF Angle in [-0.15, -0.1] THEN Move L (REWARD 0.5)\n\
             C: IF Angle >= 0.1 THEN Move R (REWARD 0.5)\n\
             D: IF Angle in [0, 0.1] THEN Move R (REWARD 0.5)\n",
        );
        let options = SimplifyOptions {
            merge: true,
            ..SimplifyOptions::default()
        };
        // A reaches down to the range's low end (-0.25), not to 0: merged with B it is still
        // an upper bound; C and D merge into a lower bound at 0 (the range's high end is 0.25).
        let out = simplify(&rules, &[2, 1, 2, 1], &schema, &options).unwrap();
        let text: Vec<String> = out.iter().map(|r| r.rule.to_string()).collect();
        assert_eq!(
            text,
            [
                "A: IF Angle <= -0.1 THEN Move L (REWARD = 0.5)",
                "C: IF Angle >= 0 THEN Move R (REWARD = 0.5)",
            ]
        );
    }

    #[test]
    fn prune_and_top() {
        let rules = extracted(
            "A: IF S <= 0.5 THEN Move L (REWARD 0.2)\n\
             B: IF S >= 0.5 THEN Move R (REWARD 0.9)\n\
             C: IF B = Z THEN Move R (REWARD 0.7)\n",
        );
        let pruned = SimplifyOptions {
            prune_unused: true,
            ..SimplifyOptions::default()
        };
        let out = simplify(&rules, &[0, 4, 4], &schema(), &pruned).unwrap();
        // Ties on decisions are broken by REWARD.
        let labels: Vec<&str> = out.iter().map(|r| r.rule.label.as_str()).collect();
        assert_eq!(labels, ["B", "C"]);
        let top = SimplifyOptions {
            top: Some(1),
            ..SimplifyOptions::default()
        };
        assert_eq!(
            simplify(&rules, &[0, 4, 4], &schema(), &top).unwrap().len(),
            1
        );
        let bad = SimplifyOptions {
            top: Some(0),
            ..SimplifyOptions::default()
        };
        assert_eq!(
            simplify(&rules, &[], &schema(), &bad),
            Err(SimplifyError::Top)
        );
    }

    #[test]
    fn a_merge_that_spans_everything_drops_the_condition() {
        let rules = extracted(
            "A: IF S <= 0.5 AND B in {X, Y} THEN Move L (REWARD 0.5)\n\
             B: IF S >= 0.5 AND B = Z THEN Move L (REWARD 0.5)\n",
        );
        let options = SimplifyOptions {
            merge: true,
            ..SimplifyOptions::default()
        };
        // The bearing sets do not meet: no merge.
        assert_eq!(
            simplify(&rules, &[1, 1], &schema(), &options)
                .unwrap()
                .len(),
            2
        );
        let rules = extracted(
            "A: IF S <= 0.5 AND B in {X, Y} THEN Move L (REWARD 0.5)\n\
             B: IF S >= 0.5 AND B != X THEN Move L (REWARD 0.5)\n",
        );
        let out = simplify(&rules, &[1, 1], &schema(), &options).unwrap();
        assert_eq!(out.len(), 1);
        assert_eq!(
            out[0].rule.to_string(),
            "A: IF TRUE THEN Move L (REWARD = 0.5)"
        );
    }
}
