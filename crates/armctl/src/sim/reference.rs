//! Reference trajectories with analytic derivatives up to the jerk.

use crate::control::ReferenceSample;
use crate::elementary::sin_cos;
use crate::error::{require_finite, Error, Result};
use crate::{JointDim, JointStorage, JointVector, U2};
use nalgebra::{DefaultAllocator, U1};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The largest angle a reference may reach (rad), as for `plant.q0`.
pub const MAX_ANGLE: f64 = 100.0;
/// The largest angular frequency of a sine term (rad/s): its jerk,
/// A w^3 <= 1e2 x 1e18, stays finite.
pub const MAX_FREQUENCY: f64 = 1e6;

/// One term `amplitude * sin(frequency * t + phase)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineTerm {
    /// rad.
    pub amplitude: f64,
    /// rad/s.
    pub frequency: f64,
    /// rad.
    pub phase: f64,
}

/// `offset + sum_k A_k sin(w_k t + phi_k)` for one joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SineSum {
    /// Constant offset (rad).
    #[serde(default)]
    pub offset: f64,
    /// The sine terms.
    #[serde(default)]
    pub terms: Vec<SineTerm>,
}

impl SineSum {
    /// (position, velocity, acceleration, jerk) at t.
    #[inline]
    fn eval(&self, t: f64) -> [f64; 4] {
        let mut out = [self.offset, 0.0, 0.0, 0.0];
        for term in &self.terms {
            let w = term.frequency;
            let (s, c) = sin_cos(w * t + term.phase);
            let a = term.amplitude;
            out[0] += a * s;
            out[1] += a * w * c;
            out[2] -= a * w * w * s;
            out[3] -= a * w * w * w * c;
        }
        out
    }

    fn validate(&self) -> Result<()> {
        require_finite("offset", self.offset)?;
        let mut reach = self.offset.abs();
        for (k, term) in self.terms.iter().enumerate() {
            require_finite(&format!("terms[{k}].amplitude"), term.amplitude)?;
            require_finite(&format!("terms[{k}].frequency"), term.frequency)?;
            require_finite(&format!("terms[{k}].phase"), term.phase)?;
            if term.frequency.abs() > MAX_FREQUENCY {
                return Err(Error::invalid(
                    format!("terms[{k}].frequency"),
                    term.frequency,
                    format!("must be at most {MAX_FREQUENCY:e} rad/s in magnitude"),
                ));
            }
            reach += term.amplitude.abs();
        }
        if reach > MAX_ANGLE {
            // Named by its largest part: the offset or the largest amplitude.
            let (field, value) = self
                .terms
                .iter()
                .enumerate()
                .map(|(k, t)| (format!("terms[{k}].amplitude"), t.amplitude))
                .fold(("offset".to_string(), self.offset), |best, next| {
                    if next.1.abs() > best.1.abs() {
                        next
                    } else {
                        best
                    }
                });
            return Err(Error::invalid(
                field,
                value,
                format!(
                    "abs(offset) + the amplitudes = {reach:e} rad; the reference must stay within {MAX_ANGLE} rad"
                ),
            ));
        }
        Ok(())
    }
}

/// A smooth point-to-point move of every joint: from `from` to `to` (rad)
/// along the quintic q(t) = from + (to - from) (10 u^3 - 15 u^4 + 6 u^5),
/// u = (t - start) / duration clamped to [0, 1], which starts and ends at
/// rest with zero acceleration (the jerk jumps to 60 (to - from) /
/// duration^3 at the start and from it at the end).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuinticMove {
    /// Start position per joint (rad).
    pub from: Vec<f64>,
    /// End position per joint (rad).
    pub to: Vec<f64>,
    /// When the move starts (s): the reference holds `from` until then.
    #[serde(default)]
    pub start: f64,
    /// How long it takes (s, > 0).
    pub duration: f64,
}

