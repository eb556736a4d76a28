//! Refinement passes (`voxcast_core::passes`).
