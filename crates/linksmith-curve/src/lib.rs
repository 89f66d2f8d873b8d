//! Target curves: reading (CSV, JSON, SVG path data), arc-length resampling, normalisation,
//! FFT smoothing, Chamfer and ordered distance, and similarity registration.
//!
//! This crate knows nothing about mechanisms; it works on plain point sequences
//! (`[f64; 2]`, f64 throughout).
//!
//! * [`io`]: [`read_curve`] and the format parsers, with errors naming file, line and column;
//!   [`points`]: the checks every reader applies (sizes, ranges, distinct points).
//! * [`svg`]: SVG documents (through usvg: transforms and basic shapes resolved, physical
//!   units reported) and SVG path data.
//! * [`preprocess`]: [`resample`] (the equidistant convention shared with the independent
//!   checker), [`normalize`], [`smooth`], [`detect_closed`], [`partial`].
//! * [`metrics`]: [`chamfer_distance`], [`OrderedDistancePlan`] (ordered distance over all
//!   cyclic shifts and both directions by FFT), [`ordered_distance_open`], [`best_sub_arc`],
//!   and subgradients for optimisers.
//! * [`registration`]: [`register`], the exact best similarity transform under ordered
//!   correspondence.
//! * [`correlation`]: the workspace's one FFT engine (plans, scratch, cyclic
//!   cross-correlation), used by the metrics, the smoothing and the exact retriever.
//!
//! ```
//! use linksmith_curve::{ordered_distance, resample, rotate};
//! let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
//! let a = resample(&square, 100, true);
//! let b: Vec<_> = a.iter().rev().copied().collect();
//! let od = ordered_distance(&a, &b).unwrap();
//! assert!(od.value < 1e-20 && od.reversed);
//! # let _ = rotate(&a, 0.0);
//! ```

#![deny(missing_docs)]

pub mod correlation;
pub mod error;
pub mod io;
pub mod metrics;
pub mod points;
pub mod preprocess;
pub mod registration;
pub mod svg;

pub use error::{Error, Result};
pub use io::{RawCurve, ReadOptions, parse_csv, parse_json, read_curve, read_curve_with};
pub use metrics::{
    ChamferWorkspace, NearestGrid, OrderedDistance, OrderedDistancePlan, SubArcMatch,
    SubArcOptions, best_sub_arc, best_sub_arc_with, chamfer_distance, chamfer_distance_brute_force,
    chamfer_distance_grad, ordered_distance, ordered_distance_brute_force, ordered_distance_open,
    ordered_distance_raw_at, ordered_distance_raw_grad,
};
pub use preprocess::{
    Closure, Normalized, Similarity, arc_length, bounding_box, centroid, detect_closed, normalize,
    partial, resample, resample_into, rms_radius, rotate, smooth,
};
pub use registration::{
    Registration, RegistrationOptions, SubArcRegistration, register, register_grid_search,
    register_sub_arc, register_sub_arc_with, register_with_plan,
};
pub use svg::{SvgCurve, SvgOptions, SvgUnits, parse_svg, parse_svg_path_data, parse_svg_with};
