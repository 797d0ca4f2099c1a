//! `armctl reproduce`: both experiments of Section 4, the sample-period
//! study, the diagnostics, Figs. 3-10 and `report.md` with a claims table.

use armctl::control::faftpc::{
    ControlLaw, FaftpcParameters, FrictionLearning, FuzzyInputs, InertiaGain, LimitMode,
    VelocitySource,
};
use armctl::metrics::{
    first_breach, friction_error_ratio, max_error_over_bound, settling_time, torque_variation_rate,
    velocity_estimate_rms,
};
use armctl::performance::{ErrorMode, PerformanceFunction};
use armctl::plant::{Plant, TwoLinkArm};
use armctl::scenario::ObserverPatch;
use armctl::scenario::{ControllerSection, Scenario};
use armctl::sim::{Reference, RunStatus, SimResult, Trace};
use armctl::Matrix2;
use armctl_report::plot::{Figure, Panel, Series, PALETTE};
use armctl_report::Result;
use armctl_report::{column, write_atomic};
use plotters::style::RGBColor;
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

/// The paper's scenarios, embedded so that `reproduce` runs exactly what
/// `armctl run scenarios/paper/<id>.toml` runs.
pub const PAPER_SCENARIOS: [(&str, &str); 6] = [
    (
        "exp1-q0",
        include_str!("../../../scenarios/paper/exp1-q0.toml"),
    ),
    (
        "exp1-q0.2",
        include_str!("../../../scenarios/paper/exp1-q0.2.toml"),
    ),
    (
        "exp1-q0.5",
        include_str!("../../../scenarios/paper/exp1-q0.5.toml"),
    ),
    (
        "exp2-case1",
        include_str!("../../../scenarios/paper/exp2-case1.toml"),
    ),
    (
        "exp2-case2",
        include_str!("../../../scenarios/paper/exp2-case2.toml"),
    ),
    (
        "exp2-case3",
        include_str!("../../../scenarios/paper/exp2-case3.toml"),
    ),
];

/// The repaired design's scenarios (`scenarios/repaired/`).
pub const REPAIRED_SCENARIOS: [(&str, &str); 6] = [
    (
        "exp1-q0",
        include_str!("../../../scenarios/repaired/exp1-q0.toml"),
    ),
    (
        "exp1-q0.2",
        include_str!("../../../scenarios/repaired/exp1-q0.2.toml"),
    ),
    (
        "exp1-q0.5",
        include_str!("../../../scenarios/repaired/exp1-q0.5.toml"),
    ),
    (
        "exp2-case1",
        include_str!("../../../scenarios/repaired/exp2-case1.toml"),
    ),
    (
        "exp2-case2",
        include_str!("../../../scenarios/repaired/exp2-case2.toml"),
    ),
    (
        "exp2-case3",
        include_str!("../../../scenarios/repaired/exp2-case3.toml"),
    ),
];

/// The repaired design's changes, each reverted alone in an ablation:
/// (name, what is reverted, the mechanism the change answers).
pub const ABLATIONS: [(&str, &str, &str); 7] = [
    (
        "observer-fal",
        "the paper's fal observer (gains 1, 2)",
        "1: the fal observer is unstable in its linear zone and lags",
    ),
    (
        "observer-low-gain",
        "the sgn observer with gains 5, 10 (q3 L = 10, above the reference's jerk only)",
        "1: the gain must bound the closed loop's jerk, not only the reference's",
    ),
    (
        "inertia-diagonal",
        "P = diag(5, 7) instead of M(q)",
        "2: M^-1 P far from I makes the velocity-loop gain too large for 1 ms",
    ),
    (
        "law-paper",
        "the printed law (ignores sigma's derivatives)",
        "3: the printed law does not make s follow the reaching law under the scaling",
    ),
    (
        "limit-clamp",
        "plain clamping at the torque limit",
        "torque limit: clamping per joint bends the acceleration the law asks for",
    ),
    (
        "learning-sliding",
        "Eq. 37 (w' = gamma s P^-1 zeta) instead of the momentum observer",
        "claim 3: s stays near 0, so Eq. 37 barely learns",
    ),
    (
        "fls-position-velocity",
        "FLS inputs (q_i, v_i), 25 rules, instead of v_i",
        "friction depends on velocity, not position",
    ),
];

const EXP1: [&str; 3] = ["exp1-q0", "exp1-q0.2", "exp1-q0.5"];
const EXP2: [&str; 3] = ["exp2-case1", "exp2-case2", "exp2-case3"];
const EXP1_LABELS: [&str; 3] = ["q(0) = 0", "q(0) = 0.2", "q(0) = 0.5"];
const EXP2_LABELS: [&str; 3] = ["case 1 (5, 20)", "case 2 (10, 25)", "case 3 (15, 30)"];

/// Which design a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Design {
    /// The printed law, scaled error, the paper's gains.
    Printed,
    /// The exact law with the barrier error.
    ExactBarrier,
    /// The repaired design (`scenarios/repaired/`).
    Repaired,
}

impl Design {
    fn slug(self) -> &'static str {
        match self {
            Design::Printed => "printed",
            Design::ExactBarrier => "exact-barrier",
            Design::Repaired => "repaired",
        }
    }
}

/// One run of the reproduction.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Which paper scenario.
    pub scenario: &'static str,
    /// Which design.
    pub design: Design,
    /// Control period (s).
    pub period: f64,
    /// Whether the controller gets the true velocity (ablation).
    pub true_velocity: bool,
    /// For the repaired design: the change reverted (see [`ABLATIONS`]).
    pub ablation: Option<&'static str>,
}

fn period_label(p: f64) -> String {
    if p >= 1e-3 - 1e-12 {
        format!("{} ms", p * 1e3)
    } else {
        format!("{} us", (p * 1e6).round())
    }
}

impl RunSpec {
    /// A directory-safe identifier.
    pub fn id(&self) -> String {
        format!(
            "{}{}-{}-{}/{}",
            self.design.slug(),
            self.ablation
                .map(|a| format!("-without-{a}"))
                .unwrap_or_default(),
            period_label(self.period).replace(' ', ""),
            if self.true_velocity {
                "truevel"
            } else {
                "observer"
            },
            self.scenario
        )
    }

