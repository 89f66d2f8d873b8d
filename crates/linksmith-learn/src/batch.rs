//! Training and inference batches: atlas rows to tensors.

use burn::tensor::{Device, Tensor, TensorData};
use linksmith_atlas::Atlas;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::features::{
    CURVE_CHANNELS, CURVE_POINTS, Graph, MAX_NODES, NODE_FEATURES, augment_closed, curve_features,
    mechanism_graph, partial_arc,
};
use crate::model::GraphBatch;

/// The graph of atlas mechanism `index` in the canonical frame.
pub fn atlas_graph(atlas: &Atlas, index: usize) -> Graph {
    mechanism_graph(
        atlas.joint_count(index),
        atlas.positions(index),
        atlas.ground(index),
        atlas.adjacency(index),
        atlas.curve_frame(index).scale,
    )
}

/// Stacks graphs into dense batch tensors.
pub fn graph_batch(graphs: &[Graph], device: &Device) -> GraphBatch {
    let b = graphs.len();
    let mut nodes = Vec::with_capacity(b * MAX_NODES * NODE_FEATURES);
    let mut adjacency = Vec::with_capacity(b * MAX_NODES * MAX_NODES);
    let mut normalized = Vec::with_capacity(b * MAX_NODES * MAX_NODES);
    let mut mask = Vec::with_capacity(b * MAX_NODES);
    for g in graphs {
        nodes.extend_from_slice(&g.nodes);
        adjacency.extend_from_slice(&g.adjacency);
        mask.extend_from_slice(&g.mask);
        // D^-1/2 (A + I) D^-1/2 over real joints.
        let degree: Vec<f32> = (0..MAX_NODES)
            .map(|i| {
                g.mask[i]
                    + g.adjacency[i * MAX_NODES..(i + 1) * MAX_NODES]
                        .iter()
                        .sum::<f32>()
            })
            .collect();
        for i in 0..MAX_NODES {
            for j in 0..MAX_NODES {
                let a = g.adjacency[i * MAX_NODES + j] + if i == j { g.mask[i] } else { 0.0 };
                let d = (degree[i] * degree[j]).sqrt();
                normalized.push(if d > 0.0 { a / d } else { 0.0 });
            }
        }
    }
    GraphBatch {
        nodes: Tensor::from_data(
            TensorData::new(nodes, [b, MAX_NODES, NODE_FEATURES]),
            device,
        ),
        adjacency: Tensor::from_data(
            TensorData::new(adjacency, [b, MAX_NODES, MAX_NODES]),
            device,
        ),
        normalized: Tensor::from_data(
            TensorData::new(normalized, [b, MAX_NODES, MAX_NODES]),
            device,
        ),
        mask: Tensor::from_data(TensorData::new(mask, [b, MAX_NODES, 1]), device),
    }
}

/// Curve feature rows (`[CURVE_CHANNELS * CURVE_POINTS]` each) as a `[B, C, L]` tensor.
pub fn curve_tensor(rows: &[Vec<f32>], device: &Device) -> Tensor<3> {
    let b = rows.len();
    let mut data = Vec::with_capacity(b * CURVE_CHANNELS * CURVE_POINTS);
    for r in rows {
        data.extend_from_slice(r);
    }
    Tensor::from_data(
        TensorData::new(data, [b, CURVE_CHANNELS, CURVE_POINTS]),
        device,
    )
}

/// Features of a closed normalised equidistant curve of [`CURVE_POINTS`] points.
pub fn closed_features(points: &[[f64; 2]]) -> Vec<f32> {
    let mut f = vec![0.0; CURVE_CHANNELS * CURVE_POINTS];
    curve_features(points, true, &mut f);
    f
}

/// Features of an open normalised equidistant curve of [`CURVE_POINTS`] points.
pub fn open_features(points: &[[f64; 2]]) -> Vec<f32> {
    let mut f = vec![0.0; CURVE_CHANNELS * CURVE_POINTS];
    curve_features(points, false, &mut f);
    f
}

/// Range of arc fractions for partial curves in training.
pub const PARTIAL_RANGE: (f64, f64) = (0.3, 1.0);

/// One training batch: mechanisms, their augmented full curves and random partial arcs.
pub struct TrainingBatch {
    /// Mechanisms.
    pub graphs: GraphBatch,
    /// Full curve features.
    pub full: Tensor<3>,
    /// Partial curve features.
    pub partial: Tensor<3>,
}

/// Builds the batch of atlas rows `indices`; augmentation is seeded per row by
/// `(seed, salt, position)` so a batch is the same whatever the thread count.
pub fn training_batch(
    atlas: &Atlas,
    indices: &[usize],
    seed: u64,
    salt: u64,
    device: &Device,
) -> TrainingBatch {
    let rows: Vec<(Graph, Vec<f32>, Vec<f32>)> = indices
        .par_iter()
        .enumerate()
        .map(|(k, &index)| {
            let mut rng = ChaCha8Rng::seed_from_u64(
                seed ^ salt.wrapping_mul(0x9E37_79B9_7F4A_7C15)
                    ^ (k as u64).wrapping_mul(0xD1B5_4A32_D192_ED03),
            );
            let full = augment_closed(&atlas.curve(index), &mut rng);
            let fraction = rng.random_range(PARTIAL_RANGE.0..=PARTIAL_RANGE.1);
            let start = rng.random_range(0..full.len());
            let partial = partial_arc(&full, start, fraction);
            (
                atlas_graph(atlas, index),
                closed_features(&full),
                open_features(&partial),
            )
        })
        .collect();
    let mut graphs = Vec::with_capacity(rows.len());
    let mut full = Vec::with_capacity(rows.len());
    let mut partial = Vec::with_capacity(rows.len());
    for (graph, f, p) in rows {
        graphs.push(graph);
        full.push(f);
        partial.push(p);
    }
    TrainingBatch {
        graphs: graph_batch(&graphs, device),
        full: curve_tensor(&full, device),
        partial: curve_tensor(&partial, device),
    }
}

/// The atlas curve of `index` as `f64` points.
pub fn atlas_curve_f64(atlas: &Atlas, index: usize) -> Vec<[f64; 2]> {
    atlas
        .curve(index)
        .iter()
        .map(|p| [f64::from(p[0]), f64::from(p[1])])
        .collect()
}
