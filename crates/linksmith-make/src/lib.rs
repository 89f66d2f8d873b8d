//! Manufacturability for LinkSmith: can a linkage be built from flat parts stacked in
//! layers and joined by conventional pins, and how.
//!
//! A linkage that traces the curve but cannot be assembled is useless. This crate
//!
//! 1. groups the links into parts ([`plates`]): each rigid group of triangulated links is
//!    one plate (the convex hull of its joints), every other link a bar;
//! 2. replays the motion and finds which parts collide and which parts a free pin passes
//!    over ([`collisions`] gives a [`CollisionReport`]);
//! 3. assigns every part an integer layer with the fewest layers, as the LInK paper's
//!    mixed-integer linear program in an assignment form ([`layer_assignment`] gives a
//!    [`Layering`], seeded by a greedy layering, with a time limit and a flagged greedy
//!    fallback; an impossible stacking is [`Error::NotManufacturable`], naming the
//!    conflict);
//! 4. checks a layering by an independent replay ([`verify`]), plates as rigid bodies;
//! 5. checks that every part can be cut at the chosen scale, hole and bar width, and
//!    writes what is needed to build it ([`fabrication`]): the layer table, an animated 3-D
//!    view as one HTML file, one SVG cutting sheet per layer, a DXF, and the mechanism in
//!    pylinkage's JSON format.
//!
//! ```
//! use linksmith_make::{LayerOptions, layer_assignment, verify};
//! let four_bar = linksmith_mech::Mechanism::from_json_str(
//!     r#"{"positions": [[0,0],[1,0],[4,0],[3,3]], "ground": [true,false,true,false],
//!         "edges": [[0,1],[1,3],[2,3]], "crank": [0,1], "target": 3}"#, "doc").unwrap();
//! let layering = layer_assignment(&four_bar, &LayerOptions::default()).unwrap();
//! assert_eq!(layering.layers, 2);
//! assert!(verify(&four_bar, &layering, 200).is_empty());
//! ```
//!
//! The MILP backend is microlp (pure Rust); the `highs` feature switches to HiGHS.

#![deny(missing_docs)]
// Links, layers and joints are numbers that index several tables at once in the model
// code; index loops say that more plainly than zipped iterators.
#![allow(clippy::needless_range_loop)]

mod collision;
mod error;
pub mod fabrication;
pub mod geometry;
mod greedy;
mod layering;
mod milp;
mod motion;
mod options;
pub mod plates;
mod problem;
mod tabu;
mod verify;

pub use collision::{
    CONTACT_TOLERANCE_FRACTION, CollisionReport, ContactCause, PartContact, PinObstruction,
    collisions, collisions_in_motion,
};
pub use error::{Error, Result};
pub use layering::{
    Layering, PinSpan, first_manufacturable, layer_assignment, layer_assignment_for, pin_spans,
};
pub use milp::BACKEND;
pub use motion::{Motion, median_link_length};
pub use options::{DEFAULT_CLEARANCE_FRACTION, LayerOptions};
pub use plates::{Part, PartKind};
pub use verify::{VERIFY_TOLERANCE_FRACTION, verify, verify_with_tolerance};
