//! `sweep/throughput`: runs of the friction Monte Carlo sweep (20 s paper
//! scenario, repaired design) per second, in parallel on all cores.

use armctl::scenario::sweep::Sweep;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rayon::prelude::*;
use std::hint::black_box;
use std::path::Path;

fn sweep(c: &mut Criterion) {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/sweeps/friction-mc.toml");
    let s = Sweep::from_path(&path).expect("example sweep");
    let batch = 32usize;
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10);
    g.throughput(Throughput::Elements(batch as u64));
    g.bench_function("throughput", |b| {
        b.iter(|| {
            (0..batch)
                .into_par_iter()
                .map(|i| black_box(armctl::report::sweep::run_row(&s, i)).len())
                .sum::<usize>()
        })
    });
    g.finish();
}

criterion_group!(benches, sweep);
criterion_main!(benches);
