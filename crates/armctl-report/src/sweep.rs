//! Running a sweep: parallel, deterministic, shardable; `runs.csv`,
//! `sweep.json` and the robustness report.

use crate::output::{check_whole, OutputDir};
use crate::plot::{Figure, Panel, Series, PALETTE};
use crate::{Error, Result};
use armctl::metrics::{MetricSettings, Metrics, MetricsAccumulator};
use armctl::scenario::sweep::{Sweep, SweepMode};
use armctl::sim::{RunStatus, SampledReference, SimSettings};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

/// `sweep.json`: what a directory of results holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepInfo {
    /// The sweep file.
    pub sweep: String,
    /// Content fingerprint of the sweep and its base (hex).
    pub fingerprint: String,
    /// Runs in the whole sweep.
    pub total: usize,
    /// (k, n) for a shard, None for the whole sweep or a merge.
    pub shard: Option<(usize, usize)>,
    /// The runs.csv header.
    pub header: String,
    /// Whether every run of this part finished.
    pub complete: bool,
}

fn write_info(out: &OutputDir, info: &SweepInfo) -> Result<()> {
    out.write(
        "sweep.json",
        serde_json::to_string_pretty(info)
            .expect("serialises")
            .as_bytes(),
    )
}

/// The files `armctl sweep` and `armctl merge` write into their directory
/// (beside the manifest).
/// What a shard must be (`--shard K/N`, the CLI's and the Python package's
/// message after the value given).
pub const SHARD_FORM: &str = "is not K/N with 1 <= K <= N, both plain decimals (no sign, spaces or leading zeros), e.g. 3/10";

pub fn sweep_files() -> Vec<String> {
    let mut files = vec![
        "runs.csv".to_string(),
        "sweep.json".to_string(),
        "report.md".to_string(),
    ];
    for stem in ["sweep", "heatmap-settling_time", "heatmap-torque_variation"] {
        for ext in ["svg", "png"] {
            files.push(format!("{stem}.{ext}"));
        }
    }
    files
}

/// A sweep's input files, for [`OutputDir::begin`]'s `inputs`: the sweep
/// file, its base scenario and the base's URDF (`plant.urdf`), if any.
pub fn sweep_inputs(sweep: &Sweep) -> Vec<&Path> {
    let mut inputs = vec![Path::new(&sweep.source)];
    inputs.extend(crate::output::scenario_inputs(
        &sweep.base_path,
        &sweep.base,
    ));
    inputs
}

/// The runs.csv header for a sweep.
pub fn header(sweep: &Sweep) -> String {
    let mut h = String::from("index");
    for k in sweep.keys() {
        h.push(',');
        h.push_str(&k);
    }
    h.push_str(",status,reason");
    for c in Metrics::column_names(sweep.base.joints()) {
        h.push(',');
        h.push_str(&c);
    }
    h
}

use armctl::scenario::sweep::MAX_EXACT_INTEGER;

fn fmt(v: f64) -> String {
    let mut b = zmij::Buffer::new();
    b.format(v).to_string()
}

/// The axis columns of run `index` as runs.csv writes them: each value as
/// the run takes it ([`Sweep::run_values`]), an integer key's as a whole
/// number without a decimal point (`9007199254740991`, not
/// `9007199254740991.0`).
fn axis_fields(sweep: &Sweep, index: usize) -> Vec<String> {
    sweep
        .run_values(index)
        .into_iter()
        .zip(sweep.integer_axes())
        .map(|(v, &integer)| {
            if integer && v.is_finite() && v.abs() <= MAX_EXACT_INTEGER {
                (v as i64).to_string()
            } else {
                fmt(v)
            }
        })
        .collect()
}

/// One run: its CSV row.
pub fn run_row(sweep: &Sweep, index: usize) -> String {
    run_row_with(sweep, index, None)
}

/// The reference of the sweep's base scenario sampled at its control
/// instants, for [`run_row_with`]; None if the base does not assemble.
pub fn reference_table(sweep: &Sweep) -> Option<SampledReference> {
    Some(sweep.base.assemble().ok()?.sampled_reference())
}

/// [`run_row`] looking the reference up in `table` when the run's
/// reference, duration and control period are the table's (else it is
/// evaluated as usual): the same row, bit for bit, in less time.
pub fn run_row_with(sweep: &Sweep, index: usize, table: Option<&SampledReference>) -> String {
    let mut row = index.to_string();
    for v in axis_fields(sweep, index) {
        row.push(',');
        row.push_str(&v);
    }
    let settings = MetricSettings::default();
    let joints = sweep.base.joints();
    let ncols = Metrics::column_names(joints).len();
    // The metrics are accumulated as the rows come; the trace is not kept.
    let mut acc = MetricsAccumulator::new(joints, &settings);
    let run = sweep.scenario(index).and_then(|s| {
        let mut sim = s.assemble()?;
        // No metric uses the energy; a sweep keeps no trace.
        let settings = SimSettings {
            mechanical_energy: false,
            ..*sim.settings()
        };
        sim = sim.with_settings(settings);
        if let Some(table) = table {
            sim = sim.with_sampled_reference(table);
        }
        sim.run_into(&mut |row| acc.push(row))
    });
    let (status, reason, metrics) = match run {
        Err(e) => ("invalid", e.to_string(), None),
        Ok((RunStatus::Completed, _)) => ("ok", String::new(), Some(acc.finish(true))),
        Ok((RunStatus::Diverged { t, reason }, _)) => (
            "diverged",
            format!("at {t} s: {reason}"),
            Some(acc.finish(false)),
        ),
    };
    let _ = write!(
        row,
        ",{status},\"{}\"",
        reason.replace('"', "'").replace('\n', " ")
    );
    match metrics {
        Some(m) => {
            for (_, v) in m.columns() {
                row.push(',');
                row.push_str(&fmt(v));
            }
        }
        None => {
            for _ in 0..ncols {
                row.push_str(",NaN");
            }
        }
    }
    row
}

