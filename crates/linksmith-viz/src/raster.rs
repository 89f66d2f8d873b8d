//! Raster output: PNG of any SVG and animated GIF of a mechanism, rendered with resvg.
//!
//! resvg is built without its text stack (no fonts are loaded), so text elements (titles,
//! captions, labels) are left out of raster pictures; everything else is drawn.

use linksmith_kin::Trajectories;
use linksmith_mech::Mechanism;
use resvg::{tiny_skia, usvg};

use crate::animate::{AnimationOptions, Mode, Scene};
use crate::error::{Error, Result};

/// The largest raster side in pixels.
pub const MAX_SIDE: u32 = 8192;

/// Options for [`animated_gif`].
#[derive(Debug, Clone, PartialEq)]
pub struct GifOptions {
    /// Width in pixels (height follows the picture). Default 480.
    pub width: u32,
    /// Frames in the GIF, sampled evenly from the trajectories' frames (at most that many;
    /// 0 means all of them). When the motion is a closed cycle (last frame = first), the
    /// repeated last frame is not sampled, so the loop does not stutter. Default 60.
    pub frames: usize,
    /// Delay between frames in hundredths of a second (browsers treat less than 2 as 10).
    /// Default 6.
    pub delay_centiseconds: u16,
    /// Palette quantisation sampling, 1 (best) to 30 (fastest). Default 10.
    pub speed: i32,
    /// What to draw (`width` and `duration` there are ignored).
    pub animation: AnimationOptions,
}

impl Default for GifOptions {
    fn default() -> Self {
        Self {
            width: 480,
            frames: 60,
            delay_centiseconds: 6,
            speed: 10,
            animation: AnimationOptions::default(),
        }
    }
}

/// Rasterises `svg` to a PNG `width` pixels wide (height from the SVG's aspect ratio).
/// Transparent where the SVG draws nothing; text is left out (see the module docs).
pub fn render_png(svg: &str, width: u32) -> Result<Vec<u8>> {
    let pixmap = rasterise(svg, width)?;
    pixmap.encode_png().map_err(|e| Error::Png(e.to_string()))
}

/// Parses and renders `svg` onto a new pixmap `width` pixels wide.
fn rasterise(svg: &str, width: u32) -> Result<tiny_skia::Pixmap> {
    let tree = usvg::Tree::from_str(svg, &usvg::Options::default())
        .map_err(|e| Error::Svg(e.to_string()))?;
    let size = tree.size();
    let height = (f64::from(width) * f64::from(size.height()) / f64::from(size.width())).round();
    let bad_size = || Error::Size {
        width: u64::from(width),
        height: height.max(0.0) as u64,
        max: MAX_SIDE,
    };
    if width == 0 || width > MAX_SIDE || !(1.0..=f64::from(MAX_SIDE)).contains(&height) {
        return Err(bad_size());
    }
    let height = height as u32;
    let mut pixmap = tiny_skia::Pixmap::new(width, height).ok_or_else(bad_size)?;
    let transform = tiny_skia::Transform::from_scale(
        width as f32 / size.width(),
        height as f32 / size.height(),
    );
    resvg::render(&tree, transform, &mut pixmap.as_mut());
    Ok(pixmap)
}

/// The frame indices a GIF of `options.frames` frames samples out of `steps`.
fn sample_frames(steps: usize, wanted: usize, cyclic: bool) -> Vec<usize> {
    let usable = if cyclic { steps - 1 } else { steps };
    let count = if wanted == 0 {
        usable
    } else {
        wanted.min(usable)
    };
    if count <= 1 {
        return vec![0];
    }
    (0..count)
        .map(|k| {
            let fraction = if cyclic {
                k as f64 / count as f64
            } else {
                k as f64 / (count - 1) as f64
            };
            ((fraction * (usable - usize::from(!cyclic)) as f64).round() as usize).min(steps - 1)
        })
        .collect()
}

