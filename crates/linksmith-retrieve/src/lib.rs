//! Retrieval: from a target curve to the atlas mechanisms most worth refining.
//!
//! [`Retriever`] is the interface the synthesis pipeline calls; [`ExactRetriever`] is the
//! training-free implementation: for every atlas curve it finds the best ordered distance to
//! the query over all cyclic start shifts, both directions, rotations, scales and
//! (optionally) mirror images, exactly, at a coarse resolution. A learned retriever (a
//! contrastive embedding) plugs in beside it.
//!
//! How the exact search stays fast on millions of curves: with both curves centred, the best
//! scaled rotation `z` for a correspondence has the closed form
//! `residual = |c|^2 - |<q', c>|^2 / |q'|^2`, and `<q', c>` for every cyclic shift at once is a
//! circular cross-correlation (one FFT). Before that, a lower bound prunes: by Parseval and
//! the reverse triangle inequality, `sum_k (|C_k| - a |Q_k|)^2` over a few low harmonics,
//! minimised over `a >= 0`, bounds the residual from below for every shift, rotation and
//! scale (shifts and rotations only change the phases of `C_k`; reversal and mirroring map
//! `k` to `-k`). Curves are scored exactly in increasing order of that bound until the bound
//! exceeds the k-th best exact residual: the result is the exact top k.
//!
//! The search is sharded: each block of 65,536 rows is bounded, sorted by bound and scored
//! on its own (in parallel), against one shared running k-th best residual that every block
//! tightens as it goes, and the blocks' finds are merged. A thread holds one block's bounds
//! (1 MB), so memory does not grow with the atlas (a single bound list would take 1.6 GB at
//! 100M mechanisms), and the result is the same exact top k whatever order the blocks run in.

#![deny(missing_docs)]

mod exact;

pub use exact::ExactRetriever;

use linksmith_atlas::Atlas;

/// What to look for.
#[derive(Debug, Clone)]
pub struct Query {
    /// The query curve: closed, equidistant, centred, unit RMS radius (for an open target,
    /// its there-and-back loop).
    pub curve: Vec<[f64; 2]>,
    /// The target itself, unsmoothed: equidistant, centred, unit RMS radius; a closed loop or
    /// an open stroke as `closed` says. For retrievers that encode the shape directly (the
    /// learned one) rather than the smoothed closed query above.
    pub target: Vec<[f64; 2]>,
    /// Whether `target` is a closed loop.
    pub closed: bool,
    /// Only mechanisms with at most this many joints.
    pub max_joints: Option<usize>,
    /// Only mechanisms with at least this many joints (with `max_joints`, one joint class:
    /// how the synthesis front retrieves the best four-bars, six-bars, ...).
    pub min_joints: Option<usize>,
    /// Also match mirror images (a mirrored mechanism traces the mirrored path).
    pub allow_mirror: bool,
    /// Skip mechanisms of the atlas's test split (when evaluating on held-out curves).
    pub exclude_test_split: bool,
}

impl Query {
    /// Whether atlas entry `index` passes the query's joint-count and split filters.
    pub fn eligible(&self, atlas: &Atlas, index: usize) -> bool {
        let joints = atlas.joint_count(index);
        self.max_joints.is_none_or(|m| joints <= m)
            && self.min_joints.is_none_or(|m| joints >= m)
            && !(self.exclude_test_split && atlas.split(index) == linksmith_atlas::Split::Test)
    }
}

/// One retrieved atlas entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Index in the atlas.
    pub atlas_index: usize,
    /// Retrieval score, lower is better (for the exact retriever: the mean squared residual
    /// of the best registration at the coarse resolution, in unit-RMS curve units).
    pub score: f64,
    /// Whether the match is with the mirrored curve.
    pub mirrored: bool,
}

/// Errors of retrieval.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The query curve is unusable.
    #[error("invalid retrieval query: {0}")]
    Query(String),
    /// No atlas mechanism satisfies the filter.
    #[error("no atlas mechanism has at most {max_joints} joints")]
    NothingEligible {
        /// The joint limit asked for.
        max_joints: usize,
    },
    /// The retriever's index failed (an ANN search error).
    #[error("retrieval index: {0}")]
    Index(String),
}

/// Result with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Finds starting mechanisms for a target.
pub trait Retriever: Send + Sync {
    /// A short name for reports ("exact", "learned").
    fn name(&self) -> &str;
    /// The best `count` candidates, best first, among atlas entries that [`Query::eligible`]
    /// accepts.
    fn retrieve(&self, atlas: &Atlas, query: &Query, count: usize) -> Result<Vec<Candidate>>;
}
