//! Rule extraction (docs/concepts/rules.md §3.5): any node read back as a rule in the same language.
//!
//! Two forms ([`ExtractOptions`]):
//!
//! - **readable** (the default, [`ExtractOptions::default`]): bounds and `REWARD` rounded to
//!   [`ExtractOptions::decimals`] (2); weights below [`ExtractOptions::zero_below`] (and
//!   subnormal ones) read as 0; a numeric side within [`ExtractOptions::dont_care_tolerance`]
//!   of the range's end left open, and a condition open on both sides (it covers the whole
//!   range) dropped as "don't care"; a categorical weight read as 1 from
//!   [`ExtractOptions::category_threshold`] (0.5) on, and a slot read as all ones dropped
//!   (every value matches). Short rules that insert to approximately the node; how well they
//!   reproduce the network's decisions is measured by [`crate::agent::fidelity`].
//! - **exact** ([`ExtractOptions::exact`]): the rule translates back to the node's weights
//!   whenever the language can say so, bit for bit:
//!
//! | slot weights | written |
//! |---|---|
//! | numeric `(0, 0)` (spans [0, 1]) | omitted |
//! | numeric `(v, 1 − v)` | `= v` (so `(0, 1)`, the paper's `!= 1`, is written `= 0`) |
//! | numeric `(a, 0)` | `>= a` |
//! | numeric `(0, 1 − b)` | `<= b` |
//! | numeric `(a, 1 − b)` | `in [a, b]` |
//! | categorical all zeros | omitted |
//! | categorical one-hot | `= v` |
//! | categorical ones on all values but one (three values or more) | `!= v` |
//! | categorical other 0/1 patterns | `in {u, v, ...}` |
//! | categorical fractional weights (slow learning) | rounded to 0/1 at 0.5, marked inexact |
//! | action slot | the arg-max value (ties: the first), marked inexact unless one-hot |
//! | reward `(p, 1 − p)` | `REWARD p`; other reward weights: the node's Q, marked inexact |
//!
//! In the exact form numbers are written with at most [`ExtractOptions::decimals`] decimals
//! (trailing zeros trimmed) when that gives back exactly the same weight, otherwise with as
//! many digits as the `f32` needs. So the nodes of a network that only had rules inserted
//! extract to rules that translate to the very same weights. Every [`ExtractedRule`] says
//! whether its rule is exact (checked by translating it back) and, in the exact form, notes
//! what was approximated.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::art::{ArtError, FusionArt};
use crate::channels::{ACTION, QReadout, REWARD, STATE};

use super::rule::{Condition, Consequent, Rule, Test, Value, write_number};
use super::schema::{Attribute, Bounds, Kind, Role, Schema};
use super::translate::{SchemaMismatch, check_fit};

/// How extracted rules are written (see the [module docs](self)); check with
/// [`ExtractOptions::check`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExtractOptions {
    /// The exact form (true) or the readable one (false, the default).
    pub exact: bool,
    /// Readable: bounds and `REWARD` are rounded to this many decimals (2). Exact: numbers
    /// get at most this many decimals when that keeps the weight exact (3).
    pub decimals: u32,
    /// Exact form only: when no short decimal gives the weight back, write every digit the
    /// `f32` needs (true) or round to `decimals` anyway (false: shorter, inexact).
    pub all_digits: bool,
    /// Readable: a lower bound at most this, or an upper bound at least 1 minus this, is left
    /// open; a condition open on both sides covers the whole range and is dropped (0.05).
    pub dont_care_tolerance: f32,
    /// Readable: a categorical weight at or above this reads as 1, below as 0 (0.5).
    pub category_threshold: f32,
    /// Readable: a weight below this (subnormal ones included) reads as 0 (0.001).
    pub zero_below: f32,
    /// Readable: round a box's bounds outwards (lower down, upper up), so that every state in
    /// the node's box is in the rule's (true), or to the nearest (false, the default).
    pub widen_bounds: bool,
    /// How a node's Q is read when its reward weights are not complement coded (for
    /// complement-coded weights `(p, 1 − p)` every read-out gives `p`).
    pub q_readout: QReadout,
}

impl Default for ExtractOptions {
    /// The readable form.
    fn default() -> Self {
        Self {
            exact: false,
            decimals: 2,
            all_digits: true,
            dont_care_tolerance: 0.05,
            category_threshold: 0.5,
            zero_below: 0.001,
            widen_bounds: false,
            q_readout: QReadout::First,
        }
    }
}

