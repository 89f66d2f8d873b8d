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

/// Every file under `dir` (relative path to bytes): two directories are the same bytes when
/// their trees are equal.
pub fn tree(dir: &Path) -> std::collections::BTreeMap<std::path::PathBuf, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(at) = stack.pop() {
        for entry in std::fs::read_dir(&at).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let bytes = std::fs::read(&path).unwrap();
                out.insert(path.strip_prefix(dir).unwrap().to_path_buf(), bytes);
            }
        }
    }
    out
}
