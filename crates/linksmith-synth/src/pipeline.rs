//! The synthesis pipeline: retrieval, re-ranking, two BFGS stages, final check.

use std::f64::consts::TAU;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use linksmith_atlas::Atlas;
use linksmith_curve::{RegistrationOptions, Similarity, register, resample};
use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
use linksmith_mech::Mechanism;
use linksmith_retrieve::{Query, Retriever};
use rayon::prelude::*;
use serde::Serialize;

use crate::bfgs::{self, BfgsOptions, State};
use crate::error::{Error, Result};
use crate::objective::{ObjectiveOptions, Problem, Scratch};
use crate::score::score;
use crate::target::Target;

/// Every knob of the pipeline.
///
/// Defaults: the reference's retrieval and stage-1 settings (1500 retrieved, 300 re-ranked,
/// 10 iterations at a coarse 200 crank samples), then a deeper stage 2 than the reference
/// (60 candidates x 500 iterations at 2000 samples instead of 30 x 150) with a heavier
/// ordered-distance weight and a smoothed Chamfer term: on the benchmark curves this is what
/// beats the reference's quality, within the time budget on two cores.
/// [`SynthesisOptions::reference`] gives the reference's own schedule and weights.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct SynthesisOptions {
    /// Candidates taken from the retriever.
    pub retrieve: usize,
    /// Candidates kept after re-ranking by full-resolution registered ordered distance.
    pub rerank: usize,
    /// BFGS iterations on every re-ranked candidate.
    pub stage1_iterations: usize,
    /// Crank samples in stage 1.
    pub stage1_steps: usize,
    /// Candidates kept after stage 1.
    pub keep: usize,
    /// BFGS iterations on the kept candidates.
    pub stage2_iterations: usize,
    /// Crank samples in stage 2.
    pub stage2_steps: usize,
    /// Distinct solutions returned.
    pub solutions: usize,
    /// Only mechanisms with at most this many joints.
    pub max_joints: Option<usize>,
    /// Also use mirror images of atlas mechanisms.
    pub allow_mirror: bool,
    /// Ordered-distance weight of the objective.
    pub od_weight: f64,
    /// Smoothing of the Chamfer term (see [`ObjectiveOptions::chamfer_smoothing`]).
    pub chamfer_smoothing: f64,
    /// Line-search and stopping settings.
    pub bfgs: BfgsOptions,
    /// Skip atlas mechanisms of the test split (evaluation on held-out atlas curves).
    pub exclude_test_split: bool,
    /// 0: start from the retrieved mechanisms as they are. Other values jitter every
    /// starting position (deterministically from this seed and the atlas index), so
    /// repeated runs explore different local optima.
    pub seed: u64,
}

impl Default for SynthesisOptions {
    fn default() -> Self {
        Self {
            retrieve: 1500,
            rerank: 300,
            stage1_iterations: 10,
            stage1_steps: 200,
            keep: 60,
            stage2_iterations: 500,
            stage2_steps: 2000,
            solutions: 5,
            max_joints: None,
            allow_mirror: true,
            od_weight: 5.0,
            chamfer_smoothing: 0.003,
            bfgs: BfgsOptions::default(),
            exclude_test_split: false,
            seed: 0,
        }
    }
}

impl SynthesisOptions {
    /// The LInK reference's test schedule: 30 candidates x 150 iterations in stage 2, the
    /// paper's objective weights (OD weight 0.25, plain Chamfer distance).
    pub fn reference() -> Self {
        Self {
            keep: 30,
            stage2_iterations: 150,
            od_weight: 0.25,
            chamfer_smoothing: 0.0,
            ..Self::default()
        }
    }
}

/// Seconds per stage.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Timings {
    /// Retrieval and re-ranking.
    pub retrieval_s: f64,
    /// First BFGS stage.
    pub stage1_s: f64,
    /// Second BFGS stage and the final check.
    pub stage2_s: f64,
    /// Everything.
    pub total_s: f64,
}

/// A refined, verified mechanism.
#[derive(Debug, Clone)]
pub struct Solution {
    /// In the target's own coordinates, with `crank_angle_range` set.
    pub mechanism: Mechanism,
    /// Chamfer distance in the target's units.
    pub cd: f64,
    /// Ordered distance (with `2 pi`) in the target's units squared.
    pub od: f64,
    /// CD divided by the target's RMS radius.
    pub cd_normalized: f64,
    /// OD divided by the target's RMS radius squared.
    pub od_normalized: f64,
    /// Atlas entry it grew from.
    pub atlas_index: usize,
    /// Whether that entry was mirrored.
    pub mirrored: bool,
    /// Objective after each BFGS iteration (both stages).
    pub history: Vec<f64>,
}

