//! Sweeps: determinism across threads and shards, merging, failures recorded.

use crate::tmp::TestDir;
use armctl::scenario::sweep::Sweep;
use armctl_report::sweep::{
    merge, reference_table, run_row, run_row_with, run_sweep, SweepOptions,
};
use std::path::{Path, PathBuf};

/// `armctl-sweep-PID-NAME` in the temp directory, removed when dropped.
fn dir(name: &str) -> TestDir {
    TestDir::new("sweep", name)
}

fn files(d: &Path, sweep: &str) -> Sweep {
    std::fs::write(
        d.join("base.toml"),
        "duration = 0.5\n[plant]\nq0 = [0.2, 0.2]\n[controller]\nkind = \"faftpc\"\npreset = \"repaired\"\n[sensor]\nposition_noise = 1e-5\n",
    )
    .unwrap();
    std::fs::write(d.join("sweep.toml"), sweep).unwrap();
    Sweep::from_path(&d.join("sweep.toml")).unwrap()
}

const MC: &str = "base = \"base.toml\"\nseed = 9\nmode = \"random\"\nsamples = 13\n\
[[axis]]\nkey = \"friction.mu2\"\nrelative = true\ndistribution = { kind = \"uniform\", low = 0.5, high = 1.5 }\n\
[[axis]]\nkey = \"plant.q0\"\ndistribution = { kind = \"normal\", mean = 0.2, std = 0.05 }\n";

/// Rewrites `d`'s manifest to the sizes its files have now, as if the
/// damaged files below had been written so: the checks of the rows
/// themselves must catch them.
fn reseal(d: &Path) {
    let mut m = armctl_report::output::read_manifest(d).unwrap();
    for f in &mut m.files {
        f.bytes = std::fs::metadata(d.join(&f.path)).unwrap().len();
    }
    std::fs::write(
        d.join("manifest.json"),
        serde_json::to_string_pretty(&m).unwrap(),
    )
    .unwrap();
}

fn run(s: &Sweep, out: &Path, threads: usize, shard: Option<(usize, usize)>) {
    let opts = SweepOptions {
        threads: Some(threads),
        shard,
        progress: &|_, _| {},
    };
    run_sweep(s, out, &opts).unwrap();
}

#[test]
fn same_bytes_for_any_thread_count_and_for_merged_shards() {
    let d = dir("det");
    let s = files(&d, MC);
    run(&s, &d.join("t1"), 1, None);
    run(&s, &d.join("t2"), 2, None);
    // More workers than cores: rows finish out of order and wait for the
    // in-order writer.
    run(&s, &d.join("t5"), 5, None);
    let whole = std::fs::read(d.join("t1/runs.csv")).unwrap();
    assert_eq!(whole, std::fs::read(d.join("t2/runs.csv")).unwrap());
    assert_eq!(whole, std::fs::read(d.join("t5/runs.csv")).unwrap());
    let text = String::from_utf8(whole.clone()).unwrap();
    assert_eq!(text.lines().count(), 14);
    for k in 1..=3 {
        run(&s, &d.join(format!("s{k}")), 2, Some((k, 3)));
    }
    let shards: Vec<PathBuf> = (1..=3).map(|k| d.join(format!("s{k}"))).collect();
    let refs: Vec<&Path> = shards.iter().map(|p| p.as_path()).collect();
    merge(&refs, &d.join("merged")).unwrap();
    assert_eq!(whole, std::fs::read(d.join("merged/runs.csv")).unwrap());
    // Different runs got different noise (their own seeds) and values.
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_ne!(rows[0].split(',').nth(1), rows[1].split(',').nth(1));
}

#[test]
fn merge_rejects_overlapping_and_missing_shards() {
    let d = dir("merge");
    let s = files(&d, MC);
    run(&s, &d.join("a"), 2, Some((1, 2)));
    run(&s, &d.join("b"), 2, Some((2, 2)));
    let missing = merge(&[d.join("a").as_path()], &d.join("m1"))
        .unwrap_err()
        .to_string();
    assert!(missing.contains("missing"), "{missing}");
    let overlap = merge(
        &[
            d.join("a").as_path(),
            d.join("a").as_path(),
            d.join("b").as_path(),
        ],
        &d.join("m2"),
    )
    .unwrap_err()
    .to_string();
    assert!(overlap.contains("more than one shard"), "{overlap}");
    // A shard of another sweep is refused.
    let other = dir("merge-other");
    let s2 = files(&other, &MC.replace("seed = 9", "seed = 10"));
    run(&s2, &other.join("b"), 2, Some((2, 2)));
    let foreign = merge(
        &[d.join("a").as_path(), other.join("b").as_path()],
        &d.join("m3"),
    )
    .unwrap_err()
    .to_string();
    assert!(foreign.contains("another sweep"), "{foreign}");
}

