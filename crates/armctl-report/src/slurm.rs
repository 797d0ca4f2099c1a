//! A sweep as a Slurm job array: the job scripts (one array task per shard,
//! then a merge job), the record of what they run (`job.json`), and which
//! shards a resubmission needs.
//!
//! Layout of a Slurm sweep's directory `DIR`:
//!
//! - `DIR/slurm/sweep.sbatch`: the array job, task `i` running shard `i + 1`
//!   of `N` into `DIR/shards/<i + 1>/`;
//! - `DIR/slurm/merge.sbatch`: the merge job (submitted with
//!   `--dependency=afterok:<array job id>`), writing `DIR/runs.csv`,
//!   `DIR/sweep.json` and `DIR/report.md`, exactly what a one-machine sweep
//!   writes;
//! - `DIR/slurm/job.json`: the binary, sweep file, fingerprint and number of
//!   tasks the scripts were written for ([`SlurmJob`]);
//! - `DIR/slurm/submitted`: one line per submitted job (`array ID TASKS` or
//!   `merge ID afterok:ID`), appended by the command line;
//! - `DIR/slurm/logs/`: the jobs' output (Slurm does not create it).
//!
//! Nothing here talks to Slurm: the scripts are text, and the command line
//! runs `sbatch`.

use crate::sweep::SweepInfo;
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Most array tasks a Slurm sweep accepts (Slurm's own default
/// `MaxArraySize` is 1001; the merge job names every shard directory on its
/// command line).
pub const MAX_TASKS: usize = 10_000;

/// What the job scripts run: written to `DIR/slurm/job.json` and checked on
/// `--resume`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SlurmJob {
    /// The armctl version that wrote the scripts.
    pub version: String,
    /// Absolute path of the armctl binary every task runs.
    pub armctl: PathBuf,
    /// Absolute path of the sweep file.
    pub sweep: PathBuf,
    /// The sweep's content fingerprint (hex, as in `sweep.json`).
    pub fingerprint: String,
    /// Runs in the whole sweep.
    pub total: usize,
    /// Array tasks, one shard each.
    pub tasks: usize,
    /// Absolute path of the sweep's directory.
    pub out: PathBuf,
    /// Slurm job name (the array; the merge job adds `-merge`).
    pub job_name: String,
}

/// The `sbatch` options a user sets for a Slurm sweep (`--threads` gives
/// `--cpus-per-task`). Each is checked by [`SbatchOptions::validate`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SbatchOptions {
    /// CPUs per array task, passed on as `armctl sweep --threads`.
    pub cpus_per_task: Option<usize>,
    /// `--partition` (a name or a comma-separated list).
    pub partition: Option<String>,
    /// `--time`, in one of Slurm's forms (`MM`, `MM:SS`, `HH:MM:SS`, `D-HH`,
    /// `D-HH:MM`, `D-HH:MM:SS`, `UNLIMITED`).
    pub time: Option<String>,
    /// `--mem` per node: a number with an optional unit K, M (default), G or
    /// T.
    pub mem: Option<String>,
    /// `--account`.
    pub account: Option<String>,
}

fn is_digits(s: &str) -> bool {
    !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit())
}

/// Whether `s` is a time limit in one of the forms `sbatch --time` accepts.
pub fn valid_time(s: &str) -> bool {
    if matches!(s, "INFINITE" | "UNLIMITED" | "infinite" | "unlimited") {
        return true;
    }
    let (days, rest) = match s.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, s),
    };
    if days.is_some_and(|d| !is_digits(d)) {
        return false;
    }
    let parts: Vec<&str> = rest.split(':').collect();
    parts.len() <= 3 && parts.iter().all(|p| is_digits(p))
}

/// Whether `s` is a memory size `sbatch --mem` accepts (digits, then
/// optionally one of K, M, G, T).
pub fn valid_mem(s: &str) -> bool {
    let digits = s.trim_end_matches(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't']);
    is_digits(digits) && s.len() - digits.len() <= 1
}

/// Whether `s` is a partition or account name this command writes into a
/// job script: letters, digits and `_ . - ,` (a comma separates a list).
pub fn valid_name(s: &str) -> bool {
    !s.is_empty()
        && !s.starts_with('-')
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'.' | b'-' | b','))
}

