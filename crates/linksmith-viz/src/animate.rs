//! Animated mechanism pictures: an SVG that moves by itself (SMIL `<animate>`, no script),
//! and the same scene drawn at one frame (for GIF frames and stills).
//!
//! The scene: links as bars (the crank in red), ground joints as pivots over a hatched
//! base, the traced joint's path drawn progressively behind the moving linkage (a faint copy
//! of the whole path under it), and an optional target curve overlaid in orange.
//!
//! Pictures use their own units: 1000 wide, y down; the mechanism is fitted into it with
//! y up. Coordinates are written to 0.1 unit, which keeps animations small.

use std::fmt::Write as _;

use linksmith_kin::{CrankAngles, Linkage, Lock, Trajectories, simulate};
use linksmith_mech::Mechanism;

use crate::error::{Error, Result};
use crate::fmt::{Num, escape, round_tenth};

pub(crate) const LINK_COLOUR: &str = "#33415c";
pub(crate) const CRANK_COLOUR: &str = "#d1495b";
pub(crate) const PATH_COLOUR: &str = "#7d8597";
pub(crate) const TRACED_COLOUR: &str = "#00798c";
pub(crate) const TARGET_COLOUR: &str = "#edae49";

/// Width of the picture in its own units.
const VIEW_WIDTH: f64 = 1000.0;
/// Margin around the mechanism, picture units (room for ground symbols and joints).
const MARGIN: f64 = 40.0;
const LINK_WIDTH: f64 = 13.0;
const JOINT_RADIUS: f64 = 8.5;
const TITLE_BAND: f64 = 58.0;
const CAPTION_BAND: f64 = 46.0;

/// How to draw an animation ([`animated_svg`], [`frame_svg`], [`crate::animated_gif`]).
#[derive(Debug, Clone, PartialEq)]
pub struct AnimationOptions {
    /// Displayed width in pixels (the `width` attribute; height follows). Default 640.
    pub width: f64,
    /// Seconds for one pass through all frames. Default 4.
    pub duration: f64,
    /// A target curve to overlay, in mechanism coordinates (drawn as given, not registered).
    /// Default none.
    pub target: Option<Vec<[f64; 2]>>,
    /// A title line at the top. Default none.
    pub title: Option<String>,
    /// A caption line at the bottom (e.g. metrics). Default none.
    pub caption: Option<String>,
    /// Also draw the paths of the other moving joints, faintly. Default false.
    pub all_paths: bool,
    /// Prefix for the ids inside the SVG, so that several animations can share one HTML
    /// page. Default `"ls"`.
    pub id_prefix: String,
}

impl Default for AnimationOptions {
    fn default() -> Self {
        Self {
            width: 640.0,
            duration: 4.0,
            target: None,
            title: None,
            caption: None,
            all_paths: false,
            id_prefix: "ls".to_string(),
        }
    }
}

/// Crank angles for an animation over `range` (radians) with `frames` frames.
///
/// A full turn (the range spans a nonzero multiple of 2π) is `linspace(start, end, frames)`,
/// whose first and last frames coincide, so the loop is seamless. Any other range is swept
/// forward over the first half of the frames and back over the rest, so the loop has no
/// jump either.
pub fn animation_angles(range: [f64; 2], frames: usize) -> CrankAngles {
    let [start, end] = range;
    let turns = (end - start) / std::f64::consts::TAU;
    let full_turn = turns.abs() > 0.5 && (turns - turns.round()).abs() < 1e-9;
    if full_turn || frames < 3 {
        return CrankAngles::linspace(start, end, frames);
    }
    let forward = frames / 2 + 1;
    let sweep = CrankAngles::linspace(start, end, forward);
    let mut angles = sweep.angles().to_vec();
    // Back again, without repeating the end, ending on the start.
    let back = frames - forward;
    for k in 1..=back {
        let fraction = k as f64 / back as f64;
        angles.push(end + (start - end) * fraction);
    }
    CrankAngles::from_angles(angles)
}

