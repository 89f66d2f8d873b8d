//! The static mechanism picture: a linkage at one crank angle with its joints' paths.

use linksmith_kin::Trajectories;
use linksmith_mech::Mechanism;
use svg::Document;
use svg::node::element::path::Data;
use svg::node::element::{
    Circle, Definitions, Group, Line, Path, Pattern, Polygon, Rectangle, Text,
};

/// What to draw in [`mechanism_svg`].
#[derive(Debug, Clone)]
pub struct DrawOptions {
    /// Picture width in pixels (height follows the aspect ratio).
    pub width: f64,
    /// Crank-angle index at which the linkage itself is drawn.
    pub frame: usize,
    /// Draw the path of every joint (true) or only the target's.
    pub all_paths: bool,
    /// Label joints with their indices.
    pub labels: bool,
    /// An extra curve to overlay (e.g. the target curve), in mechanism coordinates.
    pub overlay: Option<Vec<[f64; 2]>>,
    /// A title line drawn at the top.
    pub title: Option<String>,
}

impl Default for DrawOptions {
    fn default() -> Self {
        Self {
            width: 800.0,
            frame: 0,
            all_paths: true,
            labels: true,
            overlay: None,
            title: None,
        }
    }
}

const LINK_COLOUR: &str = "#33415c";
const CRANK_COLOUR: &str = "#d1495b";
const PATH_COLOUR: &str = "#7d8597";
const TARGET_PATH_COLOUR: &str = "#00798c";
const OVERLAY_COLOUR: &str = "#edae49";

