//! Full-motion check between samples: does a mechanism turn through its whole crank range
//! without any dyad reaching a dead centre, how close does it come (the transmission angle),
//! and what box holds every joint over the motion.
//!
//! Sampling alone misses a dead centre that a dyad passes between two samples (the dyad's
//! links become collinear and the joint cannot be placed for a short stretch of crank
//! angle). Here every dyad's transmission cosine `c(t) = cos(angle between its two links)`,
//! with `|c| <= 1` the assembly condition, is bounded between neighbouring samples by
//! second-order Taylor bounds from both ends, using exact first and second derivatives of
//! every joint with respect to the crank angle (from the velocity and acceleration
//! constraints of each dyad, a 2x2 linear system per joint). Where the bound cannot rule out
//! a crossing (or could lower the reported worst angle), the interval is bisected and the
//! mechanism simulated at the midpoint, down to a width of [`MIN_INTERVAL`] radians.
//!
//! The bound on `|c''|` inside an interval is estimated from its values at the two ends
//! (twice the larger, plus their difference): exact for the smooth, slowly varying
//! second derivatives that a mechanism has away from a dead centre, and refined (so the
//! estimate tightens) wherever a dead centre is near.

use crate::linkage::Linkage;
use crate::solver::{CrankAngles, Trajectories, simulate};

/// Intervals narrower than this (radians) are not split further: a dyad that cannot be
/// certified at that width is taken as passing a dead centre.
pub const MIN_INTERVAL: f64 = 1e-9;

/// Refinement stops lowering the reported worst transmission cosine once the bound is within
/// this of the sampled worst (about 0.01 degrees at 15 degrees).
const REPORT_TOLERANCE: f64 = 5e-5;

/// Result of [`check_motion`].
#[derive(Debug, Clone, PartialEq)]
pub struct MotionCheck {
    /// Every dyad assembles over the whole range: at every sample and, certified by the
    /// bounds, between them.
    pub turns: bool,
    /// Smallest transmission angle over the motion and over every dyad, in degrees, folded to
    /// 0..90 (0 = the two links that place a joint are collinear, a dead centre). A lower
    /// bound, within about 0.01 degrees of the true minimum. 90 for a mechanism without
    /// dyads; 0 when it does not turn.
    pub min_transmission_deg: f64,
    /// The joint placed by the dyad with the smallest transmission angle.
    pub worst_joint: Option<usize>,
    /// `[min, max]` corners of the box holding every joint over the motion (an upper bound:
    /// sampled extremes plus the second-order room between samples).
    pub bounds: [[f64; 2]; 2],
    /// Crank angles simulated in all (the initial samples plus refinement).
    pub samples: usize,
}

impl MotionCheck {
    /// Diagonal of [`Self::bounds`].
    pub fn extent(&self) -> f64 {
        let [lo, hi] = self.bounds;
        (hi[0] - lo[0]).hypot(hi[1] - lo[1])
    }
}

/// Positions, velocities and accelerations (with respect to the crank angle) of every joint,
/// and each dyad's transmission cosine with its two derivatives, at a growing set of crank
/// angles, in one flat buffer (no allocation per sample: the atlas checks millions).
struct Samples {
    joints: usize,
    dyads: usize,
    angles: Vec<f64>,
    /// Per sample: `[x, y, vx, vy, ax, ay]` per joint, then `[c, c', c'']` per dyad.
    values: Vec<f64>,
}

impl Samples {
    fn new(linkage: &Linkage) -> Self {
        Self {
            joints: linkage.joint_count,
            dyads: linkage.steps.len(),
            angles: Vec::new(),
            values: Vec::new(),
        }
    }

    fn stride(&self) -> usize {
        6 * self.joints + 3 * self.dyads
    }

    fn joint(&self, sample: usize, joint: usize) -> &[f64] {
        let base = sample * self.stride() + 6 * joint;
        &self.values[base..base + 6]
    }

    fn dyad(&self, sample: usize, dyad: usize) -> [f64; 3] {
        let base = sample * self.stride() + 6 * self.joints + 3 * dyad;
        [
            self.values[base],
            self.values[base + 1],
            self.values[base + 2],
        ]
    }

