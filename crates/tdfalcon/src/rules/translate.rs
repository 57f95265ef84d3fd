//! Translation of rules into FALCON's channel vectors (docs/concepts/rules.md §3.3, the paper's equation 6
//! extended to boxes).
//!
//! Every attribute occupies its slot of the channel given by the [`Schema`]; a slot the rule
//! does not mention stays all zeros, a wildcard (it adds nothing to `|x ∧ w|` nor to `|w|`,
//! and stays zero under fast learning).
//!
//! | written | numeric slot | categorical slot |
//! |---|---|---|
//! | (not mentioned) | `(0, 0)` | all zeros |
//! | `= v` | `(v, 1 − v)` | one-hot of `v` |
//! | `!= 1` | `(0, m)` (paper: `m = 1`, so `(0, 1)`) | — |
//! | `!= 0` | `(m, 0)` (paper: `(1, 0)`) | — |
//! | `!= v` | only `!= 0` and `!= 1` | ones on every value but `v` |
//! | `in [a, b]` | `(a, 1 − b)` | — |
//! | `<= b` | `(0, 1 − b)` | — |
//! | `>= a` | `(a, 0)` | — |
//! | `in {u, v}` | — | ones on the listed values |
//!
//! `m` is [`TranslateOptions::not_equal_margin`] (1 by default, the paper's translation):
//! `!= 1` reads as `<= 1 − m` and `!= 0` as `>= m`. Consequents are one-hot (categorical) or
//! `(v, 1 − v)` (numeric); `REWARD p` is `(p, 1 − p)`.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::art::FusionArt;

use super::rule::{Condition, Consequent, Rule, Test, Value};
use super::schema::{Attribute, Kind, Role, Schema};

/// A rule as FALCON's three channel vectors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TranslatedRule {
    /// The state channel (the antecedent), `schema.state_width()` elements.
    pub state: Vec<f32>,
    /// The action channel (the consequents), `schema.action_width()` elements.
    pub action: Vec<f32>,
    /// The reward channel `(p, 1 − p)`.
    pub reward: [f32; 2],
}

impl TranslatedRule {
    /// The three channels as a network input (state, action, reward).
    pub fn input(&self) -> [Option<&[f32]>; 3] {
        [Some(&self.state), Some(&self.action), Some(&self.reward)]
    }
}

/// Options of the translation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TranslateOptions {
    /// `m` in [0, 1]: numeric `!= 1` becomes `<= 1 − m`, i.e. `(0, m)`, and `!= 0` becomes
    /// `>= m`, i.e. `(m, 0)`. The paper's translation is `m = 1` (the default): `!= 1` is
    /// `(0, 1)`, the point 0. docs/concepts/td-falcon.md §2.4 item 4 notes that a real sonar reading is never 0, so
    /// such a slot only partly matches it; a smaller margin (e.g. 0.5 for the minefield's
    /// sonar, whose readings below 1 are at most 0.5) covers the readings the rule means.
    pub not_equal_margin: f32,
}

impl TranslateOptions {
    /// Check the options: [`TranslateOptions::not_equal_margin`] in [0, 1].
    pub fn check(&self) -> Result<(), TranslateError> {
        let margin = positive_zero(self.not_equal_margin);
        if (0.0..=1.0).contains(&margin) {
            Ok(())
        } else {
            Err(TranslateError::Margin(margin))
        }
    }
}

impl Default for TranslateOptions {
    fn default() -> Self {
        Self {
            not_equal_margin: 1.0,
        }
    }
}

fn list(names: &[String]) -> String {
    names.join(", ")
}

