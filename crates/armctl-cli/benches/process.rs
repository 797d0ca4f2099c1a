//! The whole `armctl run` process against its simulation (issue 15): on
//! the 5 s open loop of `scenarios/basic/open-loop.toml` (the paper's arm,
//! LuGre, zero torque, rtol 1e-10, 5001 rows of 29 columns),
//!
//! - `process/run_open_loop_5s`: the binary started as a process, `armctl
//!   run FILE --out DIR --no-plots` into the same directory each time (as a
//!   user re-running a scenario does), up to its exit;
//! - `process/simulate_open_loop_5s`: the simulation alone in this process,
//!   as `armctl run` does it (assembled from the scenario, the trace kept);
//! - `process/simulate_recorded_open_loop_5s`: the simulation as `armctl
//!   run` does it since the CSV and the metrics are made on a second thread
//!   as the rows come (`armctl_report::record`), up to the recording's end;
//! - `process/write_open_loop_5s`: writing that run's files alone
//!   (`trajectory.csv`, `scenario.toml`, `summary.json`, `manifest.json`)
//!   from its trace, as `armctl_report::write_run` does.
//!
//! The same three for `process/*_open_loop_5s_rtol1e-8`, the tolerances of
//! the SciPy peer (`bench/open_loop_vs_peer.sh`). The `[output]` options
//! (`docs/SCENARIOS.md`) on the same 5 s open loop, `run_` and `write_`
//! only (their simulation is `simulate_open_loop_5s`):
//! `process/*_open_loop_5s_npy` (`trajectory = "npy"`, every column,
//! 1.16 MB), `process/*_open_loop_5s_columns_tqv` (the CSV of `t`, `q`
//! and `v` only, 0.43 MB) and `process/*_open_loop_5s_npy_tqv` (both: the
//! `.npy` of `t`, `q` and `v`, 0.20 MB); `process/start_version`, the
//! binary started with `--version` (the cost of any process of it); and `process/run_open_loop_5s_log_every_10000`,
//! the same loop logging 2 rows, the process's floor without a
//! trajectory. `ARMCTL_BIN=path` times another build's binary in the
//! `run_` benchmarks (an older commit's, for a before-and-after in the same
//! phase of a shared machine); one without `[output]` fails the `[output]`
//! benchmarks: filter them out (`-- "run_open_loop_5s$"`).

use armctl::scenario::Scenario;
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// The benchmarks' scenarios: name, file, and whether the simulation is
/// timed too (not for the `[output]` variants of the default's loop).
fn scenarios(dir: &Path) -> Vec<(&'static str, PathBuf, bool)> {
    let top = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let default = top.join("scenarios/basic/open-loop.toml");
    let text = std::fs::read_to_string(&default).unwrap();
    let peer: Vec<&str> = text
        .lines()
        .map(|l| {
            if l.starts_with("rtol =") {
                "rtol = 1e-8"
            } else if l.starts_with("atol =") {
                "atol = 1e-10"
            } else {
                l
            }
        })
        .collect();
    let peer_path = dir.join("open-loop-rtol1e-8.toml");
    std::fs::write(&peer_path, peer.join("\n") + "\n").unwrap();
    let with_output = |name: &str, table: &str| {
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, format!("{text}\n[output]\n{table}\n")).unwrap();
        path
    };
    vec![
        (
            "open_loop_5s_npy",
            with_output("npy", "trajectory = \"npy\""),
            false,
        ),
        (
            "open_loop_5s_columns_tqv",
            with_output(
                "columns",
                "columns = [\"t\", \"q1\", \"q2\", \"v1\", \"v2\"]",
            ),
            false,
        ),
        (
            "open_loop_5s_npy_tqv",
            with_output(
                "npy-tqv",
                "trajectory = \"npy\"\ncolumns = [\"t\", \"q1\", \"q2\", \"v1\", \"v2\"]",
            ),
            false,
        ),
        (
            "open_loop_5s_log_every_10000",
            {
                let path = dir.join("log-every-10000.toml");
                let thin = text.replace("[sim]\n", "[sim]\nlog_every = 10000\n");
                assert_ne!(thin, text, "the open loop has a [sim] table");
                std::fs::write(&path, thin).unwrap();
                path
            },
            false,
        ),
        ("open_loop_5s", default, true),
        ("open_loop_5s_rtol1e-8", peer_path, true),
    ]
}

fn process(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("armctl-bench-process-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut group = c.benchmark_group("process");
    group.sample_size(30);
    group.measurement_time(Duration::from_secs(5));
    let bin = std::env::var_os("ARMCTL_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_armctl")));
    // The binary started and ended with nothing to do: what every process
    // of it costs on this machine (exec, the loader, clap), the part of the
    // `run_` figures no scenario changes.
    group.bench_function("start_version", |b| {
        b.iter(|| {
            let status = Command::new(&bin)
                .arg("--version")
                .stdout(Stdio::null())
                .status()
                .unwrap();
            assert!(status.success());
        })
    });
    for (name, file, simulate) in scenarios(&dir) {
        let out = dir.join(name);
        group.bench_function(format!("run_{name}"), |b| {
            b.iter(|| {
                let status = Command::new(&bin)
                    .arg("run")
                    .arg(&file)
                    .arg("--out")
                    .arg(&out)
                    .arg("--no-plots")
                    .stdout(Stdio::null())
                    .status()
                    .unwrap();
                assert!(status.success());
            })
        });
        let scenario = Scenario::from_path(&file).unwrap();
        if simulate {
            group.bench_function(format!("simulate_{name}"), |b| {
                b.iter(|| {
                    let mut sim = scenario.assemble().unwrap();
                    black_box(sim.run_with_progress(&mut |_| {}).unwrap())
                })
            });
            // What `armctl run` does between reading the scenario and writing
            // the files: the loop with its rows formatted and measured on a
            // second thread as they come (armctl_report::record).
            group.bench_function(format!("simulate_recorded_{name}"), |b| {
                b.iter(|| {
                    let mut sim = scenario.assemble().unwrap();
                    let csv = armctl_report::record::CsvTarget::Memory;
                    black_box(armctl_report::record::record(2, false, 5002, csv, |sink| {
                        sim.run_into(sink).unwrap()
                    }))
                })
            });
        }
        let result = scenario.assemble().unwrap().run().unwrap();
        let written = dir.join(format!("{name}-written"));
        group.bench_function(format!("write_{name}"), |b| {
            b.iter(|| {
                black_box(
                    armctl_report::write_run(&written, &scenario, &result, false, &[]).unwrap(),
                )
            })
        });
    }
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, process);
criterion_main!(benches);
