//! The trace of a run: one row per control sample, plotting kept apart.

use super::{ArmWithFriction, PlantState};
use crate::control::{ControlOutput, Measurement, ReferenceSample};
use crate::Vector2;
use std::io::Write;

/// Everything logged at one control sample. Signals a run does not have
/// (no velocity sensor, no estimate, no performance bound) are NaN.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// Time (s).
    pub t: f64,
    /// True positions (rad).
    pub q: [f64; 2],
    /// True velocities (rad/s).
    pub v: [f64; 2],
    /// Reference position (rad).
    pub qd: [f64; 2],
    /// Reference velocity (rad/s).
    pub vd: [f64; 2],
    /// Measured positions (rad).
    pub q_meas: [f64; 2],
    /// Measured velocities (rad/s).
    pub v_meas: [f64; 2],
    /// The controller's velocity estimate (rad/s).
    pub v_est: [f64; 2],
    /// Applied torque, held until the next sample (N m).
    pub tau: [f64; 2],
    /// True friction torque (N m).
    pub friction: [f64; 2],
    /// The controller's friction estimate (N m).
    pub friction_est: [f64; 2],
    /// The controller's prescribed performance bound sigma(t) (rad; see
    /// [`crate::control::Controller::performance_bound`]).
    pub sigma: f64,
    /// LuGre bristle deflection (rad).
    pub bristle: [f64; 2],
    /// Mechanical energy (J); NaN when the loop was told not to compute it
    /// (`SimSettings::mechanical_energy`).
    pub energy: f64,
    /// Work done against friction since t = 0 (J).
    pub friction_work: f64,
    /// Work done by the actuator since t = 0 (J).
    pub input_work: f64,
}

fn arr(v: Option<Vector2>) -> [f64; 2] {
    v.map(|v| [v[0], v[1]]).unwrap_or([f64::NAN; 2])
}

impl TraceRow {
    /// Assembles a row from the loop's values at one sample, with the
    /// mechanical energy and `sigma` left NaN: the loop fills them in when
    /// it has them (the energy costs a second evaluation of the arm's
    /// trigonometry, `sigma` comes from the controller).
    pub(crate) fn new(
        t: f64,
        y: &PlantState,
        r: &ReferenceSample,
        m: &Measurement,
        out: &ControlOutput,
        tau: &Vector2,
        system: &ArmWithFriction,
    ) -> Self {
        let f = system.friction_torque(y);
        Self {
            t,
            q: [y[0], y[1]],
            v: [y[2], y[3]],
            qd: [r.q[0], r.q[1]],
            vd: [r.v[0], r.v[1]],
            q_meas: [m.q[0], m.q[1]],
            v_meas: arr(m.v),
            v_est: arr(out.velocity_estimate),
            tau: [tau[0], tau[1]],
            friction: [f[0], f[1]],
            friction_est: arr(out.friction_estimate),
            sigma: f64::NAN,
            bristle: [y[4], y[5]],
            energy: f64::NAN,
            friction_work: y[6],
            input_work: y[7],
        }
    }

    /// Tracking error q_d - q of joint i (rad).
    pub fn error(&self, i: usize) -> f64 {
        self.qd[i] - self.q[i]
    }
}

/// The column names of `trajectory.csv`, in order.
const CSV_HEADER: &str = "t,q1,q2,v1,v2,qd1,qd2,vd1,vd2,e1,e2,q_meas1,q_meas2,v_meas1,v_meas2,v_est1,v_est2,tau1,tau2,friction1,friction2,friction_est1,friction_est2,sigma,z1,z2,energy,friction_work,input_work";

/// A run's samples.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    rows: Vec<TraceRow>,
}

impl Trace {
    /// An empty trace with room for `n` rows.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            rows: Vec::with_capacity(n),
        }
    }

    /// Appends a row.
    pub fn push(&mut self, row: TraceRow) {
        self.rows.push(row);
    }

    /// The rows.
    pub fn rows(&self) -> &[TraceRow] {
        &self.rows
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Time of the last row (0 if empty).
    pub fn last_time(&self) -> f64 {
        self.rows.last().map(|r| r.t).unwrap_or(0.0)
    }

    /// Writes the CSV: a header of the column names (`t,q1,q2,v1,...`), then
    /// a line per row; floats in Rust's shortest round-trip form, so the file
    /// reads back to the same bits.
    pub fn write_csv<W: Write>(&self, mut w: W) -> std::io::Result<()> {
        writeln!(w, "{CSV_HEADER}")?;
        for r in &self.rows {
            let vals = [
                r.t,
                r.q[0],
                r.q[1],
                r.v[0],
                r.v[1],
                r.qd[0],
                r.qd[1],
                r.vd[0],
                r.vd[1],
                r.error(0),
                r.error(1),
                r.q_meas[0],
                r.q_meas[1],
                r.v_meas[0],
                r.v_meas[1],
                r.v_est[0],
                r.v_est[1],
                r.tau[0],
                r.tau[1],
                r.friction[0],
                r.friction[1],
                r.friction_est[0],
                r.friction_est[1],
                r.sigma,
                r.bristle[0],
                r.bristle[1],
                r.energy,
                r.friction_work,
                r.input_work,
            ];
            // zmij prints the shortest string that reads back to the same
            // bits (as `{:?}` does, several times faster), NaN as "NaN".
            let mut buf = zmij::Buffer::new();
            let mut first = true;
            for v in vals {
                if !first {
                    w.write_all(b",")?;
                }
                first = false;
                w.write_all(buf.format(v).as_bytes())?;
            }
            w.write_all(b"\n")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_floats_read_back_to_the_same_bits() {
        let mut t = Trace::with_capacity(1);
        let odd = [
            0.1 + 0.2,
            1e-300,
            -3.0000000000000004,
            123_456_789.123_456_78,
            f64::MIN_POSITIVE,
            2.5e22,
        ];
        let mut row = TraceRow {
            t: odd[0],
            q: [odd[1], odd[2]],
            v: [odd[3], odd[4]],
            qd: [odd[5], 0.0],
            vd: [0.0; 2],
            q_meas: [0.0; 2],
            v_meas: [f64::NAN; 2],
            v_est: [f64::NAN; 2],
            tau: [-0.0, 1.0],
            friction: [0.0; 2],
            friction_est: [f64::NAN; 2],
            sigma: f64::INFINITY,
            bristle: [0.0; 2],
            energy: 0.0,
            friction_work: 0.0,
            input_work: 0.0,
        };
        row.energy = 1.0 / 3.0;
        t.push(row);
        let mut out = Vec::new();
        t.write_csv(&mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let line = text.lines().nth(1).unwrap();
        let cells: Vec<f64> = line.split(',').map(|c| c.parse::<f64>().unwrap()).collect();
        assert_eq!(cells[0].to_bits(), odd[0].to_bits());
        assert_eq!(cells[1].to_bits(), odd[1].to_bits());
        assert_eq!(cells[2].to_bits(), odd[2].to_bits());
        assert_eq!(cells[3].to_bits(), odd[3].to_bits());
        assert_eq!(cells[4].to_bits(), odd[4].to_bits());
        assert_eq!(cells[5].to_bits(), odd[5].to_bits());
        assert!(cells[13].is_nan() && cells[23].is_infinite());
        assert_eq!(cells[26].to_bits(), (1.0f64 / 3.0).to_bits());
    }
}
