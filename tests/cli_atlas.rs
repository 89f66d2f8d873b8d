//! `linksmith atlas` end to end: generate, info, sample, import-links, and bad inputs.

mod common;

use common::{linksmith, tree};

use std::path::{Path, PathBuf};
use std::process::Output;

fn ok(output: &Output) -> String {
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout.clone()).unwrap()
}

fn generate(dir: &Path, count: &str) {
    let text = ok(&linksmith(&[
        "atlas",
        "generate",
        "--count",
        count,
        "--out",
        dir.to_str().unwrap(),
        "--seed",
        "3",
        "--joints",
        "4..12",
        "--json",
    ]));
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(
        value["summary"]["count"].as_u64().unwrap().to_string(),
        count
    );
}

#[test]
fn generate_info_sample() {
    let temp = tempfile::tempdir().unwrap();
    let dir = temp.path().join("atlas");
    generate(&dir, "300");

    let info: serde_json::Value = serde_json::from_str(&ok(&linksmith(&[
        "atlas",
        "info",
        dir.to_str().unwrap(),
        "--json",
    ])))
    .unwrap();
    assert_eq!(info["count"], 300);
    assert_eq!(info["format_version"], 2);
    assert_eq!(info["layout"], "compact");
    assert_eq!(info["checksums_verified"], true);
    let counts = info["statistics"]["counts_by_joints"].as_object().unwrap();
    assert!(
        counts
            .keys()
            .all(|k| (4..=12).contains(&k.parse::<usize>().unwrap()))
    );
    assert_eq!(info["source"]["options"]["seed"], 3);

    let text = ok(&linksmith(&["atlas", "info", dir.to_str().unwrap()]));
    assert!(
        text.contains("300 mechanisms") && text.contains("acceptance"),
        "{text}"
    );

    // The full layout, generated and converted to: the same atlas.
    let full = temp.path().join("full");
    let converted = temp.path().join("converted");
    let text = ok(&linksmith(&[
        "atlas",
        "convert",
        dir.to_str().unwrap(),
        "--layout",
        "full",
        "--out",
        converted.to_str().unwrap(),
        "--json",
    ]));
    let summary: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(summary["summary"]["layout"], "full");
    assert!(summary["summary"]["bytes"].as_u64() > summary["summary"]["source_bytes"].as_u64());
    ok(&linksmith(&[
        "atlas",
        "generate",
        "--count",
        "300",
        "--out",
        full.to_str().unwrap(),
        "--seed",
        "3",
        "--joints",
        "4..12",
        "--layout",
        "full",
    ]));
    assert!(
        tree(&full) == tree(&converted),
        "the converted atlas differs"
    );
    let text = ok(&linksmith(&["atlas", "info", full.to_str().unwrap()]));
    assert!(text.contains("format version 1 (full layout)"), "{text}");
    let again = linksmith(&[
        "atlas",
        "convert",
        full.to_str().unwrap(),
        "--layout",
        "full",
        "--out",
        temp.path().join("x").to_str().unwrap(),
    ]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("already in the full layout"));
    let bad = linksmith(&[
        "atlas", "generate", "--count", "10", "--layout", "half", "--out", "x",
    ]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("full or compact"));

    let svg = temp.path().join("grid.svg");
    let text = ok(&linksmith(&[
        "atlas",
        "sample",
        dir.to_str().unwrap(),
        "--n",
        "6",
        "--svg",
        svg.to_str().unwrap(),
        "--json",
    ]));
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 6);
    for line in lines {
        // Each line is a valid mechanism in the minimal JSON form.
        linksmith_mech_check(line);
    }
    let picture = std::fs::read_to_string(&svg).unwrap();
    assert!(picture.starts_with("<svg") && picture.matches("<path").count() == 6);
}

/// Parses one mechanism JSON line through the binary's own validation (`simulate`).
fn linksmith_mech_check(line: &str) {
    let value: serde_json::Value = serde_json::from_str(line).unwrap();
    for key in ["positions", "ground", "edges", "crank", "target"] {
        assert!(value.get(key).is_some(), "{key} missing in {line}");
    }
    let file = tempfile::NamedTempFile::new().unwrap();
    std::fs::write(file.path(), line).unwrap();
    let out = ok(&linksmith(&[
        "simulate",
        file.path().to_str().unwrap(),
        "--steps",
        "2000",
        "--json",
    ]));
    let sim: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(sim["locked"], false, "{line}");
}

