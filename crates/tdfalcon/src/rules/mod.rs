//! Symbolic IF-THEN rules: schema, language, translation, insertion, extraction and the
//! refinement report (docs/concepts/rules.md §3; the language reference is `docs/reference/rule-language.md`).
//!
//! ```
//! use tdfalcon::rules::{Role, Schema, parse_rules};
//!
//! let schema = Schema::builder()
//!     .numeric("FrontSonar", Role::State)
//!     .categorical("TargetBearing", Role::State, &["Front", "Right"])
//!     .categorical("Move", Role::Action, &["Left", "Front", "Right"])
//!     .build()
//!     .unwrap();
//! let rules = parse_rules(
//!     &schema,
//!     "example.rules",
//!     "R1: IF FrontSonar != 1 AND TargetBearing = Front THEN Move Front (REWARD = 1)",
//! )
//! .unwrap();
//! let t = rules[0].translate(&schema).unwrap();
//! assert_eq!(t.state, [0.0, 1.0, 1.0, 0.0]);
//! assert_eq!(t.action, [0.0, 1.0, 0.0]);
//! assert_eq!(t.reward, [1.0, 0.0]);
//! ```

pub mod extract;
pub mod insert;
mod insert_index;
mod inserted;
pub mod parse;
pub mod refine;
pub mod rule;
pub mod schema;
pub mod simplify;
pub mod translate;

pub use extract::{
    ExtractError, ExtractOptions, ExtractOptionsError, ExtractedRule, extract_network,
    extract_node, render_rules,
};
pub use insert::{
    Contradiction, Contradictions, InsertError, InsertOptions, InsertReport, InsertedRule,
    RuleBase, insert_rules,
};
pub use parse::{
    ParseLimits, ReadRulesError, RuleError, RuleErrorKind, RuleErrors, parse_rules,
    parse_rules_limited, read_rules, rule_text,
};
pub use refine::{
    RefinementRow, Verdict, VerdictThresholds, box_inside, refinement_row, render_refinement,
};
pub use rule::{Condition, Consequent, Rule, RuleRef, Test, Value, is_valid_label};
pub use schema::{AttrValue, Attribute, Kind, Role, Schema, SchemaBuilder, SchemaError};
pub use simplify::{SimplifiedRule, SimplifyError, SimplifyOptions, render_simplified, simplify};
pub use translate::{SchemaMismatch, TranslateError, TranslateOptions, TranslatedRule};