/// Extraction options out of range.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ExtractOptionsError {
    /// `decimals` above 12.
    #[error("decimals must be at most 12, got {0}")]
    Decimals(u32),
    /// `dont_care_tolerance` not in [0, 0.5).
    #[error("dont_care_tolerance must be in [0, 0.5), got {0}")]
    DontCareTolerance(f32),
    /// `category_threshold` not in (0, 1].
    #[error("category_threshold must be in (0, 1], got {0}")]
    CategoryThreshold(f32),
    /// `zero_below` not in [0, 0.5).
    #[error("zero_below must be in [0, 0.5), got {0}")]
    ZeroBelow(f32),
}

impl ExtractOptions {
    /// The exact form: 3 decimals when exact, every digit otherwise, nothing dropped.
    pub fn exact() -> Self {
        Self {
            exact: true,
            decimals: 3,
            ..Self::default()
        }
    }

    /// Check the options (the ranges above; NaN is refused).
    pub fn check(&self) -> Result<(), ExtractOptionsError> {
        if self.decimals > 12 {
            return Err(ExtractOptionsError::Decimals(self.decimals));
        }
        if !(0.0..0.5).contains(&self.dont_care_tolerance) {
            return Err(ExtractOptionsError::DontCareTolerance(
                self.dont_care_tolerance,
            ));
        }
        if !(self.category_threshold > 0.0 && self.category_threshold <= 1.0) {
            return Err(ExtractOptionsError::CategoryThreshold(
                self.category_threshold,
            ));
        }
        if !(0.0..0.5).contains(&self.zero_below) {
            return Err(ExtractOptionsError::ZeroBelow(self.zero_below));
        }
        Ok(())
    }
}

/// `x` rounded down (`up` false) or up to `decimals` decimals; a hair (10⁻⁴ of the last
/// decimal) of float noise is forgiven, so 0.29 stored as 0.28999999 stays 0.29.
fn round_decimals_directed(x: f32, decimals: u32, up: bool) -> f32 {
    let scale = 10f64.powi(decimals.min(12) as i32);
    let scaled = f64::from(x) * scale;
    let r = if up {
        (scaled - 1e-4).ceil()
    } else {
        (scaled + 1e-4).floor()
    };
    round_decimals((r / scale) as f32, decimals)
}

/// `x` rounded to `decimals` decimals (as written in decimal, then read back as `f32`).
pub(crate) fn round_decimals(x: f32, decimals: u32) -> f32 {
    let d = decimals.min(12) as usize;
    format!("{x:.d$}").parse().unwrap_or(x)
}

/// A node read back as a rule.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtractedRule {
    /// The node.
    pub node: usize,
    /// The rule, labelled `N1`, `N2`, ... after the node (index + 1).
    pub rule: Rule,
    /// Whether the rule translates back to exactly the node's weights.
    pub exact: bool,
    /// What was approximated, when something was.
    pub notes: Vec<String>,
}

