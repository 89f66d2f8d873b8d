//! The exact FFT ordered-distance retriever (see the crate docs for the method).

use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use linksmith_atlas::Atlas;
use linksmith_curve::correlation::{Complex64, Correlator};
use rayon::prelude::*;

use crate::{Candidate, Error, Query, Result, Retriever};

/// Exact top-k retrieval by registered ordered distance at a coarse resolution.
#[derive(Debug, Clone, Copy)]
pub struct ExactRetriever {
    /// Points per curve for scoring (atlas curves are subsampled to this; default 50).
    pub resolution: usize,
    /// Harmonics `-h..=h` used by the lower bound (default 6).
    pub harmonics: usize,
    /// Rows per search shard: the unit of parallel work and of the memory a thread holds
    /// (one 16-byte bound per row; default 65,536). The result does not depend on it.
    pub shard_rows: usize,
}

impl Default for ExactRetriever {
    fn default() -> Self {
        Self {
            resolution: 50,
            harmonics: 6,
            shard_rows: 65_536,
        }
    }
}

/// Most harmonics the lower bound may use.
const MAX_HARMONICS: usize = 32;
/// Exact scores a search shard computes between two shares of what it found.
const PUBLISH_EVERY: usize = 256;

/// Subsamples a closed curve to `n` points by arc-length-free index interpolation (atlas
/// curves are already equidistant), then centres it and scales it to unit RMS radius.
fn coarse(points: impl Fn(usize) -> [f64; 2], len: usize, n: usize, out: &mut [Complex64]) {
    subsample(points, len, n, out);
    normalise(out);
}

/// Centres `out` and scales it to unit RMS radius (a point stays all zeros).
fn normalise(out: &mut [Complex64]) {
    let n = out.len();
    let mean: Complex64 = out.iter().sum::<Complex64>() / n as f64;
    let mut energy = 0.0;
    for z in out.iter_mut() {
        *z -= mean;
        energy += z.norm_sqr();
    }
    let scale = (energy / n as f64).sqrt();
    if scale > 0.0 {
        for z in out.iter_mut() {
            *z /= scale;
        }
    }
}

/// The subsampling of [`coarse`], neither centred nor scaled.
fn subsample(points: impl Fn(usize) -> [f64; 2], len: usize, n: usize, out: &mut [Complex64]) {
    if len.is_multiple_of(n) {
        // Every (len / n)-th point: the same values as the interpolation below (at weight
        // 0), without its floor per point, which this scan of the whole atlas feels.
        let stride = len / n;
        for (i, slot) in out.iter_mut().enumerate().take(n) {
            let a = points(i * stride);
            *slot = Complex64::new(a[0], a[1]);
        }
    } else {
        interpolate(&points, len, n, out);
    }
}

fn interpolate(points: &impl Fn(usize) -> [f64; 2], len: usize, n: usize, out: &mut [Complex64]) {
    for (i, slot) in out.iter_mut().enumerate().take(n) {
        let position = i as f64 * len as f64 / n as f64;
        let k = position.floor() as usize;
        let w = position - k as f64;
        let a = points(k % len);
        let b = points((k + 1) % len);
        *slot = Complex64::new(a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]));
    }
}

struct Plan {
    n: usize,
    fft: Correlator,
    spectrum: Vec<Complex64>,
    product: Vec<Complex64>,
}

impl Plan {
    fn new(n: usize) -> Self {
        let zero = Complex64::new(0.0, 0.0);
        Self {
            n,
            fft: Correlator::new(n),
            spectrum: vec![zero; n],
            product: vec![zero; n],
        }
    }
}

/// The query's spectra for each correspondence kind: (reversed, mirrored).
struct QuerySpectra {
    kinds: Vec<(bool, Vec<Complex64>)>,
    /// |Q_k| for k = -h..=h (index k + h), forward direction.
    magnitudes: Vec<f64>,
    energy: f64,
}