    /// Simulates at `angles` and appends them; false if the mechanism does not assemble at
    /// one of them.
    fn push(
        &mut self,
        linkage: &Linkage,
        positions: &[[f64; 2]],
        lengths: &[(f64, f64)],
        angles: &CrankAngles,
        paths: &mut Trajectories,
    ) -> bool {
        if !simulate(linkage, positions, angles, paths).is_full() {
            return false;
        }
        let (n, stride) = (self.joints, self.stride());
        let pivot = positions[linkage.pivot];
        for (t, &angle) in angles.angles().iter().enumerate() {
            let base = self.values.len();
            self.values.resize(base + stride, 0.0);
            self.angles.push(angle);
            let row = &mut self.values[base..];
            for j in 0..n {
                let [x, y] = paths.point(j, t);
                row[6 * j] = x;
                row[6 * j + 1] = y;
            }
            // Crank tip: X = p + r (cos t, sin t), X' = perp(X - p), X'' = -(X - p).
            let tip = 6 * linkage.tip;
            let (rx, ry) = (row[tip] - pivot[0], row[tip + 1] - pivot[1]);
            row[tip + 2..tip + 6].copy_from_slice(&[-ry, rx, -rx, -ry]);
            for (d, (step, &(la, lb))) in linkage.steps.iter().zip(lengths).enumerate() {
                let [k, i, j] = step.joints;
                let pi: [f64; 6] = row[6 * i..6 * i + 6].try_into().expect("six values");
                let pj: [f64; 6] = row[6 * j..6 * j + 6].try_into().expect("six values");
                let (xk, yk) = (row[6 * k], row[6 * k + 1]);
                // (X_k - X_i) . (V_k - V_i) = 0 and the same for j, differentiated once
                // more for the accelerations: one 2x2 system, two right-hand sides.
                let e1 = [xk - pi[0], yk - pi[1]];
                let e2 = [xk - pj[0], yk - pj[1]];
                let det = e1[0] * e2[1] - e1[1] * e2[0];
                let solve = |r1: f64, r2: f64| {
                    [
                        (r1 * e2[1] - r2 * e1[1]) / det,
                        (e1[0] * r2 - e2[0] * r1) / det,
                    ]
                };
                let v = solve(e1[0] * pi[2] + e1[1] * pi[3], e2[0] * pj[2] + e2[1] * pj[3]);
                let dvi = [v[0] - pi[2], v[1] - pi[3]];
                let dvj = [v[0] - pj[2], v[1] - pj[3]];
                let acc = solve(
                    e1[0] * pi[4] + e1[1] * pi[5] - (dvi[0] * dvi[0] + dvi[1] * dvi[1]),
                    e2[0] * pj[4] + e2[1] * pj[5] - (dvj[0] * dvj[0] + dvj[1] * dvj[1]),
                );
                row[6 * k + 2..6 * k + 6].copy_from_slice(&[v[0], v[1], acc[0], acc[1]]);
                // c = (a^2 + b^2 - |D|^2) / (2ab) with D = X_j - X_i.
                let dx = [pj[0] - pi[0], pj[1] - pi[1]];
                let dv = [pj[2] - pi[2], pj[3] - pi[3]];
                let da = [pj[4] - pi[4], pj[5] - pi[5]];
                let ab = la * lb;
                let c = (la * la + lb * lb - (dx[0] * dx[0] + dx[1] * dx[1])) / (2.0 * ab);
                let c1 = -(dx[0] * dv[0] + dx[1] * dv[1]) / ab;
                let c2 = -(dv[0] * dv[0] + dv[1] * dv[1] + dx[0] * da[0] + dx[1] * da[1]) / ab;
                let at = 6 * n + 3 * d;
                for (slot, value) in row[at..at + 3].iter_mut().zip([c, c1, c2]) {
                    // A singular dyad (coinciding joints) cannot be certified.
                    *slot = if value.is_finite() {
                        value
                    } else {
                        f64::INFINITY
                    };
                }
            }
        }
        true
    }
}

