//! Property tests over random curves: metric identities and invariances, FFT and grid
//! implementations against their brute-force oracles, registration against the grid search,
//! and subgradients against central finite differences.

use std::f64::consts::PI;

use linksmith_curve::*;
use proptest::prelude::*;

type Curve = Vec<[f64; 2]>;

/// Random point sequences (curves in the loose sense: any order, any spacing).
fn curve(min: usize, max: usize) -> impl Strategy<Value = Curve> {
    prop::collection::vec((-10.0..10.0f64, -10.0..10.0f64), min..max)
        .prop_map(|v| v.into_iter().map(|(x, y)| [x, y]).collect())
}

/// Two curves of the same length.
fn curve_pair(min: usize, max: usize) -> impl Strategy<Value = (Curve, Curve)> {
    (min..max).prop_flat_map(|n| (curve(n, n + 1), curve(n, n + 1)))
}

fn similarity() -> impl Strategy<Value = Similarity> {
    (-5.0..5.0f64, -5.0..5.0f64, 0.1..10.0f64, -PI..PI).prop_map(|(tx, ty, scale, angle)| {
        Similarity {
            translation: [tx, ty],
            scale,
            angle,
            mirrored: false,
        }
    })
}

fn roll(b: &[[f64; 2]], k: usize) -> Curve {
    let n = b.len();
    (0..n).map(|j| b[(j + k) % n]).collect()
}