#[test]
fn nonexistent_atlas_is_a_clear_error() {
    let output = linksmith(&["atlas", "info", "/nonexistent/atlas-dir"]);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("/nonexistent/atlas-dir"), "{stderr}");
}

#[test]
fn corrupted_shard_is_a_clear_error() {
    let temp = tempfile::tempdir().unwrap();
    let dir = temp.path().join("atlas");
    generate(&dir, "200");
    let curves = dir.join("shards").join("00000").join("scan.npy");
    let mut bytes = std::fs::read(&curves).unwrap();
    bytes[1000] ^= 0xff;
    std::fs::write(&curves, &bytes).unwrap();
    let output = linksmith(&["atlas", "info", dir.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("scan.npy") && stderr.contains("corrupt"),
        "{stderr}"
    );

    // Truncation is caught even without checksum verification.
    std::fs::write(&curves, &bytes[..bytes.len() - 10]).unwrap();
    let output = linksmith(&["atlas", "sample", dir.to_str().unwrap(), "--n", "2"]);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("truncated"), "{stderr}");
}

#[test]
fn bad_flags_are_usage_errors() {
    let output = linksmith(&["atlas", "generate", "--count", "10", "--joints", "2..30"]);
    assert_eq!(output.status.code(), Some(2));
}

fn reference() -> Option<PathBuf> {
    let path = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/benchmarks/links-reference-32.npz"
    ));
    if path.exists() {
        return Some(path);
    }
    if std::env::var_os("CI").is_some() {
        panic!("{} is missing", path.display());
    }
    eprintln!("skipping: {} is missing", path.display());
    None
}

