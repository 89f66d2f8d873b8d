//! `linksmith compare A B`: Chamfer distance, ordered distance (with the shift and direction
//! that gave it) and the best similarity registration of curve A onto curve B.

use std::path::{Path, PathBuf};

use anyhow::Context;
use linksmith_app::curves::{CompareOptions, compare_curves};
use linksmith_curve::{RawCurve, read_curve};

use crate::util::print_json;

#[derive(clap::Args)]
pub struct Args {
    /// First curve (.csv/.txt/.tsv, .json or .svg); the registration moves it onto B.
    a: PathBuf,
    /// Second curve.
    b: PathBuf,
    /// Normalise both curves first (centre, unit RMS radius, farthest point on +x).
    #[arg(long)]
    normalize: bool,
    /// Compare the points exactly as given (the ordered distance then needs equal counts).
    #[arg(long)]
    no_resample: bool,
    /// Resample both curves to this many points equidistant along their arc length (3 to
    /// 10,000,000).
    #[arg(long, default_value_t = 2000)]
    points: usize,
    /// Treat both curves as open: ends-matched ordered distance (default: detected).
    #[arg(long, conflicts_with = "closed")]
    open: bool,
    /// Treat both curves as closed: ordered distance over all cyclic shifts.
    #[arg(long)]
    closed: bool,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

fn load(path: &Path) -> anyhow::Result<RawCurve> {
    read_curve(path).with_context(|| format!("cannot load curve {}", path.display()))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (a, b) = (load(&args.a)?, load(&args.b)?);
    let options = CompareOptions {
        normalize: args.normalize,
        resample: (!args.no_resample).then_some(args.points),
        closed: crate::util::closed_flag(args.open, args.closed),
    };
    let comparison = compare_curves(&a, &b, &options).with_context(|| {
        format!(
            "cannot compare {} with {}{}",
            args.a.display(),
            args.b.display(),
            if args.no_resample {
                " as given (--no-resample)"
            } else {
                ""
            }
        )
    })?;
    if args.json {
        return print_json(&comparison);
    }
    outln!("A: {} ({} points read)", args.a.display(), a.points.len())?;
    outln!("B: {} ({} points read)", args.b.display(), b.points.len())?;
    out!("{}", comparison.to_text(&options))
}
