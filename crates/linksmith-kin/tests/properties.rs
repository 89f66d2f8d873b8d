//! Invariants of the simulator and its gradient on seeded random mechanisms.

use std::f64::consts::TAU;

use linksmith_kin::random::{RandomOptions, random_mechanism};
use linksmith_kin::{
    Adjoint, Batch, CrankAngles, Linkage, Parallelism, Trajectories, gradient_batch, simulate,
    simulate_batch, value_and_gradient,
};
use linksmith_mech::{Mechanism, MechanismJson};
use proptest::prelude::*;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

/// A random mechanism with its joints renumbered at random, so ground joints, the crank and
/// the target sit at arbitrary indices and the input is not in solving order.
fn shuffled_mechanism(seed: u64, joints: usize) -> Mechanism {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let base = random_mechanism(
        &mut rng,
        RandomOptions {
            joints,
            check_steps: 100,
            margin: 0.05,
            ..Default::default()
        },
    );
    let n = base.joint_count();
    let mut new_index: Vec<usize> = (0..n).collect();
    new_index.shuffle(&mut rng);
    let spec = base.spec();
    let mut positions = vec![[0.0; 2]; n];
    let mut ground = vec![false; n];
    for old in 0..n {
        positions[new_index[old]] = spec.positions[old];
        ground[new_index[old]] = spec.ground[old];
    }
    Mechanism::new(MechanismJson {
        positions,
        ground,
        edges: spec
            .edges
            .iter()
            .map(|&[i, j]| [new_index[i], new_index[j]])
            .collect(),
        crank: [new_index[spec.crank[0]], new_index[spec.crank[1]]],
        target: new_index[spec.target],
        ..spec.clone()
    })
    .unwrap()
}

/// A smooth loss on the target's path and one other moving joint's path.
fn loss_of(
    paths: &Trajectories,
    target: usize,
    other: usize,
    adjoint: Option<&mut Adjoint>,
) -> f64 {
    let mut value = 0.0;
    let mut grads = Vec::new();
    for (weight, joint) in [(1.0, target), (0.3, other)] {
        let (x, y) = paths.path(joint);
        let mut gx = vec![0.0; x.len()];
        let mut gy = vec![0.0; x.len()];
        for t in 0..x.len() {
            let w = (t as f64 * 0.37).sin();
            value +=
                weight * (w * x[t] + 0.5 * x[t] * x[t] + x[t] * y[t] - 0.25 * y[t] * y[t] * y[t]);
            gx[t] = weight * (w + x[t] + y[t]);
            gy[t] = weight * (x[t] - 0.75 * y[t] * y[t]);
        }
        grads.push((joint, gx, gy));
    }
    if let Some(adjoint) = adjoint {
        for (joint, gx, gy) in grads {
            let (ax, ay) = adjoint.joint_mut(joint);
            for t in 0..gx.len() {
                ax[t] += gx[t];
                ay[t] += gy[t];
            }
        }
    }
    value
}

