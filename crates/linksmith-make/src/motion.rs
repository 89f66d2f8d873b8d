//! The replayed motion: every joint's position at each analysed crank angle.

use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
use linksmith_mech::Mechanism;

use crate::error::{Error, Result};
use crate::geometry::{Point, distance};

/// Joint positions over the crank-angle range, step-major (`frames[t][joint]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// The crank angles, `linspace(start, end, steps)` with both ends.
    pub angles: Vec<f64>,
    /// `frames[t][joint]`: position of `joint` at angle `t`.
    pub frames: Vec<Vec<Point>>,
}

impl Motion {
    /// Simulates `mechanism` at `steps` crank angles over its crank-angle range; an error
    /// names the first angle where it locks.
    pub fn replay(mechanism: &Mechanism, steps: usize) -> Result<Self> {
        if steps == 0 {
            return Err(Error::InvalidOption {
                name: "steps",
                value: "0".into(),
                reason: "at least one crank angle is needed",
            });
        }
        let [start, end] = mechanism.crank_angle_range();
        let angles = CrankAngles::linspace(start, end, steps);
        let linkage = Linkage::new(mechanism);
        let mut paths = Trajectories::default();
        let assembly = simulate(&linkage, mechanism.positions(), &angles, &mut paths);
        if let Some(lock) = assembly.lock() {
            return Err(Error::Locks {
                angle: lock.angle,
                step: lock.index,
                steps,
                joint: lock.joint,
            });
        }
        let joints = mechanism.joint_count();
        let frames = (0..steps)
            .map(|t| (0..joints).map(|j| paths.point(j, t)).collect())
            .collect();
        Ok(Self {
            angles: angles.angles().to_vec(),
            frames,
        })
    }

    /// Number of crank angles.
    pub fn steps(&self) -> usize {
        self.frames.len()
    }
}

/// Median link length of the stored configuration (the scale that clearances and
/// tolerances are expressed in).
pub fn median_link_length(mechanism: &Mechanism) -> f64 {
    let positions = mechanism.positions();
    let mut lengths: Vec<f64> = mechanism
        .edges()
        .iter()
        .map(|&[i, j]| distance(positions[i], positions[j]))
        .collect();
    if lengths.is_empty() {
        return 0.0;
    }
    lengths.sort_by(f64::total_cmp);
    let n = lengths.len();
    if n % 2 == 1 {
        lengths[n / 2]
    } else {
        0.5 * (lengths[n / 2 - 1] + lengths[n / 2])
    }
}
