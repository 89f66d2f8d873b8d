//! The ANN index end to end (the `ann` feature): a generated atlas, its curve embedding index
//! by the shipped model, the ANN graph built, saved and reopened, and the learned retriever
//! searching through it against the same retriever's exact scan.
#![cfg(feature = "ann")]

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use linksmith_atlas::{Atlas, GenerateOptions, generate};
use linksmith_learn::ann::{ANN_FILE, ANN_HEADER_FILE, AnnIndex, AnnOptions};
use linksmith_learn::index::{IndexOptions, IndexSource, build_index};
use linksmith_learn::{EmbeddingIndex, Encoder, Error, IndexDtype, LearnedRetriever};
use linksmith_retrieve::{Query, Retriever};

fn shipped_model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/ghop-default")
}

fn atlas(dir: &Path, count: usize) -> Atlas {
    let options = GenerateOptions {
        count,
        seed: 11,
        joints: 5..=9,
        ..GenerateOptions::default()
    };
    generate(dir, &options, &|_| {}, &AtomicBool::new(false)).unwrap();
    Atlas::open(dir).unwrap()
}

fn index(atlas: &Atlas, encoder: &Encoder, fingerprint: &str, dir: &Path) {
    build_index(
        atlas,
        encoder,
        fingerprint,
        dir,
        IndexOptions {
            dtype: IndexDtype::F16,
            source: IndexSource::Curve,
        },
        None,
        &|_| {},
        &AtomicBool::new(false),
    )
    .unwrap();
}

/// Atlas curve `row` rotated, scaled and moved, as a user would draw it; open: its first
/// half.
fn query(atlas: &Atlas, row: usize, closed: bool, max_joints: Option<usize>) -> Query {
    let (s, c) = 0.7f64.sin_cos();
    let mut curve: Vec<[f64; 2]> = atlas
        .curve(row)
        .iter()
        .map(|p| {
            let (x, y) = (f64::from(p[0]), f64::from(p[1]));
            [2.0 * (c * x - s * y) + 1.0, 2.0 * (s * x + c * y) - 3.0]
        })
        .collect();
    if !closed {
        curve.truncate(curve.len() / 2);
    }
    Query {
        curve: curve.clone(),
        target: curve,
        closed,
        max_joints,
        min_joints: None,
        allow_mirror: true,
        exclude_test_split: false,
    }
}

#[test]
fn the_learned_retriever_through_its_ann_graph_matches_the_exact_scan() {
    let dir = tempfile::tempdir().unwrap();
    let atlas = atlas(&dir.path().join("atlas"), 6000);
    let model = shipped_model();
    let fingerprint = linksmith_learn::checkpoint::model_fingerprint(&model).unwrap();
    let index_dir = dir.path().join("index");
    index(
        &atlas,
        &Encoder::load(&model).unwrap(),
        &fingerprint,
        &index_dir,
    );

    let embeddings = EmbeddingIndex::open(&index_dir).unwrap();
    // One build thread: a reproducible graph, so the recall below is the same every run.
    let mut ann = AnnIndex::build(
        &embeddings,
        &AnnOptions {
            threads: 1,
            ..AnnOptions::default()
        },
        &|_| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    let ann_dir = dir.path().join("ann");
    ann.save(&ann_dir).unwrap();
    assert!(ann_dir.join(ANN_FILE).exists() && ann_dir.join(ANN_HEADER_FILE).exists());

    let exact = LearnedRetriever::open(
        Encoder::load(&model).unwrap(),
        &fingerprint,
        &atlas,
        Some(&index_dir),
    )
    .unwrap();
    let approx = LearnedRetriever::open(
        Encoder::load(&model).unwrap(),
        &fingerprint,
        &atlas,
        Some(&index_dir),
    )
    .unwrap()
    .open_ann(&ann_dir, None)
    .unwrap();
    assert_eq!(exact.name(), "learned");
    assert_eq!(approx.name(), "learned-ann");

    let (mut found, mut wanted) = (0, 0);
    for (n, row) in (0..atlas.len()).step_by(97).enumerate() {
        let closed = n % 2 == 0;
        let max_joints = (n % 3 == 0).then_some(5);
        let q = query(&atlas, row, closed, max_joints);
        let truth = exact.retrieve(&atlas, &q, 10).unwrap();
        let got = approx.retrieve(&atlas, &q, 10).unwrap();
        assert_eq!(got.len(), 10);
        if let Some(limit) = max_joints {
            assert!(
                got.iter()
                    .all(|c| atlas.joint_count(c.atlas_index) <= limit)
            );
        }
        // Candidates both found carry the same score and mirror flag.
        for candidate in &got {
            if let Some(t) = truth
                .iter()
                .find(|t| t.atlas_index == candidate.atlas_index)
            {
                assert_eq!(t.score, candidate.score);
                assert_eq!(t.mirrored, candidate.mirrored);
            }
        }
        assert!(got.windows(2).all(|w| w[0].score <= w[1].score));
        found += got
            .iter()
            .filter(|c| truth.iter().any(|t| t.atlas_index == c.atlas_index))
            .count();
        wanted += truth.len();
    }
    let recall = found as f64 / wanted as f64;
    assert!(recall >= 0.95, "recall@10 {recall}");
}

#[test]
fn an_ann_graph_of_another_index_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let small = atlas(&dir.path().join("small"), 600);
    let large = atlas(&dir.path().join("large"), 900);
    let model = shipped_model();
    let fingerprint = linksmith_learn::checkpoint::model_fingerprint(&model).unwrap();
    let encoder = Encoder::load(&model).unwrap();
    index(
        &small,
        &encoder,
        &fingerprint,
        &dir.path().join("small-index"),
    );
    index(
        &large,
        &encoder,
        &fingerprint,
        &dir.path().join("large-index"),
    );
    let small_index = EmbeddingIndex::open(&dir.path().join("small-index")).unwrap();
    let ann_dir = dir.path().join("small-ann");
    AnnIndex::build(
        &small_index,
        &AnnOptions {
            threads: 1,
            ..AnnOptions::default()
        },
        &|_| {},
        &AtomicBool::new(false),
    )
    .unwrap()
    .save(&ann_dir)
    .unwrap();
    let error = LearnedRetriever::open(
        encoder,
        &fingerprint,
        &large,
        Some(&dir.path().join("large-index")),
    )
    .unwrap()
    .open_ann(&ann_dir, None)
    .unwrap_err();
    let message = error.to_string();
    assert!(
        matches!(error, Error::AnnMismatch { what: "rows", .. }),
        "{message}"
    );
    assert!(message.contains(&ann_dir.join(ANN_HEADER_FILE).display().to_string()));
    assert!(
        message.contains(&small.len().to_string()) && message.contains(&large.len().to_string())
    );
}
