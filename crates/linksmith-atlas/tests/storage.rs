//! Storage: numpy-readable shards, and clear errors for truncated, corrupted, wrongly
//! versioned or missing atlases.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use linksmith_atlas::{Atlas, Error, GenerateOptions, OpenOptions, generate};
use ndarray_npy::ReadNpyExt;

fn small_atlas() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let options = GenerateOptions {
        count: 600,
        seed: 5,
        joints: 4..=12,
        ..GenerateOptions::default()
    };
    generate(dir.path(), &options, &|_| {}, &AtomicBool::new(false)).unwrap();
    dir
}

fn shard_file(dir: &Path, name: &str) -> PathBuf {
    dir.join("shards").join("00000").join(name)
}

#[test]
fn shards_are_plain_npy_files() {
    let dir = small_atlas();
    let atlas = Atlas::open(dir.path()).unwrap();
    let file = std::fs::File::open(shard_file(dir.path(), "curves.npy")).unwrap();
    let curves = ndarray::Array3::<f32>::read_npy(file).unwrap();
    assert_eq!(curves.shape(), &[600, 200, 2]);
    for i in [0, 17, 599] {
        let c = atlas.curve(i);
        assert_eq!(c[3][0], curves[[i, 3, 0]]);
        assert_eq!(c[199][1], curves[[i, 199, 1]]);
    }
    let file = std::fs::File::open(shard_file(dir.path(), "joints.npy")).unwrap();
    let joints = ndarray::Array1::<u8>::read_npy(file).unwrap();
    assert_eq!(usize::from(joints[42]), atlas.joint_count(42));
    let file = std::fs::File::open(shard_file(dir.path(), "ids.npy")).unwrap();
    let ids = ndarray::Array1::<u64>::read_npy(file).unwrap();
    assert_eq!(ids[42], 42);
    assert_eq!(atlas.id(42), 42);
}

#[test]
fn a_truncated_shard_is_detected_on_open() {
    let dir = small_atlas();
    let path = shard_file(dir.path(), "curves.npy");
    let len = std::fs::metadata(&path).unwrap().len();
    let file = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
    file.set_len(len - 1000).unwrap();
    let error = Atlas::open(dir.path()).unwrap_err();
    assert!(matches!(error, Error::ShardSize { .. }), "{error}");
    let text = error.to_string();
    assert!(
        text.contains("curves.npy") && text.contains("truncated"),
        "{text}"
    );
}

#[test]
fn a_corrupted_shard_fails_its_checksum() {
    let dir = small_atlas();
    let path = shard_file(dir.path(), "positions.npy");
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[5000] ^= 0x40;
    std::fs::write(&path, &bytes).unwrap();
    // Sizes and headers are fine, so a plain open succeeds; verification does not.
    let atlas = Atlas::open(dir.path()).unwrap();
    let error = atlas.verify().unwrap_err();
    assert!(matches!(error, Error::Checksum { .. }), "{error}");
    assert!(error.to_string().contains("positions.npy"), "{error}");
    drop(atlas);
    let error = Atlas::open_with(
        dir.path(),
        OpenOptions {
            verify_checksums: true,
        },
    )
    .unwrap_err();
    assert!(error.to_string().contains("corrupt"), "{error}");
}

#[test]
fn a_corrupted_header_is_detected_on_open() {
    let dir = small_atlas();
    let path = shard_file(dir.path(), "frames.npy");
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[20] = b'X';
    std::fs::write(&path, &bytes).unwrap();
    let error = Atlas::open(dir.path()).unwrap_err();
    assert!(matches!(error, Error::ShardHeader { .. }), "{error}");
    assert!(error.to_string().contains("frames.npy"));
}

#[test]
fn a_missing_shard_file_is_named() {
    let dir = small_atlas();
    std::fs::remove_file(shard_file(dir.path(), "ground.npy")).unwrap();
    let error = Atlas::open(dir.path()).unwrap_err();
    assert!(matches!(error, Error::MissingShardFile { .. }), "{error}");
    assert!(error.to_string().contains("ground.npy"));
}

#[test]
fn another_format_version_is_refused() {
    let dir = small_atlas();
    let path = dir.path().join("manifest.json");
    let mut manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    manifest["format_version"] = serde_json::json!(99);
    std::fs::write(&path, manifest.to_string()).unwrap();
    let error = Atlas::open(dir.path()).unwrap_err();
    assert!(matches!(error, Error::Version { found: 99, .. }), "{error}");
    assert!(error.to_string().contains("version 99"), "{error}");
}

#[test]
fn not_an_atlas() {
    let dir = tempfile::tempdir().unwrap();
    let error = Atlas::open(dir.path()).unwrap_err();
    assert!(matches!(error, Error::NotAnAtlas { .. }), "{error}");
    let error = Atlas::open(&dir.path().join("nope")).unwrap_err();
    assert!(error.to_string().contains("nope"), "{error}");
}
