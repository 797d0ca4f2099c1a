//! The `armctl` binary: exit codes, files written, messages.

use std::path::PathBuf;
use std::process::Command;

fn armctl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_armctl"))
}

#[path = "../../armctl-report/tests/it/tmp.rs"]
mod tmp;
use tmp::TestDir;

/// `armctl-cli-PID-NAME` in the temp directory, removed when dropped.
fn tmp(name: &str) -> TestDir {
    TestDir::new("cli", name)
}

/// Runs `cmd` and checks that it exits with `code`; returns its stderr.
fn exits(code: i32, cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "{err}");
    err
}

fn write(dir: &std::path::Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// `armctl ARGS` with its files limited to `blocks` of 512 bytes (POSIX
/// `ulimit -f`): a write past the limit kills it with SIGXFSZ, as a kill
/// mid-write would; with `full_disk`, SIGXFSZ is ignored and the write fails
/// with EFBIG instead, as on a full disk.
fn armctl_limited(blocks: u64, full_disk: bool) -> Command {
    let mut c = Command::new("sh");
    let trap = if full_disk { "trap '' XFSZ; " } else { "" };
    c.arg("-c")
        .arg(format!("{trap}ulimit -f {blocks}; exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_armctl"));
    c
}

/// `armctl run FILE --out OUT --no-plots` with files limited to 1 MB
/// (2048 blocks), which `FILE`'s trajectory outgrows: the run must be
/// killed by the signal (SIGXFSZ).
fn run_killed_past_1mb(file: &std::path::Path, out: &std::path::Path) {
    let killed = armctl_limited(2048, false)
        .arg("run")
        .arg(file)
        .arg("--out")
        .arg(out)
        .arg("--no-plots")
        .output()
        .unwrap();
    assert_eq!(killed.status.code(), None, "killed by a signal");
}

fn manifest(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
}

/// The names in `dir`, sorted.
fn names(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_run_directory_is_whole_or_marked_incomplete() {
    let dir = tmp("whole");
    let short = write(
        &dir,
        "short.toml",
        b"duration = 0.3\n[controller]\nkind = \"pd\"\n",
    );
    // 5 s is about 2.3 MB of trajectory.csv, past the 1 MB limit below.
    let long = write(
        &dir,
        "long.toml",
        b"duration = 5.0\n[controller]\nkind = \"pd\"\n",
    );
    let out = dir.join("out");
    let ok = armctl()
        .arg("run")
        .arg(&short)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(ok.status.success());
    let m = manifest(&out);
    assert_eq!(m["complete"], true);
    assert_eq!(m["files"].as_array().unwrap().len(), 5, "{m}");
    for f in m["files"].as_array().unwrap() {
        let len = std::fs::metadata(out.join(f["path"].as_str().unwrap()))
            .unwrap()
            .len();
        assert_eq!(f["bytes"].as_u64(), Some(len), "{f}");
    }
    // --no-plots into it: the old plots go.
    let ok = armctl()
        .arg("run")
        .arg(&short)
        .arg("--out")
        .arg(&out)
        .arg("--no-plots")
        .output()
        .unwrap();
    assert!(ok.status.success());
    assert_eq!(
        names(&out),
        [
            "manifest.json",
            "scenario.toml",
            "summary.json",
            "trajectory.csv"
        ]
    );
    // Killed while writing trajectory.csv (SIGXFSZ): no file of the earlier
    // run is left beside the new one, the manifest says incomplete, and no
    // temporary file is left.
    run_killed_past_1mb(&long, &out);
    assert_eq!(names(&out), ["manifest.json", "trajectory.csv"]);
    assert_eq!(manifest(&out)["complete"], false);
    // The same on a full disk (the write fails): exit 1 naming the file, the
    // partial file removed.
    let full = armctl_limited(2048, true)
        .arg("run")
        .arg(&long)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&full.stderr);
    assert_eq!(full.status.code(), Some(1), "{err}");
    assert!(
        err.contains("trajectory.csv") && err.contains("File too large"),
        "{err}"
    );
    assert_eq!(err.matches("os error").count(), 1, "the cause once: {err}");
    assert_eq!(names(&out), ["manifest.json"]);
    assert_eq!(manifest(&out)["complete"], false);
}

#[test]
fn output_npy_and_columns_are_validated_and_keep_the_directory_whole() {
    let dir = tmp("output-npy");
    let base = "duration = 0.3\n[controller]\nkind = \"pd\"\n";
    // Every key of [output] checked: the file, the dotted key, the value
    // and what is allowed, exit 2, nothing written.
    for (table, key, value, allowed) in [
        (
            "trajectory = \"parquet\"",
            "output.trajectory",
            "\"parquet\"",
            "`csv` or `npy`",
        ),
        ("trajectory = 3", "output.trajectory", "3", "expected"),
        (
            "columns = [\"t\", \"q3\"]",
            "output.columns[1]",
            "\"q3\"",
            "a column of this 2-joint arm: t, q1, q2,",
        ),
        (
            "columns = [\"q1\", \"q1\"]",
            "output.columns[1]",
            "\"q1\"",
            "each column once",
        ),
        (
            "columns = \"t\"",
            "output.columns",
            "\"t\"",
            "expected an array",
        ),
        ("columns = [1]", "output.columns", "1", "expected a string"),
        (
            "columns = []",
            "output.columns",
            "[]",
            "at least one column",
        ),
        (
            "format = \"npy\"",
            "output.format",
            "\"npy\"",
            "expected `trajectory` or `columns`",
        ),
    ] {
        let f = write(
            &dir,
            "bad.toml",
            format!("{base}[output]\n{table}\n").as_bytes(),
        );
        let out = dir.join("bad-out");
        let err = exits(2, armctl().arg("run").arg(&f).arg("--out").arg(&out));
        assert!(
            err.contains("bad.toml")
                && err.contains(key)
                && err.contains(value)
                && err.contains(allowed),
            "{table}: {err}"
        );
        assert!(!out.exists(), "{table}");
        exits(2, armctl().arg("check").arg(&f));
    }
    // A CSV run, then the same directory as .npy: the CSV goes, the
    // manifest lists trajectory.npy, the resolved scenario keeps [output]
    // and running it writes the same bytes.
    let csv = write(&dir, "csv.toml", base.as_bytes());
    let npy = write(
        &dir,
        "npy.toml",
        format!("{base}[output]\ntrajectory = \"npy\"\ncolumns = [\"t\", \"q2\", \"tau1\"]\n")
            .as_bytes(),
    );
    let out = dir.join("out");
    for f in [&csv, &npy] {
        exits(
            0,
            armctl()
                .arg("run")
                .arg(f)
                .arg("--out")
                .arg(&out)
                .arg("--no-plots"),
        );
    }
    assert_eq!(
        names(&out),
        [
            "manifest.json",
            "scenario.toml",
            "summary.json",
            "trajectory.npy"
        ]
    );
    let m = manifest(&out);
    assert_eq!(m["complete"], true);
    let listed: Vec<&str> = m["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["path"].as_str().unwrap())
        .collect();
    assert_eq!(listed, ["scenario.toml", "summary.json", "trajectory.npy"]);
    let bytes = std::fs::read(out.join("trajectory.npy")).unwrap();
    // 301 rows of 3 values after a 64-byte-aligned header naming them.
    let header = String::from_utf8_lossy(&bytes[..bytes.len() - 301 * 24]).into_owned();
    assert!(
        header.starts_with("\u{fffd}NUMPY")
            && header.contains("'descr': [('t', '<f8'), ('q2', '<f8'), ('tau1', '<f8')]")
            && header.contains("'shape': (301,)"),
        "{header}"
    );
    let resolved = std::fs::read_to_string(out.join("scenario.toml")).unwrap();
    assert!(
        resolved.contains("[output]\ntrajectory = \"npy\""),
        "{resolved}"
    );
    let again = dir.join("again");
    exits(
        0,
        armctl()
            .arg("run")
            .arg(out.join("scenario.toml"))
            .arg("--out")
            .arg(&again)
            .arg("--no-plots"),
    );
    assert!(std::fs::read(again.join("trajectory.npy")).unwrap() == bytes);
    // Killed while writing trajectory.npy (5 s, 1.2 MB, past the 1 MB
    // limit): the manifest says incomplete.
    let long = write(
        &dir,
        "long.toml",
        b"duration = 5.0\n[controller]\nkind = \"pd\"\n[output]\ntrajectory = \"npy\"\n",
    );
    run_killed_past_1mb(&long, &out);
    assert_eq!(names(&out), ["manifest.json", "trajectory.npy"]);
    assert_eq!(manifest(&out)["complete"], false);
}

#[test]
fn an_output_never_overwrites_an_input() {
    let dir = tmp("input-out");
    let text = b"# my notes\nduration = 0.2\n[controller]\nkind = \"pd\"\n";
    let f = write(&dir, "scenario.toml", text);
    // `run scenario.toml --out .`, and the same through a path.
    for (cwd, file, out) in [
        (
            dir.clone(),
            PathBuf::from("scenario.toml"),
            PathBuf::from("."),
        ),
        (std::env::temp_dir(), f.clone(), dir.clone()),
    ] {
        let err = exits(
            2,
            armctl()
                .current_dir(&cwd)
                .arg("run")
                .arg(&file)
                .arg("--out")
                .arg(&out),
        );
        assert!(err.contains("would overwrite this input file"), "{err}");
        assert_eq!(std::fs::read(&f).unwrap(), text);
    }
    // compare writes no scenario.toml, but comparison.md.
    let md = write(&dir, "comparison.md", text);
    exits(
        2,
        armctl()
            .arg("compare")
            .arg(&md)
            .arg("--out")
            .arg(&dir)
            .args(["--controllers", "pd"]),
    );
    assert_eq!(std::fs::read(&md).unwrap(), text);
    assert_eq!(
        names(&dir),
        ["comparison.md", "scenario.toml"],
        "nothing written"
    );
    // The resolved file of a run, run again into its own directory.
    let out = dir.join("out");
    assert!(armctl()
        .arg("run")
        .arg(&f)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap()
        .status
        .success());
    let resolved = std::fs::read(out.join("scenario.toml")).unwrap();
    exits(
        2,
        armctl()
            .arg("run")
            .arg(out.join("scenario.toml"))
            .arg("--out")
            .arg(&out),
    );
    assert_eq!(std::fs::read(out.join("scenario.toml")).unwrap(), resolved);
    assert_eq!(
        manifest(&out)["complete"],
        true,
        "the earlier output is untouched"
    );
}

/// Every file under `dir` with its bytes, sorted by path.
fn contents(dir: &std::path::Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            v.extend(contents(&p));
        } else {
            v.push((p.clone(), std::fs::read(&p).unwrap()));
        }
    }
    v.sort();
    v
}

