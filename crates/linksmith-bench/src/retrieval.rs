//! `linksmith bench retrieval`: the learned retriever's query latency over synthetic 1M and
//! 10M embedding indexes, the index build time per million mechanisms, and recall@1/@10/@100
//! of the true mechanism on the atlas test subset for full and partial (50 %) queries,
//! learned vs exact retriever.
//!
//! Queries are prepared exactly as `synth` prepares a target (`linksmith_synth::Target`):
//! a full curve is the atlas curve rotated, scaled and moved; a partial query is a random
//! contiguous half of it, an open stroke (the exact retriever gets its there-and-back loop,
//! the learned one the stroke itself through the partial-curve encoder).

use std::time::Instant;

use linksmith_atlas::Atlas;
use linksmith_learn::index::{HEADER_FILE, IndexOptions, default_index_dir};
use linksmith_learn::{EmbeddingIndex, IndexDtype, IndexSource, LearnedRetriever};
use linksmith_retrieve::{ExactRetriever, Query, Retriever};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

use crate::{BenchOptions, Record, Reporter};
use linksmith_app::Progress;
use linksmith_app::retrievers::{build_index_with_progress, load_model};

pub(crate) fn run(
    reporter: &Reporter,
    options: &BenchOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &std::sync::atomic::AtomicBool,
) -> anyhow::Result<()> {
    let threads = rayon::current_num_threads();
    let model = load_model(options.model.as_deref())?;
    let dim = model.encoder.dim();

    // Query latency over synthetic indexes of random unit vectors.
    let sizes: &[usize] = if options.quick {
        &[100_000]
    } else {
        &[1_000_000, 10_000_000]
    };
    let probe: Vec<[f64; 2]> = (0..200)
        .map(|i| {
            let t = std::f64::consts::TAU * i as f64 / 200.0;
            [t.cos() + 0.3 * (3.0 * t).cos(), 0.6 * t.sin()]
        })
        .collect();
    for &size in sizes {
        let index = synthetic_index(size, dim, 7);
        let retriever_probe = |closed: bool| {
            let started = Instant::now();
            let (queries, _) = model.encoder.embed_query(&probe, closed, true);
            let hits = index.search(&queries, 1500, &|_| true);
            assert_eq!(hits.len(), 1500.min(size));
            started.elapsed().as_secs_f64()
        };
        let repeats = if options.quick { 5 } else { 30 };
        let _ = retriever_probe(true);
        let mut times: Vec<f64> = (0..repeats).map(|k| retriever_probe(k % 2 == 0)).collect();
        times.sort_by(f64::total_cmp);
        let median = times[times.len() / 2];
        let p99 = times[((times.len() as f64 * 0.99).ceil() as usize).min(times.len()) - 1];
        for (metric, value) in [
            ("query_latency_s_median", median),
            ("query_latency_s_p99", p99),
        ] {
            reporter.emit(Record {
                bench: "retrieval",
                metric,
                value,
                unit: "s",
                parameters: params(json!({
                    "index_size": size,
                    "dim": dim,
                    "dtype": "f16",
                    "top_k": 1500,
                    "variants": 4,
                    "threads": threads,
                    "retriever": "learned",
                    "index": "synthetic",
                })),
            })?;
        }
    }

    // Everything below needs a real atlas.
    let atlas_dir = options
        .atlas
        .clone()
        .unwrap_or_else(linksmith_atlas::default_atlas_dir);
    if !atlas_dir.join("manifest.json").exists() {
        progress(Progress::Note(format!(
            "no atlas at {} (build one with `linksmith atlas generate` or run `synth` once): \
             skipping the index build and recall figures",
            atlas_dir.display()
        )));
        return Ok(());
    }
    let atlas = Atlas::open(&atlas_dir)?;

    // Index build rate on a sample of the atlas.
    let sample = if options.quick { 4096 } else { 32_768 }.min(atlas.len());
    let rows: Vec<usize> = (0..sample).collect();
    let started = Instant::now();
    let embeddings = match options.source {
        IndexSource::Mechanism => model.encoder.embed_mechanisms(&atlas, &rows),
        IndexSource::Curve => model.encoder.embed_full(
            &rows
                .iter()
                .map(|&i| linksmith_learn::batch::atlas_curve_f64(&atlas, i))
                .collect::<Vec<_>>(),
        ),
    };
    let seconds = started.elapsed().as_secs_f64();
    assert_eq!(embeddings.len(), sample * dim);
    reporter.emit(Record {
        bench: "retrieval",
        metric: "index_build_s_per_million",
        value: seconds * 1e6 / sample as f64,
        unit: "s",
        parameters: params(json!({
            "sample": sample,
            "source": options.source,
            "threads": threads,
        })),
    })?;

    // Recall on the atlas test subset.
    let index_dir = default_index_dir(atlas.dir(), &model.fingerprint, options.source);
    if !index_dir.join(HEADER_FILE).exists() {
        progress(Progress::Note(format!(
            "building the embedding index in {}",
            index_dir.display()
        )));
        build_index_with_progress(
            &atlas,
            &model,
            &index_dir,
            IndexOptions {
                dtype: IndexDtype::F16,
                source: options.source,
            },
            progress,
            cancel,
        )?;
    }
    let learned =
        LearnedRetriever::open(model.encoder, &model.fingerprint, &atlas, Some(&index_dir))?;
    let exact = ExactRetriever::default();
    let test = atlas.test_subset(options.test_curves);
    for query_kind in ["full", "partial50"] {
        let mut retrievers = vec![("learned", &learned as &dyn Retriever)];
        if options.exact {
            retrievers.push(("exact", &exact as &dyn Retriever));
        }
        for (name, retriever) in retrievers {
            let mut ranks = Vec::with_capacity(test.len());
            let mut latencies = Vec::with_capacity(test.len());
            for (k, &index) in test.iter().enumerate() {
                let query = test_query(&atlas, index, query_kind == "full", k as u64)?;
                let started = Instant::now();
                let hits = retriever.retrieve(&atlas, &query, 100)?;
                latencies.push(started.elapsed().as_secs_f64());
                ranks.push(hits.iter().position(|c| c.atlas_index == index));
            }
            latencies.sort_by(f64::total_cmp);
            for (metric, k) in [
                ("recall_at_1", 1),
                ("recall_at_10", 10),
                ("recall_at_100", 100),
            ] {
                let hit = ranks.iter().filter(|r| r.is_some_and(|r| r < k)).count();
                reporter.emit(Record {
                    bench: "retrieval",
                    metric,
                    value: hit as f64 / ranks.len().max(1) as f64,
                    unit: "fraction",
                    parameters: params(json!({
                        "retriever": name,
                        "query": query_kind,
                        "curves": ranks.len(),
                        "index_size": atlas.len(),
                        "source": if name == "learned" { json!(options.source) } else { json!(null) },
                    })),
                })?;
            }
            reporter.emit(Record {
                bench: "retrieval",
                metric: "atlas_query_latency_s_median",
                value: latencies.get(latencies.len() / 2).copied().unwrap_or(0.0),
                unit: "s",
                parameters: params(json!({
                    "retriever": name,
                    "query": query_kind,
                    "index_size": atlas.len(),
                    "top_k": 100,
                    "threads": threads,
                })),
            })?;
        }
    }
    Ok(())
}