    /// The scenario of this run.
    pub fn scenario(&self) -> armctl::Result<Scenario> {
        let (dir, table) = match self.design {
            Design::Repaired => ("repaired", &REPAIRED_SCENARIOS),
            _ => ("paper", &PAPER_SCENARIOS),
        };
        let text = table
            .iter()
            .find(|(id, _)| *id == self.scenario)
            .map(|(_, t)| *t)
            .unwrap_or("");
        let label = format!("scenarios/{dir}/{}.toml", self.scenario);
        let base = Scenario::from_toml_str(text, &label)?;
        let mut spec = base.spec.clone();
        spec.sim.control_period = self.period;
        spec.sim.log_every = ((1e-3 / self.period).round() as usize).max(1);
        if let ControllerSection::Faftpc(c) = &mut spec.controller {
            if self.design == Design::ExactBarrier {
                c.law = Some(ControlLaw::Exact);
                c.error_mode = Some(ErrorMode::Barrier);
            }
            if self.true_velocity {
                c.velocity = Some(VelocitySource::Measured);
                spec.sensor.velocity = true;
            }
            let paper = FaftpcParameters::paper();
            match self.ablation {
                Some("observer-fal") => c.observer = Some(ObserverPatch::full(&paper.observer)),
                Some("observer-low-gain") => {
                    if let Some(o) = c.observer.as_mut() {
                        o.gain_small = Some(5.0);
                        o.gain_large = Some(10.0);
                    }
                }
                Some("inertia-diagonal") => c.inertia = Some(InertiaGain::Diagonal),
                Some("law-paper") => c.law = Some(ControlLaw::Paper),
                Some("limit-clamp") => c.limit_mode = Some(LimitMode::Clamp),
                Some("learning-sliding") => c.friction_learning = Some(FrictionLearning::Sliding),
                Some("fls-position-velocity") => {
                    c.fuzzy_inputs = Some(FuzzyInputs::PositionVelocity)
                }
                _ => {}
            }
        }
        Scenario::from_spec(spec, &format!("{label} [{}]", self.id()))
    }
}

/// What happened to one run.
#[derive(Debug, Clone)]
pub enum Outcome {
    /// The scenario was rejected (e.g. outside the funnel for barrier mode).
    Rejected(String),
    /// The run happened.
    Ran(SimResult),
}

/// A run and its outcome.
#[derive(Debug, Clone)]
pub struct RunRecord {
    /// What was run.
    pub spec: RunSpec,
    /// What happened.
    pub outcome: Outcome,
}

impl RunRecord {
    fn trace(&self) -> Option<&Trace> {
        match &self.outcome {
            Outcome::Ran(r) => Some(&r.trace),
            Outcome::Rejected(_) => None,
        }
    }

    fn completed(&self) -> bool {
        matches!(&self.outcome, Outcome::Ran(r) if r.completed())
    }

    /// "bounded", "left the funnel at t", "diverged at t" or "rejected".
    pub fn status(&self) -> String {
        match &self.outcome {
            Outcome::Rejected(_) => "rejected".into(),
            Outcome::Ran(r) => match &r.status {
                RunStatus::Diverged { t, .. } => format!("diverged at {t:.3} s"),
                RunStatus::Completed => match first_breach(&r.trace) {
                    Some(0.0) => match r
                        .trace
                        .rows()
                        .iter()
                        .skip(1)
                        .find(|x| x.error(0).abs() <= x.sigma && x.error(1).abs() <= x.sigma)
                    {
                        Some(x) => match r.trace.rows().iter().find(|y| {
                            y.t > x.t && (y.error(0).abs() > y.sigma || y.error(1).abs() > y.sigma)
                        }) {
                            Some(y) => format!(
                                "started outside the funnel, entered at {:.3} s, left at {:.3} s",
                                x.t, y.t
                            ),
                            None => format!("started outside the funnel, inside from {:.3} s", x.t),
                        },
                        None => "started outside the funnel, never inside".into(),
                    },
                    Some(t) => format!("left the funnel at {t:.3} s"),
                    None => "bounded".into(),
                },
            },
        }
    }

    fn ratio(&self) -> f64 {
        self.trace().map(max_error_over_bound).unwrap_or(f64::NAN)
    }
}

fn short_rejection(message: &str) -> String {
    if message.contains("sigma(0)") {
        "rejected: the initial error is outside the funnel, which the barrier mode cannot start from".into()
    } else {
        format!("rejected: {message}")
    }
}

/// Runs all specs in parallel; the order of the result is the order of `specs`.
pub fn run_all(specs: &[RunSpec]) -> Vec<RunRecord> {
    specs
        .par_iter()
        .map(|spec| {
            let outcome = match spec.scenario().and_then(|s| s.simulate()) {
                Ok(r) => Outcome::Ran(r),
                Err(e) => Outcome::Rejected(e.to_string()),
            };
            RunRecord {
                spec: spec.clone(),
                outcome,
            }
        })
        .collect()
}

/// The periods of the study (s).
pub const STUDY_PERIODS: [f64; 3] = [1e-5, 1e-4, 1e-3];

/// Every run of the reproduction.
pub fn all_specs() -> Vec<RunSpec> {
    let mut v = Vec::new();
    for &period in STUDY_PERIODS.iter().rev() {
        for true_velocity in [false, true] {
            for (id, _) in PAPER_SCENARIOS {
                v.push(RunSpec {
                    scenario: id,
                    design: Design::Printed,
                    period,
                    true_velocity,
                    ablation: None,
                });
            }
        }
    }
    for (period, true_velocity) in [(1e-3, false), (1e-5, false), (1e-3, true), (1e-5, true)] {
        for (id, _) in PAPER_SCENARIOS {
            v.push(RunSpec {
                scenario: id,
                design: Design::ExactBarrier,
                period,
                true_velocity,
                ablation: None,
            });
        }
    }
    for (id, _) in REPAIRED_SCENARIOS {
        v.push(RunSpec {
            scenario: id,
            design: Design::Repaired,
            period: 1e-3,
            true_velocity: false,
            ablation: None,
        });
    }
    for (name, _, _) in ABLATIONS {
        for id in ["exp1-q0.2", "exp1-q0.5", "exp2-case1"] {
            v.push(RunSpec {
                scenario: id,
                design: Design::Repaired,
                period: 1e-3,
                true_velocity: false,
                ablation: Some(name),
            });
        }
    }
    v
}

fn find<'a>(
    runs: &'a [RunRecord],
    design: Design,
    period: f64,
    tv: bool,
    scenario: &str,
) -> Option<&'a RunRecord> {
    runs.iter().find(|r| {
        r.spec.ablation.is_none()
            && r.spec.design == design
            && (r.spec.period - period).abs() < 1e-12
            && r.spec.true_velocity == tv
            && r.spec.scenario == scenario
    })
}

/// A column of the claims table: one design at one period.
#[derive(Debug, Clone)]
pub struct DesignColumn {
    /// Header.
    pub title: String,
    /// Design.
    pub design: Design,
    /// Period (s).
    pub period: f64,
}