impl SbatchOptions {
    /// Checks every option: an error names the option, the value and what
    /// is allowed.
    pub fn validate(&self) -> Result<()> {
        if let Some(t) = self.cpus_per_task {
            let max = crate::sweep::MAX_THREADS;
            if !(1..=max).contains(&t) {
                return Err(Error::invalid(
                    "--threads",
                    t,
                    format!("CPUs per array task, 1 to {max}"),
                ));
            }
        }
        for (flag, value, what) in [
            ("--partition", &self.partition, "a partition name"),
            ("--account", &self.account, "an account name"),
        ] {
            if let Some(v) = value {
                if !valid_name(v) {
                    return Err(Error::invalid(
                        flag,
                        format!("`{v}`"),
                        format!("{what}: letters, digits and _ . - , only"),
                    ));
                }
            }
        }
        if let Some(t) = &self.time {
            if !valid_time(t) {
                return Err(Error::invalid(
                    "--time",
                    format!("`{t}`"),
                    "a Slurm time limit: MINUTES, MM:SS, HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS or UNLIMITED",
                ));
            }
        }
        if let Some(m) = &self.mem {
            if !valid_mem(m) {
                return Err(Error::invalid(
                    "--mem",
                    format!("`{m}`"),
                    "memory per node: a whole number with an optional unit K, M (default), G or T, e.g. 4G",
                ));
            }
        }
        Ok(())
    }

    /// The options as `sbatch` command-line arguments for the array job, in
    /// the order of the script's lines (given ones only): on `--resume` they
    /// override the script's `#SBATCH` lines.
    pub fn array_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(c) = self.cpus_per_task {
            a.push(format!("--cpus-per-task={c}"));
        }
        a.extend(self.shared_args());
        a
    }

    /// The options the merge job shares with the array (all but the CPUs).
    pub fn merge_args(&self) -> Vec<String> {
        self.shared_args()
    }

    fn shared_args(&self) -> Vec<String> {
        [
            ("partition", &self.partition),
            ("time", &self.time),
            ("mem", &self.mem),
            ("account", &self.account),
        ]
        .into_iter()
        .filter_map(|(k, v)| v.as_ref().map(|v| format!("--{k}={v}")))
        .collect()
    }
}

/// Checks the number of array tasks against the sweep's runs.
pub fn validate_tasks(tasks: usize, total: usize) -> Result<()> {
    if tasks == 0 || tasks > total.min(MAX_TASKS) {
        return Err(Error::invalid(
            "--slurm",
            tasks,
            format!(
                "the number of array tasks (shards), 1 to {} (this sweep has {total} runs; at most {MAX_TASKS} tasks)",
                total.min(MAX_TASKS)
            ),
        ));
    }
    Ok(())
}

/// A job name from the sweep file's name: `armctl-<stem>`, letters, digits,
/// `_ . -` only.
pub fn job_name(sweep: &Path) -> String {
    let stem = sweep
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let clean: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("armctl-{clean}")
}

/// A path as a job script can hold it: UTF-8, without a newline, a double
/// quote or a backslash (which `#SBATCH` lines cannot hold safely).
fn script_path(what: &str, p: &Path) -> Result<String> {
    let s = p.to_str().ok_or_else(|| Error::Input {
        file: p.display().to_string(),
        message: format!("the {what}'s path is not UTF-8; a job script cannot name it"),
    })?;
    if let Some(c) = s.chars().find(|c| matches!(c, '\n' | '\r' | '"' | '\\')) {
        return Err(Error::Input {
            file: s.to_string(),
            message: format!(
                "the {what}'s path holds {c:?}, which a job script cannot name safely; use another path"
            ),
        });
    }
    Ok(s.to_string())
}

/// A path as one word for bash (single-quoted where needed; a path that is
/// not UTF-8 as its lossy text), for the commands printed to the user.
pub fn sh_path(p: &Path) -> String {
    sh_quote(&p.to_string_lossy())
}

/// A word for bash, single-quoted where needed.
pub fn sh_quote(s: &str) -> String {
    if !s.is_empty()
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"/_.-+,:=@%".contains(&b))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// A log file for an `#SBATCH --output=` line: `dir`'s `%` doubled (in
/// Slurm's file name patterns `%%` is a `%`), then `pattern`, double-quoted
/// where it holds a space.
fn sbatch_path(dir: &str, pattern: &str) -> String {
    let s = format!("{}/{pattern}", dir.replace('%', "%%"));
    if s.contains(' ') || s.contains('\t') {
        format!("\"{s}\"")
    } else {
        s
    }
}

impl SlurmJob {
    /// The job's record for a sweep: the binary, the sweep file and the
    /// directory, all absolute.
    pub fn new(
        armctl: &Path,
        sweep_file: &Path,
        sweep: &armctl::scenario::sweep::Sweep,
        tasks: usize,
        out: &Path,
    ) -> Self {
        SlurmJob {
            version: env!("CARGO_PKG_VERSION").to_string(),
            armctl: armctl.to_path_buf(),
            sweep: sweep_file.to_path_buf(),
            fingerprint: format!("{:016x}", sweep.fingerprint),
            total: sweep.total_runs(),
            tasks,
            out: out.to_path_buf(),
            job_name: job_name(sweep_file),
        }
    }

    /// `DIR/slurm`.
    pub fn slurm_dir(&self) -> PathBuf {
        self.out.join("slurm")
    }

