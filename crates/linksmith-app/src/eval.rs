//! The evaluation protocol: synthesis on every curve of a benchmark suite, best of N runs
//! per curve, per joint limit, with the summary statistics the paper reports.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::Context;
use linksmith_atlas::{Atlas, ShardSpec};
use linksmith_synth::{Solution, SynthesisOptions, Target};

use crate::retrievers::Retrievers;
use crate::{DesignOptions, Progress, design};

/// One curve of a suite.
#[derive(Debug, Clone)]
pub struct SuiteCurve {
    pub name: String,
    /// Position in the whole suite (kept by [`Suite::shard`]; orders merged shards).
    pub index: usize,
    pub points: Vec<[f64; 2]>,
    /// `None`: detected from the gap between the ends.
    pub closed: Option<bool>,
}

/// A benchmark suite.
#[derive(Debug, Clone)]
pub struct Suite {
    pub name: String,
    pub curves: Vec<SuiteCurve>,
    /// Scored normalised by the target's RMS radius (the alphabet, atlas curves) or at the
    /// curves' own scale (micp8).
    pub normalised: bool,
    /// Retrieval skips the atlas's test split (the atlas-test suite).
    pub exclude_test_split: bool,
}

/// Loads a suite: a directory of curve files (scored at original scale), an alphabet JSON
/// (`{"letters": [...], "curves": {...}}`, scored normalised), or `atlas-test` (the first
/// `atlas_curves` of the atlas's held-out test split, scored normalised). `limit` keeps
/// only the first curves.
pub fn load_suite(
    spec: &str,
    atlas: &Atlas,
    atlas_curves: usize,
    limit: Option<usize>,
) -> anyhow::Result<Suite> {
    let mut curves = Vec::new();
    let (name, normalised, exclude_test_split) = if spec == "atlas-test" {
        for index in atlas.test_subset(atlas_curves) {
            let points = atlas
                .curve(index)
                .iter()
                .map(|p| [f64::from(p[0]), f64::from(p[1])])
                .collect();
            curves.push(SuiteCurve {
                index: curves.len(),
                name: format!("atlas-{index}"),
                points,
                closed: Some(true),
            });
        }
        ("atlas-test".to_string(), true, true)
    } else {
        let path = Path::new(spec);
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
                curves.push(SuiteCurve {
                    index: curves.len(),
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
                .unwrap_or_else(|| spec.to_string());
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
                curves.push(SuiteCurve {
                    index: curves.len(),
                    name: letter.to_string(),
                    points,
                    closed: None,
                });
            }
            let name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| spec.to_string());
            (name, true, false)
        }
    };
    if let Some(limit) = limit {
        curves.truncate(limit);
    }
    anyhow::ensure!(!curves.is_empty(), "suite {spec} has no curves");
    Ok(Suite {
        name,
        curves,
        normalised,
        exclude_test_split,
    })
}

impl Suite {
    /// Keeps only shard `shard` of the curves (a contiguous share, [`ShardSpec::range`]), so
    /// that N machines can each evaluate one and [`merge_eval_lines`] can join their lines.
    pub fn shard(&mut self, shard: ShardSpec) -> anyhow::Result<()> {
        let range = shard.range(self.curves.len());
        anyhow::ensure!(
            !range.is_empty(),
            "shard {shard} of suite {} is empty: it has only {} curves",
            self.name,
            self.curves.len()
        );
        self.curves = self.curves.drain(range).collect();
        Ok(())
    }
}

/// How a suite is evaluated.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// The pipeline's options; `solutions` and `exclude_test_split` are set per suite, and
    /// `seed` is the first run's (later runs use seed + 1, + 2, ...).
    pub synthesis: SynthesisOptions,
    /// Runs per curve; the best (smallest normalised CD) is kept. The paper's protocol: 5.
    pub runs: usize,
    /// One sweep over the suite per joint limit (`None`: no limit), smallest first.
    pub max_joints: Vec<Option<usize>>,
}

impl EvalOptions {
    /// Refuses out-of-range options before any work.
    pub fn validate(&self) -> anyhow::Result<()> {
        self.synthesis.validate()?;
        if self.runs == 0 {
            return Err(linksmith_synth::Error::Options {
                option: "runs",
                message: "runs must be at least 1, got 0".into(),
            }
            .into());
        }
        for limit in self.max_joints.iter().flatten() {
            let options = SynthesisOptions {
                max_joints: Some(*limit),
                ..self.synthesis.clone()
            };
            options.validate()?;
        }
        Ok(())
    }

