//! Shard inputs and outputs at object-store URLs. `file://` goes through `object_store`'s
//! local file system, the same `ObjectStore` code path as `s3://` and `gs://` (which need
//! credentials and the network, so they are not exercised here). The `object-store` feature
//! is on by default; without `cloud`, s3:// and gs:// are clear errors.

mod common;

use common::{linksmith, tree};

fn stderr(output: &std::process::Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[cfg(not(feature = "cloud"))]
#[test]
fn cloud_urls_without_the_feature_are_clear_errors() {
    let output = linksmith(&[
        "atlas",
        "generate",
        "--count",
        "100",
        "--shard",
        "1/2",
        "--out",
        "s3://bucket/part-1",
    ]);
    assert_eq!(output.status.code(), Some(1));
    assert!(
        stderr(&output).contains("--features cloud"),
        "{}",
        stderr(&output)
    );
    let output = linksmith(&["atlas", "merge", "ftp://host/p", "--out", "x"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(
        stderr(&output).contains("unknown scheme"),
        "{}",
        stderr(&output)
    );
}

#[test]
fn a_whole_atlas_is_not_generated_into_a_url() {
    let output = linksmith(&[
        "atlas",
        "generate",
        "--count",
        "100",
        "--out",
        "file:///tmp/x",
    ]);
    assert_eq!(output.status.code(), Some(1));
    assert!(stderr(&output).contains("--shard"), "{}", stderr(&output));
}

#[cfg(feature = "object-store")]
#[test]
fn parts_and_index_shards_through_file_urls_merge_to_the_single_process_results() {
    let ok = |output: std::process::Output, what: &str| {
        assert!(output.status.success(), "{what}: {}", stderr(&output));
        output
    };
    let work = tempfile::tempdir().unwrap();
    let root = work.path();
    let url = |name: &str| format!("file://{}/bucket/{name}", root.display());
    let common = ["--count", "9000", "--seed", "4", "--joints", "5..9"];
    let single = root.join("single");
    let mut args = vec!["atlas", "generate", "--out", single.to_str().unwrap()];
    args.extend(common);
    ok(linksmith(&args), "single-process atlas");
    for i in ["1/2", "2/2"] {
        let out = url(&format!("parts/{}", &i[..1]));
        let mut args = vec!["atlas", "generate", "--shard", i, "--out", &out, "--json"];
        args.extend(common);
        let output = ok(linksmith(&args), "part");
        let summary: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
        assert_eq!(summary["dir"], out.as_str());
    }
    assert!(root.join("bucket/parts/1/part.json").exists());
    // A part that was never published is refused, naming it.
    let missing = url("parts/3");
    let output = linksmith(&[
        "atlas",
        "merge",
        &url("parts/1"),
        &missing,
        "--out",
        root.join("m0").to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(1));
    assert!(stderr(&output).contains("incomplete") && stderr(&output).contains("parts/3"));
    // Remote parts into a local atlas, and into a remote one.
    let merged = root.join("merged");
    ok(
        linksmith(&[
            "atlas",
            "merge",
            &url("parts/2"),
            &url("parts/1"),
            "--out",
            merged.to_str().unwrap(),
        ]),
        "merge",
    );
    assert!(tree(&single) == tree(&merged), "the merged atlas differs");
    ok(
        linksmith(&[
            "atlas",
            "merge",
            &url("parts/1"),
            &url("parts/2"),
            "--out",
            &url("atlas"),
        ]),
        "merge to a URL",
    );
    assert!(
        tree(&single) == tree(&root.join("bucket/atlas")),
        "the uploaded atlas differs"
    );

    // Index shards uploaded, then merged from their URLs: the whole index.
    let index = |extra: &[&str]| {
        let mut args = vec!["index", "--atlas", single.to_str().unwrap(), "--json"];
        args.extend_from_slice(extra);
        linksmith(&args)
    };
    let whole = root.join("whole");
    ok(index(&["--out", whole.to_str().unwrap()]), "index");
    ok(
        index(&["--shard", "1/2", "--out", &url("index/1")]),
        "index shard 1",
    );
    ok(
        index(&["--shard", "2/2", "--out", &url("index/2")]),
        "index shard 2",
    );
    let merged = root.join("merged-index");
    ok(
        index(&[
            "--merge",
            &url("index/2"),
            &url("index/1"),
            "--out",
            merged.to_str().unwrap(),
        ]),
        "index merge",
    );
    for file in ["embeddings.bin", "index.json"] {
        assert!(
            std::fs::read(whole.join(file)).unwrap() == std::fs::read(merged.join(file)).unwrap(),
            "{file} differs from the whole build"
        );
    }
}