    /// The array job script, `DIR/slurm/sweep.sbatch`.
    pub fn array_script_path(&self) -> PathBuf {
        self.slurm_dir().join("sweep.sbatch")
    }

    /// The merge job script, `DIR/slurm/merge.sbatch`.
    pub fn merge_script_path(&self) -> PathBuf {
        self.slurm_dir().join("merge.sbatch")
    }

    /// Shard `k`'s directory (1-based): `DIR/shards/<k>`.
    pub fn shard_dir(&self, k: usize) -> PathBuf {
        self.out.join("shards").join(k.to_string())
    }

    /// The runs of shard `k` of this job.
    pub fn shard_runs(&self, k: usize) -> usize {
        (0..self.total).filter(|i| i % self.tasks == k - 1).count()
    }

    /// The commands that submit the scripts by hand, as comment lines.
    fn by_hand(&self, out: &mut String) -> Result<()> {
        let array = sh_quote(&script_path("array script", &self.array_script_path())?);
        let merge = sh_quote(&script_path("merge script", &self.merge_script_path())?);
        let _ = writeln!(out, "#   jid=$(sbatch --parsable {array})");
        let _ = writeln!(out, "#   sbatch --dependency=afterok:${{jid%%;*}} {merge}");
        Ok(())
    }

    fn directives(&self, out: &mut String, opts: &SbatchOptions, array: bool) {
        let name = if array {
            self.job_name.clone()
        } else {
            format!("{}-merge", self.job_name)
        };
        let _ = writeln!(out, "#SBATCH --job-name={name}");
        if array {
            let _ = writeln!(out, "#SBATCH --array=0-{}", self.tasks - 1);
        }
        let _ = writeln!(out, "#SBATCH --ntasks=1");
        let cpus = if array {
            opts.cpus_per_task.unwrap_or(1)
        } else {
            1
        };
        let _ = writeln!(out, "#SBATCH --cpus-per-task={cpus}");
        let log = self.slurm_dir().join("logs");
        let pattern = if array { "%x-%A_%a.out" } else { "%x-%j.out" };
        let log = sbatch_path(&log.to_string_lossy(), pattern);
        let _ = writeln!(out, "#SBATCH --output={log}");
        for (key, value, example) in [
            ("partition", &opts.partition, "NAME"),
            ("time", &opts.time, "D-HH:MM:SS"),
            ("mem", &opts.mem, "4G"),
            ("account", &opts.account, "NAME"),
        ] {
            match value {
                Some(v) => {
                    let _ = writeln!(out, "#SBATCH --{key}={v}");
                }
                None => {
                    let _ = writeln!(out, "# #SBATCH --{key}={example}");
                }
            }
        }
    }

    /// The array job script: task `i` (`SLURM_ARRAY_TASK_ID`, 0-based) runs
    /// `armctl sweep SWEEP --shard i+1/N --out DIR/shards/<i+1>` with
    /// `--threads $SLURM_CPUS_PER_TASK`.
    pub fn array_script(&self, opts: &SbatchOptions) -> Result<String> {
        let armctl = script_path("armctl binary", &self.armctl)?;
        let sweep = script_path("sweep file", &self.sweep)?;
        let out_dir = script_path("output directory", &self.out)?;
        let n = self.tasks;
        let mut s = String::from("#!/bin/bash\n");
        let _ = writeln!(
            s,
            "# Slurm job array for the sweep {sweep}:\n\
             # its {} runs in {n} shards, one array task per shard. Task i runs shard\n\
             # i+1 of {n} (the runs whose index mod {n} is i) into {out_dir}/shards/<i+1>/.\n\
             # Written by armctl {} (`armctl sweep --slurm {n}`): it runs the exact binary\n\
             # and sweep file below; keep both in place until the jobs end.\n\
             #\n\
             # Edit the #SBATCH lines to fit your cluster (a line starting `# #SBATCH`\n\
             # is inactive: remove the leading `# ` to use it). --cpus-per-task is\n\
             # each task's number of worker threads.\n\
             #\n\
             # Submit it with its merge job (which runs when every task has succeeded\n\
             # and writes {out_dir}/runs.csv):\n\
             #   {} sweep {} --slurm {n} --resume {} --submit\n\
             # or by hand:",
            self.total,
            self.version,
            sh_quote(&armctl),
            sh_quote(&sweep),
            sh_quote(&out_dir),
        );
        self.by_hand(&mut s)?;
        let _ = writeln!(
            s,
            "# A task that fails or is cancelled leaves the merge job waiting (Slurm\n\
             # shows DependencyNeverSatisfied); the same `--resume` command then\n\
             # resubmits only the shards that are missing or incomplete."
        );
        self.directives(&mut s, opts, true);
        let _ = writeln!(
            s,
            "set -euo pipefail\n\
             \n\
             ARMCTL={}\n\
             SWEEP={}\n\
             OUT={}\n\
             N={n}\n\
             \n\
             : \"${{SLURM_ARRAY_TASK_ID:?is not set: submit this script with sbatch, as an array job}}\"\n\
             K=$((SLURM_ARRAY_TASK_ID + 1))\n\
             THREADS=${{SLURM_CPUS_PER_TASK:-1}}\n\
             echo \"armctl shard $K/$N of $SWEEP on $(hostname) with $THREADS threads\"\n\
             exec \"$ARMCTL\" sweep \"$SWEEP\" --shard \"$K/$N\" --out \"$OUT/shards/$K\" --threads \"$THREADS\"",
            sh_quote(&armctl),
            sh_quote(&sweep),
            sh_quote(&out_dir),
        );
        Ok(s)
    }

