//! Hostile input to the library (issue 14): crafted agent files, rule files with huge lines
//! or bytes that are not UTF-8, labels too long for `format!` widths, and saves to targets
//! that must not be replaced. Each test reproduces a defect seen before its fix: a panic, an
//! allocation that grows without bound, or a save that clobbers.

mod rules_support;

use std::time::Instant;

use rules_support::{MOVES, minefield_schema};
use serde_json::Value;
use tdfalcon::agent::{AgentFile, FileProblem, Format, TdFalcon, TdFalconParams};
use tdfalcon::persist::{check_writable, write_atomically};
use tdfalcon::rules::{
    InsertOptions, ParseLimits, RuleErrorKind, VerdictThresholds, parse_rules, parse_rules_limited,
    read_rules, render_refinement, rule_text,
};

/// A small agent with two nodes, as the JSON value of its file.
fn agent_json() -> Value {
    let mut agent = TdFalcon::new(TdFalconParams::paper(), 4, 2, 3).unwrap();
    for state in [[0.2, 0.8, 1.0, 0.0], [0.6, 0.4, 0.0, 1.0]] {
        agent
            .network_mut()
            .commit(&[Some(&state), Some(&[1.0, 0.0]), Some(&[0.7, 0.3])])
            .unwrap();
    }
    let text = String::from_utf8(AgentFile::new(agent).to_bytes(Format::Json).unwrap()).unwrap();
    // The generator's 128-bit state does not fit `Value`'s numbers: keep its digits aside.
    let rng = text.find("\"rng\"").unwrap();
    let at = rng + text[rng..].find("\"state\": ").unwrap() + "\"state\": ".len();
    let digits: String = text[at..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    let mut text = text.clone();
    text.replace_range(at..at + digits.len(), "0");
    let mut value: Value = serde_json::from_str(&text).unwrap();
    value["agent"]["rng"]["state"] = Value::String(format!("{RNG_MARK}{digits}"));
    value
}

const RNG_MARK: &str = "rng-state:";

/// The file's bytes: the value, with the generator state written back as a number.
fn json_bytes(value: &Value) -> Vec<u8> {
    let mut text = serde_json::to_string(value).unwrap();
    if let Some(at) = text.find(&format!("\"{RNG_MARK}")) {
        let end = at + text[at + 1..].find('"').unwrap() + 2;
        let digits = text[at + 1 + RNG_MARK.len()..end - 1].to_string();
        text.replace_range(at..end, &digits);
    }
    text.into_bytes()
}

fn load_json(value: &Value) -> Result<AgentFile, FileProblem> {
    AgentFile::from_bytes(&json_bytes(value))
}

fn problem_text(value: &Value) -> String {
    match load_json(value) {
        Ok(_) => panic!("the crafted agent file was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn the_untouched_agent_file_loads() {
    assert!(load_json(&agent_json()).is_ok());
}

/// Defect 1: `nodes × width` wrapped around in `FusionArt::from_data` and the loader
/// panicked slicing the weights.
#[test]
fn a_crafted_channel_width_is_refused_not_a_panic() {
    for width in [1u64 << 63, u64::MAX / 2 + 1, 1 << 40] {
        let mut v = agent_json();
        v["agent"]["network"]["params"]["channels"][0]["width"] = width.into();
        v["agent"]["network"]["nodes"] = 2.into();
        v["agent"]["network"]["weights"][0] = Value::Array(vec![]);
        let text = problem_text(&v);
        assert!(text.contains("width"), "{text}");
    }
    // A node count that makes `nodes × width` wrap to the weights given.
    let mut v = agent_json();
    v["agent"]["network"]["nodes"] = (u64::MAX / 4 + 1).into();
    let text = problem_text(&v);
    assert!(text.contains("nodes"), "{text}");
}

/// Defect 9: an RNG state of 0 (or any even state, which a PCG-64 MCG never has) was accepted.
#[test]
fn an_even_random_generator_state_is_refused() {
    for state in [0u64, 2, 1 << 40] {
        let mut v = agent_json();
        v["agent"]["rng"]["state"] = state.into();
        let text = problem_text(&v);
        assert!(text.contains("random generator state"), "{text}");
    }
    let mut v = agent_json();
    v["agent"]["rng"]["state"] = 12345.into();
    assert!(load_json(&v).is_ok());
}

/// Defect 9: unknown fields inside the `agent` object were ignored.
#[test]
fn unknown_fields_of_the_agent_object_are_refused() {
    let mut v = agent_json();
    v["agent"]["epsilonn"] = 0.5.into();
    let text = problem_text(&v);
    assert!(text.contains("unknown field `epsilonn`"), "{text}");
    let mut v = agent_json();
    v["agent"]["rng"]["extra"] = 1.into();
    let text = problem_text(&v);
    assert!(text.contains("unknown field `extra`"), "{text}");
}

/// Defect 9: `performance.coverage` out of [0, 1] failed only at the first trial.
#[test]
fn performance_coverage_out_of_range_is_refused_at_load() {
    for value in [2.0, -1.0] {
        let mut v = agent_json();
        v["agent"]["params"]["performance"]["coverage"] = value.into();
        let text = problem_text(&v);
        assert!(text.contains("performance.coverage"), "{text}");
    }
    let mut params = TdFalconParams::paper();
    params.performance.coverage = f32::NAN;
    let e = params.check().unwrap_err().to_string();
    assert!(e.contains("performance.coverage"), "{e}");
}

/// Defect 9: reading `/dev/zero` (or any endless or huge file) as an agent ate memory.
#[test]
fn agent_files_are_read_up_to_a_limit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("agent.json");
    let bytes = json_bytes(&agent_json());
    std::fs::write(&path, &bytes).unwrap();
    assert!(AgentFile::load_limited(&path, bytes.len() as u64).is_ok());
    let e = AgentFile::load_limited(&path, bytes.len() as u64 - 1).unwrap_err();
    assert!(
        matches!(e.problem, FileProblem::TooLarge { limit } if limit == bytes.len() as u64 - 1),
        "{e}"
    );
    if std::path::Path::new("/dev/zero").exists() {
        let e = AgentFile::load_limited("/dev/zero", 1 << 20).unwrap_err();
        assert!(matches!(e.problem, FileProblem::TooLarge { .. }), "{e}");
    }
}

/// Defect 3: `render_refinement` padded with `format!("{cell:<w$}")`, which panics for
/// widths of 65 536 and more: a long label did that.
#[test]
fn the_refinement_table_takes_labels_of_any_length() {
    let schema = minefield_schema();
    let label = format!("L{}", "x".repeat(70_000));
    let text = format!(
        "{label}: IF FrontSonar = 1 THEN Move {} (REWARD = 0)\n",
        MOVES[2]
    );
    let rules = parse_rules(&schema, "long.rules", &text).unwrap();
    let mut agent = TdFalcon::new(TdFalconParams::paper(), schema.state_width(), 5, 1).unwrap();
    agent
        .insert_rules(&schema, &rules, &InsertOptions::default())
        .unwrap();
    let rows = agent
        .refinement_report(&VerdictThresholds::default())
        .unwrap();
    let table = render_refinement(&rows);
    let lines: Vec<&str> = table.lines().collect();
    assert_eq!(lines.len(), 2);
    assert!(lines[1].starts_with(&label), "the label is shown whole");
    // The header's columns are padded to the label's width.
    assert!(lines[0].starts_with("rule "));
    assert_eq!(lines[0].find("where"), lines[1].find("long.rules:1"));
}

/// Defect 5: every error of a line copied the whole line, so one line with 20 000 repeated
/// conditions (380 KB) needed gigabytes; and duplicates were found in O(conditions²).
#[test]
fn errors_of_one_long_line_share_its_text() {
    let schema = minefield_schema();
    let n = 20_000;
    let line = format!(
        "IF FrontSonar = 1{} THEN Move Left",
        " AND FrontSonar = 1".repeat(n)
    );
    let start = Instant::now();
    let errors = parse_rules(&schema, "many.rules", &line).unwrap_err();
    let elapsed = start.elapsed();
    assert_eq!(errors.len(), n);
    let first = errors.errors()[0].source_line().as_ptr();
    for (i, e) in errors.errors().iter().enumerate() {
        assert_eq!(e.kind(), RuleErrorKind::DuplicateCondition);
        assert_eq!(e.source_line().as_ptr(), first, "error {i} copied its line");
        assert_eq!(e.source_line().len(), line.len());
        // The column of the i-th repeated `FrontSonar`, counted in characters.
        assert_eq!(e.column(), 23 + 19 * i);
    }
    // Each message shows a window of the line, not the line.
    let shown = errors.errors()[n / 2].to_string();
    assert!(shown.len() < 600, "{} bytes shown", shown.len());
    assert!(shown.contains("…IF") || shown.contains("…"), "{shown}");
    // Generous: the quadratic version took 9.7 s in release; this is linear.
    assert!(elapsed.as_secs() < 20, "{elapsed:?}");
}

/// A long line is shown as a window around the error, with the caret under the error.
#[test]
fn a_long_line_is_shown_around_its_error() {
    let schema = minefield_schema();
    let text = format!("{}IF FrontSonar = 7 THEN Move Left\n", " ".repeat(65_600));
    let errors = parse_rules(&schema, "wide.rules", &text).unwrap_err();
    let e = &errors.errors()[0];
    assert_eq!(e.kind(), RuleErrorKind::OutOfRange);
    assert_eq!(e.column(), 65_600 + 17);
    let shown = e.to_string();
    let lines: Vec<&str> = shown.lines().collect();
    let caret = lines[2].find('^').unwrap();
    let seven = lines[1].find('7').unwrap();
    // The same column in characters (the `…` is one character of three bytes).
    assert_eq!(
        lines[2][..caret].chars().count(),
        lines[1][..seven].chars().count()
    );
    assert!(lines[1].len() < 300, "{}", lines[1].len());
}

#[test]
fn lines_and_rules_over_the_limits_are_errors_naming_the_setting() {
    let schema = minefield_schema();
    let limits = ParseLimits {
        max_line_bytes: 60,
        max_rules: 2,
        line_bytes_setting: "--max-rule-line".into(),
        rules_setting: "--max-rules".into(),
    };
    let long = format!("IF FrontSonar = 1 THEN Move Left # {}\n", "x".repeat(40));
    let e = parse_rules_limited(&schema, "a.rules", &long, &limits).unwrap_err();
    assert_eq!(e.errors()[0].kind(), RuleErrorKind::Limit);
    assert!(
        e.errors()[0]
            .message()
            .contains("over the limit of 60 bytes")
    );
    assert!(e.errors()[0].help().unwrap().contains("--max-rule-line"));
    let three = "IF FrontSonar = 1 THEN Move Left\n# a comment\nIF LeftSonar = 1 THEN Move Left\nIF RightSonar = 1 THEN Move Right\n";
    let e = parse_rules_limited(&schema, "b.rules", three, &limits).unwrap_err();
    assert_eq!(e.len(), 1);
    assert_eq!(e.errors()[0].line(), 4);
    assert!(e.errors()[0].message().contains("more than 2 rules"));
    assert!(e.errors()[0].help().unwrap().contains("--max-rules"));
    let two: String = three.lines().take(3).map(|l| format!("{l}\n")).collect();
    assert_eq!(
        parse_rules_limited(&schema, "c.rules", &two, &limits)
            .unwrap()
            .len(),
        2
    );
}

/// Defect 9: a rule file that is not UTF-8 got an error with no position.
#[test]
fn bytes_that_are_not_utf8_are_an_error_at_their_place() {
    let bytes = b"NR1: IF LeftSonar = 1 THEN Move Left (REWARD = 0)\nIF Fr\xffontSonar = 1\n";
    let e = rule_text("bad.rules", bytes).unwrap_err();
    let e = &e.errors()[0];
    assert_eq!(e.kind(), RuleErrorKind::Encoding);
    assert_eq!((e.line(), e.column()), (2, 6));
    assert!(
        e.message().contains("byte 0xff at byte offset 55"),
        "{}",
        e.message()
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.rules");
    std::fs::write(&path, bytes).unwrap();
    let e = read_rules(&minefield_schema(), &path)
        .unwrap_err()
        .to_string();
    assert!(e.contains(":2:6:"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// Saves (defect 8)

#[cfg(unix)]
#[test]
fn a_save_refuses_symlinks_and_devices() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("real.txt");
    std::fs::write(&target, "keep").unwrap();
    let link = dir.path().join("link.txt");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let e = write_atomically(&link, b"new").unwrap_err();
    assert!(e.to_string().contains("symbolic link"), "{e}");
    assert!(check_writable(&link).is_err());
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep");
    let e = write_atomically(dir.path(), b"new").unwrap_err();
    assert!(e.to_string().contains("folder"), "{e}");
    if std::path::Path::new("/dev/null").exists() {
        let e = check_writable(std::path::Path::new("/dev/null")).unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
    }
    // Nothing was left behind.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
}

#[cfg(unix)]
#[test]
fn a_save_keeps_the_files_mode() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("secret.json");
    std::fs::write(&path, "old").unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
    write_atomically(&path, b"new").unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
    let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
}

/// Two threads saving to one path shared a temporary name (the process id) and failed.
#[test]
fn concurrent_saves_to_one_path_all_succeed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("agent.bin");
    std::thread::scope(|s| {
        for t in 0..8u8 {
            let path = &path;
            s.spawn(move || {
                for i in 0..25u8 {
                    write_atomically(path, &[t, i]).unwrap();
                }
            });
        }
    });
    assert_eq!(std::fs::read(&path).unwrap().len(), 2);
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .collect();
    assert_eq!(names.len(), 1, "temporaries left: {names:?}");
}

/// A `kill -9` during a save left `.NAME.tmpPID` behind for ever.
#[cfg(target_os = "linux")]
#[test]
fn stale_temporaries_of_our_pattern_are_removed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("agent.bin");
    // Process ids above the kernel's maximum (4 194 304) never run.
    let stale = [".agent.bin.tmp99999999", ".agent.bin.tmp99999999.3"];
    let kept = [
        format!(".agent.bin.tmp{}.999999", std::process::id()), // ours, alive
        ".other.bin.tmp99999999".to_string(),                   // another file's
        ".agent.bin.tmpXYZ".to_string(),                        // not our pattern
    ];
    for name in stale
        .iter()
        .map(|s| s.to_string())
        .chain(kept.iter().cloned())
    {
        std::fs::write(dir.path().join(name), "x").unwrap();
    }
    write_atomically(&path, b"data").unwrap();
    for name in stale {
        assert!(!dir.path().join(name).exists(), "{name} is still there");
    }
    for name in &kept {
        assert!(dir.path().join(name).exists(), "{name} was removed");
    }
}

#[test]
fn check_writable_leaves_nothing_and_refuses_missing_folders() {
    let dir = tempfile::tempdir().unwrap();
    check_writable(&dir.path().join("new.json")).unwrap();
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    assert!(check_writable(&dir.path().join("no/such/new.json")).is_err());
}

/// Found by the `agent_binary` fuzz target: a binary file whose rule record held a NaN
/// loaded, then saved as JSON (`null`) that could not be loaded again. Rule records are
/// checked at load like the rest of the agent. (The fuzzer's input was a version-1 payload;
/// the same defect is rebuilt here in the current format, with a value JSON can carry.)
#[test]
fn a_rule_record_with_a_value_outside_the_unit_interval_is_refused() {
    let schema = minefield_schema();
    let rules = parse_rules(
        &schema,
        "one.rules",
        "IF FrontSonar != 1 AND TargetBearing = Front THEN Move Front",
    )
    .unwrap();
    let mut agent = TdFalcon::new(TdFalconParams::default(), schema.state_width(), 5, 1).unwrap();
    agent
        .insert_rules(&schema, &rules, &InsertOptions::default())
        .unwrap();
    // Edited as text: the generator state is a u128, which a `serde_json::Value` cannot hold.
    let text = String::from_utf8(AgentFile::new(agent).to_bytes(Format::Json).unwrap()).unwrap();
    let record = text.find("\"translated\"").expect("a rule record");
    let state = record + text[record..].find('[').expect("its state vector") + 1;
    let end = state + text[state..].find([',', ']']).unwrap();
    let crafted = format!("{}2.0{}", &text[..state], &text[end..]);
    match AgentFile::from_bytes(crafted.as_bytes()) {
        Err(FileProblem::Inconsistent(text)) => {
            assert!(text.contains("outside [0, 1]"), "{text}")
        }
        Err(other) => panic!("refused for another reason: {other}"),
        Ok(_) => panic!("the out-of-range rule record was accepted"),
    }
}

/// The agent checks a state's values once per call and hands its own inputs on unchecked
/// (issue 12); a network swapped in through `network_mut` with another shape, or a learning
/// value out of range, must still give errors, not panics or a changed network.
#[test]
fn unchecked_inner_queries_still_refuse_a_mismatched_network_and_bad_values() {
    use tdfalcon::agent::Transition;
    use tdfalcon::art::{ChannelParams, FusionArtParams};
    let mut agent = TdFalcon::new(TdFalconParams::default(), 4, 2, 3).unwrap();
    let state = [0.2, 0.8, 1.0, 0.0];
    let mask = [true, true];
    for action in 0..2 {
        agent.learn_value(&state, action, 0.6).unwrap();
    }
    let nodes = agent.node_count();
    assert!(agent.learn_value(&state, 0, f32::NAN).is_err());
    assert!(agent.learn_value(&state, 0, 1.5).is_err());
    assert_eq!(agent.node_count(), nodes, "a refused value learned nothing");

    // The same state width, but a reward channel of 3 elements and an action channel of 4.
    let channel = |width| ChannelParams {
        width,
        gamma: 1.0 / 3.0,
        alpha: 0.1,
        beta: 1.0,
        vigilance: 0.0,
    };
    let other = FusionArtParams {
        channels: vec![channel(4), channel(4), channel(3)],
        ..FusionArtParams::default()
    };
    let mut net = tdfalcon::art::FusionArt::new(other.check().unwrap());
    net.commit(&[Some(&state), Some(&[1.0; 4]), Some(&[1.0, 0.0, 0.0])])
        .unwrap();
    *agent.network_mut() = net;
    assert!(agent.act(&state, &mask).is_err());
    assert!(agent.direct_access(&state).is_err());
    let t = Transition {
        state: &state,
        action: 0,
        reward: 0.5,
        next_state: &state,
        next_mask: &mask,
        terminated: false,
        next_action: None,
        decided_by: None,
    };
    assert!(agent.learn(&t).is_err());
    assert_eq!(agent.node_count(), 1);
}
