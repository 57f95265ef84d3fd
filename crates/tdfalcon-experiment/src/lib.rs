//! The minefield experiment of the TD-FALCON paper as a library: its configuration (a preset
//! plus overrides, read from TOML), the runner (schemes × runs × trials on a thread pool, the
//! same numbers for the same seed on any number of threads), its statistics and its report
//! (CSV tables, SVG plots, `report.md`). The `tdfalcon` command and the Python package are
//! front ends to it; nothing here prints.

pub mod config;
pub mod experiment;
pub mod render;
pub mod report;
pub mod scheme;
pub mod seeds;