impl QuinticMove {
    /// Joint i's (position, velocity, acceleration, jerk) at t.
    #[inline]
    fn eval(&self, i: usize, t: f64) -> [f64; 4] {
        let (a, d, big_t) = (self.from[i], self.to[i] - self.from[i], self.duration);
        let u = (t - self.start) / big_t;
        if u <= 0.0 {
            return [a, 0.0, 0.0, 0.0];
        }
        if u >= 1.0 {
            return [self.to[i], 0.0, 0.0, 0.0];
        }
        let (u2, u3) = (u * u, u * u * u);
        [
            a + d * u3 * (10.0 - 15.0 * u + 6.0 * u2),
            d / big_t * 30.0 * u2 * (1.0 - 2.0 * u + u2),
            d / (big_t * big_t) * 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2),
            d / (big_t * big_t * big_t) * 60.0 * (1.0 - 6.0 * u + 6.0 * u2),
        ]
    }
}

/// A reference trajectory, one value per joint.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// The paper's Eq. 43 (two joints):
    /// qd1 = 0.2 sin(pi t/2) + 0.2 sin(pi t),
    /// qd2 = -0.2 cos(0.5 t - 0.2) + 0.2 cos(0.7 t).
    Paper,
    /// A constant set point per joint (rad).
    Hold(Vec<f64>),
    /// A sum of sines per joint.
    Sines(Vec<SineSum>),
    /// A smooth point-to-point move.
    Quintic(QuinticMove),
}

/// A reference sampled once at the control instants of a run, to be shared
/// by runs with the same arm, reference, duration and control period (the
/// runs of a sweep): made by [`super::Simulation::sampled_reference`], used
/// by [`super::Simulation::with_sampled_reference`]. The same values bit for
/// bit, without the four sine evaluations per sample that
/// [`Reference::Paper`] costs.
#[derive(Debug, Clone)]
pub struct SampledReference(Arc<ReferenceTable>);

impl SampledReference {
    /// `source` at the control instants of a run with these settings.
    pub(crate) fn new<D: JointDim>(
        source: &Reference,
        settings: &super::SimSettings,
        joints: D,
    ) -> Self
    where
        DefaultAllocator: JointStorage<D>,
    {
        Self(Arc::new(ReferenceTable::new(source, settings, joints)))
    }

    /// The table, if it holds every sample a run of `reference` with these
    /// settings asks for.
    pub(crate) fn table_for(
        &self,
        reference: &Reference,
        settings: &super::SimSettings,
        joints: usize,
    ) -> Option<&ReferenceTable> {
        self.0
            .covers(reference, settings, joints)
            .then_some(&*self.0)
    }
}

/// A reference evaluated once at the control instants of a run and looked
/// up by sample index: per sample, q, v, a and jerk of every joint.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ReferenceTable {
    source: Reference,
    joints: usize,
    settings: (f64, f64),
    clock: super::SampleClock,
    values: Vec<f64>,
}

impl ReferenceTable {
    /// `source` at the control instants of a run with these settings.
    pub(crate) fn new<D: JointDim>(
        source: &Reference,
        settings: &super::SimSettings,
        joints: D,
    ) -> Self
    where
        DefaultAllocator: JointStorage<D>,
    {
        let clock = settings.clock();
        let n = joints.value();
        let mut values = Vec::with_capacity((settings.samples() + 1) * 4 * n);
        for k in 0..=settings.samples() {
            let r = source.sample_for(clock.time(k), joints);
            for x in [&r.q, &r.v, &r.a, &r.jerk] {
                values.extend_from_slice(x.as_slice());
            }
        }
        Self {
            source: source.clone(),
            joints: n,
            settings: (settings.duration, settings.control_period),
            clock,
            values,
        }
    }

    /// Whether the table holds every sample a run of `reference` with these
    /// settings asks for.
    pub(crate) fn covers(
        &self,
        reference: &Reference,
        settings: &super::SimSettings,
        joints: usize,
    ) -> bool {
        self.settings == (settings.duration, settings.control_period)
            && self.joints == joints
            && self.source == *reference
    }

    /// The reference at control sample k, at time t (s): the table's entry
    /// when it has that instant, else evaluated.
    #[inline]
    pub(crate) fn sample_at<D: JointDim>(&self, k: usize, t: f64, joints: D) -> ReferenceSample<D>
    where
        DefaultAllocator: JointStorage<D>,
    {
        let n = self.joints;
        let w = 4 * n;
        if (k + 1) * w <= self.values.len() && self.clock.time(k) == t {
            let row = &self.values[k * w..(k + 1) * w];
            let v = |i: usize| {
                JointVector::<D>::from_iterator_generic(
                    joints,
                    U1,
                    row[i * n..(i + 1) * n].iter().copied(),
                )
            };
            return ReferenceSample {
                q: v(0),
                v: v(1),
                a: v(2),
                jerk: v(3),
            };
        }
        self.source.sample_for(t, joints)
    }
}

