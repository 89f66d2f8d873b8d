//! The checks every curve reader applies to what it read (CSV, JSON, SVG alike): sizes,
//! finite coordinates within range, enough distinct points. Below both `io` and `svg`, so
//! neither reader depends on the other for them.

use crate::error::{Error, Result};

/// Files larger than this (64 MiB) are refused.
pub const MAX_FILE_BYTES: u64 = 64 * 1024 * 1024;

/// Largest coordinate accepted: squared distances between such points stay far from
/// overflow (a circle of radius 1e300 gave infinite arc lengths and null distances).
pub const MAX_COORDINATE: f64 = 1e100;

/// Smallest extent accepted (the larger side of the bounding box): squared distances
/// between points stay far from underflow. A path of subnormal coordinates (`1e-320`) had 3
/// distinct points but resampled to a single one.
pub const MIN_EXTENT: f64 = 1e-100;

/// Checks a point list: non-empty, finite, within [`MAX_COORDINATE`], positive length, at
/// least 3 distinct points, spanning at least [`MIN_EXTENT`].
pub fn validate(points: &[[f64; 2]], source_name: &str) -> Result<()> {
    let Some(&first) = points.first() else {
        return Err(Error::Empty {
            source_name: source_name.to_string(),
        });
    };
    for (i, p) in points.iter().enumerate() {
        for (c, v) in p.iter().enumerate() {
            if !v.is_finite() {
                return Err(Error::NonFinite {
                    source_name: source_name.to_string(),
                    line: i + 1,
                    column: c + 1,
                    text: format!("{v}"),
                });
            }
            if v.abs() > MAX_COORDINATE {
                return Err(Error::TooLarge {
                    source_name: source_name.to_string(),
                    line: i + 1,
                    column: c + 1,
                    value: *v,
                    max: MAX_COORDINATE,
                });
            }
        }
    }
    if points.len() >= 3 && points.iter().all(|&p| p == first) {
        return Err(Error::ZeroLength {
            source_name: source_name.to_string(),
            total: points.len(),
            x: first[0],
            y: first[1],
        });
    }
    let mut keys: Vec<(u64, u64)> = points
        .iter()
        .map(|p| ((p[0] + 0.0).to_bits(), (p[1] + 0.0).to_bits()))
        .collect();
    keys.sort_unstable();
    keys.dedup();
    if keys.len() < 3 {
        return Err(Error::TooFewPoints {
            source_name: source_name.to_string(),
            distinct: keys.len(),
            total: points.len(),
        });
    }
    let (mut low, mut high) = (first, first);
    for p in points {
        for c in 0..2 {
            low[c] = low[c].min(p[c]);
            high[c] = high[c].max(p[c]);
        }
    }
    let extent = (high[0] - low[0]).max(high[1] - low[1]);
    if extent < MIN_EXTENT {
        return Err(Error::TooSmall {
            source_name: source_name.to_string(),
            extent,
            min: MIN_EXTENT,
        });
    }
    Ok(())
}
