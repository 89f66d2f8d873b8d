//! The synthesis objective: Chamfer distance plus a weighted ordered distance between the
//! target and the traced path, with its exact gradient with respect to every joint position
//! (and, for open targets, the two ends of the crank-angle range).
//!
//! Variables: `x = [x_0, y_0, x_1, y_1, ...]` (all joint positions), then for open targets
//! `t_start, t_end`. Closed targets are traced over a full turn sampled at the `steps - 1`
//! distinct angles of `linspace(0, 2 pi, steps)`; open targets over
//! `linspace(t_start, t_end, steps)`.
//!
//! The path samples are first resampled at equal arc-length spacing (differentiably), as
//! the final check does, so the objective measures shape and not how fast the crank drives
//! the joint along it. Then `value = CD + od_weight * OD_raw`:
//! - OD_raw (no `2 pi` factor) between the target and the path, both resampled to
//!   [`ObjectiveOptions::oversampling`] (by default [`OD_OVERSAMPLING`]) times the target's
//!   point count: the minimum over cyclic shifts and
//!   directions (closed) or over the two directions with ends matched (open). Whole-point
//!   shifts leave up to half a spacing of sliding between two samplings of one curve; the
//!   oversampling makes that floor negligible.
//! - CD between every `oversampling`-th point of each curve and the other curve's dense
//!   polyline, rather than its nearest sample: two samplings of the same curve then score
//!   (nearly) zero, instead of a floor of about a quarter of the spacing.

use std::f64::consts::TAU;

use linksmith_curve::OrderedDistancePlan;
use linksmith_kin::{Adjoint, CrankAngles, Linkage, Trajectories, backward, simulate};

use crate::penalty::Penalties;

/// Points of the ordered-distance comparison per target point, by default.
pub const OD_OVERSAMPLING: usize = 5;

/// [`OD_OVERSAMPLING`], for serde defaults.
pub(crate) fn default_oversampling() -> usize {
    OD_OVERSAMPLING
}

/// Objective settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ObjectiveOptions {
    /// Crank angles the path is sampled at (a multiple of the target's point count for
    /// closed targets; adjusted to one for open targets).
    pub steps: usize,
    /// Weight of the ordered distance (the paper's 0.25).
    pub od_weight: f64,
    /// Chamfer distances `d` enter as `sqrt(d^2 + e^2) - e` with this `e` (working frame,
    /// where the target has unit RMS radius): smooth at zero, so BFGS keeps converging fast
    /// when the path nearly lies on the target. 0 gives the plain Chamfer distance.
    pub chamfer_smoothing: f64,
    /// Points of the dense curves compared per target point: the dense target passed to
    /// [`Problem::new`] has this density, the path is resampled to as many points, and the
    /// Chamfer term takes every `oversampling`-th point of each against the other's dense
    /// polyline. Fewer is cheaper per evaluation (the nearest-segment search, the resampler
    /// and the ordered distance scale with it) and leaves a floor `oversampling^2` times
    /// below the sampled polyline's chord error instead of 25 times.
    #[serde(default = "default_oversampling")]
    pub oversampling: usize,
}

impl Default for ObjectiveOptions {
    fn default() -> Self {
        Self {
            steps: 2000,
            od_weight: 0.25,
            chamfer_smoothing: 0.0,
            oversampling: OD_OVERSAMPLING,
        }
    }
}

/// One candidate's optimisation problem: a topology, a target in the working frame.
pub struct Problem<'a> {
    linkage: &'a Linkage,
    dense_target: &'a [[f64; 2]],
    closed: bool,
    steps: usize,
    od_weight: f64,
    chamfer_smoothing: f64,
    oversampling: usize,
    fixed_angles: Option<CrankAngles>,
    penalties: Penalties,
    edges: &'a [[usize; 2]],
    /// The dense target's boxes for the Chamfer term, built once.
    target_boxes: SegmentBoxes,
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
    scaled_od_gradient: Vec<[f64; 2]>,
    plan: OrderedDistancePlan,
    resampler: ArcResampler,
    path_boxes: SegmentBoxes,
}

