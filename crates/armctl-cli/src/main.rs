//! `armctl`: run, check and reproduce manipulator control scenarios.
//!
//! Exit codes: 0 success; 1 other failure (I/O while writing: a full disk;
//! standard output that cannot be written); 2 bad input (scenario, command
//! line, or a path the system refuses: too long, not a directory, a
//! symbolic-link loop, not permitted); 3 a run diverged (its data up to that
//! point is written).

// Every line goes through `outln!`/`note!` (below), never `println!`'s panic.
#![deny(clippy::print_stdout, clippy::print_stderr)]

use anyhow::Context;
use armctl::plant::Plant;
use armctl::scenario::Scenario;
use armctl::sim::RunStatus;
use armctl_report as report;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `println!` whose failure (a closed pipe, a full disk behind standard
/// output) is the command's error, exit code 1 ("writing to standard
/// output: ..."), instead of `println!`'s panic. Use as `outln!(...)?`:
/// it is a `Result`.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)
            .map_err(|e| anyhow::Error::new(e).context("writing to standard output"))
    }};
}

/// `eprintln!` that never panics: a message standard error cannot take is
/// dropped (standard error is where failures are told; there is nowhere
/// else to tell this one).
macro_rules! note {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

mod slurm;
mod tune;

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
        // The brackets are TOML's table, shown as written in --help, not a doc link.
        #[allow(rustdoc::broken_intra_doc_links)]
        file: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "out/compare")]
        out: PathBuf,
        /// Comma-separated controllers (default: all).
        #[arg(long, value_delimiter = ',', value_parser = parse_controller)]
        controllers: Option<Vec<String>>,
        /// A directory written by `armctl tune`: its controllers take their tuned gains.
        #[arg(long, value_name = "DIR")]
        tuned: Option<PathBuf>,
    },
    /// Tune controllers with the same CMA-ES budget on a tuning file's training
    /// cases and test them on its held-out cases (docs/TUNING.md).
    Tune {
        /// Tuning file (TOML).
        file: PathBuf,
        /// Comma-separated controllers (default: the file's `controllers`).
        #[arg(long, value_delimiter = ',', value_parser = parse_controller)]
        controllers: Option<Vec<String>>,
        /// Evaluations per controller (default: the file's `budget`).
        #[arg(long, value_parser = parse_budget)]
        budget: Option<usize>,
        /// Worker threads, 1 to 256 (default: all cores); the results do not depend on it.
        #[arg(long, allow_hyphen_values = true, value_parser = parse_threads)]
        threads: Option<usize>,
        /// Output directory.
        #[arg(long, default_value = "out/tune")]
        out: PathBuf,
    },
    /// Run a sweep (grid or Monte Carlo) in parallel: runs.csv, sweep.json, report.md;
    /// or, with --slurm N, write (and with --submit submit) a Slurm job array for it.
    Sweep {
        /// Sweep file (TOML).
        file: PathBuf,
        /// Output directory (with --slurm: the sweep's directory, holding
        /// slurm/, shards/ and, after the merge job, runs.csv).
        #[arg(long, default_value = "out/sweep")]
        out: PathBuf,
        /// Worker threads, 1 to 256 (default: all cores; with --slurm: CPUs per array task, default 1).
        #[arg(long, allow_hyphen_values = true, value_parser = parse_threads)]
        threads: Option<usize>,
        /// Run only part K of N (1-based), e.g. 3/10, for a cluster array job.
        #[arg(long, conflicts_with = "slurm")]
        shard: Option<String>,
        /// Instead of running, write Slurm job scripts to OUT/slurm: an array of
        /// N tasks, one shard each, and a merge job after it.
        #[arg(long, value_name = "N", value_parser = parse_tasks)]
        slurm: Option<usize>,
        /// Submit both jobs with sbatch and print their ids.
        #[arg(long, requires = "slurm")]
        submit: bool,
        /// With --submit: submit the array held (release it with `scontrol release ID`).
        #[arg(long, requires = "submit")]
        hold: bool,
        /// The Slurm sweep in DIR (written by --slurm N --out DIR): resubmit only
        /// the shards that are missing or incomplete, then the merge.
        #[arg(long, value_name = "DIR", requires = "slurm", conflicts_with = "out")]
        resume: Option<PathBuf>,
        /// sbatch --partition for both jobs.
        #[arg(long, requires = "slurm")]
        partition: Option<String>,
        /// sbatch --time for both jobs (e.g. 30, 2:00:00, 1-12:00:00).
        #[arg(long, requires = "slurm")]
        time: Option<String>,
        /// sbatch --mem for both jobs (e.g. 4G; default unit M).
        #[arg(long, requires = "slurm")]
        mem: Option<String>,
        /// sbatch --account for both jobs.
        #[arg(long, requires = "slurm")]
        account: Option<String>,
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
    /// Print an arm's rigid-body dynamics at one state, to check a URDF before trusting a simulation.
    Dynamics {
        /// The arm: a URDF file, or a scenario file (its arm).
        robot: PathBuf,
        /// The chain's last link (needed where the arm branches, e.g. panda_hand).
        #[arg(long)]
        tip_link: Option<String>,
        /// Joint positions, comma-separated, one per joint (rad or m; default zeros): finite, abs <= 100, as plant.q0 (the URDF's position limits are not applied here).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, action = clap::ArgAction::Set)]
        q: Option<Vec<f64>>,
        /// Joint velocities, comma-separated (rad/s or m/s; default zeros): finite, abs <= sim.max_speed (the scenario's, else its default 1000), as plant.v0.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, action = clap::ArgAction::Set)]
        v: Option<Vec<f64>>,
        /// Joint torques for the forward dynamics, comma-separated (N m or N; default zeros): finite.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, action = clap::ArgAction::Set)]
        tau: Option<Vec<f64>>,
        /// Write one JSON object to stdout instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Validate a scenario file without running it.
    Check {
        /// Scenario file (TOML).
        file: PathBuf,
    },
}

/// The form of every count on the command line (`--threads`, `--budget`,
/// `--slurm`, `--shard`'s K and N).
const PLAIN: &str = "a plain decimal (digits only: no sign, spaces or leading zeros)";

/// `s` as a plain decimal ([`PLAIN`]): Err(true) for one too large for a
/// count, Err(false) for any other form (`+2`, ` 2`, `02`, `2.0`).
fn plain_decimal(s: &str) -> Result<usize, bool> {
    if !armctl::input::is_plain_decimal(s) {
        return Err(false);
    }
    s.parse::<usize>().map_err(|_| true)
}

/// `--threads N`: a whole number in [1, 256], a plain decimal (clap
/// reports anything else with this message, exit code 2).
fn parse_threads(s: &str) -> Result<usize, String> {
    let max = report::sweep::MAX_THREADS;
    match plain_decimal(s) {
        Ok(n) if (1..=max).contains(&n) => Ok(n),
        Ok(_) | Err(true) => Err(format!("must be in [1, {max}]")),
        // A negative count is out of range (`-1`), said as for 0.
        Err(false)
            if s.strip_prefix('-')
                .is_some_and(|d| plain_decimal(d).is_ok()) =>
        {
            Err(format!("must be in [1, {max}]"))
        }
        Err(false) => Err(format!("must be a whole number in [1, {max}], {PLAIN}")),
    }
}

/// A count of `what` from 1 to `max` on the command line, a plain decimal;
/// its range is checked where it is used (clap reports an error with this
/// message, exit code 2).
fn parse_count(s: &str, max: usize, what: &str) -> Result<usize, String> {
    plain_decimal(s).map_err(|large| {
        if large {
            format!("must be 1 to {max} {what}")
        } else {
            format!("must be a whole number of {what} (1 to {max}), {PLAIN}")
        }
    })
}

/// `--budget N`: a plain decimal; its range (1 to 100 000) is checked with
/// the tuning file's `budget`.
fn parse_budget(s: &str) -> Result<usize, String> {
    parse_count(
        s,
        armctl::optimize::MAX_BUDGET,
        "evaluations per controller",
    )
}

/// `--slurm N`: a plain decimal; its range (1 to the sweep's runs, at most
/// 10 000) is checked against the sweep.
fn parse_tasks(s: &str) -> Result<usize, String> {
    parse_count(s, report::slurm::MAX_TASKS, "array tasks")
}

/// One name of `--controllers a,b`: as written, without spaces around it
/// (an empty one is refused by the library, naming it).
fn parse_controller(s: &str) -> Result<String, String> {
    if s.trim() != s {
        return Err(
            "a controller name has no spaces around it: `pd,ctc`, not `pd, ctc` or ` pd`"
                .to_string(),
        );
    }
    Ok(s.to_string())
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
    Scenario::from_path(path).map_err(bad_input)
}

/// A bar of `pos/len UNIT` on a terminal (a sweep's runs, a tuning's
/// evaluations), its length set as the count goes; `None` elsewhere.
fn counting_bar(unit: &str) -> Option<ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let pb = ProgressBar::new(0);
    pb.set_style(
        ProgressStyle::with_template(&format!(
            "[{{bar:40}}] {{pos}}/{{len}} {unit}, {{per_sec}}, ETA {{eta}}"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    Some(pb)
}

/// Moves a [`counting_bar`] to `done` of `total`.
fn count_to(pb: &Option<ProgressBar>, done: usize, total: usize) {
    if let Some(pb) = pb {
        pb.set_length(total as u64);
        pb.set_position(done as u64);
    }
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
    let owned: Vec<String> = report::RUN_FILES.iter().map(|s| s.to_string()).collect();
    // The scenario and the URDF it reads are inputs: an --out holding
    // either under a name the output replaces is refused.
    let inputs = report::output::scenario_inputs(file, &scenario);
    report::output::check_inputs(out, "run", &owned, &inputs).map_err(bad_input)?;
    let mut sim = scenario.assemble().map_err(anyhow::Error::new)?;
    let pb = progress_bar(scenario.spec.duration);
    let settings = *sim.settings();
    let expected_rows = settings.samples() / settings.log_every.max(1) + 2;
    // The rows are formatted and written into `out` (begun at the first
    // row), measured and (for the plots) kept on a second thread as the
    // loop logs them (report::record).
    let layout = report::record::TrajectoryLayout::of(&scenario).map_err(bad_input)?;
    let csv = report::record::CsvTarget::Run {
        dir: out,
        inputs: &inputs,
        layout: &layout,
    };
    let (ran, recording) =
        report::record::record(sim.joints(), !no_plots, expected_rows, csv, |sink| {
            let mut rows = 0usize;
            sim.run_into(&mut |row| {
                sink(row);
                rows += 1;
                if let Some(pb) = pb.as_ref().filter(|_| rows.is_multiple_of(1000)) {
                    let t = row.t();
                    pb.set_position((t * 1000.0) as u64);
                    pb.set_message(format!("{t:.1} s"));
                }
            })
        });
    let (status, solver) = ran.map_err(anyhow::Error::new)?;
    if let Some(pb) = &pb {
        pb.finish_and_clear();
    }
    let summary =
        report::write_recorded_run(out, &scenario, (&status, &solver), recording, &inputs)
            .map_err(bad_input)
            .with_context(|| format!("writing results to {}", out.display()))?;
    let m = &summary.metrics;
    let joints = |v: &[f64], f: fn(&f64) -> String| v.iter().map(f).collect::<Vec<_>>().join(", ");
    // A summary line that cannot be printed does not hide a divergence
    // (exit 3, the more important news): it is told after it.
    let printed = outln!(
        "{}: {} sample{}, t_end = {} s, RMS error = ({}) rad, peak |tau| = ({}) N m -> {}",
        file.display(),
        summary.samples,
        if summary.samples == 1 { "" } else { "s" },
        summary.t_end,
        joints(&m.rms, |x| format!("{x:.3e}")),
        joints(&m.peak_torque, |x| armctl::input::fixed(*x, 3)),
        out.display()
    );
    if let (Some(reason), RunStatus::Diverged { t, .. }) = (summary.reason, &status) {
        // t is the sample at which the run stopped (its state or its
        // controller's signals beyond the rule), t_end the last one logged:
        // the same sample when the controller's signals stopped it, the one
        // before when the state did.
        return Err(anyhow::Error::new(Diverged(format!(
            "the run diverged at t = {t} s: {reason}; the data up to t = {} s is in {} (marked incomplete in summary.json)",
            summary.t_end,
            out.display()
        ))));
    }
    printed
}

fn compare(
    file: &Path,
    out: &Path,
    controllers: Option<Vec<String>>,
    tuned: Option<&Path>,
) -> anyhow::Result<()> {
    let scenario = load(file)?;
    let tuned = tuned
        .map(report::tune::TunedGains::read)
        .transpose()
        .map_err(bad_input)?;
    if let Some(t) = &tuned {
        t.check_arm(&scenario).map_err(bad_input)?;
    }
    // The --tuned directory's files are inputs too: an --out into it would
    // remove the tuning it reads.
    let mut inputs: Vec<&Path> = report::output::scenario_inputs(file, &scenario);
    if let Some(t) = &tuned {
        inputs.extend(t.inputs());
    }
    report::output::check_inputs(out, "compare", &report::compare::compare_files(), &inputs)
        .map_err(bad_input)?;
    // An empty name (`pd,,smc`, `smc,`) is refused by the library, not
    // skipped; one with spaces around it by clap (parse_controller).
    let names: Vec<String> = controllers.unwrap_or_else(|| {
        armctl_report::compare::ALL_CONTROLLERS
            .iter()
            .map(|s| s.to_string())
            .collect()
    });
    let c = armctl_report::compare::compare_with(&scenario, &names, out, &inputs, tuned.as_ref())
        .map_err(bad_input)?;
    for e in &c.entries {
        outln!(
            "{:16} {}",
            e.name,
            e.status.split(": ").next().unwrap_or("")
        )?;
    }
    outln!("comparison: {}", out.join("comparison.md").display())?;
    Ok(())
}

/// Validates a scenario file, a sweep file (one with `base` or `[[axis]]`)
/// together with its base scenario, or a tuning file (one with `train` or
/// `objective`) with its cases' scenarios. The file is read once (bounded:
/// `check /dev/zero` is refused) and parsed once: the parse that tells its
/// kind is the one its loader reads.
fn check(file: &Path) -> anyhow::Result<()> {
    use armctl::scenario::{sweep::Sweep, tuning::Tuning, TomlDoc};
    let bytes = armctl::scenario::read_file(file).map_err(bad_input)?;
    let label = file.display().to_string();
    let text = armctl::input::utf8_text(&bytes).map_err(|message| {
        bad_input(armctl::Error::Scenario {
            file: label.clone(),
            message,
        })
    })?;
    let doc = TomlDoc::parse(text);
    let keys = doc.keys();
    if keys.tuning.is_some() {
        let t = Tuning::from_doc_at(doc, file).map_err(bad_input)?;
        // The checks `armctl tune` makes before any run (parameter keys
        // read in each controller's scenario): one check for both.
        report::tune::check(&t).map_err(bad_input)?;
        outln!(
            "{}: ok (tuning file: {} training and {} held-out cases)",
            file.display(),
            t.train.len(),
            t.test.len()
        )?;
    } else if keys.sweep.is_some() {
        let s = Sweep::from_doc(doc, file).map_err(bad_input)?;
        outln!(
            "{}: ok (sweep of {} over {})",
            file.display(),
            armctl_report::sweep::runs(s.total_runs()),
            s.keys().join(", ")
        )?;
    } else {
        let s = Scenario::from_doc(doc, &label).map_err(bad_input)?;
        outln!(
            "{}: ok ({} s at {} s control period)",
            file.display(),
            s.spec.duration,
            s.spec.sim.control_period
        )?;
    }
    Ok(())
}

/// A bad-input error (exit code 2) with this message.
fn bad_message(message: String) -> anyhow::Error {
    anyhow::Error::new(BadInput(message))
}

fn bad_input(e: impl Into<armctl_report::Error>) -> anyhow::Error {
    let e: armctl_report::Error = e.into();
    if e.is_bad_input() {
        anyhow::Error::new(BadInput(e.to_string()))
    } else {
        // The message already ends with the cause (`path: cause`); as a
        // chain, `{:#}` would print the cause twice.
        anyhow::Error::msg(e.to_string())
    }
}

/// rayon's global pool (`compare`'s and `reproduce`'s) set to every core
/// (at most 256) or a valid RAYON_NUM_THREADS; a bad one is exit code 2.
fn global_threads() -> anyhow::Result<()> {
    report::sweep::set_global_threads()
        .map(drop)
        .map_err(bad_input)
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
        Some(s) => match parse_shard(s) {
            Some((k, n)) if k >= 1 && k <= n => Some((k, n)),
            _ => {
                return Err(bad_message(format!(
                    "--shard: `{}` {}",
                    armctl::input::echo(s),
                    armctl_report::sweep::SHARD_FORM
                )))
            }
        },
    };
    // --threads is checked by run_sweep (1 to 256), before it writes anything.
    let pb = counting_bar("runs");
    let progress = |done: usize, total: usize| count_to(&pb, done, total);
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
    outln!(
        "{} in {:.1} s -> {}",
        armctl_report::sweep::runs(n),
        start.elapsed().as_secs_f64(),
        out.join("runs.csv").display()
    )?;
    Ok(())
}

/// `K/N` with K and N plain decimals (`3/10`: no sign, spaces or leading
/// zeros), one spelling per shard, as the Slurm scripts write it.
fn parse_shard(s: &str) -> Option<(usize, usize)> {
    let (k, n) = s.split_once('/')?;
    Some((plain_decimal(k).ok()?, plain_decimal(n).ok()?))
}

fn merge(dirs: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    let refs: Vec<&Path> = dirs.iter().map(|d| d.as_path()).collect();
    let merged = armctl_report::sweep::merge_checked(&refs, out).map_err(bad_input)?;
    let checked = match &merged.axes {
        armctl_report::sweep::AxisCheck::Checked { sweep } => {
            format!(", every row's axis values those {sweep} draws")
        }
        armctl_report::sweep::AxisCheck::NotChecked { why } => {
            note!(
                "note: the axis values were not checked against the sweep's draws: the shards \
                 record their sweep file's path and fingerprint, not its definition, and {why}"
            );
            String::new()
        }
    };
    outln!(
        "merged {} from {}{checked} -> {}",
        counted(merged.info.total, "run", "runs"),
        counted(dirs.len(), "directory", "directories"),
        out.join("runs.csv").display()
    )?;
    Ok(())
}

/// `n` and the noun, singular for 1 ("1 directory", "2 directories").
fn counted(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

fn reproduce(out: &Path) -> anyhow::Result<()> {
    // Refused before the runs (tens of seconds) rather than after them: an
    // --out that is not a directory, or that another armctl is writing.
    report::output::check_inputs(out, "reproduce", &[], &[]).map_err(bad_input)?;
    let pb = if std::io::stderr().is_terminal() {
        let pb = ProgressBar::new_spinner();
        pb.set_message("running both experiments and the sample-period study...");
        pb.enable_steady_tick(std::time::Duration::from_millis(120));
        Some(pb)
    } else {
        None
    };
    let rep = armctl_paper::reproduce(out)
        .map_err(|e| match e {
            // --out refused (another armctl writing there, not a directory).
            armctl_paper::Error::Report(e) if e.is_bad_input() => bad_input(e),
            e => anyhow::Error::msg(e.to_string()),
        })
        .with_context(|| format!("writing to {}", out.display()))?;
    if let Some(pb) = pb {
        pb.finish_and_clear();
    }
    outln!(
        "{} in {:.1} s; report: {}",
        armctl_report::sweep::runs(rep.runs.len()),
        rep.elapsed.as_secs_f64(),
        out.join("report.md").display()
    )?;
    Ok(())
}

/// `armctl dynamics`: M(q), C(q, v) v, G(q) and the acceleration under tau
/// (friction left out) of a URDF arm or of a scenario's arm.
fn dynamics(
    robot: &Path,
    tip_link: Option<&str>,
    state: [Option<Vec<f64>>; 3],
    json: bool,
) -> anyhow::Result<()> {
    use armctl::scenario::ScenarioArm;
    if robot.extension().is_some_and(|e| e == "toml") {
        if tip_link.is_some() {
            return Err(bad_message(format!(
                "--tip-link: {} is a scenario, whose arm is its [plant] section (give plant.tip_link there)",
                robot.display()
            )));
        }
        let scenario = load(robot)?;
        let max_speed = scenario.spec.sim.max_speed;
        return match scenario.arm().map_err(bad_input)? {
            ScenarioArm::TwoLink(arm) => {
                let name = format!("two-link arm of {}", robot.display());
                dynamics_of(
                    &arm,
                    &name,
                    &["joint1", "joint2"],
                    state,
                    max_speed,
                    json,
                    None,
                )
            }
            ScenarioArm::Chain(chain) => dynamics_of(
                &*chain,
                &chain.name,
                &chain.joint_names(),
                state,
                max_speed,
                json,
                Some(&*chain),
            ),
        };
    }
    // The URDF reader refuses what `plant.urdf` refuses (more than 64
    // joints among the rest).
    let chain = armctl::plant::SerialChain::from_urdf_file(robot, tip_link).map_err(bad_input)?;
    let max_speed = armctl::scenario::SimSection::default().max_speed;
    dynamics_of(
        &chain,
        &chain.name,
        &chain.joint_names(),
        state,
        max_speed,
        json,
        Some(&chain),
    )
}

/// [`dynamics`] of one arm; `chain`, a URDF arm's, for its position limits.
fn dynamics_of<P: Plant>(
    arm: &P,
    name: &str,
    joint_names: &[&str],
    state: [Option<Vec<f64>>; 3],
    max_speed: f64,
    json: bool,
    chain: Option<&armctl::plant::SerialChain>,
) -> anyhow::Result<()>
where
    nalgebra::DefaultAllocator: armctl::JointStorage<P::Dof>,
{
    let n = arm.joint_count();
    let mut given = Vec::new();
    for (flag, values) in ["--q", "--v", "--tau"].iter().zip(state) {
        let values = values.unwrap_or_else(|| vec![0.0; n]);
        if values.len() != n {
            return Err(bad_message(format!(
                "{flag}: {} values given, the arm has {n} joints ({})",
                values.len(),
                joint_names.join(", ")
            )));
        }
        given.push(values);
    }
    // q and v as plant.q0 and plant.v0 take them (the same checks), tau
    // finite.
    armctl::scenario::check_state(&given[0], &given[1], max_speed, ["--q", "--v"])
        .map_err(bad_input)?;
    if let Some((i, x)) = given[2].iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(bad_message(format!(
            "--tau[{i}] = {x}: must be a finite number (N m, or N for a prismatic joint)"
        )));
    }
    // The terms are defined at any q, so a q outside the URDF's position
    // limits is computed (the default zeros are outside some arms'), with
    // a note: `run` refuses such a start.
    let outside = chain
        .into_iter()
        .flat_map(|c| c.joints.iter().zip(&given[0]).enumerate());
    for (i, (joint, &x)) in outside {
        let (lower, upper) = joint.position_limits;
        if !(lower..=upper).contains(&x) {
            note!(
                "note: --q[{i}] = {} is outside joint `{}`'s position limits [{}, {}] (its URDF <limit lower upper>): the terms are computed there all the same, but `armctl run` refuses such a start (plant.q0)",
                armctl::input::number(x),
                armctl::input::echo(&joint.name),
                armctl::input::number(lower),
                armctl::input::number(upper)
            );
        }
    }
    let vectors: Vec<armctl::JointVector<P::Dof>> = given
        .into_iter()
        .map(|values| {
            armctl::JointVector::<P::Dof>::from_iterator_generic(arm.dof(), nalgebra::U1, values)
        })
        .collect();
    let (q, v, tau) = (&vectors[0], &vectors[1], &vectors[2]);
    let m = arm.mass_matrix(q);
    let coriolis = arm.coriolis(q, v) * v;
    let gravity = arm.gravity(q);
    if m.clone().cholesky().is_none() {
        return Err(bad_message(format!(
            "{name}: the mass matrix is not positive definite at this q (a massless joint?)"
        )));
    }
    let acceleration = arm.forward_dynamics(q, v, tau);
    if !(m.iter().chain(&coriolis).chain(&gravity)).all(|x| x.is_finite()) {
        // q and v are bounded as a scenario's start is: not seen.
        return Err(bad_message(format!(
            "{name}: M(q), C(q, v) v or G(q) is not finite at --q {} --v {}",
            list_values(q.as_slice()),
            list_values(v.as_slice())
        )));
    }
    if !acceleration.iter().all(|x| x.is_finite()) {
        return Err(bad_message(format!(
            "--tau {}: the acceleration M^-1 (tau - C v - G) is not finite at this state (torques too large for the arm's inertia); give smaller torques",
            list_values(tau.as_slice())
        )));
    }
    let rows: Vec<Vec<f64>> = (0..n).map(|i| m.row(i).iter().copied().collect()).collect();
    let list = |x: &armctl::JointVector<P::Dof>| x.iter().copied().collect::<Vec<f64>>();
    if json {
        let doc = serde_json::json!({
            "robot": name,
            "joint_names": joint_names,
            "q": list(q),
            "v": list(v),
            "tau": list(tau),
            "mass_matrix": rows,
            "coriolis": list(&coriolis),
            "gravity": list(&gravity),
            "acceleration": list(&acceleration),
        });
        outln!("{doc}")?;
        return Ok(());
    }
    let fmt = |x: &[f64]| {
        x.iter()
            .map(|v| format!("{v:>12.6}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    outln!("{name} ({n} joints, root to tip)")?;
    outln!("{:<24} {:>12} {:>12} {:>12}", "joint", "q", "v", "tau")?;
    for (i, joint) in joint_names.iter().enumerate() {
        outln!("{joint:<24} {:>12.6} {:>12.6} {:>12.6}", q[i], v[i], tau[i])?;
    }
    outln!("\nmass matrix M(q):")?;
    for row in &rows {
        outln!("  {}", fmt(row))?;
    }
    outln!("coriolis C(q, v) v:  {}", fmt(&list(&coriolis)))?;
    outln!("gravity G(q):        {}", fmt(&list(&gravity)))?;
    outln!(
        "acceleration:        {}  (M^-1 (tau - C v - G), friction left out)",
        fmt(&list(&acceleration))
    )?;
    Ok(())
}

/// Values of a flag as a message writes them (each in exponent form when
/// very large or small, so that 1e300 is not 301 digits).
fn list_values(x: &[f64]) -> String {
    x.iter()
        .map(|v| {
            if *v == 0.0 || (1e-5..1e16).contains(&v.abs()) {
                format!("{v}")
            } else {
                format!("{v:e}")
            }
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// The longest argument taken (bytes): the system's PATH_MAX, above any
/// path armctl could open and any value it takes, so that a message never
/// echoes an argument longer than that (issue 15: a 50 KB `--out` was
/// printed whole in "File name too long").
const MAX_ARG_BYTES: usize = 4096;

/// Longest command-line argument (a path, mostly) a message quotes whole:
/// NAME_MAX. A path is the user's own locator, so it is shown whole up to
/// the length of one file name (as the library and the Python package show
/// it); longer ones are shortened.
const ARG_QUOTED_CHARS: usize = 255;

/// `message` with every command-line argument longer than
/// [`ARG_QUOTED_CHARS`] characters, and every directory above one
/// that is, echoed shortened ([`armctl::input::echo`]) wherever it appears:
/// the last guard, where every message reaches the user, that no message
/// quotes a path given (or a file inside it: `DIR/tuned.json` reads
/// `DIR…(N characters)/tuned.json`) at its full length of up to
/// [`MAX_ARG_BYTES`] bytes.
fn shorten_args(message: &str) -> String {
    let limit = ARG_QUOTED_CHARS;
    let mut long: Vec<String> = Vec::new();
    for arg in std::env::args_os().skip(1) {
        let arg = arg.to_string_lossy().into_owned();
        // `--out=DIR` quotes DIR.
        let value = match arg.split_once('=') {
            Some((flag, value)) if flag.starts_with("--") => value.to_string(),
            _ => arg.clone(),
        };
        for text in [arg, value] {
            for a in Path::new(&text).ancestors() {
                let a = a.to_string_lossy().into_owned();
                if a.chars().count() > limit && !long.contains(&a) {
                    long.push(a);
                }
            }
        }
    }
    // The longest first: a directory is part of the paths below it.
    long.sort_by_key(|a| std::cmp::Reverse(a.len()));
    let mut message = message.to_string();
    for a in long {
        if message.contains(&a) {
            message = message.replace(&a, &armctl::input::echo(&a));
        }
    }
    message
}

fn main() -> ExitCode {
    if let Some((i, arg)) = std::env::args_os()
        .enumerate()
        .skip(1)
        .find(|(_, a)| a.len() > MAX_ARG_BYTES)
    {
        note!(
            "error: argument {i} is {} bytes long, more than any path or value armctl takes (at most {MAX_ARG_BYTES} bytes, the system's PATH_MAX): {}",
            arg.len(),
            armctl::input::echo(&arg.to_string_lossy())
        );
        return ExitCode::from(2);
    }
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // clap's own messages (an invalid value, an unknown argument)
            // echo the argument: shortened like every other message.
            let text = shorten_args(&e.render().to_string());
            // (`--help` and `--version` on standard output, as clap does;
            // one that cannot be written is the I/O error of any command's
            // output, exit code 1; an error standard error cannot take is
            // dropped: there is nowhere else to tell it.)
            use std::io::Write as _;
            if e.use_stderr() {
                let _ = std::io::stderr().lock().write_all(text.as_bytes());
            } else {
                let mut stdout = std::io::stdout().lock();
                if let Err(w) = stdout
                    .write_all(text.as_bytes())
                    .and_then(|()| stdout.flush())
                {
                    note!("error: writing to standard output: {w}");
                    return ExitCode::from(1);
                }
            }
            return ExitCode::from(e.exit_code().clamp(0, 255) as u8);
        }
    };
    let result = match cli.command {
        Command::Run {
            file,
            out,
            no_plots,
        } => run(&file, &out, no_plots),
        Command::Reproduce { out } => global_threads().and_then(|()| reproduce(&out)),
        Command::Sweep {
            file,
            out,
            threads,
            shard,
            slurm: Some(tasks),
            submit,
            hold,
            resume,
            partition,
            time,
            mem,
            account,
        } => {
            // clap keeps --shard out (conflicts_with).
            debug_assert!(shard.is_none());
            let args = slurm::SlurmArgs {
                tasks,
                resume,
                submit,
                hold,
                opts: armctl_report::slurm::SbatchOptions {
                    cpus_per_task: threads,
                    partition,
                    time,
                    mem,
                    account,
                },
            };
            slurm::slurm(&file, &out, args)
        }
        Command::Sweep {
            file,
            out,
            threads,
            shard,
            ..
        } => sweep(&file, &out, threads, shard.as_deref()),
        Command::Merge { dirs, out } => merge(&dirs, &out),
        Command::Compare {
            file,
            out,
            controllers,
            tuned,
        } => global_threads().and_then(|()| compare(&file, &out, controllers, tuned.as_deref())),
        Command::Tune {
            file,
            controllers,
            budget,
            threads,
            out,
        } => tune::tune(&file, &out, controllers, budget, threads),
        Command::Check { file } => check(&file),
        Command::Dynamics {
            robot,
            tip_link,
            q,
            v,
            tau,
            json,
        } => dynamics(&robot, tip_link.as_deref(), [q, v, tau], json),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            note!("error: {}", shorten_args(&format!("{e:#}")));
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
