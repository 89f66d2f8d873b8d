//! Manufacturability (being written).
