//! Batch kinematics for LinkSmith: where every joint of a linkage is at every crank angle, and
//! the exact gradient of a loss on those paths with respect to the joint positions.
//!
//! The solver is the dyadic one of LINKS/LInK. The crank tip sits at
//! `pivot + r (cos t, sin t)` for the absolute crank angle `t`; every free joint `k` is placed
//! from its two solved neighbours `i`, `j` by circle intersection, with the link lengths and
//! the assembly side (the sign of the cross product `(x_j - x_i) x (x_k - x_i)`) taken from the
//! given configuration. Without trigonometry in the inner loop: with `d = X_j - X_i`,
//!
//! ```text
//! a = 1/2 + (|ik|^2 - |jk|^2) / (2 |d|^2),   h = sqrt(|ik|^2 / |d|^2 - a^2),
//! X_k = X_i + a d + s h perp(d),            perp(d) = (-d_y, d_x),
//! ```
//!
//! which is the law-of-cosines construction written without normalising `d`. The mechanism
//! locks where `h^2 < 0` (the parents are too far apart or too close); the first such crank
//! angle is reported, never a NaN.
//!
//! Main types:
//! - [`Linkage`]: a mechanism's topology compiled for simulation (solve steps as storage slots).
//! - [`CrankAngles`]: the angles with their cosines and sines, computed once.
//! - [`Trajectories`]: joint-major positions (`x[joint][t]`, `y[joint][t]`), reused between calls.
//! - [`simulate`] (forward) and [`Adjoint`] + [`backward`] (reverse mode: one sweep per
//!   mechanism over all angles); [`value_and_gradient`] wraps both around a loss closure.
//! - [`Batch`] with [`simulate_batch`], [`simulate_batch_map`] and [`gradient_batch`]: many mechanisms of any sizes,
//!   in parallel over mechanisms with rayon or sequentially, with identical results.
//! - [`check_motion`]: certifies that a mechanism turns through its whole range with no dead
//!   centre between samples, its smallest transmission angle and its bounding box.
//!
//! ```
//! use linksmith_kin::{CrankAngles, Linkage, Trajectories, simulate};
//! let four_bar = linksmith_mech::Mechanism::from_json_str(
//!     r#"{"positions": [[0,0],[0,1],[3,0],[3,2]], "ground": [true,false,true,false],
//!         "edges": [[0,1],[1,3],[2,3]], "crank": [0,1], "target": 3}"#, "doc").unwrap();
//! let linkage = Linkage::new(&four_bar);
//! // The stored configuration has the crank tip at angle pi/2; start the turn there.
//! let start = std::f64::consts::FRAC_PI_2;
//! let angles = CrankAngles::linspace(start, start + std::f64::consts::TAU, 200);
//! let mut paths = Trajectories::default();
//! let assembly = simulate(&linkage, four_bar.positions(), &angles, &mut paths);
//! assert!(assembly.is_full());
//! let [x, y] = paths.point(3, 0);
//! assert!((x - 3.0).abs() < 1e-9 && (y - 2.0).abs() < 1e-9);
//! ```

#![deny(missing_docs)]

mod batch;
pub mod certify;
mod linkage;
#[cfg(feature = "test-support")]
pub mod random;
mod solver;

pub use batch::{
    Batch, BatchItem, Parallelism, gradient_batch, simulate_batch, simulate_batch_map,
};
pub use certify::{MotionCheck, check_motion, turns_fully};
pub use linkage::Linkage;
pub use solver::{
    Adjoint, Assembly, CrankAngles, Lock, Trajectories, backward, simulate, value_and_gradient,
};
