//! The synthesis objective: Chamfer distance plus a weighted ordered distance between the
//! target and the traced path, with its exact gradient with respect to every joint position
//! (and, for open targets, the two ends of the crank-angle range).
//!
//! Variables: `x = [x_0, y_0, x_1, y_1, ...]` (all joint positions) and, for open targets,
//! `t_start, t_end` appended. Closed targets are traced over a full turn sampled at `steps`
//! angles `2 pi k / steps`; open targets over `linspace(t_start, t_end, steps)`.
//!
//! `value = CD(target, path) + od_weight * OD_raw(target, path sampled at the target's
//! point count)`, where CD uses every path sample and OD_raw (no `2 pi` factor) is the
//! minimum over cyclic shifts and directions (closed) or over the two directions with ends
//! matched (open).

use std::f64::consts::TAU;

use linksmith_curve::OrderedDistancePlan;
use linksmith_kin::{Adjoint, CrankAngles, Linkage, Trajectories, backward, simulate};

/// Objective settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ObjectiveOptions {
    /// Crank angles the path is sampled at (a multiple of the target's point count for
    /// closed targets; adjusted to one for open targets).
    pub steps: usize,
    /// Weight of the ordered distance (the paper's 0.25).
    pub od_weight: f64,
}

impl Default for ObjectiveOptions {
    fn default() -> Self {
        Self {
            steps: 2000,
            od_weight: 0.25,
        }
    }
}

/// One candidate's optimisation problem: a topology, a target in the working frame.
pub struct Problem<'a> {
    linkage: &'a Linkage,
    target: &'a [[f64; 2]],
    closed: bool,
    steps: usize,
    /// Path sample index of each target point's OD partner (before any shift).
    od_indices: Vec<usize>,
    od_weight: f64,
    fixed_angles: Option<CrankAngles>,
}

/// Reusable buffers for [`Problem::evaluate`].
pub struct Scratch {
    paths: Trajectories,
    adjoint: Adjoint,
    position_gradient: Vec<[f64; 2]>,
    positions: Vec<[f64; 2]>,
    path: Vec<[f64; 2]>,
    path_gradient: Vec<[f64; 2]>,
    od_path: Vec<[f64; 2]>,
    od_gradient: Vec<[f64; 2]>,
    nearest: Vec<(f64, usize)>,
    plan: OrderedDistancePlan,
}

impl Scratch {
    /// Buffers for targets of `target_points` points.
    pub fn new(target_points: usize) -> Self {
        Self {
            paths: Trajectories::default(),
            adjoint: Adjoint::default(),
            position_gradient: Vec::new(),
            positions: Vec::new(),
            path: Vec::new(),
            path_gradient: Vec::new(),
            od_path: vec![[0.0; 2]; target_points],
            od_gradient: vec![[0.0; 2]; target_points],
            nearest: Vec::new(),
            plan: OrderedDistancePlan::new(target_points.max(1))
                .expect("a plan for a positive point count"),
        }
    }
}

/// Parts of the objective at a point, for reporting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectiveParts {
    /// Chamfer distance.
    pub chamfer: f64,
    /// Ordered distance without the `2 pi` factor.
    pub ordered_raw: f64,
}

impl<'a> Problem<'a> {
    /// A problem over `linkage` tracing `target` (working frame). `steps` is rounded to a
    /// sample count that places every target point's OD partner on a sample.
    pub fn new(
        linkage: &'a Linkage,
        target: &'a [[f64; 2]],
        closed: bool,
        options: ObjectiveOptions,
    ) -> Self {
        let m = target.len();
        let (steps, od_indices, fixed_angles) = if closed {
            let stride = (options.steps / m).max(1);
            let steps = stride * m;
            let angles = CrankAngles::from_angles(
                (0..steps).map(|k| TAU * k as f64 / steps as f64).collect(),
            );
            (steps, (0..m).map(|i| i * stride).collect(), Some(angles))
        } else {
            let stride = ((options.steps.saturating_sub(1)) / (m - 1).max(1)).max(1);
            let steps = stride * (m - 1) + 1;
            (steps, (0..m).map(|i| i * stride).collect(), None)
        };
        Self {
            linkage,
            target,
            closed,
            steps,
            od_indices,
            od_weight: options.od_weight,
            fixed_angles,
        }
    }

