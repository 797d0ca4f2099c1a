//! Integration tests of the reporting crate: one test binary, one link step.

mod compare;
mod fuzz_corpus;
mod sweep;
mod tune;

mod tmp;

/// The fuzz targets' checks (`fuzz/`, not a workspace member), replayed on
/// the committed corpus by `fuzz_corpus`.
#[path = "../../../../fuzz/src/checks.rs"]
#[allow(dead_code)]
mod checks;
