//! The rules themselves: conditions, consequents, a reward, and where they came from.
//!
//! A [`Rule`] is what the parser ([`crate::rules::parse_rules`]) produces and what extraction
//! ([`crate::rules::extract_node`]) gives back. Its [`Display`](std::fmt::Display) writes it
//! in the rule language, so a rule can always be printed and parsed again.

use std::fmt;

use serde::{Deserialize, Serialize};

/// A value in a condition or a consequent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Value {
    /// A number (for numeric attributes; must be in [0, 1]).
    Number(f32),
    /// A value name (for categorical attributes).
    Category(String),
}

/// What a condition says about its attribute.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Test {
    /// `Attr = v`.
    Is(Value),
    /// `Attr != v` (also written `≠`). On a numeric attribute only `!= 0` and `!= 1` can be
    /// translated.
    IsNot(Value),
    /// `Attr in [low, high]` (numeric).
    Within {
        /// Lower bound.
        low: f32,
        /// Upper bound.
        high: f32,
    },
    /// `Attr <= b` (numeric).
    AtMost(f32),
    /// `Attr >= a` (numeric).
    AtLeast(f32),
    /// `Attr in {v1, v2, ...}` (categorical): any of the listed values. An extension of the
    /// paper's language, so that extraction can write any 0/1 pattern of a categorical slot.
    OneOf(Vec<String>),
}

/// One condition of a rule's antecedent (the `IF` part).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    /// The (state) attribute tested.
    pub attribute: String,
    /// The test.
    pub test: Test,
}

/// One consequent of a rule (the `THEN` part): a value for an action attribute.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Consequent {
    /// The (action) attribute.
    pub attribute: String,
    /// Its value.
    pub value: Value,
}

/// An IF-THEN rule: "in states meeting every condition, the action given by the consequents
/// has value `reward`" (a statement about `Q(s, a)`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rule {
    /// The label written before `:`, or `line N` for an unlabelled rule of a file, or `N3`
    /// for a rule extracted from node 3 (counting from 1).
    pub label: String,
    /// The file the rule was read from; empty for rules built in code or extracted.
    pub file: String,
    /// The line (from 1) in that file; 0 when there is no file.
    pub line: usize,
    /// The rule's text as written (without comment and surrounding blanks).
    pub source: String,
    /// The antecedent: every condition must hold. Empty means "in every state".
    pub conditions: Vec<Condition>,
    /// The consequents, one per action attribute of the schema.
    pub consequents: Vec<Consequent>,
    /// The reward factor in [0, 1] (1 when the rule does not say).
    pub reward: f32,
    /// How sure the rule's author is, in (0, 1) (`CONFIDENCE = c`); `None` when the rule
    /// does not say. Under rule trust it is the rule's trust before any evidence
    /// (docs/results/imperfect-knowledge.md); otherwise it has no effect. Not saved with an
    /// agent's rule base: its effect is in the agent's trust evidence, and `source` keeps
    /// the text.
    #[serde(skip)]
    pub confidence: Option<f32>,
}

/// A short reference to a rule for messages: its label and, when it has one, where it was
/// written.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RuleRef {
    /// The rule's label.
    pub label: String,
    /// Its file (empty when none).
    pub file: String,
    /// Its line (0 when none).
    pub line: usize,
}

impl fmt::Display for RuleRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}`", self.label)?;
        match (self.file.is_empty(), self.line) {
            (_, 0) => Ok(()),
            (true, line) => write!(f, " (line {line})"),
            (false, line) => write!(f, " ({}:{line})", self.file),
        }
    }
}

/// Whether `label` can be written before `:` in a rule file (letters, digits and `_`,
/// starting with a letter or `_`).
pub fn is_valid_label(label: &str) -> bool {
    let mut chars = label.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

impl Rule {
    /// A rule built in code: no file, line 0, `source` set to the rule's text.
    pub fn new(
        label: &str,
        conditions: Vec<Condition>,
        consequents: Vec<Consequent>,
        reward: f32,
    ) -> Self {
        let mut rule = Self {
            label: label.to_string(),
            file: String::new(),
            line: 0,
            source: String::new(),
            conditions,
            consequents,
            reward,
            confidence: None,
        };
        rule.source = rule.to_string();
        rule
    }

    /// This rule with its author's confidence `confidence` (in (0, 1); checked when the
    /// rule is translated).
    pub fn with_confidence(mut self, confidence: f32) -> Self {
        self.confidence = Some(confidence);
        self.source = self.to_string();
        self
    }

    /// The rule's label and location, for messages.
    pub fn reference(&self) -> RuleRef {
        RuleRef {
            label: self.label.clone(),
            file: self.file.clone(),
            line: self.line,
        }
    }
}

/// Write a number so that parsing the text gives back exactly the same `f32` (Rust's
/// shortest round-trip form, which never uses an exponent).
pub(crate) fn write_number(f: &mut impl fmt::Write, v: f32) -> fmt::Result {
    // Normalise -0 to 0 so that no sign is printed.
    let v = if v == 0.0 { 0.0 } else { v };
    write!(f, "{v}")
}

fn write_value(f: &mut fmt::Formatter<'_>, value: &Value) -> fmt::Result {
    match value {
        Value::Number(v) => write_number(f, *v),
        Value::Category(c) => f.write_str(c),
    }
}

impl fmt::Display for Condition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} ", self.attribute)?;
        match &self.test {
            Test::Is(v) => {
                f.write_str("= ")?;
                write_value(f, v)
            }
            Test::IsNot(v) => {
                f.write_str("!= ")?;
                write_value(f, v)
            }
            Test::Within { low, high } => {
                f.write_str("in [")?;
                write_number(f, *low)?;
                f.write_str(", ")?;
                write_number(f, *high)?;
                f.write_str("]")
            }
            Test::AtMost(b) => {
                f.write_str("<= ")?;
                write_number(f, *b)
            }
            Test::AtLeast(a) => {
                f.write_str(">= ")?;
                write_number(f, *a)
            }
            Test::OneOf(values) => write!(f, "in {{{}}}", values.join(", ")),
        }
    }
}

impl fmt::Display for Consequent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.value {
            // `Move Front`, as the paper prints it.
            Value::Category(c) => write!(f, "{} {c}", self.attribute),
            Value::Number(v) => {
                write!(f, "{} = ", self.attribute)?;
                write_number(f, *v)
            }
        }
    }
}

impl fmt::Display for Rule {
    /// The rule in the rule language, on one line:
    /// `P1R1: IF FrontSonar != 1 AND TargetBearing = Front THEN Move Front (REWARD = 1)`.
    /// The label is left out when it cannot be written (an unlabelled rule's `line N`); an
    /// empty antecedent is written `IF TRUE`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if is_valid_label(&self.label) {
            write!(f, "{}: ", self.label)?;
        }
        f.write_str("IF ")?;
        if self.conditions.is_empty() {
            f.write_str("TRUE")?;
        }
        for (i, c) in self.conditions.iter().enumerate() {
            if i > 0 {
                f.write_str(" AND ")?;
            }
            write!(f, "{c}")?;
        }
        f.write_str(" THEN ")?;
        for (i, c) in self.consequents.iter().enumerate() {
            if i > 0 {
                f.write_str(" AND ")?;
            }
            write!(f, "{c}")?;
        }
        f.write_str(" (REWARD = ")?;
        write_number(f, self.reward)?;
        f.write_str(")")?;
        if let Some(confidence) = self.confidence {
            f.write_str(" (CONFIDENCE = ")?;
            write_number(f, confidence)?;
            f.write_str(")")?;
        }
        Ok(())
    }
}
