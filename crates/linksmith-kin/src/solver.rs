//! The forward solver and its reverse-mode gradient for one mechanism over many crank angles.
//!
//! Layout: joint-major, one slot of `T` values per joint for `x` and for `y`, so the inner
//! loops run over crank angles with unit stride and the compiler vectorises them. Kernels
//! take slices and write into caller-owned buffers: nothing allocates once the buffers have
//! grown to size.

use crate::linkage::{Linkage, SlotStep};

/// Crank angles with their cosines and sines computed once (no trigonometry in the solver).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CrankAngles {
    angles: Vec<f64>,
    cos: Vec<f64>,
    sin: Vec<f64>,
}

/// `steps` angles from `start` to `end`, both included, the last exactly `end`, and the step
/// between them (0 for fewer than two).
fn linspace_angles(start: f64, end: f64, steps: usize) -> (Vec<f64>, f64) {
    match steps {
        0 => (Vec::new(), 0.0),
        1 => (vec![start], 0.0),
        _ => {
            let step = (end - start) / (steps - 1) as f64;
            let mut angles: Vec<f64> = (0..steps).map(|k| start + step * k as f64).collect();
            angles[steps - 1] = end;
            (angles, step)
        }
    }
}

/// Angles per run of [`CrankAngles::linspace_by_rotation`]'s rotation between two direct evaluations.
const ROTATION_RUN: usize = 32;

impl CrankAngles {
    /// `steps` angles from `start` to `end`, both included (`numpy.linspace`).
    pub fn linspace(start: f64, end: f64, steps: usize) -> Self {
        Self::from_angles(linspace_angles(start, end, steps).0)
    }

    /// [`Self::linspace`] with the cosines and sines from rotating by the step's,
    /// re-anchored on `sin_cos` every [`ROTATION_RUN`] angles. Each rotation adds about an
    /// ulp, so they stay within `1e-14` of direct ones. For the refinement, which builds an
    /// open target's range anew at every evaluation: two library calls per angle cost about
    /// as much there as the Chamfer term. Everything that decides what is valid (the atlas,
    /// the certificate) keeps the direct values.
    pub fn linspace_by_rotation(start: f64, end: f64, steps: usize) -> Self {
        let (angles, step) = linspace_angles(start, end, steps);
        let (step_sin, step_cos) = step.sin_cos();
        let mut cos = Vec::with_capacity(steps);
        let mut sin = Vec::with_capacity(steps);
        for run in angles.chunks(ROTATION_RUN) {
            let (mut s, mut c) = run[0].sin_cos();
            for _ in run {
                cos.push(c);
                sin.push(s);
                (c, s) = (c * step_cos - s * step_sin, s * step_cos + c * step_sin);
            }
        }
        Self { angles, cos, sin }
    }

    /// Arbitrary absolute crank angles (radians).
    pub fn from_angles(angles: Vec<f64>) -> Self {
        let cos = angles.iter().map(|t| t.cos()).collect();
        let sin = angles.iter().map(|t| t.sin()).collect();
        Self { angles, cos, sin }
    }

    /// Number of angles.
    pub fn len(&self) -> usize {
        self.angles.len()
    }

    /// True when there are no angles.
    pub fn is_empty(&self) -> bool {
        self.angles.is_empty()
    }

    /// The angles.
    pub fn angles(&self) -> &[f64] {
        &self.angles
    }

    /// The angles' cosines and sines, as the solver uses them.
    pub fn cos_sin(&self) -> (&[f64], &[f64]) {
        (&self.cos, &self.sin)
    }
}

/// Where a mechanism first fails to assemble.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lock {
    /// Index of the first crank angle at which some joint cannot be placed.
    pub index: usize,
    /// That crank angle.
    pub angle: f64,
    /// The joint that cannot be placed there (its two parents are too far apart or too
    /// close for its links).
    pub joint: usize,
}

/// Outcome of a simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Assembly {
    /// Every joint was placed at every crank angle.
    Full,
    /// The mechanism locks; positions from [`Lock::index`] on repeat the last assembled
    /// configuration (finite, but not a solution).
    Locked(Lock),
}

impl Assembly {
    /// True when the mechanism assembled at every angle.
    pub fn is_full(&self) -> bool {
        matches!(self, Assembly::Full)
    }