/// Why a rule does not fit a schema. The parser reports the same problems with their place in
/// the file ([`crate::rules::RuleError`]).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TranslateError {
    /// The schema has no such attribute (on the side of `THEN` where it was written).
    #[error("unknown attribute `{attribute}` (expected one of {})", list(.expected))]
    UnknownAttribute {
        /// The name written.
        attribute: String,
        /// The attributes allowed there.
        expected: Vec<String>,
    },
    /// A categorical attribute has no such value.
    #[error(
        "unknown value `{value}` for attribute `{attribute}` (expected one of {})",
        list(.expected)
    )]
    UnknownValue {
        /// The attribute.
        attribute: String,
        /// The value written.
        value: String,
        /// The attribute's values.
        expected: Vec<String>,
    },
    /// A name given to a numeric attribute.
    #[error(
        "`{value}` is not a value of numeric attribute `{attribute}` (expected a number in [0, 1])"
    )]
    NotANumber {
        /// The attribute.
        attribute: String,
        /// The name written.
        value: String,
    },
    /// A number outside the attribute's range (or NaN): [0, 1], or its declared bounds.
    #[error("value {value} for attribute `{attribute}` is outside [{low}, {high}]")]
    OutOfRange {
        /// The attribute.
        attribute: String,
        /// The value.
        value: f32,
        /// The lowest value allowed.
        low: f32,
        /// The highest value allowed.
        high: f32,
    },
    /// `in [a, b]` with `a > b`.
    #[error(
        "empty range [{low}, {high}] for attribute `{attribute}`: the lower bound is above the upper bound"
    )]
    EmptyRange {
        /// The attribute.
        attribute: String,
        /// Lower bound.
        low: f32,
        /// Upper bound.
        high: f32,
    },
    /// A reward outside [0, 1] (or NaN).
    #[error("REWARD {value} is outside [0, 1]")]
    RewardOutOfRange {
        /// The reward.
        value: f32,
    },
    /// A confidence outside (0, 1) (or NaN).
    #[error(
        "CONFIDENCE {value} is outside (0, 1): a rule's confidence is a probability strictly between 0 and 1"
    )]
    ConfidenceOutOfRange {
        /// The confidence.
        value: f32,
    },
    /// A state attribute after `THEN` or an action attribute before it.
    #[error("{}", wrong_channel(.attribute, *.role))]
    WrongChannel {
        /// The attribute.
        attribute: String,
        /// Its channel.
        role: Role,
    },
    /// Two conditions on one attribute.
    #[error(
        "attribute `{attribute}` is tested twice in one rule (write one test, e.g. `{attribute} in [a, b]`)"
    )]
    DuplicateCondition {
        /// The attribute.
        attribute: String,
    },
    /// Two consequents for one action attribute.
    #[error("action attribute `{attribute}` is given twice in one rule")]
    DuplicateConsequent {
        /// The attribute.
        attribute: String,
    },
    /// An action attribute without a consequent.
    #[error(
        "no value for action attribute `{attribute}` (a rule gives one value per action attribute)"
    )]
    MissingConsequent {
        /// The attribute.
        attribute: String,
    },
    /// A test the attribute's kind does not allow (`<=` on a categorical attribute, `!= 0.5`
    /// on a numeric one, ...).
    #[error("{message}")]
    Unsupported {
        /// The attribute.
        attribute: String,
        /// What is wrong.
        message: String,
    },
    /// [`TranslateOptions::not_equal_margin`] outside [0, 1].
    #[error("not-equal margin {0} is outside [0, 1]")]
    Margin(f32),
}

/// The schema does not fit a network's channels (FALCON needs state, action and a reward
/// channel of width 2, with the schema's widths).
#[derive(Debug, Error, Clone, PartialEq, Eq)]
#[error(
    "the schema needs channels of widths [{state}, {action}, 2] (state, action, reward), the network has {network:?}"
)]
pub struct SchemaMismatch {
    /// The schema's state width.
    pub state: usize,
    /// The schema's action width.
    pub action: usize,
    /// The network's channel widths.
    pub network: Vec<usize>,
}

/// Check that a network has the channels a schema translates to.
pub(crate) fn check_fit(schema: &Schema, network: &FusionArt) -> Result<(), SchemaMismatch> {
    let network: Vec<usize> = network
        .params()
        .channels()
        .iter()
        .map(|c| c.width)
        .collect();
    if network == [schema.state_width(), schema.action_width(), 2] {
        Ok(())
    } else {
        Err(SchemaMismatch {
            state: schema.state_width(),
            action: schema.action_width(),
            network,
        })
    }
}

fn wrong_channel(attribute: &str, role: Role) -> String {
    match role {
        Role::State => {
            format!("`{attribute}` is a state attribute: it belongs in the IF part, not after THEN")
        }
        Role::Action => format!(
            "`{attribute}` is an action attribute: it belongs after THEN, not in the IF part"
        ),
    }
}

