//! `linksmith compare A B`: Chamfer distance, ordered distance (with the shift and direction
//! that gave it) and the best similarity registration of curve A onto curve B.

use std::path::{Path, PathBuf};

use anyhow::Context;
use linksmith_curve::{
    OrderedDistancePlan, RawCurve, RegistrationOptions, chamfer_distance, detect_closed, normalize,
    ordered_distance_open, read_curve, register, resample,
};
use serde::Serialize;

use crate::util::print_json;

/// The most points `--points` may ask for.
const MAX_POINTS: usize = 10_000_000;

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
    /// Resample both curves to this many points equidistant along their arc length.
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

#[derive(Serialize)]
struct Transform {
    translation: [f64; 2],
    scale: f64,
    angle: f64,
    mirrored: bool,
}

#[derive(Serialize)]
struct Output {
    cd: f64,
    od: f64,
    od_raw: f64,
    shift: usize,
    reversed: bool,
    transform: Transform,
}

fn load(path: &Path) -> anyhow::Result<RawCurve> {
    read_curve(path).with_context(|| format!("cannot load curve {}", path.display()))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let a = load(&args.a)?;
    let b = load(&args.b)?;
    let (closed, why) = if args.open {
        (false, "--open".to_string())
    } else if args.closed {
        (true, "--closed".to_string())
    } else {
        let (ca, cb) = (detect_closed(&a.points), detect_closed(&b.points));
        let closed = ca.closed && cb.closed;
        let why = format!(
            "detected: end gap / median spacing {:.3} (A), {:.3} (B), closed when both <= {}",
            ca.ratio,
            cb.ratio,
            linksmith_curve::preprocess::CLOSED_GAP_RATIO
        );
        (closed, why)
    };
    let (mut pa, mut pb) = if args.no_resample {
        if a.points.len() != b.points.len() {
            anyhow::bail!(
                "--no-resample compares the points as given, so the ordered distance needs equal \
                 point counts: {} has {}, {} has {} (drop --no-resample to resample both)",
                args.a.display(),
                a.points.len(),
                args.b.display(),
                b.points.len()
            );
        }
        (a.points.clone(), b.points.clone())
    } else {
        if !(3..=MAX_POINTS).contains(&args.points) {
            anyhow::bail!(
                "--points must be between 3 and {MAX_POINTS}, got {}",
                args.points
            );
        }
        (
            resample(&a.points, args.points, closed),
            resample(&b.points, args.points, closed),
        )
    };
    if args.normalize {
        pa = normalize(&pa)
            .with_context(|| format!("cannot normalise {}", args.a.display()))?
            .points;
        pb = normalize(&pb)
            .with_context(|| format!("cannot normalise {}", args.b.display()))?
            .points;
    }
    let cd = chamfer_distance(&pa, &pb);
    let od = if closed {
        OrderedDistancePlan::new(pa.len())?.ordered_distance(&pa, &pb)?
    } else {
        ordered_distance_open(&pa, &pb)?
    };
    let registration = register(
        &pa,
        &pb,
        RegistrationOptions {
            closed,
            allow_mirror: false,
        },
    )
    .context("cannot register the curves")?;
    if args.json {
        return print_json(&Output {
            cd,
            od: od.value,
            od_raw: od.raw,
            shift: od.shift,
            reversed: od.reversed,
            transform: Transform {
                translation: registration.translation,
                scale: registration.scale,
                angle: registration.angle,
                mirrored: registration.mirrored,
            },
        });
    }
    outln!("A: {} ({} points read)", args.a.display(), a.points.len())?;
    outln!("B: {} ({} points read)", args.b.display(), b.points.len())?;
    outln!(
        "compared as {} curves ({why}), {} points each{}{}",
        if closed { "closed" } else { "open" },
        pa.len(),
        if args.no_resample {
            ", as given"
        } else {
            ", resampled equidistant along arc length"
        },
        if args.normalize { ", normalised" } else { "" }
    )?;
    outln!("Chamfer distance  CD = {cd:.6e}")?;
    outln!(
        "ordered distance  OD = {:.6e} (2*pi * mean squared distance {:.6e})",
        od.value,
        od.raw
    )?;
    outln!(
        "  best correspondence: A[i] <-> B'[(i + {}) mod N], B' = B{}",
        od.shift,
        if od.reversed {
            " reversed (B'[j] = B[N-1-j])"
        } else {
            ""
        }
    )?;
    outln!(
        "registration of A onto B: p' = s R(angle) p + t with s = {:.6}, angle = {:.6} rad ({:.3} deg), t = ({:.6}, {:.6}); shift {}, {}; residual OD {:.6e}",
        registration.scale,
        registration.angle,
        registration.angle.to_degrees(),
        registration.translation[0],
        registration.translation[1],
        registration.shift,
        if registration.reversed {
            "reversed"
        } else {
            "same direction"
        },
        2.0 * std::f64::consts::PI * registration.residual
    )?;
    Ok(())
}
