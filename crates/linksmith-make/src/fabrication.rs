//! What is needed to build a layered mechanism, as file contents (the caller writes them):
//!
//! - [`check_cuttable`]: refuses parts that cannot be made at the chosen scale, hole and
//!   bar width (a hole with no wall around it, two holes of one part too close), naming
//!   the part, its numbers and the scale or hole that would work;
//! - [`layer_table`]: part, link, length, layer; pin, span; ground mounts (text) and
//!   [`LayerTable`] (JSON), with the scale used and where it came from;
//! - [`assembly_html`]: a self-contained HTML page with an animated isometric 3-D view of
//!   the layered assembly (inline SVG and a few lines of script, no network);
//! - [`cutting_sheet_svg`]: one SVG per layer in millimetres for a laser cutter: every bar
//!   a rounded bar with its hole centres at the joint distance, every plate one outline
//!   (the convex hull of its joints offset by half the bar width, rounded at the corners)
//!   with a hole at each of its joints, dimensioned;
//! - [`cutting_sheet_dxf`]: the same outlines as an AutoCAD R12 ASCII DXF;
//! - [`pylinkage_json`]: the mechanism in pylinkage's JSON format
//!   (`pylinkage.mechanism.mechanism_from_json` loads it).

use std::fmt::Write as _;

use linksmith_mech::Mechanism;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::geometry::{Point, convex_hull, distance};
use crate::layering::Layering;
use crate::motion::{Motion, median_link_length};
use crate::plates::{Part, PartKind};

/// Default thinnest material left around a hole and between two holes, mm: about what a
/// laser-cut 3 mm plywood or acrylic part keeps without breaking out.
pub const DEFAULT_MIN_WALL_MM: f64 = 1.0;

/// The median link length the scale makes when nothing else gives one, mm.
pub const FALLBACK_MEDIAN_LINK_MM: f64 = 60.0;

/// Options of the fabrication output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FabricationOptions {
    /// Millimetres per mechanism unit on the cutting sheets. Default `None`: from the
    /// mechanism's units (`mm`, `cm`, `m`, `in`), else the scale that makes the median link
    /// [`FALLBACK_MEDIAN_LINK_MM`] (see [`FabricationOptions::scale`]).
    pub mm_per_unit: Option<f64>,
    /// Bar width, mm (also the margin of a plate's outline: half of it around each hole).
    /// Default 10.
    pub bar_width_mm: f64,
    /// Pin hole diameter, mm. Default 4.
    pub hole_diameter_mm: f64,
    /// Thinnest material allowed around a hole (each side, so a bar must be at least
    /// `hole + 2 min_wall` wide) and between two holes of one part (their centres at least
    /// `hole + min_wall` apart), mm. Default [`DEFAULT_MIN_WALL_MM`].
    pub min_wall_mm: f64,
    /// Gap between parts on a sheet, mm. Default 6.
    pub spacing_mm: f64,
    /// Frames of the animated 3-D view. Default 120.
    pub frames: usize,
}

impl Default for FabricationOptions {
    fn default() -> Self {
        Self {
            mm_per_unit: None,
            bar_width_mm: 10.0,
            hole_diameter_mm: 4.0,
            min_wall_mm: DEFAULT_MIN_WALL_MM,
            spacing_mm: 6.0,
            frames: 120,
        }
    }
}

/// Where the scale of the cutting sheets came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "from")]
pub enum ScaleSource {
    /// Given explicitly ([`FabricationOptions::mm_per_unit`]).
    Option,
    /// The mechanism's `units` field.
    Units {
        /// The units, as written.
        units: String,
    },
    /// Nothing gave one: the median link is made [`FALLBACK_MEDIAN_LINK_MM`] long.
    MedianLink {
        /// The mechanism's `units` when present but not one of mm, cm, m, in.
        unknown_units: Option<String>,
        /// The median link length, mechanism units.
        median_link: f64,
    },
}

/// The scale of the cutting sheets and where it came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scale {
    /// Millimetres per mechanism unit.
    pub mm_per_unit: f64,
    /// Where it came from.
    pub source: ScaleSource,
}

impl Scale {
    /// One line saying what the scale is and why.
    pub fn describe(&self) -> String {
        let k = self.mm_per_unit;
        match &self.source {
            ScaleSource::Option => format!("{k} mm per mechanism unit (given)"),
            ScaleSource::Units { units } => {
                format!("{k} mm per mechanism unit (the mechanism's units are {units})")
            }
            ScaleSource::MedianLink {
                unknown_units,
                median_link,
            } => format!(
                "{k:.4} mm per mechanism unit (the median link, {median_link:.6} units, made {FALLBACK_MEDIAN_LINK_MM} mm: the mechanism has {})",
                match unknown_units {
                    Some(u) => format!("units {u:?}, not mm, cm, m or in"),
                    None => "no units".into(),
                }
            ),
        }
    }
}

impl FabricationOptions {
    /// Checks the values.
    pub fn validate(&self) -> Result<()> {
        for (name, value) in [
            ("bar_width_mm", self.bar_width_mm),
            ("hole_diameter_mm", self.hole_diameter_mm),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(Error::InvalidOption {
                    name,
                    value: value.to_string(),
                    reason: "must be a positive length in mm",
                });
            }
        }
        if !(self.min_wall_mm.is_finite() && self.min_wall_mm >= 0.0) {
            return Err(Error::InvalidOption {
                name: "min_wall_mm",
                value: self.min_wall_mm.to_string(),
                reason: "must be a finite length >= 0 in mm",
            });
        }
        if let Some(k) = self.mm_per_unit
            && !(k.is_finite() && k > 0.0)
        {
            return Err(Error::InvalidOption {
                name: "mm_per_unit",
                value: k.to_string(),
                reason: "must be positive",
            });
        }
        Ok(())
    }

    /// The scale used for `mechanism`, and where it came from.
    pub fn scale(&self, mechanism: &Mechanism) -> Scale {
        if let Some(mm_per_unit) = self.mm_per_unit {
            return Scale {
                mm_per_unit,
                source: ScaleSource::Option,
            };
        }
        let known = match mechanism.units() {
            Some("mm") => Some(1.0),
            Some("cm") => Some(10.0),
            Some("m") => Some(1000.0),
            Some("in") => Some(25.4),
            _ => None,
        };
        if let (Some(mm_per_unit), Some(units)) = (known, mechanism.units()) {
            return Scale {
                mm_per_unit,
                source: ScaleSource::Units {
                    units: units.to_string(),
                },
            };
        }
        let median = median_link_length(mechanism);
        Scale {
            mm_per_unit: if median > 0.0 {
                FALLBACK_MEDIAN_LINK_MM / median
            } else {
                1.0
            },
            source: ScaleSource::MedianLink {
                unknown_units: mechanism.units().map(str::to_string),
                median_link: median,
            },
        }
    }

    /// The scale used for `mechanism`, mm per unit.
    pub fn scale_for(&self, mechanism: &Mechanism) -> f64 {
        self.scale(mechanism).mm_per_unit
    }
}

