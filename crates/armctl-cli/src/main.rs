//! `armctl`: run, check and reproduce manipulator control scenarios.
//!
//! Exit codes: 0 success; 1 other failure (I/O); 2 bad input (scenario or
//! command line); 3 a run diverged (its data up to that point is written).

use anyhow::Context;
use armctl::scenario::Scenario;
use armctl_report as report;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "armctl",
    version,
    about = "Simulate robot manipulators with friction and their tracking controllers"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario and write trajectory.csv, scenario.toml, summary.json and plots.
    Run {
        /// Scenario file (TOML).
        file: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "out/run")]
        out: PathBuf,
        /// Skip the figures.
        #[arg(long)]
        no_plots: bool,
    },
    /// Run one scenario with several controllers and compare their metrics.
    Compare {
        /// Scenario file (TOML); its [controller] is replaced per run.
        file: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "out/compare")]
        out: PathBuf,
        /// Comma-separated controllers (default: all).
        #[arg(long, value_delimiter = ',')]
        controllers: Option<Vec<String>>,
    },
    /// Run a sweep (grid or Monte Carlo) in parallel: runs.csv, sweep.json, report.md.
    Sweep {
        /// Sweep file (TOML).
        file: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "out/sweep")]
        out: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Run only part K of N (1-based), e.g. 3/10, for a cluster array job.
        #[arg(long)]
        shard: Option<String>,
    },
    /// Join shard directories into the runs.csv the whole sweep writes.
    Merge {
        /// Shard output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Reproduce Section 4 of the paper: Figs. 3-10, the run CSVs and report.md.
    Reproduce {
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
    },
    /// Validate a scenario file without running it.
    Check {
        /// Scenario file (TOML).
        file: PathBuf,
    },
}

/// Errors that map to exit code 2.
#[derive(Debug)]
struct BadInput(String);
impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for BadInput {}