/// An animated GIF (looping forever) of the scene of [`crate::animated_svg`]: each frame
/// is drawn as a static SVG ([`crate::frame_svg`]) and rasterised with resvg, then encoded
/// with the `gif` crate. One palette serves every frame (quantised with NeuQuant from the
/// frame with the whole path), and each frame after the first stores only the pixels that
/// changed (the rest transparent, cropped to the changed rectangle), which keeps files
/// small. Text is left out (see the module docs).
pub fn animated_gif(
    mechanism: &Mechanism,
    paths: &Trajectories,
    options: &GifOptions,
) -> Result<Vec<u8>> {
    let scene = Scene::new(mechanism, paths, &options.animation)?;
    let indices = sample_frames(scene.frames, options.frames, scene.is_cyclic());
    let render = |frame: usize| -> Result<(tiny_skia::Pixmap, u16, u16)> {
        let pixmap = rasterise(&scene.write(Mode::Frame(frame)), options.width)?;
        let (width, height) = (pixmap.width(), pixmap.height());
        match (u16::try_from(width), u16::try_from(height)) {
            (Ok(w), Ok(h)) => Ok((pixmap, w, h)),
            _ => Err(Error::Size {
                width: u64::from(width),
                height: u64::from(height),
                max: u32::from(u16::MAX),
            }),
        }
    };
    // The palette: every colour the animation uses shows in the last frame (whole path,
    // every link); index 255 is kept for "unchanged" (transparent).
    let (reference, width, height) = render(scene.frames - 1)?;
    let quantiser = color_quant::NeuQuant::new(options.speed.clamp(1, 30), 255, reference.data());
    let mut palette = quantiser.color_map_rgb();
    palette.resize(256 * 3, 0);
    let mut cache: std::collections::HashMap<[u8; 4], u8> = std::collections::HashMap::new();
    let mut index_of = |pixel: &[u8]| -> u8 {
        let key = [pixel[0], pixel[1], pixel[2], 255];
        *cache
            .entry(key)
            .or_insert_with(|| quantiser.index_of(&key) as u8)
    };

    let (w, h) = (usize::from(width), usize::from(height));
    let mut bytes = Vec::new();
    {
        let mut encoder = gif::Encoder::new(&mut bytes, width, height, &palette)?;
        encoder.set_repeat(gif::Repeat::Infinite)?;
        let mut previous: Option<Vec<u8>> = None;
        for &frame in &indices {
            let pixmap = render(frame)?.0;
            // The scene has an opaque white background, so premultiplied RGBA is plain RGBA.
            let current: Vec<u8> = pixmap.data().chunks_exact(4).map(&mut index_of).collect();
            let mut out = gif::Frame {
                delay: options.delay_centiseconds,
                dispose: gif::DisposalMethod::Keep,
                transparent: Some(TRANSPARENT),
                ..gif::Frame::default()
            };
            match &previous {
                None => {
                    out.width = width;
                    out.height = height;
                    out.buffer = std::borrow::Cow::Borrowed(&current);
                    encoder.write_frame(&out)?;
                }
                Some(previous) => {
                    let (x0, y0, x1, y1) = changed_rectangle(previous, &current, w, h);
                    let mut delta = Vec::with_capacity((x1 - x0) * (y1 - y0));
                    for y in y0..y1 {
                        for x in x0..x1 {
                            let k = y * w + x;
                            delta.push(if current[k] == previous[k] {
                                TRANSPARENT
                            } else {
                                current[k]
                            });
                        }
                    }
                    // Bounded by the picture size, which fits u16.
                    out.left = x0 as u16;
                    out.top = y0 as u16;
                    out.width = (x1 - x0) as u16;
                    out.height = (y1 - y0) as u16;
                    out.buffer = std::borrow::Cow::Owned(delta);
                    encoder.write_frame(&out)?;
                }
            }
            previous = Some(current);
        }
    }
    Ok(bytes)
}

/// The palette index that means "unchanged from the previous frame".
const TRANSPARENT: u8 = 255;