    /// The lock, if any.
    pub fn lock(&self) -> Option<Lock> {
        match self {
            Assembly::Full => None,
            Assembly::Locked(lock) => Some(*lock),
        }
    }
}

/// Positions of every joint at every crank angle, joint-major. Reuse one value across calls
/// to avoid reallocating.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectories {
    steps: usize,
    slot_of: Vec<usize>,
    x: Vec<f64>,
    y: Vec<f64>,
}

impl Trajectories {
    fn reset(&mut self, linkage: &Linkage, steps: usize) {
        self.steps = steps;
        self.slot_of.clear();
        self.slot_of.extend_from_slice(&linkage.slot_of);
        let len = linkage.joint_count * steps;
        self.x.resize(len, 0.0);
        self.y.resize(len, 0.0);
    }

    /// Number of crank angles.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        self.slot_of.len()
    }

    /// The path of `joint`: its x and y coordinates at each crank angle.
    pub fn path(&self, joint: usize) -> (&[f64], &[f64]) {
        let range = self.range(joint);
        (&self.x[range.clone()], &self.y[range])
    }

    /// The path of `joint` as points.
    pub fn points(&self, joint: usize) -> Vec<[f64; 2]> {
        let (x, y) = self.path(joint);
        x.iter().zip(y).map(|(&x, &y)| [x, y]).collect()
    }

    /// Position of `joint` at crank angle index `t`.
    pub fn point(&self, joint: usize, t: usize) -> [f64; 2] {
        let base = self.slot_of[joint] * self.steps;
        [self.x[base + t], self.y[base + t]]
    }

    fn range(&self, joint: usize) -> std::ops::Range<usize> {
        let base = self.slot_of[joint] * self.steps;
        base..base + self.steps
    }
}

/// Adjoint (gradient) buffers: `dL/dX` for every joint at every crank angle, written by the
/// loss and consumed by [`backward`].
#[derive(Debug, Clone, Default)]
pub struct Adjoint {
    steps: usize,
    slot_of: Vec<usize>,
    x: Vec<f64>,
    y: Vec<f64>,
    /// Per-angle link-length adjoints of the step being swept (scratch).
    a2_bar: Vec<f64>,
    b2_bar: Vec<f64>,
}

impl Adjoint {
    /// Sizes the buffers for `linkage` over `steps` angles and zeroes them.
    pub fn reset(&mut self, linkage: &Linkage, steps: usize) {
        self.steps = steps;
        self.slot_of.clear();
        self.slot_of.extend_from_slice(&linkage.slot_of);
        let len = linkage.joint_count * steps;
        self.x.clear();
        self.x.resize(len, 0.0);
        self.y.clear();
        self.y.resize(len, 0.0);
        self.a2_bar.resize(steps, 0.0);
        self.b2_bar.resize(steps, 0.0);
    }

    /// `dL/dx` and `dL/dy` of `joint` at each crank angle. After [`backward`], the crank
    /// tip's entries hold the total derivative with respect to its position, from which the
    /// derivative with respect to each crank angle follows.
    pub fn joint(&self, joint: usize) -> (&[f64], &[f64]) {
        let base = self.slot_of[joint] * self.steps;
        let range = base..base + self.steps;
        (&self.x[range.clone()], &self.y[range])
    }

    /// `dL/dx` and `dL/dy` of `joint` at each crank angle, to be filled (accumulate: they
    /// start at zero).
    pub fn joint_mut(&mut self, joint: usize) -> (&mut [f64], &mut [f64]) {
        let base = self.slot_of[joint] * self.steps;
        let range = base..base + self.steps;
        (&mut self.x[range.clone()], &mut self.y[range])
    }
}

/// Link-length constants and assembly side of one solve step at given positions.
#[derive(Clone, Copy)]
struct StepConstants {
    /// |x_k - x_i|^2.
    a2: f64,
    /// |x_k - x_j|^2.
    b2: f64,
    /// +1 or -1: the assembly branch.
    side: f64,
}

