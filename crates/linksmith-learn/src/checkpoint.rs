//! Model directories: `config.json` + `model.safetensors`, written atomically.

use std::path::{Path, PathBuf};

use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::{Device, Tensor, TensorData};

use crate::batch::{atlas_graph, closed_features, curve_tensor, graph_batch, open_features};
use crate::features::{CURVE_CHANNELS, CURVE_POINTS, Graph, normalized, resample, variant};
use crate::model::{ClipModel, ModelConfig, l2_normalize};
use crate::{Error, Result};

/// Model configuration file name.
pub const CONFIG_FILE: &str = "config.json";
/// Weights file name.
pub const WEIGHTS_FILE: &str = "model.safetensors";

/// Writes `bytes` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = temp_path(path);
    std::fs::write(&tmp, bytes).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Saves `model` and `config` into `dir` (created if needed), atomically per file.
pub fn save_model(dir: &Path, config: &ModelConfig, model: &ClipModel) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let weights = dir.join(WEIGHTS_FILE);
    let tmp = temp_path(&weights);
    let mut store = SafetensorsStore::from_file(&tmp).overwrite(true);
    model
        .save_into(&mut store)
        .map_err(|e| Error::Model(format!("cannot write {}: {e}", tmp.display())))?;
    std::fs::rename(&tmp, &weights).map_err(|e| Error::io(&weights, e))?;
    let json = serde_json::to_vec_pretty(config).expect("config serialises");
    write_atomic(&dir.join(CONFIG_FILE), &json)
}

/// Parses and checks a model configuration; `source` names it in errors.
fn parse_config(json: &[u8], source: &str) -> Result<ModelConfig> {
    let config: ModelConfig =
        serde_json::from_slice(json).map_err(|e| Error::Model(format!("{source}: {e}")))?;
    config
        .validate()
        .map_err(|e| Error::Model(format!("{source}: {e}")))?;
    Ok(config)
}

/// Builds the model of `config` on `device` and fills it from `store`; `source` names the
/// weights in errors.
fn model_from_store(
    config: &ModelConfig,
    mut store: SafetensorsStore,
    source: &str,
    device: &Device,
) -> Result<ClipModel> {
    let mut model = ClipModel::new(config, device);
    let result = model
        .load_from(&mut store)
        .map_err(|e| Error::Model(format!("cannot read {source}: {e}")))?;
    if !result.missing.is_empty() {
        return Err(Error::Model(format!(
            "{source} lacks tensors the configuration needs: {:?}",
            result.missing
        )));
    }
    Ok(model)
}

/// Reads the configuration of the model in `dir`.
pub fn read_config(dir: &Path) -> Result<ModelConfig> {
    let path = dir.join(CONFIG_FILE);
    let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
    parse_config(&bytes, &path.display().to_string())
}

/// Loads weights from `dir` into a model built from its config on `device`.
pub fn load_model(dir: &Path, device: &Device) -> Result<(ModelConfig, ClipModel)> {
    let config = read_config(dir)?;
    let path = dir.join(WEIGHTS_FILE);
    if !path.exists() {
        return Err(Error::Model(format!("{} is missing", path.display())));
    }
    let store = SafetensorsStore::from_file(&path);
    let model = model_from_store(&config, store, &path.display().to_string(), device)?;
    Ok((config, model))
}

