//! What the fuzz targets check, one function per target. The same file is
//! the body of `cargo test`'s replay of the committed corpus
//! (`crates/armctl-report/tests/it/fuzz_corpus.rs`), so the corpus is
//! checked on stable without the fuzzer.
//!
//! Every input must give either a value or an input error (exit code 2 in
//! the CLI) with a short message naming the file; never a panic.

use armctl::scenario::sweep::Sweep;
use armctl::scenario::Scenario;
use std::path::{Path, PathBuf};

/// Longest message accepted (bytes): a message quotes values and lines
/// shortened, never the input whole.
pub const MAX_MESSAGE: usize = 2000;

fn rejected(e: &dyn std::fmt::Display, bad_input: bool, file: &str) {
    let m = e.to_string();
    assert!(bad_input, "not an input error: {m}");
    assert!(m.starts_with(file), "does not name {file}: {m}");
    assert!(m.len() > file.len() + 2, "no message: {m}");
    assert!(m.len() <= MAX_MESSAGE, "{} bytes: {}", m.len(), &m[..200]);
}

/// The scenario parser and validator: any bytes load or are refused; a
/// loaded scenario's resolved file loads again to the same resolved file.
pub fn scenario(data: &[u8]) {
    match Scenario::from_bytes(data, "fuzz.toml") {
        Ok(s) => {
            let text = s.to_toml();
            let again = Scenario::from_toml_str(&text, "resolved.toml")
                .unwrap_or_else(|e| panic!("the resolved file does not load: {e}\n{text}"));
            assert_eq!(
                again.to_toml(),
                text,
                "the resolved file is not a fixed point"
            );
        }
        Err(e) => rejected(&e, e.is_bad_input(), "fuzz.toml"),
    }
}

/// A scratch directory of this process for one target.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("armctl-fuzz-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).expect("scratch directory");
    d
}

/// A short base scenario beside the fuzzed sweep files.
pub const BASE: &str = "duration = 0.05\n[plant]\nq0 = [0.2, 0.2]\n[controller]\nkind = \"pd\"\n";

/// The sweep file: any bytes (with a valid `base.toml` beside them) load or
/// are refused; a loaded sweep has 1 to MAX_RUNS runs whose first values
/// and scenario are computed without a panic.
pub fn sweep(data: &[u8]) {
    let d = scratch("sweep");
    let base = d.join("base.toml");
    if !base.exists() {
        std::fs::write(&base, BASE).expect("base");
    }
    let path = d.join("sweep.toml");
    match Sweep::from_bytes(data, &path) {
        Ok(s) => {
            let n = s.total_runs();
            assert!((1..=armctl::scenario::sweep::MAX_RUNS).contains(&n), "{n}");
            for i in [0, n - 1] {
                assert_eq!(s.values(i).len(), s.keys().len());
                if let Err(e) = s.scenario(i) {
                    assert!(e.is_bad_input(), "{e}");
                }
            }
        }
        Err(e) => rejected(&e, e.is_bad_input(), &path.display().to_string()),
    }
}

/// The tuning file: any bytes (with [`BASE`] as `base.toml` beside them,
/// and its cases' scenarios read from the file system relative to it, as
/// `armctl check` and `armctl tune` read them) load or are refused; a
/// loaded tuning has a training case and the same joint count in every
/// case.
pub fn tuning(data: &[u8]) {
    use armctl::scenario::tuning::Tuning;
    let d = scratch("tuning");
    let base = d.join("base.toml");
    if !base.exists() {
        std::fs::write(&base, BASE).expect("base");
    }
    let path = d.join("tuning.toml");
    let label = path.display().to_string();
    let load = |rel: &str| Scenario::from_path(&d.join(rel));
    match Tuning::from_bytes(data, &label, &load) {
        Ok(t) => {
            assert!(!t.train.is_empty());
            let n = t.train[0].scenario.joints();
            assert!(t
                .train
                .iter()
                .chain(&t.test)
                .all(|c| c.scenario.joints() == n));
        }
        Err(e) => rejected(&e, e.is_bad_input(), &label),
    }
}

