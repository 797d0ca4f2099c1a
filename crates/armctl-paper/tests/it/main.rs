//! Integration tests of the paper application: one test binary, one link step.

mod ablation;
mod claims;
mod diagnostics;
mod goals;
mod rejection;
mod report;
mod reproduction;
