//! Final scoring, as the independent checker does it: re-simulate at 2000 crank angles over
//! the reported range (`linspace`, both ends), resample target and path to 2000 equidistant
//! points, Chamfer distance on every second point, ordered distance (with the `2 pi` factor)
//! over all shifts and directions for closed targets, ends matched in both directions for
//! open ones.

use linksmith_curve::{chamfer_distance, ordered_distance, resample};
use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
use linksmith_mech::Mechanism;

use crate::objective::{open_ordered_distance, polyline_chamfer};

/// Crank samples and resampled points of the final check.
pub const CHECK_STEPS: usize = 2000;

/// CD and OD of a mechanism against a target, in the target's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// Chamfer distance (point to point, as the checker computes it).
    pub cd: f64,
    /// Ordered distance, with the `2 pi` factor.
    pub od: f64,
    /// Floor-free Chamfer distance: every tenth of the resampled points against the other
    /// curve's polyline. Unlike `cd`, two samplings of one curve give zero here, so it can
    /// rank near-exact solutions.
    pub shape: f64,
}

/// Scores `mechanism` (its `crank_angle_range`) against `target`; `None` if it locks at any
/// of the check angles.
pub fn score(mechanism: &Mechanism, target: &[[f64; 2]], closed: bool) -> Option<Score> {
    let [start, end] = mechanism.crank_angle_range();
    let angles = CrankAngles::linspace(start, end, CHECK_STEPS);
    let mut paths = Trajectories::default();
    let linkage = Linkage::new(mechanism);
    if !simulate(&linkage, mechanism.positions(), &angles, &mut paths).is_full() {
        return None;
    }
    let t = resample(target, CHECK_STEPS, closed);
    let p = resample(&paths.points(mechanism.target()), CHECK_STEPS, closed);
    let every_second = |v: &[[f64; 2]]| v.iter().step_by(2).copied().collect::<Vec<_>>();
    let cd = chamfer_distance(&every_second(&t), &every_second(&p));
    let od = if closed {
        ordered_distance(&t, &p).ok()?.value
    } else {
        open_ordered_distance(&t, &p, None) * std::f64::consts::TAU
    };
    let shape = polyline_chamfer(&t, &p, 10, closed, 0.0, None);
    Some(Score { cd, od, shape })
}
