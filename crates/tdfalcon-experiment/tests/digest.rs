//! Results pinned to the bit: the curves of a short experiment under every preset (and under
//! per-action evaluation) hash to the values the code gave when they were written down. A
//! speed change must keep them; a change meant to alter results updates them and says why.

use tdfalcon::agent::{Preset, Selection};
use tdfalcon_experiment::config::Config;
use tdfalcon_experiment::experiment::{ExperimentSpec, Scheme};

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
        agent.selection = s;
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
