//! Files written in format versions 2 (the flat parameter layout) and 4 to 6 go on as they would
//! have: a saved agent continued by `tdfalcon train --from` becomes the agent the writing
//! build saved after the same trials, and a configuration file with the flat `[agent]` keys
//! trains the agent it trained. The fixtures and their commands:
//! `crates/tdfalcon/tests/fixtures/format-v2`, `format-v4` to `format-v7`.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use tdfalcon::agent::AgentFile;
use tempfile::TempDir;

/// A fixture of format version 2, or `format-vN/NAME` of another version.
fn fixture(name: &str) -> PathBuf {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tdfalcon/tests/fixtures");
    if name.starts_with("format-") {
        fixtures.join(name)
    } else {
        fixtures.join("format-v2").join(name)
    }
}

/// Run `tdfalcon` in the repository's root folder.
fn run(args: &[&std::ffi::OsStr]) {
    let out = Command::cargo_bin("tdfalcon")
        .expect("the tdfalcon binary is built")
        .args(args)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."))
        .output()
        .expect("tdfalcon runs");
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The agent's whole state and the metadata but the command line.
fn saved(path: &Path) -> (String, Vec<(String, String)>) {
    let file = AgentFile::load(path).unwrap_or_else(|e| panic!("{e}"));
    let metadata = file
        .metadata
        .into_iter()
        .filter(|(k, _)| k != "command")
        .collect();
    (serde_json::to_string(&file.agent).unwrap(), metadata)
}

#[test]
fn an_old_agent_trains_on_as_it_did() {
    let dir = TempDir::new().unwrap();
    for name in [
        "default-p1.falcon",
        "knowledge-n.falcon",
        "trust-p1n.falcon",
        "old-flat.json",
        "format-v4/trust-traces.falcon",
        "format-v4/trust-traces.json",
        "format-v5/evidence-traces.falcon",
        "format-v5/evidence-traces.json",
        "format-v6/watkins-trust.falcon",
        "format-v6/watkins-trust.json",
        "format-v7/advising-trust.falcon",
        "format-v7/advising-trust.json",
    ] {
        let out = dir.path().join(format!("{}.json", name.replace('/', "-")));
        let from = fixture(name);
        run(&[
            "train".as_ref(),
            "--from".as_ref(),
            from.as_os_str(),
            "--trials".as_ref(),
            "20".as_ref(),
            "--seed".as_ref(),
            "7".as_ref(),
            "--quiet".as_ref(),
            "--save".as_ref(),
            out.as_os_str(),
        ]);
        let stem = name.rsplit_once('.').unwrap().0;
        let expected = saved(&fixture(&format!("{stem}-after.json")));
        let got = saved(&out);
        assert_eq!(got.0, expected.0, "{name}: the agent");
        assert_eq!(got.1, expected.1, "{name}: the metadata");
    }
}

#[test]
fn an_old_config_file_trains_the_agent_it_trained() {
    let dir = TempDir::new().unwrap();
    let out = dir.path().join("agent.json");
    let config = fixture("old-flat.toml");
    // Named as the writing build was given it, relative to the repository root.
    let rules = Path::new("rules/p1.rules");
    run(&[
        "train".as_ref(),
        "--config".as_ref(),
        config.as_os_str(),
        "--rules".as_ref(),
        rules.as_os_str(),
        "--trials".as_ref(),
        "30".as_ref(),
        "--seed".as_ref(),
        "6".as_ref(),
        "--quiet".as_ref(),
        "--save".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(saved(&out).0, saved(&fixture("old-flat.json")).0);
}
