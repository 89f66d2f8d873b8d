//! `linksmith bench ann` (the `ann` feature): the ANN index of a real atlas's embedding index
//! against the exact scan. For held-out queries (the atlas test subset, each as a full curve
//! in a random pose and as a random half of it, embedded by the model's curve encoders with
//! their four variants, as `synth` embeds a target) it reports recall@k of the ANN search
//! (the share of the exact top-k it returns), the median and p95 query latency of both, the
//! ANN build time and the ANN file's bytes per mechanism. The ANN files are built (into the
//! given directory) when missing.

use std::time::Instant;

use linksmith_app::Progress;
use linksmith_app::retrievers::{build_ann_with_progress, load_model};
use linksmith_atlas::Atlas;
use linksmith_learn::EmbeddingIndex;
use linksmith_learn::ann::{AnnHeader, AnnIndex, default_ann_dir};
use linksmith_learn::index::{HEADER_FILE, Hit, default_index_dir};
use serde_json::json;

use crate::retrieval::test_query;
use crate::{BenchOptions, Record, Reporter};

/// Query variants `synth` embeds per target (two directions, and their mirror images).
const VARIANTS: usize = 4;

pub(crate) fn run(
    reporter: &Reporter,
    options: &BenchOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &std::sync::atomic::AtomicBool,
) -> anyhow::Result<()> {
    options.ann.validate().map_err(anyhow::Error::msg)?;
    let mut top_k = options.top_k.clone();
    top_k.sort_unstable();
    top_k.dedup();
    anyhow::ensure!(
        top_k.first().is_some_and(|&k| k > 0),
        "bench ann needs top-k values of at least 1"
    );
    anyhow::ensure!(
        !options.expansion_search.contains(&0),
        "an expansion_search of 0 is no search"
    );
    let threads = rayon::current_num_threads();
    let model = load_model(options.model.as_deref())?;
    let atlas_dir = options
        .atlas
        .clone()
        .unwrap_or_else(linksmith_atlas::default_atlas_dir);
    anyhow::ensure!(
        atlas_dir.join("manifest.json").exists(),
        "bench ann needs an atlas with its embedding index: none at {} (give --atlas)",
        atlas_dir.display()
    );
    let atlas = Atlas::open(&atlas_dir)?;
    let index_dir = options
        .index
        .clone()
        .unwrap_or_else(|| default_index_dir(atlas.dir(), &model.fingerprint, options.source));
    anyhow::ensure!(
        index_dir.join(HEADER_FILE).exists(),
        "no embedding index at {}: build it with `linksmith index --atlas {}`",
        index_dir.display(),
        atlas.dir().display()
    );
    let embeddings = EmbeddingIndex::open(&index_dir)?;
    anyhow::ensure!(
        embeddings.len() == atlas.len(),
        "{}: {} rows for an atlas of {} mechanisms",
        index_dir.display(),
        embeddings.len(),
        atlas.len()
    );
    let ann_dir = options
        .ann_dir
        .clone()
        .unwrap_or_else(|| default_ann_dir(&index_dir));
    let built_now = match AnnHeader::read(&ann_dir) {
        Err(linksmith_learn::Error::AnnMissing { .. }) => {
            progress(Progress::Note(format!(
                "building the ANN index of {} in {}",
                index_dir.display(),
                ann_dir.display()
            )));
            build_ann_with_progress(&index_dir, Some(&ann_dir), &options.ann, progress, cancel)?;
            true
        }
        Err(other) => return Err(other.into()),
        Ok(_) => false,
    };
    let mut ann = AnnIndex::open(&ann_dir, &embeddings)?;
    let header = ann.header().clone();
    let base = json!({
        "atlas_count": atlas.len(),
        "dim": header.dim,
        "connectivity": header.connectivity,
        "expansion_add": header.expansion_add,
        "quantization": header.quantization,
        "kernels": ann.kernels(),
        "threads": threads,
    });
    reporter.emit(Record {
        bench: "ann",
        metric: "ann_build_s",
        value: header.build_seconds,
        unit: "s",
        parameters: crate::merged(
            base.clone(),
            json!({"build_threads": header.threads, "built_now": built_now}),
        ),
    })?;
    reporter.emit(Record {
        bench: "ann",
        metric: "ann_bytes_per_mechanism",
        value: header.file_bytes as f64 / header.count.max(1) as f64,
        unit: "bytes",
        parameters: crate::merged(
            base.clone(),
            json!({
                "file_bytes": header.file_bytes,
                "embedding_bytes_per_mechanism":
                    (header.dim * if header.index_dtype == linksmith_learn::IndexDtype::F16 { 2 } else { 4 }),
            }),
        ),
    })?;

    let keep = |row: usize| {
        options
            .max_joints
            .is_none_or(|m| atlas.joint_count(row) <= m)
    };
    let test = atlas.test_subset(options.test_curves);
    anyhow::ensure!(!test.is_empty(), "the atlas has no test-split mechanisms");
    let expansions = if options.expansion_search.is_empty() {
        vec![header.expansion_search]
    } else {
        options.expansion_search.clone()
    };
    for kind in ["full", "partial50"] {
        let queries: Vec<Vec<f32>> = test
            .iter()
            .enumerate()
            .map(|(k, &index)| {
                let query = test_query(&atlas, index, kind == "full", k as u64)?;
                let (variants, _) =
                    model
                        .encoder
                        .embed_query(&query.target, query.closed, query.allow_mirror);
                anyhow::ensure!(variants.len() == VARIANTS * header.dim);
                Ok(variants)
            })
            .collect::<anyhow::Result<_>>()?;
        for &k in &top_k {
            // The exact scan: the reference result and its latency (one warm-up query first,
            // so the first timed scan does not pay for reading the file).
            let _ = embeddings.search(&queries[0], k, &keep);
            let mut exact_times = Vec::with_capacity(queries.len());
            let exact: Vec<Vec<Hit>> = queries
                .iter()
                .map(|q| {
                    let started = Instant::now();
                    let hits = embeddings.search(q, k, &keep);
                    exact_times.push(started.elapsed().as_secs_f64() * 1e3);
                    hits
                })
                .collect();
            let params = |extra: serde_json::Value| {
                crate::merged(
                    base.clone(),
                    crate::merged(
                        json!({
                            "k": k,
                            "query": kind,
                            "queries": queries.len(),
                            "variants": VARIANTS,
                            "max_joints": options.max_joints,
                        }),
                        extra,
                    )
                    .into(),
                )
            };
            emit_latency(reporter, &mut exact_times, &|| {
                params(json!({"retriever": "exact"}))
            })?;
            // A search looks at max(expansion_search, k) candidates: measure each distinct one.
            let mut effective: Vec<usize> = expansions.iter().map(|&e| e.max(k)).collect();
            effective.sort_unstable();
            effective.dedup();
            for &expansion in &effective {
                ann.set_expansion_search(expansion);
                let _ = ann.search(&embeddings, &queries[0], k, &keep)?;
                let mut times = Vec::with_capacity(queries.len());
                let mut found = 0usize;
                let mut wanted = 0usize;
                for (q, truth) in queries.iter().zip(&exact) {
                    let started = Instant::now();
                    let hits = ann.search(&embeddings, q, k, &keep)?;
                    times.push(started.elapsed().as_secs_f64() * 1e3);
                    found += hits
                        .iter()
                        .filter(|h| truth.iter().any(|t| t.row == h.row))
                        .count();
                    wanted += truth.len();
                }
                let extra = json!({"retriever": "ann", "expansion_search": expansion});
                reporter.emit(Record {
                    bench: "ann",
                    metric: recall_metric(k),
                    value: found as f64 / wanted.max(1) as f64,
                    unit: "fraction",
                    parameters: params(extra.clone()),
                })?;
                emit_latency(reporter, &mut times, &|| params(extra.clone()))?;
            }
        }
    }
    Ok(())
}

/// The metric name of recall at `k` (the record's `k` parameter says it in any case).
fn recall_metric(k: usize) -> &'static str {
    match k {
        1 => "recall_at_1",
        10 => "recall_at_10",
        100 => "recall_at_100",
        1500 => "recall_at_1500",
        _ => "recall_at_k",
    }
}

/// Median and p95 of `times` (ms) as two records.
fn emit_latency(
    reporter: &Reporter,
    times: &mut [f64],
    params: &dyn Fn() -> serde_json::Map<String, serde_json::Value>,
) -> anyhow::Result<()> {
    times.sort_by(f64::total_cmp);
    let at = |q: f64| times[((times.len() as f64 * q).ceil() as usize).clamp(1, times.len()) - 1];
    for (metric, value) in [
        ("query_latency_ms_median", at(0.5)),
        ("query_latency_ms_p95", at(0.95)),
    ] {
        reporter.emit(Record {
            bench: "ann",
            metric,
            value,
            unit: "ms",
            parameters: params(),
        })?;
    }
    Ok(())
}
