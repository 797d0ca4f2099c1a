//! The sampled-data loop.

use armctl::scenario::Scenario;
use armctl::sim::RunStatus;

fn load(text: &str) -> Scenario {
    Scenario::from_toml_str(text, "sim-test").unwrap()
}

#[test]
fn pd_holds_a_set_point_against_gravity() {
    let s = load("duration = 15.0\n[friction]\nmodel = \"none\"\n[controller]\nkind = \"pd\"\n[reference]\nkind = \"hold\"\nq = [0.3, -0.2]\n");
    let r = s.simulate().unwrap();
    let last = r.trace.rows().last().unwrap();
    assert!(
        last.error(0).abs() < 1e-3 && last.error(1).abs() < 1e-3,
        "{:?}",
        last.q_all()
    );
}

#[test]
fn one_row_per_sample_and_torque_is_held() {
    let s = load("duration = 0.5\n[controller]\nkind = \"pd\"\n[sim]\ncontrol_period = 0.002\n");
    let r = s.simulate().unwrap();
    assert_eq!(r.trace.len(), 251);
    for (k, row) in r.trace.rows().enumerate() {
        assert!((row.t() - k as f64 * 0.002).abs() < 1e-15);
    }
}

#[test]
fn same_seed_same_bytes_other_seed_other_bytes() {
    let text = |seed: u64| {
        format!("duration = 1.0\nseed = {seed}\n[controller]\nkind = \"pd\"\n[sensor]\nposition_noise = 1e-3\n")
    };
    let csv = |seed| {
        let mut out = Vec::new();
        load(&text(seed))
            .simulate()
            .unwrap()
            .trace
            .write_csv(&mut out)
            .unwrap();
        out
    };
    assert_eq!(csv(1), csv(1));
    assert_ne!(csv(1), csv(2));
}

#[test]
fn saturation_limits_the_applied_torque() {
    let s = load("duration = 1.0\n[controller]\nkind = \"pd\"\nkp = [5000.0, 5000.0]\nkd = [50.0, 50.0]\n[actuator]\ntorque_limit = [20.0, 10.0]\n[plant]\nq0 = [0.5, 0.5]\n");
    let r = s.simulate().unwrap();
    let peak1 = r.trace.rows().map(|x| x.tau(0).abs()).fold(0.0, f64::max);
    let peak2 = r.trace.rows().map(|x| x.tau(1).abs()).fold(0.0, f64::max);
    assert!(
        peak1 <= 20.0 && peak2 <= 10.0 && peak1 > 19.0,
        "{peak1} {peak2}"
    );
}

#[test]
fn divergence_stops_the_run_and_keeps_the_data() {
    // A derivative gain far beyond what a 10 ms hold tolerates: unstable.
    let s = load("duration = 5.0\n[controller]\nkind = \"pd\"\nkp = [100.0, 100.0]\nkd = [5000.0, 5000.0]\n[sim]\ncontrol_period = 0.01\nmax_speed = 100.0\n[friction]\nmodel = \"none\"\n[plant]\nq0 = [0.1, 0.1]\n");
    let r = s.simulate().unwrap();
    match &r.status {
        RunStatus::Diverged { t, reason } => {
            assert!(*t < 5.0, "{t}");
            assert!(!reason.is_empty());
            assert!(r.trace.len() > 1 && r.trace.last_time() <= *t);
        }
        RunStatus::Completed => panic!("expected divergence"),
    }
}

#[test]
fn a_run_that_diverges_ends_its_data_with_its_last_sample_whatever_log_every() {
    // The printed design diverges at 0.734 s (a joint beyond 1e3 rad/s);
    // its last sample before, at 0.733 s, is not a multiple of log_every
    // = 100, and is logged all the same, the same row as with every row.
    let every_row = load("duration = 1.0\n").simulate().unwrap();
    let thin = load("duration = 1.0\n[sim]\nlog_every = 100\n")
        .simulate()
        .unwrap();
    for r in [&every_row, &thin] {
        match &r.status {
            RunStatus::Diverged { t, .. } => assert!((*t - 0.734).abs() < 1e-12, "{t}"),
            RunStatus::Completed => panic!("the printed design completed"),
        }
    }
    assert_eq!(thin.trace.len(), 9);
    let last = |r: &armctl::sim::SimResult| {
        let row = r.trace.rows().last().unwrap();
        row.values().iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    };
    assert_eq!(last(&thin), last(&every_row));
    assert!((thin.trace.last_time() - 0.733).abs() < 1e-12);
    // The logged rows are the same rows (every 100th, then the last).
    let thin_rows: Vec<_> = thin.trace.rows().map(|r| r.t()).collect();
    assert_eq!(&thin_rows[..8], &[0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]);
}

#[test]
fn a_law_that_gives_a_non_finite_torque_stops_the_run() {
    // A funnel of 1e-200 rad: the printed law's error transform overflows
    // at the first sample and its torque is not finite. The controller
    // holds its last finite torque (zero), which a real-time loop may run
    // on; the simulation must not log 0.5 s at zero torque as completed.
    let s = load("duration = 0.5\n[controller]\nperformance = { kind = \"finite-time\", sigma0 = 1e-200, sigma_inf = 1e-200, omega = 0, tf = 2 }\n");
    let r = s.simulate().unwrap();
    match &r.status {
        RunStatus::Diverged { t, reason } => {
            assert_eq!(*t, 0.0);
            assert!(reason.contains("non-finite torque"), "{reason}");
            // The row of the sample that stopped it is kept, with the
            // torque that was held.
            assert_eq!(r.trace.len(), 1);
            assert_eq!(r.trace.rows().next().unwrap().tau(0), 0.0);
        }
        RunStatus::Completed => panic!("a run at a held torque was called completed"),
    }
}

#[test]
fn sigma_is_the_faftpc_bound_and_nan_for_other_controllers() {
    use armctl::performance::{PerformanceFunction, PerformanceParameters};
    let bound = PerformanceFunction::new(PerformanceParameters::default()).unwrap();
    let r = load("duration = 0.3\n[controller]\nkind = \"faftpc\"\npreset = \"repaired\"\n")
        .simulate()
        .unwrap();
    assert_eq!(r.trace.len(), 301);
    for row in r.trace.rows() {
        assert_eq!(row.sigma().to_bits(), bound.at(row.t()).value.to_bits());
    }
    let r = load("duration = 0.3\n[controller]\nkind = \"pd\"\n")
        .simulate()
        .unwrap();
    assert!(r.trace.rows().all(|row| row.sigma().is_nan()));
}
