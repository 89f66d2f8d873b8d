//! A grid of small mechanism drawings ([`mechanism_grid_svg`]): each linkage in its stored
//! configuration with its ground joints, its traced target path and a label, for looking
//! over many mechanisms at once (`linksmith atlas sample --svg`).

use std::fmt::Write as _;

use linksmith_kin::CrankAngles;
use linksmith_mech::Mechanism;

use crate::animate::{CRANK_COLOUR, LINK_COLOUR, TRACED_COLOUR, simulate_frames};
use crate::fmt::escape;

/// Side of one square cell in pixels.
const CELL: f64 = 220.0;
/// Crank angles of the traced path over a full turn.
const PATH_STEPS: usize = 400;
const CELL_FRAME_COLOUR: &str = "#dddddd";
const LABEL_COLOUR: &str = "#555555";
const BACKGROUND: &str = "#ffffff";

/// One drawing of [`mechanism_grid_svg`].
#[derive(Debug, Clone)]
pub struct MechanismCell<'a> {
    /// The linkage, drawn in its stored configuration.
    pub mechanism: &'a Mechanism,
    /// The target joint's path, in mechanism coordinates.
    pub path: Vec<[f64; 2]>,
    /// A line of text at the top of the cell.
    pub label: String,
}

impl<'a> MechanismCell<'a> {
    /// A cell with the target's path over one full crank turn (up to a lock, if any).
    pub fn traced(mechanism: &'a Mechanism, label: String) -> Self {
        let angles = CrankAngles::linspace(0.0, std::f64::consts::TAU, PATH_STEPS);
        let (paths, _lock) = simulate_frames(mechanism, &angles);
        let path = if paths.steps() == 0 {
            Vec::new()
        } else {
            paths.points(mechanism.target())
        };
        Self {
            mechanism,
            path,
            label,
        }
    }
}

/// An SVG document of `cells` in a near-square grid: per cell a frame, the target path,
/// the links (the crank in the crank colour), ground joints as squares, moving joints as
/// circles, and the label. Each cell is fitted on its own, with equal axes and y up.
pub fn mechanism_grid_svg(cells: &[MechanismCell]) -> String {
    let columns = (cells.len() as f64).sqrt().ceil().max(1.0) as usize;
    let rows = cells.len().div_ceil(columns).max(1);
    let mut svg = String::new();
    // Writing to a String cannot fail, so the results of `write!` are ignored throughout.
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11">"#,
        w = CELL * columns as f64,
        h = CELL * rows as f64
    );
    let _ = writeln!(
        svg,
        r#"<rect width="100%" height="100%" fill="{BACKGROUND}"/>"#
    );
    for (k, cell) in cells.iter().enumerate() {
        let origin = ((k % columns) as f64 * CELL, (k / columns) as f64 * CELL);
        draw_cell(&mut svg, cell, origin);
    }
    svg.push_str("</svg>\n");
    svg
}

fn draw_cell(svg: &mut String, cell: &MechanismCell, (ox, oy): (f64, f64)) {
    let m = cell.mechanism;
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in m.positions().iter().chain(&cell.path) {
        for d in 0..2 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-9);
    let scale = (CELL - 40.0) / span;
    let map = |p: [f64; 2]| {
        (
            ox + 20.0 + (p[0] - lo[0]) * scale,
            oy + CELL - 20.0 - (p[1] - lo[1]) * scale,
        )
    };
    let _ = writeln!(
        svg,
        r#"<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="{CELL_FRAME_COLOUR}"/>"#,
        ox + 2.0,
        oy + 2.0,
        CELL - 4.0,
        CELL - 4.0
    );
    let mut d = String::new();
    for (t, p) in cell.path.iter().enumerate() {
        let (x, y) = map(*p);
        let _ = write!(d, "{}{x:.2},{y:.2} ", if t == 0 { "M" } else { "L" });
    }
    let _ = writeln!(
        svg,
        r#"<path d="{d}Z" fill="none" stroke="{TRACED_COLOUR}" stroke-width="1.5"/>"#
    );
    let crank = [m.crank().pivot, m.crank().tip];
    for &[i, j] in m.edges() {
        let ((x1, y1), (x2, y2)) = (map(m.positions()[i]), map(m.positions()[j]));
        let is_crank = [i, j] == crank || [j, i] == crank;
        let colour = if is_crank { CRANK_COLOUR } else { LINK_COLOUR };
        let _ = writeln!(
            svg,
            r#"<line x1="{x1:.2}" y1="{y1:.2}" x2="{x2:.2}" y2="{y2:.2}" stroke="{colour}" stroke-width="1.2"/>"#
        );
    }
    for (j, p) in m.positions().iter().enumerate() {
        let (x, y) = map(*p);
        if m.ground()[j] {
            let _ = writeln!(
                svg,
                r#"<rect x="{:.2}" y="{:.2}" width="6" height="6" fill="{LINK_COLOUR}"/>"#,
                x - 3.0,
                y - 3.0
            );
        } else {
            let _ = writeln!(
                svg,
                r#"<circle cx="{x:.2}" cy="{y:.2}" r="2.5" fill="{BACKGROUND}" stroke="{LINK_COLOUR}"/>"#
            );
        }
    }
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" fill="{LABEL_COLOUR}">{}</text>"#,
        ox + 8.0,
        oy + 16.0,
        escape(&cell.label)
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_cell_per_mechanism_with_its_label() {
        let mechanisms: Vec<Mechanism> = [20.0, 35.0, 50.0]
            .iter()
            .map(|&a| crate::demo::fourbar([a, 45.0]))
            .collect();
        let cells: Vec<MechanismCell> = mechanisms
            .iter()
            .enumerate()
            .map(|(k, m)| MechanismCell::traced(m, format!("#{k} <four-bar>")))
            .collect();
        assert!(cells.iter().all(|c| c.path.len() == PATH_STEPS));
        let text = mechanism_grid_svg(&cells);
        let xml = roxmltree::Document::parse(&text).unwrap();
        let count = |tag: &str| {
            xml.descendants()
                .filter(|n| n.tag_name().name() == tag)
                .count()
        };
        assert_eq!(count("path"), 3);
        let labels: Vec<&str> = xml
            .descendants()
            .filter(|n| n.tag_name().name() == "text")
            .filter_map(|n| n.text())
            .collect();
        assert_eq!(labels, ["#0 <four-bar>", "#1 <four-bar>", "#2 <four-bar>"]);
        // Three cells fill a 2 x 2 grid.
        let root = xml.root_element();
        assert_eq!(root.attribute("width"), Some("440"));
        assert_eq!(root.attribute("height"), Some("440"));
        // One crank per mechanism, in the crank colour.
        let cranks = xml
            .descendants()
            .filter(|n| n.attribute("stroke") == Some(CRANK_COLOUR))
            .count();
        assert_eq!(cranks, 3);
    }

    #[test]
    fn an_empty_grid_is_still_a_document() {
        let text = mechanism_grid_svg(&[]);
        assert!(roxmltree::Document::parse(&text).is_ok());
    }
}
