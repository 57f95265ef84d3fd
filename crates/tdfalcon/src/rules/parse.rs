//! The rule language (SPEC 3.2): lexer (winnow), parser and error reporting.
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
//! errors of a line are all reported, and parsing goes on with the next line.

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use miette::{Diagnostic, NamedSource, SourceSpan};
use thiserror::Error;
use winnow::ascii::{digit0, digit1};
use winnow::combinator::{alt, opt};
use winnow::prelude::*;
use winnow::token::{any, one_of, take_while};

use super::rule::{Condition, Consequent, Rule, Test, Value};
use super::schema::Schema;
use super::translate::{
    Part, TranslateError, check_condition, check_consequent, check_reward, missing_consequents,
};

// ---------------------------------------------------------------------------------------------
// Lexer

#[derive(Debug, Clone, Copy, PartialEq)]
enum Tok<'s> {
    Word(&'s str),
    Number(&'s str),
    Eq,
    Ne,
    Le,
    Ge,
    Lt,
    Gt,
    LBracket,
    RBracket,
    LBrace,
    RBrace,
    LParen,
    RParen,
    Comma,
    Colon,
    Other(&'s str),
}

/// A token and its byte range within its line.
#[derive(Debug, Clone, Copy)]
struct Token<'s> {
    tok: Tok<'s>,
    start: usize,
    end: usize,
}

fn word<'s>(input: &mut &'s str) -> winnow::Result<&'s str> {
    (
        one_of(|c: char| c.is_ascii_alphabetic() || c == '_'),
        take_while(0.., |c: char| c.is_ascii_alphanumeric() || c == '_'),
    )
        .take()
        .parse_next(input)
}

fn number<'s>(input: &mut &'s str) -> winnow::Result<&'s str> {
    (
        opt(one_of(['+', '-'])),
        alt(((digit1, opt(('.', digit0))).void(), ('.', digit1).void())),
    )
        .take()
        .parse_next(input)
}

fn operator<'s>(input: &mut &'s str) -> winnow::Result<Tok<'s>> {
    // Two-character operators first, so that `<=` is not read as `<` then `=`.
    alt((
        alt((
            "==".value(Tok::Eq),
            "!=".value(Tok::Ne),
            "<>".value(Tok::Ne),
            "<=".value(Tok::Le),
            ">=".value(Tok::Ge),
        )),
        alt((
            '≠'.value(Tok::Ne),
            '≤'.value(Tok::Le),
            '≥'.value(Tok::Ge),
            '='.value(Tok::Eq),
            '<'.value(Tok::Lt),
            '>'.value(Tok::Gt),
        )),
    ))
    .parse_next(input)
}

fn punctuation<'s>(input: &mut &'s str) -> winnow::Result<Tok<'s>> {
    alt((
        '['.value(Tok::LBracket),
        ']'.value(Tok::RBracket),
        '{'.value(Tok::LBrace),
        '}'.value(Tok::RBrace),
        '('.value(Tok::LParen),
        ')'.value(Tok::RParen),
        ','.value(Tok::Comma),
        ':'.value(Tok::Colon),
    ))
    .parse_next(input)
}

fn token<'s>(input: &mut &'s str) -> winnow::Result<Tok<'s>> {
    alt((
        word.map(Tok::Word),
        number.map(Tok::Number),
        operator,
        punctuation,
        any.take().map(Tok::Other),
    ))
    .parse_next(input)
}

fn blanks<'s>(input: &mut &'s str) -> winnow::Result<&'s str> {
    take_while(0.., char::is_whitespace).parse_next(input)
}

