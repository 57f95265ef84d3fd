//! End-to-end tests of the `tdfalcon` command on small settings: every subcommand, its outputs,
//! determinism across thread counts, the agent file round trips, and every kind of bad input
//! (which must give `error: ...` and a non-zero exit, never a panic).

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use predicates::prelude::*;
use serde_json::Value;
use tdfalcon::agent::file::FORMAT_VERSION;
use tempfile::TempDir;

fn tdfalcon() -> Command {
    let mut cmd = Command::cargo_bin("tdfalcon").expect("the tdfalcon binary is built");
    cmd.env("NO_COLOR", "1");
    cmd
}

fn rules_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../rules")
}

fn p1() -> PathBuf {
    rules_dir().join("p1.rules")
}

/// Run and expect success; the standard output.
fn ok(cmd: &mut Command) -> String {
    let out = cmd.output().expect("tdfalcon runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "{cmd:?} failed: {}\nstderr:\n{stderr}",
        out.status
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    String::from_utf8(out.stdout).expect("UTF-8 output")
}

/// Run and expect a clean failure; the standard error.
fn fails(cmd: &mut Command) -> String {
    let out = cmd.output().expect("tdfalcon runs");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        !out.status.success(),
        "{cmd:?} should fail\nstdout:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert_ne!(
        out.status.code(),
        Some(101),
        "a panic's exit code: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(stderr.contains("error"), "no error message: {stderr}");
    stderr
}

fn json_file(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("file exists")).expect("JSON")
}

/// Train a small agent with the paper's parameters and P1, saved at `path`.
fn trained(dir: &TempDir, name: &str, trials: usize) -> PathBuf {
    let path = dir.path().join(name);
    ok(tdfalcon()
        .args(["train", "--preset", "paper", "--quiet", "--seed", "2"])
        .arg("--trials")
        .arg(trials.to_string())
        .arg("--rules")
        .arg(p1())
        .arg("--save")
        .arg(&path));
    path
}

#[test]
fn help_lists_every_subcommand() {
    let mut assert = tdfalcon().arg("--help").assert().success();
    for sub in ["experiment", "train", "eval", "rules", "replay", "bench"] {
        assert = assert.stdout(predicate::str::contains(sub));
    }
    tdfalcon()
        .args(["rules", "--help"])
        .assert()
        .success()
        .stdout(predicate::str::contains("check").and(predicate::str::contains("refine")));
}

// ---------------------------------------------------------------------------------------------
// experiment

#[test]
fn experiment_writes_its_outputs_identically_on_one_and_two_threads() {
    let dir = TempDir::new().unwrap();
    let run = |threads: &str, out: &str| {
        ok(tdfalcon()
            .args(["experiment", "--runs", "2", "--trials", "200", "--quiet"])
            .args(["--seed", "5", "--threads", threads, "--out"])
            .arg(dir.path().join(out)));
        std::fs::read(dir.path().join(out).join("curves.csv")).unwrap()
    };
    let one = run("1", "one");
    let two = run("2", "two");
    assert_eq!(one, two, "curves.csv differs between 1 and 2 threads");
    let text = String::from_utf8(one).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("scheme,run,trial,success_rate,normalized_step,nodes")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // 5 schemes × 2 runs × 1 checkpoint.
    assert_eq!(rows.len(), 10);
    let mut schemes: Vec<&str> = rows.iter().map(|r| r[0]).collect();
    schemes.dedup();
    assert_eq!(schemes, ["AV", "P1-AV", "P1P2-AV", "N-AV", "P1N-AV"]);
    for r in &rows {
        assert_eq!(r.len(), 6, "{r:?}");
        assert_eq!(r[2], "200");
        let rate: f64 = r[3].parse().unwrap();
        assert!((0.0..=1.0).contains(&rate));
        assert!(r[5].parse::<usize>().unwrap() >= 1);
    }
    for file in [
        "summary.csv",
        "report.md",
        "success.svg",
        "steps.svg",
        "nodes.svg",
    ] {
        assert!(dir.path().join("one").join(file).is_file(), "{file}");
    }

    // `tdfalcon train --seed S` is run 1 of `tdfalcon experiment --seed S`.
    let p1_run1 = rows
        .iter()
        .find(|r| r[0] == "P1-AV" && r[1] == "1")
        .unwrap();
    let agent = dir.path().join("p1.json");
    ok(tdfalcon()
        .args(["train", "--trials", "200", "--seed", "5", "--quiet"])
        .arg("--rules")
        .arg(p1())
        .arg("--save")
        .arg(&agent));
    let nodes = json_file(&agent)["agent"]["network"]["nodes"]
        .as_u64()
        .unwrap();
    assert_eq!(nodes.to_string(), p1_run1[5]);
}

