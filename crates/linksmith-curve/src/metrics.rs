//! Curve metrics of the LInK paper: bi-directional Chamfer distance (CD) and ordered
//! distance (OD), their subgradients, and matching an open target against part of a closed
//! traced path.
//!
//! # Ordered distance
//! For equal-length curves `a` (the target) and `b` (the traced path), both `N` points,
//! `b'` is `b` itself or, when `reversed`, `b'[i] = b[N-1-i]`, and
//!
//! ```text
//! raw(shift, reversed) = (1/N) * sum_i |a[i] - b'[(i + shift) mod N]|^2
//! raw   = min over shift in 0..N and reversed in {false, true}
//! value = 2 * pi * raw        (the figure the paper reports: 2*pi/N * sum)
//! ```
//!
//! [`OrderedDistancePlan`] evaluates all `N` shifts of both directions at once with an FFT
//! circular cross-correlation, `N raw(s) = |a|^2 + |b|^2 - 2 Re sum_t conj(a_t) b'_{t+s}`
//! (points as complex numbers), in `O(N log N)`, then recomputes the winner directly so the
//! reported value carries no cancellation error. Open curves use
//! [`ordered_distance_open`]: ends matched, `shift = 0`, both directions.
//!
//! # Chamfer distance
//! `CD(a, b) = mean_{p in a} min_{q in b} |p - q| + mean_{q in b} min_{p in a} |p - q|`
//! (Euclidean, not squared), with nearest neighbours from a uniform grid ([`NearestGrid`]).

use std::f64::consts::PI;

use crate::correlation::{Complex64, Correlator, FftEngine};
use serde::Serialize;

use crate::error::{Error, Result};
use crate::preprocess::resample;

fn squared_distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    dx * dx + dy * dy
}

// ---------------------------------------------------------------------------------------
// Nearest neighbours and Chamfer distance
// ---------------------------------------------------------------------------------------

/// A uniform grid over a point set for exact nearest-neighbour queries (about two points
/// per cell). [`NearestGrid::rebuild`] reuses its buffers.
#[derive(Clone, Debug, Default)]
pub struct NearestGrid {
    points: Vec<[f64; 2]>,
    origin: [f64; 2],
    cell: f64,
    nx: usize,
    ny: usize,
    /// `cell_start[c]..cell_start[c + 1]` indexes `items` for cell `c = j * nx + i`.
    cell_start: Vec<u32>,
    items: Vec<u32>,
}

impl NearestGrid {
    /// Builds the grid over `points`.
    pub fn new(points: &[[f64; 2]]) -> Self {
        let mut grid = Self::default();
        grid.rebuild(points);
        grid
    }

    /// Rebuilds over new points, reusing the allocations.
    pub fn rebuild(&mut self, points: &[[f64; 2]]) {
        self.points.clear();
        self.points.extend_from_slice(points);
        let n = points.len().max(1);
        let (lo, hi) = crate::preprocess::bounding_box(points).unwrap_or(([0.0; 2], [0.0; 2]));
        let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
        // About two points per cell over the bounding box. (Cells sized to the spacing of
        // points along a curve were tried: queries far from the other curve then search
        // many rings, which made the 2000-point benchmark 4x slower.)
        let target_cells = (n as f64 / 2.0).max(1.0);
        let mut cell = if w > 0.0 && h > 0.0 {
            (w * h / target_cells).sqrt()
        } else {
            w.max(h) / target_cells
        };
        if !(cell.is_finite() && cell > 0.0) {
            cell = 1.0;
        }
        // Keep the cell count bounded for very elongated sets.
        let max_cells = 4 * n + 16;
        loop {
            let nx = (w / cell).floor() as usize + 1;
            let ny = (h / cell).floor() as usize + 1;
            if nx.saturating_mul(ny) <= max_cells {
                self.nx = nx;
                self.ny = ny;
                break;
            }
            cell *= 1.5;
        }
        self.origin = lo;
        self.cell = cell;
        let cells = self.nx * self.ny;
        self.cell_start.clear();
        self.cell_start.resize(cells + 1, 0);
        for &p in points {
            let c = self.cell_of(p);
            self.cell_start[c + 1] += 1;
        }
        for c in 0..cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.items.clear();
        self.items.resize(points.len(), 0);
        let mut fill: Vec<u32> = self.cell_start[..cells].to_vec();
        for (k, &p) in points.iter().enumerate() {
            let c = self.cell_of(p);
            self.items[fill[c] as usize] = k as u32;
            fill[c] += 1;
        }
    }

    fn axis_cell(&self, value: f64, origin: f64, count: usize) -> usize {
        let f = ((value - origin) / self.cell).floor();
        if f.is_nan() || f < 0.0 {
            0
        } else {
            (f as usize).min(count - 1)
        }
    }