/// The smallest rectangle `[x0, x1) x [y0, y1)` holding every changed pixel; one pixel at
/// the origin when nothing changed (a GIF frame cannot be empty).
fn changed_rectangle(
    previous: &[u8],
    current: &[u8],
    width: usize,
    height: usize,
) -> (usize, usize, usize, usize) {
    let (mut x0, mut y0, mut x1, mut y1) = (width, height, 0, 0);
    for y in 0..height {
        let row = y * width..(y + 1) * width;
        let (a, b) = (&previous[row.clone()], &current[row]);
        if a == b {
            continue;
        }
        let first = a.iter().zip(b).position(|(p, q)| p != q).unwrap_or(0);
        let last = width - a.iter().zip(b).rev().position(|(p, q)| p != q).unwrap_or(0);
        x0 = x0.min(first);
        x1 = x1.max(last);
        y0 = y0.min(y);
        y1 = y + 1;
    }
    if x1 <= x0 || y1 <= y0 {
        (0, 0, 1, 1)
    } else {
        (x0, y0, x1, y1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::animate::{animation_angles, frame_svg, simulate_frames};
    use crate::test_support::fourbar;

    #[test]
    fn changed_rectangles() {
        let a = vec![0u8; 12];
        let mut b = a.clone();
        assert_eq!(changed_rectangle(&a, &b, 4, 3), (0, 0, 1, 1));
        b[5] = 1;
        b[10] = 1;
        assert_eq!(changed_rectangle(&a, &b, 4, 3), (1, 1, 3, 3));
    }

    #[test]
    fn sampling() {
        assert_eq!(sample_frames(5, 0, false), vec![0, 1, 2, 3, 4]);
        assert_eq!(sample_frames(5, 0, true), vec![0, 1, 2, 3]);
        assert_eq!(sample_frames(9, 3, false), vec![0, 4, 8]);
        assert_eq!(sample_frames(9, 4, true), vec![0, 2, 4, 6]);
        assert_eq!(sample_frames(3, 10, false), vec![0, 1, 2]);
        assert_eq!(sample_frames(1, 10, false), vec![0]);
    }

    #[test]
    fn gif_decodes_with_the_expected_frames_and_size() {
        let mechanism = fourbar();
        let angles = animation_angles(mechanism.crank_angle_range(), 25);
        let (paths, _) = simulate_frames(&mechanism, &angles);
        let options = GifOptions {
            width: 160,
            frames: 24,
            ..Default::default()
        };
        let bytes = animated_gif(&mechanism, &paths, &options).unwrap();
        let mut decoder = gif::DecodeOptions::new();
        decoder.set_color_output(gif::ColorOutput::RGBA);
        let mut decoder = decoder.read_info(bytes.as_slice()).unwrap();
        assert_eq!(decoder.width(), 160);
        let height = decoder.height();
        assert!(height > 50 && height < 300, "{height}");
        let mut frames = 0;
        while let Some(frame) = decoder.read_next_frame().unwrap() {
            assert_eq!(frame.delay, 6);
            if frames == 0 {
                assert_eq!((frame.width, frame.height), (160, height));
            }
            assert!(frame.left + frame.width <= 160 && frame.top + frame.height <= height);
            frames += 1;
        }
        assert_eq!(frames, 24);
    }

    #[test]
    fn gif_frames_composite_to_the_rendered_picture() {
        let mechanism = fourbar();
        let angles = animation_angles(mechanism.crank_angle_range(), 13);
        let (paths, _) = simulate_frames(&mechanism, &angles);
        let options = GifOptions {
            width: 200,
            frames: 0,
            ..Default::default()
        };
        let bytes = animated_gif(&mechanism, &paths, &options).unwrap();
        let mut decoder = gif::DecodeOptions::new();
        decoder.set_color_output(gif::ColorOutput::RGBA);
        let mut decoder = decoder.read_info(bytes.as_slice()).unwrap();
        let (w, h) = (usize::from(decoder.width()), usize::from(decoder.height()));
        let mut canvas = vec![0u8; w * h * 4];
        let mut frames = 0;
        while let Some(frame) = decoder.read_next_frame().unwrap() {
            let (left, top) = (usize::from(frame.left), usize::from(frame.top));
            for y in 0..usize::from(frame.height) {
                for x in 0..usize::from(frame.width) {
                    let source = (y * usize::from(frame.width) + x) * 4;
                    if frame.buffer[source + 3] > 0 {
                        let target = ((top + y) * w + left + x) * 4;
                        canvas[target..target + 4]
                            .copy_from_slice(&frame.buffer[source..source + 4]);
                    }
                }
            }
            frames += 1;
        }
        // 13 angles over a full turn: the repeated last one is left out.
        assert_eq!(frames, 12);
        let scene_options = AnimationOptions::default();
        let expected = rasterise(
            &frame_svg(&mechanism, &paths, 11, &scene_options).unwrap(),
            200,
        )
        .unwrap();
        let difference: u64 = canvas
            .iter()
            .zip(expected.data())
            .map(|(a, b)| u64::from(a.abs_diff(*b)))
            .sum();
        let mean = difference as f64 / canvas.len() as f64;
        assert!(mean < 3.0, "mean difference {mean}");
    }

    #[test]
    fn png_decodes() {
        let mechanism = fourbar();
        let angles = animation_angles(mechanism.crank_angle_range(), 24);
        let (paths, _) = simulate_frames(&mechanism, &angles);
        let svg = frame_svg(&mechanism, &paths, 23, &AnimationOptions::default()).unwrap();
        let bytes = render_png(&svg, 200).unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut buffer = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buffer).unwrap();
        assert_eq!(info.width, 200);
        // Not blank: some pixels are not white.
        assert!(buffer.chunks(4).any(|p| p[0] < 200));
    }

    #[test]
    fn bad_svg_and_sizes_are_errors() {
        assert!(matches!(render_png("<svg", 100), Err(Error::Svg(_))));
        let svg = r#"<svg xmlns="http://www.w3.org/2000/svg" width="10" height="10"/>"#;
        assert!(matches!(render_png(svg, 0), Err(Error::Size { .. })));
        assert!(render_png(svg, 16).is_ok());
    }
}
