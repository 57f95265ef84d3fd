//! The errors of a rule file: what kind, where (file, line, column, a window of the line),
//! drawn as text or as a miette diagnostic.

use std::fmt;
use std::path::PathBuf;
use std::sync::Arc;

use miette::{Diagnostic, SourceSpan};
use thiserror::Error;

use crate::rules::translate::TranslateError;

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
    /// A line or a file over a [`ParseLimits`](super::ParseLimits) limit.
    Limit,
    /// Bytes that are not UTF-8.
    Encoding,
}

impl RuleErrorKind {
    pub(super) fn short(self) -> &'static str {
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

pub(super) fn kind_of(error: &TranslateError) -> RuleErrorKind {
    match error {
        TranslateError::UnknownAttribute { .. } => RuleErrorKind::UnknownAttribute,
        TranslateError::UnknownValue { .. } | TranslateError::NotANumber { .. } => {
            RuleErrorKind::UnknownValue
        }
        TranslateError::OutOfRange { .. } | TranslateError::EmptyRange { .. } => {
            RuleErrorKind::OutOfRange
        }
        TranslateError::RewardOutOfRange { .. } => RuleErrorKind::RewardOutOfRange,
        TranslateError::ConfidenceOutOfRange { .. } => RuleErrorKind::OutOfRange,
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
    pub(super) kind: RuleErrorKind,
    pub(super) message: String,
    pub(super) file: Arc<str>,
    pub(super) line: usize,
    pub(super) column: usize,
    /// Byte range of the line (comment included, line break excluded) within the file.
    pub(super) line_range: (usize, usize),
    /// Characters of the line before the caret, and carets to draw.
    pub(super) caret: (usize, usize),
    #[source_code]
    pub(super) snippet: Snippet,
    /// The span within [`Snippet`]'s window.
    #[label("{label}")]
    pub(super) snippet_span: SourceSpan,
    /// The span within the file.
    pub(super) span: SourceSpan,
    pub(super) label: &'static str,
    #[help]
    pub(super) help: Option<String>,
}

/// A line no longer than this many bytes is shown whole in messages.
pub const SHOWN_LINE_BYTES: usize = 200;

/// Bytes shown on either side of a problem in a longer line.
pub const SHOWN_CONTEXT_BYTES: usize = 80;

/// The largest char boundary of `text` at or below `at`.
pub(super) fn floor_boundary(text: &str, at: usize) -> usize {
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    at
}

/// The smallest char boundary of `text` at or above `at`.
pub(super) fn ceil_boundary(text: &str, at: usize) -> usize {
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at += 1;
    }
    at
}

/// The part of a line shown for a problem at bytes `start..end` of it: the byte range, and
/// whether something was cut before and after it.
pub(super) fn shown_window(line: &str, start: usize, end: usize) -> (usize, usize, bool, bool) {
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
pub(super) struct Snippet {
    pub(super) name: Arc<str>,
    pub(super) text: Arc<str>,
    /// Byte range of the window within `text` (inside one line).
    pub(super) window: (usize, usize),
    /// The line, from 0.
    pub(super) line: usize,
    /// Characters of the line before the window.
    pub(super) column: usize,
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
    pub(super) file: String,
    #[related]
    pub(super) errors: Vec<RuleError>,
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
