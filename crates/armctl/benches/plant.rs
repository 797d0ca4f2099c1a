//! Benchmarks of the plant: `plant/rhs` and `simulate/open_loop_5s`.

use armctl::friction::{FrictionModel, LuGreParameters};
use armctl::integrate::OdeSystem;
use armctl::plant::TwoLinkArm;
use armctl::scenario::Scenario;
use armctl::sim::ArmWithFriction;
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn plant(c: &mut Criterion) {
    let mut system = ArmWithFriction::new(
        TwoLinkArm::paper(),
        &[FrictionModel::LuGre(LuGreParameters::default()); 2],
    )
    .unwrap();
    system.tau = nalgebra::Vector2::new(1.0, -0.5);
    let mut y = system.initial_state(&[0.5, 0.4], &[0.3, -0.2]).unwrap();
    y[4] = 1e-4;
    c.bench_function("plant/rhs", |b| {
        b.iter(|| system.rhs(black_box(0.0), black_box(&y)))
    });

    let scenario = Scenario::from_toml_str(
        "duration = 5.0\n[plant]\nq0 = [0.5, 0.5]\n[controller]\nkind = \"none\"\n",
        "open-loop",
    )
    .unwrap();
    c.bench_function("simulate/open_loop_5s", |b| {
        b.iter(|| scenario.simulate().unwrap())
    });
}

criterion_group!(benches, plant);
criterion_main!(benches);