    /// Number of variables.
    pub fn dimension(&self) -> usize {
        2 * self.linkage.joint_count() + if self.closed { 0 } else { 2 }
    }

    /// Crank samples used.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The objective at `x`, writing its gradient into `gradient` when given. `None` when
    /// the mechanism locks within the sampled range or the variables are invalid.
    pub fn evaluate(
        &self,
        x: &[f64],
        gradient: Option<&mut [f64]>,
        scratch: &mut Scratch,
    ) -> Option<f64> {
        self.evaluate_parts(x, gradient, scratch)
            .map(|parts| parts.chamfer + self.od_weight * parts.ordered_raw)
    }

    /// Like [`Self::evaluate`], returning the two terms.
    pub fn evaluate_parts(
        &self,
        x: &[f64],
        gradient: Option<&mut [f64]>,
        scratch: &mut Scratch,
    ) -> Option<ObjectiveParts> {
        let n = self.linkage.joint_count();
        if x.iter().any(|v| !v.is_finite()) {
            return None;
        }
        scratch.positions.clear();
        scratch
            .positions
            .extend((0..n).map(|j| [x[2 * j], x[2 * j + 1]]));
        let open_angles;
        let angles = match &self.fixed_angles {
            Some(angles) => angles,
            None => {
                let (start, end) = (x[2 * n], x[2 * n + 1]);
                let span = end - start;
                if !(span > 1e-3 && span <= TAU) {
                    return None;
                }
                open_angles = CrankAngles::linspace(start, end, self.steps);
                &open_angles
            }
        };
        if !simulate(self.linkage, &scratch.positions, angles, &mut scratch.paths).is_full() {
            return None;
        }
        let target_joint = self.linkage.target();
        let (px, py) = scratch.paths.path(target_joint);
        scratch.path.clear();
        scratch
            .path
            .extend(px.iter().zip(py).map(|(&x, &y)| [x, y]));
        for (slot, &index) in scratch.od_path.iter_mut().zip(&self.od_indices) {
            *slot = scratch.path[index];
        }
        let want_gradient = gradient.is_some();
        scratch.path_gradient.clear();
        scratch.path_gradient.resize(self.steps, [0.0; 2]);
        let chamfer = chamfer_with_gradient(
            self.target,
            &scratch.path,
            want_gradient.then_some(&mut scratch.path_gradient[..]),
            &mut scratch.nearest,
        );
        let ordered_raw = if self.closed {
            let od = scratch
                .plan
                .ordered_distance(self.target, &scratch.od_path)
                .ok()?;
            if want_gradient {
                linksmith_curve::ordered_distance_raw_grad(
                    self.target,
                    &scratch.od_path,
                    od.shift,
                    od.reversed,
                    &mut scratch.od_gradient,
                )
                .ok()?;
            }
            od.raw
        } else {
            open_ordered_distance(
                self.target,
                &scratch.od_path,
                want_gradient.then_some(&mut scratch.od_gradient[..]),
            )
        };
        let Some(gradient) = gradient else {
            return Some(ObjectiveParts {
                chamfer,
                ordered_raw,
            });
        };
        for (g, &index) in scratch.od_gradient.iter().zip(&self.od_indices) {
            scratch.path_gradient[index][0] += self.od_weight * g[0];
            scratch.path_gradient[index][1] += self.od_weight * g[1];
        }
        scratch.adjoint.reset(self.linkage, self.steps);
        {
            let (ax, ay) = scratch.adjoint.joint_mut(target_joint);
            for ((ax, ay), g) in ax.iter_mut().zip(ay.iter_mut()).zip(&scratch.path_gradient) {
                *ax = g[0];
                *ay = g[1];
            }
        }
        scratch.position_gradient.clear();
        scratch.position_gradient.resize(n, [0.0; 2]);
        backward(
            self.linkage,
            &scratch.positions,
            angles,
            &scratch.paths,
            &mut scratch.adjoint,
            &mut scratch.position_gradient,
        );
        for (j, g) in scratch.position_gradient.iter().enumerate() {
            gradient[2 * j] = g[0];
            gradient[2 * j + 1] = g[1];
        }
        if self.fixed_angles.is_none() {
            // dX_tip/dt = r (-sin t, cos t); the tip's adjoint now holds dL/dX_tip(t).
            let [pivot, tip] = self.linkage.crank();
            let (p, q) = (scratch.positions[pivot], scratch.positions[tip]);
            let radius = (q[0] - p[0]).hypot(q[1] - p[1]);
            let (ax, ay) = scratch.adjoint.joint(tip);
            let last = (self.steps - 1).max(1) as f64;
            let (mut d_start, mut d_end) = (0.0, 0.0);
            for (k, &t) in angles.angles().iter().enumerate() {
                let (s, c) = t.sin_cos();
                let d_angle = radius * (c * ay[k] - s * ax[k]);
                let w = k as f64 / last;
                d_start += d_angle * (1.0 - w);
                d_end += d_angle * w;
            }
            gradient[2 * n] = d_start;
            gradient[2 * n + 1] = d_end;
        }
        Some(ObjectiveParts {
            chamfer,
            ordered_raw,
        })
    }
}

