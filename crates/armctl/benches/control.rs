//! Benchmarks of the controllers and the closed loop:
//! `controller_update/faftpc`, `controller_update/faftpc-repaired`,
//! `controller_update/pd`, `simulate/exp1_20s`, `simulate/exp1_20s_repaired`.

use armctl::control::{Controller, Faftpc, FaftpcParameters, Measurement, PdController, PdGains};
use armctl::plant::TwoLinkArm;
use armctl::report::reproduce::{Design, RunSpec};
use armctl::sim::Reference;
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector2;
use std::hint::black_box;

fn bench_update(c: &mut Criterion, name: &str, mut ctrl: Box<dyn Controller>) {
    let mut k = 0u64;
    c.bench_function(&format!("controller_update/{name}"), |b| {
        b.iter(|| {
            k += 1;
            let t = (k % 20_000) as f64 * 1e-3;
            let r = Reference::Paper.sample(t);
            let m = Measurement {
                q: r.q + Vector2::new(1e-3, -1e-3),
                v: None,
            };
            black_box(ctrl.update(t, black_box(&m), &r))
        })
    });
}

fn control(c: &mut Criterion) {
    let arm = TwoLinkArm::paper();
    bench_update(
        c,
        "faftpc",
        Box::new(Faftpc::new(FaftpcParameters::paper(), arm, 1e-3).unwrap()),
    );
    bench_update(
        c,
        "faftpc-repaired",
        Box::new(Faftpc::new(FaftpcParameters::repaired(), arm, 1e-3).unwrap()),
    );
    bench_update(
        c,
        "pd",
        Box::new(PdController::new(PdGains::default(), arm, 1e-3).unwrap()),
    );

    for (name, design) in [
        ("exp1_20s", Design::Printed),
        ("exp1_20s_repaired", Design::Repaired),
    ] {
        // The printed design diverges at 1 ms (about 0.5 s simulated); the
        // repaired one runs the full 20 s.
        let s = RunSpec {
            scenario: "exp1-q0.2",
            design,
            period: 1e-3,
            true_velocity: false,
            ablation: None,
        }
        .scenario()
        .unwrap();
        c.bench_function(&format!("simulate/{name}"), |b| {
            b.iter(|| s.simulate().unwrap())
        });
    }
}

criterion_group!(benches, control);
criterion_main!(benches);
