//! The `tdfalcon` command's library: configuration, the paper's experiment and its report.

pub mod config;
pub mod experiment;
pub mod progress;
pub mod report;