/// Checks the motion of `linkage` at `positions` over `range` (absolute crank angles,
/// `start < end`), starting from `samples` evenly spaced angles (both ends included).
pub fn check_motion(
    linkage: &Linkage,
    positions: &[[f64; 2]],
    range: [f64; 2],
    samples: usize,
) -> MotionCheck {
    check(linkage, positions, range, samples, REPORT_TOLERANCE)
}

/// Whether the mechanism turns through `range` with no dead centre between the angles of
/// `paths` (a full simulation at `linspace(range[0], range[1], paths.steps())`): what the
/// atlas generator asks of millions of mechanisms, so a cheap screen comes first. Each
/// dyad's transmission cosine is computed at the samples and bounded between them by the
/// chord bound with the curvature taken from the neighbouring second differences (twice the
/// larger). Conservative: a mechanism that the bound cannot clear is refused, even if
/// [`check_motion`] could certify it by refining (such a mechanism comes within a hair of a
/// dead centre, a poor start for synthesis anyway, and refining costs more than the whole
/// generator spends per mechanism).
pub fn turns_fully(
    linkage: &Linkage,
    positions: &[[f64; 2]],
    range: [f64; 2],
    paths: &Trajectories,
) -> bool {
    let steps = paths.steps();
    if steps < 4 {
        return check(linkage, positions, range, steps, f64::INFINITY).turns;
    }
    let mut cosine = vec![0.0; steps];
    let mut clear = true;
    'dyads: for (step, (la, lb)) in linkage.steps.iter().zip(dyad_lengths(linkage, positions)) {
        let [_, i, j] = step.joints;
        let (xi, yi) = paths.path(i);
        let (xj, yj) = paths.path(j);
        let (sum, inv) = (la * la + lb * lb, 0.5 / (la * lb));
        for t in 0..steps {
            let (dx, dy) = (xj[t] - xi[t], yj[t] - yi[t]);
            cosine[t] = (sum - dx * dx - dy * dy) * inv;
        }
        // Whole-dyad bound first (two vectorisable passes): the largest |c| plus the
        // largest sag clears nearly every dyad without the per-interval loop.
        let largest = cosine.iter().fold(0.0f64, |m, c| m.max(c.abs()));
        let sag = cosine
            .windows(3)
            .fold(0.0f64, |m, w| m.max((w[2] - 2.0 * w[1] + w[0]).abs()));
        if largest + 0.25 * sag < 1.0 {
            continue;
        }
        let second = |t: usize| {
            let t = t.clamp(1, steps - 2);
            (cosine[t + 1] - 2.0 * cosine[t] + cosine[t - 1]).abs()
        };
        for t in 0..steps - 1 {
            let curvature = second(t).max(second(t + 1)).max(second(t + 2));
            let bound = cosine[t].abs().max(cosine[t + 1].abs()) + 0.25 * curvature;
            if bound.is_nan() || bound >= 1.0 {
                clear = false;
                break 'dyads;
            }
        }
    }
    clear
}