/// Why extraction failed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ExtractError {
    /// The schema does not fit the network.
    #[error(transparent)]
    Schema(#[from] SchemaMismatch),
    /// A network error (e.g. no such node).
    #[error(transparent)]
    Art(#[from] ArtError),
    /// The options are out of range.
    #[error(transparent)]
    Options(#[from] ExtractOptionsError),
}

/// Pick the number to write for `value` (in `range`, the attribute's units): the fewest
/// decimals (up to `options.decimals`) whose `f32` passes `ok`, else `value` itself or a
/// neighbour within a few ulps that passes, else (inexact) `value` rounded as the options
/// say. Returns the number and whether it passes.
fn pick(
    value: f32,
    range: Bounds,
    ok: impl Fn(f32) -> bool,
    options: &ExtractOptions,
) -> (f32, bool) {
    let value = if value == 0.0 { 0.0 } else { value };
    let decimals = options.decimals.min(12) as usize;
    for d in 0..=decimals {
        if let Ok(x) = format!("{value:.d$}").parse::<f32>()
            && ok(x)
        {
            return (x, true);
        }
    }
    if options.all_digits {
        let mut up = value;
        let mut down = value;
        for _ in 0..=8 {
            for x in [up, down] {
                if range.contains(x) && ok(x) {
                    return (x, true);
                }
            }
            up = up.next_up();
            down = down.next_down();
        }
        (value, false)
    } else {
        let x = format!("{value:.decimals$}")
            .parse::<f32>()
            .unwrap_or(value);
        (x, ok(x))
    }
}

fn fmt_weights(w: &[f32]) -> String {
    let mut s = String::from("(");
    for (i, v) in w.iter().enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        let _ = write_number(&mut s, *v);
    }
    s.push(')');
    s
}

fn numeric_condition(
    attr: &Attribute,
    w0: f32,
    w1: f32,
    options: &ExtractOptions,
    notes: &mut Vec<String>,
) -> Option<Test> {
    let name = &attr.name;
    if w0 == 0.0 && w1 == 0.0 {
        return None;
    }
    // The box [a, b] = [w0, 1 − w1] in [0, 1], written in the attribute's units; b must give
    // back w1 as 1 − b.
    let range = attr.range();
    let (a, a_ok) = pick(
        range.from_unit(w0),
        range,
        |x| range.to_unit(x) == w0,
        options,
    );
    let (b, b_ok) = pick(
        range.from_unit(1.0 - w1),
        range,
        |x| 1.0 - range.to_unit(x) == w1,
        options,
    );
    let (test, ok) = if w1 == 1.0 - w0 {
        (Test::Is(Value::Number(a)), a_ok)
    } else if w0 > 1.0 - w1 {
        notes.push(format!(
            "{name}: the node's box {} is empty (lower bound above upper bound); written with the bounds swapped",
            fmt_weights(&[w0, w1])
        ));
        (Test::Within { low: b, high: a }, true)
    } else if w1 == 0.0 {
        (Test::AtLeast(a), a_ok)
    } else if w0 == 0.0 {
        (Test::AtMost(b), b_ok)
    } else {
        (Test::Within { low: a, high: b }, a_ok && b_ok)
    };
    if !ok && options.all_digits {
        notes.push(format!(
            "{name}: the weights {} cannot be written exactly (no f32 b gives 1 − b = {} exactly); the nearest bound is written",
            fmt_weights(&[w0, w1]),
            w1
        ));
    } else if !ok {
        notes.push(format!("{name}: rounded to {} decimals", options.decimals));
    }
    Some(test)
}

/// A weight as the readable form reads it: below `zero_below` (subnormals included) it is 0.
fn readable_weight(w: f32, options: &ExtractOptions) -> f32 {
    if w < options.zero_below || w.is_subnormal() {
        0.0
    } else {
        w
    }
}

fn readable_numeric_condition(
    attr: &Attribute,
    w0: f32,
    w1: f32,
    options: &ExtractOptions,
    notes: &mut Vec<String>,
) -> Option<Test> {
    let (w0, w1) = (readable_weight(w0, options), readable_weight(w1, options));
    let tol = options.dont_care_tolerance;
    // Rounded in the attribute's units; the don't-care test is on the unit scale.
    let range = attr.range();
    let (low, high) = (range.from_unit(w0), range.from_unit(1.0 - w1));
    let (a, b) = if options.widen_bounds {
        (
            round_decimals_directed(low, options.decimals, false),
            round_decimals_directed(high, options.decimals, true),
        )
    } else {
        (
            round_decimals(low, options.decimals),
            round_decimals(high, options.decimals),
        )
    };
    if a > b {
        notes.push(format!(
            "{}: the node's box [{a}, {b}] is empty (lower bound above upper bound); written with the bounds swapped",
            attr.name
        ));
        return Some(Test::Within { low: b, high: a });
    }
    let (open_low, open_high) = (range.to_unit(a) <= tol, range.to_unit(b) >= 1.0 - tol);
    match (open_low, open_high) {
        (true, true) => None,
        (true, false) => Some(Test::AtMost(b)),
        (false, true) => Some(Test::AtLeast(a)),
        (false, false) if a == b => Some(Test::Is(Value::Number(a))),
        (false, false) => Some(Test::Within { low: a, high: b }),
    }
}

/// A categorical slot: weights from `threshold` on read as 1. The exact form notes weights
/// that are not 0/1 (threshold 0.5); the readable form also drops an all-ones slot (every
/// value matches).
fn categorical_condition(
    attr: &Attribute,
    values: &[String],
    w: &[f32],
    options: &ExtractOptions,
    notes: &mut Vec<String>,
) -> Option<Test> {
    let threshold = if options.exact {
        0.5
    } else {
        options.category_threshold
    };
    let binary = w.iter().all(|&v| v == 0.0 || v == 1.0);
    if !binary && options.exact {
        notes.push(format!(
            "{}: weights {} are not 0/1; rounded at 0.5",
            attr.name,
            fmt_weights(w)
        ));
    }
    let ones: Vec<usize> = (0..w.len())
        .filter(|&i| w.get(i).is_some_and(|&v| v >= threshold))
        .collect();
    let name = |i: usize| values.get(i).cloned().unwrap_or_default();
    match ones.len() {
        0 => None,
        n if n == values.len() && !options.exact => None,
        1 => ones.first().map(|&i| Test::Is(Value::Category(name(i)))),
        n if n + 1 == values.len() && values.len() >= 3 => (0..values.len())
            .find(|i| !ones.contains(i))
            .map(|i| Test::IsNot(Value::Category(name(i)))),
        _ => Some(Test::OneOf(ones.into_iter().map(name).collect())),
    }
}

fn argmax(w: &[f32]) -> usize {
    let mut best = 0;
    for (i, &v) in w.iter().enumerate() {
        if w.get(best).is_some_and(|&b| v > b) {
            best = i;
        }
    }
    best
}

fn consequent(
    attr: &Attribute,
    w: &[f32],
    options: &ExtractOptions,
    notes: &mut Vec<String>,
) -> Value {
    match &attr.kind {
        Kind::Numeric => {
            let (w0, w1) = (
                w.first().copied().unwrap_or(0.0),
                w.get(1).copied().unwrap_or(0.0),
            );
            if w1 != 1.0 - w0 && options.exact {
                notes.push(format!(
                    "{}: weights {} are not complement coded; wrote the first",
                    attr.name,
                    fmt_weights(w)
                ));
            }
            let range = attr.range();
            if !options.exact {
                return Value::Number(round_decimals(
                    range.from_unit(readable_weight(w0, options)),
                    options.decimals,
                ));
            }
            let (v, ok) = pick(
                range.from_unit(w0),
                range,
                |x| range.to_unit(x) == w0,
                options,
            );
            if !ok {
                notes.push(format!(
                    "{}: rounded to {} decimals",
                    attr.name, options.decimals
                ));
            }
            Value::Number(v)
        }
        Kind::Categorical(values) => {
            let i = argmax(w);
            let one_hot = w
                .iter()
                .enumerate()
                .all(|(j, &v)| v == if j == i { 1.0 } else { 0.0 });
            if !one_hot && options.exact {
                notes.push(format!(
                    "{}: weights {} are not one-hot; wrote the arg-max",
                    attr.name,
                    fmt_weights(w)
                ));
            }
            Value::Category(values.get(i).cloned().unwrap_or_default())
        }
    }
}

fn slot<'w>(weights: &'w [f32], attr: &Attribute) -> &'w [f32] {
    weights
        .get(attr.offset..attr.offset + attr.width())
        .unwrap_or_default()
}