/// Split one line (without its comment) into tokens. Never fails: a character that starts
/// no token becomes an `Other` token, which the parser reports.
fn lex(line: &str) -> Vec<Token<'_>> {
    let mut rest = line;
    let mut out = Vec::new();
    loop {
        if blanks.parse_next(&mut rest).is_err() {
            break;
        }
        if rest.is_empty() {
            break;
        }
        let start = line.len() - rest.len();
        match token.parse_next(&mut rest) {
            Ok(tok) => out.push(Token {
                tok,
                start,
                end: line.len() - rest.len(),
            }),
            // Unreachable (`any` accepts every character), but never loop without progress.
            Err(_) => break,
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Errors

/// What kind of problem a [`RuleError`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RuleErrorKind {
    /// The line does not follow the grammar.
    Syntax,
    /// The schema has no such attribute (on that side of `THEN`).
    UnknownAttribute,
    /// A categorical attribute has no such value, or a numeric attribute was given a name.
    UnknownValue,
    /// A number outside [0, 1], or `in [a, b]` with `a > b`.
    OutOfRange,
    /// A reward outside [0, 1].
    RewardOutOfRange,
    /// A state attribute after `THEN`, or an action attribute before it.
    WrongChannel,
    /// Two conditions on one attribute.
    DuplicateCondition,
    /// Two consequents for one action attribute.
    DuplicateConsequent,
    /// An action attribute without a consequent.
    MissingConsequent,
    /// A label used by an earlier rule of the file.
    DuplicateLabel,
    /// A test the attribute's kind does not allow (`<=` on a categorical attribute, numeric
    /// `!= 0.5`, strict `<`, ...).
    Unsupported,
}

impl RuleErrorKind {
    fn short(self) -> &'static str {
        match self {
            RuleErrorKind::Syntax => "syntax error",
            RuleErrorKind::UnknownAttribute => "unknown attribute",
            RuleErrorKind::UnknownValue => "unknown value",
            RuleErrorKind::OutOfRange => "out of range",
            RuleErrorKind::RewardOutOfRange => "reward out of range",
            RuleErrorKind::WrongChannel => "wrong side of THEN",
            RuleErrorKind::DuplicateCondition => "second test of this attribute",
            RuleErrorKind::DuplicateConsequent => "second value for this attribute",
            RuleErrorKind::MissingConsequent => "missing consequent",
            RuleErrorKind::DuplicateLabel => "label used before",
            RuleErrorKind::Unsupported => "not supported",
        }
    }
}

fn kind_of(error: &TranslateError) -> RuleErrorKind {
    match error {
        TranslateError::UnknownAttribute { .. } => RuleErrorKind::UnknownAttribute,
        TranslateError::UnknownValue { .. } | TranslateError::NotANumber { .. } => {
            RuleErrorKind::UnknownValue
        }
        TranslateError::OutOfRange { .. } | TranslateError::EmptyRange { .. } => {
            RuleErrorKind::OutOfRange
        }
        TranslateError::RewardOutOfRange { .. } => RuleErrorKind::RewardOutOfRange,
        TranslateError::WrongChannel { .. } => RuleErrorKind::WrongChannel,
        TranslateError::DuplicateCondition { .. } => RuleErrorKind::DuplicateCondition,
        TranslateError::DuplicateConsequent { .. } => RuleErrorKind::DuplicateConsequent,
        TranslateError::MissingConsequent { .. } => RuleErrorKind::MissingConsequent,
        TranslateError::Unsupported { .. } | TranslateError::Margin(_) => {
            RuleErrorKind::Unsupported
        }
    }
}

/// One problem in a rule file, with its place. Its `Display` is self-contained:
///
/// ```text
/// p1.rules:3:47: unknown value `Fronts` for attribute `TargetBearing` (expected one of Front, ...)
///   3 | P1R1: IF FrontSonar != 1 AND TargetBearing = Fronts THEN Move Front (REWARD = 1)
///     |                                              ^^^^^^
/// ```
///
/// It is also a [`miette::Diagnostic`] with the file as source code and the span labelled,
/// for miette's renderers.
#[derive(Debug, Clone, Diagnostic)]
#[diagnostic(code(tdfalcon::rules))]
pub struct RuleError {
    kind: RuleErrorKind,
    message: String,
    file: String,
    line: usize,
    column: usize,
    line_text: String,
    /// Characters of the line before the caret, and carets to draw.
    caret: (usize, usize),
    #[source_code]
    source_code: NamedSource<Arc<str>>,
    #[label("{label}")]
    span: SourceSpan,
    label: &'static str,
    #[help]
    help: Option<String>,
}