    /// The joint limits, sorted, without repeats; `[None]` when none was given.
    pub fn limits(&self) -> Vec<Option<usize>> {
        let mut limits = self.max_joints.clone();
        limits.sort();
        limits.dedup();
        if limits.is_empty() {
            limits.push(None);
        }
        limits
    }
}

/// The outcome on one curve at one joint limit.
#[derive(Debug, Clone)]
pub struct CurveOutcome {
    pub curve: String,
    /// The curve's position in the whole suite.
    pub index: usize,
    pub max_joints: Option<usize>,
    pub closed: bool,
    /// The best run's best solution (`None`: no run found one).
    pub best: Option<Solution>,
    /// The best run's front (with the front option).
    pub front: Vec<Solution>,
    /// Which retriever the runs used.
    pub retriever: String,
    /// Wall-clock seconds for all runs on this curve.
    pub seconds: f64,
    /// The target's raw points (for pictures).
    pub target: Vec<[f64; 2]>,
    /// Why runs failed, as "run N: message".
    pub failures: Vec<String>,
}

impl CurveOutcome {
    /// `(cd, od)` of the best solution, scaled as the suite is scored.
    pub fn scores(&self, normalised: bool) -> Option<(f64, f64)> {
        self.best.as_ref().map(|s| score_of(s, normalised))
    }
}

/// `(cd, od)` of a solution, normalised or at the target's scale.
pub fn score_of(solution: &Solution, normalised: bool) -> (f64, f64) {
    if normalised {
        (solution.cd_normalized, solution.od_normalized)
    } else {
        (solution.cd, solution.od)
    }
}

/// Summary of one sweep (one joint limit) over the suite. With no curve solved the means,
/// deviations and median are NaN, written as `null` in the JSON form (no value, on purpose).
#[derive(Debug, Clone, serde::Serialize)]
pub struct SweepSummary {
    pub max_joints: Option<usize>,
    pub curves: usize,
    #[serde(serialize_with = "none_if_nan")]
    pub mean_cd: f64,
    #[serde(serialize_with = "none_if_nan")]
    pub sd_cd: f64,
    #[serde(serialize_with = "none_if_nan")]
    pub mean_od: f64,
    #[serde(serialize_with = "none_if_nan")]
    pub sd_od: f64,
    #[serde(serialize_with = "none_if_nan")]
    pub median_seconds: f64,
    pub failed: usize,
}

/// An undefined statistic (NaN) as `null`; any other value as a number.
fn none_if_nan<S: serde::Serializer>(value: &f64, serializer: S) -> Result<S::Ok, S::Error> {
    if value.is_nan() {
        serializer.serialize_none()
    } else {
        serializer.serialize_f64(*value)
    }
}

/// One curve's JSON line (`eval --json`).
#[derive(Debug, serde::Serialize)]
pub struct CurveLine<'a> {
    pub suite: &'a str,
    pub curve: &'a str,
    /// The curve's position in the whole suite.
    pub index: usize,
    /// Always true on a curve with a solution ([`FailedLine`] otherwise).
    pub solved: bool,
    pub cd: f64,
    pub od: f64,
    pub joints: usize,
    pub seconds: f64,
    pub closed: bool,
    pub max_joints: Option<usize>,
    pub retriever: String,
    /// The best solution's smallest transmission angle, degrees.
    pub min_transmission_deg: f64,
    /// The best solution's extent ratio.
    pub extent_ratio: f64,
    /// With `--front`: the best run's front as `(joints, cd, od)`, scaled like `cd`/`od`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub front: Option<Vec<(usize, f64, f64)>>,
}

/// The JSON line of a curve no run found a solution for (`eval --json`).
#[derive(Debug, serde::Serialize)]
pub struct FailedLine<'a> {
    pub suite: &'a str,
    pub curve: &'a str,
    pub index: usize,
    /// Always false: tells these from [`CurveLine`]s.
    pub solved: bool,
    pub seconds: f64,
    pub closed: bool,
    pub max_joints: Option<usize>,
    /// Why runs failed, as "run N: message" (empty: they ran and found nothing within the
    /// limits).
    pub failures: &'a [String],
}

/// One sweep's summary JSON line (`eval --json`).
#[derive(Debug, serde::Serialize)]
pub struct SummaryLine<'a> {
    pub suite: &'a str,
    /// Always true: tells summary lines from curve lines.
    pub summary: bool,
    #[serde(flatten)]
    pub sweep: &'a SweepSummary,
}

