//! `linksmith eval`: synthesis on every curve of a benchmark suite, paper-style table.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use serde::Serialize;

use crate::cmd::synth::{open_atlas, run_synthesis};
use crate::util::print_json;

#[derive(clap::Args)]
pub struct Args {
    /// A directory of curve files (e.g. micp8: scored at original scale), an alphabet JSON
    /// (`{"letters": [...], "curves": {...}}`: scored normalised), or `atlas-test` (the held-out
    /// test subset of the atlas: scored normalised, retrieval restricted to other splits).
    #[arg(long)]
    suite: String,
    /// Runs per curve (the best is kept; the paper's protocol is 5). Runs after the first
    /// jitter the starting mechanisms with seeds 1, 2, ...
    #[arg(long, default_value_t = 1)]
    runs: usize,
    /// Curves of the atlas test subset (with `--suite atlas-test`).
    #[arg(long, default_value_t = 200)]
    atlas_curves: usize,
    /// Only the first N curves of the suite.
    #[arg(long)]
    limit: Option<usize>,
    /// Atlas directory (default: the cached default atlas).
    #[arg(long)]
    atlas: Option<PathBuf>,
    /// Mechanisms in the default atlas when it has to be built.
    #[arg(long, default_value_t = 1_000_000)]
    atlas_size: usize,
    #[command(flatten)]
    knobs: crate::cmd::synth::Knobs,
    /// JSON lines: one per curve, then a summary (per `--max-joints` limit when several).
    #[arg(long)]
    json: bool,
    /// Write a self-contained HTML report (per-curve table, grid of targets with the best
    /// traced path over each, error versus maximum joint count with several `--max-joints`).
    #[arg(long)]
    report: Option<PathBuf>,
}

#[derive(Serialize)]
struct CurveLine<'a> {
    suite: &'a str,
    curve: &'a str,
    cd: f64,
    od: f64,
    joints: usize,
    seconds: f64,
    closed: bool,
    max_joints: Option<usize>,
    retriever: String,
    /// The best solution's smallest transmission angle, degrees.
    min_transmission_deg: f64,
    /// The best solution's extent ratio.
    extent_ratio: f64,
    /// With `--front`: the best run's front as `(joints, cd, od)`, scaled like `cd`/`od`.
    #[serde(skip_serializing_if = "Option::is_none")]
    front: Option<Vec<(usize, f64, f64)>>,
}

#[derive(Serialize)]
struct SummaryLine<'a> {
    suite: &'a str,
    summary: bool,
    max_joints: Option<usize>,
    curves: usize,
    mean_cd: f64,
    sd_cd: f64,
    mean_od: f64,
    sd_od: f64,
    median_seconds: f64,
    failed: usize,
}

struct Curve {
    name: String,
    points: Vec<[f64; 2]>,
    closed: Option<bool>,
}

/// What one sweep (one joint limit) produced.
struct Sweep {
    max_joints: Option<usize>,
    rows: Vec<linksmith_viz::EvalRow>,
    grid: Vec<linksmith_viz::EvalGridCell>,
    mean_cd: f64,
    mean_od: f64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    args.knobs.options().validate()?;
    let atlas = open_atlas(args.atlas.as_deref(), args.atlas_size)?;
    let (suite_name, curves, normalised, exclude_test) = load_suite(&args, &atlas)?;
    let mut options = args.knobs.options();
    options.solutions = 1;
    options.exclude_test_split = exclude_test;
    let mut limits: Vec<Option<usize>> = args.knobs.max_joints.iter().map(|&n| Some(n)).collect();
    limits.sort();
    limits.dedup();
    if limits.is_empty() {
        limits.push(None);
    }
    let sweeping = limits.len() > 1;
    let retrievers = args.knobs.retrievers(args.atlas.is_none());
    let mut sweeps = Vec::new();
    for &limit in &limits {
        options.max_joints = limit;
        if sweeping && !args.json {
            outln!(
                "max joints {}",
                limit.map_or_else(|| "any".into(), |n| n.to_string())
            )?;
        }
        sweeps.push(run_suite(
            &args,
            Search {
                atlas: &atlas,
                retrievers: &retrievers,
            },
            &suite_name,
            &curves,
            normalised,
            &mut options,
            sweeping,
        )?);
    }