fn check(
    linkage: &Linkage,
    positions: &[[f64; 2]],
    range: [f64; 2],
    samples: usize,
    report_tolerance: f64,
) -> MotionCheck {
    let samples = samples.max(2);
    let failed = |count: usize| MotionCheck {
        turns: false,
        min_transmission_deg: 0.0,
        worst_joint: None,
        bounds: [[f64::NAN; 2]; 2],
        samples: count,
    };
    let lengths = dyad_lengths(linkage, positions);
    let mut paths = Trajectories::default();
    let mut store = Samples::new(linkage);
    let angles = CrankAngles::linspace(range[0], range[1], samples);
    if !store.push(linkage, positions, &lengths, &angles, &mut paths) {
        return failed(samples);
    }
    let dyads = store.dyads;
    // Worst sampled |c| per dyad, for the reported figure.
    let mut sampled_worst = vec![0.0f64; dyads];
    for t in 0..samples {
        for (d, worst) in sampled_worst.iter_mut().enumerate() {
            *worst = worst.max(store.dyad(t, d)[0].abs());
        }
    }
    let mut bound_worst = vec![0.0f64; dyads];
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    let mut turns = true;
    // Intervals still to bound, as pairs of sample indices.
    let mut pending: Vec<(usize, usize)> = (1..samples).map(|t| (t - 1, t)).collect();
    let mut interval_worst = vec![0.0; dyads];
    while !pending.is_empty() {
        let global_worst = sampled_worst.iter().copied().fold(0.0, f64::max);
        let mut split = Vec::new();
        for (a, b) in pending.drain(..) {
            let h = store.angles[b] - store.angles[a];
            let mut refine = false;
            for (d, slot) in interval_worst.iter_mut().enumerate() {
                let limit = (global_worst.max(sampled_worst[d]) + report_tolerance).min(1.0);
                let bound = cosine_bound(store.dyad(a, d), store.dyad(b, d), h, limit);
                if bound >= limit {
                    refine = true;
                }
                *slot = bound;
            }
            if refine && h > MIN_INTERVAL {
                split.push((a, b));
                continue;
            }
            for (d, &bound) in interval_worst.iter().enumerate() {
                if bound >= 1.0 {
                    turns = false;
                }
                bound_worst[d] = bound_worst[d].max(bound.min(1.0));
            }
            for joint in 0..store.joints {
                let (ja, jb) = (store.joint(a, joint), store.joint(b, joint));
                for axis in 0..2 {
                    let (low, high) = coordinate_bounds(
                        [ja[axis], ja[2 + axis], ja[4 + axis]],
                        [jb[axis], jb[2 + axis], jb[4 + axis]],
                        h,
                    );
                    lo[axis] = lo[axis].min(low);
                    hi[axis] = hi[axis].max(high);
                }
            }
        }
        if split.is_empty() {
            break;
        }
        let midpoints = CrankAngles::from_angles(
            split
                .iter()
                .map(|&(a, b)| 0.5 * (store.angles[a] + store.angles[b]))
                .collect(),
        );
        let first = store.angles.len();
        if !store.push(linkage, positions, &lengths, &midpoints, &mut paths) {
            // A dyad cannot be placed at a midpoint: the mechanism passes a dead centre there.
            return failed(first + midpoints.len());
        }
        for (offset, (a, b)) in split.into_iter().enumerate() {
            let m = first + offset;
            for (d, worst) in sampled_worst.iter_mut().enumerate() {
                *worst = worst.max(store.dyad(m, d)[0].abs());
            }
            pending.push((a, m));
            pending.push((m, b));
        }
    }
    let (worst_dyad, worst_cos) =
        bound_worst
            .iter()
            .copied()
            .enumerate()
            .fold((None, 0.0f64), |(best, value), (d, c)| {
                if c > value {
                    (Some(d), c)
                } else {
                    (best, value)
                }
            });
    MotionCheck {
        turns,
        min_transmission_deg: if turns {
            worst_cos.min(1.0).acos().to_degrees()
        } else {
            0.0
        },
        worst_joint: worst_dyad.map(|d| linkage.steps[d].joints[0]),
        bounds: [lo, hi],
        samples: store.angles.len(),
    }
}

/// `(|ik|, |jk|)` of every dyad at the reference positions.
fn dyad_lengths(linkage: &Linkage, positions: &[[f64; 2]]) -> Vec<(f64, f64)> {
    linkage
        .steps
        .iter()
        .map(|step| {
            let [k, i, j] = step.joints;
            let (pk, pi, pj) = (positions[k], positions[i], positions[j]);
            (
                (pk[0] - pi[0]).hypot(pk[1] - pi[1]),
                (pk[0] - pj[0]).hypot(pk[1] - pj[1]),
            )
        })
        .collect()
}

/// Upper bound of `|c|` over an interval of width `h` from `[c, c', c'']` at both ends. The
/// chord bound (`|c''| <= M` keeps `c` within `M h^2 / 8` of the chord) is tried first; only
/// when it does not clear `limit` are the first derivatives used (Taylor bounds from both
/// ends, which are tighter where the curvature estimate is large).
fn cosine_bound(a: [f64; 3], b: [f64; 3], h: f64, limit: f64) -> f64 {
    let m = 2.0 * a[2].abs().max(b[2].abs()) + (b[2] - a[2]).abs();
    let chord = a[0].abs().max(b[0].abs()) + m * h * h / 8.0;
    if chord < limit {
        return chord;
    }
    const GRID: usize = 32;
    let mut upper = f64::NEG_INFINITY;
    let mut lower = f64::INFINITY;
    for g in 0..=GRID {
        let s = h * g as f64 / GRID as f64;
        let u = h - s;
        let up = (a[0] + a[1] * s + 0.5 * m * s * s).min(b[0] - b[1] * u + 0.5 * m * u * u);
        let down = (a[0] + a[1] * s - 0.5 * m * s * s).max(b[0] - b[1] * u - 0.5 * m * u * u);
        upper = upper.max(up);
        lower = lower.min(down);
    }
    // Between grid points each bound moves by at most its slope times half a grid step.
    let slack = (a[1].abs().max(b[1].abs()) + m * h) * h / (2 * GRID) as f64;
    (upper + slack).max(-(lower - slack))
}

