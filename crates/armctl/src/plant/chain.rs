//! Rigid-body dynamics of a serial chain of revolute and prismatic joints
//! (an arm read from URDF, see [`SerialChain::from_urdf_file`]).
//!
//! ```text
//! M(q) a + C(q, v) v + G(q) = tau
//! ```
//!
//! Each joint's frame is its URDF child link frame; every vector of joint i
//! is expressed in that frame. With R_i, p_i the pose of frame i in its
//! parent's (the joint origin, then the joint's motion about or along its
//! unit axis s_i):
//!
//! - inverse dynamics, the recursive Newton-Euler algorithm in its
//!   vector form (Featherstone, *Rigid Body Dynamics Algorithms*, 2008,
//!   Sec. 5.3, Table 5.1; Luh, Walker & Paul 1980): outward,
//!   w_i = R_i^T w_(i-1) + s_i qd_i, w'_i = R_i^T w'_(i-1) + (R_i^T w_(i-1)) x s_i qd_i + s_i qdd_i,
//!   a_i = R_i^T (a_(i-1) + w'_(i-1) x p_i + w_(i-1) x (w_(i-1) x p_i)) (+ 2 w_i x s_i qd_i + s_i qdd_i
//!   for a prismatic joint), with a_0 = -g (gravity as a base acceleration);
//!   inward, f_i = m_i a_ci + R_(i+1) f_(i+1),
//!   n_i = I_i w'_i + w_i x I_i w_i + c_i x m_i a_ci + R_(i+1) n_(i+1) + p_(i+1) x R_(i+1) f_(i+1),
//!   tau_i = s_i . n_i (revolute) or s_i . f_i (prismatic);
//! - the mass matrix, the composite-rigid-body algorithm (Featherstone 2008,
//!   Sec. 6.2, Table 6.2): the composite body of joints i..n, moved by a unit
//!   rate of joint i, has momentum (h, l) = (m (s x c), I_c s + c x h) for a
//!   revolute joint or (m s, c x m s) for a prismatic one; carried to each
//!   joint j <= i and projected on its axis, it is M_ji;
//! - the Coriolis matrix from the Christoffel symbols of the first kind,
//!   C_ij = sum_k c_ijk v_k, c_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2,
//!   for which Mdot - 2C is skew-symmetric. Since h(v) = C(q, v) v is a
//!   quadratic form in v, symmetric in the two velocities that c_ijk
//!   multiplies, column j of C is (h(v + t e_j) - h(v - t e_j)) / (4t)
//!   exactly (polarisation; any t, no truncation error);
//! - forward dynamics by a Cholesky factorisation of M (Featherstone 2008,
//!   Sec. 6.1).
//!
//! Units: m, kg, kg m^2, rad (revolute) or m (prismatic), N m or N.

use super::{Configured, JointSpace, Plant};
use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector, Dyn, Matrix3, Rotation3, Unit, Vector3};

/// What a joint does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// A rotation about the axis (URDF `revolute` or `continuous`); q in rad.
    Revolute,
    /// A translation along the axis (URDF `prismatic`); q in m.
    Prismatic,
}

/// A rigid transform: a point x of the child frame is `rotation x + translation`
/// in the parent frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation from the child frame's axes to the parent's.
    pub rotation: Matrix3<f64>,
    /// The child frame's origin in the parent frame (m).
    pub translation: Vector3<f64>,
}

impl Pose {
    /// The identity.
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// URDF's `<origin xyz rpy>`: R = Rz(yaw) Ry(pitch) Rx(roll).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Self {
            rotation: Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).into_inner(),
            translation: Vector3::from(xyz),
        }
    }

    /// `self` then `child`: the pose of `child`'s frame in `self`'s parent.
    pub fn then(&self, child: &Pose) -> Pose {
        Pose {
            rotation: self.rotation * child.rotation,
            translation: self.rotation * child.translation + self.translation,
        }
    }
}

