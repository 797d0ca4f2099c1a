//! The `armctl` binary: exit codes, files written, messages.

use std::path::PathBuf;
use std::process::Command;

fn armctl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_armctl"))
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("armctl-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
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
    let killed = armctl_limited(2048, false)
        .arg("run")
        .arg(&long)
        .arg("--out")
        .arg(&out)
        .arg("--no-plots")
        .output()
        .unwrap();
    assert_eq!(killed.status.code(), None, "killed by a signal");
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
        let o = armctl()
            .current_dir(&cwd)
            .arg("run")
            .arg(&file)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("would overwrite this input file"), "{err}");
        assert_eq!(std::fs::read(&f).unwrap(), text);
    }
    // compare writes no scenario.toml, but comparison.md.
    let md = write(&dir, "comparison.md", text);
    let o = armctl()
        .arg("compare")
        .arg(&md)
        .arg("--out")
        .arg(&dir)
        .args(["--controllers", "pd"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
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
    let o = armctl()
        .arg("run")
        .arg(out.join("scenario.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(std::fs::read(out.join("scenario.toml")).unwrap(), resolved);
    assert_eq!(
        manifest(&out)["complete"],
        true,
        "the earlier output is untouched"
    );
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
    let m = armctl()
        .arg("merge")
        .arg(&out)
        .arg("--out")
        .arg(dir.join("m"))
        .output()
        .unwrap();
    assert_eq!(m.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&m.stderr).contains("incomplete"));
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
    let out = armctl()
        .arg("check")
        .arg(dir.join("missing.toml"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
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
        .filter(|l| (1..=5).any(|k| l.starts_with(&format!("| {k}. "))))
        .collect();
    assert_eq!(claim_rows.len(), 5, "{report}");
    for row in claim_rows {
        // Every design column says reproduced or not reproduced, with a number.
        let cells: Vec<&str> = row.split(" | ").skip(1).collect();
        assert!(cells.len() >= 5, "{row}");
        for c in cells {
            assert!(
                c.contains("reproduced") && c.chars().any(|ch| ch.is_ascii_digit()),
                "{c}"
            );
        }
    }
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
    let out = armctl()
        .args(["compare"])
        .arg(&f)
        .arg("--out")
        .arg(dir.join("bad"))
        .args(["--controllers", "pd,lqr"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("lqr"));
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
    let out = armctl()
        .arg("sweep")
        .arg(&f)
        .arg("--out")
        .arg(dir.join("bad"))
        .args(["--shard", "3/2"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = armctl()
        .arg("merge")
        .arg(dir.join("s1"))
        .arg("--out")
        .arg(dir.join("m2"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing"));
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
        (vec!["--tau", "1,nan"], "not a finite number"),
        (vec!["--q", "1,2", "--q", "3,4"], "--q"),
        (vec!["--q", "1e200,0", "--v", "1e200,0"], "not finite"),
    ] {
        let out = armctl()
            .arg("dynamics")
            .arg(&urdf)
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    let panda = format!("{root}/robots/panda/panda.urdf");
    let out = armctl().args(["dynamics", &panda]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("tip_link"));
    let out = armctl()
        .args(["dynamics", &panda, "--tip-link", "panda_hand", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["joint_names"].as_array().unwrap().len(), 7);
    let out = armctl()
        .args(["dynamics", "/nonexistent.urdf"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent.urdf"));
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
    let out = armctl()
        .args(["dynamics", &panda, "--tip-link", "panda_hand"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--tip-link"));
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
