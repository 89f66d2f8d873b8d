//! Preprocessing: arc-length resampling, normalisation (centre, unit RMS radius, canonical
//! rotation), FFT low-pass smoothing, closed/open detection and cutting partial curves.
//!
//! All functions take plain point slices (`[f64; 2]`). None panics on degenerate input:
//! empty slices and zero-length curves give documented results or an [`Error`].

use std::f64::consts::PI;

use crate::correlation::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Harmonics kept by [`smooth`] by default (the LInK paper keeps the first seven).
pub const DEFAULT_HARMONICS: usize = 7;

/// A curve is detected as closed when the gap between its first and last point is at most
/// this many times the median spacing between consecutive (distinct) points.
///
/// Closed benchmark curves have ratios of 0 to 1.5, open letters 30 and more; 3 sits
/// between with margin either side.
pub const CLOSED_GAP_RATIO: f64 = 3.0;

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    let dx = b[0] - a[0];
    let dy = b[1] - a[1];
    (dx * dx + dy * dy).sqrt()
}

/// Total length of the polyline; for `closed`, including the segment from the last point
/// back to the first.
pub fn arc_length(points: &[[f64; 2]], closed: bool) -> f64 {
    let mut total: f64 = points.windows(2).map(|w| distance(w[0], w[1])).sum();
    if closed && points.len() > 1 {
        total += distance(points[points.len() - 1], points[0]);
    }
    total
}

/// Cumulative arc length at each point: `d[0] = 0`, `d[i] = d[i-1] + |p[i] - p[i-1]|`.
pub fn cumulative_arc_length(points: &[[f64; 2]]) -> Vec<f64> {
    let mut out = Vec::with_capacity(points.len());
    let mut total = 0.0;
    for (i, &p) in points.iter().enumerate() {
        if i > 0 {
            total += distance(points[i - 1], p);
        }
        out.push(total);
    }
    out
}

/// Resamples to `n` points equidistant along the arc length (linear interpolation).
///
/// The convention (shared with the independent checker `lsref.uniformize`):
/// * open: cumulative arc length `d` over the points, samples at `linspace(0, L, n)`, both
///   endpoints included;
/// * closed: the first point is appended to close the loop, samples at
///   `linspace(0, L, n + 1)` and the last sample (the first point again) is dropped.
///
/// Repeated consecutive points are harmless. An empty input or `n == 0` gives an empty
/// vector; a zero-length curve gives `n` copies of its first point.
pub fn resample(points: &[[f64; 2]], n: usize, closed: bool) -> Vec<[f64; 2]> {
    let mut out = vec![[0.0; 2]; n];
    resample_into(points, closed, &mut out);
    out
}

/// [`resample`] into a caller-provided buffer; `out.len()` is the number of samples.
/// Allocates nothing, for hot loops.
pub fn resample_into(points: &[[f64; 2]], closed: bool, out: &mut [[f64; 2]]) {
    let n = out.len();
    if n == 0 {
        return;
    }
    let Some(&first) = points.first() else {
        out.fill([0.0; 2]);
        return;
    };
    let m = points.len();
    // Vertex k of the (possibly closed) polyline.
    let vertex = |k: usize| if k < m { points[k] } else { first };
    let vertices = if closed { m + 1 } else { m };
    let total = arc_length(points, closed);
    if vertices < 2 || total <= 0.0 {
        out.fill(first);
        return;
    }
    // numpy.linspace(0, L, num): step = L / (num - 1), sample i = i * step, last = L.
    let num = if closed { n + 1 } else { n };
    let step = if num > 1 {
        total / (num - 1) as f64
    } else {
        0.0
    };
    let mut segment = 0; // current segment: vertex(segment) .. vertex(segment + 1)
    let mut start = 0.0; // arc length at vertex(segment)
    let mut seg_len = distance(vertex(0), vertex(1));
    for (i, slot) in out.iter_mut().enumerate() {
        let t = if i + 1 == num { total } else { i as f64 * step };
        // Advance to the segment with start <= t < start + seg_len (np.interp semantics).
        while segment + 2 < vertices && t >= start + seg_len {
            start += seg_len;
            segment += 1;
            seg_len = distance(vertex(segment), vertex(segment + 1));
        }
        let a = vertex(segment);
        let b = vertex(segment + 1);
        *slot = if t >= start + seg_len {
            b
        } else if seg_len > 0.0 {
            let f = (t - start) / seg_len;
            [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
        } else {
            a
        };
    }
}

/// Mean of the points (`[0, 0]` for an empty slice).
pub fn centroid(points: &[[f64; 2]]) -> [f64; 2] {
    if points.is_empty() {
        return [0.0; 2];
    }
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(sx, sy), p| (sx + p[0], sy + p[1]));
    [sx / n, sy / n]
}

