//! Standard output failures and size limits (regressions): human-readable output into a
//! closed pipe or a full disk panicked (exit 101), and huge `--steps`/`--threads` values
//! overflowed, ran out of memory or hung.

mod common;

use std::io::Read;
use std::process::{Command, Stdio};

use common::{example, linksmith};

/// Runs `linksmith args`, reads one byte of its stdout and closes the pipe: the reader went
/// away, as with `linksmith layers M | head -c1`.
fn with_closed_pipe(args: &[&str]) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_linksmith"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let mut byte = [0u8; 1];
    let _ = stdout.read(&mut byte);
    drop(stdout);
    child.wait_with_output().unwrap()
}

#[test]
fn a_closed_pipe_is_not_an_error() {
    for args in [
        vec!["layers", &example("fourbar.json")[..]],
        vec!["simulate", &example("jansen.json")[..], "--steps", "2000"],
        vec!["curve", "info", &example("heart.csv")[..]],
        vec!["man"],
        vec!["completions", "bash"],
    ] {
        let output = with_closed_pipe(&args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            output.status.success(),
            "{args:?}: {:?} {stderr}",
            output.status
        );
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

#[cfg(target_os = "linux")]
#[test]
fn a_full_disk_is_reported_not_a_panic() {
    let full = std::fs::File::create("/dev/full").unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_linksmith"))
        .args(["curve", "info", &example("heart.csv")])
        .stdout(full)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("cannot write to standard output"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn huge_sizes_are_refused_with_their_range() {
    let fourbar = example("fourbar.json");
    for (args, option) in [
        (
            vec!["simulate", &fourbar[..], "--steps", "18446744073709551615"],
            "--steps",
        ),
        (vec!["simulate", &fourbar[..], "--steps", "0"], "--steps"),
        (
            vec!["layers", &fourbar[..], "--steps", "1000000000"],
            "--steps",
        ),
        (
            vec!["--threads", "100000", "simulate", &fourbar[..]],
            "--threads",
        ),
    ] {
        let output = linksmith(&args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(option) && stderr.contains("1..="),
            "{args:?}: {stderr}"
        );
    }
}

#[test]
fn completions_and_the_manual_page_are_generated() {
    for (args, expected) in [
        (vec!["completions", "bash"], "_linksmith()"),
        (vec!["completions", "zsh"], "#compdef linksmith"),
        (vec!["completions", "fish"], "complete -c linksmith"),
        (vec!["man"], ".TH linksmith 1"),
    ] {
        let output = linksmith(&args);
        assert!(output.status.success(), "{args:?}");
        let text = String::from_utf8_lossy(&output.stdout);
        assert!(
            text.contains(expected),
            "{args:?}: {}",
            &text[..text.len().min(200)]
        );
        // Every subcommand is in it.
        assert!(
            text.contains("synth") && text.contains("layers"),
            "{args:?}"
        );
    }
    let bad = linksmith(&["completions", "tcsh"]);
    assert_eq!(bad.status.code(), Some(2));
}
