//! Real-time properties of every controller's update: no heap allocation
//! after construction, a defined result on non-finite measurements.

use armctl::control::{
    Afsmc, AfsmcGains, ComputedTorque, Controller, CtcGains, Faftpc, FaftpcParameters, Measurement,
    PdController, PdGains, PidController, PidGains, SlidingMode, SmcGains, VelocityChoice,
    ZeroTorque,
};
use armctl::plant::TwoLinkArm;
use armctl::sim::Reference;
use nalgebra::Vector2;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Counts allocations per thread (tests run in parallel threads).
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

fn every_controller() -> Vec<(&'static str, Box<dyn Controller>)> {
    let arm = TwoLinkArm::paper();
    let ts = 1e-3;
    let mut v: Vec<(&'static str, Box<dyn Controller>)> = vec![
        ("none", Box::new(ZeroTorque::new(ts).unwrap())),
        (
            "pd",
            Box::new(PdController::new(PdGains::default(), arm, ts).unwrap()),
        ),
        (
            "pid",
            Box::new(PidController::new(PidGains::default(), arm, ts).unwrap()),
        ),
        (
            "ctc",
            Box::new(ComputedTorque::new(CtcGains::default(), arm, ts).unwrap()),
        ),
        (
            "smc",
            Box::new(SlidingMode::new(SmcGains::default(), arm, ts).unwrap()),
        ),
        (
            "afsmc",
            Box::new(Afsmc::new(AfsmcGains::default(), arm, ts).unwrap()),
        ),
        (
            "faftpc",
            Box::new(Faftpc::new(FaftpcParameters::paper(), arm, ts).unwrap()),
        ),
        (
            "faftpc-repaired",
            Box::new(Faftpc::new(FaftpcParameters::repaired(), arm, ts).unwrap()),
        ),
    ];
    let observer = PdGains {
        velocity: VelocityChoice::Observer,
        ..Default::default()
    };
    v.push((
        "pd-observer",
        Box::new(PdController::new(observer, arm, ts).unwrap()),
    ));
    v
}

#[test]
fn updates_do_not_allocate() {
    let refs: Vec<_> = (0..5000)
        .map(|k| Reference::Paper.sample(k as f64 * 1e-3))
        .collect();
    for (name, mut c) in every_controller() {
        let before = allocations();
        let mut sink = 0.0;
        for (k, r) in refs.iter().enumerate() {
            let m = Measurement {
                q: r.q + Vector2::new(2e-3, -1e-3),
                v: if k % 2 == 0 { Some(r.v) } else { None },
            };
            sink += c.update(k as f64 * 1e-3, &m, r).tau[0];
        }
        let after = allocations();
        assert_eq!(
            after - before,
            0,
            "{name} allocated {} times in 5000 updates",
            after - before
        );
        assert!(sink.is_finite() || name.starts_with("faftpc"), "{name}");
    }
}

