//! Numbers computed from a trace.

use crate::sim::{Trace, TraceRow};
use serde::Serialize;

/// Root mean square of a slice (NaN when empty).
pub fn rms(x: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for v in x {
        s += v * v;
        n += 1;
    }
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

/// Maximum absolute value (0 when empty; NaN if any value is NaN).
pub fn max_abs(x: impl Iterator<Item = f64>) -> f64 {
    let mut m = 0.0f64;
    for v in x {
        if v.is_nan() {
            return f64::NAN;
        }
        m = m.max(v.abs());
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rms_and_max_of_known_signals() {
        // RMS of a sine over whole periods is A / sqrt(2).
        let n = 10_000;
        let x = (0..n).map(|k| 3.0 * (2.0 * std::f64::consts::PI * k as f64 / n as f64).sin());
        assert!((rms(x) - 3.0 / 2f64.sqrt()).abs() < 1e-9);
        assert_eq!(max_abs([1.0, -4.0, 2.0].into_iter()), 4.0);
        assert!(rms(std::iter::empty()).is_nan());
    }
}

/// Settling time of joint `i` (s): the last time |e_i| exceeds `band`
/// (0 if it never does; NaN for an empty trace).
pub fn settling_time(trace: &Trace, i: usize, band: f64) -> f64 {
    if trace.is_empty() {
        return f64::NAN;
    }
    trace
        .rows()
        .rev()
        .find(|r| r.error(i).abs() > band)
        .map(|r| r.t())
        .unwrap_or(0.0)
}

/// Chattering index of joint `i`: total variation of tau per second,
/// sum |tau_{k+1} - tau_k| / (t_end - t_start) (N m/s), over rows with t >= from.
pub fn torque_variation_rate(trace: &Trace, i: usize, from: f64) -> f64 {
    let rows: Vec<_> = trace.rows().filter(|r| r.t() >= from).collect();
    if rows.len() < 2 {
        return f64::NAN;
    }
    let tv: f64 = rows
        .windows(2)
        .map(|w| (w[1].tau(i) - w[0].tau(i)).abs())
        .sum();
    tv / (rows[rows.len() - 1].t() - rows[0].t())
}

/// RMS(friction - estimate) / RMS(friction) of joint `i` over rows with
/// t >= from (NaN where there is no estimate).
pub fn friction_error_ratio(trace: &Trace, i: usize, from: f64) -> f64 {
    let rows: Vec<_> = trace.rows().filter(|r| r.t() >= from).collect();
    let err = rms(rows.iter().map(|r| r.friction(i) - r.friction_est(i)));
    let f = rms(rows.iter().map(|r| r.friction(i)));
    err / f
}

/// RMS of the velocity estimate error of joint `i` over rows with t >= from.
pub fn velocity_estimate_rms(trace: &Trace, i: usize, from: f64) -> f64 {
    rms(trace
        .rows()
        .filter(|r| r.t() >= from)
        .map(|r| r.v_est(i) - r.v(i)))
}

/// The largest |e_i| of a row (NaN errors ignored, as `f64::max` does).
fn largest_error(r: &TraceRow) -> f64 {
    let e = r.error_all();
    e[1..].iter().fold(e[0].abs(), |m, x| m.max(x.abs()))
}

/// max over every joint of |e_i| / sigma, over rows where the controller
/// reported a bound sigma (NaN if it never did).
pub fn max_error_over_bound(trace: &Trace) -> f64 {
    trace
        .rows()
        .filter(|r| r.sigma().is_finite() && r.sigma() > 0.0)
        .map(|r| largest_error(&r) / r.sigma())
        .fold(f64::NAN, f64::max)
}

/// The first time |e_i| > sigma on any joint (None if never).
pub fn first_breach(trace: &Trace) -> Option<f64> {
    trace
        .rows()
        .find(|r| r.sigma().is_finite() && r.error_all().iter().any(|e| e.abs() > r.sigma()))
        .map(|r| r.t())
}

#[cfg(test)]
mod trace_metric_tests {
    use super::*;
    use crate::sim::trace::RowFields;

    fn trace(f: impl Fn(f64) -> (f64, f64)) -> Trace {
        let mut t = Trace::with_capacity(2, 1001);
        for k in 0..=1000 {
            let time = k as f64 * 1e-3;
            let (e, tau) = f(time);
            t.push_fields(RowFields {
                t: time,
                q: [0.0, 0.0],
                v: [0.0; 2],
                qd: [e, 0.0],
                vd: [0.0; 2],
                q_meas: [0.0; 2],
                v_meas: [f64::NAN; 2],
                v_est: [0.0; 2],
                tau: [tau, 0.0],
                friction: [1.0, 1.0],
                friction_est: [0.5, 1.0],
                sigma: 0.5,
                bristle: [0.0; 2],
                energy: 0.0,
                friction_work: 0.0,
                input_work: 0.0,
            });
        }
        t
    }

    #[test]
    fn settling_time_of_a_decaying_error() {
        // e = exp(-5 t): leaves the band 0.05 for good at t = ln(20)/5.
        let tr = trace(|t| ((-5.0 * t).exp(), 0.0));
        let ts = settling_time(&tr, 0, 0.05);
        assert!((ts - 20f64.ln() / 5.0).abs() < 1.5e-3, "{ts}");
        assert_eq!(settling_time(&tr, 1, 0.05), 0.0);
    }

    #[test]
    fn variation_rate_of_a_square_wave_and_a_ramp() {
        // A +-1 square wave switching every 10 ms: 2 per switch, 100 switches/s.
        let sq = trace(|t| {
            (
                0.0,
                if ((t / 0.01 + 1e-9).floor() as i64) % 2 == 0 {
                    1.0
                } else {
                    -1.0
                },
            )
        });
        let r = torque_variation_rate(&sq, 0, 0.0);
        assert!((r - 200.0).abs() < 3.0, "{r}");
        // A ramp 3 t: variation rate 3.
        let ramp = trace(|t| (0.0, 3.0 * t));
        assert!((torque_variation_rate(&ramp, 0, 0.0) - 3.0).abs() < 1e-9);
    }

    #[test]
    fn friction_ratio_and_breach() {
        let tr = trace(|t| (if t > 0.7005 { 0.6 } else { 0.1 }, 0.0));
        assert!((friction_error_ratio(&tr, 0, 0.0) - 0.5).abs() < 1e-12);
        assert_eq!(friction_error_ratio(&tr, 1, 0.0), 0.0);
        assert!((first_breach(&tr).unwrap() - 0.701).abs() < 1e-9);
        assert!((max_error_over_bound(&tr) - 1.2).abs() < 1e-12);
    }
}

/// A lower bound for any static friction map of velocity: RMS(F - m(v)) /
/// RMS(F) of joint `i` over rows with t >= from, where m is the mean of F in
/// each of `bins` equal bins of the true velocity: the best piecewise-constant
/// map fitted to the very data it is scored on.
pub fn best_static_map_ratio(trace: &Trace, i: usize, from: f64, bins: usize) -> f64 {
    let rows: Vec<_> = trace.rows().filter(|r| r.t() >= from).collect();
    if rows.is_empty() || bins == 0 {
        return f64::NAN;
    }
    let lo = rows.iter().map(|r| r.v(i)).fold(f64::INFINITY, f64::min);
    let hi = rows
        .iter()
        .map(|r| r.v(i))
        .fold(f64::NEG_INFINITY, f64::max);
    let width = (hi - lo).max(1e-12) / bins as f64;
    let bin = |v: f64| (((v - lo) / width) as usize).min(bins - 1);
    let mut sum = vec![0.0; bins];
    let mut count = vec![0usize; bins];
    for r in &rows {
        sum[bin(r.v(i))] += r.friction(i);
        count[bin(r.v(i))] += 1;
    }
    let err = rms(rows.iter().map(|r| {
        let b = bin(r.v(i));
        r.friction(i) - sum[b] / count[b] as f64
    }));
    err / rms(rows.iter().map(|r| r.friction(i)))
}

/// The comparison metrics of docs/METRICS.md, per joint where it applies.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Metrics {
    /// Whether the run covered the whole duration.
    pub completed: bool,
    /// Last simulated time (s).
    pub t_end: f64,
    /// RMS of e (rad).
    pub rms: Vec<f64>,
    /// Integral of abs(e) dt (rad s).
    pub iae: Vec<f64>,
    /// Integral of e^2 dt (rad^2 s).
    pub ise: Vec<f64>,
    /// Integral of t abs(e) dt (rad s^2).
    pub itae: Vec<f64>,
    /// max abs(e) for t >= transient (rad).
    pub max_error_after_transient: Vec<f64>,
    /// Last exit of abs(e) from the band sigma_inf (s).
    pub settling_time: Vec<f64>,
    /// Time with abs(e) > sigma(t) on any joint (s), sigma the settings' bound.
    pub time_outside_bound: f64,
    /// max abs(e)/sigma(t) over both joints.
    pub worst_bound_ratio: f64,
    /// Integral of tau_i^2 dt (N^2 m^2 s).
    pub control_energy: Vec<f64>,
    /// max abs(tau) (N m).
    pub peak_torque: Vec<f64>,
    /// Total variation of tau per second, t >= transient (N m/s).
    pub torque_variation: Vec<f64>,
    /// RMS of tau minus its 5 Hz zero-phase low-pass, t >= transient (N m).
    pub torque_ripple: Vec<f64>,
    /// RMS(F - F_hat) (N m), t >= transient; NaN without an estimate.
    pub friction_estimate_rms: Vec<f64>,
    /// RMS(v_est - v) (rad/s), t >= transient; NaN without an estimate.
    pub velocity_estimate_rms: Vec<f64>,
}

/// Settings of [`Metrics::of`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricSettings {
    /// Samples before this time (s) are the transient.
    pub transient: f64,
    /// The settling band (rad).
    pub band: f64,
    /// Low-pass cut-off for the ripple (Hz).
    pub ripple_cutoff: f64,
    /// The prescribed bound every controller is held to (the paper's FTPF
    /// by default), whatever bound the controller itself uses.
    pub bound: crate::performance::PerformanceParameters,
}