/// Simulates `mechanism` at `angles`. Returns the trajectories over the frames where it
/// assembles (all of them, or those before the lock) and the lock, if any.
pub fn simulate_frames(
    mechanism: &Mechanism,
    angles: &CrankAngles,
) -> (Trajectories, Option<Lock>) {
    let linkage = Linkage::new(mechanism);
    let mut paths = Trajectories::default();
    let lock = simulate(&linkage, mechanism.positions(), angles, &mut paths).lock();
    if let Some(lock) = lock {
        let kept = CrankAngles::from_angles(angles.angles()[..lock.index].to_vec());
        simulate(&linkage, mechanism.positions(), &kept, &mut paths);
    }
    (paths, lock)
}

/// The frames of an animation of `mechanism` over `range` (radians): `frames` angles from
/// [`animation_angles`], simulated. When the mechanism locks part-way, the animation
/// sweeps there and back over the part before the lock instead (still `frames` frames,
/// so it rocks rather than jumps); the lock is returned. With fewer than two assembled
/// angles the trajectories hold only those.
pub fn animation_paths(
    mechanism: &Mechanism,
    range: [f64; 2],
    frames: usize,
) -> (Trajectories, Option<Lock>) {
    let angles = animation_angles(range, frames);
    let (paths, lock) = simulate_frames(mechanism, &angles);
    match lock {
        Some(found) if found.index >= 2 => {
            let reachable = [range[0], angles.angles()[found.index - 1]];
            let (paths, _) = simulate_frames(mechanism, &animation_angles(reachable, frames));
            (paths, lock)
        }
        _ => (paths, lock),
    }
}

/// An SVG that animates `mechanism` through the frames of `paths` (which must come from
/// simulating this mechanism, e.g. over [`animation_angles`]), looping forever.
///
/// Plain SVG 1.1 with SMIL `<animate>` elements (one `values` entry per frame): it plays in
/// any browser, also as an `<img>` and on GitHub, with no script. Renderers without SMIL show
/// frame 0 with the whole path faintly. Elements carry classes: `link` (and `crank`),
/// `joint`, `ground`, `traced`, `traced-ghost`, `target`, `joint-path`, `title`, `caption`.
pub fn animated_svg(
    mechanism: &Mechanism,
    paths: &Trajectories,
    options: &AnimationOptions,
) -> Result<String> {
    let scene = Scene::new(mechanism, paths, options)?;
    Ok(scene.write(Mode::Animated))
}

/// The scene of [`animated_svg`] frozen at frame `frame` (clamped to the last), with the
/// traced path drawn up to that frame; static SVG, no animation. Frame `steps - 1` shows the
/// whole path.
pub fn frame_svg(
    mechanism: &Mechanism,
    paths: &Trajectories,
    frame: usize,
    options: &AnimationOptions,
) -> Result<String> {
    let scene = Scene::new(mechanism, paths, options)?;
    let frame = frame.min(scene.frames - 1);
    Ok(scene.write(Mode::Frame(frame)))
}

#[derive(Clone, Copy, PartialEq)]
pub(crate) enum Mode {
    Animated,
    Frame(usize),
}

/// Everything needed to draw the animation, in picture units, rounded as written.
pub(crate) struct Scene<'a> {
    mechanism: &'a Mechanism,
    options: &'a AnimationOptions,
    /// Number of frames.
    pub(crate) frames: usize,
    height: f64,
    /// `joints[j][t]`: joint `j` at frame `t`.
    joints: Vec<Vec<[f64; 2]>>,
    target: Option<Vec<[f64; 2]>>,
}

