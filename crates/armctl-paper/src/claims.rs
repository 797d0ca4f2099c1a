//! The five claims of Section 4, judged on the runs: pure functions of the
//! run records, with the numbers behind each verdict.

use crate::ablation::Ablation;
use crate::runs::{find, find_ablated, Design, RunRecord};
use crate::scenarios::PaperScenario;
use armctl::metrics::{friction_error_ratio, settling_time, torque_variation_rate};
use armctl::sim::Trace;

/// The claims as the report states them, in order. Claim 4 is about e1
/// (Fig. 9) in a design without a torque limit, as the paper has none: it
/// is scored so (4a) and separately under the torque limit (4b).
pub const CLAIMS: [&str; 6] = [
    "1. q(0) = 0 and 0.2: the tracking errors stay inside +-sigma(t) (Fig. 4)",
    "2. q(0) = 0.5: the bound is breached (Fig. 4)",
    "3. The FLS output follows the friction after a transient (Figs. 6-8)",
    "4a. Larger (k1, k2) make e1 converge faster (Fig. 9), as the paper states it: no torque limit",
    "4b. The same under the torque limit (150, 75) N m",
    "5. Larger (k1, k2) chatter more (Fig. 10)",
];

/// Claim 3's criterion: RMS(F - F_hat)/RMS(F) over 10-20 s at most this.
pub const FRICTION_TRACKING_CRITERION: f64 = 0.3;

/// Claim 4's band: settling is the last exit of abs(e1) from this (rad).
pub const SETTLING_BAND: f64 = 0.05;

/// A column of the claims table: one design at one period, with the
/// observer's or the true velocity.
#[derive(Debug, Clone)]
pub struct DesignColumn {
    /// Header.
    pub title: String,
    /// Design.
    pub design: Design,
    /// Period (s).
    pub period: f64,
    /// Whether the controller is given the true velocity.
    pub true_velocity: bool,
}

impl DesignColumn {
    /// Which reading of the paper the column takes: Section 3 says
    /// position and velocity are measured, the introduction says velocity
    /// is not.
    pub fn reading(&self) -> &'static str {
        if self.true_velocity {
            "Section 3: position and velocity measured (true velocity to the law)"
        } else {
            "introduction: positions only, velocity from the design's observer"
        }
    }
}

/// One cell: verdict and the number behind it.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// Whether the claim holds; None where it is not scored: it does not
    /// apply (claim 4b in a design without a torque limit) or the design
    /// does not test it (claim 3 where the FLS is not trained).
    pub reproduced: Option<bool>,
    /// The cell's word where `reproduced` is None: "n/a" or "not tested".
    pub unscored: &'static str,
    /// The evidence.
    pub evidence: String,
}

impl Verdict {
    fn of(reproduced: bool, evidence: String) -> Self {
        Self {
            reproduced: Some(reproduced),
            unscored: "n/a",
            evidence,
        }
    }

    /// Whether the claim holds (false where it does not apply).
    pub fn holds(&self) -> bool {
        self.reproduced == Some(true)
    }
}

/// One run's claim-1/2 line: the funnel ratio, then the first breach and
/// the divergence each on its own.
fn funnel_evidence(scenario: PaperScenario, r: Option<&RunRecord>) -> String {
    match r {
        None => format!("{}: not run", scenario.id()),
        Some(r) if r.trace().is_none() => format!("{}: {}", scenario.id(), r.status_or_rejection()),
        Some(r) => format!(
            "{}: max abs(e)/sigma = {:.3} ({})",
            scenario.id(),
            r.max_error_over_bound(),
            r.funnel_and_divergence()
        ),
    }
}

/// "a: x; b: y", or "a, b: x" when every case says the same.
fn join_cases(items: &[(&str, String)]) -> String {
    if items.len() > 1 && items.iter().all(|(_, t)| *t == items[0].1) {
        let ids: Vec<&str> = items.iter().map(|(id, _)| *id).collect();
        format!("{}: {}", ids.join(", "), items[0].1)
    } else {
        items
            .iter()
            .map(|(id, t)| format!("{id}: {t}"))
            .collect::<Vec<_>>()
            .join("; ")
    }
}

/// Settling times (s) of e1 and of the worse joint, for claim 4.
fn settling(t: &Trace) -> (f64, f64) {
    let e1 = settling_time(t, 0, SETTLING_BAND);
    (e1, e1.max(settling_time(t, 1, SETTLING_BAND)))
}

