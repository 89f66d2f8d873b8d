//! Plot primitives as SVG strings: [`line_plot`] (series over x, optionally log y) and
//! [`curve_grid`] (small multiples of 2-D curves, each fitted to its cell with equal axes).

use std::fmt::Write as _;

use crate::animate::{
    CRANK_COLOUR, LINK_COLOUR, PATH_COLOUR, TARGET_COLOUR, TRACED_COLOUR, close_if_near,
};
use crate::fmt::{Num, escape};

/// Series colours, in order.
const PALETTE: [&str; 8] = [
    "#00798c", "#d1495b", "#edae49", "#66a182", "#2e4057", "#8d6a9f", "#f4845f", "#7d8597",
];
const FONT: &str = "system-ui, -apple-system, 'Segoe UI', Helvetica, Arial, sans-serif";
const GRID_COLOUR: &str = "#e3e6ec";

/// Options for [`line_plot`].
#[derive(Debug, Clone, PartialEq)]
pub struct LinePlotOptions {
    /// Title above the plot. Default none.
    pub title: Option<String>,
    /// Label under the x axis. Default none.
    pub x_label: Option<String>,
    /// Label beside the y axis. Default none.
    pub y_label: Option<String>,
    /// Logarithmic y axis (non-positive values are left out). Default false.
    pub log_y: bool,
    /// Width in pixels. Default 600.
    pub width: f64,
    /// Height in pixels. Default 340.
    pub height: f64,
}

impl Default for LinePlotOptions {
    fn default() -> Self {
        Self {
            title: None,
            x_label: None,
            y_label: None,
            log_y: false,
            width: 600.0,
            height: 340.0,
        }
    }
}