#[test]
fn a_second_writer_into_a_directory_is_refused_and_touches_nothing() {
    let dir = tmp("one-writer");
    let short = write(
        &dir,
        "short.toml",
        b"duration = 0.2\n[controller]\nkind = \"pd\"\n",
    );
    write(
        &dir,
        "base.toml",
        b"duration = 0.2\n[plant]\nq0 = [0.2, 0.2]\n[controller]\nkind = \"pd\"\n",
    );
    let sweep = write(
        &dir,
        "s.toml",
        b"base = \"base.toml\"\n[[axis]]\nkey = \"controller.kp\"\nvalues = [100.0, 400.0]\n",
    );
    let shard = dir.join("shard");
    let o = armctl()
        .arg("sweep")
        .arg(&sweep)
        .args(["--shard", "1/1", "--out"])
        .arg(&shard)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.join("out");
    let o = armctl()
        .arg("run")
        .arg(&short)
        .arg("--out")
        .arg(&out)
        .arg("--no-plots")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let before = contents(&out);
    // This test holds the directory's lock, as an armctl writing there does.
    let held = std::fs::File::open(&out).unwrap();
    held.lock().unwrap();
    let commands: [&[&std::ffi::OsStr]; 5] = [
        &["run".as_ref(), short.as_os_str(), "--no-plots".as_ref()],
        &["run".as_ref(), short.as_os_str()],
        &["sweep".as_ref(), sweep.as_os_str()],
        &[
            "compare".as_ref(),
            short.as_os_str(),
            "--controllers".as_ref(),
            "pd".as_ref(),
        ],
        &["merge".as_ref(), shard.as_os_str()],
    ];
    for args in commands {
        let err = exits(2, armctl().args(args).arg("--out").arg(&out));
        assert!(
            err.contains(&format!(
                "{}: another armctl process is writing into this directory",
                out.display()
            )),
            "{args:?}: {err}"
        );
        assert_eq!(contents(&out), before, "{args:?} touched nothing");
    }
    let err = exits(2, armctl().arg("reproduce").arg("--out").arg(&out));
    assert!(err.contains("another armctl process is writing"), "{err}");
    assert_eq!(contents(&out), before);
    drop(held);
    let o = armctl()
        .arg("run")
        .arg(&short)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(manifest(&out)["complete"], true);
}

#[test]
fn a_sweep_on_a_full_disk_keeps_whole_rows_and_no_stale_report() {
    let dir = tmp("sweep-full");
    write(
        &dir,
        "base.toml",
        b"duration = 0.3\n[plant]\nq0 = [0.2, 0.2]\n[controller]\nkind = \"ctc\"\n",
    );
    let f = write(&dir, "s.toml", b"base = \"base.toml\"\nmode = \"random\"\nsamples = 300\n[[axis]]\nkey = \"controller.kp\"\ndistribution = { kind = \"uniform\", low = 100.0, high = 900.0 }\n");
    let out = dir.join("out");
    let ok = armctl()
        .arg("sweep")
        .arg(&f)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(ok.status.success());
    assert!(out.join("report.md").exists());
    // runs.csv is about 100 KB; 60 blocks are 30 KB.
    let full = armctl_limited(60, true)
        .arg("sweep")
        .arg(&f)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&full.stderr);
    assert_eq!(full.status.code(), Some(1), "{err}");
    assert!(err.contains("runs.csv"), "{err}");
    assert_eq!(names(&out), ["manifest.json", "runs.csv", "sweep.json"]);
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert!(csv.ends_with('\n'), "only whole rows are kept");
    let width = csv.lines().next().unwrap().split(',').count();
    for (k, row) in csv.lines().skip(1).enumerate() {
        assert!(row.starts_with(&format!("{k},")) && row.split(',').count() == width);
    }
    assert_eq!(manifest(&out)["complete"], false);
    let info = std::fs::read_to_string(out.join("sweep.json")).unwrap();
    assert!(info.contains("\"complete\": false"), "{info}");
    let err = exits(
        2,
        armctl()
            .arg("merge")
            .arg(&out)
            .arg("--out")
            .arg(dir.join("m")),
    );
    assert!(err.contains("incomplete"));
}

#[test]
fn the_wrong_kind_of_file_or_argument_says_what_it_is_and_exits_2() {
    let dir = tmp("kinds");
    let base = write(
        &dir,
        "base.toml",
        b"duration = 0.2\n[controller]\nkind = \"pd\"\n",
    );
    let no_axis = write(&dir, "no-axis.toml", b"base = \"base.toml\"\n");
    let no_base = write(
        &dir,
        "no-base.toml",
        b"[[axis]]\nkey = \"controller.kp\"\nvalues = [1.0]\n",
    );
    let grid = write(&dir, "grid.toml", b"base = \"base.toml\"\n[[axis]]\nkey = \"controller.kp\"\nrange = { start = 1.0, stop = 2.0, steps = 100000000000 }\n[[axis]]\nkey = \"controller.kd\"\nrange = { start = 1.0, stop = 2.0, steps = 100000000000 }\n");
    let deep = write(
        &dir,
        "deep.toml",
        format!("duration = {}{}\n", "[".repeat(50_000), "]".repeat(50_000)).as_bytes(),
    );
    let out = dir.join("out");
    let cases: Vec<(Vec<&std::ffi::OsStr>, &str)> = vec![
        (
            vec!["run".as_ref(), no_axis.as_os_str()],
            "this is a sweep file (it has `base`), not a scenario: run it with `armctl sweep",
        ),
        (
            vec!["run".as_ref(), no_base.as_os_str()],
            "this is a sweep file (it has `axis`)",
        ),
        (
            vec!["check".as_ref(), no_axis.as_os_str()],
            "a sweep needs at least one [[axis]]",
        ),
        (
            vec!["check".as_ref(), no_base.as_os_str()],
            "`base` is missing",
        ),
        (
            vec!["sweep".as_ref(), base.as_os_str()],
            "this is a scenario file (it has `duration`), not a sweep: run it with `armctl run",
        ),
        (
            vec!["check".as_ref(), grid.as_os_str()],
            "100000000000 x 100000000000 values (1.000e22 runs)",
        ),
        (
            vec![
                "sweep".as_ref(),
                no_axis.as_os_str(),
                "--threads".as_ref(),
                "-1".as_ref(),
            ],
            "'-1' for '--threads <THREADS>': must be in [1, 256]",
        ),
        (
            vec![
                "sweep".as_ref(),
                no_axis.as_os_str(),
                "--threads".as_ref(),
                "two".as_ref(),
            ],
            "must be a whole number in [1, 256]",
        ),
        (
            vec!["check".as_ref(), deep.as_os_str()],
            "deep.toml: TOML error at line 1",
        ),
    ];
    for (args, needle) in cases {
        let mut cmd = armctl();
        cmd.args(&args);
        if args[0] != "check" {
            cmd.arg("--out").arg(&out);
        }
        let o = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(
            !err.contains("18446744073709551615") && err.len() < 1000,
            "{args:?}: {err}"
        );
    }
    assert!(!out.exists(), "nothing written");
}

#[test]
fn devices_and_sweeps_whose_values_do_not_parse_exit_2_saying_what_they_are() {
    let dir = tmp("devices");
    write(
        &dir,
        "base.toml",
        b"duration = 0.2\n[controller]\nkind = \"pd\"\n",
    );
    let sweep = write(
        &dir,
        "seed.toml",
        b"base = \"base.toml\"\nseed = 18446744073709551616\n[[axis]]\nkey = \"controller.kp\"\nvalues = [1.0]\n",
    );
    let urdf = write(
        &dir,
        "zero.toml",
        b"[plant]\nurdf = \"/dev/zero\"\n[controller]\nkind = \"pd\"\n",
    );
    let out = dir.join("out");
    let cases: Vec<(Vec<&std::ffi::OsStr>, &str)> = vec![
        (
            vec!["check".as_ref(), "/dev/zero".as_ref()],
            "not a regular file",
        ),
        (
            vec![
                "run".as_ref(),
                "/dev/zero".as_ref(),
                "--out".as_ref(),
                out.as_os_str(),
            ],
            "not a regular file",
        ),
        (
            vec!["dynamics".as_ref(), "/dev/zero".as_ref()],
            "not a regular file",
        ),
        (
            vec!["check".as_ref(), urdf.as_os_str()],
            "not a regular file",
        ),
        (vec!["check".as_ref(), dir.as_os_str()], "a directory"),
        // Read as the sweep it is, whatever its seed says.
        (vec!["check".as_ref(), sweep.as_os_str()], "seed.toml"),
        (
            vec![
                "run".as_ref(),
                sweep.as_os_str(),
                "--out".as_ref(),
                out.as_os_str(),
            ],
            "this is a sweep file",
        ),
    ];
    for (args, needle) in cases {
        let err = exits(2, armctl().args(&args));
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(
            !err.contains("unknown field `axis`") && err.len() < 2000,
            "{args:?}: {err}"
        );
    }
    assert!(!out.exists(), "nothing written");
}

#[test]
fn malformed_scenarios_exit_2_naming_the_field() {
    let dir = tmp("bad");
    let cases: &[(&str, &[u8], &str)] = &[
        (
            "typo.toml",
            b"duration = 1.0\n[friction]\nmodel = \"lugre\"\nmu00 = 1.0\n",
            "mu00",
        ),
        (
            "range.toml",
            b"duration = 1.0\n[friction]\nmodel = \"lugre\"\nmu0 = -1.0\n",
            "friction.mu0",
        ),
        ("empty.toml", b"", "empty"),
        ("binary.toml", &[0xff, 0x00, 0xfe, 0x12], "UTF-8"),
        ("long.toml", b"duration = 1e7\n", "duration"),
        (
            "k2.toml",
            b"[controller]\nkind = \"faftpc\"\nk2 = \"20\"\n",
            "`controller.k2` = \"20\" (line 3): invalid type: string \"20\", expected a number",
        ),
        (
            "perf.toml",
            b"[controller]\nkind = \"faftpc\"\nperformance = 3\n",
            "kinds: `finite-time` or `exponential`",
        ),
        (
            "fc.toml",
            b"[friction]\nmodel = \"lugre\"\nfc = [1.0, \"x\"]\n",
            "`friction.fc[1]` = \"x\"",
        ),
    ];
    for (name, bytes, needle) in cases {
        let f = write(&dir, name, bytes);
        for sub in ["check", "run"] {
            let out = armctl().arg(sub).arg(&f).arg("--help").output().unwrap();
            assert!(out.status.success(), "--help works");
            let mut cmd = armctl();
            cmd.arg(sub).arg(&f);
            if sub == "run" {
                cmd.arg("--out").arg(dir.join("out")).arg("--no-plots");
            }
            let out = cmd.output().unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{sub} {name}: {stderr}");
            assert!(
                stderr.contains(needle) && stderr.contains(name),
                "{sub} {name}: {stderr}"
            );
            assert!(!stderr.contains("panicked"), "{stderr}");
        }
    }
    exits(2, armctl().arg("check").arg(dir.join("missing.toml")));
}