impl Default for MetricSettings {
    /// transient = tf = 2 s, band = sigma_inf = 0.05 rad, 5 Hz, the paper's FTPF.
    fn default() -> Self {
        Self {
            transient: 2.0,
            band: 0.05,
            ripple_cutoff: 5.0,
            bound: Default::default(),
        }
    }
}

/// Zero-phase first-order low-pass (forward, then backward):
/// y_k = y_{k-1} + a (x_k - y_{k-1}), a = 1 - exp(-2 pi fc dt), both ways,
/// starting from the first (last) sample. The result has the magnitude
/// response of a second-order filter, 1 / (1 + (f/fc)^2), and no phase lag.
pub fn zero_phase_lowpass(x: &[f64], dt: f64, cutoff: f64) -> Vec<f64> {
    if x.is_empty() {
        return Vec::new();
    }
    let a = 1.0 - (-2.0 * std::f64::consts::PI * cutoff * dt).exp();
    let mut y = x.to_vec();
    for k in 1..y.len() {
        y[k] = y[k - 1] + a * (x[k] - y[k - 1]);
    }
    for k in (0..y.len() - 1).rev() {
        y[k] = y[k + 1] + a * (y[k] - y[k + 1]);
    }
    y
}

impl Metrics {
    /// Computes every metric from the logged samples.
    pub fn of(trace: &Trace, completed: bool, s: &MetricSettings) -> Self {
        let mut acc = MetricsAccumulator::new(trace.joints(), s);
        for r in trace.rows() {
            acc.push(&r);
        }
        acc.finish(completed)
    }

