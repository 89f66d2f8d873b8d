//! `linksmith train`: train the contrastive retrieval model on an atlas.

use std::path::PathBuf;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use linksmith_learn::model::{Arch, ModelConfig};
use linksmith_learn::train::{TrainEvent, TrainOptions, train};

use crate::cmd::synth::open_atlas;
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
    let atlas = open_atlas(args.atlas.as_deref(), 1_000_000)?;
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
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} train [{bar:30}] {pos}/{len} steps {msg} ({per_sec}, eta {eta})",
        )
        .unwrap()
        .progress_chars("=> "),
    );
    let smoothed = std::cell::Cell::new(f64::NAN);
    let progress = |event: TrainEvent| {
        match event {
        TrainEvent::Start {
            step,
            total,
            graph_params,
            params,
        } => {
            bar.set_length(total as u64);
            bar.set_position(step as u64);
            bar.reset_eta();
            bar.suspend(|| eprintln!(
                "{} model: {params} parameters ({graph_params} in the graph encoder); {} steps{}",
                config.arch,
                total,
                if step > 0 {
                    format!(", resuming at step {step}")
                } else {
                    String::new()
                }
            ));
        }
        TrainEvent::Step { step, loss, .. } => {
            let s = smoothed.get();
            let s = if s.is_nan() { loss } else { 0.98 * s + 0.02 * loss };
            smoothed.set(s);
            bar.set_position(step as u64);
            bar.set_message(format!("loss {s:.3}"));
        }
        TrainEvent::Validated(v) => bar.suspend(|| eprintln!(
            "step {} (epoch {:.2}): train {:.3}, val CLIP(full,mech) {:.3}, CLIP(partial,full) {:.3}, recall@1/@10 full {:.3}/{:.3} partial {:.3}/{:.3}",
            v.step,
            v.epoch,
            v.train_loss,
            v.clip_full_mechanism,
            v.clip_partial_full,
            v.recall_full_at_1,
            v.recall_full_at_10,
            v.recall_partial_at_1,
            v.recall_partial_at_10
        )),
        TrainEvent::Saved { .. } => {}
    }
    };
    let summary = train(
        &atlas,
        &args.out,
        &config,
        &options,
        &progress,
        cancel_flag(),
    )
    .with_context(|| format!("training into {} failed", args.out.display()))?;
    bar.finish_and_clear();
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