fn close_match<'a>(written: &str, candidates: &'a [String]) -> Option<&'a String> {
    candidates.iter().find(|c| c.eq_ignore_ascii_case(written))
}

impl TranslateError {
    /// A hint for the user, when one helps (e.g. a name that differs only in case).
    pub fn help(&self) -> Option<String> {
        match self {
            TranslateError::UnknownAttribute {
                attribute,
                expected,
            } => close_match(attribute, expected)
                .map(|c| format!("did you mean `{c}`? (names are case-sensitive)")),
            TranslateError::UnknownValue {
                value, expected, ..
            } => close_match(value, expected)
                .map(|c| format!("did you mean `{c}`? (names are case-sensitive)")),
            TranslateError::DuplicateCondition { .. } => {
                Some("every condition of a rule must hold; one test per attribute".into())
            }
            _ => None,
        }
    }
}

/// Which part of a condition or consequent a problem is in (for the parser's carets).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Part {
    /// The attribute name.
    Attribute,
    /// The operator.
    Operator,
    /// The `i`-th value (0 for a single value; 0 and 1 for the bounds of a range; `i` for a
    /// set's `i`-th member).
    Value(usize),
    /// From the first value to the last.
    Values,
}

pub(crate) type Fault = (TranslateError, Part);

fn names<'a>(attrs: impl Iterator<Item = &'a Attribute>) -> Vec<String> {
    attrs.map(|a| a.name.clone()).collect()
}

/// Look an attribute up for one side of `THEN`.
pub(crate) fn lookup<'s>(
    schema: &'s Schema,
    name: &str,
    role: Role,
) -> Result<&'s Attribute, TranslateError> {
    match schema.attribute(name) {
        Some(a) if a.role == role => Ok(a),
        Some(a) => Err(TranslateError::WrongChannel {
            attribute: a.name.clone(),
            role: a.role,
        }),
        None => Err(TranslateError::UnknownAttribute {
            attribute: name.to_string(),
            expected: names(schema.attributes_of(role)),
        }),
    }
}

/// `-0` is read as `0`, so that no negative zero reaches the weights.
fn positive_zero(v: f32) -> f32 {
    if v == 0.0 { 0.0 } else { v }
}

/// A number written for a numeric attribute, checked against its range and mapped to [0, 1].
fn unit(attr: &Attribute, v: f32, part: Part) -> Result<f32, Fault> {
    let range = attr.range();
    if range.contains(v) {
        Ok(positive_zero(range.to_unit(v)))
    } else {
        Err((
            TranslateError::OutOfRange {
                attribute: attr.name.clone(),
                value: v,
                low: range.low,
                high: range.high,
            },
            part,
        ))
    }
}

fn category(attr: &Attribute, values: &[String], value: &str, part: Part) -> Result<usize, Fault> {
    values.iter().position(|v| v == value).ok_or_else(|| {
        (
            TranslateError::UnknownValue {
                attribute: attr.name.clone(),
                value: value.to_string(),
                expected: values.to_vec(),
            },
            part,
        )
    })
}

/// A number where a categorical attribute needs one of its values.
fn number_for_category(attr: &Attribute, values: &[String], n: f32) -> Fault {
    (
        TranslateError::UnknownValue {
            attribute: attr.name.clone(),
            value: n.to_string(),
            expected: values.to_vec(),
        },
        Part::Value(0),
    )
}

fn unsupported(attr: &Attribute, message: String) -> Fault {
    (
        TranslateError::Unsupported {
            attribute: attr.name.clone(),
            message,
        },
        Part::Operator,
    )
}

/// The slot of a checked condition: what to write at the attribute's offset.
pub(crate) enum Slot {
    /// A numeric pair.
    Pair(f32, f32),
    /// A categorical pattern: ones on these indices.
    Ones(Vec<usize>),
}

/// Check one condition against the schema and compute its slot.
pub(crate) fn check_condition<'s>(
    schema: &'s Schema,
    condition: &Condition,
    margin: f32,
) -> Result<(&'s Attribute, Slot), Fault> {
    let attr =
        lookup(schema, &condition.attribute, Role::State).map_err(|e| (e, Part::Attribute))?;
    let slot = match &attr.kind {
        Kind::Numeric => numeric_slot(attr, &condition.test, margin)?,
        Kind::Categorical(values) => categorical_slot(attr, values, &condition.test)?,
    };
    Ok((attr, slot))
}

