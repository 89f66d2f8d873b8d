//! Learned retrieval (the paper's section 3.1): a contrastive embedding of mechanisms and
//! curves, trained on the atlas, and the retriever that searches it.
//!
//! This crate owns the model ([`model`]: GHop and the GCN/GIN baselines over dense padded
//! mechanism graphs, 1-D convolutional encoders for full and partial curves), its inputs
//! ([`features`], [`batch`]), training ([`train`]), model directories ([`checkpoint`]), the
//! precomputed embedding index ([`index`]), its approximate-nearest-neighbour graph ([`ann`]:
//! an HNSW index through USearch with the `ann` feature) and [`LearnedRetriever`], an
//! implementation of `linksmith_retrieve::Retriever`. It reads the atlas through its public
//! API only.
//!
//! Everything runs on burn's pure-Rust `flex` CPU backend; the `cuda` feature adds burn's
//! CUDA backend for training the paper-sized model on a GPU. The `ann` feature builds
//! USearch's C++ library for `ann::AnnIndex` (off by default).

#![deny(missing_docs)]

pub mod ann;
pub mod batch;
pub mod checkpoint;
pub mod features;
pub mod index;
pub mod model;
mod retriever;
pub mod train;

use std::path::{Path, PathBuf};

pub use checkpoint::Encoder;
pub use index::{EmbeddingIndex, IndexDtype, IndexSource};
pub use model::{Arch, ModelConfig};
pub use retriever::LearnedRetriever;
pub use train::{TrainEvent, TrainOptions, Validation};

/// Errors of this crate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A model directory, configuration or training setting is unusable.
    #[error("{0}")]
    Model(String),
    /// An embedding index is unusable or does not match its atlas/model.
    #[error("{0}")]
    Index(String),
    /// There is no ANN index (header or graph file) at `path`.
    #[error(
        "no ANN index at {path}: build it with `linksmith index --ann` (a binary built with the `ann` feature)"
    )]
    AnnMissing {
        /// The missing file.
        path: PathBuf,
    },
    /// An ANN index was built from another embedding index than the one it is opened with.
    #[error(
        "{}: an ANN index built for {what} {ann}, but the embedding index has {index}; rebuild it with `linksmith index --ann`",
        .header.as_ref().map_or_else(|| "an unsaved ANN index".into(), |p| p.display().to_string())
    )]
    AnnMismatch {
        /// The ANN header (`None`: an index built in memory and not saved).
        header: Option<PathBuf>,
        /// What differs ("rows", "model fingerprint", "embedding dtype", ...).
        what: &'static str,
        /// The ANN file's value.
        ann: String,
        /// The embedding index's value.
        index: String,
    },
    /// An ANN file is unreadable, or USearch failed on it.
    #[error("{path}: {message}")]
    Ann {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl Error {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Error {
        Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Result with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The CPU device (burn's `flex` backend), used for inference.
pub fn cpu_device() -> burn::tensor::Device {
    burn::tensor::Device::flex()
}

/// The device training runs on: burn's default device (a GPU first) when built with the
/// `cuda` feature, else the CPU.
pub fn training_device() -> burn::tensor::Device {
    #[cfg(feature = "cuda")]
    {
        burn::tensor::Device::default()
    }
    #[cfg(not(feature = "cuda"))]
    {
        cpu_device()
    }
}
