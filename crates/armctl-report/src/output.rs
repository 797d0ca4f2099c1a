//! Output directories that are whole or visibly incomplete.
//!
//! Every command that writes a directory (`run`, `compare`, `sweep`,
//! `merge`, `reproduce`) writes it through an [`OutputDir`]:
//!
//! 1. [`OutputDir::begin`] refuses a directory where the output would
//!    replace one of the command's input files, a prepared Slurm sweep's
//!    directory (which only the merge of its own shards writes), or one
//!    that another process is writing (it takes an exclusive advisory lock on the directory, held
//!    until the output is finished or dropped), or where a file to be
//!    written or removed is below a symbolic link inside the directory
//!    (`runs -> ../elsewhere`: never followed; [`OutputDir::create`]
//!    refuses a name listed later the same way); then it marks the directory
//!    incomplete (`manifest.json` with `"complete": false`, written before
//!    anything else is touched, listing every file to be removed) and
//!    removes every file of an earlier output there: the names the command
//!    writes, the files the old manifest lists (and those the manifests of
//!    parts it lists list: `reproduce`'s `compare/`), and, where the old
//!    manifest says incomplete or does not parse, every name any armctl
//!    command writes ([`every_command_file`]: the unfinished output may be
//!    another command's). No old file is left beside new ones (an old
//!    `summary.json` beside a new `trajectory.csv`, old plots after
//!    `--no-plots`, an old `report.md` beside a new partial `runs.csv`, a
//!    killed run's `trajectory.csv` beside a sweep's `runs.csv`). Other
//!    files in the directory are left alone. Last, the manifest (still
//!    incomplete) lists the names the command writes.
//! 2. Files are written in place through [`OutputDir::write`] (or
//!    [`OutputDir::create`] for a file written as it grows): no temporary
//!    files, so none can be left behind by a kill; a file whose writing
//!    fails (a full disk) is removed. A file of another name than those
//!    listed is listed in the incomplete manifest before it is created, so
//!    that the incomplete manifest always lists every file of the output
//!    (a kill leaves none that the next output does not know of).
//! 3. [`OutputDir::finish`] writes the manifest last, with `"complete":
//!    true` and every file's path and size.
//!
//! A directory is whole if and only if its manifest parses, says complete
//! and every listed file has the listed size. [`check_whole`] is that check;
//! `merge` applies it to every shard.

use crate::{Error, Result};
use armctl::input::echo;
use serde::{Deserialize, Serialize};
use std::io::Write as _;
use std::path::{Component, Path, PathBuf};
use std::sync::Mutex;

/// The manifest's file name.
pub const MANIFEST: &str = "manifest.json";

/// `manifest.json`: what an output directory holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The command that wrote the directory (`run`, `compare`, `sweep`,
    /// `merge`, `reproduce`).
    pub command: String,
    /// Whether every file of the output was written. While false, the files
    /// listed (sizes 0 for those not written by an earlier output) are
    /// every file that may be there of this unfinished output or of an
    /// earlier one still to be removed: each is listed before it is
    /// created. (A run that
    /// diverged writes a complete directory: whether the run completed is
    /// `summary.json`'s `completed`.)
    pub complete: bool,
    /// Every file, relative to the directory (`/`-separated).
    pub files: Vec<ManifestFile>,
}

/// One file of a [`Manifest`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestFile {
    /// Path relative to the directory.
    pub path: String,
    /// Size in bytes.
    pub bytes: u64,
}

/// An output directory being written; see the module documentation.
#[derive(Debug)]
pub struct OutputDir {
    dir: PathBuf,
    command: String,
    files: Mutex<Files>,
    /// The directory, opened to hold its lock ([`lock_dir`]) until the
    /// manifest is complete (or the output is dropped unfinished).
    _lock: Option<std::fs::File>,
}

/// The files of an [`OutputDir`] being written.
#[derive(Debug)]
struct Files {
    /// Written (or adopted): the complete manifest's list.
    written: Vec<String>,
    /// Listed in the incomplete manifest: the names the command may write
    /// and every file created since.
    listed: Vec<String>,
}

/// An incomplete manifest listing `names` (sizes 0: not written yet, or
/// files of an earlier output still to be removed).
fn listing<'a>(command: &str, names: impl IntoIterator<Item = &'a String>) -> Manifest {
    Manifest {
        command: command.to_string(),
        complete: false,
        files: names
            .into_iter()
            .filter(|n| n.as_str() != MANIFEST)
            .map(|n| ManifestFile {
                path: n.clone(),
                bytes: 0,
            })
            .collect(),
    }
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |e| Error::Io {
        path: path.display().to_string(),
        source: e,
    }
}

/// Whether `rel` is a plain relative path inside a directory (no root, no
/// `..`), as manifest entries must be.
fn is_inside(rel: &str) -> bool {
    !rel.is_empty()
        && Path::new(rel)
            .components()
            .all(|c| matches!(c, Component::Normal(_)))
}

/// Reads a directory's manifest; None if it is absent or does not parse.
pub fn read_manifest(dir: &Path) -> Option<Manifest> {
    let text = std::fs::read_to_string(dir.join(MANIFEST)).ok()?;
    serde_json::from_str(&text).ok()
}

/// Checks that `dir` holds a whole output of one of `commands`: its manifest
/// parses, says complete, names one of them, lists every file of `required`
/// and every listed file has the listed size. The error says what is wrong.
pub fn check_whole(
    dir: &Path,
    commands: &[&str],
    required: &[&str],
) -> std::result::Result<Manifest, String> {
    let path = dir.join(MANIFEST);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        format!("no readable {MANIFEST} ({e}): the output was not finished (interrupted, a full disk, or written by an armctl without manifests); write it again")
    })?;
    let manifest: Manifest = serde_json::from_str(&text).map_err(|e| {
        format!("{MANIFEST} does not parse ({e}): the output was not finished; write it again")
    })?;
    if !manifest.complete {
        return Err(format!(
            "{MANIFEST} says the output is incomplete (interrupted or failed); write it again"
        ));
    }
    if !commands.contains(&manifest.command.as_str()) {
        return Err(format!(
            "{MANIFEST} says it was written by `armctl {}`, not by {}",
            manifest.command,
            commands
                .iter()
                .map(|c| format!("`armctl {c}`"))
                .collect::<Vec<_>>()
                .join(" or ")
        ));
    }
    for name in required {
        if !manifest.files.iter().any(|f| f.path == *name) {
            return Err(format!("{MANIFEST} does not list {name}"));
        }
    }
    for f in &manifest.files {
        if !is_inside(&f.path) {
            return Err(format!(
                "{MANIFEST} lists `{}`, which is not a path inside the directory",
                f.path
            ));
        }
        let found = std::fs::metadata(dir.join(&f.path)).map(|m| m.len());
        match found {
            Ok(n) if n == f.bytes => {}
            Ok(n) => {
                return Err(format!(
                    "{} has {n} bytes where {MANIFEST} says {} (changed or cut short since it was written)",
                    f.path, f.bytes
                ))
            }
            Err(e) => return Err(format!("{} is listed in {MANIFEST} but {e}", f.path)),
        }
    }
    Ok(manifest)
}