#[test]
fn run_writes_every_file() {
    let dir = tmp("run");
    let f = write(
        &dir,
        "s.toml",
        b"duration = 0.2\n[controller]\nkind = \"pd\"\n",
    );
    let out_dir = dir.join("out");
    let out = armctl()
        .arg("run")
        .arg(&f)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in [
        "trajectory.csv",
        "scenario.toml",
        "summary.json",
        "trajectory.svg",
        "trajectory.png",
    ] {
        assert!(out_dir.join(name).exists(), "{name}");
    }
    let csv = std::fs::read_to_string(out_dir.join("trajectory.csv")).unwrap();
    assert!(csv.starts_with("t,q1,q2,v1,v2,"));
    assert_eq!(csv.lines().count(), 1 + 201);
    // The resolved scenario reproduces the run exactly.
    let again = dir.join("again");
    let out = armctl()
        .arg("run")
        .arg(out_dir.join("scenario.toml"))
        .arg("--out")
        .arg(&again)
        .arg("--no-plots")
        .output()
        .unwrap();
    assert!(out.status.success());
    assert_eq!(
        csv,
        std::fs::read_to_string(again.join("trajectory.csv")).unwrap()
    );
    assert!(!again.join("trajectory.svg").exists());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["completed"], true);
}

#[test]
fn divergence_exits_3_and_keeps_the_data() {
    let dir = tmp("div");
    let f = write(
        &dir,
        "d.toml",
        b"duration = 5.0\n[controller]\nkind = \"pd\"\nkp = [100.0, 100.0]\nkd = [5000.0, 5000.0]\n[sim]\ncontrol_period = 0.01\nmax_speed = 100.0\n[friction]\nmodel = \"none\"\n[plant]\nq0 = [0.1, 0.1]\n",
    );
    let out_dir = dir.join("out");
    let out = armctl()
        .arg("run")
        .arg(&f)
        .arg("--out")
        .arg(&out_dir)
        .arg("--no-plots")
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("diverged"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["completed"], false);
    let rows = std::fs::read_to_string(out_dir.join("trajectory.csv"))
        .unwrap()
        .lines()
        .count();
    assert!(rows > 2 && rows < 501, "{rows}");
}