/// A line plot of `series` (label, points `(x, y)`), one colour each, with axes, ticks, a
/// grid and a legend. Non-finite points are left out. Elements carry classes `series`
/// (one `<g>` per series), `legend`, `axis`.
pub fn line_plot(series: &[(String, Vec<(f64, f64)>)], options: &LinePlotOptions) -> String {
    let (width, height) = (options.width.max(120.0), options.height.max(100.0));
    let transform_y = |y: f64| if options.log_y { y.log10() } else { y };
    let usable =
        |&(x, y): &(f64, f64)| x.is_finite() && y.is_finite() && (!options.log_y || y > 0.0);
    let mut x_range = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y_range = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, points) in series {
        for point in points.iter().filter(|p| usable(p)) {
            x_range = (x_range.0.min(point.0), x_range.1.max(point.0));
            let y = transform_y(point.1);
            y_range = (y_range.0.min(y), y_range.1.max(y));
        }
    }
    let empty = !x_range.0.is_finite();
    if empty {
        x_range = (0.0, 1.0);
        y_range = (0.0, 1.0);
    }
    let (x_ticks, x_range) = linear_ticks(x_range.0, x_range.1);
    let (y_ticks, y_range) = if options.log_y {
        log_ticks(y_range.0, y_range.1)
    } else {
        linear_ticks(y_range.0, y_range.1)
    };

    let top = if options.title.is_some() { 38.0 } else { 14.0 };
    let left = if options.y_label.is_some() {
        78.0
    } else {
        60.0
    };
    let bottom = if options.x_label.is_some() {
        52.0
    } else {
        32.0
    };
    let right = 18.0;
    let plot_w = width - left - right;
    let plot_h = height - top - bottom;
    let px = |x: f64| left + (x - x_range.0) / (x_range.1 - x_range.0) * plot_w;
    let py =
        |y: f64| top + plot_h - (transform_y(y) - y_range.0) / (y_range.1 - y_range.0) * plot_h;

    let mut out = String::new();
    let _ = write!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" class="line-plot" viewBox="0 0 {w} {h}" width="{w}" height="{h}" font-family="{FONT}" font-size="12">"#,
        w = Num(width),
        h = Num(height)
    );
    let _ = write!(
        out,
        r#"<rect width="{}" height="{}" fill="white"/>"#,
        Num(width),
        Num(height)
    );
    if let Some(title) = &options.title {
        let _ = write!(
            out,
            r#"<text x="{}" y="24" font-size="15" font-weight="600" fill="{LINK_COLOUR}">{}</text>"#,
            Num(left),
            escape(title)
        );
    }
    // Grid and ticks.
    let _ = write!(out, r#"<g class="axis" fill="{PATH_COLOUR}">"#);
    for &(value, ref label) in &y_ticks {
        let y = top + plot_h - (value - y_range.0) / (y_range.1 - y_range.0) * plot_h;
        let _ = write!(
            out,
            r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{GRID_COLOUR}"/><text x="{}" y="{}" text-anchor="end">{}</text>"#,
            Num(left),
            Num(y),
            Num(left + plot_w),
            Num(y),
            Num(left - 6.0),
            Num(y + 4.0),
            escape(label)
        );
    }
    for &(value, ref label) in &x_ticks {
        let x = px(value);
        let _ = write!(
            out,
            r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{GRID_COLOUR}"/><text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            Num(x),
            Num(top),
            Num(x),
            Num(top + plot_h),
            Num(x),
            Num(top + plot_h + 16.0),
            escape(label)
        );
    }
    let _ = write!(
        out,
        r#"<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="{PATH_COLOUR}"/>"#,
        Num(left),
        Num(top),
        Num(plot_w),
        Num(plot_h)
    );
    if let Some(label) = &options.x_label {
        let _ = write!(
            out,
            r#"<text x="{}" y="{}" text-anchor="middle" fill="{LINK_COLOUR}">{}</text>"#,
            Num(left + plot_w / 2.0),
            Num(height - 12.0),
            escape(label)
        );
    }
    if let Some(label) = &options.y_label {
        let (x, y) = (16.0, top + plot_h / 2.0);
        let _ = write!(
            out,
            r#"<text x="{x}" y="{}" text-anchor="middle" fill="{LINK_COLOUR}" transform="rotate(-90 {x} {})">{}</text>"#,
            Num(y),
            Num(y),
            escape(label)
        );
    }
    out.push_str("</g>");
    if empty {
        let _ = write!(
            out,
            r#"<text x="{}" y="{}" text-anchor="middle" fill="{PATH_COLOUR}">no data</text>"#,
            Num(left + plot_w / 2.0),
            Num(top + plot_h / 2.0)
        );
    }

    // Series.
    for (index, (_, points)) in series.iter().enumerate() {
        let colour = PALETTE[index % PALETTE.len()];
        let points: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| usable(p))
            .map(|&(x, y)| (px(x), py(y)))
            .collect();
        let _ = write!(
            out,
            r#"<g class="series" stroke="{colour}" fill="{colour}">"#
        );
        if points.len() >= 2 {
            out.push_str(
                r#"<polyline fill="none" stroke-width="2" stroke-linejoin="round" points=""#,
            );
            for (k, (x, y)) in points.iter().enumerate() {
                let _ = write!(
                    out,
                    "{}{},{}",
                    if k == 0 { "" } else { " " },
                    Num(*x),
                    Num(*y)
                );
            }
            out.push_str(r#""/>"#);
        }
        if points.len() <= 40 {
            for (x, y) in &points {
                let _ = write!(
                    out,
                    r#"<circle cx="{}" cy="{}" r="2.8" stroke="none"/>"#,
                    Num(*x),
                    Num(*y)
                );
            }
        }
        out.push_str("</g>");
    }

    // Legend, top right inside the plot.
    if !series.is_empty() {
        let longest = series
            .iter()
            .map(|(l, _)| l.chars().count())
            .max()
            .unwrap_or(0);
        let box_w = 34.0 + 6.6 * longest as f64;
        let box_h = 8.0 + 17.0 * series.len() as f64;
        let (x0, y0) = (left + plot_w - box_w - 8.0, top + 8.0);
        let _ = write!(
            out,
            r#"<g class="legend"><rect x="{}" y="{}" width="{}" height="{}" fill="white" fill-opacity="0.9" stroke="{GRID_COLOUR}"/>"#,
            Num(x0),
            Num(y0),
            Num(box_w),
            Num(box_h)
        );
        for (index, (label, _)) in series.iter().enumerate() {
            let colour = PALETTE[index % PALETTE.len()];
            let y = y0 + 14.0 + 17.0 * index as f64;
            let _ = write!(
                out,
                r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{colour}" stroke-width="3"/><text x="{}" y="{}" fill="{LINK_COLOUR}">{}</text>"#,
                Num(x0 + 8.0),
                Num(y - 4.0),
                Num(x0 + 24.0),
                Num(y - 4.0),
                Num(x0 + 29.0),
                Num(y),
                escape(label)
            );
        }
        out.push_str("</g>");
    }
    out.push_str("</svg>");
    out
}