/// RMS radius about the centroid, `sqrt(mean |p - c|^2)` (0 for an empty slice).
pub fn rms_radius(points: &[[f64; 2]]) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let c = centroid(points);
    let sum: f64 = points
        .iter()
        .map(|p| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2))
        .sum();
    (sum / points.len() as f64).sqrt()
}

/// Axis-aligned bounding box `(min, max)`; `None` for an empty slice.
pub fn bounding_box(points: &[[f64; 2]]) -> Option<([f64; 2], [f64; 2])> {
    let first = *points.first()?;
    Some(points.iter().fold((first, first), |(lo, hi), p| {
        (
            [lo[0].min(p[0]), lo[1].min(p[1])],
            [hi[0].max(p[0]), hi[1].max(p[1])],
        )
    }))
}

/// A similarity transform of the plane:
/// `p' = scale * R(angle) * M * p + translation`, where `R(angle)` rotates
/// counter-clockwise by `angle` radians and `M` mirrors y (`(x, y) -> (x, -y)`) when
/// `mirrored`, and is the identity otherwise.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Similarity {
    /// Added last.
    pub translation: [f64; 2],
    /// Uniform scale factor (positive).
    pub scale: f64,
    /// Rotation in radians, counter-clockwise.
    pub angle: f64,
    /// Whether y is mirrored first.
    pub mirrored: bool,
}

impl Default for Similarity {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Similarity {
    /// The identity transform.
    pub const IDENTITY: Similarity = Similarity {
        translation: [0.0, 0.0],
        scale: 1.0,
        angle: 0.0,
        mirrored: false,
    };

    /// Applies the transform to one point.
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.angle.sin_cos();
        let y = if self.mirrored { -p[1] } else { p[1] };
        [
            self.scale * (c * p[0] - s * y) + self.translation[0],
            self.scale * (s * p[0] + c * y) + self.translation[1],
        ]
    }

    /// Applies the transform to every point.
    pub fn apply_all(&self, points: &[[f64; 2]]) -> Vec<[f64; 2]> {
        points.iter().map(|&p| self.apply(p)).collect()
    }

    /// The inverse transform (`inverse().apply(apply(p)) == p` up to rounding).
    /// A zero scale has no inverse; it gives an infinite scale.
    pub fn inverse(&self) -> Similarity {
        // p = M R(-a) (p' - t) / s, and M R(-a) = R(a) M when mirrored.
        let angle = if self.mirrored {
            self.angle
        } else {
            -self.angle
        };
        let linear = Similarity {
            translation: [0.0, 0.0],
            scale: 1.0 / self.scale,
            angle,
            mirrored: self.mirrored,
        };
        let t = linear.apply(self.translation);
        Similarity {
            translation: [-t[0], -t[1]],
            ..linear
        }
    }

