//! An atlas `manifest.json`: deserialised as `Manifest` directly, and read with the checks
//! of `Manifest::read` (format name, version, shard bookkeeping). An error is fine, a panic
//! is a bug.
#![no_main]
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use linksmith_atlas::Manifest;

fn scratch() -> &'static tempfile::TempDir {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| tempfile::tempdir().expect("temp dir"))
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(manifest) = serde_json::from_str::<Manifest>(text) {
        let _ = manifest.total_bytes();
        let _ = manifest.statistics.table();
        let _ = manifest.statistics.mean_ground_joints();
        let _ = manifest.statistics.generator_total().acceptance_rate();
    }
    let path = scratch().path().join("manifest.json");
    std::fs::write(&path, data).unwrap();
    if let Ok(manifest) = Manifest::read(&path) {
        let _ = manifest.total_bytes();
        let _ = manifest.statistics.table();
    }
});