/// Options of [`run_sweep`].
pub struct SweepOptions<'a> {
    /// Worker threads (None: rayon's default).
    pub threads: Option<usize>,
    /// Run only shard k of n (1-based k).
    pub shard: Option<(usize, usize)>,
    /// Called with (finished, total of this part).
    pub progress: &'a (dyn Fn(usize, usize) + Sync),
}

/// Runs the sweep (or a shard) into `out`: `runs.csv` written row by row
/// in index order as runs finish, `sweep.json`, and (whole sweeps) the
/// report.
pub fn run_sweep(sweep: &Sweep, out: &Path, opts: &SweepOptions) -> Result<SweepInfo> {
    // Checked before anything is written.
    if let Some(t) = opts.threads {
        if !(1..=MAX_THREADS).contains(&t) {
            return Err(Error::invalid(
                "--threads",
                t,
                format!(
                    "must be in [1, {MAX_THREADS}] (more threads than cores only add overhead)"
                ),
            ));
        }
    }
    let threads = worker_threads(opts.threads)?;
    let total = sweep.total_runs();
    if let Some((k, n)) = opts.shard {
        if n == 0 || k == 0 || k > n {
            return Err(Error::invalid(
                "--shard",
                format!("{k}/{n}"),
                "K/N with 1 <= K <= N",
            ));
        }
    }
    let indices: Vec<usize> = match opts.shard {
        Some((k, n)) => (0..total).filter(|i| i % n == k - 1).collect(),
        None => (0..total).collect(),
    };
    let io = |p: &Path, e: std::io::Error| Error::Io {
        path: p.display().to_string(),
        source: e,
    };
    // Before anything is written: old runs.csv, report.md and plots go, and
    // the manifest says incomplete until the end.
    let dir = OutputDir::begin(out, "sweep", &sweep_files(), &sweep_inputs(sweep))?;
    let head = header(sweep);
    let mut info = SweepInfo {
        sweep: sweep.source.clone(),
        fingerprint: format!("{:016x}", sweep.fingerprint),
        total,
        shard: opts.shard,
        header: head.clone(),
        complete: false,
    };
    write_info(&dir, &info)?;
    let csv_path = out.join("runs.csv");
    let mut file = dir.create("runs.csv")?;
    let mut line = head.clone();
    line.push('\n');
    if let Err(e) = file.write_all(line.as_bytes()) {
        let _ = std::fs::remove_file(&csv_path);
        return Err(io(&csv_path, e));
    }
    let header_len = line.len() as u64;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::invalid("--threads", threads, e.to_string()))?;
    // Workers take the runs in index order from a shared counter (no
    // barrier between batches, so no core waits for the slowest run of a
    // batch) and hand each finished row to an in-order writer: the rows
    // finished so far are written as soon as every earlier one is, one
    // `write` per contiguous block, so an interrupted sweep keeps whole rows,
    // the first ones in order. At most about one row per worker waits.
    struct Writer {
        file: std::fs::File,
        next: usize,
        pending: std::collections::BTreeMap<usize, String>,
        error: Option<std::io::Error>,
        // Bytes of runs.csv that hold whole rows.
        whole: u64,
    }
    let writer = std::sync::Mutex::new(Writer {
        file,
        next: 0,
        pending: std::collections::BTreeMap::new(),
        error: None,
        whole: header_len,
    });
    // The runs share the base scenario's reference, evaluated once.
    let table = reference_table(sweep);
    let counter = std::sync::atomic::AtomicUsize::new(0);
    let stop = std::sync::atomic::AtomicBool::new(false);
    let work = || loop {
        use std::sync::atomic::Ordering;
        if stop.load(Ordering::Relaxed) {
            return;
        }
        let k = counter.fetch_add(1, Ordering::Relaxed);
        let Some(&index) = indices.get(k) else {
            return;
        };
        let row = run_row_with(sweep, index, table.as_ref());
        let mut w = writer.lock().unwrap_or_else(|e| e.into_inner());
        w.pending.insert(k, row);
        let mut block = String::new();
        let mut next = w.next;
        while let Some(r) = w.pending.remove(&next) {
            block.push_str(&r);
            block.push('\n');
            next += 1;
        }
        if block.is_empty() {
            continue;
        }
        w.next = next;
        let written = w
            .file
            .write_all(block.as_bytes())
            .and_then(|_| w.file.flush());
        if let Err(e) = written {
            // A full disk: cut runs.csv back to its whole rows (a partial
            // last row would read as a row cut short).
            let whole = w.whole;
            let _ = w.file.set_len(whole);
            w.error.get_or_insert(e);
            stop.store(true, Ordering::Relaxed);
            return;
        }
        w.whole += block.len() as u64;
        (opts.progress)(next, indices.len());
    };
    pool.scope(|s| {
        for _ in 0..pool.current_num_threads() {
            s.spawn(|_| work());
        }
    });
    let w = writer.into_inner().unwrap_or_else(|e| e.into_inner());
    if let Some(e) = w.error {
        return Err(io(&csv_path, e));
    }
    // Close runs.csv before sweep.json says it is complete.
    drop(w.file);
    info.complete = true;
    write_info(&dir, &info)?;
    if opts.shard.is_none() {
        write_report(&dir, sweep.spec.mode == SweepMode::Grid)?;
    }
    dir.finish()?;
    Ok(info)
}