/// A rigid body's mass properties in some frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyInertia {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass (m).
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, in the frame's axes (kg m^2).
    pub inertia: Matrix3<f64>,
}

impl BodyInertia {
    /// No mass.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// The same body seen from a parent frame in which this frame has `pose`.
    pub fn transformed(&self, pose: &Pose) -> Self {
        let r = &pose.rotation;
        Self {
            mass: self.mass,
            com: r * self.com + pose.translation,
            inertia: r * self.inertia * r.transpose(),
        }
    }

    /// Two bodies rigidly joined, both given in the same frame (the
    /// parallel-axis theorem about their joint centre of mass).
    pub fn combined(&self, other: &BodyInertia) -> Self {
        let mass = self.mass + other.mass;
        if mass == 0.0 {
            return Self {
                inertia: self.inertia + other.inertia,
                ..Self::zero()
            };
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift = |d: Vector3<f64>| Matrix3::identity() * d.norm_squared() - d * d.transpose();
        Self {
            mass,
            com,
            inertia: self.inertia
                + other.inertia
                + shift(self.com - com) * self.mass
                + shift(other.com - com) * other.mass,
        }
    }
}

/// One actuated joint of a chain and the bodies it moves up to the next.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainJoint {
    /// The URDF joint's name.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// The unit axis s, in the joint's frame.
    pub axis: Vector3<f64>,
    /// The joint frame in the previous joint's frame (or the base's) at q = 0.
    pub origin: Pose,
    /// The links moved by this joint and rigidly attached to it (fixed joints
    /// merged, locked branches lumped), in this joint's frame.
    pub body: BodyInertia,
    /// URDF `<limit effort>` (N m or N; inf when not given).
    pub effort_limit: f64,
    /// URDF `<limit velocity>` (rad/s or m/s; inf when not given).
    pub velocity_limit: f64,
    /// URDF `<limit lower upper>` (rad or m; infinite when not given).
    pub position_limits: (f64, f64),
    /// URDF `<dynamics damping>` (N m s/rad or N s/m; 0 when not given).
    pub damping: f64,
    /// URDF `<dynamics friction>` (N m or N; 0 when not given).
    pub friction: f64,
}

impl ChainJoint {
    /// The joint frame in its parent's at position q.
    #[inline]
    pub fn pose(&self, q: f64) -> Pose {
        match self.kind {
            JointKind::Revolute => {
                let motion =
                    Rotation3::from_axis_angle(&Unit::new_unchecked(self.axis), q).into_inner();
                Pose {
                    rotation: self.origin.rotation * motion,
                    translation: self.origin.translation,
                }
            }
            JointKind::Prismatic => Pose {
                rotation: self.origin.rotation,
                translation: self.origin.translation + self.origin.rotation * (self.axis * q),
            },
        }
    }
}

/// A serial chain of n actuated joints on a fixed base.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialChain {
    /// The robot's name (URDF `<robot name>`).
    pub name: String,
    /// The joints, root to tip.
    pub joints: Vec<ChainJoint>,
    /// The gravitational acceleration in the base frame (m/s^2): (0, 0, -9.81).
    pub gravity: Vector3<f64>,
}

/// Standard gravity along -z (m/s^2), URDF's and Pinocchio's default.
pub const STANDARD_GRAVITY: f64 = 9.81;