fn params(value: serde_json::Value) -> serde_json::Map<String, serde_json::Value> {
    crate::merged(value, serde_json::Value::Null)
}

/// Random unit rows, stored as f16.
fn synthetic_index(rows: usize, dim: usize, seed: u64) -> EmbeddingIndex {
    use rayon::prelude::*;
    let data: Vec<f32> = (0..rows)
        .into_par_iter()
        .flat_map_iter(|r| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (r as u64).wrapping_mul(0x9E37_79B9));
            let mut row: Vec<f32> = (0..dim).map(|_| rng.random_range(-1.0f32..1.0)).collect();
            let norm = row.iter().map(|v| v * v).sum::<f32>().sqrt().max(1e-6);
            row.iter_mut().for_each(|v| *v /= norm);
            row
        })
        .collect();
    EmbeddingIndex::from_rows(&data, dim, IndexDtype::F16)
}

/// The query for test mechanism `index`: its curve in a random pose (full) or a random half
/// of it as an open stroke, prepared as `synth` prepares a target.
pub(crate) fn test_query(
    atlas: &Atlas,
    index: usize,
    full: bool,
    seed: u64,
) -> anyhow::Result<Query> {
    let mut rng = ChaCha8Rng::seed_from_u64(0xBE4C_0000 + seed);
    let curve = atlas.curve(index);
    let n = curve.len();
    let angle = rng.random_range(0.0..std::f64::consts::TAU);
    let scale = rng.random_range(0.5..3.0);
    let (s, c) = angle.sin_cos();
    let pose = |p: [f32; 2]| {
        let (x, y) = (f64::from(p[0]), f64::from(p[1]));
        [scale * (c * x - s * y) + 4.0, scale * (s * x + c * y) - 1.0]
    };
    let points: Vec<[f64; 2]> = if full {
        curve.iter().map(|&p| pose(p)).collect()
    } else {
        let start = rng.random_range(0..n);
        (0..=n / 2).map(|k| pose(curve[(start + k) % n])).collect()
    };
    let target = linksmith_synth::Target::new(
        "test",
        points,
        Some(full),
        linksmith_curve::preprocess::DEFAULT_HARMONICS,
    )?;
    Ok(Query {
        curve: target.query.clone(),
        target: target.points.clone(),
        closed: full,
        max_joints: None,
        min_joints: None,
        allow_mirror: true,
        exclude_test_split: false,
    })
}
