//! The knowledge methods of `TDFalcon` (docs/concepts/rules.md §3): rule insertion, extraction, fidelity and the
//! refinement report, and the sampled states extraction and fidelity read; the `#[pymethods]`
//! in [`super`] call these.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use tdfalcon::agent::Preset;
use tdfalcon::agent::STATE;
use tdfalcon::agent::fidelity::{SampledState, fidelity, node_decisions};
use tdfalcon::rules::{
    Contradictions, ExtractOptions, InsertOptions, SimplifyOptions, VerdictThresholds, parse_rules,
    render_refinement, render_rules, render_simplified, simplify,
};

use super::args::agent_error;
use super::{PyTdFalcon, preset_of};
use crate::convert::{mask, unit_vector};
use crate::errors::{located_rules_error, rules_error, value_error};
use crate::files::rule_source;
use crate::schema::PySchema;

impl PyTdFalcon {
    pub(super) fn insert_rules_impl<'py>(
        &mut self,
        py: Python<'py>,
        rules: &Bound<'py, PyAny>,
        not_equal_margin: Option<f32>,
        later_wins: bool,
        name: Option<String>,
        schema: Option<PyRef<'py, PySchema>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.usable()?;
        let base =
            preset_of(&self.metadata).map_or_else(InsertOptions::default, Preset::insert_options);
        let mut translation = base.translation;
        if let Some(m) = not_equal_margin {
            translation.not_equal_margin = m;
        }
        let options = InsertOptions {
            contradictions: if later_wins {
                Contradictions::LaterWins
            } else {
                Contradictions::Refuse
            },
            translation,
        };
        options
            .check()
            .map_err(|e| PyValueError::new_err(format!("not_equal_margin: {e}")))?;
        let (file, text) = rule_source(rules, name)?;
        let schema = self.schema(schema.as_deref());
        let parsed = parse_rules(&schema, &file, &text).map_err(|e| located_rules_error(py, &e))?;
        let report = self
            .agent
            .insert_rules(&schema, &parsed, &options)
            .map_err(rules_error)?;
        let list = PyList::empty(py);
        for r in &report.inserted {
            let d = PyDict::new(py);
            d.set_item("label", &r.rule.label)?;
            d.set_item("file", &r.rule.file)?;
            d.set_item("line", r.rule.line)?;
            d.set_item("node", r.node)?;
            d.set_item("committed", r.committed)?;
            list.append(d)?;
        }
        let out = PyDict::new(py);
        out.set_item("committed", report.committed)?;
        out.set_item("rules", list)?;
        out.set_item(
            "superseded",
            report
                .superseded
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>(),
        )?;
        Ok(out)
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn extract_rules_impl<'py>(
        &self,
        py: Python<'py>,
        as_list: bool,
        exact: bool,
        decimals: Option<u32>,
        dont_care_tolerance: f32,
        category_threshold: f32,
        zero_below: f32,
        widen_bounds: bool,
        states: Option<&Bound<'py, PyAny>>,
        action_masks: Option<&Bound<'py, PyAny>>,
        prune: bool,
        merge: bool,
        merge_reward_tolerance: f32,
        top: Option<usize>,
        schema: Option<PyRef<'py, PySchema>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.usable()?;
        let base = if exact {
            ExtractOptions::exact()
        } else {
            ExtractOptions::default()
        };
        let options = ExtractOptions {
            decimals: decimals.unwrap_or(base.decimals),
            dont_care_tolerance,
            category_threshold,
            zero_below,
            widen_bounds,
            ..base
        };
        options.check().map_err(value_error)?;
        let schema = self.schema(schema.as_deref());
        let rules = self
            .agent
            .extract_rules(&schema, &options)
            .map_err(value_error)?;
        let Some(states) = states else {
            if prune || merge || top.is_some() {
                return Err(PyValueError::new_err(
                    "prune, merge and top rank the rules by their decisions: give states",
                ));
            }
            if !as_list {
                return Ok(render_rules(&rules).into_pyobject(py)?.into_any());
            }
            let list = PyList::empty(py);
            for r in &rules {
                let d = PyDict::new(py);
                d.set_item("node", r.node)?;
                d.set_item("rule", r.rule.to_string())?;
                d.set_item("exact", r.exact)?;
                d.set_item("notes", r.notes.clone())?;
                list.append(d)?;
            }
            return Ok(list.into_any());
        };
        let sampled = self.sampled_states(states, action_masks)?;
        let simplify_options = SimplifyOptions {
            prune_unused: prune,
            merge,
            merge_reward_tolerance,
            decimals: options.decimals,
            rank: true,
            top,
        };
        let decided = node_decisions(&self.agent, &sampled).map_err(agent_error)?;
        let simplified =
            simplify(&rules, &decided, &schema, &simplify_options).map_err(value_error)?;
        if !as_list {
            return Ok(render_simplified(&simplified).into_pyobject(py)?.into_any());
        }
        let list = PyList::empty(py);
        for r in &simplified {
            let d = PyDict::new(py);
            d.set_item("nodes", r.nodes.clone())?;
            d.set_item("rule", r.rule.to_string())?;
            d.set_item("decided", r.decided)?;
            list.append(d)?;
        }
        Ok(list.into_any())
    }

    pub(super) fn rule_fidelity_impl<'py>(
        &self,
        py: Python<'py>,
        rules: &Bound<'py, PyAny>,
        states: &Bound<'py, PyAny>,
        action_masks: Option<&Bound<'py, PyAny>>,
        schema: Option<PyRef<'py, PySchema>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.usable()?;
        let (file, text) = rule_source(rules, None)?;
        let schema = self.schema(schema.as_deref());
        let parsed = parse_rules(&schema, &file, &text).map_err(|e| located_rules_error(py, &e))?;
        let sampled = self.sampled_states(states, action_masks)?;
        let base =
            preset_of(&self.metadata).map_or_else(InsertOptions::default, Preset::insert_options);
        let options = InsertOptions {
            contradictions: Contradictions::LaterWins,
            ..base
        };
        let report =
            fidelity(&self.agent, &schema, &parsed, &options, &sampled).map_err(rules_error)?;
        let list = PyList::empty(py);
        for r in &report.rules {
            let d = PyDict::new(py);
            d.set_item("label", &r.label)?;
            d.set_item("decided", r.decided)?;
            d.set_item("agreed", r.agreed)?;
            list.append(d)?;
        }
        let out = PyDict::new(py);
        out.set_item("states", report.states)?;
        out.set_item("agreed", report.agreed)?;
        out.set_item("agreement", report.agreement())?;
        out.set_item("undecided", report.undecided)?;
        out.set_item("network_undecided", report.network_undecided)?;
        out.set_item("rules", list)?;
        Ok(out)
    }

    pub(super) fn refinement_report_impl<'py>(
        &self,
        py: Python<'py>,
        as_text: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.usable()?;
        let rows = self
            .agent
            .refinement_report(&VerdictThresholds::default())
            .map_err(agent_error)?;
        if as_text {
            return Ok(render_refinement(&rows).into_pyobject(py)?.into_any());
        }
        let list = PyList::empty(py);
        for r in &rows {
            let d = PyDict::new(py);
            d.set_item("rule", &r.rule.label)?;
            d.set_item("file", &r.rule.file)?;
            d.set_item("line", r.rule.line)?;
            d.set_item("node", r.node)?;
            d.set_item("reward", r.reward)?;
            d.set_item("q", r.q)?;
            d.set_item("selections", r.selections)?;
            d.set_item("action_changed", r.action_changed)?;
            d.set_item("verdict", r.verdict.to_string())?;
            d.set_item("exceptions", &r.exceptions)?;
            list.append(d)?;
        }
        Ok(list.into_any())
    }

    /// Observations (and masks, or every action feasible) as states to decide in.
    pub(super) fn sampled_states(
        &self,
        states: &Bound<'_, PyAny>,
        action_masks: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Vec<SampledState>> {
        let masks: Option<Vec<Bound<'_, PyAny>>> = action_masks
            .filter(|m| !m.is_none())
            .map(|m| {
                m.try_iter()?
                    .map(|item| m.py().check_signals().and(item))
                    .collect::<PyResult<_>>()
            })
            .transpose()?;
        let mut out = Vec::new();
        for (i, obs) in states.try_iter()?.enumerate() {
            // An endless iterator written in C runs no bytecode: let Ctrl-C through.
            states.py().check_signals()?;
            let state = unit_vector(&obs?, &format!("states[{i}]"))?;
            self.agent
                .network()
                .check_channel(STATE, &state)
                .map_err(|e| PyValueError::new_err(format!("states[{i}]: {e}")))?;
            let m = match &masks {
                Some(ms) => Some(ms.get(i).ok_or_else(|| {
                    PyValueError::new_err(format!(
                        "action_masks has {} entries, fewer than the states",
                        ms.len()
                    ))
                })?),
                None => None,
            };
            let mask = mask(m, self.agent.action_count(), &format!("action_masks[{i}]"))?;
            out.push(SampledState { state, mask });
        }
        if let Some(ms) = &masks
            && ms.len() != out.len()
        {
            return Err(PyValueError::new_err(format!(
                "action_masks has {} entries for {} states",
                ms.len(),
                out.len()
            )));
        }
        Ok(out)
    }
}