#[test]
fn diverging_and_invalid_runs_are_recorded_and_the_rest_go_on() {
    let d = dir("fail");
    // PD with a derivative gain far beyond what a 10 ms hold tolerates diverges;
    // a negative gain is invalid; the others complete.
    std::fs::write(d.join("base.toml"), "duration = 2.0\n[plant]\nq0 = [0.1, 0.1]\n[friction]\nmodel = \"none\"\n[controller]\nkind = \"pd\"\n[sim]\ncontrol_period = 0.01\nmax_speed = 100.0\n").unwrap();
    std::fs::write(d.join("sweep.toml"), "base = \"base.toml\"\n[[axis]]\nkey = \"controller.kd\"\nvalues = [10.0, 5000.0, -1.0, 20.0]\n").unwrap();
    let s = Sweep::from_path(&d.join("sweep.toml")).unwrap();
    run(&s, &d.join("out"), 2, None);
    let text = std::fs::read_to_string(d.join("out/runs.csv")).unwrap();
    let status: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap())
        .collect();
    assert_eq!(status, ["ok", "diverged", "invalid", "ok"]);
    let report = std::fs::read_to_string(d.join("out/report.md")).unwrap();
    assert!(
        report.contains("1 diverged") && report.contains("1 invalid"),
        "{report}"
    );
    assert!(d.join("out/sweep.png").exists());
}

#[test]
fn bad_sweep_files_name_the_field() {
    let d = dir("bad");
    for (text, needle) in [
        ("base = \"base.toml\"\n[[axis]]\nkey = \"friction.fss\"\nvalues = [1.0]\n", "friction.fss"),
        ("base = \"base.toml\"\n[[axis]]\nkey = \"friction.fs\"\nvalues = [1.0]\nrange = { start = 0.0, stop = 1.0, steps = 3 }\n", "exactly one"),
        ("base = \"base.toml\"\n[[axis]]\nkey = \"friction.fs\"\ndistribution = { kind = \"uniform\", low = 0.0, high = 1.0 }\n", "random"),
        ("base = \"base.toml\"\nmode = \"random\"\n[[axis]]\nkey = \"friction.fs\"\nvalues = [1.0]\n", "samples"),
        ("base = \"missing.toml\"\n[[axis]]\nkey = \"friction.fs\"\nvalues = [1.0]\n", "missing.toml"),
        ("base = \"base.toml\"\nbogus = 1\n[[axis]]\nkey = \"friction.fs\"\nvalues = [1.0]\n", "bogus"),
    ] {
        std::fs::write(d.join("base.toml"), "duration = 0.5\n").unwrap();
        std::fs::write(d.join("sweep.toml"), text).unwrap();
        let err = Sweep::from_path(&d.join("sweep.toml")).unwrap_err();
        assert!(err.is_bad_input() && err.to_string().contains(needle), "{text}: {err}");
    }
}

#[test]
fn streamed_metrics_equal_the_metrics_of_the_kept_trace() {
    // A sweep row's metrics come from the rows as they are simulated, with
    // no trace kept; they must be the same bits as those of the trace, for a
    // completed run (past the 2 s transient, noisy sensor, logging every
    // other sample) and for a diverging one (the printed design at 1 ms).
    use armctl::metrics::{MetricSettings, Metrics, MetricsAccumulator};
    use armctl::scenario::Scenario;
    let cases = [
        "duration = 2.5\n[plant]\nq0 = [0.2, 0.2]\n[controller]\nkind = \"faftpc\"\npreset = \"repaired\"\n[sensor]\nposition_noise = 1e-5\n[sim]\nlog_every = 2\n",
        "duration = 2.0\n[plant]\nq0 = [0.2, 0.2]\n[controller]\nkind = \"faftpc\"\n",
    ];
    let settings = MetricSettings::default();
    for (k, text) in cases.iter().enumerate() {
        let s = Scenario::from_toml_str(text, "case.toml").unwrap();
        let kept = s.simulate().unwrap();
        let mut acc = MetricsAccumulator::new(2, &settings);
        let (status, solver) = s
            .assemble()
            .unwrap()
            .run_into(&mut |row| acc.push(row))
            .unwrap();
        assert_eq!(status, kept.status, "case {k}");
        assert_eq!(solver, kept.solver, "case {k}");
        let streamed = acc.finish(kept.completed());
        let of_trace = Metrics::of(&kept.trace, kept.completed(), &settings);
        assert_eq!(k == 0, kept.completed(), "case {k}: {:?}", kept.status);
        for ((name, a), (_, b)) in streamed.columns().iter().zip(of_trace.columns()) {
            assert!(
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                "case {k}, {name}: {a} vs {b}"
            );
        }
    }
}

