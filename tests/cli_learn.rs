//! `train`, `index` and `synth --retriever learned` end to end on a small generated atlas.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

use common::{example, linksmith};
use serde_json::Value;

fn ok(output: Output, what: &str) -> Output {
    assert!(
        output.status.success(),
        "{what} failed ({}): {}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

const TINY: &[&str] = &[
    "--epochs",
    "2",
    "--batch",
    "32",
    "--hidden",
    "16",
    "--layers",
    "2",
    "--heads",
    "2",
    "--curve-width",
    "16",
    "--embedding",
    "16",
    "--validation-rows",
    "64",
];

#[test]
fn train_index_and_synthesise_with_the_learned_retriever() {
    let dir = tempfile::tempdir().unwrap();
    let atlas: PathBuf = dir.path().join("atlas");
    ok(
        linksmith(&[
            "atlas",
            "generate",
            "--count",
            "600",
            "--joints",
            "5..9",
            "--out",
            path(&atlas),
        ]),
        "atlas generation",
    );
    let model = dir.path().join("model");
    let mut args = vec![
        "train",
        "--atlas",
        path(&atlas),
        "--out",
        path(&model),
        "--json",
    ];
    args.extend_from_slice(TINY);
    let output = ok(linksmith(&args), "train");
    let summary: Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(summary["finished"], true);
    assert_eq!(summary["config"]["arch"], "ghop");
    let loss = summary["last_validation"]["clip_full_mechanism"]
        .as_f64()
        .unwrap();
    assert!(loss.is_finite() && loss > 0.0);
    for file in [
        "model.safetensors",
        "config.json",
        "log.csv",
        "log.jsonl",
        "train-state.json",
    ] {
        assert!(model.join(file).exists(), "{file} missing");
    }

    // The same directory with other settings is refused with a clear message.
    let mut other = args.clone();
    other.extend_from_slice(&["--lr", "0.01"]);
    let output = linksmith(&other);
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("other settings"));

    // Without an index, the learned retriever says how to build one.
    let out = dir.path().join("out");
    let synth = |extra: &[&str]| {
        let mut a = vec![
            "synth",
            "--target",
            "",
            "--atlas",
            path(&atlas),
            "--out",
            path(&out),
            "--json",
            "--retriever",
            "learned",
            "--model",
            path(&model),
            "--rerank",
            "40",
            "--keep",
            "8",
            "--stage2-iterations",
            "20",
            "--stage2-steps",
            "200",
            "--solutions",
            "1",
        ];
        a.extend_from_slice(extra);
        a.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let heart = example("heart.csv");
    let mut a = synth(&[]);
    a[2] = heart.clone();
    let refs: Vec<&str> = a.iter().map(String::as_str).collect();
    let output = linksmith(&refs);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("linksmith index"), "{stderr}");

    let output = ok(
        linksmith(&[
            "index",
            "--atlas",
            path(&atlas),
            "--model",
            path(&model),
            "--json",
        ]),
        "index",
    );
    let index: Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(index["count"], 600);
    assert_eq!(index["dim"], 16);

    let output = ok(linksmith(&refs), "synth --retriever learned");
    let result: Value = serde_json::from_slice(&output.stdout).unwrap();
    let cd = result["solutions"][0]["cd"].as_f64().unwrap();
    assert!(cd.is_finite() && cd > 0.0);
}

#[test]
fn index_and_train_reject_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let output = linksmith(&[
        "index",
        "--atlas",
        path(dir.path()),
        "--model",
        path(dir.path()),
    ]);
    assert_eq!(output.status.code(), Some(1));
    assert!(!String::from_utf8_lossy(&output.stderr).contains("panicked"));
    let output = linksmith(&[
        "train",
        "--atlas",
        path(dir.path()),
        "--out",
        path(&dir.path().join("m")),
        "--heads",
        "3",
    ]);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn index_shards_merge_to_the_whole_index() {
    let dir = tempfile::tempdir().unwrap();
    let atlas = dir.path().join("atlas");
    ok(
        linksmith(&[
            "atlas",
            "generate",
            "--count",
            "9000",
            "--joints",
            "5..9",
            "--out",
            path(&atlas),
        ]),
        "atlas generation",
    );
    let index = |extra: &[&str]| {
        let mut args = vec!["index", "--atlas", path(&atlas), "--json"];
        args.extend_from_slice(extra);
        linksmith(&args)
    };
    let whole = dir.path().join("whole");
    ok(index(&["--out", path(&whole)]), "index");
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    let output = ok(index(&["--shard", "2/2", "--out", path(&two)]), "shard 2");
    let shard: Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(shard["first_row"], 8192, "shards are whole batches");
    assert_eq!(shard["count"], 9000 - 8192);
    ok(index(&["--shard", "1/2", "--out", path(&one)]), "shard 1");
    let merged = dir.path().join("merged");
    ok(
        index(&["--merge", path(&two), path(&one), "--out", path(&merged)]),
        "merge",
    );
    for file in ["embeddings.bin", "index.json"] {
        assert!(
            std::fs::read(whole.join(file)).unwrap() == std::fs::read(merged.join(file)).unwrap(),
            "{file} differs from the whole build"
        );
    }
    // A missing shard, and a shard with no rows, are named.
    let output = index(&["--merge", path(&two), "--out", path(&dir.path().join("x"))]);
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("gap"));
    let output = index(&["--shard", "1/3", "--out", path(&dir.path().join("y"))]);
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("holds no rows"));
}