/// Checks one row of a shard's runs.csv against the header (its columns
/// `header`, `status` at `status_at`) as `run_row_with` writes it, and
/// returns its index: every field unquoted but the reason, which is always
/// in double quotes (`""` when empty) and holds none; the index in plain
/// decimal; the axis values finite, the metrics any number, each exactly as
/// armctl formats it (shortest round trip, `NaN`, `inf`; so no `+0.43`,
/// `1e999`, `Infinity` or `nan`); a `seed` axis a whole number within
/// ±(2^53 - 1) (or, past that, the value given, in an invalid run); the
/// status `ok` with an empty reason, `diverged` with one, or `invalid` with
/// one and every metric `NaN`.
fn check_row(line: &str, header: &[&str], status_at: usize) -> std::result::Result<usize, String> {
    let columns = header.len();
    let reason_at = status_at + 1;
    const QUOTING: &str = "armctl writes every field unquoted but the reason, which it always writes in double quotes (`\"\"` when empty)";
    let mut fields = Vec::with_capacity(columns);
    let mut rest = line;
    loop {
        let at = fields.len();
        if let Some(quoted) = rest.strip_prefix('"') {
            if at != reason_at {
                return Err(format!(
                    "column {} (`{}`) is quoted: {QUOTING}",
                    at + 1,
                    armctl::input::echo(header.get(at).copied().unwrap_or("past the header"))
                ));
            }
            let end = quoted
                .find('"')
                .ok_or("an unclosed quote (a row cut short?)")?;
            fields.push(&quoted[..end]);
            rest = &quoted[end + 1..];
            match rest.strip_prefix(',') {
                Some(r) => rest = r,
                None if rest.is_empty() => break,
                None => return Err("text after a quoted field".into()),
            }
        } else {
            let (field, more) = match rest.split_once(',') {
                Some((field, r)) => (field, Some(r)),
                None => (rest, None),
            };
            if at == reason_at {
                return Err(format!(
                    "the reason (column {}) is not quoted: {QUOTING}",
                    at + 1
                ));
            }
            if field.contains('"') {
                return Err(format!(
                    "column {} (`{}`) holds a quote: {QUOTING}",
                    at + 1,
                    armctl::input::echo(header.get(at).copied().unwrap_or("past the header"))
                ));
            }
            fields.push(field);
            match more {
                Some(r) => rest = r,
                None => break,
            }
        }
    }
    if fields.len() != columns {
        return Err(format!(
            "{} fields where the header has {columns}",
            fields.len()
        ));
    }
    let index: usize = fields[0]
        .parse()
        .ok()
        .filter(|i: &usize| i.to_string() == fields[0])
        .ok_or_else(|| {
            format!(
                "the index `{}` is not a run number (plain decimal, no sign or leading zeros)",
                armctl::input::echo(fields[0])
            )
        })?;
    let status = fields[status_at];
    let reason = fields[status_at + 1];
    let metrics = &fields[status_at + 2..];
    match status {
        "ok" if !reason.is_empty() => {
            return Err("status `ok` with a reason (armctl writes an empty one)".into())
        }
        "diverged" | "invalid" if reason.is_empty() => {
            return Err(format!(
                "status `{status}` without a reason (armctl writes why)"
            ))
        }
        "invalid" if metrics.iter().any(|m| *m != "NaN") => {
            return Err(
                "status `invalid` with metrics (an invalid run has none: armctl writes NaN in every metric column)"
                    .into(),
            )
        }
        "ok" | "diverged" | "invalid" => {}
        _ => {
            return Err(format!(
                "the status `{}` is not ok, diverged or invalid",
                armctl::input::echo(status)
            ))
        }
    }
    for (i, field) in fields.iter().enumerate().skip(1) {
        if i == status_at || i == status_at + 1 {
            continue;
        }
        let axis = i < status_at;
        let written = field.parse::<f64>().ok().filter(|x| fmt(*x) == *field);
        // An axis on an integer key is written as a whole number.
        let whole = axis
            && field.parse::<i64>().is_ok_and(|x| {
                x.to_string() == *field && x.unsigned_abs() <= MAX_EXACT_INTEGER as u64
            });
        if !whole && !written.is_some_and(|x| !axis || x.is_finite()) {
            return Err(format!(
                "`{}` in column {} is not a number as armctl writes it ({})",
                armctl::input::echo(field),
                i + 1,
                if axis {
                    "an axis value: a finite number in shortest form, such as 0.25 or 1e-7, or on an integer key a whole number within ±(2^53 - 1), such as 3"
                } else {
                    "a metric: a number in shortest form, such as 0.25 or 1e-7, NaN, inf or -inf"
                }
            ));
        }
        // The seed takes no factor (Sweep refuses `relative` on it): its
        // axis is the whole seed a run takes, or past ±(2^53 - 1) the
        // value given, which the run refuses. Other integer keys may be
        // scaled (a factor is written as drawn, 1.5), so only the sweep
        // file tells their form.
        if axis
            && !whole
            && armctl::scenario::sweep::is_seed(header[i])
            && !(status == "invalid" && written.is_some_and(|x| x.abs() > MAX_EXACT_INTEGER))
        {
            return Err(format!(
                "`{}` in column {} (`seed`) is not a seed as armctl writes it (the whole number a run takes, within ±(2^53 - 1), such as 3; a value past that only in an `invalid` run)",
                armctl::input::echo(field),
                i + 1
            ));
        }
    }
    Ok(index)
}

