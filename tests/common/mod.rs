//! Helpers shared by the CLI integration tests (each test file includes this module; not
//! every file uses every helper).
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// Runs the built `linksmith` binary with `args`.
pub fn linksmith(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_linksmith"))
        .args(args)
        .output()
        .expect("the linksmith binary runs")
}

/// Path of a bundled example mechanism or curve.
pub fn example(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(name)
        .display()
        .to_string()
}
