//! State estimation from sampled positions.
