//! The grammar of one line: tokens into a raw rule (labels, conditions, consequents,
//! reward), or the first syntax error of the line with its span.

use super::errors::*;
use super::lexer::*;
use crate::rules::rule::{Test, Value};
use crate::rules::schema::Schema;

/// A syntax or checking problem within one line (byte span within the line).
pub(super) struct LineError {
    pub(super) kind: RuleErrorKind,
    pub(super) message: String,
    pub(super) start: usize,
    pub(super) end: usize,
    pub(super) help: Option<String>,
}

pub(super) type Span = (usize, usize);

pub(super) struct RawCondition {
    pub(super) attribute: String,
    pub(super) attribute_span: Span,
    pub(super) operator: Span,
    pub(super) test: Test,
    pub(super) values: Vec<Span>,
}

pub(super) struct RawConsequent {
    pub(super) attribute: String,
    pub(super) attribute_span: Span,
    pub(super) value: Value,
    pub(super) value_span: Span,
}

pub(super) struct RawRule {
    pub(super) label: Option<(String, Span)>,
    pub(super) conditions: Vec<RawCondition>,
    pub(super) consequents: Vec<RawConsequent>,
    pub(super) reward: Option<(f32, Span)>,
    pub(super) confidence: Option<(f32, Span)>,
}

/// What may follow a rule's consequents, each at most once and in any order:
/// `(KEY [=] v)` or `KEY [=] v`.
const ANNOTATIONS: [&str; 2] = ["REWARD", "CONFIDENCE"];

pub(super) struct LineParser<'t, 's> {
    pub(super) schema: &'t Schema,
    pub(super) tokens: &'t [Token<'s>],
    pub(super) pos: usize,
    /// Byte length of the line (where "end of line" errors point).
    pub(super) len: usize,
}

pub(super) fn is_keyword(tok: &Tok<'_>, keyword: &str) -> bool {
    matches!(tok, Tok::Word(w) if w.eq_ignore_ascii_case(keyword))
}

/// A name or token as quoted in a message: whole up to 60 characters, else its first 60
/// and `…` (a message never copies a long line).
pub(super) fn shortened(text: &str) -> std::borrow::Cow<'_, str> {
    match text.char_indices().nth(60) {
        None => text.into(),
        Some((cut, _)) => format!("{}…", &text[..cut]).into(),
    }
}

pub(super) fn describe(tok: Option<&Token<'_>>, line: &str) -> String {
    match tok {
        None => "end of line".to_string(),
        Some(t) => match line.get(t.start..t.end) {
            Some(text) => format!("`{}`", shortened(text)),
            None => "a token".to_string(),
        },
    }
}

impl<'t, 's> LineParser<'t, 's> {
    pub(super) fn peek(&self) -> Option<&'t Token<'s>> {
        self.tokens.get(self.pos)
    }

    pub(super) fn peek_at(&self, ahead: usize) -> Option<&'t Token<'s>> {
        self.tokens.get(self.pos + ahead)
    }

    pub(super) fn bump(&mut self) -> Option<&'t Token<'s>> {
        let t = self.tokens.get(self.pos);
        if t.is_some() {
            self.pos += 1;
        }
        t
    }

    pub(super) fn at_keyword(&self, keyword: &str) -> bool {
        self.peek().is_some_and(|t| is_keyword(&t.tok, keyword))
    }

    /// Whether the token at `pos` is `keyword`.
    fn keyword_at(&self, pos: usize, keyword: &str) -> bool {
        self.tokens
            .get(pos)
            .is_some_and(|t| is_keyword(&t.tok, keyword))
    }

    pub(super) fn here(&self) -> Span {
        match self.peek() {
            Some(t) => (t.start, t.end),
            None => (self.len, self.len),
        }
    }

