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

use std::collections::{HashMap, HashSet};
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use miette::{Diagnostic, SourceSpan};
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
    /// A line or a file over a [`ParseLimits`] limit.
    Limit,
    /// Bytes that are not UTF-8.
    Encoding,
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
            RuleErrorKind::Limit => "over a limit",
            RuleErrorKind::Encoding => "not UTF-8",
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
/// A line longer than [`SHOWN_LINE_BYTES`] is shown as a window of about
/// [`SHOWN_CONTEXT_BYTES`] bytes on either side of the problem, with `…` where it was cut.
///
/// It is also a [`miette::Diagnostic`] whose source code is that same window of its own line
/// (with the right line number), so rendering one error costs the window, never the file,
/// and no column grows past what a terminal shows. Errors share the file's text: an error
/// costs no copy of its line.
#[derive(Debug, Clone, Diagnostic)]
#[diagnostic(code(tdfalcon::rules))]
pub struct RuleError {
    kind: RuleErrorKind,
    message: String,
    file: Arc<str>,
    line: usize,
    column: usize,
    /// Byte range of the line (comment included, line break excluded) within the file.
    line_range: (usize, usize),
    /// Characters of the line before the caret, and carets to draw.
    caret: (usize, usize),
    #[source_code]
    snippet: Snippet,
    /// The span within [`Snippet`]'s window.
    #[label("{label}")]
    snippet_span: SourceSpan,
    /// The span within the file.
    span: SourceSpan,
    label: &'static str,
    #[help]
    help: Option<String>,
}

/// A line no longer than this many bytes is shown whole in messages.
pub const SHOWN_LINE_BYTES: usize = 200;

/// Bytes shown on either side of a problem in a longer line.
pub const SHOWN_CONTEXT_BYTES: usize = 80;

/// The largest char boundary of `text` at or below `at`.
fn floor_boundary(text: &str, at: usize) -> usize {
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    at
}

/// The smallest char boundary of `text` at or above `at`.
fn ceil_boundary(text: &str, at: usize) -> usize {
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at += 1;
    }
    at
}

/// The part of a line shown for a problem at bytes `start..end` of it: the byte range, and
/// whether something was cut before and after it.
fn shown_window(line: &str, start: usize, end: usize) -> (usize, usize, bool, bool) {
    if line.len() <= SHOWN_LINE_BYTES {
        return (0, line.len(), false, false);
    }
    let from = floor_boundary(line, start.saturating_sub(SHOWN_CONTEXT_BYTES));
    let end = end.clamp(start, start.saturating_add(SHOWN_CONTEXT_BYTES));
    let to = ceil_boundary(line, end.saturating_add(SHOWN_CONTEXT_BYTES));
    (from, to, from > 0, to < line.len())
}

/// The window of one line that an error shows to miette: the file's text is shared, the
/// window is a range of it, and spans are relative to the window.
#[derive(Clone)]
struct Snippet {
    name: Arc<str>,
    text: Arc<str>,
    /// Byte range of the window within `text` (inside one line).
    window: (usize, usize),
    /// The line, from 0.
    line: usize,
    /// Characters of the line before the window.
    column: usize,
}

impl fmt::Debug for Snippet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Not the text: every error of a file shares it.
        write!(f, "Snippet({}:{})", self.name, self.line + 1)
    }
}