impl ExactRetriever {
    fn query_spectra(&self, query: &Query, plan: &mut Plan) -> QuerySpectra {
        let n = self.resolution;
        let len = query.curve.len();
        let mut base = vec![Complex64::new(0.0, 0.0); n];
        coarse(|i| query.curve[i], len, n, &mut base);
        let energy: f64 = base.iter().map(|z| z.norm_sqr()).sum();
        let mut kinds = Vec::new();
        for mirrored in [false, true] {
            if mirrored && !query.allow_mirror {
                continue;
            }
            for reversed in [false, true] {
                let mut points: Vec<Complex64> = if reversed {
                    base.iter().rev().copied().collect()
                } else {
                    base.clone()
                };
                if mirrored {
                    points.iter_mut().for_each(|z| *z = z.conj());
                }
                plan.fft.forward(&mut points);
                kinds.push((mirrored, points));
            }
        }
        let spectrum = &kinds[0].1;
        let h = self.harmonics as isize;
        let magnitudes = (-h..=h)
            .map(|k| spectrum[k.rem_euclid(n as isize) as usize].norm())
            .collect();
        QuerySpectra {
            kinds,
            magnitudes,
            energy,
        }
    }

    /// Lower bound on the mean squared residual of curve `c` against the query, over every
    /// correspondence, rotation and scale, from the spectrum of `c` as subsampled (neither
    /// centred nor scaled: [`Self::raw_spectrum_of`]) and its centred mean squared radius.
    ///
    /// Centring only changes the zeroth coefficient, which the bound leaves out, and scaling
    /// to unit RMS radius divides every coefficient by the radius, so the bound of the
    /// normalised curve is this one's divided by `mean_square`: the scan of the whole atlas
    /// skips two passes over every curve.
    fn lower_bound(&self, spectrum: &[Complex64], mean_square: f64, query: &QuerySpectra) -> f64 {
        if mean_square <= 0.0 {
            // A point: normalising leaves it all zeros, whose bound is 0.
            return 0.0;
        }
        let n = self.resolution as isize;
        let h = self.harmonics as isize;
        // This runs once per atlas curve: each magnitude is taken once, for both directions,
        // by a plain square root (`norm` is `hypot`, several times slower).
        let mut magnitudes = [0.0; 2 * MAX_HARMONICS + 1];
        let magnitudes = &mut magnitudes[..(2 * h + 1) as usize];
        let mut cc = 0.0;
        for (slot, k) in magnitudes.iter_mut().zip(-h..=h) {
            if k == 0 {
                continue;
            }
            let power = spectrum[k.rem_euclid(n) as usize].norm_sqr();
            *slot = power.sqrt();
            cc += power;
        }
        let mut best = f64::INFINITY;
        for flip in [false, true] {
            let (mut cq, mut qq) = (0.0, 0.0);
            for (index, &c) in magnitudes.iter().enumerate() {
                let k = index as isize - h;
                let q = query.magnitudes[(if flip { -k } else { k } + h) as usize];
                cq += c * q;
                qq += q * q;
            }
            let bound = if qq > 0.0 { cc - cq * cq / qq } else { cc };
            best = best.min(bound);
        }
        // Parseval: sum_i |x_i|^2 = sum_k |X_k|^2 / n; the mean over points divides by n again.
        (best / (n * n) as f64 / mean_square).max(0.0)
    }

    /// Exact best mean squared residual and whether it was the mirrored match.
    fn exact(&self, spectrum: &[Complex64], query: &QuerySpectra, plan: &mut Plan) -> (f64, bool) {
        let n = self.resolution;
        let curve_energy: f64 = spectrum.iter().map(|z| z.norm_sqr()).sum::<f64>() / n as f64;
        let mut best = (f64::INFINITY, false);
        for (mirrored, q) in &query.kinds {
            plan.product.copy_from_slice(spectrum);
            plan.fft.correlate_spectra(q, &mut plan.product);
            // Unnormalised inverse FFT: product[s] = n * <q shifted by s, c>.
            let peak = plan
                .product
                .iter()
                .map(|z| z.norm_sqr())
                .fold(0.0, f64::max)
                / (n * n) as f64;
            let residual = (curve_energy - peak / query.energy) / n as f64;
            if residual < best.0 {
                best = (residual.max(0.0), *mirrored);
            }
        }
        best
    }