/// Every controller kind of `compare` (and every FAFTPC variant: the
/// printed, exact and true-velocity designs, the repaired one with the ESO,
/// with momentum-observer residual and composite learning, with the model
/// as the observer's input, clamped) on the Panda to its hand (`Dyn`).
fn every_controller_on_a_panda() -> Vec<(&'static str, Box<dyn Controller<armctl::Dyn>>)> {
    use armctl::control::baselines::home_joint_inertias;
    use armctl::control::faftpc::{
        ControlLaw, FrictionLearning, InertiaGain, ObserverInput, TorqueLimit, VelocitySource,
    };
    use armctl::joints::PerJoint;
    use armctl::plant::SerialChain;
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/panda/panda.urdf");
    let arm = SerialChain::from_urdf_file(&path, Some("panda_hand")).unwrap();
    let ts = 1e-3;
    let home = PerJoint::each(home_joint_inertias(&arm).as_slice().to_vec());
    let limit = PerJoint::all(87.0);
    let faftpc = |f: &dyn Fn(&mut FaftpcParameters)| -> Box<dyn Controller<armctl::Dyn>> {
        let mut p = FaftpcParameters::paper();
        p.inertia = InertiaGain::Diagonal { p: home.clone() };
        f(&mut p);
        Box::new(Faftpc::new(p, arm.clone(), ts).unwrap())
    };
    let repaired = |f: &dyn Fn(&mut FaftpcParameters)| -> Box<dyn Controller<armctl::Dyn>> {
        let mut p = FaftpcParameters::repaired();
        p.torque_limit = TorqueLimit::ScaleFeedback {
            limit: limit.clone(),
        };
        f(&mut p);
        Box::new(Faftpc::new(p, arm.clone(), ts).unwrap())
    };
    let observer = PdGains {
        velocity: VelocityChoice::Observer,
        ..Default::default()
    };
    vec![
        ("none", Box::new(ZeroTorque::new(ts).unwrap())),
        (
            "pd",
            Box::new(PdController::new(PdGains::default(), arm.clone(), ts).unwrap()),
        ),
        (
            "pd-observer",
            Box::new(PdController::new(observer, arm.clone(), ts).unwrap()),
        ),
        (
            "pid",
            Box::new(PidController::new(PidGains::default(), arm.clone(), ts).unwrap()),
        ),
        (
            "ctc",
            Box::new(ComputedTorque::new(CtcGains::default(), arm.clone(), ts).unwrap()),
        ),
        (
            "smc",
            Box::new(SlidingMode::new(SmcGains::default(), arm.clone(), ts).unwrap()),
        ),
        (
            "afsmc",
            Box::new(Afsmc::new(AfsmcGains::default(), arm.clone(), ts).unwrap()),
        ),
        ("faftpc", faftpc(&|_| {})),
        ("faftpc-exact", faftpc(&|p| p.law = ControlLaw::Exact)),
        (
            "faftpc-truevel",
            faftpc(&|p| p.velocity = VelocitySource::Measured),
        ),
        (
            "faftpc-model-input",
            faftpc(&|p| p.observer_input = ObserverInput::Model),
        ),
        (
            "faftpc-clamp",
            faftpc(&|p| {
                p.torque_limit = TorqueLimit::Clamp {
                    limit: limit.clone(),
                }
            }),
        ),
        ("faftpc-repaired", repaired(&|_| {})),
        (
            "repaired-eq27-surface",
            repaired(&|p| p.braking = armctl::control::braking::Braking::None {}),
        ),
        (
            "ftsm",
            repaired(&|p| p.friction_learning = FrictionLearning::Disturbance { rate: 0.0 }),
        ),
        (
            "repaired-residual",
            repaired(&|p| {
                p.friction_learning = FrictionLearning::Residual {
                    rate: 20.0,
                    momentum_gain: 50.0,
                }
            }),
        ),
        (
            "repaired-composite",
            repaired(&|p| {
                p.friction_learning = FrictionLearning::Composite {
                    rate: 20.0,
                    momentum_gain: 50.0,
                }
            }),
        ),
        (
            "repaired-asmo",
            repaired(&|p| p.velocity = VelocitySource::Observer),
        ),
    ]
}

/// Allocations of each controller on the Panda in 199 updates into one
/// kept output (`update_into`, the real-time way and the simulation
/// loop's), after the first update (which may size the output's
/// estimates); and as many again after `reset()`: (name, first, after reset).
fn panda_allocations_into_a_kept_output() -> Vec<(&'static str, u64, u64)> {
    use armctl::control::{ControlOutput, ReferenceSample};
    use nalgebra::DVector;
    let n = 7;
    let home = DVector::from_column_slice(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]);
    let refs: Vec<ReferenceSample<armctl::Dyn>> = (0..200)
        .map(|k| {
            let t = k as f64 * 1e-3;
            ReferenceSample {
                q: home.map(|x| x + 0.05 * t.sin()),
                v: DVector::from_element(n, 0.05 * t.cos()),
                a: DVector::from_element(n, -0.05 * t.sin()),
                jerk: DVector::from_element(n, -0.05 * t.cos()),
            }
        })
        .collect();
    let measurements: Vec<Measurement<armctl::Dyn>> = refs
        .iter()
        .enumerate()
        .map(|(k, r)| Measurement {
            q: r.q.map(|x| x + 1e-3),
            v: if k % 2 == 0 { Some(r.v.clone()) } else { None },
        })
        .collect();
    every_controller_on_a_panda()
        .into_iter()
        .map(|(name, mut c)| {
            let mut out = ControlOutput::zeros(armctl::Dyn(n));
            let mut sink = 0.0;
            let mut count = |c: &mut dyn Controller<armctl::Dyn>| {
                c.update_into(0.0, &measurements[0], &refs[0], &mut out);
                let before = allocations();
                for k in 1..refs.len() {
                    c.update_into(k as f64 * 1e-3, &measurements[k], &refs[k], &mut out);
                    sink += out.tau[0];
                }
                allocations() - before
            };
            let first = count(c.as_mut());
            c.reset();
            let after_reset = count(c.as_mut());
            assert!(sink.is_finite(), "{name}");
            (name, first, after_reset)
        })
        .collect()
}

