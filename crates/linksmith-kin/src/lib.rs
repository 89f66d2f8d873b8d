//! Batch kinematics (being written).
