//! `sweep/throughput`: runs of the friction Monte Carlo sweep (20 s paper
//! scenario, repaired design) per second, through `run_sweep` itself (the
//! work queue, the in-order writer, `runs.csv`) on all cores. Each
//! iteration runs shard 1/3 of the 200-run sweep (67 runs); shards write no
//! report, which a whole sweep writes once at its end.

use armctl::scenario::sweep::Sweep;
use armctl_report::sweep::{run_sweep, SweepOptions};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::hint::black_box;
use std::path::Path;

fn sweep(c: &mut Criterion) {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/sweeps/friction-mc.toml");
    let s = Sweep::from_path(&path).expect("example sweep");
    let shard = (1, 3);
    let runs = (0..s.total_runs())
        .filter(|i| i % shard.1 == shard.0 - 1)
        .count();
    let out = std::env::temp_dir().join(format!("armctl-bench-sweep-{}", std::process::id()));
    let progress = |_: usize, _: usize| {};
    let opts = SweepOptions {
        threads: None,
        shard: Some(shard),
        progress: &progress,
    };
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10);
    g.throughput(Throughput::Elements(runs as u64));
    g.bench_function("throughput", |b| {
        b.iter(|| black_box(run_sweep(&s, &out, &opts).expect("sweep")))
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&out);
}

criterion_group!(benches, sweep);
criterion_main!(benches);
