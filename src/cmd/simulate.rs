//! `linksmith simulate`: run a mechanism through its crank rotation.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use linksmith_kin::{Assembly, CrankAngles, Linkage, Trajectories, simulate};
use linksmith_mech::Mechanism;
use serde::Serialize;

use crate::util::{print_json, write_atomic};

#[derive(clap::Args)]
pub struct Args {
    /// Mechanism JSON file.
    mechanism: PathBuf,
    /// Number of crank angles.
    #[arg(long, default_value_t = 200, value_parser = crate::util::parse_steps)]
    steps: usize,
    /// Crank angles START:END in radians, both included, e.g. `0:2pi` or `-pi/2:pi`
    /// (default: the mechanism's `crank_angle_range`, else a full turn 0:2pi).
    #[arg(long, value_parser = parse_angle_range, allow_hyphen_values = true)]
    angles: Option<[f64; 2]>,
    /// Write every joint's path as CSV (angle, x0, y0, x1, y1, ...).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Write an SVG of the mechanism at the first angle with every joint's path.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Print `{"locked", "locked_at", "angles", "paths"}` on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Output<'a> {
    locked: bool,
    locked_at: Option<f64>,
    locked_joint: Option<usize>,
    angles: &'a [f64],
    /// Per joint in input order: its positions at each assembled angle.
    paths: Vec<Vec<[f64; 2]>>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let mechanism = Mechanism::from_path(&args.mechanism)?;
    let [start, end] = args.angles.unwrap_or_else(|| mechanism.crank_angle_range());
    let angles = CrankAngles::linspace(start, end, args.steps);
    let linkage = Linkage::new(&mechanism);
    let mut paths = Trajectories::default();
    let assembly = simulate(&linkage, mechanism.positions(), &angles, &mut paths);
    // Only angles where the mechanism assembled are reported.
    let assembled = assembly.lock().map_or(args.steps, |lock| lock.index);
    let n = mechanism.joint_count();

    if let Some(path) = &args.csv {
        let mut text = String::from("angle");
        for joint in 0..n {
            write!(text, ",x{joint},y{joint}").unwrap();
        }
        text.push('\n');
        for t in 0..assembled {
            write!(text, "{}", angles.angles()[t]).unwrap();
            for joint in 0..n {
                let [x, y] = paths.point(joint, t);
                write!(text, ",{x},{y}").unwrap();
            }
            text.push('\n');
        }
        write_atomic(path, text.as_bytes())?;
    }
    if let Some(path) = &args.svg {
        let mut shown = paths.clone();
        if assembled < args.steps {
            // Draw only the assembled part of the motion.
            let angles = CrankAngles::from_angles(angles.angles()[..assembled.max(1)].to_vec());
            simulate(&linkage, mechanism.positions(), &angles, &mut shown);
        }
        let options = linksmith_viz::DrawOptions {
            title: mechanism.name().map(str::to_string),
            ..Default::default()
        };
        let svg = linksmith_viz::mechanism_svg(&mechanism, &shown, &options);
        write_atomic(path, svg.as_bytes())?;
    }

