//! Self-contained HTML reports: [`render_synthesis_report`] for one synthesis run and
//! [`render_eval_report`] for a benchmark suite.
//!
//! A report is one HTML5 file (written as well-formed XML too) with inline CSS and inline
//! SVG: no script, no external URL, no font or image to fetch, so it opens offline and can
//! be mailed or attached as is. Animations use SMIL (see [`crate::animated_svg`]).
//!
//! The report structs are plain data: the synthesis and evaluation pipelines fill them.

use std::fmt::Write as _;

use linksmith_mech::Mechanism;

use crate::animate::{AnimationOptions, animated_svg, animation_paths};
use crate::fmt::{escape, significant};
use crate::plot::{CurveStyle, GridCell, GridOptions, LinePlotOptions, curve_grid, line_plot};

/// Frames per solution animation when [`SynthesisReport::animation_frames`] is 0.
pub const DEFAULT_REPORT_FRAMES: usize = 90;

/// Everything shown by [`render_synthesis_report`]. Empty parts show as "none".
#[derive(Debug, Clone, Default)]
pub struct SynthesisReport {
    /// Heading (e.g. the target file's name).
    pub title: String,
    /// The target as read, in its own coordinates.
    pub target_raw: Vec<[f64; 2]>,
    /// The target after resampling and smoothing (what synthesis matched).
    pub target_smoothed: Vec<[f64; 2]>,
    /// The best retrieved candidates, best first (a few of them).
    pub candidates: Vec<CandidateView>,
    /// How many candidates retrieval returned in all (0: as many as shown).
    pub retrieved: usize,
    /// How the solutions are ordered, completing "best first ..." (e.g. "by Chamfer
    /// distance plus 5 x ordered distance"); empty: not said.
    pub ranking: String,
    /// The objective per BFGS iteration, one series per finalist (label, values).
    pub objective_history: Vec<(String, Vec<f64>)>,
    /// The final solutions, best first.
    pub solutions: Vec<SolutionView>,
    /// The run's resolved settings (name, value), in display order.
    pub settings: Vec<(String, String)>,
    /// Wall-clock time per stage (name, seconds), in display order.
    pub timings: Vec<(String, f64)>,
    /// Frames per solution animation; 0 means [`DEFAULT_REPORT_FRAMES`].
    pub animation_frames: usize,
    /// The joints-versus-error front (best solution at each joint count, fewest joints
    /// first); empty when not asked for.
    pub front: Vec<SolutionView>,
}

/// One retrieved candidate: its traced path and the target registered onto it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CandidateView {
    /// Cell title (e.g. the atlas id).
    pub title: String,
    /// A line under the cell (e.g. the retrieval score). Default none.
    pub subtitle: Option<String>,
    /// The candidate's traced path.
    pub traced: Vec<[f64; 2]>,
    /// The target after the best registration onto the traced path.
    pub registered_target: Vec<[f64; 2]>,
}

/// One final solution, animated over `angles` in the report.
#[derive(Debug, Clone, PartialEq)]
pub struct SolutionView {
    /// Card title (e.g. "solution 1").
    pub title: String,
    /// The refined mechanism (joint count, links and the traced joint come from it).
    pub mechanism: Mechanism,
    /// Crank angles `[start, end]` in radians swept by the animation (see
    /// [`crate::animation_paths`]).
    pub angles: [f64; 2],
    /// Chamfer distance to the target.
    pub chamfer_distance: f64,
    /// Ordered distance to the target.
    pub ordered_distance: f64,
    /// Layers needed to build it, when layering ran.
    pub layers: Option<usize>,
    /// The target in the mechanism's coordinates, overlaid on the animation (empty: none).
    pub target_overlay: Vec<[f64; 2]>,
}