/// Claim 4 on three Experiment 2 runs: the settling time of e1 falls from
/// case 1 to case 3.
fn claim4(runs: [Option<&RunRecord>; 3], what: &str) -> Verdict {
    let mut e1 = Vec::new();
    let mut worse = Vec::new();
    let mut missing = Vec::new();
    for (r, scenario) in runs.iter().zip(PaperScenario::EXPERIMENT_2) {
        match completed_trace(*r) {
            Some(t) => {
                let (a, b) = settling(t);
                e1.push(a);
                worse.push(b);
            }
            None => missing.push((
                scenario.id(),
                r.map_or("not run".into(), |r| r.funnel_and_divergence()),
            )),
        }
    }
    if !missing.is_empty() {
        return Verdict::of(false, format!("{what}: {}", join_cases(&missing)));
    }
    Verdict::of(
        e1[0] > e1[1] && e1[1] > e1[2],
        format!(
            "{what}: settling time of e1 (last exit of abs(e1) from {SETTLING_BAND} rad) = {:.3}, {:.3}, {:.3} s for cases 1-3 (worse joint: {:.3}, {:.3}, {:.3} s)",
            e1[0], e1[1], e1[2], worse[0], worse[1], worse[2]
        ),
    )
}

/// The claims of Section 4 (NOTES), evaluated on one design column.
pub fn evaluate_claims(runs: &[RunRecord], col: &DesignColumn) -> [Verdict; 6] {
    let get =
        |scenario: PaperScenario| find(runs, col.design, col.period, col.true_velocity, scenario);
    let describe = |r: Option<&RunRecord>| match r {
        None => "not run".to_string(),
        Some(r) => r.funnel_and_divergence(),
    };
    // Claim 1: q(0) = 0 and 0.2 stay inside.
    let c1 = {
        let mut ok = true;
        let mut ev = Vec::new();
        for scenario in [PaperScenario::Exp1Q0, PaperScenario::Exp1Q0_2] {
            let r = get(scenario);
            let ratio = r.map(|r| r.max_error_over_bound()).unwrap_or(f64::NAN);
            let completed = r.map(|r| r.completed()).unwrap_or(false);
            ok &= completed && ratio <= 1.0;
            ev.push(funnel_evidence(scenario, r));
        }
        Verdict::of(ok, ev.join("; "))
    };
    // Claim 2: q(0) = 0.5 breaches, in a run that stays bounded otherwise.
    let c2 = {
        let r = get(PaperScenario::Exp1Q0_5);
        let ratio = r.map(|r| r.max_error_over_bound()).unwrap_or(f64::NAN);
        let completed = r.map(|r| r.completed()).unwrap_or(false);
        Verdict::of(
            completed && ratio > 1.0,
            funnel_evidence(PaperScenario::Exp1Q0_5, r),
        )
    };
    // Claim 3: the fuzzy estimate follows the friction after a transient.
    let c3 = {
        let mut ok = true;
        let mut ev = Vec::new();
        for scenario in PaperScenario::EXPERIMENT_1 {
            let r = get(scenario);
            match completed_trace(r) {
                Some(t) => {
                    let (a, b) = friction_ratios(t);
                    ok &= a <= FRICTION_TRACKING_CRITERION && b <= FRICTION_TRACKING_CRITERION;
                    ev.push(format!(
                        "{}: RMS(F - F_hat)/RMS(F) over 10-20 s = ({a:.2}, {b:.2})",
                        scenario.id()
                    ));
                }
                None => {
                    ok = false;
                    ev.push(format!("{}: {}", scenario.id(), describe(r)));
                }
            }
        }
        // Claim 3 is about the FLS. Where no run of the column trains the
        // fuzzy weights (rate 0: the repaired design, whose F_hat is the
        // LuGre observer's plus the ESO's residual), the claim is not
        // tested; the ratio stays as the evidence of the estimate there is.
        let runs_c3: Vec<&RunRecord> = PaperScenario::EXPERIMENT_1
            .iter()
            .filter_map(|&s| get(s))
            .collect();
        let fls_untrained = !runs_c3.is_empty() && runs_c3.iter().all(|r| fls_rate(r) == Some(0.0));
        let evidence = format!(
            "{} (criterion <= {FRICTION_TRACKING_CRITERION})",
            ev.join("; ")
        );
        if fls_untrained {
            Verdict {
                reproduced: None,
                unscored: "not tested",
                evidence: format!("the FLS is not trained in this design (rate 0); F_hat here is the LuGre observer plus the extended-state observer's residual (docs/MODEL.md 9c), whose friction ratio is: {evidence}"),
            }
        } else {
            Verdict::of(ok, evidence)
        }
    };
    let exp2 = PaperScenario::EXPERIMENT_2.map(get);
    // Claim 4 as the paper states it: without a torque limit. The repaired
    // design has one; its no-torque-limit ablation runs every case.
    let (c4a, c4b) = if col.design == Design::Repaired && !col.true_velocity {
        (
            claim4(
                PaperScenario::EXPERIMENT_2.map(|s| find_ablated(runs, Ablation::NoTorqueLimit, s)),
                "without the torque limit",
            ),
            claim4(exp2, "under the limit"),
        )
    } else {
        (
            claim4(exp2, "no torque limit in this design"),
            Verdict {
                reproduced: None,
                unscored: "n/a",
                evidence: "does not apply: this design has no torque limit".into(),
            },
        )
    };
    // Claim 5 on Experiment 2.
    let c5 = {
        let mut chatter = Vec::new();
        let mut missing = Vec::new();
        for (r, scenario) in exp2.iter().zip(PaperScenario::EXPERIMENT_2) {
            match completed_trace(*r) {
                Some(t) => chatter.push(chattering(t)),
                None => missing.push((scenario.id(), describe(*r))),
            }
        }
        if missing.is_empty() {
            Verdict::of(
                chatter[0] < chatter[1] && chatter[1] < chatter[2],
                format!(
                    "chattering index (total variation of tau1 + tau2 per second after 2 s) = {:.0}, {:.0}, {:.0} N m/s",
                    chatter[0], chatter[1], chatter[2]
                ),
            )
        } else {
            Verdict::of(false, join_cases(&missing))
        }
    };
    [c1, c2, c3, c4a, c4b, c5]
}

