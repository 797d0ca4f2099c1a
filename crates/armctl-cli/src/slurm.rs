//! `armctl sweep FILE --slurm N`: writes the job scripts of a Slurm array
//! (see `armctl_report::slurm`), and with `--submit` submits them with
//! `sbatch`; `--resume DIR` resubmits the shards that are missing or
//! incomplete.

use super::{bad_input, bad_message};
use anyhow::Context;
use armctl::scenario::sweep::Sweep;
use armctl_report::slurm::{
    array_spec, parse_job_id, sh_path, validate_tasks, SbatchOptions, SlurmJob,
};
use std::io::ErrorKind;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The Slurm options of `armctl sweep`.
pub struct SlurmArgs {
    /// Array tasks (shards).
    pub tasks: usize,
    /// `--resume DIR`.
    pub resume: Option<PathBuf>,
    /// `--submit`.
    pub submit: bool,
    /// `--hold`: submit the array held.
    pub hold: bool,
    /// The sbatch options.
    pub opts: SbatchOptions,
}

/// Slurm's default `MaxArraySize` (task ids 0 to 1000).
const DEFAULT_MAX_ARRAY_SIZE: usize = 1001;

pub fn slurm(file: &Path, out: &Path, args: SlurmArgs) -> anyhow::Result<()> {
    let sweep = Sweep::from_path(file).map_err(bad_input)?;
    validate_tasks(args.tasks, sweep.total_runs()).map_err(bad_input)?;
    args.opts.validate().map_err(bad_input)?;
    if args.tasks > DEFAULT_MAX_ARRAY_SIZE {
        note!(
            "note: {} tasks: Slurm's default MaxArraySize is {DEFAULT_MAX_ARRAY_SIZE} \
             (see `scontrol show config | grep MaxArraySize` on your cluster)",
            args.tasks
        );
    }
    let sweep_file = file
        .canonicalize()
        .with_context(|| format!("finding {}", file.display()))?;
    match &args.resume {
        None => fresh(&sweep, &sweep_file, out, &args),
        Some(dir) => resume(&sweep, &sweep_file, dir, &args),
    }
}

fn fresh(sweep: &Sweep, sweep_file: &Path, out: &Path, args: &SlurmArgs) -> anyhow::Result<()> {
    let exe = std::env::current_exe().context("finding the armctl binary")?;
    let exe = exe.canonicalize().unwrap_or(exe);
    let out = std::path::absolute(out).with_context(|| format!("--out {}", out.display()))?;
    let existing = out.join("slurm").join("sweep.sbatch");
    if existing.exists() {
        return Err(bad_message(format!(
            "--out {}: it already holds the job scripts of a Slurm sweep ({}); to submit \
             what is not done there, use `--resume {}` (with --submit); or give another --out",
            out.display(),
            existing.display(),
            out.display()
        )));
    }
    let job = SlurmJob::new(&exe, sweep_file, sweep, args.tasks, &out);
    // The scripts are checked (paths a script can hold) before anything is
    // touched; then the directory is begun as a sweep's is (its lock taken,
    // an earlier output's files removed, the manifest incomplete) and stays
    // incomplete until the merge job completes it.
    job.array_script(&args.opts).map_err(bad_input)?;
    job.merge_script(&args.opts).map_err(bad_input)?;
    let mut inputs = vec![sweep_file];
    inputs.extend(armctl_report::sweep::sweep_inputs(sweep));
    let output = armctl_report::OutputDir::begin(
        &out,
        "sweep",
        &armctl_report::sweep::sweep_files(),
        &inputs,
    )
    .map_err(bad_input)?;
    job.write(&args.opts).map_err(bad_input)?;
    // Unfinished on purpose (the merge job finishes it); the lock is
    // released before any job is submitted.
    drop(output);
    let per_task = job.total.div_ceil(job.tasks);
    outln!(
        "wrote {}: an array of {} tasks, one shard each ({}{per_task} runs), {} CPU(s) per task",
        job.array_script_path().display(),
        job.tasks,
        if job.total.is_multiple_of(job.tasks) {
            ""
        } else {
            "up to "
        },
        args.opts.cpus_per_task.unwrap_or(1)
    )?;
    outln!(
        "wrote {}: the merge into {} after every task has succeeded",
        job.merge_script_path().display(),
        out.join("runs.csv").display()
    )?;
    if args.submit {
        let ks: Vec<usize> = (1..=job.tasks).collect();
        return submit(&job, &ks, &[], &[], args.hold);
    }
    // Quoted as in the scripts: a path may hold a space, `;` or `$(...)`.
    outln!(
        "submit both (after editing the scripts, if need be) with:\n  {} sweep {} --slurm {} --resume {} --submit",
        sh_path(&exe),
        sh_path(sweep_file),
        job.tasks,
        sh_path(&out)
    )?;
    Ok(())
}

