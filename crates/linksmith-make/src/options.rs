//! Options of the collision analysis and the layer assignment ([`LayerOptions`]), in a module
//! of their own so that the collision analysis and the layering driver read them without
//! importing each other.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Default pin clearance as a fraction of the median link length.
pub const DEFAULT_CLEARANCE_FRACTION: f64 = 1e-3;

/// Options of the collision analysis and the layer assignment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LayerOptions {
    /// Crank angles analysed over the mechanism's crank-angle range, both ends included.
    /// Default 200.
    pub steps: usize,
    /// How close (mechanism units) a free pin may come to a link it does not belong to
    /// before that link must clear the pin's span. Default `None`:
    /// [`DEFAULT_CLEARANCE_FRACTION`] times the median link length.
    pub clearance: Option<f64>,
    /// Also count a pin that jumps across a link between two analysed angles. Default false (the
    /// paper's sampled model; see the crate README).
    pub sweep: bool,
    /// Wall-clock limit of the MILP; when it runs out the best layering found so far is
    /// returned, not marked optimal. Default 10 s.
    pub time_limit: Duration,
    /// Reject mechanisms that need more layers than this. Default `None` (no limit).
    pub max_layers: Option<usize>,
    /// Orders tried by the greedy heuristic that seeds the MILP. Default 400.
    pub greedy_rounds: usize,
    /// Cut each rigid group of links (triangulated links, see [`crate::plates`]) as one
    /// plate on one layer. Default true; false makes every link a bar of its own.
    pub plates: bool,
}

impl Default for LayerOptions {
    fn default() -> Self {
        Self {
            steps: 200,
            clearance: None,
            sweep: false,
            time_limit: Duration::from_secs(10),
            max_layers: None,
            greedy_rounds: 400,
            plates: true,
        }
    }
}

impl LayerOptions {
    /// Checks the values.
    pub fn validate(&self) -> Result<()> {
        if self.steps < 2 {
            return Err(Error::InvalidOption {
                name: "steps",
                value: self.steps.to_string(),
                reason: "at least 2 crank angles are needed",
            });
        }
        if let Some(c) = self.clearance
            && !(c.is_finite() && c >= 0.0)
        {
            return Err(Error::InvalidOption {
                name: "clearance",
                value: c.to_string(),
                reason: "must be a finite length >= 0",
            });
        }
        if self.max_layers == Some(0) {
            return Err(Error::InvalidOption {
                name: "max_layers",
                value: "0".into(),
                reason: "at least one layer is needed",
            });
        }
        Ok(())
    }

    /// The clearance for a mechanism whose median link length is `median`.
    pub fn clearance_for(&self, median: f64) -> f64 {
        self.clearance
            .unwrap_or(DEFAULT_CLEARANCE_FRACTION * median)
    }
}
