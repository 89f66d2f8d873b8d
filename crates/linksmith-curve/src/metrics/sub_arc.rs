//! An open target against part of a closed traced path: the best sub-arc by FFT window
//! search over lengths (ordered distance, and under any similarity for registration).

use std::f64::consts::PI;

use serde::Serialize;

use super::{chamfer_distance, ordered_distance_raw_at};
use crate::correlation::{Complex64, FftEngine};
use crate::error::{Error, Result};
use crate::preprocess::resample;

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

impl SubArcOptions {
    /// The options that go on with this search from `fraction`, the length its grid chose
    /// (a search run with `refinements: 0` reports it as
    /// [`crate::SubArcRegistration::searched_fraction`]): `fraction` itself, then the first
    /// refinement round's lengths around it, with the remaining rounds. Searching the grid
    /// without refinements and then these finds the same sub-arc as one search with one
    /// refinement round (later rounds take their spacing from these lengths: the same up to
    /// rounding), so a caller can refine only the paths still in contention.
    pub fn refined_around(&self, fraction: f64) -> Self {
        let spacing = self.first_refinement_spacing();
        let mut length_fractions = vec![fraction];
        length_fractions.extend(refinement_round(fraction, spacing));
        Self {
            length_fractions,
            refinements: self.refinements.saturating_sub(1),
        }
    }

    /// The spacing of the first refinement round: a fifth of the grid's smallest gap (of
    /// 0.05 for a grid of one length).
    fn first_refinement_spacing(&self) -> f64 {
        let mut sorted = self.length_fractions.clone();
        sorted.sort_by(f64::total_cmp);
        let gap = sorted
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|&d| d > 0.0)
            .fold(f64::INFINITY, f64::min);
        (if gap.is_finite() { gap } else { 0.05 }) / 5.0
    }
}

/// One refinement round: the 10 lengths at `spacing` steps on either side of `centre` that
/// lie in `[MIN_LENGTH_FRACTION, 1]`.
fn refinement_round(centre: f64, spacing: f64) -> impl Iterator<Item = f64> {
    (-5i32..=5)
        .filter(|&step| step != 0)
        .map(move |step| centre + step as f64 * spacing)
        .filter(|f| (MIN_LENGTH_FRACTION..=1.0).contains(f))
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
            // Backwards from the same first point: 0, k - 1, ..., 1.
            let p = samples[if reversed && j > 0 { k - j } else { j }];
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
        // Twice round without `%` (an integer division per sample cost more than the sums).
        let mut last = 0.0;
        for z in seq.iter().chain(&seq) {
            last += z.norm_sqr();
            prefix.push(last);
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
    best_sub_arc_with(&mut FftEngine::new(), target, path, options)
}

/// [`best_sub_arc`] with an engine whose FFT plans carry over from call to call (keep one
/// per thread when matching many paths).
pub fn best_sub_arc_with(
    engine: &mut FftEngine,
    target: &[[f64; 2]],
    path: &[[f64; 2]],
    options: &SubArcOptions,
) -> Result<SubArcMatch> {
    let m = target.len();
    check_sub_arc_inputs(m, path.len(), options)?;
    let centre = crate::preprocess::centroid(target);
    let (k, s, reversed, _) = search_lengths(m, options, |k| {
        score_windows(engine, target, centre, path, k)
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
/// result is the winning `(k, start, reversed, fraction)`, `fraction` the searched length
/// that gave `k`.
pub(crate) fn search_lengths(
    m: usize,
    options: &SubArcOptions,
    mut score: impl FnMut(usize) -> (f64, usize, bool),
) -> (usize, usize, bool, f64) {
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
    let mut spacing = options.first_refinement_spacing();
    for _ in 0..options.refinements {
        for f in refinement_round(best.1, spacing) {
            consider(f, &mut best);
        }
        spacing /= 5.0;
    }
    (best.2, best.3, best.4, best.1)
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
        // Twice round without `%` (an integer division per sample cost more than the sums).
        let (mut sum, mut energy) = (zero, 0.0);
        for z in seq.iter().chain(&seq) {
            sum += z;
            energy += z.norm_sqr();
            sums.push(sum);
            energies.push(energy);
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
    use crate::preprocess::{ellipse, partial};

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
}