impl CurveOutcome {
    /// The header of [`Self::text_row`]'s table.
    pub const TABLE_HEADER: &'static str =
        "curve            joints           CD           OD  seconds   closed";

    /// The JSON line of a curve with a solution (`None` without one); `front` adds the
    /// front's `(joints, cd, od)`.
    pub fn json_line<'a>(&'a self, suite: &'a Suite, front: bool) -> Option<CurveLine<'a>> {
        let best = self.best.as_ref()?;
        let (cd, od) = score_of(best, suite.normalised);
        Some(CurveLine {
            suite: &suite.name,
            curve: &self.curve,
            index: self.index,
            solved: true,
            cd,
            od,
            joints: best.joints(),
            seconds: self.seconds,
            closed: self.closed,
            max_joints: self.max_joints,
            retriever: self.retriever.clone(),
            min_transmission_deg: best.min_transmission_deg,
            extent_ratio: best.extent_ratio,
            front: front.then(|| {
                self.front
                    .iter()
                    .map(|s| {
                        let (cd, od) = score_of(s, suite.normalised);
                        (s.joints(), cd, od)
                    })
                    .collect()
            }),
        })
    }

    /// The JSON line of a curve without a solution (`None` with one).
    pub fn failed_json_line<'a>(&'a self, suite: &'a Suite) -> Option<FailedLine<'a>> {
        if self.best.is_some() {
            return None;
        }
        Some(FailedLine {
            suite: &suite.name,
            curve: &self.curve,
            index: self.index,
            solved: false,
            seconds: self.seconds,
            closed: self.closed,
            max_joints: self.max_joints,
            failures: &self.failures,
        })
    }

    /// The table row of a curve (empty without a solution).
    pub fn text_row(&self, suite: &Suite) -> String {
        let Some(best) = &self.best else {
            return String::new();
        };
        let (cd, od) = score_of(best, suite.normalised);
        format!(
            "{:<16} {:>6} {:>12.6} {:>12.6} {:>8.2} {:>8}",
            self.curve,
            best.joints(),
            cd,
            od,
            self.seconds,
            self.closed
        )
    }
}

impl SweepSummary {
    /// The summary's JSON line for the suite named `suite`.
    pub fn json_line<'a>(&'a self, suite: &'a str) -> SummaryLine<'a> {
        SummaryLine {
            suite,
            summary: true,
            sweep: self,
        }
    }

    /// The summary as one line of text for the suite named `suite`, saying how it is scored
    /// when `normalised` is known.
    pub fn text_line(&self, suite: &str, normalised: Option<bool>) -> String {
        let scale = match normalised {
            Some(true) => " normalised by RMS radius",
            Some(false) => " original scale",
            None => "",
        };
        format!(
            "mean CD {:.6} ± {:.6}, mean OD {:.6} ± {:.6} over {} curves ({suite}{scale}){}; median {:.2} s per curve; {} failed",
            self.mean_cd,
            self.sd_cd,
            self.mean_od,
            self.sd_od,
            self.curves,
            self.max_joints
                .map(|n| format!(", at most {n} joints"))
                .unwrap_or_default(),
            self.median_seconds,
            self.failed
        )
    }
}

/// Summary statistics of the outcomes of one sweep.
pub fn summarize(
    outcomes: &[CurveOutcome],
    max_joints: Option<usize>,
    normalised: bool,
) -> SweepSummary {
    let scores: Vec<(Option<(f64, f64)>, f64)> = outcomes
        .iter()
        .map(|o| (o.scores(normalised), o.seconds))
        .collect();
    summarize_scores(&scores, max_joints)
}

/// Summary statistics of one sweep from each curve's `(cd, od)` (`None`: no solution) and
/// seconds, in suite order (the order the sums are taken in).
fn summarize_scores(
    scores: &[(Option<(f64, f64)>, f64)],
    max_joints: Option<usize>,
) -> SweepSummary {
    let scored: Vec<(f64, f64, f64)> = scores
        .iter()
        .filter_map(|&(s, seconds)| s.map(|(cd, od)| (cd, od, seconds)))
        .collect();
    let cds: Vec<f64> = scored.iter().map(|s| s.0).collect();
    let ods: Vec<f64> = scored.iter().map(|s| s.1).collect();
    let mut seconds: Vec<f64> = scored.iter().map(|s| s.2).collect();
    let (mean_cd, sd_cd) = mean_sd(&cds);
    let (mean_od, sd_od) = mean_sd(&ods);
    SweepSummary {
        max_joints,
        curves: cds.len(),
        mean_cd,
        sd_cd,
        mean_od,
        sd_od,
        median_seconds: median(&mut seconds),
        failed: scores.len() - scored.len(),
    }
}

