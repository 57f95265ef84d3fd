//! Every configuration file stored under `docs/` loads, and sets the agent's parameters by
//! their sections, not by the deprecated flat names (which still load, see
//! `crates/tdfalcon/tests/old_files.rs`): the documentation shows the layout a user writes.

use std::path::{Path, PathBuf};

use tdfalcon::agent::params::FLAT_KEYS;
use tdfalcon_experiment::config::Config;

/// The `.toml` files under `folder`, recursively, sorted.
fn toml_files(folder: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(folder)
        .expect("a readable folder")
        .map(|e| e.expect("a folder entry").path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            toml_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "toml") {
            out.push(path);
        }
    }
}

#[test]
fn stored_configs_load_and_use_the_sections() {
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs");
    let mut files = Vec::new();
    toml_files(&docs, &mut files);
    assert!(files.len() >= 150, "{} config files", files.len());
    let mut flat = Vec::new();
    for path in &files {
        let text = std::fs::read_to_string(path).expect("UTF-8 text");
        let table: toml::Table = text.parse().unwrap_or_else(|e| panic!("{path:?}: {e}"));
        Config::load(path, None).unwrap_or_else(|e| panic!("{path:?}: {e:#}"));
        let Some(toml::Value::Table(agent)) = table.get("agent") else {
            continue;
        };
        for (key, value) in agent {
            let is_flat = FLAT_KEYS.iter().any(|(f, _)| f == key);
            // `selection` and `exploration` are sections as tables, flat names otherwise.
            if is_flat && !value.is_table() {
                flat.push(format!("{}: {key}", path.display()));
            }
        }
    }
    assert!(
        flat.is_empty(),
        "flat names in stored configs:\n{}",
        flat.join("\n")
    );
}