/// Chamfer distance `mean_a min_b |a - b| + mean_b min_a |a - b|`, with the gradient with
/// respect to `b` accumulated into `gradient_b`. Brute force over all pairs: for the sizes
/// used here (200 target points, at most a few thousand path samples) one pass over the
/// pair matrix with a vectorised inner loop beats building a spatial index per evaluation.
pub fn chamfer_with_gradient(
    a: &[[f64; 2]],
    b: &[[f64; 2]],
    gradient_b: Option<&mut [[f64; 2]]>,
    nearest_a: &mut Vec<(f64, usize)>,
) -> f64 {
    let (na, nb) = (a.len(), b.len());
    nearest_a.clear();
    nearest_a.resize(nb, (f64::INFINITY, 0));
    let mut sum_a = 0.0;
    let mut best_for_a = vec![0usize; if gradient_b.is_some() { na } else { 0 }];
    for (ia, pa) in a.iter().enumerate() {
        let mut best = f64::INFINITY;
        let mut best_index = 0;
        for (ib, pb) in b.iter().enumerate() {
            let dx = pa[0] - pb[0];
            let dy = pa[1] - pb[1];
            let d2 = dx * dx + dy * dy;
            if d2 < best {
                best = d2;
                best_index = ib;
            }
            let slot = &mut nearest_a[ib];
            if d2 < slot.0 {
                *slot = (d2, ia);
            }
        }
        sum_a += best.sqrt();
        if let Some(entry) = best_for_a.get_mut(ia) {
            *entry = best_index;
        }
    }
    let sum_b: f64 = nearest_a.iter().map(|(d2, _)| d2.sqrt()).sum();
    if let Some(gradient) = gradient_b {
        for (ia, &ib) in best_for_a.iter().enumerate() {
            let (pa, pb) = (a[ia], b[ib]);
            let (dx, dy) = (pb[0] - pa[0], pb[1] - pa[1]);
            let d = dx.hypot(dy);
            if d > 0.0 {
                gradient[ib][0] += dx / d / na as f64;
                gradient[ib][1] += dy / d / na as f64;
            }
        }
        for (ib, &(d2, ia)) in nearest_a.iter().enumerate() {
            let d = d2.sqrt();
            if d > 0.0 {
                let (pa, pb) = (a[ia], b[ib]);
                gradient[ib][0] += (pb[0] - pa[0]) / d / nb as f64;
                gradient[ib][1] += (pb[1] - pa[1]) / d / nb as f64;
            }
        }
    }
    sum_a / na as f64 + sum_b / nb as f64
}

