//! `linksmith curve info FILE`: points, closed or open (and why), arc length, bounding box,
//! RMS radius; `--svg` draws the raw, resampled and smoothed curves.

use std::path::PathBuf;

use anyhow::Context;
use linksmith_app::curves::{curve_info, preprocessing_svg};
use linksmith_curve::preprocess::DEFAULT_HARMONICS;

use crate::util::{print_json, write_atomic};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Subcommand)]
enum Command {
    /// Describe a curve file.
    Info(InfoArgs),
}

#[derive(clap::Args)]
struct InfoArgs {
    /// Curve file (.csv/.txt/.tsv, .json or .svg).
    file: PathBuf,
    /// SVG documents: read the element with this id (default: the first path drawn).
    #[arg(long, value_name = "ID")]
    path_id: Option<String>,
    /// Write an SVG of the raw, resampled and smoothed curves.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Points to resample to (for the SVG and the smoothed curve), 3 to 10,000,000.
    #[arg(long, default_value_t = 200)]
    points: usize,
    /// Fourier harmonics kept when smoothing.
    #[arg(long, default_value_t = DEFAULT_HARMONICS)]
    harmonics: usize,
    /// Treat the curve as open (default: detected).
    #[arg(long, conflicts_with = "closed")]
    open: bool,
    /// Treat the curve as closed.
    #[arg(long)]
    closed: bool,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let Command::Info(args) = args.command;
    let options = linksmith_curve::ReadOptions {
        svg_path_id: args.path_id.clone(),
    };
    let curve = linksmith_curve::read_curve_with(&args.file, &options)
        .with_context(|| format!("cannot load curve {}", args.file.display()))?;
    let closed = crate::util::closed_flag(args.open, args.closed);
    let info = curve_info(&curve, closed)?;
    if let Some(path) = &args.svg {
        let svg = preprocessing_svg(&curve, info.closed, args.points, args.harmonics)
            .context("--points")?;
        write_atomic(path, svg.as_bytes())
            .with_context(|| format!("cannot write SVG {}", path.display()))?;
    }
    if args.json {
        return print_json(&info);
    }
    out!("{}", info.to_text())?;
    if let Some(path) = &args.svg {
        outln!("wrote         {}", path.display())?;
    }
    Ok(())
}
