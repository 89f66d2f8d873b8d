//! What is needed to build a layered mechanism, as file contents (the caller writes them):
//!
//! - [`layer_table`]: link, length, layer; pin, span; ground mounts (text) and
//!   [`LayerTable`] (JSON);
//! - [`assembly_html`]: a self-contained HTML page with an animated isometric 3-D view of
//!   the layered assembly (inline SVG and a few lines of script, no network);
//! - [`cutting_sheet_svg`]: one SVG per layer, every link a rounded bar with its hole
//!   centres at the joint distance, dimensioned, in millimetres for a laser cutter;
//! - [`cutting_sheet_dxf`]: the same outlines as an AutoCAD R12 ASCII DXF;
//! - [`pylinkage_json`]: the mechanism in pylinkage's JSON format
//!   (`pylinkage.mechanism.mechanism_from_json` loads it).

use std::fmt::Write as _;

use linksmith_mech::Mechanism;
use serde::Serialize;

use crate::geometry::distance;
use crate::layering::Layering;
use crate::motion::{Motion, median_link_length};

/// Options of the fabrication output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FabricationOptions {
    /// Millimetres per mechanism unit on the cutting sheets. Default `None`: from the
    /// mechanism's units (`mm`, `cm`, `m`, `in`), else the scale that makes the median link
    /// 60 mm.
    pub mm_per_unit: Option<f64>,
    /// Bar width, mm. Default 10.
    pub bar_width_mm: f64,
    /// Pin hole diameter, mm. Default 4.
    pub hole_diameter_mm: f64,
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
            spacing_mm: 6.0,
            frames: 120,
        }
    }
}

impl FabricationOptions {
    /// The scale used for `mechanism`.
    pub fn scale_for(&self, mechanism: &Mechanism) -> f64 {
        if let Some(scale) = self.mm_per_unit {
            return scale;
        }
        match mechanism.units() {
            Some("mm") => return 1.0,
            Some("cm") => return 10.0,
            Some("m") => return 1000.0,
            Some("in") => return 25.4,
            _ => {}
        }
        let median = median_link_length(mechanism);
        if median > 0.0 { 60.0 / median } else { 1.0 }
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
    /// Its layer.
    pub layer: usize,
}

/// A pin of the layer table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PinRow {
    /// The joint.
    pub joint: usize,
    /// Ground pin (a post per link, from the base to that link's layer) or free pin.
    pub ground: bool,
    /// Layers it passes through; for a ground joint, the lowest and highest of its links.
    pub span: [usize; 2],
    /// Layers of the links it holds, ascending.
    pub link_layers: Vec<usize>,
}

/// The layer table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LayerTable {
    /// Number of layers.
    pub layers: usize,
    /// Length unit of the mechanism, if given.
    pub units: Option<String>,
    /// One row per link, in edge order.
    pub links: Vec<LinkRow>,
    /// One row per joint with links.
    pub pins: Vec<PinRow>,
}

