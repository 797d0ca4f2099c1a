//! Integration tests of the paper application: one test binary, one link step.

mod reproduction;
