//! Parameter overrides: a preset's values with a few keys changed, the one configuration
//! path of the `tdfalcon` command's TOML files and of the Python keyword arguments.
//!
//! The overrides are merged into the base's serde form, objects key by key (recursively) and
//! anything else replaced, then the whole is read back. There is one policy for unknown keys:
//! **a key the base does not have is refused**, naming its path and the keys that exist, so a
//! misspelt parameter never passes silently. A value of the wrong type is refused naming its
//! path too.

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;
use thiserror::Error;

/// Why overrides could not be applied.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum OverrideError {
    /// A key the parameters do not have.
    #[error("unknown parameter `{path}` (expected one of {})", .known.join(", "))]
    UnknownKey {
        /// Its dotted path, e.g. `state.vigilanc`.
        path: String,
        /// The keys that exist at that level.
        known: Vec<String>,
    },
    /// A value that does not read as the parameter's type.
    #[error("parameter `{path}`: {message}")]
    Invalid {
        /// Its dotted path (empty when the overrides are not an object).
        path: String,
        /// What is wrong, e.g. `invalid type: string "0.5", expected f32`.
        message: String,
    },
}

/// `base` with `overrides` merged in (see the [module docs](self)).
pub fn with_overrides<T: Serialize + DeserializeOwned>(
    base: &T,
    overrides: Value,
) -> Result<T, OverrideError> {
    let invalid = |path: &str, e: serde_json::Error| OverrideError::Invalid {
        path: path.to_string(),
        message: e.to_string(),
    };
    let base_value = serde_json::to_value(base).map_err(|e| invalid("", e))?;
    let mut leaves = Vec::new();
    let mut value = base_value.clone();
    merge(&mut value, overrides, "", &mut leaves)?;
    match serde_json::from_value(value) {
        Ok(t) => Ok(t),
        Err(e) => {
            // Name the override at fault: the first whose value alone does not read back.
            for (path, leaf) in leaves {
                let mut one = base_value.clone();
                set_path(&mut one, &path, leaf);
                if let Err(e) = serde_json::from_value::<T>(one) {
                    return Err(invalid(&path, e));
                }
            }
            Err(invalid("", e))
        }
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// Merge `over` into `base`, recording every replaced value with its path.
fn merge(
    base: &mut Value,
    over: Value,
    path: &str,
    leaves: &mut Vec<(String, Value)>,
) -> Result<(), OverrideError> {
    match (base, over) {
        (Value::Object(base), Value::Object(over)) => {
            for (key, value) in over {
                let here = join(path, &key);
                match base.get_mut(&key) {
                    Some(slot) => merge(slot, value, &here, leaves)?,
                    None => {
                        return Err(OverrideError::UnknownKey {
                            path: here,
                            known: base.keys().cloned().collect(),
                        });
                    }
                }
            }
            Ok(())
        }
        (Value::Object(base), over) if !over.is_null() => Err(OverrideError::Invalid {
            path: path.to_string(),
            message: format!(
                "expected a table of {} (e.g. {{\"{}\": ...}}), got {over}",
                base.keys().cloned().collect::<Vec<_>>().join(", "),
                base.keys().next().map_or("", String::as_str)
            ),
        }),
        (slot, over) => {
            leaves.push((path.to_string(), over.clone()));
            *slot = over;
            Ok(())
        }
    }
}

fn set_path(value: &mut Value, path: &str, leaf: Value) {
    if path.is_empty() {
        *value = leaf;
        return;
    }
    let mut slot = value;
    for key in path.split('.') {
        match slot.get_mut(key) {
            Some(next) => slot = next,
            None => return,
        }
    }
    *slot = leaf;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::{Selection, TdFalconParams};
    use serde_json::json;

    #[test]
    fn nested_keys_merge_and_the_rest_stays() {
        let base = TdFalconParams::paper();
        let p = base
            .with_overrides(json!({"learning_rate": 0.25, "state": {"vigilance": 0.5}}))
            .unwrap();
        assert_eq!(p.td.learning_rate, 0.25);
        assert_eq!(p.state.vigilance, 0.5);
        assert_eq!(p.state.alpha, base.state.alpha);
        assert_eq!(p.td.discount, base.td.discount);
    }

    #[test]
    fn an_unset_option_can_be_set() {
        let p = TdFalconParams::paper()
            .with_overrides(json!({"performance_vigilance_state": 0.3}))
            .unwrap();
        assert_eq!(p.performance.state_vigilance, Some(0.3));
    }

    #[test]
    fn unknown_keys_are_refused_with_their_path() {
        let e = TdFalconParams::paper()
            .with_overrides(json!({"state": {"vigilanc": 0.5}}))
            .unwrap_err();
        let text = e.to_string();
        assert!(
            text.starts_with("unknown parameter `state.vigilanc`"),
            "{text}"
        );
        assert!(text.contains("vigilance"), "{text}");
    }

    #[test]
    fn a_scalar_for_a_table_names_the_keys_it_takes() {
        let e = TdFalconParams::paper()
            .with_overrides(json!({"state": 0.2}))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("parameter `state`: expected a table of alpha, beta, gamma, vigilance"),
            "{e}"
        );
        assert!(!e.contains("ChannelSettings"), "{e}");
    }

    #[test]
    fn a_value_of_the_wrong_type_names_the_parameter() {
        let e = TdFalconParams::paper()
            .with_overrides(json!({"discount": 0.5, "learning_rate": "0.5"}))
            .unwrap_err();
        let OverrideError::Invalid { path, message } = e else {
            panic!("{e:?}")
        };
        // A flat name is read as the key of its section, and named so.
        assert_eq!(path, "td.learning_rate");
        assert!(message.contains("expected f32"), "{message}");
        let e = TdFalconParams::paper()
            .with_overrides(json!({"td": {"learning_rate": true}}))
            .unwrap_err();
        assert!(
            e.to_string().starts_with("parameter `td.learning_rate`:"),
            "{e}"
        );
    }

    #[test]
    fn flat_names_set_the_keys_of_their_sections() {
        let base = TdFalconParams::paper();
        let flat = base
            .with_overrides(json!({
                "learning_rate": 0.25,
                "performance_vigilance_state": 0.3,
                "exploration_state_vigilance": 0.05,
                "rule_trust": true,
                "td": {"discount": 0.8},
                "selection": "per-action-evaluation",
            }))
            .unwrap();
        let grouped = base
            .with_overrides(json!({
                "td": {"learning_rate": 0.25, "discount": 0.8},
                "performance": {"state_vigilance": 0.3},
                "exploration": {"state_vigilance": 0.05},
                "trust": {"rule_trust": true},
                "selection": {"mode": "per-action-evaluation"},
            }))
            .unwrap();
        assert_eq!(flat, grouped);
        assert_eq!(flat.td.learning_rate, 0.25);
        assert_eq!(flat.td.discount, 0.8);
        assert_eq!(flat.exploration.state_vigilance, 0.05);
        assert!(flat.trust.rule_trust);
        assert_eq!(flat.selection.mode, Selection::PerActionEvaluation);
        assert_eq!(flat.selection.q_readout, base.selection.q_readout);
    }

    #[test]
    fn a_parameter_set_both_ways_is_refused() {
        let e = TdFalconParams::paper()
            .with_overrides(json!({"learning_rate": 0.2, "td": {"learning_rate": 0.3}}))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "parameter `td.learning_rate`: given twice, as `td.learning_rate` and by its flat \
             name `learning_rate`"
        );
        let e = TdFalconParams::paper()
            .with_overrides(json!({"td": 0.5, "discount": 0.8}))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`td` is a section of parameters"), "{e}");
    }
}
