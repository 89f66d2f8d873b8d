//! `linksmith atlas`: generate, inspect, sample and import mechanism atlases.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Context;
use clap::Subcommand;
use linksmith_atlas::{
    Atlas, GenerateOptions, GenerateProgress, OpenOptions, Split, default_atlas_dir, generate,
    import_links,
};
use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
use rand::SeedableRng;
use rand::seq::index::sample;
use serde_json::json;

use crate::util::{print_json, write_atomic};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: AtlasCommand,
}

#[derive(Subcommand)]
enum AtlasCommand {
    /// Generate an atlas of random valid mechanisms (resumes an interrupted run).
    Generate(GenerateArgs),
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
    /// Joint counts, inclusive: `8..20`, `4..20` or a single number.
    #[arg(long, default_value = "8..20", value_parser = parse_joints)]
    joints: std::ops::RangeInclusive<usize>,
    /// Position sets stored per topology.
    #[arg(long, default_value_t = 5)]
    positions_per_topology: usize,
    /// Keep near-duplicate curves.
    #[arg(long)]
    no_dedup: bool,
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

fn parse_joints(text: &str) -> Result<std::ops::RangeInclusive<usize>, String> {
    let number = |s: &str| {
        s.trim()
            .parse::<usize>()
            .map_err(|_| format!("{s:?} is not a joint count"))
    };
    let range = if let Some((a, b)) = text.split_once("..") {
        number(a)?..=number(b.trim_start_matches('='))?
    } else {
        let n = number(text)?;
        n..=n
    };
    if *range.start() < 4 || *range.end() > 20 || range.start() > range.end() {
        return Err(format!("joint range {text} must lie within 4..20"));
    }
    Ok(range)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        AtlasCommand::Generate(a) => run_generate(a),
        AtlasCommand::Info(a) => run_info(a),
        AtlasCommand::Sample(a) => run_sample(a),
        AtlasCommand::ImportLinks(a) => run_import(a),
    }
}

static CANCEL: AtomicBool = AtomicBool::new(false);

fn install_ctrlc() {
    // A second Ctrl-C while we are stopping kills the process the usual way.
    let _ = ctrlc::set_handler(|| {
        if CANCEL.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
    });
}

fn bar(total: u64) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} {msg} ETA {eta}",
        )
        .expect("a valid template"),
    );
    bar.enable_steady_tick(Duration::from_millis(250));
    bar
}

fn run_generate(args: GenerateArgs) -> anyhow::Result<()> {
    let dir = args.out.unwrap_or_else(default_atlas_dir);
    let options = GenerateOptions {
        count: args.count,
        seed: args.seed,
        joints: args.joints,
        positions_per_topology: args.positions_per_topology,
        deduplicate: !args.no_dedup,
        ..GenerateOptions::default()
    };
    install_ctrlc();
    let progress_bar = bar(options.count as u64);
    let report = |p: GenerateProgress| {
        progress_bar.set_position(p.done as u64);
        progress_bar.set_message(format!(
            "{:.0} mechanisms/s, acceptance {:.1}%",
            p.rate(),
            100.0 * p.acceptance_rate()
        ));
    };
    let result = generate(&dir, &options, &report, &CANCEL);
    progress_bar.finish_and_clear();
    let summary =
        result.with_context(|| format!("atlas generation into {} failed", dir.display()))?;
    if args.json {
        return print_json(&json!({"dir": dir, "summary": summary}));
    }
    outln!(
        "atlas {}: {} mechanisms ({} resumed) in {:.1} s, {:.0} mechanisms/s, {} shards, {}",
        dir.display(),
        summary.count,
        summary.resumed,
        summary.seconds,
        summary.mechanisms_per_s,
        summary.shards,
        human_bytes(summary.bytes)
    )?;
    out!("{}", statistics_table(&summary.statistics))?;
    Ok(())
}

fn human_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.2} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.1} kB", b / 1e3)
    }
}