impl RuleError {
    /// The kind of problem.
    pub fn kind(&self) -> RuleErrorKind {
        self.kind
    }

    /// The message alone (without place, source line or caret).
    pub fn message(&self) -> &str {
        &self.message
    }

    /// The file name given to the parser.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The line, from 1.
    pub fn line(&self) -> usize {
        self.line
    }

    /// The column, from 1, counted in characters.
    pub fn column(&self) -> usize {
        self.column
    }

    /// The text of the line (comment included, line break excluded).
    pub fn source_line(&self) -> &str {
        &self.line_text
    }

    /// The byte span within the whole file.
    pub fn span(&self) -> SourceSpan {
        self.span
    }

    /// A hint, when there is one.
    pub fn help(&self) -> Option<&str> {
        self.help.as_deref()
    }
}

impl fmt::Display for RuleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{}:{}:{}: {}",
            self.file, self.line, self.column, self.message
        )?;
        let gutter = self.line.to_string();
        let pad = " ".repeat(gutter.len());
        writeln!(f, "  {gutter} | {}", self.line_text)?;
        // Keep tabs so that the caret lines up under the same terminal tab stops.
        let lead: String = self
            .line_text
            .chars()
            .take(self.caret.0)
            .map(|c| if c == '\t' { '\t' } else { ' ' })
            .collect();
        write!(f, "  {pad} | {lead}{}", "^".repeat(self.caret.1.max(1)))?;
        if let Some(help) = &self.help {
            write!(f, "\n  {pad} = help: {help}")?;
        }
        Ok(())
    }
}

impl std::error::Error for RuleError {}

/// Every problem found in one rule file, in order of line and column.
#[derive(Debug, Clone, Diagnostic)]
#[diagnostic(code(tdfalcon::rules))]
pub struct RuleErrors {
    file: String,
    #[related]
    errors: Vec<RuleError>,
}

impl RuleErrors {
    /// The errors, in order.
    pub fn errors(&self) -> &[RuleError] {
        &self.errors
    }

    /// The file name given to the parser.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// Number of errors.
    pub fn len(&self) -> usize {
        self.errors.len()
    }

    /// Whether there is no error (never the case for a returned `RuleErrors`).
    pub fn is_empty(&self) -> bool {
        self.errors.is_empty()
    }
}

impl fmt::Display for RuleErrors {
    /// Every error as [`RuleError`] prints it, then a count.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for e in &self.errors {
            writeln!(f, "{e}")?;
        }
        let n = self.errors.len();
        write!(
            f,
            "{n} error{} in {}",
            if n == 1 { "" } else { "s" },
            self.file
        )
    }
}

impl std::error::Error for RuleErrors {}

/// Reading a rule file failed.
#[derive(Debug, Error, Diagnostic)]
pub enum ReadRulesError {
    /// The file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file has errors.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Parse(#[from] RuleErrors),
}

// ---------------------------------------------------------------------------------------------
// Parser

/// A syntax or checking problem within one line (byte span within the line).
struct LineError {
    kind: RuleErrorKind,
    message: String,
    start: usize,
    end: usize,
    help: Option<String>,
}

type Span = (usize, usize);

struct RawCondition {
    attribute: String,
    attribute_span: Span,
    operator: Span,
    test: Test,
    values: Vec<Span>,
}

struct RawConsequent {
    attribute: String,
    attribute_span: Span,
    value: Value,
    value_span: Span,
}

struct RawRule {
    label: Option<(String, Span)>,
    conditions: Vec<RawCondition>,
    consequents: Vec<RawConsequent>,
    reward: Option<(f32, Span)>,
}

struct LineParser<'t, 's> {
    schema: &'t Schema,
    tokens: &'t [Token<'s>],
    pos: usize,
    /// Byte length of the line (where "end of line" errors point).
    len: usize,
}

