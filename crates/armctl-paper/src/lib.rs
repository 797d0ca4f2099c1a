//! # armctl-paper
//!
//! `armctl reproduce`: Section 4 of "Fuzzy Adaptive Finite-Time Prescribed
//! Control for Robotic Manipulator" with the [`armctl`] library. It runs
//! both experiments with the printed design, a study of the control period,
//! the exact law with the barrier error, the repaired design and its
//! ablations ([`runs`]); judges the paper's claims on them ([`claims`]);
//! computes the diagnostics that explain the study ([`diagnostics`]); and
//! writes Figs. 3-10 ([`figures`]), every run's CSV and `report.md`
//! ([`render`]). The scenarios are the repository's files, embedded
//! ([`scenarios`]).
//!
//! The report is a function of the runs alone: two reproductions write the
//! same bytes. How long it took is in [`Reproduction::elapsed`].

#![warn(missing_docs)]

pub mod ablation;
pub mod claims;
pub mod diagnostics;
mod error;
pub mod figures;
pub mod render;
pub mod runs;
pub mod scenarios;
pub mod tuned;

pub use ablation::Ablation;
pub use error::{Error, Result};
pub use runs::{Design, Outcome, Rejection, RunRecord, RunSpec};
pub use scenarios::{PaperScenario, ScenarioSet};

use armctl_report::OutputDir;
use figures::FigureFiles;
use rayon::prelude::*;
use std::path::Path;
use std::time::{Duration, Instant};

/// Everything `reproduce` produced.
pub struct Reproduction {
    /// All runs.
    pub runs: Vec<RunRecord>,
    /// The report text (`report.md`).
    pub report: String,
    /// How long the reproduction took (wall time), kept out of the report
    /// so that the report depends on the runs only.
    pub elapsed: Duration,
}

/// Runs the reproduction and writes everything into `out`, as an
/// [`OutputDir`]: the files of an earlier reproduction there go first, and
/// `manifest.json`, written last, lists every file (those of `compare/` and
/// `compare-limited/`, which have their own manifests, too).
pub fn reproduce(out: &Path) -> Result<Reproduction> {
    let started = Instant::now();
    let runs = runs::run_all(&runs::all_specs());
    let dir = OutputDir::begin(out, "reproduce", &["report.md".to_string()], &[])?;
    write_runs(&runs, &dir)?;
    let (fine, fine_bounded) = runs::coarsest_bounded_period(&runs);
    let mut figure_files = Vec::new();
    for set in figures::figure_sets(fine, fine_bounded) {
        let figs = figures::set_figures(&runs, &set);
        figs.par_iter()
            .map(|(name, f)| {
                armctl_report::plot::write_figure(f, &dir, &format!("{name}{}", set.suffix))
            })
            .collect::<armctl_report::Result<Vec<()>>>()?;
        figure_files.push(FigureFiles {
            tag: set.tag,
            suffix: set.suffix,
            names: figs.into_iter().map(|(n, _)| n).collect(),
        });
    }
    // The printed design is described by its Experiment 1 file, q(0) = 0.2,
    // which is also the comparison's scenario; the repaired one likewise.
    let printed = PaperScenario::Exp1Q0_2.load(ScenarioSet::Paper)?;
    let repaired = PaperScenario::Exp1Q0_2.load(ScenarioSet::Repaired)?;
    let controllers: Vec<String> = armctl_report::compare::ALL_CONTROLLERS
        .iter()
        .map(|s| s.to_string())
        .collect();
    // Each part's manifest is listed in this one's before the part begins,
    // so that a kill leaves its files known to the next reproduction here.
    dir.part("compare")?;
    let comparison =
        armctl_report::compare::compare(&printed, &controllers, &out.join("compare"), &[])?;
    dir.adopt("compare", &comparison.manifest);
    dir.part("compare-limited")?;
    let limited = armctl_report::compare::compare(
        &repaired,
        &controllers,
        &out.join("compare-limited"),
        &[],
    )?;
    dir.adopt("compare-limited", &limited.manifest);
    let report = render::report(&render::ReportInputs {
        runs: &runs,
        diagnostics: &diagnostics::diagnostics(&printed)?,
        printed: &scenarios::faftpc_parameters(&printed)?,
        repaired: &scenarios::faftpc_parameters(&repaired)?,
        figures: &figure_files,
        comparison: &comparison.markdown,
        limited_comparison: &limited.markdown,
    });
    let report = format!("{report}\n{}", tuned::section(&tuned::run(out, &dir)?));
    dir.write("report.md", report.as_bytes())?;
    dir.finish()?;
    Ok(Reproduction {
        runs,
        report,
        elapsed: started.elapsed(),
    })
}

/// Each run's `trajectory.csv` and resolved `scenario.toml` under
/// `out/runs/<run id>/`; rejected runs have no directory.
fn write_runs(runs: &[RunRecord], out: &OutputDir) -> Result<()> {
    runs.par_iter()
        .map(|r| -> Result<()> {
            if let Outcome::Ran { scenario, result } = &r.outcome {
                let dir = format!("runs/{}", r.spec.id());
                let mut csv = Vec::new();
                result.trace.write_csv(&mut csv).map_err(|e| Error::Io {
                    path: out.dir().join(&dir).display().to_string(),
                    source: e,
                })?;
                out.write(&format!("{dir}/trajectory.csv"), &csv)?;
                out.write(
                    &format!("{dir}/scenario.toml"),
                    scenario.to_toml().as_bytes(),
                )?;
            }
            Ok(())
        })
        .collect()
}