impl Reference {
    /// Eq. 43 written as sums of sines (cos x = sin(x + pi/2)).
    pub fn paper_sines() -> Vec<SineSum> {
        use std::f64::consts::{FRAC_PI_2, PI};
        let term = |amplitude, frequency, phase| SineTerm {
            amplitude,
            frequency,
            phase,
        };
        vec![
            SineSum {
                offset: 0.0,
                terms: vec![term(0.2, PI / 2.0, 0.0), term(0.2, PI, 0.0)],
            },
            SineSum {
                offset: 0.0,
                terms: vec![term(-0.2, 0.5, -0.2 + FRAC_PI_2), term(0.2, 0.7, FRAC_PI_2)],
            },
        ]
    }

    /// Validates the numbers for an arm of `joints` joints (fields named
    /// as in a `[reference]` table, e.g. `joint[0].offset`).
    pub fn validate(&self, joints: usize) -> Result<()> {
        let per_joint = |key: &str, found: usize| -> Result<()> {
            if found != joints {
                return Err(Error::invalid(
                    key,
                    format!("{found} given"),
                    format!("must have exactly one per joint: {joints}"),
                ));
            }
            Ok(())
        };
        let angle = |key: String, x: f64| -> Result<()> {
            if !(x.is_finite() && x.abs() <= MAX_ANGLE) {
                return Err(Error::invalid(
                    key,
                    x,
                    format!("must be a finite angle with abs(q) <= {MAX_ANGLE} rad"),
                ));
            }
            Ok(())
        };
        match self {
            Reference::Paper => {
                if joints != 2 {
                    return Err(Error::invalid(
                        "kind",
                        "paper",
                        format!(
                            "the paper's reference (Eq. 43) is for two joints; this arm has {joints}: use \"hold\", \"sines\" or \"quintic\""
                        ),
                    ));
                }
                Ok(())
            }
            Reference::Hold(q) => {
                per_joint("q", q.len())?;
                for (i, x) in q.iter().enumerate() {
                    if !(x.is_finite() && x.abs() <= MAX_ANGLE) {
                        return Err(Error::invalid(
                            format!("q[{i}]"),
                            x,
                            format!("must be a finite angle with abs(q) <= {MAX_ANGLE} rad"),
                        ));
                    }
                }
                Ok(())
            }
            Reference::Sines(j) => {
                per_joint("joint", j.len())?;
                for (i, sum) in j.iter().enumerate() {
                    sum.validate()
                        .map_err(|e| e.within(&format!("joint[{i}]")))?;
                }
                Ok(())
            }
            Reference::Quintic(m) => {
                per_joint("from", m.from.len())?;
                per_joint("to", m.to.len())?;
                for (i, x) in m.from.iter().enumerate() {
                    angle(format!("from[{i}]"), *x)?;
                }
                for (i, x) in m.to.iter().enumerate() {
                    angle(format!("to[{i}]"), *x)?;
                }
                // Before t = 0 the move would be under way at the start:
                // the run would begin off `from`, not at rest.
                if !(m.start.is_finite() && m.start >= 0.0) {
                    return Err(Error::invalid(
                        "start",
                        m.start,
                        "must be a finite time >= 0 (s)",
                    ));
                }
                if !(m.duration.is_finite() && m.duration > 0.0) {
                    return Err(Error::invalid(
                        "duration",
                        m.duration,
                        "must be a finite time > 0 (s)",
                    ));
                }
                Ok(())
            }
        }
    }

