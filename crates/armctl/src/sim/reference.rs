//! Reference trajectories with analytic derivatives up to the jerk.

use crate::control::ReferenceSample;
use crate::elementary::sin_cos;
use crate::error::{require_finite, Error, Result};
use crate::Vector2;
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

/// A reference trajectory for both joints.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// The paper's Eq. 43:
    /// qd1 = 0.2 sin(pi t/2) + 0.2 sin(pi t),
    /// qd2 = -0.2 cos(0.5 t - 0.2) + 0.2 cos(0.7 t).
    Paper,
    /// A constant set point (rad).
    Hold([f64; 2]),
    /// A sum of sines per joint.
    Sines([SineSum; 2]),
}

/// A reference sampled once at the control instants of a run, to be shared
/// by runs with the same reference, duration and control period (the runs
/// of a sweep): made by [`super::Simulation::sampled_reference`], used by
/// [`super::Simulation::with_sampled_reference`]. The same values bit for
/// bit, without the four sine evaluations per sample that
/// [`Reference::Paper`] costs.
#[derive(Debug, Clone)]
pub struct SampledReference(Arc<ReferenceTable>);

impl SampledReference {
    /// `source` at the control instants of a run with these settings.
    pub(crate) fn new(source: &Reference, settings: &super::SimSettings) -> Self {
        Self(Arc::new(ReferenceTable::new(source, settings)))
    }

    /// The table, if it holds every sample a run of `reference` with these
    /// settings asks for.
    pub(crate) fn table_for(
        &self,
        reference: &Reference,
        settings: &super::SimSettings,
    ) -> Option<&ReferenceTable> {
        self.0.covers(reference, settings).then_some(&*self.0)
    }
}

/// A reference evaluated once at the control instants of a run and looked
/// up by sample index.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ReferenceTable {
    source: Reference,
    settings: (f64, f64),
    clock: super::SampleClock,
    samples: Vec<ReferenceSample>,
}

impl ReferenceTable {
    /// `source` at the control instants of a run with these settings.
    pub(crate) fn new(source: &Reference, settings: &super::SimSettings) -> Self {
        let clock = settings.clock();
        let samples = (0..=settings.samples())
            .map(|k| source.sample(clock.time(k)))
            .collect();
        Self {
            source: source.clone(),
            settings: (settings.duration, settings.control_period),
            clock,
            samples,
        }
    }

    /// Whether the table holds every sample a run of `reference` with these
    /// settings asks for.
    pub(crate) fn covers(&self, reference: &Reference, settings: &super::SimSettings) -> bool {
        self.settings == (settings.duration, settings.control_period) && self.source == *reference
    }

    /// The reference at control sample k, at time t (s): the table's entry
    /// when it has that instant, else evaluated.
    #[inline]
    pub(crate) fn sample_at(&self, k: usize, t: f64) -> ReferenceSample {
        if k < self.samples.len() && self.clock.time(k) == t {
            return self.samples[k];
        }
        self.source.sample(t)
    }
}

impl Reference {
    /// Eq. 43 written as sums of sines (cos x = sin(x + pi/2)).
    pub fn paper_sines() -> [SineSum; 2] {
        use std::f64::consts::{FRAC_PI_2, PI};
        let term = |amplitude, frequency, phase| SineTerm {
            amplitude,
            frequency,
            phase,
        };
        [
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

    /// Validates the numbers (fields named as in a `[reference]` table,
    /// e.g. `joint1.offset`).
    pub fn validate(&self) -> Result<()> {
        match self {
            Reference::Paper => Ok(()),
            Reference::Hold(q) => {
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
                j[0].validate().map_err(|e| e.within("joint1"))?;
                j[1].validate().map_err(|e| e.within("joint2"))
            }
        }
    }

    /// The reference and its derivatives at t (s).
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
                    q: Vector2::new(0.2 * s1 + 0.2 * s2, -0.2 * c3 + 0.2 * c4),
                    v: Vector2::new(0.2 * w1 * c1 + 0.2 * w2 * c2, 0.2 * w3 * s3 - 0.2 * w4 * s4),
                    a: Vector2::new(
                        -0.2 * w1 * w1 * s1 - 0.2 * w2 * w2 * s2,
                        0.2 * w3 * w3 * c3 - 0.2 * w4 * w4 * c4,
                    ),
                    jerk: Vector2::new(
                        -0.2 * w1.powi(3) * c1 - 0.2 * w2.powi(3) * c2,
                        -0.2 * w3.powi(3) * s3 + 0.2 * w4.powi(3) * s4,
                    ),
                }
            }
            Reference::Hold(q) => ReferenceSample {
                q: Vector2::from(*q),
                ..ReferenceSample::default()
            },
            Reference::Sines(joints) => {
                let a = joints[0].eval(t);
                let b = joints[1].eval(t);
                ReferenceSample {
                    q: Vector2::new(a[0], b[0]),
                    v: Vector2::new(a[1], b[1]),
                    a: Vector2::new(a[2], b[2]),
                    jerk: Vector2::new(a[3], b[3]),
                }
            }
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
            let table = ReferenceTable::new(&source, &settings);
            assert!(table.covers(&source, &settings));
            for k in 0..=settings.samples() {
                let t = clock.time(k);
                assert_eq!(table.sample_at(k, t), source.sample(t), "k = {k}");
            }
            // Past the end, between samples, or a wrong index: evaluated.
            for (k, t) in [(2001, 2.001), (5, 0.0051), (7, 0.5)] {
                assert_eq!(table.sample_at(k, t), source.sample(t));
            }
            // Another period, duration or reference is not covered.
            let other = crate::sim::SimSettings {
                control_period: 5e-4,
                ..settings
            };
            assert!(!table.covers(&source, &other));
            let longer = crate::sim::SimSettings {
                duration: 3.0,
                ..settings
            };
            assert!(!table.covers(&source, &longer));
            assert!(!table.covers(&Reference::Hold([0.1, 0.2]), &settings));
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