#[test]
fn the_shared_reference_table_changes_no_row() {
    // Rows looked up in the base's reference table are the rows computed
    // without it, bit for bit; a run with another control period (which the
    // table does not cover) is computed as usual, and so is its row.
    let d = dir("table");
    let s = files(
        &d,
        "base = \"base.toml\"\nmode = \"grid\"\n\
[[axis]]\nkey = \"sim.control_period\"\nvalues = [0.001, 0.002]\n\
[[axis]]\nkey = \"friction.fs\"\nvalues = [1.2, 1.8]\n",
    );
    let table = reference_table(&s).expect("the base assembles");
    for index in 0..s.total_runs() {
        assert_eq!(
            run_row(&s, index),
            run_row_with(&s, index, Some(&table)),
            "run {index}"
        );
    }
}

#[test]
fn a_thread_count_out_of_range_is_an_input_error_and_writes_nothing() {
    let d = dir("threads");
    let s = files(&d, MC);
    for threads in [0, 3000] {
        let out = d.join(format!("out-{threads}"));
        let opts = SweepOptions {
            threads: Some(threads),
            shard: None,
            progress: &|_, _| {},
        };
        let err = run_sweep(&s, &out, &opts).unwrap_err();
        assert!(
            err.is_bad_input() && err.to_string().contains("--threads"),
            "{err}"
        );
        assert!(!out.exists(), "{threads}: {out:?} was created");
    }
}

#[test]
fn merge_does_not_trust_a_shards_total() {
    // A sweep.json edited to claim 1e18 (or 1e12) runs: an input error, not
    // an allocation of that many rows.
    let d = dir("merge-total");
    let s = files(&d, MC);
    run(&s, &d.join("a"), 1, Some((1, 2)));
    let info = std::fs::read_to_string(d.join("a/sweep.json")).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&info).unwrap();
    for total in [1_000_000_000_000_000_000u64, 1_000_000_000_000] {
        doc["total"] = serde_json::json!(total);
        std::fs::write(d.join("a/sweep.json"), doc.to_string()).unwrap();
        reseal(&d.join("a"));
        let err = merge(&[d.join("a").as_path()], &d.join("m")).unwrap_err();
        assert!(
            err.is_bad_input() && err.to_string().contains("total"),
            "{err}"
        );
    }
}

