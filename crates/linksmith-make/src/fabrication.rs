//! Fabrication output (being written).