    /// The transform applying `self` first, then `other`.
    pub fn then(&self, other: &Similarity) -> Similarity {
        let t = other.apply(self.translation);
        // Linear parts: other.S R(b) M_b * self.S R(a) M_a; M_b R(a) = R(-a) M_b.
        let a = if other.mirrored {
            -self.angle
        } else {
            self.angle
        };
        Similarity {
            translation: t,
            scale: self.scale * other.scale,
            angle: other.angle + a,
            mirrored: self.mirrored != other.mirrored,
        }
    }
}

/// The result of [`normalize`]: the normalised points and the transform that produced them.
#[derive(Clone, Debug, PartialEq)]
pub struct Normalized {
    /// Centred at the origin, unit RMS radius, farthest point from the centroid on +x.
    pub points: Vec<[f64; 2]>,
    /// Maps the original points onto `points`; its [`Similarity::inverse`] undoes it.
    pub transform: Similarity,
}

/// Centres on the mean, scales to unit RMS radius, and rotates so that the point farthest
/// from the centroid (the first of equals) lies on +x. Errors on an empty or zero-size curve.
pub fn normalize(points: &[[f64; 2]]) -> Result<Normalized> {
    let transform = normalizing_transform(points)?;
    Ok(Normalized {
        points: transform.apply_all(points),
        transform,
    })
}

/// Centring + unit RMS scaling only (the Procrustes steps of the paper, no rotation).
pub fn center_and_scale(points: &[[f64; 2]]) -> Result<Normalized> {
    let c = centroid(points);
    let r = checked_radius(points)?;
    let transform = Similarity {
        translation: [-c[0] / r, -c[1] / r],
        scale: 1.0 / r,
        angle: 0.0,
        mirrored: false,
    };
    Ok(Normalized {
        points: transform.apply_all(points),
        transform,
    })
}

fn checked_radius(points: &[[f64; 2]]) -> Result<f64> {
    let r = rms_radius(points);
    if points.is_empty() || r <= 0.0 || !r.is_finite() {
        return Err(Error::InvalidArgument {
            name: "curve RMS radius",
            value: format!("{r}"),
            reason: "normalising needs a non-empty curve of positive, finite size",
        });
    }
    Ok(r)
}

/// The transform [`normalize`] applies.
pub fn normalizing_transform(points: &[[f64; 2]]) -> Result<Similarity> {
    let c = centroid(points);
    let r = checked_radius(points)?;
    let mut far = 0.0;
    let mut phi = 0.0;
    for p in points {
        let d = (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2);
        if d > far {
            far = d;
            phi = (p[1] - c[1]).atan2(p[0] - c[0]);
        }
    }
    let centre = Similarity {
        translation: [-c[0], -c[1]],
        ..Similarity::IDENTITY
    };
    let rotate_scale = Similarity {
        translation: [0.0, 0.0],
        scale: 1.0 / r,
        angle: -phi,
        mirrored: false,
    };
    Ok(centre.then(&rotate_scale))
}

/// FFT low-pass smoothing keeping the mean and the first `harmonics` harmonics (frequencies
/// `-harmonics..=harmonics`), returning as many points as given.
///
/// The points are treated as samples of a periodic signal `x + i y`, so resample them
/// equidistantly first. Closed curves are filtered as they are. Open curves are
/// reflect-extended first (`p0 .. p(n-1) p(n-2) .. p1`, a loop traversing the curve there and
/// back) and filtered with `2 * harmonics` harmonics, since the extended signal is twice as
/// long; the first `n` samples are returned, so the ends stay near the original ends.
/// Fewer than 3 points are returned unchanged.
pub fn smooth(points: &[[f64; 2]], harmonics: usize, closed: bool) -> Vec<[f64; 2]> {
    let n = points.len();
    if n < 3 {
        return points.to_vec();
    }
    let mut signal: Vec<Complex64> = points.iter().map(|p| Complex64::new(p[0], p[1])).collect();
    let keep = if closed {
        harmonics
    } else {
        signal.extend(
            points[1..n - 1]
                .iter()
                .rev()
                .map(|p| Complex64::new(p[0], p[1])),
        );
        2 * harmonics
    };
    let len = signal.len();
    let mut fft = crate::correlation::Correlator::new(len);
    fft.forward(&mut signal);
    for (k, value) in signal.iter_mut().enumerate() {
        let frequency = k.min(len - k);
        if frequency > keep {
            *value = Complex64::new(0.0, 0.0);
        }
    }
    fft.inverse(&mut signal);
    let scale = 1.0 / len as f64;
    signal[..n]
        .iter()
        .map(|z| [z.re * scale, z.im * scale])
        .collect()
}