/// One cell: verdict and the number behind it.
#[derive(Debug, Clone)]
pub struct Verdict {
    /// Whether the claim holds.
    pub reproduced: bool,
    /// The evidence.
    pub evidence: String,
}

fn fmt_verdict(v: &Verdict) -> String {
    format!(
        "**{}**: {}",
        if v.reproduced {
            "reproduced"
        } else {
            "not reproduced"
        },
        v.evidence
    )
}

/// The five claims of Section 4 (NOTES), evaluated on one design column.
pub fn evaluate_claims(runs: &[RunRecord], col: &DesignColumn) -> [Verdict; 5] {
    let get = |id: &str| find(runs, col.design, col.period, false, id);
    let describe = |r: Option<&RunRecord>| match r {
        None => "not run".to_string(),
        Some(r) => match &r.outcome {
            Outcome::Rejected(m) => short_rejection(m),
            Outcome::Ran(_) => r.status(),
        },
    };
    // Claim 1: q(0) = 0 and 0.2 stay inside.
    let c1 = {
        let mut ok = true;
        let mut ev = Vec::new();
        for id in ["exp1-q0", "exp1-q0.2"] {
            let r = get(id);
            let ratio = r.map(|r| r.ratio()).unwrap_or(f64::NAN);
            let completed = r.map(|r| r.completed()).unwrap_or(false);
            ok &= completed && ratio <= 1.0;
            ev.push(format!(
                "{id}: max abs(e)/sigma = {ratio:.3} ({})",
                describe(r)
            ));
        }
        Verdict {
            reproduced: ok,
            evidence: ev.join("; "),
        }
    };
    // Claim 2: q(0) = 0.5 breaches, in a run that stays bounded otherwise.
    let c2 = {
        let r = get("exp1-q0.5");
        let ratio = r.map(|r| r.ratio()).unwrap_or(f64::NAN);
        let completed = r.map(|r| r.completed()).unwrap_or(false);
        Verdict {
            reproduced: completed && ratio > 1.0,
            evidence: format!("exp1-q0.5: max abs(e)/sigma = {ratio:.3} ({})", describe(r)),
        }
    };
    // Claim 3: the fuzzy estimate follows the friction after a transient.
    let c3 = {
        let mut ok = true;
        let mut ev = Vec::new();
        for id in EXP1 {
            let r = get(id);
            match r.and_then(|r| if r.completed() { r.trace() } else { None }) {
                Some(t) => {
                    let a = friction_error_ratio(t, 0, 10.0);
                    let b = friction_error_ratio(t, 1, 10.0);
                    ok &= a <= 0.3 && b <= 0.3;
                    ev.push(format!(
                        "{id}: RMS(F - F_hat)/RMS(F) over 10-20 s = ({a:.2}, {b:.2})"
                    ));
                }
                None => {
                    ok = false;
                    ev.push(format!("{id}: {}", describe(r)));
                }
            }
        }
        Verdict {
            reproduced: ok,
            evidence: format!("{} (criterion <= 0.3)", ev.join("; ")),
        }
    };
    // Claims 4 and 5 on Experiment 2.
    let mut settle = Vec::new();
    let mut chatter = Vec::new();
    let mut all_ran = true;
    let mut ev_missing = Vec::new();
    for id in EXP2 {
        let r = get(id);
        match r.and_then(|r| if r.completed() { r.trace() } else { None }) {
            Some(t) => {
                settle.push(settling_time(t, 0, 0.05).max(settling_time(t, 1, 0.05)));
                chatter.push(torque_variation_rate(t, 0, 2.0) + torque_variation_rate(t, 1, 2.0));
            }
            None => {
                all_ran = false;
                ev_missing.push(format!("{id}: {}", describe(r)));
            }
        }
    }
    let c4 = if all_ran {
        Verdict {
            reproduced: settle[0] > settle[1] && settle[1] > settle[2],
            evidence: format!(
                "settling time (last exit of abs(e) from 0.05 rad, worse joint) = {:.3}, {:.3}, {:.3} s for cases 1-3",
                settle[0], settle[1], settle[2]
            ),
        }
    } else {
        Verdict {
            reproduced: false,
            evidence: ev_missing.join("; "),
        }
    };
    let c5 = if all_ran {
        Verdict {
            reproduced: chatter[0] < chatter[1] && chatter[1] < chatter[2],
            evidence: format!(
                "chattering index (total variation of tau1 + tau2 per second after 2 s) = {:.0}, {:.0}, {:.0} N m/s",
                chatter[0], chatter[1], chatter[2]
            ),
        }
    } else {
        Verdict {
            reproduced: false,
            evidence: ev_missing.join("; "),
        }
    };
    [c1, c2, c3, c4, c5]
}

const CLAIMS: [&str; 5] = [
    "1. q(0) = 0 and 0.2: the tracking errors stay inside +-sigma(t) (Fig. 4)",
    "2. q(0) = 0.5: the bound is breached (Fig. 4)",
    "3. The FLS output follows the friction after a transient (Figs. 6-8)",
    "4. Larger (k1, k2) converge faster (Fig. 9)",
    "5. Larger (k1, k2) chatter more (Fig. 10)",
];

/// Bandwidth of the offline momentum observer of the report (1/s).
pub const MOMENTUM_DIAGNOSTIC_GAIN: f64 = 200.0;

/// RMS(F - F_obs)/RMS(F) of a momentum observer (bandwidth
/// [`MOMENTUM_DIAGNOSTIC_GAIN`]) run on
/// the logged true q, v and applied torque, over t >= from, per joint: what a
/// dynamic friction estimate can do where a static map cannot.
pub fn momentum_observer_ratio(trace: &Trace, from: f64) -> [f64; 2] {
    let rows = trace.rows();
    if rows.len() < 2 {
        return [f64::NAN; 2];
    }
    let ts = rows[1].t - rows[0].t;
    let Ok(mut obs) = armctl::estimation::MomentumObserver::new(MOMENTUM_DIAGNOSTIC_GAIN, ts)
    else {
        return [f64::NAN; 2];
    };
    let arm = TwoLinkArm::paper();
    let mut tau = armctl::Vector2::zeros();
    let (mut e2, mut f2) = ([0.0; 2], [0.0; 2]);
    for r in rows {
        let est = obs.update(
            &arm,
            &armctl::Vector2::from(r.q),
            &armctl::Vector2::from(r.v),
            &tau,
        );
        tau = armctl::Vector2::from(r.tau);
        if r.t >= from {
            for i in 0..2 {
                e2[i] += (r.friction[i] - est[i]).powi(2);
                f2[i] += r.friction[i].powi(2);
            }
        }
    }
    [(e2[0] / f2[0]).sqrt(), (e2[1] / f2[1]).sqrt()]
}