    /// The metric column names of an arm of `joints` joints, in the order
    /// of [`Self::columns`].
    pub fn column_names(joints: usize) -> Vec<String> {
        MetricsAccumulator::new(joints, &MetricSettings::default())
            .finish(false)
            .columns()
            .into_iter()
            .map(|(name, _)| name)
            .collect()
    }

    /// The number of joints.
    pub fn joints(&self) -> usize {
        self.rms.len()
    }

    /// (column name, value) pairs in a fixed order, joints as suffixes 1..n.
    pub fn columns(&self) -> Vec<(String, f64)> {
        let mut out = Vec::new();
        let mut each = |name: &str, v: &[f64]| {
            for (i, x) in v.iter().enumerate() {
                out.push((format!("{name}{}", i + 1), *x));
            }
        };
        each("rms", &self.rms);
        each("iae", &self.iae);
        each("ise", &self.ise);
        each("itae", &self.itae);
        each("max_error_after_transient", &self.max_error_after_transient);
        each("settling_time", &self.settling_time);
        each("control_energy", &self.control_energy);
        each("peak_torque", &self.peak_torque);
        each("torque_variation", &self.torque_variation);
        each("torque_ripple", &self.torque_ripple);
        each("friction_estimate_rms", &self.friction_estimate_rms);
        each("velocity_estimate_rms", &self.velocity_estimate_rms);
        out.push(("time_outside_bound".into(), self.time_outside_bound));
        out.push(("worst_bound_ratio".into(), self.worst_bound_ratio));
        out.push(("t_end".into(), self.t_end));
        out
    }
}