fn step_constants(step: &SlotStep, positions: &[[f64; 2]]) -> StepConstants {
    let [k, i, j] = step.joints;
    let (pk, pi, pj) = (positions[k], positions[i], positions[j]);
    let (fx, fy) = (pk[0] - pi[0], pk[1] - pi[1]);
    let (gx, gy) = (pk[0] - pj[0], pk[1] - pj[1]);
    let (ex, ey) = (pj[0] - pi[0], pj[1] - pi[1]);
    let cross = ex * fy - ey * fx;
    StepConstants {
        a2: fx * fx + fy * fy,
        b2: gx * gx + gy * gy,
        // A joint exactly on the line of its parents is taken on the positive side.
        side: if cross < 0.0 { -1.0 } else { 1.0 },
    }
}

/// Simulates one mechanism at joint positions `positions` over `angles`, writing every
/// joint's path into `out`.
pub fn simulate(
    linkage: &Linkage,
    positions: &[[f64; 2]],
    angles: &CrankAngles,
    out: &mut Trajectories,
) -> Assembly {
    assert_eq!(
        positions.len(),
        linkage.joint_count,
        "positions do not match the linkage"
    );
    let steps = angles.len();
    out.reset(linkage, steps);
    if steps == 0 {
        return Assembly::Full;
    }
    for (slot, &joint) in linkage.ground.iter().enumerate() {
        let [px, py] = positions[joint];
        out.x[slot * steps..(slot + 1) * steps].fill(px);
        out.y[slot * steps..(slot + 1) * steps].fill(py);
    }
    let [px, py] = positions[linkage.pivot];
    let [tx, ty] = positions[linkage.tip];
    let radius = (tx - px).hypot(ty - py);
    let tip_slot = linkage.ground.len();
    let range = tip_slot * steps..(tip_slot + 1) * steps;
    for ((x, y), (c, s)) in out.x[range.clone()]
        .iter_mut()
        .zip(&mut out.y[range])
        .zip(angles.cos.iter().zip(&angles.sin))
    {
        *x = px + radius * c;
        *y = py + radius * s;
    }

    let mut any_bad = false;
    for step in &linkage.steps {
        let constants = step_constants(step, positions);
        let [k, i, j] = step.slots;
        let (before_x, after_x) = out.x.split_at_mut(k * steps);
        let (before_y, after_y) = out.y.split_at_mut(k * steps);
        let bad = place(
            Parents {
                xi: &before_x[i * steps..(i + 1) * steps],
                yi: &before_y[i * steps..(i + 1) * steps],
                xj: &before_x[j * steps..(j + 1) * steps],
                yj: &before_y[j * steps..(j + 1) * steps],
            },
            &mut after_x[..steps],
            &mut after_y[..steps],
            constants,
        );
        any_bad |= bad;
    }
    if !any_bad {
        return Assembly::Full;
    }
    let lock = first_lock(linkage, positions, angles, out);
    sanitize_after(out, lock.index);
    Assembly::Locked(lock)
}

/// The two parents' paths of a solve step.
#[derive(Clone, Copy)]
struct Parents<'a> {
    xi: &'a [f64],
    yi: &'a [f64],
    xj: &'a [f64],
    yj: &'a [f64],
}

/// Places one joint at every angle; returns whether it failed to assemble anywhere.
#[inline(always)]
fn place_kernel(p: Parents<'_>, xk: &mut [f64], yk: &mut [f64], c: StepConstants) -> bool {
    let n = xk.len();
    let (xi, yi, xj, yj) = (&p.xi[..n], &p.yi[..n], &p.xj[..n], &p.yj[..n]);
    let yk = &mut yk[..n];
    let half_q = 0.5 * (c.a2 - c.b2);
    let mut bad = false;
    for t in 0..n {
        let dx = xj[t] - xi[t];
        let dy = yj[t] - yi[t];
        let inv = 1.0 / (dx * dx + dy * dy);
        let a = 0.5 + half_q * inv;
        let h2 = c.a2 * inv - a * a;
        bad |= h2.is_nan() || h2 < 0.0;
        let h = c.side * h2.max(0.0).sqrt();
        xk[t] = xi[t] + a * dx - h * dy;
        yk[t] = yi[t] + a * dy + h * dx;
    }
    bad
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn place_avx2(p: Parents<'_>, xk: &mut [f64], yk: &mut [f64], c: StepConstants) -> bool {
    place_kernel(p, xk, yk, c)
}

/// Dispatches to the widest vector unit the CPU has. Only plain IEEE operations are used
/// (no fused multiply-add), so every path gives bit-identical results.
fn place(p: Parents<'_>, xk: &mut [f64], yk: &mut [f64], c: StepConstants) -> bool {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { place_avx2(p, xk, yk, c) };
    }
    place_kernel(p, xk, yk, c)
}