    /// The reference and its derivatives at t (s), for an arm of `joints`
    /// joints (which [`Self::validate`] has accepted).
    pub fn sample_for<D: JointDim>(&self, t: f64, joints: D) -> ReferenceSample<D>
    where
        DefaultAllocator: JointStorage<D>,
    {
        let per_joint = |f: &dyn Fn(usize) -> [f64; 4]| {
            let mut r = ReferenceSample::zeros(joints);
            for i in 0..joints.value() {
                let [q, v, a, j] = f(i);
                r.q[i] = q;
                r.v[i] = v;
                r.a[i] = a;
                r.jerk[i] = j;
            }
            r
        };
        match self {
            Reference::Paper => {
                let p = self.sample(t);
                let v = |x: crate::Vector2| {
                    JointVector::<D>::from_iterator_generic(joints, U1, x.iter().copied())
                };
                ReferenceSample {
                    q: v(p.q),
                    v: v(p.v),
                    a: v(p.a),
                    jerk: v(p.jerk),
                }
            }
            Reference::Hold(q) => per_joint(&|i| [q[i], 0.0, 0.0, 0.0]),
            Reference::Sines(joint) => per_joint(&|i| joint[i].eval(t)),
            Reference::Quintic(m) => per_joint(&|i| m.eval(i, t)),
        }
    }