/// [`Metrics`] computed from the rows as they come, in one pass and without
/// keeping the trace (a sweep needs only the numbers): push every row of a
/// run in time order, then [`Self::finish`]. Every sum runs in the order of
/// the definitions above (`rms`, `integrate`, `max_abs`, `settling_time`,
/// `torque_variation_rate`), so the numbers are the same bits as theirs; a
/// test checks that. Only the torque after the transient is kept (for the
/// ripple's zero-phase filter).
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    settings: MetricSettings,
    bound: Option<crate::performance::PerformanceFunction>,
    joints: usize,
    rows: usize,
    first_dt: Option<f64>,
    first_t: Option<f64>,
    last_t: f64,
    // Trapezoid integrals (start as `Iterator::sum` does, at -0).
    iae: Vec<f64>,
    ise: Vec<f64>,
    itae: Vec<f64>,
    energy: Vec<f64>,
    outside: f64,
    rms_sum: Vec<f64>,
    peak: Vec<f64>,
    peak_nan: Vec<bool>,
    settle: Vec<Option<f64>>,
    worst: f64,
    /// t, e, tau and the outside indicator of the previous row (if any).
    prev: Option<(f64, f64)>,
    prev_e: Vec<f64>,
    prev_tau: Vec<f64>,
    // After the transient.
    late: usize,
    late_first_t: f64,
    late_last_t: f64,
    late_max: Vec<f64>,
    late_max_nan: Vec<bool>,
    variation: Vec<f64>,
    friction_sum: Vec<f64>,
    velocity_sum: Vec<f64>,
    tau_late: Vec<Vec<f64>>,
}

impl MetricsAccumulator {
    /// Empty, for an arm of `joints` joints, with the metric settings.
    pub fn new(joints: usize, s: &MetricSettings) -> Self {
        Self {
            settings: *s,
            bound: crate::performance::PerformanceFunction::new(s.bound).ok(),
            joints,
            rows: 0,
            first_dt: None,
            first_t: None,
            last_t: 0.0,
            iae: vec![-0.0; joints],
            ise: vec![-0.0; joints],
            itae: vec![-0.0; joints],
            energy: vec![-0.0; joints],
            outside: -0.0,
            rms_sum: vec![0.0; joints],
            peak: vec![0.0; joints],
            peak_nan: vec![false; joints],
            settle: vec![None; joints],
            worst: f64::NAN,
            prev: None,
            prev_e: vec![0.0; joints],
            prev_tau: vec![0.0; joints],
            late: 0,
            late_first_t: f64::NAN,
            late_last_t: f64::NAN,
            late_max: vec![0.0; joints],
            late_max_nan: vec![false; joints],
            variation: vec![-0.0; joints],
            friction_sum: vec![0.0; joints],
            velocity_sum: vec![0.0; joints],
            tau_late: vec![Vec::new(); joints],
        }
    }

