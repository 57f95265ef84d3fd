//! Agent files written in format versions 2 (the flat parameter layout) and 4 to 7 load to the
//! agent that was saved: the parameters of its preset, its nodes, and in either form the same
//! agent. The fixtures and the commands that made them are in `tests/fixtures/format-v*`.

use std::path::{Path, PathBuf};

use tdfalcon::agent::{
    AgentFile, Format, LearningRateSchedule, TdFalcon, TdFalconParams, TraceCut, TrustEvidence,
};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/format-v2")
        .join(name)
}

/// The trust preset as builds before format version 7 wrote it: without the credit of
/// advising rules, which older files take as false.
fn trust_before_v7() -> TdFalconParams {
    let mut params = TdFalconParams::trust();
    params.knowledge.credit_advising_rules = false;
    params
}

fn load(name: &str) -> AgentFile {
    AgentFile::load(fixture(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// The agent's whole state, as this library writes it.
fn state(agent: &TdFalcon) -> String {
    serde_json::to_string(agent).expect("an agent serializes")
}

#[test]
fn both_forms_of_each_old_file_load_to_the_saved_agent() {
    let cases = [
        ("default-p1", TdFalconParams::project_default(), 22, 8),
        ("knowledge-n", TdFalconParams::knowledge(), 26, 5),
        ("trust-p1n", trust_before_v7(), 20, 13),
    ];
    for (name, params, nodes, rules) in cases {
        let json = load(&format!("{name}.json"));
        let binary = load(&format!("{name}.falcon"));
        for file in [&json, &binary] {
            assert_eq!(file.agent.params(), &params, "{name}");
            assert_eq!(file.agent.node_count(), nodes, "{name}");
            assert_eq!(file.agent.rule_base().len(), rules, "{name}");
            assert_eq!(file.written_by, "0.1.0");
            assert_eq!(file.metadata["environment"], "minefield");
        }
        assert_eq!(state(&json.agent), state(&binary.agent), "{name}");
        assert_eq!(json.metadata.get("preset"), binary.metadata.get("preset"));
    }
    let empty = load("paper-empty.falcon");
    assert_eq!(empty.agent.params(), &TdFalconParams::paper());
    assert_eq!(empty.agent.node_count(), 0);
}

#[test]
fn an_old_file_saved_again_reads_back_the_same() {
    for name in ["default-p1.falcon", "trust-p1n.json", "old-flat.json"] {
        let old = load(name);
        for format in [Format::Json, Format::Binary] {
            let bytes = old.to_bytes(format).expect("encodes");
            let again = AgentFile::from_bytes(&bytes).expect("decodes");
            assert_eq!(state(&again.agent), state(&old.agent), "{name} as {format}");
            assert_eq!(again.metadata, old.metadata);
        }
    }
}

#[test]
fn an_old_agent_acts_as_the_saved_one_did() {
    // The trust agent continued by `tdfalcon train --from` is in `trust-p1n-after.json`; here
    // only its first decision: the same greedy action on the same state, from either form.
    let json = load("trust-p1n.json").agent;
    let binary = load("trust-p1n.falcon").agent;
    let state = vec![0.5; json.state_width()];
    let mask = vec![true; json.action_count()];
    assert_eq!(
        json.act_greedy(&state, &mask).unwrap(),
        binary.act_greedy(&state, &mask).unwrap()
    );
}

/// The JSON and binary forms of `name` in `tests/fixtures/format-vN`: both load, to the same
/// agent, with `params`, `rules` recorded rules and `nodes` nodes, and the learning state came
/// along (some node has counted sign changes).
fn both_forms(
    version: &str,
    name: &str,
    params: &TdFalconParams,
    rules: usize,
    nodes: usize,
) -> AgentFile {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(version);
    let json = AgentFile::load(dir.join(format!("{name}.json"))).unwrap_or_else(|e| panic!("{e}"));
    let binary =
        AgentFile::load(dir.join(format!("{name}.falcon"))).unwrap_or_else(|e| panic!("{e}"));
    for file in [&json, &binary] {
        assert_eq!(file.agent.params(), params, "{version}/{name}");
        assert_eq!(file.agent.rule_base().len(), rules, "{version}/{name}");
        assert_eq!(file.agent.node_count(), nodes, "{version}/{name}");
        assert!(
            (0..nodes).any(|n| file.agent.rate_count(n) > 0),
            "{version}/{name}"
        );
    }
    assert_eq!(state(&json.agent), state(&binary.agent), "{version}/{name}");
    json
}

#[test]
fn both_forms_of_a_version_4_file_load_to_the_saved_agent() {
    // Written before rule trust's TD-error evidence: the options take their defaults.
    let mut params = trust_before_v7();
    params.td.learning_rate_schedule = LearningRateSchedule::SignChanges;
    params.td.trace_decay = 0.5;
    let file = both_forms("format-v4", "trust-traces", &params, 13, 35);
    assert_eq!(file.agent.params().trust.evidence, TrustEvidence::Outcome);
}

#[test]
fn both_forms_of_a_version_5_file_load_to_the_saved_agent() {
    // Written before `td.trace_cut`: it takes its default.
    let mut params = trust_before_v7();
    params.td.learning_rate_schedule = LearningRateSchedule::SignChanges;
    params.td.trace_decay = 0.5;
    params.trust.evidence = TrustEvidence::TdError;
    params.trust.refutation_margin = 0.3;
    let file = both_forms("format-v5", "evidence-traces", &params, 13, 38);
    assert_eq!(file.agent.params().td.trace_cut, TraceCut::Never);
}

#[test]
fn both_forms_of_a_version_6_file_load_to_the_saved_agent() {
    // Written before `knowledge.credit_advising_rules`: it takes its default.
    let mut params = trust_before_v7();
    params.td.learning_rate_schedule = LearningRateSchedule::SignChanges;
    params.td.trace_decay = 0.5;
    params.td.trace_cut = TraceCut::Watkins;
    params.trust.evidence = TrustEvidence::TdError;
    params.trust.refutation_margin = 0.3;
    let file = both_forms("format-v6", "watkins-trust", &params, 16, 35);
    assert!(!file.agent.params().knowledge.credit_advising_rules);
}

#[test]
fn both_forms_of_a_version_7_file_load_to_the_saved_agent() {
    // Written before state splitting: it takes its default (off).
    let mut params = TdFalconParams::trust();
    params.td.learning_rate_schedule = LearningRateSchedule::SignChanges;
    params.td.trace_decay = 0.5;
    params.knowledge.credit_advising_rules = true;
    let file = both_forms("format-v7", "advising-trust", &params, 16, 41);
    assert!(!file.agent.params().split.on());
}