impl miette::SourceCode for Snippet {
    fn read_span<'a>(
        &'a self,
        span: &SourceSpan,
        context_lines_before: usize,
        context_lines_after: usize,
    ) -> Result<Box<dyn miette::SpanContents<'a> + 'a>, miette::MietteError> {
        let window = self
            .text
            .get(self.window.0..self.window.1)
            .unwrap_or_default();
        // The window is inside one line: context lines add nothing but the whole window.
        let inner = miette::SourceCode::read_span(
            window.as_bytes(),
            span,
            context_lines_before,
            context_lines_after,
        )?;
        let start = inner.span().offset();
        let column = self.column
            + window
                .get(..start)
                .map_or(0, |before| before.chars().count());
        Ok(Box::new(miette::MietteSpanContents::new_named(
            self.name.to_string(),
            inner.data(),
            *inner.span(),
            self.line + inner.line(),
            column,
            inner.line_count(),
        )))
    }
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
        self.snippet
            .text
            .get(self.line_range.0..self.line_range.1)
            .unwrap_or_default()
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
        let line = self.source_line();
        let start = self.span.offset().saturating_sub(self.line_range.0);
        let (from, to, cut_before, cut_after) = shown_window(line, start, start + self.span.len());
        let shown = line.get(from..to).unwrap_or_default();
        let (dots_before, dots_after) = (
            if cut_before { "…" } else { "" },
            if cut_after { "…" } else { "" },
        );
        writeln!(f, "  {gutter} | {dots_before}{shown}{dots_after}")?;
        // Keep tabs so that the caret lines up under the same terminal tab stops.
        let lead: String = dots_before
            .chars()
            .chain(shown.get(..start - from).unwrap_or_default().chars())
            .map(|c| if c == '\t' { '\t' } else { ' ' })
            .collect();
        let carets = if cut_before || cut_after {
            shown
                .get(start - from..)
                .unwrap_or_default()
                .chars()
                .count()
                .min(self.caret.1)
        } else {
            self.caret.1
        };
        write!(f, "  {pad} | {lead}{}", "^".repeat(carets.max(1)))?;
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

/// A name or token as quoted in a message: whole up to 60 characters, else its first 60
/// and `…` (a message never copies a long line).
fn shortened(text: &str) -> std::borrow::Cow<'_, str> {
    match text.char_indices().nth(60) {
        None => text.into(),
        Some((cut, _)) => format!("{}…", &text[..cut]).into(),
    }
}