#[test]
fn updates_into_a_kept_output_do_not_allocate_on_a_panda() {
    let counts = panda_allocations_into_a_kept_output();
    for (name, first, after_reset) in &counts {
        eprintln!("{name}: {first} allocations in 199 updates, {after_reset} after a reset");
    }
    let allocating: Vec<_> = counts
        .iter()
        .filter(|(_, a, b)| *a != 0 || *b != 0)
        .collect();
    assert!(
        allocating.is_empty(),
        "allocating on the Panda: {allocating:?}"
    );
}

#[test]
fn the_counter_sees_an_allocation() {
    // The checks above can fail: one vector of seven joints is one allocation.
    let before = allocations();
    let v = std::hint::black_box(nalgebra::DVector::<f64>::zeros(7));
    assert_eq!(allocations() - before, 1);
    drop(v);
}

#[test]
fn non_finite_measurements_hold_the_last_torque() {
    let r = Reference::Paper.sample(0.5);
    for (name, mut c) in every_controller() {
        let good = Measurement {
            q: r.q + Vector2::new(1e-3, 0.0),
            v: Some(r.v),
        };
        let mut last = Vector2::zeros();
        for k in 0..10 {
            last = c.update(k as f64 * 1e-3, &good, &r).tau;
            assert!(!c.torque_held(), "{name} held a torque of a good sample");
        }
        for bad in [f64::NAN, f64::INFINITY] {
            let m = Measurement {
                q: Vector2::new(bad, 0.1),
                v: Some(Vector2::new(bad, 0.0)),
            };
            let out = c.update(0.011, &m, &r).tau;
            assert!(out.iter().all(|x| x.is_finite()), "{name}: {out:?}");
            assert_eq!(out, last, "{name} must hold its last torque");
            // Every controller but the zero torque (whose law uses no
            // measurement) says that it held.
            assert_eq!(c.torque_held(), name != "none", "{name}");
        }
        // And it recovers on the next good sample.
        assert!(
            c.update(0.012, &good, &r).tau.iter().all(|x| x.is_finite()),
            "{name}"
        );
        assert!(!c.torque_held(), "{name}");
        c.update(
            0.013,
            &Measurement {
                q: Vector2::new(f64::NAN, 0.0),
                v: None,
            },
            &r,
        );
        c.reset();
        assert!(!c.torque_held(), "{name}: reset keeps a held torque");
    }
}

mod panic_free {
    use super::every_controller;
    use armctl::control::{Measurement, ReferenceSample};
    use nalgebra::Vector2;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn any_finite_input_gives_a_finite_torque(
            qs in proptest::collection::vec((-50.0f64..50.0, -50.0f64..50.0, -1e3f64..1e3, -1e3f64..1e3), 1..40),
            qd in (-3.0f64..3.0, -3.0f64..3.0),
            t0 in 0.0f64..30.0,
        ) {
            for (name, mut c) in every_controller() {
                let r = ReferenceSample { q: Vector2::new(qd.0, qd.1), ..Default::default() };
                for (k, (q1, q2, v1, v2)) in qs.iter().enumerate() {
                    let m = Measurement { q: Vector2::new(*q1, *q2), v: Some(Vector2::new(*v1, *v2)) };
                    let out = c.update(t0 + k as f64 * 1e-3, &m, &r);
                    prop_assert!(out.tau.iter().all(|x| x.is_finite()), "{}: {:?}", name, out.tau);
                }
            }
        }
    }
}