/// The diagnostics of the printed design, computed.
#[derive(Debug, Clone)]
pub struct Diagnostics {
    /// (gain L, poles, Hurwitz?) of the fal observer's linear zone.
    pub observer_poles: Vec<(f64, Vec<nalgebra::Complex<f64>>, bool)>,
    /// delta needed at the small gain.
    pub critical_delta: f64,
    /// delta in use.
    pub delta: f64,
    /// (min, max) over the reference of the eigenvalues of M(q)^-1 P.
    pub inertia_ratio: (f64, f64),
    /// Effective velocity-loop gain (1/s) before tf and after tf (scaled by 1/sigma_inf).
    pub loop_gain: (f64, f64),
    /// The reference's peak jerk (rad/s^3) and q3 L at the two gains.
    pub jerk: (f64, f64, f64),
}

/// Computes the diagnostics for the paper's parameters on the paper's arm.
pub fn diagnostics() -> Diagnostics {
    let p = FaftpcParameters::paper();
    let obs = p.observer;
    let arm = TwoLinkArm::paper();
    let pm = Matrix2::new(p.p[0], 0.0, 0.0, p.p[1]);
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    let mut jerk = 0.0f64;
    for k in 0..=20_000 {
        let r = Reference::Paper.sample(k as f64 * 1e-3);
        jerk = jerk.max(r.jerk.amax());
        let m = arm.mass_matrix(&r.q);
        let a = m.try_inverse().map(|mi| mi * pm).unwrap_or(pm);
        // Real eigenvalues: M^-1 P is similar to P^1/2 M^-1 P^1/2 (symmetric, PD).
        let tr = a.trace();
        let det = a.determinant();
        let disc = (tr * tr - 4.0 * det).max(0.0).sqrt();
        lo = lo.min(0.5 * (tr - disc));
        hi = hi.max(0.5 * (tr + disc));
    }
    let perf = PerformanceFunction::new(p.performance).expect("paper performance valid");
    let sigma_inf = perf.parameters().sigma_inf;
    let base = hi * (p.alpha1 + p.k2);
    Diagnostics {
        observer_poles: [obs.gain_small, obs.gain_large]
            .iter()
            .map(|&g| (g, obs.linear_zone_poles(g), obs.linear_zone_stable(g)))
            .collect(),
        critical_delta: obs.critical_delta(obs.gain_small),
        delta: obs.delta,
        inertia_ratio: (lo, hi),
        loop_gain: (base, base / sigma_inf),
        jerk: (jerk, obs.q3 * obs.gain_small, obs.q3 * obs.gain_large),
    }
}

fn overlay(traces: &[(&str, &Trace)], f: impl Fn(&armctl::sim::TraceRow) -> f64) -> Vec<Series> {
    traces
        .iter()
        .enumerate()
        .map(|(k, (label, t))| Series::line(*label, column(t, &f), PALETTE[k % PALETTE.len()]))
        .collect()
}

const BLACK: RGBColor = RGBColor(0, 0, 0);
const GREY: RGBColor = RGBColor(120, 120, 120);

fn fig(title: String, panels: Vec<Panel>) -> Figure {
    Figure {
        title,
        x_label: "t (s)".into(),
        panels,
        columns: 1,
        size: (1000, 800),
    }
}

/// Figs. 3-10 for one set of runs (Experiment 1 and 2 traces).
pub fn figures(
    exp1: &[(&str, &Trace)],
    exp2: &[(&str, &Trace)],
    tag: &str,
) -> Vec<(String, Figure)> {
    let mut out = Vec::new();
    let incomplete =
        |traces: &[(&str, &Trace)]| traces.iter().any(|(_, t)| t.last_time() < 20.0 - 1e-9);
    let label = |traces: &[(&str, &Trace)]| {
        if incomplete(traces) {
            format!("{tag} - runs diverged, data up to divergence")
        } else {
            tag.to_string()
        }
    };
    let (tag_e1, tag_e2) = (label(exp1), label(exp2));
    let tag = tag_e1.as_str();
    let per_joint = |title: &str,
                     unit: &str,
                     traces: &[(&str, &Trace)],
                     f: &dyn Fn(&armctl::sim::TraceRow, usize) -> f64,
                     bounds: bool,
                     reference: bool| {
        (0..2)
            .map(|i| {
                let mut s = overlay(traces, |r| f(r, i));
                if reference {
                    if let Some((_, t)) = traces.first() {
                        s.insert(0, Series::dashed("q_d", column(t, |r| r.qd[i]), BLACK));
                    }
                }
                if bounds {
                    if let Some((_, t)) = traces.iter().max_by_key(|(_, t)| t.len()) {
                        s.push(Series::dashed("+sigma", column(t, |r| r.sigma), GREY));
                        s.push(Series::dashed("-sigma", column(t, |r| -r.sigma), GREY));
                    }
                }
                Panel::new(format!("joint {} {title}", i + 1), unit, s)
            })
            .collect::<Vec<_>>()
    };
    if !exp1.is_empty() {
        out.push((
            "fig3".into(),
            fig(
                format!("Fig. 3 tracking performance - {tag}"),
                per_joint("position", "rad", exp1, &|r, i| r.q[i], false, true),
            ),
        ));
        out.push((
            "fig4".into(),
            fig(
                format!("Fig. 4 tracking errors - {tag}"),
                per_joint(
                    "error e = qd - q",
                    "rad",
                    exp1,
                    &|r, i| r.error(i),
                    true,
                    false,
                ),
            ),
        ));
        out.push((
            "fig5".into(),
            fig(
                format!("Fig. 5 control input - {tag}"),
                per_joint("torque", "N m", exp1, &|r, i| r.tau[i], false, false),
            ),
        ));
        for (k, (label, t)) in exp1.iter().enumerate() {
            let panels = (0..2)
                .map(|i| {
                    Panel::new(
                        format!("joint {} friction", i + 1),
                        "N m",
                        vec![
                            Series::line("friction F", column(t, |r| r.friction[i]), PALETTE[1]),
                            Series::line(
                                "FLS estimate",
                                column(t, |r| r.friction_est[i]),
                                PALETTE[0],
                            ),
                        ],
                    )
                })
                .collect();
            out.push((
                format!("fig{}", 6 + k),
                fig(
                    format!("Fig. {} friction and compensation, {label} - {tag}", 6 + k),
                    panels,
                ),
            ));
        }
    }
    if !exp2.is_empty() {
        out.push((
            "fig9".into(),
            fig(
                format!("Fig. 9 tracking errors, Experiment 2 - {tag_e2}"),
                per_joint(
                    "error e = qd - q",
                    "rad",
                    exp2,
                    &|r, i| r.error(i),
                    true,
                    false,
                ),
            ),
        ));
        out.push((
            "fig10".into(),
            fig(
                format!("Fig. 10 control input, Experiment 2 - {tag_e2}"),
                per_joint("torque", "N m", exp2, &|r, i| r.tau[i], false, false),
            ),
        ));
    }
    out
}

