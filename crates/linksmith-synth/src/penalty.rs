//! Smooth penalties that keep refinement inside the buildability constraints, with exact
//! gradients: a transmission-angle barrier on every dyad, a bound on the box that holds the
//! whole motion, a box for the fixed pivots and a shortest link length.
//!
//! Each term is zero inside its limit and grows as the square of the violation outside it
//! (continuous gradient, so BFGS keeps its curvature model). The limits sit a little inside
//! the hard constraints the final check enforces ([`Penalties::for_constraints`]), so refined
//! mechanisms end up on the safe side instead of on the boundary.
//!
//! Everything here is in the working frame (the target centred, unit RMS radius).

use linksmith_kin::{Adjoint, Linkage, Trajectories};

/// Penalty weights relative to the objective (Chamfer distance in units of the target's RMS
/// radius, about 0.01-0.05 for a good fit): large enough that a violation costs more than
/// any gain in fit.
///
/// The transmission terms are means over the crank samples, so a dyad that dips below the
/// limit over a short stretch of the turn (the optimiser draws sharp corners with
/// near-toggle positions) costs little at a weight of 1: on open letters half of the refined
/// candidates ended below the limit and were refused. A weight of 100 on the whole barrier
/// keeps them feasible but pushes every dyad out of the 3-degree zone and drags good fits
/// away (micp8 OD up 1.5-2x). So there are two barriers: a soft one from 3 degrees above the
/// limit at [`TRANSMISSION_WEIGHT`], and a hard one from half a degree above it whose weight
/// rises during stage 2 ([`HARD_TRANSMISSION_SCHEDULE`]; off in stage 1): the fit settles
/// first, then crossing the limit becomes expensive (at 1000, a dip 1 degree below a 15
/// degree limit over 1 % of the turn costs about 0.5) while the zone above it stays cheap.
pub const TRANSMISSION_WEIGHT: f64 = 1.0;
/// Weights of the hard transmission barrier in the three rounds of stage 2.
pub const HARD_TRANSMISSION_SCHEDULE: [f64; 3] = [10.0, 100.0, 1000.0];
const EXTENT_WEIGHT: f64 = 10.0;
const GROUND_WEIGHT: f64 = 100.0;
const LINK_WEIGHT: f64 = 100.0;
/// Temperature of the smooth maximum used for the motion's box (working frame).
const SOFTMAX_TEMPERATURE: f64 = 0.003;

/// The penalties of one problem (working frame). All off by default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Penalties {
    /// Dyads whose transmission cosine `|c|` exceeds this are pushed back gently (weight
    /// [`TRANSMISSION_WEIGHT`]).
    pub transmission_cos: Option<f64>,
    /// Dyads whose transmission cosine exceeds this, closer to the limit, are pushed back
    /// with `hard_transmission_weight` (see [`HARD_TRANSMISSION_SCHEDULE`]).
    pub hard_transmission_cos: Option<f64>,
    /// Weight of the hard barrier; 0 turns it off.
    pub hard_transmission_weight: f64,
    /// Largest box diagonal over the motion.
    pub max_extent: Option<f64>,
    /// `[x0, y0, x1, y1]` that every ground joint must lie in.
    pub ground_box: Option<[f64; 4]>,
    /// Shortest allowed link.
    pub min_link: Option<f64>,
    /// Factor on every term's weight: 1 by default and in stage 2, lighter in stage 1 (which
    /// then ranks its candidates mostly by fit; the pipeline's `STAGE1_PENALTY_SCALE`).
    pub scale: f64,
}

impl Default for Penalties {
    fn default() -> Self {
        Self {
            transmission_cos: None,
            hard_transmission_cos: None,
            hard_transmission_weight: 0.0,
            max_extent: None,
            ground_box: None,
            min_link: None,
            scale: 1.0,
        }
    }
}