fn resume(sweep: &Sweep, sweep_file: &Path, dir: &Path, args: &SlurmArgs) -> anyhow::Result<()> {
    let job = SlurmJob::read(dir).map_err(bad_input)?;
    let dir_abs = dir
        .canonicalize()
        .with_context(|| format!("--resume {}", dir.display()))?;
    let same = |a: &Path, b: &Path| a.canonicalize().is_ok_and(|a| a == b);
    if !same(&job.out, &dir_abs) {
        return Err(bad_message(format!(
            "--resume {}: its job scripts were written for {} (moved?) and name that directory; \
             write new ones with `--out`",
            dir.display(),
            job.out.display()
        )));
    }
    if !same(&job.sweep, sweep_file) {
        return Err(bad_message(format!(
            "--resume {}: its job scripts run the sweep {}, not {}",
            dir.display(),
            job.sweep.display(),
            sweep_file.display()
        )));
    }
    if job.tasks != args.tasks {
        return Err(bad_message(format!(
            "--slurm {}: {} was written for --slurm {} ({} shards)",
            args.tasks,
            dir.display(),
            job.tasks,
            job.tasks
        )));
    }
    let fingerprint = format!("{:016x}", sweep.fingerprint);
    if job.fingerprint != fingerprint {
        // The fingerprint covers the bytes of every file the runs read.
        let files = match &sweep.base.spec.plant.urdf {
            Some(urdf) => format!(
                "the sweep file, its base scenario {} and the base's URDF {urdf}",
                sweep.base_path.display()
            ),
            None => format!(
                "the sweep file and its base scenario {} (which names no URDF; a URDF's bytes \
                 count when the base names one)",
                sweep.base_path.display()
            ),
        };
        return Err(bad_message(format!(
            "{}: the sweep's content has changed since {} was written: its fingerprint, over \
             the bytes of {files}, is {fingerprint}, was {}; the shards there are of the old \
             content: write a new sweep directory with --out (another one, or this one once \
             it is removed)",
            sweep_file.display(),
            dir.display(),
            job.fingerprint
        )));
    }
    for script in [job.array_script_path(), job.merge_script_path()] {
        if !script.is_file() {
            return Err(bad_message(format!(
                "--resume {}: {} is missing; write the scripts again with --out in a new directory",
                dir.display(),
                script.display()
            )));
        }
    }
    if !job.armctl.is_file() {
        anyhow::bail!(
            "the binary the job scripts of {} run, {}, is gone; put it back (every shard must \
             come from the same binary) or start a new sweep directory",
            dir.display(),
            job.armctl.display()
        );
    }
    let todo = job.shards_to_run();
    let merged = job.merged();
    outln!(
        "{}: {} of {} shards complete{}",
        dir.display(),
        job.tasks - todo.len(),
        job.tasks,
        if merged { ", merged" } else { "" }
    )?;
    for (k, state) in &todo {
        outln!("  shard {k}/{}: {state}", job.tasks)?;
    }
    if todo.is_empty() && merged {
        outln!(
            "nothing to resubmit: the results are in {}",
            job.out.join("runs.csv").display()
        )?;
        return Ok(());
    }
    let ks: Vec<usize> = todo.iter().map(|(k, _)| *k).collect();
    let array_args = args.opts.array_args();
    let merge_args = args.opts.merge_args();
    if !args.submit {
        let show = |extra: &[String]| extra.iter().map(|a| format!("{a} ")).collect::<String>();
        outln!("to submit (add --submit to do it):")?;
        if !ks.is_empty() {
            outln!(
                "  sbatch --parsable --array={} {}{}",
                array_spec(&ks),
                show(&array_args),
                sh_path(&job.array_script_path())
            )?;
        }
        outln!(
            "  sbatch --parsable {}{}{}",
            if ks.is_empty() {
                ""
            } else {
                "--dependency=afterok:<array job id> "
            },
            show(&merge_args),
            sh_path(&job.merge_script_path())
        )?;
        return Ok(());
    }
    check_queue(&job)?;
    submit(&job, &ks, &array_args, &merge_args, args.hold)
}