fn traces_of<'a>(
    runs: &'a [RunRecord],
    (design, period, true_velocity): (Design, f64, bool),
    ids: &[&str],
    labels: &[&'a str],
) -> Vec<(&'a str, &'a Trace)> {
    ids.iter()
        .zip(labels)
        .filter_map(|(id, label)| {
            find(runs, design, period, true_velocity, id)
                .and_then(|r| r.trace())
                .map(|t| (*label, t))
        })
        .collect()
}

/// The coarsest studied period at which every run of the printed design
/// (positions only) completes; the finest period if none does.
pub fn coarsest_bounded_period(runs: &[RunRecord]) -> (f64, bool) {
    for &p in STUDY_PERIODS.iter().rev() {
        if PAPER_SCENARIOS.iter().all(|(id, _)| {
            find(runs, Design::Printed, p, false, id)
                .map(|r| r.completed())
                .unwrap_or(false)
        }) {
            return (p, true);
        }
    }
    (STUDY_PERIODS[0], false)
}

/// Everything `reproduce` produced.
pub struct Reproduction {
    /// All runs.
    pub runs: Vec<RunRecord>,
    /// The report text.
    pub report: String,
}

/// Runs the reproduction and writes everything into `out`.
pub fn reproduce(out: &Path) -> Result<Reproduction> {
    let started = std::time::Instant::now();
    let runs = run_all(&all_specs());
    // CSVs of every run.
    runs.par_iter()
        .map(|r| -> Result<()> {
            if let Outcome::Ran(res) = &r.outcome {
                let dir = out.join("runs").join(r.spec.id());
                let mut csv = Vec::new();
                res.trace
                    .write_csv(&mut csv)
                    .map_err(|e| armctl_report::Error::Io {
                        path: dir.display().to_string(),
                        source: e,
                    })?;
                write_atomic(&dir.join("trajectory.csv"), &csv)?;
                if let Ok(s) = r.spec.scenario() {
                    write_atomic(&dir.join("scenario.toml"), s.to_toml().as_bytes())?;
                }
            }
            Ok(())
        })
        .collect::<Result<Vec<()>>>()?;
    let (fine, fine_bounded) = coarsest_bounded_period(&runs);
    let fine_tag = format!(
        "printed design at {}{}",
        period_label(fine),
        if fine_bounded {
            " (finest studied period where it stays bounded)"
        } else {
            " (diverges at every studied period)"
        }
    );
    let finest = STUDY_PERIODS[0];
    let sets = [
        (
            (Design::Printed, fine, false),
            String::new(),
            fine_tag.clone(),
        ),
        (
            (Design::Printed, finest, true),
            format!("-truevel-{}", period_label(finest).replace(' ', "")),
            format!(
                "printed design at {}, true velocity (ablation)",
                period_label(finest)
            ),
        ),
        (
            (Design::Printed, 1e-3, false),
            "-1ms".to_string(),
            "printed design at 1 ms".to_string(),
        ),
        (
            (Design::ExactBarrier, 1e-3, false),
            "-exact-barrier-1ms".to_string(),
            "exact law + barrier at 1 ms".to_string(),
        ),
        (
            (Design::Repaired, 1e-3, false),
            "-repaired".to_string(),
            "repaired design at 1 ms".to_string(),
        ),
    ];
    let mut figure_names = Vec::new();
    for (key, suffix, tag) in &sets {
        let e1 = traces_of(&runs, *key, &EXP1, &EXP1_LABELS);
        let e2 = traces_of(&runs, *key, &EXP2, &EXP2_LABELS);
        let figs = figures(&e1, &e2, tag);
        figs.par_iter()
            .map(|(name, f)| armctl_report::plot::write_figure(f, out, &format!("{name}{suffix}")))
            .collect::<Result<Vec<()>>>()?;
        figure_names.push((
            tag.clone(),
            suffix.clone(),
            figs.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>(),
        ));
    }
    // The comparison on Experiment 1, q(0) = 0.2.
    let base = Scenario::from_toml_str(PAPER_SCENARIOS[1].1, "scenarios/paper/exp1-q0.2.toml")?;
    let names: Vec<String> = armctl_report::compare::ALL_CONTROLLERS
        .iter()
        .map(|s| s.to_string())
        .collect();
    let comparison = armctl_report::compare::compare(&base, &names, &out.join("compare"))?;
    let limited_base =
        Scenario::from_toml_str(REPAIRED_SCENARIOS[1].1, "scenarios/repaired/exp1-q0.2.toml")?;
    let limited =
        armctl_report::compare::compare(&limited_base, &names, &out.join("compare-limited"))?;
    let report = render_report(
        &runs,
        fine,
        fine_bounded,
        &figure_names,
        started.elapsed().as_secs_f64(),
    );
    let report = format!(
        "{report}\n## Comparison with baselines on Experiment 1, q(0) = 0.2\n\nFrom `armctl compare scenarios/paper/exp1-q0.2.toml` (files in `compare/`: `comparison.csv`, `comparison.md`, `errors.png`, `torques.png`).\n\n![errors](compare/errors.png)\n\n{}\n",
        comparison.markdown.split_once('\n').map(|x| x.1).unwrap_or(&comparison.markdown).replace("\n## Reading", "\n### Reading")
    );
    let report = format!(
        "{report}\n## Comparison with every controller held to the torque limit (150, 75) N m\n\nFrom `armctl compare scenarios/repaired/exp1-q0.2.toml` (files in `compare-limited/`).\n\n![errors](compare-limited/errors.png)\n\n{}\n",
        limited.markdown.split_once('\n').map(|x| x.1).unwrap_or(&limited.markdown).replace("\n## Reading", "\n### Reading")
    );
    write_atomic(&out.join("report.md"), report.as_bytes())?;
    Ok(Reproduction { runs, report })
}