/// Checks a runs.csv header as [`header`] writes it, whatever the sweep:
/// `index`, the axes' keys, `status`, `reason`, then the metric columns of
/// [`Metrics::column_names`] for some number of joints, named and ordered
/// as armctl names them. Returns the position of `status`.
fn check_header(header: &[&str]) -> std::result::Result<usize, String> {
    if header.first() != Some(&"index") {
        return Err("does not start with `index`, as armctl's do".into());
    }
    let status_at = header
        .iter()
        .position(|c| *c == "status")
        .filter(|&i| i >= 1 && i + 2 <= header.len())
        .ok_or("has no `status` column followed by `reason` after the axes")?;
    if header[status_at + 1] != "reason" {
        return Err(format!(
            "has `{}` after `status`, where armctl writes `reason`",
            armctl::input::echo(header[status_at + 1])
        ));
    }
    // The metric columns: `fixed` names plus `per` per joint.
    let metrics = &header[status_at + 2..];
    let (one, two) = (
        Metrics::column_names(1).len(),
        Metrics::column_names(2).len(),
    );
    let per = two - one;
    let fixed = one - per;
    let joints = metrics
        .len()
        .checked_sub(fixed)
        .filter(|n| n % per == 0 && *n > 0)
        .map(|n| n / per);
    let expected = joints.map(Metrics::column_names);
    if expected
        .as_deref()
        .is_some_and(|e| e.iter().eq(metrics.iter()))
    {
        return Ok(status_at);
    }
    let shown = |names: &[String]| armctl::input::echo(&names.join(","));
    let first_difference = |e: &[String]| {
        metrics
            .iter()
            .zip(e)
            .enumerate()
            .find(|(_, (g, w))| **g != w.as_str())
            .map(|(at, (g, w))| (at, g.to_string(), w.clone()))
    };
    Err(match (joints, expected) {
        (Some(n), Some(e)) if first_difference(&e).is_some() => {
            let (at, got, want) = first_difference(&e).unwrap_or_default();
            format!(
                "has `{}` in column {} where armctl writes the metric `{want}`: the metric columns of a sweep of {n} joint{} are `{}`",
                armctl::input::echo(&got),
                status_at + 3 + at,
                if n == 1 { "" } else { "s" },
                shown(&e)
            )
        }
        _ => format!(
            "has {} metric columns after `reason`, where armctl writes {fixed} + {per} per joint (`{}` for one joint)",
            metrics.len(),
            shown(&Metrics::column_names(1))
        ),
    })
}

/// `1 run`, `2 runs`.
pub fn runs(n: usize) -> String {
    if n == 1 {
        "1 run".into()
    } else {
        format!("{n} runs")
    }
}

/// Most worker threads a sweep accepts.
pub const MAX_THREADS: usize = 256;

/// The environment variable rayon reads for its thread count.
pub const THREADS_VAR: &str = "RAYON_NUM_THREADS";

/// The worker threads of a parallel command: `given` (`--threads`, checked
/// by the caller), else [`THREADS_VAR`] where it is set (a plain decimal
/// in [1, MAX_THREADS]; anything else is a bad-input error naming the
/// variable), else the cores (`available_parallelism`), at most
/// MAX_THREADS. Given to rayon explicitly: left to itself, rayon takes the
/// variable unchecked (3000 threads for a sweep of 6 runs), ignores a
/// value it cannot parse, and takes every core past 256.
pub fn worker_threads(given: Option<usize>) -> Result<usize> {
    if let Some(t) = given {
        return Ok(t);
    }
    if let Some(v) = std::env::var_os(THREADS_VAR) {
        let text = v.to_string_lossy();
        let plain = armctl::input::is_plain_decimal(&text);
        return match text.parse::<usize>() {
            Ok(n) if plain && (1..=MAX_THREADS).contains(&n) => Ok(n),
            _ => Err(Error::Input {
                file: format!("the environment variable {THREADS_VAR}"),
                message: format!(
                    "is `{}`, which is not a whole number in [1, {MAX_THREADS}] (a plain decimal: no sign, spaces or leading zeros); set it to one, or unset it to use every core (at most {MAX_THREADS})",
                    armctl::input::echo(&text)
                ),
            }),
        };
    }
    Ok(std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(MAX_THREADS))
}

/// Sets rayon's global pool (the one `compare` and `reproduce` run on) to
/// [`worker_threads`]`(None)` threads; a bad-input error for a bad
/// [`THREADS_VAR`]. Once per process (a pool already set stays).
pub fn set_global_threads() -> Result<usize> {
    let n = worker_threads(None)?;
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build_global();
    Ok(n)
}

/// Whether [`merge_checked`] compared each row's axis values with the
/// sweep's own draws.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AxisCheck {
    /// Every row's values are those the sweep file (named by the shards'
    /// `sweep.json`, of their fingerprint) draws for its index.
    Checked {
        /// The sweep file read.
        sweep: String,
    },
    /// Not checked: why (the sweep file the shards name is gone, unreadable
    /// from here or changed since; the shards do not hold the sweep's
    /// definition themselves).
    NotChecked {
        /// Why, in words.
        why: String,
    },
}

/// What [`merge_checked`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct Merged {
    /// The merged directory's `sweep.json`.
    pub info: SweepInfo,
    /// Whether the axis values were checked against the sweep's draws.
    pub axes: AxisCheck,
}

