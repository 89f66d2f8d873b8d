//! The reports of a design job (HTML, and the plain-text table `synth` prints): what was
//! asked, what was found, and how long it took.

use std::fmt::Write as _;

use linksmith_synth::{Solution, SynthesisOptions, Target, class_name};

use crate::Design;

/// The settings table of a design's report: the pipeline's options, the atlas, the
/// smoothing harmonics and the layering settings.
pub fn design_settings(design: &Design, harmonics: usize) -> Vec<(String, String)> {
    let mut settings = options_settings(&design.options.synthesis);
    settings.push(("atlas".into(), design.atlas.display().to_string()));
    settings.push(("atlas size".into(), design.atlas_size.to_string()));
    settings.push(("harmonics".into(), harmonics.to_string()));
    settings.push(("retriever".into(), design.retriever.clone()));
    settings.push(("closed".into(), design.closed.to_string()));
    if design.options.wants_layering() {
        settings.push(("manufacturable".into(), "true".into()));
        settings.push((
            "max layers".into(),
            design
                .options
                .max_layers
                .map_or_else(|| "none".into(), |n| n.to_string()),
        ));
        settings.push((
            "solutions checked".into(),
            design.options.run_options().solutions.to_string(),
        ));
    }
    settings
}

/// Synthesis options as (name, value) rows, sorted by name; nested ones (the BFGS
/// settings) as `bfgs.name`.
pub fn options_settings(options: &SynthesisOptions) -> Vec<(String, String)> {
    fn flatten(prefix: &str, value: &serde_json::Value, out: &mut Vec<(String, String)>) {
        match value {
            serde_json::Value::Object(map) => {
                for (key, value) in map {
                    let name = if prefix.is_empty() {
                        key.clone()
                    } else {
                        format!("{prefix}.{key}")
                    };
                    flatten(&name, value, out);
                }
            }
            serde_json::Value::Null => out.push((prefix.to_string(), "none".into())),
            serde_json::Value::String(text) => out.push((prefix.to_string(), text.clone())),
            other => out.push((prefix.to_string(), other.to_string())),
        }
    }
    let mut out = Vec::new();
    if let Ok(value) = serde_json::to_value(options) {
        flatten("", &value, &mut out);
    }
    out
}