impl Solution {
    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.mechanism.joint_count()
    }
}

/// A retrieved candidate as shown in reports.
#[derive(Debug, Clone)]
pub struct CandidateView {
    /// Atlas entry.
    pub atlas_index: usize,
    /// Mean squared residual of its registration at full resolution (unit-RMS units).
    pub residual: f64,
    /// Mirrored match.
    pub mirrored: bool,
    /// Its traced curve in the working frame (the target has unit RMS radius there).
    pub traced: Vec<[f64; 2]>,
}

/// Everything a run produced.
#[derive(Debug, Clone)]
pub struct SynthesisResult {
    /// Best first, distinct.
    pub solutions: Vec<Solution>,
    /// Seconds per stage.
    pub timings: Timings,
    /// The best re-ranked candidates (at most 12), for reports.
    pub candidates: Vec<CandidateView>,
    /// How many candidates each stage worked on.
    pub counts: StageCounts,
}

/// Candidate counts per stage.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct StageCounts {
    /// Returned by the retriever.
    pub retrieved: usize,
    /// Refined in stage 1 (feasible starts).
    pub stage1: usize,
    /// Refined in stage 2.
    pub stage2: usize,
    /// Passed the final 2000-step check.
    pub verified: usize,
}

/// Progress events for a caller's progress bar.
#[derive(Debug, Clone)]
pub enum Event {
    /// A stage begins with this many work items.
    Stage {
        /// Stage name.
        name: &'static str,
        /// Work items.
        total: usize,
    },
    /// Work items finished.
    Advance(usize),
}

struct Seed {
    atlas_index: usize,
    mirrored: bool,
    linkage: Linkage,
    mechanism: Mechanism,
    /// Where refinement started (the fallback when a coarse stage ends in a configuration
    /// that locks between its samples).
    start: Vec<f64>,
    state: State,
}

