//! What an atlas generation run is asked for: [`GenerateOptions`], validated before any work.
//! Its own module so that the generator, the manifest and the run loop all read it without
//! importing each other.

use std::ops::RangeInclusive;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::format::{Layout, MAX_JOINTS};

/// What to generate. `Default` gives the defaults; every field is documented with
/// its default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GenerateOptions {
    /// Mechanisms to store (default 1,000,000).
    pub count: usize,
    /// Seed of every random choice (default 0).
    pub seed: u64,
    /// Joint counts drawn from (default `8..=20`; anything within `4..=20`).
    pub joints: RangeInclusive<usize>,
    /// Relative weight of each joint count in `joints`, in order (default `None`: uniform).
    pub joint_weights: Option<Vec<f64>>,
    /// Position sets stored per topology (default 5).
    pub positions_per_topology: usize,
    /// A topology is abandoned after this many failed position sets (default 10).
    pub failures_per_topology: usize,
    /// Probability that a new joint is a ground joint (default 0.25).
    pub ground_probability: f64,
    /// Random draws per free joint before the position set is abandoned (default 16).
    pub tries_per_joint: usize,
    /// Each dyad's parent distance must stay `margin * (a + b)` inside its assembly range
    /// `[|a - b|, a + b]` at every checked angle (default 0.01).
    pub margin: f64,
    /// Minimum RMS radius of the target path, in the unit-square frame (crank radius 0.05)
    /// (default 0.005).
    pub min_size: f64,
    /// Reject target paths whose RMS deviation from a circle is below this fraction of
    /// their RMS radius (default 0.05).
    pub circle_tolerance: f64,
    /// Drop near-duplicate curves (default true).
    pub deduplicate: bool,
    /// Quantisation step of the harmonic magnitudes the duplicate hash is made of, for
    /// unit-RMS curves (default 0.002).
    pub duplicate_resolution: f64,
    /// Generator chunks per shard (default 64, i.e. about 65,536 mechanisms per shard).
    pub chunks_per_shard: usize,
    /// How curves are stored (default [`Layout::Compact`]; options recorded before layouts
    /// existed read as [`Layout::Full`], which is what those atlases hold). The layout
    /// changes the files, never the mechanisms or their curves.
    #[serde(default = "Layout::legacy")]
    pub layout: Layout,
}

impl Default for GenerateOptions {
    fn default() -> Self {
        Self {
            count: 1_000_000,
            seed: 0,
            joints: 8..=20,
            joint_weights: None,
            positions_per_topology: 5,
            failures_per_topology: 10,
            ground_probability: 0.25,
            tries_per_joint: 16,
            margin: 0.01,
            min_size: 0.005,
            circle_tolerance: 0.05,
            deduplicate: true,
            duplicate_resolution: 0.002,
            chunks_per_shard: 64,
            layout: Layout::default(),
        }
    }
}

impl GenerateOptions {
    /// Checks every option's range.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Options(m));
        let (lo, hi) = (*self.joints.start(), *self.joints.end());
        if lo < 4 || hi > MAX_JOINTS || lo > hi {
            return bad(format!(
                "joint range {lo}..{hi} must lie within 4..{MAX_JOINTS}"
            ));
        }
        if let Some(w) = &self.joint_weights {
            if w.len() != hi - lo + 1 {
                return bad(format!(
                    "{} joint weights for the {} joint counts {lo}..{hi}",
                    w.len(),
                    hi - lo + 1
                ));
            }
            if w.iter().any(|v| !v.is_finite() || *v < 0.0) || w.iter().sum::<f64>() <= 0.0 {
                return bad("joint weights must be non-negative with a positive sum".into());
            }
        }
        if self.count == 0 {
            return bad("count must be at least 1".into());
        }
        if self.positions_per_topology == 0
            || self.failures_per_topology == 0
            || self.tries_per_joint == 0
            || self.chunks_per_shard == 0
        {
            return bad(
                "positions_per_topology, failures_per_topology, tries_per_joint and chunks_per_shard must be at least 1"
                    .into(),
            );
        }
        if !(0.0..0.9).contains(&self.ground_probability) {
            return bad(format!(
                "ground probability {} must be in [0, 0.9)",
                self.ground_probability
            ));
        }
        if !(0.0..0.25).contains(&self.margin) {
            return bad(format!("margin {} must be in [0, 0.25)", self.margin));
        }
        if !(self.min_size >= 0.0 && self.min_size.is_finite()) {
            return bad(format!("min_size {} must be >= 0", self.min_size));
        }
        if !(0.0..1.0).contains(&self.circle_tolerance) {
            return bad(format!(
                "circle tolerance {} must be in [0, 1)",
                self.circle_tolerance
            ));
        }
        if !(self.duplicate_resolution > 0.0 && self.duplicate_resolution.is_finite()) {
            return bad(format!(
                "duplicate resolution {} must be positive",
                self.duplicate_resolution
            ));
        }
        Ok(())
    }
}
