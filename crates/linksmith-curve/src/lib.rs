//! Target curves: reading (CSV, JSON, SVG path data), arc-length resampling, normalisation,
//! FFT smoothing, Chamfer and ordered distance, and similarity registration.
//!
//! This crate knows nothing about mechanisms; it works on plain point sequences.
