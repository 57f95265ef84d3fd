//! The `tdfalcon` command's library: configuration, the paper's experiment and its report.

pub mod config;
pub mod experiment;
pub mod fuzz_targets;
pub mod progress;
pub mod render;
pub mod report;