/// Joins shard directories into `out`: exactly the runs.csv the whole sweep
/// writes. Rejects shards of different sweeps, overlapping and missing runs.
/// [`merge_checked`], without saying whether the axis values were checked.
pub fn merge(dirs: &[&Path], out: &Path) -> Result<SweepInfo> {
    merge_checked(dirs, out).map(|m| m.info)
}

/// The sweep the shards of `infos` were run from, if its file (each
/// distinct `sweep` path of theirs, relative ones to the current
/// directory) is there with their fingerprint; else why not.
fn sweep_of(infos: &[SweepInfo]) -> std::result::Result<Sweep, String> {
    let fingerprint = &infos[0].fingerprint;
    let mut why = Vec::new();
    let mut tried: Vec<&str> = Vec::new();
    for info in infos {
        if tried.contains(&info.sweep.as_str()) {
            continue;
        }
        tried.push(&info.sweep);
        let shown = armctl::input::echo(&info.sweep);
        match Sweep::from_path(Path::new(&info.sweep)) {
            Ok(s) if format!("{:016x}", s.fingerprint) == *fingerprint => return Ok(s),
            Ok(s) => why.push(format!(
                "{shown} has changed since the shards ran (its fingerprint is {:016x}, theirs {fingerprint})",
                s.fingerprint
            )),
            Err(e) => why.push(format!(
                "{shown} cannot be read here ({})",
                armctl::input::echo(&e.to_string())
            )),
        }
    }
    Err(why.join("; "))
}