/// A fingerprint of model weights (FNV-1a 64 of the safetensors bytes): names the index
/// built with them.
pub fn fingerprint_bytes(weights: &[u8]) -> String {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in weights {
        hash ^= u64::from(b);
        hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{hash:016x}")
}

/// The fingerprint of the weights in a model directory.
pub fn model_fingerprint(model_dir: &Path) -> Result<String> {
    let path = model_dir.join(WEIGHTS_FILE);
    let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
    Ok(fingerprint_bytes(&bytes))
}

/// A trained model ready for inference (no autodiff).
#[derive(Debug)]
pub struct Encoder {
    /// Its configuration.
    pub config: ModelConfig,
    model: ClipModel,
    device: Device,
}

/// Rows per inference batch.
const INFERENCE_BATCH: usize = 512;

impl Encoder {
    /// Loads the model in `dir` onto the CPU backend.
    pub fn load(dir: &Path) -> Result<Encoder> {
        let device = crate::cpu_device();
        let (config, model) = load_model(dir, &device)?;
        Ok(Encoder {
            config,
            model,
            device,
        })
    }

    /// Loads a model from its config JSON and safetensors bytes (a model built into the
    /// binary).
    pub fn from_bytes(config_json: &[u8], weights: &[u8]) -> Result<Encoder> {
        let config = parse_config(config_json, "the model config")?;
        let device = crate::cpu_device();
        let store = SafetensorsStore::from_bytes(Some(weights.to_vec()));
        let model = model_from_store(&config, store, "the model weights", &device)?;
        Ok(Encoder {
            config,
            model,
            device,
        })
    }

    /// Embedding dimension.
    pub fn dim(&self) -> usize {
        self.config.embedding
    }

    /// Unit embeddings of atlas mechanisms, row-major `[indices.len() * dim]`.
    pub fn embed_mechanisms(&self, atlas: &linksmith_atlas::Atlas, indices: &[usize]) -> Vec<f32> {
        let mut out = Vec::with_capacity(indices.len() * self.dim());
        for chunk in indices.chunks(INFERENCE_BATCH) {
            let graphs: Vec<Graph> = chunk.iter().map(|&i| atlas_graph(atlas, i)).collect();
            out.extend(self.embed_graphs(&graphs));
        }
        out
    }

    /// Unit embeddings of graphs.
    pub fn embed_graphs(&self, graphs: &[Graph]) -> Vec<f32> {
        let batch = graph_batch(graphs, &self.device);
        to_vec(l2_normalize(self.model.graph.forward(&batch)))
    }

    /// Query embeddings of `curve` (resampled and normalised here; closed: full encoder,
    /// open: partial encoder) for both traversal directions and, when `allow_mirror`, their
    /// mirror images, row by row, with the mirrored flag of each row.
    pub fn embed_query(
        &self,
        curve: &[[f64; 2]],
        closed: bool,
        allow_mirror: bool,
    ) -> (Vec<f32>, Vec<bool>) {
        let resampled = resample(curve, CURVE_POINTS, closed);
        let base = normalized(&resampled).unwrap_or(resampled);
        let mut variants = Vec::new();
        let mut mirrored = Vec::new();
        for mirror in [false, true] {
            if mirror && !allow_mirror {
                continue;
            }
            for reversed in [false, true] {
                variants.push(variant(&base, reversed, mirror));
                mirrored.push(mirror);
            }
        }
        let embeddings = if closed {
            self.embed_full(&variants)
        } else {
            self.embed_partial(&variants)
        };
        (embeddings, mirrored)
    }

    /// Unit embeddings of closed normalised curves of [`CURVE_POINTS`] points.
    pub fn embed_full(&self, curves: &[Vec<[f64; 2]>]) -> Vec<f32> {
        let rows: Vec<Vec<f32>> = curves.iter().map(|c| closed_features(c)).collect();
        self.embed_rows(&rows, true)
    }

    /// Unit embeddings of open normalised curves of [`CURVE_POINTS`] points.
    pub fn embed_partial(&self, curves: &[Vec<[f64; 2]>]) -> Vec<f32> {
        let rows: Vec<Vec<f32>> = curves.iter().map(|c| open_features(c)).collect();
        self.embed_rows(&rows, false)
    }

    fn embed_rows(&self, rows: &[Vec<f32>], full: bool) -> Vec<f32> {
        let mut out = Vec::with_capacity(rows.len() * self.dim());
        for chunk in rows.chunks(INFERENCE_BATCH) {
            debug_assert!(
                chunk
                    .iter()
                    .all(|r| r.len() == CURVE_CHANNELS * CURVE_POINTS)
            );
            let x = curve_tensor(chunk, &self.device);
            let e = if full {
                self.model.full.forward(x)
            } else {
                self.model.partial.forward(x)
            };
            out.extend(to_vec(l2_normalize(e)));
        }
        out
    }
}

fn to_vec(t: Tensor<2>) -> Vec<f32> {
    let data: TensorData = t.into_data();
    data.try_into_vec::<f32>().expect("f32 embeddings")
}
