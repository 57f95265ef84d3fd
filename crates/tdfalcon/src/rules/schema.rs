//! A domain's attributes: names, channels and kinds.
//!
//! The schema is the single place that knows how an attribute maps to elements of a channel
//! vector. Both the environment's encoder ([`Schema::encode`]) and the rule translation use it,
//! so a rule and an observation of the same situation always line up element by element.

use std::collections::HashSet;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Which FALCON channel an attribute belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Role {
    /// The state (sensory) channel: rule antecedents.
    State,
    /// The action (motor) channel: rule consequents.
    Action,
}

/// How an attribute is coded.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Kind {
    /// A number in [0, 1], complement coded as `(v, 1 − v)`: two elements.
    Numeric,
    /// One of the named values, one-hot coded: one element per value.
    Categorical(Vec<String>),
}

/// The declared range `[low, high]` of a numeric attribute, in the domain's own units (metres,
/// radians, ...). Rules and observations of a bounded attribute are written in these units;
/// the channel holds `(v − low) / (high − low)`. An attribute without bounds reads [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    /// The value coded as 0.
    pub low: f32,
    /// The value coded as 1.
    pub high: f32,
}

/// Both ends are finite and `low < high` (checked by [`SchemaBuilder::build`]), so equality
/// is total.
impl Eq for Bounds {}

impl Bounds {
    /// The range of an attribute without declared bounds: the identity mapping.
    pub const UNIT: Bounds = Bounds {
        low: 0.0,
        high: 1.0,
    };

    /// Whether `v` lies within the range (false for NaN).
    pub fn contains(&self, v: f32) -> bool {
        (self.low..=self.high).contains(&v)
    }

    /// `v` in the domain's units to [0, 1] (exact identity for [`Bounds::UNIT`]).
    pub fn to_unit(&self, v: f32) -> f32 {
        ((v - self.low) / (self.high - self.low)).clamp(0.0, 1.0)
    }

    /// A value in [0, 1] back to the domain's units (exact identity for [`Bounds::UNIT`]).
    pub fn from_unit(&self, u: f32) -> f32 {
        self.low + u * (self.high - self.low)
    }
}

/// One attribute of a schema.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Attribute {
    /// The name used in rules (matched case-sensitively, as printed in the schema).
    pub name: String,
    /// The channel it is coded into.
    pub role: Role,
    /// How it is coded.
    pub kind: Kind,
    /// First element of its slot within its channel.
    pub offset: usize,
    /// The declared range of a numeric attribute (`None`: values are in [0, 1]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bounds: Option<Bounds>,
}

impl Attribute {
    /// Number of channel elements the attribute occupies.
    pub fn width(&self) -> usize {
        match &self.kind {
            Kind::Numeric => 2,
            Kind::Categorical(values) => values.len(),
        }
    }

    /// Index of a categorical value by name, if the attribute has it.
    pub fn value_index(&self, value: &str) -> Option<usize> {
        match &self.kind {
            Kind::Numeric => None,
            Kind::Categorical(values) => values.iter().position(|v| v == value),
        }
    }

    /// The range a numeric value of this attribute is written in ([`Bounds::UNIT`] when none
    /// is declared).
    pub fn range(&self) -> Bounds {
        self.bounds.unwrap_or(Bounds::UNIT)
    }
}

/// The value of one attribute in an observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AttrValue {
    /// A numeric reading, in the attribute's range ([0, 1] without declared bounds).
    Numeric(f32),
    /// The index of a categorical value.
    Category(usize),
}

