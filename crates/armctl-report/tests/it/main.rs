//! Integration tests of the reporting crate: one test binary, one link step.

mod compare;
mod sweep;