/// Finds the first angle (and joint) where assembly fails. Everything before the first
/// failing angle was computed from valid parents, so the earliest failure over all steps is
/// the true first lock.
fn first_lock(
    linkage: &Linkage,
    positions: &[[f64; 2]],
    angles: &CrankAngles,
    out: &Trajectories,
) -> Lock {
    let steps = out.steps;
    let mut best: Option<(usize, usize)> = None;
    for step in &linkage.steps {
        let c = step_constants(step, positions);
        let [_, i, j] = step.slots;
        let limit = best.map_or(steps, |(t, _)| t);
        for t in 0..limit {
            let dx = out.x[j * steps + t] - out.x[i * steps + t];
            let dy = out.y[j * steps + t] - out.y[i * steps + t];
            let inv = 1.0 / (dx * dx + dy * dy);
            let a = 0.5 + 0.5 * (c.a2 - c.b2) * inv;
            let h2 = c.a2 * inv - a * a;
            if h2.is_nan() || h2 < 0.0 {
                best = Some((t, step.joints[0]));
                break;
            }
        }
    }
    let (index, joint) = best.expect("a failing step was flagged");
    Lock {
        index,
        angle: angles.angles[index],
        joint,
    }
}

/// Replaces positions from `index` on with the last assembled configuration (or the first
/// computed one if the very first angle fails), so no NaN or meaningless value leaks out.
fn sanitize_after(out: &mut Trajectories, index: usize) {
    let steps = out.steps;
    for slot in 0..out.slot_of.len() {
        let base = slot * steps;
        let source = if index > 0 { base + index - 1 } else { base };
        let (hold_x, hold_y) = (out.x[source], out.y[source]);
        let (hold_x, hold_y) = if hold_x.is_finite() && hold_y.is_finite() {
            (hold_x, hold_y)
        } else {
            (0.0, 0.0)
        };
        out.x[base + index..base + steps].fill(hold_x);
        out.y[base + index..base + steps].fill(hold_y);
    }
}

/// Reverse sweep: given `dL/dX` of every joint at every angle in `adjoint` (consumed), adds
/// `dL/dpositions` to `gradient`. `out` must hold a full (non-locking) simulation of the
/// same linkage, positions and angles.
pub fn backward(
    linkage: &Linkage,
    positions: &[[f64; 2]],
    angles: &CrankAngles,
    out: &Trajectories,
    adjoint: &mut Adjoint,
    gradient: &mut [[f64; 2]],
) {
    let steps = out.steps;
    assert_eq!(adjoint.steps, steps, "adjoint was sized for other angles");
    assert_eq!(gradient.len(), linkage.joint_count);
    for step in linkage.steps.iter().rev() {
        let c = step_constants(step, positions);
        let [k, i, j] = step.slots;
        let parents = Parents {
            xi: &out.x[i * steps..(i + 1) * steps],
            yi: &out.y[i * steps..(i + 1) * steps],
            xj: &out.x[j * steps..(j + 1) * steps],
            yj: &out.y[j * steps..(j + 1) * steps],
        };
        let (below_x, above_x) = adjoint.x.split_at_mut(k * steps);
        let (below_y, above_y) = adjoint.y.split_at_mut(k * steps);
        let (axi, axj) = two_slots(below_x, i, j, steps);
        let (ayi, ayj) = two_slots(below_y, i, j, steps);
        unplace(
            parents,
            &above_x[..steps],
            &above_y[..steps],
            ParentAdjoints {
                axi,
                ayi,
                axj,
                ayj,
                a2_bar: &mut adjoint.a2_bar,
                b2_bar: &mut adjoint.b2_bar,
            },
            c,
        );
        let a2_bar = lane_sum(&adjoint.a2_bar);
        let b2_bar = lane_sum(&adjoint.b2_bar);
        let [jk, ji, jj] = step.joints;
        let (pk, pi, pj) = (positions[jk], positions[ji], positions[jj]);
        for d in 0..2 {
            let from_i = 2.0 * a2_bar * (pk[d] - pi[d]);
            let from_j = 2.0 * b2_bar * (pk[d] - pj[d]);
            gradient[jk][d] += from_i + from_j;
            gradient[ji][d] -= from_i;
            gradient[jj][d] -= from_j;
        }
    }

    // Crank tip: X = p + r (cos t, sin t), r = |tip - p|.
    let tip_slot = linkage.ground.len();
    let range = tip_slot * steps..(tip_slot + 1) * steps;
    let (gx, gy) = (&adjoint.x[range.clone()], &adjoint.y[range]);
    let sum_x = lane_sum(gx);
    let sum_y = lane_sum(gy);
    let radial = lane_dot2(gx, &angles.cos, gy, &angles.sin);
    let [px, py] = positions[linkage.pivot];
    let [tx, ty] = positions[linkage.tip];
    let radius = (tx - px).hypot(ty - py);
    let (ux, uy) = ((tx - px) / radius, (ty - py) / radius);
    gradient[linkage.tip][0] += radial * ux;
    gradient[linkage.tip][1] += radial * uy;
    gradient[linkage.pivot][0] += sum_x - radial * ux;
    gradient[linkage.pivot][1] += sum_y - radial * uy;

    for (slot, &joint) in linkage.ground.iter().enumerate() {
        let range = slot * steps..(slot + 1) * steps;
        gradient[joint][0] += lane_sum(&adjoint.x[range.clone()]);
        gradient[joint][1] += lane_sum(&adjoint.y[range]);
    }
}