fn is_keyword(tok: &Tok<'_>, keyword: &str) -> bool {
    matches!(tok, Tok::Word(w) if w.eq_ignore_ascii_case(keyword))
}

fn describe(tok: Option<&Token<'_>>, line: &str) -> String {
    match tok {
        None => "end of line".to_string(),
        Some(t) => match line.get(t.start..t.end) {
            Some(text) => format!("`{text}`"),
            None => "a token".to_string(),
        },
    }
}

impl<'t, 's> LineParser<'t, 's> {
    fn peek(&self) -> Option<&'t Token<'s>> {
        self.tokens.get(self.pos)
    }

    fn peek_at(&self, ahead: usize) -> Option<&'t Token<'s>> {
        self.tokens.get(self.pos + ahead)
    }

    fn bump(&mut self) -> Option<&'t Token<'s>> {
        let t = self.tokens.get(self.pos);
        if t.is_some() {
            self.pos += 1;
        }
        t
    }

    fn at_keyword(&self, keyword: &str) -> bool {
        self.peek().is_some_and(|t| is_keyword(&t.tok, keyword))
    }

    fn here(&self) -> Span {
        match self.peek() {
            Some(t) => (t.start, t.end),
            None => (self.len, self.len),
        }
    }

    fn expected(&self, what: &str, line: &str) -> LineError {
        let (start, end) = self.here();
        LineError {
            kind: RuleErrorKind::Syntax,
            message: format!("expected {what}, found {}", describe(self.peek(), line)),
            start,
            end,
            help: None,
        }
    }

    /// When `attribute = before` is followed by the word at the cursor and the two words
    /// joined are a value of the attribute (`Diagonal Right`), say so.
    fn joined_hint(&self, attribute: &str, before: &Value, mut e: LineError) -> LineError {
        if let (Value::Category(v), Some(Tok::Word(w))) = (before, self.peek().map(|t| t.tok)) {
            let joined = format!("{v}{w}");
            if self
                .schema
                .attribute(attribute)
                .is_some_and(|a| a.value_index(&joined).is_some())
            {
                e.help = Some(format!(
                    "did you mean `{joined}`? (value names have no spaces)"
                ));
            }
        }
        e
    }

    fn word(&mut self, what: &str, line: &str) -> Result<(&'s str, Span), LineError> {
        match self.peek() {
            Some(Token {
                tok: Tok::Word(w),
                start,
                end,
            }) => {
                self.pos += 1;
                Ok((w, (*start, *end)))
            }
            _ => Err(self.expected(what, line)),
        }
    }

    fn number(&mut self, what: &str, line: &str) -> Result<(f32, Span), LineError> {
        match self.peek() {
            Some(Token {
                tok: Tok::Number(n),
                start,
                end,
            }) => {
                self.pos += 1;
                match n.parse::<f32>() {
                    Ok(v) => Ok((v, (*start, *end))),
                    Err(_) => Err(LineError {
                        kind: RuleErrorKind::Syntax,
                        message: format!("`{n}` is not a number"),
                        start: *start,
                        end: *end,
                        help: None,
                    }),
                }
            }
            _ => Err(self.expected(what, line)),
        }
    }

    /// A value (a number or a name). `THEN`, `AND` and `REWARD` are not taken as values, so
    /// that a forgotten value is reported where it is missing.
    fn value(&mut self, what: &str, line: &str) -> Result<(Value, Span), LineError> {
        match self.peek().map(|t| t.tok) {
            Some(Tok::Number(_)) => {
                let (v, span) = self.number(what, line)?;
                Ok((Value::Number(v), span))
            }
            Some(tok @ Tok::Word(_))
                if !["THEN", "AND", "REWARD"]
                    .iter()
                    .any(|k| is_keyword(&tok, k)) =>
            {
                let (w, span) = self.word(what, line)?;
                Ok((Value::Category(w.to_string()), span))
            }
            _ => Err(self.expected(what, line)),
        }
    }

