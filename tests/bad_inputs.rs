//! The bad-input corpus: every file under `tests/bad_inputs/` given to the command named in
//! `tests/bad_inputs/cases.json` must fail cleanly: a non-zero exit (1, or 2 for usage
//! errors), the specific error on stderr (file, line/column, joint, value, option, range),
//! no NaN/inf/null results on stdout, and no panic.
//!
//! Manifest entries: `{"file": "NAME", "command": ["curve", "info", "{file}"], "exit": 1,
//! "stderr_contains": ["...", ...]}`. In `command`, `{file}` is the absolute path of
//! `tests/bad_inputs/NAME`, `{tmp}` the case's scratch directory (also its working
//! directory, so nothing is written into the source tree). An entry with `"known_bug":
//! "why"` documents a case that still misbehaves; it must keep misbehaving until fixed.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const CASE_TIME_LIMIT: Duration = Duration::from_secs(60);

struct Outcome {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    timed_out: bool,
}

fn run_case(args: &[String], cwd: &Path) -> Outcome {
    let mut child = Command::new(env!("CARGO_BIN_EXE_linksmith"))
        .args(args)
        .current_dir(cwd)
        // No accidental default atlas in the user's cache, no colours in messages.
        .env("XDG_CACHE_HOME", cwd.join("cache"))
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start linksmith");
    let mut out_pipe = child.stdout.take().unwrap();
    let mut err_pipe = child.stderr.take().unwrap();
    let out_reader = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = out_pipe.read_to_end(&mut s);
        String::from_utf8_lossy(&s).into_owned()
    });
    let err_reader = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = err_pipe.read_to_end(&mut s);
        String::from_utf8_lossy(&s).into_owned()
    });
    let start = Instant::now();
    let mut timed_out = false;
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for linksmith") {
            break status;
        }
        if start.elapsed() > CASE_TIME_LIMIT {
            timed_out = true;
            let _ = child.kill();
            break child.wait().expect("wait for killed linksmith");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    Outcome {
        code: status.code(),
        stdout: out_reader.join().unwrap(),
        stderr: err_reader.join().unwrap(),
        timed_out,
    }
}

/// A result value that should never be printed: NaN, infinities, JSON null (whole words,
/// so "info" or "nullable" do not count).
fn bad_number_in(stdout: &str) -> Option<String> {
    stdout
        .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .map(|w| w.to_ascii_lowercase())
        .find(|w| matches!(w.as_str(), "nan" | "inf" | "infinity" | "null"))
}

#[test]
fn bad_inputs_fail_cleanly() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/bad_inputs");
    let manifest: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("cases.json")).expect("read cases.json"),
    )
    .expect("cases.json is JSON");
    let cases = manifest.as_array().expect("cases.json is a list");
    assert!(cases.len() >= 40, "only {} cases", cases.len());

    let mut failures = Vec::new();
    for case in cases {
        let file = case["file"].as_str().expect("case file");
        let path = dir.join(file);
        assert!(path.exists(), "{file} is listed in cases.json but missing");
        let scratch = tempfile::tempdir().expect("temp dir");
        let args: Vec<String> = case["command"]
            .as_array()
            .expect("case command")
            .iter()
            .map(|a| {
                a.as_str()
                    .expect("command words are strings")
                    .replace("{file}", &path.display().to_string())
                    .replace("{tmp}", &scratch.path().display().to_string())
            })
            .collect();
        let expected_exit = case["exit"].as_i64().unwrap_or(1) as i32;
        let fragments: Vec<String> = case["stderr_contains"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|f| {
                        f.as_str()
                            .unwrap()
                            .replace("{file}", &path.display().to_string())
                            .replace("{tmp}", &scratch.path().display().to_string())
                    })
                    .collect()
            })
            .unwrap_or_default();

        let outcome = run_case(&args, scratch.path());
        let mut problems = Vec::new();
        if outcome.timed_out {
            problems.push(format!("did not finish in {CASE_TIME_LIMIT:?}"));
        }
        match outcome.code {
            Some(0) => problems.push("exited 0".into()),
            Some(101) => problems.push("exited 101 (panic)".into()),
            Some(code) if code != expected_exit => {
                problems.push(format!("exited {code}, expected {expected_exit}"))
            }
            Some(_) => {}
            None => problems.push("killed by a signal".into()),
        }
        if outcome.stderr.contains("panicked") || outcome.stderr.contains("RUST_BACKTRACE") {
            problems.push("panic text on stderr".into());
        }
        for fragment in &fragments {
            if !outcome.stderr.contains(fragment.as_str()) {
                problems.push(format!("stderr lacks {fragment:?}"));
            }
        }
        if let Some(word) = bad_number_in(&outcome.stdout) {
            problems.push(format!("stdout has {word:?}"));
        }
        // A known bug: listed in cases.json with the reason; it must still misbehave, so the
        // entry is turned into an ordinary case once the bug is fixed.
        if let Some(bug) = case.get("known_bug").and_then(Value::as_str) {
            if problems.is_empty() {
                failures.push(format!(
                    "{file}: linksmith {} now fails cleanly: remove its \"known_bug\" ({bug})",
                    args.join(" ")
                ));
            } else {
                eprintln!("known bug, {file}: {bug}\n  {}", problems.join("\n  "));
            }
            continue;
        }
        if !problems.is_empty() {
            failures.push(format!(
                "{file}: linksmith {}\n  {}\n  --- stderr ---\n{}\n  --- stdout ---\n{}",
                args.join(" "),
                problems.join("\n  "),
                outcome.stderr.trim_end(),
                outcome
                    .stdout
                    .chars()
                    .take(2000)
                    .collect::<String>()
                    .trim_end()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} bad-input cases misbehaved:\n\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n\n")
    );
}
