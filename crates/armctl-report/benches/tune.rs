//! A timed benchmark binary (not criterion: one sample is 600 closed-loop
//! runs of 20 s): `armctl tune` on scenarios/tune/exp1.toml, ctc, smc and
//! faftpc-repaired x 200 evaluations each, the issue-17 workload. Prints
//! the wall time and evaluations per second for each thread count given
//! (`cargo bench -p armctl-report --bench tune -- 1 2`; default: all cores),
//! best of `ARMCTL_BENCH_REPEATS` (default 1) runs. It asserts nothing about
//! time; it checks that every thread count wrote the same tuning.csv.

use armctl::scenario::tuning::Tuning;
use armctl_report::tune::{tune, TuneOptions};
use std::path::Path;
use std::time::Instant;

fn main() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/tune/exp1.toml");
    let tuning = Tuning::from_path(&file).expect("scenarios/tune/exp1.toml loads");
    let threads: Vec<Option<usize>> = {
        let t: Vec<Option<usize>> = std::env::args()
            .skip(1)
            .filter_map(|a| a.parse().ok())
            .map(Some)
            .collect();
        if t.is_empty() {
            vec![None]
        } else {
            t
        }
    };
    let repeats: usize = std::env::var("ARMCTL_BENCH_REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1)
        .max(1);
    let controllers = ["ctc", "smc", "faftpc-repaired"];
    let budget = 200;
    let mut first_csv: Option<Vec<u8>> = None;
    println!(
        "tune: {} x {budget} evaluations of {} (20 s each), {} core(s) available",
        controllers.join(", "),
        tuning.train[0].file,
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    for t in threads {
        let mut best = f64::INFINITY;
        for k in 0..repeats {
            let out = std::env::temp_dir().join(format!(
                "armctl-bench-tune-{}-{}-{k}",
                std::process::id(),
                t.unwrap_or(0)
            ));
            let opts = TuneOptions {
                controllers: controllers.iter().map(|s| s.to_string()).collect(),
                budget,
                threads: t,
                progress: &|_, _| {},
            };
            let start = Instant::now();
            tune(&tuning, &out, &opts, &[]).expect("the tuning runs");
            best = best.min(start.elapsed().as_secs_f64());
            let csv = std::fs::read(out.join("tuning.csv")).expect("tuning.csv");
            match &first_csv {
                None => first_csv = Some(csv),
                Some(c) => assert_eq!(c, &csv, "tuning.csv differs between thread counts"),
            }
            let _ = std::fs::remove_dir_all(&out);
        }
        let n = (budget * controllers.len()) as f64;
        println!(
            "threads {:>4}: {best:.1} s for {n} evaluations (best of {repeats}), {:.1} evaluations/s",
            t.map_or("all".to_string(), |t| t.to_string()),
            n / best
        );
    }
}
