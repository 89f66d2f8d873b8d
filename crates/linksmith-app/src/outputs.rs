//! The files a design job leaves: every solution's mechanism JSON and its picture.

use std::path::Path;

use anyhow::Context;
use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
use linksmith_synth::{Solution, SynthesisResult, Target};

use crate::animation::{AnimateOptions, AnimationKind};
use crate::write_atomic;

/// Every returned mechanism with the file stem its outputs use, in order: `solution-N` for
/// the solutions (best first), then `front-J-joints` for the front entries.
pub fn named_solutions(result: &SynthesisResult) -> Vec<(String, &Solution)> {
    result
        .solutions
        .iter()
        .enumerate()
        .map(|(rank, s)| (format!("solution-{}", rank + 1), s))
        .chain(
            result
                .front
                .iter()
                .map(|s| (format!("front-{}-joints", s.joints()), s)),
        )
        .collect()
}

/// Writes `solution-N.json` / `.svg` for every solution and `front-J-joints.json` / `.svg`
/// for every front entry into `dir` (created if needed), each atomically.
pub fn write_outputs(dir: &Path, target: &Target, result: &SynthesisResult) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    for (stem, solution) in named_solutions(result) {
        write_atomic(
            &dir.join(format!("{stem}.json")),
            solution.mechanism.to_json_pretty().as_bytes(),
        )?;
        let svg = solution_svg(solution, target);
        write_atomic(&dir.join(format!("{stem}.svg")), svg.as_bytes())?;
    }
    Ok(())
}

/// The target as drawn over a solution: its raw points, a closed target's loop closed.
pub fn target_overlay(target: &Target) -> Vec<[f64; 2]> {
    let mut overlay = target.raw.clone();
    if target.closed && !overlay.is_empty() {
        overlay.push(overlay[0]);
    }
    overlay
}

/// The title of a solution's pictures: target, joints, CD and OD.
pub fn solution_title(solution: &Solution, target: &Target) -> String {
    format!(
        "{}: {} joints, CD {}, OD {}",
        target.name,
        solution.joints(),
        linksmith_viz::significant(solution.cd),
        linksmith_viz::significant(solution.od),
    )
}

/// How a solution is animated for people to look at (the web app's files, Python's
/// `Solution.animate`): 120 frames (60 for a GIF) over 4 s, the target overlaid, titled.
pub fn solution_animation(
    kind: AnimationKind,
    solution: &Solution,
    target: &Target,
) -> AnimateOptions {
    let gif = kind == AnimationKind::Gif;
    AnimateOptions {
        kind,
        frames: if gif { 60 } else { 120 },
        width: Some(if gif { 400 } else { 640 }),
        duration: 4.0,
        target: Some(target_overlay(target)),
        title: Some(solution_title(solution, target)),
        all_paths: false,
    }
}

/// Mechanism at the start of its range, its traced path and the target overlaid.
pub fn solution_svg(solution: &Solution, target: &Target) -> String {
    let mechanism = &solution.mechanism;
    let [start, end] = mechanism.crank_angle_range();
    let angles = CrankAngles::linspace(start, end, 400);
    let mut paths = Trajectories::default();
    simulate(
        &Linkage::new(mechanism),
        mechanism.positions(),
        &angles,
        &mut paths,
    );
    let options = linksmith_viz::DrawOptions {
        all_paths: false,
        overlay: Some(target_overlay(target)),
        title: Some(solution_title(solution, target)),
        ..Default::default()
    };
    linksmith_viz::mechanism_svg(mechanism, &paths, &options)
}

pub use crate::motion::traced_path;