    /// The merge job script: `armctl merge DIR/shards/1 .. DIR/shards/N
    /// --out DIR`.
    pub fn merge_script(&self, opts: &SbatchOptions) -> Result<String> {
        let armctl = script_path("armctl binary", &self.armctl)?;
        let sweep = script_path("sweep file", &self.sweep)?;
        let out_dir = script_path("output directory", &self.out)?;
        let n = self.tasks;
        let mut s = String::from("#!/bin/bash\n");
        let _ = writeln!(
            s,
            "# Merge job of the Slurm sweep in {out_dir}: joins its {n} shards into\n\
             # {out_dir}/runs.csv (byte for byte what a one-machine sweep writes),\n\
             # sweep.json and report.md. Submitted after the array job of sweep.sbatch\n\
             # with --dependency=afterok:<array job id>. If a shard is missing or\n\
             # incomplete, `armctl merge` refuses and names it; then\n\
             #   {} sweep {} --slurm {n} --resume {} --submit\n\
             # resubmits what is missing, and a new merge job.",
            sh_quote(&armctl),
            sh_quote(&sweep),
            sh_quote(&out_dir),
        );
        self.directives(&mut s, opts, false);
        let _ = writeln!(
            s,
            "set -euo pipefail\n\
             \n\
             ARMCTL={}\n\
             OUT={}\n\
             N={n}\n\
             \n\
             shards=()\n\
             for ((k = 1; k <= N; k++)); do shards+=(\"$OUT/shards/$k\"); done\n\
             exec \"$ARMCTL\" merge \"${{shards[@]}}\" --out \"$OUT\"",
            sh_quote(&armctl),
            sh_quote(&out_dir),
        );
        Ok(s)
    }

    /// Writes `DIR/slurm/{sweep.sbatch, merge.sbatch, job.json}` and creates
    /// `DIR/slurm/logs` and `DIR/shards`. The scripts are checked (paths a
    /// script can hold) before anything is written.
    pub fn write(&self, opts: &SbatchOptions) -> Result<()> {
        let array = self.array_script(opts)?;
        let merge = self.merge_script(opts)?;
        for d in [self.slurm_dir().join("logs"), self.out.join("shards")] {
            std::fs::create_dir_all(&d).map_err(|e| Error::Io {
                path: d.display().to_string(),
                source: e,
            })?;
        }
        write_atomic(&self.array_script_path(), array.as_bytes())?;
        write_atomic(&self.merge_script_path(), merge.as_bytes())?;
        let json = serde_json::to_string_pretty(self).expect("serialises");
        write_atomic(&self.slurm_dir().join("job.json"), json.as_bytes())
    }