/// A run that diverged (exit code 3).
#[derive(Debug)]
struct Diverged(String);
impl std::fmt::Display for Diverged {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for Diverged {}

fn load(path: &Path) -> anyhow::Result<Scenario> {
    Scenario::from_path(path).map_err(|e| {
        if e.is_bad_input() {
            anyhow::Error::new(BadInput(e.to_string()))
        } else {
            anyhow::Error::new(e)
        }
    })
}

fn progress_bar(total: f64) -> Option<ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let pb = ProgressBar::new((total * 1000.0) as u64);
    pb.set_style(
        ProgressStyle::with_template("{spinner} [{bar:40}] {msg} simulated, ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    Some(pb)
}

fn run(file: &Path, out: &Path, no_plots: bool) -> anyhow::Result<()> {
    let scenario = load(file)?;
    let pb = progress_bar(scenario.spec.duration);
    let mut progress = |t: f64| {
        if let Some(pb) = &pb {
            pb.set_position((t * 1000.0) as u64);
            pb.set_message(format!("{t:.1} s"));
        }
    };
    let result = scenario
        .assemble()
        .and_then(|mut sim| sim.run_with_progress(&mut progress))
        .map_err(anyhow::Error::new)?;
    if let Some(pb) = &pb {
        pb.finish_and_clear();
    }
    let summary = report::write_run(out, &scenario, &result, !no_plots)
        .with_context(|| format!("writing results to {}", out.display()))?;
    let m = &summary.metrics;
    println!(
        "{}: {} samples, t_end = {} s, RMS error = ({:.3e}, {:.3e}) rad, peak |tau| = ({:.3}, {:.3}) N m -> {}",
        file.display(),
        summary.samples,
        summary.t_end,
        m.rms[0],
        m.rms[1],
        m.peak_torque[0],
        m.peak_torque[1],
        out.display()
    );
    if let Some(reason) = summary.reason {
        return Err(anyhow::Error::new(Diverged(format!(
            "the run diverged at t = {} s: {reason}; the data up to that point is in {} (marked incomplete in summary.json)",
            summary.t_end,
            out.display()
        ))));
    }
    Ok(())
}

fn compare(file: &Path, out: &Path, controllers: Option<Vec<String>>) -> anyhow::Result<()> {
    let scenario = load(file)?;
    let names: Vec<String> = controllers
        .unwrap_or_else(|| {
            armctl_report::compare::ALL_CONTROLLERS
                .iter()
                .map(|s| s.to_string())
                .collect()
        })
        .into_iter()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect();
    let c = armctl_report::compare::compare(&scenario, &names, out).map_err(bad_input)?;
    for e in &c.entries {
        println!(
            "{:16} {}",
            e.name,
            e.status.split(": ").next().unwrap_or("")
        );
    }
    println!("comparison: {}", out.join("comparison.md").display());
    Ok(())
}

/// Validates a scenario file, or a sweep file (one with `base` and `[[axis]]`)
/// together with its base scenario.
fn check(file: &Path) -> anyhow::Result<()> {
    let is_sweep = std::fs::read_to_string(file)
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .map(|t| t.contains_key("base") && t.contains_key("axis"))
        .unwrap_or(false);
    if is_sweep {
        let s = armctl::scenario::sweep::Sweep::from_path(file).map_err(bad_input)?;
        println!(
            "{}: ok (sweep of {} runs over {})",
            file.display(),
            s.total_runs(),
            s.keys().join(", ")
        );
    } else {
        let s = load(file)?;
        println!(
            "{}: ok ({} s at {} s control period)",
            file.display(),
            s.spec.duration,
            s.spec.sim.control_period
        );
    }
    Ok(())
}

fn bad_input(e: impl Into<armctl_report::Error>) -> anyhow::Error {
    let e: armctl_report::Error = e.into();
    if e.is_bad_input() {
        anyhow::Error::new(BadInput(e.to_string()))
    } else {
        anyhow::Error::new(e)
    }
}

fn sweep(
    file: &Path,
    out: &Path,
    threads: Option<usize>,
    shard: Option<&str>,
) -> anyhow::Result<()> {
    let sweep = armctl::scenario::sweep::Sweep::from_path(file).map_err(bad_input)?;
    let shard = match shard {
        None => None,
        Some(s) => {
            let parsed = s.split_once('/').and_then(|(k, n)| {
                Some((
                    k.trim().parse::<usize>().ok()?,
                    n.trim().parse::<usize>().ok()?,
                ))
            });
            match parsed {
                Some((k, n)) if k >= 1 && k <= n => Some((k, n)),
                _ => {
                    return Err(anyhow::Error::new(BadInput(format!(
                        "--shard: `{s}` is not K/N with 1 <= K <= N"
                    ))))
                }
            }
        }
    };
    if threads == Some(0) {
        return Err(anyhow::Error::new(BadInput(
            "--threads: must be at least 1".into(),
        )));
    }
    let pb = if std::io::stderr().is_terminal() {
        let pb = ProgressBar::new(0);
        pb.set_style(
            ProgressStyle::with_template("[{bar:40}] {pos}/{len} runs, {per_sec}, ETA {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        Some(pb)
    } else {
        None
    };
    let progress = |done: usize, total: usize| {
        if let Some(pb) = &pb {
            pb.set_length(total as u64);
            pb.set_position(done as u64);
        }
    };
    let start = std::time::Instant::now();
    let opts = armctl_report::sweep::SweepOptions {
        threads,
        shard,
        progress: &progress,
    };
    let info = armctl_report::sweep::run_sweep(&sweep, out, &opts).map_err(bad_input)?;
    if let Some(pb) = pb {
        pb.finish_and_clear();
    }
    let n = match shard {
        Some((k, n)) => (0..info.total).filter(|i| i % n == k - 1).count(),
        None => info.total,
    };
    println!(
        "{n} runs in {:.1} s -> {}",
        start.elapsed().as_secs_f64(),
        out.join("runs.csv").display()
    );
    Ok(())
}

fn merge(dirs: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    let refs: Vec<&Path> = dirs.iter().map(|d| d.as_path()).collect();
    let info = armctl_report::sweep::merge(&refs, out).map_err(bad_input)?;
    println!(
        "merged {} runs from {} directories -> {}",
        info.total,
        dirs.len(),
        out.join("runs.csv").display()
    );
    Ok(())
}

fn reproduce(out: &Path) -> anyhow::Result<()> {
    let start = std::time::Instant::now();
    let pb = if std::io::stderr().is_terminal() {
        let pb = ProgressBar::new_spinner();
        pb.set_message("running both experiments and the sample-period study...");
        pb.enable_steady_tick(std::time::Duration::from_millis(120));
        Some(pb)
    } else {
        None
    };
    let rep =
        armctl_paper::reproduce(out).with_context(|| format!("writing to {}", out.display()))?;
    if let Some(pb) = pb {
        pb.finish_and_clear();
    }
    println!(
        "{} runs in {:.1} s; report: {}",
        rep.runs.len(),
        start.elapsed().as_secs_f64(),
        out.join("report.md").display()
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            file,
            out,
            no_plots,
        } => run(&file, &out, no_plots),
        Command::Reproduce { out } => reproduce(&out),
        Command::Sweep {
            file,
            out,
            threads,
            shard,
        } => sweep(&file, &out, threads, shard.as_deref()),
        Command::Merge { dirs, out } => merge(&dirs, &out),
        Command::Compare {
            file,
            out,
            controllers,
        } => compare(&file, &out, controllers),
        Command::Check { file } => check(&file),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            if e.downcast_ref::<BadInput>().is_some() {
                ExitCode::from(2)
            } else if e.downcast_ref::<Diverged>().is_some() {
                ExitCode::from(3)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