/// Runs the whole pipeline on a prepared target.
pub fn synthesize(
    target: &Target,
    atlas: &Atlas,
    retriever: &dyn Retriever,
    options: &SynthesisOptions,
    progress: &(dyn Fn(Event) + Sync),
    cancel: &AtomicBool,
) -> Result<SynthesisResult> {
    let started = Instant::now();
    let check_cancel = || {
        if cancel.load(Ordering::Relaxed) {
            Err(Error::Cancelled)
        } else {
            Ok(())
        }
    };

    // Retrieval, then re-ranking by the exact registration at full resolution.
    progress(Event::Stage {
        name: "retrieval",
        total: 1,
    });
    let query = Query {
        curve: target.query.clone(),
        target: target.points.clone(),
        closed: target.closed,
        max_joints: options.max_joints,
        allow_mirror: options.allow_mirror,
        exclude_test_split: options.exclude_test_split,
    };
    let retrieved = retriever.retrieve(atlas, &query, options.retrieve)?;
    let mut ranked: Vec<(f64, usize, linksmith_curve::Registration)> = retrieved
        .par_iter()
        .filter_map(|candidate| {
            let curve = atlas_curve(
                atlas,
                candidate.atlas_index,
                target.registration_query.len(),
            );
            let registration = register(
                &target.registration_query,
                &curve,
                RegistrationOptions {
                    closed: true,
                    allow_mirror: options.allow_mirror,
                },
            )
            .ok()?;
            Some((registration.residual, candidate.atlas_index, registration))
        })
        .collect();
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    ranked.truncate(options.rerank);
    // Whole-point shifts leave up to half a point spacing of sliding between the two
    // samplings, which biases the fitted rotation and scale; refine the sub-point offset.
    let mut ranked: Vec<(f64, usize, linksmith_curve::Registration)> = ranked
        .into_par_iter()
        .map(|(residual, index, registration)| {
            let curve = atlas_curve(atlas, index, target.registration_query.len());
            refine_offset(&target.registration_query, &curve, options.allow_mirror)
                .filter(|refined| refined.residual < residual)
                .map_or((residual, index, registration), |refined| {
                    (refined.residual, index, refined)
                })
        })
        .collect();
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    progress(Event::Advance(1));
    let retrieval_s = started.elapsed().as_secs_f64();
    check_cancel()?;

    let candidates: Vec<CandidateView> = ranked
        .iter()
        .take(12)
        .map(|(residual, index, registration)| {
            let inverse = registration.inverse().then(&target.registration_to_working);
            CandidateView {
                atlas_index: *index,
                residual: *residual,
                mirrored: registration.mirrored,
                traced: atlas
                    .curve(*index)
                    .iter()
                    .map(|p| inverse.apply([f64::from(p[0]), f64::from(p[1])]))
                    .collect(),
            }
        })
        .collect();

    // Seeds: each atlas mechanism moved into the working frame.
    let seeds: Vec<Seed> = ranked
        .par_iter()
        .filter_map(|(_, index, registration)| {
            let mechanism = atlas.mechanism(*index);
            let frame = atlas.curve_frame(*index);
            let normalise = Similarity {
                translation: [
                    -frame.centroid[0] / frame.scale,
                    -frame.centroid[1] / frame.scale,
                ],
                scale: 1.0 / frame.scale,
                angle: 0.0,
                mirrored: false,
            };
            let to_working = normalise
                .then(&registration.inverse())
                .then(&target.registration_to_working);
            let positions = to_working.apply_all(mechanism.positions());
            let mechanism = mechanism.with_positions(positions).ok()?;
            let mechanism = if options.seed == 0 {
                mechanism
            } else {
                jittered(&mechanism, options.seed, *index).unwrap_or(mechanism)
            };
            let linkage = Linkage::new(&mechanism);
            let mut x: Vec<f64> = mechanism.positions().iter().flatten().copied().collect();
            if !target.closed {
                let [start, end] = initial_range(&mechanism, &linkage, target)?;
                x.extend([start, end]);
            }
            Some(Seed {
                atlas_index: *index,
                mirrored: registration.mirrored,
                linkage,
                mechanism,
                start: x.clone(),
                state: State::new(x),
            })
        })
        .collect();
    let counts_retrieved = retrieved.len();

    // Stage 1.
    let stage1_started = Instant::now();
    let mut seeds = refine_all(
        seeds,
        target,
        options.stage1_steps,
        options.stage1_iterations,
        options,
        "stage 1",
        progress,
        cancel,
    );
    check_cancel()?;
    seeds.retain(|s| s.state.value.is_finite());
    let stage1_count = seeds.len();
    seeds.sort_by(|a, b| {
        a.state
            .value
            .total_cmp(&b.state.value)
            .then(a.atlas_index.cmp(&b.atlas_index))
    });
    seeds.truncate(options.keep);
    let stage1_s = stage1_started.elapsed().as_secs_f64();

    // Stage 2.
    let stage2_started = Instant::now();
    for seed in &mut seeds {
        seed.state.reset_objective();
    }
    let seeds = refine_all(
        seeds,
        target,
        options.stage2_steps,
        options.stage2_iterations,
        options,
        "stage 2",
        progress,
        cancel,
    );
    check_cancel()?;
    let stage2_count = seeds.len();

    // Final check at 2000 angles in the user's units.
    let mut solutions: Vec<(f64, Solution)> = seeds
        .par_iter()
        .filter_map(|seed| finish(seed, target, options.od_weight))
        .collect();
    let verified = solutions.len();
    solutions.sort_by(|a, b| {
        a.0.total_cmp(&b.0)
            .then(a.1.atlas_index.cmp(&b.1.atlas_index))
    });
    let mut distinct: Vec<Solution> = Vec::new();
    for (_, solution) in solutions {
        if distinct.len() >= options.solutions {
            break;
        }
        if !distinct.iter().any(|kept| near_copy(kept, &solution)) {
            distinct.push(solution);
        }
    }
    if distinct.is_empty() {
        return Err(Error::NoSolution(format!(
            "{counts_retrieved} retrieved, {stage1_count} refined, none assembled over the whole range at {} angles",
            crate::score::CHECK_STEPS
        )));
    }
    let stage2_s = stage2_started.elapsed().as_secs_f64();
    Ok(SynthesisResult {
        solutions: distinct,
        timings: Timings {
            retrieval_s,
            stage1_s,
            stage2_s,
            total_s: started.elapsed().as_secs_f64(),
        },
        candidates,
        counts: StageCounts {
            retrieved: counts_retrieved,
            stage1: stage1_count,
            stage2: stage2_count,
            verified,
        },
    })
}