/// A scenario of the URDF arm `arm.urdf` beside it (every joint held by PD
/// at its default gains, a few control periods).
pub const URDF_SCENARIO: &str = "duration = 0.01\n[plant]\nurdf = \"arm.urdf\"\n[controller]\nkind = \"pd\"\n[sim]\ncontrol_period = 0.005\n";

/// The URDF reader: any bytes as the URDF file of [`URDF_SCENARIO`] give a
/// scenario that loads, reloads from its resolved file to the same text
/// and simulates without a panic, or an input error naming the scenario
/// with a message of at most [`MAX_MESSAGE`] bytes.
pub fn urdf(data: &[u8]) {
    let d = scratch("urdf");
    let path = d.join("arm.toml");
    if !path.exists() {
        std::fs::write(&path, URDF_SCENARIO).expect("scenario");
    }
    std::fs::write(d.join("arm.urdf"), data).expect("urdf");
    let label = path.display().to_string();
    match Scenario::from_path(&path) {
        Ok(s) => {
            let text = s.to_toml();
            let again = Scenario::from_toml_str(&text, &label)
                .unwrap_or_else(|e| panic!("the resolved file does not load: {e}\n{text}"));
            assert_eq!(
                again.to_toml(),
                text,
                "the resolved file is not a fixed point"
            );
            // A run may diverge or fail to integrate; it must not panic.
            let _ = s.simulate();
        }
        Err(e) => rejected(&e, e.is_bad_input(), &label),
    }
}

/// Splits `data` at `\0\0` into at most three parts.
fn parts(data: &[u8]) -> Vec<&[u8]> {
    let mut out = Vec::new();
    let mut rest = data;
    while out.len() < 2 {
        match rest.windows(2).position(|w| w == b"\0\0") {
            Some(i) => {
                out.push(&rest[..i]);
                rest = &rest[i + 2..];
            }
            None => break,
        }
    }
    out.push(rest);
    out
}

/// The shard merge: `data` is a shard's `sweep.json`, `runs.csv` and
/// optionally `manifest.json`, separated by `\0\0` (without a manifest,
/// one that agrees with the files is written, so the fuzzer reaches the
/// row checks). A merge either writes a whole directory or refuses with an
/// input error and writes nothing.
pub fn merge(data: &[u8]) {
    let d = scratch("merge");
    let shard = d.join("shard");
    let out = d.join("out");
    let _ = std::fs::remove_dir_all(&shard);
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&shard).expect("shard");
    let p = parts(data);
    std::fs::write(shard.join("sweep.json"), p[0]).expect("write");
    std::fs::write(shard.join("runs.csv"), p.get(1).copied().unwrap_or(b"")).expect("write");
    match p.get(2) {
        Some(m) => std::fs::write(shard.join("manifest.json"), m).expect("write"),
        None => {
            let files: Vec<serde_json::Value> = ["sweep.json", "runs.csv"]
                .iter()
                .map(|f| {
                    let bytes = std::fs::metadata(shard.join(f)).expect("written").len();
                    serde_json::json!({ "path": f, "bytes": bytes })
                })
                .collect();
            let m = serde_json::json!({ "command": "sweep", "complete": true, "files": files });
            std::fs::write(shard.join("manifest.json"), m.to_string()).expect("write");
        }
    }
    match armctl_report::sweep::merge(&[shard.as_path()], &out) {
        Ok(info) => {
            armctl_report::output::check_whole(&out, &["merge"], &["runs.csv", "sweep.json"])
                .unwrap_or_else(|e| panic!("a merge wrote an incomplete directory: {e}"));
            let csv = std::fs::read_to_string(out.join("runs.csv")).expect("runs.csv");
            assert_eq!(csv.lines().count(), info.total + 1);
        }
        Err(e) => {
            rejected(&e, e.is_bad_input(), "merge");
            assert!(!out.exists(), "a refused merge wrote {}", out.display());
        }
    }
}

/// Replays every file of `dir` through `check`; returns how many.
pub fn replay(dir: &Path, check: fn(&[u8])) -> usize {
    let mut n = 0;
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("entry").path())
        .collect();
    entries.sort();
    for path in entries {
        let data = std::fs::read(&path).expect("corpus file");
        let caught = std::panic::catch_unwind(|| check(&data));
        if let Err(p) = caught {
            let why = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            panic!("{}: {why}", path.display());
        }
        n += 1;
    }
    n
}