impl Scratch {
    /// Buffers for dense targets of `dense_points` points.
    pub fn new(dense_points: usize) -> Self {
        Self {
            paths: Trajectories::default(),
            adjoint: Adjoint::default(),
            position_gradient: Vec::new(),
            positions: Vec::new(),
            path: Vec::new(),
            path_gradient: Vec::new(),
            od_path: Vec::new(),
            od_gradient: Vec::new(),
            scaled_od_gradient: Vec::new(),
            plan: OrderedDistancePlan::new(dense_points.max(1))
                .expect("a plan for a positive point count"),
            resampler: ArcResampler::default(),
            path_boxes: SegmentBoxes::default(),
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
    /// Buildability penalties ([`Penalties`]), 0 inside every limit.
    pub penalty: f64,
}

impl<'a> Problem<'a> {
    /// A problem over `linkage` tracing `dense_target` (working frame: the target at
    /// `k = options.oversampling` times its point density, `k M` points when closed,
    /// `k (M - 1) + 1` when open), sampling the crank at `options.steps`
    /// angles (at least 8).
    pub fn new(
        linkage: &'a Linkage,
        dense_target: &'a [[f64; 2]],
        closed: bool,
        options: ObjectiveOptions,
    ) -> Self {
        let steps = options.steps.max(8);
        // Closed: the distinct angles of `linspace(0, 2 pi, steps)`, exactly those the final
        // check (and the independent checker) simulates, so a mechanism refined at 2000 steps
        // cannot lock between them.
        let fixed_angles = closed.then(|| {
            CrankAngles::from_angles(
                (0..steps - 1)
                    .map(|k| TAU * k as f64 / (steps - 1) as f64)
                    .collect(),
            )
        });
        let steps = if closed { steps - 1 } else { steps };
        Self {
            linkage,
            dense_target,
            closed,
            steps,
            od_weight: options.od_weight,
            chamfer_smoothing: options.chamfer_smoothing,
            oversampling: options.oversampling.max(1),
            fixed_angles,
            penalties: Penalties::default(),
            edges: &[],
            target_boxes: SegmentBoxes::new(dense_target, closed),
        }
    }

    /// The same problem with buildability penalties (`edges`: the mechanism's links, for the
    /// shortest-link term).
    pub fn with_penalties(mut self, penalties: Penalties, edges: &'a [[usize; 2]]) -> Self {
        self.penalties = penalties;
        self.edges = edges;
        self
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
            .map(|parts| parts.chamfer + self.od_weight * parts.ordered_raw + parts.penalty)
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
                open_angles = CrankAngles::linspace_by_rotation(start, end, self.steps);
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
        let dense = self.dense_target.len();
        scratch.od_path.clear();
        scratch.od_path.resize(dense, [0.0; 2]);
        if !scratch
            .resampler
            .forward(&scratch.path, self.closed, &mut scratch.od_path)
        {
            return None;
        }
        let want_gradient = gradient.is_some();
        scratch.od_gradient.clear();
        scratch.od_gradient.resize(dense, [0.0; 2]);
        scratch.path_boxes.rebuild(&scratch.od_path, self.closed);
        let chamfer = chamfer_with_boxes(
            (self.dense_target, &self.target_boxes),
            (&scratch.od_path, &scratch.path_boxes),
            self.oversampling,
            self.chamfer_smoothing,
            want_gradient.then_some(&mut scratch.od_gradient[..]),
        );
        scratch.scaled_od_gradient.clear();
        scratch.scaled_od_gradient.resize(dense, [0.0; 2]);

        let ordered_raw = if self.closed {
            let od = scratch
                .plan
                .ordered_distance(self.dense_target, &scratch.od_path)
                .ok()?;
            if want_gradient {
                linksmith_curve::ordered_distance_raw_grad(
                    self.dense_target,
                    &scratch.od_path,
                    od.shift,
                    od.reversed,
                    &mut scratch.scaled_od_gradient,
                )
                .ok()?;
            }
            od.raw
        } else {
            open_ordered_distance(
                self.dense_target,
                &scratch.od_path,
                want_gradient.then_some(&mut scratch.scaled_od_gradient[..]),
            )
        };
        let Some(gradient) = gradient else {
            let penalty = self.penalties.evaluate(
                self.linkage,
                &scratch.positions,
                self.edges,
                &scratch.paths,
                None,
            );
            return Some(ObjectiveParts {
                chamfer,
                ordered_raw,
                penalty,
            });
        };
        for (total, g) in scratch
            .od_gradient
            .iter_mut()
            .zip(&scratch.scaled_od_gradient)
        {
            total[0] += self.od_weight * g[0];
            total[1] += self.od_weight * g[1];
        }
        scratch.path_gradient.clear();
        scratch.path_gradient.resize(self.steps, [0.0; 2]);
        scratch.resampler.backward(
            &scratch.path,
            &scratch.od_gradient,
            &mut scratch.path_gradient,
        );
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
        let penalty = self.penalties.evaluate(
            self.linkage,
            &scratch.positions,
            self.edges,
            &scratch.paths,
            Some((&mut scratch.adjoint, &mut scratch.position_gradient)),
        );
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
        if !self.closed {
            // dX_tip/dt = r (-sin t, cos t); the tip's adjoint now holds dL/dX_tip(t).
            let [pivot, tip] = self.linkage.crank();
            let (p, q) = (scratch.positions[pivot], scratch.positions[tip]);
            let radius = (q[0] - p[0]).hypot(q[1] - p[1]);
            let (ax, ay) = scratch.adjoint.joint(tip);
            let last = (self.steps - 1).max(1) as f64;
            let (mut d_start, mut d_end) = (0.0, 0.0);
            // The solver's own cosines and sines, so the derivative is of what it simulated.
            let (cos, sin) = angles.cos_sin();
            for (k, (&c, &s)) in cos.iter().zip(sin).enumerate() {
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
            penalty,
        })
    }
}

/// Equal-arc-length resampling of a polyline with its reverse-mode derivative.
///
/// Closed: the loop `p_0 .. p_{T-1}, p_0` is sampled at arc positions `j L / M`; open: the
/// polyline at `j L / (M - 1)`, both ends included. Output point `j` lies on segment `k` at
/// fraction `w = (u_j - s_k) / l_k` (`s_k` the arc length before the segment, `l_k` its
/// length), so it depends on the segment's ends directly and on every segment length through
/// `u_j` and `s_k`; `backward` pushes adjoints along both routes in `O(T + M)`.
#[derive(Debug, Default, Clone)]
pub struct ArcResampler {
    lengths: Vec<f64>,
    cumulative: Vec<f64>,
    picks: Vec<(usize, f64, f64)>,
    length_adjoint: Vec<f64>,
    start_adjoint: Vec<f64>,
}

impl ArcResampler {
    /// Resamples `path` into `out` (its length is the point count). False when the path
    /// has no length.
    pub fn forward(&mut self, path: &[[f64; 2]], closed: bool, out: &mut [[f64; 2]]) -> bool {
        let t = path.len();
        let segments = if closed { t } else { t.saturating_sub(1) };
        if segments == 0 || out.is_empty() {
            return false;
        }
        self.lengths.clear();
        self.cumulative.clear();
        self.cumulative.push(0.0);
        for k in 0..segments {
            let (a, b) = (path[k], path[next_index(k, t)]);
            // Not `hypot`: its overflow care costs a tenth of an evaluation here, and the
            // coordinates are finite and far from overflow (the simulation checked them).
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let l = (dx * dx + dy * dy).sqrt();
            self.lengths.push(l);
            self.cumulative.push(self.cumulative[k] + l);
        }
        let total = self.cumulative[segments];
        if !(total > 0.0 && total.is_finite()) {
            return false;
        }
        let m = out.len();
        self.picks.clear();
        // The arc positions increase with `j`, so the segment holding each one is found by
        // walking on from the previous one's (a binary search per point cost more).
        let mut k = 0;
        for (j, slot) in out.iter_mut().enumerate() {
            let fraction = if closed {
                j as f64 / m as f64
            } else {
                j as f64 / (m - 1).max(1) as f64
            };
            let u = total * fraction;
            // The last segment starting at or before u (the last one for u = L).
            while k + 1 < segments && self.cumulative[k + 1] <= u {
                k += 1;
            }
            let l = self.lengths[k];
            let w = if l > 0.0 {
                ((u - self.cumulative[k]) / l).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (a, b) = (path[k], path[next_index(k, t)]);
            *slot = [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])];
            self.picks.push((k, w, fraction));
        }
        true
    }

    /// Adds `d(loss)/d(path)` to `path_gradient`, given `d(loss)/d(out)` of the last
    /// [`Self::forward`] on the same `path`.
    pub fn backward(
        &mut self,
        path: &[[f64; 2]],
        out_gradient: &[[f64; 2]],
        path_gradient: &mut [[f64; 2]],
    ) {
        let t = path.len();
        let segments = self.lengths.len();
        self.length_adjoint.clear();
        self.length_adjoint.resize(segments, 0.0);
        self.start_adjoint.clear();
        self.start_adjoint.resize(segments, 0.0);
        let mut total_adjoint = 0.0;
        for (&(k, w, fraction), g) in self.picks.iter().zip(out_gradient) {
            let (ia, ib) = (k, next_index(k, t));
            let (a, b) = (path[ia], path[ib]);
            path_gradient[ia][0] += (1.0 - w) * g[0];
            path_gradient[ia][1] += (1.0 - w) * g[1];
            path_gradient[ib][0] += w * g[0];
            path_gradient[ib][1] += w * g[1];
            let l = self.lengths[k];
            if l > 0.0 && w > 0.0 && w < 1.0 {
                let w_bar = g[0] * (b[0] - a[0]) + g[1] * (b[1] - a[1]);
                total_adjoint += w_bar * fraction / l;
                self.start_adjoint[k] -= w_bar / l;
                self.length_adjoint[k] -= w_bar * w / l;
            }
        }
        // s_k = sum of l_m for m < k; L = sum of all l_m.
        let mut suffix = 0.0;
        for m_index in (0..segments).rev() {
            self.length_adjoint[m_index] += suffix + total_adjoint;
            suffix += self.start_adjoint[m_index];
        }
        for k in 0..segments {
            let l = self.lengths[k];
            if l <= 0.0 {
                continue;
            }
            let (ia, ib) = (k, next_index(k, t));
            let e = [
                (path[ib][0] - path[ia][0]) / l,
                (path[ib][1] - path[ia][1]) / l,
            ];
            let bar = self.length_adjoint[k];
            path_gradient[ib][0] += bar * e[0];
            path_gradient[ib][1] += bar * e[1];
            path_gradient[ia][0] -= bar * e[0];
            path_gradient[ia][1] -= bar * e[1];
        }
    }
}

/// The point after `k` of a curve of `n` points, the first after the last: `(k + 1) % n`
/// without the integer division, which costs more than the loops it sits in.
#[inline(always)]
fn next_index(k: usize, n: usize) -> usize {
    if k + 1 >= n { 0 } else { k + 1 }
}

/// Segments per run of the nearest-segment search's boxes (and runs per group).
const BOX_RUN: usize = 8;

/// Boxes over a polyline's segments for exact nearest-segment queries: one box per run of
/// [`BOX_RUN`] consecutive segments and one per group of [`BOX_RUN`] runs. A query opens a
/// box only while it could hold a segment nearer than the best found so far, so it visits a
/// few boxes and their segments instead of every segment, and still finds the nearest one.
#[derive(Debug, Default, Clone)]
struct SegmentBoxes {
    /// The segments of each run, laid out lane by lane so that a run's eight distances are
    /// computed side by side (vectorised) rather than one segment at a time.
    lanes: Vec<RunLanes>,
    /// Each group's run boxes, lane by lane.
    run_boxes: Vec<BoxLanes>,
    /// The group boxes, [`BOX_RUN`] groups to a lane set.
    group_boxes: Vec<BoxLanes>,
    segments: usize,
}

/// The larger of two numbers that are not NaN, as one comparison: `f64::max`'s NaN handling
/// keeps the lane loops below from vectorising.
#[inline(always)]
fn larger(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// The smaller of two numbers that are not NaN (see [`larger`]).
#[inline(always)]
fn smaller(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// Up to [`BOX_RUN`] boxes as struct-of-arrays, padded with empty boxes (infinitely far).
#[derive(Debug, Clone, Copy, PartialEq)]
struct BoxLanes {
    x0: [f64; BOX_RUN],
    y0: [f64; BOX_RUN],
    x1: [f64; BOX_RUN],
    y1: [f64; BOX_RUN],
}

impl BoxLanes {
    const EMPTY: Self = Self {
        x0: [f64::INFINITY; BOX_RUN],
        y0: [f64::INFINITY; BOX_RUN],
        x1: [f64::NEG_INFINITY; BOX_RUN],
        y1: [f64::NEG_INFINITY; BOX_RUN],
    };

    /// Grows lane `lane`'s box to hold the box `[x0, y0, x1, y1]`.
    fn grow(&mut self, lane: usize, b: [f64; 4]) {
        self.x0[lane] = self.x0[lane].min(b[0]);
        self.y0[lane] = self.y0[lane].min(b[1]);
        self.x1[lane] = self.x1[lane].max(b[2]);
        self.y1[lane] = self.y1[lane].max(b[3]);
    }

    /// Squared distance from `p` to every lane's box (0 inside).
    #[inline(always)]
    fn distances2(&self, p: [f64; 2]) -> [f64; BOX_RUN] {
        std::array::from_fn(|lane| {
            let dx = larger(larger(self.x0[lane] - p[0], p[0] - self.x1[lane]), 0.0);
            let dy = larger(larger(self.y0[lane] - p[1], p[1] - self.y1[lane]), 0.0);
            dx * dx + dy * dy
        })
    }
}

fn grow(b: &mut [f64; 4], p: [f64; 2]) {
    b[0] = b[0].min(p[0]);
    b[1] = b[1].min(p[1]);
    b[2] = b[2].max(p[0]);
    b[3] = b[3].max(p[1]);
}

/// One run's segments as struct-of-arrays: start point, vector and squared length. A short
/// last run is padded with zero-length segments infinitely far away.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RunLanes {
    ax: [f64; BOX_RUN],
    ay: [f64; BOX_RUN],
    ex: [f64; BOX_RUN],
    ey: [f64; BOX_RUN],
    length2: [f64; BOX_RUN],
}

/// Where padding lanes start: far enough that their squared distance overflows to infinity
/// and never wins, finite so that no NaN arises.
const FAR: f64 = 1e300;

impl RunLanes {
    const PADDING: Self = Self {
        ax: [FAR; BOX_RUN],
        ay: [FAR; BOX_RUN],
        ex: [0.0; BOX_RUN],
        ey: [0.0; BOX_RUN],
        length2: [0.0; BOX_RUN],
    };

    fn set(&mut self, lane: usize, a: [f64; 2], b: [f64; 2]) {
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        self.ax[lane] = a[0];
        self.ay[lane] = a[1];
        self.ex[lane] = ex;
        self.ey[lane] = ey;
        self.length2[lane] = ex * ex + ey * ey;
    }

    /// The nearest point of every lane's segment to `p`: fractions along them and squared
    /// distances.
    #[inline(always)]
    fn all_nearest(&self, p: [f64; 2]) -> ([f64; BOX_RUN], [f64; BOX_RUN]) {
        let mut taus = [0.0; BOX_RUN];
        let mut d2s = [0.0; BOX_RUN];
        for lane in 0..BOX_RUN {
            let (fx, fy) = (p[0] - self.ax[lane], p[1] - self.ay[lane]);
            let (ex, ey) = (self.ex[lane], self.ey[lane]);
            let e2 = self.length2[lane];
            // Selects rather than a branch and clamp (no NaN gets through): it vectorises.
            let raw = (fx * ex + fy * ey) / e2;
            let tau = smaller(larger(if e2 > 0.0 { raw } else { 0.0 }, 0.0), 1.0);
            let (dx, dy) = (fx - tau * ex, fy - tau * ey);
            taus[lane] = tau;
            d2s[lane] = dx * dx + dy * dy;
        }
        (taus, d2s)
    }
}

impl SegmentBoxes {
    /// The boxes of `curve`'s segments (a closed loop's last segment runs back to the first
    /// point; a single point counts as one zero-length segment).
    fn new(curve: &[[f64; 2]], closed: bool) -> Self {
        let mut boxes = Self::default();
        boxes.rebuild(curve, closed);
        boxes
    }

    /// [`Self::new`] into these buffers (the path's boxes are rebuilt at every evaluation).
    fn rebuild(&mut self, curve: &[[f64; 2]], closed: bool) {
        let n = curve.len();
        let segments = if closed { n } else { n.saturating_sub(1) }.max(1);
        let empty = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        self.lanes.clear();
        self.run_boxes.clear();
        self.group_boxes.clear();
        self.segments = segments;
        // No points, nothing to query (the Chamfer term of an empty curve is 0).
        if n == 0 {
            return;
        }
        self.lanes.extend((0..segments.div_ceil(BOX_RUN)).map(|r| {
            let mut lanes = RunLanes::PADDING;
            for k in r * BOX_RUN..((r + 1) * BOX_RUN).min(segments) {
                lanes.set(k % BOX_RUN, curve[k], curve[next_index(k, n)]);
            }
            lanes
        }));
        let runs = segments.div_ceil(BOX_RUN);
        let groups = runs.div_ceil(BOX_RUN);
        self.run_boxes.resize(groups, BoxLanes::EMPTY);
        self.group_boxes
            .resize(groups.div_ceil(BOX_RUN), BoxLanes::EMPTY);
        for r in 0..runs {
            let mut b = empty;
            for k in r * BOX_RUN..((r + 1) * BOX_RUN).min(segments) {
                grow(&mut b, curve[k]);
                grow(&mut b, curve[next_index(k, n)]);
            }
            let g = r / BOX_RUN;
            self.run_boxes[g].grow(r % BOX_RUN, b);
            self.group_boxes[g / BOX_RUN].grow(g % BOX_RUN, b);
        }
    }

    /// The nearest point of `curve`'s polyline to `p`: (segment start index, fraction along
    /// it, squared distance). `hint` (a segment likely to be near, such as the previous
    /// query's) is tested first to tighten the bound; ties keep the earlier find.
    #[inline(always)]
    fn nearest(&self, p: [f64; 2], hint: usize) -> (usize, f64, f64) {
        let hint = hint.min(self.segments - 1);
        let (taus, d2s) = self.lanes[hint / BOX_RUN].all_nearest(p);
        let mut best = (hint, taus[hint % BOX_RUN], d2s[hint % BOX_RUN]);
        for (c, chunk) in self.group_boxes.iter().enumerate() {
            let group_d2s = chunk.distances2(p);
            for (g, &group_d2) in group_d2s.iter().enumerate() {
                if group_d2 >= best.2 {
                    continue;
                }
                let group = c * BOX_RUN + g;
                let run_d2s = self.run_boxes[group].distances2(p);
                for (r, &run_d2) in run_d2s.iter().enumerate() {
                    if run_d2 >= best.2 {
                        continue;
                    }
                    let run = group * BOX_RUN + r;
                    let (taus, d2s) = self.lanes[run].all_nearest(p);
                    for lane in 0..BOX_RUN {
                        if d2s[lane] < best.2 {
                            best = (run * BOX_RUN + lane, taus[lane], d2s[lane]);
                        }
                    }
                }
            }
        }
        best
    }
}

/// Symmetric point-to-polyline Chamfer distance between two densely sampled curves: the
/// mean over every `stride`-th point of `a` of its distance to `b`'s polyline, plus the same
/// from `b` to `a` (closed loops when `closed`). Each distance `d` counts as
/// `sqrt(d^2 + smoothing^2) - smoothing`. Adds the gradient with respect to `b` to
/// `gradient_b`.
///
/// Distances are to the nearest segment of the dense polyline (found exactly through
/// [`SegmentBoxes`]): the dense polyline's chord error is `stride^2` times smaller than that
/// of the polyline through the compared points, which would otherwise leave a floor (about
/// `kappa h^2 / 8` for spacing `h`) that hides the last stages of refinement.
pub fn polyline_chamfer(
    a: &[[f64; 2]],
    b: &[[f64; 2]],
    stride: usize,
    closed: bool,
    smoothing: f64,
    gradient_b: Option<&mut [[f64; 2]]>,
) -> f64 {
    let (boxes_a, boxes_b) = (SegmentBoxes::new(a, closed), SegmentBoxes::new(b, closed));
    chamfer_with_boxes((a, &boxes_a), (b, &boxes_b), stride, smoothing, gradient_b)
}

/// [`polyline_chamfer`] over curves whose [`SegmentBoxes`] are built (for the same
/// closedness), so that a refinement builds its fixed target's once.
///
/// Dispatches to the widest vector unit the CPU has. Only plain IEEE operations are used
/// (no fused multiply-add), so every path gives bit-identical results.
fn chamfer_with_boxes(
    a: (&[[f64; 2]], &SegmentBoxes),
    b: (&[[f64; 2]], &SegmentBoxes),
    stride: usize,
    smoothing: f64,
    gradient_b: Option<&mut [[f64; 2]]>,
) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { chamfer_avx2(a, b, stride, smoothing, gradient_b) };
    }
    chamfer_kernel(a, b, stride, smoothing, gradient_b)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn chamfer_avx2(
    a: (&[[f64; 2]], &SegmentBoxes),
    b: (&[[f64; 2]], &SegmentBoxes),
    stride: usize,
    smoothing: f64,
    gradient_b: Option<&mut [[f64; 2]]>,
) -> f64 {
    chamfer_kernel(a, b, stride, smoothing, gradient_b)
}

#[inline(always)]
fn chamfer_kernel(
    (a, boxes_a): (&[[f64; 2]], &SegmentBoxes),
    (b, boxes_b): (&[[f64; 2]], &SegmentBoxes),
    stride: usize,
    smoothing: f64,
    mut gradient_b: Option<&mut [[f64; 2]]>,
) -> f64 {
    if a.is_empty() || b.is_empty() {
        return 0.0;
    }
    let stride = stride.max(1);
    let e2 = smoothing * smoothing;
    // Value and d(value)/d(d) / d of one distance, from its square.
    let term = |d2: f64| -> (f64, f64) {
        if smoothing > 0.0 {
            let r = (d2 + e2).sqrt();
            (r - smoothing, 1.0 / r)
        } else {
            let d = d2.sqrt();
            (d, if d > 0.0 { 1.0 / d } else { 0.0 })
        }
    };
    let count = |n: usize| n.div_ceil(stride) as f64;
    let (na, nb) = (count(a.len()), count(b.len()));
    let mut sum_a = 0.0;
    // Consecutive points of a curve have nearby nearest segments: each query starts from
    // the previous one's.
    let mut hint = 0;
    for &p in a.iter().step_by(stride) {
        let (k, tau, d2) = boxes_b.nearest(p, hint);
        hint = k;
        let (value, slope) = term(d2);
        sum_a += value;
        if let Some(gradient) = gradient_b.as_deref_mut()
            && slope > 0.0
        {
            let (i, j) = (k, next_index(k, b.len()));
            let x = [
                b[i][0] + tau * (b[j][0] - b[i][0]),
                b[i][1] + tau * (b[j][1] - b[i][1]),
            ];
            let u = [(x[0] - p[0]) * slope / na, (x[1] - p[1]) * slope / na];
            gradient[i][0] += (1.0 - tau) * u[0];
            gradient[i][1] += (1.0 - tau) * u[1];
            gradient[j][0] += tau * u[0];
            gradient[j][1] += tau * u[1];
        }
    }
    let mut sum_b = 0.0;
    let mut hint = 0;
    for index in (0..b.len()).step_by(stride) {
        let p = b[index];
        let (k, tau, d2) = boxes_a.nearest(p, hint);
        hint = k;
        let (value, slope) = term(d2);
        sum_b += value;
        if let Some(gradient) = gradient_b.as_deref_mut()
            && slope > 0.0
        {
            let (i, j) = (k, next_index(k, a.len()));
            let x = [
                a[i][0] + tau * (a[j][0] - a[i][0]),
                a[i][1] + tau * (a[j][1] - a[i][1]),
            ];
            gradient[index][0] += (p[0] - x[0]) * slope / nb;
            gradient[index][1] += (p[1] - x[1]) * slope / nb;
        }
    }
    sum_a / na + sum_b / nb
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
        for (i, t) in target.iter().enumerate() {
            let j = if reversed { m - 1 - i } else { i };
            gradient[j] = [
                2.0 * (path[j][0] - t[0]) / m as f64,
                2.0 * (path[j][1] - t[1]) / m as f64,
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
        check_gradient_with(closed, seed, None);
    }

    /// The fast preset's coarser comparison (3 dense points per target point) has the same
    /// exact gradient, open and closed.
    #[test]
    fn gradient_at_a_coarser_oversampling_matches_finite_differences() {
        for seed in 0..3 {
            check_gradient_at(true, seed, None, 3);
            check_gradient_at(false, seed, None, 3);
        }
        check_gradient_at(false, 3, Some(1.0), 2);
    }

    /// Limits that every term violates somewhere on the test mechanisms: a strict
    /// transmission barrier, a box smaller than the motion, a ground box around one corner,
    /// long shortest links.
    fn violated_everywhere(scale: f64) -> Penalties {
        Penalties {
            transmission_cos: Some(0.3),
            hard_transmission_cos: Some(0.5),
            hard_transmission_weight: 50.0,
            max_extent: Some(0.3),
            ground_box: Some([-0.1, -0.1, 0.1, 0.1]),
            min_link: Some(0.8),
            scale,
        }
    }

    /// A random nine-joint test mechanism.
    fn nine_joints(seed: u64) -> linksmith_mech::Mechanism {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        random_mechanism(
            &mut rng,
            RandomOptions {
                joints: 9,
                margin: 0.05,
                ..Default::default()
            },
        )
    }

    /// `penalty_scale`: with every penalty active at this scale ([`Penalties::scaled`]).
    fn check_gradient_with(closed: bool, seed: u64, penalty_scale: Option<f64>) {
        check_gradient_at(closed, seed, penalty_scale, OD_OVERSAMPLING);
    }

    fn check_gradient_at(closed: bool, seed: u64, penalty_scale: Option<f64>, oversampling: usize) {
        let mechanism = nine_joints(seed);
        let linkage = Linkage::new(&mechanism);
        // A target near the mechanism's own path, so the matched pairs are stable.
        let angles = CrankAngles::linspace(0.0, TAU, 41);
        let mut paths = Trajectories::default();
        simulate(&linkage, mechanism.positions(), &angles, &mut paths);
        let target: Vec<[f64; 2]> = paths.points(mechanism.target())[..40]
            .iter()
            .enumerate()
            .map(|(i, p)| {
                [
                    p[0] + 0.01 * (i as f64).sin(),
                    p[1] + 0.004 * (i as f64 * 0.7).cos(),
                ]
            })
            .collect();
        let dense_points = if closed {
            oversampling * target.len()
        } else {
            oversampling * (target.len() - 1) + 1
        };
        let dense = linksmith_curve::resample(&target, dense_points, closed);
        let problem = Problem::new(
            &linkage,
            &dense,
            closed,
            ObjectiveOptions {
                steps: 160,
                od_weight: 0.25,
                chamfer_smoothing: 0.01,
                oversampling,
            },
        );
        let problem = if let Some(penalty_scale) = penalty_scale {
            problem.with_penalties(violated_everywhere(penalty_scale), mechanism.edges())
        } else {
            problem
        };
        let mut x: Vec<f64> = mechanism.positions().iter().flatten().copied().collect();
        if !closed {
            x.extend([0.2, 4.0]);
        }
        let mut scratch = Scratch::new(dense.len());
        let mut gradient = vec![0.0; problem.dimension()];
        let _ = &target;
        if penalty_scale.is_some() {
            let parts = problem.evaluate_parts(&x, None, &mut scratch).unwrap();
            assert!(parts.penalty > 0.0, "the penalties must be active");
        }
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
    fn gradient_with_every_penalty_active_matches_finite_differences() {
        for seed in 0..3 {
            check_gradient_with(true, seed, Some(1.0));
            check_gradient_with(false, seed, Some(1.0));
        }
        // Stage 1's lighter penalties.
        check_gradient_with(true, 3, Some(0.1));
        check_gradient_with(false, 3, Some(0.1));
    }

    /// A scaled penalty is the same penalty times the scale, in value and gradient; the fit
    /// terms do not change.
    #[test]
    fn scaled_penalties_scale_value_and_gradient() {
        let mechanism = nine_joints(5);
        let linkage = Linkage::new(&mechanism);
        let target = linksmith_curve::resample(
            &[[-0.4, -0.3], [0.5, -0.2], [0.3, 0.6], [-0.2, 0.4]],
            OD_OVERSAMPLING * 40,
            true,
        );
        let options = ObjectiveOptions {
            steps: 120,
            od_weight: 0.25,
            chamfer_smoothing: 0.01,
            ..ObjectiveOptions::default()
        };
        let x: Vec<f64> = mechanism.positions().iter().flatten().copied().collect();
        let mut scratch = Scratch::new(target.len());
        let run = |scale: f64, scratch: &mut Scratch| {
            let problem = Problem::new(&linkage, &target, true, options)
                .with_penalties(violated_everywhere(scale), mechanism.edges());
            let mut gradient = vec![0.0; problem.dimension()];
            problem.evaluate(&x, Some(&mut gradient), scratch).unwrap();
            let parts = problem.evaluate_parts(&x, None, scratch).unwrap();
            (parts, gradient)
        };
        let (fit_only, fit_gradient) = run(0.0, &mut scratch);
        let (full, full_gradient) = run(1.0, &mut scratch);
        let (light, light_gradient) = run(0.1, &mut scratch);
        assert_eq!(fit_only.penalty, 0.0);
        assert!(full.penalty > 0.0);
        assert!((light.penalty - 0.1 * full.penalty).abs() <= 1e-12 * full.penalty);
        assert_eq!(
            (light.chamfer, light.ordered_raw),
            (full.chamfer, full.ordered_raw)
        );
        let largest = full_gradient.iter().fold(0.0_f64, |m, g| m.max(g.abs()));
        for k in 0..x.len() {
            let expected = fit_gradient[k] + 0.1 * (full_gradient[k] - fit_gradient[k]);
            assert!(
                (light_gradient[k] - expected).abs() <= 1e-9 * largest,
                "variable {k}: {} against {expected}",
                light_gradient[k]
            );
        }
    }

    #[test]
    fn gradient_matches_finite_differences_open() {
        for seed in 0..4 {
            check_gradient(false, seed);
        }
    }

    /// Nearest point of segment `a -> b` to `p`: the fraction along it and the squared
    /// distance (computed directly, as the boxes' lanes are checked against).
    fn nearest_on_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> (f64, f64) {
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let (fx, fy) = (p[0] - a[0], p[1] - a[1]);
        let e2 = ex * ex + ey * ey;
        let tau = if e2 > 0.0 {
            ((fx * ex + fy * ey) / e2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (dx, dy) = (fx - tau * ex, fy - tau * ey);
        (tau, dx * dx + dy * dy)
    }

    /// The Chamfer distance with every query tested against every segment.
    fn brute_force_chamfer(a: &[[f64; 2]], b: &[[f64; 2]], stride: usize, closed: bool) -> f64 {
        let to_polyline = |p: [f64; 2], c: &[[f64; 2]]| -> f64 {
            let segments = if closed { c.len() } else { c.len() - 1 }.max(1);
            (0..segments)
                .map(|k| nearest_on_segment(p, c[k % c.len()], c[(k + 1) % c.len()]).1)
                .fold(f64::INFINITY, f64::min)
                .sqrt()
        };
        let mean = |from: &[[f64; 2]], to: &[[f64; 2]]| {
            let picked: Vec<f64> = from
                .iter()
                .step_by(stride)
                .map(|&p| to_polyline(p, to))
                .collect();
            picked.iter().sum::<f64>() / picked.len() as f64
        };
        mean(a, b) + mean(b, a)
    }

    #[test]
    fn nearest_matches_every_segment_tried_in_turn_to_the_last_bit() {
        use rand::Rng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        // Sizes across one and several group lane sets (512 segments each), partial runs,
        // and repeated points (zero-length segments).
        for (case, n) in [1, 2, 7, 8, 9, 63, 65, 511, 513, 600, 1031, 1500]
            .into_iter()
            .enumerate()
        {
            let mut curve: Vec<[f64; 2]> = (0..n)
                .map(|i| {
                    let t = TAU * i as f64 / n as f64;
                    [t.cos() * (1.0 + 0.3 * (7.0 * t).sin()), 0.7 * t.sin()]
                })
                .collect();
            for i in (3..n).step_by(11) {
                curve[i] = curve[i - 1];
            }
            for closed in [true, false] {
                let boxes = SegmentBoxes::new(&curve, closed);
                let segments = if closed { n } else { n - 1 }.max(1);
                for query in 0..50 {
                    let p = [rng.random_range(-2.0..2.0), rng.random_range(-1.5..1.5)];
                    let hint = rng.random_range(0..segments + 3);
                    let (k, tau, d2) = boxes.nearest(p, hint);
                    let each = |k: usize| nearest_on_segment(p, curve[k], curve[(k + 1) % n]);
                    let least = (0..segments)
                        .map(|k| each(k).1)
                        .fold(f64::INFINITY, f64::min);
                    assert_eq!(d2, least, "case {case} ({n} points) query {query}");
                    assert_eq!((tau, d2), each(k), "case {case} segment {k}");
                }
            }
        }
    }

    #[test]
    fn polyline_chamfer_finds_the_nearest_of_every_segment() {
        use rand::Rng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        // Smooth loops, self-crossing figures, a retracing stroke, scattered points, and
        // sizes that do not fill the last box.
        let figure = |n: usize, kind: usize, phase: f64| -> Vec<[f64; 2]> {
            (0..n)
                .map(|i| {
                    let t = TAU * i as f64 / n as f64 + phase;
                    match kind {
                        0 => [t.cos(), 0.6 * t.sin()],
                        1 => [t.sin(), (2.0 * t).sin() * 0.5],
                        2 => [(t.cos()).abs() * 2.0 - 1.0, 0.1 * t.sin()],
                        _ => [t.cos() * (1.0 + 0.4 * (5.0 * t).cos()), t.sin()],
                    }
                })
                .collect()
        };
        for case in 0..40 {
            let (na, nb) = (rng.random_range(1..300), rng.random_range(1..300));
            let mut a = figure(na, case % 4, 0.0);
            let mut b = figure(nb, (case / 4) % 4, rng.random::<f64>());
            if case % 5 == 0 {
                for p in b.iter_mut() {
                    *p = [
                        rng.random::<f64>() * 3.0 - 1.5,
                        rng.random::<f64>() * 3.0 - 1.5,
                    ];
                }
            }
            if case % 7 == 0 {
                a.iter_mut().for_each(|p| p[0] += 5.0);
            }
            let stride = 1 + case % 6;
            for closed in [true, false] {
                let fast = polyline_chamfer(&a, &b, stride, closed, 0.0, None);
                let exact = brute_force_chamfer(&a, &b, stride, closed);
                assert!(
                    (fast - exact).abs() <= 1e-12 * exact.max(1.0),
                    "case {case} closed {closed}: {fast} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn rebuilt_boxes_equal_fresh_ones() {
        // The path's boxes are rebuilt in place at every evaluation: leftovers of a longer
        // or differently closed curve must not survive.
        let curve = |n: usize, phase: f64| -> Vec<[f64; 2]> {
            (0..n)
                .map(|i| {
                    let t = phase + 0.37 * i as f64;
                    [t.cos() * (1.0 + 0.1 * i as f64), t.sin()]
                })
                .collect()
        };
        let mut reused = SegmentBoxes::new(&curve(700, 0.0), true);
        for (n, closed) in [
            (300, false),
            (1000, true),
            (9, true),
            (1, false),
            (0, true),
            (65, false),
        ] {
            let points = curve(n, n as f64);
            reused.rebuild(&points, closed);
            let fresh = SegmentBoxes::new(&points, closed);
            assert_eq!(
                (
                    &reused.lanes,
                    &reused.run_boxes,
                    &reused.group_boxes,
                    reused.segments
                ),
                (
                    &fresh.lanes,
                    &fresh.run_boxes,
                    &fresh.group_boxes,
                    fresh.segments
                ),
                "{n} points, closed {closed}"
            );
        }
    }

    #[test]
    fn polyline_chamfer_of_two_samplings_of_one_curve_is_tiny() {
        let circle = |n: usize, offset: f64| -> Vec<[f64; 2]> {
            (0..n)
                .map(|k| {
                    let t = TAU * (k as f64 + offset) / n as f64;
                    [t.cos(), t.sin()]
                })
                .collect()
        };
        let (a, b) = (circle(200, 0.0), circle(200, 0.5));
        let pointwise = linksmith_curve::chamfer_distance_brute_force(&a, &b);
        let polyline = polyline_chamfer(&a, &b, 1, true, 0.0, None);
        assert!(pointwise > 0.01, "{pointwise}");
        assert!(polyline < 1e-3, "{polyline}");
    }

    #[test]
    fn polyline_chamfer_gradient_matches_finite_differences() {
        let a: Vec<[f64; 2]> = (0..30)
            .map(|i| [(i as f64 * 0.21).cos() * 1.3, (i as f64 * 0.21).sin()])
            .collect();
        let b: Vec<[f64; 2]> = (0..25)
            .map(|i| {
                [
                    (i as f64 * 0.25).sin() * 1.1 + 0.05,
                    (i as f64 * 0.25).cos() * 0.9,
                ]
            })
            .collect();
        for (closed, smoothing, stride) in [
            (true, 0.0, 1),
            (false, 0.0, 1),
            (true, 0.05, 1),
            (true, 0.0, 5),
            (false, 0.01, 5),
        ] {
            let mut gradient = vec![[0.0; 2]; b.len()];
            polyline_chamfer(&a, &b, stride, closed, smoothing, Some(&mut gradient));
            for k in 0..b.len() {
                for d in 0..2 {
                    let h = 1e-7;
                    let mut plus = b.clone();
                    plus[k][d] += h;
                    let mut minus = b.clone();
                    minus[k][d] -= h;
                    let numeric = (polyline_chamfer(&a, &plus, stride, closed, smoothing, None)
                        - polyline_chamfer(&a, &minus, stride, closed, smoothing, None))
                        / (2.0 * h);
                    assert!(
                        (numeric - gradient[k][d]).abs() < 1e-6,
                        "{closed} {k} {d}: {numeric} vs {}",
                        gradient[k][d]
                    );
                }
            }
        }
    }

    #[test]
    fn resampler_gradient_matches_finite_differences() {
        let path: Vec<[f64; 2]> = (0..37)
            .map(|i| {
                let t = i as f64 * 0.17;
                [t.cos() * (1.0 + 0.3 * (3.0 * t).sin()), t.sin()]
            })
            .collect();
        let weights: Vec<[f64; 2]> = (0..20)
            .map(|j| [(j as f64 * 0.7).sin(), (j as f64 * 0.3).cos()])
            .collect();
        for closed in [true, false] {
            let mut resampler = ArcResampler::default();
            let mut out = vec![[0.0; 2]; 20];
            let loss = |r: &mut ArcResampler, p: &[[f64; 2]], out: &mut [[f64; 2]]| {
                assert!(r.forward(p, closed, out));
                out.iter()
                    .zip(&weights)
                    .map(|(o, w)| o[0] * w[0] + o[1] * w[1])
                    .sum::<f64>()
            };
            loss(&mut resampler, &path, &mut out);
            let mut gradient = vec![[0.0; 2]; path.len()];
            resampler.backward(&path, &weights, &mut gradient);
            for k in 0..path.len() {
                for d in 0..2 {
                    let h = 1e-7;
                    let mut plus = path.clone();
                    plus[k][d] += h;
                    let mut minus = path.clone();
                    minus[k][d] -= h;
                    let numeric = (loss(&mut resampler, &plus, &mut out)
                        - loss(&mut resampler, &minus, &mut out))
                        / (2.0 * h);
                    assert!(
                        (numeric - gradient[k][d]).abs() < 1e-5,
                        "{closed} {k} {d}: {numeric} vs {}",
                        gradient[k][d]
                    );
                }
            }
        }
    }
}
