//! `linksmith index`: precompute the learned model's embeddings of every atlas mechanism.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use linksmith_app::retrievers::{build_index_with_progress, load_model};
use linksmith_learn::index::{IndexOptions, default_index_dir};
use linksmith_learn::{IndexDtype, IndexSource};

use crate::progress::Bars;
use crate::progress::open_atlas;
use crate::util::{cancel_flag, print_json};

#[derive(clap::Args)]
pub struct Args {
    /// Atlas directory (default: the default atlas).
    #[arg(long)]
    atlas: Option<PathBuf>,
    /// Model directory (default: the model built into linksmith).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Index directory (default: embeddings-<model fingerprint> inside the atlas directory,
    /// where the learned retriever looks for it).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Storage type: f16 (half the size) or f32.
    #[arg(long, default_value = "f16")]
    dtype: IndexDtype,
    /// What to embed: `curve` (the full-curve encoder on each stored curve; where the
    /// retriever looks by default) or `mechanism` (the mechanism encoder, the paper's index;
    /// give it to `synth --index`).
    #[arg(long, default_value = "curve")]
    source: IndexSource,
    /// Print a summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let atlas = open_atlas(
        args.atlas.as_deref(),
        linksmith_app::atlas::DEFAULT_ATLAS_SIZE,
    )?;
    let model = load_model(args.model.as_deref())?;
    let out = args
        .out
        .unwrap_or_else(|| default_index_dir(atlas.dir(), &model.fingerprint, args.source));
    let started = Instant::now();
    let bars = Bars::default();
    build_index_with_progress(
        &atlas,
        &model,
        &out,
        IndexOptions {
            dtype: args.dtype,
            source: args.source,
        },
        &|event| bars.draw(event),
        cancel_flag(),
    )
    .with_context(|| format!("cannot build the index in {}", out.display()))?;
    bars.finish();
    let seconds = started.elapsed().as_secs_f64();
    eprintln!(
        "indexed {} mechanisms in {seconds:.1} s into {}",
        atlas.len(),
        out.display()
    );
    if args.json {
        print_json(&serde_json::json!({
            "index": out,
            "count": atlas.len(),
            "dim": model.encoder.dim(),
            "dtype": args.dtype,
            "source": args.source,
            "seconds": seconds,
            "seconds_per_million": seconds * 1e6 / atlas.len().max(1) as f64,
        }))?;
    }
    Ok(())
}
