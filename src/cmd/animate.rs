//! `linksmith animate`: the mechanism turning through its crank-angle range, as an
//! animated SVG, an animated GIF or a PNG still (the kind chosen by the output's extension).

use std::path::PathBuf;

use anyhow::Context;
use linksmith_app::animation::{AnimateOptions, AnimationKind, MAX_FRAMES, animate};
use linksmith_mech::Mechanism;

use crate::util::write_atomic;

#[derive(clap::Args)]
pub struct Args {
    /// Mechanism JSON file.
    mechanism: PathBuf,
    /// Output file: `.svg` (animated, SMIL), `.gif` (animated) or `.png` (a still of the
    /// linkage with its whole traced path).
    #[arg(long, value_name = "FILE", value_parser = parse_output)]
    out: PathBuf,
    /// Frames over the crank-angle range (a full turn loops seamlessly; a partial range
    /// is swept there and back).
    #[arg(long, default_value_t = 120, value_parser = clap::value_parser!(u64).range(2..=MAX_FRAMES as u64))]
    frames: u64,
    /// Width in pixels (default: 640 for SVG, 480 for GIF, 800 for PNG).
    #[arg(long, value_parser = clap::value_parser!(u32).range(16..=4096))]
    width: Option<u32>,
    /// Seconds per loop.
    #[arg(long, default_value_t = 4.0, value_parser = parse_duration)]
    duration: f64,
    /// A target curve to overlay (.csv/.txt/.tsv, .json or .svg), in the mechanism's
    /// coordinates, drawn as given.
    #[arg(long, value_name = "CURVE")]
    target: Option<PathBuf>,
    /// Title line (default: the mechanism's name; SVG only, raster output has no text).
    #[arg(long)]
    title: Option<String>,
    /// Also draw the paths of the other moving joints.
    #[arg(long)]
    all_paths: bool,
}

/// The output path, checked to end in a known extension.
fn parse_output(text: &str) -> Result<PathBuf, String> {
    let path = PathBuf::from(text);
    AnimationKind::from_path(&path).map(|_| path)
}

fn parse_duration(text: &str) -> Result<f64, String> {
    match text.trim().trim_end_matches('s').parse::<f64>() {
        Ok(value) if value.is_finite() && value > 0.0 && value <= 3600.0 => Ok(value),
        _ => Err(format!(
            "`{text}` is not a duration in seconds (a number above 0, at most 3600)"
        )),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let mechanism = Mechanism::from_path(&args.mechanism)?;
    let target = match &args.target {
        Some(path) => Some(linksmith_curve::read_curve(path)?.points),
        None => None,
    };
    let options = AnimateOptions {
        kind: AnimationKind::from_path(&args.out).map_err(anyhow::Error::msg)?,
        frames: args.frames as usize,
        width: args.width,
        duration: args.duration,
        target,
        title: args.title.clone(),
        all_paths: args.all_paths,
    };
    let animation = animate(&mechanism, &options)
        .with_context(|| format!("cannot animate {}", args.mechanism.display()))?;
    if let Some(lock) = animation.lock {
        eprintln!(
            "warning: the mechanism locks at crank angle {:.6} rad (joint {} cannot be placed); \
             animating it there and back over the angles before",
            lock.angle, lock.joint
        );
    }
    write_atomic(&args.out, &animation.bytes)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    eprintln!(
        "wrote {} ({} bytes)",
        args.out.display(),
        animation.bytes.len()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations() {
        assert_eq!(parse_duration("2.5s"), Ok(2.5));
        assert!(parse_duration("0").is_err());
        assert!(parse_duration("x").is_err());
    }
}