    fn cell_of(&self, p: [f64; 2]) -> usize {
        let i = self.axis_cell(p[0], self.origin[0], self.nx);
        let j = self.axis_cell(p[1], self.origin[1], self.ny);
        j * self.nx + i
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the grid holds no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The nearest indexed point to `q`: `(index, squared distance)`; `None` when empty.
    pub fn nearest(&self, q: [f64; 2]) -> Option<(usize, f64)> {
        if self.points.is_empty() {
            return None;
        }
        let cx = self.axis_cell(q[0], self.origin[0], self.nx) as i64;
        let cy = self.axis_cell(q[1], self.origin[1], self.ny) as i64;
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        let margin = 1e-9 * self.cell;
        let mut best = (usize::MAX, f64::INFINITY);
        let mut r = 0i64;
        loop {
            let (x0, x1, y0, y1) = (cx - r, cx + r, cy - r, cy + r);
            for j in y0.max(0)..=y1.min(ny - 1) {
                let full_row = j == y0 || j == y1;
                let mut visit = |i: i64| {
                    let c = (j * nx + i) as usize;
                    let (s, e) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
                    for &k in &self.items[s..e] {
                        let d = squared_distance(q, self.points[k as usize]);
                        if d < best.1 || (d == best.1 && (k as usize) < best.0) {
                            best = (k as usize, d);
                        }
                    }
                };
                if full_row {
                    for i in x0.max(0)..=x1.min(nx - 1) {
                        visit(i);
                    }
                } else {
                    if x0 >= 0 {
                        visit(x0);
                    }
                    if x1 < nx && x1 != x0 {
                        visit(x1);
                    }
                }
            }
            // Lower bound on the distance to any point outside the searched block.
            let mut bound = f64::INFINITY;
            if x0 > 0 {
                bound = bound.min(q[0] - (self.origin[0] + x0 as f64 * self.cell));
            }
            if x1 < nx - 1 {
                bound = bound.min(self.origin[0] + (x1 + 1) as f64 * self.cell - q[0]);
            }
            if y0 > 0 {
                bound = bound.min(q[1] - (self.origin[1] + y0 as f64 * self.cell));
            }
            if y1 < ny - 1 {
                bound = bound.min(self.origin[1] + (y1 + 1) as f64 * self.cell - q[1]);
            }
            if bound == f64::INFINITY {
                break;
            }
            let bound = bound - margin;
            if bound > 0.0 && best.1 < bound * bound {
                break;
            }
            r += 1;
        }
        Some(best)
    }
}

/// Reusable grids for repeated Chamfer distances (no allocation once warmed up).
#[derive(Clone, Debug, Default)]
pub struct ChamferWorkspace {
    grid_a: NearestGrid,
    grid_b: NearestGrid,
}

impl ChamferWorkspace {
    /// An empty workspace.
    pub fn new() -> Self {
        Self::default()
    }

    /// [`chamfer_distance`] reusing this workspace.
    pub fn chamfer_distance(&mut self, a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
        if a.is_empty() || b.is_empty() {
            return f64::NAN;
        }
        self.grid_a.rebuild(a);
        self.grid_b.rebuild(b);
        one_way(a, &self.grid_b) + one_way(b, &self.grid_a)
    }

    /// [`chamfer_distance_grad`] reusing this workspace.
    pub fn chamfer_distance_grad(
        &mut self,
        target: &[[f64; 2]],
        path: &[[f64; 2]],
        grad_path: &mut [[f64; 2]],
    ) -> Result<f64> {
        if grad_path.len() != path.len() {
            return Err(Error::LengthMismatch {
                operation: "the Chamfer gradient buffer",
                left: path.len(),
                right: grad_path.len(),
            });
        }
        grad_path.fill([0.0; 2]);
        if target.is_empty() || path.is_empty() {
            return Ok(f64::NAN);
        }
        self.grid_a.rebuild(target);
        self.grid_b.rebuild(path);
        let mut total = 0.0;
        let wt = 1.0 / target.len() as f64;
        let mut sum = 0.0;
        for &t in target {
            if let Some((j, d2)) = self.grid_b.nearest(t) {
                let d = d2.sqrt();
                sum += d;
                if d > 0.0 {
                    let p = path[j];
                    grad_path[j][0] += wt * (p[0] - t[0]) / d;
                    grad_path[j][1] += wt * (p[1] - t[1]) / d;
                }
            }
        }
        total += sum * wt;
        let wp = 1.0 / path.len() as f64;
        let mut sum = 0.0;
        for (j, &p) in path.iter().enumerate() {
            if let Some((k, d2)) = self.grid_a.nearest(p) {
                let d = d2.sqrt();
                sum += d;
                if d > 0.0 {
                    let t = target[k];
                    grad_path[j][0] += wp * (p[0] - t[0]) / d;
                    grad_path[j][1] += wp * (p[1] - t[1]) / d;
                }
            }
        }
        total += sum * wp;
        Ok(total)
    }
}

fn one_way(from: &[[f64; 2]], to: &NearestGrid) -> f64 {
    let sum: f64 = from
        .iter()
        .map(|&p| to.nearest(p).map_or(f64::NAN, |(_, d2)| d2.sqrt()))
        .sum();
    sum / from.len() as f64
}

/// Bi-directional Chamfer distance (see the module docs), with grid nearest neighbours:
/// about `O(N)` for well-spread curves. `NaN` when either set is empty.
pub fn chamfer_distance(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    ChamferWorkspace::new().chamfer_distance(a, b)
}

/// [`chamfer_distance`] by brute force, `O(|a| |b|)`: the test oracle.
pub fn chamfer_distance_brute_force(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    if a.is_empty() || b.is_empty() {
        return f64::NAN;
    }
    let way = |from: &[[f64; 2]], to: &[[f64; 2]]| {
        from.iter()
            .map(|&p| {
                to.iter()
                    .map(|&q| squared_distance(p, q))
                    .fold(f64::INFINITY, f64::min)
                    .sqrt()
            })
            .sum::<f64>()
            / from.len() as f64
    };
    way(a, b) + way(b, a)
}

/// Chamfer distance and its subgradient with respect to the path points, written into
/// `grad_path` (same length as `path`). Each nearest-neighbour pair contributes
/// `(p - t) / |p - t|` weighted by `1/|target|` or `1/|path|`; coincident pairs contribute 0.
pub fn chamfer_distance_grad(
    target: &[[f64; 2]],
    path: &[[f64; 2]],
    grad_path: &mut [[f64; 2]],
) -> Result<f64> {
    ChamferWorkspace::new().chamfer_distance_grad(target, path, grad_path)
}

// ---------------------------------------------------------------------------------------
// Ordered distance
// ---------------------------------------------------------------------------------------

/// An ordered distance and the correspondence that achieves it (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OrderedDistance {
    /// `2 * pi * raw`: the figure the LInK paper reports.
    pub value: f64,
    /// Mean squared distance between corresponding points at the best correspondence.
    pub raw: f64,
    /// `a[i]` is matched with `b'[(i + shift) mod N]` (always 0 for open curves).
    pub shift: usize,
    /// Whether `b' = b` reversed, `b'[i] = b[N-1-i]`.
    pub reversed: bool,
}

