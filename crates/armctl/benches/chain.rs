//! Benchmarks of serial chains from URDF: `plant/panda_mass_matrix`,
//! `plant/panda_inverse_dynamics`, `plant/panda_forward_dynamics` (the
//! Panda to its hand, at a fixed state); `bench/pinocchio/timing.py` times
//! Pinocchio's `crba`, `rnea` and `aba` on the same state.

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

criterion_group!(benches, chain);
criterion_main!(benches);
