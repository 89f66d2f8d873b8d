//! The exact retriever against a brute-force scan (every curve, every shift, both
//! directions, mirrored or not: the same registered residual computed directly), on a full
//! and a compact atlas of the same mechanisms.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use linksmith_atlas::{Atlas, GenerateOptions, Layout, generate};
use linksmith_retrieve::{ExactRetriever, Query, Retriever};

fn atlas(dir: &Path, layout: Layout) -> Atlas {
    let options = GenerateOptions {
        count: 3000,
        seed: 21,
        joints: 4..=10,
        layout,
        ..GenerateOptions::default()
    };
    generate(dir, &options, &|_| {}, &AtomicBool::new(false)).unwrap();
    Atlas::open(dir).unwrap()
}

/// Centred, unit-RMS complex points.
fn normalised(points: &[[f64; 2]]) -> Vec<(f64, f64)> {
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + p[0] / n, y + p[1] / n));
    let centred: Vec<(f64, f64)> = points.iter().map(|p| (p[0] - mx, p[1] - my)).collect();
    let rms = (centred.iter().map(|(x, y)| x * x + y * y).sum::<f64>() / n).sqrt();
    centred.iter().map(|(x, y)| (x / rms, y / rms)).collect()
}

/// The best mean squared residual of fitting `query` onto `curve` by a similarity over every
/// cyclic shift, both directions and (if allowed) the mirror image, by direct sums.
fn brute_force(query: &[(f64, f64)], curve: &[(f64, f64)]) -> f64 {
    let n = query.len();
    let energy: f64 = curve.iter().map(|(x, y)| x * x + y * y).sum();
    let mut best = f64::INFINITY;
    for mirrored in [false, true] {
        for reversed in [false, true] {
            let q: Vec<(f64, f64)> = (0..n)
                .map(|i| {
                    let (x, y) = query[if reversed { n - 1 - i } else { i }];
                    if mirrored { (x, -y) } else { (x, y) }
                })
                .collect();
            let qq: f64 = q.iter().map(|(x, y)| x * x + y * y).sum();
            for shift in 0..n {
                // sum conj(q_{i+s}) c_i
                let (mut re, mut im) = (0.0, 0.0);
                for (i, &(cx, cy)) in curve.iter().enumerate() {
                    let (qx, qy) = q[(i + shift) % n];
                    re += qx * cx + qy * cy;
                    im += qx * cy - qy * cx;
                }
                let residual = (energy - (re * re + im * im) / qq) / n as f64;
                best = best.min(residual.max(0.0));
            }
        }
    }
    best
}

fn scan_points(atlas: &Atlas, index: usize) -> Vec<[f64; 2]> {
    let mut buffer = [[0.0f32; 2]; 50];
    let points = atlas.scan_curve(index).points(&mut buffer);
    let stride = points.len() / 50;
    points
        .iter()
        .step_by(stride)
        .map(|p| [f64::from(p[0]), f64::from(p[1])])
        .collect()
}

/// Atlas curve `index` turned, scaled and moved, as a closed query.
fn query_of(atlas: &Atlas, index: usize) -> Query {
    let (s, c) = 0.7f64.sin_cos();
    let points: Vec<[f64; 2]> = atlas
        .curve(index)
        .iter()
        .map(|p| {
            let (x, y) = (f64::from(p[0]), f64::from(p[1]));
            [2.5 * (c * x - s * y) + 3.0, 2.5 * (s * x + c * y) - 1.0]
        })
        .collect();
    Query {
        curve: points.clone(),
        target: points,
        closed: true,
        max_joints: None,
        min_joints: None,
        allow_mirror: true,
        exclude_test_split: false,
    }
}

#[test]
fn top_k_is_the_brute_force_top_k_on_both_layouts() {
    let work = tempfile::tempdir().unwrap();
    let full = atlas(&work.path().join("full"), Layout::Full);
    let compact = atlas(&work.path().join("compact"), Layout::Compact);
    let retriever = ExactRetriever::default();
    let mut overlap = 0;
    let queries = [5, 700, 2999];
    for &truth in &queries {
        let mut tops = Vec::new();
        for atlas in [&full, &compact] {
            let query = query_of(atlas, truth);
            let found = retriever.retrieve(atlas, &query, 10).unwrap();
            assert_eq!(found.len(), 10);
            assert_eq!(found[0].atlas_index, truth, "{:?}", atlas.layout());
            assert!(found[0].score < 1e-5, "{}", found[0].score);
            // Brute force over the whole atlas.
            let q: Vec<[f64; 2]> = query.curve.iter().step_by(4).copied().collect();
            let q = normalised(&q);
            let mut all: Vec<(f64, usize)> = (0..atlas.len())
                .map(|i| (brute_force(&q, &normalised(&scan_points(atlas, i))), i))
                .collect();
            all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for (candidate, (score, index)) in found.iter().zip(&all) {
                assert!(
                    (candidate.score - score).abs() < 1e-9,
                    "{:?}: {} scored {} against brute force {} ({index})",
                    atlas.layout(),
                    candidate.atlas_index,
                    candidate.score,
                    score
                );
            }
            // The 10th best is no better than the brute-force 10th (nothing was pruned away).
            assert!(found[9].score <= all[9].0 + 1e-9);
            tops.push(found.iter().map(|c| c.atlas_index).collect::<Vec<_>>());
        }
        overlap += tops[0].iter().filter(|i| tops[1].contains(i)).count();
    }
    // Half-precision scan curves change the ranking only among near-equal scores.
    assert!(overlap >= 9 * queries.len(), "top-10 overlap {overlap}");
}

#[test]
fn the_result_does_not_depend_on_shards_or_threads() {
    let work = tempfile::tempdir().unwrap();
    let atlas = atlas(work.path(), Layout::Compact);
    let whole = ExactRetriever::default();
    for truth in [11, 1500] {
        let query = query_of(&atlas, truth);
        let reference = whole.retrieve(&atlas, &query, 40).unwrap();
        assert_eq!(reference[0].atlas_index, truth);
        for (shard_rows, threads) in [(1, 2), (97, 1), (97, 2), (500, 2), (2999, 2)] {
            let sharded = ExactRetriever {
                shard_rows,
                ..ExactRetriever::default()
            };
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let found = pool
                .install(|| sharded.retrieve(&atlas, &query, 40))
                .unwrap();
            let key = |c: &[linksmith_retrieve::Candidate]| {
                c.iter()
                    .map(|c| (c.atlas_index, c.score.to_bits(), c.mirrored))
                    .collect::<Vec<_>>()
            };
            assert_eq!(
                key(&found),
                key(&reference),
                "{shard_rows} rows, {threads} threads"
            );
        }
    }
    // More wanted than eligible: every eligible curve, in order.
    let query = Query {
        max_joints: Some(4),
        ..query_of(&atlas, 11)
    };
    let four_bars = (0..atlas.len())
        .filter(|&i| atlas.joint_count(i) <= 4)
        .count();
    let found = ExactRetriever {
        shard_rows: 128,
        ..ExactRetriever::default()
    }
    .retrieve(&atlas, &query, 10 * atlas.len())
    .unwrap();
    assert_eq!(found.len(), four_bars);
    assert!(found.windows(2).all(|w| w[0].score <= w[1].score));
}
