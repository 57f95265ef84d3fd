//! The lexer of the rule language (winnow): a line into tokens.

use winnow::ascii::{digit0, digit1};
use winnow::combinator::{alt, opt};
use winnow::prelude::*;
use winnow::token::{any, one_of, take_while};

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Tok<'s> {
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
pub(super) struct Token<'s> {
    pub(super) tok: Tok<'s>,
    pub(super) start: usize,
    pub(super) end: usize,
}

pub(super) fn word<'s>(input: &mut &'s str) -> winnow::Result<&'s str> {
    (
        one_of(|c: char| c.is_ascii_alphabetic() || c == '_'),
        take_while(0.., |c: char| c.is_ascii_alphanumeric() || c == '_'),
    )
        .take()
        .parse_next(input)
}

pub(super) fn number<'s>(input: &mut &'s str) -> winnow::Result<&'s str> {
    (
        opt(one_of(['+', '-'])),
        alt(((digit1, opt(('.', digit0))).void(), ('.', digit1).void())),
    )
        .take()
        .parse_next(input)
}

pub(super) fn operator<'s>(input: &mut &'s str) -> winnow::Result<Tok<'s>> {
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

pub(super) fn punctuation<'s>(input: &mut &'s str) -> winnow::Result<Tok<'s>> {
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

pub(super) fn token<'s>(input: &mut &'s str) -> winnow::Result<Tok<'s>> {
    alt((
        word.map(Tok::Word),
        number.map(Tok::Number),
        operator,
        punctuation,
        any.take().map(Tok::Other),
    ))
    .parse_next(input)
}

pub(super) fn blanks<'s>(input: &mut &'s str) -> winnow::Result<&'s str> {
    take_while(0.., char::is_whitespace).parse_next(input)
}

/// Split one line (without its comment) into tokens. Never fails: a character that starts
/// no token becomes an `Other` token, which the parser reports.
pub(super) fn lex(line: &str) -> Vec<Token<'_>> {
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
