//! `tdfalcon.Schema`: the attributes of any task, for rules and for the state vector.
//!
//! A thin binding of [`tdfalcon::rules::Schema`]: the same checks, the same layout, the same
//! rule parser and located errors as the `tdfalcon` command. The Gymnasium encoders
//! (`tdfalcon.spaces`) build one of these from an observation space.

use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};
use tdfalcon::rules::{
    AttrValue, Attribute, Kind, Role, Rule, Schema, SchemaBuilder, TranslateOptions, parse_rules,
};

use crate::errors::{located_rules_error, value_error};
use crate::files::rule_source;

/// The attributes of a task: state attributes (numeric with bounds, or categorical with their
/// values) and one categorical action attribute whose values are the agent's actions.
///
/// ```python
/// schema = tdfalcon.Schema(
///     state=[("PoleAngle", (-0.21, 0.21)), ("Light", ["Red", "Green"]), ("Level", None)],
///     actions=["Left", "Right"],
///     action_name="Push",
/// )
/// ```
///
/// A state attribute is `(name, (low, high))` for a number in `[low, high]` (rules and
/// observations are written in those units; the state vector holds `(v − low) / (high −
/// low)` and its complement), `(name, None)` for a number already in [0, 1], or `(name,
/// [value, ...])` for a categorical attribute (one-hot). Names are letters, digits and `_`,
/// starting with a letter. A bad declaration is a `ValueError` naming the attribute.
#[pyclass(name = "Schema", module = "tdfalcon", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PySchema {
    pub(crate) schema: Schema,
}

/// One declared state attribute, checked for its shape (the Rust builder checks the rest).
fn add_state_attribute(
    builder: SchemaBuilder,
    spec: &Bound<'_, PyAny>,
    index: usize,
) -> PyResult<SchemaBuilder> {
    let shape_error = || {
        PyTypeError::new_err(format!(
            "state attribute {index}: expected (name, (low, high)), (name, None) or (name, \
             [value, ...]), got {}",
            spec.repr().map_or_else(|_| "?".into(), |r| r.to_string())
        ))
    };
    let pair = spec.cast::<PyTuple>().map_err(|_| shape_error())?;
    if pair.len() != 2 {
        return Err(shape_error());
    }
    let name: String = pair.get_item(0)?.extract().map_err(|_| shape_error())?;
    let kind = pair.get_item(1)?;
    if kind.is_none() {
        return Ok(builder.numeric(&name, Role::State));
    }
    if let Ok(bounds) = kind.cast::<PyTuple>() {
        let (low, high): (f64, f64) = bounds.extract().map_err(|_| shape_error())?;
        return Ok(builder.numeric_within(&name, Role::State, low as f32, high as f32));
    }
    if kind.cast::<PyString>().is_err() {
        if let Ok(values) = kind.extract::<Vec<String>>() {
            let values: Vec<&str> = values.iter().map(String::as_str).collect();
            return Ok(builder.categorical(&name, Role::State, &values));
        }
    }
    Err(shape_error())
}

fn attribute_dict<'py>(py: Python<'py>, a: &Attribute) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", &a.name)?;
    d.set_item("offset", a.offset)?;
    d.set_item("width", a.width())?;
    match &a.kind {
        Kind::Numeric => {
            d.set_item("kind", "numeric")?;
            let range = a.range();
            d.set_item("bounds", (f64::from(range.low), f64::from(range.high)))?;
        }
        Kind::Categorical(values) => {
            d.set_item("kind", "categorical")?;
            d.set_item("values", values.clone())?;
        }
    }
    Ok(d)
}

impl PySchema {
    /// The action attribute (a schema built here has exactly one, categorical).
    fn action(&self) -> &Attribute {
        self.schema
            .attributes_of(Role::Action)
            .next()
            .expect("a built schema has an action attribute")
    }

