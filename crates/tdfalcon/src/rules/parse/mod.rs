//! The rule language (docs/concepts/rules.md §3.2): lexer (winnow), parser and error reporting.
//!
//! ```text
//! # a comment
//! NR1:  IF LeftSonar = 1 THEN Move Left (REWARD = 0)
//! P1R1: IF FrontSonar != 1 AND TargetBearing = Front THEN Move Front (REWARD = 1)
//!       IF FrontSonar in [0, 0.5] AND TargetBearing in {Left, DiagonalLeft} THEN Move = Left REWARD 0.8
//! ```
//!
//! One rule per line. Grammar (keywords `IF`, `THEN`, `AND`, `REWARD`, `TRUE`, `in` are
//! case-insensitive; names are the schema's, case-sensitive):
//!
//! ```text
//! line        := [label ":"] "IF" antecedent "THEN" consequents [reward]
//! antecedent  := "TRUE" | condition ("AND" condition)*
//! condition   := Attr ("=" | "==") value | Attr ("!=" | "≠" | "<>") value
//!              | Attr ("<=" | "≤") number | Attr (">=" | "≥") number
//!              | Attr "in" "[" number "," number "]" | Attr "in" "{" Value ("," Value)* "}"
//! consequents := consequent (("AND" | ",") consequent)*
//! consequent  := Attr ["="] value
//! reward      := "(" "REWARD" ["="] number ")" | "REWARD" ["="] number
//! ```
//!
//! Every problem of a file is reported in one go: a syntax error ends its line, the other
//!
//! One file per stage: `lexer` (a line into tokens), `grammar` (tokens into a raw rule),
//! `checks` (a raw rule against the schema), `reader` (a whole file: lines, limits, labels)
//! and `errors` (what is reported, and how it is drawn).

mod checks;
mod errors;
mod grammar;
mod lexer;
mod reader;

pub use errors::{
    ReadRulesError, RuleError, RuleErrorKind, RuleErrors, SHOWN_CONTEXT_BYTES, SHOWN_LINE_BYTES,
};
pub use reader::{ParseLimits, parse_rules, parse_rules_limited, read_rules, rule_text};
