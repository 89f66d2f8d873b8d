//! `linksmith train`: train the contrastive retrieval model on an atlas.

use std::path::PathBuf;

use anyhow::Context;
use linksmith_app::training::train_model;
use linksmith_learn::model::{Arch, ModelConfig};
use linksmith_learn::train::TrainOptions;

use crate::progress::{Bars, open_atlas};
use crate::util::{cancel_flag, print_json};

#[derive(clap::Args)]
pub struct Args {
    /// Atlas directory (default: the default atlas, built on first use).
    #[arg(long)]
    atlas: Option<PathBuf>,
    /// Model directory to write (resumes the run found there).
    #[arg(long)]
    out: PathBuf,
    /// Graph encoder: ghop, gcn or gin.
    #[arg(long, default_value = "ghop")]
    arch: Arch,
    /// Give a gcn/gin baseline the parameter count of the ghop model of these sizes.
    #[arg(long)]
    match_params: bool,
    /// Passes over the training split.
    #[arg(long, default_value_t = 4)]
    epochs: usize,
    /// Rows per step.
    #[arg(long, default_value_t = 256)]
    batch: usize,
    /// Graph encoder width.
    #[arg(long, default_value_t = 128)]
    hidden: usize,
    /// Message-passing layers.
    #[arg(long, default_value_t = 4)]
    layers: usize,
    /// Attention heads.
    #[arg(long, default_value_t = 4)]
    heads: usize,
    /// Curve encoder width.
    #[arg(long, default_value_t = 128)]
    curve_width: usize,
    /// Embedding dimension.
    #[arg(long, default_value_t = 128)]
    embedding: usize,
    /// Peak learning rate (AdamW, warm-up then cosine decay).
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Train on at most this many rows of the training split.
    #[arg(long)]
    train_rows: Option<usize>,
    /// Validation rows.
    #[arg(long, default_value_t = 2048)]
    validation_rows: usize,
    /// Also validate every this many steps (0: once per epoch).
    #[arg(long, default_value_t = 0)]
    validate_every: usize,
    /// Checkpoint every this many steps.
    #[arg(long, default_value_t = 250)]
    checkpoint_every: usize,
    /// Print the final validation as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let atlas = open_atlas(
        args.atlas.as_deref(),
        linksmith_app::atlas::DEFAULT_ATLAS_SIZE,
    )?;
    let ghop = ModelConfig {
        arch: Arch::Ghop,
        hidden: args.hidden,
        layers: args.layers,
        heads: args.heads,
        curve_width: args.curve_width,
        embedding: args.embedding,
    };
    ghop.validate().map_err(anyhow::Error::msg)?;
    let config = if args.match_params {
        ghop.matched(args.arch, &linksmith_learn::cpu_device())
    } else {
        ModelConfig {
            arch: args.arch,
            ..ghop
        }
    };
    let options = TrainOptions {
        epochs: args.epochs,
        batch: args.batch,
        learning_rate: args.lr,
        seed: args.seed,
        train_rows: args.train_rows,
        validation_rows: args.validation_rows,
        validate_every: args.validate_every,
        checkpoint_every: args.checkpoint_every,
        ..TrainOptions::default()
    };
    let bars = Bars::default();
    let summary = train_model(
        &atlas,
        &args.out,
        &config,
        &options,
        &|event| bars.draw(event),
        cancel_flag(),
    )
    .with_context(|| format!("training into {} failed", args.out.display()))?;
    bars.finish();
    if !summary.finished {
        eprintln!(
            "stopped at step {}; run the same command again to resume",
            summary.steps
        );
    } else {
        eprintln!("model written to {}", args.out.display());
    }
    if args.json {
        print_json(&serde_json::json!({
            "out": args.out,
            "steps": summary.steps,
            "finished": summary.finished,
            "config": config,
            "last_validation": summary.last,
        }))?;
    }
    Ok(())
}
