//! Many mechanisms at once (any mix of sizes) over the same crank angles, in the dense
//! layout array libraries want (`[mechanism, joint, angle, xy]`, padded), and the gradient
//! of a loss on their paths with respect to every joint position: the Python package's
//! `simulate` and `simulate_with_grad`.

use linksmith_curve::metrics::{ChamferWorkspace, ordered_distance, ordered_distance_open};
use linksmith_kin::{
    Batch, CrankAngles, Lock, Parallelism, Trajectories, gradient_batch, simulate,
};
use linksmith_mech::Mechanism;
use rayon::prelude::*;

/// Most values a dense batch result may hold (8 GiB of f64): beyond, the caller should
/// split the batch.
pub const MAX_BATCH_VALUES: usize = 1 << 30;

/// Which joints' paths a batch simulation keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Joints {
    /// Every joint (the array is as wide as the largest mechanism).
    #[default]
    All,
    /// Each mechanism's target joint only (one row per mechanism: no padding, a fraction
    /// of the memory).
    Target,
}

/// Paths of a batch in one row-major array.
#[derive(Debug, Clone)]
pub struct BatchMotion {
    /// Joints per mechanism in the array (the largest mechanism's count, or 1 for
    /// [`Joints::Target`]).
    pub joints: usize,
    /// Crank angles.
    pub steps: usize,
    /// `[mechanisms, joints, steps, 2]`: NaN for padding joints and, for a mechanism that
    /// locks, from the angle where it locks on.
    pub positions: Vec<f64>,
    /// Where each mechanism locks, if it does.
    pub locks: Vec<Option<Lock>>,
}

fn dense_size(
    mechanisms: &[Mechanism],
    steps: usize,
    kept: Joints,
) -> anyhow::Result<(usize, usize)> {
    let joints = match kept {
        Joints::All => mechanisms
            .iter()
            .map(Mechanism::joint_count)
            .max()
            .unwrap_or(0),
        Joints::Target => usize::from(!mechanisms.is_empty()),
    };
    let values = mechanisms
        .len()
        .checked_mul(joints)
        .and_then(|v| v.checked_mul(steps))
        .and_then(|v| v.checked_mul(2))
        .filter(|&v| v <= MAX_BATCH_VALUES)
        .ok_or_else(|| {
            anyhow::anyhow!(
                "{} mechanisms x {joints} joints x {steps} angles is more than {MAX_BATCH_VALUES} \
                 values: simulate the batch in parts",
                mechanisms.len()
            )
        })?;
    Ok((joints, values))
}

fn check_angles(angles: &[f64]) -> anyhow::Result<()> {
    anyhow::ensure!(!angles.is_empty(), "angles must not be empty");
    if let Some((k, a)) = angles.iter().enumerate().find(|(_, a)| !a.is_finite()) {
        anyhow::bail!("angles[{k}] is {a}: crank angles must be finite");
    }
    Ok(())
}

/// Simulates every mechanism at `angles` (absolute crank angles, radians), in parallel,
/// keeping the paths of `kept` joints.
pub fn simulate_many(
    mechanisms: &[Mechanism],
    angles: &[f64],
    kept: Joints,
) -> anyhow::Result<BatchMotion> {
    check_angles(angles)?;
    let steps = angles.len();
    let (joints, values) = dense_size(mechanisms, steps, kept)?;
    let angles = CrankAngles::from_angles(angles.to_vec());
    let batch = Batch::from_mechanisms(mechanisms);
    let mut positions = vec![f64::NAN; values];
    let block = joints * steps * 2;
    let locks = if block == 0 {
        vec![None; mechanisms.len()]
    } else {
        // Each mechanism writes its own block of the array.
        positions
            .par_chunks_mut(block)
            .zip(batch.items.par_iter())
            .map_init(Trajectories::default, |paths, (out, item)| {
                let assembly = simulate(&item.linkage, &item.positions, &angles, paths);
                let assembled = assembly.lock().map_or(steps, |lock| lock.index);
                let rows: Vec<usize> = match kept {
                    Joints::All => (0..paths.joint_count()).collect(),
                    Joints::Target => vec![item.linkage.target()],
                };
                for (slot, joint) in rows.into_iter().enumerate() {
                    let (x, y) = paths.path(joint);
                    let row = &mut out[slot * steps * 2..(slot + 1) * steps * 2];
                    for t in 0..assembled {
                        row[2 * t] = x[t];
                        row[2 * t + 1] = y[t];
                    }
                }
                assembly.lock()
            })
            .collect()
    };
    Ok(BatchMotion {
        joints,
        steps,
        positions,
        locks,
    })
}

