//! The `tdfalcon` command on hostile input (issue 14): each test is the reproducer of a
//! defect seen before its fix (a panic with exit status 101, an abort with 134, unbounded
//! memory or time, a save that clobbers, input accepted that should be refused). Every
//! failure must be `error: ...` with status 1.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use assert_cmd::Command;
use tempfile::TempDir;

fn tdfalcon() -> Command {
    let mut cmd = Command::cargo_bin("tdfalcon").expect("the tdfalcon binary is built");
    cmd.env("NO_COLOR", "1");
    // Nothing here may run long: a hang is a failure, not a stuck test run.
    cmd.timeout(Duration::from_secs(120));
    cmd
}

fn p1() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../rules/p1.rules")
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
    String::from_utf8(out.stdout).expect("UTF-8 output")
}

/// Run and expect a clean failure (status 1, `error:`); the standard error.
fn fails(cmd: &mut Command) -> String {
    let out = cmd.output().expect("tdfalcon runs");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(1),
        "{cmd:?}: expected a clean error (status 1)\nstderr:\n{}",
        stderr.chars().take(2000).collect::<String>()
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(stderr.contains("error"), "no error message: {stderr}");
    stderr
}

/// An agent file with no nodes (JSON), as text.
fn empty_agent(dir: &TempDir) -> String {
    let path = dir.path().join("empty.json");
    ok(tdfalcon()
        .args(["train", "--trials", "0", "--quiet", "--save"])
        .arg(&path));
    std::fs::read_to_string(path).unwrap()
}

