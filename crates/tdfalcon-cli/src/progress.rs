//! The one progress bar of the command: on standard error, only when it is a terminal.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar over `total` trials, hidden unless `wanted` and standard error is a terminal;
/// `message` (e.g. `"{msg}  "` for a run counter, or `""`) goes before the counts.
pub fn progress_bar(total: u64, wanted: bool, message: &str) -> ProgressBar {
    if !wanted || total == 0 || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    let template = format!(
        "{{bar:40}} {{percent:>3}}% {message}{{human_pos}}/{{human_len}} trials  {{per_sec}}  eta {{eta}}"
    );
    if let Ok(style) = ProgressStyle::with_template(&template) {
        bar.set_style(style);
    }
    bar
}