/// Errors building a schema or encoding with it.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SchemaError {
    /// Two attributes share a name.
    #[error("attribute `{0}` is declared twice")]
    DuplicateAttribute(String),
    /// A categorical attribute without values, or a value declared twice.
    #[error("attribute `{attribute}`: {problem}")]
    BadValues {
        /// The attribute.
        attribute: String,
        /// What is wrong.
        problem: String,
    },
    /// Numeric bounds that are not finite with `low < high`.
    #[error("attribute `{attribute}`: bounds [{low}, {high}] must be finite with low < high")]
    BadBounds {
        /// The attribute.
        attribute: String,
        /// The lower bound given.
        low: f32,
        /// The upper bound given.
        high: f32,
    },
    /// A name that cannot be written in the rule language.
    #[error("`{0}` is not a valid name: use letters, digits and `_`, starting with a letter")]
    BadName(String),
    /// A name that is a keyword of the rule language (in any case), which rules could not
    /// name.
    #[error(
        "`{0}` is a keyword of the rule language (IF, THEN, AND, REWARD, CONFIDENCE, TRUE, in, in any \
         case) and cannot name an attribute or a value"
    )]
    KeywordName(String),
    /// The schema has no state or no action attribute.
    #[error("a schema needs at least one state and one action attribute")]
    MissingChannel,
    /// Encoding was given the wrong number of values.
    #[error("expected {expected} {role:?} values, got {got}")]
    WrongCount {
        /// The channel being encoded.
        role: Role,
        /// How many attributes it has.
        expected: usize,
        /// How many values were given.
        got: usize,
    },
    /// A value does not fit its attribute.
    #[error("attribute `{attribute}`: {problem}")]
    BadValue {
        /// The attribute.
        attribute: String,
        /// What is wrong.
        problem: String,
    },
}

/// A domain's attributes, in order. Build with [`Schema::builder`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Schema {
    attributes: Vec<Attribute>,
    state_width: usize,
    action_width: usize,
}

/// Builder for a [`Schema`]; attributes are laid out in the order they are added.
#[derive(Debug, Default, Clone)]
pub struct SchemaBuilder {
    attributes: Vec<(String, Role, Kind, Option<Bounds>)>,
}

impl SchemaBuilder {
    /// Add a numeric attribute (complement coded, two elements).
    pub fn numeric(mut self, name: &str, role: Role) -> Self {
        self.attributes
            .push((name.to_string(), role, Kind::Numeric, None));
        self
    }

    /// Add a numeric attribute whose values (in rules and observations) lie in
    /// `[low, high]`, coded as `(v − low) / (high − low)` and its complement.
    pub fn numeric_within(mut self, name: &str, role: Role, low: f32, high: f32) -> Self {
        self.attributes.push((
            name.to_string(),
            role,
            Kind::Numeric,
            Some(Bounds { low, high }),
        ));
        self
    }

    /// Add a categorical attribute (one-hot, one element per value).
    pub fn categorical(mut self, name: &str, role: Role, values: &[&str]) -> Self {
        let values = values.iter().map(|v| v.to_string()).collect();
        self.attributes
            .push((name.to_string(), role, Kind::Categorical(values), None));
        self
    }

    /// Check the attributes and lay them out.
    pub fn build(self) -> Result<Schema, SchemaError> {
        let mut attributes: Vec<Attribute> = Vec::with_capacity(self.attributes.len());
        // Names seen so far, for the duplicate checks in one pass (linear in the schema).
        let mut names: HashSet<String> = HashSet::with_capacity(self.attributes.len());
        let (mut state_width, mut action_width) = (0, 0);
        for (name, role, kind, bounds) in self.attributes {
            check_name(&name)?;
            if let Some(Bounds { low, high }) = bounds
                && !(low.is_finite() && high.is_finite() && low < high)
            {
                return Err(SchemaError::BadBounds {
                    attribute: name,
                    low,
                    high,
                });
            }
            if !names.insert(name.clone()) {
                return Err(SchemaError::DuplicateAttribute(name));
            }
            if let Kind::Categorical(values) = &kind {
                if values.is_empty() {
                    return Err(SchemaError::BadValues {
                        attribute: name,
                        problem: "a categorical attribute needs at least one value".into(),
                    });
                }
                let mut seen: HashSet<&str> = HashSet::with_capacity(values.len());
                for v in values {
                    check_name(v)?;
                    if !seen.insert(v.as_str()) {
                        return Err(SchemaError::BadValues {
                            attribute: name,
                            problem: format!("value `{v}` is declared twice"),
                        });
                    }
                }
            }
            let width = match role {
                Role::State => &mut state_width,
                Role::Action => &mut action_width,
            };
            let attribute = Attribute {
                name,
                role,
                kind,
                offset: *width,
                bounds,
            };
            *width += attribute.width();
            attributes.push(attribute);
        }
        if state_width == 0 || action_width == 0 {
            return Err(SchemaError::MissingChannel);
        }
        Ok(Schema {
            attributes,
            state_width,
            action_width,
        })
    }
}