/// Everything shown by [`render_eval_report`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EvalReport {
    /// The suite's name (heading).
    pub suite: String,
    /// One row per curve.
    pub rows: Vec<EvalRow>,
    /// The grid of targets with the best traced path over each (the paper's figures 8-10).
    pub grid: Vec<EvalGridCell>,
    /// Mean errors per maximum joint count (the paper's figure 11), when the run swept
    /// several `--max-joints`.
    pub error_vs_joints: Option<Vec<JointSweepPoint>>,
    /// The run's settings (name, value).
    pub settings: Vec<(String, String)>,
}

/// One curve's result.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EvalRow {
    /// The curve's name.
    pub curve: String,
    /// Chamfer distance of the best solution.
    pub chamfer_distance: f64,
    /// Ordered distance of the best solution.
    pub ordered_distance: f64,
    /// Joints of the best solution.
    pub joints: usize,
    /// Wall-clock seconds for this curve.
    pub seconds: f64,
}

/// One cell of the evaluation grid.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EvalGridCell {
    /// The curve's name (matched with [`EvalRow::curve`] for the cell's metrics line).
    pub name: String,
    /// The target curve.
    pub target: Vec<[f64; 2]>,
    /// The best solution's traced path, in the target's frame.
    pub best_traced: Vec<[f64; 2]>,
}

/// Mean errors at one maximum joint count.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointSweepPoint {
    /// The `--max-joints` value.
    pub max_joints: usize,
    /// Mean Chamfer distance over the suite.
    pub mean_chamfer_distance: f64,
    /// Mean ordered distance over the suite.
    pub mean_ordered_distance: f64,
}

const CSS: &str = r#"
:root { color-scheme: light; }
body { margin: 0; background: #f4f6f9; color: #1d2433;
  font: 15px/1.5 system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; }