#[allow(clippy::too_many_arguments)]
fn refine_all(
    seeds: Vec<Seed>,
    target: &Target,
    steps: usize,
    iterations: usize,
    options: &SynthesisOptions,
    name: &'static str,
    progress: &(dyn Fn(Event) + Sync),
    cancel: &AtomicBool,
) -> Vec<Seed> {
    progress(Event::Stage {
        name,
        total: seeds.len(),
    });
    let objective = ObjectiveOptions {
        steps,
        od_weight: options.od_weight,
        chamfer_smoothing: options.chamfer_smoothing,
    };
    seeds
        .into_par_iter()
        .map_init(
            || Scratch::new(target.points.len()),
            |scratch, mut seed| {
                if !cancel.load(Ordering::Relaxed) {
                    let problem =
                        Problem::new(&seed.linkage, &target.dense, target.closed, objective);
                    bfgs::run(
                        &problem,
                        &mut seed.state,
                        iterations,
                        &options.bfgs,
                        scratch,
                    );
                    if seed.state.status == bfgs::Status::Infeasible && seed.state.x != seed.start {
                        // The coarser previous stage ended where this stage's finer crank
                        // sampling finds a lock: start again from the retrieved mechanism.
                        let history = std::mem::take(&mut seed.state.history);
                        seed.state = State::new(seed.start.clone());
                        bfgs::run(
                            &problem,
                            &mut seed.state,
                            iterations,
                            &options.bfgs,
                            scratch,
                        );
                        if seed.state.history.is_empty() {
                            seed.state.history = history;
                        }
                    }
                }
                progress(Event::Advance(1));
                seed
            },
        )
        .collect()
}

/// Atlas curve `index` in f64, at `points` points (resampled only if the atlas stores
/// another count).
fn atlas_curve(atlas: &Atlas, index: usize, points: usize) -> Vec<[f64; 2]> {
    let curve: Vec<[f64; 2]> = atlas
        .curve(index)
        .iter()
        .map(|p| [f64::from(p[0]), f64::from(p[1])])
        .collect();
    if curve.len() == points {
        curve
    } else {
        resample(&curve, points, true)
    }
}