impl Penalties {
    /// The penalties for hard limits (working frame): the soft transmission barrier starts 3
    /// degrees above the smallest transmission angle, the hard one half a degree above it (off
    /// until [`Penalties::with_hard_transmission_weight`]), the extent limit at 97 % of the allowed extent, the
    /// link limit 2 % above the shortest allowed link, the ground box 1 % of its size inside.
    pub fn for_constraints(
        min_transmission_deg: f64,
        max_extent: Option<f64>,
        ground_box: Option<[f64; 4]>,
        min_link: Option<f64>,
    ) -> Self {
        Self {
            transmission_cos: (min_transmission_deg > 0.0)
                .then(|| (min_transmission_deg + 3.0).min(89.0).to_radians().cos()),
            hard_transmission_cos: (min_transmission_deg > 0.0)
                .then(|| (min_transmission_deg + 0.5).min(89.0).to_radians().cos()),
            hard_transmission_weight: 0.0,
            max_extent: max_extent.map(|k| 0.97 * k),
            ground_box: ground_box.map(|[x0, y0, x1, y1]| {
                let (mx, my) = (0.01 * (x1 - x0), 0.01 * (y1 - y0));
                [x0 + mx, y0 + my, x1 - mx, y1 - my]
            }),
            min_link: min_link.map(|l| 1.02 * l),
            scale: 1.0,
        }
    }

    /// The same limits with every weight multiplied by `scale`.
    pub fn scaled(self, scale: f64) -> Self {
        Self { scale, ..self }
    }

    /// The same limits with the hard transmission barrier weighted `weight`.
    pub fn with_hard_transmission_weight(self, weight: f64) -> Self {
        Self {
            hard_transmission_weight: weight,
            ..self
        }
    }

    /// True when no term is active.
    pub fn is_empty(&self) -> bool {
        self.transmission_cos.is_none()
            && self.max_extent.is_none()
            && self.ground_box.is_none()
            && self.min_link.is_none()
    }