/// An SVG document of `mechanism` drawn at `options.frame` of `paths`, with the joints'
/// paths. `paths` must come from simulating this mechanism.
pub fn mechanism_svg(mechanism: &Mechanism, paths: &Trajectories, options: &DrawOptions) -> String {
    let n = mechanism.joint_count();
    let frame = options.frame.min(paths.steps().saturating_sub(1));
    let position = |joint: usize| -> [f64; 2] {
        if paths.steps() == 0 {
            mechanism.positions()[joint]
        } else {
            paths.point(joint, frame)
        }
    };

    // Bounds over everything drawn.
    let mut min = [f64::INFINITY; 2];
    let mut max = [f64::NEG_INFINITY; 2];
    let mut grow = |p: [f64; 2]| {
        for d in 0..2 {
            min[d] = min[d].min(p[d]);
            max[d] = max[d].max(p[d]);
        }
    };
    for joint in 0..n {
        grow(mechanism.positions()[joint]);
        grow(position(joint));
        if options.all_paths || joint == mechanism.target() {
            for t in 0..paths.steps() {
                grow(paths.point(joint, t));
            }
        }
    }
    if let Some(overlay) = &options.overlay {
        overlay.iter().copied().for_each(&mut grow);
    }
    let span = (max[0] - min[0]).max(max[1] - min[1]).max(1e-9);
    let pad = 0.08 * span;
    let (x0, y0) = (min[0] - pad, min[1] - pad);
    let (w, h) = (max[0] - min[0] + 2.0 * pad, max[1] - min[1] + 2.0 * pad);
    let stroke = span / 250.0;
    let joint_radius = span / 90.0;

    // Map mechanism coordinates to picture coordinates with y up.
    let map = |p: [f64; 2]| -> (f64, f64) { (p[0] - x0, y0 + h - p[1]) };

    let hatch = Pattern::new()
        .set("id", "hatch")
        .set("patternUnits", "userSpaceOnUse")
        .set("width", joint_radius)
        .set("height", joint_radius)
        .set("patternTransform", "rotate(45)")
        .add(
            Line::new()
                .set("x1", 0)
                .set("y1", 0)
                .set("x2", 0)
                .set("y2", joint_radius)
                .set("stroke", LINK_COLOUR)
                .set("stroke-width", stroke * 0.6),
        );
    let mut document = Document::new()
        .set("xmlns", "http://www.w3.org/2000/svg")
        .set("viewBox", (0.0, 0.0, w, h))
        .set("width", options.width)
        .set("height", options.width * h / w)
        .add(Definitions::new().add(hatch))
        .add(
            Rectangle::new()
                .set("width", w)
                .set("height", h)
                .set("fill", "white"),
        );

    let polyline = |points: &mut dyn Iterator<Item = [f64; 2]>| -> Data {
        let mut data = Data::new();
        for (index, p) in points.enumerate() {
            let q = map(p);
            data = if index == 0 {
                data.move_to(q)
            } else {
                data.line_to(q)
            };
        }
        data
    };

    let mut path_group = Group::new().set("class", "paths").set("fill", "none");
    for joint in 0..n {
        let is_target = joint == mechanism.target();
        if paths.steps() < 2 || mechanism.ground()[joint] || !(options.all_paths || is_target) {
            continue;
        }
        let data = polyline(&mut (0..paths.steps()).map(|t| paths.point(joint, t)));
        path_group = path_group.add(
            Path::new()
                .set("d", data)
                .set(
                    "class",
                    if is_target {
                        "target-path"
                    } else {
                        "joint-path"
                    },
                )
                .set(
                    "stroke",
                    if is_target {
                        TARGET_PATH_COLOUR
                    } else {
                        PATH_COLOUR
                    },
                )
                .set(
                    "stroke-width",
                    if is_target {
                        stroke * 1.6
                    } else {
                        stroke * 0.6
                    },
                )
                .set("stroke-opacity", if is_target { 1.0 } else { 0.6 }),
        );
    }
    document = document.add(path_group);

    let crank = mechanism.crank();
    let mut links = Group::new()
        .set("class", "links")
        .set("stroke-linecap", "round");
    for &[i, j] in mechanism.edges() {
        let is_crank = (i == crank.pivot && j == crank.tip) || (i == crank.tip && j == crank.pivot);
        let (a, b) = (map(position(i)), map(position(j)));
        links = links.add(
            Line::new()
                .set("class", if is_crank { "link crank" } else { "link" })
                .set("x1", a.0)
                .set("y1", a.1)
                .set("x2", b.0)
                .set("y2", b.1)
                .set("stroke", if is_crank { CRANK_COLOUR } else { LINK_COLOUR })
                .set("stroke-width", stroke * 2.5)
                .set("stroke-opacity", 0.85),
        );
    }
    document = document.add(links);

    let mut joints = Group::new().set("class", "joints");
    for joint in 0..n {
        let (cx, cy) = map(position(joint));
        if mechanism.ground()[joint] {
            let r = joint_radius * 1.6;
            let triangle = format!(
                "{},{} {},{} {},{}",
                cx,
                cy,
                cx - r,
                cy + 1.6 * r,
                cx + r,
                cy + 1.6 * r
            );
            joints = joints.add(
                Polygon::new()
                    .set("class", "ground")
                    .set("points", triangle)
                    .set("fill", "url(#hatch)")
                    .set("stroke", LINK_COLOUR)
                    .set("stroke-width", stroke * 0.8),
            );
        }
        let is_target = joint == mechanism.target();
        joints = joints.add(
            Circle::new()
                .set("class", "joint")
                .set("cx", cx)
                .set("cy", cy)
                .set("r", joint_radius)
                .set(
                    "fill",
                    if is_target {
                        TARGET_PATH_COLOUR
                    } else {
                        "white"
                    },
                )
                .set("stroke", LINK_COLOUR)
                .set("stroke-width", stroke * 0.8),
        );
        if options.labels {
            joints = joints.add(
                Text::new(joint.to_string())
                    .set("x", cx + joint_radius * 1.3)
                    .set("y", cy - joint_radius * 1.3)
                    .set("font-size", joint_radius * 2.6)
                    .set("font-family", "sans-serif")
                    .set("fill", LINK_COLOUR),
            );
        }
    }
    document = document.add(joints);
    // The target goes on top, dashed, so that a traced path lying on it cannot hide it.
    if let Some(overlay) = &options.overlay {
        let data = polyline(&mut overlay.iter().copied());
        document = document.add(
            Path::new()
                .set("d", data)
                .set("class", "overlay")
                .set("fill", "none")
                .set("stroke", OVERLAY_COLOUR)
                .set("stroke-width", stroke * 1.2)
                .set(
                    "stroke-dasharray",
                    format!("{} {}", stroke * 4.0, stroke * 3.0),
                ),
        );
    }
    if let Some(title) = &options.title {
        document = document.add(
            Text::new(title.clone())
                .set("x", pad * 0.3)
                .set("y", pad * 0.7)
                // Small enough that the whole title fits the picture's width.
                .set(
                    "font-size",
                    (pad * 0.45).min(0.95 * w / (0.55 * title.chars().count().max(1) as f64)),
                )
                .set("font-family", "sans-serif")
                .set("fill", LINK_COLOUR),
        );
    }
    document.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use linksmith_kin::{CrankAngles, Linkage, simulate};

    /// A four-bar and its paths over one radian of crank.
    fn fourbar() -> (Mechanism, Trajectories) {
        let mechanism = Mechanism::from_json_str(
            r#"{"positions": [[0,0],[0,1],[3,0],[3,2]], "ground": [true,false,true,false],
                "edges": [[0,1],[1,3],[2,3]], "crank": [0,1], "target": 3}"#,
            "t",
        )
        .unwrap();
        let mut paths = Trajectories::default();
        let angles = CrankAngles::linspace(0.0, 1.0, 50);
        simulate(
            &Linkage::new(&mechanism),
            mechanism.positions(),
            &angles,
            &mut paths,
        );
        (mechanism, paths)
    }

    #[test]
    fn svg_is_well_formed_and_complete() {
        let (mechanism, paths) = fourbar();
        let text = mechanism_svg(&mechanism, &paths, &DrawOptions::default());
        let xml = roxmltree::Document::parse(&text).unwrap();
        let count = |class: &str| {
            xml.descendants()
                .filter(|n| {
                    n.attribute("class")
                        .is_some_and(|c| c.split(' ').any(|w| w == class))
                })
                .count()
        };
        assert_eq!(count("link"), 3);
        assert_eq!(count("crank"), 1);
        assert_eq!(count("joint"), 4);
        assert_eq!(count("ground"), 2);
        assert_eq!(count("target-path"), 1);
        assert_eq!(count("joint-path"), 1);
    }

    #[test]
    fn the_target_overlay_is_drawn_last_so_nothing_hides_it() {
        let (mechanism, paths) = fourbar();
        let options = DrawOptions {
            overlay: Some(paths.points(3)),
            ..DrawOptions::default()
        };
        let text = mechanism_svg(&mechanism, &paths, &options);
        let xml = roxmltree::Document::parse(&text).unwrap();
        let order: Vec<&str> = xml
            .descendants()
            .filter_map(|n| n.attribute("class"))
            .filter(|c| ["target-path", "links", "joints", "overlay"].contains(c))
            .collect();
        assert_eq!(order, ["target-path", "links", "joints", "overlay"]);
        let overlay = xml
            .descendants()
            .find(|n| n.attribute("class") == Some("overlay"))
            .unwrap();
        assert!(overlay.attribute("stroke-dasharray").is_some());
    }
}