impl OrderedDistance {
    fn from_raw(raw: f64, shift: usize, reversed: bool) -> Self {
        Self {
            value: 2.0 * PI * raw,
            raw,
            shift,
            reversed,
        }
    }

    /// The index of `b` matched with `a[i]` (for `n`-point curves).
    pub fn matched_index(&self, i: usize, n: usize) -> usize {
        matched_index(i, n, self.shift, self.reversed)
    }
}

fn matched_index(i: usize, n: usize, shift: usize, reversed: bool) -> usize {
    let k = (i + shift) % n;
    if reversed { n - 1 - k } else { k }
}

fn check_equal(operation: &'static str, a: usize, b: usize) -> Result<()> {
    if a != b {
        return Err(Error::LengthMismatch {
            operation,
            left: a,
            right: b,
        });
    }
    if a == 0 {
        return Err(Error::InvalidArgument {
            name: "number of points",
            value: "0".into(),
            reason: "curves must not be empty",
        });
    }
    Ok(())
}

/// `raw(shift, reversed)` for one correspondence, computed directly in `O(N)`.
pub fn ordered_distance_raw_at(
    a: &[[f64; 2]],
    b: &[[f64; 2]],
    shift: usize,
    reversed: bool,
) -> Result<f64> {
    check_equal("the ordered distance", a.len(), b.len())?;
    let n = a.len();
    let sum: f64 = a
        .iter()
        .enumerate()
        .map(|(i, &p)| squared_distance(p, b[matched_index(i, n, shift, reversed)]))
        .sum();
    Ok(sum / n as f64)
}

/// Ordered distance over all cyclic shifts and both directions by brute force, `O(N^2)`:
/// the test oracle for [`OrderedDistancePlan`]. Ties go to the first found (forward before
/// reversed, smaller shifts first).
pub fn ordered_distance_brute_force(a: &[[f64; 2]], b: &[[f64; 2]]) -> Result<OrderedDistance> {
    check_equal("the ordered distance", a.len(), b.len())?;
    let mut best = OrderedDistance::from_raw(f64::INFINITY, 0, false);
    for reversed in [false, true] {
        for shift in 0..a.len() {
            let raw = ordered_distance_raw_at(a, b, shift, reversed)?;
            if raw < best.raw {
                best = OrderedDistance::from_raw(raw, shift, reversed);
            }
        }
    }
    Ok(best)
}

/// Ordered distance of closed curves (all cyclic shifts, both directions) via FFT; builds
/// a plan each call, so loops should keep an [`OrderedDistancePlan`] instead.
pub fn ordered_distance(a: &[[f64; 2]], b: &[[f64; 2]]) -> Result<OrderedDistance> {
    check_equal("the ordered distance", a.len(), b.len())?;
    OrderedDistancePlan::new(a.len())?.ordered_distance(a, b)
}

/// Ordered distance of open curves: ends matched (`a[i]` with `b[i]`, or with `b[N-1-i]`
/// when `reversed`), the better of the two directions, same `2 * pi` convention.
pub fn ordered_distance_open(a: &[[f64; 2]], b: &[[f64; 2]]) -> Result<OrderedDistance> {
    let forward = ordered_distance_raw_at(a, b, 0, false)?;
    let backward = ordered_distance_raw_at(a, b, 0, true)?;
    Ok(if backward < forward {
        OrderedDistance::from_raw(backward, 0, true)
    } else {
        OrderedDistance::from_raw(forward, 0, false)
    })
}

