//! One closed-loop run without files, for instruction counting:
//! `valgrind --tool=callgrind target/release/examples/profile_sim [printed|repaired]`.

use armctl_paper::{Design, PaperScenario, RunSpec};

fn main() {
    let design = match std::env::args().nth(1).as_deref() {
        Some("printed") => Design::Printed,
        _ => Design::Repaired,
    };
    let s = RunSpec {
        scenario: PaperScenario::Exp1Q0_2,
        design,
        period: 1e-3,
        true_velocity: false,
        ablation: None,
    }
    .scenario()
    .expect("scenario");
    let r = s.simulate().expect("simulate");
    println!("{} rows, {:?}, {:?}", r.trace.len(), r.status, r.solver);
}
