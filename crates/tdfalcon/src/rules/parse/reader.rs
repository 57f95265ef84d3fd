//! A whole rule file: its lines, comments and limits, labels unique over the file, each
//! line parsed and checked, and every error placed in the file.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use miette::SourceSpan;

use super::checks::*;
use super::errors::*;
use super::grammar::*;
use super::lexer::*;
use crate::rules::rule::{Condition, Consequent, Rule};
use crate::rules::schema::Schema;

/// Where the errors of one line point: the file's text and name, the line.
pub(super) struct LinePlace<'a> {
    pub(super) file: &'a Arc<str>,
    pub(super) text: &'a Arc<str>,
    pub(super) line_no: usize,
    /// Byte range of the line (line break excluded) within the file.
    pub(super) range: (usize, usize),
}

/// Counts the characters of a line up to growing byte offsets, so that the columns of a
/// line's errors (in order) cost one pass over the line, not one per error.
pub(super) struct ColumnCounter {
    pub(super) byte: usize,
    pub(super) chars: usize,
}

impl ColumnCounter {
    pub(super) fn chars_before(&mut self, line: &str, at: usize) -> usize {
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

pub(super) fn build_error(
    e: LineError,
    place: &LinePlace<'_>,
    columns: &mut ColumnCounter,
) -> RuleError {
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
pub(super) fn lines_of(source: &str) -> impl Iterator<Item = (usize, usize, &str)> {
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
pub(super) fn without_comment(line: &str) -> &str {
    match line.find('#') {
        Some(i) => line.get(..i).unwrap_or(line),
        None => line,
    }
}

/// An error at the start of a line for going over a [`ParseLimits`] limit, naming the
/// setting that raises it.
pub(super) fn limit_error(message: String, setting: &str) -> LineError {
    LineError {
        kind: RuleErrorKind::Limit,
        message,
        start: 0,
        end: 0,
        help: Some(format!("raise the limit with {setting}")),
    }
}

pub(super) fn line_too_long(bytes: usize, limits: &ParseLimits) -> LineError {
    limit_error(
        format!(
            "the line is {bytes} bytes long, over the limit of {} bytes",
            limits.max_line_bytes
        ),
        &limits.line_bytes_setting,
    )
}

pub(super) fn too_many_rules(limits: &ParseLimits) -> LineError {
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
pub(super) fn parse_line(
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
pub(super) struct Labels(HashMap<String, usize>);

impl Labels {
    /// Take `label` for line `line_no`; an error if an earlier line has it.
    pub(super) fn claim(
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
    pub(super) fn into_rule(self, file_name: &str, line_no: usize, code: &str) -> Rule {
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
            confidence: self.confidence.map(|(c, _)| c),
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
