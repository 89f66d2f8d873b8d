//! Storage: numpy-readable shards, and clear errors for truncated, corrupted, wrongly
//! versioned or missing atlases.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

mod common;

use linksmith_atlas::{
    Atlas, Error, GenerateOptions, Layout, OpenOptions, ScanCurve, convert_layout, generate,
};
use ndarray_npy::ReadNpyExt;

fn atlas_of(layout: Layout) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let options = GenerateOptions {
        count: 600,
        seed: 5,
        joints: 4..=12,
        layout,
        ..GenerateOptions::default()
    };
    generate(dir.path(), &options, &|_| {}, &AtomicBool::new(false)).unwrap();
    dir
}

/// A full-layout atlas (the one with `curves.npy`).
fn small_atlas() -> tempfile::TempDir {
    atlas_of(Layout::Full)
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
fn a_compact_atlas_is_the_full_one_with_curves_recomputed() {
    let (full_dir, compact_dir) = (atlas_of(Layout::Full), atlas_of(Layout::Compact));
    let (full, compact) = (
        Atlas::open(full_dir.path()).unwrap(),
        Atlas::open(compact_dir.path()).unwrap(),
    );
    assert_eq!(
        (full.layout(), compact.layout()),
        (Layout::Full, Layout::Compact)
    );
    assert_eq!(compact.manifest().format_version, 2);
    assert_eq!(full.manifest().format_version, 1);
    assert_eq!(compact.len(), full.len());
    // The shared files are the same bytes: the layout never changes the mechanisms.
    for name in [
        "ids.npy",
        "joints.npy",
        "ground.npy",
        "adjacency.npy",
        "positions.npy",
        "frames.npy",
    ] {
        assert_eq!(
            std::fs::read(shard_file(full_dir.path(), name)).unwrap(),
            std::fs::read(shard_file(compact_dir.path(), name)).unwrap(),
            "{name}"
        );
    }
    assert!(!shard_file(compact_dir.path(), "curves.npy").exists());
    let bytes = |a: &Atlas| a.manifest().total_bytes() as f64 / a.len() as f64;
    assert!(
        bytes(&compact) < 600.0 && bytes(&full) > 1800.0,
        "{} {}",
        bytes(&compact),
        bytes(&full)
    );
    let mut buffer = [[0.0f32; 2]; 50];
    for i in 0..full.len() {
        // Recomputed curves are the stored ones bit for bit.
        let (a, b) = (full.curve(i), compact.curve(i));
        assert!(
            a.iter()
                .zip(b.iter())
                .all(|(p, q)| p[0].to_bits() == q[0].to_bits() && p[1].to_bits() == q[1].to_bits()),
            "curve {i}"
        );
        // The scan curve is every 4th point, to half precision (unit-RMS curves: < 3e-3).
        let ScanCurve::Half(half) = compact.scan_curve(i) else {
            panic!("a compact atlas scans half-precision curves");
        };
        assert_eq!(half.len(), 50);
        let scan = compact.scan_curve(i).points(&mut buffer);
        for (k, p) in scan.iter().enumerate() {
            let q = a[4 * k];
            assert!((p[0] - q[0]).abs() <= 2e-3 * q[0].abs().max(1.0), "{i} {k}");
            assert!((p[1] - q[1]).abs() <= 2e-3 * q[1].abs().max(1.0), "{i} {k}");
        }
        assert!(matches!(full.scan_curve(i), ScanCurve::Full(c) if c.len() == 200));
    }
    // Whole shards, as the Python package reads them.
    assert_eq!(
        full.shard_curves(0).unwrap(),
        compact.shard_curves(0).unwrap()
    );
    // The scan file is a numpy half-precision array.
    let scan = std::fs::read(shard_file(compact_dir.path(), "scan.npy")).unwrap();
    let header = String::from_utf8_lossy(&scan[..128]).into_owned();
    assert!(
        header.contains("'<f2'") && header.contains("(600, 50, 2)"),
        "{header}"
    );
}

#[test]
fn converting_a_layout_gives_the_atlas_generated_in_it() {
    let (full_dir, compact_dir) = (atlas_of(Layout::Full), atlas_of(Layout::Compact));
    let work = tempfile::tempdir().unwrap();
    let no = AtomicBool::new(false);
    for (from, to, layout) in [
        (&full_dir, &compact_dir, Layout::Compact),
        (&compact_dir, &full_dir, Layout::Full),
    ] {
        let out = work.path().join(layout.name());
        let source = Atlas::open(from.path()).unwrap();
        let shards = std::sync::atomic::AtomicUsize::new(0);
        let summary = convert_layout(
            &source,
            &out,
            layout,
            &|done, total| {
                assert!(done <= total);
                shards.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            },
            &no,
        )
        .unwrap();
        assert_eq!((summary.count, summary.layout), (600, layout));
        assert_eq!(shards.into_inner(), summary.shards);
        assert_eq!(
            common::snapshot(&out),
            common::snapshot(to.path()),
            "{layout}"
        );
        // Not into a directory that holds something, nor into the layout it has.
        let again = convert_layout(&source, &out, layout, &|_, _| {}, &no).unwrap_err();
        assert!(matches!(again, Error::OutputExists { .. }), "{again}");
        let same = convert_layout(
            &source,
            &work.path().join("x"),
            source.layout(),
            &|_, _| {},
            &no,
        )
        .unwrap_err();
        assert!(same.to_string().contains("already"), "{same}");
    }
}

#[test]
fn an_altered_compact_row_is_an_error_naming_it() {
    let dir = atlas_of(Layout::Compact);
    let path = shard_file(dir.path(), "positions.npy");
    let mut bytes = std::fs::read(&path).unwrap();
    // Mechanism 3's last joint becomes NaN (positions rows are 20 x 2 f32 after the
    // 128-byte header).
    let atlas = Atlas::open(dir.path()).unwrap();
    let joint = atlas.joint_count(3) - 1;
    drop(atlas);
    let at = 128 + 3 * 160 + joint * 8;
    bytes[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let atlas = Atlas::open(dir.path()).unwrap();
    let error = atlas.try_curve(3).unwrap_err();
    assert!(
        matches!(error, Error::InvalidMechanism { index: 3, .. }),
        "{error}"
    );
    assert!(atlas.try_curve(2).is_ok());
    assert!(atlas.shard_curves(0).is_err());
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
    // A version whose layout contradicts the manifest's.
    manifest["format_version"] = serde_json::json!(2);
    std::fs::write(&path, manifest.to_string()).unwrap();
    let error = Atlas::open(dir.path()).unwrap_err();
    assert!(error.to_string().contains("layout full"), "{error}");
}

#[test]
fn not_an_atlas() {
    let dir = tempfile::tempdir().unwrap();
    let error = Atlas::open(dir.path()).unwrap_err();
    assert!(matches!(error, Error::NotAnAtlas { .. }), "{error}");
    let error = Atlas::open(&dir.path().join("nope")).unwrap_err();
    assert!(error.to_string().contains("nope"), "{error}");
}