/// Longest part the cutting sheets accept, mm: no laser bed, CNC table or printer cuts a
/// link of 10 m, so a longer one means a wrong scale, not a part.
pub const MAX_PART_MM: f64 = 10_000.0;

/// Checks that every part of `layering` can be cut at the scale, hole diameter, bar width
/// and minimum wall of `options`, and returns the scale.
///
/// Refused ([`Error::CannotCut`], every problem named):
/// - a bar too narrow for its holes: `hole + 2 min_wall > bar width` (this applies to
///   every part: a plate's outline is the hull of its holes offset by half the bar width,
///   so each hole has at least that much material around it);
/// - two holes of one part closer than `hole + min_wall` centre to centre (a bar shorter
///   than that; for a plate, its closest pair of holes), with the scale and the hole
///   diameter that would work.
pub fn check_cuttable(
    mechanism: &Mechanism,
    layering: &Layering,
    options: &FabricationOptions,
) -> Result<Scale> {
    options.validate()?;
    let scale = options.scale(mechanism);
    let k = scale.mm_per_unit;
    let (hole, bar, wall) = (
        options.hole_diameter_mm,
        options.bar_width_mm,
        options.min_wall_mm,
    );
    // Rounding slack, so that exactly hole + 2 walls passes.
    let slack = 1e-9 * bar.max(1.0);
    if hole + 2.0 * wall > bar + slack {
        return Err(Error::CannotCut {
            problems: vec![format!(
                "any part: a {hole:.2} mm hole in a {bar:.2} mm wide bar leaves {:.2} mm of wall on each side, at least {wall:.2} mm is needed (bar width >= hole + 2 x wall = {:.2} mm; use a wider bar or a smaller hole)",
                (bar - hole) / 2.0,
                hole + 2.0 * wall
            )],
        });
    }
    let positions = mechanism.positions();
    let edges = mechanism.edges();
    let longest = edges
        .iter()
        .map(|&[i, j]| {
            let (a, b) = (positions[i], positions[j]);
            (a[0] - b[0]).hypot(a[1] - b[1])
        })
        .fold(0.0, f64::max);
    let longest_mm = longest * k;
    if longest_mm.is_nan() || longest_mm > MAX_PART_MM {
        return Err(Error::CannotCut {
            problems: vec![format!(
                "any part at {k:.4e} mm per unit: the longest link would be {longest_mm:.3e} mm, beyond the {MAX_PART_MM} mm a cutting sheet can hold (use a scale of at most {:.4e} mm per unit)",
                MAX_PART_MM / longest.max(f64::MIN_POSITIVE)
            )],
        });
    }
    let need = hole + wall;
    let fix = |units: f64, mm: f64| {
        let smaller = mm - wall;
        format!(
            "use a scale of at least {:.4} mm per unit (now {k:.4}) or {}",
            need / units,
            if smaller > 0.0 {
                format!("holes of at most {smaller:.2} mm")
            } else {
                "a larger scale: no hole fits".to_string()
            }
        )
    };
    let mut problems = Vec::new();
    for part in layering.parts_or_bars(mechanism) {
        // The closest pair of holes of the part.
        let mut closest: Option<(f64, usize, usize)> = None;
        for (m, &a) in part.joints.iter().enumerate() {
            for &b in &part.joints[m + 1..] {
                let d = distance(positions[a], positions[b]);
                if closest.is_none_or(|(c, _, _)| d < c) {
                    closest = Some((d, a, b));
                }
            }
        }
        let Some((units, a, b)) = closest else {
            continue;
        };
        let mm = units * k;
        if mm + slack >= need {
            continue;
        }
        let rule = format!(
            "two {hole:.2} mm holes need their centres at least {need:.2} mm apart (hole + {wall:.2} mm wall)"
        );
        problems.push(match part.kind {
            PartKind::Bar => {
                let e = part.links[0];
                let [i, j] = edges[e];
                format!(
                    "link {e} (joints {i}-{j}, {mm:.2} mm between hole centres{}): {rule}; {}",
                    if [i, j] == [mechanism.crank().pivot, mechanism.crank().tip]
                        || [j, i] == [mechanism.crank().pivot, mechanism.crank().tip]
                    {
                        ", the crank"
                    } else {
                        ""
                    },
                    fix(units, mm)
                )
            }
            PartKind::Plate => format!(
                "{} (links {}): its holes at joints {a} and {b} are {mm:.2} mm apart; {rule}; {}",
                part.describe(edges),
                part.links
                    .iter()
                    .map(|e| e.to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
                fix(units, mm)
            ),
        });
    }
    if problems.is_empty() {
        Ok(scale)
    } else {
        Err(Error::CannotCut { problems })
    }
}

/// One row of the layer table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkRow {
    /// Edge index.
    pub link: usize,
    /// The joints it connects.
    pub joints: [usize; 2],
    /// Centre distance of its holes, mechanism units.
    pub length: f64,
    /// Centre distance of its holes at the build's scale, mm (when there is one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub length_mm: Option<f64>,
    /// Its layer (its part's).
    pub layer: usize,
    /// The part it belongs to (an index into [`LayerTable::parts`]).
    pub part: usize,
}

/// One part of the layer table: a bar or a plate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PartRow {
    /// Part index.
    pub part: usize,
    /// Bar or plate.
    pub kind: PartKind,
    /// Its links (edge indices).
    pub links: Vec<usize>,
    /// Its joints (a hole each).
    pub joints: Vec<usize>,
    /// Its layer.
    pub layer: usize,
}

/// A pin of the layer table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PinRow {
    /// The joint.
    pub joint: usize,
    /// Ground pin (a post per part, from the base to that part's layer) or free pin.
    pub ground: bool,
    /// Layers it passes through; for a ground joint, the lowest and highest of its links.
    pub span: [usize; 2],
    /// Layers of the links it holds, ascending (a plate's links repeat its layer).
    pub link_layers: Vec<usize>,
}

/// The layer table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LayerTable {
    /// Number of layers.
    pub layers: usize,
    /// Length unit of the mechanism, if given.
    pub units: Option<String>,
    /// The scale of the cutting sheets (absent in a table made without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale: Option<Scale>,
    /// One row per part (bar or plate), in part order.
    pub parts: Vec<PartRow>,
    /// One row per link, in edge order.
    pub links: Vec<LinkRow>,
    /// One row per joint with links.
    pub pins: Vec<PinRow>,
}

