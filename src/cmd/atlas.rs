//! `linksmith atlas`: generate, inspect, sample and import mechanism atlases. Arguments and
//! printing only; the work is in `linksmith_app::atlas`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Subcommand;
use linksmith_app::Location;
use linksmith_app::atlas::{
    JointRange, atlas_info, convert_atlas, default_atlas_options, generate_atlas,
    generate_atlas_part, human_bytes, import_links_atlas, merge_atlas_parts, open_atlas,
    sample_atlas, sample_grid_svg, sample_table,
};
use linksmith_atlas::{GenerateOptions, Layout, ShardSpec, default_atlas_dir};
use serde_json::json;

use crate::progress::Bars;
use crate::util::{cancel_flag, print_json, write_atomic};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: AtlasCommand,
}

#[derive(Subcommand)]
enum AtlasCommand {
    /// Generate an atlas of random valid mechanisms (resumes an interrupted run), or with
    /// --shard I/N one part of it for `atlas merge`.
    Generate(GenerateArgs),
    /// Merge the parts written by `atlas generate --shard I/N` into the atlas a single
    /// `atlas generate` of the same options writes, byte for byte (checksums verified).
    Merge(MergeArgs),
    /// Rewrite an atlas in the other layout (compact or full) into a new directory: the
    /// atlas that generating it in that layout writes, byte for byte.
    Convert(ConvertArgs),
    /// Counts per joint number, size on disk, settings and checks of an atlas.
    Info(InfoArgs),
    /// Random mechanisms of an atlas: a picture grid (--svg) or mechanism JSON lines (--json).
    Sample(SampleArgs),
    /// Import LINKS/LInK .npy arrays (connectivity, x0, node_types[, target_curves]).
    ImportLinks(ImportArgs),
}