fn describe(tok: Option<&Token<'_>>, line: &str) -> String {
    match tok {
        None => "end of line".to_string(),
        Some(t) => match line.get(t.start..t.end) {
            Some(text) => format!("`{}`", shortened(text)),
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
        let operator = self.here();
        let (test, values) = self.test(attribute, line)?;
        Ok(RawCondition {
            attribute: attribute.to_string(),
            attribute_span,
            operator,
            test,
            values,
        })
    }

    /// The operator at the cursor and what follows it: the test of a condition on
    /// `attribute`, and the spans of its values.
    fn test(&mut self, attribute: &str, line: &str) -> Result<(Test, Vec<Span>), LineError> {
        match self.peek().map(|t| t.tok) {
            Some(Tok::Eq) => {
                self.bump();
                let (v, span) = self.value("a value after `=`", line)?;
                Ok((Test::Is(v), vec![span]))
            }
            Some(Tok::Ne) => {
                self.bump();
                let (v, span) = self.value("a value after `!=`", line)?;
                Ok((Test::IsNot(v), vec![span]))
            }
            Some(Tok::Le) => {
                self.bump();
                let (v, span) = self.number("a number after `<=`", line)?;
                Ok((Test::AtMost(v), vec![span]))
            }
            Some(Tok::Ge) => {
                self.bump();
                let (v, span) = self.number("a number after `>=`", line)?;
                Ok((Test::AtLeast(v), vec![span]))
            }
            Some(tok @ (Tok::Lt | Tok::Gt)) => Err(self.strict_comparison(tok)),
            Some(tok) if is_keyword(&tok, "in") => {
                self.bump();
                self.membership(line)
            }
            _ => Err(self.expected(
                &format!("an operator (`=`, `!=`, `<=`, `>=` or `in`) after `{attribute}`"),
                line,
            )),
        }
    }

    /// The error for a strict `<` or `>` at the cursor: rules translate to closed boxes.
    fn strict_comparison(&self, tok: Tok<'_>) -> LineError {
        let (start, end) = self.here();
        let (strict, closed) = if tok == Tok::Lt {
            ("<", "<=")
        } else {
            (">", ">=")
        };
        LineError {
            kind: RuleErrorKind::Unsupported,
            message: format!(
                "strict `{strict}` is not supported: rules translate to closed boxes, use `{closed}`"
            ),
            start,
            end,
            help: None,
        }
    }

    /// What follows `in`: a range `[low, high]` or a set `{A, B, ...}`.
    fn membership(&mut self, line: &str) -> Result<(Test, Vec<Span>), LineError> {
        match self.peek().map(|t| t.tok) {
            Some(Tok::LBracket) => {
                self.bump();
                self.range(line)
            }
            Some(Tok::LBrace) => {
                self.bump();
                self.value_set(line)
            }
            _ => Err(self.expected("`[` or `{` after `in`", line)),
        }
    }

    /// `low, high]` (the `[` read).
    fn range(&mut self, line: &str) -> Result<(Test, Vec<Span>), LineError> {
        let (low, low_span) = self.number("a number (the lower bound)", line)?;
        self.punct(Tok::Comma, "`,`", line)?;
        let (high, high_span) = self.number("a number (the upper bound)", line)?;
        self.punct(Tok::RBracket, "`]`", line)?;
        Ok((Test::Within { low, high }, vec![low_span, high_span]))
    }

    /// `A, B, ...}` (the `{` read).
    fn value_set(&mut self, line: &str) -> Result<(Test, Vec<Span>), LineError> {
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
                    return Ok((Test::OneOf(members), spans));
                }
                _ => return Err(self.expected("`,` or `}`", line)),
            }
        }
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
        let label = self.label(line)?;
        if !self.at_keyword("IF") {
            let what = if label.is_none() {
                "`IF` (or a label followed by `:`)"
            } else {
                "`IF`"
            };
            return Err(self.expected(what, line));
        }
        self.bump();
        let conditions = self.antecedent(line)?;
        self.bump(); // THEN
        let consequents = self.consequents(line)?;
        let reward = self.reward(line)?;
        if self.peek().is_some() {
            return Err(self.trailing(reward.is_some(), &consequents, line));
        }
        Ok(RawRule {
            label,
            conditions,
            consequents,
            reward,
        })
    }

    /// An optional `label:` at the start of the line. A label that is not a word, and a
    /// word directly before `IF` (a label without its `:`), are errors.
    fn label(&mut self, line: &str) -> Result<Option<(String, Span)>, LineError> {
        let (Some(first), Some(second)) = (self.peek(), self.peek_at(1)) else {
            return Ok(None);
        };
        match first.tok {
            Tok::Word(w) if second.tok == Tok::Colon => {
                self.pos += 2;
                Ok(Some((w.to_string(), (first.start, first.end))))
            }
            _ if second.tok == Tok::Colon => Err(LineError {
                kind: RuleErrorKind::Syntax,
                message: format!(
                    "{} is not a label: use letters, digits and `_`, starting with a letter",
                    describe(Some(first), line)
                ),
                start: first.start,
                end: first.end,
                help: None,
            }),
            Tok::Word(w) if is_keyword(&second.tok, "IF") && !is_keyword(&first.tok, "IF") => {
                Err(LineError {
                    kind: RuleErrorKind::Syntax,
                    message: format!("expected `:` after the label `{w}`, found `IF`"),
                    start: second.start,
                    end: second.end,
                    help: None,
                })
            }
            _ => Ok(None),
        }
    }

    /// The conditions between `IF` and `THEN` (none for `TRUE`), up to `THEN` (not read).
    fn antecedent(&mut self, line: &str) -> Result<Vec<RawCondition>, LineError> {
        let mut conditions = Vec::new();
        if self.at_keyword("TRUE") && self.peek_at(1).is_some_and(|t| is_keyword(&t.tok, "THEN")) {
            self.bump();
            return Ok(conditions);
        }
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
                return Ok(conditions);
            } else {
                let e = self.expected("`AND` or `THEN`", line);
                return Err(match before {
                    Some(v) => self.joined_hint(&attribute, &v, e),
                    None => e,
                });
            }
        }
    }

    /// The consequents after `THEN`, separated by `AND` or `,`.
    fn consequents(&mut self, line: &str) -> Result<Vec<RawConsequent>, LineError> {
        let mut consequents = vec![self.consequent(line)?];
        while self.at_keyword("AND") || self.peek().is_some_and(|t| t.tok == Tok::Comma) {
            self.bump();
            consequents.push(self.consequent(line)?);
        }
        Ok(consequents)
    }

    /// An optional reward: `(REWARD [=] r)` or `REWARD [=] r`.
    fn reward(&mut self, line: &str) -> Result<Option<(f32, Span)>, LineError> {
        if self.peek().is_some_and(|t| t.tok == Tok::LParen) {
            self.bump();
            if !self.at_keyword("REWARD") {
                return Err(self.expected("`REWARD`", line));
            }
            self.bump();
            let reward = self.reward_value(line)?;
            self.punct(Tok::RParen, "`)`", line)?;
            Ok(Some(reward))
        } else if self.at_keyword("REWARD") {
            self.bump();
            Ok(Some(self.reward_value(line)?))
        } else {
            Ok(None)
        }
    }

    /// The error for tokens left after the rule: after its reward nothing may follow;
    /// before, the last consequent's value may have been written as two words.
    fn trailing(&self, had_reward: bool, consequents: &[RawConsequent], line: &str) -> LineError {
        if had_reward {
            return self.expected("the end of the rule", line);
        }
        let e = self.expected("`AND`, `REWARD` or the end of the rule", line);
        match consequents.last() {
            Some(c) => self.joined_hint(&c.attribute, &c.value, e),
            None => e,
        }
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
    check_conditions(schema, &raw.conditions, errors);
    let valid = check_consequents(schema, &raw.consequents, errors);
    check_missing_consequents(schema, &raw.consequents, &valid, errors);
    if let Some((reward, span)) = raw.reward
        && let Err(e) = check_reward(reward)
    {
        errors.push(checking_error(e, span));
    }
}

