//! Benchmarks of serial chains from URDF: `plant/panda_mass_matrix`,
//! `plant/panda_inverse_dynamics`, `plant/panda_forward_dynamics` (the
//! Panda to its hand, at a fixed state); `bench/pinocchio/timing.py` times
//! Pinocchio's `crba`, `rnea` and `aba` on the same state.
//! `simulate/panda_open_loop`: the 1 s open loop of
//! `bench/pinocchio/panda_open_loop.toml` (LuGre on every joint, zero
//! torque, rtol 1e-8, `method = "auto"`, i.e. Rosenbrock), no files;
//! `bench/pinocchio/panda_open_loop.py` is its SciPy peer.

use armctl::plant::{Plant, SerialChain};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::DVector;
use std::hint::black_box;

fn chain(c: &mut Criterion) {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/panda/panda.urdf");
    let panda = SerialChain::from_urdf_file(&path, Some("panda_hand")).unwrap();
    let q = DVector::from_vec(vec![0.1, -0.5, 0.2, -2.0, 0.3, 1.5, 0.7]);
    let v = DVector::from_vec(vec![0.5, -0.4, 0.3, 0.2, -0.1, 0.6, -0.7]);
    let tau = DVector::from_vec(vec![1.0, -2.0, 0.5, 3.0, -0.2, 0.1, 0.05]);
    c.bench_function("plant/panda_mass_matrix", |b| {
        b.iter(|| panda.mass_matrix(black_box(&q)))
    });
    c.bench_function("plant/panda_inverse_dynamics", |b| {
        b.iter(|| panda.inverse_dynamics(black_box(&q), black_box(&v), black_box(&tau)))
    });
    c.bench_function("plant/panda_forward_dynamics", |b| {
        b.iter(|| panda.forward_dynamics(black_box(&q), black_box(&v), black_box(&tau)))
    });
}

fn open_loop(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../bench/pinocchio/panda_open_loop.toml");
    let scenario = armctl::scenario::Scenario::from_path(&path).unwrap();
    let mut group = c.benchmark_group("simulate");
    group.sample_size(10);
    group.bench_function("panda_open_loop", |b| {
        b.iter(|| {
            let mut sim = scenario.assemble().unwrap();
            let run = sim.run_into(&mut |row| {
                black_box(row);
            });
            black_box(run.unwrap())
        })
    });
    // The 20 s closed loop: scenarios/panda/repaired.toml held for 20 s.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/panda/repaired.toml");
    let mut repaired = armctl::scenario::Scenario::from_path(&path).unwrap();
    repaired.spec.duration = 20.0;
    let repaired =
        armctl::scenario::Scenario::from_spec(repaired.spec, &path.display().to_string()).unwrap();
    group.bench_function("panda_20s_repaired", |b| {
        b.iter(|| {
            let mut sim = repaired.assemble().unwrap();
            let run = sim.run_into(&mut |row| {
                black_box(row);
            });
            black_box(run.unwrap())
        })
    });
    group.finish();
}

criterion_group!(benches, chain, open_loop);
criterion_main!(benches);
