//! Benchmarks of the controllers and the closed loop:
//! `controller_update/<kind>` for every controller kind, `simulate/exp1_20s`,
//! `simulate/exp1_20s_repaired`.

use armctl::control::{
    Afsmc, AfsmcGains, ComputedTorque, Controller, CtcGains, Faftpc, FaftpcParameters, Measurement,
    PdController, PdGains, PidController, PidGains, SlidingMode, SmcGains, ZeroTorque,
};
use armctl::plant::TwoLinkArm;
use armctl::scenario::Scenario;
use armctl::sim::Reference;
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector2;
use std::hint::black_box;

fn bench_update(c: &mut Criterion, name: &str, mut ctrl: Box<dyn Controller>) {
    // The reference is precomputed: only the update is timed.
    let refs: Vec<_> = (0..1000)
        .map(|k| Reference::Paper.sample(k as f64 * 1e-3))
        .collect();
    let mut k = 0usize;
    c.bench_function(&format!("controller_update/{name}"), |b| {
        b.iter(|| {
            k += 1;
            let r = &refs[k % 1000];
            let m = Measurement {
                q: r.q + Vector2::new(1e-3, -1e-3),
                v: None,
            };
            black_box(ctrl.update((k % 1000) as f64 * 1e-3, black_box(&m), r))
        })
    });
}

fn control(c: &mut Criterion) {
    let arm = TwoLinkArm::paper();
    let ts = 1e-3;
    bench_update(
        c,
        "faftpc",
        Box::new(Faftpc::new(FaftpcParameters::paper(), arm, ts).unwrap()),
    );
    bench_update(
        c,
        "faftpc-repaired",
        Box::new(Faftpc::new(FaftpcParameters::repaired(), arm, ts).unwrap()),
    );
    bench_update(
        c,
        "pd",
        Box::new(PdController::new(PdGains::default(), arm, ts).unwrap()),
    );
    bench_update(
        c,
        "pid",
        Box::new(PidController::new(PidGains::default(), arm, ts).unwrap()),
    );
    bench_update(
        c,
        "ctc",
        Box::new(ComputedTorque::new(CtcGains::default(), arm, ts).unwrap()),
    );
    bench_update(
        c,
        "smc",
        Box::new(SlidingMode::new(SmcGains::default(), arm, ts).unwrap()),
    );
    bench_update(
        c,
        "afsmc",
        Box::new(Afsmc::new(AfsmcGains::default(), arm, ts).unwrap()),
    );
    bench_update(c, "none", Box::new(ZeroTorque::new(ts).unwrap()));

    for (name, design) in [("exp1_20s", "paper"), ("exp1_20s_repaired", "repaired")] {
        // The printed design diverges at 1 ms (about 0.5 s simulated); the
        // repaired one runs the full 20 s. No plots, no files.
        // The scenario files the reproduction runs (a test of the paper
        // crate checks that they are the same).
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("../../scenarios/{design}/exp1-q0.2.toml"));
        let s = Scenario::from_path(&path).unwrap();
        c.bench_function(&format!("simulate/{name}"), |b| {
            b.iter(|| s.simulate().unwrap())
        });
    }
}

criterion_group!(benches, control);
criterion_main!(benches);