/// Two distinct slots of a buffer, mutably.
fn two_slots(buffer: &mut [f64], a: usize, b: usize, steps: usize) -> (&mut [f64], &mut [f64]) {
    debug_assert_ne!(a, b);
    if a < b {
        let (low, high) = buffer.split_at_mut(b * steps);
        (&mut low[a * steps..(a + 1) * steps], &mut high[..steps])
    } else {
        let (low, high) = buffer.split_at_mut(a * steps);
        let (second, first) = (&mut low[b * steps..(b + 1) * steps], &mut high[..steps]);
        (first, second)
    }
}

struct ParentAdjoints<'a> {
    axi: &'a mut [f64],
    ayi: &'a mut [f64],
    axj: &'a mut [f64],
    ayj: &'a mut [f64],
    a2_bar: &'a mut [f64],
    b2_bar: &'a mut [f64],
}

const LANES: usize = 4;

/// Sum in a fixed lane order (vectorisable, deterministic).
fn lane_sum(values: &[f64]) -> f64 {
    let mut acc = [0.0; LANES];
    let chunks = values.chunks_exact(LANES);
    let rest = chunks.remainder();
    for chunk in chunks {
        for (lane, value) in acc.iter_mut().zip(chunk) {
            *lane += value;
        }
    }
    let mut total = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for v in rest {
        total += v;
    }
    total
}

/// `sum(a * b + c * d)` in a fixed lane order.
fn lane_dot2(a: &[f64], b: &[f64], c: &[f64], d: &[f64]) -> f64 {
    let n = a.len();
    let (b, c, d) = (&b[..n], &c[..n], &d[..n]);
    let mut acc = [0.0; LANES];
    let full = n - n % LANES;
    for base in (0..full).step_by(LANES) {
        for (lane, value) in acc.iter_mut().enumerate() {
            let t = base + lane;
            *value += a[t] * b[t] + c[t] * d[t];
        }
    }
    let mut total = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for t in full..n {
        total += a[t] * b[t] + c[t] * d[t];
    }
    total
}