    fn punct(&mut self, tok: Tok<'_>, what: &str, line: &str) -> Result<Span, LineError> {
        match self.peek() {
            Some(t) if t.tok == tok => {
                self.pos += 1;
                Ok((t.start, t.end))
            }
            _ => Err(self.expected(what, line)),
        }
    }

    fn condition(&mut self, line: &str) -> Result<RawCondition, LineError> {
        let (attribute, attribute_span) = self.word("an attribute name", line)?;
        let op_token = self.peek();
        let operator = self.here();
        let (test, values) = match op_token.map(|t| t.tok) {
            Some(Tok::Eq) => {
                self.bump();
                let (v, span) = self.value("a value after `=`", line)?;
                (Test::Is(v), vec![span])
            }
            Some(Tok::Ne) => {
                self.bump();
                let (v, span) = self.value("a value after `!=`", line)?;
                (Test::IsNot(v), vec![span])
            }
            Some(Tok::Le) => {
                self.bump();
                let (v, span) = self.number("a number after `<=`", line)?;
                (Test::AtMost(v), vec![span])
            }
            Some(Tok::Ge) => {
                self.bump();
                let (v, span) = self.number("a number after `>=`", line)?;
                (Test::AtLeast(v), vec![span])
            }
            Some(Tok::Lt | Tok::Gt) => {
                let (start, end) = operator;
                let (strict, closed) = if op_token.is_some_and(|t| t.tok == Tok::Lt) {
                    ("<", "<=")
                } else {
                    (">", ">=")
                };
                return Err(LineError {
                    kind: RuleErrorKind::Unsupported,
                    message: format!(
                        "strict `{strict}` is not supported: rules translate to closed boxes, use `{closed}`"
                    ),
                    start,
                    end,
                    help: None,
                });
            }
            Some(tok) if is_keyword(&tok, "in") => {
                self.bump();
                match self.peek().map(|t| t.tok) {
                    Some(Tok::LBracket) => {
                        self.bump();
                        let (low, low_span) = self.number("a number (the lower bound)", line)?;
                        self.punct(Tok::Comma, "`,`", line)?;
                        let (high, high_span) = self.number("a number (the upper bound)", line)?;
                        self.punct(Tok::RBracket, "`]`", line)?;
                        (Test::Within { low, high }, vec![low_span, high_span])
                    }
                    Some(Tok::LBrace) => {
                        self.bump();
                        let mut members = Vec::new();
                        let mut spans = Vec::new();
                        loop {
                            let (v, span) = self.word("a value name", line)?;
                            members.push(v.to_string());
                            spans.push(span);
                            match self.peek().map(|t| t.tok) {
                                Some(Tok::Comma) => {
                                    self.bump();
                                }
                                Some(Tok::RBrace) => {
                                    self.bump();
                                    break;
                                }
                                _ => return Err(self.expected("`,` or `}`", line)),
                            }
                        }
                        (Test::OneOf(members), spans)
                    }
                    _ => return Err(self.expected("`[` or `{` after `in`", line)),
                }
            }
            _ => {
                return Err(self.expected(
                    &format!("an operator (`=`, `!=`, `<=`, `>=` or `in`) after `{attribute}`"),
                    line,
                ));
            }
        };
        Ok(RawCondition {
            attribute: attribute.to_string(),
            attribute_span,
            operator,
            test,
            values,
        })
    }

    fn consequent(&mut self, line: &str) -> Result<RawConsequent, LineError> {
        let (attribute, attribute_span) =
            self.word("an action attribute (e.g. `Move Left`)", line)?;
        if self.peek().is_some_and(|t| t.tok == Tok::Eq) {
            self.bump();
        }
        let (value, value_span) = self.value(&format!("a value for `{attribute}`"), line)?;
        Ok(RawConsequent {
            attribute: attribute.to_string(),
            attribute_span,
            value,
            value_span,
        })
    }

    fn reward_value(&mut self, line: &str) -> Result<(f32, Span), LineError> {
        if self.peek().is_some_and(|t| t.tok == Tok::Eq) {
            self.bump();
        }
        self.number("a number after `REWARD`", line)
    }