    /// The penalty of `positions` with their simulated `paths`. With `gradients`, adds
    /// `dP/dX(t)` to the adjoint (consumed by the reverse sweep) and the direct
    /// `dP/dpositions` (through link lengths and fixed pivots) to the position gradient.
    pub fn evaluate(
        &self,
        linkage: &Linkage,
        positions: &[[f64; 2]],
        edges: &[[usize; 2]],
        paths: &Trajectories,
        mut gradients: Option<(&mut Adjoint, &mut [[f64; 2]])>,
    ) -> f64 {
        if self.is_empty() {
            return 0.0;
        }
        let mut total = 0.0;
        let steps = paths.steps();
        // (cosine where the barrier starts, weight per sample, normalisation)
        let barriers: Vec<(f64, f64, f64)> = [
            (self.transmission_cos, self.scale * TRANSMISSION_WEIGHT),
            (
                self.hard_transmission_cos,
                self.scale * self.hard_transmission_weight,
            ),
        ]
        .into_iter()
        .filter_map(|(kappa, weight)| {
            let kappa = kappa.filter(|_| weight > 0.0)?;
            let norm = (1.0 - kappa * kappa).max(1e-12).powi(2);
            Some((kappa, weight / steps.max(1) as f64, norm))
        })
        .collect();
        if !barriers.is_empty() {
            // Most samples are inside every barrier: one comparison with the widest.
            let widest = barriers
                .iter()
                .map(|&(kappa, _, _)| kappa * kappa)
                .fold(f64::INFINITY, f64::min);
            for [k, i, j] in linkage.dyads() {
                let (pk, pi, pj) = (positions[k], positions[i], positions[j]);
                let a2 = (pk[0] - pi[0]).powi(2) + (pk[1] - pi[1]).powi(2);
                let b2 = (pk[0] - pj[0]).powi(2) + (pk[1] - pj[1]).powi(2);
                let ab = (a2 * b2).sqrt();
                let half_inv_ab = 0.5 / ab;
                let (xi, yi) = paths.path(i);
                let (xj, yj) = paths.path(j);
                let (xi, yi, xj, yj) = (&xi[..steps], &yi[..steps], &xj[..steps], &yj[..steps]);
                // Most dyads stay inside every barrier over the whole turn: a branch-free
                // pass finds the largest c^2 and skips them.
                if peak_cosine_squared(xi, yi, xj, yj, a2 + b2, half_inv_ab) <= widest {
                    continue;
                }
                let (mut a2_bar, mut b2_bar) = (0.0, 0.0);
                let mut adjoint_i = Vec::new();
                for t in 0..steps {
                    let (dx, dy) = (xj[t] - xi[t], yj[t] - yi[t]);
                    let c = (a2 + b2 - dx * dx - dy * dy) * half_inv_ab;
                    if c * c <= widest {
                        continue;
                    }
                    let mut c_bar = 0.0;
                    for &(kappa, weight, norm) in &barriers {
                        let excess = c * c - kappa * kappa;
                        if excess > 0.0 {
                            total += weight * excess * excess / norm;
                            c_bar += weight * 4.0 * excess * c / norm;
                        }
                    }
                    if c_bar == 0.0 {
                        continue;
                    }
                    if gradients.is_some() {
                        a2_bar += c_bar * (0.5 / ab - c / (2.0 * a2));
                        b2_bar += c_bar * (0.5 / ab - c / (2.0 * b2));
                        // dc/dX_j = -D / ab, dc/dX_i = D / ab.
                        adjoint_i.push((t, c_bar * dx / ab, c_bar * dy / ab));
                    }
                }
                if let Some((adjoint, direct)) = gradients.as_mut() {
                    {
                        let (ax, ay) = adjoint.joint_mut(i);
                        for &(t, gx, gy) in &adjoint_i {
                            ax[t] += gx;
                            ay[t] += gy;
                        }
                    }
                    let (ax, ay) = adjoint.joint_mut(j);
                    for &(t, gx, gy) in &adjoint_i {
                        ax[t] -= gx;
                        ay[t] -= gy;
                    }
                    for d in 0..2 {
                        let from_a = 2.0 * a2_bar * (pk[d] - pi[d]);
                        let from_b = 2.0 * b2_bar * (pk[d] - pj[d]);
                        direct[k][d] += from_a + from_b;
                        direct[i][d] -= from_a;
                        direct[j][d] -= from_b;
                    }
                }
            }
        }
        if let Some(limit) = self.max_extent {
            total += self.extent_term(limit, paths, gradients.as_mut().map(|(a, _)| &mut **a));
        }
        if let Some([x0, y0, x1, y1]) = self.ground_box {
            let ground_weight = self.scale * GROUND_WEIGHT;
            for (joint, p) in positions.iter().enumerate() {
                if !linkage.is_ground(joint) {
                    continue;
                }
                for (d, (low, high)) in [(x0, x1), (y0, y1)].into_iter().enumerate() {
                    let below = (low - p[d]).max(0.0);
                    let above = (p[d] - high).max(0.0);
                    total += ground_weight * (below * below + above * above);
                    if let Some((_, direct)) = gradients.as_mut() {
                        direct[joint][d] += ground_weight * 2.0 * (above - below);
                    }
                }
            }
        }
        if let Some(limit) = self.min_link {
            let link_weight = self.scale * LINK_WEIGHT;
            for &[a, b] in edges {
                let (pa, pb) = (positions[a], positions[b]);
                let (dx, dy) = (pb[0] - pa[0], pb[1] - pa[1]);
                let length = dx.hypot(dy);
                let short = limit - length;
                if short <= 0.0 {
                    continue;
                }
                total += link_weight * short * short;
                if let Some((_, direct)) = gradients.as_mut()
                    && length > 0.0
                {
                    let g = -link_weight * 2.0 * short / length;
                    direct[b][0] += g * dx;
                    direct[b][1] += g * dy;
                    direct[a][0] -= g * dx;
                    direct[a][1] -= g * dy;
                }
            }
        }
        total
    }