/// The layer table of `layering` on `mechanism` (without a scale; see
/// [`LayerTable::with_scale`]).
pub fn layer_table(mechanism: &Mechanism, layering: &Layering) -> LayerTable {
    let positions = mechanism.positions();
    let edges = mechanism.edges();
    let parts = layering.parts_or_bars(mechanism);
    let mut part_of = vec![0; edges.len()];
    for (p, part) in parts.iter().enumerate() {
        for &e in &part.links {
            part_of[e] = p;
        }
    }
    let part_rows = parts
        .iter()
        .enumerate()
        .map(|(p, part)| PartRow {
            part: p,
            kind: part.kind,
            links: part.links.clone(),
            joints: part.joints.clone(),
            layer: layering.link_layers[part.links[0]],
        })
        .collect();
    let links = edges
        .iter()
        .enumerate()
        .map(|(e, &[i, j])| LinkRow {
            link: e,
            joints: [i, j],
            length: distance(positions[i], positions[j]),
            length_mm: None,
            layer: layering.link_layers[e],
            part: part_of[e],
        })
        .collect();
    let pins = (0..mechanism.joint_count())
        .filter_map(|joint| {
            let mut own: Vec<usize> = (0..edges.len())
                .filter(|&e| edges[e].contains(&joint))
                .map(|e| layering.link_layers[e])
                .collect();
            own.sort_unstable();
            let span = layering
                .pins
                .iter()
                .find(|p| p.joint == joint)
                .map(|p| p.span)
                .or_else(|| Some([*own.first()?, *own.last()?]))?;
            Some(PinRow {
                joint,
                ground: mechanism.ground()[joint],
                span,
                link_layers: own,
            })
        })
        .collect();
    LayerTable {
        layers: layering.layers,
        units: mechanism.units().map(str::to_string),
        scale: None,
        parts: part_rows,
        links,
        pins,
    }
}

impl LayerTable {
    /// The table with the build's scale recorded and every length also in mm.
    pub fn with_scale(mut self, scale: Scale) -> Self {
        for row in &mut self.links {
            row.length_mm = Some(row.length * scale.mm_per_unit);
        }
        self.scale = Some(scale);
        self
    }

    /// The table as aligned text.
    pub fn to_text(&self) -> String {
        let unit = self.units.as_deref().unwrap_or("units");
        let plates = self
            .parts
            .iter()
            .filter(|p| p.kind == PartKind::Plate)
            .count();
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{} layers (0 = bottom); {} parts: {plates} plates, {} bars",
            self.layers,
            self.parts.len(),
            self.parts.len() - plates
        );
        if let Some(scale) = &self.scale {
            let _ = writeln!(out, "scale: {}", scale.describe());
        }
        if plates > 0 {
            let _ = writeln!(out);
            let _ = writeln!(
                out,
                "{:>5}  {:>5}  {:<16}  joints",
                "plate", "layer", "links"
            );
            for part in self.parts.iter().filter(|p| p.kind == PartKind::Plate) {
                let list =
                    |v: &[usize]| v.iter().map(usize::to_string).collect::<Vec<_>>().join(" ");
                let _ = writeln!(
                    out,
                    "{:>5}  {:>5}  {:<16}  {}",
                    part.part,
                    part.layer,
                    list(&part.links),
                    list(&part.joints)
                );
            }
        }
        let _ = writeln!(out);
        let mm = self.scale.is_some();
        let _ = writeln!(
            out,
            "{:>5}  {:>8}  {:>12}{}  {:>5}  {:>5}",
            "link",
            "joints",
            format!("length {unit}"),
            if mm {
                format!("  {:>9}", "length mm")
            } else {
                String::new()
            },
            "layer",
            "part"
        );
        for row in &self.links {
            let kind = self.parts.get(row.part).map_or("", |p| {
                if p.kind == PartKind::Plate {
                    "plate"
                } else {
                    ""
                }
            });
            let _ = writeln!(
                out,
                "{:>5}  {:>8}  {:>12.4}{}  {:>5}  {:>5} {kind}",
                row.link,
                format!("{}-{}", row.joints[0], row.joints[1]),
                row.length,
                row.length_mm
                    .map(|l| format!("  {l:>9.2}"))
                    .unwrap_or_default(),
                row.layer,
                row.part
            );
        }
        let _ = writeln!(out);
        let _ = writeln!(
            out,
            "{:>5}  {:>6}  {:>7}  link layers",
            "joint", "kind", "span"
        );
        for pin in &self.pins {
            let layers: Vec<String> = pin.link_layers.iter().map(usize::to_string).collect();
            let _ = writeln!(
                out,
                "{:>5}  {:>6}  {:>7}  {}",
                pin.joint,
                if pin.ground { "ground" } else { "pin" },
                format!("{}-{}", pin.span[0], pin.span[1]),
                layers.join(" ")
            );
        }
        out
    }
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// One part on a cutting sheet, in sheet millimetres (x right, y down).
struct Piece {
    /// Bar or plate.
    kind: PartKind,
    /// Bars: the link and its length (for the dimension line).
    link: usize,
    length_mm: f64,
    /// Holes: joint and centre.
    holes: Vec<(usize, Point)>,
    /// Outline vertices (the hull of the holes, positive orientation in sheet
    /// coordinates), drawn offset by half the bar width.
    hull: Vec<Point>,
    /// Top of the part's label area.
    top: f64,
    /// Label lines (plates).
    label: Vec<String>,
}

/// Hole positions of `part` in mm, y down: a bar laid out horizontally; a plate as in the
/// mechanism (seen from above), turned so its bounding box is smallest.
fn local_holes(mechanism: &Mechanism, part: &Part, scale: f64) -> Vec<(usize, Point)> {
    let positions = mechanism.positions();
    if part.kind == PartKind::Bar {
        let [i, j] = mechanism.edges()[part.links[0]];
        let length = distance(positions[i], positions[j]) * scale;
        return vec![(i, [0.0, 0.0]), (j, [length, 0.0])];
    }
    let points: Vec<Point> = part
        .joints
        .iter()
        .map(|&j| [positions[j][0] * scale, -positions[j][1] * scale])
        .collect();
    let hull = convex_hull(&points);
    // Try each hull side lying horizontal; keep the smallest box.
    let mut best: Option<(f64, Vec<Point>)> = None;
    for k in 0..hull.len() {
        let (a, b) = (points[hull[k]], points[hull[(k + 1) % hull.len()]]);
        let angle = (b[1] - a[1]).atan2(b[0] - a[0]);
        let (sin, cos) = (-angle).sin_cos();
        let turned: Vec<Point> = points
            .iter()
            .map(|p| [p[0] * cos - p[1] * sin, p[0] * sin + p[1] * cos])
            .collect();
        let (lo, hi) = bounds(&turned);
        let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
        if best.as_ref().is_none_or(|(a, _)| area < *a - 1e-9) {
            best = Some((area, turned));
        }
    }
    let turned = best.map_or(points, |(_, t)| t);
    part.joints.iter().copied().zip(turned).collect()
}