/// The conditions a node's state weights read back as (an attribute whose slot says "any
/// value" gives none).
fn conditions_of(
    schema: &Schema,
    state: &[f32],
    options: &ExtractOptions,
    notes: &mut Vec<String>,
) -> Vec<Condition> {
    let mut conditions = Vec::new();
    for attr in schema.attributes_of(Role::State) {
        let w = slot(state, attr);
        let (w0, w1) = (
            w.first().copied().unwrap_or(0.0),
            w.get(1).copied().unwrap_or(0.0),
        );
        let test = match &attr.kind {
            Kind::Numeric if options.exact => numeric_condition(attr, w0, w1, options, notes),
            Kind::Numeric => readable_numeric_condition(attr, w0, w1, options, notes),
            Kind::Categorical(values) => categorical_condition(attr, values, w, options, notes),
        };
        if let Some(test) = test {
            conditions.push(Condition {
                attribute: attr.name.clone(),
                test,
            });
        }
    }
    conditions
}

/// The REWARD a node's reward weights read back as.
fn reward_factor(reward: &[f32], options: &ExtractOptions, notes: &mut Vec<String>) -> f32 {
    let (r0, r1) = (
        reward.first().copied().unwrap_or(0.0),
        reward.get(1).copied().unwrap_or(0.0),
    );
    if !options.exact {
        let q = if r1 == 1.0 - r0 {
            r0
        } else {
            options.q_readout.q(r0, r1).clamp(0.0, 1.0)
        };
        round_decimals(readable_weight(q, options), options.decimals)
    } else if r1 == 1.0 - r0 {
        let (p, ok) = pick(r0, Bounds::UNIT, |x| x == r0, options);
        if !ok {
            notes.push(format!("REWARD: rounded to {} decimals", options.decimals));
        }
        p
    } else {
        let q = options.q_readout.q(r0, r1).clamp(0.0, 1.0);
        notes.push(format!(
            "reward weights {} are not complement coded; REWARD is the node's Q",
            fmt_weights(reward)
        ));
        pick(q, Bounds::UNIT, |x| x == q, options).0
    }
}

