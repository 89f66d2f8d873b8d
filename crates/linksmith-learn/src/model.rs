//! The contrastive model: a mechanism (graph) encoder and two curve encoders mapping into
//! one unit-norm embedding space.
//!
//! Graphs are dense and padded ([`crate::features::MAX_NODES`] nodes), so every layer is a
//! batched matrix product and autodiff needs no gather/scatter. Padding rows are zeroed
//! after every layer and excluded from pooling.

use burn::module::Module;
use burn::nn::conv::{Conv1d, Conv1dConfig};
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::activation::{elu, leaky_relu, log_softmax, relu, softmax};
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::features::{CURVE_CHANNELS, MAX_NODES, NODE_FEATURES};

/// Graph encoder architecture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Arch {
    /// GIN layers followed by hop attention (the paper's GHop).
    Ghop,
    /// Graph convolution (symmetric-normalised adjacency with self loops), last layer pooled.
    Gcn,
    /// Graph isomorphism network (sum aggregation, eps 0), last layer pooled.
    Gin,
}

impl std::str::FromStr for Arch {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "ghop" => Ok(Arch::Ghop),
            "gcn" => Ok(Arch::Gcn),
            "gin" => Ok(Arch::Gin),
            other => Err(format!("unknown architecture {other:?} (ghop, gcn or gin)")),
        }
    }
}

impl std::fmt::Display for Arch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Arch::Ghop => "ghop",
            Arch::Gcn => "gcn",
            Arch::Gin => "gin",
        })
    }
}

/// Sizes of the model (saved beside the weights as JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Graph encoder architecture.
    pub arch: Arch,
    /// Graph encoder width.
    pub hidden: usize,
    /// Message-passing layers.
    pub layers: usize,
    /// Attention heads (GAT and hop attention).
    pub heads: usize,
    /// Curve encoder width (channels of its last convolution).
    pub curve_width: usize,
    /// Embedding dimension.
    pub embedding: usize,
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            arch: Arch::Ghop,
            hidden: 128,
            layers: 4,
            heads: 4,
            curve_width: 128,
            embedding: 128,
        }
    }
}

impl ModelConfig {
    /// Checks the sizes fit together.
    pub fn validate(&self) -> Result<(), String> {
        if self.hidden == 0 || self.layers == 0 || self.embedding == 0 || self.curve_width < 4 {
            return Err("hidden, layers, embedding must be positive and curve_width >= 4".into());
        }
        if self.heads == 0 || !self.hidden.is_multiple_of(self.heads) {
            return Err(format!(
                "hidden ({}) must be a multiple of heads ({})",
                self.hidden, self.heads
            ));
        }
        Ok(())
    }

    /// The same configuration for a baseline `arch`, its width raised until its parameter
    /// count reaches this configuration's (the paper's ablation compares equal sizes).
    pub fn matched(&self, arch: Arch, device: &Device) -> ModelConfig {
        let target = GraphEncoder::new(self, device).num_params();
        let mut config = ModelConfig {
            arch,
            ..self.clone()
        };
        if arch == self.arch {
            return config;
        }
        while GraphEncoder::new(&config, device).num_params() < target {
            config.hidden += self.heads;
        }
        config
    }
}

/// Dense padded graph batch: nodes `[B, N, F]`, adjacency `[B, N, N]`, GCN-normalised
/// adjacency with self loops `[B, N, N]`, node mask `[B, N, 1]`.
#[derive(Debug, Clone)]
pub struct GraphBatch {
    /// Node features.
    pub nodes: Tensor<3>,
    /// 0/1 adjacency, no self loops.
    pub adjacency: Tensor<3>,
    /// `D^-1/2 (A + I) D^-1/2`.
    pub normalized: Tensor<3>,
    /// 1 on real joints.
    pub mask: Tensor<3>,
}

/// Two-layer perceptron of a GIN/GCN layer.
#[derive(Module, Debug)]
struct Mlp {
    first: Linear,
    second: Linear,
    norm: LayerNorm,
}

impl Mlp {
    fn new(width: usize, device: &Device) -> Self {
        Mlp {
            first: LinearConfig::new(width, width).init(device),
            second: LinearConfig::new(width, width).init(device),
            norm: LayerNormConfig::new(width).init(device),
        }
    }

    fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        relu(
            self.norm
                .forward(self.second.forward(relu(self.first.forward(x)))),
        )
    }
}

/// One multi-head graph attention convolution over the concatenated layer outputs.
#[derive(Module, Debug)]
struct GraphAttention {
    project: Linear,
    source: Linear,
    destination: Linear,
    heads: usize,
}

/// Hop attention: per node, the GAT output queries the stack of layer outputs.
#[derive(Module, Debug)]
struct HopAttention {
    gat: GraphAttention,
    query: Linear,
    key: Linear,
    value: Linear,
    output: Linear,
    heads: usize,
}