    /// Takes the next row (rows in time order, of this accumulator's joint
    /// count).
    // Joint i indexes several per-joint arrays together.
    #[allow(clippy::needless_range_loop)]
    pub fn push(&mut self, r: &TraceRow) {
        assert_eq!(r.joints(), self.joints, "a row of another arm");
        let s = &self.settings;
        let e = r.error_all();
        let tau = r.tau_all();
        let t = r.t();
        let sg = self.bound.map(|b| b.at(t).value).unwrap_or(f64::NAN);
        let out = if e.iter().any(|x| x.abs() > sg) {
            1.0
        } else {
            0.0
        };
        self.worst = self.worst.max(largest_error(r) / sg);
        for i in 0..self.joints {
            self.rms_sum[i] += e[i] * e[i];
            if e[i].abs() > s.band {
                self.settle[i] = Some(t);
            }
            if tau[i].is_nan() {
                self.peak_nan[i] = true;
            }
            self.peak[i] = self.peak[i].max(tau[i].abs());
        }
        if let Some((pt, pout)) = self.prev {
            let dt = t - pt;
            for i in 0..self.joints {
                let (pe, ptau) = (self.prev_e[i], self.prev_tau[i]);
                self.iae[i] += 0.5 * (pe.abs() + e[i].abs()) * dt;
                self.ise[i] += 0.5 * (pe.powi(2) + e[i].powi(2)) * dt;
                self.itae[i] += 0.5 * (pt * pe.abs() + t * e[i].abs()) * dt;
                self.energy[i] += 0.5 * (ptau.powi(2) + tau[i].powi(2)) * dt;
            }
            self.outside += 0.5 * (pout + out) * dt;
        }
        if self.rows == 1 {
            self.first_dt = self.first_t.map(|t0| t - t0);
        }
        if self.rows == 0 {
            self.first_t = Some(t);
        }
        if t >= s.transient {
            if self.late == 0 {
                self.late_first_t = t;
            }
            for i in 0..self.joints {
                if e[i].is_nan() {
                    self.late_max_nan[i] = true;
                }
                self.late_max[i] = self.late_max[i].max(e[i].abs());
                if self.late > 0 {
                    let last = self.tau_late[i][self.late - 1];
                    self.variation[i] += (tau[i] - last).abs();
                }
                let fe = r.friction(i) - r.friction_est(i);
                self.friction_sum[i] += fe * fe;
                let ve = r.v_est(i) - r.v(i);
                self.velocity_sum[i] += ve * ve;
                self.tau_late[i].push(tau[i]);
            }
            self.late += 1;
            self.late_last_t = t;
        }
        self.prev = Some((t, out));
        self.prev_e.copy_from_slice(e);
        self.prev_tau.copy_from_slice(tau);
        self.rows += 1;
        self.last_t = t;
    }

    /// The metrics of the rows pushed; `completed`: whether the run covered
    /// its whole duration.
    pub fn finish(self, completed: bool) -> Metrics {
        let s = &self.settings;
        let mean_sqrt = |sum: f64, n: usize| {
            if n == 0 {
                f64::NAN
            } else {
                (sum / n as f64).sqrt()
            }
        };
        let dt = self.first_dt.unwrap_or(1.0);
        let ripple = |i: usize| {
            let x = &self.tau_late[i];
            let y = zero_phase_lowpass(x, dt, s.ripple_cutoff);
            rms(x.iter().zip(&y).map(|(a, b)| a - b))
        };
        let per = |f: &dyn Fn(usize) -> f64| (0..self.joints).map(f).collect::<Vec<_>>();
        // `integrate` over fewer than two rows is an empty sum (-0), which
        // is what the accumulators hold then: written as 0 (adding +0
        // changes -0 alone), an integral over no time being 0, not -0.
        let integral = |x: &[f64]| x.iter().map(|x| x + 0.0).collect::<Vec<_>>();
        Metrics {
            completed,
            t_end: self.last_t,
            rms: per(&|i| mean_sqrt(self.rms_sum[i], self.rows)),
            iae: integral(&self.iae),
            ise: integral(&self.ise),
            itae: integral(&self.itae),
            // No sample after the transient (a run that stopped before
            // it): no value, not 0.
            max_error_after_transient: per(&|i| {
                if self.late_max_nan[i] || self.late == 0 {
                    f64::NAN
                } else {
                    self.late_max[i]
                }
            }),
            settling_time: per(&|i| {
                if self.rows == 0 {
                    f64::NAN
                } else {
                    self.settle[i].unwrap_or(0.0)
                }
            }),
            time_outside_bound: self.outside + 0.0,
            worst_bound_ratio: if self.bound.is_some() {
                self.worst
            } else {
                f64::NAN
            },
            control_energy: integral(&self.energy),
            peak_torque: per(&|i| {
                if self.peak_nan[i] {
                    f64::NAN
                } else {
                    self.peak[i]
                }
            }),
            torque_variation: per(&|i| {
                if self.late < 2 {
                    f64::NAN
                } else {
                    self.variation[i] / (self.late_last_t - self.late_first_t)
                }
            }),
            torque_ripple: per(&ripple),
            friction_estimate_rms: per(&|i| mean_sqrt(self.friction_sum[i], self.late)),
            velocity_estimate_rms: per(&|i| mean_sqrt(self.velocity_sum[i], self.late)),
        }
    }
}