    if args.json {
        let lock = assembly.lock();
        print_json(&Output {
            locked: lock.is_some(),
            locked_at: lock.map(|l| l.angle),
            locked_joint: lock.map(|l| l.joint),
            angles: &angles.angles()[..assembled],
            paths: (0..n)
                .map(|joint| paths.points(joint)[..assembled].to_vec())
                .collect(),
        })
        .context("cannot write to stdout")?;
    } else {
        print_summary(
            &mechanism,
            &paths,
            &assembly,
            [start, end],
            args.steps,
            assembled,
        )?;
    }
    if let Some(path) = &args.csv {
        eprintln!("wrote {}", path.display());
    }
    if let Some(path) = &args.svg {
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

fn print_summary(
    mechanism: &Mechanism,
    paths: &Trajectories,
    assembly: &Assembly,
    [start, end]: [f64; 2],
    steps: usize,
    assembled: usize,
) -> anyhow::Result<()> {
    let n = mechanism.joint_count();
    let ground = mechanism.ground().iter().filter(|g| **g).count();
    if let Some(name) = mechanism.name() {
        outln!("mechanism   {name}")?;
    }
    outln!(
        "joints      {n} ({ground} ground, {} free), {} links",
        n - ground,
        mechanism.edges().len()
    )?;
    let crank = mechanism.crank();
    outln!(
        "crank       joint {} about ground joint {}, radius {:.6}",
        crank.tip,
        crank.pivot,
        mechanism.crank_radius()
    )?;
    outln!("angles      {steps} from {start:.6} to {end:.6} rad")?;
    match assembly {
        Assembly::Full => outln!("motion      assembles at every angle (no locking)")?,
        Assembly::Locked(lock) => outln!(
            "motion      LOCKS at angle {:.6} rad (step {} of {steps}): joint {} cannot be placed",
            lock.angle,
            lock.index,
            lock.joint
        )?,
    }
    let target = mechanism.target();
    if assembled > 0 {
        let (x, y) = paths.path(target);
        let (x, y) = (&x[..assembled], &y[..assembled]);
        let bound = |v: &[f64]| {
            v.iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &a| {
                    (lo.min(a), hi.max(a))
                })
        };
        let (bx, by) = (bound(x), bound(y));
        outln!(
            "target      joint {target}: path x [{:.6}, {:.6}], y [{:.6}, {:.6}]",
            bx.0,
            bx.1,
            by.0,
            by.1
        )?;
    }
    Ok(())
}

/// Parses `START:END`, each an angle expression.
fn parse_angle_range(text: &str) -> Result<[f64; 2], String> {
    let (a, b) = text
        .split_once(':')
        .ok_or_else(|| format!("expected START:END, got `{text}`"))?;
    Ok([parse_angle(a)?, parse_angle(b)?])
}

/// An angle in radians: a number, optionally times `pi`, optionally over a number:
/// `1.5`, `pi`, `2pi`, `2*pi`, `-pi/2`, `3pi/4`.
fn parse_angle(text: &str) -> Result<f64, String> {
    let original = text;
    let text = text.trim();
    let bad = || format!("`{original}` is not an angle (examples: 1.5, pi, 2pi, -pi/2)");
    let (numerator, denominator) = match text.split_once('/') {
        Some((n, d)) => (n.trim(), Some(d.trim().parse::<f64>().map_err(|_| bad())?)),
        None => (text, None),
    };
    let value = if let Some(coefficient) = numerator.strip_suffix("pi") {
        let coefficient = coefficient.trim().trim_end_matches('*').trim();
        let c = match coefficient {
            "" | "+" => 1.0,
            "-" => -1.0,
            other => other.parse::<f64>().map_err(|_| bad())?,
        };
        c * std::f64::consts::PI
    } else {
        numerator.parse::<f64>().map_err(|_| bad())?
    };
    let value = match denominator {
        Some(d) if d != 0.0 => value / d,
        Some(_) => return Err(bad()),
        None => value,
    };
    if value.is_finite() {
        Ok(value)
    } else {
        Err(bad())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn angle_expressions() {
        assert_eq!(parse_angle("1.5"), Ok(1.5));
        assert_eq!(parse_angle("pi"), Ok(PI));
        assert_eq!(parse_angle("2pi"), Ok(2.0 * PI));
        assert_eq!(parse_angle("2*pi"), Ok(2.0 * PI));
        assert_eq!(parse_angle("-pi/2"), Ok(-PI / 2.0));
        assert_eq!(parse_angle("3pi/4"), Ok(3.0 * PI / 4.0));
        assert!(parse_angle("x").is_err());
        assert!(parse_angle("1/0").is_err());
        assert_eq!(parse_angle_range("0:2pi"), Ok([0.0, 2.0 * PI]));
        assert!(parse_angle_range("0").is_err());
    }
}