/// Read node `node` back as a rule (see the [module docs](self)).
pub fn extract_node(
    network: &FusionArt,
    schema: &Schema,
    node: usize,
    options: &ExtractOptions,
) -> Result<ExtractedRule, ExtractError> {
    check_fit(schema, network)?;
    options.check()?;
    let state = network.weights(node, STATE)?;
    let action = network.weights(node, ACTION)?;
    let reward = network.weights(node, REWARD)?;
    let mut notes = Vec::new();
    let conditions = conditions_of(schema, &state, options, &mut notes);
    let consequents = schema
        .attributes_of(Role::Action)
        .map(|attr| Consequent {
            attribute: attr.name.clone(),
            value: consequent(attr, slot(&action, attr), options, &mut notes),
        })
        .collect();
    let reward_factor = reward_factor(&reward, options, &mut notes);
    let rule = Rule::new(
        &format!("N{}", node + 1),
        conditions,
        consequents,
        reward_factor,
    );
    let exact = match rule.translate(schema) {
        Ok(t) => t.state == state && t.action == action && t.reward[..] == reward[..],
        Err(e) => {
            notes.push(format!("the rule does not translate: {e}"));
            false
        }
    };
    if !exact && notes.is_empty() && options.exact {
        notes.push("the rule does not translate back to exactly the node's weights".into());
    }
    Ok(ExtractedRule {
        node,
        rule,
        exact,
        notes,
    })
}

/// Read every node of a network back as a rule, in node order.
pub fn extract_network(
    network: &FusionArt,
    schema: &Schema,
    options: &ExtractOptions,
) -> Result<Vec<ExtractedRule>, ExtractError> {
    check_fit(schema, network)?;
    (0..network.node_count())
        .map(|j| extract_node(network, schema, j, options))
        .collect()
}