impl SerialChain {
    /// A chain from its joints, with gravity (0, 0, -9.81) m/s^2.
    pub fn new(name: impl Into<String>, joints: Vec<ChainJoint>) -> Result<Self> {
        if joints.is_empty() {
            return Err(Error::invalid(
                "joints",
                "none",
                "a chain needs at least one revolute or prismatic joint",
            ));
        }
        for j in &joints {
            let norm = j.axis.norm();
            if (norm - 1.0).abs() >= 1e-12 || norm.is_nan() {
                return Err(Error::invalid(
                    format!("{}.axis", j.name),
                    format!("{:?}", j.axis.as_slice()),
                    "must be a unit vector",
                ));
            }
            let b = &j.body;
            if !b.com.iter().all(|x| x.is_finite()) {
                return Err(Error::invalid(
                    format!("{}.centre_of_mass", j.name),
                    format!("{:?}", b.com.as_slice()),
                    "must be finite",
                ));
            }
            if !(b.mass.is_finite() && b.mass >= 0.0 && b.inertia.iter().all(|x| x.is_finite())) {
                return Err(Error::invalid(
                    format!("{}.mass", j.name),
                    b.mass,
                    "masses and inertias must be finite, masses >= 0",
                ));
            }
        }
        Ok(Self {
            name: name.into(),
            joints,
            gravity: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
        })
    }

    /// The joints' names, root to tip.
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    fn check(&self, what: &str, x: &DVector<f64>) {
        assert_eq!(
            x.len(),
            self.joints.len(),
            "{what} has {} entries for a chain of {} joints",
            x.len(),
            self.joints.len()
        );
    }

    /// Recursive Newton-Euler: the joint forces for accelerations `a` at
    /// (q, v), with or without gravity.
    fn rnea(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: Option<&DVector<f64>>,
        with_gravity: bool,
    ) -> DVector<f64> {
        let n = self.joints.len();
        let mut poses = Vec::with_capacity(n);
        let mut forces = Vec::with_capacity(n);
        let mut moments = Vec::with_capacity(n);
        let mut w = Vector3::zeros();
        let mut dw = Vector3::zeros();
        let mut acc = if with_gravity {
            -self.gravity
        } else {
            Vector3::zeros()
        };
        for (i, joint) in self.joints.iter().enumerate() {
            let pose = joint.pose(q[i]);
            let p = pose.translation;
            let rt = pose.rotation.transpose();
            let acc_origin = acc + dw.cross(&p) + w.cross(&w.cross(&p));
            let mut wi = rt * w;
            let mut dwi = rt * dw;
            let mut acci = rt * acc_origin;
            let s = joint.axis;
            let (qd, qdd) = (v[i], a.map_or(0.0, |a| a[i]));
            match joint.kind {
                JointKind::Revolute => {
                    dwi += wi.cross(&(s * qd)) + s * qdd;
                    wi += s * qd;
                }
                JointKind::Prismatic => {
                    acci += wi.cross(&(s * qd)) * 2.0 + s * qdd;
                }
            }
            let b = &joint.body;
            let acc_com = acci + dwi.cross(&b.com) + wi.cross(&wi.cross(&b.com));
            let f = acc_com * b.mass;
            let moment = b.inertia * dwi + wi.cross(&(b.inertia * wi)) + b.com.cross(&f);
            poses.push(pose);
            forces.push(f);
            moments.push(moment);
            w = wi;
            dw = dwi;
            acc = acci;
        }
        let mut tau = DVector::zeros(n);
        for i in (0..n).rev() {
            if i + 1 < n {
                let child = &poses[i + 1];
                let f_child = child.rotation * forces[i + 1];
                let n_child = child.rotation * moments[i + 1] + child.translation.cross(&f_child);
                forces[i] += f_child;
                moments[i] += n_child;
            }
            let s = &self.joints[i].axis;
            tau[i] = match self.joints[i].kind {
                JointKind::Revolute => s.dot(&moments[i]),
                JointKind::Prismatic => s.dot(&forces[i]),
            };
        }
        tau
    }