fn loss_at(linkage: &Linkage, positions: &[[f64; 2]], angles: &CrankAngles, other: usize) -> f64 {
    let mut paths = Trajectories::default();
    assert!(simulate(linkage, positions, angles, &mut paths).is_full());
    loss_of(&paths, linkage.target(), other, None)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Reverse-mode gradient equals central finite differences (Richardson-extrapolated,
    /// so truncation error is far below the tolerance) to 1e-6 relative to the gradient's
    /// largest component.
    #[test]
    fn gradient_matches_finite_differences(seed in 0u64..1_000_000, joints in 4usize..=20) {
        let mechanism = shuffled_mechanism(seed, joints);
        let linkage = Linkage::new(&mechanism);
        let angles = CrankAngles::linspace(0.3, 0.3 + TAU, 48);
        let other = mechanism.crank().tip;
        let positions = mechanism.positions().to_vec();
        let mut paths = Trajectories::default();
        let mut adjoint = Adjoint::default();
        let mut gradient = vec![[0.0; 2]; positions.len()];
        let target = linkage.target();
        value_and_gradient(&linkage, &positions, &angles, &mut paths, &mut adjoint, &mut gradient,
            |paths, adjoint| loss_of(paths, target, other, Some(adjoint))).unwrap();
        let scale = gradient.iter().flatten().fold(0.0_f64, |m, g| m.max(g.abs()));
        prop_assert!(scale > 0.0);
        for joint in 0..positions.len() {
            for d in 0..2 {
                let central = |h: f64| {
                    let mut plus = positions.clone();
                    plus[joint][d] += h;
                    let mut minus = positions.clone();
                    minus[joint][d] -= h;
                    (loss_at(&linkage, &plus, &angles, other) - loss_at(&linkage, &minus, &angles, other)) / (2.0 * h)
                };
                let h = 1e-4;
                let numeric = (4.0 * central(h / 2.0) - central(h)) / 3.0;
                let error = (gradient[joint][d] - numeric).abs() / scale;
                prop_assert!(error < 1e-6,
                    "joint {} coord {}: analytic {} numeric {} (relative error {:e})",
                    joint, d, gradient[joint][d], numeric, error);
            }
        }
    }

    /// Every link keeps its length at every simulated angle.
    #[test]
    fn links_keep_their_lengths(seed in 0u64..1_000_000, joints in 4usize..=20) {
        let mechanism = shuffled_mechanism(seed, joints);
        let linkage = Linkage::new(&mechanism);
        let angles = CrankAngles::linspace(0.0, TAU, 500);
        let mut paths = Trajectories::default();
        prop_assert!(simulate(&linkage, mechanism.positions(), &angles, &mut paths).is_full());
        for &[i, j] in mechanism.edges() {
            let p = mechanism.positions();
            let length = (p[i][0] - p[j][0]).hypot(p[i][1] - p[j][1]);
            for t in 0..angles.len() {
                let (a, b) = (paths.point(i, t), paths.point(j, t));
                let now = (a[0] - b[0]).hypot(a[1] - b[1]);
                prop_assert!((now - length).abs() < 1e-9,
                    "link {}-{} at step {}: {} vs {}", i, j, t, now, length);
            }
        }
    }

    /// At the crank angle of the stored configuration, the solver returns that configuration.
    #[test]
    fn stored_configuration_is_reproduced(seed in 0u64..1_000_000, joints in 4usize..=20) {
        let mechanism = shuffled_mechanism(seed, joints);
        let linkage = Linkage::new(&mechanism);
        let crank = mechanism.crank();
        let p = mechanism.positions();
        let start = (p[crank.tip][1] - p[crank.pivot][1]).atan2(p[crank.tip][0] - p[crank.pivot][0]);
        let mut paths = Trajectories::default();
        prop_assert!(simulate(&linkage, p, &CrankAngles::from_angles(vec![start]), &mut paths).is_full());
        for (joint, q) in p.iter().enumerate() {
            let r = paths.point(joint, 0);
            prop_assert!((r[0] - q[0]).abs() < 1e-9 && (r[1] - q[1]).abs() < 1e-9);
        }
    }
}

#[test]
fn batch_results_do_not_depend_on_parallelism() {
    let mechanisms: Vec<Mechanism> = (0..24)
        .map(|seed| shuffled_mechanism(seed, 4 + (seed as usize % 17)))
        .collect();
    let batch = Batch::from_mechanisms(&mechanisms);
    let angles = CrankAngles::linspace(0.0, TAU, 300);
    let sequential = simulate_batch(&batch, &angles, Parallelism::Sequential);
    let parallel = simulate_batch(&batch, &angles, Parallelism::Rayon);
    assert_eq!(sequential, parallel);
    let loss = |index: usize, paths: &Trajectories, adjoint: &mut Adjoint| {
        let target = batch.items[index].linkage.target();
        loss_of(paths, target, target, Some(adjoint))
    };
    let a = gradient_batch(&batch, &angles, Parallelism::Sequential, loss);
    let b = gradient_batch(&batch, &angles, Parallelism::Rayon, loss);
    assert_eq!(a, b);
    assert!(a.iter().all(Option::is_some));
}

fn four_bar(json: &str) -> Mechanism {
    Mechanism::from_json_str(json, "test").unwrap()
}

#[test]
fn locking_is_reported_at_the_first_failing_angle() {
    // Crank radius 1 about the origin, rocker pivot at (3, 0), coupler 1.5, rocker 1.2: the
    // dyad fails once the tip is farther than 2.7 from (3, 0), i.e. when cos t < 0.45167.
    let k = {
        // Intersection of |k - (1,0)| = 1.5 and |k - (3,0)| = 1.2, upper branch.
        let x = (1.5f64 * 1.5 - 1.2 * 1.2 + 4.0) / 4.0 + 1.0;
        let y = (1.5f64 * 1.5 - (x - 1.0) * (x - 1.0)).sqrt();
        [x, y]
    };
    let mechanism = four_bar(&format!(
        r#"{{"positions": [[0,0],[1,0],[3,0],[{},{}]], "ground": [true,false,true,false],
            "edges": [[0,1],[1,3],[2,3]], "crank": [0,1], "target": 3}}"#,
        k[0], k[1]
    ));
    let linkage = Linkage::new(&mechanism);
    let angles = CrankAngles::linspace(0.0, TAU, 1000);
    let mut paths = Trajectories::default();
    let lock = simulate(&linkage, mechanism.positions(), &angles, &mut paths)
        .lock()
        .expect("this four-bar cannot turn fully");
    let limit = ((10.0 - 2.7 * 2.7) / 6.0_f64).acos();
    assert_eq!(lock.joint, 3);
    assert!(angles.angles()[lock.index] > limit);
    assert!(angles.angles()[lock.index - 1] <= limit);
    assert_eq!(lock.angle, angles.angles()[lock.index]);
    for joint in 0..4 {
        let (x, y) = paths.path(joint);
        assert!(x.iter().chain(y).all(|v| v.is_finite()));
    }
}

