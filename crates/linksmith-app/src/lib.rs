//! LinkSmith's library API: the one place the command line, the web server and the Python
//! package call into the pipeline, so that none of them holds pipeline logic of its own.
//!
//! It owns the policies that sit above the algorithm crates:
//! - [`atlas`]: which atlas a run uses, building the default one on first use, generating,
//!   importing, describing and sampling atlases;
//! - [`retrievers`]: the exact or the learned retriever for a target, the built-in model;
//! - [`read_target`]: a target file read and prepared, with the solutions' units;
//! - [`design()`]: target and one validated [`DesignOptions`] in, a [`Design`] out
//!   (synthesis, then optionally the best buildable solutions with their layerings);
//! - [`Design::to_json`]: the versioned JSON form (`"schema": 1`) that `synth --json`
//!   prints;
//! - [`eval`]: the benchmark protocol (suites, best of N runs, joint-limit sweeps);
//! - [`report`] and [`outputs`]: the HTML reports, the text table and the per-solution files;
//! - the single-purpose jobs: [`motion`] (simulate a mechanism), [`curves`] (describe and
//!   compare curves), [`making`] (layers and build files), [`animation`], [`training`],
//!   [`batch`] (many mechanisms at once, and gradients of losses on their paths);
//! - [`Progress`]: the events long work emits; callers draw them (bars, streams, tqdm);
//! - [`write_atomic`]: the one atomic file writer; [`to_json_text`]: the one JSON writer of
//!   results, which refuses a NaN or infinite number instead of writing it as `null`.
//!
//! Cancellation is an `&AtomicBool` everywhere: set it and work stops at the next check
//! with an error, leaving no partial output.

pub mod animation;
pub mod atlas;
pub mod batch;
pub mod curves;
mod design;
pub mod eval;
mod fs;
pub mod json;
pub mod making;
pub mod motion;
pub mod outputs;
mod progress;
pub mod report;
pub mod retrievers;
mod target;
pub mod training;

pub use design::{
    Design, DesignOptions, JSON_SCHEMA, LayerInfo, SolutionJson, design, first_buildable,
};
pub use fs::write_atomic;
pub use json::to_json_text;
pub use linksmith_store::Location;
pub use progress::{CandidatePreview, Progress};
pub use target::{TargetFile, TargetSpec, read_target};
