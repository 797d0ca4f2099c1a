//! Runs many controller updates on the reference, for instruction counting:
//! `valgrind --tool=callgrind target/release/examples/profile_update [kind] [n]`.

use armctl::control::{Controller, Faftpc, FaftpcParameters, Measurement};
use armctl::plant::TwoLinkArm;
use armctl::sim::Reference;
use nalgebra::Vector2;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let kind = args.get(1).map(String::as_str).unwrap_or("faftpc");
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let params = if kind == "repaired" {
        FaftpcParameters::repaired()
    } else {
        FaftpcParameters::paper()
    };
    let mut c = Faftpc::new(params, TwoLinkArm::paper(), 1e-3).expect("valid");
    // References precomputed so that only the update is counted.
    let refs: Vec<_> = (0..1000)
        .map(|k| Reference::Paper.sample(k as f64 * 1e-3))
        .collect();
    let mut acc = 0.0;
    for k in 0..n {
        let r = &refs[k % 1000];
        let m = Measurement {
            q: r.q + Vector2::new(1e-3, -1e-3),
            v: None,
        };
        acc += c.update((k % 1000) as f64 * 1e-3, &m, r).tau[0];
    }
    println!("{kind}: {n} updates, checksum {acc:e}");
}
