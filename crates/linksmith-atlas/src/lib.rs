//! The mechanism atlas (being written).