#[cfg(test)]
mod full_metric_tests {
    use super::*;
    use crate::sim::trace::RowFields;

    /// Integral by the trapezoid rule over the rows' times.
    /// Over fewer than two rows, 0 (an empty sum is -0 in Rust; + 0 makes
    /// it +0 and changes nothing else).
    fn integrate(rows: &[TraceRow], f: impl Fn(&TraceRow) -> f64) -> f64 {
        rows.windows(2)
            .map(|w| 0.5 * (f(&w[0]) + f(&w[1])) * (w[1].t() - w[0].t()))
            .sum::<f64>()
            + 0.0
    }

    /// The definitions, one pass per metric (the implementation before the
    /// single pass), to check `Metrics::of` against bit for bit.
    fn reference(trace: &Trace, completed: bool, s: &MetricSettings) -> Metrics {
        let rows: Vec<TraceRow> = trace.rows().collect();
        let rows = &rows[..];
        let late: Vec<TraceRow> = rows
            .iter()
            .filter(|r| r.t() >= s.transient)
            .copied()
            .collect();
        let per = |f: &dyn Fn(usize) -> f64| vec![f(0), f(1)];
        let dt = if rows.len() > 1 {
            rows[1].t() - rows[0].t()
        } else {
            1.0
        };
        let ripple = |i: usize| {
            let x: Vec<f64> = late.iter().map(|r| r.tau(i)).collect();
            let y = zero_phase_lowpass(&x, dt, s.ripple_cutoff);
            rms(x.iter().zip(&y).map(|(a, b)| a - b))
        };
        let bound = crate::performance::PerformanceFunction::new(s.bound).ok();
        let sigma = |t: f64| bound.map(|b| b.at(t).value).unwrap_or(f64::NAN);
        let outside = integrate(rows, |r| {
            let sg = sigma(r.t());
            if r.error(0).abs() > sg || r.error(1).abs() > sg {
                1.0
            } else {
                0.0
            }
        });
        let worst = rows
            .iter()
            .map(|r| r.error(0).abs().max(r.error(1).abs()) / sigma(r.t()))
            .fold(f64::NAN, f64::max);
        Metrics {
            completed,
            t_end: trace.last_time(),
            rms: per(&|i| rms(rows.iter().map(|r| r.error(i)))),
            iae: per(&|i| integrate(rows, |r| r.error(i).abs())),
            ise: per(&|i| integrate(rows, |r| r.error(i).powi(2))),
            itae: per(&|i| integrate(rows, |r| r.t() * r.error(i).abs())),
            max_error_after_transient: per(&|i| {
                if late.is_empty() {
                    f64::NAN
                } else {
                    max_abs(late.iter().map(|r| r.error(i)))
                }
            }),
            settling_time: per(&|i| settling_time(trace, i, s.band)),
            time_outside_bound: outside,
            worst_bound_ratio: if bound.is_some() { worst } else { f64::NAN },
            control_energy: per(&|i| integrate(rows, |r| r.tau(i).powi(2))),
            peak_torque: per(&|i| max_abs(rows.iter().map(|r| r.tau(i)))),
            torque_variation: per(&|i| torque_variation_rate(trace, i, s.transient)),
            torque_ripple: per(&ripple),
            friction_estimate_rms: per(&|i| {
                rms(late.iter().map(|r| r.friction(i) - r.friction_est(i)))
            }),
            velocity_estimate_rms: per(&|i| rms(late.iter().map(|r| r.v_est(i) - r.v(i)))),
        }
    }