/// Nice ticks (steps of 1, 2 or 5 times a power of ten) covering `[low, high]`, and the
/// range widened to whole ticks.
fn linear_ticks(low: f64, high: f64) -> (Vec<(f64, String)>, (f64, f64)) {
    let (mut low, mut high) = (low, high);
    if high - low <= f64::EPSILON * low.abs().max(high.abs()).max(1e-300) {
        let pad = if low == 0.0 { 1.0 } else { low.abs() * 0.1 };
        low -= pad;
        high += pad;
    }
    let raw = (high - low) / 5.0;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    let first = (low / step).floor();
    let last = (high / step).ceil();
    let ticks = (first as i64..=last as i64)
        .map(|k| {
            let value = k as f64 * step;
            (value, tick_label(value, step))
        })
        .collect();
    (ticks, (first * step, last * step))
}

fn tick_label(value: f64, step: f64) -> String {
    if value.abs() < step * 1e-9 {
        return "0".to_string();
    }
    if !(1e-4..1e5).contains(&step) {
        return format!("{value:.1e}");
    }
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    format!("{value:.decimals$}")
}

/// Ticks at whole decades (range in log10 units), labels in plain or `1e-k` notation.
fn log_ticks(low: f64, high: f64) -> (Vec<(f64, String)>, (f64, f64)) {
    let first = low.floor();
    let mut last = high.ceil();
    if last <= first {
        last = first + 1.0;
    }
    let decades = (last - first) as i64;
    let every = (decades / 6).max(1);
    let ticks = (first as i64..=last as i64)
        .filter(|k| (k - first as i64) % every == 0)
        .map(|k| {
            let label = if (-2..=3).contains(&k) {
                format!("{}", 10f64.powi(k as i32))
            } else {
                format!("1e{k}")
            };
            (k as f64, label)
        })
        .collect();
    (ticks, (first, last))
}

/// How one curve of a [`GridCell`] is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveStyle {
    /// Stroke colour (any SVG colour).
    pub colour: String,
    /// Stroke width in pixels.
    pub width: f64,
    /// Dashed stroke.
    pub dashed: bool,
    /// Legend entry; curves with the same label share one entry.
    pub label: Option<String>,
}

impl CurveStyle {
    /// A target curve: orange, dashed, labelled "target".
    pub fn target() -> Self {
        Self {
            colour: TARGET_COLOUR.to_string(),
            width: 2.2,
            dashed: true,
            label: Some("target".to_string()),
        }
    }

    /// A traced (mechanism) path: teal, solid, labelled "traced".
    pub fn traced() -> Self {
        Self {
            colour: TRACED_COLOUR.to_string(),
            width: 2.0,
            dashed: false,
            label: Some("traced".to_string()),
        }
    }

    /// Raw input points: grey, thin, labelled "raw".
    pub fn raw() -> Self {
        Self {
            colour: PATH_COLOUR.to_string(),
            width: 1.2,
            dashed: false,
            label: Some("raw".to_string()),
        }
    }

    /// A smoothed curve: dark red, labelled "smoothed".
    pub fn smoothed() -> Self {
        Self {
            colour: CRANK_COLOUR.to_string(),
            width: 2.0,
            dashed: false,
            label: Some("smoothed".to_string()),
        }
    }
}

/// One small multiple of [`curve_grid`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GridCell {
    /// Title above the cell.
    pub title: String,
    /// A smaller line under the cell (e.g. metrics). Default none.
    pub subtitle: Option<String>,
    /// The curves, drawn in order, all fitted together with equal axes (y up).
    pub curves: Vec<(Vec<[f64; 2]>, CurveStyle)>,
}

/// Options for [`curve_grid`].
#[derive(Debug, Clone, PartialEq)]
pub struct GridOptions {
    /// Cells per row. Default 4.
    pub columns: usize,
    /// Width (and drawing height) of one cell in pixels. Default 200.
    pub cell_size: f64,
    /// Draw a legend of the curve labels above the grid. Default true.
    pub legend: bool,
}

impl Default for GridOptions {
    fn default() -> Self {
        Self {
            columns: 4,
            cell_size: 200.0,
            legend: true,
        }
    }
}