    fn rule(&mut self, line: &str) -> Result<RawRule, LineError> {
        let mut label = None;
        if let (Some(first), Some(second)) = (self.peek(), self.peek_at(1))
            && second.tok == Tok::Colon
        {
            match first.tok {
                Tok::Word(w) => {
                    label = Some((w.to_string(), (first.start, first.end)));
                    self.pos += 2;
                }
                _ => {
                    return Err(LineError {
                        kind: RuleErrorKind::Syntax,
                        message: format!(
                            "{} is not a label: use letters, digits and `_`, starting with a letter",
                            describe(Some(first), line)
                        ),
                        start: first.start,
                        end: first.end,
                        help: None,
                    });
                }
            }
        }
        if label.is_none()
            && let (
                Some(Token {
                    tok: Tok::Word(w), ..
                }),
                Some(second),
            ) = (self.peek(), self.peek_at(1))
            && is_keyword(&second.tok, "IF")
            && !is_keyword(&Tok::Word(w), "IF")
        {
            return Err(LineError {
                kind: RuleErrorKind::Syntax,
                message: format!("expected `:` after the label `{w}`, found `IF`"),
                start: second.start,
                end: second.end,
                help: None,
            });
        }
        if !self.at_keyword("IF") {
            let what = if label.is_none() {
                "`IF` (or a label followed by `:`)"
            } else {
                "`IF`"
            };
            return Err(self.expected(what, line));
        }
        self.bump();
        let mut conditions = Vec::new();
        if self.at_keyword("TRUE") && self.peek_at(1).is_some_and(|t| is_keyword(&t.tok, "THEN")) {
            self.bump();
        } else {
            loop {
                let c = self.condition(line)?;
                let before = match &c.test {
                    Test::Is(v) | Test::IsNot(v) => Some(v.clone()),
                    _ => None,
                };
                let attribute = c.attribute.clone();
                conditions.push(c);
                if self.at_keyword("AND") {
                    self.bump();
                } else if self.at_keyword("THEN") {
                    break;
                } else {
                    let e = self.expected("`AND` or `THEN`", line);
                    return Err(match before {
                        Some(v) => self.joined_hint(&attribute, &v, e),
                        None => e,
                    });
                }
            }
        }
        self.bump(); // THEN
        let mut consequents = vec![self.consequent(line)?];
        while self.at_keyword("AND") || self.peek().is_some_and(|t| t.tok == Tok::Comma) {
            self.bump();
            consequents.push(self.consequent(line)?);
        }
        let mut reward = None;
        if self.peek().is_some_and(|t| t.tok == Tok::LParen) {
            self.bump();
            if !self.at_keyword("REWARD") {
                return Err(self.expected("`REWARD`", line));
            }
            self.bump();
            reward = Some(self.reward_value(line)?);
            self.punct(Tok::RParen, "`)`", line)?;
        } else if self.at_keyword("REWARD") {
            self.bump();
            reward = Some(self.reward_value(line)?);
        }
        if self.peek().is_some() {
            if reward.is_some() {
                return Err(self.expected("the end of the rule", line));
            }
            let e = self.expected("`AND`, `REWARD` or the end of the rule", line);
            return Err(match consequents.last() {
                Some(c) => self.joined_hint(&c.attribute, &c.value, e),
                None => e,
            });
        }
        Ok(RawRule {
            label,
            conditions,
            consequents,
            reward,
        })
    }
}

fn span_of(part: Part, attribute: Span, operator: Span, values: &[Span]) -> Span {
    let value = |i: usize| values.get(i).copied().unwrap_or(operator);
    match part {
        Part::Attribute => attribute,
        Part::Operator => (attribute.0, values.last().map_or(operator.1, |v| v.1)),
        Part::Value(i) => value(i),
        Part::Values => (value(0).0, values.last().map_or(operator.1, |v| v.1)),
    }
}

fn checking_error(error: TranslateError, (start, end): Span) -> LineError {
    LineError {
        kind: kind_of(&error),
        message: error.to_string(),
        help: error.help(),
        start,
        end,
    }
}