/// Every name an armctl command writes into its output directory (beside
/// the manifest): `run`'s, `sweep`'s and `merge`'s, `compare`'s, `tune`'s
/// and `reproduce`'s `report.md`. Removed where the old manifest says an
/// output was not finished (or does not parse): the unfinished command may
/// be another one, and a manifest written before manifests listed every
/// file ahead of it (or cut by a kill) does not say which files it left.
pub fn every_command_file() -> Vec<String> {
    let mut names: Vec<String> = crate::RUN_FILES.iter().map(|s| s.to_string()).collect();
    names.extend(crate::sweep::sweep_files());
    names.extend(crate::compare::compare_files());
    names.extend(crate::tune::tune_files());
    names.push("report.md".to_string());
    let mut seen = std::collections::HashSet::new();
    names.retain(|n| seen.insert(n.clone()));
    names
}

/// The old manifest of an output directory, as [`OutputDir::begin`] finds
/// it.
#[derive(Debug)]
enum Old {
    /// No `manifest.json` (or one that is a directory).
    Absent,
    /// A `manifest.json` that cannot be read or does not parse: cut short
    /// by a kill while it was rewritten.
    Unreadable,
    /// The manifest.
    Read(Manifest),
}

fn read_old(dir: &Path) -> Old {
    let path = dir.join(MANIFEST);
    match std::fs::symlink_metadata(&path) {
        Err(_) => return Old::Absent,
        Ok(m) if m.is_dir() => return Old::Absent,
        Ok(_) => {}
    }
    match std::fs::read_to_string(&path) {
        Ok(text) => match serde_json::from_str(&text) {
            Ok(m) => Old::Read(m),
            Err(_) if is_cut_manifest(&text) => Old::Unreadable,
            // Another program's `manifest.json` (a web app's, say): nothing
            // says an armctl output is there, so only the command's own
            // names go, not every name some armctl command writes (a
            // user's `report.md` beside it stays).
            Err(_) => Old::Absent,
        },
        Err(_) => Old::Unreadable,
    }
}

/// Whether `text` is an armctl manifest cut short by a kill while it was
/// written ([`write_manifest`]): empty, or a beginning of its JSON (its
/// first key `command`; compared without white space).
fn is_cut_manifest(text: &str) -> bool {
    const HEAD: &str = "{\"command\":\"";
    let compact: String = text.chars().filter(|c| !c.is_whitespace()).collect();
    compact.starts_with(HEAD) || HEAD.starts_with(&compact)
}

/// Why a file is among those an output replaces (for the refusal of an
/// input among them).
#[derive(Debug, Clone, PartialEq)]
enum Why {
    /// One of the names the command writes.
    Owned,
    /// Listed in the old manifest (of `command`; `complete` as it says), or
    /// in the manifest of a part of that output in a subdirectory.
    Listed { command: String, complete: bool },
    /// A name some armctl command writes, where the old manifest says
    /// incomplete (of `command`) or does not parse (None).
    Unfinished { command: Option<String> },
}

/// A file an output replaces.
#[derive(Debug, Clone)]
struct Stale {
    /// Relative to the directory.
    name: String,
    why: Why,
}

/// The files listed in the manifest `rel` (relative to `dir`: a part's,
/// `compare/manifest.json`), prefixed with its directory, and those of the
/// parts it lists in turn (a few levels at most).
fn part_files(dir: &Path, rel: &str, depth: usize, out: &mut Vec<String>) {
    let Some(sub) = Path::new(rel)
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
    else {
        return;
    };
    if depth == 0 {
        return;
    }
    let Old::Read(m) = read_old(&dir.join(sub)) else {
        return;
    };
    let sub = sub.to_string_lossy().replace('\\', "/");
    for f in m.files.iter().filter(|f| is_inside(&f.path)) {
        let name = format!("{sub}/{}", f.path);
        if f.path.ends_with(MANIFEST) {
            part_files(dir, &name, depth - 1, out);
        }
        out.push(name);
    }
}

/// The files an output replaces: the names the command writes, those the
/// old manifest lists (and the manifests of parts it lists: theirs), where
/// the old manifest is not a complete one every name any armctl command
/// writes, and the manifest.
fn stale_files(dir: &Path, old: &Old, owned: &[String]) -> Vec<Stale> {
    let mut stale: Vec<Stale> = Vec::new();
    let mut add = |name: String, why: &Why| {
        if is_inside(&name) && name != MANIFEST && !stale.iter().any(|s| s.name == name) {
            stale.push(Stale {
                name,
                why: why.clone(),
            });
        }
    };
    for name in owned {
        add(name.clone(), &Why::Owned);
    }
    let unfinished = match old {
        Old::Absent => None,
        Old::Unreadable => Some(Why::Unfinished { command: None }),
        Old::Read(m) => {
            let why = Why::Listed {
                command: m.command.clone(),
                complete: m.complete,
            };
            for f in m.files.iter().filter(|f| is_inside(&f.path)) {
                let mut parts = Vec::new();
                if f.path.ends_with(MANIFEST) {
                    part_files(dir, &f.path, 4, &mut parts);
                }
                for name in parts {
                    add(name, &why);
                }
                add(f.path.clone(), &why);
            }
            (!m.complete).then(|| Why::Unfinished {
                command: Some(m.command.clone()),
            })
        }
    };
    if let Some(why) = unfinished {
        for name in every_command_file() {
            add(name, &why);
        }
    }
    stale.push(Stale {
        name: MANIFEST.to_string(),
        why: Why::Owned,
    });
    stale
}