/// Without the `ann` feature every ANN request fails before any work (the atlas here does not
/// even exist), saying that the binary lacks the feature.
#[test]
#[cfg(not(feature = "ann"))]
fn ann_requests_say_the_binary_was_built_without_ann() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-atlas");
    let heart = example("heart.csv");
    let runs: [Vec<&str>; 4] = [
        vec![
            "synth",
            "--target",
            &heart,
            "--atlas",
            path(&missing),
            "--retriever",
            "learned",
            "--ann",
        ],
        vec![
            "eval",
            "--suite",
            "atlas-test",
            "--atlas",
            path(&missing),
            "--ann",
        ],
        vec!["index", "--ann", "--index", path(dir.path())],
        vec!["bench", "ann", "--atlas", path(&missing)],
    ];
    for args in runs {
        let output = linksmith(&args);
        assert_eq!(output.status.code(), Some(1), "{args:?}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            stderr.contains("built without the `ann` feature"),
            "{args:?}: {stderr}"
        );
    }
}

/// With the `ann` feature: `index --ann` builds the graph of an index, `synth --ann` searches
/// through it (and says so), and `--ann` with the exact retriever is refused before work.
#[test]
#[cfg(feature = "ann")]
fn index_ann_and_synthesise_through_it() {
    let dir = tempfile::tempdir().unwrap();
    let atlas = dir.path().join("atlas");
    ok(
        linksmith(&[
            "atlas",
            "generate",
            "--count",
            "3000",
            "--joints",
            "5..9",
            "--out",
            path(&atlas),
        ]),
        "atlas generation",
    );
    ok(
        linksmith(&["index", "--atlas", path(&atlas), "--json"]),
        "index",
    );
    let ann_dir = dir.path().join("ann");
    let output = ok(
        linksmith(&[
            "index",
            "--ann",
            "--atlas",
            path(&atlas),
            "--ann-dir",
            path(&ann_dir),
            "--connectivity",
            "12",
            "--json",
        ]),
        "index --ann",
    );
    let built: Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(built["header"]["count"], 3000);
    assert_eq!(built["header"]["connectivity"], 12);
    assert!(ann_dir.join("ann.usearch").exists());

    let heart = example("heart.csv");
    let out = dir.path().join("out");
    let synth = |extra: &[&str]| {
        let mut args = vec![
            "synth",
            "--target",
            heart.as_str(),
            "--atlas",
            path(&atlas),
            "--out",
            path(&out),
            "--json",
            "--rerank",
            "40",
            "--keep",
            "4",
            "--stage2-iterations",
            "20",
            "--solutions",
            "1",
        ];
        args.extend_from_slice(extra);
        linksmith(&args)
    };
    let output = ok(
        synth(&[
            "--retriever",
            "learned",
            "--ann",
            "--ann-dir",
            path(&ann_dir),
        ]),
        "synth --ann",
    );
    let result: Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(result["retriever"], "learned-ann");
    assert!(result["solutions"][0]["cd"].as_f64().unwrap().is_finite());

    let output = synth(&["--retriever", "exact", "--ann"]);
    assert_eq!(output.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&output.stderr).contains("learned retriever"));
    // No ANN files where they are looked for: the error says how to build them.
    let output = synth(&["--retriever", "learned", "--ann"]);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("linksmith index --ann"), "{stderr}");
}