/// The rule language's keywords, which the parser reads in any case.
const KEYWORDS: [&str; 7] = ["IF", "THEN", "AND", "REWARD", "CONFIDENCE", "TRUE", "in"];

fn check_name(name: &str) -> Result<(), SchemaError> {
    let mut chars = name.chars();
    let starts_well = chars.next().is_some_and(|c| c.is_ascii_alphabetic());
    if !(starts_well && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')) {
        return Err(SchemaError::BadName(name.to_string()));
    }
    if KEYWORDS.iter().any(|k| k.eq_ignore_ascii_case(name)) {
        return Err(SchemaError::KeywordName(name.to_string()));
    }
    Ok(())
}

impl Schema {
    /// Start building a schema.
    pub fn builder() -> SchemaBuilder {
        SchemaBuilder::default()
    }

    /// All attributes, in declaration order.
    pub fn attributes(&self) -> &[Attribute] {
        &self.attributes
    }

    /// The attributes of one channel, in order.
    pub fn attributes_of(&self, role: Role) -> impl Iterator<Item = &Attribute> {
        self.attributes.iter().filter(move |a| a.role == role)
    }

    /// An attribute by name.
    pub fn attribute(&self, name: &str) -> Option<&Attribute> {
        self.attributes.iter().find(|a| a.name == name)
    }

    /// Width of the state channel.
    pub fn state_width(&self) -> usize {
        self.state_width
    }

    /// Width of the action channel.
    pub fn action_width(&self) -> usize {
        self.action_width
    }

    /// Width of a channel.
    pub fn width(&self, role: Role) -> usize {
        match role {
            Role::State => self.state_width,
            Role::Action => self.action_width,
        }
    }

    /// Encode one value per attribute of `role` (in schema order) into the channel vector:
    /// numeric `v` → `(u, 1 − u)` with `u` = `v` mapped from the attribute's range to [0, 1]
    /// (`u = v` without bounds), categorical `i` → one-hot.
    pub fn encode(&self, role: Role, values: &[AttrValue]) -> Result<Vec<f32>, SchemaError> {
        let mut out = vec![0.0; self.width(role)];
        let attrs: Vec<&Attribute> = self.attributes_of(role).collect();
        if attrs.len() != values.len() {
            return Err(SchemaError::WrongCount {
                role,
                expected: attrs.len(),
                got: values.len(),
            });
        }
        for (attr, value) in attrs.into_iter().zip(values) {
            let bad = |problem: String| SchemaError::BadValue {
                attribute: attr.name.clone(),
                problem,
            };
            match (&attr.kind, *value) {
                (Kind::Numeric, AttrValue::Numeric(v)) => {
                    let range = attr.range();
                    if !range.contains(v) {
                        return Err(bad(format!(
                            "{v} is not in [{}, {}]",
                            range.low, range.high
                        )));
                    }
                    let u = range.to_unit(v);
                    out[attr.offset] = u;
                    out[attr.offset + 1] = 1.0 - u;
                }
                (Kind::Categorical(values), AttrValue::Category(i)) => {
                    if i >= values.len() {
                        return Err(bad(format!(
                            "category {i} is out of range ({} values)",
                            values.len()
                        )));
                    }
                    out[attr.offset + i] = 1.0;
                }
                (Kind::Numeric, AttrValue::Category(_)) => {
                    return Err(bad("is numeric, got a category".into()));
                }
                (Kind::Categorical(_), AttrValue::Numeric(_)) => {
                    return Err(bad("is categorical, got a number".into()));
                }
            }
        }
        Ok(out)
    }
}
