//! The checks of a parsed line against the schema: every attribute, value and reward, all
//! reported at their place.

use std::collections::HashSet;

use super::errors::*;
use super::grammar::*;
use crate::rules::rule::{Condition, Consequent};
use crate::rules::schema::Schema;
use crate::rules::translate::{
    Part, TranslateError, check_condition, check_confidence, check_consequent, check_reward,
    missing_consequents,
};

pub(super) fn span_of(part: Part, attribute: Span, operator: Span, values: &[Span]) -> Span {
    let value = |i: usize| values.get(i).copied().unwrap_or(operator);
    match part {
        Part::Attribute => attribute,
        Part::Operator => (attribute.0, values.last().map_or(operator.1, |v| v.1)),
        Part::Value(i) => value(i),
        Part::Values => (value(0).0, values.last().map_or(operator.1, |v| v.1)),
    }
}

pub(super) fn checking_error(error: TranslateError, (start, end): Span) -> LineError {
    LineError {
        kind: kind_of(&error),
        message: error.to_string(),
        help: error.help(),
        start,
        end,
    }
}

/// Check a syntactically correct rule against the schema; every problem is pushed.
pub(super) fn check(schema: &Schema, raw: &RawRule, errors: &mut Vec<LineError>) {
    check_conditions(schema, &raw.conditions, errors);
    let valid = check_consequents(schema, &raw.consequents, errors);
    check_missing_consequents(schema, &raw.consequents, &valid, errors);
    if let Some((reward, span)) = raw.reward
        && let Err(e) = check_reward(reward)
    {
        errors.push(checking_error(e, span));
    }
    if let Some((confidence, span)) = raw.confidence
        && let Err(e) = check_confidence(confidence)
    {
        errors.push(checking_error(e, span));
    }
}

/// Each condition against the schema, and no attribute tested twice.
pub(super) fn check_conditions(
    schema: &Schema,
    conditions: &[RawCondition],
    errors: &mut Vec<LineError>,
) {
    // A set: a line may hold thousands of conditions.
    let mut seen: HashSet<&str> = HashSet::new();
    for c in conditions {
        let condition = Condition {
            attribute: c.attribute.clone(),
            test: c.test.clone(),
        };
        match check_condition(schema, &condition, 1.0) {
            Err((e, part)) => errors.push(checking_error(
                e,
                span_of(part, c.attribute_span, c.operator, &c.values),
            )),
            Ok((attr, _)) if seen.contains(attr.name.as_str()) => errors.push(checking_error(
                TranslateError::DuplicateCondition {
                    attribute: attr.name.clone(),
                },
                c.attribute_span,
            )),
            Ok((attr, _)) => {
                seen.insert(&attr.name);
            }
        }
    }
}

/// Each consequent against the schema, and no action attribute given twice. Returns the
/// consequents that count as written for [`check_missing_consequents`].
pub(super) fn check_consequents(
    schema: &Schema,
    consequents: &[RawConsequent],
    errors: &mut Vec<LineError>,
) -> Vec<Consequent> {
    let mut seen: HashSet<&str> = HashSet::new();
    let mut valid = Vec::new();
    for c in consequents {
        let consequent = Consequent {
            attribute: c.attribute.clone(),
            value: c.value.clone(),
        };
        match check_consequent(schema, &consequent) {
            Err((e, part)) => {
                let span = match part {
                    Part::Attribute => c.attribute_span,
                    _ => c.value_span,
                };
                // An unknown action attribute is not reported again as missing.
                valid.push(consequent);
                errors.push(checking_error(e, span));
            }
            Ok((attr, _)) if seen.contains(attr.name.as_str()) => errors.push(checking_error(
                TranslateError::DuplicateConsequent {
                    attribute: attr.name.clone(),
                },
                c.attribute_span,
            )),
            Ok((attr, _)) => {
                seen.insert(&attr.name);
                valid.push(consequent);
            }
        }
    }
    valid
}

/// Every action attribute without a consequent, reported over the whole consequent list.
/// Only when every written consequent names a known action attribute (a misspelt one is
/// more likely the missing one).
pub(super) fn check_missing_consequents(
    schema: &Schema,
    consequents: &[RawConsequent],
    valid: &[Consequent],
    errors: &mut Vec<LineError>,
) {
    let all_known = consequents
        .iter()
        .all(|c| schema.attribute(&c.attribute).is_some());
    if !all_known {
        return;
    }
    let first = consequents.first().map_or((0, 0), |c| c.attribute_span);
    let last = consequents.last().map_or((0, 0), |c| c.value_span);
    for attr in missing_consequents(schema, valid) {
        errors.push(checking_error(
            TranslateError::MissingConsequent {
                attribute: attr.name.clone(),
            },
            (first.0, last.1),
        ));
    }
}
