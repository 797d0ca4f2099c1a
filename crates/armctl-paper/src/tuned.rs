//! "Tuned equally": every controller of the comparison tuned by `armctl
//! tune` on `scenarios/tune/exp1.toml` (the paper's Experiment 1) with the
//! same CMA-ES budget, then run on its held-out cases; the report's section
//! answers whether the repaired FAFTPC beats the baselines there, and on
//! which metrics. docs/TUNING.md documents the tuning.
//!
//! The budget here ([`BUDGET`]) is smaller than the file's 200, to keep
//! `armctl reproduce` short; `armctl tune scenarios/tune/exp1.toml` runs the
//! full one.

use crate::Result;
use armctl::scenario::tuning::Tuning;
use armctl::scenario::Scenario;
use armctl_report::tune::{tune, TuneOptions, TuneOutcome};
use armctl_report::OutputDir;
use std::path::Path;

/// Evaluations per controller in the reproduction.
pub const BUDGET: usize = 80;

/// The controllers tuned: every baseline and the repaired design.
pub const CONTROLLERS: [&str; 6] = ["pd", "pid", "ctc", "smc", "afsmc", "faftpc-repaired"];

/// The embedded tuning file and the scenarios it names (by its paths).
fn tuning() -> Result<Tuning> {
    let load = |rel: &str| -> armctl::Result<Scenario> {
        let text = match rel {
            "../paper/exp1-q0.2.toml" => include_str!("../../../scenarios/paper/exp1-q0.2.toml"),
            "../paper/exp1-q0.5.toml" => include_str!("../../../scenarios/paper/exp1-q0.5.toml"),
            "../paper/exp1-q0.toml" => include_str!("../../../scenarios/paper/exp1-q0.toml"),
            "exp1-payload.toml" => include_str!("../../../scenarios/tune/exp1-payload.toml"),
            other => {
                return Err(armctl::Error::Scenario {
                    file: "scenarios/tune/exp1.toml".into(),
                    message: format!("{other}: not embedded in armctl-paper (src/tuned.rs)"),
                })
            }
        };
        Scenario::from_toml_str(text, &format!("scenarios/tune/{rel}"))
    };
    Ok(Tuning::from_bytes(
        include_bytes!("../../../scenarios/tune/exp1.toml"),
        "scenarios/tune/exp1.toml",
        &load,
    )?)
}

/// Runs the tuning into `out/tune` (its own output directory, adopted by
/// `dir`'s manifest) and returns it.
pub fn run(out: &Path, dir: &OutputDir) -> Result<TuneOutcome> {
    let t = tuning()?;
    let opts = TuneOptions {
        controllers: CONTROLLERS.iter().map(|s| s.to_string()).collect(),
        budget: BUDGET,
        threads: None,
        progress: &|_, _| {},
    };
    dir.part("tune")?;
    let outcome = tune(&t, &out.join("tune"), &opts, &[])?;
    dir.adopt("tune", &outcome.manifest);
    Ok(outcome)
}

/// The report's section: the tuning report (`tune/report.md`) from its
/// tuned parameters on, its headings one level down.
pub fn section(outcome: &TuneOutcome) -> String {
    let body = outcome
        .report
        .split_once("## Tuned parameters")
        .map_or(outcome.report.as_str(), |(_, rest)| rest)
        .trim_start_matches('\n');
    let mut s = format!(
        "## Tuned equally (armctl tune)\n\nDoes the repaired FAFTPC beat the baselines when every controller is tuned the same way? Each of {} was tuned by the same CMA-ES on `scenarios/tune/exp1.toml` (training: the paper's Experiment 1, q(0) = (0.2, 0.2), no actuator limit, the torque limit (150, 75) N m as a penalty) with {BUDGET} evaluations each (the file's budget is 200; `armctl tune scenarios/tune/exp1.toml` runs it), then run on the five held-out cases. The objective, the constraints and the optimiser are in docs/TUNING.md; the files are in `tune/`.\n\n### Tuned parameters\n",
        CONTROLLERS.join(", ")
    );
    for line in body.lines() {
        s.push('\n');
        if line.starts_with("## ") {
            s.push('#');
        }
        s.push_str(line);
    }
    s.push('\n');
    s
}