    /// Puts the spectrum of atlas curve `index`, subsampled but neither centred nor scaled,
    /// in `plan.spectrum`, and returns the centred curve's mean squared radius.
    fn raw_spectrum_of(&self, atlas: &Atlas, index: usize, plan: &mut Plan) -> f64 {
        let n = plan.n;
        subsample_scan_curve(atlas, index, &mut plan.spectrum);
        // Two read-only passes (a curve far from the origin would lose digits in a one-pass
        // variance).
        let mean = plan.spectrum.iter().sum::<Complex64>() / n as f64;
        let mean_square = plan
            .spectrum
            .iter()
            .map(|z| (z - mean).norm_sqr())
            .sum::<f64>()
            / n as f64;
        plan.fft.forward(&mut plan.spectrum);
        mean_square
    }

    /// Puts the spectrum of atlas curve `index`, centred and scaled to unit RMS radius, in
    /// `plan.spectrum`.
    fn spectrum_of(&self, atlas: &Atlas, index: usize, plan: &mut Plan) {
        subsample_scan_curve(atlas, index, &mut plan.spectrum);
        normalise(&mut plan.spectrum);
        plan.fft.forward(&mut plan.spectrum);
    }
}

/// Atlas curve `index`'s scan curve subsampled to `out.len()` points ([`subsample`]).
fn subsample_scan_curve(atlas: &Atlas, index: usize, out: &mut [Complex64]) {
    let mut buffer = [[0.0f32; 2]; linksmith_atlas::format::SCAN_POINTS];
    let curve = atlas.scan_curve(index).points(&mut buffer);
    subsample(
        |i| [f64::from(curve[i][0]), f64::from(curve[i][1])],
        curve.len(),
        out.len(),
        out,
    );
}

impl Retriever for ExactRetriever {
    fn name(&self) -> &str {
        "exact"
    }