/// The slot of a condition `test` on the numeric attribute `attr`.
fn numeric_slot(attr: &Attribute, test: &Test, margin: f32) -> Result<Slot, Fault> {
    let name = &attr.name;
    Ok(match test {
        Test::Is(Value::Number(v)) => {
            let v = unit(attr, *v, Part::Value(0))?;
            Slot::Pair(v, 1.0 - v)
        }
        Test::IsNot(Value::Number(written)) => {
            let v = unit(attr, *written, Part::Value(0))?;
            let range = attr.range();
            if v == 1.0 {
                // Exactly `<= 1 − m`, so that extraction can write the slot back.
                Slot::Pair(0.0, 1.0 - (1.0 - margin))
            } else if v == 0.0 {
                Slot::Pair(margin, 0.0)
            } else {
                return Err(unsupported(
                    attr,
                    format!(
                        "`{name} != {written}` cannot be translated: on a numeric attribute only `!= {}` and `!= {}` are boxes (use `<=`, `>=` or `in [a, b]`)",
                        range.low, range.high
                    ),
                ));
            }
        }
        Test::Is(Value::Category(c)) | Test::IsNot(Value::Category(c)) => {
            return Err((
                TranslateError::NotANumber {
                    attribute: name.clone(),
                    value: c.clone(),
                },
                Part::Value(0),
            ));
        }
        Test::Within { low, high } => {
            let a = unit(attr, *low, Part::Value(0))?;
            let b = unit(attr, *high, Part::Value(1))?;
            if low > high {
                return Err((
                    TranslateError::EmptyRange {
                        attribute: name.clone(),
                        low: *low,
                        high: *high,
                    },
                    Part::Values,
                ));
            }
            Slot::Pair(a, 1.0 - b)
        }
        Test::AtMost(b) => Slot::Pair(0.0, 1.0 - unit(attr, *b, Part::Value(0))?),
        Test::AtLeast(a) => Slot::Pair(unit(attr, *a, Part::Value(0))?, 0.0),
        Test::OneOf(_) => {
            return Err(unsupported(
                attr,
                format!(
                    "`in {{...}}` needs a categorical attribute, `{name}` is numeric (use `in [a, b]`)"
                ),
            ));
        }
    })
}

/// The slot of a condition `test` on the categorical attribute `attr` of `values`.
fn categorical_slot(attr: &Attribute, values: &[String], test: &Test) -> Result<Slot, Fault> {
    let name = &attr.name;
    Ok(match test {
        Test::Is(v) | Test::IsNot(v) => {
            let i = match v {
                Value::Category(c) => category(attr, values, c, Part::Value(0))?,
                Value::Number(n) => return Err(number_for_category(attr, values, *n)),
            };
            if matches!(test, Test::Is(_)) {
                Slot::Ones(vec![i])
            } else {
                Slot::Ones((0..values.len()).filter(|&j| j != i).collect())
            }
        }
        Test::OneOf(members) => {
            let mut ones = Vec::with_capacity(members.len());
            for (k, m) in members.iter().enumerate() {
                ones.push(category(attr, values, m, Part::Value(k))?);
            }
            if members.is_empty() {
                return Err(unsupported(
                    attr,
                    format!("`{name} in {{}}` lists no value"),
                ));
            }
            Slot::Ones(ones)
        }
        Test::Within { .. } | Test::AtMost(_) | Test::AtLeast(_) => {
            let op = match test {
                Test::Within { .. } => "in [a, b]",
                Test::AtMost(_) => "<=",
                _ => ">=",
            };
            return Err(unsupported(
                attr,
                format!("`{op}` needs a numeric attribute, `{name}` is categorical"),
            ));
        }
    })
}