fn write(dir: &TempDir, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// Defect 1: channel widths of 2^63 and two nodes made `nodes × width` wrap to 0 = the
/// weights given, and the loader panicked slicing them (`tdfalcon eval` exited 101).
#[test]
fn a_crafted_agent_file_is_an_error_not_a_panic() {
    let dir = TempDir::new().unwrap();
    let text = empty_agent(&dir);
    let crafted = text
        .replace("\"width\": 18,", "\"width\": 9223372036854775808,")
        .replace("\"width\": 5,", "\"width\": 9223372036854775808,")
        .replace("\"width\": 2,", "\"width\": 9223372036854775808,")
        .replace("\"nodes\": 0,", "\"nodes\": 2,");
    assert_ne!(crafted, text);
    let path = write(&dir, "crafted.json", crafted);
    for args in [&["eval"][..], &["rules", "extract"], &["replay"]] {
        let err = fails(tdfalcon().args(args).arg(&path));
        assert!(
            err.contains("width 9223372036854775808 is over the limit"),
            "{err}"
        );
    }
}

/// Defect 2: miette's renderer panicked on an error at column ≥ 65 534 (a long run of
/// spaces, or a long label, before a bad value); `--plain` did not.
#[test]
fn an_error_far_along_a_line_renders_with_either_renderer() {
    let dir = TempDir::new().unwrap();
    let spaces = write(
        &dir,
        "spaces.rules",
        format!("{}IF FrontSonar = 7 THEN Move Left\n", " ".repeat(65_600)),
    );
    let label = write(
        &dir,
        "label.rules",
        format!("{}: IF FrontSonar = 7 THEN Move Left\n", "L".repeat(70_000)),
    );
    for path in [&spaces, &label] {
        for plain in [false, true] {
            let mut cmd = tdfalcon();
            cmd.args(["rules", "check"]).arg(path);
            if plain {
                cmd.arg("--plain");
            }
            let err = fails(&mut cmd);
            assert!(err.contains("value 7 for attribute `FrontSonar`"), "{err}");
            // A window of the line, not the line.
            assert!(err.len() < 4000, "{} bytes of messages", err.len());
        }
    }
}

/// Defect 3: `rules refine` panicked on a label of 65 536 characters, which `rules check`
/// accepts.
#[test]
fn rules_refine_takes_a_label_of_any_length() {
    let dir = TempDir::new().unwrap();
    let label = format!("L{}", "x".repeat(65_600));
    let path = write(
        &dir,
        "long.rules",
        format!("{label}: IF FrontSonar = 1 THEN Move Front (REWARD = 0)\n"),
    );
    ok(tdfalcon().args(["rules", "check"]).arg(&path));
    let out = ok(tdfalcon()
        .args(["rules", "refine", "--trials", "1", "--quiet", "--rules"])
        .arg(&path));
    assert!(out.contains(&label), "the label is in the table");
}

/// Defect 4: `--trials 10^12` aborted on a 200 GB allocation (status 134), `--runs 10^9`
/// grew to gigabytes, `--threads 100000` hung. Each is refused up front, naming the limit and
/// its flag, and the flag raises it.
#[test]
fn huge_sizes_are_refused_up_front_naming_the_flag() {
    let dir = TempDir::new().unwrap();
    let out = dir.path().join("out");
    let cases: [(&[&str], &str); 4] = [
        (&["--trials", "1000000000000"], "--max-trials"),
        (&["--runs", "1000000000"], "--max-runs"),
        (&["--threads", "100000"], "--max-threads"),
        (&["--threads", "2", "--max-threads", "1"], "--max-threads"),
    ];
    for (args, flag) in cases {
        let start = Instant::now();
        let err = fails(
            tdfalcon()
                .args(["experiment", "--quiet", "--out"])
                .arg(&out)
                .args(args),
        );
        assert!(
            err.contains("over the limit") && err.contains(flag),
            "{err}"
        );
        assert!(start.elapsed() < Duration::from_secs(30));
    }
    let p1 = p1().display().to_string();
    for sub in [
        &["train"][..],
        &["eval", "x.falcon"],
        &["rules", "refine", "--rules", &p1],
    ] {
        let err = fails(tdfalcon().args(sub).args(["--trials", "1000000000000"]));
        assert!(err.contains("--max-trials"), "{sub:?}: {err}");
    }
    // Raised, a size over the default is accepted (here: checked, then refused for another
    // reason, a missing agent file).
    let err = fails(tdfalcon().args([
        "eval",
        "missing.falcon",
        "--trials",
        "20000000",
        "--max-trials",
        "30000000",
    ]));
    assert!(!err.contains("--max-trials"), "{err}");
}

/// Defect 5: one rule with 20 000 `AND FrontSonar = 1` conditions (380 KB) needed gigabytes,
/// because each of its 20 000 errors copied the line; `train --rules` too.
#[test]
fn a_line_with_thousands_of_errors_stays_small() {
    let dir = TempDir::new().unwrap();
    let path = write(
        &dir,
        "many.rules",
        format!(
            "IF FrontSonar = 1{} THEN Move Left\n",
            " AND FrontSonar = 1".repeat(20_000)
        ),
    );
    let err = fails(tdfalcon().args(["rules", "check", "--plain"]).arg(&path));
    assert!(err.contains("20000 errors"), "{}", &err[err.len() - 200..]);
    // About 400 bytes per error: windows, not 380 KB lines.
    assert!(err.len() < 20_000 * 600, "{} bytes", err.len());
    let err = fails(
        tdfalcon()
            .args(["train", "--trials", "1", "--rules"])
            .arg(&path),
    );
    assert!(err.len() < 20_000 * 600, "{} bytes", err.len());
}

/// Defect 6: the default renderer cost O(errors × file size): 16 000 bad lines took 57 s.
#[test]
fn many_bad_lines_render_in_linear_time() {
    let dir = TempDir::new().unwrap();
    let text = "IF FrontSonar = 7 THEN Move Left (REWARD = 0.5) # a bad value, one per line\n"
        .repeat(16_000);
    let path = write(&dir, "bad.rules", text);
    let start = Instant::now();
    let err = fails(tdfalcon().args(["rules", "check"]).arg(&path));
    let elapsed = start.elapsed();
    assert!(err.contains("16000 errors"));
    assert!(
        err.contains("bad.rules:16000:"),
        "the last line is reported with its number"
    );
    // Generous for a debug build on a loaded machine; the quadratic renderer took 57 s in
    // release.
    assert!(elapsed < Duration::from_secs(30), "{elapsed:?}");
}

#[test]
fn rule_files_over_the_limits_are_refused_naming_the_flag() {
    let dir = TempDir::new().unwrap();
    let long = write(
        &dir,
        "long.rules",
        format!("IF FrontSonar = 1 THEN Move Left # {}\n", "x".repeat(2000)),
    );
    let err = fails(
        tdfalcon()
            .args(["rules", "check", "--max-rule-line", "1000"])
            .arg(&long),
    );
    assert!(
        err.contains("over the limit of 1000 bytes") && err.contains("--max-rule-line"),
        "{err}"
    );
    ok(tdfalcon().args(["rules", "check"]).arg(&long));
    let err = fails(
        tdfalcon()
            .args(["rules", "check", "--max-rules", "3"])
            .arg(p1()),
    );
    assert!(
        err.contains("more than 3 rules") && err.contains("--max-rules"),
        "{err}"
    );
    let err = fails(
        tdfalcon()
            .args(["train", "--trials", "0", "--max-rules", "3", "--rules"])
            .arg(p1()),
    );
    assert!(err.contains("--max-rules"), "{err}");
}

/// Defect 8: the save target was checked only after all the training had run; a symlink
/// was replaced by a file.
#[cfg(unix)]
#[test]
fn a_bad_save_target_fails_before_training() {
    let dir = TempDir::new().unwrap();
    let real = write(&dir, "real.json", "keep me");
    let link = dir.path().join("link.json");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    for target in [link.clone(), dir.path().join("missing/a.json")] {
        let start = Instant::now();
        // Ten million trials would take hours: the check comes first.
        let err = fails(
            tdfalcon()
                .args(["train", "--trials", "10000000", "--quiet", "--save"])
                .arg(&target),
        );
        assert!(err.contains("cannot write"), "{err}");
        assert!(start.elapsed() < Duration::from_secs(30));
    }
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(std::fs::read_to_string(&real).unwrap(), "keep me");
    let err = fails(tdfalcon().args(["train", "--trials", "0", "--quiet", "--save", "/dev/null"]));
    assert!(err.contains("not a regular file"), "{err}");
}

/// Defect 8: a save turned mode 600 into 644.
#[cfg(unix)]
#[test]
fn a_save_keeps_the_mode_of_the_file_it_replaces() {
    use std::os::unix::fs::PermissionsExt;
    let dir = TempDir::new().unwrap();
    let path = dir.path().join("agent.falcon");
    ok(tdfalcon()
        .args(["train", "--trials", "0", "--quiet", "--save"])
        .arg(&path));
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
    ok(tdfalcon()
        .args(["train", "--trials", "2", "--quiet", "--save"])
        .arg(&path));
    let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
}

/// Defect 9: `performance.coverage` = 2, NaN or −1 failed only at trial 1, naming no file
/// or key.
#[test]
fn performance_coverage_out_of_range_is_refused_at_load() {
    let dir = TempDir::new().unwrap();
    for value in ["2.0", "nan", "-1.0"] {
        let config = write(
            &dir,
            "c.toml",
            format!("[agent]\nperformance_coverage = {value}\n"),
        );
        let err = fails(
            tdfalcon()
                .args(["train", "--trials", "1", "--config"])
                .arg(&config),
        );
        assert!(
            err.contains("c.toml") && err.contains("performance.coverage"),
            "{value}: {err}"
        );
        assert!(!err.contains("trial 1"), "{err}");
    }
    let text = empty_agent(&dir);
    assert!(text.contains("\"coverage\": 0.9"), "{text}");
    let text = text.replace("\"coverage\": 0.9", "\"coverage\": 2.0");
    let agent = write(&dir, "cov.json", text);
    let err = fails(tdfalcon().args(["eval", "--trials", "1"]).arg(&agent));
    assert!(
        err.contains("cov.json") && err.contains("performance.coverage = 2"),
        "{err}"
    );
}

/// Defect 9: bad `insert_options` metadata was found only when rules were next inserted;
/// unknown fields inside `agent` were ignored; an RNG state of 0 was accepted.
#[test]
fn inconsistent_agent_files_are_refused_at_load() {
    let dir = TempDir::new().unwrap();
    let text = empty_agent(&dir);
    let cases = [
        (
            text.replace(
                "\\\"not_equal_margin\\\":0.5",
                "\\\"not_equal_margin\\\":5.0",
            ),
            "not_equal_margin = 5",
        ),
        (
            text.replace("\"epsilon\":", "\"epsilonn\": 0.5,\n    \"epsilon\":"),
            "unknown field `epsilonn`",
        ),
        (
            {
                let at = text.find("\"rng\"").unwrap();
                let s = at + text[at..].find("\"state\": ").unwrap() + "\"state\": ".len();
                let e = s + text[s..].find(|c: char| !c.is_ascii_digit()).unwrap();
                format!("{}0{}", &text[..s], &text[e..])
            },
            "random generator state 0",
        ),
    ];
    for (crafted, expected) in cases {
        assert_ne!(crafted, text, "{expected}");
        let path = write(&dir, "bad.json", crafted);
        let err = fails(tdfalcon().args(["eval", "--trials", "1"]).arg(&path));
        assert!(err.contains(expected), "{expected}: {err}");
    }
}

/// Defect 9: `--schemes AV,av,AV` ran AV three times.
#[test]
fn a_scheme_given_twice_is_refused() {
    let dir = TempDir::new().unwrap();
    let err = fails(
        tdfalcon()
            .args(["experiment", "--schemes", "AV,av,AV", "--out"])
            .arg(dir.path().join("out")),
    );
    assert!(err.contains("scheme AV is given twice"), "{err}");
}

/// Defect 9: an existing `--out` folder was overwritten without a word. Now a non-empty one
/// is refused unless `--force`.
#[test]
fn an_existing_output_folder_needs_force() {
    let dir = TempDir::new().unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let run = |force: bool| {
        let mut cmd = tdfalcon();
        cmd.args([
            "experiment",
            "--schemes",
            "AV",
            "--runs",
            "1",
            "--trials",
            "200",
        ])
        .args(["--quiet", "--out"])
        .arg(&out);
        if force {
            cmd.arg("--force");
        }
        cmd
    };
    let err = fails(&mut run(false));
    assert!(err.contains("--force"), "{err}");
    assert!(!out.join("curves.csv").exists());
    ok(&mut run(true));
    assert!(out.join("curves.csv").is_file());
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    // An empty folder is fine without --force.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    ok(tdfalcon()
        .args([
            "experiment",
            "--schemes",
            "AV",
            "--runs",
            "1",
            "--trials",
            "200",
        ])
        .args(["--quiet", "--out"])
        .arg(&empty));
}