    /// Parse rule text or a rule file against the schema (every problem at once, located).
    pub(crate) fn parse(
        &self,
        rules: &Bound<'_, PyAny>,
        name: Option<String>,
    ) -> PyResult<Vec<Rule>> {
        let (file, text) = rule_source(rules, name)?;
        parse_rules(&self.schema, &file, &text).map_err(|e| located_rules_error(rules.py(), &e))
    }
}

#[pymethods]
impl PySchema {
    #[new]
    #[pyo3(signature = (state, actions, *, action_name="Action"))]
    fn new(state: &Bound<'_, PyAny>, actions: Vec<String>, action_name: &str) -> PyResult<Self> {
        let mut builder = Schema::builder();
        for (i, spec) in state.try_iter()?.enumerate() {
            // An endless iterator written in C runs no bytecode: let Ctrl-C through.
            state.py().check_signals()?;
            builder = add_state_attribute(builder, &spec?, i)?;
        }
        let actions: Vec<&str> = actions.iter().map(String::as_str).collect();
        let schema = builder
            .categorical(action_name, Role::Action, &actions)
            .build()
            .map_err(value_error)?;
        Ok(Self { schema })
    }

    /// Width of the state vector (two per numeric attribute, one per categorical value).
    #[getter]
    fn state_width(&self) -> usize {
        self.schema.state_width()
    }

    /// Number of actions (the values of the action attribute).
    #[getter]
    fn action_count(&self) -> usize {
        self.schema.action_width()
    }

    /// The action attribute's name.
    #[getter]
    fn action_name(&self) -> String {
        self.action().name.clone()
    }

    /// The action names, in action-index order.
    #[getter]
    fn actions(&self) -> Vec<String> {
        match &self.action().kind {
            Kind::Categorical(values) => values.clone(),
            Kind::Numeric => Vec::new(),
        }
    }