fn render_report(
    runs: &[RunRecord],
    fine: f64,
    fine_bounded: bool,
    figures: &[(String, String, Vec<String>)],
    seconds: f64,
) -> String {
    let mut r = String::new();
    let _ = writeln!(r, "# Reproduction of Section 4\n");
    let _ = writeln!(
        r,
        "Generated by `armctl reproduce` ({} runs in {seconds:.1} s). Every run is the scenario in `scenarios/paper/` with, where stated, another control period, the true velocity in place of the observer's (ablation), or the exact law with the barrier error. Plant: paper preset with LuGre friction (Table 1), 20 s, positions measured only unless stated. `docs/MODEL.md` states every equation and choice.\n",
        runs.len()
    );
    let columns = [
        DesignColumn {
            title: "repaired, 1 ms".into(),
            design: Design::Repaired,
            period: 1e-3,
        },
        DesignColumn {
            title: "printed, 1 ms".into(),
            design: Design::Printed,
            period: 1e-3,
        },
        DesignColumn {
            title: format!("printed, {}", period_label(fine)),
            design: Design::Printed,
            period: fine,
        },
        DesignColumn {
            title: "exact + barrier, 1 ms".into(),
            design: Design::ExactBarrier,
            period: 1e-3,
        },
        DesignColumn {
            title: format!("exact + barrier, {}", period_label(STUDY_PERIODS[0])),
            design: Design::ExactBarrier,
            period: STUDY_PERIODS[0],
        },
    ];
    let verdicts: Vec<[Verdict; 5]> = columns.iter().map(|c| evaluate_claims(runs, c)).collect();
    let _ = writeln!(r, "## Claims\n");
    let _ = writeln!(r, "One row per claim of the paper, one column per design. A claim is `reproduced` only if the measured number satisfies it in runs that complete the 20 s.\n");
    let _ = write!(r, "| claim |");
    for c in &columns {
        let _ = write!(r, " {} |", c.title);
    }
    let _ = writeln!(r);
    let _ = writeln!(r, "|---|{}", "---|".repeat(columns.len()));
    for (k, claim) in CLAIMS.iter().enumerate() {
        let _ = write!(r, "| {claim} |");
        for v in &verdicts {
            let _ = write!(r, " {} |", fmt_verdict(&v[k]));
        }
        let _ = writeln!(r);
    }
    let held_repaired: usize = verdicts[0].iter().filter(|v| v.reproduced).count();
    let held: usize = verdicts[1].iter().filter(|v| v.reproduced).count();
    let held_fine: usize = verdicts[2].iter().filter(|v| v.reproduced).count();
    let _ = writeln!(
        r,
        "\nAt the 1 ms control period the printed design reproduces {held} of 5 claims; at {} it reproduces {held_fine} of 5; the repaired design at 1 ms (positions only, torque-limited) reproduces {held_repaired} of 5.\n",
        period_label(fine)
    );
    let _ = writeln!(r, "{}", repaired_section(runs));

    let _ = writeln!(r, "## Sample-period study\n");
    let _ = writeln!(r, "The printed design on both experiments at three control periods, with the observer's velocity (the paper's setting) and with the true velocity (ablation). Status: `bounded` (20 s inside the funnel), `left the funnel at t` (20 s completed, first sample with abs(e) > sigma), `diverged at t` (speed above 1e3 rad/s or the integrator failed; data kept up to t). max abs(e)/sigma is over the samples simulated; v error is the RMS of the observer's velocity error after 2 s.\n");
    let _ = writeln!(r, "| scenario | period | velocity | status | max abs(e)/sigma | v error (rad/s) | peak abs(tau) (N m) |");
    let _ = writeln!(r, "|---|---|---|---|---|---|---|");
    for &p in STUDY_PERIODS.iter() {
        for tv in [false, true] {
            for (id, _) in PAPER_SCENARIOS {
                if let Some(run) = find(runs, Design::Printed, p, tv, id) {
                    let (verr, peak) = match run.trace() {
                        Some(t) => (
                            if tv {
                                f64::NAN
                            } else {
                                velocity_estimate_rms(t, 0, 2.0)
                                    .max(velocity_estimate_rms(t, 1, 2.0))
                            },
                            t.rows()
                                .iter()
                                .map(|x| x.tau[0].abs().max(x.tau[1].abs()))
                                .fold(0.0, f64::max),
                        ),
                        None => (f64::NAN, f64::NAN),
                    };
                    let _ = writeln!(
                        r,
                        "| {id} | {} | {} | {} | {:.3} | {} | {:.3e} |",
                        period_label(p),
                        if tv { "true" } else { "observer" },
                        run.status(),
                        run.ratio(),
                        if verr.is_nan() {
                            "-".to_string()
                        } else {
                            format!("{verr:.3}")
                        },
                        peak
                    );
                }
            }
        }
    }
    let _ = writeln!(r, "\n### The exact law with the barrier error\n");
    let _ = writeln!(r, "| scenario | period | velocity | status | max abs(e)/sigma | RMS e after 2 s (rad) | peak abs(tau) (N m) |");
    let _ = writeln!(r, "|---|---|---|---|---|---|---|");
    for &p in [1e-3, STUDY_PERIODS[0]].iter() {
        for tv in [false, true] {
            for (id, _) in PAPER_SCENARIOS {
                if let Some(run) = find(runs, Design::ExactBarrier, p, tv, id) {
                    let status = match &run.outcome {
                        Outcome::Rejected(m) => short_rejection(m),
                        _ => run.status(),
                    };
                    let (rms_e, peak) = run
                        .trace()
                        .map(summary_numbers)
                        .unwrap_or((f64::NAN, f64::NAN));
                    let _ = writeln!(
                        r,
                        "| {id} | {} | {} | {status} | {:.3} | {rms_e:.2e} | {peak:.3e} |",
                        period_label(p),
                        if tv { "true" } else { "observer" },
                        run.ratio()
                    );
                }
            }
        }
    }
    let _ = writeln!(r, "\n{}", exact_vs_printed(runs));

    let d = diagnostics();
    let _ = writeln!(r, "\n## Diagnostics (computed)\n");
    let _ = writeln!(r, "**1. The fal observer's linear zone.** Inside abs(x) <= delta the ASMO is linear with characteristic polynomial s^3 + a0 s^2 + a0 a1 s + a0 a1 a2, a0 = q1 (L/delta)^(1/3), a1 = q2 (L/delta)^(1/2), a2 = q3 L/delta; Routh-Hurwitz needs a0 > a2, i.e. delta > (q3/q1)^(3/2) L = {:.3} at L = 1. The paper's delta = {}:\n", d.critical_delta, d.delta);
    let _ = writeln!(r, "| gain L | poles | Hurwitz |");
    let _ = writeln!(r, "|---|---|---|");
    for (g, poles, ok) in &d.observer_poles {
        let ps: Vec<String> = poles
            .iter()
            .map(|c| format!("{:.3}{:+.3}i", c.re, c.im))
            .collect();
        let _ = writeln!(
            r,
            "| {g} | {} | {} |",
            ps.join(", "),
            if *ok { "yes" } else { "no (unstable)" }
        );
    }
    let _ = writeln!(r, "\nThe reference's jerk peaks at {:.2} rad/s^3; the observer's last gain q3 L is {:.1} (L = 1) or {:.1} (L = 2): below the jerk, so even the sgn form (Eq. 14) could not be exact on this reference with these gains. The position error stays far below phi = 1 rad, so the gain never adapts.\n", d.jerk.0, d.jerk.1, d.jerk.2);
    let _ = writeln!(r, "**2. P against the inertia.** Along the reference the eigenvalues of M(q)^-1 P lie in [{:.3}, {:.2}] (time-delay estimation needs them in (0, 2)).\n", d.inertia_ratio.0, d.inertia_ratio.1);
    let _ = writeln!(r, "**3. Velocity-loop gain.** The torque feeds the velocity error back with gain P (alpha1 + k2) through M^-1, so the effective loop gain is lambda_max(M^-1 P)(alpha1 + k2) = {:.0} 1/s before tf, and {:.0} 1/s after tf in the printed (scaled) law, where X = e/sigma_inf. Gain x period must stay below about 2 for a zero-order-hold loop:\n", d.loop_gain.0, d.loop_gain.1);
    let _ = writeln!(
        r,
        "| period | gain x period (t < tf) | gain x period (t > tf, scaled) |"
    );
    let _ = writeln!(r, "|---|---|---|");
    for &p in STUDY_PERIODS.iter() {
        let _ = writeln!(
            r,
            "| {} | {:.3} | {:.2} |",
            period_label(p),
            d.loop_gain.0 * p,
            d.loop_gain.1 * p
        );
    }
    let _ = writeln!(r, "\nThese three mechanisms explain the study: at 1 ms the loop gain alone breaks the sampled loop within a second; at 0.1 ms it holds until tf = 2 s, when the scaling 1/sigma_inf multiplies the gain by {:.0}; at 10 us the loop is effectively continuous, and what remains is the observer's error.\n", 1.0 / FaftpcParameters::paper().performance.sigma_inf);

    let _ = writeln!(r, "## Figures\n");
    if !fine_bounded {
        let _ = writeln!(r, "The printed design diverges at every studied period; the figures show the data up to divergence.\n");
    }
    for (tag, suffix, names) in figures {
        let _ = writeln!(r, "### {tag}\n");
        for n in names {
            let _ = writeln!(r, "![{n}{suffix}]({n}{suffix}.png)\n");
        }
    }
    let _ = writeln!(r, "## Parameters\n");
    let _ = writeln!(r, "{}", parameter_table());
    let _ = writeln!(r, "## Runs\n");
    let _ = writeln!(r, "Each run's trajectory (one row per 1 ms; finer periods are logged every 1 ms) and resolved scenario are in `runs/<design>-<period>-<velocity>/<scenario>/`.");
    r
}