/// Each condition against the schema, and no attribute tested twice.
fn check_conditions(schema: &Schema, conditions: &[RawCondition], errors: &mut Vec<LineError>) {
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
fn check_consequents(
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
fn check_missing_consequents(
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

/// Where the errors of one line point: the file's text and name, the line.
struct LinePlace<'a> {
    file: &'a Arc<str>,
    text: &'a Arc<str>,
    line_no: usize,
    /// Byte range of the line (line break excluded) within the file.
    range: (usize, usize),
}

/// Counts the characters of a line up to growing byte offsets, so that the columns of a
/// line's errors (in order) cost one pass over the line, not one per error.
struct ColumnCounter {
    byte: usize,
    chars: usize,
}

impl ColumnCounter {
    fn chars_before(&mut self, line: &str, at: usize) -> usize {
        let at = floor_boundary(line, at);
        if at < self.byte {
            self.byte = 0;
            self.chars = 0;
        }
        self.chars += line.get(self.byte..at).map_or(0, |s| s.chars().count());
        self.byte = at;
        self.chars
    }
}

fn build_error(e: LineError, place: &LinePlace<'_>, columns: &mut ColumnCounter) -> RuleError {
    let line_text = place
        .text
        .get(place.range.0..place.range.1)
        .unwrap_or_default();
    let start = floor_boundary(line_text, e.start);
    let end = ceil_boundary(line_text, e.end.max(start));
    let caret_start = columns.chars_before(line_text, start);
    // Characters under the caret, counted only as far as a message can show them.
    let shown_end = ceil_boundary(line_text, end.min(start.saturating_add(SHOWN_LINE_BYTES)));
    let caret_len = line_text
        .get(start..shown_end)
        .map_or(1, |s| s.chars().count());
    let (from, to, _, _) = shown_window(line_text, start, end);
    let snippet = Snippet {
        name: place.file.clone(),
        text: place.text.clone(),
        window: (place.range.0 + from, place.range.0 + to),
        line: place.line_no - 1,
        column: columns.chars_before(line_text, from),
    };
    let snippet_len = end.min(to).saturating_sub(start);
    RuleError {
        label: e.kind.short(),
        kind: e.kind,
        message: e.message,
        file: place.file.clone(),
        line: place.line_no,
        column: caret_start + 1,
        line_range: place.range,
        caret: (caret_start, caret_len),
        snippet,
        snippet_span: SourceSpan::new((start - from).into(), snippet_len),
        span: SourceSpan::new((place.range.0 + start).into(), end - start),
        help: e.help,
    }
}

/// Limits on what one rule file may hold, so that a hostile file is refused up front instead
/// of exhausting memory or time.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseLimits {
    /// The longest line, in bytes ([`ParseLimits::DEFAULT_LINE_BYTES`]).
    pub max_line_bytes: usize,
    /// The most rules in one file ([`ParseLimits::DEFAULT_RULES`]).
    pub max_rules: usize,
    /// How a user raises `max_line_bytes`, named in the error (e.g. a command-line flag).
    pub line_bytes_setting: String,
    /// How a user raises `max_rules`, named in the error.
    pub rules_setting: String,
}

impl ParseLimits {
    /// The default longest line: 1 MiB.
    pub const DEFAULT_LINE_BYTES: usize = 1 << 20;
    /// The default most rules per file: 100 000.
    pub const DEFAULT_RULES: usize = 100_000;
}

impl Default for ParseLimits {
    fn default() -> Self {
        Self {
            max_line_bytes: Self::DEFAULT_LINE_BYTES,
            max_rules: Self::DEFAULT_RULES,
            line_bytes_setting: "`ParseLimits::max_line_bytes`".into(),
            rules_setting: "`ParseLimits::max_rules`".into(),
        }
    }
}

/// Parse a rule file. `file_name` is used in messages and recorded in every rule.
///
/// Returns every rule, or every problem of the file at once (in order of line and column).
/// The [default limits](ParseLimits) apply.
pub fn parse_rules(
    schema: &Schema,
    file_name: &str,
    source: &str,
) -> Result<Vec<Rule>, RuleErrors> {
    parse_rules_limited(schema, file_name, source, &ParseLimits::default())
}

/// [`parse_rules`] with the given limits: a line longer than `max_line_bytes` is an error
/// (and is not parsed), and parsing stops with an error at the rule after `max_rules`.
pub fn parse_rules_limited(
    schema: &Schema,
    file_name: &str,
    source: &str,
    limits: &ParseLimits,
) -> Result<Vec<Rule>, RuleErrors> {
    let text: Arc<str> = Arc::from(source);
    let file: Arc<str> = Arc::from(file_name);
    let mut rules = Vec::new();
    let mut errors = Vec::new();
    let mut labels = Labels::default();
    let mut rule_lines = 0usize;
    for (line_no, line_offset, line_text) in lines_of(source) {
        let place = LinePlace {
            file: &file,
            text: &text,
            line_no,
            range: (line_offset, line_offset + line_text.len()),
        };
        let mut columns = ColumnCounter { byte: 0, chars: 0 };
        if line_text.len() > limits.max_line_bytes {
            let error = line_too_long(line_text.len(), limits);
            errors.push(build_error(error, &place, &mut columns));
            continue;
        }
        let code = without_comment(line_text);
        let tokens = lex(code);
        if tokens.is_empty() {
            continue;
        }
        rule_lines += 1;
        if rule_lines > limits.max_rules {
            errors.push(build_error(too_many_rules(limits), &place, &mut columns));
            break;
        }
        match parse_line(schema, &tokens, code, file_name, line_no, &mut labels) {
            Ok(rule) => rules.push(rule),
            Err(line_errors) => errors.extend(
                line_errors
                    .into_iter()
                    .map(|e| build_error(e, &place, &mut columns)),
            ),
        }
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

/// Every line of a file: its number (from 1), its byte offset, and its text without the
/// line break (`\n` or `\r\n`).
fn lines_of(source: &str) -> impl Iterator<Item = (usize, usize, &str)> {
    let mut offset = 0;
    source
        .split('\n')
        .enumerate()
        .map(move |(index, raw_line)| {
            let line_offset = offset;
            offset += raw_line.len() + 1;
            let line_text = raw_line.strip_suffix('\r').unwrap_or(raw_line);
            (index + 1, line_offset, line_text)
        })
}

/// A line without its comment (from the first `#`).
fn without_comment(line: &str) -> &str {
    match line.find('#') {
        Some(i) => line.get(..i).unwrap_or(line),
        None => line,
    }
}

/// An error at the start of a line for going over a [`ParseLimits`] limit, naming the
/// setting that raises it.
fn limit_error(message: String, setting: &str) -> LineError {
    LineError {
        kind: RuleErrorKind::Limit,
        message,
        start: 0,
        end: 0,
        help: Some(format!("raise the limit with {setting}")),
    }
}

fn line_too_long(bytes: usize, limits: &ParseLimits) -> LineError {
    limit_error(
        format!(
            "the line is {bytes} bytes long, over the limit of {} bytes",
            limits.max_line_bytes
        ),
        &limits.line_bytes_setting,
    )
}

fn too_many_rules(limits: &ParseLimits) -> LineError {
    limit_error(
        format!(
            "more than {} rules in the file; the rest is not read",
            limits.max_rules
        ),
        &limits.rules_setting,
    )
}

/// Parse and check one line of code (`tokens` lexed from `code`): the rule, or every
/// problem of the line in order of place.
fn parse_line(
    schema: &Schema,
    tokens: &[Token<'_>],
    code: &str,
    file_name: &str,
    line_no: usize,
    labels: &mut Labels,
) -> Result<Rule, Vec<LineError>> {
    let mut parser = LineParser {
        schema,
        tokens,
        pos: 0,
        len: code.trim_end().len(),
    };
    let raw = parser.rule(code).map_err(|e| vec![e])?;
    let mut errors = Vec::new();
    check(schema, &raw, &mut errors);
    if let Some(label) = &raw.label {
        errors.extend(labels.claim(label, line_no));
    }
    if !errors.is_empty() {
        errors.sort_by_key(|e| (e.start, e.end));
        return Err(errors);
    }
    Ok(raw.into_rule(file_name, line_no, code))
}

/// The labels of a file so far, each with the line that first used it.
#[derive(Default)]
struct Labels(HashMap<String, usize>);

impl Labels {
    /// Take `label` for line `line_no`; an error if an earlier line has it.
    fn claim(
        &mut self,
        (label, (start, end)): &(String, Span),
        line_no: usize,
    ) -> Option<LineError> {
        if let Some(first) = self.0.get(label) {
            return Some(LineError {
                kind: RuleErrorKind::DuplicateLabel,
                message: format!(
                    "duplicate label `{}` (first used on line {first})",
                    shortened(label)
                ),
                start: *start,
                end: *end,
                help: Some("every labelled rule of a file needs its own label".into()),
            });
        }
        self.0.insert(label.clone(), line_no);
        None
    }
}

impl RawRule {
    /// The rule, once parsed and checked without error (`code`: the line without its
    /// comment; an unlabelled rule is called after its line).
    fn into_rule(self, file_name: &str, line_no: usize, code: &str) -> Rule {
        Rule {
            label: self
                .label
                .map_or_else(|| format!("line {line_no}"), |(l, _)| l),
            file: file_name.to_string(),
            line: line_no,
            source: code.trim().to_string(),
            conditions: self
                .conditions
                .into_iter()
                .map(|c| Condition {
                    attribute: c.attribute,
                    test: c.test,
                })
                .collect(),
            consequents: self
                .consequents
                .into_iter()
                .map(|c| Consequent {
                    attribute: c.attribute,
                    value: c.value,
                })
                .collect(),
            reward: self.reward.map_or(1.0, |(r, _)| r),
        }
    }
}

/// Rule file contents as text: bytes that are not UTF-8 are an error at their place (line,
/// column and byte offset).
pub fn rule_text<'b>(file_name: &str, bytes: &'b [u8]) -> Result<&'b str, RuleErrors> {
    match std::str::from_utf8(bytes) {
        Ok(text) => Ok(text),
        Err(e) => {
            let at = e.valid_up_to();
            // The valid part, up to the end of the bad byte's line, stands in for the file.
            let valid = std::str::from_utf8(&bytes[..at]).unwrap_or_default();
            let line_start = valid.rfind('\n').map_or(0, |i| i + 1);
            let line_no = valid.matches('\n').count() + 1;
            let text: Arc<str> = Arc::from(valid);
            let file: Arc<str> = Arc::from(file_name);
            let place = LinePlace {
                file: &file,
                text: &text,
                line_no,
                range: (line_start, at),
            };
            let error = LineError {
                kind: RuleErrorKind::Encoding,
                message: format!(
                    "the file is not UTF-8 text: byte 0x{:02x} at byte offset {at} is not valid UTF-8",
                    bytes[at]
                ),
                start: at - line_start,
                end: at - line_start,
                help: Some("save the rule file as UTF-8".into()),
            };
            let mut columns = ColumnCounter { byte: 0, chars: 0 };
            Err(RuleErrors {
                file: file_name.to_string(),
                errors: vec![build_error(error, &place, &mut columns)],
            })
        }
    }
}

/// Read and parse a rule file; the path as given is the file name in messages.
pub fn read_rules(schema: &Schema, path: impl AsRef<Path>) -> Result<Vec<Rule>, ReadRulesError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| ReadRulesError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let name = path.display().to_string();
    Ok(parse_rules(schema, &name, rule_text(&name, &bytes)?)?)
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