/// `raw(shift, reversed)` and its gradient with respect to the path points `b` at that fixed
/// correspondence: `d raw / d b[j] = (2/N) (b[j] - a[i])` for the `i` matched with `j`.
/// With the argmin correspondence of [`OrderedDistancePlan::ordered_distance`] (or of
/// [`ordered_distance_open`], shift 0) this is a subgradient of the ordered distance; multiply
/// by `2 * pi` for the reported value's gradient.
pub fn ordered_distance_raw_grad(
    a: &[[f64; 2]],
    b: &[[f64; 2]],
    shift: usize,
    reversed: bool,
    grad_b: &mut [[f64; 2]],
) -> Result<f64> {
    check_equal("the ordered distance", a.len(), b.len())?;
    check_equal(
        "the ordered-distance gradient buffer",
        b.len(),
        grad_b.len(),
    )?;
    let n = a.len();
    let w = 2.0 / n as f64;
    let mut sum = 0.0;
    for (i, &p) in a.iter().enumerate() {
        let j = matched_index(i, n, shift, reversed);
        let q = b[j];
        sum += squared_distance(p, q);
        grad_b[j] = [w * (q[0] - p[0]), w * (q[1] - p[1])];
    }
    Ok(sum / n as f64)
}

/// FFT plans and buffers for ordered distances of `N`-point curves; reuse it across calls
/// (no allocation per call).
pub struct OrderedDistancePlan {
    n: usize,
    fft: Correlator,
    pub(crate) spectrum_a: Vec<Complex64>,
    pub(crate) spectrum_b: Vec<Complex64>,
    pub(crate) correlation: Vec<Complex64>,
    /// `exp(2 pi i k / N)`.
    twiddle: Vec<Complex64>,
}

impl std::fmt::Debug for OrderedDistancePlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OrderedDistancePlan")
            .field("n", &self.n)
            .finish_non_exhaustive()
    }
}

impl OrderedDistancePlan {
    /// Plans for `n`-point curves (`n >= 1`).
    pub fn new(n: usize) -> Result<Self> {
        if n == 0 {
            return Err(Error::InvalidArgument {
                name: "number of points",
                value: "0".into(),
                reason: "an ordered-distance plan needs at least one point",
            });
        }
        let zero = Complex64::new(0.0, 0.0);
        let twiddle = (0..n)
            .map(|k| Complex64::from_polar(1.0, 2.0 * PI * k as f64 / n as f64))
            .collect();
        Ok(Self {
            n,
            fft: Correlator::new(n),
            spectrum_a: vec![zero; n],
            spectrum_b: vec![zero; n],
            correlation: vec![zero; n],
            twiddle,
        })
    }

    /// The number of points this plan is for.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false: a plan has at least one point.
    pub fn is_empty(&self) -> bool {
        false
    }

    fn check(&self, a: &[[f64; 2]], b: &[[f64; 2]]) -> Result<()> {
        check_equal("the ordered distance", a.len(), b.len())?;
        check_equal("this ordered-distance plan", a.len(), self.n)
    }

    /// Loads `a - ca` and `b - cb` (as complex numbers) and transforms both.
    pub(crate) fn load(&mut self, a: &[[f64; 2]], ca: [f64; 2], b: &[[f64; 2]], cb: [f64; 2]) {
        for (z, p) in self.spectrum_a.iter_mut().zip(a) {
            *z = Complex64::new(p[0] - ca[0], p[1] - ca[1]);
        }
        for (z, p) in self.spectrum_b.iter_mut().zip(b) {
            *z = Complex64::new(p[0] - cb[0], p[1] - cb[1]);
        }
        self.fft.forward(&mut self.spectrum_a);
        self.fft.forward(&mut self.spectrum_b);
    }

    /// After [`Self::load`]: `correlation[s] = sum_t conj(a~_t) b'_{(t+s) mod N}`, where
    /// `a~ = conj(a)` (y mirrored) when `mirrored`, else `a`, and `b'` is `b` or reversed.
    pub(crate) fn correlate(&mut self, reversed: bool, mirrored: bool) {
        let n = self.n;
        for k in 0..n {
            let minus_k = (n - k) % n;
            // conj(FFT(a~))[k]: conj(A[k]), or A[-k] when a~ = conj(a).
            let a = if mirrored {
                self.spectrum_a[minus_k]
            } else {
                self.spectrum_a[k].conj()
            };
            // FFT(b')[k]: B[k], or exp(2 pi i k / N) B[-k] for the reversal b'[i] = b[N-1-i].
            let b = if reversed {
                self.twiddle[k] * self.spectrum_b[minus_k]
            } else {
                self.spectrum_b[k]
            };
            self.correlation[k] = a * b;
        }
        self.fft.inverse(&mut self.correlation);
        let scale = 1.0 / n as f64;
        for z in &mut self.correlation {
            *z *= scale;
        }
    }

    /// `raw(shift, reversed)` for every shift, written into `out` (length `N`), via FFT.
    /// Values carry rounding of order `1e-16 * mean |p|^2`.
    pub fn all_shifts(
        &mut self,
        a: &[[f64; 2]],
        b: &[[f64; 2]],
        reversed: bool,
        out: &mut [f64],
    ) -> Result<()> {
        self.check(a, b)?;
        check_equal("the per-shift output buffer", out.len(), self.n)?;
        self.load(a, [0.0; 2], b, [0.0; 2]);
        let energy = energy(a) + energy(b);
        self.correlate(reversed, false);
        let inv_n = 1.0 / self.n as f64;
        for (o, c) in out.iter_mut().zip(&self.correlation) {
            *o = ((energy - 2.0 * c.re) * inv_n).max(0.0);
        }
        Ok(())
    }