/// Ends-matched ordered distance (raw) of an open target against an equally long path
/// sample, over both directions, with the gradient with respect to the path.
pub fn open_ordered_distance(
    target: &[[f64; 2]],
    path: &[[f64; 2]],
    gradient: Option<&mut [[f64; 2]]>,
) -> f64 {
    let m = target.len();
    let cost = |reversed: bool| -> f64 {
        (0..m)
            .map(|i| {
                let p = path[if reversed { m - 1 - i } else { i }];
                let (dx, dy) = (p[0] - target[i][0], p[1] - target[i][1]);
                dx * dx + dy * dy
            })
            .sum::<f64>()
            / m as f64
    };
    let (forward, backward) = (cost(false), cost(true));
    let reversed = backward < forward;
    if let Some(gradient) = gradient {
        for i in 0..m {
            let j = if reversed { m - 1 - i } else { i };
            gradient[j] = [
                2.0 * (path[j][0] - target[i][0]) / m as f64,
                2.0 * (path[j][1] - target[i][1]) / m as f64,
            ];
        }
    }
    forward.min(backward)
}

#[cfg(test)]
mod tests {
    use super::*;
    use linksmith_kin::random::{RandomOptions, random_mechanism};
    use rand::SeedableRng;

    fn check_gradient(closed: bool, seed: u64) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mechanism = random_mechanism(
            &mut rng,
            RandomOptions {
                joints: 9,
                margin: 0.05,
                ..Default::default()
            },
        );
        let linkage = Linkage::new(&mechanism);
        // A target near the mechanism's own path, so the matched pairs are stable.
        let angles = CrankAngles::linspace(0.0, TAU, 41);
        let mut paths = Trajectories::default();
        simulate(&linkage, mechanism.positions(), &angles, &mut paths);
        let target: Vec<[f64; 2]> = paths.points(mechanism.target())[..40]
            .iter()
            .enumerate()
            .map(|(i, p)| [p[0] + 0.01 * (i as f64).sin(), p[1] + 0.004 * (i as f64 * 0.7).cos()])
            .collect();
        let problem = Problem::new(
            &linkage,
            &target,
            closed,
            ObjectiveOptions {
                steps: 160,
                od_weight: 0.25,
            },
        );
        let mut x: Vec<f64> = mechanism.positions().iter().flatten().copied().collect();
        if !closed {
            x.extend([0.2, 4.0]);
        }
        let mut scratch = Scratch::new(target.len());
        let mut gradient = vec![0.0; problem.dimension()];
        problem
            .evaluate(&x, Some(&mut gradient), &mut scratch)
            .unwrap();
        let scale = gradient.iter().fold(0.0_f64, |m, g| m.max(g.abs()));
        for k in 0..x.len() {
            let h = 1e-7;
            let mut plus = x.clone();
            plus[k] += h;
            let mut minus = x.clone();
            minus[k] -= h;
            let numeric = (problem.evaluate(&plus, None, &mut scratch).unwrap()
                - problem.evaluate(&minus, None, &mut scratch).unwrap())
                / (2.0 * h);
            let error = (numeric - gradient[k]).abs() / scale;
            assert!(
                error < 1e-5,
                "closed {closed} variable {k}: analytic {} numeric {numeric}",
                gradient[k]
            );
        }
    }

    /// CD and OD are piecewise smooth (the nearest neighbours and the best shift switch);
    /// with a small step the finite difference stays on one piece.
    #[test]
    fn gradient_matches_finite_differences_closed() {
        for seed in 0..4 {
            check_gradient(true, seed);
        }
    }

    #[test]
    fn gradient_matches_finite_differences_open() {
        for seed in 0..4 {
            check_gradient(false, seed);
        }
    }

    #[test]
    fn chamfer_matches_the_curve_crate() {
        let a: Vec<[f64; 2]> = (0..37).map(|i| [(i as f64 * 0.3).cos(), (i as f64 * 0.5).sin()]).collect();
        let b: Vec<[f64; 2]> = (0..53).map(|i| [(i as f64 * 0.2).sin(), (i as f64 * 0.1).cos() * 0.7]).collect();
        let mut nearest = Vec::new();
        let ours = chamfer_with_gradient(&a, &b, None, &mut nearest);
        let reference = linksmith_curve::chamfer_distance_brute_force(&a, &b);
        assert!((ours - reference).abs() < 1e-12);
    }
}