#[test]
fn merge_refuses_damaged_rows_incomplete_shards_and_an_input_as_output() {
    let d = dir("merge-damaged");
    let s = files(&d, MC);
    run(&s, &d.join("a"), 1, Some((1, 2)));
    run(&s, &d.join("b"), 1, Some((2, 2)));
    let (a, b) = (d.join("a"), d.join("b"));
    // The intact shards merge.
    merge(&[a.as_path(), b.as_path()], &d.join("ok")).unwrap();
    // --out equal to an input.
    let err = merge(&[a.as_path(), b.as_path()], &a)
        .unwrap_err()
        .to_string();
    assert!(err.contains("one of the shards"), "{err}");
    assert!(a.join("runs.csv").exists());
    let original = std::fs::read_to_string(b.join("runs.csv")).unwrap();
    let last = original.lines().last().unwrap().to_string();
    let damaged = |name: &str, row: String| {
        let copy = d.join(name);
        std::fs::create_dir_all(&copy).unwrap();
        for f in ["sweep.json", "manifest.json"] {
            std::fs::copy(b.join(f), copy.join(f)).unwrap();
        }
        let text = original.replace(&last, &row);
        std::fs::write(copy.join("runs.csv"), text).unwrap();
        reseal(&copy);
        merge(
            &[a.as_path(), copy.as_path()],
            &d.join(format!("out-{name}")),
        )
        .unwrap_err()
        .to_string()
    };
    let cut = last[..last.len() / 2].to_string();
    for (name, row, needle) in [
        // Cut mid-way: too few fields, or an unclosed quote.
        ("cut", cut, "runs.csv: "),
        (
            "extra",
            format!("{last},1.0"),
            "fields where the header has",
        ),
        (
            "banana",
            format!("{},banana", last.rsplit_once(',').unwrap().0),
            "not a number",
        ),
        (
            "maybe",
            last.replacen(",ok,", ",maybe,", 1),
            "status `maybe`",
        ),
        // Numbers armctl does not write, and an index of another spelling.
        (
            "infinity",
            format!("{},Infinity", last.rsplit_once(',').unwrap().0),
            "not a number as armctl writes it",
        ),
        (
            "1e999",
            format!("{},1e999", last.rsplit_once(',').unwrap().0),
            "not a number as armctl writes it",
        ),
        (
            "nan",
            format!("{},nan", last.rsplit_once(',').unwrap().0),
            "not a number as armctl writes it",
        ),
        (
            "plus",
            format!("{},+0.43", last.rsplit_once(',').unwrap().0),
            "not a number as armctl writes it",
        ),
        ("index01", format!("0{last}"), "is not a run number"),
        // An invalid run has no metrics.
        (
            "invalid",
            last.replacen(",ok,\"\",", ",invalid,\"bad\",", 1),
            "status `invalid` with metrics",
        ),
        // Only the reason is quoted, always (armctl's form, byte for byte).
        (
            "quoted-index",
            {
                let (i, rest) = last.split_once(',').unwrap();
                format!("\"{i}\",{rest}")
            },
            "column 1 (`index`) is quoted: armctl writes every field unquoted but the reason",
        ),
        (
            "quoted-status",
            last.replacen(",ok,", ",\"ok\",", 1),
            "column 4 (`status`) is quoted",
        ),
        (
            "unquoted-reason",
            last.replacen(",ok,\"\",", ",ok,,", 1),
            "the reason (column 5) is not quoted",
        ),
        (
            "quoted-metric",
            {
                let (a, b) = last.rsplit_once(',').unwrap();
                format!("{a},\"{b}\"")
            },
            "is quoted: armctl writes every field unquoted but the reason, which it always writes in double quotes",
        ),
        (
            "quote-inside",
            format!("{},1\"5", last.rsplit_once(',').unwrap().0),
            "holds a quote",
        ),
    ] {
        let err = damaged(name, row);
        assert!(err.contains(needle), "{name}: {err}");
    }
    // The reason quoted as armctl writes it merges: the quoted row case
    // above differs from it only in its quotes.
    assert!(last.contains(",ok,\"\","), "{last}");
    // A shard's sweep.json naming another shard than its rows are.
    for (name, shard) in [("other-k", "[1, 2]"), ("k-past-n", "[3, 2]")] {
        let copy = d.join(name);
        std::fs::create_dir_all(&copy).unwrap();
        for f in ["runs.csv", "manifest.json"] {
            std::fs::copy(b.join(f), copy.join(f)).unwrap();
        }
        let info = std::fs::read_to_string(b.join("sweep.json")).unwrap();
        let mut doc: serde_json::Value = serde_json::from_str(&info).unwrap();
        doc["shard"] = serde_json::from_str(shard).unwrap();
        std::fs::write(copy.join("sweep.json"), doc.to_string()).unwrap();
        reseal(&copy);
        let err = merge(
            &[a.as_path(), copy.as_path()],
            &d.join(format!("out-{name}")),
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("shard"), "{name}: {err}");
    }
    // A shard whose sweep.json says it is incomplete.
    let info = std::fs::read_to_string(b.join("sweep.json")).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&info).unwrap();
    doc["complete"] = serde_json::json!(false);
    std::fs::write(b.join("sweep.json"), doc.to_string()).unwrap();
    reseal(&b);
    let err = merge(&[a.as_path(), b.as_path()], &d.join("out-incomplete"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("incomplete"), "{err}");
}

#[test]
fn merge_checks_each_shards_manifest() {
    let d = dir("merge-manifest");
    let s = files(&d, MC);
    run(&s, &d.join("a"), 1, Some((1, 2)));
    run(&s, &d.join("b"), 1, Some((2, 2)));
    let (a, b) = (d.join("a"), d.join("b"));
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(b.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["complete"], true);
    assert_eq!(manifest["command"], "sweep");
    let csv = std::fs::read_to_string(b.join("runs.csv")).unwrap();
    let attempt = |what: &str| {
        merge(&[a.as_path(), b.as_path()], &d.join(format!("out-{what}")))
            .unwrap_err()
            .to_string()
    };
    // The last row cut short (a full disk, a copy interrupted): the size
    // differs from the manifest's.
    std::fs::write(b.join("runs.csv"), &csv[..csv.len() - 7]).unwrap();
    let e = attempt("cut");
    assert!(e.contains("runs.csv has") && e.contains("cut short"), "{e}");
    // Even with a manifest that agrees, a last row without its line break
    // is not taken.
    reseal(&b);
    let e = attempt("cut-sealed");
    assert!(e.contains("cut short") || e.contains("line break"), "{e}");
    // A row appended.
    let last = csv.lines().last().unwrap();
    std::fs::write(b.join("runs.csv"), format!("{csv}{last}\n")).unwrap();
    let e = attempt("grown");
    assert!(e.contains("runs.csv has"), "{e}");
    // No manifest (interrupted before it, or an older armctl).
    std::fs::write(b.join("runs.csv"), &csv).unwrap();
    std::fs::remove_file(b.join("manifest.json")).unwrap();
    let e = attempt("none");
    assert!(e.contains("no readable manifest.json"), "{e}");
    std::fs::write(b.join("manifest.json"), "{\"command\": \"sweep\", \"compl").unwrap();
    let e = attempt("garbled");
    assert!(e.contains("does not parse"), "{e}");
}