    /// `w (E - limit)^2` when the smooth box diagonal `E` of every joint over the motion
    /// exceeds `limit`.
    ///
    /// The smooth maximum is a log-sum-exp at temperature [`SOFTMAX_TEMPERATURE`]; values more
    /// than `CUTOFF` temperatures below the extreme weigh less than `e^-CUTOFF` and are left
    /// out, so only the few samples near each extreme cost an exponential. When even the
    /// largest possible smooth extent is within the limit, the term is skipped.
    fn extent_term(&self, limit: f64, paths: &Trajectories, adjoint: Option<&mut Adjoint>) -> f64 {
        const CUTOFF: f64 = 40.0;
        let weight = self.scale * EXTENT_WEIGHT;
        let tau = SOFTMAX_TEMPERATURE;
        let joints = paths.joint_count();
        // [max, min] per axis, over all joints and per joint.
        let mut extremes = [[f64::NEG_INFINITY; 2], [f64::INFINITY; 2]];
        let mut joint_extremes = Vec::with_capacity(joints);
        for joint in 0..joints {
            let (x, y) = paths.path(joint);
            let mut own = [[f64::NEG_INFINITY; 2], [f64::INFINITY; 2]];
            for (axis, values) in [x, y].into_iter().enumerate() {
                let (high, low) = max_and_min(values);
                own[0][axis] = high;
                own[1][axis] = low;
                extremes[0][axis] = extremes[0][axis].max(high);
                extremes[1][axis] = extremes[1][axis].min(low);
            }
            joint_extremes.push(own);
        }
        // The smooth extremes exceed the true ones by at most tau ln(count).
        let count = (joints * paths.steps()).max(1) as f64;
        let room = 2.0 * tau * count.ln();
        let widest =
            (extremes[0][0] - extremes[1][0] + room).hypot(extremes[0][1] - extremes[1][1] + room);
        if widest <= limit {
            return 0.0;
        }
        let window = CUTOFF * tau;
        // Which (joint, axis, side) come within the window of the overall extreme: only those
        // samples weigh anything (usually one or two joints per side).
        let near = |own: &[[f64; 2]; 2], axis: usize| {
            (
                own[0][axis] > extremes[0][axis] - window,
                own[1][axis] < extremes[1][axis] + window,
            )
        };
        let mut sums = [[0.0; 2]; 2];
        for (joint, own) in joint_extremes.iter().enumerate() {
            let (x, y) = paths.path(joint);
            for (axis, values) in [x, y].into_iter().enumerate() {
                let (near_high, near_low) = near(own, axis);
                let (high, low) = (extremes[0][axis], extremes[1][axis]);
                if near_high {
                    for &v in values {
                        if v > high - window {
                            sums[0][axis] += ((v - high) / tau).exp();
                        }
                    }
                }
                if near_low {
                    for &v in values {
                        if v < low + window {
                            sums[1][axis] += ((low - v) / tau).exp();
                        }
                    }
                }
            }
        }
        let mut soft = [[0.0; 2]; 2];
        for axis in 0..2 {
            soft[0][axis] = extremes[0][axis] + tau * sums[0][axis].ln();
            soft[1][axis] = extremes[1][axis] - tau * sums[1][axis].ln();
        }
        let width = [soft[0][0] - soft[1][0], soft[0][1] - soft[1][1]];
        let extent = width[0].hypot(width[1]);
        let excess = extent - limit;
        if excess <= 0.0 || extent <= 0.0 {
            return 0.0;
        }
        if let Some(adjoint) = adjoint {
            let e_bar = weight * 2.0 * excess;
            for (joint, own) in joint_extremes.iter().enumerate() {
                let (x, y) = paths.path(joint);
                let (ax, ay) = adjoint.joint_mut(joint);
                for (axis, (values, grads)) in [(x, ax), (y, ay)].into_iter().enumerate() {
                    let (near_high, near_low) = near(own, axis);
                    let w_bar = e_bar * width[axis] / extent;
                    let (high, low) = (extremes[0][axis], extremes[1][axis]);
                    if near_high {
                        for (v, g) in values.iter().zip(grads.iter_mut()) {
                            if *v > high - window {
                                *g += w_bar * ((v - high) / tau).exp() / sums[0][axis];
                            }
                        }
                    }
                    if near_low {
                        for (v, g) in values.iter().zip(grads.iter_mut()) {
                            if *v < low + window {
                                *g -= w_bar * ((low - v) / tau).exp() / sums[1][axis];
                            }
                        }
                    }
                }
            }
        }
        weight * excess * excess
    }
}