/// Check a syntactically correct rule against the schema; every problem is pushed.
fn check(schema: &Schema, raw: &RawRule, errors: &mut Vec<LineError>) {
    let mut seen: Vec<String> = Vec::new();
    for c in &raw.conditions {
        let condition = Condition {
            attribute: c.attribute.clone(),
            test: c.test.clone(),
        };
        match check_condition(schema, &condition, 1.0) {
            Err((e, part)) => errors.push(checking_error(
                e,
                span_of(part, c.attribute_span, c.operator, &c.values),
            )),
            Ok((attr, _)) if seen.contains(&attr.name) => errors.push(checking_error(
                TranslateError::DuplicateCondition {
                    attribute: attr.name.clone(),
                },
                c.attribute_span,
            )),
            Ok((attr, _)) => seen.push(attr.name.clone()),
        }
    }
    seen.clear();
    let mut valid = Vec::new();
    for c in &raw.consequents {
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
            Ok((attr, _)) if seen.contains(&attr.name) => errors.push(checking_error(
                TranslateError::DuplicateConsequent {
                    attribute: attr.name.clone(),
                },
                c.attribute_span,
            )),
            Ok((attr, _)) => {
                seen.push(attr.name.clone());
                valid.push(consequent);
            }
        }
    }
    // Only report missing consequents when every written one names a known action attribute
    // (a misspelt one is more likely the missing one).
    let all_known = raw
        .consequents
        .iter()
        .all(|c| schema.attribute(&c.attribute).is_some());
    if all_known {
        let first = raw.consequents.first().map_or((0, 0), |c| c.attribute_span);
        let last = raw.consequents.last().map_or((0, 0), |c| c.value_span);
        for attr in missing_consequents(schema, &valid) {
            errors.push(checking_error(
                TranslateError::MissingConsequent {
                    attribute: attr.name.clone(),
                },
                (first.0, last.1),
            ));
        }
    }
    if let Some((reward, span)) = raw.reward
        && let Err(e) = check_reward(reward)
    {
        errors.push(checking_error(e, span));
    }
}

fn build_error(
    e: LineError,
    file: &str,
    line_no: usize,
    line_text: &str,
    line_offset: usize,
    source_code: &NamedSource<Arc<str>>,
) -> RuleError {
    let before = line_text.get(..e.start).unwrap_or(line_text);
    let caret_start = before.chars().count();
    let caret_len = line_text
        .get(e.start..e.end)
        .map_or(1, |s| s.chars().count());
    RuleError {
        label: e.kind.short(),
        kind: e.kind,
        message: e.message,
        file: file.to_string(),
        line: line_no,
        column: caret_start + 1,
        line_text: line_text.to_string(),
        caret: (caret_start, caret_len),
        source_code: source_code.clone(),
        span: SourceSpan::new(
            (line_offset + e.start).into(),
            e.end.saturating_sub(e.start),
        ),
        help: e.help,
    }
}