/// Joins shard directories into `out` as [`merge`] does, and checks every
/// row's axis values against the sweep's own draws when the sweep file the
/// shards name is there with their fingerprint (a shard records its sweep
/// file's path and fingerprint, not its definition): a row whose values
/// are not those of its index is refused, naming the shard, the row and
/// the column. Into a prepared Slurm sweep's directory it merges only that
/// sweep's own shards (`DIR/shards/1` .. `DIR/shards/N`).
pub fn merge_checked(dirs: &[&Path], out: &Path) -> Result<Merged> {
    let bad = |m: String| Error::Input {
        file: "merge".into(),
        message: m,
    };
    // The output must not be one of the inputs: writing it would replace a
    // shard's files while they are being read.
    if let Ok(target) = out.canonicalize() {
        if let Some(d) = dirs
            .iter()
            .find(|d| d.canonicalize().is_ok_and(|c| c == target))
        {
            return Err(bad(format!(
                "--out {} is one of the shards being merged ({}); give a new directory",
                out.display(),
                d.display()
            )));
        }
    }
    // Into a prepared Slurm sweep's directory, only the merge of its own
    // shards (its merge job's `armctl merge DIR/shards/1 .. DIR/shards/N
    // --out DIR`): each directory given is one of them, its number kept.
    let slurm = if crate::slurm::is_prepared(out) {
        let Ok(job) = crate::slurm::SlurmJob::read(out) else {
            return Err(crate::slurm::refuse_prepared(out, "merge")
                .err()
                .unwrap_or_else(|| bad(format!("{}: not a Slurm sweep", out.display()))));
        };
        let shards = out
            .canonicalize()
            .map_err(|e| bad(format!("{}: {e}", out.display())))?
            .join("shards");
        let mut ks = Vec::with_capacity(dirs.len());
        for d in dirs {
            // A shard that never ran may have no directory: its parent's
            // canonical path and its name.
            let resolved = d
                .canonicalize()
                .ok()
                .or_else(|| Some(d.parent()?.canonicalize().ok()?.join(d.file_name()?)));
            let k = resolved
                .as_deref()
                .and_then(|r| r.strip_prefix(&shards).ok())
                .and_then(|rest| rest.to_str())
                .and_then(|rest| rest.parse::<usize>().ok().filter(|k| k.to_string() == rest))
                .filter(|k| (1..=job.tasks).contains(k));
            let Some(k) = k else {
                return Err(bad(format!(
                    "{}: not one of the shards of the Slurm sweep in {} ({}/shards/1 .. {}/shards/{}), \
                     the only directories merged into it; give another --out",
                    d.display(),
                    out.display(),
                    out.display(),
                    out.display(),
                    job.tasks
                )));
            };
            ks.push(k);
        }
        Some((job, ks))
    } else {
        None
    };
    let mut infos: Vec<SweepInfo> = Vec::new();
    // Each run's row, with the index in `dirs` of the shard that holds it.
    let mut rows: Vec<Option<(usize, String)>> = Vec::new();
    // Shards that are absent or unfinished: every one is named, together,
    // after the others are checked.
    let mut unfinished: Vec<String> = Vec::new();
    // The shard (k, n) of every directory with a sweep.json, finished or not.
    let mut seen: Vec<Option<(usize, usize)>> = Vec::new();
    let mut first_dir = Path::new("");
    for (at, d) in dirs.iter().enumerate() {
        let text = match std::fs::read_to_string(d.join("sweep.json")) {
            Ok(t) => t,
            Err(e) => {
                unfinished.push(format!(
                    "{}: no sweep.json ({e}): the shard never ran, or failed or was cancelled before it started",
                    d.display()
                ));
                continue;
            }
        };
        let info: SweepInfo = serde_json::from_str(&text)
            .map_err(|e| bad(format!("{}: sweep.json: {e}", d.display())))?;
        if let Some((job, ks)) = &slurm {
            let k = ks[at];
            if info.fingerprint != job.fingerprint
                || info.total != job.total
                || info.shard != Some((k, job.tasks))
            {
                let shard = match info.shard {
                    Some((k, n)) => format!("shard {k}/{n}"),
                    None => "the whole sweep".to_string(),
                };
                return Err(bad(format!(
                    "{}: holds another sweep or shard than the Slurm sweep in {} (sweep.json: fingerprint {}, {shard}, {}; that sweep: fingerprint {}, shard {k}/{}, {})",
                    d.display(),
                    out.display(),
                    armctl::input::echo(&info.fingerprint),
                    runs(info.total),
                    job.fingerprint,
                    job.tasks,
                    runs(job.total)
                )));
            }
        }
        if let Some(first) = infos.first() {
            if first.fingerprint != info.fingerprint
                || first.header != info.header
                || first.total != info.total
            {
                return Err(bad(format!(
                    "{} is a shard of another sweep than {}",
                    d.display(),
                    first_dir.display()
                )));
            }
        } else {
            first_dir = d;
            // Never allocate from an unchecked number read from a file.
            if info.total > armctl::scenario::sweep::MAX_RUNS {
                return Err(bad(format!(
                    "{}: sweep.json says total = {}, more than a sweep can have ({})",
                    d.display(),
                    info.total,
                    armctl::scenario::sweep::MAX_RUNS
                )));
            }
            rows = vec![None; info.total];
        }
        seen.push(info.shard);
        if !info.complete {
            unfinished.push(match info.shard {
                Some((k, n)) => format!(
                    "{}: shard {k}/{n} is incomplete (its sweep.json says complete: false: interrupted, failed or cancelled)",
                    d.display()
                ),
                None => format!(
                    "{}: the sweep is incomplete (its sweep.json says complete: false: interrupted?)",
                    d.display()
                ),
            });
            infos.push(info);
            continue;
        }
        // A shard that says it finished is whole only if its manifest says
        // so and its files have the sizes it lists: a runs.csv cut short or
        // grown since is refused.
        check_whole(d, &["sweep", "merge"], &["runs.csv", "sweep.json"])
            .map_err(|why| bad(format!("{}: {why}", d.display())))?;
        let header: Vec<&str> = info.header.split(',').collect();
        let status_at = check_header(&header).map_err(|why| {
            bad(format!(
                "{}: sweep.json's header `{}` {why}",
                d.display(),
                armctl::input::echo(&info.header)
            ))
        })?;
        let csv = std::fs::read_to_string(d.join("runs.csv"))
            .map_err(|e| bad(format!("{}: runs.csv: {e}", d.display())))?;
        if !csv.ends_with('\n') {
            return Err(bad(format!(
                "{}: runs.csv does not end with a line break (its last row is cut short)",
                d.display()
            )));
        }
        let mut lines = csv.lines();
        if lines.next() != Some(info.header.as_str()) {
            return Err(bad(format!(
                "{}: runs.csv header differs from sweep.json",
                d.display()
            )));
        }
        // A shard's sweep.json says which runs it holds: runs k-1, k-1+n, ...
        if let Some((k, n)) = info.shard {
            if n == 0 || k == 0 || k > n {
                return Err(bad(format!(
                    "{}: sweep.json says shard = [{k}, {n}]; a shard is [K, N] with 1 <= K <= N",
                    d.display()
                )));
            }
        }
        let mut held = 0usize;
        for line in lines {
            let idx = check_row(line, &header, status_at).map_err(|why| {
                bad(format!(
                    "{}: runs.csv: {why} in row `{}`",
                    d.display(),
                    armctl::input::echo(line)
                ))
            })?;
            if let Some((k, n)) = info.shard {
                if idx % n != k - 1 {
                    return Err(bad(format!(
                        "{}: runs.csv has run {idx}, which is not in shard {k}/{n} (its sweep.json's shard; that shard holds the runs i with i mod {n} = {})",
                        d.display(),
                        k - 1
                    )));
                }
            }
            held += 1;
            if idx >= rows.len() {
                return Err(bad(format!(
                    "{}: run {idx} is beyond the sweep's {}",
                    d.display(),
                    runs(rows.len())
                )));
            }
            if rows[idx].is_some() {
                return Err(bad(format!(
                    "run {idx} appears in more than one shard ({})",
                    d.display()
                )));
            }
            rows[idx] = Some((at, line.to_string()));
        }
        if let Some((k, n)) = info.shard {
            let expected = (0..rows.len()).filter(|i| i % n == k - 1).count();
            if held != expected {
                return Err(bad(format!(
                    "{}: shard {k}/{n} says it is complete but its runs.csv has {held} of its {}",
                    d.display(),
                    runs(expected)
                )));
            }
        }
        infos.push(info);
    }
    // Shards of one division into n that no directory holds, named first.
    let mut absent = Vec::new();
    let ns: Vec<usize> = seen.iter().flatten().map(|&(_, n)| n).collect();
    if let Some(&n) = ns.first() {
        if ns.len() == seen.len() && ns.iter().all(|&m| m == n) {
            // Only shards K <= the sweep's runs hold any (N may be huge).
            for k in 1..=n.min(rows.len()) {
                let held = (0..rows.len()).filter(|i| i % n == k - 1).count();
                // A shard past the last run (K > the sweep's runs) holds
                // nothing: the merge does not need it (docs/SWEEPS.md).
                if held > 0 && !seen.contains(&Some((k, n))) {
                    absent.push(format!(
                        "shard {k}/{n} is missing (no directory given has its {})",
                        runs(held)
                    ));
                }
            }
        }
    }
    if !absent.is_empty() || !unfinished.is_empty() {
        absent.append(&mut unfinished);
        const SHOWN: usize = 10;
        let more = match absent.len().saturating_sub(SHOWN) {
            0 => String::new(),
            m => format!("; and {m} more"),
        };
        absent.truncate(SHOWN);
        return Err(bad(format!(
            "cannot merge: {}{more}. Run the missing or incomplete shards again \
             (`armctl sweep FILE --shard K/N --out DIR`; under Slurm \
             `armctl sweep FILE --slurm N --resume DIR --submit`), then merge",
            absent.join("; ")
        )));
    }
    let first = infos
        .first()
        .ok_or_else(|| bad("no directories to merge".into()))?
        .clone();
    let missing: Vec<usize> = rows
        .iter()
        .enumerate()
        .filter(|(_, r)| r.is_none())
        .map(|(i, _)| i)
        .collect();
    if !missing.is_empty() {
        return Err(bad(format!(
            "{} missing (first: {:?}); a shard is absent or was interrupted",
            match missing.len() {
                1 => "1 run is".to_string(),
                m => format!("{m} runs are"),
            },
            &missing[..missing.len().min(5)]
        )));
    }
    // The rows' axis values against the sweep's own draws, if its file is
    // there with the shards' fingerprint (a shard records its sweep file's
    // path and fingerprint, not its definition).
    let axes = match sweep_of(&infos) {
        Err(why) => AxisCheck::NotChecked { why },
        Ok(sweep) => {
            let of = |d: &Path| {
                format!(
                    "{}: sweep.json carries the fingerprint of {}, but",
                    d.display(),
                    armctl::input::echo(&sweep.source)
                )
            };
            if sweep.total_runs() != first.total {
                return Err(bad(format!(
                    "{} says total = {} where that sweep has {}",
                    of(first_dir),
                    first.total,
                    runs(sweep.total_runs())
                )));
            }
            if header(&sweep) != first.header {
                return Err(bad(format!(
                    "{} its header `{}` is not that sweep's `{}`",
                    of(first_dir),
                    armctl::input::echo(&first.header),
                    armctl::input::echo(&header(&sweep))
                )));
            }
            let keys = sweep.keys();
            for (index, row) in rows.iter().enumerate() {
                let Some((at, line)) = row else {
                    continue;
                };
                // The axis values follow the index, unquoted (check_row).
                let fields = line.split(',').skip(1);
                for (j, (field, drawn)) in fields.zip(axis_fields(&sweep, index)).enumerate() {
                    if field != drawn {
                        let (column, key) = (j + 2, &keys[j]);
                        return Err(bad(format!(
                            "{}: runs.csv: row `{}` (run {index}): column {column} (`{key}`) is {}, where the sweep {} gives run {index} {drawn}: the row is not of this sweep's draws (edited, or from another sweep's shard)",
                            dirs[*at].display(),
                            armctl::input::echo(line),
                            armctl::input::echo(field),
                            armctl::input::echo(&sweep.source)
                        )));
                    }
                }
            }
            AxisCheck::Checked {
                sweep: sweep.source.clone(),
            }
        }
    };
    let mut csv = first.header.clone();
    csv.push('\n');
    for (_, r) in rows.into_iter().flatten() {
        csv.push_str(&r);
        csv.push('\n');
    }
    let inputs: Vec<PathBuf> = dirs
        .iter()
        .flat_map(|d| {
            ["runs.csv", "sweep.json", crate::output::MANIFEST]
                .iter()
                .map(|f| d.join(f))
        })
        .collect();
    let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    let dir = match &slurm {
        Some((job, _)) => OutputDir::begin_slurm_merge(out, &sweep_files(), &inputs, job)?,
        None => OutputDir::begin(out, "merge", &sweep_files(), &inputs)?,
    };
    dir.write("runs.csv", csv.as_bytes())?;
    let info = SweepInfo {
        shard: None,
        complete: true,
        ..first
    };
    write_info(&dir, &info)?;
    write_report(&dir, false)?;
    dir.finish()?;
    Ok(Merged { info, axes })
}