    /// Ordered distance over all cyclic shifts and both directions (see the module docs).
    /// The argmin is found by FFT; its `raw` is then recomputed directly.
    pub fn ordered_distance(&mut self, a: &[[f64; 2]], b: &[[f64; 2]]) -> Result<OrderedDistance> {
        self.check(a, b)?;
        // Centring both curves first changes no value (the means are shift invariant) but
        // keeps the FFT's cancellation error small for curves far from the origin.
        let ca = crate::preprocess::centroid(a);
        let cb = crate::preprocess::centroid(b);
        self.load(a, ca, b, cb);
        let mean_offset = squared_distance(ca, cb) * self.n as f64;
        let energy = centred_energy(a, ca) + centred_energy(b, cb) + mean_offset;
        let mut best = (f64::INFINITY, 0usize, false);
        for reversed in [false, true] {
            self.correlate(reversed, false);
            for (s, c) in self.correlation.iter().enumerate() {
                let value = energy - 2.0 * c.re;
                if value < best.0 {
                    best = (value, s, reversed);
                }
            }
        }
        let raw = ordered_distance_raw_at(a, b, best.1, best.2)?;
        Ok(OrderedDistance::from_raw(raw, best.1, best.2))
    }

    /// [`Self::ordered_distance`] plus the raw gradient with respect to `b` at the argmin
    /// correspondence (see [`ordered_distance_raw_grad`]).
    pub fn ordered_distance_grad(
        &mut self,
        a: &[[f64; 2]],
        b: &[[f64; 2]],
        grad_b: &mut [[f64; 2]],
    ) -> Result<OrderedDistance> {
        let od = self.ordered_distance(a, b)?;
        ordered_distance_raw_grad(a, b, od.shift, od.reversed, grad_b)?;
        Ok(od)
    }
}

fn energy(points: &[[f64; 2]]) -> f64 {
    points.iter().map(|p| p[0] * p[0] + p[1] * p[1]).sum()
}

fn centred_energy(points: &[[f64; 2]], c: [f64; 2]) -> f64 {
    points.iter().map(|&p| squared_distance(p, c)).sum()
}

// ---------------------------------------------------------------------------------------
// Open target against part of a closed path
// ---------------------------------------------------------------------------------------

/// The shortest sub-arc [`best_sub_arc`] accepts, as a fraction of the loop (it resamples the
/// loop to about `M / fraction` points).
pub const MIN_LENGTH_FRACTION: f64 = 1e-3;

/// Options of [`best_sub_arc`].
#[derive(Clone, Debug, PartialEq)]
pub struct SubArcOptions {
    /// Sub-arc lengths tried, as fractions of the closed path's arc length, each in
    /// `[MIN_LENGTH_FRACTION, 1]`. Default: 0.10, 0.15, ..., 1.00 (19 values).
    pub length_fractions: Vec<f64>,
    /// Refinement rounds after the grid: each tries 10 lengths around the best so far at a
    /// fifth of the previous spacing (the first spacing is the grid's smallest gap, or 0.05).
    /// Default 2 (final resolution 0.002 with the default grid).
    pub refinements: usize,
}

impl Default for SubArcOptions {
    fn default() -> Self {
        Self {
            length_fractions: (2..=20).map(|k| k as f64 * 0.05).collect(),
            refinements: 2,
        }
    }
}

/// The sub-arc of a closed path that best matches an open target; see [`best_sub_arc`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SubArcMatch {
    /// Arc-length position (fraction of the loop from `path[0]`, in the path's own
    /// direction) of the sub-arc point matched with `target[0]`.
    pub start_fraction: f64,
    /// Length of the sub-arc as a fraction of the loop: `(M - 1) / loop_points`.
    pub length_fraction: f64,
    /// Whether the sub-arc runs against the path's direction (decreasing arc length).
    pub reversed: bool,
    /// Points the loop was resampled to for this length.
    pub loop_points: usize,
    /// Index in that resampling of the point matched with `target[0]`.
    pub start_index: usize,
    /// Ends-matched ordered distance (`2 * pi * od_raw`) of the target against the sub-arc.
    pub od: f64,
    /// Mean squared distance of corresponding points.
    pub od_raw: f64,
    /// Chamfer distance of the target against the sub-arc points.
    pub cd: f64,
    /// The sub-arc's `M` points, `points[i]` matched with `target[i]`.
    pub points: Vec<[f64; 2]>,
}

/// The loop `samples` (`k` points) as complex numbers about `centre`, forwards or, when
/// `reversed`, backwards from the same first point: the sequence both sub-arc searches slide
/// their windows along.
fn loop_sequence(samples: &[[f64; 2]], centre: [f64; 2], reversed: bool) -> Vec<Complex64> {
    let k = samples.len();
    (0..k)
        .map(|j| {
            let p = samples[if reversed { (k - j) % k } else { j }];
            Complex64::new(p[0] - centre[0], p[1] - centre[1])
        })
        .collect()
}

/// The `m` points of the window starting at `start` of `path` resampled closed to `k`
/// points (backwards when `reversed`), and the index of its first point in the forward
/// resampling.
pub(crate) fn loop_window(
    path: &[[f64; 2]],
    k: usize,
    start: usize,
    reversed: bool,
    m: usize,
) -> (Vec<[f64; 2]>, usize) {
    let samples = resample(path, k, true);
    let points = (0..m)
        .map(|i| {
            let j = (start + i) % k;
            samples[if reversed { (k - j) % k } else { j }]
        })
        .collect();
    let first = if reversed { (k - start) % k } else { start };
    (points, first)
}