#[test]
fn a_sweep_replaces_an_earlier_output_whole() {
    let d = dir("replace");
    let s = files(&d, MC);
    // A grid with two axes writes heat maps; a later one-axis sweep into the
    // same directory must not leave them.
    std::fs::write(
        d.join("grid.toml"),
        "base = \"base.toml\"\n[[axis]]\nkey = \"controller.k1\"\nvalues = [4.0, 5.0]\n[[axis]]\nkey = \"controller.k2\"\nvalues = [20.0, 21.0]\n",
    )
    .unwrap();
    let grid = Sweep::from_path(&d.join("grid.toml")).unwrap();
    let out = d.join("out");
    run(&grid, &out, 2, None);
    assert!(out.join("heatmap-settling_time.png").exists());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    run(&s, &out, 2, None);
    assert!(!out.join("heatmap-settling_time.png").exists());
    assert!(
        out.join("notes.txt").exists(),
        "a file armctl did not write stays"
    );
    let m =
        armctl_report::output::check_whole(&out, &["sweep"], &["runs.csv", "report.md"]).unwrap();
    assert_eq!(m.files.len(), 5, "{m:?}");
    // A shard writes no report: the whole sweep's report.md goes.
    run(&s, &out, 2, Some((1, 2)));
    assert!(!out.join("report.md").exists() && !out.join("sweep.png").exists());
    // A sweep whose file is in its output directory under a name the sweep
    // writes is refused before anything is touched.
    std::fs::copy(d.join("sweep.toml"), out.join("report.md")).unwrap();
    std::fs::copy(d.join("base.toml"), out.join("base.toml")).unwrap();
    let inside = Sweep::from_path(&out.join("report.md")).unwrap();
    let opts = SweepOptions {
        threads: Some(1),
        shard: None,
        progress: &|_, _| {},
    };
    let before = std::fs::read(out.join("runs.csv")).unwrap();
    let e = run_sweep(&inside, &out, &opts).unwrap_err();
    assert!(
        e.is_bad_input() && e.to_string().contains("would overwrite"),
        "{e}"
    );
    assert_eq!(before, std::fs::read(out.join("runs.csv")).unwrap());
}

#[test]
fn two_axes_on_one_value_are_an_input_error() {
    let d = dir("axes-overlap");
    files(&d, MC);
    let axis = |key: &str| {
        format!("[[axis]]\nkey = \"{key}\"\ndistribution = {{ kind = \"uniform\", low = 0.1, high = 0.2 }}\n")
    };
    let head = "base = \"base.toml\"\nseed = 1\nmode = \"random\"\nsamples = 3\n";
    for (a, b) in [
        ("friction.mu2", "friction.mu2"),
        ("plant.q0", "plant.q0[0]"),
        ("plant.q0[1]", "plant.q0"),
    ] {
        std::fs::write(
            d.join("sweep.toml"),
            format!("{head}{}{}", axis(a), axis(b)),
        )
        .unwrap();
        let err = Sweep::from_path(&d.join("sweep.toml")).unwrap_err();
        let msg = err.to_string();
        assert!(
            err.is_bad_input() && msg.contains("axis[1].key") && msg.contains("already sets"),
            "{a} {b}: {msg}"
        );
    }
    // Different elements of one array are two values.
    std::fs::write(
        d.join("sweep.toml"),
        format!("{head}{}{}", axis("plant.q0[0]"), axis("plant.q0[1]")),
    )
    .unwrap();
    Sweep::from_path(&d.join("sweep.toml")).unwrap();
}