#[test]
fn coinciding_parents_lock_without_nan() {
    // The rocker pivot (1, 0) lies on the crank circle: at crank angle 0 the tip lands
    // exactly on it, the dyad's parents coincide and the joint is undefined.
    let mechanism = four_bar(
        r#"{"positions": [[0,0],[0,1],[1,0],[0.2,2]], "ground": [true,false,true,false],
            "edges": [[0,1],[1,3],[2,3]], "crank": [0,1], "target": 3}"#,
    );
    let linkage = Linkage::new(&mechanism);
    let angles = CrankAngles::from_angles(vec![std::f64::consts::FRAC_PI_2, 0.0, 1.0]);
    let mut paths = Trajectories::default();
    let lock = simulate(&linkage, mechanism.positions(), &angles, &mut paths)
        .lock()
        .expect("parents coincide at angle 0");
    assert_eq!((lock.index, lock.joint), (1, 3));
    let (x, y) = paths.path(3);
    assert!(x.iter().chain(y).all(|v| v.is_finite()));
    assert_eq!(paths.point(3, 1), paths.point(3, 0));
}

#[test]
fn generator_is_deterministic_and_valid() {
    for joints in [4, 8, 14, 20] {
        let a = random_mechanism(
            &mut ChaCha8Rng::seed_from_u64(7),
            RandomOptions {
                joints,
                ..Default::default()
            },
        );
        let b = random_mechanism(
            &mut ChaCha8Rng::seed_from_u64(7),
            RandomOptions {
                joints,
                ..Default::default()
            },
        );
        assert_eq!(a, b);
        assert_eq!(a.joint_count(), joints);
        let linkage = Linkage::new(&a);
        let mut paths = Trajectories::default();
        let angles = CrankAngles::linspace(0.0, TAU, 2000);
        assert!(simulate(&linkage, a.positions(), &angles, &mut paths).is_full());
    }
}