/// The report of a synthesis run, in the target's own units.
pub fn synthesis_report(
    target: &Target,
    design: &Design,
    harmonics: usize,
) -> linksmith_viz::SynthesisReport {
    let result = &design.result;
    let layers = design.layers.as_deref();
    let layer_seconds = design.layering_seconds;
    let settings = design_settings(design, harmonics);
    let to_user = &target.to_user;
    let registered_target = closed_loop(to_user.apply_all(&target.points), target.closed);
    let candidates = result
        .candidates
        .iter()
        .map(|c| linksmith_viz::CandidateView {
            title: format!(
                "atlas {}{}",
                c.atlas_index,
                if c.mirrored { " (mirrored)" } else { "" }
            ),
            subtitle: Some(format!("residual {:.4}", c.residual)),
            traced: closed_loop(to_user.apply_all(&c.traced), true),
            registered_target: registered_target.clone(),
        })
        .collect();
    let objective_history = result
        .solutions
        .iter()
        .enumerate()
        .map(|(rank, s)| {
            (
                format!("solution {} (atlas {})", rank + 1, s.atlas_index),
                s.history.clone(),
            )
        })
        .collect();
    let overlay = closed_loop(target.raw.clone(), target.closed);
    let view = |title: String, s: &Solution, layers: Option<usize>| linksmith_viz::SolutionView {
        title,
        mechanism: s.mechanism.clone(),
        angles: s.mechanism.crank_angle_range(),
        chamfer_distance: s.cd,
        ordered_distance: s.od,
        layers,
        target_overlay: overlay.clone(),
    };
    let solutions = result
        .solutions
        .iter()
        .enumerate()
        .map(|(rank, s)| {
            view(
                format!(
                    "solution {}: {} joints, transmission ≥ {:.1}°, extent {:.2}×",
                    rank + 1,
                    s.joints(),
                    s.min_transmission_deg,
                    s.extent_ratio
                ),
                s,
                layers.map(|l| l[rank].layering.layers),
            )
        })
        .collect();
    let front = result
        .front
        .iter()
        .map(|s| {
            view(
                format!("best {} ({} joints)", class_name(s.joints()), s.joints()),
                s,
                None,
            )
        })
        .collect();
    let t = result.timings;
    let mut timings = vec![
        ("retrieval".to_string(), t.retrieval_s),
        ("stage 1".to_string(), t.stage1_s),
        ("stage 2".to_string(), t.stage2_s),
    ];
    // The report sums the rows into its total; keep that equal to the pipeline's.
    let other = t.total_s - t.retrieval_s - t.stage1_s - t.stage2_s;
    if other > 0.0 {
        timings.push(("other".to_string(), other));
    }
    if let Some(seconds) = layer_seconds {
        timings.push(("layering".to_string(), seconds));
    }
    linksmith_viz::SynthesisReport {
        title: format!("LinkSmith synthesis: {}", target.name),
        target_raw: overlay,
        target_smoothed: closed_loop(to_user.apply_all(&target.smoothed), target.closed),
        candidates,
        retrieved: result.counts.retrieved,
        ranking: format!(
            "by the Chamfer distance (point to polyline) plus {} x the ordered distance / 2 pi, both normalised",
            design.options.synthesis.od_weight
        ),
        objective_history,
        solutions,
        settings,
        timings,
        animation_frames: 0,
        front,
    }
}

/// `points`, with the first point repeated at the end when the curve is closed.
pub(crate) fn closed_loop(mut points: Vec<[f64; 2]>, closed: bool) -> Vec<[f64; 2]> {
    if closed && points.len() > 1 && points.first() != points.last() {
        points.push(points[0]);
    }
    points
}

/// The report of an evaluation: a row per curve and joint limit, a grid of targets with the
/// best traced path (the largest limit), and error versus joint limit when there are several.
pub fn eval_report(
    suite: &crate::eval::Suite,
    sweeps: &[(crate::eval::SweepSummary, Vec<crate::eval::CurveOutcome>)],
    options: &crate::eval::EvalOptions,
    suite_spec: &str,
    atlas: &linksmith_atlas::Atlas,
) -> linksmith_viz::EvalReport {
    let limits = options.limits();
    let sweeping = limits.len() > 1;
    let mut settings = options_settings(&options.synthesis);
    settings.retain(|(name, _)| name != "max_joints" && name != "seed" && name != "solutions");
    settings.push(("suite".into(), suite_spec.to_string()));
    settings.push(("curves".into(), suite.curves.len().to_string()));
    settings.push((
        "scoring".into(),
        if suite.normalised {
            "normalised by RMS radius"
        } else {
            "original scale"
        }
        .into(),
    ));
    settings.push(("runs per curve".into(), options.runs.max(1).to_string()));
    settings.push(("seed".into(), options.synthesis.seed.to_string()));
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
    let label = |name: &str, max_joints: Option<usize>| match (sweeping, max_joints) {
        (true, Some(n)) => format!("{name} (≤{n} joints)"),
        _ => name.to_string(),
    };
    let error_vs_joints = sweeping.then(|| {
        sweeps
            .iter()
            .filter_map(|(s, _)| {
                Some(linksmith_viz::JointSweepPoint {
                    max_joints: s.max_joints?,
                    mean_chamfer_distance: s.mean_cd,
                    mean_ordered_distance: s.mean_od,
                })
            })
            .collect()
    });
    let rows = sweeps
        .iter()
        .flat_map(|(_, outcomes)| outcomes.iter())
        .filter_map(|o| {
            let best = o.best.as_ref()?;
            let (cd, od) = crate::eval::score_of(best, suite.normalised);
            Some(linksmith_viz::EvalRow {
                curve: label(&o.curve, o.max_joints),
                chamfer_distance: cd,
                ordered_distance: od,
                joints: best.joints(),
                seconds: o.seconds,
            })
        })
        .collect();
    // The table lists every sweep; the grid shows the last (largest) limit.
    let grid = sweeps
        .last()
        .map(|(_, outcomes)| {
            outcomes
                .iter()
                .filter_map(|o| {
                    let best = o.best.as_ref()?;
                    Some(linksmith_viz::EvalGridCell {
                        name: label(&o.curve, o.max_joints),
                        target: closed_loop(o.target.clone(), o.closed),
                        best_traced: crate::outputs::traced_path(&best.mechanism, 400),
                    })
                })
                .collect()
        })
        .unwrap_or_default();
    linksmith_viz::EvalReport {
        suite: suite.name.clone(),
        rows,
        grid,
        error_vs_joints,
        settings,
    }
}