/// Best window for one loop resolution `k`: `(raw, start, reversed)`.
fn score_windows(
    engine: &mut FftEngine,
    target: &[[f64; 2]],
    centre: [f64; 2],
    path: &[[f64; 2]],
    k: usize,
) -> (f64, usize, bool) {
    let m = target.len();
    let samples = resample(path, k, true);
    let mut fft = engine.correlator(k);
    let zero = Complex64::new(0.0, 0.0);
    // Centre on the target's mean to keep cancellation small.
    let mut za = vec![zero; k];
    for (z, p) in za.iter_mut().zip(target) {
        *z = Complex64::new(p[0] - centre[0], p[1] - centre[1]);
    }
    let energy_a: f64 = za.iter().map(|z| z.norm_sqr()).sum();
    fft.forward(&mut za);
    let mut best = (f64::INFINITY, 0, false);
    for reversed in [false, true] {
        let seq = loop_sequence(&samples, centre, reversed);
        // Window energies: prefix sums over the sequence repeated twice.
        let mut prefix = Vec::with_capacity(2 * k + 1);
        prefix.push(0.0);
        for j in 0..2 * k {
            let last = prefix[j];
            prefix.push(last + seq[j % k].norm_sqr());
        }
        let mut zb = seq;
        fft.forward(&mut zb);
        fft.correlate_spectra(&za, &mut zb);
        let inv_k = 1.0 / k as f64;
        for (s, c) in zb.iter().enumerate() {
            let window = prefix[s + m] - prefix[s];
            let raw = (energy_a + window - 2.0 * c.re * inv_k) / m as f64;
            if raw < best.0 {
                best = (raw, s, reversed);
            }
        }
    }
    best
}

/// Finds the sub-arc of the closed `path` that best matches the open `target` (its `M`
/// points should be equidistant along its arc length) under the ends-matched ordered
/// distance.
///
/// For each length fraction `f` the loop is resampled closed to `K = max(round((M-1)/f), M)`
/// equidistant points, so `M` consecutive samples (indices taken mod `K`) span `(M-1)/K` of
/// the loop and are themselves an equidistant resampling of that sub-arc. The OD of the
/// target against the window starting at every one of the `K` samples, in both directions,
/// comes from one zero-padded FFT cross-correlation plus prefix sums of window energies:
/// `O(K log K)` per length. Lengths: the grid of `options`, then
/// [`SubArcOptions::refinements`] finer rounds around the best. The best window is then
/// rescored directly (OD and CD).
pub fn best_sub_arc(
    target: &[[f64; 2]],
    path: &[[f64; 2]],
    options: &SubArcOptions,
) -> Result<SubArcMatch> {
    let m = target.len();
    check_sub_arc_inputs(m, path.len(), options)?;
    let mut engine = FftEngine::new();
    let centre = crate::preprocess::centroid(target);
    let (k, s, reversed) = search_lengths(m, options, |k| {
        score_windows(&mut engine, target, centre, path, k)
    });
    let (points, start_index) = loop_window(path, k, s, reversed, m);
    let od_raw = ordered_distance_raw_at(target, &points, 0, false)?;
    Ok(SubArcMatch {
        start_fraction: start_index as f64 / k as f64,
        length_fraction: (m - 1) as f64 / k as f64,
        reversed,
        loop_points: k,
        start_index,
        od: 2.0 * PI * od_raw,
        od_raw,
        cd: chamfer_distance(target, &points),
        points,
    })
}

/// The errors [`best_sub_arc`] and [`crate::register_sub_arc`] report for their inputs.
pub(crate) fn check_sub_arc_inputs(
    m: usize,
    path_len: usize,
    options: &SubArcOptions,
) -> Result<()> {
    if m < 2 || path_len < 2 {
        return Err(Error::InvalidArgument {
            name: "number of points",
            value: format!("{m} (target), {path_len} (path)"),
            reason: "sub-arc matching needs at least 2 points in each curve",
        });
    }
    if options.length_fractions.is_empty() {
        return Err(Error::InvalidArgument {
            name: "length_fractions",
            value: "[]".into(),
            reason: "give at least one length fraction",
        });
    }
    for &f in &options.length_fractions {
        if !(MIN_LENGTH_FRACTION..=1.0).contains(&f) {
            return Err(Error::InvalidArgument {
                name: "length fraction",
                value: format!("{f}"),
                reason: "must be in [0.001, 1]",
            });
        }
    }
    Ok(())
}

