//! Errors of synthesis.

/// What can go wrong in synthesis.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An option is out of range.
    #[error("invalid option: {0}")]
    Options(String),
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
