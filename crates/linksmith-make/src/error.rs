//! The crate's error type.

/// Everything that can go wrong while analysing, layering or writing out a mechanism.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The mechanism cannot be assembled somewhere in its crank-angle range, so its motion
    /// (and therefore its collisions) is undefined there.
    #[error(
        "the mechanism locks at crank angle {angle:.6} (step {step} of {steps}): joint {joint} cannot be placed"
    )]
    Locks {
        /// Crank angle of the first failure, in radians.
        angle: f64,
        /// Index of that angle among the analysed steps.
        step: usize,
        /// Number of analysed steps.
        steps: usize,
        /// The joint that cannot be placed.
        joint: usize,
    },
    /// An option is out of range.
    #[error("invalid option {name} = {value}: {reason}")]
    InvalidOption {
        /// Option name.
        name: &'static str,
        /// The offending value, as text.
        value: String,
        /// What is allowed.
        reason: &'static str,
    },
    /// No layer assignment exists: some pin would have to pass through a link whatever the
    /// stacking order.
    #[error("not manufacturable with conventional pins: {conflict}")]
    NotManufacturable {
        /// A minimal set of obstructions that cannot all be avoided, in words.
        conflict: String,
    },
    /// No assignment within `max_layers` layers exists.
    #[error("needs more than {max_layers} layers (at least {needed})")]
    TooManyLayers {
        /// The limit that was asked for.
        max_layers: usize,
        /// The fewest layers found feasible (or a lower bound when none was found).
        needed: usize,
    },
    /// The MILP backend failed for a reason other than infeasibility.
    #[error("MILP solver failed: {0}")]
    Solver(String),
    /// Some parts cannot be cut at the chosen scale, hole diameter and bar width (each
    /// problem names the part, its numbers, and what would fix it).
    #[error("cannot cut {}", .problems.join("; "))]
    CannotCut {
        /// One entry per part (or for all bars), in words.
        problems: Vec<String>,
    },
    /// A layering does not match the mechanism it is used with.
    #[error("layering does not fit the mechanism: {0}")]
    Mismatch(String),
    /// Writing an output file failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Result with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