/// The mechanism encoder.
#[derive(Module, Debug)]
pub struct GraphEncoder {
    input: Linear,
    layers: Vec<Mlp>,
    hop: Option<HopAttention>,
    readout: Linear,
    normalized_aggregation: bool,
}

impl GraphEncoder {
    /// A freshly initialised encoder.
    pub fn new(config: &ModelConfig, device: &Device) -> Self {
        let h = config.hidden;
        let k = config.layers;
        let hop = (config.arch == Arch::Ghop).then(|| {
            let g = config.heads;
            HopAttention {
                gat: GraphAttention {
                    project: LinearConfig::new(k * h, h).with_bias(false).init(device),
                    source: LinearConfig::new(h / g, 1).with_bias(false).init(device),
                    destination: LinearConfig::new(h / g, 1).with_bias(false).init(device),
                    heads: g,
                },
                query: LinearConfig::new(h, h).init(device),
                key: LinearConfig::new(h, h).init(device),
                value: LinearConfig::new(h, h).init(device),
                output: LinearConfig::new(h, h).init(device),
                heads: g,
            }
        });
        GraphEncoder {
            input: LinearConfig::new(NODE_FEATURES, h).init(device),
            layers: (0..k).map(|_| Mlp::new(h, device)).collect(),
            hop,
            readout: LinearConfig::new(2 * h, config.embedding).init(device),
            normalized_aggregation: config.arch == Arch::Gcn,
        }
    }

    /// Unnormalised embeddings `[B, E]`.
    pub fn forward(&self, batch: &GraphBatch) -> Tensor<2> {
        let mask = batch.mask.clone();
        let mut h = self.input.forward(batch.nodes.clone()) * mask.clone();
        let mut outputs = Vec::with_capacity(self.layers.len());
        for layer in &self.layers {
            let aggregated = if self.normalized_aggregation {
                batch.normalized.clone().matmul(h.clone())
            } else {
                h.clone() + batch.adjacency.clone().matmul(h.clone())
            };
            h = layer.forward(aggregated) * mask.clone();
            outputs.push(h.clone());
        }
        let node = match &self.hop {
            Some(hop) => hop.forward(&outputs, batch) * mask.clone(),
            None => h,
        };
        // Masked mean over joints, beside the target joint's own features: the curve is
        // that joint's path, and a plain mean dilutes it among up to 20 joints.
        let count = mask.clone().sum_dim(1).clamp_min(1.0);
        let mean = (node.clone().sum_dim(1) / count).squeeze_dim::<2>(1);
        let [b, _, _] = batch.nodes.dims();
        let target_flag = batch
            .nodes
            .clone()
            .narrow(2, 2, 1)
            .reshape([b, MAX_NODES, 1]);
        let target = (node * target_flag).sum_dim(1).squeeze_dim::<2>(1);
        self.readout.forward(Tensor::cat(vec![mean, target], 1))
    }
}

impl HopAttention {
    fn forward(&self, outputs: &[Tensor<3>], batch: &GraphBatch) -> Tensor<3> {
        let [b, n, h] = outputs[0].dims();
        let k = outputs.len();
        let g = self.heads;
        let d = h / g;
        // GAT over the concatenated layer outputs.
        let concat = Tensor::cat(outputs.to_vec(), 2);
        let projected = self.gat.project.forward(concat).reshape([b, n, g, d]);
        let source = self
            .gat
            .source
            .forward(projected.clone())
            .reshape([b, n, g]);
        let destination = self
            .gat
            .destination
            .forward(projected.clone())
            .reshape([b, n, g]);
        // scores[b, g, v, u] = leaky(dst_v + src_u) where u is v or a neighbour of v.
        let dst = destination.swap_dims(1, 2).reshape([b, g, n, 1]);
        let src = source.swap_dims(1, 2).reshape([b, g, 1, n]);
        let scores = leaky_relu(dst + src, 0.2);
        let eye = Tensor::<2>::eye(n, &scores.device()).reshape([1, n, n]);
        let allowed = (batch.adjacency.clone() + eye).clamp_max(1.0);
        let additive = (allowed - 1.0).mul_scalar(1e9).reshape([b, 1, n, n]);
        let alpha = softmax(scores + additive, 3);
        let values = projected.swap_dims(1, 2); // [b, g, n, d]
        let gat = elu(alpha.matmul(values), 1.0)
            .swap_dims(1, 2)
            .reshape([b, n, h]);
        // Dot-product attention of the GAT output over the K layer outputs of the node.
        let stack = Tensor::stack::<4>(outputs.to_vec(), 2); // [b, n, k, h]
        // Tiny per-node products (K keys of H/G values) as broadcast multiply-and-sum:
        // far cheaper in the backward pass than millions of 1 x d matrix products.
        let q = self.query.forward(gat).reshape([b * n, 1, g, d]);
        let keys = self.key.forward(stack.clone()).reshape([b * n, k, g, d]);
        let values = self.value.forward(stack).reshape([b * n, k, g, d]);
        let scores = (q * keys).sum_dim(3).div_scalar((d as f64).sqrt()); // [bn, k, g, 1]
        let weights = softmax(scores, 1);
        let attended = (weights * values).sum_dim(1).reshape([b, n, h]);
        self.output.forward(attended)
    }
}

