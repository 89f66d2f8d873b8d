//! Curve processing for the atlas: the stored representation (200 arc-length-equidistant
//! points, centred, unit RMS radius, not rotated), its low Fourier harmonics, the
//! near-circle test and the near-duplicate hash.
//!
//! Resampling follows `linksmith_curve::resample` for closed curves (the convention shared
//! with the independent checker: `linspace(0, L, n + 1)` along the closed polyline, last
//! sample dropped), re-implemented here on split x/y slices with the segment lengths
//! computed in one vectorised pass, because it runs twice per candidate mechanism; a test
//! checks it against the curve crate. The harmonics use a twiddle table.

use crate::format::CURVE_POINTS;

/// Harmonics `1..=HARMONICS` (both signs) feed the near-circle test and the duplicate hash.
pub const HARMONICS: usize = 4;

/// Position and size of a stored curve: `path = centroid + scale * curve`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveFrame {
    /// Centroid of the resampled path.
    pub centroid: [f64; 2],
    /// RMS radius of the resampled path about its centroid.
    pub scale: f64,
}

/// Reusable buffers and the twiddle table.
#[derive(Debug, Clone)]
pub(crate) struct ShapeWorkspace {
    segments: Vec<f64>,
    resampled: Vec<[f64; 2]>,
    cos: Vec<f64>,
    sin: Vec<f64>,
}

impl Default for ShapeWorkspace {
    fn default() -> Self {
        let n = CURVE_POINTS;
        let (sin, cos) = (0..n)
            .map(|m| (std::f64::consts::TAU * m as f64 / n as f64).sin_cos())
            .unzip();
        Self {
            segments: Vec::new(),
            resampled: vec![[0.0; 2]; n],
            cos,
            sin,
        }
    }
}

/// A processed target path.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shape {
    pub frame: CurveFrame,
    /// `sqrt(1 - max(|c_1|^2, |c_-1|^2))`: RMS deviation from the best uniformly traversed
    /// circle, relative to the RMS radius (0 for a circle).
    pub circle_deviation: f64,
}

impl ShapeWorkspace {
    /// Resamples the closed path `(x, y)` (one point per crank angle; a repeated last point
    /// equal to the first is fine) into `curve` and returns its frame and circularity.
    /// `None` when the path has zero size.
    pub fn process(&mut self, x: &[f64], y: &[f64], curve: &mut [[f32; 2]]) -> Option<Shape> {
        debug_assert_eq!(curve.len(), CURVE_POINTS);
        resample_closed(x, y, &mut self.segments, &mut self.resampled);
        let centroid = linksmith_curve::centroid(&self.resampled);
        let scale = linksmith_curve::rms_radius(&self.resampled);
        if !(scale > 0.0 && scale.is_finite()) {
            return None;
        }
        let inv = 1.0 / scale;
        for (out, p) in curve.iter_mut().zip(&self.resampled) {
            *out = [
                ((p[0] - centroid[0]) * inv) as f32,
                ((p[1] - centroid[1]) * inv) as f32,
            ];
        }
        let [plus, minus] = self.harmonic_power(curve, 1);
        let circle_deviation = (1.0 - plus.max(minus)).max(0.0).sqrt();
        Some(Shape {
            frame: CurveFrame { centroid, scale },
            circle_deviation,
        })
    }

    /// `[|c_k|^2, |c_-k|^2]` of the normalised curve `z = x + i y` (sum over all k is 1 for
    /// a unit-RMS curve).
    fn harmonic_power(&self, curve: &[[f32; 2]], k: usize) -> [f64; 2] {
        let n = curve.len();
        // c_{+k} = 1/n sum z_m e^{-i theta}, c_{-k} = 1/n sum z_m e^{+i theta}.
        let (mut pr, mut pi, mut mr, mut mi) = (0.0, 0.0, 0.0, 0.0);
        for (m, p) in curve.iter().enumerate() {
            let idx = (k * m) % n;
            let (c, s) = (self.cos[idx], self.sin[idx]);
            let (x, y) = (f64::from(p[0]), f64::from(p[1]));
            // z e^{-i t} = (x c + y s) + i (y c - x s)
            pr += x * c + y * s;
            pi += y * c - x * s;
            // z e^{+i t} = (x c - y s) + i (y c + x s)
            mr += x * c - y * s;
            mi += y * c + x * s;
        }
        let scale = 1.0 / (n * n) as f64;
        [(pr * pr + pi * pi) * scale, (mr * mr + mi * mi) * scale]
    }

    /// Hash of the curve's low harmonic magnitudes quantised to `resolution`: invariant to
    /// the start point, rotation, traversal direction and mirroring, so near-copies of a
    /// shape (same up to a similarity) collide.
    pub fn duplicate_hash(&self, curve: &[[f32; 2]], resolution: f64) -> u64 {
        let mut hash = 0x9e37_79b9_7f4a_7c15u64;
        for k in 1..=HARMONICS {
            let [plus, minus] = self.harmonic_power(curve, k);
            let (a, b) = (plus.sqrt(), minus.sqrt());
            let (low, high) = if a <= b { (a, b) } else { (b, a) };
            for v in [low, high] {
                let q = (v / resolution).floor() as u64;
                hash = crate::split::mix64(hash ^ q);
            }
        }
        hash
    }
}

