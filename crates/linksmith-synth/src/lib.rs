//! Path synthesis: from a target curve to refined, verified mechanisms.
//!
//! - [`Target`]: the user's curve resampled, normalised to the working frame (centred, unit
//!   RMS radius), with a smoothed retrieval query.
//! - [`objective`]: Chamfer plus weighted ordered distance between target and traced path,
//!   with its exact gradient through the simulator.
//! - [`bfgs`]: BFGS with a Wolfe line search that refuses locking steps, run on every
//!   candidate in parallel.
//! - [`synthesize`]: retrieval (any [`linksmith_retrieve::Retriever`]), re-ranking by exact
//!   registration, two refinement stages, and the final 2000-angle check in the target's
//!   units ([`score`]).

#![deny(missing_docs)]

pub mod bfgs;
mod error;
pub mod objective;
pub mod penalty;
mod pipeline;
pub mod score;
mod target;

pub use error::{Error, Result};
pub use pipeline::{
    CandidateView, DEFAULT_MAX_EXTENT, DEFAULT_MIN_TRANSMISSION_DEG, Event, MAX_TIME_LIMIT_S,
    Rejections, Solution, StageCounts, SynthesisOptions, SynthesisResult, Timings, class_name,
    synthesize,
};
pub use target::{TARGET_POINTS, Target};
