//! The one FFT engine of the workspace: forward and inverse transforms of complex sequences
//! (points `x + iy`) and cyclic cross-correlations through them. The ordered distance over
//! all shifts, the sub-arc and similarity window searches, the exact retriever's atlas scan
//! and the Fourier smoothing all use it, so plans, scratch space and the correlation
//! formula live in one place.
//!
//! Transforms are unnormalised (rustfft's convention): `inverse(forward(z)) = n z`. Callers
//! scale where they read values, which keeps every result bit-identical to computing the
//! correlation by the same transforms by hand.

use std::sync::Arc;

use rustfft::{Fft, FftPlanner};

pub use rustfft::num_complex::Complex64;

/// Makes [`Correlator`]s, sharing plans (and their sub-plans) between sizes: keep one while
/// searching over many lengths.
pub struct FftEngine {
    planner: FftPlanner<f64>,
}

impl Default for FftEngine {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for FftEngine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FftEngine").finish_non_exhaustive()
    }
}

thread_local! {
    static THREAD_ENGINE: std::cell::RefCell<FftEngine> = std::cell::RefCell::new(FftEngine::new());
}

impl FftEngine {
    /// An engine with no plans yet.
    pub fn new() -> Self {
        Self {
            planner: FftPlanner::new(),
        }
    }

    /// Runs `f` with this thread's engine, whose plans outlive the call: a worker pool's
    /// threads then plan each size once, where an engine per parallel task planned the
    /// re-ranking's two dozen sizes (many prime, the costliest to plan) over again in every
    /// task. A nested call on the same thread gets a fresh engine.
    pub fn with_thread_local<R>(f: impl FnOnce(&mut FftEngine) -> R) -> R {
        THREAD_ENGINE.with(|cell| match cell.try_borrow_mut() {
            Ok(mut engine) => f(&mut engine),
            Err(_) => f(&mut FftEngine::new()),
        })
    }

    /// Transforms and correlations of length `n` (`n >= 1`).
    pub fn correlator(&mut self, n: usize) -> Correlator {
        let n = n.max(1);
        let forward = self.planner.plan_fft_forward(n);
        let inverse = self.planner.plan_fft_inverse(n);
        let scratch_len = forward
            .get_inplace_scratch_len()
            .max(inverse.get_inplace_scratch_len());
        Correlator {
            n,
            forward,
            inverse,
            scratch: vec![Complex64::new(0.0, 0.0); scratch_len],
        }
    }
}

/// Transforms of one length, with their scratch space.
#[derive(Clone)]
pub struct Correlator {
    n: usize,
    forward: Arc<dyn Fft<f64>>,
    inverse: Arc<dyn Fft<f64>>,
    scratch: Vec<Complex64>,
}

impl std::fmt::Debug for Correlator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Correlator")
            .field("n", &self.n)
            .finish_non_exhaustive()
    }
}

impl Correlator {
    /// Transforms of length `n` (`n >= 1`) from the thread's engine
    /// ([`FftEngine::with_thread_local`]).
    pub fn new(n: usize) -> Self {
        FftEngine::with_thread_local(|engine| engine.correlator(n))
    }

    /// The sequence length.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false: the length is at least 1.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// `data <- FFT(data)` (unnormalised, `X_k = sum_t x_t e^{-2 pi i k t / n}`).
    pub fn forward(&mut self, data: &mut [Complex64]) {
        self.forward.process_with_scratch(data, &mut self.scratch);
    }

    /// `data <- n IFFT(data)` (unnormalised).
    pub fn inverse(&mut self, data: &mut [Complex64]) {
        self.inverse.process_with_scratch(data, &mut self.scratch);
    }

    /// With `a_spectrum = FFT(a)` and `data = FFT(b)` on entry, leaves
    /// `data[s] = n sum_t conj(a_t) b_{(t+s) mod n}`, the cyclic cross-correlation of every
    /// shift at once (divide by `n` to read it).
    pub fn correlate_spectra(&mut self, a_spectrum: &[Complex64], data: &mut [Complex64]) {
        for (d, a) in data.iter_mut().zip(a_spectrum) {
            *d = a.conj() * *d;
        }
        self.inverse(data);
    }
}

/// Points as complex numbers `(x - cx) + i (y - cy)`, the form every transform takes.
pub fn centred_complex(points: &[[f64; 2]], centre: [f64; 2]) -> Vec<Complex64> {
    points
        .iter()
        .map(|p| Complex64::new(p[0] - centre[0], p[1] - centre[1]))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn correlation_matches_the_direct_sum_for_every_shift() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut engine = FftEngine::new();
        for n in [1, 2, 7, 64, 97, 200] {
            let random = |rng: &mut ChaCha8Rng| -> Vec<Complex64> {
                (0..n)
                    .map(|_| {
                        Complex64::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
                    })
                    .collect()
            };
            let (a, b) = (random(&mut rng), random(&mut rng));
            let mut correlator = engine.correlator(n);
            let mut a_spectrum = a.clone();
            correlator.forward(&mut a_spectrum);
            let mut data = b.clone();
            correlator.forward(&mut data);
            correlator.correlate_spectra(&a_spectrum, &mut data);
            for s in 0..n {
                let direct: Complex64 = (0..n).map(|t| a[t].conj() * b[(t + s) % n]).sum();
                let fft = data[s] / n as f64;
                assert!((fft - direct).norm() < 1e-12 * n as f64, "n {n} shift {s}");
            }
        }
    }

    #[test]
    fn inverse_undoes_forward_up_to_n() {
        let mut correlator = Correlator::new(12);
        let z: Vec<Complex64> = (0..12)
            .map(|i| Complex64::new(i as f64, -(i as f64) / 3.0))
            .collect();
        let mut w = z.clone();
        correlator.forward(&mut w);
        correlator.inverse(&mut w);
        for (a, b) in z.iter().zip(&w) {
            assert!((a * 12.0 - b).norm() < 1e-12);
        }
    }
}