/// Lower and upper bounds of one coordinate over an interval from `[x, x', x'']` at both
/// ends: the chord's extremes plus the largest sag of a curve with `|x''| <= A`, `A h^2 / 8`.
fn coordinate_bounds(a: [f64; 3], b: [f64; 3], h: f64) -> (f64, f64) {
    let accel = 2.0 * a[2].abs().max(b[2].abs()) + (b[2] - a[2]).abs();
    let sag = accel * h * h / 8.0;
    (a[0].min(b[0]) - sag, a[0].max(b[0]) + sag)
}

#[cfg(test)]
mod tests {
    use super::*;
    use linksmith_mech::Mechanism;
    use std::f64::consts::TAU;

    fn four_bar(positions: [[f64; 2]; 4]) -> Mechanism {
        Mechanism::from_json_str(
            &serde_json::json!({
                "positions": positions, "ground": [true, false, true, false],
                "edges": [[0, 1], [1, 3], [2, 3]], "crank": [0, 1], "target": 3
            })
            .to_string(),
            "test",
        )
        .unwrap()
    }

    /// Dense brute force: smallest folded transmission angle over `n` angles, or `None` if
    /// some angle does not assemble.
    fn dense_worst(m: &Mechanism, range: [f64; 2], n: usize) -> Option<f64> {
        let linkage = Linkage::new(m);
        let angles = CrankAngles::linspace(range[0], range[1], n);
        let mut paths = Trajectories::default();
        if !simulate(&linkage, m.positions(), &angles, &mut paths).is_full() {
            return None;
        }
        let mut worst: f64 = 90.0;
        for t in 0..n {
            let (k, i, j) = (3, 1, 2);
            let (pk, pi, pj) = (paths.point(k, t), paths.point(i, t), paths.point(j, t));
            let a = [pi[0] - pk[0], pi[1] - pk[1]];
            let b = [pj[0] - pk[0], pj[1] - pk[1]];
            let c = (a[0] * b[0] + a[1] * b[1]) / (a[0].hypot(a[1]) * b[0].hypot(b[1]));
            worst = worst.min(c.abs().min(1.0).acos().to_degrees());
        }
        Some(worst)
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let m = four_bar([[0.0, 0.0], [0.3, 0.9], [3.0, 0.2], [2.5, 2.4]]);
        let linkage = Linkage::new(&m);
        let (t, h) = (0.7, 1e-5);
        let mut s = Samples::new(&linkage);
        let lengths = dyad_lengths(&linkage, m.positions());
        assert!(s.push(
            &linkage,
            m.positions(),
            &lengths,
            &CrankAngles::from_angles(vec![t - h, t, t + h]),
            &mut Trajectories::default(),
        ));
        for joint in 0..4 {
            for axis in 0..2 {
                let at = |k: usize, q: usize| s.joint(k, joint)[q];
                let fd_v = (at(2, axis) - at(0, axis)) / (2.0 * h);
                let fd_a = (at(2, axis) - 2.0 * at(1, axis) + at(0, axis)) / (h * h);
                assert!((fd_v - at(1, 2 + axis)).abs() < 1e-6, "velocity");
                assert!((fd_a - at(1, 4 + axis)).abs() < 1e-3, "acceleration");
            }
        }
        let c = |k: usize| s.dyad(k, 0);
        let fd_c1 = (c(2)[0] - c(0)[0]) / (2.0 * h);
        let fd_c2 = (c(2)[0] - 2.0 * c(1)[0] + c(0)[0]) / (h * h);
        assert!((fd_c1 - c(1)[1]).abs() < 1e-6);
        assert!((fd_c2 - c(1)[2]).abs() < 1e-3);
    }