/// Parsed runs.csv.
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

fn read_table(path: &Path) -> Result<Table> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::Io {
        path: path.display().to_string(),
        source: e,
    })?;
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(String::from)
        .collect();
    let rows = lines
        .map(|l| {
            // The reason is the only quoted field and holds no '"'.
            let mut cells = Vec::new();
            let mut cur = String::new();
            let mut quoted = false;
            for ch in l.chars() {
                match ch {
                    '"' => quoted = !quoted,
                    ',' if !quoted => cells.push(std::mem::take(&mut cur)),
                    c => cur.push(c),
                }
            }
            cells.push(cur);
            cells
        })
        .collect();
    Ok(Table { header, rows })
}

fn quantiles(mut v: Vec<f64>) -> Option<[f64; 5]> {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    Some([v[0], q(0.1), q(0.5), q(0.9), v[v.len() - 1]])
}

/// Writes `report.md` and its figures from `runs.csv` in `out`.
pub fn write_report(out: &OutputDir, grid: bool) -> Result<()> {
    let t = read_table(&out.dir().join("runs.csv"))?;
    let col = |name: &str| t.header.iter().position(|h| h == name);
    let status_col = col("status").unwrap_or(0);
    let axes: Vec<String> = t.header[1..status_col].to_vec();
    let num = |row: &Vec<String>, c: usize| {
        row.get(c)
            .and_then(|x| x.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    let n = t.rows.len();
    let count = |s: &str| t.rows.iter().filter(|r| r[status_col] == s).count();
    let (ok, diverged, invalid) = (count("ok"), count("diverged"), count("invalid"));
    let ratio_col = col("worst_bound_ratio");
    let held = t
        .rows
        .iter()
        .filter(|r| r[status_col] == "ok" && ratio_col.map(|c| num(r, c) <= 1.0).unwrap_or(false))
        .count();
    let pct = |k: usize| {
        if n == 0 {
            0.0
        } else {
            100.0 * k as f64 / n as f64
        }
    };
    let mut r = String::new();
    let _ = writeln!(r, "# Sweep report\n");
    let _ = writeln!(r, "{}: {ok} completed ({:.1} %), {diverged} diverged ({:.1} %), {invalid} invalid ({:.1} %).\n", runs(n), pct(ok), pct(diverged), pct(invalid));
    let _ = writeln!(r, "Prescribed bound held (completed and abs(e) <= sigma(t) of the paper's FTPF at every sample): {held} of {n} ({:.1} %).\n", pct(held));
    let _ = writeln!(r, "## Metric distributions (completed runs)\n");
    let _ = writeln!(r, "| metric | min | p10 | median | p90 | max |");
    let _ = writeln!(r, "|---|---|---|---|---|---|");
    let metrics = [
        "rms1",
        "rms2",
        "max_error_after_transient1",
        "max_error_after_transient2",
        "settling_time1",
        "settling_time2",
        "peak_torque1",
        "peak_torque2",
        "torque_variation1",
        "torque_variation2",
        "worst_bound_ratio",
    ];
    for m in metrics {
        if let Some(c) = col(m) {
            let vals: Vec<f64> = t
                .rows
                .iter()
                .filter(|r| r[status_col] == "ok")
                .map(|r| num(r, c))
                .collect();
            if let Some(q) = quantiles(vals) {
                let _ = writeln!(
                    r,
                    "| {m} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.3e} |",
                    q[0], q[1], q[2], q[3], q[4]
                );
            }
        }
    }
    if invalid > 0 {
        let _ = writeln!(r, "\nInvalid runs (first five):\n");
        for row in t.rows.iter().filter(|r| r[status_col] == "invalid").take(5) {
            let _ = writeln!(
                r,
                "- run {}: {}",
                row[0],
                row.get(status_col + 1).map(String::as_str).unwrap_or("")
            );
        }
    }
    // Scatter of the mean RMS error against every axis; colour by status.
    let rms = |row: &Vec<String>| {
        0.5 * (col("rms1").map(|c| num(row, c)).unwrap_or(f64::NAN)
            + col("rms2").map(|c| num(row, c)).unwrap_or(f64::NAN))
    };
    let mut panels = Vec::new();
    for (k, a) in axes.iter().enumerate() {
        let pts = |s: &str| {
            t.rows
                .iter()
                .filter(|r| r[status_col] == s)
                .map(|r| (num(r, k + 1), rms(r)))
                .collect::<Vec<_>>()
        };
        panels.push(Panel::new(
            format!("mean RMS error against {a}"),
            "rad",
            vec![
                Series::points("completed", pts("ok"), PALETTE[0]),
                Series::points("diverged", pts("diverged"), PALETTE[1]),
            ],
        ));
    }
    let hist_vals: Vec<f64> = t
        .rows
        .iter()
        .filter(|r| r[status_col] == "ok")
        .map(rms)
        .filter(|x| x.is_finite())
        .collect();
    panels.push(Panel::new(
        "histogram of the mean RMS error (completed runs)",
        "runs",
        vec![Series::line("count", histogram(&hist_vals, 30), PALETTE[2])],
    ));
    let rows_needed = panels.len();
    let fig = Figure {
        title: "sweep".into(),
        x_label: "value".into(),
        panels,
        columns: 1,
        size: (1000, (320 * rows_needed as u32).max(400)),
    };
    super::plot::write_figure(&fig, out, "sweep")?;
    let _ = writeln!(r, "\n## Plots\n\n![sweep](sweep.png)\n");
    if grid && axes.len() == 2 {
        for (metric, title) in [
            ("settling_time", "settling time (worse joint, s)"),
            (
                "torque_variation",
                "chattering (tau1 + tau2 variation, N m/s)",
            ),
        ] {
            let (c1, c2) = (col(&format!("{metric}1")), col(&format!("{metric}2")));
            let cells: Vec<(f64, f64, f64)> = t
                .rows
                .iter()
                .map(|row| {
                    let a = c1.map(|c| num(row, c)).unwrap_or(f64::NAN);
                    let b = c2.map(|c| num(row, c)).unwrap_or(f64::NAN);
                    let v = if metric == "settling_time" {
                        a.max(b)
                    } else {
                        a + b
                    };
                    (
                        num(row, 1),
                        num(row, 2),
                        if row[status_col] == "ok" { v } else { f64::NAN },
                    )
                })
                .collect();
            let stem = format!("heatmap-{metric}");
            super::plot::write_heatmap(&cells, &axes[0], &axes[1], title, out, &stem)?;
            let _ = writeln!(r, "![{title}]({stem}.png)\n");
        }
    }
    out.write("report.md", r.as_bytes())
}

/// A histogram as a step outline: (x, count) points.
fn histogram(v: &[f64], bins: usize) -> Vec<(f64, f64)> {
    let Some(q) = quantiles(v.to_vec()) else {
        return Vec::new();
    };
    let (lo, hi) = (q[0], q[4].max(q[0] + 1e-300));
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for x in v {
        counts[(((x - lo) / w) as usize).min(bins - 1)] += 1;
    }
    let mut pts = vec![(lo, 0.0)];
    for (k, c) in counts.iter().enumerate() {
        pts.push((lo + k as f64 * w, *c as f64));
        pts.push((lo + (k + 1) as f64 * w, *c as f64));
    }
    pts.push((hi, 0.0));
    pts
}