/// A loss on a batch's paths, for [`gradient_many`].
#[derive(Debug, Clone, Copy)]
pub enum PathLoss<'a> {
    /// `sum(weights * X)` over every joint, angle and coordinate; `weights` in the layout of
    /// [`BatchMotion::positions`] (padding entries ignored).
    Weighted(&'a [f64]),
    /// Chamfer distance between each mechanism's target-joint path and this curve.
    Chamfer(&'a [[f64; 2]]),
    /// Ordered distance (with its `2 * pi` factor) between each target-joint path and this
    /// curve, which must have one point per crank angle: over every cyclic shift and both
    /// directions when `closed`, ends matched otherwise.
    OrderedDistance { curve: &'a [[f64; 2]], closed: bool },
}

/// A loss value and its gradient with respect to every joint position (`[joints][x, y]`),
/// for each mechanism; `None` where it locks within `angles`.
pub type LossAndGradient = Option<(f64, Vec<[f64; 2]>)>;

/// The loss of each mechanism's paths at `angles` and its gradient with respect to the
/// mechanism's joint positions (link lengths follow the positions, as in simulation).
pub fn gradient_many(
    mechanisms: &[Mechanism],
    angles: &[f64],
    loss: PathLoss<'_>,
) -> anyhow::Result<Vec<LossAndGradient>> {
    check_angles(angles)?;
    let steps = angles.len();
    let (joints, values) = dense_size(mechanisms, steps, Joints::All)?;
    match loss {
        PathLoss::Weighted(weights) => anyhow::ensure!(
            weights.len() == values,
            "weights must have the shape [{}, {joints}, {steps}, 2] ({values} values), got {}",
            mechanisms.len(),
            weights.len()
        ),
        PathLoss::Chamfer(curve) => anyhow::ensure!(!curve.is_empty(), "the curve is empty"),
        PathLoss::OrderedDistance { curve, .. } => anyhow::ensure!(
            curve.len() == steps,
            "the ordered distance needs one curve point per crank angle: {} points, {steps} angles",
            curve.len()
        ),
    }
    let targets: Vec<usize> = mechanisms.iter().map(Mechanism::target).collect();
    let angles = CrankAngles::from_angles(angles.to_vec());
    let batch = Batch::from_mechanisms(mechanisms);
    let results = gradient_batch(
        &batch,
        &angles,
        Parallelism::Rayon,
        |index, paths, adjoint| match loss {
            PathLoss::Weighted(weights) => {
                let block = &weights[index * joints * steps * 2..(index + 1) * joints * steps * 2];
                let mut value = 0.0;
                for joint in 0..paths.joint_count() {
                    let w = &block[joint * steps * 2..(joint + 1) * steps * 2];
                    let (x, y) = paths.path(joint);
                    let (gx, gy) = adjoint.joint_mut(joint);
                    for t in 0..steps {
                        value += w[2 * t] * x[t] + w[2 * t + 1] * y[t];
                        gx[t] += w[2 * t];
                        gy[t] += w[2 * t + 1];
                    }
                }
                value
            }
            PathLoss::Chamfer(curve) => {
                let path = paths.points(targets[index]);
                let mut grad = vec![[0.0; 2]; path.len()];
                let value = ChamferWorkspace::new()
                    .chamfer_distance_grad(curve, &path, &mut grad)
                    .unwrap_or(f64::NAN);
                add_path_gradient(adjoint, targets[index], &grad);
                value
            }
            PathLoss::OrderedDistance { curve, closed } => {
                let path = paths.points(targets[index]);
                let best = if closed {
                    ordered_distance(curve, &path)
                } else {
                    ordered_distance_open(curve, &path)
                };
                let Ok(best) = best else { return f64::NAN };
                let mut grad = vec![[0.0; 2]; path.len()];
                if linksmith_curve::metrics::ordered_distance_raw_grad(
                    curve,
                    &path,
                    best.shift,
                    best.reversed,
                    &mut grad,
                )
                .is_err()
                {
                    return f64::NAN;
                }
                let factor = 2.0 * std::f64::consts::PI;
                for g in &mut grad {
                    *g = [g[0] * factor, g[1] * factor];
                }
                add_path_gradient(adjoint, targets[index], &grad);
                best.value
            }
        },
    );
    Ok(results
        .into_par_iter()
        .map(|r| r.filter(|(value, _)| value.is_finite()))
        .collect())
}

fn add_path_gradient(adjoint: &mut linksmith_kin::Adjoint, joint: usize, grad: &[[f64; 2]]) {
    let (gx, gy) = adjoint.joint_mut(joint);
    for (t, g) in grad.iter().enumerate() {
        gx[t] += g[0];
        gy[t] += g[1];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fourbar(offset: f64) -> Mechanism {
        Mechanism::from_json_str(
            &format!(
                r#"{{"positions": [[{offset}, 0], [{}, 1], [3, 2.5], [4, 0], [2, 4]],
                "ground": [true, false, false, true, false],
                "edges": [[0, 1], [1, 2], [2, 3], [1, 4], [2, 4]],
                "crank": [0, 1], "target": 4}}"#,
                offset + 0.2
            ),
            "test",
        )
        .unwrap()
    }

    fn triangle() -> Mechanism {
        Mechanism::from_json_str(
            r#"{"positions": [[0, 0], [0.5, 0], [1, 1], [2, 0]],
            "ground": [true, false, false, true],
            "edges": [[0, 1], [1, 2], [2, 3]],
            "crank": [0, 1], "target": 2}"#,
            "test",
        )
        .unwrap()
    }

    fn angles(steps: usize) -> Vec<f64> {
        (0..steps)
            .map(|k| std::f64::consts::TAU * k as f64 / steps as f64)
            .collect()
    }

    #[test]
    fn dense_batches_match_one_by_one_simulation_and_pad_with_nan() {
        let mechanisms = [triangle(), fourbar(0.0)];
        let angles = angles(50);
        let batch = simulate_many(&mechanisms, &angles, Joints::All).unwrap();
        assert_eq!((batch.joints, batch.steps), (5, 50));
        for (b, mechanism) in mechanisms.iter().enumerate() {
            let motion = crate::motion::simulate_motion(mechanism, [0.0, angles[49]], 50);
            for joint in 0..5 {
                for t in 0..50 {
                    let at = ((b * 5 + joint) * 50 + t) * 2;
                    let got = [batch.positions[at], batch.positions[at + 1]];
                    if joint >= mechanism.joint_count() || t >= motion.assembled {
                        assert!(got[0].is_nan() && got[1].is_nan());
                    } else {
                        let want = motion.path(joint)[t];
                        assert!((got[0] - want[0]).abs() < 1e-12, "{got:?} {want:?}");
                        assert!((got[1] - want[1]).abs() < 1e-12, "{got:?} {want:?}");
                    }
                }
            }
            assert_eq!(batch.locks[b], motion.lock());
        }
        let targets = simulate_many(&mechanisms, &angles, Joints::Target).unwrap();
        assert_eq!((targets.joints, targets.positions.len()), (1, 2 * 50 * 2));
        for (b, mechanism) in mechanisms.iter().enumerate() {
            let from = ((b * 5 + mechanism.target()) * 50) * 2;
            let all = &batch.positions[from..from + 100];
            let one = &targets.positions[b * 100..(b + 1) * 100];
            assert!(all.iter().zip(one).all(|(a, b)| a.to_bits() == b.to_bits()));
        }
    }

    /// Central differences of each loss against the adjoint gradient.
    #[test]
    fn gradients_match_finite_differences() {
        let mechanism = fourbar(0.0);
        let angles = angles(64);
        let base = simulate_many(std::slice::from_ref(&mechanism), &angles, Joints::All).unwrap();
        assert!(base.locks[0].is_none(), "the test mechanism must turn");
        let weights: Vec<f64> = (0..base.positions.len())
            .map(|k| ((k * 7919) % 13) as f64 / 13.0 - 0.4)
            .collect();
        let curve: Vec<[f64; 2]> = (0..64)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 64.0;
                [2.0 + 1.5 * t.cos(), 3.5 + t.sin()]
            })
            .collect();
        let losses = [
            PathLoss::Weighted(&weights),
            PathLoss::Chamfer(&curve),
            PathLoss::OrderedDistance {
                curve: &curve,
                closed: true,
            },
            PathLoss::OrderedDistance {
                curve: &curve,
                closed: false,
            },
        ];
        for loss in losses {
            let (value, gradient) = gradient_many(std::slice::from_ref(&mechanism), &angles, loss)
                .unwrap()
                .remove(0)
                .unwrap();
            let at = |positions: Vec<[f64; 2]>| {
                let moved = mechanism.with_positions(positions).unwrap();
                gradient_many(&[moved], &angles, loss).unwrap()[0]
                    .as_ref()
                    .unwrap()
                    .0
            };
            assert!((at(mechanism.positions().to_vec()) - value).abs() < 1e-12);
            let h = 1e-6;
            for joint in 0..mechanism.joint_count() {
                for axis in 0..2 {
                    let mut plus = mechanism.positions().to_vec();
                    let mut minus = plus.clone();
                    plus[joint][axis] += h;
                    minus[joint][axis] -= h;
                    let numeric = (at(plus) - at(minus)) / (2.0 * h);
                    let analytic = gradient[joint][axis];
                    assert!(
                        (numeric - analytic).abs() <= 1e-5 * (1.0 + numeric.abs()),
                        "{loss:?}: joint {joint} axis {axis}: {numeric} vs {analytic}"
                    );
                }
            }
        }
    }

    #[test]
    fn bad_batches_are_refused() {
        let mechanisms = [fourbar(0.0)];
        assert!(simulate_many(&mechanisms, &[], Joints::All).is_err());
        let error = simulate_many(&mechanisms, &[0.0, f64::NAN], Joints::All).unwrap_err();
        assert!(error.to_string().contains("angles[1]"), "{error}");
        let error =
            gradient_many(&mechanisms, &[0.0, 1.0], PathLoss::Weighted(&[1.0])).unwrap_err();
        assert!(
            error
                .to_string()
                .contains("weights must have the shape [1, 5, 2, 2]"),
            "{error}"
        );
        let many = vec![fourbar(0.0); 1 << 16];
        let error = simulate_many(&many, &vec![0.0; 1 << 14], Joints::All).unwrap_err();
        assert!(error.to_string().contains("in parts"), "{error}");
    }
}
