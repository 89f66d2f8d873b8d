//! Times forward+backward of each encoder on a synthetic batch (development aid).
use std::time::Instant;

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use burn::tensor::{Distribution, Tensor};
use linksmith_learn::features::{CURVE_CHANNELS, CURVE_POINTS, MAX_NODES, NODE_FEATURES};
use linksmith_learn::model::{Arch, ClipModel, GraphBatch, ModelConfig};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let b: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(256);
    let arch: Arch = args
        .get(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(Arch::Ghop);
    let device = linksmith_learn::cpu_device().autodiff();
    let config = ModelConfig {
        arch,
        ..ModelConfig::default()
    };
    let model = ClipModel::new(&config, &device);
    let curves = Tensor::<3>::random(
        [b, CURVE_CHANNELS, CURVE_POINTS],
        Distribution::Default,
        &device,
    );
    let graphs = GraphBatch {
        nodes: Tensor::random(
            [b, MAX_NODES, NODE_FEATURES],
            Distribution::Default,
            &device,
        ),
        adjacency: Tensor::<3>::random([b, MAX_NODES, MAX_NODES], Distribution::Default, &device)
            .greater_elem(0.8)
            .float(),
        normalized: Tensor::random([b, MAX_NODES, MAX_NODES], Distribution::Default, &device),
        mask: Tensor::ones([b, MAX_NODES, 1], &device),
    };
    for round in 0..3 {
        let t = Instant::now();
        let e = model.full.forward(curves.clone());
        let _ = e.sum().backward();
        let curve_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let e = model.graph.forward(&graphs);
        let fwd = t.elapsed().as_secs_f64();
        let _ = e.sum().backward();
        let graph_s = t.elapsed().as_secs_f64();
        println!(
            "round {round}: curve fwd+bwd {curve_s:.3} s, graph fwd {fwd:.3} fwd+bwd {graph_s:.3} s"
        );
    }
}