/// Why a curve was judged closed or open; see [`detect_closed`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Closure {
    /// The verdict: `gap <= CLOSED_GAP_RATIO * median_spacing`.
    pub closed: bool,
    /// Distance between the first and last point.
    pub gap: f64,
    /// Median distance between consecutive distinct points.
    pub median_spacing: f64,
    /// `gap / median_spacing` (infinite when the spacing is 0).
    pub ratio: f64,
}

/// Detects whether a curve is closed: the gap between its first and last point is at most
/// [`CLOSED_GAP_RATIO`] times the median spacing of consecutive distinct points. Callers
/// that know better override the verdict.
pub fn detect_closed(points: &[[f64; 2]]) -> Closure {
    let mut spacings: Vec<f64> = points
        .windows(2)
        .map(|w| distance(w[0], w[1]))
        .filter(|&d| d > 0.0)
        .collect();
    let gap = match (points.first(), points.last()) {
        (Some(&a), Some(&b)) => distance(a, b),
        _ => 0.0,
    };
    let median_spacing = if spacings.is_empty() {
        0.0
    } else {
        spacings.sort_by(f64::total_cmp);
        let m = spacings.len();
        if m % 2 == 1 {
            spacings[m / 2]
        } else {
            0.5 * (spacings[m / 2 - 1] + spacings[m / 2])
        }
    };
    let ratio = if median_spacing > 0.0 {
        gap / median_spacing
    } else if gap == 0.0 {
        0.0
    } else {
        f64::INFINITY
    };
    Closure {
        closed: points.len() >= 3 && median_spacing > 0.0 && ratio <= CLOSED_GAP_RATIO,
        gap,
        median_spacing,
        ratio,
    }
}

fn check_fraction(name: &'static str, value: f64) -> Result<()> {
    if !(0.0..=1.0).contains(&value) {
        return Err(Error::InvalidArgument {
            name,
            value: format!("{value}"),
            reason: "must be a fraction in [0, 1]",
        });
    }
    Ok(())
}