    /// The reference and its derivatives at t (s) for the two-link arm.
    pub fn sample(&self, t: f64) -> ReferenceSample {
        match self {
            Reference::Paper => {
                use std::f64::consts::PI;
                let (w1, w2) = (PI / 2.0, PI);
                let (s1, c1) = sin_cos(w1 * t);
                let (s2, c2) = sin_cos(w2 * t);
                let (w3, w4) = (0.5, 0.7);
                let (s3, c3) = sin_cos(w3 * t - 0.2);
                let (s4, c4) = sin_cos(w4 * t);
                ReferenceSample {
                    q: crate::Vector2::new(0.2 * s1 + 0.2 * s2, -0.2 * c3 + 0.2 * c4),
                    v: crate::Vector2::new(
                        0.2 * w1 * c1 + 0.2 * w2 * c2,
                        0.2 * w3 * s3 - 0.2 * w4 * s4,
                    ),
                    a: crate::Vector2::new(
                        -0.2 * w1 * w1 * s1 - 0.2 * w2 * w2 * s2,
                        0.2 * w3 * w3 * c3 - 0.2 * w4 * w4 * c4,
                    ),
                    jerk: crate::Vector2::new(
                        -0.2 * w1.powi(3) * c1 - 0.2 * w2.powi(3) * c2,
                        -0.2 * w3.powi(3) * s3 + 0.2 * w4.powi(3) * s4,
                    ),
                }
            }
            _ => self.sample_for(t, U2),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_reference_derivatives_are_consistent() {
        let r = Reference::Paper;
        let h = 1e-5;
        for k in 0..50 {
            let t = 0.37 * k as f64;
            let (m, p, c) = (r.sample(t - h), r.sample(t + h), r.sample(t));
            assert!(((p.q - m.q) / (2.0 * h) - c.v).norm() < 1e-8);
            assert!(((p.v - m.v) / (2.0 * h) - c.a).norm() < 1e-8);
            assert!(((p.a - m.a) / (2.0 * h) - c.jerk).norm() < 1e-7);
        }
        let s0 = r.sample(0.0);
        assert!((s0.q[0]).abs() < 1e-15);
        assert!((s0.q[1] - (-0.2 * (-0.2f64).cos() + 0.2)).abs() < 1e-15);
    }

    #[test]
    fn sine_sum_form_of_eq43_equals_the_closed_form() {
        let sines = Reference::Sines(Reference::paper_sines());
        for k in 0..100 {
            let t = 0.213 * k as f64;
            let (a, b) = (sines.sample(t), Reference::Paper.sample(t));
            assert!((a.q - b.q).norm() < 1e-14);
            assert!((a.v - b.v).norm() < 1e-14);
            assert!((a.a - b.a).norm() < 1e-13);
            assert!((a.jerk - b.jerk).norm() < 1e-13);
        }
    }

    #[test]
    fn a_table_gives_the_samples_bit_for_bit_and_falls_back_elsewhere() {
        let settings = crate::sim::SimSettings {
            duration: 2.0,
            control_period: 1e-3,
            ..Default::default()
        };
        let clock = settings.clock();
        for source in [Reference::Paper, Reference::Sines(Reference::paper_sines())] {
            let table = ReferenceTable::new(&source, &settings, U2);
            assert!(table.covers(&source, &settings, 2));
            assert!(!table.covers(&source, &settings, 3));
            for k in 0..=settings.samples() {
                let t = clock.time(k);
                assert_eq!(table.sample_at(k, t, U2), source.sample(t), "k = {k}");
            }
            // Past the end, between samples, or a wrong index: evaluated.
            for (k, t) in [(2001, 2.001), (5, 0.0051), (7, 0.5)] {
                assert_eq!(table.sample_at(k, t, U2), source.sample(t));
            }
            // Another period, duration or reference is not covered.
            let other = crate::sim::SimSettings {
                control_period: 5e-4,
                ..settings
            };
            assert!(!table.covers(&source, &other, 2));
            let longer = crate::sim::SimSettings {
                duration: 3.0,
                ..settings
            };
            assert!(!table.covers(&source, &longer, 2));
            assert!(!table.covers(&Reference::Hold(vec![0.1, 0.2]), &settings, 2));
        }
    }

    #[test]
    fn paper_reference_peaks() {
        // Peak velocity about 0.94 rad/s and jerk about 7 rad/s^3 (NOTES).
        let (mut vmax, mut jmax) = (0.0f64, 0.0f64);
        for k in 0..200_000 {
            let s = Reference::Paper.sample(k as f64 * 1e-4);
            vmax = vmax.max(s.v.amax());
            jmax = jmax.max(s.jerk.amax());
        }
        assert!((0.9..1.0).contains(&vmax), "{vmax}");
        assert!((6.5..7.5).contains(&jmax), "{jmax}");
    }
}

#[cfg(test)]
mod quintic_tests {
    use super::*;

    #[test]
    fn a_quintic_move_is_smooth_and_its_derivatives_are_consistent() {
        let m = QuinticMove {
            from: vec![0.1, -0.5, 2.0],
            to: vec![1.1, 0.5, 2.0],
            start: 0.5,
            duration: 2.0,
        };
        let r = Reference::Quintic(m.clone());
        r.validate(3).unwrap();
        let n = nalgebra::Dyn(3);
        let h = 1e-6;
        for k in 0..300 {
            let t = 0.01 * k as f64 + 0.003;
            let (a, b, c) = (
                r.sample_for(t - h, n),
                r.sample_for(t + h, n),
                r.sample_for(t, n),
            );
            assert!(((&b.q - &a.q) / (2.0 * h) - &c.v).amax() < 1e-7, "t = {t}");
            assert!(((&b.v - &a.v) / (2.0 * h) - &c.a).amax() < 1e-6, "t = {t}");
            assert!(
                ((&b.a - &a.a) / (2.0 * h) - &c.jerk).amax() < 1e-5,
                "t = {t}"
            );
        }
        // At rest before and after, at the midpoint half way with the peak
        // speed 15/8 (to - from) / duration.
        let before = r.sample_for(0.0, n);
        assert_eq!(before.q.as_slice(), &[0.1, -0.5, 2.0]);
        assert_eq!(before.v.amax(), 0.0);
        let after = r.sample_for(10.0, n);
        assert_eq!(after.q.as_slice(), &[1.1, 0.5, 2.0]);
        assert_eq!(after.a.amax(), 0.0);
        let mid = r.sample_for(1.5, n);
        assert!((mid.q[0] - 0.6).abs() < 1e-15 && mid.q[2] == 2.0);
        assert!((mid.v[0] - 15.0 / 8.0 * 1.0 / 2.0).abs() < 1e-14);
        assert!(mid.a[0].abs() < 1e-14);
        // Lengths and values are checked against the arm.
        for (bad, needle) in [
            (
                QuinticMove {
                    from: vec![0.0; 2],
                    ..m.clone()
                },
                "from",
            ),
            (
                QuinticMove {
                    duration: 0.0,
                    ..m.clone()
                },
                "duration",
            ),
            (
                QuinticMove {
                    to: vec![0.0, 0.0, 1e3],
                    ..m.clone()
                },
                "to[2]",
            ),
        ] {
            let e = Reference::Quintic(bad).validate(3).unwrap_err().to_string();
            assert!(e.contains(needle), "{e}");
        }
        let e = Reference::Paper.validate(7).unwrap_err().to_string();
        assert!(e.contains("two joints") && e.contains("7"), "{e}");
        let e = Reference::Hold(vec![0.0; 2])
            .validate(7)
            .unwrap_err()
            .to_string();
        assert!(e.contains("exactly one per joint: 7"), "{e}");
    }
}