/// Defect 9: a rule file that is not UTF-8 got "stream did not contain valid UTF-8", with no
/// position.
#[test]
fn a_rule_file_that_is_not_utf8_gets_its_position() {
    let dir = TempDir::new().unwrap();
    let path = write(
        &dir,
        "latin1.rules",
        b"NR1: IF LeftSonar = 1 THEN Move Left (REWARD = 0)\nIF Fr\xe9ontSonar = 1 THEN Move Left\n",
    );
    for args in [&["rules", "check", "--plain"][..], &["rules", "check"]] {
        let err = fails(tdfalcon().args(args).arg(&path));
        assert!(err.contains("byte 0xe9 at byte offset 55"), "{err}");
        assert!(err.contains("latin1.rules:2:6"), "{err}");
    }
    let err = fails(
        tdfalcon()
            .args(["train", "--trials", "0", "--rules"])
            .arg(&path),
    );
    assert!(err.contains("latin1.rules:2:6"), "{err}");
}

/// Defect 9: reading `/dev/zero` as an agent ate memory until something stopped it.
#[cfg(unix)]
#[test]
fn an_endless_agent_file_is_stopped_by_the_size_limit() {
    let err = fails(tdfalcon().args(["eval", "/dev/zero", "--max-agent-bytes", "1000000"]));
    assert!(
        err.contains("larger than the limit of 1000000 bytes") && err.contains("--max-agent-bytes"),
        "{err}"
    );
    let dir = TempDir::new().unwrap();
    let text = empty_agent(&dir);
    let path = write(&dir, "a.json", &text);
    let err = fails(
        tdfalcon()
            .args(["eval", "--max-agent-bytes", "100"])
            .arg(&path),
    );
    assert!(err.contains("--max-agent-bytes"), "{err}");
    ok(tdfalcon().args(["eval", "--trials", "1"]).arg(&path));
}