    /// Inverse dynamics tau = M(q) a + C(q, v) v + G(q) (RNEA).
    fn rnea_inverse_dynamics(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> DVector<f64> {
        self.check("q", q);
        self.check("v", v);
        self.check("a", a);
        self.rnea(q, v, Some(a), true)
    }

    /// Gravity G(q) = dU/dq (N m).
    fn rnea_gravity(&self, q: &DVector<f64>) -> DVector<f64> {
        self.check("q", q);
        self.rnea(q, &DVector::zeros(self.joints.len()), None, true)
    }

    /// The Coriolis and centripetal forces C(q, v) v.
    pub fn coriolis_times_velocity(&self, q: &DVector<f64>, v: &DVector<f64>) -> DVector<f64> {
        self.check("q", q);
        self.check("v", v);
        self.rnea(q, v, None, false)
    }

    /// C(q, v) v + G(q): what the actuators must supply at zero acceleration.
    pub fn nonlinear_effects(&self, q: &DVector<f64>, v: &DVector<f64>) -> DVector<f64> {
        self.check("q", q);
        self.check("v", v);
        self.rnea(q, v, None, true)
    }

    /// The Coriolis matrix of the Christoffel symbols (module docs):
    /// C(q, v) v is [`Self::coriolis_times_velocity`] and Mdot - 2C is
    /// skew-symmetric.
    fn christoffel_matrix(&self, q: &DVector<f64>, v: &DVector<f64>) -> DMatrix<f64> {
        self.check("q", q);
        self.check("v", v);
        let n = self.joints.len();
        let t = v.amax().max(1.0);
        let mut c = DMatrix::zeros(n, n);
        for j in 0..n {
            let mut plus = v.clone();
            let mut minus = v.clone();
            plus[j] += t;
            minus[j] -= t;
            let column =
                (self.rnea(q, &plus, None, false) - self.rnea(q, &minus, None, false)) / (4.0 * t);
            c.set_column(j, &column);
        }
        c
    }

    /// The mass matrix M(q) (CRBA), symmetric positive definite.
    fn crba(&self, q: &DVector<f64>) -> DMatrix<f64> {
        self.check("q", q);
        let n = self.joints.len();
        let poses: Vec<Pose> = self
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| j.pose(q[i]))
            .collect();
        // Composite bodies, tip to root, each in its joint's frame.
        let mut composite = vec![BodyInertia::zero(); n];
        for i in (0..n).rev() {
            composite[i] = if i + 1 < n {
                self.joints[i]
                    .body
                    .combined(&composite[i + 1].transformed(&poses[i + 1]))
            } else {
                self.joints[i].body
            };
        }
        let mut m = DMatrix::zeros(n, n);
        for i in 0..n {
            let body = &composite[i];
            let s = self.joints[i].axis;
            let (mut h, mut l) = match self.joints[i].kind {
                JointKind::Revolute => {
                    let h = s.cross(&body.com) * body.mass;
                    (h, body.inertia * s + body.com.cross(&h))
                }
                JointKind::Prismatic => {
                    let h = s * body.mass;
                    (h, body.com.cross(&h))
                }
            };
            let project = |j: usize, h: &Vector3<f64>, l: &Vector3<f64>| {
                let s = &self.joints[j].axis;
                match self.joints[j].kind {
                    JointKind::Revolute => s.dot(l),
                    JointKind::Prismatic => s.dot(h),
                }
            };
            m[(i, i)] = project(i, &h, &l);
            for j in (0..i).rev() {
                // Carry the momentum from frame j + 1 to frame j.
                let pose = &poses[j + 1];
                let h_parent = pose.rotation * h;
                l = pose.rotation * l + pose.translation.cross(&h_parent);
                h = h_parent;
                let x = project(j, &h, &l);
                m[(j, i)] = x;
                m[(i, j)] = x;
            }
        }
        m
    }

    /// Forward dynamics: a = M(q)^-1 (tau - C(q, v) v - G(q)), by
    /// Cholesky; an error where M(q) is not positive definite (a massless
    /// joint), where [`Plant::forward_dynamics`] gives NaN.
    pub fn try_forward_dynamics(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        tau: &DVector<f64>,
    ) -> Result<DVector<f64>> {
        self.check("tau", tau);
        let rhs = tau - self.nonlinear_effects(q, v);
        let m = self.crba(q);
        let chol = m.cholesky().ok_or_else(|| {
            Error::invalid(
                "q",
                format!("{:?}", q.as_slice()),
                "the mass matrix is not positive definite here (a massless joint?)",
            )
        })?;
        Ok(chol.solve(&rhs))
    }