    pub(super) fn expected(&self, what: &str, line: &str) -> LineError {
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
    pub(super) fn joined_hint(
        &self,
        attribute: &str,
        before: &Value,
        mut e: LineError,
    ) -> LineError {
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

    pub(super) fn word(&mut self, what: &str, line: &str) -> Result<(&'s str, Span), LineError> {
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

    pub(super) fn number(&mut self, what: &str, line: &str) -> Result<(f32, Span), LineError> {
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

    /// A value (a number or a name). `THEN`, `AND`, `REWARD` and `CONFIDENCE` are not taken as values, so
    /// that a forgotten value is reported where it is missing.
    pub(super) fn value(&mut self, what: &str, line: &str) -> Result<(Value, Span), LineError> {
        match self.peek().map(|t| t.tok) {
            Some(Tok::Number(_)) => {
                let (v, span) = self.number(what, line)?;
                Ok((Value::Number(v), span))
            }
            Some(tok @ Tok::Word(_))
                if !["THEN", "AND", "REWARD", "CONFIDENCE"]
                    .iter()
                    .any(|k| is_keyword(&tok, k)) =>
            {
                let (w, span) = self.word(what, line)?;
                Ok((Value::Category(w.to_string()), span))
            }
            _ => Err(self.expected(what, line)),
        }
    }

    pub(super) fn punct(
        &mut self,
        tok: Tok<'_>,
        what: &str,
        line: &str,
    ) -> Result<Span, LineError> {
        match self.peek() {
            Some(t) if t.tok == tok => {
                self.pos += 1;
                Ok((t.start, t.end))
            }
            _ => Err(self.expected(what, line)),
        }
    }

    pub(super) fn condition(&mut self, line: &str) -> Result<RawCondition, LineError> {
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
    pub(super) fn test(
        &mut self,
        attribute: &str,
        line: &str,
    ) -> Result<(Test, Vec<Span>), LineError> {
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
    pub(super) fn strict_comparison(&self, tok: Tok<'_>) -> LineError {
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
    pub(super) fn membership(&mut self, line: &str) -> Result<(Test, Vec<Span>), LineError> {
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
    pub(super) fn range(&mut self, line: &str) -> Result<(Test, Vec<Span>), LineError> {
        let (low, low_span) = self.number("a number (the lower bound)", line)?;
        self.punct(Tok::Comma, "`,`", line)?;
        let (high, high_span) = self.number("a number (the upper bound)", line)?;
        self.punct(Tok::RBracket, "`]`", line)?;
        Ok((Test::Within { low, high }, vec![low_span, high_span]))
    }

    /// `A, B, ...}` (the `{` read).
    pub(super) fn value_set(&mut self, line: &str) -> Result<(Test, Vec<Span>), LineError> {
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

    pub(super) fn consequent(&mut self, line: &str) -> Result<RawConsequent, LineError> {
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

    /// The number of an annotation (`REWARD`, `CONFIDENCE`), after an optional `=`.
    pub(super) fn annotation_value(
        &mut self,
        key: &str,
        line: &str,
    ) -> Result<(f32, Span), LineError> {
        if self.peek().is_some_and(|t| t.tok == Tok::Eq) {
            self.bump();
        }
        self.number(&format!("a number after `{key}`"), line)
    }

    pub(super) fn rule(&mut self, line: &str) -> Result<RawRule, LineError> {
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
        let [reward, confidence] = self.annotations(line)?;
        if self.peek().is_some() {
            let annotated = reward.is_some() || confidence.is_some();
            return Err(self.trailing(annotated, &consequents, line));
        }
        Ok(RawRule {
            label,
            conditions,
            consequents,
            reward,
            confidence,
        })
    }

    /// An optional `label:` at the start of the line. A label that is not a word, and a
    /// word directly before `IF` (a label without its `:`), are errors.
    pub(super) fn label(&mut self, line: &str) -> Result<Option<(String, Span)>, LineError> {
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
    pub(super) fn antecedent(&mut self, line: &str) -> Result<Vec<RawCondition>, LineError> {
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
    pub(super) fn consequents(&mut self, line: &str) -> Result<Vec<RawConsequent>, LineError> {
        let mut consequents = vec![self.consequent(line)?];
        while self.at_keyword("AND") || self.peek().is_some_and(|t| t.tok == Tok::Comma) {
            self.bump();
            consequents.push(self.consequent(line)?);
        }
        Ok(consequents)
    }

    /// The optional annotations after the consequents, in the order of [`ANNOTATIONS`]:
    /// each `(KEY [=] v)` or `KEY [=] v`, at most once, in any order.
    pub(super) fn annotations(
        &mut self,
        line: &str,
    ) -> Result<[Option<(f32, Span)>; 2], LineError> {
        let mut found = [None, None];
        loop {
            let parenthesised = self.peek().is_some_and(|t| t.tok == Tok::LParen);
            let key_at = self.pos + usize::from(parenthesised);
            let Some(k) = ANNOTATIONS
                .iter()
                .position(|key| self.keyword_at(key_at, key))
            else {
                if parenthesised {
                    self.bump();
                    return Err(self.expected("`REWARD` or `CONFIDENCE`", line));
                }
                return Ok(found);
            };
            if found[k].is_some() {
                self.pos = key_at;
                return Err(self.expected(
                    &format!("the end of the rule (`{}` is given once)", ANNOTATIONS[k]),
                    line,
                ));
            }
            self.pos = key_at + 1;
            found[k] = Some(self.annotation_value(ANNOTATIONS[k], line)?);
            if parenthesised {
                self.punct(Tok::RParen, "`)`", line)?;
            }
        }
    }

    /// The error for tokens left after the rule: after its reward nothing may follow;
    /// before, the last consequent's value may have been written as two words.
    pub(super) fn trailing(
        &self,
        had_reward: bool,
        consequents: &[RawConsequent],
        line: &str,
    ) -> LineError {
        if had_reward {
            return self.expected("the end of the rule", line);
        }
        let e = self.expected("`AND`, `REWARD`, `CONFIDENCE` or the end of the rule", line);
        match consequents.last() {
            Some(c) => self.joined_hint(&c.attribute, &c.value, e),
            None => e,
        }
    }
}