/// Resamples the closed polyline `(x, y)` to `out.len()` points equidistant along its arc
/// length, starting at the first point (`linksmith_curve::resample(points, n, true)`).
fn resample_closed(x: &[f64], y: &[f64], segments: &mut Vec<f64>, out: &mut [[f64; 2]]) {
    let m = x.len().min(y.len());
    let n = out.len();
    if m == 0 || n == 0 {
        out.fill([0.0; 2]);
        return;
    }
    segments.clear();
    segments.extend((0..m).map(|k| {
        let next = if k + 1 < m { k + 1 } else { 0 };
        let (dx, dy) = (x[next] - x[k], y[next] - y[k]);
        (dx * dx + dy * dy).sqrt()
    }));
    let total: f64 = segments.iter().sum();
    if total.is_nan() || total <= 0.0 {
        out.fill([x[0], y[0]]);
        return;
    }
    let step = total / n as f64;
    let mut segment = 0;
    let mut start = 0.0;
    for (i, slot) in out.iter_mut().enumerate() {
        let t = i as f64 * step;
        while segment + 1 < m && t >= start + segments[segment] {
            start += segments[segment];
            segment += 1;
        }
        let len = segments[segment];
        let next = if segment + 1 < m { segment + 1 } else { 0 };
        let f = if len > 0.0 {
            ((t - start) / len).min(1.0)
        } else {
            0.0
        };
        *slot = [
            x[segment] + f * (x[next] - x[segment]),
            y[segment] + f * (y[next] - y[segment]),
        ];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampling_matches_the_curve_crate() {
        let n = 777;
        let (x, y): (Vec<f64>, Vec<f64>) = (0..n)
            .map(|m| {
                let t = std::f64::consts::TAU * m as f64 / n as f64;
                (
                    t.cos() + 0.4 * (3.0 * t).sin(),
                    0.5 * t.sin() + 0.1 * (t * t).cos(),
                )
            })
            .unzip();
        let points: Vec<[f64; 2]> = x.iter().zip(&y).map(|(&a, &b)| [a, b]).collect();
        let reference = linksmith_curve::resample(&points, CURVE_POINTS, true);
        let mut ours = vec![[0.0; 2]; CURVE_POINTS];
        resample_closed(&x, &y, &mut Vec::new(), &mut ours);
        for (a, b) in ours.iter().zip(&reference) {
            assert!(
                (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9,
                "{a:?} {b:?}"
            );
        }
    }

    fn ellipse(a: f64, b: f64, n: usize) -> (Vec<f64>, Vec<f64>) {
        (0..n)
            .map(|m| {
                let t = std::f64::consts::TAU * m as f64 / n as f64;
                (3.0 + a * t.cos(), -1.0 + b * t.sin())
            })
            .unzip()
    }

    #[test]
    fn circle_is_centred_scaled_and_detected() {
        let mut ws = ShapeWorkspace::default();
        let (x, y) = ellipse(2.0, 2.0, 500);
        let mut curve = vec![[0.0f32; 2]; CURVE_POINTS];
        let shape = ws.process(&x, &y, &mut curve).unwrap();
        assert!((shape.frame.centroid[0] - 3.0).abs() < 1e-6);
        assert!((shape.frame.centroid[1] + 1.0).abs() < 1e-6);
        assert!((shape.frame.scale - 2.0).abs() < 1e-3);
        assert!(shape.circle_deviation < 0.01, "{}", shape.circle_deviation);
        let rms = (curve
            .iter()
            .map(|p| f64::from(p[0]).powi(2) + f64::from(p[1]).powi(2))
            .sum::<f64>()
            / CURVE_POINTS as f64)
            .sqrt();
        assert!((rms - 1.0).abs() < 1e-5);
        let (x, y) = ellipse(2.0, 1.0, 500);
        let shape = ws.process(&x, &y, &mut curve).unwrap();
        assert!(shape.circle_deviation > 0.2, "{}", shape.circle_deviation);
    }

    #[test]
    fn hash_ignores_rotation_start_and_direction() {
        let mut ws = ShapeWorkspace::default();
        let n = 400;
        let shape_at = |rot: f64, shift: usize, reverse: bool| {
            let mut pts: Vec<[f64; 2]> = (0..n)
                .map(|m| {
                    let t = std::f64::consts::TAU * ((m + shift) % n) as f64 / n as f64;
                    let (x, y) = (2.0 * t.cos() + 0.3 * (2.0 * t).cos(), t.sin());
                    [x * rot.cos() - y * rot.sin(), x * rot.sin() + y * rot.cos()]
                })
                .collect();
            if reverse {
                pts.reverse();
            }
            pts.into_iter()
                .map(|p| (p[0], p[1]))
                .unzip::<f64, f64, Vec<_>, Vec<_>>()
        };
        let mut curve = vec![[0.0f32; 2]; CURVE_POINTS];
        let (x, y) = shape_at(0.0, 0, false);
        ws.process(&x, &y, &mut curve).unwrap();
        let h0 = ws.duplicate_hash(&curve, 0.05);
        let (x, y) = shape_at(1.0, 37, true);
        ws.process(&x, &y, &mut curve).unwrap();
        assert_eq!(ws.duplicate_hash(&curve, 0.05), h0);
        let (x, y) = ellipse(2.0, 0.5, 400);
        ws.process(&x, &y, &mut curve).unwrap();
        assert_ne!(ws.duplicate_hash(&curve, 0.05), h0);
    }
}