/// The sub-arc length search shared by [`best_sub_arc`] and [`crate::register_sub_arc`]:
/// every length of the grid, then [`SubArcOptions::refinements`] rounds of 10 lengths around
/// the best at a fifth of the previous spacing. `score(k)` gives the best window
/// `(score, start, reversed)` of the loop resampled to `k` points (lower is better); the
/// result is the winning `(k, start, reversed)`.
pub(crate) fn search_lengths(
    m: usize,
    options: &SubArcOptions,
    mut score: impl FnMut(usize) -> (f64, usize, bool),
) -> (usize, usize, bool) {
    let loop_points = |f: f64| (((m - 1) as f64 / f).round() as usize).max(m);
    // (score, fraction, K, start, reversed)
    let mut best = (f64::INFINITY, 1.0, m, 0usize, false);
    let mut tried = std::collections::HashSet::new();
    let mut consider = |f: f64, best: &mut (f64, f64, usize, usize, bool)| {
        let k = loop_points(f);
        if tried.insert(k) {
            let (value, s, reversed) = score(k);
            if value < best.0 {
                *best = (value, f, k, s, reversed);
            }
        }
    };
    for &f in &options.length_fractions {
        consider(f, &mut best);
    }
    let mut sorted = options.length_fractions.clone();
    sorted.sort_by(f64::total_cmp);
    let mut spacing = sorted
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|&d| d > 0.0)
        .fold(f64::INFINITY, f64::min);
    if !spacing.is_finite() {
        spacing = 0.05;
    }
    for _ in 0..options.refinements {
        spacing /= 5.0;
        let centre_fraction = best.1;
        for step in -5i32..=5 {
            let f = centre_fraction + step as f64 * spacing;
            if (MIN_LENGTH_FRACTION..=1.0).contains(&f) && step != 0 {
                consider(f, &mut best);
            }
        }
    }
    (best.2, best.3, best.4)
}

