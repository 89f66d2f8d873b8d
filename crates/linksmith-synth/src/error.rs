//! Errors of synthesis.

/// What can go wrong in synthesis.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An option is out of range.
    #[error("invalid option: {message}")]
    Options {
        /// The option's name in [`crate::SynthesisOptions`] terms (`max_joints`,
        /// `min_transmission`, ...), for front ends that point at their own field.
        option: &'static str,
        /// What is wrong, naming the option, its range and the value given.
        message: String,
    },
    /// The target curve is unusable.
    #[error("invalid target: {0}")]
    Target(String),
    /// Retrieval failed.
    #[error(transparent)]
    Retrieval(#[from] linksmith_retrieve::Error),
    /// No candidate survived refinement and verification.
    #[error("no working mechanism was found for this target ({0})")]
    NoSolution(String),
    /// The run was cancelled.
    #[error("cancelled")]
    Cancelled,
}

/// Result with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