/// The trace of a run that completed its duration: only those are measured.
fn completed_trace(r: Option<&RunRecord>) -> Option<&Trace> {
    r.filter(|r| r.completed()).and_then(|r| r.trace())
}

/// The chattering index: total variation of tau1 + tau2 per second after 2 s (N m/s).
pub fn chattering(t: &Trace) -> f64 {
    torque_variation_rate(t, 0, 2.0) + torque_variation_rate(t, 1, 2.0)
}

/// RMS(F - F_hat)/RMS(F) over 10-20 s, per joint: how well the fuzzy
/// estimate follows the friction once the transient is over.
pub fn friction_ratios(t: &Trace) -> (f64, f64) {
    (
        friction_error_ratio(t, 0, 10.0),
        friction_error_ratio(t, 1, 10.0),
    )
}

/// (RMS of the worse joint's error after 2 s, peak abs(tau)) of a trace.
pub fn error_and_peak_torque(t: &Trace) -> (f64, f64) {
    let after =
        |i: usize| armctl::metrics::rms(t.rows().filter(|x| x.t() >= 2.0).map(|x| x.error(i)));
    (after(0).max(after(1)), peak_torque(t))
}

/// The rate of the fuzzy weights' gradient law in the run's controller
/// (0: the FLS is not trained); None for a rejected run.
fn fls_rate(r: &RunRecord) -> Option<f64> {
    let scenario = r.scenario()?;
    crate::scenarios::faftpc_parameters(scenario)
        .ok()
        .map(|p| p.friction_learning.rate())
}

/// The largest abs(tau) of either joint over the trace (N m).
pub fn peak_torque(t: &Trace) -> f64 {
    t.rows()
        .map(|x| x.tau(0).abs().max(x.tau(1).abs()))
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_runs_no_claim_is_reproduced_and_each_says_why() {
        let col = DesignColumn {
            title: "printed, 1 ms".into(),
            design: Design::Printed,
            period: 1e-3,
            true_velocity: false,
        };
        for v in evaluate_claims(&[], &col) {
            assert!(!v.holds(), "{v:?}");
            assert!(
                v.evidence.contains("not run") || v.reproduced.is_none(),
                "{v:?}"
            );
        }
    }
}