impl<'a> Scene<'a> {
    pub(crate) fn new(
        mechanism: &'a Mechanism,
        paths: &Trajectories,
        options: &'a AnimationOptions,
    ) -> Result<Self> {
        let n = mechanism.joint_count();
        if paths.joint_count() != n {
            return Err(Error::Mismatch {
                paths: paths.joint_count(),
                mechanism: n,
            });
        }
        let frames = paths.steps();
        if frames == 0 {
            return Err(Error::NoFrames);
        }
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        let mut grow = |p: [f64; 2]| {
            if p[0].is_finite() && p[1].is_finite() {
                for d in 0..2 {
                    min[d] = min[d].min(p[d]);
                    max[d] = max[d].max(p[d]);
                }
            }
        };
        for joint in 0..n {
            for t in 0..frames {
                grow(paths.point(joint, t));
            }
        }
        if let Some(target) = &options.target {
            target.iter().copied().for_each(&mut grow);
        }
        let centre = [(min[0] + max[0]) / 2.0, (min[1] + max[1]) / 2.0];
        let mut world_width = max[0] - min[0];
        let mut world_height = max[1] - min[1];
        let span = world_width.max(world_height).max(1e-9);
        world_width = world_width.max(span * 0.05);
        world_height = world_height.max(span * 0.05);
        // Keep the picture between landscape and moderately tall.
        world_height = world_height.max(0.45 * world_width);
        world_width = world_width.max(world_height / 1.5);
        let scale = (VIEW_WIDTH - 2.0 * MARGIN) / world_width;
        let top = if options.title.is_some() {
            TITLE_BAND
        } else {
            0.0
        };
        let bottom = if options.caption.is_some() {
            CAPTION_BAND
        } else {
            0.0
        };
        let height = top + world_height * scale + 2.0 * MARGIN + bottom;
        let left = centre[0] - world_width / 2.0;
        let upper = centre[1] + world_height / 2.0;
        let map = |p: [f64; 2]| -> [f64; 2] {
            [
                round_tenth(MARGIN + (p[0] - left) * scale),
                round_tenth(top + MARGIN + (upper - p[1]) * scale),
            ]
        };
        let joints = (0..n)
            .map(|joint| (0..frames).map(|t| map(paths.point(joint, t))).collect())
            .collect();
        let target = options
            .target
            .as_ref()
            .map(|curve| curve.iter().map(|&p| map(p)).collect());
        Ok(Self {
            mechanism,
            options,
            frames,
            height: height.ceil(),
            joints,
            target,
        })
    }

    /// True when the last frame repeats the first (a closed cycle), so a looping raster
    /// animation can leave it out.
    pub(crate) fn is_cyclic(&self) -> bool {
        self.frames > 2
            && self.joints.iter().all(|path| {
                let (a, b) = (path[0], path[self.frames - 1]);
                (a[0] - b[0]).abs() <= 0.1 && (a[1] - b[1]).abs() <= 0.1
            })
    }

    /// Picture height in its units (width is 1000).
    pub(crate) fn aspect(&self) -> f64 {
        self.height / VIEW_WIDTH
    }

