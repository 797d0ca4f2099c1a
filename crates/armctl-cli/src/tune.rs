//! `armctl tune`.

use super::{bad_input, bad_message, count_to, counting_bar};
use armctl_report as report;
use std::path::{Path, PathBuf};

/// Tunes the controllers of a tuning file and writes the outputs to `out`.
pub fn tune(
    file: &Path,
    out: &Path,
    controllers: Option<Vec<String>>,
    budget: Option<usize>,
    threads: Option<usize>,
) -> anyhow::Result<()> {
    let tuning = armctl::scenario::tuning::Tuning::from_path(file).map_err(bad_input)?;
    // An empty name (`smc,`) is refused by check_options, not skipped; one
    // with spaces around it by clap (parse_controller).
    let names: Vec<String> = controllers.unwrap_or_else(|| tuning.spec.controllers.clone());
    let Some(budget) = budget.or(tuning.spec.budget) else {
        return Err(bad_message(format!(
            "--budget: not given, and {} has no `budget`",
            file.display()
        )));
    };
    // Every input the tuning read is protected from the output's clean-up.
    let dir = file.parent().unwrap_or(Path::new("."));
    let mut inputs: Vec<PathBuf> = vec![file.to_path_buf()];
    for c in tuning.spec.train.iter().chain(&tuning.spec.test) {
        inputs.push(dir.join(&c.scenario));
    }
    // And the URDFs the cases' scenarios read.
    for c in tuning.train.iter().chain(&tuning.test) {
        inputs.extend(c.scenario.spec.plant.urdf.as_deref().map(PathBuf::from));
    }
    let refs: Vec<&Path> = inputs.iter().map(|p| p.as_path()).collect();
    report::output::check_inputs(out, "tune", &report::tune::tune_files(), &refs)
        .map_err(bad_input)?;
    let pb = counting_bar("evaluations");
    let progress = |done: usize, total: usize| count_to(&pb, done, total);
    let start = std::time::Instant::now();
    let opts = report::tune::TuneOptions {
        controllers: names,
        budget,
        threads,
        progress: &progress,
    };
    let outcome = report::tune::tune(&tuning, out, &opts, &refs).map_err(bad_input)?;
    if let Some(pb) = pb {
        pb.finish_and_clear();
    }
    for t in &outcome.tuned {
        let test = if t.test.is_empty() {
            String::new()
        } else {
            format!(
                ", held-out {}",
                armctl::input::rounded(
                    t.test.iter().map(|r| r.cost.total).sum::<f64>() / t.test.len() as f64,
                    4
                )
            )
        };
        outln!(
            "{:16} cost: rule {}, tuned {}{test}",
            t.name,
            armctl::input::rounded(t.records[0].cost.total, 4),
            armctl::input::rounded(report::tune::train_cost(t), 4)
        )?;
    }
    outln!(
        "{} evaluations in {:.1} s -> {}",
        budget * outcome.tuned.len(),
        start.elapsed().as_secs_f64(),
        out.join("report.md").display()
    )?;
    Ok(())
}