#[derive(clap::Args)]
struct GenerateArgs {
    /// Mechanisms to store.
    #[arg(long)]
    count: usize,
    /// Atlas directory (default: $LINKSMITH_ATLAS or the user cache directory).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Joint counts, inclusive: `8..20`, `4..20` or a single number; by default those of
    /// the default atlas that `synth` builds.
    #[arg(long, default_value_t = JointRange(default_atlas_options(0).joints))]
    joints: JointRange,
    /// Position sets stored per topology.
    #[arg(long, default_value_t = 5)]
    positions_per_topology: usize,
    /// Keep near-duplicate curves.
    #[arg(long)]
    no_dedup: bool,
    /// How curves are stored: `compact` (a 50-point half-precision scan curve, the
    /// 200-point curve recomputed on demand; 501 bytes per mechanism) or `full` (the
    /// 200-point curve in f32; 1,893 bytes per mechanism, zero-copy curves).
    #[arg(long, default_value_t = Layout::Compact)]
    layout: Layout,
    /// Write only shard I of N (1-based) as a part directory at --out (required with it):
    /// the same bytes whoever runs it; `atlas merge` joins the parts.
    #[arg(long, value_name = "I/N", requires = "out")]
    shard: Option<ShardSpec>,
    /// Generator chunks (1024 mechanisms each) that the N parts share; the same for every
    /// shard of one atlas (default: the count's nominal chunks plus a margin for
    /// near-duplicates; a merge generates any chunks the parts lack).
    #[arg(long, requires = "shard", value_parser = clap::value_parser!(u64).range(1..))]
    chunks: Option<u64>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct MergeArgs {
    /// Part directories or object-store URLs (`atlas generate --shard I/N --out PART`), in
    /// any order.
    #[arg(required = true)]
    parts: Vec<Location>,
    /// Atlas directory to create (or to resume an interrupted merge into), or an
    /// object-store URL to upload it to.
    #[arg(long)]
    out: Location,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct ConvertArgs {
    /// The atlas to convert (a generated one; imports keep the full layout).
    source: PathBuf,
    /// The layout to write.
    #[arg(long)]
    layout: Layout,
    /// New atlas directory.
    #[arg(long)]
    out: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct InfoArgs {
    /// Atlas directory (default: $LINKSMITH_ATLAS or the user cache directory).
    dir: Option<PathBuf>,
    /// Skip the checksum verification (which reads the whole atlas).
    #[arg(long)]
    no_verify: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct SampleArgs {
    /// Atlas directory (default: $LINKSMITH_ATLAS or the user cache directory).
    dir: Option<PathBuf>,
    /// Number of mechanisms.
    #[arg(long, default_value_t = 20)]
    n: usize,
    /// Seed of the sample.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write a grid picture of the mechanisms and their target paths.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Print one mechanism per line in the minimal mechanism JSON form.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct ImportArgs {
    /// Directory with connectivity.npy, x0.npy, node_types.npy (and target_curves.npy).
    source: PathBuf,
    /// Atlas directory to create.
    #[arg(long)]
    out: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        AtlasCommand::Generate(a) => run_generate(a),
        AtlasCommand::Merge(a) => run_merge(a),
        AtlasCommand::Convert(a) => run_convert(a),
        AtlasCommand::Info(a) => run_info(a),
        AtlasCommand::Sample(a) => run_sample(a),
        AtlasCommand::ImportLinks(a) => run_import(a),
    }
}

fn run_generate(args: GenerateArgs) -> anyhow::Result<()> {
    let out = match &args.out {
        Some(path) => Location::parse(&path.to_string_lossy())?,
        None => Location::Local(default_atlas_dir()),
    };
    let options = GenerateOptions {
        count: args.count,
        seed: args.seed,
        joints: args.joints.0,
        positions_per_topology: args.positions_per_topology,
        deduplicate: !args.no_dedup,
        layout: args.layout,
        ..GenerateOptions::default()
    };
    let bars = Bars::default();
    if let Some(shard) = args.shard {
        let result = generate_atlas_part(
            &out,
            &options,
            shard,
            args.chunks,
            &|event| bars.draw(event),
            cancel_flag(),
        );
        bars.finish();
        let summary = result.with_context(|| format!("atlas part {shard} into {out} failed"))?;
        if args.json {
            return print_json(&json!({"dir": out.to_string(), "part": summary}));
        }
        return outln!(
            "atlas part {shard} {}: chunks {}..{}, {} mechanisms{}, {}",
            out,
            summary.chunks[0],
            summary.chunks[1],
            summary.mechanisms,
            if summary.already_complete {
                " (already complete, kept)".to_string()
            } else {
                format!(
                    " in {:.1} s, {:.0} mechanisms/s",
                    summary.seconds, summary.mechanisms_per_s
                )
            },
            human_bytes(summary.bytes)
        );
    }
    let Location::Local(dir) = out else {
        anyhow::bail!(
            "--out {out}: a whole atlas is generated into a local directory (it is memory-mapped); write parts to object stores with --shard I/N, and `atlas merge --out URL` uploads a merged one"
        );
    };
    let result = generate_atlas(&dir, &options, &|event| bars.draw(event), cancel_flag());
    bars.finish();
    let summary =
        result.with_context(|| format!("atlas generation into {} failed", dir.display()))?;
    print_generation(&dir.to_string_lossy(), &summary, args.json)
}

fn run_merge(args: MergeArgs) -> anyhow::Result<()> {
    let bars = Bars::default();
    let result = merge_atlas_parts(
        &args.out,
        &args.parts,
        &|event| bars.draw(event),
        cancel_flag(),
    );
    bars.finish();
    let summary = result.with_context(|| {
        format!(
            "merging {} parts into {} failed",
            args.parts.len(),
            args.out
        )
    })?;
    print_generation(&args.out.to_string(), &summary, args.json)
}

fn run_convert(args: ConvertArgs) -> anyhow::Result<()> {
    let bars = Bars::default();
    let result = convert_atlas(
        &args.source,
        &args.out,
        args.layout,
        &|event| bars.draw(event),
        cancel_flag(),
    );
    bars.finish();
    let summary = result.with_context(|| {
        format!(
            "converting {} to the {} layout failed",
            args.source.display(),
            args.layout
        )
    })?;
    if args.json {
        return print_json(&json!({"dir": args.out, "summary": summary}));
    }
    outln!(
        "atlas {}: {} mechanisms in the {} layout, {} shards, {} ({:.0} bytes each; was {}) in {:.1} s",
        args.out.display(),
        summary.count,
        summary.layout,
        summary.shards,
        human_bytes(summary.bytes),
        summary.bytes as f64 / summary.count.max(1) as f64,
        human_bytes(summary.source_bytes),
        summary.seconds
    )?;
    Ok(())
}

fn print_generation(
    dir: &str,
    summary: &linksmith_atlas::GenerateSummary,
    json: bool,
) -> anyhow::Result<()> {
    if json {
        return print_json(&json!({"dir": dir, "summary": summary}));
    }
    outln!(
        "atlas {}: {} mechanisms ({} resumed) in {:.1} s, {:.0} mechanisms/s, {} shards, {}",
        dir,
        summary.count,
        summary.resumed,
        summary.seconds,
        summary.mechanisms_per_s,
        summary.shards,
        human_bytes(summary.bytes)
    )?;
    out!("{}", summary.statistics.table())
}

fn run_info(args: InfoArgs) -> anyhow::Result<()> {
    let dir = args.dir.unwrap_or_else(default_atlas_dir);
    let info = atlas_info(&dir, !args.no_verify)?;
    if args.json {
        // Through a `Value`, so the keys come out sorted.
        return print_json(&serde_json::to_value(&info)?);
    }
    out!("{info}")
}

fn run_sample(args: SampleArgs) -> anyhow::Result<()> {
    let dir = args.dir.unwrap_or_else(default_atlas_dir);
    let samples = sample_atlas(&open_atlas(&dir, false)?, args.n, args.seed)?;
    if let Some(path) = &args.svg {
        write_atomic(path, sample_grid_svg(&samples).as_bytes())?;
    }
    if args.json {
        for s in &samples {
            print_json(&s.mechanism.to_json_value())?;
        }
        return Ok(());
    }
    out!("{}", sample_table(&samples))?;
    if let Some(path) = &args.svg {
        outln!("wrote {}", path.display())?;
    }
    Ok(())
}

fn run_import(args: ImportArgs) -> anyhow::Result<()> {
    let bars = Bars::default();
    let result = import_links_atlas(&args.source, &args.out, &|e| bars.draw(e), cancel_flag());
    bars.finish();
    let summary = result.with_context(|| {
        format!(
            "cannot import {} into {}",
            args.source.display(),
            args.out.display()
        )
    })?;
    if args.json {
        return print_json(&json!({"dir": args.out, "summary": summary}));
    }
    outln!(
        "imported {} of {} rows into {}",
        summary.imported,
        summary.source_rows,
        args.out.display()
    )?;
    for (reason, count) in &summary.skipped {
        outln!("skipped {count}: {reason}")?;
    }
    out!("{}", summary.statistics.table())
}