    fn retrieve(&self, atlas: &Atlas, query: &Query, count: usize) -> Result<Vec<Candidate>> {
        if query.curve.len() < 3 {
            return Err(Error::Query("the query has fewer than 3 points".into()));
        }
        if self.harmonics > MAX_HARMONICS {
            return Err(Error::Query(format!(
                "at most {MAX_HARMONICS} harmonics, got {}",
                self.harmonics
            )));
        }
        if self.resolution < 2 * self.harmonics + 1 {
            return Err(Error::Query(format!(
                "resolution {} is too coarse for {} harmonics",
                self.resolution, self.harmonics
            )));
        }
        let mut plan = Plan::new(self.resolution);
        let spectra = self.query_spectra(query, &mut plan);
        let eligible = |index: usize| query.eligible(atlas, index);

        // Per shard of the atlas's rows, in parallel: lower bounds for the shard's eligible
        // curves, then exact scores in increasing order of bound until the next bound
        // exceeds the running count-th best exact score over every shard scored so far
        // (shared, so shards met later prune against what the earlier ones found). The
        // result is the exact top count whatever the order shards run in: a curve is only
        // skipped when its bound, hence its score, is above a score that count others beat.
        // Memory is one shard's bounds per thread, whatever the atlas size.
        let order = |a: &(f64, u32), b: &(f64, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
        let by_score = |a: &Candidate, b: &Candidate| {
            a.score
                .total_cmp(&b.score)
                .then(a.atlas_index.cmp(&b.atlas_index))
        };
        let best: Mutex<Vec<Candidate>> = Mutex::new(Vec::with_capacity(2 * count));
        // The count-th best score so far as f64 bits (non-negative, so bits order as values).
        let threshold = AtomicU64::new(f64::INFINITY.to_bits());
        let eligible_total = AtomicUsize::new(0);
        let publish = |found: &mut Vec<Candidate>| {
            if found.is_empty() {
                return;
            }
            let mut best = best.lock().unwrap_or_else(|p| p.into_inner());
            best.append(found);
            best.sort_unstable_by(by_score);
            best.truncate(count);
            if best.len() == count
                && let Some(last) = best.last()
            {
                threshold.fetch_min(last.score.max(0.0).to_bits(), Ordering::Relaxed);
            }
        };
        let rows = self.shard_rows.max(1);
        let shards = atlas.len().div_ceil(rows);
        (0..shards).into_par_iter().for_each_init(
            || {
                (
                    Plan::new(self.resolution),
                    Vec::with_capacity(rows),
                    Vec::new(),
                )
            },
            |(plan, bounds, found): &mut (Plan, Vec<(f64, u32)>, Vec<Candidate>), shard| {
                let start = shard * rows;
                let end = (start + rows).min(atlas.len());
                bounds.clear();
                for i in (start..end).filter(|&i| eligible(i)) {
                    let mean_square = self.raw_spectrum_of(atlas, i, plan);
                    let bound = self.lower_bound(&plan.spectrum, mean_square, &spectra);
                    // Less a hair: rounding must not make a bound exceed its exact score.
                    bounds.push((bound * (1.0 - 1e-9), i as u32));
                }
                eligible_total.fetch_add(bounds.len(), Ordering::Relaxed);
                bounds.sort_unstable_by(order);
                for (k, &(bound, index)) in bounds.iter().enumerate() {
                    if bound > f64::from_bits(threshold.load(Ordering::Relaxed)) {
                        break;
                    }
                    let index = index as usize;
                    self.spectrum_of(atlas, index, plan);
                    let spectrum = std::mem::take(&mut plan.spectrum);
                    let (score, mirrored) = self.exact(&spectrum, &spectra, plan);
                    plan.spectrum = spectrum;
                    found.push(Candidate {
                        atlas_index: index,
                        score,
                        mirrored,
                    });
                    // Share what this shard found now and then, so the threshold tightens
                    // for every shard while this one is still being scored.
                    if (k + 1) % PUBLISH_EVERY == 0 {
                        publish(found);
                    }
                }
                publish(found);
            },
        );
        if eligible_total.into_inner() == 0 {
            return Err(Error::NothingEligible {
                max_joints: query.max_joints.unwrap_or(0),
            });
        }
        let scored = best.into_inner().unwrap_or_else(|p| p.into_inner());
        Ok(scored)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bound from the raw spectrum is the bound of the centred, unit-RMS curve, and at
    /// most the exact score.
    #[test]
    fn the_raw_bound_is_the_normalised_curves_bound_and_below_its_score() {
        let retriever = ExactRetriever::default();
        let n = retriever.resolution;
        let curve = |phase: f64, offset: [f64; 2], size: f64| -> Vec<[f64; 2]> {
            (0..200)
                .map(|i| {
                    let t = std::f64::consts::TAU * i as f64 / 200.0;
                    [
                        offset[0] + size * (t.cos() + 0.3 * (2.0 * t + phase).cos()),
                        offset[1] + size * (0.6 * t.sin() + 0.2 * (3.0 * t).sin()),
                    ]
                })
                .collect()
        };
        let query = Query {
            curve: curve(0.4, [0.0, 0.0], 1.0),
            target: Vec::new(),
            closed: true,
            max_joints: None,
            min_joints: None,
            allow_mirror: true,
            exclude_test_split: false,
        };
        let mut plan = Plan::new(n);
        let spectra = retriever.query_spectra(&query, &mut plan);
        for (phase, offset, size) in [
            (0.0, [0.0, 0.0], 1.0),
            (1.3, [5.0, -2.0], 0.01),
            (2.9, [-30.0, 7.0], 40.0),
        ] {
            let points = curve(phase, offset, size);
            let mut normalised = vec![Complex64::new(0.0, 0.0); n];
            coarse(|i| points[i], points.len(), n, &mut normalised);
            plan.fft.forward(&mut normalised);
            let expected = retriever.lower_bound(&normalised, 1.0, &spectra);
            let mut raw = vec![Complex64::new(0.0, 0.0); n];
            subsample(|i| points[i], points.len(), n, &mut raw);
            let mean: Complex64 = raw.iter().sum::<Complex64>() / n as f64;
            let mean_square = raw.iter().map(|z| (z - mean).norm_sqr()).sum::<f64>() / n as f64;
            plan.fft.forward(&mut raw);
            let bound = retriever.lower_bound(&raw, mean_square, &spectra);
            assert!(
                (bound - expected).abs() <= 1e-12 * expected.max(1e-3),
                "{bound} against {expected}"
            );
            let (score, _) = retriever.exact(&normalised, &spectra, &mut plan);
            assert!(bound <= score + 1e-12, "bound {bound}, score {score}");
        }
        // A single point: the bound is 0.
        let spectrum = vec![Complex64::new(3.0, 1.0); n];
        assert_eq!(retriever.lower_bound(&spectrum, 0.0, &spectra), 0.0);
    }
}
