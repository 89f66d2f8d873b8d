//! The picture of a target curve's preprocessing: the points as read, resampled along the
//! arc length, and smoothed.

use std::fmt::Write as _;

fn bounding_box(points: &[[f64; 2]]) -> Option<([f64; 2], [f64; 2])> {
    let first = *points.first()?;
    Some(points.iter().fold((first, first), |(lo, hi), p| {
        (
            [lo[0].min(p[0]), lo[1].min(p[1])],
            [hi[0].max(p[0]), hi[1].max(p[1])],
        )
    }))
}

/// A target curve as read (grey), resampled (blue dots) and smoothed (red), y up, with a
/// caption saying which is which (`curve info --svg`).
pub fn preprocessing_svg(
    raw: &[[f64; 2]],
    resampled: &[[f64; 2]],
    smoothed: &[[f64; 2]],
    closed: bool,
    harmonics: usize,
) -> String {
    let all: Vec<[f64; 2]> = raw
        .iter()
        .chain(resampled)
        .chain(smoothed)
        .copied()
        .collect();
    let (min, max) = bounding_box(&all).unwrap_or(([0.0; 2], [1.0; 2]));
    let span = (max[0] - min[0]).max(max[1] - min[1]).max(1e-12);
    let size = 800.0;
    let margin = 20.0;
    let scale = (size - 2.0 * margin) / span;
    let map = |p: [f64; 2]| {
        (
            margin + (p[0] - min[0]) * scale,
            margin + (max[1] - p[1]) * scale,
        )
    };
    let width = 2.0 * margin + (max[0] - min[0]) * scale;
    let height = 2.0 * margin + (max[1] - min[1]) * scale;
    let polyline = |points: &[[f64; 2]], style: &str| {
        let mut d = String::new();
        for &p in points {
            let (x, y) = map(p);
            let _ = write!(d, "{x:.2},{y:.2} ");
        }
        let tag = if closed { "polygon" } else { "polyline" };
        format!("  <{tag} points=\"{}\" {style}/>\n", d.trim_end())
    };
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width:.0}\" height=\"{height:.0}\" viewBox=\"0 0 {width:.2} {height:.2}\">\n  <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    svg.push_str(&polyline(
        raw,
        "fill=\"none\" stroke=\"#999\" stroke-width=\"3\"",
    ));
    svg.push_str(&polyline(
        smoothed,
        "fill=\"none\" stroke=\"#d62728\" stroke-width=\"1.5\"",
    ));
    for &p in resampled {
        let (x, y) = map(p);
        let _ = writeln!(
            svg,
            "  <circle cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"2\" fill=\"#1f77b4\"/>"
        );
    }
    let _ = writeln!(
        svg,
        "  <text x=\"{margin}\" y=\"14\" font-family=\"sans-serif\" font-size=\"12\">grey: raw ({} points), blue: resampled ({}), red: smoothed ({harmonics} harmonics)</text>",
        raw.len(),
        resampled.len()
    );
    svg.push_str("</svg>\n");
    svg
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_three_curves_and_the_caption_are_drawn() {
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let svg = preprocessing_svg(&square, &square, &square, true, 3);
        assert_eq!(svg.matches("<polygon").count(), 2);
        assert_eq!(svg.matches("<circle").count(), 4);
        assert!(svg.contains("smoothed (3 harmonics)"));
        roxmltree::Document::parse(&svg).expect("valid XML");
    }
}
