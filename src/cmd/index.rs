//! `linksmith index`: precompute the learned model's embeddings of every atlas mechanism, or
//! (`--ann`) the ANN graph of an embedding index.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use linksmith_app::Location;
use linksmith_app::retrievers::{
    build_ann_with_progress, build_index_shard, build_index_with_progress, load_model,
    merge_index_shards, require_ann,
};
use linksmith_atlas::ShardSpec;
use linksmith_learn::ann::{AnnOptions, AnnQuantization};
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
    /// With --shard, an object-store URL is written locally and uploaded.
    #[arg(long)]
    out: Option<Location>,
    /// Storage type: f16 (half the size) or f32.
    #[arg(long, default_value = "f16")]
    dtype: IndexDtype,
    /// What to embed: `curve` (the full-curve encoder on each stored curve; where the
    /// retriever looks by default) or `mechanism` (the mechanism encoder, the paper's index;
    /// give it to `synth --index`).
    #[arg(long, default_value = "curve")]
    source: IndexSource,
    /// Embed only shard I of N (1-based) of the atlas's rows (whole batches of 8192) into
    /// --out (required with it); `index --merge` joins the shards.
    #[arg(long, value_name = "I/N", requires = "out")]
    shard: Option<ShardSpec>,
    /// Join index shards (`index --shard I/N --out SHARD`, any order) into --out (default:
    /// where the learned retriever looks); the bytes one whole `index` writes.
    #[arg(long, num_args = 1.., value_name = "SHARD", conflicts_with = "shard")]
    merge: Vec<Location>,
    /// Build the ANN graph (HNSW, USearch) of an existing embedding index instead, for
    /// `synth --ann`; needs a linksmith built with the `ann` feature.
    #[arg(long, conflicts_with_all = ["shard", "merge", "out"])]
    ann: bool,
    /// With --ann: the embedding index (default: the one the learned retriever uses for
    /// --atlas, --model and --source).
    #[arg(long, requires = "ann")]
    index: Option<PathBuf>,
    /// With --ann: directory of the ANN files `ann.usearch` and `ann.json` (default: the
    /// embedding index's directory, where `synth --ann` looks).
    #[arg(long, requires = "ann")]
    ann_dir: Option<PathBuf>,
    /// With --ann: graph neighbours per node (twice as many on the base level).
    #[arg(long, default_value_t = AnnOptions::default().connectivity)]
    connectivity: usize,
    /// With --ann: candidate list size while adding rows.
    #[arg(long, default_value_t = AnnOptions::default().expansion_add)]
    expansion_add: usize,
    /// With --ann: default candidate list size of searches (`synth --ann-expansion-search`
    /// overrides it).
    #[arg(long, default_value_t = AnnOptions::default().expansion_search)]
    expansion_search: usize,
    /// With --ann: storage of the graph's copy of the vectors (f32, f16 or i8; scores are
    /// always recomputed from the embedding index).
    #[arg(long, default_value = "f16")]
    ann_quantization: AnnQuantization,
    /// Print a summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if args.ann {
        return run_ann(&args);
    }
    let atlas = open_atlas(
        args.atlas.as_deref(),
        linksmith_app::atlas::DEFAULT_ATLAS_SIZE,
    )?;
    let model = load_model(args.model.as_deref())?;
    let out = args.out.unwrap_or_else(|| {
        Location::Local(default_index_dir(
            atlas.dir(),
            &model.fingerprint,
            args.source,
        ))
    });
    let local = match (&out, args.shard) {
        (Location::Local(path), _) => path.clone(),
        // Staged and uploaded by the facade.
        (Location::Remote(_), Some(_)) => PathBuf::new(),
        (Location::Remote(url), None) => anyhow::bail!(
            "--out {url}: only an index shard (--shard I/N) is written to an object store; a whole index is memory-mapped from a local directory"
        ),
    };
    let started = Instant::now();
    let bars = Bars::default();
    let options = IndexOptions {
        dtype: args.dtype,
        source: args.source,
    };
    let draw = |event| bars.draw(event);
    let built = if !args.merge.is_empty() {
        merge_index_shards(&args.merge, &local, &draw)
    } else if let Some(shard) = args.shard {
        build_index_shard(&atlas, &model, &out, options, shard, &draw, cancel_flag())
    } else {
        build_index_with_progress(&atlas, &model, &local, options, &draw, cancel_flag())
    };
    bars.finish();
    built.with_context(|| format!("cannot build the index in {out}"))?;
    let seconds = started.elapsed().as_secs_f64();
    let rows = match args.shard {
        Some(shard) => linksmith_learn::index::shard_rows(atlas.len(), shard),
        None => 0..atlas.len(),
    };
    eprintln!(
        "indexed {} mechanisms (rows {}..{}) in {seconds:.1} s into {}",
        rows.len(),
        rows.start,
        rows.end,
        out
    );
    if args.json {
        print_json(&serde_json::json!({
            "index": out.to_string(),
            "count": rows.len(),
            "first_row": rows.start,
            "shard": args.shard.map(|s| s.to_string()),
            "dim": model.encoder.dim(),
            "dtype": args.dtype,
            "source": args.source,
            "seconds": seconds,
            "seconds_per_million": seconds * 1e6 / rows.len().max(1) as f64,
        }))?;
    }
    Ok(())
}

/// `index --ann`: the ANN graph of an existing embedding index. The options are checked
/// first; the atlas is not opened (only its directory names the default index).
fn run_ann(args: &Args) -> anyhow::Result<()> {
    require_ann()?;
    let options = AnnOptions {
        connectivity: args.connectivity,
        expansion_add: args.expansion_add,
        expansion_search: args.expansion_search,
        quantization: args.ann_quantization,
        threads: 0,
    };
    options.validate().map_err(anyhow::Error::msg)?;
    let index = match &args.index {
        Some(dir) => dir.clone(),
        None => {
            let atlas = args
                .atlas
                .clone()
                .unwrap_or_else(linksmith_atlas::default_atlas_dir);
            let model = load_model(args.model.as_deref())?;
            default_index_dir(&atlas, &model.fingerprint, args.source)
        }
    };
    let started = Instant::now();
    let bars = Bars::default();
    let built = build_ann_with_progress(
        &index,
        args.ann_dir.as_deref(),
        &options,
        &|event| bars.draw(event),
        cancel_flag(),
    );
    bars.finish();
    let built =
        built.with_context(|| format!("cannot build the ANN index of {}", index.display()))?;
    let seconds = started.elapsed().as_secs_f64();
    let header = &built.header;
    eprintln!(
        "built the ANN index of {} rows in {:.1} s (adding rows {:.1} s, {} threads) into {}: {} bytes, {:.0} per mechanism",
        header.count,
        seconds,
        header.build_seconds,
        header.threads,
        built.dir.display(),
        header.file_bytes,
        header.file_bytes as f64 / header.count.max(1) as f64
    );
    if args.json {
        print_json(&serde_json::json!({
            "index": index,
            "ann_dir": built.dir,
            "header": header,
            "seconds": seconds,
            "bytes_per_mechanism": header.file_bytes as f64 / header.count.max(1) as f64,
        }))?;
    }
    Ok(())
}