    /// The state attributes in order: `{"name", "kind", "offset", "width", "bounds" |
    /// "values"}` (bounds `(0.0, 1.0)` for a numeric attribute declared without).
    #[getter]
    fn state_attributes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for a in self.schema.attributes_of(Role::State) {
            list.append(attribute_dict(py, a)?)?;
        }
        Ok(list)
    }

    /// The state attribute names, in order.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.schema
            .attributes_of(Role::State)
            .map(|a| a.name.clone())
            .collect()
    }

    /// Encode one value per state attribute (a number for a numeric one, a value name or
    /// index for a categorical one) into the complement-coded state vector (float32). A value
    /// outside its attribute's bounds is a `ValueError` (the Gymnasium wrapper clips first).
    fn encode<'py>(
        &self,
        py: Python<'py>,
        values: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let attrs: Vec<&Attribute> = self.schema.attributes_of(Role::State).collect();
        let mut out = Vec::with_capacity(attrs.len());
        for (i, v) in values.try_iter()?.enumerate() {
            if i == attrs.len() {
                return Err(PyValueError::new_err(format!(
                    "values: more than the {} state attributes",
                    attrs.len()
                )));
            }
            let v = v?;
            let value = match attrs.get(i).map(|a| &a.kind) {
                Some(Kind::Categorical(names)) => {
                    if let Ok(name) = v.extract::<String>() {
                        let index = names.iter().position(|n| *n == name).ok_or_else(|| {
                            PyValueError::new_err(format!(
                                "attribute `{}`: unknown value `{name}` (expected one of {})",
                                attrs[i].name,
                                names.join(", ")
                            ))
                        })?;
                        AttrValue::Category(index)
                    } else {
                        AttrValue::Category(v.extract::<usize>()?)
                    }
                }
                _ => AttrValue::Numeric(v.extract::<f64>()? as f32),
            };
            out.push(value);
        }
        let x = self.schema.encode(Role::State, &out).map_err(value_error)?;
        Ok(PyArray1::from_vec(py, x))
    }

    /// Parse and check rules (text, or a path: an `os.PathLike` or a string naming a file)
    /// against the schema. Returns one dict per rule: `{"label", "file", "line", "text",
    /// "state", "action", "reward"}`, the last three the translated channel vectors
    /// (`not_equal_margin` as in `TDFalcon.insert_rules`, 1 by default). Every problem of the
    /// text is reported at once, with line, column and caret, as a `tdfalcon.RulesError`; a
    /// path that does not exist is a `FileNotFoundError`.
    #[pyo3(signature = (rules, *, name=None, not_equal_margin=1.0))]
    fn parse_rules<'py>(
        &self,
        py: Python<'py>,
        rules: &Bound<'py, PyAny>,
        name: Option<String>,
        not_equal_margin: f32,
    ) -> PyResult<Bound<'py, PyList>> {
        let parsed = self.parse(rules, name)?;
        let options = TranslateOptions { not_equal_margin };
        let list = PyList::empty(py);
        for rule in &parsed {
            let t = rule
                .translate_with(&self.schema, &options)
                .map_err(value_error)?;
            let d = PyDict::new(py);
            d.set_item("label", &rule.label)?;
            d.set_item("file", &rule.file)?;
            d.set_item("line", rule.line)?;
            d.set_item("text", rule.to_string())?;
            d.set_item("state", PyArray1::from_vec(py, t.state))?;
            d.set_item("action", PyArray1::from_vec(py, t.action))?;
            d.set_item("reward", PyArray1::from_vec(py, t.reward.to_vec()))?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// Check rules against the schema without translating them: the number of rules, or a
    /// `tdfalcon.RulesError` listing every problem (as `parse_rules`).
    #[pyo3(signature = (rules, *, name=None))]
    fn check_rules(&self, rules: &Bound<'_, PyAny>, name: Option<String>) -> PyResult<usize> {
        self.parse(rules, name).map(|r| r.len())
    }

    /// The schema as JSON (read back by `Schema.from_json`).
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.schema).map_err(value_error)
    }

    /// A schema from `to_json`'s text (checked again).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let schema: Schema = serde_json::from_str(text)
            .map_err(|e| PyValueError::new_err(format!("not a schema: {e}")))?;
        // Rebuild through the builder, so that a hand-edited file gets the same checks.
        let mut builder = Schema::builder();
        for a in schema.attributes() {
            builder = match (&a.kind, a.bounds) {
                (Kind::Numeric, Some(b)) => builder.numeric_within(&a.name, a.role, b.low, b.high),
                (Kind::Numeric, None) => builder.numeric(&a.name, a.role),
                (Kind::Categorical(values), _) => {
                    let values: Vec<&str> = values.iter().map(String::as_str).collect();
                    builder.categorical(&a.name, a.role, &values)
                }
            };
        }
        let rebuilt = builder.build().map_err(value_error)?;
        if rebuilt.attributes_of(Role::Action).count() != 1
            || !matches!(
                rebuilt.attributes_of(Role::Action).next().map(|a| &a.kind),
                Some(Kind::Categorical(_))
            )
        {
            return Err(PyValueError::new_err(
                "not a schema: a tdfalcon.Schema has exactly one categorical action attribute",
            ));
        }
        Ok(Self { schema: rebuilt })
    }

    /// Pickle support (through the JSON form).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let text = slf.get().to_json()?;
        Ok((slf.get_type().getattr("from_json")?, (text,)))
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyDict>) -> Self {
        self.clone()
    }

    fn __repr__(&self) -> String {
        let state: Vec<String> = self
            .schema
            .attributes_of(Role::State)
            .map(|a| match &a.kind {
                Kind::Numeric => {
                    let r = a.range();
                    format!("({:?}, ({}, {}))", a.name, r.low, r.high)
                }
                Kind::Categorical(values) => format!("({:?}, {values:?})", a.name),
            })
            .collect();
        format!(
            "Schema(state=[{}], actions={:?}, action_name={:?})",
            state.join(", "),
            self.actions(),
            self.action_name()
        )
    }
}