/// A 1-D convolution with its own padding (circular for closed curves).
#[derive(Module, Debug)]
struct CurveConv {
    conv: Conv1d,
    norm: LayerNorm,
    pad: usize,
}

/// Curve encoder: strided 1-D convolutions over the per-point features, mean+max pooled.
#[derive(Module, Debug)]
pub struct CurveEncoder {
    convs: Vec<CurveConv>,
    hidden: Linear,
    output: Linear,
    circular: bool,
}

impl CurveEncoder {
    /// A freshly initialised encoder; `circular` pads cyclically (closed curves).
    pub fn new(config: &ModelConfig, circular: bool, device: &Device) -> Self {
        let w = config.curve_width;
        // (in, out, kernel, stride)
        let plan = [
            (CURVE_CHANNELS, w / 4, 5, 2),
            (w / 4, w / 2, 5, 2),
            (w / 2, w, 5, 2),
            (w, w, 3, 1),
        ];
        let convs = plan
            .iter()
            .map(|&(cin, cout, kernel, stride)| CurveConv {
                conv: Conv1dConfig::new(cin, cout, kernel)
                    .with_stride(stride)
                    .init(device),
                norm: LayerNormConfig::new(cout).init(device),
                pad: kernel / 2,
            })
            .collect();
        CurveEncoder {
            convs,
            hidden: LinearConfig::new(2 * w, w).init(device),
            output: LinearConfig::new(w, config.embedding).init(device),
            circular,
        }
    }

    /// Unnormalised embeddings `[B, E]` of curve features `[B, C, L]`.
    pub fn forward(&self, features: Tensor<3>) -> Tensor<2> {
        let mut x = features;
        for layer in &self.convs {
            let [b, c, l] = x.dims();
            let p = layer.pad;
            let padded = if self.circular {
                Tensor::cat(
                    vec![x.clone().narrow(2, l - p, p), x.clone(), x.narrow(2, 0, p)],
                    2,
                )
            } else {
                let zeros = Tensor::<3>::zeros([b, c, p], &x.device());
                Tensor::cat(vec![zeros.clone(), x, zeros], 2)
            };
            let y = layer.conv.forward(padded); // [b, c', l']
            // LayerNorm over channels: move them last and back.
            x = relu(layer.norm.forward(y.swap_dims(1, 2))).swap_dims(1, 2);
        }
        let mean = x.clone().mean_dim(2).squeeze_dim::<2>(2);
        let max = x.max_dim(2).squeeze_dim::<2>(2);
        let pooled = Tensor::cat(vec![mean, max], 1);
        self.output.forward(relu(self.hidden.forward(pooled)))
    }
}

/// The three encoders trained together.
#[derive(Module, Debug)]
pub struct ClipModel {
    /// Mechanism encoder.
    pub graph: GraphEncoder,
    /// Full (closed) curve encoder.
    pub full: CurveEncoder,
    /// Partial (open) curve encoder.
    pub partial: CurveEncoder,
}

impl ClipModel {
    /// A freshly initialised model (seed the device first for reproducibility).
    pub fn new(config: &ModelConfig, device: &Device) -> Self {
        ClipModel {
            graph: GraphEncoder::new(config, device),
            full: CurveEncoder::new(config, true, device),
            partial: CurveEncoder::new(config, false, device),
        }
    }
}

/// Rows scaled to unit length.
pub fn l2_normalize(x: Tensor<2>) -> Tensor<2> {
    let norm = x.clone().powf_scalar(2.0).sum_dim(1).sqrt().clamp_min(1e-8);
    x / norm
}

/// Symmetric CLIP loss of two batches of unit embeddings matched row by row.
pub fn clip_loss(a: Tensor<2>, b: Tensor<2>, temperature: f64) -> Tensor<1> {
    let [n, _] = a.dims();
    let logits = a.matmul(b.transpose()).div_scalar(temperature);
    let eye = Tensor::<2>::eye(n, &logits.device());
    let rows = log_softmax(logits.clone(), 1) * eye.clone();
    let columns = log_softmax(logits, 0) * eye;
    (rows.sum() + columns.sum()).div_scalar(-2.0 * n as f64)
}