fn bounds(points: &[Point]) -> (Point, Point) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in points {
        for a in 0..2 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    (lo, hi)
}

/// The parts of `layer` laid out one below the other, with the sheet's width and height.
fn layout(
    mechanism: &Mechanism,
    layering: &Layering,
    layer: usize,
    options: &FabricationOptions,
) -> (Vec<Piece>, f64, f64) {
    let scale = options.scale_for(mechanism);
    let edges = mechanism.edges();
    let r = options.bar_width_mm / 2.0;
    let margin = options.spacing_mm + r;
    let mut pieces = Vec::new();
    let mut y = options.spacing_mm;
    let mut width: f64 = 0.0;
    for (p, part) in layering.parts_or_bars(mechanism).into_iter().enumerate() {
        if layering.link_layers[part.links[0]] != layer {
            continue;
        }
        let local = local_holes(mechanism, &part, scale);
        let points: Vec<Point> = local.iter().map(|h| h.1).collect();
        let (lo, hi) = bounds(&points);
        let label = if part.kind == PartKind::Plate {
            let mut lines = vec![format!(
                "plate {p}: links {}",
                part.links
                    .iter()
                    .map(usize::to_string)
                    .collect::<Vec<_>>()
                    .join(", ")
            )];
            let dims: Vec<String> = part
                .links
                .iter()
                .map(|&e| {
                    let [i, j] = edges[e];
                    let length = distance(mechanism.positions()[i], mechanism.positions()[j]);
                    format!("J{i}-J{j} {:.2}", length * scale)
                })
                .collect();
            for chunk in dims.chunks(4) {
                lines.push(format!("{} mm", chunk.join(", ")));
            }
            lines
        } else {
            Vec::new()
        };
        // Room above the material: the dimension line of a bar, the label lines of a plate.
        let room = if label.is_empty() {
            8.0
        } else {
            4.0 * label.len() as f64 + 2.0
        };
        let shift = [margin - lo[0], y + room + r - lo[1]];
        let holes: Vec<(usize, Point)> = local
            .into_iter()
            .map(|(j, q)| (j, [q[0] + shift[0], q[1] + shift[1]]))
            .collect();
        let placed: Vec<Point> = holes.iter().map(|h| h.1).collect();
        let hull = convex_hull(&placed)
            .into_iter()
            .map(|k| placed[k])
            .collect();
        let length_mm = hi[0] - lo[0];
        pieces.push(Piece {
            kind: part.kind,
            link: part.links[0],
            length_mm,
            holes,
            hull,
            top: y,
            label,
        });
        width = width.max(length_mm + 2.0 * margin);
        y += room + 2.0 * r + (hi[1] - lo[1]) + options.spacing_mm;
    }
    (pieces, width.max(60.0), y + 4.0)
}

/// Outward unit normals of the sides of `hull` (positive orientation; a two-point hull
/// has two opposite sides).
fn side_normals(hull: &[Point]) -> Vec<Point> {
    let n = hull.len();
    (0..n)
        .map(|k| {
            let (a, b) = (hull[k], hull[(k + 1) % n]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let length = dx.hypot(dy).max(f64::MIN_POSITIVE);
            [dy / length, -dx / length]
        })
        .collect()
}

/// SVG path data of `hull` offset by `r`: each side moved out, each corner an arc.
fn rounded_outline_svg(hull: &[Point], r: f64) -> String {
    let normals = side_normals(hull);
    let n = hull.len();
    let at = |k: usize, m: usize| {
        [
            hull[k][0] + r * normals[m][0],
            hull[k][1] + r * normals[m][1],
        ]
    };
    let start = at(0, 0);
    let mut d = format!("M {:.3} {:.3}", start[0], start[1]);
    for k in 0..n {
        let next = (k + 1) % n;
        let (a, b) = (at(next, k), at(next, next));
        // Positive orientation in sheet coordinates is SVG's positive sweep.
        let _ = write!(
            d,
            " L {:.3} {:.3} A {r:.3} {r:.3} 0 0 1 {:.3} {:.3}",
            a[0], a[1], b[0], b[1]
        );
    }
    d.push_str(" Z");
    d
}

/// The cutting sheet of `layer` as SVG in millimetres: outlines (cut, red hairline) and
/// hole circles, labels and dimensions (engrave, black).
pub fn cutting_sheet_svg(
    mechanism: &Mechanism,
    layering: &Layering,
    layer: usize,
    options: &FabricationOptions,
) -> String {
    let (pieces, width, height) = layout(mechanism, layering, layer, options);
    let r = options.bar_width_mm / 2.0;
    let hole = options.hole_diameter_mm / 2.0;
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.2}mm" height="{height:.2}mm" viewBox="0 0 {width:.3} {height:.3}">"#
    );
    let name = mechanism
        .name()
        .map(escape)
        .unwrap_or_else(|| "mechanism".into());
    let _ = writeln!(
        svg,
        r#"<title>{name}: layer {layer} of {}</title>"#,
        layering.layers
    );
    let _ = writeln!(
        svg,
        r#"<text x="2" y="5" font-family="sans-serif" font-size="3.5" fill="black">{name} - layer {layer} of {} (0 = bottom), mm; bar {:.1}, holes {:.1}, {:.4} mm per unit</text>"#,
        layering.layers,
        options.bar_width_mm,
        options.hole_diameter_mm,
        options.scale_for(mechanism)
    );
    for piece in &pieces {
        let _ = writeln!(
            svg,
            r#"<path d="{}" fill="none" stroke="red" stroke-width="0.1"/>"#,
            rounded_outline_svg(&piece.hull, r)
        );
        let centre = piece.holes.iter().fold([0.0, 0.0], |c, h| {
            [
                c[0] + h.1[0] / piece.holes.len() as f64,
                c[1] + h.1[1] / piece.holes.len() as f64,
            ]
        });
        for &(joint, [x, y]) in &piece.holes {
            let _ = writeln!(
                svg,
                r#"<circle cx="{x:.3}" cy="{y:.3}" r="{hole:.3}" fill="none" stroke="red" stroke-width="0.1"/>"#
            );
            // A bar's labels sit below the holes; a plate's toward its middle.
            let (lx, ly) = if piece.kind == PartKind::Bar {
                (x, y + r - 1.0)
            } else {
                let (dx, dy) = (centre[0] - x, centre[1] - y);
                let l = dx.hypot(dy).max(1e-9);
                let off = hole + 2.0;
                (x + off * dx / l, y + off * dy / l + 1.0)
            };
            let _ = writeln!(
                svg,
                r#"<text x="{lx:.3}" y="{ly:.3}" font-family="sans-serif" font-size="2.5" text-anchor="middle" fill="black">J{joint}</text>"#
            );
        }
        if piece.kind == PartKind::Plate {
            for (k, line) in piece.label.iter().enumerate() {
                let _ = writeln!(
                    svg,
                    r#"<text x="{:.3}" y="{:.3}" font-family="sans-serif" font-size="3" fill="black">{}</text>"#,
                    options.spacing_mm,
                    piece.top + 4.0 * (k + 1) as f64,
                    escape(line)
                );
            }
            continue;
        }
        // Dimension line between a bar's hole centres, above it.
        let [x0, y] = piece.holes[0].1;
        let x1 = piece.holes[1].1[0];
        let dy = y - r - 3.0;
        let _ = writeln!(
            svg,
            r#"<path d="M {x0:.3} {:.3} L {x0:.3} {:.3} M {x1:.3} {:.3} L {x1:.3} {:.3} M {x0:.3} {dy:.3} L {x1:.3} {dy:.3}" stroke="black" stroke-width="0.15" fill="none"/>"#,
            dy - 1.5,
            dy + 1.5,
            dy - 1.5,
            dy + 1.5
        );
        let [i, j] = [piece.holes[0].0, piece.holes[1].0];
        let _ = writeln!(
            svg,
            r#"<text x="{:.3}" y="{:.3}" font-family="sans-serif" font-size="3" text-anchor="middle" fill="black">link {} (J{i}-J{j}): {:.2} mm</text>"#,
            (x0 + x1) / 2.0,
            dy - 1.0,
            piece.link,
            piece.length_mm
        );
    }
    svg.push_str("</svg>\n");
    svg
}