#[test]
fn experiment_refuses_an_unknown_scheme() {
    let dir = TempDir::new().unwrap();
    let err = fails(
        tdfalcon()
            .args(["experiment", "--schemes", "AV,XX", "--runs", "1"])
            .args(["--trials", "200", "--quiet", "--out"])
            .arg(dir.path()),
    );
    assert!(err.contains("unknown scheme `XX`"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// train, eval, agent files

#[test]
fn zero_trials_with_p1_saves_the_8_rule_nodes() {
    let dir = TempDir::new().unwrap();
    for name in ["p1.json", "p1.falcon"] {
        let path = dir.path().join(name);
        let out = ok(tdfalcon()
            .args(["train", "--trials", "0", "--rules"])
            .arg(p1())
            .arg("--save")
            .arg(&path));
        assert!(out.contains("8 nodes"), "{out}");
        let eval = ok(tdfalcon()
            .arg("eval")
            .arg(&path)
            .args(["--trials", "5", "--json"]));
        let report: Value = serde_json::from_str(eval.trim()).unwrap();
        assert_eq!(report["nodes"], 8);
        assert_eq!(report["trained_trials"], 0);
    }
    let file = json_file(&dir.path().join("p1.json"));
    assert_eq!(file["format"], "falcon-agent");
    assert_eq!(file["version"], FORMAT_VERSION);
    assert_eq!(file["metadata"]["environment"], "minefield");
    assert_eq!(file["agent"]["network"]["nodes"], 8);
    assert_eq!(
        file["agent"]["rule_base"]["entries"]
            .as_array()
            .unwrap()
            .len(),
        8
    );
    let binary = std::fs::read(dir.path().join("p1.falcon")).unwrap();
    assert_eq!(&binary[..8], b"\x89FALCON\n");
}

#[test]
fn train_save_eval_extract_and_reinsert_give_the_same_network() {
    let dir = TempDir::new().unwrap();
    let agent = trained(&dir, "a.json", 120);
    let summary = ok(tdfalcon().arg("eval").arg(&agent).args(["--trials", "20"]));
    assert!(summary.contains("success rate"), "{summary}");
    assert!(summary.contains("normalized step"), "{summary}");
    let eval = ok(tdfalcon()
        .arg("eval")
        .arg(&agent)
        .args(["--trials", "20", "--json"]));
    let report: Value = serde_json::from_str(eval.trim()).unwrap();
    assert_eq!(report["trials"], 20);
    assert!(report["success_rate"].as_f64().unwrap() <= 1.0);

    // Extract (the exact form) to stdout and to a file: the same text, in the rule language.
    let text = ok(tdfalcon().args(["rules", "extract", "--exact"]).arg(&agent));
    let rules = dir.path().join("extracted.rules");
    ok(tdfalcon()
        .args(["rules", "extract", "--exact"])
        .arg(&agent)
        .arg("-o")
        .arg(&rules));
    assert_eq!(std::fs::read_to_string(&rules).unwrap(), text);
    assert!(
        text.lines().nth(1).unwrap().starts_with("N1: IF "),
        "{text}"
    );
    let check = ok(tdfalcon().args(["rules", "check"]).arg(&rules));
    assert!(check.contains("OK"), "{check}");

    // Insert them into a new agent: the same nodes, weight for weight.
    let again = dir.path().join("b.json");
    ok(tdfalcon()
        .args(["train", "--preset", "paper", "--trials", "0", "--rules"])
        .arg(&rules)
        .arg("--save")
        .arg(&again));
    let (a, b) = (json_file(&agent), json_file(&again));
    let (na, nb) = (&a["agent"]["network"], &b["agent"]["network"]);
    assert!(na["nodes"].as_u64().unwrap() > 8, "learning added nodes");
    assert_eq!(na["nodes"], nb["nodes"]);
    assert_eq!(na["weights"], nb["weights"]);
}

#[test]
fn continuing_a_saved_agent_is_the_same_as_training_straight_on() {
    let dir = TempDir::new().unwrap();
    let straight = trained(&dir, "straight.json", 60);
    let half = trained(&dir, "half.falcon", 30);
    let resumed = dir.path().join("resumed.json");
    ok(tdfalcon()
        .args([
            "train", "--trials", "30", "--seed", "2", "--quiet", "--from",
        ])
        .arg(&half)
        .arg("--save")
        .arg(&resumed));
    let (a, b) = (json_file(&straight), json_file(&resumed));
    for key in ["network", "rng", "epsilon", "trials", "selections"] {
        assert_eq!(a["agent"][key], b["agent"][key], "{key}");
    }
}

#[test]
fn bad_agent_files_are_clean_errors() {
    let dir = TempDir::new().unwrap();
    let json = trained(&dir, "a.json", 10);
    let binary = trained(&dir, "a.falcon", 10);
    let json_bytes = std::fs::read(&json).unwrap();
    let binary_bytes = std::fs::read(&binary).unwrap();
    let mut cases: Vec<(String, Vec<u8>, &str)> = Vec::new();
    for cut in [0, 5, 30, json_bytes.len() / 2, json_bytes.len() - 3] {
        cases.push((format!("cut{cut}.json"), json_bytes[..cut].to_vec(), ""));
    }
    for cut in [
        4,
        10,
        23,
        24,
        binary_bytes.len() / 2,
        binary_bytes.len() - 1,
    ] {
        cases.push((
            format!("cut{cut}.falcon"),
            binary_bytes[..cut].to_vec(),
            "truncated",
        ));
    }
    let mut flipped = binary_bytes.clone();
    let middle = flipped.len() / 2;
    flipped[middle] ^= 0x40;
    cases.push(("flipped.falcon".into(), flipped, "corrupt"));
    let mut v1 = binary_bytes.clone();
    v1[8] = 1;
    cases.push(("v1.falcon".into(), v1, "version 1"));
    let mut v3 = binary_bytes.clone();
    v3[8] = 3;
    cases.push(("v3.falcon".into(), v3, "version 3"));
    let text = String::from_utf8(json_bytes.clone()).unwrap();
    let v9 = text.replacen(
        &format!("\"version\": {FORMAT_VERSION}"),
        "\"version\": 9",
        1,
    );
    cases.push(("v9.json".into(), v9.into_bytes(), "version 9"));
    cases.push((
        "other.json".into(),
        text.replacen("falcon-agent", "something-else", 1)
            .into_bytes(),
        "format",
    ));
    cases.push((
        "weights.json".into(),
        text.replacen("\"nodes\": ", "\"nodes\": 1", 1).into_bytes(),
        "",
    ));
    cases.push((
        "garbage.falcon".into(),
        b"hello, world".to_vec(),
        "not a tdfalcon agent file",
    ));
    for (name, bytes, expected) in &cases {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        for sub in [
            &["eval"][..],
            &["replay"],
            &["rules", "extract"],
            &["rules", "refine"],
        ] {
            let err = fails(tdfalcon().args(sub).arg(&path));
            assert!(err.starts_with("error: agent file"), "{name}: {err}");
            assert!(err.contains(name.as_str()), "{name}: {err}");
            assert!(
                err.contains(expected),
                "{name}: expected `{expected}` in {err}"
            );
        }
    }
    let err = fails(
        tdfalcon()
            .arg("eval")
            .arg(dir.path().join("missing.falcon")),
    );
    assert!(err.contains("cannot read"), "{err}");
}

#[test]
fn saving_into_a_missing_folder_is_an_error() {
    let dir = TempDir::new().unwrap();
    let err = fails(
        tdfalcon()
            .args(["train", "--trials", "0", "--save"])
            .arg(dir.path().join("no/such/folder/a.json")),
    );
    assert!(err.contains("cannot write"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// rules

#[test]
fn rules_check_accepts_the_papers_sets() {
    for file in ["p1.rules", "p2.rules", "n.rules"] {
        let out = ok(tdfalcon()
            .args(["rules", "check"])
            .arg(rules_dir().join(file)));
        assert!(out.contains("OK"), "{out}");
    }
    let out = ok(tdfalcon()
        .args(["rules", "check", "--verbose", "--preset", "paper"])
        .arg(p1())
        .arg(rules_dir().join("n.rules")));
    assert!(out.contains("13 rules in all"), "{out}");
    // The paper's translation of `FrontSonar != 1`.
    assert!(out.contains("FrontSonar [0 1]"), "{out}");
    assert!(out.contains("action  [0 0 1 0 0]"), "{out}");
    assert!(out.contains("reward  [1 0]"), "{out}");
}

#[test]
fn rules_check_reports_every_error_and_fails() {
    let dir = TempDir::new().unwrap();
    let bad = dir.path().join("bad.rules");
    std::fs::write(
        &bad,
        "# two bad rules\n\
         R1: IF FrontSonar != 1 AND TargetBearing = Fronts THEN Move Front (REWARD = 1)\n\
         R2: IF Foo = 1 THEN Move Front\n",
    )
    .unwrap();
    for plain in [false, true] {
        let mut cmd = tdfalcon();
        cmd.args(["rules", "check"]).arg(&bad);
        if plain {
            cmd.arg("--plain");
        }
        let err = fails(&mut cmd);
        assert!(err.contains("unknown value `Fronts`"), "{err}");
        assert!(err.contains("unknown attribute `Foo`"), "{err}");
        assert!(err.contains("bad.rules:2:44"), "{err}");
        assert!(err.contains("error: 2 errors in"), "{err}");
    }
    // Training refuses the file too, with the same messages.
    let err = fails(
        tdfalcon()
            .args(["train", "--trials", "0", "--rules"])
            .arg(&bad),
    );
    assert!(err.contains("unknown value `Fronts`"), "{err}");
    let err = fails(
        tdfalcon()
            .args(["rules", "check"])
            .arg(dir.path().join("missing.rules")),
    );
    assert!(err.contains("cannot read rule file"), "{err}");
}

#[test]
fn rules_check_refuses_contradictions() {
    let dir = TempDir::new().unwrap();
    let file = dir.path().join("contra.rules");
    std::fs::write(
        &file,
        "A: IF FrontSonar = 1 THEN Move Front (REWARD = 0)\n\
         B: IF FrontSonar = 1 THEN Move Front (REWARD = 1)\n",
    )
    .unwrap();
    let err = fails(tdfalcon().args(["rules", "check"]).arg(&file));
    assert!(err.contains("contradict"), "{err}");
    let out = ok(tdfalcon()
        .args(["rules", "check", "--later-wins"])
        .arg(&file));
    assert!(out.contains("2 rules"), "{out}");
}

#[test]
fn rules_extract_of_inserted_rules_round_trips() {
    let dir = TempDir::new().unwrap();
    let agent = dir.path().join("p1n.falcon");
    ok(tdfalcon()
        .args(["train", "--trials", "0", "--rules"])
        .arg(p1())
        .arg("--rules")
        .arg(rules_dir().join("n.rules"))
        .arg("--save")
        .arg(&agent));
    let rules = dir.path().join("out.rules");
    ok(tdfalcon()
        .args(["rules", "extract", "--exact"])
        .arg(&agent)
        .arg("--out")
        .arg(&rules));
    let again = dir.path().join("again.json");
    ok(tdfalcon()
        .args(["train", "--trials", "0", "--rules"])
        .arg(&rules)
        .arg("--save")
        .arg(&again));
    let first = dir.path().join("first.json");
    ok(tdfalcon()
        .args(["train", "--trials", "0", "--rules"])
        .arg(p1())
        .arg("--rules")
        .arg(rules_dir().join("n.rules"))
        .arg("--save")
        .arg(&first));
    let (a, b) = (json_file(&first), json_file(&again));
    assert_eq!(a["agent"]["network"]["nodes"], 13);
    assert_eq!(a["agent"]["network"], b["agent"]["network"]);
}

#[test]
fn rules_refine_reports_on_a_saved_or_a_fresh_agent() {
    let dir = TempDir::new().unwrap();
    let agent = trained(&dir, "a.json", 50);
    let out = ok(tdfalcon().args(["rules", "refine"]).arg(&agent));
    assert!(
        out.contains("refinement of 8 inserted rules after 50 trials"),
        "{out}"
    );
    for label in ["P1R1", "P1R8"] {
        assert!(out.contains(label), "{out}");
    }
    let json = ok(tdfalcon().args(["rules", "refine", "--json"]).arg(&agent));
    let rows: Vec<Value> = json
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), 8);
    assert!(rows.iter().all(|r| r["verdict"].is_string()));

    let out = ok(tdfalcon()
        .args([
            "rules", "refine", "--trials", "30", "--seed", "4", "--quiet",
        ])
        .arg("--rules")
        .arg(p1()));
    assert!(out.contains("trained 30 trials"), "{out}");
    assert!(
        out.contains("refinement of 8 inserted rules after 30 trials"),
        "{out}"
    );

    // An agent without rules has nothing to report.
    let plain = dir.path().join("plain.json");
    ok(tdfalcon()
        .args(["train", "--trials", "5", "--quiet", "--save"])
        .arg(&plain));
    let err = fails(tdfalcon().args(["rules", "refine"]).arg(&plain));
    assert!(err.contains("no inserted rules"), "{err}");
    fails(tdfalcon().args(["rules", "refine"]));
}

// ---------------------------------------------------------------------------------------------
// replay

#[test]
fn replay_prints_text_frames() {
    let dir = TempDir::new().unwrap();
    let agent = trained(&dir, "a.falcon", 40);
    let out = ok(tdfalcon().arg("replay").arg(&agent).args(["--seed", "3"]));
    assert!(out.contains("step 0: vehicle at"), "{out}");
    assert!(out.contains("sonar   L "), "{out}");
    assert!(out.contains("bearing "), "{out}");
    assert!(out.contains("action  "), "{out}");
    let last = out.lines().last().unwrap();
    assert!(last.starts_with("outcome: "), "{last}");
    // Greedy and without learning: the same seed gives the same replay.
    let again = ok(tdfalcon().arg("replay").arg(&agent).args(["--seed", "3"]));
    assert_eq!(out, again);
}

#[test]
fn replay_writes_one_self_contained_html_page() {
    let dir = TempDir::new().unwrap();
    let agent = trained(&dir, "a.json", 40);
    let page = dir.path().join("replay.html");
    ok(tdfalcon()
        .arg("replay")
        .arg(&agent)
        .args(["--seed", "3", "--html"])
        .arg(&page));
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    for needle in [
        "<svg",
        "id=\"play\"",
        "id=\"back\"",
        "id=\"step\"",
        "sonar",
        "bearing",
    ] {
        assert!(html.contains(needle), "{needle}");
    }
    // Nothing is loaded from elsewhere.
    for external in ["<link", " src=", "url(", "@import", "https://"] {
        assert!(!html.contains(external), "{external}");
    }
    let start = html.find("id=\"replay-data\">").unwrap() + "id=\"replay-data\">".len();
    let end = start + html[start..].find("</script>").unwrap();
    let data: Value = serde_json::from_str(&html[start..end]).unwrap();
    let frames = data["frames"].as_array().unwrap();
    assert!(frames.len() >= 2);
    assert_eq!(frames[0]["sonar"].as_array().unwrap().len(), 5);
    assert!(frames[0]["bearing"].is_string());
    assert!(frames[0]["action"].is_string());
    let outcome = data["outcome"].as_str().unwrap();
    assert!(
        ["success", "mine", "timeout"].contains(&outcome),
        "{outcome}"
    );
    assert_eq!(frames.last().unwrap()["outcome"], outcome);
    assert_eq!(data["steps"].as_u64().unwrap() as usize, frames.len() - 1);
}

// ---------------------------------------------------------------------------------------------
// bench

#[test]
fn bench_json_lines_parse_with_the_expected_names() {
    let out = ok(tdfalcon().args([
        "bench",
        "--nodes",
        "10,100",
        "--json",
        "--min-ms",
        "1",
        "--repeats",
        "1",
    ]));
    let lines: Vec<Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect();
    let mut names: Vec<&str> = lines.iter().map(|l| l["name"].as_str().unwrap()).collect();
    names.sort();
    names.dedup();
    assert_eq!(
        names,
        [
            "env_step",
            "learn",
            "memory",
            "select",
            "select_per_action",
            "stream",
            "trial",
            "workload_step",
            "workload_trial"
        ]
    );
    for l in &lines {
        match l["name"].as_str().unwrap() {
            // The trained agent's size, not one of --nodes.
            name @ ("workload_step" | "workload_trial") => {
                let nodes = l["nodes"].as_u64().unwrap();
                assert!((10..200).contains(&nodes), "{name}: {nodes} nodes");
                assert!(l["ns_per_op"].as_f64().unwrap() > 0.0);
                if name == "workload_trial" {
                    assert!(l["steps_per_trial"].as_f64().unwrap() >= 1.0);
                }
            }
            "memory" => {
                assert!(l["ratio"].as_f64().unwrap() >= 1.0);
                assert!(l["raw_weight_bytes"].as_u64().unwrap() > 0);
            }
            "env_step" => assert!(l["ns_per_op"].as_f64().unwrap() > 0.0),
            _ => {
                let nodes = l["nodes"].as_u64().unwrap();
                assert!(nodes == 10 || nodes == 100);
                assert!(l["ns_per_op"].as_f64().unwrap() > 0.0);
                assert!(l["ns_per_node"].as_f64().unwrap() > 0.0);
            }
        }
    }
    let table = ok(tdfalcon().args([
        "bench",
        "--nodes",
        "10",
        "--min-ms",
        "1",
        "--repeats",
        "1",
        "--only",
        "select,memory",
    ]));
    assert!(table.contains("select"), "{table}");
    assert!(table.contains("ratio"), "{table}");
}

// ---------------------------------------------------------------------------------------------
// bad arguments and bad configuration

#[test]
fn bad_arguments_are_clean_errors() {
    let cases: &[&[&str]] = &[
        &["train", "--trials", "abc"],
        &["train", "--trials", "-3"],
        &["train", "--preset", "nope", "--trials", "0"],
        &["train", "--window", "0", "--trials", "0"],
        &["eval"],
        &["eval", "a.json", "--trials", "0"],
        &["bench", "--nodes", "10,x"],
        &["bench", "--only", "nothing"],
        &["bench", "--nodes", "10", "--repeats", "0"],
        &["rules"],
        &["rules", "check"],
        &["rules", "frobnicate"],
        &["replay"],
        &["frobnicate"],
        &["experiment", "--runs", "0", "--trials", "200"],
        &["experiment", "--trials", "10", "--runs", "1"],
    ];
    for args in cases {
        fails(tdfalcon().args(*args));
    }
}

#[test]
fn bad_config_files_are_clean_errors() {
    let dir = TempDir::new().unwrap();
    let cases = [
        ("unknown-top.toml", "agents = 1\n", "unknown key `agents`"),
        (
            "unknown-agent.toml",
            "[agent]\nlerning_rate = 0.5\n",
            "lerning_rate",
        ),
        (
            "bad-value.toml",
            "[agent]\nlearning_rate = 7\n",
            "learning_rate",
        ),
        (
            "bad-type.toml",
            "[minefield]\nmines = \"ten\"\n",
            "minefield",
        ),
        ("bad-preset.toml", "preset = \"fast\"\n", "unknown preset"),
        ("syntax.toml", "[agent\n", "config file"),
    ];
    for (name, text, expected) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        for sub in ["train", "experiment"] {
            let mut cmd = tdfalcon();
            cmd.args([sub, "--trials", "200", "--config"]).arg(&path);
            if sub == "experiment" {
                cmd.args(["--runs", "1", "--out"])
                    .arg(dir.path().join("out"));
            }
            let err = fails(&mut cmd);
            assert!(
                err.contains(expected),
                "{name}: expected `{expected}` in {err}"
            );
        }
    }
    let err = fails(
        tdfalcon()
            .args(["train", "--config"])
            .arg(dir.path().join("missing.toml")),
    );
    assert!(err.contains("cannot read config file"), "{err}");
}

#[test]
fn a_good_config_file_is_used() {
    let dir = TempDir::new().unwrap();
    let config = dir.path().join("small.toml");
    std::fs::write(
        &config,
        "preset = \"paper\"\n[minefield]\nwidth = 8\nheight = 8\nmines = 3\n[experiment]\ntrials = 20\nseed = 9\n",
    )
    .unwrap();
    let agent = dir.path().join("small.json");
    let out = ok(tdfalcon()
        .args(["train", "--quiet", "--config"])
        .arg(&config)
        .arg("--save")
        .arg(&agent));
    assert!(out.contains("trained 20 trials (seed 9)"), "{out}");
    let file = json_file(&agent);
    assert_eq!(file["metadata"]["preset"], "paper");
    let minefield: Value =
        serde_json::from_str(file["metadata"]["minefield"].as_str().unwrap()).unwrap();
    assert_eq!(minefield["width"], 8);
    // Replay uses the agent's own field size.
    let replay = ok(tdfalcon().arg("replay").arg(&agent));
    assert!(replay.contains("(8 x 8, 3 mines"), "{replay}");
}

#[test]
fn readable_extraction_reports_fidelity_and_simplifies() {
    let dir = TempDir::new().unwrap();
    let agent = trained(&dir, "a.json", 120);
    let out = tdfalcon()
        .args(["rules", "extract", "--states", "2000", "--prune"])
        .arg(&agent)
        .output()
        .unwrap();
    assert!(out.status.success());
    let (text, report) = (
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    );
    assert!(report.starts_with("fidelity: "), "{report}");
    assert!(report.contains(" of 2000 states"), "{report}");
    // Every rule kept decided at least once, and the decisions are ranked.
    let decided: Vec<u64> = text
        .lines()
        .filter_map(|l| l.split("# decided ").nth(1))
        .map(|d| d.split(';').next().unwrap().parse().unwrap())
        .collect();
    assert!(
        !decided.is_empty() && decided.iter().all(|&d| d > 0),
        "{text}"
    );
    assert!(decided.windows(2).all(|w| w[0] >= w[1]), "{text}");
    // No number with more than 2 decimals in the rules.
    for line in text.lines().filter(|l| l.starts_with('N')) {
        let rule = line.split("  #").next().unwrap();
        for word in rule.split(|c: char| !(c.is_ascii_digit() || c == '.')) {
            if let Some((_, d)) = word.split_once('.') {
                assert!(d.len() <= 2, "{rule}");
            }
        }
    }
    let rules = dir.path().join("r.rules");
    std::fs::write(&rules, &text).unwrap();
    let check = ok(tdfalcon()
        .args(["rules", "check", "--later-wins"])
        .arg(&rules));
    assert!(check.contains("OK"), "{check}");
    let err = fails(
        tdfalcon()
            .args(["rules", "extract", "--states", "0", "--merge"])
            .arg(&agent),
    );
    assert!(err.contains("--states"), "{err}");
    let err = fails(
        tdfalcon()
            .args(["rules", "extract", "--dont-care-tolerance", "0.6"])
            .arg(&agent),
    );
    assert!(err.contains("dont_care_tolerance"), "{err}");
}