/// The registration of `query` onto `curve` (closed, equidistant) resampled from a
/// sub-point offset `sigma` in `[-0.5, 0.5]` spacings, with `sigma` found by golden-section
/// search on the residual. The registration maps onto the *offset* curve, which lies on the
/// same polyline, so it is a valid placement of the query on the original curve.
fn refine_offset(
    query: &[[f64; 2]],
    curve: &[[f64; 2]],
    allow_mirror: bool,
) -> Option<linksmith_curve::Registration> {
    let n = curve.len();
    let at = |sigma: f64| -> Option<linksmith_curve::Registration> {
        let shifted: Vec<[f64; 2]> = (0..n)
            .map(|j| {
                let position = (j as f64 + sigma).rem_euclid(n as f64);
                let k = position.floor() as usize % n;
                let w = position - position.floor();
                let (a, b) = (curve[k], curve[(k + 1) % n]);
                [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
            })
            .collect();
        register(
            query,
            &shifted,
            RegistrationOptions {
                closed: true,
                allow_mirror,
            },
        )
        .ok()
    };
    let golden = 0.5 * (5f64.sqrt() - 1.0);
    let (mut lo, mut hi) = (-0.5, 0.5);
    let mut c = hi - golden * (hi - lo);
    let mut d = lo + golden * (hi - lo);
    let (mut fc, mut fd) = (at(c)?.residual, at(d)?.residual);
    for _ in 0..14 {
        if fc < fd {
            hi = d;
            d = c;
            fd = fc;
            c = hi - golden * (hi - lo);
            fc = at(c)?.residual;
        } else {
            lo = c;
            c = d;
            fc = fd;
            d = lo + golden * (hi - lo);
            fd = at(d)?.residual;
        }
    }
    at(0.5 * (lo + hi))
}

/// The crank-angle range whose path best matches an open target: the best sub-arc of the
/// full-turn path, mapped from arc length back to crank angle.
fn initial_range(mechanism: &Mechanism, linkage: &Linkage, target: &Target) -> Option<[f64; 2]> {
    const SAMPLES: usize = 360;
    let angles = CrankAngles::from_angles(
        (0..=SAMPLES)
            .map(|k| TAU * k as f64 / SAMPLES as f64)
            .collect(),
    );
    let mut paths = Trajectories::default();
    if !simulate(linkage, mechanism.positions(), &angles, &mut paths).is_full() {
        return None;
    }
    let path = paths.points(mechanism.target());
    let mut cumulative = vec![0.0];
    for w in path.windows(2) {
        let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        cumulative.push(cumulative.last().unwrap() + d);
    }
    let total = *cumulative.last().unwrap();
    if total <= 0.0 {
        return None;
    }
    let closed_path = resample(&path[..SAMPLES], target.points.len(), true);
    let arc = linksmith_curve::best_sub_arc(
        &target.points,
        &closed_path,
        &linksmith_curve::SubArcOptions::default(),
    )
    .ok()?;
    // Angle at an arc-length fraction (wrapping around the loop).
    let angle_at = |fraction: f64| -> f64 {
        let turns = fraction.floor();
        let s = (fraction - turns) * total;
        let k = cumulative.partition_point(|&c| c < s).clamp(1, SAMPLES);
        let (c0, c1) = (cumulative[k - 1], cumulative[k]);
        let w = if c1 > c0 { (s - c0) / (c1 - c0) } else { 0.0 };
        TAU * turns + TAU * ((k - 1) as f64 + w) / SAMPLES as f64
    };
    let (from, to) = if arc.reversed {
        (arc.start_fraction - arc.length_fraction, arc.start_fraction)
    } else {
        (arc.start_fraction, arc.start_fraction + arc.length_fraction)
    };
    let start = angle_at(from);
    let mut end = angle_at(to);
    if end <= start {
        end += TAU;
    }
    (end - start <= TAU).then_some([start, end])
}

fn finish(seed: &Seed, target: &Target, od_weight: f64) -> Option<(f64, Solution)> {
    if !seed.state.value.is_finite() {
        return None;
    }
    let n = seed.mechanism.joint_count();
    let x = &seed.state.x;
    let positions: Vec<[f64; 2]> = (0..n)
        .map(|j| target.to_user.apply([x[2 * j], x[2 * j + 1]]))
        .collect();
    let range = if target.closed {
        [0.0, TAU]
    } else {
        [x[2 * n], x[2 * n + 1]]
    };
    let mechanism = seed
        .mechanism
        .with_positions(positions)
        .ok()?
        .with_crank_angle_range(Some(range))
        .ok()?
        .with_name(Some(format!(
            "{} (atlas #{})",
            target.name, seed.atlas_index
        )));
    let score = score(&mechanism, &target.raw, target.closed)?;
    let cd_normalized = score.cd / target.scale;
    let od_normalized = score.od / (target.scale * target.scale);
    // Rank by a floor-free Chamfer distance (point to polyline) plus the weighted OD, not by
    // the reported CD, whose floor of about half a point spacing would make near-exact
    // solutions tie at random.
    let rank = score.shape / target.scale + od_weight * od_normalized / TAU;
    Some((
        rank,
        Solution {
            mechanism,
            cd: score.cd,
            od: score.od,
            cd_normalized,
            od_normalized,
            atlas_index: seed.atlas_index,
            mirrored: seed.mirrored,
            history: seed.state.history.clone(),
        },
    ))
}

/// The mechanism with every joint moved by a small random offset (2% of the target's RMS
/// radius), if it still turns fully; the generator is seeded by `(seed, atlas index)`.
fn jittered(mechanism: &Mechanism, seed: u64, atlas_index: usize) -> Option<Mechanism> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
        seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ atlas_index as u64,
    );
    let positions = mechanism
        .positions()
        .iter()
        .map(|p| {
            [
                p[0] + 0.02 * (rng.random::<f64>() - 0.5) * 2.0,
                p[1] + 0.02 * (rng.random::<f64>() - 0.5) * 2.0,
            ]
        })
        .collect();
    let moved = mechanism.with_positions(positions).ok()?;
    let angles = CrankAngles::linspace(0.0, TAU, 200);
    let mut paths = Trajectories::default();
    simulate(
        &Linkage::new(&moved),
        moved.positions(),
        &angles,
        &mut paths,
    )
    .is_full()
    .then_some(moved)
}

/// Two solutions are near-copies when they share a topology and score within a few
/// percent of each other (refinement drove them to the same mechanism).
fn near_copy(a: &Solution, b: &Solution) -> bool {
    let same_topology =
        a.mechanism.edges() == b.mechanism.edges() && a.mechanism.ground() == b.mechanism.ground();
    let close = |x: f64, y: f64, tol: f64| (x - y).abs() <= tol * x.abs().max(y.abs());
    same_topology
        && close(a.cd_normalized, b.cd_normalized, 0.02)
        && close(a.od_normalized, b.od_normalized, 0.05)
}
