//! Results pinned to the bit: the curves of a short experiment under every preset (and under
//! per-action evaluation) hash to the values the code gave when they were written down. A
//! speed change must keep them; a change meant to alter results updates them and says why.
//!
//! Short runs do not see every change: a change that moves a trajectory only after a few
//! hundred trials (a weight flushed to 0 once it is tiny, say) passes them. So each preset's
//! five schemes are also pinned over one whole run of 3000 trials, and per-action evaluation
//! (whose collapse-prone runs magnify any change) over two such runs. The full experiments,
//! 30 runs × 3000 trials, are compared with the results stored in docs/ by `#[ignore]`d tests
//! (a few minutes in a release build):
//!
//! ```sh
//! cargo test --release -p tdfalcon-experiment --test digest -- --ignored
//! ```

use std::path::{Path, PathBuf};

use tdfalcon::agent::{Preset, Selection};
use tdfalcon_experiment::config::Config;
use tdfalcon_experiment::experiment::{ExperimentResult, ExperimentSpec, Scheme};

/// FNV-1a, 64 bits: small, fixed, and enough to tell two CSV texts apart.
fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The curves of the paper's five schemes, 2 runs of 400 trials (checkpoints every 200), seed 1.
fn curves(preset: Preset, selection: Option<Selection>) -> String {
    curves_of(preset, selection, &Scheme::ALL)
}

/// [`curves`] of the given schemes.
fn curves_of(preset: Preset, selection: Option<Selection>, schemes: &[Scheme]) -> String {
    let config = Config::from_preset(preset);
    let mut agent = config.agent.clone();
    if let Some(s) = selection {
        agent.selection.mode = s;
    }
    let spec = ExperimentSpec {
        agent,
        insert: config.rules,
        minefield: config.minefield.clone(),
        schemes: schemes.to_vec(),
        runs: 2,
        trials: 400,
        checkpoint: 200,
        seed: 1,
    };
    spec.run(1, &|_| {})
        .expect("the experiment runs")
        .curves_csv()
}

fn check(preset: Preset, selection: Option<Selection>, expected: u64) {
    check_text(
        &format!("{preset:?} ({selection:?})"),
        &curves(preset, selection),
        expected,
    );
}

fn check_text(what: &str, text: &str, expected: u64) {
    let got = fnv1a(text);
    assert_eq!(
        got, expected,
        "curves of {what} hash to {got:#018x}, pinned {expected:#018x}:\n{text}"
    );
}

#[test]
fn default_preset_curves_are_pinned() {
    check(Preset::Default, None, 0xa0dd_602e_61c0_eb4c);
}

#[test]
fn paper_preset_curves_are_pinned() {
    check(Preset::Paper, None, 0x1106_a4d2_0b5f_923d);
}

#[test]
fn java_lineage_preset_curves_are_pinned() {
    check(Preset::JavaLineage, None, 0x8706_1cc5_3723_0b7e);
}

#[test]
fn per_action_evaluation_curves_are_pinned() {
    check(
        Preset::Default,
        Some(Selection::PerActionEvaluation),
        0x343e_369e_dfd7_2637,
    );
    check(
        Preset::Paper,
        Some(Selection::PerActionEvaluation),
        0x8e29_c9b8_eb1b_6ada,
    );
}

/// The schemes beyond the paper's five: the rule-integration benchmark's W-AV, H-AV, P1W-AV
/// and X-AV (rules extracted from agents trained first), under the default and knowledge
/// presets.
#[test]
fn benchmark_and_learned_rule_scheme_curves_are_pinned() {
    let schemes = [Scheme::WAv, Scheme::HAv, Scheme::P1WAv, Scheme::XAv];
    for (preset, expected) in [
        (Preset::Default, 0xa4b5_dee0_294b_26b7),
        (Preset::Knowledge, 0x1930_b152_3490_6beb),
    ] {
        let text = curves_of(preset, None, &schemes);
        check_text(&format!("{preset:?} (W, H, P1W, X-AV)"), &text, expected);
    }
}

/// A file of the repository's docs folder.
fn docs(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../docs")
        .join(path)
}

/// The experiment of `config` over `schemes`: `runs` runs of `trials` trials, checkpoints
/// every 200, seed `seed`.
fn experiment(
    config: &Config,
    schemes: &[Scheme],
    runs: usize,
    trials: usize,
    seed: u64,
) -> ExperimentResult {
    let spec = ExperimentSpec {
        agent: config.agent.clone(),
        insert: config.rules,
        minefield: config.minefield.clone(),
        schemes: schemes.to_vec(),
        runs,
        trials,
        checkpoint: 200,
        seed,
    };
    spec.run(0, &|_| {}).expect("the experiment runs")
}

/// The configuration file `docs/<path>`.
fn config_file(path: &str) -> Config {
    Config::load(&docs(path), None).expect("the config file loads")
}

