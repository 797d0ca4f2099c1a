//! The fuzz corpus (`fuzz/corpus/<target>/`, minimised with `cargo fuzz
//! cmin`), replayed through the fuzz targets' own checks on stable: no
//! input panics, and every rejection is an input error with a message.

use crate::checks;
use crate::tmp::TestDir;
use std::path::PathBuf;

fn corpus(target: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fuzz/corpus")).join(target)
}

#[test]
fn the_scenario_corpus_loads_or_is_refused_with_a_message() {
    assert!(checks::replay(&corpus("scenario"), checks::scenario) >= 100);
}

#[test]
fn the_sweep_corpus_loads_or_is_refused_with_a_message() {
    // The checks' scratch directory (`armctl-fuzz-PID-sweep`), removed after.
    let _scratch = TestDir::absent("fuzz", "sweep");
    assert!(checks::replay(&corpus("sweep"), checks::sweep) >= 100);
}

#[test]
fn the_merge_corpus_merges_whole_or_is_refused_writing_nothing() {
    let _scratch = TestDir::absent("fuzz", "merge");
    assert!(checks::replay(&corpus("merge"), checks::merge) >= 100);
}

#[test]
fn the_tuning_corpus_loads_or_is_refused_with_a_message() {
    let _scratch = TestDir::absent("fuzz", "tuning");
    assert!(checks::replay(&corpus("tuning"), checks::tuning) >= 4);
}

#[test]
fn the_urdf_corpus_loads_or_is_refused_with_a_message() {
    let _scratch = TestDir::absent("fuzz", "urdf");
    assert!(checks::replay(&corpus("urdf"), checks::urdf) >= 4);
}
