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
//!
//! One module per metric: `chamfer` (nearest-neighbour grid, Chamfer distance and its
//! subgradient), `ordered` (ordered distance over all shifts by FFT, ends-matched for open
//! curves), `sub_arc` (an open target against the best part of a closed path).

mod chamfer;
mod ordered;
mod sub_arc;

pub use chamfer::*;
pub use ordered::*;
pub use sub_arc::*;

fn squared_distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    dx * dx + dy * dy
}

#[cfg(test)]
pub(crate) mod test_support {
    use rand::Rng;
    use rand_chacha::ChaCha8Rng;

    pub(crate) fn random_curve(rng: &mut ChaCha8Rng, n: usize) -> Vec<[f64; 2]> {
        (0..n)
            .map(|_| [rng.random_range(-2.0..2.0), rng.random_range(-1.0..3.0)])
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::random_curve;
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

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