    fn same_bits(a: &Metrics, b: &Metrics) -> bool {
        a.completed == b.completed
            && a.columns()
                .iter()
                .zip(b.columns())
                .all(|((na, va), (nb, vb))| {
                    na == &nb && (va.to_bits() == vb.to_bits() || (va.is_nan() && vb.is_nan()))
                })
    }

    #[test]
    fn single_pass_equals_the_definitions_bit_for_bit() {
        // An irregular trace (errors, torques, estimates all varying, a
        // breach, a NaN estimate column) and short and empty traces.
        let rows = |n: usize| {
            let mut t = Trace::with_capacity(2, n + 1);
            for k in 0..=n {
                let time = k as f64 * 1e-3;
                let w = (k as f64 * 0.37).sin();
                t.push_fields(RowFields {
                    t: time,
                    q: [0.1 * w, -0.2 * w],
                    v: [w, 0.5 * w * w],
                    qd: [0.3 * (time * 3.0).sin(), 0.01 * w],
                    vd: [0.0; 2],
                    q_meas: [0.0; 2],
                    v_meas: [f64::NAN; 2],
                    v_est: [w + 0.01 * (k % 7) as f64, f64::NAN],
                    tau: [10.0 * w + (k % 13) as f64, -3.0 * w],
                    friction: [w.signum(), 0.4 * w],
                    friction_est: [0.8 * w, f64::NAN],
                    sigma: f64::NAN,
                    bristle: [0.0; 2],
                    energy: 0.0,
                    friction_work: 0.0,
                    input_work: 0.0,
                });
            }
            t
        };
        let settings = [
            MetricSettings::default(),
            MetricSettings {
                transient: 0.0,
                band: 0.2,
                ..MetricSettings::default()
            },
            MetricSettings {
                transient: 100.0,
                ..MetricSettings::default()
            },
        ];
        for n in [3000, 2500, 1, 0] {
            let tr = rows(n);
            for s in &settings {
                for completed in [true, false] {
                    let a = Metrics::of(&tr, completed, s);
                    let b = reference(&tr, completed, s);
                    assert!(same_bits(&a, &b), "n = {n}: {a:?}\nvs {b:?}");
                }
            }
        }
        // A run of one sample (diverged at t = 0) integrated over no time:
        // 0, not the -0 of an empty sum (was -0.0 in summary.json).
        for tr in [rows(0), Trace::with_capacity(2, 0)] {
            let one = Metrics::of(&tr, false, &settings[0]);
            for x in one
                .iae
                .iter()
                .chain(&one.ise)
                .chain(&one.itae)
                .chain(&one.control_energy)
            {
                assert_eq!(x.to_bits(), 0.0f64.to_bits(), "{one:?}");
            }
            assert_eq!(one.time_outside_bound.to_bits(), 0.0f64.to_bits());
        }
        // A run that stopped before the transient has no error after it
        // (NaN, not the 0 of an empty maximum); one that reached it has.
        let stopped = Metrics::of(&rows(3000), false, &settings[2]);
        assert!(stopped.max_error_after_transient.iter().all(|x| x.is_nan()));
        let reached = Metrics::of(&rows(3000), true, &settings[0]);
        assert!(reached.max_error_after_transient.iter().all(|x| *x > 0.0));
        assert!(same_bits(
            &Metrics::of(
                &Trace::with_capacity(2, 0),
                false,
                &MetricSettings::default()
            ),
            &reference(
                &Trace::with_capacity(2, 0),
                false,
                &MetricSettings::default()
            )
        ));
    }