fn repaired_section(runs: &[RunRecord]) -> String {
    let mut r = String::new();
    let rep = FaftpcParameters::repaired();
    let _ = writeln!(r, "## The repaired design at 1 ms\n");
    let _ = writeln!(r, "Positions measured only, 1 ms zero-order hold, torque limit ({}, {}) N m on the actuator and in the controller. `docs/MODEL.md` gives each change and its reason.\n", rep.torque_limit[0], rep.torque_limit[1]);
    let _ = writeln!(r, "| scenario | status | max abs(e)/sigma | max abs(e) after 2 s (rad) | peak abs(tau) (N m) | chattering (N m/s) | v error (rad/s) | FLS: RMS(F - F_hat)/RMS(F), 10-20 s | best static map of v | momentum observer |");
    let _ = writeln!(r, "|---|---|---|---|---|---|---|---|---|---|");
    for (id, _) in REPAIRED_SCENARIOS {
        let Some(run) = find(runs, Design::Repaired, 1e-3, false, id) else {
            continue;
        };
        let Some(t) = run.trace() else {
            let _ = writeln!(r, "| {id} | {} | | | | | | | | |", run.status());
            continue;
        };
        let after = |i: usize| {
            armctl::metrics::max_abs(t.rows().iter().filter(|x| x.t >= 2.0).map(|x| x.error(i)))
        };
        let peak = |i: usize| armctl::metrics::max_abs(t.rows().iter().map(|x| x.tau[i]));
        let mo = momentum_observer_ratio(t, 10.0);
        let _ = writeln!(
            r,
            "| {id} | {} | {:.3} | ({:.2e}, {:.2e}) | ({:.1}, {:.1}) | {:.0} | {:.4} | ({:.2}, {:.2}) | ({:.2}, {:.2}) | ({:.2}, {:.2}) |",
            run.status(),
            run.ratio(),
            after(0),
            after(1),
            peak(0),
            peak(1),
            torque_variation_rate(t, 0, 2.0) + torque_variation_rate(t, 1, 2.0),
            velocity_estimate_rms(t, 0, 2.0).max(velocity_estimate_rms(t, 1, 2.0)),
            friction_error_ratio(t, 0, 10.0),
            friction_error_ratio(t, 1, 10.0),
            armctl::metrics::best_static_map_ratio(t, 0, 10.0, 400),
            armctl::metrics::best_static_map_ratio(t, 1, 10.0, 400),
            mo[0],
            mo[1],
        );
    }
    let _ = writeln!(r, "\n**Why the fuzzy estimate cannot follow this friction.** With Table 1's values the bristle damping mu1 = sqrt(1e5) is about five times critical for mu0 = 1e3, so at every velocity reversal the term mu1 dz/dt gives a spike of about 10 N m lasting tens of milliseconds: the friction is not a function of velocity there. The column 'best static map of v' is the error of the best piecewise-constant function of the *true* velocity (400 bins, fitted to the very samples it is scored on): no static fuzzy system of velocity can do better, and it is above 0.3 on joint 1. A dynamic estimate does follow it: the column 'momentum observer' is a generalised-momentum observer (bandwidth {MOMENTUM_DIAGNOSTIC_GAIN} 1/s) run on the logged true q, v and torque. In the loop, that observer's velocity input is the ASMO's, whose error times the observer gain feeds torque noise back, so the repaired design uses it only to train the fuzzy weights.\n");
    let _ = writeln!(r, "### Ablations: each change reverted alone\n");
    let _ = writeln!(r, "| reverted change | answers | scenario | status | max abs(e)/sigma | chattering (N m/s) | FLS ratio (10-20 s) |");
    let _ = writeln!(r, "|---|---|---|---|---|---|---|");
    for (name, what, why) in ABLATIONS {
        for run in runs.iter().filter(|x| x.spec.ablation == Some(name)) {
            let (chat, fr) = match run.trace() {
                Some(t) if run.completed() => (
                    format!(
                        "{:.0}",
                        torque_variation_rate(t, 0, 2.0) + torque_variation_rate(t, 1, 2.0)
                    ),
                    format!(
                        "({:.2}, {:.2})",
                        friction_error_ratio(t, 0, 10.0),
                        friction_error_ratio(t, 1, 10.0)
                    ),
                ),
                _ => ("-".into(), "-".into()),
            };
            let _ = writeln!(
                r,
                "| {what} | {why} | {} | {} | {:.3} | {chat} | {fr} |",
                run.spec.scenario,
                run.status(),
                run.ratio()
            );
        }
    }
    r
}