/// Lanes of the branch-free scans: independent running maxima that the compiler keeps in
/// vector registers (a single running maximum of floats is a serial chain it may not
/// reorder).
const LANES: usize = 4;

/// The largest `c^2` over the turn, `c = (sum_sq - |X_j - X_i|^2) half_inv_ab` the dyad's
/// transmission cosine.
fn peak_cosine_squared(
    xi: &[f64],
    yi: &[f64],
    xj: &[f64],
    yj: &[f64],
    sum_sq: f64,
    half_inv_ab: f64,
) -> f64 {
    let cosine_squared = |t: usize| {
        let (dx, dy) = (xj[t] - xi[t], yj[t] - yi[t]);
        let c = (sum_sq - dx * dx - dy * dy) * half_inv_ab;
        c * c
    };
    let steps = xi.len().min(yi.len()).min(xj.len()).min(yj.len());
    let whole = steps - steps % LANES;
    let mut peaks = [0.0_f64; LANES];
    for start in (0..whole).step_by(LANES) {
        for (lane, peak) in peaks.iter_mut().enumerate() {
            let c2 = cosine_squared(start + lane);
            *peak = if c2 > *peak { c2 } else { *peak };
        }
    }
    (whole..steps)
        .map(cosine_squared)
        .chain(peaks)
        .fold(0.0, f64::max)
}

/// `(max, min)` of `values` (no NaN; `(-inf, inf)` when empty).
fn max_and_min(values: &[f64]) -> (f64, f64) {
    let mut highs = [f64::NEG_INFINITY; LANES];
    let mut lows = [f64::INFINITY; LANES];
    let chunks = values.chunks_exact(LANES);
    let rest = chunks.remainder();
    for chunk in chunks {
        for lane in 0..LANES {
            let v = chunk[lane];
            highs[lane] = if v > highs[lane] { v } else { highs[lane] };
            lows[lane] = if v < lows[lane] { v } else { lows[lane] };
        }
    }
    let high = highs
        .iter()
        .chain(rest)
        .fold(f64::NEG_INFINITY, |a, &b| a.max(b));
    let low = lows
        .iter()
        .chain(rest)
        .fold(f64::INFINITY, |a, &b| a.min(b));
    (high, low)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wave(n: usize, phase: f64) -> Vec<f64> {
        (0..n)
            .map(|t| (0.37 * t as f64 + phase).sin() * (1.0 + 0.01 * t as f64))
            .collect()
    }

    #[test]
    fn lane_scans_match_plain_folds_at_every_length() {
        for n in 0..11 {
            let (xi, yi, xj, yj) = (wave(n, 0.0), wave(n, 1.0), wave(n, 2.0), wave(n, 3.0));
            let expected = (0..n)
                .map(|t| {
                    let (dx, dy) = (xj[t] - xi[t], yj[t] - yi[t]);
                    let c = (2.5 - dx * dx - dy * dy) * 0.4;
                    c * c
                })
                .fold(0.0, f64::max);
            assert_eq!(peak_cosine_squared(&xi, &yi, &xj, &yj, 2.5, 0.4), expected);
            let high = xi.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let low = xi.iter().copied().fold(f64::INFINITY, f64::min);
            assert_eq!(max_and_min(&xi), (high, low));
        }
    }
}