/// A closed standard error (`2>&1 | head`) made `eprint!` panic.
#[cfg(unix)]
#[test]
fn a_closed_standard_error_is_not_a_panic() {
    let dir = TempDir::new().unwrap();
    let path = write(
        &dir,
        "bad.rules",
        "IF FrontSonar = 7 THEN Move Left\n".repeat(2000),
    );
    let bin = assert_cmd::cargo::cargo_bin("tdfalcon");
    let mut child = std::process::Command::new(&bin)
        .args(["rules", "check"])
        .arg(&path)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Close the reading end before the report is written: writes fail with EPIPE.
    drop(child.stderr.take());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(1), "{status}");
}

/// A rule or configuration file was read whole, whatever its size: a file of comments, or a
/// device that never ends, exhausted memory. Both are read no further than `--max-text-file`.
#[test]
fn text_files_over_the_size_limit_are_refused_naming_the_flag() {
    let dir = TempDir::new().unwrap();
    let commented = write(
        &dir,
        "commented.rules",
        format!(
            "{}IF FrontSonar = 1 THEN Move Left\n",
            "# a comment\n".repeat(1000)
        ),
    );
    let err = fails(
        tdfalcon()
            .args(["rules", "check", "--max-text-file", "5000"])
            .arg(&commented),
    );
    assert!(
        err.contains("rule file") && err.contains("larger than the limit of 5000 bytes"),
        "{err}"
    );
    assert!(err.contains("--max-text-file"), "{err}");
    ok(tdfalcon().args(["rules", "check"]).arg(&commented));
    if Path::new("/dev/zero").exists() {
        let err = fails(
            tdfalcon()
                .args([
                    "experiment",
                    "--config",
                    "/dev/zero",
                    "--max-text-file",
                    "1000000",
                    "--out",
                ])
                .arg(dir.path().join("out")),
        );
        assert!(
            err.contains("config file /dev/zero is larger than the limit of 1000000 bytes"),
            "{err}"
        );
    }
}