/// One whole run (3000 trials, seed 1) of the paper's five schemes under each preset.
#[test]
fn whole_runs_of_every_preset_are_pinned() {
    for (preset, expected) in [
        (Preset::Default, 0x447d_9be7_11c1_075f),
        (Preset::Paper, 0x116d_a75f_6125_6cab),
        (Preset::JavaLineage, 0x2c82_8c18_df1f_eb5d),
        (Preset::Knowledge, 0xdb8e_7a86_8ee0_eddd),
        (Preset::Trust, 0x929c_bebb_f68b_94e2),
    ] {
        let config = Config::from_preset(preset);
        let text = experiment(&config, &Scheme::ALL, 1, 3000, 1).curves_csv();
        check_text(
            &format!("{preset:?}, one run of 3000 trials"),
            &text,
            expected,
        );
    }
}

/// Two whole runs of per-action evaluation with the action-channel vigilance
/// (`docs/knowledge/configs/peract-av1.toml`), AV and P1-AV: the second AV run is one that the
/// subnormal flush of learning moved after trial 400.
#[test]
fn whole_per_action_runs_are_pinned() {
    let config = config_file("knowledge/configs/peract-av1.toml");
    let text = experiment(&config, &[Scheme::Av, Scheme::P1Av], 2, 3000, 1).curves_csv();
    check_text(
        "peract-av1, two runs of 3000 trials",
        &text,
        0xc5f1_d972_4239_81b7,
    );
}

/// Two runs of 1000 trials of the per-action configuration that learns
/// (`docs/knowledge/configs/per-action.toml`), AV and P1-AV.
#[test]
fn per_action_configuration_runs_are_pinned() {
    let config = config_file("knowledge/configs/per-action.toml");
    let text = experiment(&config, &[Scheme::Av, Scheme::P1Av], 2, 1000, 1).curves_csv();
    check_text(
        "per-action.toml, two runs of 1000 trials",
        &text,
        0x2852_22d0_77f4_7932,
    );
}

/// The full experiment of a preset (30 runs × 3000 trials, seed 1) gives the curves stored in
/// `docs/reproduction/<preset>/curves.csv`, byte for byte.
fn check_stored_curves(preset: Preset) {
    let config = Config::from_preset(preset);
    let got = experiment(&config, &Scheme::ALL, 30, 3000, 1).curves_csv();
    let path = docs(&format!("reproduction/{}/curves.csv", preset.name()));
    let stored = std::fs::read_to_string(&path).expect("the stored curves are readable");
    assert!(
        got == stored,
        "the full {preset:?} experiment no longer gives {}",
        path.display()
    );
}

/// The full experiment of a config over the given schemes and seed gives the summary stored
/// in `docs/<stored>/summary.csv`, byte for byte.
fn check_stored_summary(config: &Config, schemes: &[Scheme], seed: u64, stored: &str) {
    let got = experiment(config, schemes, 30, 3000, seed).summary_csv();
    let path = docs(&format!("{stored}/summary.csv"));
    let text = std::fs::read_to_string(&path).expect("the stored summary is readable");
    assert!(
        got == text,
        "the full experiment no longer gives {}:\n{got}",
        path.display()
    );
}

/// The eight schemes of docs/results/knowledge.md: every known scheme but the learned-rules
/// one (X-AV).
fn knowledge_schemes() -> &'static [Scheme] {
    &Scheme::KNOWN[..8]
}

#[test]
#[ignore = "the full experiment: run with --release -- --ignored"]
fn full_default_experiment_gives_the_stored_curves() {
    check_stored_curves(Preset::Default);
}

#[test]
#[ignore = "the full experiment: run with --release -- --ignored"]
fn full_paper_experiment_gives_the_stored_curves() {
    check_stored_curves(Preset::Paper);
}

#[test]
#[ignore = "the full experiment: run with --release -- --ignored"]
fn full_java_lineage_experiment_gives_the_stored_curves() {
    check_stored_curves(Preset::JavaLineage);
}

/// `--preset knowledge` is `docs/knowledge/configs/kbxf-greedy.toml`.
#[test]
#[ignore = "the full experiment: run with --release -- --ignored"]
fn full_knowledge_experiment_gives_the_stored_summary() {
    check_stored_summary(
        &Config::from_preset(Preset::Knowledge),
        knowledge_schemes(),
        1,
        "knowledge/results/kbxf-greedy.s1",
    );
}

#[test]
#[ignore = "the full experiment: run with --release -- --ignored"]
fn full_per_action_experiment_gives_the_stored_summary() {
    check_stored_summary(
        &config_file("knowledge/configs/peract-av1.toml"),
        knowledge_schemes(),
        1,
        "knowledge/results/peract-av1.s1",
    );
}

#[test]
#[ignore = "the full experiment: run with --release -- --ignored"]
fn full_per_action_configuration_gives_the_stored_summary() {
    check_stored_summary(
        &config_file("knowledge/configs/per-action.toml"),
        knowledge_schemes(),
        2,
        "knowledge/results/per-action.s2",
    );
}
