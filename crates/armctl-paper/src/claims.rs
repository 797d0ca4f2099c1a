//! The five claims of Section 4, judged on the runs: pure functions of the
//! run records, with the numbers behind each verdict.

use crate::runs::{find, Design, RunRecord};
use crate::scenarios::PaperScenario;
use armctl::metrics::{friction_error_ratio, settling_time, torque_variation_rate};
use armctl::sim::Trace;

/// The claims as the report states them, in order.
pub const CLAIMS: [&str; 5] = [
    "1. q(0) = 0 and 0.2: the tracking errors stay inside +-sigma(t) (Fig. 4)",
    "2. q(0) = 0.5: the bound is breached (Fig. 4)",
    "3. The FLS output follows the friction after a transient (Figs. 6-8)",
    "4. Larger (k1, k2) converge faster (Fig. 9)",
    "5. Larger (k1, k2) chatter more (Fig. 10)",
];

/// Claim 3's criterion: RMS(F - F_hat)/RMS(F) over 10-20 s at most this.
pub const FRICTION_TRACKING_CRITERION: f64 = 0.3;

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
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// Whether the claim holds.
    pub reproduced: bool,
    /// The evidence.
    pub evidence: String,
}

/// The five claims of Section 4 (NOTES), evaluated on one design column
/// (the runs with the observer's velocity).
pub fn evaluate_claims(runs: &[RunRecord], col: &DesignColumn) -> [Verdict; 5] {
    let get = |scenario: PaperScenario| find(runs, col.design, col.period, false, scenario);
    let describe = |r: Option<&RunRecord>| match r {
        None => "not run".to_string(),
        Some(r) => r.status_or_rejection(),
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
            ev.push(format!(
                "{}: max abs(e)/sigma = {ratio:.3} ({})",
                scenario.id(),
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
        let r = get(PaperScenario::Exp1Q0_5);
        let ratio = r.map(|r| r.max_error_over_bound()).unwrap_or(f64::NAN);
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
        Verdict {
            reproduced: ok,
            evidence: format!(
                "{} (criterion <= {FRICTION_TRACKING_CRITERION})",
                ev.join("; ")
            ),
        }
    };
    // Claims 4 and 5 on Experiment 2.
    let mut settle = Vec::new();
    let mut chatter = Vec::new();
    let mut all_ran = true;
    let mut ev_missing = Vec::new();
    for scenario in PaperScenario::EXPERIMENT_2 {
        let r = get(scenario);
        match completed_trace(r) {
            Some(t) => {
                settle.push(settling_time(t, 0, 0.05).max(settling_time(t, 1, 0.05)));
                chatter.push(chattering(t));
            }
            None => {
                all_ran = false;
                ev_missing.push(format!("{}: {}", scenario.id(), describe(r)));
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
        };
        for v in evaluate_claims(&[], &col) {
            assert!(!v.reproduced, "{v:?}");
            assert!(v.evidence.contains("not run"), "{v:?}");
        }
    }
}