    /// Reads `DIR/slurm/job.json`.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join("slurm").join("job.json");
        let text = std::fs::read_to_string(&path).map_err(|e| Error::Input {
            file: path.display().to_string(),
            message: format!(
                "cannot read it ({e}): {} holds no Slurm sweep written by `armctl sweep FILE --slurm N --out DIR`",
                dir.display()
            ),
        })?;
        serde_json::from_str(&text).map_err(|e| Error::Input {
            file: path.display().to_string(),
            message: format!("not a Slurm sweep record: {e}"),
        })
    }

    /// The state of shard `k` (1-based) in `DIR/shards/<k>`.
    pub fn shard_state(&self, k: usize) -> ShardState {
        let dir = self.shard_dir(k);
        let text = match std::fs::read_to_string(dir.join("sweep.json")) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return ShardState::Missing,
            Err(e) => return ShardState::Incomplete(format!("sweep.json unreadable: {e}")),
        };
        let info: SweepInfo = match serde_json::from_str(&text) {
            Ok(i) => i,
            Err(e) => return ShardState::Incomplete(format!("sweep.json unreadable: {e}")),
        };
        if info.fingerprint != self.fingerprint
            || info.total != self.total
            || info.shard != Some((k, self.tasks))
        {
            let shard = match info.shard {
                Some((k, n)) => format!("shard {k}/{n}"),
                None => "the whole sweep".to_string(),
            };
            return ShardState::Incomplete(format!(
                "holds another sweep or shard (sweep.json: fingerprint {}, {shard}, {} runs; this sweep: fingerprint {}, shard {k}/{}, {} runs)",
                info.fingerprint, info.total, self.fingerprint, self.tasks, self.total
            ));
        }
        if !info.complete {
            return ShardState::Incomplete(
                "sweep.json says complete: false (failed, cancelled or out of time)".into(),
            );
        }
        // Whole as `merge` will check it: the manifest complete, every file
        // it lists of the listed size.
        if let Err(why) = crate::output::check_whole(&dir, &["sweep"], &["runs.csv", "sweep.json"])
        {
            return ShardState::Incomplete(why);
        }
        let rows = std::fs::read_to_string(dir.join("runs.csv"))
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0);
        let expected = self.shard_runs(k);
        if rows != expected {
            return ShardState::Incomplete(format!(
                "runs.csv has {rows} rows, the shard has {expected} runs"
            ));
        }
        ShardState::Complete
    }

    /// The shards (1-based) that are missing or incomplete, with why.
    pub fn shards_to_run(&self) -> Vec<(usize, ShardState)> {
        (1..=self.tasks)
            .map(|k| (k, self.shard_state(k)))
            .filter(|(_, s)| *s != ShardState::Complete)
            .collect()
    }

    /// Whether `DIR` holds the merged sweep (`DIR/sweep.json` complete, of
    /// this sweep, not a shard, in a whole output of `armctl merge`).
    pub fn merged(&self) -> bool {
        crate::output::check_whole(&self.out, &["merge"], &["runs.csv", "sweep.json"]).is_ok()
            && std::fs::read_to_string(self.out.join("sweep.json"))
                .ok()
                .and_then(|t| serde_json::from_str::<SweepInfo>(&t).ok())
                .is_some_and(|i| {
                    i.complete && i.shard.is_none() && i.fingerprint == self.fingerprint
                })
    }
}

/// Whether `dir` holds a prepared Slurm sweep (`armctl sweep FILE --slurm N
/// --out DIR`): its `slurm/job.json` or `slurm/sweep.sbatch` is there.
pub fn is_prepared(dir: &Path) -> bool {
    ["job.json", "sweep.sbatch"]
        .iter()
        .any(|f| std::fs::symlink_metadata(dir.join("slurm").join(f)).is_ok())
}

/// Refuses (a bad-input error, touching nothing) `armctl COMMAND`'s output
/// into a prepared Slurm sweep's directory `dir`: its array's tasks write
/// its `shards/`, its merge job its results, and another output there
/// would stand beside them (or be replaced by the merge job). The message
/// says what the directory is and how to finish or reuse it.
pub fn refuse_prepared(dir: &Path, command: &str) -> Result<()> {
    if !is_prepared(dir) {
        return Ok(());
    }
    let d = sh_path(dir);
    let finish = match SlurmJob::read(dir) {
        Ok(job) => format!(
            "; `armctl sweep {} --slurm {} --resume {d} --submit` submits what is not done \
             there, and its merge job (`armctl merge {}/shards/1 .. {}/shards/{} --out {d}`) \
             writes its results",
            sh_path(&job.sweep),
            job.tasks,
            dir.display(),
            dir.display(),
            job.tasks
        ),
        Err(_) => {
            " (its slurm/job.json is missing or unreadable: an unfinished preparation)".to_string()
        }
    };
    Err(Error::Input {
        file: dir.display().to_string(),
        message: format!(
            "a Slurm sweep's directory (prepared by `armctl sweep FILE --slurm N --out DIR`; \
             it holds slurm/ and shards/){finish}. `armctl {command}` does not write into it: \
             give another output directory, or remove this one (`rm -r {d}`, once its jobs \
             have ended) to reuse the path"
        ),
    })
}

/// Whether a shard's results are there.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ShardState {
    /// Finished: `sweep.json` complete, of this sweep and shard, every row
    /// in `runs.csv`, and the directory whole (its manifest complete, every
    /// file of the listed size).
    Complete,
    /// No `sweep.json`: the task never ran (or was cancelled or failed
    /// before it started).
    Missing,
    /// Started but not finished, or damaged: why.
    Incomplete(String),
}

impl std::fmt::Display for ShardState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ShardState::Complete => f.write_str("complete"),
            ShardState::Missing => f.write_str("missing (no sweep.json)"),
            ShardState::Incomplete(why) => write!(f, "incomplete: {why}"),
        }
    }
}