/// Best window for one loop resolution `k` when the target may be moved by any similarity
/// (rotated, scaled, shifted, and mirrored when `mirrors` holds `true`): `(residual, start,
/// reversed, mirrored)`, the residual being the mean squared distance after the best fit
/// measured in the *target's* units, so windows of any size compare fairly.
///
/// With the target centred (`z`, energy `E_z`) and a window `w` of `M` samples (sum `S`,
/// energy `E_w`), the best fit `w ~ a z + b` leaves `E_w - |S|^2/M - |C|^2/E_z` in the
/// window's units, `C = sum conj(z_i) w_i` (one FFT cross-correlation gives every window's
/// `C`); dividing by `|a|^2 = |C|^2/E_z^2` gives it in the target's units.
pub(crate) fn score_windows_similarity(
    engine: &mut FftEngine,
    target: &[[f64; 2]],
    path: &[[f64; 2]],
    k: usize,
    mirrors: &[bool],
) -> (f64, usize, bool, bool) {
    let m = target.len();
    let centre = crate::preprocess::centroid(target);
    let samples = resample(path, k, true);
    let path_centre = crate::preprocess::centroid(&samples);
    let mut fft = engine.correlator(k);
    let zero = Complex64::new(0.0, 0.0);
    let energy_z: f64 = target
        .iter()
        .map(|p| (p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2))
        .sum();
    let transformed: Vec<(bool, Vec<Complex64>)> = mirrors
        .iter()
        .map(|&mirrored| {
            let mut z = vec![zero; k];
            for (z, p) in z.iter_mut().zip(target) {
                let y = p[1] - centre[1];
                *z = Complex64::new(p[0] - centre[0], if mirrored { -y } else { y });
            }
            fft.forward(&mut z);
            (mirrored, z)
        })
        .collect();
    let inv_k = 1.0 / k as f64;
    let mut best = (f64::INFINITY, 0, false, false);
    for reversed in [false, true] {
        let seq = loop_sequence(&samples, path_centre, reversed);
        let mut sums = Vec::with_capacity(2 * k + 1);
        let mut energies = Vec::with_capacity(2 * k + 1);
        sums.push(zero);
        energies.push(0.0);
        for j in 0..2 * k {
            sums.push(sums[j] + seq[j % k]);
            energies.push(energies[j] + seq[j % k].norm_sqr());
        }
        let mut spectrum = seq;
        fft.forward(&mut spectrum);
        for (mirrored, z) in &transformed {
            let mut correlation = spectrum.clone();
            fft.correlate_spectra(z, &mut correlation);
            for (s, c) in correlation.iter().enumerate() {
                let c2 = (c * inv_k).norm_sqr();
                if c2 <= 0.0 {
                    continue;
                }
                let sum = sums[s + m] - sums[s];
                let centred = energies[s + m] - energies[s] - sum.norm_sqr() / m as f64;
                let left = (centred - c2 / energy_z).max(0.0);
                let residual = left * energy_z * energy_z / c2 / m as f64;
                if residual < best.0 {
                    best = (residual, s, reversed, *mirrored);
                }
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preprocess::{ellipse, partial, resample};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_curve(rng: &mut ChaCha8Rng, n: usize) -> Vec<[f64; 2]> {
        (0..n)
            .map(|_| [rng.random_range(-2.0..2.0), rng.random_range(-1.0..3.0)])
            .collect()
    }

    #[test]
    fn grid_nearest_matches_brute_force_including_far_queries() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for n in [1, 2, 5, 50, 500] {
            let pts = random_curve(&mut rng, n);
            let grid = NearestGrid::new(&pts);
            for _ in 0..200 {
                let q = [rng.random_range(-8.0..8.0), rng.random_range(-8.0..8.0)];
                let (_, d) = grid.nearest(q).unwrap();
                let brute = pts
                    .iter()
                    .map(|&p| squared_distance(p, q))
                    .fold(f64::INFINITY, f64::min);
                assert_eq!(d, brute);
            }
        }
        // Degenerate sets: collinear and coincident.
        let line: Vec<[f64; 2]> = (0..100).map(|i| [i as f64, 0.0]).collect();
        assert_eq!(NearestGrid::new(&line).nearest([50.2, 3.0]).unwrap().0, 50);
        let same = vec![[1.0, 1.0]; 10];
        assert!(NearestGrid::new(&same).nearest([0.0, 0.0]).is_some());
        assert!(NearestGrid::new(&[]).nearest([0.0, 0.0]).is_none());
    }

    #[test]
    fn chamfer_known_value() {
        let a = [[0.0, 0.0], [1.0, 0.0]];
        let b = [[0.0, 1.0]];
        // a->b: (1 + sqrt 2)/2; b->a: 1.
        let expected = (1.0 + 2f64.sqrt()) / 2.0 + 1.0;
        assert!((chamfer_distance(&a, &b) - expected).abs() < 1e-15);
        assert!((chamfer_distance_brute_force(&a, &b) - expected).abs() < 1e-15);
        assert!(chamfer_distance(&[], &b).is_nan());
    }

    #[test]
    fn ordered_distance_known_shift_and_direction() {
        let a = ellipse(64, 2.0, 1.0);
        // b[j] = a[(j + 5) % 64] reversed.
        let mut b: Vec<[f64; 2]> = (0..64).map(|j| a[(j + 5) % 64]).collect();
        b.reverse();
        let od = ordered_distance(&a, &b).unwrap();
        assert!(od.raw < 1e-20, "{od:?}");
        assert!(od.reversed);
        for i in 0..64 {
            assert_eq!(b[od.matched_index(i, 64)], a[i]);
        }
        let brute = ordered_distance_brute_force(&a, &b).unwrap();
        assert_eq!((brute.shift, brute.reversed), (od.shift, od.reversed));
        assert!(matches!(
            ordered_distance(&a, &b[..10]),
            Err(Error::LengthMismatch { .. })
        ));
    }

    #[test]
    fn all_shifts_matches_direct() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let a = random_curve(&mut rng, 37);
        let b = random_curve(&mut rng, 37);
        let mut plan = OrderedDistancePlan::new(37).unwrap();
        let mut out = vec![0.0; 37];
        for reversed in [false, true] {
            plan.all_shifts(&a, &b, reversed, &mut out).unwrap();
            for (s, v) in out.iter().enumerate() {
                let direct = ordered_distance_raw_at(&a, &b, s, reversed).unwrap();
                assert!((v - direct).abs() < 1e-12, "{s} {v} {direct}");
            }
        }
    }

    #[test]
    fn open_ordered_distance_matches_ends() {
        let a: Vec<[f64; 2]> = (0..10).map(|i| [i as f64, 0.0]).collect();
        let b: Vec<[f64; 2]> = a.iter().rev().map(|p| [p[0], 0.5]).collect();
        let od = ordered_distance_open(&a, &b).unwrap();
        assert!(od.reversed && od.shift == 0);
        assert!((od.raw - 0.25).abs() < 1e-15);
        assert!((od.value - 2.0 * PI * 0.25).abs() < 1e-15);
    }

    #[test]
    fn sub_arc_finds_the_cut_part() {
        let loop_ = resample(&ellipse(400, 2.0, 1.0), 400, true);
        // The target: 30% of the loop starting at 20%, traversed backwards.
        let mut arc = resample(&partial(&loop_, 0.2, 0.3, true).unwrap(), 300, false);
        arc.reverse();
        let found = best_sub_arc(&arc, &loop_, &SubArcOptions::default()).unwrap();
        assert!((found.length_fraction - 0.3).abs() < 0.003, "{found:?}");
        assert!(found.reversed);
        assert!(
            (found.start_fraction - 0.5).abs() < 0.01,
            "{}",
            found.start_fraction
        );
        assert!(found.od < 1e-3, "{}", found.od);
        assert!(found.cd < 1e-2);
    }

    #[test]
    fn gradients_match_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let target = random_curve(&mut rng, 40);
        let path = random_curve(&mut rng, 40);
        let mut grad = vec![[0.0; 2]; 40];
        chamfer_distance_grad(&target, &path, &mut grad).unwrap();
        let h = 1e-6;
        for j in 0..40 {
            for c in 0..2 {
                let mut plus = path.clone();
                plus[j][c] += h;
                let mut minus = path.clone();
                minus[j][c] -= h;
                let fd = (chamfer_distance(&target, &plus) - chamfer_distance(&target, &minus))
                    / (2.0 * h);
                assert!(
                    (fd - grad[j][c]).abs() < 1e-6,
                    "cd {j} {c}: {fd} vs {}",
                    grad[j][c]
                );
            }
        }
        let od = ordered_distance(&target, &path).unwrap();
        let raw =
            ordered_distance_raw_grad(&target, &path, od.shift, od.reversed, &mut grad).unwrap();
        assert!((raw - od.raw).abs() < 1e-12);
        for j in 0..40 {
            for c in 0..2 {
                let mut plus = path.clone();
                plus[j][c] += h;
                let mut minus = path.clone();
                minus[j][c] -= h;
                let f = |p: &[[f64; 2]]| ordered_distance(&target, p).unwrap().raw;
                let fd = (f(&plus) - f(&minus)) / (2.0 * h);
                assert!(
                    (fd - grad[j][c]).abs() < 1e-6,
                    "od {j} {c}: {fd} vs {}",
                    grad[j][c]
                );
            }
        }
    }
}