#[test]
fn reproduce_writes_figures_csvs_and_a_claims_table() {
    let dir = tmp("reproduce");
    let out = armctl()
        .arg("reproduce")
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for k in 3..=10 {
        for ext in ["svg", "png"] {
            for suffix in ["", "-1ms", "-repaired"] {
                let f = dir.join(format!("fig{k}{suffix}.{ext}"));
                assert!(
                    f.exists() && std::fs::metadata(&f).unwrap().len() > 1000,
                    "{}",
                    f.display()
                );
            }
        }
    }
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let claim_rows: Vec<&str> = report
        .lines()
        .filter(|l| {
            ["| 1. ", "| 2. ", "| 3. ", "| 4a. ", "| 4b. ", "| 5. "]
                .iter()
                .any(|p| l.starts_with(p))
        })
        .collect();
    // Claim 4 twice: as the paper states it (no torque limit) and under it.
    assert_eq!(claim_rows.len(), 6, "{report}");
    for row in claim_rows {
        // Every design column says reproduced or not reproduced, with a
        // number, or that the claim does not apply to it, or that it is
        // not tested there (claim 3 where the FLS is not trained), with
        // the number that stands in.
        let cells: Vec<&str> = row.split(" | ").skip(1).collect();
        assert!(cells.len() >= 7, "{row}");
        let has_number = |c: &str| c.chars().any(|ch| ch.is_ascii_digit());
        for c in cells {
            assert!(
                (c.contains("reproduced") && has_number(c))
                    || c.starts_with("**n/a**: does not apply")
                    || (c.starts_with("**not tested**: ") && has_number(c)),
                "{c}"
            );
        }
    }
    assert!(report.contains("| reading |"), "{report}");
    for section in [
        "## Sample-period study",
        "## Diagnostics",
        "## The repaired design at 1 ms",
        "### Ablations",
        "## Parameters",
    ] {
        assert!(report.contains(section), "{section}");
    }
    let csv = dir.join("runs/repaired-1ms-observer/exp1-q0.2/trajectory.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let header = text.lines().next().unwrap();
    for col in [
        "qd1",
        "qd2",
        "sigma",
        "tau1",
        "tau2",
        "friction1",
        "friction2",
        "friction_est1",
        "friction_est2",
        "v_est1",
        "v_est2",
    ] {
        assert!(header.split(',').any(|h| h == col), "{col}");
    }
    assert_eq!(text.lines().count(), 20_002);
}

#[test]
fn compare_writes_the_table_and_rejects_unknown_controllers() {
    let dir = tmp("compare");
    let f = write(
        &dir,
        "s.toml",
        b"duration = 3.0\n[plant]\nq0 = [0.2, 0.2]\n",
    );
    let out = armctl()
        .args(["compare"])
        .arg(&f)
        .arg("--out")
        .arg(dir.join("out"))
        .args(["--controllers", "pd,ctc,faftpc-repaired"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("out/comparison.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4);
    let err = exits(
        2,
        armctl()
            .args(["compare"])
            .arg(&f)
            .arg("--out")
            .arg(dir.join("bad"))
            .args(["--controllers", "pd,lqr"]),
    );
    assert!(err.contains("lqr"));
    // An empty name is refused, not skipped (the CLI dropped it before the
    // library's check saw it).
    for list in ["pd,,smc", "smc,", ",pd", "pd,"] {
        let err = exits(
            2,
            armctl()
                .args(["compare"])
                .arg(&f)
                .arg("--out")
                .arg(dir.join("bad"))
                .args(["--controllers", list]),
        );
        assert!(err.contains("an empty name"), "{list}: {err}");
    }
    assert!(!dir.join("bad").exists());
}

/// Every file under `dir` (links not followed) with its bytes, sorted.
#[cfg(unix)]
fn tree(dir: &std::path::Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let t = std::fs::symlink_metadata(&p).unwrap().file_type();
            if t.is_dir() {
                todo.push(p);
            } else if t.is_file() {
                let bytes = std::fs::read(&p).unwrap();
                out.push((p.strip_prefix(dir).unwrap().to_path_buf(), bytes));
            }
        }
    }
    out.sort();
    out
}

#[test]
#[cfg(unix)]
fn a_symbolic_link_inside_the_output_directory_is_never_followed() {
    // Was followed: compare overwrote elsewhere/pd/trajectory.csv and made
    // elsewhere/ctc/; after an unfinished manifest, run removed
    // elsewhere/*/trajectory.csv and their directories.
    let dir = tmp("linked-runs");
    let f = write(
        &dir,
        "s.toml",
        b"duration = 0.2\n[plant]\nq0 = [0.2, 0.2]\n[sim]\ncontrol_period = 0.001\n",
    );
    let out = dir.join("out");
    let elsewhere = dir.join("elsewhere");
    std::fs::create_dir_all(elsewhere.join("pd")).unwrap();
    std::fs::create_dir_all(elsewhere.join("ctc")).unwrap();
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(elsewhere.join("pd/trajectory.csv"), "user data").unwrap();
    std::fs::write(elsewhere.join("pd/notes.txt"), "keep").unwrap();
    std::fs::write(elsewhere.join("ctc/trajectory.csv"), "more data").unwrap();
    std::os::unix::fs::symlink("../elsewhere", out.join("runs")).unwrap();
    let before = tree(&elsewhere);
    let link = out.join("runs");
    let refused = |err: &str| {
        assert!(
            err.contains(&format!(
                "{}: a symbolic link to ../elsewhere inside the output directory",
                link.display()
            )) && err.contains("remove the link"),
            "{err}"
        );
    };
    let err = exits(
        2,
        armctl()
            .arg("compare")
            .arg(&f)
            .arg("--out")
            .arg(&out)
            .args(["--controllers", "pd,ctc"]),
    );
    refused(&err);
    assert_eq!(names(&out), ["runs"], "nothing written");
    assert_eq!(tree(&elsewhere), before);
    // An unfinished output's cleanup (every name any command writes, with
    // compare's runs/*/trajectory.csv) removes nothing through the link.
    let unfinished = r#"{"command": "compare", "complete": false, "files": []}"#;
    write(&out, "manifest.json", unfinished.as_bytes());
    let err = exits(
        2,
        armctl()
            .arg("run")
            .arg(&f)
            .arg("--out")
            .arg(&out)
            .arg("--no-plots"),
    );
    refused(&err);
    assert_eq!(
        std::fs::read_to_string(out.join("manifest.json")).unwrap(),
        unfinished
    );
    assert_eq!(names(&out), ["manifest.json", "runs"]);
    assert_eq!(tree(&elsewhere), before);
    // A complete run's output writes nothing below runs/: the link stays.
    std::fs::remove_file(out.join("manifest.json")).unwrap();
    exits(
        0,
        armctl()
            .arg("run")
            .arg(&f)
            .arg("--out")
            .arg(&out)
            .arg("--no-plots"),
    );
    assert_eq!(tree(&elsewhere), before);
    // The output directory itself may be a link to a directory.
    let real = dir.join("real");
    std::fs::create_dir_all(&real).unwrap();
    std::os::unix::fs::symlink("real", dir.join("via")).unwrap();
    exits(
        0,
        armctl()
            .arg("compare")
            .arg(&f)
            .arg("--out")
            .arg(dir.join("via"))
            .args(["--controllers", "pd,ctc"]),
    );
    assert!(real.join("runs/ctc/trajectory.csv").is_file());
}

#[test]
fn rayon_num_threads_is_checked_like_threads_and_never_past_256() {
    // Was taken unchecked: RAYON_NUM_THREADS=3000 ran a sweep of 6 runs on
    // 3000 threads (63 s instead of 0.1 s).
    let dir = tmp("rayon-threads");
    write(
        &dir,
        "base.toml",
        b"duration = 0.1\n[plant]\nq0 = [0.2, 0.2]\n[controller]\nkind = \"pd\"\n",
    );
    let sweep = write(
        &dir,
        "s.toml",
        b"base = \"base.toml\"\n[[axis]]\nkey = \"controller.kp\"\nvalues = [100.0, 400.0]\n",
    );
    let tuning = write(
        &dir,
        "t.toml",
        b"budget = 1\ncontrollers = [\"pd\"]\n[[train]]\nname = \"a\"\nscenario = \"base.toml\"\n[objective]\nterms = [{ metric = \"rms\", weight = 1.0 }]\n",
    );
    let base = dir.join("base.toml");
    let commands: [(&str, &std::path::Path, &[&str]); 3] = [
        ("sweep", &sweep, &[]),
        ("tune", &tuning, &[]),
        ("compare", &base, &["--controllers", "pd"]),
    ];
    for bad in ["3000", "257", "0", "-1", "+2", " 2", "02", "two", ""] {
        for (command, file, extra) in commands {
            let out = dir.join(format!("out-{command}"));
            let err = exits(
                2,
                armctl()
                    .env("RAYON_NUM_THREADS", bad)
                    .arg(command)
                    .arg(file)
                    .args(extra)
                    .arg("--out")
                    .arg(&out),
            );
            assert!(
                err.contains(&format!("the environment variable RAYON_NUM_THREADS: is `{bad}`, which is not a whole number in [1, 256]")),
                "{command} {bad:?}: {err}"
            );
            assert!(!out.exists(), "{command} {bad:?}: nothing written");
        }
    }
    // A valid value is taken; --threads wins over the variable.
    for (env, extra) in [("1", &[][..]), ("3000", &["--threads", "2"][..])] {
        for (command, file, more) in commands {
            if command == "compare" && !extra.is_empty() {
                continue;
            }
            exits(
                0,
                armctl()
                    .env("RAYON_NUM_THREADS", env)
                    .arg(command)
                    .arg(file)
                    .args(more)
                    .args(extra)
                    .arg("--out")
                    .arg(dir.join(format!("ok-{command}-{env}"))),
            );
        }
    }
}

#[test]
fn counts_on_the_command_line_are_plain_decimals_and_names_have_no_spaces() {
    // Were accepted: --threads " 2", "+2", "02"; --budget +5; --slurm +2;
    // --controllers " pd" (--shard refused such forms).
    let dir = tmp("plain-counts");
    write(
        &dir,
        "base.toml",
        b"duration = 0.1\n[plant]\nq0 = [0.2, 0.2]\n[controller]\nkind = \"pd\"\n",
    );
    let sweep = write(
        &dir,
        "s.toml",
        b"base = \"base.toml\"\n[[axis]]\nkey = \"controller.kp\"\nvalues = [100.0, 400.0]\n",
    );
    let tuning = write(
        &dir,
        "t.toml",
        b"budget = 1\ncontrollers = [\"pd\"]\n[[train]]\nname = \"a\"\nscenario = \"base.toml\"\n[objective]\nterms = [{ metric = \"rms\", weight = 1.0 }]\n",
    );
    let base = dir.join("base.toml");
    let plain = "a plain decimal (digits only: no sign, spaces or leading zeros)";
    let out = dir.join("out");
    for bad in [" 2", "2 ", "+2", "02", "2.0", "0x2", "２"] {
        let cases: [(&str, &std::path::Path, &str, &str); 4] = [
            (
                "sweep",
                &sweep,
                "--threads",
                "must be a whole number in [1, 256], ",
            ),
            (
                "tune",
                &tuning,
                "--threads",
                "must be a whole number in [1, 256], ",
            ),
            (
                "tune",
                &tuning,
                "--budget",
                "must be a whole number of evaluations per controller (1 to 100000), ",
            ),
            (
                "sweep",
                &sweep,
                "--slurm",
                "must be a whole number of array tasks (1 to 10000), ",
            ),
        ];
        for (command, file, option, want) in cases {
            let err = exits(
                2,
                armctl()
                    .arg(command)
                    .arg(file)
                    .arg(option)
                    .arg(bad)
                    .arg("--out")
                    .arg(&out),
            );
            assert!(
                err.contains(&format!("invalid value '{bad}' for '{option}"))
                    && err.contains(&format!("{want}{plain}")),
                "{command} {option} {bad:?}: {err}"
            );
            assert!(!out.exists(), "{command} {option} {bad:?}");
        }
    }
    // Past any count: the range, as for a value just past it.
    let err = exits(
        2,
        armctl()
            .arg("tune")
            .arg(&tuning)
            .args(["--budget", "99999999999999999999999"])
            .arg("--out")
            .arg(&out),
    );
    assert!(
        err.contains("must be 1 to 100000 evaluations per controller"),
        "{err}"
    );
    let err = exits(
        2,
        armctl()
            .arg("sweep")
            .arg(&sweep)
            .args(["--threads", "99999999999999999999999"])
            .arg("--out")
            .arg(&out),
    );
    assert!(err.contains("must be in [1, 256]"), "{err}");
    for bad in [" pd", "pd ", "pd, ctc"] {
        for (command, file) in [("compare", &base), ("tune", &tuning)] {
            let err = exits(
                2,
                armctl()
                    .arg(command)
                    .arg(file)
                    .args(["--controllers", bad])
                    .arg("--out")
                    .arg(&out),
            );
            assert!(
                err.contains("a controller name has no spaces around it"),
                "{command} {bad:?}: {err}"
            );
            assert!(!out.exists(), "{command} {bad:?}");
        }
    }
    // The plain forms are taken.
    exits(
        0,
        armctl()
            .arg("tune")
            .arg(&tuning)
            .args(["--budget", "1", "--threads", "2", "--controllers", "pd"])
            .arg("--out")
            .arg(dir.join("t")),
    );
    exits(
        0,
        armctl()
            .arg("sweep")
            .arg(&sweep)
            .args(["--threads", "10"])
            .arg("--out")
            .arg(dir.join("s")),
    );
}

#[test]
fn sweep_and_merge_from_the_command_line() {
    let dir = tmp("sweep");
    write(
        &dir,
        "base.toml",
        b"duration = 0.3\n[plant]\nq0 = [0.2, 0.2]\n[controller]\nkind = \"ctc\"\n",
    );
    let f = write(&dir, "s.toml", b"base = \"base.toml\"\n[[axis]]\nkey = \"controller.kp\"\nvalues = [100.0, 400.0, 900.0]\n");
    let whole = dir.join("whole");
    let out = armctl()
        .arg("sweep")
        .arg(&f)
        .arg("--out")
        .arg(&whole)
        .args(["--threads", "2"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for k in 1..=2 {
        let out = armctl()
            .arg("sweep")
            .arg(&f)
            .arg("--out")
            .arg(dir.join(format!("s{k}")))
            .args(["--shard", &format!("{k}/2")])
            .output()
            .unwrap();
        assert!(out.status.success());
    }
    let out = armctl()
        .arg("merge")
        .arg(dir.join("s1"))
        .arg(dir.join("s2"))
        .arg("--out")
        .arg(dir.join("m"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read(whole.join("runs.csv")).unwrap(),
        std::fs::read(dir.join("m/runs.csv")).unwrap()
    );
    exits(
        2,
        armctl()
            .arg("sweep")
            .arg(&f)
            .arg("--out")
            .arg(dir.join("bad"))
            .args(["--shard", "3/2"]),
    );
    // One spelling per shard: plain decimals, no sign, spaces or leading zeros.
    for shard in [
        "+1/3", "01/3", "1/3 ", " 1/3", "1/+3", "1/03", "1 /3", "1/", "/3", "1/3/3",
    ] {
        let err = exits(
            2,
            armctl()
                .arg("sweep")
                .arg(&f)
                .arg("--out")
                .arg(dir.join("bad"))
                .args(["--shard", shard]),
        );
        assert!(
            err.contains("plain decimals") && err.contains("e.g. 3/10"),
            "{shard}: {err}"
        );
    }
    assert!(!dir.join("bad").exists());
    let err = exits(
        2,
        armctl()
            .arg("merge")
            .arg(dir.join("s1"))
            .arg("--out")
            .arg(dir.join("m2")),
    );
    assert!(err.contains("missing"));
    // One directory is "1 directory".
    let out = armctl()
        .arg("merge")
        .arg(&whole)
        .arg("--out")
        .arg(dir.join("m1"))
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        said.starts_with("merged 3 runs from 1 directory, every row's axis values those "),
        "{said}"
    );
}

#[test]
fn an_interrupted_sweep_keeps_its_finished_rows() {
    let dir = tmp("interrupt");
    write(&dir, "base.toml", b"duration = 4.0\n[plant]\nq0 = [0.2, 0.2]\n[controller]\nkind = \"faftpc\"\npreset = \"repaired\"\n");
    let f = write(
        &dir,
        "s.toml",
        b"base = \"base.toml\"\nmode = \"random\"\nsamples = 2000\n[[axis]]\nkey = \"friction.mu2\"\nrelative = true\ndistribution = { kind = \"uniform\", low = 0.5, high = 1.5 }\n",
    );
    let out = dir.join("out");
    // An earlier report in the directory must not stay beside the
    // interrupted sweep's rows.
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("report.md"), "an older sweep's report").unwrap();
    let mut child = armctl()
        .arg("sweep")
        .arg(&f)
        .arg("--out")
        .arg(&out)
        .args(["--threads", "2"])
        .spawn()
        .unwrap();
    // Wait for the first finished chunk, then interrupt (SIGINT, as Ctrl-C).
    let csv = out.join("runs.csv");
    let start = std::time::Instant::now();
    loop {
        let lines = std::fs::read_to_string(&csv)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if lines > 1 || start.elapsed().as_secs() > 60 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let _ = Command::new("kill")
        .arg("-INT")
        .arg(child.id().to_string())
        .status();
    let status = child.wait().unwrap();
    assert!(!status.success(), "the sweep should have been interrupted");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let width = lines.next().unwrap().split(',').count();
    let rows: Vec<&str> = lines.collect();
    assert!(!rows.is_empty() && rows.len() < 2000, "{} rows", rows.len());
    for (k, r) in rows.iter().enumerate() {
        // Every kept row is whole, and they are the first runs in order.
        assert_eq!(r.split(',').count(), width, "row {k}");
        assert!(r.starts_with(&format!("{k},")), "row {k}");
    }
    let info = std::fs::read_to_string(out.join("sweep.json")).unwrap();
    assert!(info.contains("\"complete\": false"), "{info}");
    assert!(!out.join("report.md").exists());
    assert_eq!(manifest(&out)["complete"], false);
}

#[test]
fn dynamics_prints_the_arm_at_a_state_and_rejects_wrong_lengths() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let urdf = format!("{root}/robots/two-link/two-link.urdf");
    let out = armctl()
        .args([
            "dynamics", &urdf, "--q", "0.3,-0.4", "--v", "1,2", "--tau", "5,-1", "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["joint_names"], serde_json::json!(["joint1", "joint2"]));
    // The closed form of the physical preset (docs/MODEL.md section 1) at
    // q = (0.3, -0.4), g = 9.81: M11 = a + 2c cos q2, M12 = b + c cos q2.
    let (a, b, c) = (6.0 + 1.0 / 3.0 + 0.4 + 0.0, 3.4, 3.0);
    let m = &doc["mass_matrix"];
    let m11 = m[0][0].as_f64().unwrap();
    let m12 = m[0][1].as_f64().unwrap();
    assert!(
        (m11 - (a + 2.0 * c * (-0.4f64).cos())).abs() < 1e-12,
        "{m11}"
    );
    assert!((m12 - (b + c * (-0.4f64).cos())).abs() < 1e-12, "{m12}");
    let g2 = doc["gravity"][1].as_f64().unwrap();
    assert!((g2 - 3.0 * 9.81 * (-0.1f64).cos()).abs() < 1e-12, "{g2}");
    assert_eq!(doc["acceleration"].as_array().unwrap().len(), 2);
    // Text output names the joints.
    let text = armctl().args(["dynamics", &urdf]).output().unwrap();
    assert!(text.status.success());
    assert!(String::from_utf8_lossy(&text.stdout).contains("joint2"));
    // A wrong number of values, a non-number, a branching arm without
    // tip_link, a missing file: exit 2 with what is wrong.
    for (args, needle) in [
        (vec!["--q", "1,2,3"], "3 values given, the arm has 2 joints"),
        (
            vec!["--tau", "1,nan"],
            "--tau[1] = NaN: must be a finite number",
        ),
        (vec!["--q", "1,2", "--q", "3,4"], "--q"),
        (vec!["--q", "1e200,0", "--v", "1e200,0"], "`--q[0]` = 1e200"),
    ] {
        let err = exits(2, armctl().arg("dynamics").arg(&urdf).args(&args));
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    let panda = format!("{root}/robots/panda/panda.urdf");
    let err = exits(2, armctl().args(["dynamics", &panda]));
    assert!(err.contains("tip_link"));
    let out = armctl()
        .args(["dynamics", &panda, "--tip-link", "panda_hand", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["joint_names"].as_array().unwrap().len(), 7);
    // Its default q = 0 is outside joint 4's limits: computed, with a note
    // on stderr (stdout stays JSON); within every limit, no note.
    let note = String::from_utf8(out.stderr).unwrap();
    assert!(
        note.contains(
            "note: --q[3] = 0 is outside joint `panda_joint4`'s position limits [-3.0718, -0.0698]"
        ) && note.contains("`armctl run` refuses such a start"),
        "{note}"
    );
    assert_eq!(note.lines().count(), 1, "{note}");
    let out = armctl()
        .args(["dynamics", &panda, "--tip-link", "panda_hand"])
        .args(["--q", "0,0,0,-1.5,0,1.5,0"])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = exits(2, armctl().args(["dynamics", "/nonexistent.urdf"]));
    assert!(err.contains("/nonexistent.urdf"));
}

#[test]
fn dynamics_refuses_what_a_scenario_refuses() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let urdf = format!("{root}/robots/two-link/two-link.urdf");
    // q and v as plant.q0 and plant.v0 (abs <= 100, abs <= sim.max_speed),
    // each message naming the flag, the index, the value and the limit;
    // torques too large for the arm name --tau (was: "the dynamics at
    // this state are not finite (values too large?)").
    for (args, needles) in [
        (
            vec!["--q", "1,1e308"],
            vec!["--q[1]", "1e308", "abs <= 100"],
        ),
        (
            vec!["--v", "1e300,0"],
            vec!["--v[0]", "1e300", "sim.max_speed = 1000"],
        ),
        (vec!["--v", "0,-1000.5"], vec!["--v[1]", "-1000.5"]),
        (
            vec!["--tau", "1e308,1e308"],
            vec!["--tau 1e308,1e308", "not finite"],
        ),
    ] {
        let err = exits(2, armctl().arg("dynamics").arg(&urdf).args(&args));
        for needle in needles {
            assert!(err.contains(needle), "{args:?}: {needle} not in {err}");
        }
    }
    // At the bounds it prints.
    let out = armctl()
        .args(["dynamics", &urdf, "--q", "100,-100", "--v", "1000,-1000"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A scenario's own sim.max_speed bounds --v.
    let dir = tmp("dynamics-max-speed");
    let scenario = write(
        &dir,
        "s.toml",
        format!(
            "[plant]\nurdf = \"{urdf}\"\n[sim]\nmax_speed = 5.0\n[controller]\nkind = \"pd\"\n"
        )
        .as_bytes(),
    );
    let err = exits(
        2,
        armctl().arg("dynamics").arg(&scenario).args(["--v", "0,6"]),
    );
    assert!(
        err.contains("--v[1]") && err.contains("sim.max_speed = 5"),
        "{err}"
    );
    // A URDF of more than 64 joints, as plant.urdf refuses it.
    let mut text = String::from("<robot name=\"many\"><link name=\"base\"/>");
    for i in 0..70 {
        let parent = if i == 0 {
            "base".to_string()
        } else {
            format!("l{}", i - 1)
        };
        text += &format!("<link name=\"l{i}\"><inertial><mass value=\"1\"/><inertia ixx=\"0.1\" iyy=\"0.1\" izz=\"0.1\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial></link><joint name=\"j{i}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"l{i}\"/><axis xyz=\"0 0 1\"/></joint>");
    }
    text += "</robot>";
    let many = write(&dir, "many.urdf", text.as_bytes());
    let err = exits(2, armctl().arg("dynamics").arg(&many));
    assert!(
        err.contains("many.urdf") && err.contains("70 revolute") && err.contains("at most 64"),
        "{err}"
    );
    let scenario = write(
        &dir,
        "many.toml",
        b"[plant]\nurdf = \"many.urdf\"\n[controller]\nkind = \"pd\"\n",
    );
    let err = exits(2, armctl().arg("check").arg(&scenario));
    assert!(
        err.contains("70 revolute") && err.contains("at most 64"),
        "{err}"
    );
}

#[test]
fn dynamics_takes_a_scenario_and_run_takes_a_urdf_arm() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    // A scenario's arm: the paper arm at q = 0 (M(0) = [12.7, 6.4; 6.4, 3.4]).
    let paper = format!("{root}/scenarios/paper/exp1-q0.toml");
    let out = armctl()
        .args(["dynamics", &paper, "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        doc["mass_matrix"],
        serde_json::json!([[12.7, 6.4], [6.4, 3.4]])
    );
    // The Panda of a scenario, its tip link from the file; --tip-link is
    // refused beside a scenario.
    let panda = format!("{root}/scenarios/panda/open-loop.toml");
    let out = armctl()
        .args(["dynamics", &panda, "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["joint_names"][6], "panda_joint7");
    let err = exits(
        2,
        armctl().args(["dynamics", &panda, "--tip-link", "panda_hand"]),
    );
    assert!(err.contains("--tip-link"));
    // A run of the Panda writes 12 n + 5 = 89 columns and prints every joint.
    let dir = tmp("panda-run");
    let out = armctl()
        .args(["run", &panda, "--no-plots", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(stdout.matches(" N m").count(), 1, "{stdout}");
    assert!(
        stdout.contains("peak |tau| = (0.000, 0.000, 0.000, 0.000, 0.000, 0.000, 0.000)"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert_eq!(header.split(',').count(), 89);
    assert!(header.contains("tau7") && header.contains("z7"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["solver_method"], "rosenbrock");
    assert_eq!(summary["plant"], "urdf");
}

/// A small sweep of 7 runs for the Slurm tests: (directory, sweep file).
fn slurm_sweep(name: &str) -> (TestDir, PathBuf) {
    let dir = tmp(name);
    write(
        &dir,
        "base.toml",
        b"duration = 0.3\n[plant]\nq0 = [0.2, 0.2]\n[controller]\nkind = \"ctc\"\n",
    );
    let f = write(
        &dir,
        "mc.toml",
        b"base = \"base.toml\"\n[[axis]]\nkey = \"controller.kp\"\nvalues = [100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0]\n",
    );
    (dir, f)
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// `armctl sweep FILE --slurm TASKS --out JOB ARGS...`, which must succeed:
/// the Slurm sweep prepared in `JOB`. Returns its stdout.
fn prepare_slurm(
    f: &std::path::Path,
    tasks: usize,
    job: &std::path::Path,
    args: &[&str],
) -> String {
    let o = armctl()
        .arg("sweep")
        .arg(f)
        .args(["--slurm", &tasks.to_string(), "--out"])
        .arg(job)
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    text(&o.stdout)
}

/// Runs a job script as Slurm would run array task `task` (None: the merge job).
fn run_job(script: &std::path::Path, task: Option<usize>) -> std::process::Output {
    let mut c = Command::new("bash");
    c.arg(script).env("SLURM_CPUS_PER_TASK", "1");
    if let Some(t) = task {
        c.env("SLURM_ARRAY_TASK_ID", t.to_string());
    }
    c.output().unwrap()
}

#[test]
fn slurm_job_scripts_run_one_shard_per_task_and_merge_to_the_sweep() {
    let (dir, f) = slurm_sweep("slurm-scripts");
    let whole = dir.join("whole");
    let out = armctl()
        .arg("sweep")
        .arg(&f)
        .arg("--out")
        .arg(&whole)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    // Into a directory that holds another sweep's whole output: it goes,
    // and the directory stays incomplete until the merge job.
    let job = dir.join("job");
    let other = write(
        &dir,
        "other.toml",
        b"base = \"base.toml\"\n[[axis]]\nkey = \"controller.kp\"\nvalues = [50.0, 60.0]\n",
    );
    let out = armctl()
        .arg("sweep")
        .arg(&other)
        .arg("--out")
        .arg(&job)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(manifest(&job)["complete"], true);
    let stdout = prepare_slurm(
        &f,
        3,
        &job,
        &[
            "--threads",
            "2",
            "--partition",
            "short",
            "--time",
            "1:00:00",
            "--mem",
            "2G",
            "--account",
            "proj",
        ],
    );
    assert!(stdout.contains("an array of 3 tasks"), "{stdout}");
    assert_eq!(names(&job), ["manifest.json", "shards", "slurm"]);
    assert_eq!(manifest(&job)["complete"], false);
    assert!(stdout.contains("--resume"), "{stdout}");
    let array = job.join("slurm/sweep.sbatch");
    let merge = job.join("slurm/merge.sbatch");
    let script = std::fs::read_to_string(&array).unwrap();
    let exe = std::fs::canonicalize(env!("CARGO_BIN_EXE_armctl")).unwrap();
    let sweep_file = std::fs::canonicalize(&f).unwrap();
    for line in [
        "#SBATCH --array=0-2".to_string(),
        "#SBATCH --cpus-per-task=2".into(),
        "#SBATCH --partition=short".into(),
        "#SBATCH --time=1:00:00".into(),
        "#SBATCH --mem=2G".into(),
        "#SBATCH --account=proj".into(),
        "#SBATCH --job-name=armctl-mc".into(),
        format!("#SBATCH --output={}/slurm/logs/%x-%A_%a.out", job.display()),
        format!("ARMCTL={}", exe.display()),
        format!("SWEEP={}", sweep_file.display()),
        "K=$((SLURM_ARRAY_TASK_ID + 1))".into(),
    ] {
        assert!(
            script.lines().any(|l| l == line),
            "{line:?} not in\n{script}"
        );
    }
    assert!(job.join("slurm/logs").is_dir());
    // bash accepts both scripts.
    for s in [&array, &merge] {
        let st = Command::new("bash").arg("-n").arg(s).status().unwrap();
        assert!(st.success(), "{}", s.display());
    }
    // Outside an array job, the script says what is wrong.
    let o = Command::new("bash").arg(&array).output().unwrap();
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("SLURM_ARRAY_TASK_ID: is not set"),
        "{}",
        text(&o.stderr)
    );
    // Tasks 0 and 2 run; task 1 (shard 2) never does.
    for t in [0, 2] {
        let o = run_job(&array, Some(t));
        assert!(o.status.success(), "task {t}: {}", text(&o.stderr));
    }
    let o = run_job(&merge, None);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(err.contains("shard 2/3 is missing"), "{err}");
    assert!(
        err.contains(&format!("{}/shards/2: no sweep.json", job.display())),
        "{err}"
    );
    // --resume lists it and what it would submit.
    let o = armctl()
        .arg("sweep")
        .arg(&f)
        .args(["--slurm", "3", "--resume"])
        .arg(&job)
        .output()
        .unwrap();
    let stdout = text(&o.stdout);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(stdout.contains("2 of 3 shards complete"), "{stdout}");
    assert!(stdout.contains("shard 2/3: missing"), "{stdout}");
    assert!(stdout.contains("--array=1 "), "{stdout}");
    let o = run_job(&array, Some(1));
    assert!(o.status.success(), "{}", text(&o.stderr));
    let o = run_job(&merge, None);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        std::fs::read(whole.join("runs.csv")).unwrap(),
        std::fs::read(job.join("runs.csv")).unwrap()
    );
    let o = armctl()
        .arg("sweep")
        .arg(&f)
        .args(["--slurm", "3", "--resume"])
        .arg(&job)
        .output()
        .unwrap();
    assert!(
        text(&o.stdout).contains("nothing to resubmit"),
        "{}",
        text(&o.stdout)
    );
    assert_eq!(manifest(&job)["complete"], true);
    // A shard without its manifest, or with one that says incomplete, is
    // not complete, whatever its sweep.json says.
    std::fs::remove_file(job.join("shards/1/manifest.json")).unwrap();
    let m2 = job.join("shards/2/manifest.json");
    std::fs::write(
        &m2,
        std::fs::read_to_string(&m2)
            .unwrap()
            .replace("\"complete\": true", "\"complete\": false"),
    )
    .unwrap();
    let o = armctl()
        .arg("sweep")
        .arg(&f)
        .args(["--slurm", "3", "--resume"])
        .arg(&job)
        .output()
        .unwrap();
    let stdout = text(&o.stdout);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(stdout.contains("1 of 3 shards complete"), "{stdout}");
    assert!(
        stdout.contains("shard 1/3: incomplete: no readable manifest.json"),
        "{stdout}"
    );
    assert!(
        stdout.contains("shard 2/3: incomplete: manifest.json says the output is incomplete"),
        "{stdout}"
    );
    assert!(stdout.contains("--array=0-1 "), "{stdout}");
}

#[test]
fn slurm_commands_printed_for_the_user_are_shell_quoted() {
    let (dir, f) = slurm_sweep("slurm-quote");
    let job = dir.join("a;$(id) b");
    let stdout = prepare_slurm(&f, 2, &job, &[]);
    let j = job.to_str().unwrap();
    assert!(
        stdout.contains(&format!(" --slurm 2 --resume '{j}' --submit\n")),
        "{stdout}"
    );
    let o = armctl()
        .arg("sweep")
        .arg(&f)
        .args(["--slurm", "2", "--resume"])
        .arg(&job)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    for line in [
        format!("  sbatch --parsable --array=0-1 '{j}/slurm/sweep.sbatch'\n"),
        format!(
            "  sbatch --parsable --dependency=afterok:<array job id> '{j}/slurm/merge.sbatch'\n"
        ),
    ] {
        assert!(stdout.contains(&line), "{line:?} not in {stdout}");
    }
}

#[test]
fn an_out_that_is_a_file_exits_2_naming_it() {
    let (dir, f) = slurm_sweep("out-file");
    let scenario = dir.join("base.toml");
    let file = write(&dir, "notes.txt", b"keep");
    for out in [file.clone(), file.join("sub")] {
        let runs: [&[&std::ffi::OsStr]; 4] = [
            &["run".as_ref(), scenario.as_os_str(), "--no-plots".as_ref()],
            &["sweep".as_ref(), f.as_os_str()],
            &[
                "sweep".as_ref(),
                f.as_os_str(),
                "--slurm".as_ref(),
                "2".as_ref(),
            ],
            &["reproduce".as_ref()],
        ];
        for args in runs {
            let err = exits(2, armctl().args(args).arg("--out").arg(&out));
            assert!(
                err.contains(&format!("{}: not a directory", file.display())),
                "{args:?}: {err}"
            );
        }
    }
    assert_eq!(std::fs::read(&file).unwrap(), b"keep");
}

#[test]
fn slurm_options_out_of_range_exit_2_naming_the_option_and_value() {
    let (dir, f) = slurm_sweep("slurm-bad");
    let job = dir.join("job");
    prepare_slurm(&f, 2, &job, &[]);
    let other = write(
        &dir,
        "other.toml",
        b"base = \"base.toml\"\n[[axis]]\nkey = \"controller.kp\"\nvalues = [1.0, 2.0]\n",
    );
    let j = job.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--slurm", "0"], "`--slurm` = 0"),
        (&["--slurm", "8"], "`--slurm` = 8"),
        (&["--slurm", "-1"], "-1"),
        (&["--slurm", "two"], "'two'"),
        (&["--slurm", "2", "--time", "90min"], "`--time` = `90min`"),
        (&["--slurm", "2", "--mem", "2GB"], "`--mem` = `2GB`"),
        (
            &["--slurm", "2", "--partition", "a b"],
            "`--partition` = `a b`",
        ),
        (
            &["--slurm", "2", "--account", "$(id)"],
            "`--account` = `$(id)`",
        ),
        (
            &["--slurm", "2", "--threads", "0"],
            "invalid value '0' for '--threads <THREADS>': must be in [1, 256]",
        ),
        (
            &["--slurm", "2", "--threads", "999"],
            "invalid value '999' for '--threads <THREADS>': must be in [1, 256]",
        ),
        (&["--slurm", "2", "--shard", "1/2"], "--shard"),
        (&["--submit"], "--slurm"),
        (&["--slurm", "2", "--hold"], "--submit"),
        (
            &["--slurm", "2", "--out", j],
            "already holds the job scripts",
        ),
        (&["--slurm", "3", "--resume", j], "--slurm 3: "),
        (
            &["--slurm", "2", "--resume", "/nonexistent"],
            "/nonexistent",
        ),
        (&["--slurm", "2", "--resume", j, "--out", j], "--out"),
    ];
    for (args, needle) in cases {
        let err = exits(2, armctl().arg("sweep").arg(&f).args(*args));
        assert!(err.contains(needle), "{args:?}: {needle:?} not in {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    // Another sweep file, or the same file changed, is refused on --resume.
    let err = exits(
        2,
        armctl()
            .arg("sweep")
            .arg(&other)
            .args(["--slurm", "2", "--resume", j]),
    );
    assert!(err.contains("its job scripts run the sweep"), "{}", err);
    std::fs::write(
        &f,
        std::fs::read_to_string(&f)
            .unwrap()
            .replace("700.0", "800.0"),
    )
    .unwrap();
    let err = exits(
        2,
        armctl()
            .arg("sweep")
            .arg(&f)
            .args(["--slurm", "2", "--resume", j]),
    );
    assert!(err.contains("changed"), "{}", err);
}

/// Fake `sbatch`, `squeue` and `scancel` that log their arguments: sbatch
/// prints ids from 101 on (`ID;cluster`, as --parsable does on a
/// multi-cluster set-up), squeue prints `queue-ID` from the fake's
/// directory if there is one.
fn fake_slurm(dir: &std::path::Path) -> PathBuf {
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    std::fs::write(dir.join("next"), "101\n").unwrap();
    let scripts = [
        (
            "sbatch",
            "echo \"sbatch $*\" >> \"$FAKE/log\"\n\
             if [ -f \"$FAKE/fail\" ]; then cat \"$FAKE/fail\" >&2; exit 1; fi\n\
             n=$(cat \"$FAKE/next\"); echo $((n + 1)) > \"$FAKE/next\"; echo \"$n;test\"\n",
        ),
        (
            "squeue",
            "echo \"squeue $*\" >> \"$FAKE/log\"\n\
             prev=; for a in \"$@\"; do [ \"$prev\" = -j ] && id=$a; prev=$a; done\n\
             [ -f \"$FAKE/queue-$id\" ] && cat \"$FAKE/queue-$id\"; exit 0\n",
        ),
        ("scancel", "echo \"scancel $*\" >> \"$FAKE/log\"\n"),
    ];
    for (name, body) in scripts {
        let p = bin.join(name);
        std::fs::write(&p, format!("#!/bin/sh\n{body}")).unwrap();
        Command::new("chmod").arg("+x").arg(&p).status().unwrap();
    }
    bin
}

#[test]
fn slurm_submit_runs_sbatch_for_the_array_then_the_merge_and_resume_resubmits_the_rest() {
    let (dir, f) = slurm_sweep("slurm-submit");
    let fake = dir.join("fake");
    let bin = fake_slurm(&fake);
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap());
    let sweep = |args: &[&str]| {
        armctl()
            .arg("sweep")
            .arg(&f)
            .args(args)
            .env("PATH", &path)
            .env("FAKE", &fake)
            .output()
            .unwrap()
    };
    let log = || std::fs::read_to_string(fake.join("log")).unwrap_or_default();
    let job = dir.join("job");
    let j = job.to_str().unwrap();
    let o = sweep(&["--slurm", "3", "--out", j, "--submit", "--hold"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(
        stdout.contains("array job 101: tasks 0-2 (shards 1-3 of 3)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("merge job 102: after every task of 101"),
        "{stdout}"
    );
    assert!(stdout.contains("scontrol release 101"), "{stdout}");
    assert_eq!(
        log(),
        format!(
            "sbatch --parsable --hold {j}/slurm/sweep.sbatch\n\
             sbatch --parsable --dependency=afterok:101 {j}/slurm/merge.sbatch\n"
        )
    );
    assert_eq!(
        std::fs::read_to_string(job.join("slurm/submitted")).unwrap(),
        "array 101 0-2\nmerge 102 afterok:101\n"
    );
    // Shard 1 finished; shards 2 and 3 were cancelled.
    let o = run_job(&job.join("slurm/sweep.sbatch"), Some(0));
    assert!(o.status.success(), "{}", text(&o.stderr));
    // While a task of the array is in the queue, resume refuses.
    std::fs::write(fake.join("queue-101"), "101_2 PENDING\n").unwrap();
    let o = sweep(&["--slurm", "3", "--resume", j, "--submit"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("101_2 PENDING"),
        "{}",
        text(&o.stderr)
    );
    assert!(!log().contains("scancel"));
    // Once it has left, the merge job that can never run is cancelled, and
    // the two missing shards are resubmitted with the options given.
    std::fs::remove_file(fake.join("queue-101")).unwrap();
    std::fs::write(fake.join("queue-102"), "PENDING DependencyNeverSatisfied\n").unwrap();
    std::fs::write(fake.join("log"), "").unwrap();
    let o = sweep(&[
        "--slurm", "3", "--resume", j, "--submit", "--time", "2:00:00",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(stdout.contains("1 of 3 shards complete"), "{stdout}");
    assert!(stdout.contains("cancelled merge job 102"), "{stdout}");
    assert!(
        stdout.contains("array job 103: tasks 1-2 (shards 2, 3 of 3)"),
        "{stdout}"
    );
    let calls: Vec<String> = log().lines().map(String::from).collect();
    assert_eq!(
        calls[calls.len() - 3..],
        [
            "scancel 102".to_string(),
            format!("sbatch --parsable --array=1-2 --time=2:00:00 {j}/slurm/sweep.sbatch"),
            format!(
                "sbatch --parsable --dependency=afterok:103 --time=2:00:00 {j}/slurm/merge.sbatch"
            ),
        ]
    );
    std::fs::remove_file(fake.join("queue-102")).unwrap();
    // All shards done but no merge: the merge job alone.
    for t in [1, 2] {
        assert!(run_job(&job.join("slurm/sweep.sbatch"), Some(t))
            .status
            .success());
    }
    std::fs::write(fake.join("log"), "").unwrap();
    let o = sweep(&["--slurm", "3", "--resume", j, "--submit"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        log().ends_with(&format!("sbatch --parsable {j}/slurm/merge.sbatch\n")),
        "{}",
        log()
    );
    assert!(
        text(&o.stdout).contains("merge job 105"),
        "{}",
        text(&o.stdout)
    );
    // sbatch refusing is exit 1 with its message; no sbatch at all says so.
    std::fs::write(
        fake.join("fail"),
        "sbatch: error: invalid partition specified: nope\n",
    )
    .unwrap();
    let other = dir.join("job2");
    let o = sweep(&["--slurm", "3", "--out", other.to_str().unwrap(), "--submit"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("invalid partition specified"),
        "{}",
        text(&o.stderr)
    );
    let o = armctl()
        .arg("sweep")
        .arg(&f)
        .args(["--slurm", "3", "--out"])
        .arg(dir.join("job3"))
        .arg("--submit")
        .env("PATH", dir.join("empty"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("sbatch not found"),
        "{}",
        text(&o.stderr)
    );
    // The scripts are written all the same, for submission by hand.
    assert!(dir.join("job3/slurm/sweep.sbatch").is_file());
}

#[test]
fn check_takes_a_tuning_file_and_run_names_it() {
    // `check` read a tuning file as a scenario ("unknown field `budget`").
    let file =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/tune/exp1.toml");
    let out = armctl().arg("check").arg(&file).output().unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        said.contains("ok (tuning file: 1 training and 5 held-out cases)"),
        "{said}"
    );
    let dir = tmp("tuning-file-run");
    let err = exits(
        2,
        armctl()
            .arg("run")
            .arg(&file)
            .arg("--out")
            .arg(dir.join("o")),
    );
    assert!(
        err.contains("this is a tuning file") && err.contains("armctl tune"),
        "{err}"
    );
    // A tuning file whose case is bad is refused by `check`, naming it.
    let bad = write(
        &dir,
        "t.toml",
        b"budget = 10\ncontrollers = [\"pd\"]\n[[train]]\nname = \"a\"\nscenario = \"missing.toml\"\n[objective]\nterms = [{ metric = \"rms\", weight = 1.0 }]\n",
    );
    let err = exits(2, armctl().arg("check").arg(&bad));
    assert!(err.contains("missing.toml"), "{err}");
}

#[test]
fn an_argument_longer_than_any_path_is_refused_without_echoing_it() {
    let dir = tmp("long-argument");
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/basic/open-loop.toml");
    let long = dir.join("z".repeat(50_000));
    for args in [
        vec![
            "run".as_ref(),
            file.as_os_str(),
            "--out".as_ref(),
            long.as_os_str(),
        ],
        vec![
            "merge".as_ref(),
            long.as_os_str(),
            "--out".as_ref(),
            dir.as_os_str(),
        ],
    ] {
        let err = exits(2, armctl().args(&args));
        assert!(err.len() < 400, "{} bytes: {}", err.len(), &err[..200]);
        assert!(
            err.contains("bytes long") && err.contains("characters)"),
            "{err}"
        );
    }
    // At the limit, the system's own error, not this one.
    let at_limit = "y".repeat(4096);
    let out = armctl().args(["check", &at_limit]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(!String::from_utf8_lossy(&out.stderr).contains("bytes long"));
}

/// Standard output or error that cannot be written (a full disk behind
/// it, a pipe whose reader has gone) is the command's I/O error, exit code
/// 1 with a message, never `println!`'s panic (exit 101); a run's output
/// directory is whole all the same.
#[test]
fn an_unwritable_standard_output_or_error_is_an_error_not_a_panic() {
    let scenario = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/basic/open-loop.toml");
    let full = || {
        std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap()
    };
    // `check` prints its summary: onto a full device.
    let err = exits(1, armctl().arg("check").arg(&scenario).stdout(full()));
    assert!(err.contains("writing to standard output"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // So do --help and --version (were exit 0, the text dropped).
    for args in [
        &["--help"][..],
        &["--version"],
        &["run", "--help"],
        &["help"],
    ] {
        let err = exits(1, armctl().args(args).stdout(full()));
        assert!(
            err.starts_with("error: writing to standard output: No space left on device"),
            "{args:?}: {err}"
        );
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let err = exits(1, armctl().args(args).stdout(writer));
        assert!(
            err.contains("writing to standard output"),
            "{args:?}: {err}"
        );
        assert!(
            armctl().args(args).output().unwrap().status.success(),
            "{args:?}"
        );
    }
    // Into a pipe nobody reads.
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let err = exits(1, armctl().arg("check").arg(&scenario).stdout(writer));
    assert!(err.contains("writing to standard output"), "{err}");
    assert!(
        err.contains("Broken pipe") || err.contains("os error 32"),
        "{err}"
    );
    // Bad input with standard error full: still exit 2.
    let dir = tmp("unwritable-stdio");
    let bad = write(dir.path(), "bad.toml", b"duration = -1.0\n");
    let out = armctl()
        .arg("check")
        .arg(&bad)
        .stderr(full())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    // A run whose summary line cannot be printed: exit 1, its directory whole.
    let out_dir = dir.path().join("run");
    let mut thin = std::fs::read_to_string(&scenario).unwrap();
    thin = thin.replace("duration = 5.0", "duration = 0.01");
    let short = write(dir.path(), "short.toml", thin.as_bytes());
    let err = exits(
        1,
        armctl()
            .arg("run")
            .arg(&short)
            .arg("--out")
            .arg(&out_dir)
            .arg("--no-plots")
            .stdout(full()),
    );
    assert!(err.contains("writing to standard output"), "{err}");
    let manifest = std::fs::read_to_string(out_dir.join("manifest.json")).unwrap();
    assert!(manifest.contains("\"complete\": true"), "{manifest}");
}

#[test]
fn a_killed_command_leaves_nothing_beside_the_next_commands_output() {
    let dir = tmp("killed-then-other");
    let long = write(
        &dir,
        "long.toml",
        b"duration = 5.0\n[controller]\nkind = \"pd\"\n",
    );
    let short = write(
        &dir,
        "short.toml",
        b"duration = 0.05\n[controller]\nkind = \"pd\"\n",
    );
    let sweep = write(
        &dir,
        "sweep.toml",
        b"base = \"short.toml\"\n[[axis]]\nkey = \"controller.kp\"\nvalues = [100.0, 200.0]\n",
    );
    let sweep_names = [
        "manifest.json",
        "report.md",
        "runs.csv",
        "sweep.json",
        "sweep.png",
        "sweep.svg",
    ];
    let out = dir.join("out");
    // A run killed while it writes trajectory.csv (SIGXFSZ), then a sweep
    // into the same directory: the killed run's trajectory.csv goes.
    run_killed_past_1mb(&long, &out);
    assert_eq!(names(&out), ["manifest.json", "trajectory.csv"]);
    assert_eq!(manifest(&out)["complete"], false);
    let swept = |out: &std::path::Path| {
        let o = armctl()
            .arg("sweep")
            .arg(&sweep)
            .arg("--out")
            .arg(out)
            .args(["--threads", "1"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    swept(&out);
    assert_eq!(names(&out), sweep_names);
    // As an armctl that did not list its files ahead left a killed run:
    // the same.
    let legacy = dir.join("legacy");
    std::fs::create_dir_all(&legacy).unwrap();
    write(
        &legacy,
        "manifest.json",
        br#"{"command":"run","complete":false,"files":[]}"#,
    );
    write(&legacy, "trajectory.csv", b"t,q1\n0,0\n");
    swept(&legacy);
    assert_eq!(names(&legacy), sweep_names);
    // A sweep killed while it runs (its runs.csv and sweep.json written,
    // the manifest incomplete, as it leaves them), then a run: the sweep's
    // files go.
    let killed = dir.join("killed-sweep");
    std::fs::create_dir_all(&killed).unwrap();
    for m in [
        r#"{"command":"sweep","complete":false,"files":[]}"#.to_string(),
        serde_json::json!({
            "command": "sweep",
            "complete": false,
            "files": sweep_names
                .iter()
                .filter(|n| **n != "manifest.json")
                .map(|n| serde_json::json!({"path": n, "bytes": 0}))
                .collect::<Vec<_>>(),
        })
        .to_string(),
    ] {
        write(&killed, "manifest.json", m.as_bytes());
        write(&killed, "runs.csv", b"index,controller.kp\n0,100\n");
        write(&killed, "sweep.json", b"{}");
        let o = armctl()
            .arg("run")
            .arg(&short)
            .arg("--out")
            .arg(&killed)
            .arg("--no-plots")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(
            names(&killed),
            [
                "manifest.json",
                "scenario.toml",
                "summary.json",
                "trajectory.csv"
            ],
            "{m}"
        );
        assert_eq!(manifest(&killed)["complete"], true);
    }
}

#[test]
fn an_input_urdf_in_the_output_directory_is_refused_and_kept() {
    // The URDF a scenario reads, inside --out and listed in the old
    // manifest, is an input as the scenario is: run, sweep, compare and
    // tune refuse, exit 2, and the URDF stays.
    let dir = tmp("urdf-input");
    let urdf_text = std::fs::read(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../robots/two-link/two-link.urdf"),
    )
    .unwrap();
    let od = dir.join("od");
    std::fs::create_dir_all(&od).unwrap();
    let urdf = write(&od, "robot.urdf", &urdf_text);
    write(
        &dir,
        "s.toml",
        b"duration = 0.02\n[plant]\nurdf = \"od/robot.urdf\"\n[controller]\nkind = \"pd\"\n",
    );
    write(
        &dir,
        "sw.toml",
        b"base = \"s.toml\"\n[[axis]]\nkey = \"controller.kp\"\nvalues = [100.0, 200.0]\n",
    );
    write(
        &dir,
        "t.toml",
        b"budget = 2\ncontrollers = [\"pd\"]\n[[train]]\nname = \"a\"\nscenario = \"s.toml\"\n[objective]\nterms = [{ metric = \"rms\", weight = 1.0 }]\n",
    );
    for (command, file) in [
        ("run", "s.toml"),
        ("sweep", "sw.toml"),
        ("compare", "s.toml"),
        ("tune", "t.toml"),
    ] {
        // The manifest of an earlier run there listing it (as a stale file
        // to remove), and (for the names each command writes) none.
        write(
            &od,
            "manifest.json",
            br#"{"command":"run","complete":true,"files":[{"path":"robot.urdf","bytes":1}]}"#,
        );
        let mut cmd = armctl();
        cmd.current_dir(&dir)
            .arg(command)
            .arg(file)
            .arg("--out")
            .arg("od");
        match command {
            "compare" => cmd.args(["--controllers", "pd"]),
            "sweep" | "tune" => cmd.args(["--threads", "1"]),
            _ => cmd.arg("--no-plots"),
        };
        let err = exits(2, &mut cmd);
        assert!(
            err.contains("would overwrite this input file")
                && err.contains("robot.urdf is listed in its manifest.json as a file of the earlier `armctl run` output"),
            "{command}: {err}"
        );
        assert_eq!(std::fs::read(&urdf).unwrap(), urdf_text, "{command}");
        assert_eq!(names(&od), ["manifest.json", "robot.urdf"], "{command}");
    }
}

#[test]
fn a_prepared_slurm_directory_is_refused_by_every_other_writer_and_its_jobs_still_write() {
    use std::ffi::OsStr;
    let (dir, f) = slurm_sweep("slurm-refused");
    let base = dir.join("base.toml");
    let whole = dir.join("whole");
    let o = armctl()
        .arg("sweep")
        .arg(&f)
        .arg("--out")
        .arg(&whole)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let tuning = write(
        &dir,
        "tune.toml",
        b"seed = 1\nbudget = 1\ncontrollers = [\"ctc\"]\n[[train]]\nname = \"t\"\nscenario = \"base.toml\"\n\
          [objective]\nterms = [{ metric = \"rms\", weight = 1.0 }]\n",
    );
    let job = dir.join("job");
    prepare_slurm(&f, 2, &job, &[]);
    let before = contents(&job);
    let writers: [&[&OsStr]; 7] = [
        &["run".as_ref(), base.as_os_str(), "--no-plots".as_ref()],
        &["sweep".as_ref(), f.as_os_str()],
        &[
            "sweep".as_ref(),
            f.as_os_str(),
            "--shard".as_ref(),
            "1/2".as_ref(),
        ],
        &[
            "compare".as_ref(),
            base.as_os_str(),
            "--controllers".as_ref(),
            "ctc".as_ref(),
        ],
        &["tune".as_ref(), tuning.as_os_str()],
        &["reproduce".as_ref()],
        &["merge".as_ref(), whole.as_os_str()],
    ];
    for args in writers {
        let err = exits(2, armctl().args(args).arg("--out").arg(&job));
        let needles = if args[0] == "merge" {
            vec![format!(
                "{}: not one of the shards of the Slurm sweep in {}",
                whole.display(),
                job.display()
            )]
        } else {
            vec![
                format!("{}: a Slurm sweep's directory", job.display()),
                format!("--slurm 2 --resume {} --submit", job.display()),
                format!(
                    "`armctl {}` does not write into it",
                    args[0].to_string_lossy()
                ),
                format!("rm -r {}", job.display()),
            ]
        };
        for needle in needles {
            assert!(err.contains(&needle), "{args:?}: {needle:?} not in {err}");
        }
        assert_eq!(contents(&job), before, "{args:?} touched nothing");
    }
    assert_eq!(manifest(&job)["complete"], false);
    // The array's tasks and the merge job write as before.
    let (array, merge) = (
        job.join("slurm/sweep.sbatch"),
        job.join("slurm/merge.sbatch"),
    );
    for t in [0, 1] {
        let o = run_job(&array, Some(t));
        assert!(o.status.success(), "task {t}: {}", text(&o.stderr));
    }
    let o = run_job(&merge, None);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        std::fs::read(whole.join("runs.csv")).unwrap(),
        std::fs::read(job.join("runs.csv")).unwrap()
    );
    assert_eq!(manifest(&job)["complete"], true);
    // Merged, it is still the Slurm sweep's directory.
    let err = exits(
        2,
        armctl()
            .arg("run")
            .arg(&base)
            .arg("--no-plots")
            .arg("--out")
            .arg(&job),
    );
    assert!(err.contains("a Slurm sweep's directory"), "{err}");
    // The merge checks each row's axis values against the sweep's draws:
    // run 1 (shard 2) edited to another value of the same length (its
    // manifest still agrees) is refused, naming the shard, row and column.
    let shard2 = job.join("shards/2/runs.csv");
    let rows = std::fs::read_to_string(&shard2).unwrap();
    assert!(rows.contains("\n1,200.0,"), "{rows}");
    std::fs::write(&shard2, rows.replace("\n1,200.0,", "\n1,250.0,")).unwrap();
    let o = run_job(&merge, None);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    for needle in [
        format!("{}/shards/2: runs.csv: row `1,250.0,", job.display()),
        "(run 1): column 2 (`controller.kp`) is 250.0".to_string(),
        "gives run 1 200.0".to_string(),
    ] {
        assert!(err.contains(&needle), "{needle:?} not in {err}");
    }
    std::fs::write(&shard2, &rows).unwrap();
    let shards = [job.join("shards/1"), job.join("shards/2")];
    let o = armctl()
        .arg("merge")
        .args(&shards)
        .arg("--out")
        .arg(&job)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("every row's axis values those"),
        "{}",
        text(&o.stdout)
    );
    // Without the sweep file there is nothing to check against: said so.
    let moved = dir.join("moved.toml");
    std::fs::rename(&f, &moved).unwrap();
    let o = armctl()
        .arg("merge")
        .args(&shards)
        .arg("--out")
        .arg(dir.join("elsewhere"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("note: the axis values were not checked"),
        "{}",
        text(&o.stderr)
    );
    std::fs::rename(&moved, &f).unwrap();
    // A shard of another sweep in its place is not merged into it.
    let other = write(
        &dir,
        "other.toml",
        b"base = \"base.toml\"\n[[axis]]\nkey = \"controller.kp\"\nvalues = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]\n",
    );
    let o = armctl()
        .arg("sweep")
        .arg(&other)
        .args(["--shard", "2/2", "--out"])
        .arg(&shards[1])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let o = run_job(&merge, None);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains(&format!(
            "{}/shards/2: holds another sweep or shard than the Slurm sweep in",
            job.display()
        )),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn resume_says_the_urdfs_bytes_are_part_of_the_sweeps_content() {
    let dir = tmp("slurm-urdf");
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let urdf = dir.join("arm.urdf");
    std::fs::copy(format!("{root}/robots/panda/panda.urdf"), &urdf).unwrap();
    let open_loop = std::fs::read_to_string(format!("{root}/scenarios/panda/open-loop.toml"))
        .unwrap()
        .replace("../../robots/panda/panda.urdf", "arm.urdf");
    write(&dir, "base.toml", open_loop.as_bytes());
    let f = write(
        &dir,
        "s.toml",
        b"base = \"base.toml\"\n[[axis]]\nkey = \"plant.q0[0]\"\nvalues = [0.0, 0.1]\n",
    );
    let job = dir.join("job");
    prepare_slurm(&f, 2, &job, &[]);
    let resume = || {
        let mut c = armctl();
        c.arg("sweep")
            .arg(&f)
            .args(["--slurm", "2", "--resume"])
            .arg(&job);
        c
    };
    assert!(resume().output().unwrap().status.success());
    // Only the URDF changes (a comment): the content has changed, and the
    // message says that the URDF's bytes are part of it.
    let mut bytes = std::fs::read(&urdf).unwrap();
    bytes.extend_from_slice(b"<!-- edited -->\n");
    std::fs::write(&urdf, bytes).unwrap();
    let err = exits(2, &mut resume());
    for needle in [
        "the sweep's content has changed since",
        "the base's URDF",
        "arm.urdf",
    ] {
        assert!(err.contains(needle), "{needle:?} not in {err}");
    }
}

#[test]
fn a_path_the_system_refuses_exits_2_shortened_with_the_reason() {
    // Was exit 1 and the path whole (up to 4 KB) in "File name too long"
    // for --out, and the path whole for --tuned, merge's shards and
    // --resume: a 300-byte component is under PATH_MAX, so it got past the
    // argument check.
    let d = tmp("path-errors");
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/basic/open-loop.toml");
    let sweep = write(
        &d,
        "sweep.toml",
        format!(
            "base = {:?}\n[[axis]]\nkey = \"duration\"\nvalues = [0.01, 0.02]\n",
            file.to_str().unwrap()
        )
        .as_bytes(),
    );
    let long = d.join("a".repeat(300));
    let nested = long.join("b");
    let below_file = file.join("out");
    let loop_dir = d.join("loop");
    #[cfg(unix)]
    std::os::unix::fs::symlink(&loop_dir, &loop_dir).unwrap();
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let f = s(&file);
    let too_long = "File name too long";
    let mut cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["run".into(), f.clone(), "--out".into(), s(&long)],
            too_long,
        ),
        (
            vec!["run".into(), f.clone(), "--out".into(), s(&nested)],
            too_long,
        ),
        (vec!["run".into(), s(&long.join("x.toml"))], too_long),
        (vec!["check".into(), s(&long)], too_long),
        (
            vec![
                "compare".into(),
                f.clone(),
                "--tuned".into(),
                s(&long),
                "--out".into(),
                s(&d.join("c")),
            ],
            too_long,
        ),
        (
            vec![
                "compare".into(),
                f.clone(),
                "--controllers".into(),
                "pd".into(),
                "--out".into(),
                s(&long),
            ],
            too_long,
        ),
        (
            vec!["sweep".into(), s(&sweep), "--out".into(), s(&nested)],
            too_long,
        ),
        (
            vec![
                "sweep".into(),
                s(&sweep),
                "--slurm".into(),
                "2".into(),
                "--resume".into(),
                s(&long),
            ],
            too_long,
        ),
        (
            vec!["merge".into(), s(&long), "--out".into(), s(&d.join("m"))],
            too_long,
        ),
        (
            vec!["reproduce".into(), "--out".into(), s(&nested)],
            too_long,
        ),
        (vec!["dynamics".into(), s(&long.join("arm.urdf"))], too_long),
        (vec!["run".into(), s(&below_file)], "Not a directory"),
    ];
    #[cfg(unix)]
    cases.extend([
        (
            vec![
                "run".into(),
                f.clone(),
                "--out".into(),
                s(&loop_dir.join("out")),
            ],
            "symbolic links",
        ),
        (vec!["run".into(), s(&loop_dir)], "symbolic links"),
    ]);
    for (args, reason) in cases {
        let err = exits(2, armctl().args(&args));
        let what = args[..args.len().min(3)].join(" ");
        assert!(err.len() < 600, "{what}: {} bytes: {err}", err.len());
        assert!(err.contains(reason), "{what}: {err}");
        if args.iter().any(|a| a.contains(&"a".repeat(300))) {
            assert!(
                !err.contains(&"a".repeat(300)) && err.contains("characters)"),
                "{what}: {err}"
            );
        }
    }
    // Nothing was made, nor anything below the loop.
    assert!(!d.join("c").exists() && !d.join("m").exists());
    // Not even the directories above a name too long.
    let fresh = d.join("new").join("a".repeat(300));
    exits(2, armctl().arg("run").arg(&file).arg("--out").arg(&fresh));
    assert!(!d.join("new").exists());
}

#[test]
fn the_run_line_writes_huge_torques_short_and_one_sample_singular() {
    // Was: peak |tau| = (370342194848297823479...912.000, ...) in 300 digits,
    // and "1 samples".
    let d = tmp("huge-torque");
    let file = d.join("s.toml");
    std::fs::write(
        &file,
        "duration = 0.01\n[sensor]\nvelocity = true\nvelocity_noise = 1e300\n[controller]\nkind = \"pd\"\nvelocity = \"measured\"\n",
    )
    .unwrap();
    let out = armctl()
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(d.join("o"))
        .arg("--no-plots")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    let line = String::from_utf8(out.stdout).unwrap();
    assert!(line.contains(": 1 sample, t_end = 0 s"), "{line}");
    let peak = line.split("peak |tau| = (").nth(1).unwrap();
    let peak = peak.split(')').next().unwrap();
    for x in peak.split(", ") {
        assert!(x.len() <= 12 && x.contains('e'), "{line}");
        assert!(x.parse::<f64>().unwrap() > 1e290, "{line}");
    }
}