    #[test]
    fn well_conditioned_four_bar_turns_and_matches_dense_sampling() {
        let m = four_bar([[0.0, 0.0], [0.3, 0.9], [3.0, 0.2], [2.5, 2.4]]);
        let check = check_motion(&Linkage::new(&m), m.positions(), [0.0, TAU], 200);
        assert!(check.turns);
        let mut paths = Trajectories::default();
        let angles = CrankAngles::linspace(0.0, TAU, 200);
        simulate(&Linkage::new(&m), m.positions(), &angles, &mut paths);
        assert!(turns_fully(
            &Linkage::new(&m),
            m.positions(),
            [0.0, TAU],
            &paths
        ));
        let dense = dense_worst(&m, [0.0, TAU], 200_000).unwrap();
        assert!(check.min_transmission_deg <= dense + 1e-9);
        assert!(
            check.min_transmission_deg > dense - 0.05,
            "{check:?} vs {dense}"
        );
        // The box holds every sampled joint.
        let linkage = Linkage::new(&m);
        let angles = CrankAngles::linspace(0.0, TAU, 5000);
        let mut paths = Trajectories::default();
        simulate(&linkage, m.positions(), &angles, &mut paths);
        for j in 0..4 {
            for t in 0..5000 {
                let p = paths.point(j, t);
                for (axis, v) in p.iter().enumerate() {
                    assert!(*v >= check.bounds[0][axis] - 1e-12);
                    assert!(*v <= check.bounds[1][axis] + 1e-12);
                }
            }
        }
    }

    /// A four-bar whose coupler-rocker dyad just reaches beyond its reach for a sliver of
    /// the turn, narrower than the sample spacing: every one of the samples assembles, the
    /// certification still finds the dead centre.
    #[test]
    fn dead_centre_between_samples_is_caught() {
        // Crank radius 1 at the origin, rocker pivot at (3, 0): the crank tip's distance to
        // the rocker pivot peaks at 4 (crank angle pi). The dyad's reach a + b is set just
        // below 4, so it fails in a small window around pi.
        let reach: f64 = 4.0 - 1e-8;
        let (a, b) = (reach * 0.6, reach * 0.4);
        // Place joint 3 at the stored configuration (crank at angle 0, tip (1, 0)).
        let d = 2.0; // |tip - rocker pivot| at angle 0
        let x = (a * a - b * b + d * d) / (2.0 * d);
        let y = (a * a - x * x).sqrt();
        let m = four_bar([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [1.0 + x, y]]);
        let linkage = Linkage::new(&m);
        // 2000 samples of [0, 2 pi) that avoid the window around pi.
        let samples = 2000;
        let range = [0.01, 0.01 + TAU];
        let angles = CrankAngles::linspace(range[0], range[1], samples);
        let mut paths = Trajectories::default();
        assert!(
            simulate(&linkage, m.positions(), &angles, &mut paths).is_full(),
            "the samples alone must miss the dead centre"
        );
        let check = check_motion(&linkage, m.positions(), range, samples);
        assert!(!check.turns, "{check:?}");
        assert!(!turns_fully(&linkage, m.positions(), range, &paths));
        assert_eq!(check.min_transmission_deg, 0.0);
    }

    #[test]
    fn open_range_that_stops_short_of_the_dead_centre_turns() {
        let reach: f64 = 4.0 - 1e-8;
        let (a, b) = (reach * 0.6, reach * 0.4);
        let d = 2.0;
        let x = (a * a - b * b + d * d) / (2.0 * d);
        let y = (a * a - x * x).sqrt();
        let m = four_bar([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [1.0 + x, y]]);
        let check = check_motion(&Linkage::new(&m), m.positions(), [-1.0, 1.0], 100);
        assert!(check.turns);
        let dense = dense_worst(&m, [-1.0, 1.0], 100_000).unwrap();
        assert!(check.min_transmission_deg <= dense + 1e-9);
        assert!(check.min_transmission_deg > dense - 0.05);
    }
}