    /// The pose of each joint frame in the base frame at q.
    pub fn joint_poses(&self, q: &DVector<f64>) -> Vec<Pose> {
        self.check("q", q);
        let mut world = Pose::identity();
        self.joints
            .iter()
            .enumerate()
            .map(|(i, j)| {
                world = world.then(&j.pose(q[i]));
                world
            })
            .collect()
    }

    /// Potential energy -sum m_i g . x_ci, zero with every centre of mass
    /// at the base frame's origin height (J).
    fn potential(&self, q: &DVector<f64>) -> f64 {
        self.joint_poses(q)
            .iter()
            .zip(&self.joints)
            .map(|(pose, j)| {
                let com = pose.rotation * j.body.com + pose.translation;
                -j.body.mass * self.gravity.dot(&com)
            })
            .sum()
    }
}

impl JointSpace for SerialChain {
    type Dof = Dyn;
    #[inline]
    fn dof(&self) -> Dyn {
        Dyn(self.joints.len())
    }
}

/// The chain through the arm interface: M by CRBA, C v and G by RNEA, the
/// Coriolis matrix from the Christoffel symbols (both of the trait's
/// forms), forward dynamics by a Cholesky solve (Featherstone,
/// *Rigid Body Dynamics Algorithms*, 2008, sec. 5.3, 6.2, 6.5).
impl Plant for SerialChain {
    fn mass_matrix(&self, q: &DVector<f64>) -> DMatrix<f64> {
        self.crba(q)
    }

    fn coriolis(&self, q: &DVector<f64>, v: &DVector<f64>) -> DMatrix<f64> {
        self.christoffel_matrix(q, v)
    }

    fn coriolis_christoffel(&self, q: &DVector<f64>, v: &DVector<f64>) -> DMatrix<f64> {
        self.christoffel_matrix(q, v)
    }

    fn gravity(&self, q: &DVector<f64>) -> DVector<f64> {
        self.rnea_gravity(q)
    }

    fn potential_energy(&self, q: &DVector<f64>) -> f64 {
        self.potential(q)
    }

    fn inverse_dynamics(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> DVector<f64> {
        self.rnea_inverse_dynamics(q, v, a)
    }
}

impl Configured for SerialChain {
    type Configuration = DVector<f64>;

    fn configuration(&self, q: &DVector<f64>) -> DVector<f64> {
        q.clone()
    }

    fn forward_dynamics_at(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        tau: &DVector<f64>,
    ) -> DVector<f64> {
        let rhs = tau - self.nonlinear_effects(q, v);
        match self.crba(q).cholesky() {
            Some(chol) => chol.solve(&rhs),
            None => DVector::from_element(self.joints.len(), f64::NAN),
        }
    }

