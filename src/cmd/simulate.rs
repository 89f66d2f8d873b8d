//! `linksmith simulate`: run a mechanism through its crank rotation.

use std::path::PathBuf;

use linksmith_app::motion::{parse_angle_range, simulate_motion};
use linksmith_mech::Mechanism;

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

pub fn run(args: Args) -> anyhow::Result<()> {
    let mechanism = Mechanism::from_path(&args.mechanism)?;
    let range = args.angles.unwrap_or_else(|| mechanism.crank_angle_range());
    let motion = simulate_motion(&mechanism, range, args.steps);
    if let Some(path) = &args.csv {
        write_atomic(path, motion.to_csv().as_bytes())?;
    }
    if let Some(path) = &args.svg {
        write_atomic(path, motion.svg(&mechanism).as_bytes())?;
    }
    if args.json {
        print_json(&motion.to_json())?;
    } else {
        out!("{}", motion.summary(&mechanism))?;
    }
    for path in [&args.csv, &args.svg].into_iter().flatten() {
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