/// The cutting sheet of `layer` as an AutoCAD R12 ASCII DXF, in millimetres: outlines and
/// holes on layer `CUT`, labels on layer `ENGRAVE`.
pub fn cutting_sheet_dxf(
    mechanism: &Mechanism,
    layering: &Layering,
    layer: usize,
    options: &FabricationOptions,
) -> String {
    let (pieces, _, height) = layout(mechanism, layering, layer, options);
    let r = options.bar_width_mm / 2.0;
    let hole = options.hole_diameter_mm / 2.0;
    let mut dxf = String::from(
        "0\nSECTION\n2\nHEADER\n9\n$INSUNITS\n70\n4\n0\nENDSEC\n0\nSECTION\n2\nENTITIES\n",
    );
    // DXF's y axis points up: flip so the sheet reads like the SVG.
    let flip = |p: Point| [p[0], height - p[1]];
    let degrees = |n: Point| (-n[1]).atan2(n[0]).to_degrees().rem_euclid(360.0);
    let text = |dxf: &mut String, at: Point, line: &str| {
        let _ = write!(
            dxf,
            "0\nTEXT\n8\nENGRAVE\n10\n{:.4}\n20\n{:.4}\n40\n3.0\n1\n{line}\n",
            at[0], at[1]
        );
    };
    for piece in &pieces {
        let normals = side_normals(&piece.hull);
        let n = piece.hull.len();
        for k in 0..n {
            let next = (k + 1) % n;
            let (v, w) = (piece.hull[k], piece.hull[next]);
            let off = |p: Point| flip([p[0] + r * normals[k][0], p[1] + r * normals[k][1]]);
            let (a, b) = (off(v), off(w));
            let _ = write!(
                dxf,
                "0\nLINE\n8\nCUT\n10\n{:.4}\n20\n{:.4}\n11\n{:.4}\n21\n{:.4}\n",
                a[0], a[1], b[0], b[1]
            );
            // The corner at w turns from side k's normal to side next's; flipped, that
            // is clockwise, and DXF arcs run counter-clockwise: from next's to k's.
            let c = flip(w);
            let _ = write!(
                dxf,
                "0\nARC\n8\nCUT\n10\n{:.4}\n20\n{:.4}\n40\n{r:.4}\n50\n{:.1}\n51\n{:.1}\n",
                c[0],
                c[1],
                degrees(normals[next]),
                degrees(normals[k])
            );
        }
        for &(_, centre) in &piece.holes {
            let c = flip(centre);
            let _ = write!(
                dxf,
                "0\nCIRCLE\n8\nCUT\n10\n{:.4}\n20\n{:.4}\n40\n{hole:.4}\n",
                c[0], c[1]
            );
        }
        if piece.kind == PartKind::Plate {
            for (k, line) in piece.label.iter().enumerate() {
                let at = flip([options.spacing_mm, piece.top + 4.0 * (k + 1) as f64]);
                text(&mut dxf, at, line);
            }
        } else {
            let [i, j] = [piece.holes[0].0, piece.holes[1].0];
            let at = flip([piece.holes[0].1[0], piece.holes[0].1[1] - r - 2.0]);
            text(
                &mut dxf,
                at,
                &format!("link {} J{i}-J{j} {:.2} mm", piece.link, piece.length_mm),
            );
        }
    }
    dxf.push_str("0\nENDSEC\n0\nEOF\n");
    dxf
}

/// A self-contained HTML page with an animated isometric view of the layered assembly:
/// bars and plates at the height of their layer, pins as posts through their spans, the
/// traced path on top. Drag the slider to turn the view; the animation plays the crank-angle range.
pub fn assembly_html(mechanism: &Mechanism, layering: &Layering, motion: &Motion) -> String {
    let frames: Vec<Vec<[f64; 2]>> = motion
        .frames
        .iter()
        .map(|f| f.iter().map(|p| [round(p[0]), round(p[1])]).collect())
        .collect();
    let table = layer_table(mechanism, layering);
    let parts = layering.parts_or_bars(mechanism);
    let data = serde_json::json!({
        "name": mechanism.name().unwrap_or("mechanism"),
        "edges": mechanism.edges(),
        "layers": layering.link_layers,
        "parts": parts.iter().map(|p| serde_json::json!({
            "plate": p.kind == PartKind::Plate,
            "outline": p.outline,
            "links": p.links,
            "layer": layering.link_layers[p.links[0]],
        })).collect::<Vec<_>>(),
        "count": layering.layers,
        "ground": mechanism.ground(),
        "target": mechanism.target(),
        "pins": table.pins.iter().map(|p| serde_json::json!({"joint": p.joint, "ground": p.ground, "span": p.span, "link_layers": p.link_layers})).collect::<Vec<_>>(),
        "frames": frames,
        "scale": median_link_length(mechanism),
    });
    let title = escape(mechanism.name().unwrap_or("mechanism"));
    ASSEMBLY_TEMPLATE
        .replace("__TITLE__", &title)
        .replace("__DATA__", &data.to_string())
}

