//! The bodies of the fuzz targets: the cargo-fuzz harness in `fuzz/fuzz_targets` (run by
//! `scripts/fuzz.sh`) and their short property-test versions in `tests/fuzz_props.rs` call
//! the same functions. Each takes arbitrary bytes and must neither panic nor hang nor
//! allocate without bound on any of them; it panics itself when one of the properties it
//! checks on accepted input fails.

use tdfalcon::agent::file::{FORMAT_VERSION, MAGIC, crc32};
use tdfalcon::agent::{AgentFile, Format, TdFalcon};
use tdfalcon::rules::{
    Contradictions, ExtractOptions, InsertOptions, ParseLimits, VerdictThresholds, extract_network,
    parse_rules, parse_rules_limited, render_refinement, rule_text,
};

use tdfalcon_experiment::config::Config;
use tdfalcon_experiment::render::render_fancy;

/// The rule parser and both error renderers; accepted rules are written back, parsed again,
/// inserted into a network and reported on.
pub fn rules(data: &[u8]) {
    let schema = minefield::schema();
    let limits = ParseLimits {
        max_line_bytes: 1 << 16,
        max_rules: 2_000,
        ..ParseLimits::default()
    };
    let parsed = rule_text("fuzz.rules", data)
        .and_then(|text| parse_rules_limited(&schema, "fuzz.rules", text, &limits));
    let rules = match parsed {
        Ok(rules) => rules,
        Err(errors) => {
            for e in errors.errors() {
                assert!(e.line() >= 1 && e.column() >= 1, "{e}");
                let _ = e.to_string();
            }
            let _ = errors.to_string();
            let _ = render_fancy(errors.errors(), false);
            return;
        }
    };
    for rule in &rules {
        // A rule written back in the language reads back as the same rule.
        let written = rule.to_string();
        let again = parse_rules(&schema, "again.rules", &written)
            .unwrap_or_else(|e| panic!("`{written}` does not parse again:\n{e}"));
        assert_eq!(again.len(), 1, "{written}");
        assert_eq!(again[0].conditions, rule.conditions, "{written}");
        assert_eq!(again[0].consequents, rule.consequents, "{written}");
        assert_eq!(
            again[0].reward.to_bits(),
            rule.reward.to_bits(),
            "{written}"
        );
    }
    for contradictions in [Contradictions::Refuse, Contradictions::LaterWins] {
        let options = InsertOptions {
            contradictions,
            ..InsertOptions::default()
        };
        let Ok(mut agent) = TdFalcon::new(
            tdfalcon::agent::TdFalconParams::paper(),
            schema.state_width(),
            schema.action_width(),
            1,
        ) else {
            panic!("the paper's agent builds");
        };
        if agent.insert_rules(&schema, &rules, &options).is_ok() {
            let rows = agent
                .refinement_report(&VerdictThresholds::default())
                .expect("an agent's own rules report");
            let _ = render_refinement(&rows);
            extract_network(agent.network(), &schema, &ExtractOptions::default())
                .expect("an agent's network extracts");
        }
    }
}

/// The agent file decoder, fed the bytes as they are (JSON, or anything else).
pub fn agent_file(data: &[u8]) {
    if let Ok(file) = AgentFile::from_bytes(data) {
        exercise_agent(file);
    }
}

/// The binary decoder behind a valid header (magic, version, length, checksum), so that the
/// bytes reach the payload's decoding instead of stopping at the checksum.
pub fn agent_binary(payload: &[u8]) {
    let mut bytes = Vec::with_capacity(24 + payload.len());
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&crc32(payload).to_le_bytes());
    bytes.extend_from_slice(payload);
    agent_file(&bytes);
}

/// What a loaded agent must do: save in both forms and load back to the same bytes, act,
/// report, and extract its network.
fn exercise_agent(file: AgentFile) {
    for format in [Format::Json, Format::Binary] {
        let bytes = file.to_bytes(format).expect("a loaded agent encodes");
        let back = AgentFile::from_bytes(&bytes)
            .unwrap_or_else(|e| panic!("a saved agent does not load ({format}): {e}"));
        assert_eq!(
            back.to_bytes(format).expect("encodes again"),
            bytes,
            "{format} round trip"
        );
    }
    let mut agent = file.agent;
    let state = vec![0.5; agent.state_width()];
    let mask = vec![true; agent.action_count()];
    agent.act(&state, &mask).expect("a loaded agent acts");
    let _ = agent.refinement_report(&VerdictThresholds::default());
}

/// The TOML configuration: an accepted configuration written back reads back the same.
pub fn config(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(config) = Config::parse(text, None) else {
        return;
    };
    let written = config.to_toml().expect("an accepted configuration writes");
    let again = Config::parse(&written, None)
        .unwrap_or_else(|e| panic!("the written configuration does not parse:\n{written}\n{e:#}"));
    assert_eq!(again, config, "{written}");
}