/// (RMS of the worse joint's error after 2 s, peak abs(tau)) of a trace.
fn summary_numbers(t: &Trace) -> (f64, f64) {
    let after =
        |i: usize| armctl::metrics::rms(t.rows().iter().filter(|x| x.t >= 2.0).map(|x| x.error(i)));
    let peak = t
        .rows()
        .iter()
        .map(|x| x.tau[0].abs().max(x.tau[1].abs()))
        .fold(0.0, f64::max);
    (after(0).max(after(1)), peak)
}

/// What the exact law with the barrier error changes against the printed
/// law, where both can be compared: with the true velocity at the finest period.
fn exact_vs_printed(runs: &[RunRecord]) -> String {
    let p = STUDY_PERIODS[0];
    let mut lines = Vec::new();
    for id in EXP1 {
        let (Some(a), Some(b)) = (
            find(runs, Design::Printed, p, true, id),
            find(runs, Design::ExactBarrier, p, true, id),
        ) else {
            continue;
        };
        let (Some(ta), Some(tb)) = (a.trace(), b.trace()) else {
            continue;
        };
        let (ea, pa) = summary_numbers(ta);
        let (eb, pb) = summary_numbers(tb);
        lines.push(format!(
            "{id}: max abs(e)/sigma {:.3} -> {:.3}, RMS error after 2 s {ea:.2e} -> {eb:.2e} rad, peak torque {pa:.0} -> {pb:.0} N m ({} -> {})",
            a.ratio(),
            b.ratio(),
            a.status(),
            b.status()
        ));
    }
    format!(
        "**What changes with the exact law and the barrier error.** The barrier needs the initial error inside the funnel, so Experiment 2 (which starts outside it) cannot run with it. Where both run comparably (true velocity, {}; printed -> exact + barrier): {}. The exact law divides the reaching and surface terms by dX/de = 1/(sigma (1 - rho^2)), so in e-space it acts with the designed gains; the printed law on X = e/sigma acts with gains 1/sigma larger (20 x after tf). That is why the printed law tracks more tightly once it survives (continuous-time, true velocity) and why it breaks every coarser sampling; the exact law needs about half the peak torque. With the observer's velocity neither survives: the barrier's gain 1/(1 - rho^2) amplifies the observer's error as e approaches the bound.",
        period_label(p),
        lines.join("; ")
    )
}

/// Every parameter of the printed design with its value and source.
pub fn parameter_table() -> String {
    let p = FaftpcParameters::paper();
    let rows: Vec<(&str, String, &str)> = vec![
        ("a, b, c, d, e1, e2", "6.7, 3.4, 3, 0, -7/12, 9.8".into(), "paper Section 4 (e1, e2 read as in NOTES)"),
        ("fc, fs, mu0, mu1, mu2, vs", "1, 1.5, 1e3, sqrt(1e5), 0.4, 1e-3".into(), "paper Table 1"),
        ("kappa", "1".into(), "our default: not given"),
        ("alpha1, alpha2", format!("{}, {}", p.alpha1, p.alpha2), "paper Section 4"),
        ("P", format!("diag({}, {})", p.p[0], p.p[1]), "paper Section 4"),
        ("k1, k2", format!("{}, {}", p.k1, p.k2), "paper Section 4 (Exp. 2: (10, 25), (15, 30))"),
        ("gamma (fal exponent and adaptation rate)", format!("{}", p.fal_gamma), "paper Section 4 (one gamma for both)"),
        ("delta (fal zone, switching and observer)", format!("{}", p.fal_delta), "paper Section 4"),
        ("r", format!("{}", p.r), "our default: not given; mid-range of (0, 1), as in the independent implementation of NOTES"),
        ("sig_eps", format!("{}", p.sig_eps), "our default: regularisation of abs(X)^(r-1) (docs/MODEL.md)"),
        ("switching", "fal(s, 0.2, 0.3)".into(), "paper Eq. 45-46 as read in NOTES"),
        ("q1, q2, q3", format!("{}, {}, {}", p.observer.q1, p.observer.q2, p.observer.q3), "paper Section 4"),
        ("phi, gains (small, large)", format!("{}, ({}, {})", p.observer.phi, p.observer.gain_small, p.observer.gain_large), "paper Section 4 (w1, w2 read by intent)"),
        ("nu1 (observer adaptation rate)", format!("{}", p.observer.adaptation_rate), "our default: not given"),
        ("sigma0, sigma_inf, omega", format!("{:.4}, {}, {}", p.performance.sigma0, p.performance.sigma_inf, p.performance.omega), "paper Section 4"),
        ("tf", format!("{} s", p.performance.tf), "our default: not given (typical in FTPF code)"),
        ("FLS sets", "Gaussian, centres (-pi/6, -pi/12, 0, pi/12, pi/6), width pi/24".into(), "paper Eq. 44"),
        ("FLS inputs", "(q_i, v_hat_i) per joint, 25 rules".into(), "our default: not given (NOTES)"),
        ("initial weights", "0".into(), "our default: not given"),
        ("control period", "1 ms".into(), "our default: not given (the paper's simulation was most likely continuous)"),
        ("duration", "20 s".into(), "our default: not given"),
        ("integrator", "Dormand-Prince 5(4), rtol 1e-6, atol 1e-8".into(), "our default"),
    ];
    let mut s = String::from("| parameter | value | source |\n|---|---|---|\n");
    for (n, v, src) in rows {
        let _ = writeln!(s, "| {n} | {v} | {src} |");
    }
    s
}