/// The layer table of `layering` on `mechanism`.
pub fn layer_table(mechanism: &Mechanism, layering: &Layering) -> LayerTable {
    let positions = mechanism.positions();
    let edges = mechanism.edges();
    let links = edges
        .iter()
        .enumerate()
        .map(|(e, &[i, j])| LinkRow {
            link: e,
            joints: [i, j],
            length: distance(positions[i], positions[j]),
            layer: layering.link_layers[e],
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
        links,
        pins,
    }
}

impl LayerTable {
    /// The table as aligned text.
    pub fn to_text(&self) -> String {
        let unit = self.units.as_deref().unwrap_or("units");
        let mut out = String::new();
        let _ = writeln!(out, "{} layers (0 = bottom)", self.layers);
        let _ = writeln!(out);
        let _ = writeln!(
            out,
            "{:>5}  {:>8}  {:>12}  {:>5}",
            "link",
            "joints",
            format!("length {unit}"),
            "layer"
        );
        for row in &self.links {
            let _ = writeln!(
                out,
                "{:>5}  {:>8}  {:>12.4}  {:>5}",
                row.link,
                format!("{}-{}", row.joints[0], row.joints[1]),
                row.length,
                row.layer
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

/// One part on a cutting sheet: a link's bar laid out horizontally.
struct Part {
    link: usize,
    joints: [usize; 2],
    length_mm: f64,
    x: f64,
    y: f64,
}

fn layout(
    mechanism: &Mechanism,
    layering: &Layering,
    layer: usize,
    options: &FabricationOptions,
) -> (Vec<Part>, f64, f64) {
    let scale = options.scale_for(mechanism);
    let positions = mechanism.positions();
    let margin = options.spacing_mm + options.bar_width_mm / 2.0;
    let pitch = options.bar_width_mm + options.spacing_mm + 8.0; // room for the dimension
    let mut parts = Vec::new();
    let mut y = margin + 8.0;
    let mut width: f64 = 0.0;
    for e in layering.links_on(layer) {
        let [i, j] = mechanism.edges()[e];
        let length_mm = distance(positions[i], positions[j]) * scale;
        parts.push(Part {
            link: e,
            joints: [i, j],
            length_mm,
            x: margin,
            y,
        });
        width = width.max(length_mm + 2.0 * margin);
        y += pitch;
    }
    (
        parts,
        width.max(60.0),
        y - pitch + margin + options.bar_width_mm / 2.0 + 4.0,
    )
}

/// The cutting sheet of `layer` as SVG in millimetres: outlines (cut, red hairline) and
/// hole circles, labels and dimensions (engrave, black).
pub fn cutting_sheet_svg(
    mechanism: &Mechanism,
    layering: &Layering,
    layer: usize,
    options: &FabricationOptions,
) -> String {
    let (parts, width, height) = layout(mechanism, layering, layer, options);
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
        r#"<text x="2" y="5" font-family="sans-serif" font-size="3.5" fill="black">{name} - layer {layer} of {} (0 = bottom), mm; bar {:.1}, holes {:.1}</text>"#,
        layering.layers, options.bar_width_mm, options.hole_diameter_mm
    );
    for part in &parts {
        let (x0, x1, y) = (part.x, part.x + part.length_mm, part.y);
        // Stadium outline: two straight edges and two end arcs around the hole centres.
        let _ = writeln!(
            svg,
            r#"<path d="M {x0:.3} {:.3} L {x1:.3} {:.3} A {r:.3} {r:.3} 0 0 1 {x1:.3} {:.3} L {x0:.3} {:.3} A {r:.3} {r:.3} 0 0 1 {x0:.3} {:.3} Z" fill="none" stroke="red" stroke-width="0.1"/>"#,
            y - r,
            y - r,
            y + r,
            y + r,
            y - r
        );
        for (x, joint) in [(x0, part.joints[0]), (x1, part.joints[1])] {
            let _ = writeln!(
                svg,
                r#"<circle cx="{x:.3}" cy="{y:.3}" r="{hole:.3}" fill="none" stroke="red" stroke-width="0.1"/>"#
            );
            let _ = writeln!(
                svg,
                r#"<text x="{x:.3}" y="{:.3}" font-family="sans-serif" font-size="2.5" text-anchor="middle" fill="black">J{joint}</text>"#,
                y + r - 1.0
            );
        }
        // Dimension line between the hole centres, above the bar.
        let dy = y - r - 3.0;
        let _ = writeln!(
            svg,
            r#"<path d="M {x0:.3} {:.3} L {x0:.3} {:.3} M {x1:.3} {:.3} L {x1:.3} {:.3} M {x0:.3} {dy:.3} L {x1:.3} {dy:.3}" stroke="black" stroke-width="0.15" fill="none"/>"#,
            dy - 1.5,
            dy + 1.5,
            dy - 1.5,
            dy + 1.5
        );
        let _ = writeln!(
            svg,
            r#"<text x="{:.3}" y="{:.3}" font-family="sans-serif" font-size="3" text-anchor="middle" fill="black">link {} (J{}-J{}): {:.2} mm</text>"#,
            (x0 + x1) / 2.0,
            dy - 1.0,
            part.link,
            part.joints[0],
            part.joints[1],
            part.length_mm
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
    let (parts, _, height) = layout(mechanism, layering, layer, options);
    let r = options.bar_width_mm / 2.0;
    let hole = options.hole_diameter_mm / 2.0;
    let mut dxf = String::from(
        "0\nSECTION\n2\nHEADER\n9\n$INSUNITS\n70\n4\n0\nENDSEC\n0\nSECTION\n2\nENTITIES\n",
    );
    // DXF's y axis points up: flip so the sheet reads like the SVG.
    let fy = |y: f64| height - y;
    let line = |dxf: &mut String, a: [f64; 2], b: [f64; 2]| {
        let _ = write!(
            dxf,
            "0\nLINE\n8\nCUT\n10\n{:.4}\n20\n{:.4}\n11\n{:.4}\n21\n{:.4}\n",
            a[0], a[1], b[0], b[1]
        );
    };
    for part in &parts {
        let (x0, x1, y) = (part.x, part.x + part.length_mm, fy(part.y));
        line(&mut dxf, [x0, y + r], [x1, y + r]);
        line(&mut dxf, [x0, y - r], [x1, y - r]);
        // Arcs run counter-clockwise from the start angle to the end angle, in degrees.
        for (cx, start, end) in [(x1, 270.0, 90.0), (x0, 90.0, 270.0)] {
            let _ = write!(
                dxf,
                "0\nARC\n8\nCUT\n10\n{cx:.4}\n20\n{y:.4}\n40\n{r:.4}\n50\n{start:.1}\n51\n{end:.1}\n"
            );
        }
        for cx in [x0, x1] {
            let _ = write!(
                dxf,
                "0\nCIRCLE\n8\nCUT\n10\n{cx:.4}\n20\n{y:.4}\n40\n{hole:.4}\n"
            );
        }
        let _ = write!(
            dxf,
            "0\nTEXT\n8\nENGRAVE\n10\n{:.4}\n20\n{:.4}\n40\n3.0\n1\nlink {} J{}-J{} {:.2} mm\n",
            x0,
            y + r + 2.0,
            part.link,
            part.joints[0],
            part.joints[1],
            part.length_mm
        );
    }
    dxf.push_str("0\nENDSEC\n0\nEOF\n");
    dxf
}

/// A self-contained HTML page with an animated isometric view of the layered assembly:
/// bars at the height of their layer, pins as posts through their spans, the traced path
/// on top. Drag the slider to turn the view; the animation plays the crank-angle range.
pub fn assembly_html(mechanism: &Mechanism, layering: &Layering, motion: &Motion) -> String {
    let frames: Vec<Vec<[f64; 2]>> = motion
        .frames
        .iter()
        .map(|f| f.iter().map(|p| [round(p[0]), round(p[1])]).collect())
        .collect();
    let table = layer_table(mechanism, layering);
    let data = serde_json::json!({
        "name": mechanism.name().unwrap_or("mechanism"),
        "edges": mechanism.edges(),
        "layers": layering.link_layers,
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
function draw() {
  while (svg.firstChild) svg.removeChild(svg.firstChild);
  const X = D.frames[frame], items = [];
  D.edges.forEach((e, i) => {
    const z = D.layers[i] * layerH, pts = outline(X[e[0]], X[e[1]]).map(p => project(p[0], p[1], z));
    const depth = Math.min(...pts.map(p => p[2]));
    const hue = (D.layers[i] * 360 / Math.max(D.count, 1)) | 0;
    items.push({ key: z * 1e6 - depth, node: el('polygon', { points: pts.map(p => p[0].toFixed(1) + ',' + p[1].toFixed(1)).join(' '), fill: 'hsl(' + hue + ',55%,65%)', 'fill-opacity': 0.85, stroke: '#333', 'stroke-width': 0.7 }) });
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
  document.getElementById('info').textContent = D.count + ' layers, frame ' + (frame + 1) + '/' + D.frames.length;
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
/// `layer-N.svg` and `layer-N.dxf` per layer, `pylinkage.json`.
pub fn build_files(
    mechanism: &Mechanism,
    layering: &Layering,
    motion: &Motion,
    options: &FabricationOptions,
) -> Vec<BuildFile> {
    let table = layer_table(mechanism, layering);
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
    files
}
