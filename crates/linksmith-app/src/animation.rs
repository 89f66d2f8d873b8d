//! A mechanism turning through its crank-angle range as an animated SVG, an animated GIF or
//! a PNG still.

use std::path::Path;

use linksmith_kin::Lock;
use linksmith_mech::Mechanism;
use linksmith_viz::{
    AnimationOptions, GifOptions, animated_gif, animated_svg, animation_paths, frame_svg,
    render_png,
};

/// Most frames an animation may have.
pub const MAX_FRAMES: usize = 5000;

/// What to make.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AnimationKind {
    /// Animated SVG.
    Svg,
    /// Animated GIF.
    Gif,
    /// A PNG still of the last frame.
    Png,
}

impl AnimationKind {
    /// The kind an output file's extension asks for.
    pub fn from_path(path: &Path) -> Result<Self, String> {
        let extension = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        match extension.as_str() {
            "svg" => Ok(Self::Svg),
            "gif" => Ok(Self::Gif),
            "png" => Ok(Self::Png),
            "" => {
                Err("the output kind comes from the file extension: use .svg, .gif or .png".into())
            }
            other => Err(format!(
                "unsupported output extension `.{other}`: use .svg (animated), .gif (animated) or .png (still)"
            )),
        }
    }
}

/// How to animate.
#[derive(Clone, Debug, PartialEq)]
pub struct AnimateOptions {
    pub kind: AnimationKind,
    /// Frames, 2 to [`MAX_FRAMES`].
    pub frames: usize,
    /// Picture width in pixels (default: 640 for SVG, 480 for GIF, 800 for PNG).
    pub width: Option<u32>,
    /// Seconds per crank turn (or per sweep of the crank-angle range).
    pub duration: f64,
    /// A target curve drawn under the motion.
    pub target: Option<Vec<[f64; 2]>>,
    /// Title (default: the mechanism's name).
    pub title: Option<String>,
    /// Draw every moving joint's path, not only the target joint's.
    pub all_paths: bool,
}

impl AnimateOptions {
    /// Checks the values.
    pub fn validate(&self) -> anyhow::Result<()> {
        anyhow::ensure!(
            (2..=MAX_FRAMES).contains(&self.frames),
            "frames must be between 2 and {MAX_FRAMES}, got {}",
            self.frames
        );
        anyhow::ensure!(
            self.duration.is_finite() && self.duration > 0.0 && self.duration <= 3600.0,
            "the duration must be above 0 and at most 3600 s, got {}",
            self.duration
        );
        if let Some(width) = self.width {
            anyhow::ensure!(
                (16..=4096).contains(&width),
                "the width must be between 16 and 4096 pixels, got {width}"
            );
        }
        Ok(())
    }
}

/// The file's bytes, and where the mechanism locks if it does (it is then animated there
/// and back over the angles before).
#[derive(Debug, Clone)]
pub struct Animation {
    pub bytes: Vec<u8>,
    pub lock: Option<Lock>,
}

/// Animates `mechanism`.
pub fn animate(mechanism: &Mechanism, options: &AnimateOptions) -> anyhow::Result<Animation> {
    options.validate()?;
    let frames = options.frames;
    // Every animation ends where it starts. A GIF leaves out that repeated last frame, so
    // it gets one more angle to keep `frames` distinct frames.
    let steps = if options.kind == AnimationKind::Gif {
        frames + 1
    } else {
        frames
    };
    let (paths, lock) = animation_paths(mechanism, mechanism.crank_angle_range(), steps);
    if let Some(lock) = lock
        && lock.index < 2
    {
        anyhow::bail!(
            "the mechanism locks at crank angle {:.6} rad (joint {} cannot be placed), \
             before there is anything to animate",
            lock.angle,
            lock.joint
        );
    }
    let animation = AnimationOptions {
        width: f64::from(options.width.unwrap_or(640)),
        duration: options.duration,
        target: options.target.clone(),
        title: options
            .title
            .clone()
            .or_else(|| mechanism.name().map(str::to_string)),
        caption: None,
        all_paths: options.all_paths,
        ..Default::default()
    };
    let bytes = match options.kind {
        AnimationKind::Svg => animated_svg(mechanism, &paths, &animation)?.into_bytes(),
        AnimationKind::Png => {
            let still = frame_svg(mechanism, &paths, paths.steps() - 1, &animation)?;
            render_png(&still, options.width.unwrap_or(800))?
        }
        AnimationKind::Gif => {
            let delay = (options.duration * 100.0 / frames as f64)
                .round()
                .clamp(2.0, 6000.0) as u16;
            animated_gif(
                mechanism,
                &paths,
                &GifOptions {
                    width: options.width.unwrap_or(480),
                    frames: 0,
                    delay_centiseconds: delay,
                    animation,
                    ..Default::default()
                },
            )?
        }
    };
    Ok(Animation { bytes, lock })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_kinds_come_from_the_extension() {
        assert_eq!(
            AnimationKind::from_path(Path::new("a/b.SVG")),
            Ok(AnimationKind::Svg)
        );
        assert_eq!(
            AnimationKind::from_path(Path::new("b.gif")),
            Ok(AnimationKind::Gif)
        );
        assert_eq!(
            AnimationKind::from_path(Path::new("b.png")),
            Ok(AnimationKind::Png)
        );
        assert!(
            AnimationKind::from_path(Path::new("b.bmp"))
                .unwrap_err()
                .contains(".bmp")
        );
        assert!(AnimationKind::from_path(Path::new("b")).is_err());
    }

    #[test]
    fn a_fourbar_animates_as_svg_and_gif() {
        let mechanism = Mechanism::from_json_str(
            r#"{"positions": [[0,0],[0,1],[3,3],[4,0]], "ground": [true,false,false,true],
                "edges": [[0,1],[1,2],[2,3]], "crank": [0,1], "target": 2}"#,
            "test",
        )
        .unwrap();
        let mut options = AnimateOptions {
            kind: AnimationKind::Svg,
            frames: 12,
            width: None,
            duration: 2.0,
            target: None,
            title: None,
            all_paths: false,
        };
        let svg = animate(&mechanism, &options).unwrap();
        assert!(svg.lock.is_none());
        assert!(String::from_utf8(svg.bytes).unwrap().contains("<animate"));
        options.kind = AnimationKind::Gif;
        options.width = Some(64);
        let gif = animate(&mechanism, &options).unwrap();
        assert_eq!(&gif.bytes[..6], b"GIF89a");
        options.frames = 1;
        assert!(
            animate(&mechanism, &options)
                .unwrap_err()
                .to_string()
                .contains("frames")
        );
    }
}