    fn mass_solve_at(&self, q: &DVector<f64>, b: &DVector<f64>) -> DVector<f64> {
        match self.crba(q).cholesky() {
            Some(chol) => chol.solve(b),
            None => DVector::from_element(self.joints.len(), f64::NAN),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn pendulum(mass: f64, length: f64) -> SerialChain {
        SerialChain::new(
            "pendulum",
            vec![ChainJoint {
                name: "j".into(),
                kind: JointKind::Revolute,
                axis: Vector3::new(0.0, -1.0, 0.0),
                origin: Pose::identity(),
                body: BodyInertia {
                    mass,
                    com: Vector3::new(length, 0.0, 0.0),
                    inertia: Matrix3::zeros(),
                },
                effort_limit: f64::INFINITY,
                velocity_limit: f64::INFINITY,
                position_limits: (f64::NEG_INFINITY, f64::INFINITY),
                damping: 0.0,
                friction: 0.0,
            }],
        )
        .unwrap()
    }

    #[test]
    fn a_point_mass_pendulum_has_its_textbook_dynamics() {
        // m l^2 qdd + m g l cos q = tau, angle from the horizontal, upwards.
        let (m, l) = (2.0, 0.7);
        let chain = pendulum(m, l);
        for q in [-2.0, -0.3, 0.0, 0.4, 1.9] {
            let q = DVector::from_element(1, q);
            let mm = chain.mass_matrix(&q)[(0, 0)];
            assert!((mm - m * l * l).abs() < 1e-14, "{mm}");
            let g = chain.gravity(&q)[0];
            assert!(
                (g - m * STANDARD_GRAVITY * l * q[0].cos()).abs() < 1e-12,
                "{g}"
            );
            let v = DVector::from_element(1, 3.0);
            assert!(chain.coriolis_times_velocity(&q, &v)[0].abs() < 1e-12);
        }
    }

    #[test]
    fn a_prismatic_joint_carries_mass_along_its_axis() {
        // A vertical slider of mass m: M = m, G = m g; a revolute joint on
        // top adds its mass to the slider's gravity force.
        let slider = ChainJoint {
            name: "lift".into(),
            kind: JointKind::Prismatic,
            axis: Vector3::z(),
            origin: Pose::identity(),
            body: BodyInertia {
                mass: 3.0,
                com: Vector3::new(0.1, 0.0, 0.0),
                inertia: Matrix3::identity() * 0.01,
            },
            effort_limit: f64::INFINITY,
            velocity_limit: f64::INFINITY,
            position_limits: (f64::NEG_INFINITY, f64::INFINITY),
            damping: 0.0,
            friction: 0.0,
        };
        let mut top = pendulum(2.0, 0.5).joints.remove(0);
        top.origin.translation = Vector3::new(0.0, 0.0, 0.2);
        let chain = SerialChain::new("lift", vec![slider, top]).unwrap();
        let q = DVector::from_vec(vec![0.3, 0.0]);
        let g = chain.gravity(&q);
        assert!((g[0] - 5.0 * STANDARD_GRAVITY).abs() < 1e-12, "{g}");
        let m = chain.mass_matrix(&q);
        assert!((m[(0, 0)] - 5.0).abs() < 1e-12, "{m}");
    }

    #[test]
    fn combined_bodies_keep_mass_centre_and_parallel_axis_inertia() {
        let a = BodyInertia {
            mass: 1.0,
            com: Vector3::new(1.0, 0.0, 0.0),
            inertia: Matrix3::zeros(),
        };
        let b = BodyInertia {
            com: Vector3::new(-1.0, 0.0, 0.0),
            ..a
        };
        let c = a.combined(&b);
        assert_eq!(c.mass, 2.0);
        assert_eq!(c.com, Vector3::zeros());
        // Two unit masses at distance 1 from the centre: I_yy = I_zz = 2.
        assert!((c.inertia - Matrix3::from_diagonal(&Vector3::new(0.0, 2.0, 2.0))).norm() < 1e-15);
    }

    proptest! {
        #[test]
        fn rpy_poses_compose_like_matrices(r in -3.0f64..3.0, p in -1.5f64..1.5, y in -3.0f64..3.0) {
            let pose = Pose::from_xyz_rpy([0.1, 0.2, 0.3], [r, p, y]);
            let (rx, ry, rz) = (
                Rotation3::from_axis_angle(&Vector3::x_axis(), r),
                Rotation3::from_axis_angle(&Vector3::y_axis(), p),
                Rotation3::from_axis_angle(&Vector3::z_axis(), y),
            );
            let expected = (rz * ry * rx).into_inner();
            prop_assert!((pose.rotation - expected).norm() < 1e-14);
        }
    }
}