fn statistics_table(s: &linksmith_atlas::Statistics) -> String {
    let mut out = String::new();
    writeln!(
        out,
        "joints  mechanisms  acceptance  unplaceable  too-small  near-circle  locked  duplicates"
    )
    .unwrap();
    for (&n, &count) in &s.counts_by_joints {
        match s.generator.get(&n) {
            Some(g) => writeln!(
                out,
                "{n:>6}  {count:>10}  {:>9.1}%  {:>11}  {:>9}  {:>11}  {:>6}  {:>10}",
                100.0 * g.acceptance_rate(),
                g.unplaceable,
                g.too_small,
                g.near_circle,
                g.locked,
                g.duplicates
            )
            .unwrap(),
            None => writeln!(out, "{n:>6}  {count:>10}").unwrap(),
        }
    }
    let ground: Vec<String> = s
        .ground_joints
        .iter()
        .map(|(g, c)| format!("{g}: {c}"))
        .collect();
    writeln!(
        out,
        "ground joints per mechanism: mean {:.2} ({})",
        s.mean_ground_joints(),
        ground.join(", ")
    )
    .unwrap();
    out
}

fn open(dir: &Path, verify: bool) -> anyhow::Result<Atlas> {
    Atlas::open_with(
        dir,
        OpenOptions {
            verify_checksums: verify,
        },
    )
    .with_context(|| format!("cannot open the atlas in {}", dir.display()))
}

fn run_info(args: InfoArgs) -> anyhow::Result<()> {
    let dir = args.dir.unwrap_or_else(default_atlas_dir);
    let atlas = open(&dir, !args.no_verify)?;
    let manifest = atlas.manifest();
    let mut splits = [0usize; 3];
    for i in 0..atlas.len() {
        splits[match atlas.split(i) {
            Split::Train => 0,
            Split::Validation => 1,
            Split::Test => 2,
        }] += 1;
    }
    if args.json {
        return print_json(&json!({
            "dir": dir,
            "format_version": manifest.format_version,
            "count": manifest.count,
            "bytes": manifest.total_bytes(),
            "shards": manifest.shards.len(),
            "checksums_verified": !args.no_verify,
            "source": manifest.source,
            "statistics": manifest.statistics,
            "splits": {"train": splits[0], "validation": splits[1], "test": splits[2]},
        }));
    }
    outln!("atlas {}", dir.display())?;
    outln!(
        "format version {}, {} mechanisms in {} shards, {} on disk{}",
        manifest.format_version,
        manifest.count,
        manifest.shards.len(),
        human_bytes(manifest.total_bytes()),
        if args.no_verify {
            " (checksums not verified)"
        } else {
            ", checksums verified"
        }
    )?;
    match &manifest.source {
        linksmith_atlas::manifest::Source::Generated { options, .. } => outln!(
            "generated: seed {}, joints {}..{}, {} position sets per topology, ground probability {}, margin {}, min size {}, circle tolerance {}, dedup {} (resolution {})",
            options.seed,
            options.joints.start(),
            options.joints.end(),
            options.positions_per_topology,
            options.ground_probability,
            options.margin,
            options.min_size,
            options.circle_tolerance,
            options.deduplicate,
            options.duplicate_resolution
        )?,
        linksmith_atlas::manifest::Source::Imported {
            from,
            source_rows,
            skipped,
        } => outln!("imported from {from}: {source_rows} rows, skipped {skipped:?}")?,
    }
    outln!(
        "split: {} train, {} validation, {} test",
        splits[0],
        splits[1],
        splits[2]
    )?;
    out!("{}", statistics_table(&manifest.statistics))?;
    Ok(())
}

fn run_sample(args: SampleArgs) -> anyhow::Result<()> {
    let dir = args.dir.unwrap_or_else(default_atlas_dir);
    let atlas = open(&dir, false)?;
    if atlas.is_empty() {
        anyhow::bail!("the atlas in {} is empty", dir.display());
    }
    let count = args.n.min(atlas.len());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let mut indices = sample(&mut rng, atlas.len(), count).into_vec();
    indices.sort_unstable();
    let mut mechanisms = Vec::with_capacity(count);
    for &i in &indices {
        let mechanism = atlas
            .try_mechanism(i)
            .with_context(|| format!("atlas {}", dir.display()))?
            .with_name(Some(format!("atlas {i}")));
        mechanisms.push(mechanism);
    }
    if let Some(path) = &args.svg {
        let svg = grid_svg(&atlas, &indices, &mechanisms);
        write_atomic(path, svg.as_bytes())?;
    }
    if args.json {
        for m in &mechanisms {
            print_json(&m.to_json_value())?;
        }
    } else {
        outln!("index  joints  ground  split       path scale")?;
        for (&i, m) in indices.iter().zip(&mechanisms) {
            outln!(
                "{i:>5}  {:>6}  {:>6}  {:<10}  {:.4}",
                m.joint_count(),
                m.ground().iter().filter(|g| **g).count(),
                format!("{:?}", atlas.split(i)).to_lowercase(),
                atlas.curve_frame(i).scale
            )?;
        }
        if let Some(path) = &args.svg {
            outln!("wrote {}", path.display())?;
        }
    }
    Ok(())
}