#[test]
fn merge_names_every_missing_or_incomplete_shard() {
    let d = dir("merge-named");
    let s = files(&d, MC);
    for k in [1, 3] {
        run(&s, &d.join(format!("s{k}")), 1, Some((k, 4)));
    }
    // Shard 4 started but did not finish (cancelled, out of time).
    run(&s, &d.join("s4"), 1, Some((4, 4)));
    let info = std::fs::read_to_string(d.join("s4/sweep.json")).unwrap();
    std::fs::write(
        d.join("s4/sweep.json"),
        info.replace("\"complete\": true", "\"complete\": false"),
    )
    .unwrap();
    // As a Slurm merge job names them: shard 2's directory was never made.
    let dirs: Vec<PathBuf> = (1..=4).map(|k| d.join(format!("s{k}"))).collect();
    let refs: Vec<&Path> = dirs.iter().map(|p| p.as_path()).collect();
    let err = merge(&refs, &d.join("m")).unwrap_err();
    let text = err.to_string();
    assert!(err.is_bad_input(), "{text}");
    for needle in [
        "shard 2/4 is missing (no directory given has its 3 runs)",
        &format!("{}: no sweep.json", d.join("s2").display()),
        &format!("{}: shard 4/4 is incomplete", d.join("s4").display()),
        "--resume DIR",
    ] {
        assert!(text.contains(needle), "{needle:?} not in {text}");
    }
    assert!(
        !text.contains("shard 1/4") && !text.contains("shard 3/4"),
        "{text}"
    );
    assert!(!d.join("m/runs.csv").exists());
    // Given only the shards there (a glob), the absent ones are still named.
    let err = merge(
        &[d.join("s1").as_path(), d.join("s3").as_path()],
        &d.join("m"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("shard 2/4 is missing") && err.contains("shard 4/4 is missing"),
        "{err}"
    );
}

#[test]
fn merge_needs_no_shard_that_holds_no_run() {
    let d = dir("merge-empty");
    let s = files(
        &d,
        "base = \"base.toml\"\n[[axis]]\nkey = \"friction.fs\"\nvalues = [1.0, 1.1, 1.2, 1.3, 1.4, 1.5]\n",
    );
    assert_eq!(s.total_runs(), 6);
    run(&s, &d.join("whole"), 1, None);
    for k in 1..=6 {
        run(&s, &d.join(format!("s{k}")), 1, Some((k, 10)));
    }
    let dirs: Vec<PathBuf> = (1..=6).map(|k| d.join(format!("s{k}"))).collect();
    let refs: Vec<&Path> = dirs.iter().map(|p| p.as_path()).collect();
    merge(&refs, &d.join("m")).unwrap();
    assert_eq!(
        std::fs::read(d.join("whole/runs.csv")).unwrap(),
        std::fs::read(d.join("m/runs.csv")).unwrap()
    );
    // A shard with runs is still needed.
    let err = merge(&refs[..5], &d.join("m5")).unwrap_err().to_string();
    assert!(err.contains("shard 6/10 is missing"), "{err}");
    assert!(!err.contains("shard 7/10"), "{err}");
}

#[test]
fn merge_checks_every_rows_axis_values_against_the_sweeps_draws() {
    use armctl_report::sweep::{merge_checked, AxisCheck};
    let d = dir("merge-draws");
    let s = files(&d, MC);
    run(&s, &d.join("a"), 1, Some((1, 2)));
    run(&s, &d.join("b"), 1, Some((2, 2)));
    let (a, b) = (d.join("a"), d.join("b"));
    let m = merge_checked(&[a.as_path(), b.as_path()], &d.join("ok")).unwrap();
    assert_eq!(
        m.axes,
        AxisCheck::Checked {
            sweep: d.join("sweep.toml").display().to_string()
        }
    );
    // A row of the same index from another sweep's shard (another seed):
    // well formed, of the right shard, but not this sweep's draws.
    let other = dir("merge-draws-other");
    let s2 = files(&other, &MC.replace("seed = 9", "seed = 10"));
    run(&s2, &other.join("b"), 1, Some((2, 2)));
    let original = std::fs::read_to_string(b.join("runs.csv")).unwrap();
    let foreign = std::fs::read_to_string(other.join("b/runs.csv")).unwrap();
    let (mine, theirs) = (
        original.lines().nth(2).unwrap(),
        foreign.lines().nth(2).unwrap(),
    );
    assert_eq!(mine.split(',').next(), theirs.split(',').next());
    let mixed = d.join("mixed");
    std::fs::create_dir_all(&mixed).unwrap();
    for f in ["sweep.json", "manifest.json"] {
        std::fs::copy(b.join(f), mixed.join(f)).unwrap();
    }
    std::fs::write(mixed.join("runs.csv"), original.replace(mine, theirs)).unwrap();
    reseal(&mixed);
    let out = d.join("out-mixed");
    let err = merge_checked(&[a.as_path(), mixed.as_path()], &out).unwrap_err();
    assert!(err.is_bad_input(), "{err}");
    let err = err.to_string();
    let index = mine.split(',').next().unwrap();
    let drawn = mine.split(',').nth(1).unwrap();
    // The row as messages echo it: its first 80 characters.
    let theirs_value = theirs.split(',').nth(1).unwrap();
    for needle in [
        format!("{}: runs.csv: row `{}", mixed.display(), &theirs[..60]),
        format!("(run {index}): column 2 (`friction.mu2`) is {theirs_value}, "),
        format!("gives run {index} {drawn}"),
    ] {
        assert!(err.contains(&needle), "{needle:?} not in {err}");
    }
    assert!(!out.exists());
    // One value edited, in the second axis's column.
    let fields: Vec<&str> = mine.split(',').collect();
    let edited = mine.replacen(
        &format!(",{},", fields[2]),
        &format!(",{},", fields[2].parse::<f64>().unwrap() + 0.5),
        1,
    );
    std::fs::write(mixed.join("runs.csv"), original.replace(mine, &edited)).unwrap();
    reseal(&mixed);
    let err = merge_checked(&[a.as_path(), mixed.as_path()], &out)
        .unwrap_err()
        .to_string();
    assert!(err.contains("column 3 (`plant.q0`)"), "{err}");
    // The sweep file changed or gone: nothing to check against, said so;
    // the shards merge as before.
    std::fs::write(d.join("sweep.toml"), MC.replace("seed = 9", "seed = 11")).unwrap();
    let m = merge_checked(&[a.as_path(), b.as_path()], &d.join("changed")).unwrap();
    assert!(
        matches!(&m.axes, AxisCheck::NotChecked { why } if why.contains("has changed since the shards ran")),
        "{:?}",
        m.axes
    );
    std::fs::remove_file(d.join("sweep.toml")).unwrap();
    let m = merge_checked(&[a.as_path(), mixed.as_path()], &d.join("gone")).unwrap();
    assert!(
        matches!(&m.axes, AxisCheck::NotChecked { why } if why.contains("cannot be read here")),
        "{:?}",
        m.axes
    );
}

#[test]
fn an_integer_axis_is_written_as_the_whole_number_the_run_takes() {
    use armctl_report::sweep::merge_checked;
    let d = dir("integer-axis");
    // A value axis on the seed (an integer key): 2.6 runs as seed 3, the
    // largest exact integer as itself, -4 is refused (the seed is unsigned)
    // and written as given; a factor on an integer key is a factor and is
    // written as drawn.
    std::fs::write(
        d.join("base.toml"),
        "duration = 0.05\n[plant]\nq0 = [0.2, 0.2]\n[sensor]\ncounts_per_rev = 4096\n",
    )
    .unwrap();
    std::fs::write(
        d.join("sweep.toml"),
        "base = \"base.toml\"\n[[axis]]\nkey = \"seed\"\nvalues = [2.6, 9007199254740991, -4]\n\
         [[axis]]\nkey = \"sensor.counts_per_rev\"\nrelative = true\nvalues = [1.5]\n",
    )
    .unwrap();
    let s = Sweep::from_path(&d.join("sweep.toml")).unwrap();
    assert_eq!(s.integer_axes(), &[true, false]);
    assert_eq!(s.values(0), vec![2.6, 1.5]);
    assert_eq!(s.run_values(0), vec![3.0, 1.5]);
    // The run takes the rounded value, which its row says.
    let first = s.scenario(0).unwrap();
    assert_eq!(
        (first.spec.seed, first.spec.sensor.counts_per_rev),
        (3, 6144)
    );
    assert_eq!(s.scenario(1).unwrap().spec.seed, 9007199254740991);
    assert!(s.scenario(2).is_err());
    run(&s, &d.join("whole"), 1, None);
    let csv = std::fs::read_to_string(d.join("whole/runs.csv")).unwrap();
    let axes: Vec<String> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').take(4).collect::<Vec<_>>().join(","))
        .collect();
    assert_eq!(
        axes,
        [
            "0,3,1.5,ok",
            "1,9007199254740991,1.5,ok",
            "2,-4,1.5,invalid"
        ],
        "{csv}"
    );
    // Shards merge, their axis values checked against the sweep's.
    run(&s, &d.join("a"), 2, Some((1, 2)));
    run(&s, &d.join("b"), 1, Some((2, 2)));
    merge_checked(
        &[d.join("a").as_path(), d.join("b").as_path()],
        &d.join("m"),
    )
    .unwrap();
    assert_eq!(std::fs::read_to_string(d.join("m/runs.csv")).unwrap(), csv);
}

/// Copies shard `from` to `to` with `edit` applied to its runs.csv (and to
/// the header in its sweep.json), its manifest resealed.
fn edited_shard(from: &Path, to: &Path, edit: &dyn Fn(&str) -> String) {
    std::fs::create_dir_all(to).unwrap();
    std::fs::copy(from.join("manifest.json"), to.join("manifest.json")).unwrap();
    let csv = std::fs::read_to_string(from.join("runs.csv")).unwrap();
    std::fs::write(to.join("runs.csv"), edit(&csv)).unwrap();
    let info = std::fs::read_to_string(from.join("sweep.json")).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&info).unwrap();
    let header = doc["header"].as_str().unwrap().to_string();
    doc["header"] = serde_json::json!(edit(&header));
    std::fs::write(to.join("sweep.json"), doc.to_string()).unwrap();
    reseal(to);
}