/// Adjoint of [`place_kernel`] at every angle: pushes `dL/dX_k` to the parents and writes
/// the per-angle `dL/d|ik|^2` and `dL/d|jk|^2` into `a2_bar`, `b2_bar` (summed by the caller,
/// so this loop has no reduction and vectorises).
#[inline(always)]
fn unplace_kernel(
    p: Parents<'_>,
    gx: &[f64],
    gy: &[f64],
    out: ParentAdjoints<'_>,
    c: StepConstants,
) {
    let n = gx.len();
    let (xi, yi, xj, yj) = (&p.xi[..n], &p.yi[..n], &p.xj[..n], &p.yj[..n]);
    let gy = &gy[..n];
    let (axi, ayi) = (&mut out.axi[..n], &mut out.ayi[..n]);
    let (axj, ayj) = (&mut out.axj[..n], &mut out.ayj[..n]);
    let (a2_bar, b2_bar) = (&mut out.a2_bar[..n], &mut out.b2_bar[..n]);
    let half_q = 0.5 * (c.a2 - c.b2);
    for t in 0..n {
        let dx = xj[t] - xi[t];
        let dy = yj[t] - yi[t];
        let inv = 1.0 / (dx * dx + dy * dy);
        let a = 0.5 + half_q * inv;
        let h2 = c.a2 * inv - a * a;
        // At an exact singular configuration the derivative is unbounded; keep it finite.
        let h = h2.max(1e-300).sqrt();
        let (gxt, gyt) = (gx[t], gy[t]);
        let h_bar = c.side * (gyt * dx - gxt * dy);
        let half_over_h = 0.5 / h;
        let a_bar = gxt * dx + gyt * dy - h_bar * a * 2.0 * half_over_h;
        let inv_bar = a_bar * half_q + h_bar * c.a2 * half_over_h;
        let l2_bar2 = -2.0 * inv_bar * inv * inv;
        a2_bar[t] = (h_bar * half_over_h + 0.5 * a_bar) * inv;
        b2_bar[t] = -0.5 * a_bar * inv;
        let sh = c.side * h;
        let dbx = a * gxt + sh * gyt + l2_bar2 * dx;
        let dby = a * gyt - sh * gxt + l2_bar2 * dy;
        axi[t] += gxt - dbx;
        ayi[t] += gyt - dby;
        axj[t] += dbx;
        ayj[t] += dby;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn unplace_avx2(p: Parents<'_>, gx: &[f64], gy: &[f64], out: ParentAdjoints<'_>, c: StepConstants) {
    unplace_kernel(p, gx, gy, out, c)
}

fn unplace(p: Parents<'_>, gx: &[f64], gy: &[f64], out: ParentAdjoints<'_>, c: StepConstants) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { unplace_avx2(p, gx, gy, out, c) };
    }
    unplace_kernel(p, gx, gy, out, c)
}

/// Simulates, lets `loss` read the paths and write `dL/dX` into the adjoint, then runs the
/// reverse sweep. Returns the loss, or `None` (gradient untouched) if the mechanism locks.
/// `gradient` is overwritten.
pub fn value_and_gradient<F>(
    linkage: &Linkage,
    positions: &[[f64; 2]],
    angles: &CrankAngles,
    out: &mut Trajectories,
    adjoint: &mut Adjoint,
    gradient: &mut [[f64; 2]],
    loss: F,
) -> Option<f64>
where
    F: FnOnce(&Trajectories, &mut Adjoint) -> f64,
{
    if !simulate(linkage, positions, angles, out).is_full() {
        return None;
    }
    adjoint.reset(linkage, angles.len());
    let value = loss(out, adjoint);
    gradient.fill([0.0, 0.0]);
    backward(linkage, positions, angles, out, adjoint, gradient);
    Some(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotated_linspace_matches_direct_cosines_and_sines() {
        for (start, end, steps) in [
            (0.0, std::f64::consts::TAU, 2000),
            (-3.1, 2.9, 1000),
            (1.7, 1.7 + 1e-3, 180),
            (12.0, -7.0, 997),
            (0.4, 0.9, 2),
            (0.4, 0.9, 1),
            (0.4, 0.9, 0),
        ] {
            let direct = CrankAngles::linspace(start, end, steps);
            let rotated = CrankAngles::linspace_by_rotation(start, end, steps);
            assert_eq!(direct.angles, rotated.angles);
            assert_eq!(rotated.cos.len(), steps);
            for k in 0..steps {
                assert!(
                    (direct.cos[k] - rotated.cos[k]).abs() < 1e-14
                        && (direct.sin[k] - rotated.sin[k]).abs() < 1e-14,
                    "{start}..{end} in {steps}, angle {k}: {:?} vs {:?}",
                    (direct.cos[k], direct.sin[k]),
                    (rotated.cos[k], rotated.sin[k])
                );
            }
        }
    }
}