/// What [`evaluate`] reports as soon as it is known (a front end prints a line for each).
#[derive(Debug, Clone, Copy)]
pub enum EvalEvent<'a> {
    /// One curve at one joint limit is done.
    Curve(&'a CurveOutcome),
    /// Every curve at one joint limit is done.
    Sweep(&'a SweepSummary),
}

/// Evaluates `suite`: every joint limit, every curve, best of `runs`. `on_event` receives
/// each curve's outcome and each sweep's summary as soon as they are known; both are also
/// returned, per limit. Progress: a stage "suite" with one unit per curve and limit.
pub fn evaluate(
    suite: &Suite,
    atlas: &Atlas,
    retrievers: &Retrievers,
    options: &EvalOptions,
    on_event: &mut dyn FnMut(EvalEvent<'_>) -> anyhow::Result<()>,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &AtomicBool,
) -> anyhow::Result<Vec<(SweepSummary, Vec<CurveOutcome>)>> {
    options.validate()?;
    let mut synthesis = options.synthesis.clone();
    synthesis.solutions = 1;
    synthesis.exclude_test_split = suite.exclude_test_split;
    let limits = options.limits();
    progress(Progress::Stage {
        name: "suite".into(),
        total: limits.len() * suite.curves.len(),
    });
    // Per-run stages would flood a caller's display: only notes pass through.
    let notes = |event: Progress| {
        if matches!(event, Progress::Note(_)) {
            progress(event);
        }
    };
    let mut sweeps = Vec::new();
    for limit in limits {
        synthesis.max_joints = limit;
        let mut outcomes = Vec::new();
        for curve in &suite.curves {
            let started = Instant::now();
            let target = Target::new(
                &curve.name,
                curve.points.clone(),
                curve.closed,
                linksmith_curve::preprocess::DEFAULT_HARMONICS,
            )?;
            let mut outcome = CurveOutcome {
                curve: curve.name.clone(),
                index: curve.index,
                max_joints: limit,
                closed: target.closed,
                best: None,
                front: Vec::new(),
                retriever: String::new(),
                seconds: 0.0,
                target: target.raw.clone(),
                failures: Vec::new(),
            };
            for run in 0..options.runs {
                synthesis.seed = options.synthesis.seed + run as u64;
                let job = DesignOptions {
                    synthesis: synthesis.clone(),
                    ..DesignOptions::default()
                };
                match design(&target, atlas, retrievers, &job, &notes, cancel) {
                    Ok(found) => {
                        outcome.retriever = found.retriever;
                        let result = found.result;
                        if let Some(s) = result.solutions.into_iter().next() {
                            let better = outcome
                                .best
                                .as_ref()
                                .is_none_or(|b| s.cd_normalized < b.cd_normalized);
                            if better {
                                outcome.best = Some(s);
                                outcome.front = result.front;
                            }
                        }
                    }
                    Err(error) => outcome.failures.push(format!("run {run}: {error:#}")),
                }
                if cancel.load(Ordering::Relaxed) {
                    anyhow::bail!("cancelled");
                }
            }
            outcome.seconds = started.elapsed().as_secs_f64();
            progress(Progress::Advance(1));
            on_event(EvalEvent::Curve(&outcome))?;
            outcomes.push(outcome);
        }
        let summary = summarize(&outcomes, limit, suite.normalised);
        on_event(EvalEvent::Sweep(&summary))?;
        sweeps.push((summary, outcomes));
    }
    Ok(sweeps)
}

/// One suite's sweep joined from the JSON lines of its shards ([`merge_eval_lines`]).
#[derive(Debug, Clone)]
pub struct MergedSweep {
    pub suite: String,
    pub summary: SweepSummary,
    /// Every curve's line (solved or failed), in suite order, as the shards wrote it.
    pub curves: Vec<serde_json::Value>,
}

/// Reads the `eval --json` output files (local or remote objects) of an evaluation's shards
/// and joins their lines
/// ([`merge_eval_lines`]); errors name the file and line.
pub fn merge_eval_files(paths: &[linksmith_store::Location]) -> anyhow::Result<Vec<MergedSweep>> {
    let mut lines = Vec::new();
    for path in paths {
        let bytes = linksmith_store::read(path)
            .with_context(|| format!("cannot read eval lines {path}"))?;
        let text = String::from_utf8(bytes)
            .with_context(|| format!("{path}: eval lines are not UTF-8 text"))?;
        for (k, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let source = format!("{path}:{}", k + 1);
            let value: serde_json::Value =
                serde_json::from_str(line).with_context(|| format!("{source}: not a JSON line"))?;
            lines.push((source, value));
        }
    }
    merge_eval_lines(&lines)
}

/// Joins the `eval --json` lines of the shards of one evaluation (`eval --shard I/N`, in
/// any order; summary lines are skipped) into each sweep's curves, in suite order, and its
/// summary: the summary a single run over the whole suite prints, the seconds aside.
/// Each line comes with its origin ("file:line"), which errors name.
pub fn merge_eval_lines(lines: &[(String, serde_json::Value)]) -> anyhow::Result<Vec<MergedSweep>> {
    type Key = (String, Option<usize>);
    let mut sweeps: std::collections::BTreeMap<Key, Vec<(usize, serde_json::Value)>> =
        Default::default();
    let mut seen: std::collections::HashMap<(Key, usize), String> = Default::default();
    for (source, line) in lines {
        if line.get("summary").and_then(|v| v.as_bool()) == Some(true) {
            continue;
        }
        let field = |name: &str| {
            line.get(name)
                .with_context(|| format!("{source}: not an eval curve line: no \"{name}\""))
        };
        let suite = field("suite")?
            .as_str()
            .with_context(|| format!("{source}: \"suite\" is not a string"))?
            .to_string();
        let index = field("index")?
            .as_u64()
            .with_context(|| format!("{source}: \"index\" is not a curve position"))?
            as usize;
        let max_joints = match line.get("max_joints") {
            None | Some(serde_json::Value::Null) => None,
            Some(v) => Some(
                v.as_u64()
                    .with_context(|| format!("{source}: \"max_joints\" is not a count"))?
                    as usize,
            ),
        };
        let solved = field("solved")?
            .as_bool()
            .with_context(|| format!("{source}: \"solved\" is not true or false"))?;
        if solved {
            for name in ["cd", "od", "seconds"] {
                field(name)?
                    .as_f64()
                    .with_context(|| format!("{source}: \"{name}\" is not a number"))?;
            }
        }
        let key = (suite, max_joints);
        if let Some(first) = seen.insert((key.clone(), index), source.clone()) {
            anyhow::bail!(
                "{source}: curve {index} of suite {} is also at {first}: give each shard once",
                key.0
            );
        }
        sweeps.entry(key).or_default().push((index, line.clone()));
    }
    anyhow::ensure!(!sweeps.is_empty(), "no eval curve lines to merge");
    let mut merged = Vec::new();
    for ((suite, max_joints), mut curves) in sweeps {
        curves.sort_by_key(|c| c.0);
        let scores: Vec<(Option<(f64, f64)>, f64)> = curves
            .iter()
            .map(|(_, line)| {
                let number = |name: &str| line[name].as_f64().unwrap_or(f64::NAN);
                let score = (line["solved"] == true).then(|| (number("cd"), number("od")));
                (score, number("seconds"))
            })
            .collect();
        merged.push(MergedSweep {
            summary: summarize_scores(&scores, max_joints),
            suite,
            curves: curves.into_iter().map(|c| c.1).collect(),
        });
    }
    Ok(merged)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_sd_and_median_match_hand_computed_values() {
        let (mean, sd) = mean_sd(&[1.0, 2.0, 3.0, 4.0]);
        assert!((mean - 2.5).abs() < 1e-15);
        assert!((sd - 1.25f64.sqrt()).abs() < 1e-15);
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&mut []).is_nan());
    }

    #[test]
    fn limits_are_sorted_and_unique() {
        let options = EvalOptions {
            synthesis: SynthesisOptions::default(),
            runs: 1,
            max_joints: vec![Some(11), Some(7), Some(11)],
        };
        assert_eq!(options.limits(), vec![Some(7), Some(11)]);
        let none = EvalOptions {
            max_joints: vec![],
            ..options
        };
        assert_eq!(none.limits(), vec![None]);
    }
}