    if let Some(path) = &args.report {
        let mut settings = crate::cmd::synth::options_settings(&options);
        settings.retain(|(name, _)| name != "max_joints" && name != "seed" && name != "solutions");
        settings.push(("suite".into(), args.suite.clone()));
        settings.push(("curves".into(), curves.len().to_string()));
        settings.push((
            "scoring".into(),
            if normalised {
                "normalised by RMS radius"
            } else {
                "original scale"
            }
            .into(),
        ));
        settings.push(("runs per curve".into(), args.runs.max(1).to_string()));
        settings.push(("seed".into(), args.knobs.seed.to_string()));
        settings.push((
            "max joints".into(),
            limits
                .iter()
                .map(|l| l.map_or_else(|| "any".into(), |n| n.to_string()))
                .collect::<Vec<_>>()
                .join(", "),
        ));
        settings.push(("atlas".into(), atlas.dir().display().to_string()));
        settings.push(("atlas size".into(), atlas.len().to_string()));
        let error_vs_joints = sweeping.then(|| {
            sweeps
                .iter()
                .filter_map(|s| {
                    Some(linksmith_viz::JointSweepPoint {
                        max_joints: s.max_joints?,
                        mean_chamfer_distance: s.mean_cd,
                        mean_ordered_distance: s.mean_od,
                    })
                })
                .collect()
        });
        // The table lists every sweep; the grid shows the last (largest) limit.
        let rows = sweeps.iter().flat_map(|s| s.rows.iter().cloned()).collect();
        let grid = sweeps.last().map(|s| s.grid.clone()).unwrap_or_default();
        let report = linksmith_viz::EvalReport {
            suite: suite_name.clone(),
            rows,
            grid,
            error_vs_joints,
            settings,
        };
        let html = linksmith_viz::render_eval_report(&report);
        crate::util::write_atomic(path, html.as_bytes())
            .with_context(|| format!("cannot write the report {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// Where candidates come from.
struct Search<'a> {
    atlas: &'a linksmith_atlas::Atlas,
    retrievers: &'a crate::learned::Retrievers,
}

/// Runs every curve once at `options.max_joints`, printing a row per curve and a summary.
fn run_suite(
    args: &Args,
    search: Search<'_>,
    suite_name: &str,
    curves: &[Curve],
    normalised: bool,
    options: &mut linksmith_synth::SynthesisOptions,
    sweeping: bool,
) -> anyhow::Result<Sweep> {
    let Search { atlas, retrievers } = search;
    let max_joints = options.max_joints;
    let label = |name: &str| match (sweeping, max_joints) {
        (true, Some(n)) => format!("{name} (≤{n} joints)"),
        _ => name.to_string(),
    };
    let (mut cds, mut ods, mut seconds) = (Vec::new(), Vec::new(), Vec::new());
    let (mut rows, mut grid) = (Vec::new(), Vec::new());
    let mut failed = 0;
    if !args.json {
        outln!(
            "{:<16} {:>6} {:>12} {:>12} {:>8} {:>8}",
            "curve",
            "joints",
            "CD",
            "OD",
            "seconds",
            "closed"
        )?;
    }
    for curve in curves {
        let started = Instant::now();
        let target =
            linksmith_synth::Target::new(&curve.name, curve.points.clone(), curve.closed, 7)?;
        let mut best: Option<linksmith_synth::Solution> = None;
        let mut best_front: Vec<linksmith_synth::Solution> = Vec::new();
        for run in 0..args.runs.max(1) {
            options.seed = args.knobs.seed + run as u64;
            match run_synthesis(&target, atlas, retrievers, options) {
                Ok(result) => {
                    let solution = result.solutions.into_iter().next();
                    if let Some(s) = solution {
                        let better = best
                            .as_ref()
                            .is_none_or(|b| s.cd_normalized < b.cd_normalized);
                        if better {
                            best = Some(s);
                            best_front = result.front;
                        }
                    }
                }
                Err(error) => eprintln!("{}: run {run}: {error}", curve.name),
            }
            if crate::util::cancel_flag().load(std::sync::atomic::Ordering::Relaxed) {
                anyhow::bail!("cancelled");
            }
        }
        let elapsed = started.elapsed().as_secs_f64();
        let Some(best) = best else {
            failed += 1;
            eprintln!("{}: no solution", curve.name);
            continue;
        };
        let (cd, od) = if normalised {
            (best.cd_normalized, best.od_normalized)
        } else {
            (best.cd, best.od)
        };
        cds.push(cd);
        ods.push(od);
        seconds.push(elapsed);
        if args.report.is_some() {
            rows.push(linksmith_viz::EvalRow {
                curve: label(&curve.name),
                chamfer_distance: cd,
                ordered_distance: od,
                joints: best.joints(),
                seconds: elapsed,
            });
            let mut target_points = target.raw.clone();
            if target.closed && target_points.len() > 1 {
                target_points.push(target_points[0]);
            }
            grid.push(linksmith_viz::EvalGridCell {
                name: label(&curve.name),
                target: target_points,
                best_traced: traced_path(&best.mechanism),
            });
        }
        if args.json {
            print_json(&CurveLine {
                suite: suite_name,
                curve: &curve.name,
                cd,
                od,
                joints: best.joints(),
                seconds: elapsed,
                closed: target.closed,
                max_joints,
                retriever: retrievers
                    .for_target(atlas, target.closed)?
                    .name()
                    .to_string(),
                min_transmission_deg: best.min_transmission_deg,
                extent_ratio: best.extent_ratio,
                front: options.front.then(|| {
                    best_front
                        .iter()
                        .map(|s| {
                            if normalised {
                                (s.joints(), s.cd_normalized, s.od_normalized)
                            } else {
                                (s.joints(), s.cd, s.od)
                            }
                        })
                        .collect()
                }),
            })?;
        } else {
            outln!(
                "{:<16} {:>6} {:>12.6} {:>12.6} {:>8.2} {:>8}",
                curve.name,
                best.joints(),
                cd,
                od,
                elapsed,
                target.closed
            )?;
        }
    }
    let (mean_cd, sd_cd) = mean_sd(&cds);
    let (mean_od, sd_od) = mean_sd(&ods);
    let median_seconds = median(&mut seconds);
    if args.json {
        print_json(&SummaryLine {
            suite: suite_name,
            summary: true,
            max_joints,
            curves: cds.len(),
            mean_cd,
            sd_cd,
            mean_od,
            sd_od,
            median_seconds,
            failed,
        })?;
    } else {
        outln!(
            "mean CD {mean_cd:.6} ± {sd_cd:.6}, mean OD {mean_od:.6} ± {sd_od:.6} over {} curves ({} {}){}; median {median_seconds:.2} s per curve; {failed} failed",
            cds.len(),
            suite_name,
            if normalised {
                "normalised by RMS radius"
            } else {
                "original scale"
            },
            max_joints
                .map(|n| format!(", at most {n} joints"))
                .unwrap_or_default()
        )?;
    }
    Ok(Sweep {
        max_joints,
        rows,
        grid,
        mean_cd,
        mean_od,
    })
}

/// The path of the mechanism's traced joint over its crank-angle range.
fn traced_path(mechanism: &linksmith_mech::Mechanism) -> Vec<[f64; 2]> {
    use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
    let [start, end] = mechanism.crank_angle_range();
    let angles = CrankAngles::linspace(start, end, 400);
    let mut paths = Trajectories::default();
    let assembly = simulate(
        &Linkage::new(mechanism),
        mechanism.positions(),
        &angles,
        &mut paths,
    );
    let assembled = assembly.lock().map_or(400, |lock| lock.index);
    let mut points = paths.points(mechanism.target());
    points.truncate(assembled.max(1));
    points
}

fn mean_sd(values: &[f64]) -> (f64, f64) {
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    let m = values.len() / 2;
    if values.len() % 2 == 1 {
        values[m]
    } else {
        0.5 * (values[m - 1] + values[m])
    }
}

/// Curves of the suite, whether they are scored normalised, and whether retrieval must skip
/// the atlas test split.
fn load_suite(
    args: &Args,
    atlas: &linksmith_atlas::Atlas,
) -> anyhow::Result<(String, Vec<Curve>, bool, bool)> {
    let mut curves = Vec::new();
    let (name, normalised, exclude_test) = if args.suite == "atlas-test" {
        for index in atlas.test_subset(args.atlas_curves) {
            let points = atlas
                .curve(index)
                .iter()
                .map(|p| [f64::from(p[0]), f64::from(p[1])])
                .collect();
            curves.push(Curve {
                name: format!("atlas-{index}"),
                points,
                closed: Some(true),
            });
        }
        ("atlas-test".to_string(), true, true)
    } else {
        let path = Path::new(&args.suite);
        if path.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(path)
                .with_context(|| format!("cannot list {}", path.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    matches!(
                        p.extension().and_then(|e| e.to_str()),
                        Some("csv" | "json" | "svg" | "txt" | "tsv")
                    )
                })
                .collect();
            files.sort();
            for file in files {
                let raw = linksmith_curve::read_curve(&file)?;
                curves.push(Curve {
                    name: file
                        .file_stem()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                    points: raw.points,
                    closed: None,
                });
            }
            let name = path
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| args.suite.clone());
            (name, false, false)
        } else {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read suite {}", path.display()))?;
            let value: serde_json::Value = serde_json::from_str(&text)
                .with_context(|| format!("{} is not JSON", path.display()))?;
            let letters = value["letters"]
                .as_array()
                .with_context(|| format!("{}: no \"letters\" list", path.display()))?;
            for letter in letters {
                let letter = letter.as_str().context("letters must be strings")?;
                let points: Vec<[f64; 2]> = serde_json::from_value(value["curves"][letter].clone())
                    .with_context(|| {
                        format!("{}: curve {letter} is not a point list", path.display())
                    })?;
                curves.push(Curve {
                    name: letter.to_string(),
                    points,
                    closed: None,
                });
            }
            let name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| args.suite.clone());
            (name, true, false)
        }
    };
    if let Some(limit) = args.limit {
        curves.truncate(limit);
    }
    anyhow::ensure!(!curves.is_empty(), "suite {} has no curves", args.suite);
    Ok((name, curves, normalised, exclude_test))
}