/// Write extracted rules as a rule file: a header comment, then one rule per line; the notes
/// of a rule (the exact form notes every approximation) follow it as a comment on the same
/// line.
pub fn render_rules(rules: &[ExtractedRule]) -> String {
    let mut s = format!(
        "# {} rule{} extracted from the network's nodes (N1 is node 0)\n",
        rules.len(),
        if rules.len() == 1 { "" } else { "s" }
    );
    for r in rules {
        s.push_str(&r.rule.to_string());
        if !r.notes.is_empty() {
            s.push_str(if r.exact {
                "  # note: "
            } else {
                "  # inexact: "
            });
            s.push_str(&r.notes.join("; ").replace('\n', " "));
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pick_prefers_short_decimals_that_give_the_weight_back() {
        let options = ExtractOptions::exact();
        // The upper bound of `<= 0.3`: 1 − 0.3 is rounded in f32, yet "0.3" gives it back.
        let w1 = 1.0f32 - 0.3;
        assert_eq!(
            pick(1.0 - w1, Bounds::UNIT, |x| 1.0 - x == w1, &options),
            (0.3, true)
        );
        assert_eq!(pick(0.5, Bounds::UNIT, |x| x == 0.5, &options), (0.5, true));
        // No short decimal: every digit.
        let v = 0.123_456_79f32;
        assert_eq!(pick(v, Bounds::UNIT, |x| x == v, &options), (v, true));
        // Rounding on request.
        let rounded = ExtractOptions {
            all_digits: false,
            ..options
        };
        assert_eq!(pick(v, Bounds::UNIT, |x| x == v, &rounded), (0.123, false));
    }

    #[test]
    fn categorical_patterns() {
        let attr = Attribute {
            name: "B".into(),
            role: Role::State,
            kind: Kind::Categorical(vec!["X".into(), "Y".into(), "Z".into()]),
            offset: 0,
            bounds: None,
        };
        let values = ["X".to_string(), "Y".into(), "Z".into()];
        let mut notes = Vec::new();
        let exact = ExtractOptions::exact();
        let mut test = |w: &[f32]| categorical_condition(&attr, &values, w, &exact, &mut notes);
        assert_eq!(test(&[0.0, 0.0, 0.0]), None);
        assert_eq!(
            test(&[0.0, 1.0, 0.0]),
            Some(Test::Is(Value::Category("Y".into())))
        );
        assert_eq!(
            test(&[1.0, 0.0, 1.0]),
            Some(Test::IsNot(Value::Category("Y".into())))
        );
        assert_eq!(
            test(&[1.0, 1.0, 1.0]),
            Some(Test::OneOf(vec!["X".into(), "Y".into(), "Z".into()]))
        );
        assert_eq!(
            test(&[0.2, 0.7, 0.0]),
            Some(Test::Is(Value::Category("Y".into())))
        );
        assert_eq!(notes.len(), 1);
    }

    #[test]
    fn readable_numeric_conditions() {
        let attr = Attribute {
            name: "S".into(),
            role: Role::State,
            kind: Kind::Numeric,
            offset: 0,
            bounds: None,
        };
        let options = ExtractOptions::default();
        let mut notes = Vec::new();
        let mut test =
            |w0: f32, w1: f32| readable_numeric_condition(&attr, w0, w1, &options, &mut notes);
        // [0.0625, 0.61378205] → rounded to 2 decimals.
        assert_eq!(
            test(0.0625, 1.0 - 0.613_782_05),
            Some(Test::Within {
                low: 0.06,
                high: 0.61
            })
        );
        // Within the tolerance of both ends: don't care.
        assert_eq!(test(0.04, 0.03), None);
        // A subnormal lower bound is 0, so the side is open.
        assert_eq!(test(2.87e-41, 0.5), Some(Test::AtMost(0.5)));
        assert_eq!(test(0.3, 1e-30), Some(Test::AtLeast(0.3)));
        assert_eq!(test(0.25, 0.75), Some(Test::Is(Value::Number(0.25))));
        assert!(notes.is_empty());
        let wide = ExtractOptions {
            widen_bounds: true,
            ..ExtractOptions::default()
        };
        assert_eq!(
            readable_numeric_condition(&attr, 0.0625, 1.0 - 0.613_782_05, &wide, &mut notes),
            Some(Test::Within {
                low: 0.06,
                high: 0.62
            })
        );
        // Float noise is forgiven: 1 − 0.71 in f32 gives back 0.71, not 0.72.
        assert_eq!(
            readable_numeric_condition(&attr, 0.29, 1.0 - 0.71, &wide, &mut notes),
            Some(Test::Within {
                low: 0.29,
                high: 0.71
            })
        );
    }

    #[test]
    fn readable_categorical_uses_the_threshold_and_drops_all_ones() {
        let attr = Attribute {
            name: "B".into(),
            role: Role::State,
            kind: Kind::Categorical(vec!["X".into(), "Y".into(), "Z".into()]),
            offset: 0,
            bounds: None,
        };
        let values = ["X".to_string(), "Y".into(), "Z".into()];
        let options = ExtractOptions {
            category_threshold: 0.3,
            ..ExtractOptions::default()
        };
        let mut notes = Vec::new();
        let mut test = |w: &[f32]| categorical_condition(&attr, &values, w, &options, &mut notes);
        assert_eq!(
            test(&[0.2, 0.7, 0.0]),
            Some(Test::Is(Value::Category("Y".into())))
        );
        assert_eq!(
            test(&[0.35, 0.7, 0.0]),
            Some(Test::IsNot(Value::Category("Z".into())))
        );
        assert_eq!(test(&[1.0, 1.0, 0.9]), None);
        assert!(notes.is_empty());
    }

    #[test]
    fn options_are_checked() {
        let bad = ExtractOptions {
            dont_care_tolerance: 0.5,
            ..ExtractOptions::default()
        };
        assert_eq!(
            bad.check(),
            Err(ExtractOptionsError::DontCareTolerance(0.5))
        );
        let nan = ExtractOptions {
            category_threshold: f32::NAN,
            ..ExtractOptions::default()
        };
        assert!(nan.check().is_err());
        assert!(ExtractOptions::default().check().is_ok());
        assert!(ExtractOptions::exact().check().is_ok());
    }
}
