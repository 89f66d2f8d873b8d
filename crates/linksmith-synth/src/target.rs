//! The target as the pipeline uses it: resampled, normalised, and a smoothed retrieval query.

use linksmith_curve::{Similarity, centroid, detect_closed, resample, rms_radius, smooth};

use crate::error::{Error, Result};
use crate::objective::OD_OVERSAMPLING;

/// Points of the normalised target used by the objective (the paper's 200).
pub const TARGET_POINTS: usize = 200;

/// A prepared target.
#[derive(Debug, Clone)]
pub struct Target {
    /// A name for outputs (usually the file stem).
    pub name: String,
    /// The points as given, in the user's units.
    pub raw: Vec<[f64; 2]>,
    /// Closed loop or open stroke.
    pub closed: bool,
    /// `TARGET_POINTS` equidistant points, centred, unit RMS radius (the working frame).
    pub points: Vec<[f64; 2]>,
    /// The same curve `OD_OVERSAMPLING` times as densely sampled (every
    /// `OD_OVERSAMPLING`-th point is a point of `points`), for the objective; another density
    /// through [`Target::with_oversampling`].
    pub dense: Vec<[f64; 2]>,
    /// Maps the working frame back to the user's units.
    pub to_user: Similarity,
    /// RMS radius of the resampled target in the user's units.
    pub scale: f64,
    /// The retrieval query: the working-frame target low-pass filtered (closed), or the
    /// there-and-back loop of the smoothed stroke (open), as a closed equidistant curve.
    pub query: Vec<[f64; 2]>,
    /// The smoothed target in the working frame (what the query was made from).
    pub smoothed: Vec<[f64; 2]>,
    /// The unsmoothed counterpart of `query` (the target itself when closed, its
    /// there-and-back loop when open), normalised: candidates are registered on this, so
    /// their starting placement is not biased by the smoothing.
    pub registration_query: Vec<[f64; 2]>,
    /// Maps `registration_query`'s frame to the working frame.
    pub registration_to_working: Similarity,
}

impl Target {
    /// Prepares `raw` (at least 3 distinct points). `closed`: force open or closed; `None`
    /// detects it from the gap between the ends. `harmonics`: low-pass filter of the query
    /// only (the objective always uses the unsmoothed target).
    pub fn new(
        name: &str,
        raw: Vec<[f64; 2]>,
        closed: Option<bool>,
        harmonics: usize,
    ) -> Result<Self> {
        linksmith_curve::io::validate(&raw, name).map_err(|e| Error::Target(e.to_string()))?;
        let closed = closed.unwrap_or_else(|| detect_closed(&raw).closed);
        let dense_raw = resample(&raw, dense_points(OD_OVERSAMPLING, closed), closed);
        let resampled: Vec<[f64; 2]> = dense_raw.iter().step_by(OD_OVERSAMPLING).copied().collect();
        let center = centroid(&resampled);
        let scale = rms_radius(&resampled);
        if !(scale > 0.0 && scale.is_finite()) {
            return Err(Error::Target(format!(
                "{name}: the curve has no extent (RMS radius {scale})"
            )));
        }
        let points = to_working(&resampled, center, scale);
        let dense = to_working(&dense_raw, center, scale);
        let to_user = Similarity {
            translation: center,
            scale,
            angle: 0.0,
            mirrored: false,
        };
        let smoothed = if harmonics == 0 {
            points.clone()
        } else {
            smooth(&points, harmonics, closed)
        };
        let there_and_back = |points: &[[f64; 2]]| {
            if closed {
                points.to_vec()
            } else {
                let mut loop_points = points.to_vec();
                loop_points.extend(points.iter().rev().skip(1));
                resample(&loop_points, TARGET_POINTS, true)
            }
        };
        let (query, _) = normalised(&there_and_back(&smoothed));
        let (registration_query, registration_to_working) = normalised(&there_and_back(&points));
        Ok(Self {
            name: name.to_string(),
            raw,
            closed,
            points,
            dense,
            to_user,
            scale,
            query,
            smoothed,
            registration_query,
            registration_to_working,
        })
    }

    /// The same target with `dense` at `oversampling` points per point of `points` (the
    /// objective's comparison density, `ObjectiveOptions::oversampling`), resampled from the
    /// given points as [`Target::new`] does; `OD_OVERSAMPLING` gives `dense` unchanged.
    pub fn with_oversampling(&self, oversampling: usize) -> Target {
        let oversampling = oversampling.max(1);
        let dense_raw = resample(
            &self.raw,
            dense_points(oversampling, self.closed),
            self.closed,
        );
        Target {
            dense: to_working(&dense_raw, self.to_user.translation, self.scale),
            ..self.clone()
        }
    }
}

/// `points` in the working frame centred on `center` with unit length `scale`.
fn to_working(points: &[[f64; 2]], center: [f64; 2], scale: f64) -> Vec<[f64; 2]> {
    points
        .iter()
        .map(|p| [(p[0] - center[0]) / scale, (p[1] - center[1]) / scale])
        .collect()
}

/// Points of a dense target at `oversampling` points per target point (an open stroke
/// keeps its two ends).
fn dense_points(oversampling: usize, closed: bool) -> usize {
    if closed {
        oversampling * TARGET_POINTS
    } else {
        oversampling * (TARGET_POINTS - 1) + 1
    }
}

/// Centred, unit-RMS copy of `points` and the transform back to their frame.
fn normalised(points: &[[f64; 2]]) -> (Vec<[f64; 2]>, Similarity) {
    let c = centroid(points);
    let s = rms_radius(points).max(f64::MIN_POSITIVE);
    let back = Similarity {
        translation: c,
        scale: s,
        angle: 0.0,
        mirrored: false,
    };
    let normalised = points
        .iter()
        .map(|p| [(p[0] - c[0]) / s, (p[1] - c[1]) / s])
        .collect();
    (normalised, back)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wobbly(n: usize) -> Vec<[f64; 2]> {
        (0..n)
            .map(|k| {
                let t = k as f64 / n as f64 * std::f64::consts::TAU;
                [3.0 + 2.0 * t.cos() + 0.3 * (3.0 * t).sin(), -1.0 + t.sin()]
            })
            .collect()
    }

    /// At the default density the dense curve is the one `new` built; at another, every
    /// `k`-th dense point is still a point of the target, in the same working frame.
    #[test]
    fn a_coarser_dense_target_passes_through_the_target_points() {
        for closed in [true, false] {
            let target = Target::new("wobbly", wobbly(157), Some(closed), 0).unwrap();
            assert_eq!(
                target.with_oversampling(OD_OVERSAMPLING).dense,
                target.dense
            );
            for k in [1, 2, 3] {
                let coarse = target.with_oversampling(k);
                assert_eq!(coarse.dense.len(), dense_points(k, closed));
                for (i, p) in coarse.dense.iter().step_by(k).enumerate() {
                    let q = target.points[i];
                    assert!(
                        (p[0] - q[0]).hypot(p[1] - q[1]) < 1e-9,
                        "closed {closed}, k {k}, point {i}: {p:?} against {q:?}"
                    );
                }
                assert_eq!(coarse.points, target.points);
            }
        }
    }
}
