//! `linksmith animate`: the mechanism turning through its crank-angle range, as an
//! animated SVG, an animated GIF or a PNG still (the kind chosen by the output's extension).

use std::path::{Path, PathBuf};

use anyhow::Context;
use linksmith_mech::Mechanism;
use linksmith_viz::{
    AnimationOptions, GifOptions, animated_gif, animated_svg, animation_paths, frame_svg,
    render_png,
};

use crate::util::write_atomic;

/// The most frames `--frames` may ask for.
const MAX_FRAMES: usize = 5000;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Svg,
    Gif,
    Png,
}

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
    kind_of(&path).map(|_| path)
}

fn kind_of(path: &Path) -> Result<Kind, String> {
    let extension = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match extension.as_str() {
        "svg" => Ok(Kind::Svg),
        "gif" => Ok(Kind::Gif),
        "png" => Ok(Kind::Png),
        "" => Err("the output kind comes from the file extension: use .svg, .gif or .png".into()),
        other => Err(format!(
            "unsupported output extension `.{other}`: use .svg (animated), .gif (animated) or .png (still)"
        )),
    }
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
    let kind = kind_of(&args.out).map_err(anyhow::Error::msg)?;
    let mechanism = Mechanism::from_path(&args.mechanism)?;
    let target = match &args.target {
        Some(path) => Some(linksmith_curve::read_curve(path)?.points),
        None => None,
    };
    let frames = args.frames as usize;
    let range = mechanism.crank_angle_range();
    // Every animation ends where it starts. A GIF leaves out that repeated last frame, so
    // it gets one more angle to keep `--frames` distinct frames.
    let steps = if kind == Kind::Gif {
        frames + 1
    } else {
        frames
    };
    let (paths, lock) = animation_paths(&mechanism, range, steps);
    if let Some(lock) = lock {
        if lock.index < 2 {
            anyhow::bail!(
                "{}: the mechanism locks at crank angle {:.6} rad (joint {} cannot be placed), \
                 before there is anything to animate",
                args.mechanism.display(),
                lock.angle,
                lock.joint
            );
        }
        eprintln!(
            "warning: the mechanism locks at crank angle {:.6} rad (joint {} cannot be placed); \
             animating it there and back over the angles before",
            lock.angle, lock.joint
        );
    }
    let options = AnimationOptions {
        width: f64::from(args.width.unwrap_or(640)),
        duration: args.duration,
        target,
        title: args
            .title
            .clone()
            .or_else(|| mechanism.name().map(str::to_string)),
        caption: None,
        all_paths: args.all_paths,
        ..Default::default()
    };
    let bytes = match kind {
        Kind::Svg => animated_svg(&mechanism, &paths, &options)?.into_bytes(),
        Kind::Png => {
            let still = frame_svg(&mechanism, &paths, paths.steps() - 1, &options)?;
            render_png(&still, args.width.unwrap_or(800))?
        }
        Kind::Gif => {
            let delay = (args.duration * 100.0 / frames as f64)
                .round()
                .clamp(2.0, 6000.0) as u16;
            animated_gif(
                &mechanism,
                &paths,
                &GifOptions {
                    width: args.width.unwrap_or(480),
                    frames: 0,
                    delay_centiseconds: delay,
                    animation: options,
                    ..Default::default()
                },
            )?
        }
    };
    write_atomic(&args.out, &bytes)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    eprintln!("wrote {} ({} bytes)", args.out.display(), bytes.len());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_kinds() {
        assert_eq!(kind_of(Path::new("a/b.SVG")), Ok(Kind::Svg));
        assert_eq!(kind_of(Path::new("b.gif")), Ok(Kind::Gif));
        assert_eq!(kind_of(Path::new("b.png")), Ok(Kind::Png));
        assert!(kind_of(Path::new("b.bmp")).unwrap_err().contains(".bmp"));
        assert!(kind_of(Path::new("b")).is_err());
        assert_eq!(parse_duration("2.5s"), Ok(2.5));
        assert!(parse_duration("0").is_err());
        assert!(parse_duration("x").is_err());
    }
}