/// Refuses (a bad-input error) an output into `dir` that would remove or
/// replace one of `inputs`.
///
/// An input is found by its path (symbolic links resolved) and by its
/// identity, device and inode number: a path misses the same file reached
/// through a bind mount (`mount --bind SRC DIR`: `DIR/scenario.toml` is
/// `SRC/scenario.toml` under another path) or a hard link.
fn refuse_inputs(dir: &Path, command: &str, stale: &[Stale], inputs: &[&Path]) -> Result<()> {
    let inputs: Vec<(&Path, PathBuf, Option<FileId>)> = inputs
        .iter()
        .filter_map(|p| Some((*p, p.canonicalize().ok()?, file_id(p))))
        .collect();
    if inputs.is_empty() {
        return Ok(());
    }
    for Stale { name, why } in stale {
        let path = dir.join(name);
        let Ok(target) = path.canonicalize() else {
            continue;
        };
        let id = file_id(&path);
        let found = inputs
            .iter()
            .find(|(_, c, i)| *c == target || (i.is_some() && *i == id));
        if let Some((given, _, _)) = found {
            let why = match why {
                Why::Owned => format!("one of the files `armctl {command}` writes there"),
                Why::Listed { command, complete } => format!(
                    "listed in its {MANIFEST} as a file of {} `armctl {command}` output, which is removed first",
                    if *complete { "the earlier" } else { "an unfinished" }
                ),
                Why::Unfinished { command } => format!(
                    "a name armctl commands write, and its {MANIFEST} {}, so whatever of those names is there is removed first",
                    match command {
                        Some(c) => format!("says an `armctl {c}` output there was not finished"),
                        None => "does not parse (a write cut short)".to_string(),
                    }
                ),
            };
            return Err(Error::Input {
                file: given.display().to_string(),
                message: format!(
                    "--out {} would overwrite this input file ({name} is {why}); give another output directory",
                    dir.display()
                ),
            });
        }
    }
    Ok(())
}

/// Refuses (a bad-input error) writing or removing `rel` inside `dir` where
/// a directory between the two (`runs` of `runs/pd/trajectory.csv`) is a
/// symbolic link: following it would write (or remove) files outside the
/// output directory. The file's own name may be a link (it is replaced:
/// the link goes, not what it points to), and so may `dir` itself (the
/// user's path to the output directory).
fn refuse_linked(dir: &Path, rel: &str) -> Result<()> {
    let components: Vec<Component> = Path::new(rel).components().collect();
    let mut path = dir.to_path_buf();
    for c in &components[..components.len().saturating_sub(1)] {
        path.push(c);
        match std::fs::symlink_metadata(&path) {
            Ok(m) if m.file_type().is_symlink() => {
                let target = match std::fs::read_link(&path) {
                    Ok(t) => format!(" to {}", echo(&t.display().to_string())),
                    Err(_) => String::new(),
                };
                return Err(Error::Input {
                    file: echo(&path.display().to_string()),
                    message: format!(
                        "a symbolic link{target} inside the output directory {}, where armctl writes (or removes) {}: armctl never writes, makes directories or removes files through a link inside its output directory (it would touch files outside it); remove the link (what it points to stays) or give another output directory",
                        echo(&dir.display().to_string()),
                        echo(rel)
                    ),
                });
            }
            Ok(_) => {}
            // Absent (made by armctl, as a directory, with all below it),
            // or not a directory (creating the file fails, naming it).
            Err(_) => break,
        }
    }
    Ok(())
}

/// [`refuse_linked`] for every file an output replaces.
fn refuse_links(dir: &Path, stale: &[Stale]) -> Result<()> {
    stale.iter().try_for_each(|s| refuse_linked(dir, &s.name))
}

/// A scenario's input files, for [`OutputDir::begin`]'s `inputs`: `file`
/// (the scenario as given) and the URDF it reads (`plant.urdf`, its
/// absolute path once the scenario is loaded), if any.
pub fn scenario_inputs<'a>(
    file: &'a Path,
    scenario: &'a armctl::scenario::Scenario,
) -> Vec<&'a Path> {
    let mut inputs = vec![file];
    inputs.extend(scenario.spec.plant.urdf.as_deref().map(Path::new));
    inputs
}

/// Takes the exclusive advisory lock (`flock`) of the output directory
/// `dir`, on the directory itself opened read-only: no lock file, so none
/// can be left behind, and the lock goes with the process however it ends.
/// A bad-input error if another process holds it (another armctl writing
/// there). None (no lock) where the directory cannot be opened or its file
/// system has no locks (`flock` failing otherwise than busy: some network
/// file systems), as before locks were taken.
fn lock_dir(dir: &Path) -> Result<Option<std::fs::File>> {
    let Ok(handle) = std::fs::File::open(dir) else {
        return Ok(None);
    };
    match handle.try_lock() {
        Ok(()) => Ok(Some(handle)),
        Err(std::fs::TryLockError::WouldBlock) => Err(Error::Input {
            file: dir.display().to_string(),
            message: "another armctl process is writing into this directory (it holds its \
                      lock); wait for it to end, or give another output directory"
                .to_string(),
        }),
        Err(std::fs::TryLockError::Error(_)) => Ok(None),
    }
}

/// A file's identity: its device and inode number (Unix; None elsewhere,
/// where only paths are compared).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct FileId {
    dev: u64,
    ino: u64,
}

/// The identity of the file at `path` (symbolic links followed).
fn file_id(path: &Path) -> Option<FileId> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        let m = std::fs::metadata(path).ok()?;
        Some(FileId {
            dev: m.dev(),
            ino: m.ino(),
        })
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        None
    }
}

/// The bad-input error of an output directory `dir` the system refuses as
/// a path ([`armctl::input::is_path_error`]: too long, a loop of symbolic
/// links, permission denied, read-only), the path shortened; any other
/// error (a full disk, an I/O error) as it is.
fn out_path(dir: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |e| {
        if armctl::input::is_path_error(&e) {
            Error::Input {
                file: echo(&dir.display().to_string()),
                message: format!(
                    "cannot be used as the output directory: {e}; give another output directory"
                ),
            }
        } else {
            io(dir)(e)
        }
    }
}

/// The longest file name (bytes) of Linux's file systems (NAME_MAX).
const NAME_MAX: usize = 255;

/// Refuses (a bad-input error) an output directory `dir` that exists as
/// something else than a directory (a regular file), or below one, or whose
/// path the system refuses ([`out_path`]), before anything is touched.
fn refuse_non_directory(dir: &Path) -> Result<()> {
    // A name longer than NAME_MAX (255 bytes on Linux's file systems)
    // below a directory still to be made: the system says so only once the
    // directories above it are made, after the command has computed.
    if let Some(c) = dir.components().find(|c| c.as_os_str().len() > NAME_MAX) {
        return Err(Error::Input {
            file: echo(&dir.display().to_string()),
            message: format!(
                "cannot be used as the output directory: File name too long (its component {} is {} bytes, more than the {NAME_MAX} a file name can have); give another output directory",
                echo(&c.as_os_str().to_string_lossy()),
                c.as_os_str().len()
            ),
        });
    }
    let mut existing = None;
    for a in dir.ancestors().filter(|a| !a.as_os_str().is_empty()) {
        match std::fs::metadata(a) {
            Ok(m) => {
                existing = Some((a, m));
                break;
            }
            // A symbolic link to nothing: creating the directory would fail
            // ("File exists", after the command has computed).
            Err(e)
                if e.kind() == std::io::ErrorKind::NotFound
                    && std::fs::symlink_metadata(a).is_ok_and(|m| m.file_type().is_symlink()) =>
            {
                let target = std::fs::read_link(a)
                    .map(|t| echo(&t.display().to_string()))
                    .unwrap_or_default();
                return Err(Error::Input {
                    file: echo(&a.display().to_string()),
                    message: format!(
                        "a symbolic link to {target}, which does not exist: armctl makes no directory through a dangling link; make {target} first or give another output directory"
                    ),
                });
            }
            // Made by the command (and its parents); or below a file,
            // which an ancestor's turn names.
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory
                ) =>
            {
                continue
            }
            Err(e) if armctl::input::is_path_error(&e) => return Err(out_path(dir)(e)),
            Err(_) => continue,
        }
    }
    match existing {
        Some((a, m)) if !m.is_dir() => Err(Error::Input {
            file: a.display().to_string(),
            message: if a == dir {
                "not a directory (a file is there), so no output can be written into it; give another output directory"
                    .to_string()
            } else {
                format!(
                    "not a directory, so the output directory {} cannot be made in it; give another",
                    dir.display()
                )
            },
        }),
        _ => Ok(()),
    }
}