#[test]
fn import_links_directory() {
    let Some(npz) = reference() else { return };
    // Re-pack the reference .npz as the LINKS .npy files.
    let arrays = linksmith_mech::links::LinksArrays::read_npz(&npz).unwrap();
    let temp = tempfile::tempdir().unwrap();
    let source = temp.path().join("links");
    std::fs::create_dir(&source).unwrap();
    let shape3 = |a: &[usize]| a.to_vec();
    write_npy(
        &source.join("connectivity.npy"),
        "|u1",
        &shape3(arrays.adjacency.shape()),
        arrays.adjacency.iter().copied().collect(),
    );
    write_npy(
        &source.join("x0.npy"),
        "<f8",
        &shape3(arrays.positions.shape()),
        arrays
            .positions
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect(),
    );
    let mut types_shape = arrays.node_types.shape().to_vec();
    types_shape.push(1);
    write_npy(
        &source.join("node_types.npy"),
        "|u1",
        &types_shape,
        arrays.node_types.iter().copied().collect(),
    );
    let out = temp.path().join("imported");
    let text = ok(&linksmith(&[
        "atlas",
        "import-links",
        source.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]));
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(value["summary"]["source_rows"], 32);
    let imported = value["summary"]["imported"].as_u64().unwrap();
    assert!(imported >= 24, "{text}");
    let info: serde_json::Value = serde_json::from_str(&ok(&linksmith(&[
        "atlas",
        "info",
        out.to_str().unwrap(),
        "--json",
    ])))
    .unwrap();
    assert_eq!(info["count"].as_u64().unwrap(), imported);

    // A source without the arrays fails cleanly.
    let empty = temp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let output = linksmith(&[
        "atlas",
        "import-links",
        empty.to_str().unwrap(),
        "--out",
        temp.path().join("x").to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("connectivity.npy"));
}

/// Writes a C-order `.npy` (version 1.0) file.
fn write_npy(path: &Path, descr: &str, shape: &[usize], data: Vec<u8>) {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let mut header = format!(
        "{{'descr': '{descr}', 'fortran_order': False, 'shape': ({},), }}",
        dims.join(", ")
    );
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    bytes.extend_from_slice(&data);
    std::fs::write(path, bytes).unwrap();
}

fn spawn_generate(dir: &Path) -> std::process::Child {
    std::process::Command::new(env!("CARGO_BIN_EXE_linksmith"))
        .args([
            "atlas",
            "generate",
            "--count",
            "12000",
            "--seed",
            "7",
            "--threads",
            "1",
        ])
        .arg("--out")
        .arg(dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// Two generations racing for one directory, the first killed mid-run: the second waits
/// for the lock (saying so), resumes what the first left, and the atlas is byte-identical
/// to a solo run's. A generation killed with nobody to finish it leaves an atlas that every
/// command refuses with a message saying how to resume it, and resuming it gives the same
/// bytes.
#[test]
fn racing_and_killed_generations_leave_a_complete_identical_atlas_or_a_clear_message() {
    let temp = tempfile::tempdir().unwrap();
    let solo = temp.path().join("solo");
    let status = spawn_generate(&solo).wait_with_output().unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let expected = tree(&solo);

    let raced = temp.path().join("raced");
    let mut first = spawn_generate(&raced);
    // The first holds the lock once its directory appears.
    let started = std::time::Instant::now();
    while !raced.join(linksmith_atlas::STATE_FILE).exists() {
        assert!(
            started.elapsed().as_secs() < 30,
            "the first generation never started"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let second = spawn_generate(&raced);
    std::thread::sleep(std::time::Duration::from_millis(800));
    first.kill().unwrap();
    first.wait().unwrap();
    let second = second.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(
        stderr.contains("another process is writing the atlas"),
        "{stderr}"
    );
    // It resumed the killed run's work, or (on a machine fast enough for the first to finish
    // before it was killed) found the complete atlas.
    assert!(
        second.status.success() || stderr.contains("already holds a complete atlas"),
        "{stderr}"
    );
    assert!(
        tree(&raced) == expected,
        "the raced atlas differs from the solo one"
    );

    let killed = temp.path().join("killed");
    let mut alone = spawn_generate(&killed);
    std::thread::sleep(std::time::Duration::from_millis(1000));
    alone.kill().unwrap();
    alone.wait().unwrap();
    assert!(
        !killed.join("manifest.json").exists(),
        "12000 mechanisms in 1 s on one thread?"
    );
    for args in [
        vec!["atlas", "info", killed.to_str().unwrap()],
        vec![
            "synth",
            "--target",
            "examples/heart.csv",
            "--atlas",
            killed.to_str().unwrap(),
        ],
    ] {
        let output = linksmith(&args);
        assert_eq!(output.status.code(), Some(1), "{args:?}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            stderr.contains("the atlas generation was interrupted")
                && stderr.contains("run the same `linksmith atlas generate` command again"),
            "{args:?}: {stderr}"
        );
    }
    let resumed = spawn_generate(&killed).wait_with_output().unwrap();
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert!(
        tree(&killed) == expected,
        "the resumed atlas differs from the solo one"
    );
}

#[test]
fn sharded_generation_merges_to_the_single_process_atlas() {
    let root = tempfile::tempdir().unwrap();
    let single = root.path().join("single");
    generate(&single, "3000");
    let mut parts = Vec::new();
    for shard in ["1/3", "2/3", "3/3"] {
        let part = root.path().join(format!("part-{}", &shard[..1]));
        let text = ok(&linksmith(&[
            "atlas",
            "generate",
            "--count",
            "3000",
            "--out",
            part.to_str().unwrap(),
            "--seed",
            "3",
            "--joints",
            "4..12",
            "--shard",
            shard,
            "--json",
        ]));
        let value: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(value["part"]["already_complete"], false, "{text}");
        parts.push(part.to_str().unwrap().to_string());
    }
    let merged = root.path().join("merged");
    let mut args = vec!["atlas", "merge"];
    args.extend(parts.iter().rev().map(String::as_str));
    args.extend(["--out", merged.to_str().unwrap(), "--json"]);
    let value: serde_json::Value = serde_json::from_str(&ok(&linksmith(&args))).unwrap();
    assert_eq!(value["summary"]["count"], 3000);
    assert!(tree(&single) == tree(&merged), "the merged atlas differs");

    // Bad shards and bad part sets are usage or input errors naming the problem.
    for (args, expect) in [
        (vec!["--shard", "0/3"], "must be I/N"),
        (vec!["--shard", "4/3"], "must be I/N"),
        (vec!["--chunks", "4"], "--shard"),
    ] {
        let out = root.path().join("bad");
        let mut all = vec!["atlas", "generate", "--count", "3000", "--out"];
        all.push(out.to_str().unwrap());
        all.extend(args);
        let output = linksmith(&all);
        assert_eq!(output.status.code(), Some(2));
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains(expect), "{stderr}");
    }
    let output = linksmith(&[
        "atlas",
        "merge",
        &parts[0],
        &parts[0],
        "--out",
        root.path().join("twice").to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("overlap") && stderr.contains("part-1"),
        "{stderr}"
    );
}