    pub(crate) fn write(&self, mode: Mode) -> String {
        let options = self.options;
        let id = escape(&options.id_prefix);
        let mut out = String::with_capacity(16 * 1024);
        let width = options.width.max(1.0);
        let _ = write!(
            out,
            r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {vw} {vh}" width="{w}" height="{h}" class="linksmith-animation" font-family="system-ui, -apple-system, 'Segoe UI', Helvetica, Arial, sans-serif">"#,
            vw = VIEW_WIDTH,
            vh = self.height,
            w = Num(width),
            h = Num(width * self.aspect()),
        );
        if let Some(title) = &options.title {
            let _ = write!(out, "<title>{}</title>", escape(title));
        }
        let _ = write!(
            out,
            r#"<defs><pattern id="{id}-hatch" patternUnits="userSpaceOnUse" width="7" height="7" patternTransform="rotate(45)"><rect width="7" height="7" fill="white"/><line x1="0" y1="0" x2="0" y2="7" stroke="{LINK_COLOUR}" stroke-width="2.5"/></pattern></defs>"#
        );
        let _ = write!(
            out,
            r#"<rect class="background" width="{VIEW_WIDTH}" height="{}" fill="white"/>"#,
            self.height
        );

        let mechanism = self.mechanism;
        let target_joint = mechanism.target();
        let at = |joint: usize| -> [f64; 2] {
            match mode {
                Mode::Animated => self.joints[joint][0],
                Mode::Frame(t) => self.joints[joint][t],
            }
        };

        // Curves behind the linkage.
        if let Some(target) = &self.target
            && target.len() >= 2
        {
            let _ = write!(
                out,
                r#"<path class="target" d="{}" fill="none" stroke="{TARGET_COLOUR}" stroke-width="4" stroke-dasharray="12 8" stroke-linecap="round"/>"#,
                path_data(&close_if_near(target))
            );
        }
        if options.all_paths {
            for joint in 0..mechanism.joint_count() {
                if joint == target_joint || !moves(&self.joints[joint]) {
                    continue;
                }
                let _ = write!(
                    out,
                    r#"<path class="joint-path" d="{}" fill="none" stroke="{PATH_COLOUR}" stroke-width="2" stroke-opacity="0.55"/>"#,
                    path_data(&self.joints[joint])
                );
            }
        }
        // The crank tip's circle, faintly.
        let tip = mechanism.crank().tip;
        if tip != target_joint && !options.all_paths && moves(&self.joints[tip]) {
            let _ = write!(
                out,
                r#"<path class="crank-path" d="{}" fill="none" stroke="{CRANK_COLOUR}" stroke-width="2" stroke-opacity="0.35" stroke-dasharray="6 6"/>"#,
                path_data(&self.joints[tip])
            );
        }
        let traced = &self.joints[target_joint];
        if self.frames >= 2 {
            let _ = write!(
                out,
                r#"<path class="traced-ghost" d="{}" fill="none" stroke="{TRACED_COLOUR}" stroke-width="3" stroke-opacity="0.22" stroke-linejoin="round"/>"#,
                path_data(traced)
            );
        }
        match mode {
            Mode::Animated => self.write_progressive_path(&mut out, traced),
            Mode::Frame(t) => {
                if t >= 1 {
                    let _ = write!(
                        out,
                        r#"<path class="traced" d="{}" fill="none" stroke="{TRACED_COLOUR}" stroke-width="5" stroke-linejoin="round" stroke-linecap="round"/>"#,
                        path_data(&traced[..=t])
                    );
                }
            }
        }

        // Ground symbols: a pivot triangle standing on a hatched base.
        for joint in 0..mechanism.joint_count() {
            if !mechanism.ground()[joint] {
                continue;
            }
            let [x, y] = at(joint);
            let (half, tall, base) = (19.0, 28.0, 30.0);
            let _ = write!(
                out,
                r#"<g class="ground"><polygon points="{},{} {},{} {},{}" fill="white" stroke="{LINK_COLOUR}" stroke-width="3" stroke-linejoin="round"/><rect x="{}" y="{}" width="{}" height="13" fill="url(#{id}-hatch)"/><line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{LINK_COLOUR}" stroke-width="3" stroke-linecap="round"/></g>"#,
                Num(x),
                Num(y),
                Num(x - half),
                Num(y + tall),
                Num(x + half),
                Num(y + tall),
                Num(x - base),
                Num(y + tall),
                Num(2.0 * base),
                Num(x - base),
                Num(y + tall),
                Num(x + base),
                Num(y + tall),
            );
        }

        // Links: the crank drawn last so it shows on top.
        let crank = mechanism.crank();
        let is_crank = |&[i, j]: &[usize; 2]| {
            (i == crank.pivot && j == crank.tip) || (i == crank.tip && j == crank.pivot)
        };
        let mut edges: Vec<[usize; 2]> = mechanism.edges().to_vec();
        edges.sort_by_key(|edge| is_crank(edge));
        let _ = write!(
            out,
            r#"<g class="links" stroke-linecap="round" stroke-width="{LINK_WIDTH}">"#
        );
        for edge in &edges {
            let [i, j] = *edge;
            let crank_link = is_crank(edge);
            let (class, colour, opacity) = if crank_link {
                ("link crank", CRANK_COLOUR, 0.95)
            } else {
                ("link", LINK_COLOUR, 0.8)
            };
            let (a, b) = (at(i), at(j));
            let _ = write!(
                out,
                r#"<line class="{class}" stroke="{colour}" stroke-opacity="{opacity}" x1="{}" y1="{}" x2="{}" y2="{}""#,
                Num(a[0]),
                Num(a[1]),
                Num(b[0]),
                Num(b[1])
            );
            if mode == Mode::Animated {
                let mut children = String::new();
                self.animate(&mut children, "x1", &self.joints[i], 0);
                self.animate(&mut children, "y1", &self.joints[i], 1);
                self.animate(&mut children, "x2", &self.joints[j], 0);
                self.animate(&mut children, "y2", &self.joints[j], 1);
                close(&mut out, "line", &children);
            } else {
                out.push_str("/>");
            }
        }
        out.push_str("</g>");

        // Joints.
        let _ = write!(
            out,
            r#"<g class="joints" stroke="{LINK_COLOUR}" stroke-width="3">"#
        );
        for joint in 0..mechanism.joint_count() {
            let [x, y] = at(joint);
            let is_target = joint == target_joint;
            let (class, fill, radius) = if is_target {
                ("joint target-joint", TRACED_COLOUR, JOINT_RADIUS * 1.4)
            } else {
                ("joint", "white", JOINT_RADIUS)
            };
            let _ = write!(
                out,
                r#"<circle class="{class}" cx="{}" cy="{}" r="{radius}" fill="{fill}""#,
                Num(x),
                Num(y)
            );
            if mode == Mode::Animated {
                let mut children = String::new();
                self.animate(&mut children, "cx", &self.joints[joint], 0);
                self.animate(&mut children, "cy", &self.joints[joint], 1);
                close(&mut out, "circle", &children);
            } else {
                out.push_str("/>");
            }
        }
        out.push_str("</g>");

        if let Some(title) = &options.title {
            let _ = write!(
                out,
                r#"<text class="title" x="{MARGIN}" y="40" font-size="28" font-weight="600" fill="{LINK_COLOUR}">{}</text>"#,
                escape(title)
            );
        }
        if let Some(caption) = &options.caption {
            let _ = write!(
                out,
                r#"<text class="caption" x="{MARGIN}" y="{}" font-size="21" fill="{PATH_COLOUR}">{}</text>"#,
                Num(self.height - 16.0),
                escape(caption)
            );
        }
        out.push_str("</svg>");
        out
    }