#[test]
fn merge_checks_the_metric_columns_and_a_seed_axis_without_the_sweep_file() {
    use armctl_report::sweep::{merge_checked, AxisCheck};
    let d = dir("merge-columns");
    std::fs::write(
        d.join("base.toml"),
        "duration = 0.05\n[plant]\nq0 = [0.2, 0.2]\n[sensor]\ncounts_per_rev = 4096\n",
    )
    .unwrap();
    // A seed past 2^53 - 1 is an invalid run written as given (1e+16).
    std::fs::write(
        d.join("sweep.toml"),
        "base = \"base.toml\"\n[[axis]]\nkey = \"seed\"\nvalues = [2.6, 1e16, 5]\n\
         [[axis]]\nkey = \"sensor.counts_per_rev\"\nrelative = true\nvalues = [1.5, 1.0]\n",
    )
    .unwrap();
    let s = Sweep::from_path(&d.join("sweep.toml")).unwrap();
    let (a, b) = (d.join("a"), d.join("b"));
    run(&s, &a, 1, Some((1, 2)));
    run(&s, &b, 1, Some((2, 2)));
    run(&s, &d.join("whole"), 1, None);
    let whole = std::fs::read_to_string(d.join("whole/runs.csv")).unwrap();
    assert!(whole.contains("\n2,1e+16,1.5,invalid,"), "{whole}");
    // Without the sweep file: nothing to check the axis values against.
    std::fs::remove_file(d.join("sweep.toml")).unwrap();
    let m = merge_checked(&[a.as_path(), b.as_path()], &d.join("m")).unwrap();
    assert!(
        matches!(m.axes, AxisCheck::NotChecked { .. }),
        "{:?}",
        m.axes
    );
    assert_eq!(
        std::fs::read_to_string(d.join("m/runs.csv")).unwrap(),
        whole
    );
    let merge_edited = |name: &str, edit: &dyn Fn(&str) -> String| {
        let (ea, eb) = (d.join(format!("{name}-a")), d.join(format!("{name}-b")));
        edited_shard(&a, &ea, edit);
        edited_shard(&b, &eb, edit);
        merge_checked(&[ea.as_path(), eb.as_path()], &d.join(format!("{name}-m")))
            .map(|_| ())
            .map_err(|e| e.to_string())
    };
    // Metric columns renamed in both shards alike, or one left out.
    let e = merge_edited("banana", &|t| t.replace(",rms1,", ",banana,")).unwrap_err();
    assert!(
        e.contains("has `banana` in column 6 where armctl writes the metric `rms1`")
            && e.contains("of 2 joints are `rms1,rms2,"),
        "{e}"
    );
    let e = merge_edited("short", &|t| {
        t.lines()
            .map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n")
            .collect()
    })
    .unwrap_err();
    assert!(
        e.contains("metric columns after `reason`, where armctl writes"),
        "{e}"
    );
    let e = merge_edited("noreason", &|t| t.replace(",reason,", ",why,")).unwrap_err();
    assert!(e.contains("has `why` after `status`"), "{e}");
    // A seed axis is whole: the seed takes no factor.
    let e = merge_edited("seed", &|t| t.replace("\n0,3,", "\n0,3.5,")).unwrap_err();
    assert!(
        e.contains("`3.5` in column 2 (`seed`) is not a seed"),
        "{e}"
    );
    // Past 2^53 - 1 only in an invalid run (the run refuses it).
    let e = merge_edited("seed-big", &|t| {
        t.replace("\n2,1e+16,1.5,invalid,", "\n2,1e+16,1.5,diverged,")
    })
    .unwrap_err();
    assert!(
        e.contains("`1e+16` in column 2 (`seed`) is not a seed"),
        "{e}"
    );
    // Another integer key may be a factor's column (1.5 above), written as
    // drawn: without the sweep file its form cannot be told.
    merge_edited("cpr", &|t| t.replace("\n0,3,1.5,", "\n0,3,2.5,")).unwrap();
}