/// Array task ids (0-based) for shards `ks` (1-based) in `sbatch --array`
/// form: runs of consecutive ids as ranges, e.g. shards 1, 2, 3, 6 give
/// `0-2,5`.
pub fn array_spec(ks: &[usize]) -> String {
    let mut ids: Vec<usize> = ks.iter().map(|k| k - 1).collect();
    ids.sort_unstable();
    ids.dedup();
    let mut parts = Vec::new();
    let mut i = 0;
    while i < ids.len() {
        let start = ids[i];
        let mut end = start;
        while i + 1 < ids.len() && ids[i + 1] == end + 1 {
            i += 1;
            end = ids[i];
        }
        parts.push(if start == end {
            start.to_string()
        } else {
            format!("{start}-{end}")
        });
        i += 1;
    }
    parts.join(",")
}

/// The job id in what `sbatch --parsable` prints (`ID` or `ID;CLUSTER`).
pub fn parse_job_id(stdout: &str) -> Option<String> {
    let id = stdout.trim().split(';').next()?.trim();
    is_digits(id).then(|| id.to_string())
}

/// Writes a job script or record whole: into a temporary file beside it,
/// renamed into place (removed if the write fails), so that sbatch never
/// reads half a script.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |e: std::io::Error| Error::Io {
        path: path.display().to_string(),
        source: e,
    };
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    if let Err(e) = std::fs::write(&tmp, bytes) {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    std::fs::rename(&tmp, path).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_limits_in_slurms_forms() {
        for ok in [
            "30",
            "30:00",
            "1:00:00",
            "2-0",
            "2-12",
            "2-12:30",
            "2-12:30:00",
            "UNLIMITED",
            "0",
        ] {
            assert!(valid_time(ok), "{ok}");
        }
        for bad in [
            "", "1h", "1:2:3:4", "-1", "1-", "a-1", "1:", ":30", "1 :00", "1-2-3", "25h",
        ] {
            assert!(!valid_time(bad), "{bad}");
        }
    }

    #[test]
    fn memory_sizes_and_names() {
        for ok in ["4000", "4G", "512m", "1T", "0"] {
            assert!(valid_mem(ok), "{ok}");
        }
        for bad in ["", "G", "4GB", "4.5G", "-1", "4 G", "4GG"] {
            assert!(!valid_mem(bad), "{bad}");
        }
        for ok in ["debug", "gpu,cpu", "proj_12.a-b"] {
            assert!(valid_name(ok), "{ok}");
        }
        for bad in ["", "a b", "x;rm", "-p", "a\nb", "$(x)", "é"] {
            assert!(!valid_name(bad), "{bad}");
        }
    }

    #[test]
    fn each_bad_option_is_named_with_its_value() {
        let cases = [
            (
                SbatchOptions {
                    time: Some("1h".into()),
                    ..Default::default()
                },
                "`--time` = `1h`",
            ),
            (
                SbatchOptions {
                    mem: Some("4GB".into()),
                    ..Default::default()
                },
                "`--mem` = `4GB`",
            ),
            (
                SbatchOptions {
                    partition: Some("a b".into()),
                    ..Default::default()
                },
                "`--partition` = `a b`",
            ),
            (
                SbatchOptions {
                    account: Some("x;y".into()),
                    ..Default::default()
                },
                "`--account` = `x;y`",
            ),
            (
                SbatchOptions {
                    cpus_per_task: Some(0),
                    ..Default::default()
                },
                "`--threads` = 0",
            ),
        ];
        for (opts, needle) in cases {
            let e = opts.validate().unwrap_err();
            assert!(e.is_bad_input(), "{e}");
            assert!(e.to_string().contains(needle), "{e}");
        }
        assert!(SbatchOptions::default().validate().is_ok());
        let e = validate_tasks(0, 10).unwrap_err().to_string();
        assert!(e.contains("`--slurm` = 0"), "{e}");
        let e = validate_tasks(11, 10).unwrap_err().to_string();
        assert!(e.contains("`--slurm` = 11") && e.contains("10 runs"), "{e}");
        assert!(validate_tasks(10, 10).is_ok());
        assert!(validate_tasks(MAX_TASKS + 1, 1_000_000).is_err());
    }

    #[test]
    fn array_specs_compress_runs_of_tasks() {
        assert_eq!(array_spec(&[1, 2, 3, 4]), "0-3");
        assert_eq!(array_spec(&[3]), "2");
        assert_eq!(array_spec(&[6, 1, 2, 3, 9, 10]), "0-2,5,8-9");
        assert_eq!(array_spec(&[]), "");
    }

    #[test]
    fn job_ids_from_parsable_output() {
        assert_eq!(parse_job_id("123\n").as_deref(), Some("123"));
        assert_eq!(parse_job_id("123;cluster\n").as_deref(), Some("123"));
        assert_eq!(parse_job_id("Submitted batch job 123"), None);
        assert_eq!(parse_job_id(""), None);
    }

    fn job(out: &str) -> SlurmJob {
        SlurmJob {
            version: "0.1.0".into(),
            armctl: "/opt/armctl/bin/armctl".into(),
            sweep: "/home/u/sweeps/friction mc.toml".into(),
            fingerprint: "00000000000000ff".into(),
            total: 10,
            tasks: 4,
            out: out.into(),
            job_name: job_name(Path::new("/home/u/sweeps/friction mc.toml")),
        }
    }

    #[test]
    fn the_array_script_runs_one_shard_per_task_with_the_given_options() {
        let j = job("/scratch/u/mc 100%");
        let opts = SbatchOptions {
            cpus_per_task: Some(4),
            partition: Some("short".into()),
            time: Some("0-01:00:00".into()),
            mem: None,
            account: Some("proj1".into()),
        };
        let s = j.array_script(&opts).unwrap();
        for line in [
            "#!/bin/bash\n",
            "\n#SBATCH --job-name=armctl-friction_mc\n",
            "\n#SBATCH --array=0-3\n",
            "\n#SBATCH --cpus-per-task=4\n",
            "\n#SBATCH --output=\"/scratch/u/mc 100%%/slurm/logs/%x-%A_%a.out\"\n",
            "\n#SBATCH --partition=short\n",
            "\n#SBATCH --time=0-01:00:00\n",
            "\n# #SBATCH --mem=4G\n",
            "\n#SBATCH --account=proj1\n",
            "\nARMCTL=/opt/armctl/bin/armctl\n",
            "\nSWEEP='/home/u/sweeps/friction mc.toml'\n",
            "\nOUT='/scratch/u/mc 100%'\nN=4\n",
            "\nK=$((SLURM_ARRAY_TASK_ID + 1))\n",
            "--shard \"$K/$N\" --out \"$OUT/shards/$K\" --threads \"$THREADS\"\n",
            "#   /opt/armctl/bin/armctl sweep '/home/u/sweeps/friction mc.toml' --slurm 4 --resume '/scratch/u/mc 100%' --submit\n",
            "#   sbatch --dependency=afterok:${jid%%;*} '/scratch/u/mc 100%/slurm/merge.sbatch'\n",
        ] {
            assert!(s.contains(line), "{line:?} not in\n{s}");
        }
        // Every directive comes before the first command (sbatch stops
        // reading them there).
        let first_command = s.find("\nset -euo").unwrap();
        assert!(s.rfind("\n#SBATCH").unwrap() < first_command);
        let m = j.merge_script(&opts).unwrap();
        for line in [
            "\n#SBATCH --job-name=armctl-friction_mc-merge\n",
            "\n#SBATCH --cpus-per-task=1\n",
            "%x-%j.out\"\n",
            "\n#SBATCH --partition=short\n",
            "\n#SBATCH --time=0-01:00:00\n",
            "\nN=4\n",
            "exec \"$ARMCTL\" merge \"${shards[@]}\" --out \"$OUT\"\n",
        ] {
            assert!(m.contains(line), "{line:?} not in\n{m}");
        }
        assert!(!m.contains("--array"));
        // Defaults: one CPU, every optional line inactive.
        let d = j.array_script(&SbatchOptions::default()).unwrap();
        assert!(d.contains("\n#SBATCH --cpus-per-task=1\n"));
        for key in ["partition", "time", "mem", "account"] {
            assert!(d.contains(&format!("\n# #SBATCH --{key}=")), "{key}");
        }
    }

    #[test]
    fn paths_a_script_cannot_hold_are_refused() {
        for bad in ["/a\"b", "/a\nb", "/a\\b"] {
            let e = job(bad)
                .array_script(&SbatchOptions::default())
                .unwrap_err();
            assert!(
                e.is_bad_input() && e.to_string().contains("cannot name"),
                "{e}"
            );
        }
        assert_eq!(sh_quote("it's"), r"'it'\''s'");
    }

    #[test]
    fn shard_states_and_the_shards_to_resubmit() {
        let d = crate::test_dir::TestDir::absent("slurm-unit", "shards");
        let j = job(d.to_str().unwrap());
        let info = |k: usize, complete: bool| SweepInfo {
            sweep: "s.toml".into(),
            fingerprint: j.fingerprint.clone(),
            total: 10,
            shard: Some((k, 4)),
            header: "index,x".into(),
            complete,
        };
        let put = |k: usize, info: &SweepInfo, rows: usize| {
            let dir = j.shard_dir(k);
            let out = crate::OutputDir::begin(&dir, "sweep", &[], &[]).unwrap();
            out.write(
                "sweep.json",
                serde_json::to_string(info).unwrap().as_bytes(),
            )
            .unwrap();
            let csv: String = std::iter::once("index,x\n".to_string())
                .chain((0..rows).map(|i| format!("{i},0\n")))
                .collect();
            out.write("runs.csv", csv.as_bytes()).unwrap();
            out.finish().unwrap();
        };
        // Shards of 10 runs in 4: 3, 3, 2, 2 runs.
        assert_eq!(
            (1..=4).map(|k| j.shard_runs(k)).collect::<Vec<_>>(),
            [3, 3, 2, 2]
        );
        put(1, &info(1, true), 3);
        put(2, &info(2, false), 1);
        // Shard 3 absent; shard 4 complete but cut short.
        put(4, &info(4, true), 1);
        let todo = j.shards_to_run();
        let ks: Vec<usize> = todo.iter().map(|(k, _)| *k).collect();
        assert_eq!(ks, [2, 3, 4]);
        assert!(matches!(&todo[0].1, ShardState::Incomplete(w) if w.contains("complete: false")));
        assert_eq!(todo[1].1, ShardState::Missing);
        assert!(matches!(&todo[2].1, ShardState::Incomplete(w) if w.contains("1 rows")));
        // Another sweep's results in a shard directory are not kept.
        put(
            4,
            &SweepInfo {
                fingerprint: "1".into(),
                ..info(4, true)
            },
            2,
        );
        assert!(
            matches!(j.shard_state(4), ShardState::Incomplete(w) if w.contains("another sweep"))
        );
        put(4, &info(4, true), 2);
        put(2, &info(2, true), 3);
        put(3, &info(3, true), 2);
        assert!(j.shards_to_run().is_empty());
        assert!(!j.merged());
        // A shard whose sweep.json and runs.csv look finished is not
        // complete without a complete manifest whose sizes match.
        let manifest = j.shard_dir(1).join(crate::output::MANIFEST);
        let text = std::fs::read_to_string(&manifest).unwrap();
        std::fs::remove_file(&manifest).unwrap();
        assert!(
            matches!(j.shard_state(1), ShardState::Incomplete(w) if w.contains("no readable manifest.json"))
        );
        std::fs::write(
            &manifest,
            text.replace("\"complete\": true", "\"complete\": false"),
        )
        .unwrap();
        assert!(matches!(j.shard_state(1), ShardState::Incomplete(w) if w.contains("incomplete")));
        put(1, &info(1, true), 3);
        std::fs::write(j.shard_dir(1).join("runs.csv"), "index,x\n0,10\n1,0\n2,0\n").unwrap();
        assert!(
            matches!(j.shard_state(1), ShardState::Incomplete(w) if w.contains("runs.csv has 21 bytes where manifest.json says 20"))
        );
        let ks: Vec<usize> = j.shards_to_run().iter().map(|(k, _)| *k).collect();
        assert_eq!(ks, [1]);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_prepared_directory_is_refused_by_every_writer_but_the_merge_of_its_shards() {
        let d = crate::test_dir::TestDir::absent("slurm-unit", "prepared");
        let j = job(d.to_str().unwrap());
        j.write(&SbatchOptions::default()).unwrap();
        let before = std::fs::read_dir(&*d).unwrap().count();
        let owned = crate::sweep::sweep_files();
        for command in ["run", "sweep", "compare", "tune", "reproduce", "merge"] {
            let e = crate::output::check_inputs(&d, command, &owned, &[]).unwrap_err();
            assert!(e.is_bad_input(), "{e}");
            let e = crate::OutputDir::begin(&d, command, &owned, &[]).unwrap_err();
            assert!(e.is_bad_input(), "{e}");
            let e = e.to_string();
            for needle in [
                "a Slurm sweep's directory",
                "--slurm 4 --resume",
                &format!("`armctl {command}` does not write into it"),
                "rm -r",
            ] {
                assert!(e.contains(needle), "{needle:?} not in {e}");
            }
            assert!(!d.join(crate::output::MANIFEST).exists(), "{command}");
        }
        assert_eq!(std::fs::read_dir(&*d).unwrap().count(), before);
        // The merge job's own: allowed for this job's record only.
        let mut other = j.clone();
        other.tasks = 3;
        let e = crate::OutputDir::begin_slurm_merge(&d, &owned, &[], &other).unwrap_err();
        assert!(e.to_string().contains("a Slurm sweep's directory"), "{e}");
        crate::OutputDir::begin_slurm_merge(&d, &owned, &[], &j)
            .unwrap()
            .finish()
            .unwrap();
        // Half prepared (the scripts without their record) is refused too.
        std::fs::remove_file(d.join("slurm/job.json")).unwrap();
        let e = crate::OutputDir::begin(&d, "run", &owned, &[]).unwrap_err();
        assert!(e.to_string().contains("unfinished preparation"), "{e}");
        let e = crate::OutputDir::begin_slurm_merge(&d, &owned, &[], &j).unwrap_err();
        assert!(e.is_bad_input(), "{e}");
        std::fs::remove_dir_all(d.join("slurm")).unwrap();
        crate::OutputDir::begin(&d, "run", &owned, &[]).unwrap();
        let _ = std::fs::remove_dir_all(&d);
    }
}