fn wrap_angle(a: f64) -> f64 {
    let mut a = a % (2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    }
    if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

proptest! {
    #[test]
    fn identical_curves_have_zero_distances(a in curve(3, 80)) {
        prop_assert_eq!(chamfer_distance(&a, &a), 0.0);
        let od = ordered_distance(&a, &a).unwrap();
        prop_assert!(od.raw < 1e-24, "{:?}", od);
        prop_assert_eq!(ordered_distance_open(&a, &a).unwrap().raw, 0.0);
    }

    #[test]
    fn chamfer_is_symmetric_and_grid_equals_brute_force((a, b) in (curve(1, 120), curve(1, 120))) {
        let ab = chamfer_distance(&a, &b);
        prop_assert!((ab - chamfer_distance(&b, &a)).abs() <= 1e-12 * ab.max(1.0));
        let brute = chamfer_distance_brute_force(&a, &b);
        prop_assert!((ab - brute).abs() <= 1e-12 * brute.max(1.0), "{} vs {}", ab, brute);
    }

    #[test]
    fn fft_ordered_distance_equals_brute_force((a, b) in curve_pair(1, 70)) {
        let fft = ordered_distance(&a, &b).unwrap();
        let brute = ordered_distance_brute_force(&a, &b).unwrap();
        prop_assert!((fft.raw - brute.raw).abs() <= 1e-9, "{:?} vs {:?}", fft, brute);
        prop_assert!((fft.value - 2.0 * PI * fft.raw).abs() <= 1e-12 * fft.value.max(1.0));
        // The reported correspondence really achieves the reported value.
        let at = ordered_distance_raw_at(&a, &b, fft.shift, fft.reversed).unwrap();
        prop_assert_eq!(at, fft.raw);
    }

    #[test]
    fn ordered_distance_ignores_start_point_and_direction(
        (a, b) in curve_pair(2, 70),
        k in 0usize..1000,
    ) {
        let base = ordered_distance(&a, &b).unwrap().raw;
        let rolled = roll(&b, k % b.len());
        let mut reversed = rolled.clone();
        reversed.reverse();
        for other in [&rolled, &reversed] {
            let v = ordered_distance(&a, other).unwrap().raw;
            prop_assert!((v - base).abs() <= 1e-9 * base.max(1.0), "{} vs {}", v, base);
        }
        // Open: direction only.
        let open = ordered_distance_open(&a, &b).unwrap().raw;
        let mut rb = b.clone();
        rb.reverse();
        prop_assert!((ordered_distance_open(&a, &rb).unwrap().raw - open).abs() <= 1e-12 * open.max(1.0));
    }

    #[test]
    fn metrics_are_similarity_invariant_after_normalisation(
        (a, b) in curve_pair(5, 60),
        t in similarity(),
    ) {
        let na = normalize(&a).unwrap().points;
        let nb = normalize(&b).unwrap().points;
        let ta = normalize(&t.apply_all(&a)).unwrap().points;
        let tb = normalize(&t.apply_all(&b)).unwrap().points;
        // The normalised curves themselves agree (canonical rotation), up to rounding.
        for (p, q) in na.iter().zip(&ta) {
            prop_assert!((p[0] - q[0]).abs() < 1e-9 && (p[1] - q[1]).abs() < 1e-9);
        }
        let od = ordered_distance(&na, &nb).unwrap().raw;
        let od_t = ordered_distance(&ta, &tb).unwrap().raw;
        prop_assert!((od - od_t).abs() < 1e-9, "{} vs {}", od, od_t);
        let cd = chamfer_distance(&na, &nb);
        let cd_t = chamfer_distance(&ta, &tb);
        prop_assert!((cd - cd_t).abs() < 1e-9, "{} vs {}", cd, cd_t);
    }

    #[test]
    fn closed_form_registration_never_worse_than_grid_search(
        (a, b) in curve_pair(4, 40),
        mirror in any::<bool>(),
        closed in any::<bool>(),
    ) {
        let options = RegistrationOptions { closed, allow_mirror: mirror };
        let exact = register(&a, &b, options).unwrap();
        let grid = register_grid_search(&a, &b, 100, options).unwrap();
        prop_assert!(exact.residual <= grid.residual + 1e-9, "{:?} vs {:?}", exact, grid);
        // The residual is what the transform achieves.
        let moved = exact.apply_all(&a);
        let direct = if closed {
            ordered_distance_raw_at(&moved, &b, exact.shift, exact.reversed).unwrap()
        } else {
            ordered_distance_raw_at(&moved, &b, 0, exact.reversed).unwrap()
        };
        prop_assert!((direct - exact.residual).abs() <= 1e-9 * direct.max(1.0));
    }

    #[test]
    fn registration_matches_grid_search_on_grid_angles(
        a in curve(5, 40),
        k in 0usize..100,
        shift in 0usize..1000,
        scale in 0.2..5.0f64,
        tx in -3.0..3.0f64,
    ) {
        let angle = 2.0 * PI * k as f64 / 100.0;
        let t = Similarity { translation: [tx, -tx], scale, angle, mirrored: false };
        let b = roll(&t.apply_all(&a), shift % a.len());
        let options = RegistrationOptions::default();
        let exact = register(&a, &b, options).unwrap();
        let grid = register_grid_search(&a, &b, 100, options).unwrap();
        let size = rms_radius(&b).powi(2);
        prop_assert!(exact.residual <= 1e-18 * size.max(1.0) * 1e6, "{:?}", exact);
        prop_assert!(grid.residual <= 1e-18 * size.max(1.0) * 1e6, "{:?}", grid);
        prop_assert!(wrap_angle(exact.angle - grid.angle).abs() < 1e-9, "{} vs {}", exact.angle, grid.angle);
        prop_assert!((exact.scale - grid.scale).abs() < 1e-9 * scale);
        prop_assert_eq!((exact.shift, exact.reversed), (grid.shift, grid.reversed));
    }

    #[test]
    fn gradients_match_central_differences((target, path) in curve_pair(3, 30)) {
        let h = 1e-6;
        let mut grad = vec![[0.0; 2]; path.len()];
        let mut workspace = ChamferWorkspace::new();
        let cd = workspace.chamfer_distance_grad(&target, &path, &mut grad).unwrap();
        prop_assert!((cd - chamfer_distance(&target, &path)).abs() < 1e-12);
        let mut plan = OrderedDistancePlan::new(path.len()).unwrap();
        let mut od_grad = vec![[0.0; 2]; path.len()];
        plan.ordered_distance_grad(&target, &path, &mut od_grad).unwrap();
        let mut cd_f = |p: &[[f64; 2]]| chamfer_distance(&target, p);
        check_gradient(&path, &grad, h, &mut cd_f)?;
        let mut od_f = |p: &[[f64; 2]]| ordered_distance(&target, p).unwrap().raw;
        check_gradient(&path, &od_grad, h, &mut od_f)?;
    }
}

/// Compares a subgradient with central differences wherever the function is smooth at the
/// step size (the one-sided differences agree); at kinks (a nearest neighbour or the argmin
/// shift switching within the step) there is nothing to compare.
fn check_gradient(
    path: &[[f64; 2]],
    grad: &[[f64; 2]],
    h: f64,
    f: &mut dyn FnMut(&[[f64; 2]]) -> f64,
) -> Result<(), TestCaseError> {
    let f0 = f(path);
    let mut compared = 0;
    for j in 0..path.len() {
        for c in 0..2 {
            let mut plus = path.to_vec();
            plus[j][c] += h;
            let mut minus = path.to_vec();
            minus[j][c] -= h;
            let (fp, fm) = (f(&plus), f(&minus));
            let forward = (fp - f0) / h;
            let backward = (f0 - fm) / h;
            if (forward - backward).abs() > 1e-4 {
                continue;
            }
            let central = (fp - fm) / (2.0 * h);
            prop_assert!(
                (central - grad[j][c]).abs() < 1e-5,
                "point {} coord {}: finite difference {} vs gradient {}",
                j,
                c,
                central,
                grad[j][c]
            );
            compared += 1;
        }
    }
    prop_assert!(compared > 0, "no smooth coordinate to compare");
    Ok(())
}

#[test]
fn resample_matches_the_checker_convention_on_a_hand_computed_case() {
    // lsref.uniformize([[0,0],[2,0],[2,1]], 4, closed=True): loop length 2 + 1 + sqrt 5,
    // samples at k * L / 4 for k = 0..4.
    let pts = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]];
    let l = 3.0 + 5f64.sqrt();
    let r = resample(&pts, 4, true);
    assert!((r[1][0] - l / 4.0).abs() < 1e-12 && r[1][1] == 0.0);
    let s = 2.0 * l / 4.0 - 2.0; // along the vertical segment
    assert!((r[2][0] - 2.0).abs() < 1e-12 && (r[2][1] - s).abs() < 1e-12);
    let back = 3.0 * l / 4.0 - 3.0; // along the closing segment (2,1) -> (0,0)
    let f = back / 5f64.sqrt();
    assert!((r[3][0] - (2.0 - 2.0 * f)).abs() < 1e-12 && (r[3][1] - (1.0 - f)).abs() < 1e-12);
    // And normalisation + smoothing keep what they promise on a resampled curve.
    let n = normalize(&resample(&pts, 50, true)).unwrap();
    assert!((rms_radius(&n.points) - 1.0).abs() < 1e-12);
    assert_eq!(smooth(&n.points, 7, true).len(), 50);
}