    fn trace(f: impl Fn(f64) -> (f64, f64), n: usize, dt: f64) -> Trace {
        let mut t = Trace::with_capacity(2, n + 1);
        for k in 0..=n {
            let time = k as f64 * dt;
            let (e, tau) = f(time);
            t.push_fields(RowFields {
                t: time,
                q: [0.0; 2],
                v: [0.0; 2],
                qd: [e, 0.0],
                vd: [0.0; 2],
                q_meas: [0.0; 2],
                v_meas: [f64::NAN; 2],
                v_est: [f64::NAN; 2],
                tau: [tau, 0.0],
                friction: [0.0; 2],
                friction_est: [f64::NAN; 2],
                sigma: f64::NAN,
                bristle: [0.0; 2],
                energy: 0.0,
                friction_work: 0.0,
                input_work: 0.0,
            });
        }
        t
    }

    #[test]
    fn integrals_of_known_signals() {
        // e = sin(2 pi t) over 1 s: IAE = 2/pi, ISE = 1/2, RMS = 1/sqrt 2,
        // ITAE = integral t abs(sin 2 pi t) = 1/pi.
        let tr = trace(
            |t| ((2.0 * std::f64::consts::PI * t).sin(), 3.0),
            10_000,
            1e-4,
        );
        let m = Metrics::of(
            &tr,
            true,
            &MetricSettings {
                transient: 0.0,
                ..Default::default()
            },
        );
        assert!(
            (m.iae[0] - 2.0 / std::f64::consts::PI).abs() < 1e-6,
            "{}",
            m.iae[0]
        );
        assert!((m.ise[0] - 0.5).abs() < 1e-6);
        assert!((m.rms[0] - 0.5f64.sqrt()).abs() < 1e-3);
        assert!(
            (m.itae[0] - 1.0 / std::f64::consts::PI).abs() < 1e-6,
            "{}",
            m.itae[0]
        );
        // Constant torque 3 N m: energy 9 N^2 m^2 s, no variation, no ripple.
        assert!((m.control_energy[0] - 9.0).abs() < 1e-9);
        assert_eq!(m.torque_variation[0], 0.0);
        assert!(m.torque_ripple[0] < 1e-12);
        assert!(m.friction_estimate_rms[0].is_nan());
        // Held to the paper's FTPF: e = sin(2 pi t) leaves sigma(t) once sigma < 1.
        assert!(m.worst_bound_ratio > 1.0 && m.time_outside_bound > 0.0);
    }

    #[test]
    fn step_and_ramp() {
        // A unit step of e at t = 0.5 s: IAE = 0.5, settling never (ends outside).
        let tr = trace(|t| (if t >= 0.5 { 1.0 } else { 0.0 }, 0.0), 1000, 1e-3);
        let m = Metrics::of(
            &tr,
            true,
            &MetricSettings {
                transient: 0.0,
                ..Default::default()
            },
        );
        assert!((m.iae[0] - 0.5).abs() < 1e-3);
        assert!((m.settling_time[0] - 1.0).abs() < 1e-12);
        // A ramp e = t: ITAE = 1/3 over 1 s, IAE = 1/2.
        let tr = trace(|t| (t, 0.0), 1000, 1e-3);
        let m = Metrics::of(
            &tr,
            true,
            &MetricSettings {
                transient: 0.0,
                ..Default::default()
            },
        );
        assert!((m.itae[0] - 1.0 / 3.0).abs() < 1e-6 && (m.iae[0] - 0.5).abs() < 1e-9);
    }

    #[test]
    fn ripple_separates_chattering_from_slow_torque() {
        // tau = 10 sin(2 pi 0.5 t) + 1 sin(2 pi 200 t): the 5 Hz low-pass keeps
        // the slow part, so the ripple is about the fast part's RMS 1/sqrt 2.
        let tr = trace(
            |t| {
                let w = 2.0 * std::f64::consts::PI;
                (0.0, 10.0 * (w * 0.5 * t).sin() + (w * 200.0 * t).sin())
            },
            20_000,
            1e-4,
        );
        let m = Metrics::of(
            &tr,
            true,
            &MetricSettings {
                transient: 0.0,
                ..Default::default()
            },
        );
        assert!(
            (m.torque_ripple[0] - 0.5f64.sqrt()).abs() < 0.05,
            "{}",
            m.torque_ripple[0]
        );
    }
}