/// Check one consequent against the schema and compute its slot.
pub(crate) fn check_consequent<'s>(
    schema: &'s Schema,
    consequent: &Consequent,
) -> Result<(&'s Attribute, Slot), Fault> {
    let attr =
        lookup(schema, &consequent.attribute, Role::Action).map_err(|e| (e, Part::Attribute))?;
    let name = &attr.name;
    let slot = match (&attr.kind, &consequent.value) {
        (Kind::Numeric, Value::Number(v)) => {
            let v = unit(attr, *v, Part::Value(0))?;
            Slot::Pair(v, 1.0 - v)
        }
        (Kind::Numeric, Value::Category(c)) => {
            return Err((
                TranslateError::NotANumber {
                    attribute: name.clone(),
                    value: c.clone(),
                },
                Part::Value(0),
            ));
        }
        (Kind::Categorical(values), Value::Category(c)) => {
            Slot::Ones(vec![category(attr, values, c, Part::Value(0))?])
        }
        (Kind::Categorical(values), Value::Number(n)) => {
            return Err(number_for_category(attr, values, *n));
        }
    };
    Ok((attr, slot))
}

/// Check a reward factor.
/// A rule's confidence must lie strictly between 0 and 1: it is a probability that the rule
/// is right, and 0 or 1 would be certainty no evidence could move.
pub(crate) fn check_confidence(confidence: f32) -> Result<f32, TranslateError> {
    if confidence > 0.0 && confidence < 1.0 {
        Ok(confidence)
    } else {
        Err(TranslateError::ConfidenceOutOfRange { value: confidence })
    }
}

pub(crate) fn check_reward(reward: f32) -> Result<[f32; 2], TranslateError> {
    if (0.0..=1.0).contains(&reward) {
        let reward = positive_zero(reward);
        Ok([reward, 1.0 - reward])
    } else {
        Err(TranslateError::RewardOutOfRange { value: reward })
    }
}

/// The action attributes no consequent names.
pub(crate) fn missing_consequents<'s>(
    schema: &'s Schema,
    consequents: &[Consequent],
) -> impl Iterator<Item = &'s Attribute> {
    let named: Vec<String> = consequents.iter().map(|c| c.attribute.clone()).collect();
    schema
        .attributes_of(Role::Action)
        .filter(move |a| !named.contains(&a.name))
}

fn write_slot(out: &mut [f32], attr: &Attribute, slot: &Slot) {
    match slot {
        Slot::Pair(a, b) => {
            if let Some(s) = out.get_mut(attr.offset..attr.offset + 2) {
                s[0] = *a;
                s[1] = *b;
            }
        }
        Slot::Ones(indices) => {
            for &i in indices {
                if let Some(x) = out.get_mut(attr.offset + i) {
                    *x = 1.0;
                }
            }
        }
    }
}

impl Rule {
    /// Translate the rule with the paper's translation ([`TranslateOptions::default`]).
    pub fn translate(&self, schema: &Schema) -> Result<TranslatedRule, TranslateError> {
        self.translate_with(schema, &TranslateOptions::default())
    }

    /// Translate the rule into channel vectors (docs/concepts/rules.md §3.3), checking it against the schema;
    /// the first problem found is returned.
    pub fn translate_with(
        &self,
        schema: &Schema,
        options: &TranslateOptions,
    ) -> Result<TranslatedRule, TranslateError> {
        options.check()?;
        let margin = positive_zero(options.not_equal_margin);
        let mut state = vec![0.0; schema.state_width()];
        let mut seen: Vec<&str> = Vec::new();
        for c in &self.conditions {
            let (attr, slot) = check_condition(schema, c, margin).map_err(|(e, _)| e)?;
            if seen.contains(&attr.name.as_str()) {
                return Err(TranslateError::DuplicateCondition {
                    attribute: attr.name.clone(),
                });
            }
            seen.push(&attr.name);
            write_slot(&mut state, attr, &slot);
        }
        let mut action = vec![0.0; schema.action_width()];
        seen.clear();
        for c in &self.consequents {
            let (attr, slot) = check_consequent(schema, c).map_err(|(e, _)| e)?;
            if seen.contains(&attr.name.as_str()) {
                return Err(TranslateError::DuplicateConsequent {
                    attribute: attr.name.clone(),
                });
            }
            seen.push(&attr.name);
            write_slot(&mut action, attr, &slot);
        }
        if let Some(attr) = missing_consequents(schema, &self.consequents).next() {
            return Err(TranslateError::MissingConsequent {
                attribute: attr.name.clone(),
            });
        }
        let reward = check_reward(self.reward)?;
        if let Some(confidence) = self.confidence {
            check_confidence(confidence)?;
        }
        Ok(TranslatedRule {
            state,
            action,
            reward,
        })
    }
}