/// Small multiples: one framed cell per [`GridCell`], `options.columns` per row, each
/// cell's curves fitted together with equal axes. A curve whose ends are about one sample
/// step apart is drawn closed. Elements carry classes `cell` (one `<g>` per cell), `curve`,
/// `legend`.
pub fn curve_grid(cells: &[GridCell], options: &GridOptions) -> String {
    let columns = options.columns.max(1).min(cells.len().max(1));
    let rows = cells.len().div_ceil(columns).max(1);
    let size = options.cell_size.max(60.0);
    let gap = 12.0;
    let title_band = 22.0;
    let has_subtitles = cells.iter().any(|c| c.subtitle.is_some());
    let subtitle_band = if has_subtitles { 18.0 } else { 0.0 };
    let mut labels: Vec<&CurveStyle> = Vec::new();
    for cell in cells {
        for (_, style) in &cell.curves {
            if let Some(label) = &style.label
                && !labels.iter().any(|s| s.label.as_deref() == Some(label))
            {
                labels.push(style);
            }
        }
    }
    let legend_band = if options.legend && !labels.is_empty() {
        28.0
    } else {
        0.0
    };
    let cell_h = title_band + size + subtitle_band;
    let width = columns as f64 * size + (columns as f64 + 1.0) * gap;
    let height = legend_band + rows as f64 * cell_h + (rows as f64 + 1.0) * gap;

    let mut out = String::new();
    let _ = write!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" class="curve-grid" viewBox="0 0 {w} {h}" width="{w}" height="{h}" font-family="{FONT}" font-size="12">"#,
        w = Num(width),
        h = Num(height)
    );
    let _ = write!(
        out,
        r#"<rect width="{}" height="{}" fill="white"/>"#,
        Num(width),
        Num(height)
    );
    if legend_band > 0.0 {
        out.push_str(r#"<g class="legend">"#);
        let mut x = gap;
        for style in &labels {
            let label = style.label.as_deref().unwrap_or_default();
            let _ = write!(
                out,
                r#"<line x1="{}" y1="16" x2="{}" y2="16" stroke="{}" stroke-width="3"{}/><text x="{}" y="20" fill="{LINK_COLOUR}">{}</text>"#,
                Num(x),
                Num(x + 22.0),
                escape(&style.colour),
                if style.dashed {
                    r#" stroke-dasharray="6 4""#
                } else {
                    ""
                },
                Num(x + 27.0),
                escape(label)
            );
            x += 40.0 + 7.0 * label.chars().count() as f64;
        }
        out.push_str("</g>");
    }
    if cells.is_empty() {
        let _ = write!(
            out,
            r#"<text x="{}" y="{}" text-anchor="middle" fill="{PATH_COLOUR}">no curves</text>"#,
            Num(width / 2.0),
            Num(height / 2.0)
        );
    }
    for (index, cell) in cells.iter().enumerate() {
        let (row, column) = (index / columns, index % columns);
        let x0 = gap + column as f64 * (size + gap);
        let y0 = legend_band + gap + row as f64 * (cell_h + gap);
        let _ = write!(out, r#"<g class="cell">"#);
        let _ = write!(
            out,
            r##"<rect x="{}" y="{}" width="{}" height="{}" rx="6" fill="#fafbfc" stroke="{GRID_COLOUR}"/>"##,
            Num(x0),
            Num(y0),
            Num(size),
            Num(cell_h)
        );
        let _ = write!(
            out,
            r#"<text x="{}" y="{}" text-anchor="middle" font-weight="600" fill="{LINK_COLOUR}">{}</text>"#,
            Num(x0 + size / 2.0),
            Num(y0 + 15.0),
            escape(&truncate(&cell.title, (size / 7.0) as usize))
        );
        if let Some(subtitle) = &cell.subtitle {
            let _ = write!(
                out,
                r#"<text x="{}" y="{}" text-anchor="middle" font-size="11" fill="{PATH_COLOUR}">{}</text>"#,
                Num(x0 + size / 2.0),
                Num(y0 + cell_h - 6.0),
                escape(&truncate(subtitle, (size / 6.0) as usize))
            );
        }
        // Fit the cell's curves with equal axes.
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        for (curve, _) in &cell.curves {
            for p in curve
                .iter()
                .filter(|p| p[0].is_finite() && p[1].is_finite())
            {
                for d in 0..2 {
                    min[d] = min[d].min(p[d]);
                    max[d] = max[d].max(p[d]);
                }
            }
        }
        if min[0].is_finite() {
            let span = (max[0] - min[0]).max(max[1] - min[1]).max(1e-12);
            let inner = size - 20.0;
            let scale = inner / span;
            let centre = [(min[0] + max[0]) / 2.0, (min[1] + max[1]) / 2.0];
            let (cx, cy) = (x0 + size / 2.0, y0 + title_band + size / 2.0);
            for (curve, style) in &cell.curves {
                let finite: Vec<[f64; 2]> = curve
                    .iter()
                    .filter(|p| p[0].is_finite() && p[1].is_finite())
                    .copied()
                    .collect();
                let points: Vec<[f64; 2]> = close_if_near(&finite)
                    .iter()
                    .map(|p| {
                        [
                            cx + (p[0] - centre[0]) * scale,
                            cy - (p[1] - centre[1]) * scale,
                        ]
                    })
                    .collect();
                if points.len() < 2 {
                    continue;
                }
                let _ = write!(
                    out,
                    r#"<polyline class="curve" fill="none" stroke="{}" stroke-width="{}" stroke-linejoin="round"{} points=""#,
                    escape(&style.colour),
                    Num(style.width),
                    if style.dashed {
                        r#" stroke-dasharray="6 4""#
                    } else {
                        ""
                    }
                );
                for (k, p) in points.iter().enumerate() {
                    let _ = write!(
                        out,
                        "{}{},{}",
                        if k == 0 { "" } else { " " },
                        Num(p[0]),
                        Num(p[1])
                    );
                }
                out.push_str(r#""/>"#);
            }
        }
        out.push_str("</g>");
    }
    out.push_str("</svg>");
    out
}

fn truncate(text: &str, chars: usize) -> String {
    let chars = chars.max(4);
    if text.chars().count() <= chars {
        text.to_string()
    } else {
        let mut short: String = text.chars().take(chars - 1).collect();
        short.push('…');
        short
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_plot_is_xml_with_each_series() {
        let series = vec![
            (
                "candidate 1".to_string(),
                (0..30)
                    .map(|i| (i as f64, 10f64.powf(-(i as f64) / 8.0)))
                    .collect(),
            ),
            (
                "candidate <2>".to_string(),
                vec![(0.0, 0.5), (5.0, 0.01), (6.0, 0.0)],
            ),
            ("empty".to_string(), vec![]),
        ];
        for log_y in [false, true] {
            let options = LinePlotOptions {
                log_y,
                title: Some("objective".into()),
                x_label: Some("iteration".into()),
                y_label: Some("loss".into()),
                ..Default::default()
            };
            let text = line_plot(&series, &options);
            let xml = roxmltree::Document::parse(&text).unwrap();
            let groups = xml
                .descendants()
                .filter(|n| n.attribute("class") == Some("series"))
                .count();
            assert_eq!(groups, 3);
            assert!(text.contains("candidate &lt;2&gt;"));
        }
        let text = line_plot(&[], &LinePlotOptions::default());
        assert!(text.contains("no data"));
        roxmltree::Document::parse(&text).unwrap();
    }

    #[test]
    fn ticks_are_nice() {
        let (ticks, range) = linear_ticks(0.13, 0.91);
        assert_eq!(range, (0.0, 1.0));
        assert_eq!(ticks.len(), 6);
        assert_eq!(ticks[1].1, "0.2");
        let (ticks, range) = log_ticks(-3.2, -0.5);
        assert_eq!(range, (-4.0, 0.0));
        assert_eq!(ticks[0].1, "1e-4");
        assert_eq!(ticks[4].1, "1");
        let (_, range) = linear_ticks(3.0, 3.0);
        assert!(range.0 < 3.0 && range.1 > 3.0);
    }

    #[test]
    fn grid_has_one_cell_each() {
        let circle: Vec<[f64; 2]> = (0..40)
            .map(|i| {
                let t = i as f64 / 40.0 * std::f64::consts::TAU;
                [t.cos(), t.sin()]
            })
            .collect();
        let cells: Vec<GridCell> = (0..7)
            .map(|i| GridCell {
                title: format!("curve {i}"),
                subtitle: Some("CD 0.01".into()),
                curves: vec![
                    (circle.clone(), CurveStyle::target()),
                    (
                        circle.iter().map(|p| [p[0] * 1.1, p[1]]).collect(),
                        CurveStyle::traced(),
                    ),
                ],
            })
            .collect();
        let text = curve_grid(&cells, &GridOptions::default());
        let xml = roxmltree::Document::parse(&text).unwrap();
        let count = |class: &str| {
            xml.descendants()
                .filter(|n| n.attribute("class") == Some(class))
                .count()
        };
        assert_eq!(count("cell"), 7);
        assert_eq!(count("curve"), 14);
        assert_eq!(count("legend"), 1);
        assert!(curve_grid(&[], &GridOptions::default()).contains("no curves"));
    }
}
