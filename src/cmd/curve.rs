//! `linksmith curve info FILE`: points, closed or open (and why), arc length, bounding box,
//! RMS radius; `--svg` draws the raw, resampled and smoothed curves.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use linksmith_curve::preprocess::{CLOSED_GAP_RATIO, DEFAULT_HARMONICS};
use linksmith_curve::{
    arc_length, bounding_box, centroid, detect_closed, resample, rms_radius, smooth,
};
use serde::Serialize;

use crate::util::{print_json, write_atomic};

/// The most points `--points` may ask for.
const MAX_POINTS: usize = 10_000_000;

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
    /// Points to resample to (for the SVG and the smoothed curve).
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

#[derive(Serialize)]
struct BoundingBox {
    min: [f64; 2],
    max: [f64; 2],
}

#[derive(Serialize)]
struct Info {
    file: String,
    points: usize,
    closed: bool,
    closed_reason: String,
    end_gap: f64,
    median_spacing: f64,
    gap_ratio: f64,
    gap_ratio_threshold: f64,
    arc_length: f64,
    bounding_box: BoundingBox,
    centroid: [f64; 2],
    rms_radius: f64,
    /// The coordinates' unit when the file says (an SVG document sized in mm, in, ...).
    units: Option<String>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Command::Info(info) => run_info(info),
    }
}

fn run_info(args: InfoArgs) -> anyhow::Result<()> {
    let options = linksmith_curve::ReadOptions {
        svg_path_id: args.path_id.clone(),
    };
    let curve = linksmith_curve::read_curve_with(&args.file, &options)
        .with_context(|| format!("cannot load curve {}", args.file.display()))?;
    let points = &curve.points;
    let closure = detect_closed(points);
    let (closed, reason) = if args.open {
        (false, "--open given".to_string())
    } else if args.closed {
        (true, "--closed given".to_string())
    } else if closure.closed {
        (
            true,
            format!(
                "end gap {:.4e} is {:.3} median spacings, <= {CLOSED_GAP_RATIO}",
                closure.gap, closure.ratio
            ),
        )
    } else {
        (
            false,
            format!(
                "end gap {:.4e} is {:.3} median spacings, > {CLOSED_GAP_RATIO}",
                closure.gap, closure.ratio
            ),
        )
    };
    let (min, max) = bounding_box(points).context("the curve has no points")?;
    let info = Info {
        file: args.file.display().to_string(),
        points: points.len(),
        closed,
        closed_reason: reason,
        end_gap: closure.gap,
        median_spacing: closure.median_spacing,
        gap_ratio: closure.ratio,
        gap_ratio_threshold: CLOSED_GAP_RATIO,
        arc_length: arc_length(points, closed),
        bounding_box: BoundingBox { min, max },
        centroid: centroid(points),
        rms_radius: rms_radius(points),
        units: curve.units.clone(),
    };
    if let Some(svg_path) = &args.svg {
        if !(3..=MAX_POINTS).contains(&args.points) {
            anyhow::bail!(
                "--points must be between 3 and {MAX_POINTS}, got {}",
                args.points
            );
        }
        let resampled = resample(points, args.points, closed);
        let smoothed = smooth(&resampled, args.harmonics, closed);
        let svg = render_svg(points, &resampled, &smoothed, closed, args.harmonics);
        write_atomic(svg_path, svg.as_bytes())
            .with_context(|| format!("cannot write SVG {}", svg_path.display()))?;
    }
    if args.json {
        return print_json(&info);
    }
    outln!("file          {}", info.file)?;
    outln!("points        {}", info.points)?;
    outln!(
        "closed        {} ({})",
        if info.closed { "yes" } else { "no" },
        info.closed_reason
    )?;
    outln!("arc length    {:.6}", info.arc_length)?;
    outln!(
        "bounding box  [{:.6}, {:.6}] x [{:.6}, {:.6}]",
        min[0],
        max[0],
        min[1],
        max[1]
    )?;
    outln!(
        "centroid      ({:.6}, {:.6})",
        info.centroid[0],
        info.centroid[1]
    )?;
    outln!("RMS radius    {:.6}", info.rms_radius)?;
    if let Some(units) = &info.units {
        outln!("units         {units} (from the document's size)")?;
    }
    if let Some(svg_path) = &args.svg {
        outln!("wrote         {}", svg_path.display())?;
    }
    Ok(())
}

/// A hand-written SVG: raw points (grey), resampled (blue dots), smoothed (red), y up.
fn render_svg(
    raw: &[[f64; 2]],
    resampled: &[[f64; 2]],
    smoothed: &[[f64; 2]],
    closed: bool,
    harmonics: usize,
) -> String {
    let all: Vec<[f64; 2]> = raw
        .iter()
        .chain(resampled)
        .chain(smoothed)
        .copied()
        .collect();
    let (min, max) = bounding_box(&all).unwrap_or(([0.0; 2], [1.0; 2]));
    let span = (max[0] - min[0]).max(max[1] - min[1]).max(1e-12);
    let size = 800.0;
    let margin = 20.0;
    let scale = (size - 2.0 * margin) / span;
    let map = |p: [f64; 2]| {
        (
            margin + (p[0] - min[0]) * scale,
            margin + (max[1] - p[1]) * scale,
        )
    };
    let width = 2.0 * margin + (max[0] - min[0]) * scale;
    let height = 2.0 * margin + (max[1] - min[1]) * scale;
    let polyline = |points: &[[f64; 2]], style: &str| {
        let mut d = String::new();
        for &p in points {
            let (x, y) = map(p);
            let _ = write!(d, "{x:.2},{y:.2} ");
        }
        let tag = if closed { "polygon" } else { "polyline" };
        format!("  <{tag} points=\"{}\" {style}/>\n", d.trim_end())
    };
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width:.0}\" height=\"{height:.0}\" viewBox=\"0 0 {width:.2} {height:.2}\">\n  <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    svg.push_str(&polyline(
        raw,
        "fill=\"none\" stroke=\"#999\" stroke-width=\"3\"",
    ));
    svg.push_str(&polyline(
        smoothed,
        "fill=\"none\" stroke=\"#d62728\" stroke-width=\"1.5\"",
    ));
    for &p in resampled {
        let (x, y) = map(p);
        let _ = writeln!(
            svg,
            "  <circle cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"2\" fill=\"#1f77b4\"/>"
        );
    }
    let _ = writeln!(
        svg,
        "  <text x=\"{margin}\" y=\"14\" font-family=\"sans-serif\" font-size=\"12\">grey: raw ({} points), blue: resampled ({}), red: smoothed ({harmonics} harmonics)</text>",
        raw.len(),
        resampled.len()
    );
    svg.push_str("</svg>\n");
    svg
}