/// What [`OutputDir::begin`] checks first, without touching anything: that
/// `dir` is not a prepared Slurm sweep's directory, that writing
/// `command`'s output into it would not replace one of `inputs`, and that
/// no other process is writing there (its lock is free now; begin takes
/// it). For commands that compute for a while before they write.
pub fn check_inputs(dir: &Path, command: &str, owned: &[String], inputs: &[&Path]) -> Result<()> {
    refuse_non_directory(dir)?;
    crate::slurm::refuse_prepared(dir, command)?;
    let old = read_old(dir);
    let stale = stale_files(dir, &old, owned);
    refuse_links(dir, &stale)?;
    refuse_inputs(dir, command, &stale, inputs)?;
    // Released at once: a probe, so that a second writer is refused before
    // it computes rather than when it would begin writing.
    lock_dir(dir).map(drop)
}

/// Creates `path` as a new file: an existing one is unlinked first rather
/// than truncated. The same as `File::create` for a reader (a kill between
/// the two leaves no file where truncation would leave an empty one), but
/// much faster where a file is written again: ext4 (`auto_da_alloc`, on by
/// default) starts writing a file truncated to zero back to disk when it is
/// closed, and truncating it again waits for that write, 2-13 ms a time on
/// this project's machines, three times per run for the manifest alone.
fn create_fresh(path: &Path) -> std::io::Result<std::fs::File> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if !m.is_dir() => std::fs::remove_file(path)?,
        _ => {}
    }
    std::fs::File::create(path)
}