    /// An `<animate>` of `attribute` over the frames of coordinate `axis` of `path`, unless
    /// that coordinate never changes.
    fn animate(&self, out: &mut String, attribute: &str, path: &[[f64; 2]], axis: usize) {
        let first = path[0][axis];
        if path.iter().all(|p| p[axis] == first) {
            return;
        }
        let _ = write!(
            out,
            r#"<animate attributeName="{attribute}" dur="{}s" repeatCount="indefinite" values=""#,
            self.duration()
        );
        for (t, p) in path.iter().enumerate() {
            if t > 0 {
                out.push(';');
            }
            let _ = write!(out, "{}", Num(p[axis]));
        }
        out.push_str(r#""/>"#);
    }

    fn duration(&self) -> String {
        let duration = if self.options.duration.is_finite() && self.options.duration > 0.0 {
            self.options.duration
        } else {
            4.0
        };
        let text = format!("{duration:.3}");
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    }

    /// The traced path revealed frame by frame: the dash offset at each frame is the
    /// fraction of the path's length not yet traced, so the drawn end follows the joint.
    fn write_progressive_path(&self, out: &mut String, traced: &[[f64; 2]]) {
        let mut cumulative = Vec::with_capacity(traced.len());
        let mut length = 0.0;
        cumulative.push(0.0);
        for pair in traced.windows(2) {
            length += (pair[1][0] - pair[0][0]).hypot(pair[1][1] - pair[0][1]);
            cumulative.push(length);
        }
        if traced.len() < 2 || length <= 0.0 {
            return;
        }
        let _ = write!(
            out,
            r#"<path class="traced" d="{}" fill="none" stroke="{TRACED_COLOUR}" stroke-width="5" stroke-linejoin="round" stroke-linecap="butt" pathLength="1" stroke-dasharray="1 2" stroke-dashoffset="1"><animate attributeName="stroke-dashoffset" dur="{}s" repeatCount="indefinite" values=""#,
            path_data(traced),
            self.duration()
        );
        for (t, done) in cumulative.iter().enumerate() {
            if t > 0 {
                out.push(';');
            }
            let remaining = 1.0 - done / length;
            let _ = write!(out, "{}", trim_fraction(remaining));
        }
        out.push_str(r#""/></path>"#);
    }
}

/// A fraction in [0, 1] to 5 decimals, without trailing zeros.
fn trim_fraction(v: f64) -> String {
    let text = format!("{:.5}", v.clamp(0.0, 1.0));
    let text = text.trim_end_matches('0').trim_end_matches('.');
    if text.is_empty() {
        "0".to_string()
    } else {
        text.to_string()
    }
}

fn moves(path: &[[f64; 2]]) -> bool {
    path.iter().any(|p| *p != path[0])
}

fn close(out: &mut String, tag: &str, children: &str) {
    if children.is_empty() {
        out.push_str("/>");
    } else {
        let _ = write!(out, ">{children}</{tag}>");
    }
}

/// `points` with the first point appended when the gap between the ends is no more than
/// 2.5 times the median step (a closed curve sampled without repeating its start), else
/// as given.
pub(crate) fn close_if_near(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out = points.to_vec();
    if points.len() < 4 {
        return out;
    }
    let distance = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let mut steps: Vec<f64> = points.windows(2).map(|w| distance(w[0], w[1])).collect();
    steps.sort_by(f64::total_cmp);
    let median = steps[steps.len() / 2];
    let gap = distance(points[0], points[points.len() - 1]);
    if gap > 0.0 && gap <= 2.5 * median {
        out.push(points[0]);
    }
    out
}

/// `M x y L x y ...` for points already in picture units.
pub(crate) fn path_data(points: &[[f64; 2]]) -> String {
    let mut data = String::with_capacity(points.len() * 12);
    for (index, p) in points.iter().enumerate() {
        let _ = write!(
            data,
            "{}{} {}",
            if index == 0 { "M" } else { " " },
            Num(p[0]),
            Num(p[1])
        );
    }
    data
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::fourbar;

    fn count_class(xml: &roxmltree::Document, class: &str) -> usize {
        xml.descendants()
            .filter(|n| {
                n.attribute("class")
                    .is_some_and(|c| c.split(' ').any(|w| w == class))
            })
            .count()
    }

    #[test]
    fn animated_svg_is_xml_with_every_link_and_frame() {
        let mechanism = fourbar();
        let angles = animation_angles(mechanism.crank_angle_range(), 24);
        let (paths, lock) = simulate_frames(&mechanism, &angles);
        assert!(lock.is_none());
        let options = AnimationOptions {
            target: Some(vec![[0.0, 40.0], [10.0, 50.0], [20.0, 40.0]]),
            title: Some("four-bar <test>".into()),
            caption: Some("CD 0.1 & OD 0.2".into()),
            all_paths: true,
            ..Default::default()
        };
        let text = animated_svg(&mechanism, &paths, &options).unwrap();
        let xml = roxmltree::Document::parse(&text).unwrap();
        assert_eq!(count_class(&xml, "link"), mechanism.edges().len());
        assert_eq!(count_class(&xml, "crank"), 1);
        assert_eq!(count_class(&xml, "joint"), mechanism.joint_count());
        assert_eq!(count_class(&xml, "ground"), 2);
        assert_eq!(count_class(&xml, "traced"), 1);
        assert_eq!(count_class(&xml, "target"), 1);
        assert_eq!(count_class(&xml, "title"), 1);
        let animations: Vec<_> = xml
            .descendants()
            .filter(|n| n.has_tag_name("animate"))
            .collect();
        // 3 moving joints (cx, cy) + 4 links with at least one moving end + the path.
        assert!(animations.len() > 10, "{}", animations.len());
        for animation in &animations {
            let values = animation.attribute("values").unwrap();
            assert_eq!(values.split(';').count(), 24);
            assert_eq!(animation.attribute("dur"), Some("4s"));
        }
        // The traced path is revealed from nothing to everything.
        let reveal = animations
            .iter()
            .find(|n| n.attribute("attributeName") == Some("stroke-dashoffset"))
            .unwrap();
        let values: Vec<f64> = reveal
            .attribute("values")
            .unwrap()
            .split(';')
            .map(|v| v.parse().unwrap())
            .collect();
        assert_eq!(values[0], 1.0);
        assert_eq!(values[23], 0.0);
        assert!(values.windows(2).all(|w| w[1] <= w[0]));
    }

    #[test]
    fn frames_draw_the_path_so_far() {
        let mechanism = fourbar();
        let angles = animation_angles(mechanism.crank_angle_range(), 12);
        let (paths, _) = simulate_frames(&mechanism, &angles);
        let options = AnimationOptions::default();
        let first = frame_svg(&mechanism, &paths, 0, &options).unwrap();
        let xml = roxmltree::Document::parse(&first).unwrap();
        assert_eq!(count_class(&xml, "traced"), 0);
        assert_eq!(
            xml.descendants()
                .filter(|n| n.has_tag_name("animate"))
                .count(),
            0
        );
        let later = frame_svg(&mechanism, &paths, 99, &options).unwrap();
        let xml = roxmltree::Document::parse(&later).unwrap();
        let traced = xml
            .descendants()
            .find(|n| n.attribute("class") == Some("traced"))
            .unwrap();
        assert_eq!(
            traced.attribute("d").unwrap().matches(' ').count(),
            12 * 2 - 1
        );
    }

    #[test]
    fn partial_ranges_sweep_back_and_forth() {
        let angles = animation_angles([0.0, 1.0], 10);
        let a = angles.angles();
        assert_eq!(a.len(), 10);
        assert_eq!(a[0], 0.0);
        assert_eq!(*a.last().unwrap(), 0.0);
        assert!(a.contains(&1.0));
        let full = animation_angles([0.0, std::f64::consts::TAU], 10);
        assert_eq!(full.angles()[9], std::f64::consts::TAU);
        assert_eq!(animation_angles([0.0, 1.0], 3).len(), 3);
    }

    #[test]
    fn locking_mechanisms_rock_before_the_lock() {
        // A triple-rocker four-bar: the crank cannot turn fully.
        let mechanism = Mechanism::from_json_str(
            r#"{"positions": [[0,0],[3,0],[4,0],[3.5,2]], "ground": [true,false,true,false],
                "edges": [[0,1],[1,3],[2,3]], "crank": [0,1], "target": 3}"#,
            "t",
        )
        .unwrap();
        let (paths, lock) = animation_paths(&mechanism, [0.0, std::f64::consts::TAU], 40);
        let lock = lock.expect("this four-bar locks");
        assert!(lock.index >= 2);
        assert_eq!(paths.steps(), 40);
        assert_eq!(paths.point(3, 0), paths.point(3, 39));
    }

    #[test]
    fn mismatched_or_empty_paths_are_errors() {
        let mechanism = fourbar();
        let empty = Trajectories::default();
        assert!(animated_svg(&mechanism, &empty, &AnimationOptions::default()).is_err());
    }
}
