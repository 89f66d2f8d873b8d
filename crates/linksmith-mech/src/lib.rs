//! The mechanism model of LinkSmith: what a planar linkage is, how it is written down, and
//! whether it can be simulated.
//!
//! A [`Mechanism`] is a set of joints (a position each, ground or free), binary links between
//! them, a crank (a ground pivot and the crank-tip joint it turns) and a target joint whose path
//! is what synthesis shapes. It is validated on construction: once you hold a `Mechanism`, it
//! has one degree of freedom and a [`SolveOrder`] that places every free joint from two
//! already-placed neighbours (the dyadic decomposition the simulator relies on).
//!
//! Formats:
//! - the minimal JSON form `{"positions", "ground", "edges", "crank", "target"}` plus optional
//!   `name`, `units`, `crank_angle_range` and any other fields, which are kept
//!   ([`Mechanism::from_json_str`], [`Mechanism::to_json_value`]);
//! - the LINKS/LInK array layout (adjacency, positions, node types, padded to 20 joints) in
//!   `.npz` files or directories of `.npy` files ([`links`]).
//!
//! ```
//! let text = r#"{"positions": [[0,0],[0,1],[3,0],[3,2]],
//!                "ground": [true,false,true,false],
//!                "edges": [[0,1],[1,3],[2,3]], "crank": [0,1], "target": 3}"#;
//! let four_bar = linksmith_mech::Mechanism::from_json_str(text, "four-bar").unwrap();
//! assert_eq!(four_bar.solve_order().steps().len(), 1);
//! ```

#![deny(missing_docs)]

mod error;
pub mod links;
mod mechanism;
mod solve;

pub use error::{Error, Result};
pub use mechanism::{Crank, MAX_JOINTS, Mechanism, MechanismJson};
pub use solve::{SolveOrder, SolveStep};