fn write_manifest(dir: &Path, manifest: &Manifest) -> Result<()> {
    let path = dir.join(MANIFEST);
    let mut text = serde_json::to_string_pretty(manifest).expect("a manifest serialises");
    text.push('\n');
    // In place, not through a temporary file: a failure (a full disk) or a
    // kill leaves a manifest that does not parse (or none), which reads as
    // incomplete.
    create_fresh(&path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(io(&path))
}

impl OutputDir {
    /// Starts writing `command`'s output into `dir` (created if needed).
    ///
    /// `owned` are the paths (relative to `dir`) the command may write;
    /// whatever of them exists is removed, with every file the old manifest
    /// lists. `inputs` are the files the command read: if one of them is
    /// among the files that would be removed or replaced, nothing is touched
    /// and the error (a bad-input error) says so.
    ///
    /// The directory's lock (`lock_dir`) is taken before anything in it is
    /// touched and held until [`Self::finish`] has written the manifest (or
    /// the output is dropped): a second process writing into the same
    /// directory is refused (a bad-input error) and touches nothing.
    ///
    /// A prepared Slurm sweep's directory (`crate::slurm::is_prepared`) is
    /// refused (a bad-input error, nothing touched): only the merge of its
    /// own shards writes there ([`Self::begin_slurm_merge`]).
    pub fn begin(dir: &Path, command: &str, owned: &[String], inputs: &[&Path]) -> Result<Self> {
        Self::begin_in(dir, command, owned, inputs, None)
    }

    /// [`Self::begin`] for `armctl merge` of the shards of the Slurm sweep
    /// `job` into its own directory `dir` (its merge job): the one output
    /// a prepared Slurm sweep's directory takes. Refused unless `dir`'s
    /// `slurm/job.json` is `job`; the caller has checked that the inputs
    /// are `job`'s shards.
    pub fn begin_slurm_merge(
        dir: &Path,
        owned: &[String],
        inputs: &[&Path],
        job: &crate::slurm::SlurmJob,
    ) -> Result<Self> {
        Self::begin_in(dir, "merge", owned, inputs, Some(job))
    }

    fn begin_in(
        dir: &Path,
        command: &str,
        owned: &[String],
        inputs: &[&Path],
        slurm: Option<&crate::slurm::SlurmJob>,
    ) -> Result<Self> {
        let refuse_slurm = || match slurm {
            Some(job) if crate::slurm::SlurmJob::read(dir).is_ok_and(|j| j == *job) => Ok(()),
            _ => crate::slurm::refuse_prepared(dir, command),
        };
        // Refused inputs touch nothing, not even a directory created.
        refuse_non_directory(dir)?;
        refuse_slurm()?;
        let before = read_old(dir);
        let stale = stale_files(dir, &before, owned);
        refuse_links(dir, &stale)?;
        refuse_inputs(dir, command, &stale, inputs)?;
        std::fs::create_dir_all(dir).map_err(out_path(dir))?;
        let lock = lock_dir(dir)?;
        // Again under the lock: a writer that held it may have changed the
        // manifest since, or prepared a Slurm sweep there.
        refuse_slurm()?;
        let old = read_old(dir);
        let stale = stale_files(dir, &old, owned);
        refuse_links(dir, &stale)?;
        refuse_inputs(dir, command, &stale, inputs)?;
        // Incomplete from here on, before any old file goes: the manifest
        // lists every file still to be removed. The first file written
        // there: a directory the user cannot write into (or whose path
        // with a file's name is too long) is refused as the output's path.
        write_manifest(dir, &listing(command, stale.iter().map(|s| &s.name))).map_err(
            |e| match e {
                Error::Io { source, .. } if armctl::input::is_path_error(&source) => {
                    out_path(dir)(source)
                }
                e => e,
            },
        )?;
        let mut parents = Vec::new();
        for name in stale
            .iter()
            .map(|s| &s.name)
            .filter(|n| n.as_str() != MANIFEST)
        {
            let path = dir.join(name);
            match std::fs::symlink_metadata(&path) {
                Ok(m) if m.is_dir() => {
                    return Err(Error::Io {
                        path: path.display().to_string(),
                        source: std::io::Error::other(
                            "a directory where the output has a file; remove it or give another output directory",
                        ),
                    })
                }
                Ok(_) => std::fs::remove_file(&path).map_err(io(&path))?,
                Err(_) => continue,
            }
            if let Some(p) = Path::new(name).parent() {
                if !p.as_os_str().is_empty() {
                    parents.push(p.to_path_buf());
                }
            }
        }
        // Subdirectories emptied above go too (deepest first; a directory
        // that still holds anything stays).
        parents.sort_by_key(|p| std::cmp::Reverse(p.components().count()));
        for p in parents {
            let mut p = Some(p.as_path());
            while let Some(d) = p.filter(|d| !d.as_os_str().is_empty()) {
                if std::fs::remove_dir(dir.join(d)).is_err() {
                    break;
                }
                p = d.parent();
            }
        }
        // Still incomplete: it lists the names this output may write, each
        // file listed before it is created ([`Self::create`]).
        write_manifest(dir, &listing(command, owned))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            command: command.to_string(),
            files: Mutex::new(Files {
                written: Vec::new(),
                listed: owned.to_vec(),
            }),
            _lock: lock,
        })
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn record(&self, rel: &str) {
        let mut files = self.files.lock().unwrap_or_else(|e| e.into_inner());
        if !files.written.iter().any(|f| f == rel) {
            files.written.push(rel.to_string());
        }
    }

    /// Lists `rel` in the incomplete manifest (rewritten if it did not list
    /// it yet) before the file is created, so that whatever a kill leaves
    /// is listed there and goes when the next output begins.
    fn list(&self, rel: &str) -> Result<()> {
        let mut files = self.files.lock().unwrap_or_else(|e| e.into_inner());
        if files.listed.iter().any(|f| f == rel) {
            return Ok(());
        }
        files.listed.push(rel.to_string());
        // Under the lock: the manifests of two threads' files are not
        // written at once.
        write_manifest(&self.dir, &listing(&self.command, &files.listed))
    }

    /// Lists in the incomplete manifest the manifest of a part of this
    /// output to be written into the subdirectory `sub` by an output of
    /// its own (such as `reproduce`'s comparisons), before that output
    /// begins: a kill while it is written leaves its files listed in its
    /// manifest, which the next output here reads. [`Self::adopt`] lists
    /// them in this manifest once the part is finished.
    pub fn part(&self, sub: &str) -> Result<()> {
        let rel = format!("{sub}/{MANIFEST}");
        refuse_linked(&self.dir, &rel)?;
        self.list(&rel)
    }

    /// Creates `rel` (a new file in place of any old one) for writing as it
    /// grows, and lists it in the manifest (in the incomplete one first,
    /// before the file is created). The caller removes it (or lets
    /// [`Self::finish`] not be reached) if writing fails.
    pub fn create(&self, rel: &str) -> Result<std::fs::File> {
        debug_assert!(is_inside(rel), "{rel}");
        // Before anything is made: a name not known at begin (a file listed
        // since) below a link inside the directory is refused.
        refuse_linked(&self.dir, rel)?;
        let path = self.dir.join(rel);
        if let Some(p) = path.parent() {
            std::fs::create_dir_all(p).map_err(io(p))?;
        }
        self.list(rel)?;
        let file = create_fresh(&path).map_err(io(&path))?;
        self.record(rel);
        Ok(file)
    }

    /// Writes `bytes` to `rel` (creating subdirectories), and lists it in the
    /// manifest. If writing fails, the partial file is removed.
    pub fn write(&self, rel: &str, bytes: &[u8]) -> Result<()> {
        let path = self.dir.join(rel);
        // Removed only if it was created: a name refused by `create` (below
        // a link) is not removed through the link either.
        let mut file = self.create(rel)?;
        let written = file.write_all(bytes).map_err(io(&path));
        if written.is_err() {
            let _ = std::fs::remove_file(&path);
        }
        written
    }

    /// Lists in this manifest the files of a finished output written into
    /// the subdirectory `sub` (a part of this output, such as `reproduce`'s
    /// comparisons).
    pub fn adopt(&self, sub: &str, part: &Manifest) {
        self.record(&format!("{sub}/{MANIFEST}"));
        for f in &part.files {
            self.record(&format!("{sub}/{}", f.path));
        }
    }

    /// Marks the output whole: the manifest, written last, lists every file
    /// with its size, sorted by path (so that the manifest of a parallel
    /// command is the same bytes whatever order its files were written in).
    pub fn finish(self) -> Result<Manifest> {
        let mut files = Vec::new();
        let mut written = self
            .files
            .into_inner()
            .unwrap_or_else(|e| e.into_inner())
            .written;
        written.sort();
        written.dedup();
        for rel in written {
            let path = self.dir.join(&rel);
            let bytes = std::fs::metadata(&path).map_err(io(&path))?.len();
            files.push(ManifestFile { path: rel, bytes });
        }
        let manifest = Manifest {
            command: self.command,
            complete: true,
            files,
        };
        write_manifest(&self.dir, &manifest)?;
        // The lock (`self._lock`) is released here, the manifest complete.
        Ok(manifest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> crate::test_dir::TestDir {
        crate::test_dir::TestDir::absent("output", name)
    }

    #[test]
    fn the_manifest_lists_files_by_path_whatever_the_order_they_came_in() {
        let d = tmp("order");
        let out = OutputDir::begin(&d, "run", &[], &[]).unwrap();
        for name in ["z.txt", "a/b.txt", "m.txt", "a/a.txt"] {
            out.write(name, name.as_bytes()).unwrap();
        }
        let m = out.finish().unwrap();
        let paths: Vec<&str> = m.files.iter().map(|f| f.path.as_str()).collect();
        assert_eq!(paths, ["a/a.txt", "a/b.txt", "m.txt", "z.txt"]);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn old_files_go_before_new_ones_come_and_the_manifest_comes_last() {
        let d = tmp("cycle");
        let owned = vec!["a.txt".to_string(), "plot.svg".to_string()];
        let out = OutputDir::begin(&d, "run", &owned, &[]).unwrap();
        out.write("a.txt", b"first").unwrap();
        out.write("plot.svg", b"<svg/>").unwrap();
        out.write("sub/deep.txt", b"x").unwrap();
        let m = out.finish().unwrap();
        assert_eq!(m.files.len(), 3);
        check_whole(&d, &["run"], &["a.txt"]).unwrap();
        std::fs::write(d.join("notes.txt"), "the user's").unwrap();
        // A second output without the plot: the old plot and the old
        // subdirectory go, the user's file stays.
        let out = OutputDir::begin(&d, "run", &owned, &[]).unwrap();
        let during = check_whole(&d, &["run"], &[]).unwrap_err();
        assert!(during.contains("incomplete"), "{during}");
        assert!(!d.join("plot.svg").exists() && !d.join("sub").exists());
        assert!(!d.join("a.txt").exists());
        out.write("a.txt", b"second").unwrap();
        out.finish().unwrap();
        assert!(d.join("notes.txt").exists());
        let m = check_whole(&d, &["run"], &["a.txt"]).unwrap();
        assert_eq!(m.files.len(), 1);
        // A file cut short (or grown) afterwards is noticed.
        std::fs::write(d.join("a.txt"), "secon").unwrap();
        let e = check_whole(&d, &["run"], &[]).unwrap_err();
        assert!(e.contains("a.txt has 5 bytes"), "{e}");
        let e = check_whole(&d, &["sweep"], &[]).unwrap_err();
        assert!(e.contains("`armctl run`"), "{e}");
    }

    #[test]
    fn one_writer_at_a_time_the_second_refused_before_it_touches_anything() {
        let d = tmp("lock");
        let first = OutputDir::begin(&d, "run", &["a.txt".to_string()], &[]).unwrap();
        first.write("a.txt", b"first").unwrap();
        // A second writer (another open of the directory, as another
        // process's) is refused, by check_inputs as by begin.
        let e = check_inputs(&d, "sweep", &["a.txt".to_string()], &[]).unwrap_err();
        assert!(e.is_bad_input(), "{e}");
        let e = OutputDir::begin(&d, "sweep", &["a.txt".to_string()], &[]).unwrap_err();
        assert!(e.is_bad_input(), "{e}");
        assert!(
            e.to_string().contains("another armctl process is writing"),
            "{e}"
        );
        assert_eq!(std::fs::read(d.join("a.txt")).unwrap(), b"first");
        // The first output is whole; after it the lock is free.
        first.finish().unwrap();
        check_whole(&d, &["run"], &["a.txt"]).unwrap();
        check_inputs(&d, "sweep", &[], &[]).unwrap();
        OutputDir::begin(&d, "sweep", &[], &[])
            .unwrap()
            .finish()
            .unwrap();
        // Dropped unfinished (an error on the way), the lock goes too.
        drop(OutputDir::begin(&d, "run", &[], &[]).unwrap());
        OutputDir::begin(&d, "run", &[], &[]).unwrap();
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn an_input_among_the_outputs_is_refused_and_nothing_is_touched() {
        let d = tmp("input");
        std::fs::create_dir_all(&d).unwrap();
        let input = d.join("scenario.toml");
        std::fs::write(&input, "duration = 1.0").unwrap();
        std::fs::write(d.join("summary.json"), "{}").unwrap();
        let owned = vec!["scenario.toml".to_string(), "summary.json".to_string()];
        let e = OutputDir::begin(&d, "run", &owned, &[input.as_path()]).unwrap_err();
        assert!(e.is_bad_input());
        assert!(e.to_string().contains("would overwrite"), "{e}");
        assert!(d.join("summary.json").exists() && !d.join(MANIFEST).exists());
        assert_eq!(std::fs::read_to_string(&input).unwrap(), "duration = 1.0");
    }

    #[test]
    fn an_input_reached_by_another_path_to_the_same_file_is_refused() {
        // The same file under two paths that canonicalize differently: a
        // hard link here, as a bind mount (which a test cannot make without
        // privileges) gives; device and inode tell them apart.
        let d = tmp("same-file");
        let src = d.join("src");
        let out = d.join("out");
        std::fs::create_dir_all(&src).unwrap();
        std::fs::create_dir_all(&out).unwrap();
        let input = src.join("scenario.toml");
        std::fs::write(&input, "# mine\nduration = 1.0").unwrap();
        std::fs::hard_link(&input, out.join("scenario.toml")).unwrap();
        assert_ne!(
            input.canonicalize().unwrap(),
            out.join("scenario.toml").canonicalize().unwrap()
        );
        let owned = vec!["scenario.toml".to_string()];
        let e = check_inputs(&out, "run", &owned, &[input.as_path()]).unwrap_err();
        assert!(e.to_string().contains("would overwrite"), "{e}");
        let e = OutputDir::begin(&out, "run", &owned, &[input.as_path()]).unwrap_err();
        assert!(
            e.is_bad_input() && e.to_string().contains("would overwrite"),
            "{e}"
        );
        assert!(out.join("scenario.toml").exists() && !out.join(MANIFEST).exists());
        // Another file of the same content is not the input.
        std::fs::remove_file(out.join("scenario.toml")).unwrap();
        std::fs::copy(&input, out.join("scenario.toml")).unwrap();
        OutputDir::begin(&out, "run", &owned, &[input.as_path()]).unwrap();
        assert_eq!(
            std::fs::read_to_string(&input).unwrap(),
            "# mine\nduration = 1.0"
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn an_output_directory_that_is_a_file_is_refused_naming_it() {
        let f = tmp("a-file");
        std::fs::write(&f, "keep").unwrap();
        for dir in [f.to_path_buf(), f.join("sub")] {
            let e = check_inputs(&dir, "run", &[], &[]).unwrap_err();
            assert!(e.is_bad_input(), "{e}");
            let e = OutputDir::begin(&dir, "run", &[], &[]).unwrap_err();
            assert!(e.is_bad_input(), "{e}");
            let e = e.to_string();
            assert!(
                e.starts_with(&format!("{}: not a directory", f.display())),
                "{e}"
            );
        }
        assert_eq!(std::fs::read_to_string(&f).unwrap(), "keep");
        let _ = std::fs::remove_file(&f);
    }

    /// The names under `dir` (files, `/`-separated, sorted).
    fn files_under(dir: &Path) -> Vec<String> {
        fn walk(root: &Path, dir: &Path, out: &mut Vec<String>) {
            for e in std::fs::read_dir(dir).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    walk(root, &p, out);
                } else {
                    let rel = p.strip_prefix(root).unwrap();
                    out.push(rel.to_string_lossy().replace('\\', "/"));
                }
            }
        }
        let mut out = Vec::new();
        walk(dir, dir, &mut out);
        out.sort();
        out
    }

    fn owned(names: &[&str]) -> Vec<String> {
        names.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn an_unfinished_output_lists_every_file_before_it_is_created() {
        let d = tmp("listed-first");
        let out = OutputDir::begin(&d, "run", &owned(&crate::RUN_FILES), &[]).unwrap();
        let m = read_manifest(&d).unwrap();
        assert!(!m.complete);
        let listed: Vec<&str> = m.files.iter().map(|f| f.path.as_str()).collect();
        assert_eq!(
            listed,
            crate::RUN_FILES,
            "the names it writes, before any file"
        );
        out.write("trajectory.csv", b"t\n0\n").unwrap();
        // A name the command did not give is listed before it is created.
        out.write("extra/late.txt", b"x").unwrap();
        let m = read_manifest(&d).unwrap();
        assert!(!m.complete);
        assert!(m.files.iter().any(|f| f.path == "extra/late.txt"), "{m:?}");
        // A kill here (dropped unfinished): the next output, of another
        // command, removes every file the unfinished one left.
        drop(out);
        std::fs::write(d.join("notes.txt"), "the user's").unwrap();
        let next = OutputDir::begin(&d, "sweep", &crate::sweep::sweep_files(), &[]).unwrap();
        next.write("runs.csv", b"index\n").unwrap();
        next.finish().unwrap();
        assert_eq!(files_under(&d), ["manifest.json", "notes.txt", "runs.csv"]);
        // The complete manifest lists what was written, no more.
        let m = check_whole(&d, &["sweep"], &["runs.csv"]).unwrap();
        assert_eq!(m.files.len(), 1);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn an_unfinished_manifest_listing_nothing_or_cut_short_leaves_no_armctl_file() {
        // As an armctl that did not list files ahead left a killed run (and
        // a killed sweep), and as a kill while the manifest was rewritten
        // leaves it (cut short): every name an armctl command writes goes,
        // the user's files stay.
        let killed_run = ["trajectory.csv", "scenario.toml"];
        let killed_sweep = ["runs.csv", "sweep.json", "report.md"];
        let cases: [(&str, &[&str], &str, Vec<String>); 4] = [
            (
                r#"{"command":"run","complete":false,"files":[]}"#,
                &killed_run,
                "sweep",
                crate::sweep::sweep_files(),
            ),
            (
                r#"{"command":"sweep","complete":false,"files":[]}"#,
                &killed_sweep,
                "run",
                owned(&crate::RUN_FILES),
            ),
            (
                r#"{"command":"run","comp"#,
                &killed_run,
                "compare",
                crate::compare::compare_files(),
            ),
            ("", &killed_sweep, "tune", crate::tune::tune_files()),
        ];
        for (k, (manifest, left, command, names)) in cases.into_iter().enumerate() {
            let d = tmp(&format!("unfinished-{k}"));
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join(MANIFEST), manifest).unwrap();
            for f in left {
                std::fs::write(d.join(f), "left by a kill").unwrap();
            }
            std::fs::write(d.join("notes.txt"), "the user's").unwrap();
            OutputDir::begin(&d, command, &names, &[])
                .unwrap()
                .finish()
                .unwrap();
            assert_eq!(
                files_under(&d),
                ["manifest.json", "notes.txt"],
                "{manifest}"
            );
            // A complete manifest listing nothing: its other files are not
            // armctl's, and stay.
            std::fs::write(d.join("runs.csv"), "mine").unwrap();
            OutputDir::begin(&d, "run", &owned(&crate::RUN_FILES), &[])
                .unwrap()
                .finish()
                .unwrap();
            assert_eq!(files_under(&d), ["manifest.json", "notes.txt", "runs.csv"]);
            let _ = std::fs::remove_dir_all(&d);
        }
    }

    #[test]
    #[cfg(unix)]
    fn an_output_through_a_dangling_symbolic_link_is_refused_naming_it() {
        // Was "File exists (os error 17)", exit 1, after the run.
        let d = tmp("dangling");
        std::fs::create_dir_all(&d).unwrap();
        let link = d.join("out");
        std::os::unix::fs::symlink(d.join("nowhere"), &link).unwrap();
        for dir in [link.clone(), link.join("below")] {
            let e = OutputDir::begin(&dir, "run", &owned(&crate::RUN_FILES), &[]).unwrap_err();
            assert!(e.is_bad_input(), "{e}");
            let m = e.to_string();
            assert!(
                m.contains("a symbolic link to") && m.contains("nowhere"),
                "{m}"
            );
            assert!(!d.join("nowhere").exists());
        }
        let _ = std::fs::remove_dir_all(&d);
    }

    /// `elsewhere/pd/trajectory.csv` and `elsewhere/pd/notes.txt`: the
    /// user's files outside an output directory `d/out`, whose `runs` is a
    /// symbolic link to `elsewhere`.
    #[cfg(unix)]
    fn linked_runs(d: &Path) -> (PathBuf, PathBuf) {
        let out = d.join("out");
        let elsewhere = d.join("elsewhere");
        std::fs::create_dir_all(elsewhere.join("pd")).unwrap();
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(elsewhere.join("pd/trajectory.csv"), "user data").unwrap();
        std::fs::write(elsewhere.join("pd/notes.txt"), "keep").unwrap();
        std::os::unix::fs::symlink("../elsewhere", out.join("runs")).unwrap();
        (out, elsewhere)
    }

    #[cfg(unix)]
    fn untouched(elsewhere: &Path) {
        assert_eq!(
            files_under(elsewhere),
            ["pd/notes.txt", "pd/trajectory.csv"]
        );
        assert_eq!(
            std::fs::read(elsewhere.join("pd/trajectory.csv")).unwrap(),
            b"user data"
        );
        assert_eq!(
            std::fs::read(elsewhere.join("pd/notes.txt")).unwrap(),
            b"keep"
        );
    }

    #[cfg(unix)]
    fn is_link_refusal(e: &Error, link: &Path) {
        assert!(e.is_bad_input(), "{e}");
        let m = e.to_string();
        assert!(
            m.starts_with(&format!(
                "{}: a symbolic link to ../elsewhere inside the output directory",
                link.display()
            )),
            "{m}"
        );
        assert!(m.contains("remove the link"), "{m}");
    }

    #[test]
    #[cfg(unix)]
    fn a_link_below_the_output_directory_is_refused_before_anything_is_touched() {
        // Was followed: compare overwrote elsewhere/pd/trajectory.csv and
        // made elsewhere/ctc.
        let d = tmp("linked-owned");
        let (out, elsewhere) = linked_runs(&d);
        let names = crate::compare::compare_files();
        let e = check_inputs(&out, "compare", &names, &[]).unwrap_err();
        is_link_refusal(&e, &out.join("runs"));
        let e = OutputDir::begin(&out, "compare", &names, &[]).unwrap_err();
        is_link_refusal(&e, &out.join("runs"));
        assert!(!out.join(MANIFEST).exists());
        untouched(&elsewhere);
        // A command that writes nothing below it is not refused.
        OutputDir::begin(&out, "run", &owned(&crate::RUN_FILES), &[])
            .unwrap()
            .finish()
            .unwrap();
        untouched(&elsewhere);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    #[cfg(unix)]
    fn the_cleanup_of_an_earlier_output_removes_nothing_through_a_link() {
        // An unfinished output (every name any command writes goes, with
        // compare's runs/*/trajectory.csv) and a complete one listing
        // runs/pd/trajectory.csv: both refused, the files outside stay.
        let manifests = [
            r#"{"command": "compare", "complete": false, "files": []}"#,
            r#"{"command": "compare", "complete": true, "files": [{"path": "runs/pd/trajectory.csv", "bytes": 9}]}"#,
            r#"{"command": "run", "comp"#,
        ];
        for (k, manifest) in manifests.into_iter().enumerate() {
            let d = tmp(&format!("linked-stale-{k}"));
            let (out, elsewhere) = linked_runs(&d);
            std::fs::write(out.join(MANIFEST), manifest).unwrap();
            let names = owned(&crate::RUN_FILES);
            let e = check_inputs(&out, "run", &names, &[]).unwrap_err();
            is_link_refusal(&e, &out.join("runs"));
            let e = OutputDir::begin(&out, "run", &names, &[]).unwrap_err();
            is_link_refusal(&e, &out.join("runs"));
            assert_eq!(
                std::fs::read_to_string(out.join(MANIFEST)).unwrap(),
                manifest
            );
            untouched(&elsewhere);
            let _ = std::fs::remove_dir_all(&d);
        }
    }

    #[test]
    #[cfg(unix)]
    fn a_file_listed_later_below_a_link_is_refused_and_nothing_made_there() {
        let d = tmp("linked-later");
        let (out, elsewhere) = linked_runs(&d);
        let dir = OutputDir::begin(&out, "reproduce", &owned(&["report.md"]), &[]).unwrap();
        for rel in ["runs/pd/trajectory.csv", "runs/ctc/trajectory.csv"] {
            let e = dir.write(rel, b"x").unwrap_err();
            is_link_refusal(&e, &out.join("runs"));
            let e = dir.create(rel).unwrap_err();
            is_link_refusal(&e, &out.join("runs"));
        }
        let e = dir.part("runs/pd").unwrap_err();
        is_link_refusal(&e, &out.join("runs"));
        untouched(&elsewhere);
        let m = read_manifest(&out).unwrap();
        assert!(
            !m.files.iter().any(|f| f.path.starts_with("runs/")),
            "{m:?}"
        );
        // The rest of the output is written.
        dir.write("report.md", b"#").unwrap();
        dir.finish().unwrap();
        untouched(&elsewhere);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    #[cfg(unix)]
    fn the_output_directory_may_be_a_link_and_a_linked_file_is_replaced_not_followed() {
        let d = tmp("linked-top");
        let real = d.join("real");
        std::fs::create_dir_all(&real).unwrap();
        let top = d.join("top");
        std::os::unix::fs::symlink("real", &top).unwrap();
        let victim = d.join("victim.txt");
        std::fs::write(&victim, "keep").unwrap();
        std::fs::create_dir_all(real.join("sub")).unwrap();
        std::os::unix::fs::symlink(&victim, real.join("a.txt")).unwrap();
        std::os::unix::fs::symlink(&victim, real.join("sub/b.txt")).unwrap();
        let dir = OutputDir::begin(&top, "run", &owned(&["a.txt", "sub/b.txt"]), &[]).unwrap();
        dir.write("a.txt", b"new").unwrap();
        dir.write("sub/b.txt", b"new").unwrap();
        dir.finish().unwrap();
        check_whole(&top, &["run"], &["a.txt", "sub/b.txt"]).unwrap();
        assert!(!std::fs::symlink_metadata(real.join("a.txt"))
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read(real.join("sub/b.txt")).unwrap(), b"new");
        assert_eq!(std::fs::read(&victim).unwrap(), b"keep");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn another_programs_manifest_is_replaced_but_armctl_names_beside_it_stay() {
        // A directory of the user's with a web app's manifest.json: not an
        // unfinished armctl output, so only the command's own names go.
        let d = tmp("foreign-manifest");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join(MANIFEST), r#"{"name": "my app", "version": 2}"#).unwrap();
        std::fs::write(d.join("report.md"), "the user's").unwrap();
        std::fs::write(d.join("summary.json"), "a run's name").unwrap();
        OutputDir::begin(&d, "compare", &crate::compare::compare_files(), &[])
            .unwrap()
            .finish()
            .unwrap();
        assert_eq!(
            files_under(&d),
            ["manifest.json", "report.md", "summary.json"]
        );
        assert!(is_cut_manifest(""));
        assert!(is_cut_manifest("{\n  \"comm"));
        assert!(is_cut_manifest("{\n  \"command\": \"run\",\n  \"comp"));
        assert!(!is_cut_manifest(r#"{"name": "my app"}"#));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_part_killed_while_it_is_written_leaves_its_files_known() {
        // `reproduce`: a comparison written into `compare/` as its own
        // output, killed half way, and the whole output with it.
        let d = tmp("part");
        let whole = OutputDir::begin(&d, "reproduce", &owned(&["report.md"]), &[]).unwrap();
        whole.write("runs/a/trajectory.csv", b"t\n").unwrap();
        whole.part("compare").unwrap();
        let part = OutputDir::begin(
            &d.join("compare"),
            "compare",
            &crate::compare::compare_files(),
            &[],
        )
        .unwrap();
        part.write("comparison.csv", b"x").unwrap();
        part.write("runs/pd/trajectory.csv", b"x").unwrap();
        drop(part);
        drop(whole);
        let again = OutputDir::begin(&d, "reproduce", &owned(&["report.md"]), &[]).unwrap();
        again.write("report.md", b"#").unwrap();
        again.finish().unwrap();
        assert_eq!(files_under(&d), ["manifest.json", "report.md"]);
        assert!(!d.join("compare").exists() && !d.join("runs").exists());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn an_input_listed_in_the_old_manifest_is_refused_saying_so() {
        let d = tmp("listed-input");
        let tune = OutputDir::begin(&d, "tune", &[], &[]).unwrap();
        tune.write("tuned/pd.toml", b"duration = 1.0").unwrap();
        tune.finish().unwrap();
        let input = d.join("tuned/pd.toml");
        let e = OutputDir::begin(&d, "run", &owned(&crate::RUN_FILES), &[input.as_path()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("tuned/pd.toml is listed in its manifest.json as a file of the earlier `armctl tune` output"),
            "{e}"
        );
        assert!(!e.contains("`armctl run` writes"), "{e}");
        // Unfinished: said so.
        std::fs::write(
            d.join(MANIFEST),
            r#"{"command":"tune","complete":false,"files":[]}"#,
        )
        .unwrap();
        let e = check_inputs(&d, "run", &owned(&crate::RUN_FILES), &[input.as_path()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("manifest.json says an `armctl tune` output there was not finished"),
            "{e}"
        );
        assert_eq!(std::fs::read(&input).unwrap(), b"duration = 1.0");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn manifests_naming_paths_outside_are_not_followed() {
        let d = tmp("outside");
        std::fs::create_dir_all(&d).unwrap();
        let victim = tmp("victim");
        std::fs::write(&victim, "keep").unwrap();
        let m = Manifest {
            command: "run".into(),
            complete: true,
            files: vec![ManifestFile {
                path: format!("../{}", victim.file_name().unwrap().to_string_lossy()),
                bytes: 4,
            }],
        };
        write_manifest(&d, &m).unwrap();
        assert!(check_whole(&d, &["run"], &[]).is_err());
        OutputDir::begin(&d, "run", &[], &[]).unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
        let _ = std::fs::remove_file(victim);
    }
}