/// A grid of small drawings: links at crank angle 0, ground joints, the target path.
fn grid_svg(atlas: &Atlas, indices: &[usize], mechanisms: &[linksmith_mech::Mechanism]) -> String {
    const CELL: f64 = 220.0;
    let columns = (mechanisms.len() as f64).sqrt().ceil().max(1.0) as usize;
    let rows = mechanisms.len().div_ceil(columns).max(1);
    let mut svg = String::new();
    writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11">"#,
        w = CELL * columns as f64,
        h = CELL * rows as f64
    )
    .unwrap();
    writeln!(
        svg,
        r##"<rect width="100%" height="100%" fill="#ffffff"/>"##
    )
    .unwrap();
    let angles = CrankAngles::linspace(0.0, std::f64::consts::TAU, 400);
    let mut paths = Trajectories::default();
    for (k, (m, &index)) in mechanisms.iter().zip(indices).enumerate() {
        let (ox, oy) = ((k % columns) as f64 * CELL, (k / columns) as f64 * CELL);
        simulate(&Linkage::new(m), m.positions(), &angles, &mut paths);
        let target = paths.points(m.target());
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in m.positions().iter().chain(&target) {
            for d in 0..2 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-9);
        let scale = (CELL - 40.0) / span;
        let map = |p: [f64; 2]| {
            (
                ox + 20.0 + (p[0] - lo[0]) * scale,
                oy + CELL - 20.0 - (p[1] - lo[1]) * scale,
            )
        };
        writeln!(
            svg,
            r##"<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="#dddddd"/>"##,
            ox + 2.0,
            oy + 2.0,
            CELL - 4.0,
            CELL - 4.0
        )
        .unwrap();
        let mut d = String::new();
        for (t, p) in target.iter().enumerate() {
            let (x, y) = map(*p);
            write!(d, "{}{x:.2},{y:.2} ", if t == 0 { "M" } else { "L" }).unwrap();
        }
        writeln!(
            svg,
            r##"<path d="{d}Z" fill="none" stroke="#00798c" stroke-width="1.5"/>"##
        )
        .unwrap();
        for &[i, j] in m.edges() {
            let ((x1, y1), (x2, y2)) = (map(m.positions()[i]), map(m.positions()[j]));
            let colour = if [i, j] == [0, 1] {
                "#d1495b"
            } else {
                "#33415c"
            };
            writeln!(
                svg,
                r#"<line x1="{x1:.2}" y1="{y1:.2}" x2="{x2:.2}" y2="{y2:.2}" stroke="{colour}" stroke-width="1.2"/>"#
            )
            .unwrap();
        }
        for (j, p) in m.positions().iter().enumerate() {
            let (x, y) = map(*p);
            if m.ground()[j] {
                writeln!(
                    svg,
                    r##"<rect x="{:.2}" y="{:.2}" width="6" height="6" fill="#33415c"/>"##,
                    x - 3.0,
                    y - 3.0
                )
                .unwrap();
            } else {
                writeln!(
                    svg,
                    r##"<circle cx="{x:.2}" cy="{y:.2}" r="2.5" fill="#ffffff" stroke="#33415c"/>"##
                )
                .unwrap();
            }
        }
        writeln!(
            svg,
            r##"<text x="{}" y="{}" fill="#555555">#{index} - {} joints - {:?}</text>"##,
            ox + 8.0,
            oy + 16.0,
            m.joint_count(),
            atlas.split(index)
        )
        .unwrap();
    }
    svg.push_str("</svg>\n");
    svg
}

fn run_import(args: ImportArgs) -> anyhow::Result<()> {
    install_ctrlc();
    let progress_bar = bar(0);
    let report = |done: usize, total: usize| {
        progress_bar.set_length(total as u64);
        progress_bar.set_position(done as u64);
    };
    let result = import_links(&args.source, &args.out, &report, &CANCEL);
    progress_bar.finish_and_clear();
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
    out!("{}", statistics_table(&summary.statistics))?;
    Ok(())
}