/// Point at arc length `s` along the polyline with cumulative lengths `d` (vertices
/// `vertex(0..)`), clamped to the ends.
fn point_at(vertex: &dyn Fn(usize) -> [f64; 2], d: &[f64], s: f64) -> [f64; 2] {
    let k = d.partition_point(|&x| x <= s);
    if k == 0 {
        return vertex(0);
    }
    if k >= d.len() {
        return vertex(d.len() - 1);
    }
    let (a, b) = (vertex(k - 1), vertex(k));
    let len = d[k] - d[k - 1];
    if len <= 0.0 {
        return b;
    }
    let f = (s - d[k - 1]) / len;
    [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
}

/// Cuts the part of a curve from `start_fraction` of its arc length, `length_fraction` of
/// the arc length long: the interpolated end points and every vertex between them (not
/// resampled). For a closed curve the arc wraps past the first point; for an open curve
/// `start_fraction + length_fraction` must not exceed 1.
pub fn partial(
    points: &[[f64; 2]],
    start_fraction: f64,
    length_fraction: f64,
    closed: bool,
) -> Result<Vec<[f64; 2]>> {
    check_fraction("start_fraction", start_fraction)?;
    check_fraction("length_fraction", length_fraction)?;
    if !closed && start_fraction + length_fraction > 1.0 + 1e-12 {
        return Err(Error::InvalidArgument {
            name: "start_fraction + length_fraction",
            value: format!("{}", start_fraction + length_fraction),
            reason: "an open curve's part must end by its end (at most 1)",
        });
    }
    let Some(&first) = points.first() else {
        return Ok(Vec::new());
    };
    let m = points.len();
    let vertices = if closed { m + 1 } else { m };
    let vertex = |k: usize| if k < m { points[k] } else { first };
    let mut d = Vec::with_capacity(vertices);
    d.push(0.0);
    for k in 1..vertices {
        let last = d[k - 1];
        d.push(last + distance(vertex(k - 1), vertex(k)));
    }
    let total = d[vertices - 1];
    if total <= 0.0 {
        return Ok(vec![first]);
    }
    let s0 = start_fraction * total;
    let s1 = s0 + length_fraction * total;
    let mut out = vec![point_at(&vertex, &d, s0)];
    let laps = if closed && s1 > total { 2 } else { 1 };
    for lap in 0..laps {
        let offset = lap as f64 * total;
        for (k, &length) in d.iter().enumerate() {
            let s = length + offset;
            if s > s0 && s < s1 {
                // Skip the closing vertex's duplicate of the first one on the second lap.
                if lap == 1 && k == 0 {
                    continue;
                }
                out.push(vertex(k));
            }
        }
    }
    let end = if s1 > total { s1 - total } else { s1 };
    out.push(point_at(&vertex, &d, end.min(total)));
    Ok(out)
}

/// Rotates points by `angle` radians about the origin (helper for tests and callers).
pub fn rotate(points: &[[f64; 2]], angle: f64) -> Vec<[f64; 2]> {
    Similarity {
        angle,
        ..Similarity::IDENTITY
    }
    .apply_all(points)
}

/// `n` points on an ellipse with semi-axes `a`, `b` (a test and demo helper).
pub fn ellipse(n: usize, a: f64, b: f64) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let t = 2.0 * PI * i as f64 / n as f64;
            [a * t.cos(), b * t.sin()]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 2], b: [f64; 2], tol: f64) -> bool {
        (a[0] - b[0]).abs() <= tol && (a[1] - b[1]).abs() <= tol
    }

    #[test]
    fn resample_open_square_path() {
        let pts = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]];
        let r = resample(&pts, 5, false);
        let expected = [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.0, 0.5], [1.0, 1.0]];
        for (a, b) in r.iter().zip(expected) {
            assert!(close(*a, b, 1e-12), "{a:?} vs {b:?}");
        }
    }

    #[test]
    fn resample_closed_square_drops_repeat() {
        let pts = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let r = resample(&pts, 8, true);
        assert_eq!(r.len(), 8);
        assert!(close(r[0], [0.0, 0.0], 1e-12));
        assert!(close(r[1], [0.5, 0.0], 1e-12));
        assert!(close(r[7], [0.0, 0.5], 1e-12));
    }

    #[test]
    fn resample_tolerates_duplicates_and_degenerate_input() {
        let pts = [[0.0, 0.0], [0.0, 0.0], [2.0, 0.0], [2.0, 0.0]];
        let r = resample(&pts, 3, false);
        assert!(close(r[1], [1.0, 0.0], 1e-12));
        assert!(r.iter().all(|p| p[0].is_finite()));
        assert!(resample(&[], 4, true).iter().all(|p| *p == [0.0, 0.0]));
        assert_eq!(resample(&[[1.0, 2.0]; 3], 2, false), vec![[1.0, 2.0]; 2]);
        assert!(resample(&pts, 0, false).is_empty());
    }

    #[test]
    fn normalize_properties_and_inverse() {
        let pts = resample(&[[1.0, 1.0], [4.0, 2.0], [3.0, 5.0]], 60, true);
        let n = normalize(&pts).unwrap();
        let c = centroid(&n.points);
        assert!(c[0].abs() < 1e-12 && c[1].abs() < 1e-12);
        assert!((rms_radius(&n.points) - 1.0).abs() < 1e-12);
        let far = n
            .points
            .iter()
            .max_by(|a, b| (a[0].hypot(a[1])).total_cmp(&b[0].hypot(b[1])))
            .unwrap();
        assert!(far[1].abs() < 1e-12 && far[0] > 0.0);
        let back = n.transform.inverse().apply_all(&n.points);
        for (a, b) in back.iter().zip(&pts) {
            assert!(close(*a, *b, 1e-12));
        }
        assert!(normalize(&[[1.0, 1.0]; 4]).is_err());
    }

    #[test]
    fn similarity_inverse_and_then_with_mirror() {
        let t = Similarity {
            translation: [0.3, -2.0],
            scale: 1.7,
            angle: 0.9,
            mirrored: true,
        };
        let u = Similarity {
            translation: [1.0, 0.5],
            scale: 0.4,
            angle: -2.1,
            mirrored: true,
        };
        for p in [[1.0, 2.0], [-0.5, 0.25]] {
            assert!(close(t.inverse().apply(t.apply(p)), p, 1e-12));
            assert!(close(t.then(&u).apply(p), u.apply(t.apply(p)), 1e-12));
        }
    }

    #[test]
    fn smoothing_keeps_low_harmonics_and_removes_noise() {
        let clean = ellipse(256, 2.0, 1.0);
        let noisy: Vec<[f64; 2]> = clean
            .iter()
            .enumerate()
            .map(|(i, p)| {
                [
                    p[0] + 0.05 * (i as f64 * 2.7).sin(),
                    p[1] + 0.05 * (i as f64 * 1.3).cos(),
                ]
            })
            .collect();
        let smooth_clean = smooth(&clean, 7, true);
        for (a, b) in smooth_clean.iter().zip(&clean) {
            assert!(close(*a, *b, 1e-9));
        }
        let err = |c: &[[f64; 2]]| -> f64 {
            c.iter()
                .zip(&clean)
                .map(|(a, b)| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2))
                .sum::<f64>()
        };
        assert!(err(&smooth(&noisy, 7, true)) < 0.2 * err(&noisy));
        // Open: a straight segment stays a segment, ends near the ends.
        let line: Vec<[f64; 2]> = (0..50).map(|i| [i as f64 / 49.0, 0.0]).collect();
        let s = smooth(&line, 7, false);
        assert!(close(s[0], line[0], 0.05) && close(s[49], line[49], 0.05));
    }

    #[test]
    fn detects_closed_and_open() {
        let circle = ellipse(100, 1.0, 1.0);
        assert!(detect_closed(&circle).closed);
        let arc = &circle[..60];
        let c = detect_closed(arc);
        assert!(!c.closed && c.ratio > 10.0, "{c:?}");
        assert!(!detect_closed(&[[0.0, 0.0], [0.0, 0.0]]).closed);
    }

    #[test]
    fn partial_cuts_fraction_of_length() {
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let p = partial(&square, 0.125, 0.5, true).unwrap();
        assert!((arc_length(&p, false) - 2.0).abs() < 1e-12, "{p:?}");
        assert!(close(p[0], [0.5, 0.0], 1e-12));
        assert!(close(*p.last().unwrap(), [0.5, 1.0], 1e-12));
        // Wrapping past the start.
        let w = partial(&square, 0.875, 0.25, true).unwrap();
        assert!((arc_length(&w, false) - 1.0).abs() < 1e-12, "{w:?}");
        assert!(close(w[0], [0.0, 0.5], 1e-12) && close(*w.last().unwrap(), [0.5, 0.0], 1e-12));
        let open = partial(&square, 0.0, 1.0, false).unwrap();
        assert!((arc_length(&open, false) - 3.0).abs() < 1e-12);
        assert!(partial(&square, 0.5, 0.6, false).is_err());
        assert!(partial(&square, f64::NAN, 0.6, true).is_err());
    }
}