main { max-width: 1120px; margin: 0 auto; padding: 28px 24px 40px; }
header h1 { margin: 0 0 4px; font-size: 26px; letter-spacing: -0.01em; }
.meta { color: #5c677d; margin: 0; }
section { background: white; border: 1px solid #e3e6ec; border-radius: 10px;
  padding: 18px 22px; margin-top: 20px; }
h2 { font-size: 18px; margin: 0 0 12px; }
h3 { font-size: 15px; margin: 0 0 8px; }
svg { max-width: 100%; height: auto; display: block; }
.solutions { display: grid; grid-template-columns: repeat(auto-fill, minmax(330px, 1fr)); gap: 18px; }
.card { border: 1px solid #e3e6ec; border-radius: 8px; padding: 12px 14px; }
.card svg { width: 100%; }
.card table { width: 100%; margin-top: 6px; }
.card th { white-space: nowrap; }
table { border-collapse: collapse; font-variant-numeric: tabular-nums; }
th, td { text-align: left; padding: 4px 14px 4px 0; border-bottom: 1px solid #eef0f4; vertical-align: top; }
th { color: #5c677d; font-weight: 600; }
td.num, th.num { text-align: right; }
tr.mean td { font-weight: 600; border-top: 2px solid #d5d9e0; }
.bar { height: 10px; background: #00798c; border-radius: 3px; min-width: 1px; }
.empty { color: #7d8597; font-style: italic; margin: 0; }
.note { color: #5c677d; font-size: 13px; margin: 8px 0 0; }
details { margin-top: 8px; }
summary { cursor: pointer; color: #33415c; font-size: 13px; }
pre { background: #f4f6f9; padding: 8px 10px; overflow: auto; font-size: 12px; max-height: 280px; border-radius: 6px; }
footer { color: #7d8597; font-size: 13px; margin-top: 24px; }
"#;

/// An HTML page under construction.
struct Page {
    html: String,
}

impl Page {
    fn new(title: &str, meta: &str) -> Self {
        let mut html = String::with_capacity(64 * 1024);
        let _ = write!(
            html,
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"/>\
             <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"/>\
             <title>{t}</title><style>{CSS}</style></head><body><main>\
             <header><h1>{t}</h1><p class=\"meta\">{m}</p></header>",
            t = escape(title),
            m = escape(meta)
        );
        Self { html }
    }

    fn section(&mut self, id: &str, heading: &str, body: &str) {
        let _ = write!(
            self.html,
            "<section id=\"{id}\"><h2>{}</h2>{body}</section>",
            escape(heading)
        );
    }

    fn finish(mut self) -> String {
        self.html.push_str(
            "<footer>Written by LinkSmith. This file is self-contained: it needs no network \
             and no script.</footer></main></body></html>\n",
        );
        self.html
    }
}

fn empty(text: &str) -> String {
    format!("<p class=\"empty\">{}</p>", escape(text))
}

/// A two-column table of name/value pairs.
fn pairs_table(pairs: &[(String, String)]) -> String {
    if pairs.is_empty() {
        return empty("none recorded");
    }
    let mut out = String::from("<table><tbody>");
    for (name, value) in pairs {
        let _ = write!(
            out,
            "<tr><th>{}</th><td>{}</td></tr>",
            escape(name),
            escape(value)
        );
    }
    out.push_str("</tbody></table>");
    out
}

/// About three significant digits, short (for cell subtitles).
fn three_digits(value: f64) -> String {
    if value.is_finite() && value != 0.0 && (1e-3..1e4).contains(&value.abs()) {
        let magnitude = value.abs().log10().floor() as i32;
        let decimals = (2 - magnitude).max(0) as usize;
        format!("{value:.decimals$}")
    } else {
        significant(value)
    }
}

fn seconds(value: f64) -> String {
    if value >= 100.0 {
        format!("{value:.0} s")
    } else if value >= 1.0 {
        format!("{value:.2} s")
    } else if value >= 0.01 {
        format!("{:.0} ms", value * 1000.0)
    } else {
        format!("{:.1} ms", value * 1000.0)
    }
}

fn timings_table(timings: &[(String, f64)]) -> String {
    if timings.is_empty() {
        return empty("none recorded");
    }
    let total: f64 = timings.iter().map(|(_, s)| s.max(0.0)).sum();
    let longest = timings.iter().map(|(_, s)| *s).fold(0.0_f64, f64::max);
    let mut out = String::from(
        "<table><thead><tr><th>stage</th><th class=\"num\">time</th><th class=\"num\">share</th><th></th></tr></thead><tbody>",
    );
    for (name, value) in timings {
        let share = if total > 0.0 { value / total } else { 0.0 };
        let bar = if longest > 0.0 {
            (value / longest * 200.0).clamp(0.0, 200.0)
        } else {
            0.0
        };
        let _ = write!(
            out,
            "<tr><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{:.0}%</td>\
             <td><div class=\"bar\" style=\"width: {bar:.0}px\"></div></td></tr>",
            escape(name),
            seconds(*value),
            share * 100.0
        );
    }
    let _ = write!(
        out,
        "<tr class=\"mean\"><td>total</td><td class=\"num\">{}</td><td></td><td></td></tr></tbody></table>",
        seconds(total)
    );
    out
}

/// One self-contained HTML document for a synthesis run: the target (raw and smoothed),
/// the retrieved candidates with the registered target over each, the objective per BFGS
/// iteration, the final solutions animated with their metrics, the settings and timings.
/// Sections have ids `target`, `candidates`, `objective`, `solutions`, `settings`,
/// `timings`.
pub fn render_synthesis_report(report: &SynthesisReport) -> String {
    let title = if report.title.is_empty() {
        "LinkSmith synthesis report"
    } else {
        &report.title
    };
    let total: f64 = report.timings.iter().map(|(_, s)| s.max(0.0)).sum();
    let retrieved = report.retrieved.max(report.candidates.len());
    let mut meta = if retrieved > report.candidates.len() {
        format!(
            "{retrieved} candidates retrieved (the best {} shown), {} solutions",
            report.candidates.len(),
            report.solutions.len()
        )
    } else {
        format!(
            "{retrieved} candidates retrieved, {} solutions",
            report.solutions.len()
        )
    };
    if !report.ranking.is_empty() && !report.solutions.is_empty() {
        let _ = write!(meta, " (best first {})", report.ranking);
    }
    if total > 0.0 {
        let _ = write!(meta, ", {} in all", seconds(total));
    }
    if let Some(best) = report.solutions.first() {
        let _ = write!(
            meta,
            "; best: CD {}, OD {}, {} joints",
            significant(best.chamfer_distance),
            significant(best.ordered_distance),
            best.mechanism.joint_count()
        );
    }
    let mut page = Page::new(title, &meta);

    // Target.
    let mut cells = Vec::new();
    if !report.target_raw.is_empty() {
        cells.push(GridCell {
            title: format!("raw ({} points)", report.target_raw.len()),
            subtitle: None,
            curves: vec![(report.target_raw.clone(), CurveStyle::raw())],
        });
    }
    if !report.target_smoothed.is_empty() {
        cells.push(GridCell {
            title: format!("smoothed ({} points)", report.target_smoothed.len()),
            subtitle: None,
            curves: vec![(report.target_smoothed.clone(), CurveStyle::smoothed())],
        });
    }
    if !report.target_raw.is_empty() && !report.target_smoothed.is_empty() {
        cells.push(GridCell {
            title: "both".to_string(),
            subtitle: None,
            curves: vec![
                (report.target_raw.clone(), CurveStyle::raw()),
                (report.target_smoothed.clone(), CurveStyle::smoothed()),
            ],
        });
    }
    let body = if cells.is_empty() {
        empty("no target recorded")
    } else {
        curve_grid(
            &cells,
            &GridOptions {
                columns: 3,
                cell_size: 250.0,
                legend: true,
            },
        )
    };
    page.section("target", "Target", &body);

    // Candidates.
    let cells: Vec<GridCell> = report
        .candidates
        .iter()
        .map(|candidate| GridCell {
            title: candidate.title.clone(),
            subtitle: candidate.subtitle.clone(),
            curves: vec![
                (candidate.registered_target.clone(), CurveStyle::target()),
                (candidate.traced.clone(), CurveStyle::traced()),
            ],
        })
        .collect();
    let body = if cells.is_empty() {
        empty("no candidates recorded")
    } else {
        let mut body = curve_grid(
            &cells,
            &GridOptions {
                columns: 5,
                cell_size: 196.0,
                legend: true,
            },
        );
        body.push_str(
            "<p class=\"note\">Each candidate's traced path, with the target registered onto it \
             (best similarity transform).</p>",
        );
        body
    };
    page.section("candidates", "Retrieved candidates", &body);

    // Objective.
    let series: Vec<(String, Vec<(f64, f64)>)> = report
        .objective_history
        .iter()
        .map(|(label, values)| {
            (
                label.clone(),
                values
                    .iter()
                    .enumerate()
                    .map(|(i, &v)| (i as f64, v))
                    .collect(),
            )
        })
        .collect();
    let body = if series.iter().all(|(_, points)| points.is_empty()) {
        empty("no optimisation history recorded")
    } else {
        let log_y = series
            .iter()
            .flat_map(|(_, points)| points)
            .all(|&(_, v)| v > 0.0 || !v.is_finite());
        line_plot(
            &series,
            &LinePlotOptions {
                title: None,
                x_label: Some("BFGS iteration".to_string()),
                y_label: Some(if log_y {
                    "objective (log scale)".to_string()
                } else {
                    "objective".to_string()
                }),
                log_y,
                width: 760.0,
                height: 340.0,
            },
        )
    };
    page.section("objective", "Objective per BFGS iteration", &body);

    // Solutions.
    let frames = if report.animation_frames == 0 {
        DEFAULT_REPORT_FRAMES
    } else {
        report.animation_frames
    };
    let body = if report.solutions.is_empty() {
        empty("no solutions")
    } else {
        let mut body = String::from("<div class=\"solutions\">");
        for (index, solution) in report.solutions.iter().enumerate() {
            body.push_str(&solution_card(solution, index, frames));
        }
        body.push_str("</div>");
        body
    };
    page.section("solutions", "Solutions", &body);
    if !report.front.is_empty() {
        let points = |f: fn(&SolutionView) -> f64| -> Vec<(f64, f64)> {
            report
                .front
                .iter()
                .map(|v| (v.mechanism.joint_count() as f64, f(v)))
                .collect()
        };
        let series = vec![
            (
                "Chamfer distance".to_string(),
                points(|v| v.chamfer_distance),
            ),
            (
                "ordered distance".to_string(),
                points(|v| v.ordered_distance),
            ),
        ];
        let mut body = line_plot(
            &series,
            &LinePlotOptions {
                title: None,
                x_label: Some("joints".to_string()),
                y_label: Some("error (log scale)".to_string()),
                log_y: true,
                width: 760.0,
                height: 340.0,
            },
        );
        body.push_str("<div class=\"solutions\">");
        for (index, solution) in report.front.iter().enumerate() {
            body.push_str(&solution_card(
                solution,
                report.solutions.len() + index,
                frames,
            ));
        }
        body.push_str("</div>");
        page.section(
            "front",
            "Joints versus error: the best solution at each joint count",
            &body,
        );
    }
    page.section("settings", "Settings", &pairs_table(&report.settings));
    page.section("timings", "Timings", &timings_table(&report.timings));
    page.finish()
}

fn solution_card(solution: &SolutionView, index: usize, frames: usize) -> String {
    let mechanism = &solution.mechanism;
    let (paths, lock) = animation_paths(mechanism, solution.angles, frames.max(2));
    let options = AnimationOptions {
        width: 480.0,
        target: (!solution.target_overlay.is_empty()).then(|| solution.target_overlay.clone()),
        id_prefix: format!("solution-{index}"),
        ..Default::default()
    };
    let mut card = format!("<div class=\"card\"><h3>{}</h3>", escape(&solution.title));
    match animated_svg(mechanism, &paths, &options) {
        Ok(svg) => card.push_str(&svg),
        Err(error) => card.push_str(&empty(&format!("cannot animate: {error}"))),
    }
    let rows = [
        ("Chamfer distance", significant(solution.chamfer_distance)),
        ("ordered distance", significant(solution.ordered_distance)),
        ("joints", mechanism.joint_count().to_string()),
        ("links", mechanism.edges().len().to_string()),
        (
            "layers",
            solution
                .layers
                .map_or_else(|| "not computed".to_string(), |l| l.to_string()),
        ),
        (
            "crank angles",
            format!(
                "{:.1}° to {:.1}°",
                solution.angles[0].to_degrees(),
                solution.angles[1].to_degrees()
            ),
        ),
    ];
    card.push_str("<table><tbody>");
    for (name, value) in rows {
        let _ = write!(
            card,
            "<tr><th>{name}</th><td class=\"num\">{}</td></tr>",
            escape(&value)
        );
    }
    card.push_str("</tbody></table>");
    if let Some(lock) = lock {
        let _ = write!(
            card,
            "<p class=\"note\">Locks at {:.1}° (joint {} cannot be placed); shown rocking up to there.</p>",
            lock.angle.to_degrees(),
            lock.joint
        );
    }
    let _ = write!(
        card,
        "<details><summary>mechanism JSON</summary><pre>{}</pre></details></div>",
        escape(&mechanism.to_json_pretty())
    );
    card
}

/// One self-contained HTML document for an evaluation run: the per-curve table (with
/// means), the grid of targets with the best traced path over each, and mean error versus
/// maximum joint count when several were run. Sections have ids `results`, `grid`,
/// `joints` (only with [`EvalReport::error_vs_joints`]) and `settings`.
pub fn render_eval_report(report: &EvalReport) -> String {
    let suite = if report.suite.is_empty() {
        "evaluation"
    } else {
        &report.suite
    };
    let title = format!("LinkSmith evaluation: {suite}");
    let count = report.rows.len() as f64;
    let mean = |f: fn(&EvalRow) -> f64| {
        if report.rows.is_empty() {
            f64::NAN
        } else {
            report.rows.iter().map(f).sum::<f64>() / count
        }
    };
    let meta = if report.rows.is_empty() {
        "no curves".to_string()
    } else {
        format!(
            "{} curves; mean CD {}, mean OD {}",
            report.rows.len(),
            significant(mean(|r| r.chamfer_distance)),
            significant(mean(|r| r.ordered_distance))
        )
    };
    let mut page = Page::new(&title, &meta);

    let body = if report.rows.is_empty() {
        empty("no results")
    } else {
        let mut body = String::from(
            "<table><thead><tr><th>curve</th><th class=\"num\">CD</th><th class=\"num\">OD</th>\
             <th class=\"num\">joints</th><th class=\"num\">time</th></tr></thead><tbody>",
        );
        for row in &report.rows {
            let _ = write!(
                body,
                "<tr><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td>\
                 <td class=\"num\">{}</td><td class=\"num\">{}</td></tr>",
                escape(&row.curve),
                significant(row.chamfer_distance),
                significant(row.ordered_distance),
                row.joints,
                seconds(row.seconds)
            );
        }
        let total: f64 = report.rows.iter().map(|r| r.seconds).sum();
        let _ = write!(
            body,
            "<tr class=\"mean\"><td>mean ({} curves)</td><td class=\"num\">{}</td>\
             <td class=\"num\">{}</td><td class=\"num\">{:.1}</td><td class=\"num\">{} total</td></tr></tbody></table>",
            report.rows.len(),
            significant(mean(|r| r.chamfer_distance)),
            significant(mean(|r| r.ordered_distance)),
            mean(|r| r.joints as f64),
            seconds(total)
        );
        body
    };
    page.section("results", "Results per curve", &body);

    let cells: Vec<GridCell> = report
        .grid
        .iter()
        .map(|cell| {
            let row = report.rows.iter().find(|r| r.curve == cell.name);
            GridCell {
                title: match row {
                    Some(row) => format!("{} · {} joints", cell.name, row.joints),
                    None => cell.name.clone(),
                },
                subtitle: row.map(|r| {
                    format!(
                        "CD {} · OD {}",
                        three_digits(r.chamfer_distance),
                        three_digits(r.ordered_distance),
                    )
                }),
                curves: vec![
                    (cell.target.clone(), CurveStyle::target()),
                    (cell.best_traced.clone(), CurveStyle::traced()),
                ],
            }
        })
        .collect();
    let body = if cells.is_empty() {
        empty("no curves")
    } else {
        curve_grid(
            &cells,
            &GridOptions {
                columns: 5,
                cell_size: 196.0,
                legend: true,
            },
        )
    };
    page.section("grid", "Targets and best traced paths", &body);

    if let Some(sweep) = &report.error_vs_joints {
        let mut sweep = sweep.clone();
        sweep.sort_by_key(|p| p.max_joints);
        let series = vec![
            (
                "mean CD".to_string(),
                sweep
                    .iter()
                    .map(|p| (p.max_joints as f64, p.mean_chamfer_distance))
                    .collect(),
            ),
            (
                "mean OD".to_string(),
                sweep
                    .iter()
                    .map(|p| (p.max_joints as f64, p.mean_ordered_distance))
                    .collect(),
            ),
        ];
        let log_y = sweep
            .iter()
            .all(|p| p.mean_chamfer_distance > 0.0 && p.mean_ordered_distance > 0.0);
        let body = line_plot(
            &series,
            &LinePlotOptions {
                title: None,
                x_label: Some("maximum joints".to_string()),
                y_label: Some("mean error".to_string()),
                log_y,
                width: 640.0,
                height: 320.0,
            },
        );
        page.section("joints", "Error versus maximum joint count", &body);
    }
    page.section("settings", "Settings", &pairs_table(&report.settings));
    page.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{demo_eval_report, demo_synthesis_report};

    /// External references: `http://` or `https://` anywhere but the SVG namespace.
    fn external_urls(html: &str) -> Vec<String> {
        let mut found = Vec::new();
        for scheme in ["http://", "https://"] {
            for (at, _) in html.match_indices(scheme) {
                let rest = &html[at..];
                let end = rest
                    .find(|c: char| c == '"' || c == '\'' || c == ')' || c.is_whitespace())
                    .unwrap_or(rest.len());
                let url = &rest[..end];
                if url != "http://www.w3.org/2000/svg" {
                    found.push(url.to_string());
                }
            }
        }
        found
    }

    fn parse(html: &str) -> roxmltree::Document<'_> {
        let options = roxmltree::ParsingOptions {
            allow_dtd: true,
            ..Default::default()
        };
        roxmltree::Document::parse_with_options(html, options).unwrap()
    }

    fn section_ids(xml: &roxmltree::Document) -> Vec<String> {
        xml.descendants()
            .filter(|n| n.has_tag_name("section"))
            .filter_map(|n| n.attribute("id").map(str::to_string))
            .collect()
    }

    #[test]
    fn synthesis_report_is_offline_and_complete() {
        let report = demo_synthesis_report();
        let html = render_synthesis_report(&report);
        assert_eq!(external_urls(&html), Vec::<String>::new());
        assert!(!html.contains("<script"));
        assert!(!html.contains("src="));
        let xml = parse(&html);
        assert_eq!(
            section_ids(&xml),
            [
                "target",
                "candidates",
                "objective",
                "solutions",
                "settings",
                "timings"
            ]
        );
        let cells = xml
            .descendants()
            .filter(|n| n.attribute("class") == Some("cell"))
            .count();
        assert_eq!(cells, 3 + report.candidates.len());
        let animations = xml
            .descendants()
            .filter(|n| n.attribute("class") == Some("linksmith-animation"))
            .count();
        assert_eq!(animations, report.solutions.len());
        // Ids stay unique across the inline SVGs.
        let mut ids: Vec<&str> = xml
            .descendants()
            .filter_map(|n| n.attribute("id"))
            .collect();
        let all = ids.len();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), all);
        let series = xml
            .descendants()
            .filter(|n| n.attribute("class") == Some("series"))
            .count();
        assert_eq!(series, report.objective_history.len());
    }

    #[test]
    fn the_header_counts_every_retrieved_candidate_and_says_how_solutions_are_ranked() {
        let report = demo_synthesis_report();
        let html = render_synthesis_report(&report);
        let shown = report.candidates.len();
        assert!(
            html.contains(&format!(
                "1500 candidates retrieved (the best {shown} shown)"
            )),
            "{}",
            &html[..html.len().min(2000)]
        );
        assert!(html.contains("best first by Chamfer distance plus 5 x ordered distance"));
    }

    #[test]
    fn empty_reports_still_render() {
        let html = render_synthesis_report(&SynthesisReport::default());
        let xml = parse(&html);
        assert_eq!(section_ids(&xml).len(), 6);
        assert!(html.contains("no solutions"));
        let html = render_eval_report(&EvalReport::default());
        let xml = parse(&html);
        assert_eq!(section_ids(&xml), ["results", "grid", "settings"]);
    }

    #[test]
    fn eval_report_is_offline_and_complete() {
        let report = demo_eval_report();
        let html = render_eval_report(&report);
        assert_eq!(external_urls(&html), Vec::<String>::new());
        let xml = parse(&html);
        assert_eq!(section_ids(&xml), ["results", "grid", "joints", "settings"]);
        let rows = xml.descendants().filter(|n| n.has_tag_name("tr")).count();
        // Header, one per curve, the mean; then the settings.
        assert_eq!(rows, 1 + report.rows.len() + 1 + report.settings.len());
        let cells = xml
            .descendants()
            .filter(|n| n.attribute("class") == Some("cell"))
            .count();
        assert_eq!(cells, report.grid.len());
    }

    #[test]
    fn detects_external_urls() {
        assert_eq!(
            external_urls(r#"<a href="https://example.org/x">"#),
            ["https://example.org/x"]
        );
    }
}
