//! Final scoring, as the independent checker does it: re-simulate at 2000 crank angles over
//! the reported range (`linspace`, both ends), resample target and path to 2000 equidistant
//! points, Chamfer distance on every second point, ordered distance (with the `2 pi` factor)
//! over all shifts and directions for closed targets, ends matched in both directions for
//! open ones.

use linksmith_curve::{chamfer_distance, ordered_distance, resample};
use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
use linksmith_mech::Mechanism;

/// Crank samples and resampled points of the final check.
pub const CHECK_STEPS: usize = 2000;

/// CD and OD of a mechanism against a target, in the target's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// Chamfer distance.
    pub cd: f64,
    /// Ordered distance, with the `2 pi` factor.
    pub od: f64,
}

/// Floor-free Chamfer distance of `mechanism`'s path against `target`, in the target's units:
/// both resampled to [`CHECK_STEPS`] equidistant points, every tenth point against the other
/// curve's polyline. Unlike the reported CD (point to point), two samplings of one curve give
/// zero here, so it can rank near-exact solutions. `None` if the mechanism locks.
pub fn shape_error(mechanism: &Mechanism, target: &[[f64; 2]], closed: bool) -> Option<f64> {
    let [start, end] = mechanism.crank_angle_range();
    let angles = CrankAngles::linspace(start, end, CHECK_STEPS);
    let mut paths = Trajectories::default();
    if !simulate(
        &Linkage::new(mechanism),
        mechanism.positions(),
        &angles,
        &mut paths,
    )
    .is_full()
    {
        return None;
    }
    let path = resample(&paths.points(mechanism.target()), CHECK_STEPS, closed);
    let target = resample(target, CHECK_STEPS, closed);
    Some(crate::objective::polyline_chamfer(
        &target, &path, 10, closed, 0.0, None,
    ))
}

/// Scores `mechanism` (its `crank_angle_range`) against `target`; `None` if it locks at any
/// of the check angles.
pub fn score(mechanism: &Mechanism, target: &[[f64; 2]], closed: bool) -> Option<Score> {
    let [start, end] = mechanism.crank_angle_range();
    let angles = CrankAngles::linspace(start, end, CHECK_STEPS);
    let mut paths = Trajectories::default();
    if !simulate(
        &Linkage::new(mechanism),
        mechanism.positions(),
        &angles,
        &mut paths,
    )
    .is_full()
    {
        return None;
    }
    let path = paths.points(mechanism.target());
    let t = resample(target, CHECK_STEPS, closed);
    let p = resample(&path, CHECK_STEPS, closed);
    let every_second = |v: &[[f64; 2]]| v.iter().step_by(2).copied().collect::<Vec<_>>();
    let cd = chamfer_distance(&every_second(&t), &every_second(&p));
    let od = if closed {
        ordered_distance(&t, &p).ok()?.value
    } else {
        let m = t.len();
        let cost = |reversed: bool| {
            (0..m)
                .map(|i| {
                    let q = p[if reversed { m - 1 - i } else { i }];
                    (q[0] - t[i][0]).powi(2) + (q[1] - t[i][1]).powi(2)
                })
                .sum::<f64>()
                / m as f64
        };
        cost(false).min(cost(true)) * std::f64::consts::TAU
    };
    Some(Score { cd, od })
}
