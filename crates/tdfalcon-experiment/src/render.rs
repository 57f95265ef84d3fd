//! Rule errors drawn by miette's graphical renderer, for the front ends (`tdfalcon rules
//! check`) and the fuzz targets, which render every error they find.

use std::fmt;

use miette::{Diagnostic, GraphicalReportHandler, GraphicalTheme};
use rayon::prelude::*;
use tdfalcon::rules::RuleError;

/// A rule error shown by miette: the message as the headline (the error's own `Display`
/// already draws the source line, which miette draws better).
struct Fancy<'a>(&'a RuleError);

impl fmt::Debug for Fancy<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.0, f)
    }
}

impl fmt::Display for Fancy<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.0.message())
    }
}

impl std::error::Error for Fancy<'_> {}

impl Diagnostic for Fancy<'_> {
    fn code<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        Diagnostic::code(self.0)
    }
    fn help<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        Diagnostic::help(self.0)
    }
    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        Diagnostic::source_code(self.0)
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = miette::LabeledSpan> + '_>> {
        Diagnostic::labels(self.0)
    }
}

/// Rule errors as miette draws them (in color or not), one after the other.
pub fn render_fancy(errors: &[RuleError], color: bool) -> String {
    let theme = if color {
        GraphicalTheme::unicode()
    } else {
        GraphicalTheme::unicode_nocolor()
    };
    let handler = GraphicalReportHandler::new_themed(theme).with_width(100);
    // Each error renders on its own (its source is a window of its line), so a file of many
    // errors renders in parallel, in order.
    let rendered: Vec<String> = errors
        .par_iter()
        .map(|e| {
            let mut one = String::new();
            if handler.render_report(&mut one, &Fancy(e)).is_err() {
                // Fall back on the error's own rendering.
                one = format!("{e}\n");
            }
            if !one.ends_with('\n') {
                one.push('\n');
            }
            one
        })
        .collect();
    rendered.concat()
}