/// The design as a plain-text table: the target, one row per solution (errors raw and
/// normalised, transmission angle, extent, crank range, atlas entry, layers), the front, and
/// where the time went.
pub fn synthesis_table(target: &Target, design: &Design) -> String {
    let (result, layers) = (&design.result, design.layers.as_deref());
    let mut out = String::new();
    let _ = writeln!(
        out,
        "target {} ({}, {} points), scale (RMS radius) {:.6}",
        target.name,
        if target.closed { "closed" } else { "open" },
        target.raw.len(),
        target.scale
    );
    let _ = writeln!(
        out,
        "{:>3}  {:>6}  {:>11}  {:>11}  {:>9}  {:>9}  {:>7}  {:>6}  {:>21}  {:>8}{}",
        "#",
        "joints",
        "CD",
        "OD",
        "CD/scale",
        "OD/scale²",
        "trans°",
        "extent",
        "crank range (rad)",
        "atlas",
        if layers.is_some() { "  layers" } else { "" }
    );
    for (rank, s) in result.solutions.iter().enumerate() {
        let [a, b] = s.mechanism.crank_angle_range();
        let layer_column = layers.map_or_else(String::new, |l| {
            let info = &l[rank];
            format!(
                "  {:>6}{}",
                info.layering.layers,
                if info.verified { "" } else { " (unverified)" }
            )
        });
        let _ = writeln!(
            out,
            "{:>3}  {:>6}  {:>11.5e}  {:>11.5e}  {:>9.5}  {:>9.5}  {:>7.1}  {:>6.2}  {:>10.4} {:>10.4}  {:>8}{}",
            rank + 1,
            s.joints(),
            s.cd,
            s.od,
            s.cd_normalized,
            s.od_normalized,
            s.min_transmission_deg,
            s.extent_ratio,
            a,
            b,
            s.atlas_index,
            layer_column
        );
    }
    if !result.front.is_empty() {
        let _ = writeln!(out, "front (best solution at each joint count):");
        for s in &result.front {
            let _ = writeln!(
                out,
                "  best {:<18} CD/scale {:>9.5}  OD/scale² {:>9.5}  trans {:>5.1}°  extent {:>5.2}",
                format!("{} ({} joints)", class_name(s.joints()), s.joints()),
                s.cd_normalized,
                s.od_normalized,
                s.min_transmission_deg,
                s.extent_ratio
            );
        }
    }
    let t = result.timings;
    let _ = writeln!(
        out,
        "time {:.2} s (retrieval {:.2} s, stage 1 {:.2} s, stage 2 {:.2} s); candidates: {} retrieved ({}), {} refined, {} in stage 2, {} verified",
        t.total_s,
        t.retrieval_s,
        t.stage1_s,
        t.stage2_s,
        result.counts.retrieved,
        design.retriever,
        result.counts.stage1,
        result.counts.stage2,
        result.counts.verified
    );
    out
}