fn round(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

const ASSEMBLY_TEMPLATE: &str = r##"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__: layered assembly</title>
<style>body{font-family:sans-serif;margin:1em;background:#fafafa}svg{background:#fff;border:1px solid #ccc}</style>
</head><body>
<h3>__TITLE__: layered assembly</h3>
<p><button id="play">pause</button> view angle <input id="turn" type="range" min="0" max="360" value="30">
 tilt <input id="tilt" type="range" min="10" max="90" value="35"> <span id="info"></span></p>
<svg id="view" width="900" height="640" viewBox="0 0 900 640"></svg>
<script>
const D = __DATA__;
const svg = document.getElementById('view');
const NS = 'http://www.w3.org/2000/svg';
let frame = 0, playing = true;
const layerH = 0.12 * D.scale, barW = 0.08 * D.scale;
// Bounding box over all frames for a fixed camera.
let lo = [Infinity, Infinity], hi = [-Infinity, -Infinity];
for (const f of D.frames) for (const p of f) { lo = [Math.min(lo[0], p[0]), Math.min(lo[1], p[1])]; hi = [Math.max(hi[0], p[0]), Math.max(hi[1], p[1])]; }
const cx = (lo[0] + hi[0]) / 2, cy = (lo[1] + hi[1]) / 2;
const size = Math.max(hi[0] - lo[0], hi[1] - lo[1], 1e-9) + barW * 4;
function project(x, y, z) {
  const a = document.getElementById('turn').value * Math.PI / 180;
  const t = document.getElementById('tilt').value * Math.PI / 180;
  const u = (x - cx) * Math.cos(a) - (y - cy) * Math.sin(a);
  const v = (x - cx) * Math.sin(a) + (y - cy) * Math.cos(a);
  const s = 560 / size;
  return [450 + s * u, 360 - s * (v * Math.sin(t) + z * Math.cos(t)), v];
}
function el(name, attrs) { const e = document.createElementNS(NS, name); for (const k in attrs) e.setAttribute(k, attrs[k]); return e; }
function outline(p, q) {
  const dx = q[0] - p[0], dy = q[1] - p[1], l = Math.hypot(dx, dy) || 1, r = barW / 2;
  const ux = dx / l, uy = dy / l, pts = [];
  for (let k = 0; k <= 10; k++) { const a = -Math.PI / 2 + Math.PI * k / 10; pts.push([q[0] + r * (ux * Math.cos(a) - uy * Math.sin(a)), q[1] + r * (uy * Math.cos(a) + ux * Math.sin(a))]); }
  for (let k = 0; k <= 10; k++) { const a = Math.PI / 2 + Math.PI * k / 10; pts.push([p[0] + r * (ux * Math.cos(a) - uy * Math.sin(a)), p[1] + r * (uy * Math.cos(a) + ux * Math.sin(a))]); }
  return pts;
}
// A plate: its hull (joints in order) offset by half the bar width, corners rounded.
function plateOutline(P) {
  const n = P.length, r = barW / 2, pts = [];
  let area = 0;
  for (let k = 0; k < n; k++) { const a = P[k], b = P[(k + 1) % n]; area += a[0] * b[1] - b[0] * a[1]; }
  const s = area >= 0 ? 1 : -1;
  const normal = k => { const a = P[k], b = P[(k + 1) % n], dx = b[0] - a[0], dy = b[1] - a[1], l = Math.hypot(dx, dy) || 1; return [s * dy / l, -s * dx / l]; };
  for (let k = 0; k < n; k++) {
    const v = P[k], m0 = normal((k + n - 1) % n), m1 = normal(k);
    let a0 = Math.atan2(m0[1], m0[0]), a1 = Math.atan2(m1[1], m1[0]);
    if (s > 0) { while (a1 < a0) a1 += 2 * Math.PI; } else { while (a1 > a0) a1 -= 2 * Math.PI; }
    for (let i = 0; i <= 6; i++) { const a = a0 + (a1 - a0) * i / 6; pts.push([v[0] + r * Math.cos(a), v[1] + r * Math.sin(a)]); }
  }
  return pts;
}
function draw() {
  while (svg.firstChild) svg.removeChild(svg.firstChild);
  const X = D.frames[frame], items = [];
  D.parts.forEach(part => {
    const shape = part.plate ? plateOutline(part.outline.map(j => X[j])) : outline(X[part.outline[0]], X[part.outline[1]]);
    const z = part.layer * layerH, pts = shape.map(p => project(p[0], p[1], z));
    const depth = Math.min(...pts.map(p => p[2]));
    const hue = (part.layer * 360 / Math.max(D.count, 1)) | 0;
    items.push({ key: z * 1e6 - depth, node: el('polygon', { points: pts.map(p => p[0].toFixed(1) + ',' + p[1].toFixed(1)).join(' '), fill: 'hsl(' + hue + ',55%,' + (part.plate ? 58 : 65) + '%)', 'fill-opacity': 0.85, stroke: '#333', 'stroke-width': 0.7 }) });
  });
  for (const pin of D.pins) {
    const p = X[pin.joint];
    const segs = pin.ground ? [[-1, pin.span[1]]] : [[pin.span[0], pin.span[1]]];
    for (const [a, b] of segs) {
      const s = project(p[0], p[1], (a < 0 ? -0.5 : a - 0.3) * layerH), t = project(p[0], p[1], (b + 0.3) * layerH);
      items.push({ key: (b + 0.5) * layerH * 1e6 - s[2], node: el('line', { x1: s[0], y1: s[1], x2: t[0], y2: t[1], stroke: pin.ground ? '#000' : '#444', 'stroke-width': pin.ground ? 4 : 3, 'stroke-linecap': 'round' }) });
    }
  }
  items.sort((a, b) => a.key - b.key).forEach(i => svg.appendChild(i.node));
  const top = (D.count + 0.5) * layerH, path = D.frames.map(f => project(f[D.target][0], f[D.target][1], top));
  svg.appendChild(el('polyline', { points: path.map(p => p[0].toFixed(1) + ',' + p[1].toFixed(1)).join(' '), fill: 'none', stroke: '#c91100', 'stroke-width': 1.5 }));
  const plates = D.parts.filter(p => p.plate).length;
  document.getElementById('info').textContent = D.count + ' layers, ' + plates + ' plates and ' + (D.parts.length - plates) + ' bars, frame ' + (frame + 1) + '/' + D.frames.length;
}
document.getElementById('play').onclick = () => { playing = !playing; document.getElementById('play').textContent = playing ? 'pause' : 'play'; };
document.getElementById('turn').oninput = draw; document.getElementById('tilt').oninput = draw;
setInterval(() => { if (playing) { frame = (frame + 1) % D.frames.length; draw(); } }, 50);
draw();
</script></body></html>
"##;

/// The mechanism in pylinkage's JSON format (`pylinkage.mechanism.mechanism_from_json`):
/// joints `j0..` at their positions at the start of the crank-angle range (ground joints
/// as `"ground"`, the rest `"revolute"`), one ground link holding every ground joint, the
/// crank as a `"driver"` link turning from the start angle by `(end - start) / steps` per
/// step, and every other link as a `"link"`.
pub fn pylinkage_json(mechanism: &Mechanism, motion: &Motion) -> serde_json::Value {
    let id = |j: usize| format!("j{j}");
    let start = motion
        .frames
        .first()
        .cloned()
        .unwrap_or_else(|| mechanism.positions().to_vec());
    let joints: Vec<serde_json::Value> = (0..mechanism.joint_count())
        .map(|j| {
            serde_json::json!({
                "id": id(j),
                "type": if mechanism.ground()[j] { "ground" } else { "revolute" },
                "position": start[j],
            })
        })
        .collect();
    let crank = mechanism.crank();
    let [a0, a1] = mechanism.crank_angle_range();
    let steps = motion.steps().max(2);
    let mut links = vec![serde_json::json!({
        "id": "ground",
        "type": "ground",
        "joints": (0..mechanism.joint_count()).filter(|&j| mechanism.ground()[j]).map(id).collect::<Vec<_>>(),
    })];
    for (e, &[i, j]) in mechanism.edges().iter().enumerate() {
        if [i, j] == [crank.pivot, crank.tip] || [j, i] == [crank.pivot, crank.tip] {
            links.push(serde_json::json!({
                "id": "crank",
                "type": "driver",
                "joints": [id(crank.pivot), id(crank.tip)],
                "motor_joint": id(crank.pivot),
                "angular_velocity": (a1 - a0) / (steps - 1) as f64,
                "initial_angle": motion.angles.first().copied().unwrap_or(a0),
            }));
        } else {
            links.push(serde_json::json!({
                "id": format!("link{e}"),
                "type": "link",
                "joints": [id(i), id(j)],
            }));
        }
    }
    serde_json::json!({
        "name": mechanism.name().unwrap_or("linksmith mechanism"),
        "joints": joints,
        "links": links,
        "ground": "ground",
    })
}

/// A file of the build output.
#[derive(Debug, Clone, PartialEq)]
pub struct BuildFile {
    /// File name, relative to the output directory.
    pub name: String,
    /// Contents.
    pub contents: String,
}

/// Every build file: `layers.txt`, `layers.json`, `assembly.html`,
/// `layer-N.svg` and `layer-N.dxf` per layer, `pylinkage.json`. Refused
/// ([`Error::CannotCut`]) when [`check_cuttable`] finds parts that cannot be made; the
/// layer table records the scale used and where it came from.
pub fn build_files(
    mechanism: &Mechanism,
    layering: &Layering,
    motion: &Motion,
    options: &FabricationOptions,
) -> Result<Vec<BuildFile>> {
    let scale = check_cuttable(mechanism, layering, options)?;
    let table = layer_table(mechanism, layering).with_scale(scale);
    let mut files = vec![
        BuildFile {
            name: "layers.txt".into(),
            contents: table.to_text(),
        },
        BuildFile {
            name: "layers.json".into(),
            contents: serde_json::to_string_pretty(&table).expect("table serialises") + "\n",
        },
    ];
    let frames = options.frames.max(2);
    let stride = (motion.steps() / frames).max(1);
    let coarse = Motion {
        angles: motion.angles.iter().step_by(stride).copied().collect(),
        frames: motion.frames.iter().step_by(stride).cloned().collect(),
    };
    files.push(BuildFile {
        name: "assembly.html".into(),
        contents: assembly_html(mechanism, layering, &coarse),
    });
    for layer in 0..layering.layers {
        files.push(BuildFile {
            name: format!("layer-{layer}.svg"),
            contents: cutting_sheet_svg(mechanism, layering, layer, options),
        });
        files.push(BuildFile {
            name: format!("layer-{layer}.dxf"),
            contents: cutting_sheet_dxf(mechanism, layering, layer, options),
        });
    }
    files.push(BuildFile {
        name: "pylinkage.json".into(),
        contents: serde_json::to_string_pretty(&pylinkage_json(mechanism, motion))
            .expect("serialises")
            + "\n",
    });
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LayerOptions, layer_assignment};

    /// A crank-rocker in mm with a rigid triangle on the coupler (joints 1, 3, 4).
    const COUPLER_PLATE: &str = r#"{"units": "mm",
        "positions": [[0, 0], [10, 0], [40, 0], [28, 30], [30, 45]],
        "ground": [true, false, true, false, false],
        "edges": [[0, 1], [1, 3], [2, 3], [1, 4], [3, 4]],
        "crank": [0, 1], "target": 4}"#;

    fn mechanism(text: &str) -> Mechanism {
        Mechanism::from_json_str(text, "test").unwrap()
    }

    fn layered(text: &str) -> (Mechanism, Layering) {
        let m = mechanism(text);
        let layering = layer_assignment(&m, &LayerOptions::default()).unwrap();
        (m, layering)
    }

    fn problems(result: Result<Scale>) -> Vec<String> {
        match result {
            Err(Error::CannotCut { problems }) => problems,
            other => panic!("expected CannotCut, got {other:?}"),
        }
    }

    #[test]
    fn the_scale_says_where_it_came_from() {
        let m = mechanism(COUPLER_PLATE);
        let options = FabricationOptions::default();
        let scale = options.scale(&m);
        assert_eq!(scale.mm_per_unit, 1.0);
        assert_eq!(scale.source, ScaleSource::Units { units: "mm".into() });
        let given = FabricationOptions {
            mm_per_unit: Some(2.5),
            ..options.clone()
        };
        assert_eq!(given.scale(&m).source, ScaleSource::Option);
        let unitless = mechanism(&COUPLER_PLATE.replace(r#""units": "mm","#, ""));
        let fallback = options.scale(&unitless);
        let median = median_link_length(&unitless);
        assert!((fallback.mm_per_unit * median - FALLBACK_MEDIAN_LINK_MM).abs() < 1e-9);
        assert!(matches!(
            fallback.source,
            ScaleSource::MedianLink {
                unknown_units: None,
                ..
            }
        ));
        assert!(
            fallback.describe().contains("no units"),
            "{}",
            fallback.describe()
        );
        let odd = mechanism(&COUPLER_PLATE.replace(r#""units": "mm""#, r#""units": "px""#));
        assert!(options.scale(&odd).describe().contains(r#"units "px""#));
    }

    #[test]
    fn a_hole_needs_a_wall_around_it() {
        let (m, layering) = layered(COUPLER_PLATE);
        for (hole, bar) in [(10.0, 10.0), (12.0, 10.0), (8.5, 10.0)] {
            let options = FabricationOptions {
                hole_diameter_mm: hole,
                bar_width_mm: bar,
                ..FabricationOptions::default()
            };
            let found = problems(check_cuttable(&m, &layering, &options));
            assert!(found[0].contains("wall on each side"), "{found:?}");
        }
        // Exactly hole + 2 walls is enough.
        let options = FabricationOptions {
            hole_diameter_mm: 8.0,
            bar_width_mm: 10.0,
            ..FabricationOptions::default()
        };
        assert!(check_cuttable(&m, &layering, &options).is_ok());
    }

    #[test]
    fn a_scale_that_makes_parts_kilometres_long_is_refused() {
        let (m, layering) = layered(COUPLER_PLATE);
        // The longest link (1-4) is 49.24 units: at 1e300 mm per unit an SVG was 4.6e302 mm
        // wide.
        for k in [1e300, 204.0] {
            let options = FabricationOptions {
                mm_per_unit: Some(k),
                ..FabricationOptions::default()
            };
            let found = problems(check_cuttable(&m, &layering, &options));
            assert!(found[0].contains("longest link"), "{found:?}");
            assert!(
                found[0].contains("at most 2.0307e2 mm per unit"),
                "{found:?}"
            );
        }
        let fits = FabricationOptions {
            mm_per_unit: Some(203.0),
            ..FabricationOptions::default()
        };
        assert!(check_cuttable(&m, &layering, &fits).is_ok());
    }

    #[test]
    fn holes_of_one_bar_must_not_overlap() {
        let (m, layering) = layered(COUPLER_PLATE);
        // The 10 mm crank takes 9 mm holes (9 + 1 mm wall), not 9.5 mm ones.
        let wide = |hole: f64| FabricationOptions {
            hole_diameter_mm: hole,
            bar_width_mm: 12.0,
            ..FabricationOptions::default()
        };
        assert!(check_cuttable(&m, &layering, &wide(9.0)).is_ok());
        let found = problems(check_cuttable(&m, &layering, &wide(9.5)));
        assert_eq!(found.len(), 1, "{found:?}");
        assert!(
            found[0].starts_with("link 0 (joints 0-1, 10.00 mm between hole centres, the crank)"),
            "{found:?}"
        );
        assert!(found[0].contains("at least 10.50 mm apart"), "{found:?}");
        assert!(
            found[0].contains("at least 1.0500 mm per unit"),
            "{found:?}"
        );
        assert!(found[0].contains("holes of at most 9.00 mm"), "{found:?}");
    }

    #[test]
    fn holes_of_one_plate_must_not_overlap() {
        // Joints 3 and 4 of the coupler plate are 15.1 mm apart: at 0.25 mm per unit,
        // 3.8 mm, too close for 4 mm holes; the crank (2.5 mm) too.
        let (m, layering) = layered(COUPLER_PLATE);
        assert_eq!(layering.plate_count(), 1);
        let options = FabricationOptions {
            mm_per_unit: Some(0.25),
            ..FabricationOptions::default()
        };
        let found = problems(check_cuttable(&m, &layering, &options));
        assert!(
            found
                .iter()
                .any(|p| p.starts_with("link 0 (joints 0-1, 2.50 mm")),
            "{found:?}"
        );
        assert!(
            found
                .iter()
                .any(|p| p.starts_with("plate (joints 1, 3, 4)") && p.contains("joints 3 and 4")),
            "{found:?}"
        );
        let message = Error::CannotCut { problems: found }.to_string();
        assert!(message.starts_with("cannot cut link 0"), "{message}");
    }

    #[test]
    fn a_plate_is_one_outline_with_all_its_holes() {
        let (m, layering) = layered(COUPLER_PLATE);
        let options = FabricationOptions::default();
        let plate = layering
            .parts
            .iter()
            .position(|p| p.kind == PartKind::Plate)
            .unwrap();
        let layer = layering.part_layer(plate);
        let svg = cutting_sheet_svg(&m, &layering, layer, &options);
        let on_layer: Vec<&Part> = layering
            .parts
            .iter()
            .enumerate()
            .filter(|&(p, _)| layering.part_layer(p) == layer)
            .map(|(_, part)| part)
            .collect();
        assert_eq!(
            svg.matches("<path d=\"M").count(),
            on_layer.iter().filter(|p| p.kind == PartKind::Bar).count() * 2 + 1
        );
        let holes: usize = on_layer.iter().map(|p| p.joints.len()).sum();
        assert_eq!(svg.matches("<circle").count(), holes);
        assert!(svg.contains("plate "), "{svg}");
        // The plate's outline: three sides and three corner arcs.
        let outline = svg
            .lines()
            .find(|l| l.contains("<path d=\"M") && l.matches(" A ").count() == 3)
            .expect("a three-cornered outline");
        assert_eq!(outline.matches(" L ").count(), 3);
        let dxf = cutting_sheet_dxf(&m, &layering, layer, &options);
        assert_eq!(dxf.matches("\nCIRCLE\n").count(), holes);
        assert!(dxf.matches("\nARC\n").count() >= 3);
        let table = layer_table(&m, &layering).with_scale(options.scale(&m));
        let text = table.to_text();
        assert!(text.contains("1 plates"), "{text}");
        assert!(text.contains("scale: 1 mm per mechanism unit"), "{text}");
        let json = serde_json::to_value(&table).unwrap();
        assert_eq!(json["scale"]["source"]["from"], "units");
        assert_eq!(json["parts"][plate]["kind"], "plate");
    }
}