/// The jobs recorded in `DIR/slurm/submitted`: (kind, id).
fn submitted(job: &SlurmJob) -> Vec<(String, String)> {
    std::fs::read_to_string(job.slurm_dir().join("submitted"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| {
            let mut w = l.split_whitespace();
            Some((w.next()?.to_string(), w.next()?.to_string()))
        })
        .collect()
}

fn record(job: &SlurmJob, line: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let path = job.slurm_dir().join("submitted");
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .and_then(|mut f| writeln!(f, "{line}"))
        .with_context(|| format!("recording the job ids in {}", path.display()))
}

/// `squeue -h ARGS`: its output, or None where squeue cannot tell (not
/// installed, or the job is unknown to it).
fn squeue(args: &[&str]) -> Option<String> {
    match Command::new("squeue").arg("-h").args(args).output() {
        Ok(o) if o.status.success() => Some(String::from_utf8_lossy(&o.stdout).into_owned()),
        Ok(_) => None,
        Err(e) => {
            if e.kind() == ErrorKind::NotFound {
                note!("note: squeue not found: not checking whether earlier jobs still run");
            }
            None
        }
    }
}

/// Refuses to resubmit while an earlier array of this directory still has
/// tasks queued or running (they would write the same shards), or while
/// its merge job can still run; cancels earlier merge jobs whose dependency
/// can no longer be satisfied (a task failed or was cancelled).
fn check_queue(job: &SlurmJob) -> anyhow::Result<()> {
    let jobs = submitted(job);
    for (kind, id) in jobs.iter().filter(|(k, _)| k == "array") {
        let tasks = squeue(&["-r", "-j", id, "-o", "%i %T"]).unwrap_or_default();
        let live: Vec<&str> = tasks.lines().filter(|l| !l.trim().is_empty()).collect();
        if !live.is_empty() {
            anyhow::bail!(
                "{kind} job {id} of {} still has tasks queued or running ({}); wait for them \
                 to end, or cancel them with `scancel {id}`, then resume",
                job.out.display(),
                live.join(", ")
            );
        }
    }
    for (_, id) in jobs.iter().filter(|(k, _)| k == "merge") {
        let Some(state) = squeue(&["-j", id, "-o", "%T %r"]) else {
            continue;
        };
        let state = state.trim();
        if state.is_empty() {
            continue;
        }
        if state.contains("DependencyNeverSatisfied") {
            let cancelled = Command::new("scancel")
                .arg(id)
                .status()
                .is_ok_and(|s| s.success());
            if cancelled {
                outln!(
                    "cancelled merge job {id}: it waited on a task that failed or was cancelled \
                     (DependencyNeverSatisfied)"
                )?;
            } else {
                note!("note: could not cancel merge job {id} ({state}); cancel it with `scancel {id}`");
            }
        } else {
            anyhow::bail!(
                "merge job {id} of {} is still in the queue ({state}); wait for it to end, or \
                 cancel it with `scancel {id}`, then resume",
                job.out.display()
            );
        }
    }
    Ok(())
}

/// Runs `sbatch --parsable ARGS` and returns the job id.
fn sbatch(args: &[String]) -> anyhow::Result<String> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .output()
        .map_err(|e| {
            if e.kind() == ErrorKind::NotFound {
                anyhow::anyhow!(
                    "sbatch not found: submit from a machine with Slurm's commands (a login node)"
                )
            } else {
                anyhow::anyhow!("running sbatch: {e}")
            }
        })?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        anyhow::bail!(
            "sbatch {} failed ({}): {}",
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    parse_job_id(&stdout).ok_or_else(|| {
        anyhow::anyhow!(
            "sbatch {} printed `{}`, not a job id",
            args.join(" "),
            stdout.trim()
        )
    })
}

/// Submits the array for shards `ks` (all of them: the script as written;
/// some: `--array` on the command line), then the merge job after it (or
/// alone when `ks` is empty), records both ids and prints them.
fn submit(
    job: &SlurmJob,
    ks: &[usize],
    array_args: &[String],
    merge_args: &[String],
    hold: bool,
) -> anyhow::Result<()> {
    let array_script = job.array_script_path().display().to_string();
    let merge_script = job.merge_script_path().display().to_string();
    let merge_word = sh_path(&job.merge_script_path());
    let mut dependency = Vec::new();
    let mut array_id = None;
    if !ks.is_empty() {
        let spec = array_spec(ks);
        let mut a = Vec::new();
        if hold {
            a.push("--hold".to_string());
        }
        if ks.len() != job.tasks {
            a.push(format!("--array={spec}"));
        }
        a.extend_from_slice(array_args);
        a.push(array_script);
        let id = sbatch(&a)?;
        record(job, &format!("array {id} {spec}"))?;
        let shards = if ks.len() == job.tasks {
            format!("shards 1-{} of {}", job.tasks, job.tasks)
        } else {
            format!(
                "shard{} {} of {}",
                if ks.len() == 1 { "" } else { "s" },
                ks.iter()
                    .map(|k| k.to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
                job.tasks
            )
        };
        outln!("array job {id}: tasks {spec} ({shards})")?;
        dependency.push(format!("--dependency=afterok:{id}"));
        array_id = Some(id);
    }
    let mut m = dependency.clone();
    m.extend_from_slice(merge_args);
    m.push(merge_script.clone());
    let merge_id = match sbatch(&m) {
        Ok(id) => id,
        Err(e) => {
            let by_hand = match &array_id {
                Some(a) => format!("sbatch --dependency=afterok:{a} {merge_word}"),
                None => format!("sbatch {merge_word}"),
            };
            return Err(e.context(format!(
                "submitting the merge job{}; submit it by hand: {by_hand}",
                array_id
                    .as_ref()
                    .map(|a| format!(" (array job {a} is submitted)"))
                    .unwrap_or_default()
            )));
        }
    };
    match &array_id {
        Some(a) => {
            record(job, &format!("merge {merge_id} afterok:{a}"))?;
            outln!(
                "merge job {merge_id}: after every task of {a} has succeeded, writes {}",
                job.out.join("runs.csv").display()
            )?;
        }
        None => {
            record(job, &format!("merge {merge_id}"))?;
            outln!(
                "merge job {merge_id}: writes {}",
                job.out.join("runs.csv").display()
            )?;
        }
    }
    if hold {
        if let Some(a) = &array_id {
            outln!("the array is held: release it with `scontrol release {a}`")?;
        }
    }
    outln!(
        "logs in {}; follow with `squeue --me`",
        job.slurm_dir().join("logs").display()
    )?;
    Ok(())
}
