//! The ordered distance: over all cyclic shifts and both directions by one FFT
//! cross-correlation (closed curves), or ends matched (open curves), with its gradient.

use std::f64::consts::PI;

use serde::Serialize;

use super::squared_distance;
use crate::correlation::{Complex64, Correlator};
use crate::error::{Error, Result};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::test_support::random_curve;
    use crate::preprocess::ellipse;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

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
}