/// Parse a rule file. `file_name` is used in messages and recorded in every rule.
///
/// Returns every rule, or every problem of the file at once (in order of line and column).
pub fn parse_rules(
    schema: &Schema,
    file_name: &str,
    source: &str,
) -> Result<Vec<Rule>, RuleErrors> {
    let source_code = NamedSource::new(file_name, Arc::<str>::from(source));
    let mut rules = Vec::new();
    let mut errors = Vec::new();
    let mut labels: HashMap<String, usize> = HashMap::new();
    let mut offset = 0;
    for (index, raw_line) in source.split('\n').enumerate() {
        let line_no = index + 1;
        let line_offset = offset;
        offset += raw_line.len() + 1;
        let line_text = raw_line.strip_suffix('\r').unwrap_or(raw_line);
        let code = match line_text.find('#') {
            Some(i) => line_text.get(..i).unwrap_or(line_text),
            None => line_text,
        };
        let tokens = lex(code);
        if tokens.is_empty() {
            continue;
        }
        let mut parser = LineParser {
            schema,
            tokens: &tokens,
            pos: 0,
            len: code.trim_end().len(),
        };
        let mut line_errors = Vec::new();
        match parser.rule(code) {
            Err(e) => line_errors.push(e),
            Ok(raw) => {
                check(schema, &raw, &mut line_errors);
                if let Some((label, (start, end))) = &raw.label {
                    if let Some(first) = labels.get(label) {
                        line_errors.push(LineError {
                            kind: RuleErrorKind::DuplicateLabel,
                            message: format!(
                                "duplicate label `{label}` (first used on line {first})"
                            ),
                            start: *start,
                            end: *end,
                            help: Some("every labelled rule of a file needs its own label".into()),
                        });
                    } else {
                        labels.insert(label.clone(), line_no);
                    }
                }
                if line_errors.is_empty() {
                    rules.push(Rule {
                        label: raw
                            .label
                            .map_or_else(|| format!("line {line_no}"), |(l, _)| l),
                        file: file_name.to_string(),
                        line: line_no,
                        source: code.trim().to_string(),
                        conditions: raw
                            .conditions
                            .into_iter()
                            .map(|c| Condition {
                                attribute: c.attribute,
                                test: c.test,
                            })
                            .collect(),
                        consequents: raw
                            .consequents
                            .into_iter()
                            .map(|c| Consequent {
                                attribute: c.attribute,
                                value: c.value,
                            })
                            .collect(),
                        reward: raw.reward.map_or(1.0, |(r, _)| r),
                    });
                }
            }
        }
        line_errors.sort_by_key(|e| (e.start, e.end));
        errors.extend(
            line_errors
                .into_iter()
                .map(|e| build_error(e, file_name, line_no, line_text, line_offset, &source_code)),
        );
    }
    if errors.is_empty() {
        Ok(rules)
    } else {
        Err(RuleErrors {
            file: file_name.to_string(),
            errors,
        })
    }
}

/// Read and parse a rule file; the path as given is the file name in messages.
pub fn read_rules(schema: &Schema, path: impl AsRef<Path>) -> Result<Vec<Rule>, ReadRulesError> {
    let path = path.as_ref();
    let source = std::fs::read_to_string(path).map_err(|source| ReadRulesError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(parse_rules(schema, &path.display().to_string(), &source)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(line: &str) -> Vec<Tok<'_>> {
        lex(line).into_iter().map(|t| t.tok).collect()
    }

    #[test]
    fn lexes_the_papers_notation() {
        assert_eq!(
            kinds("P1R6: IF LeftSonar ≠ 1 THEN Move Left(REWARD = 1)"),
            vec![
                Tok::Word("P1R6"),
                Tok::Colon,
                Tok::Word("IF"),
                Tok::Word("LeftSonar"),
                Tok::Ne,
                Tok::Number("1"),
                Tok::Word("THEN"),
                Tok::Word("Move"),
                Tok::Word("Left"),
                Tok::LParen,
                Tok::Word("REWARD"),
                Tok::Eq,
                Tok::Number("1"),
                Tok::RParen,
            ]
        );
    }

    #[test]
    fn lexes_numbers_and_junk() {
        assert_eq!(
            kinds("-0.5 .25 1. <= >= != == < > ≤ ≥ @"),
            vec![
                Tok::Number("-0.5"),
                Tok::Number(".25"),
                Tok::Number("1."),
                Tok::Le,
                Tok::Ge,
                Tok::Ne,
                Tok::Eq,
                Tok::Lt,
                Tok::Gt,
                Tok::Le,
                Tok::Ge,
                Tok::Other("@"),
            ]
        );
        assert_eq!(kinds("-x"), vec![Tok::Other("-"), Tok::Word("x")]);
    }

    #[test]
    fn numbers_parse_as_f32() {
        for (text, v) in [("1.", 1.0f32), (".5", 0.5), ("+0.25", 0.25), ("-0", 0.0)] {
            assert_eq!(text.parse::<f32>(), Ok(v));
        }
    }
}
