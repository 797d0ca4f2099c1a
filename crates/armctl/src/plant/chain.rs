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

use super::{rotate, NEAR_ANGLE};
use super::{Configured, JointSpace, ModelTerms, Plant, TermsBuffer};
use crate::elementary::sin_cos;
use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector, Dyn, Matrix3, Rotation3, Vector3};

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

/// `body` rigidly joined with `child`, whose frame has `pose` in `body`'s:
/// `body.combined(&child.transformed(pose))` with the rotated inertia
/// R I R^T and the parallel-axis sums in symmetric form ([`Sym3`], the
/// upper triangles): mass m = m1 + m2, centre c = (m1 c1 + m2 c2') / m with
/// c2' = R c2 + p, inertia I1 + R I2 R^T + m1 (d1.d1 1 - d1 d1^T) +
/// m2 (d2.d2 1 - d2 d2^T), d_k = c_k - c (Featherstone 2008, Sec. 2.13).
#[inline(always)]
fn joined_with_child(body: &BodyInertia, child: &BodyInertia, pose: &Pose) -> BodyInertia {
    let r = &pose.rotation;
    let child_com = mat_vec(r, &child.com) + pose.translation;
    let mut inertia = Sym3::rotated(r, &child.inertia);
    let mass = body.mass + child.mass;
    let com = if mass == 0.0 {
        Vector3::zeros()
    } else {
        let com = (body.com * body.mass + child_com * child.mass) / mass;
        let (d1, d2) = (body.com - com, child_com - com);
        inertia.add_parallel_axis(body.mass, &d1, d1.norm_squared());
        inertia.add_parallel_axis(child.mass, &d2, d2.norm_squared());
        com
    };
    let e = &inertia.0;
    BodyInertia {
        mass,
        com,
        inertia: body.inertia + Matrix3::new(e[0], e[3], e[4], e[3], e[1], e[5], e[4], e[5], e[2]),
    }
}

/// r x, written out: the same sums in the same order as nalgebra's product
/// (tested bit for bit), without its loops over columns.
#[inline(always)]
fn mat_vec(r: &Matrix3<f64>, x: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        r[(0, 0)] * x[0] + r[(0, 1)] * x[1] + r[(0, 2)] * x[2],
        r[(1, 0)] * x[0] + r[(1, 1)] * x[1] + r[(1, 2)] * x[2],
        r[(2, 0)] * x[0] + r[(2, 1)] * x[1] + r[(2, 2)] * x[2],
    )
}

/// r^T x, written out as [`mat_vec`] (the same bits as `r.transpose() * x`).
#[inline(always)]
fn tr_mat_vec(r: &Matrix3<f64>, x: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        r[(0, 0)] * x[0] + r[(1, 0)] * x[1] + r[(2, 0)] * x[2],
        r[(0, 1)] * x[0] + r[(1, 1)] * x[1] + r[(2, 1)] * x[2],
        r[(0, 2)] * x[0] + r[(1, 2)] * x[1] + r[(2, 2)] * x[2],
    )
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
                let (s, c) = sin_cos(q);
                self.revolute_pose(s, c)
            }
            JointKind::Prismatic => self.prismatic_pose(q),
        }
    }

    /// A revolute joint's frame in its parent's at the angle whose sine
    /// and cosine are `s` and `c`: R = R_origin R_s(q) with R_s(q) =
    /// c 1 + s [s_i]x + (1 - c) s_i s_i^T (Rodrigues; the formula of
    /// nalgebra's `Rotation3::from_axis_angle`). An axis that is a
    /// coordinate axis, +-e_k (every joint of the shipped arms), takes
    /// the product's nonzero terms alone: column k of R is column k of
    /// R_origin, and with (i, j) = (k + 1, k + 2) mod 3 and s' = +-s,
    /// column i is c o_i + s' o_j and column j is c o_j - s' o_i (the
    /// same sums as the full product less its zero terms).
    #[inline]
    pub(crate) fn revolute_pose(&self, s: f64, c: f64) -> Pose {
        let o = &self.origin.rotation;
        let a = &self.axis;
        // The columns (i, j) = (k + 1, k + 2) mod 3 for a coordinate axis
        // e_k, each arm with constant indices.
        let about = |i: usize, j: usize, s: f64| {
            let (oi, oj) = (o.column(i), o.column(j));
            let mut r = *o;
            r.set_column(i, &(oi * c + oj * s));
            r.set_column(j, &(oj * c - oi * s));
            r
        };
        let sign = |x: f64| if x > 0.0 { s } else { -s };
        let rotation = match (a[0], a[1], a[2]) {
            (x, y, z) if x.abs() == 1.0 && y == 0.0 && z == 0.0 => about(1, 2, sign(x)),
            (x, y, z) if y.abs() == 1.0 && z == 0.0 && x == 0.0 => about(2, 0, sign(y)),
            (x, y, z) if z.abs() == 1.0 && x == 0.0 && y == 0.0 => about(0, 1, sign(z)),
            _ => {
                let (ux, uy, uz) = (a[0], a[1], a[2]);
                let (sqx, sqy, sqz) = (ux * ux, uy * uy, uz * uz);
                let one_m_cos = 1.0 - c;
                let motion = Matrix3::new(
                    sqx + (1.0 - sqx) * c,
                    ux * uy * one_m_cos - uz * s,
                    ux * uz * one_m_cos + uy * s,
                    ux * uy * one_m_cos + uz * s,
                    sqy + (1.0 - sqy) * c,
                    uy * uz * one_m_cos - ux * s,
                    ux * uz * one_m_cos - uy * s,
                    uy * uz * one_m_cos + ux * s,
                    sqz + (1.0 - sqz) * c,
                );
                o * motion
            }
        };
        Pose {
            rotation,
            translation: self.origin.translation,
        }
    }

    /// A prismatic joint's frame in its parent's at position q (m).
    #[inline]
    fn prismatic_pose(&self, q: f64) -> Pose {
        Pose {
            rotation: self.origin.rotation,
            translation: self.origin.translation + self.origin.rotation * (self.axis * q),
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
        let poses: Vec<Pose> = self.poses(q.as_slice()).collect();
        let mut forces = vec![Vector3::zeros(); n];
        let mut moments = vec![Vector3::zeros(); n];
        let mut tau = DVector::zeros(n);
        self.rnea_with_poses(
            &poses,
            v.as_slice(),
            a.map(|a| a.as_slice()),
            with_gravity,
            &mut forces,
            &mut moments,
            tau.as_mut_slice(),
        );
        tau
    }

    /// Each joint frame's pose in its parent's at q, root to tip.
    #[inline]
    fn poses<'a>(&'a self, q: &'a [f64]) -> impl Iterator<Item = Pose> + 'a {
        self.joints.iter().zip(q).map(|(j, &q)| j.pose(q))
    }

    /// [`Self::rnea`] with the joint poses given, into `tau`; `forces` and
    /// `moments` (n entries each) are its workspace.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn rnea_with_poses(
        &self,
        poses: &[Pose],
        v: &[f64],
        a: Option<&[f64]>,
        with_gravity: bool,
        forces: &mut [Vector3<f64>],
        moments: &mut [Vector3<f64>],
        tau: &mut [f64],
    ) {
        let n = self.joints.len();
        let mut w = Vector3::zeros();
        let mut dw = Vector3::zeros();
        let mut acc = if with_gravity {
            -self.gravity
        } else {
            Vector3::zeros()
        };
        for (i, joint) in self.joints.iter().enumerate() {
            let pose = &poses[i];
            let p = pose.translation;
            let r = &pose.rotation;
            let acc_origin = acc + dw.cross(&p) + w.cross(&w.cross(&p));
            let mut wi = tr_mat_vec(r, &w);
            let mut dwi = tr_mat_vec(r, &dw);
            let mut acci = tr_mat_vec(r, &acc_origin);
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
            let moment =
                mat_vec(&b.inertia, &dwi) + wi.cross(&mat_vec(&b.inertia, &wi)) + b.com.cross(&f);
            forces[i] = f;
            moments[i] = moment;
            w = wi;
            dw = dwi;
            acc = acci;
        }
        for i in (0..n).rev() {
            if i + 1 < n {
                let child = &poses[i + 1];
                let f_child = mat_vec(&child.rotation, &forces[i + 1]);
                let n_child =
                    mat_vec(&child.rotation, &moments[i + 1]) + child.translation.cross(&f_child);
                forces[i] += f_child;
                moments[i] += n_child;
            }
            let s = &self.joints[i].axis;
            tau[i] = match self.joints[i].kind {
                JointKind::Revolute => s.dot(&moments[i]),
                JointKind::Prismatic => s.dot(&forces[i]),
            };
        }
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
        let mut m = DMatrix::zeros(n, n);
        if n <= STACK_JOINTS {
            let mut poses = [Pose::identity(); STACK_JOINTS];
            for (slot, pose) in poses.iter_mut().zip(self.poses(q.as_slice())) {
                *slot = pose;
            }
            let mut composite = [BodyInertia::zero(); STACK_JOINTS];
            self.crba_with_poses(&poses[..n], &mut composite[..n], m.as_mut_slice());
        } else {
            let poses: Vec<Pose> = self.poses(q.as_slice()).collect();
            let mut composite = vec![BodyInertia::zero(); n];
            self.crba_with_poses(&poses, &mut composite, m.as_mut_slice());
        }
        m
    }

    /// [`Self::crba`] with the joint poses given, into `m` (n x n, column
    /// after column); `composite` (n entries) is its workspace.
    #[inline]
    fn crba_with_poses(&self, poses: &[Pose], composite: &mut [BodyInertia], m: &mut [f64]) {
        let n = self.joints.len();
        // Composite bodies, tip to root, each in its joint's frame.
        for i in (0..n).rev() {
            composite[i] = if i + 1 < n {
                joined_with_child(&self.joints[i].body, &composite[i + 1], &poses[i + 1])
            } else {
                self.joints[i].body
            };
        }
        for i in 0..n {
            let body = &composite[i];
            let s = self.joints[i].axis;
            let (mut h, mut l) = match self.joints[i].kind {
                JointKind::Revolute => {
                    let h = s.cross(&body.com) * body.mass;
                    (h, mat_vec(&body.inertia, &s) + body.com.cross(&h))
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
            m[i + n * i] = project(i, &h, &l);
            for j in (0..i).rev() {
                // Carry the momentum from frame j + 1 to frame j.
                let pose = &poses[j + 1];
                let h_parent = mat_vec(&pose.rotation, &h);
                l = mat_vec(&pose.rotation, &l) + pose.translation.cross(&h_parent);
                h = h_parent;
                let x = project(j, &h, &l);
                m[j + n * i] = x;
                m[i + n * j] = x;
            }
        }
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

    /// Forward dynamics by the articulated-body algorithm (Featherstone,
    /// *Rigid Body Dynamics Algorithms*, 2008, Sec. 7.3, Table 7.1), without
    /// forming M(q): a = M(q)^-1 (tau - C(q, v) v - G(q)) up to rounding, in
    /// O(n). NaN where an articulated inertia's pivot D_i = S_i^T I^A_i S_i
    /// is not positive (M(q) not positive definite), as the Cholesky path
    /// gives. Used by the integrators' stages, where only accelerations are
    /// needed; see [`Self::aba_with_poses`] for the algorithm. (The
    /// integrators reach it through [`Configured::forward_dynamics_into`]
    /// on a stage's configuration; this form, for any n, is the tests'.)
    #[cfg(test)]
    pub(crate) fn articulated_body_forward_dynamics(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        tau: &DVector<f64>,
    ) -> DVector<f64> {
        self.check("q", q);
        self.check("v", v);
        self.check("tau", tau);
        let n = self.joints.len();
        let poses: Vec<Pose> = self.poses(q.as_slice()).collect();
        let mut work = vec![ArticulatedBody::unused(); n];
        let mut a = DVector::zeros(n);
        self.aba_with_poses(
            &poses,
            v.as_slice(),
            tau.as_slice(),
            &mut work,
            a.as_mut_slice(),
        );
        a
    }

    /// The articulated-body algorithm with the joint poses given, into `a`;
    /// `work` (n entries) is its workspace. Every spatial quantity is in
    /// the base frame's coordinates about its origin (Featherstone's
    /// algorithm in ground coordinates, 2008, Sec. 7.3 and 2.13: the
    /// transforms between bodies are then the identity, and each body's
    /// inertia is rotated to the base once). Motions (w; v_O), forces
    /// (n_O; f); with R_i, x_i the pose of joint frame i in the base frame
    /// and s = R_i s_i its axis there, the motion subspace is
    /// S_i = (s; x_i x s) for a revolute joint, (0; s) for a prismatic one;
    /// a body of mass m, centre c = R_i c_i + x_i and inertia
    /// I_c = R_i I_ci R_i^T about c has the spatial inertia
    /// [I_c + m (c.c 1 - c c^T), h x; -h x, m 1], h = m c (Eq. 2.63).
    /// Table 7.1:
    ///
    /// - outward: v_i = v_(i-1) + S_i qd_i, c_i = v_i x S_i qd_i,
    ///   I^A_i = I_i, p^A_i = v_i x* I_i v_i;
    /// - inward: U_i = I^A_i S_i, D_i = S_i^T U_i, u_i = tau_i - S_i^T p^A_i,
    ///   and for i > 1, I^A_(i-1) += I^A_i - U_i U_i^T / D_i,
    ///   p^A_(i-1) += p^A_i + (I^A_i - U_i U_i^T / D_i) c_i + U_i u_i / D_i;
    /// - outward: a'_i = a_(i-1) + c_i with a_0 = (0; -g) (gravity as a
    ///   base acceleration), qdd_i = (u_i - U_i^T a'_i) / D_i,
    ///   a_i = a'_i + S_i qdd_i.
    ///
    /// Returns false (and `a` all NaN) where some D_i is not positive.
    #[cfg(test)]
    fn aba_with_poses(
        &self,
        poses: &[Pose],
        v: &[f64],
        tau: &[f64],
        work: &mut [ArticulatedBody],
        a: &mut [f64],
    ) -> bool {
        let mut outward = AbaOutward::default();
        for (i, slot) in work.iter_mut().enumerate() {
            *slot = self.aba_body(i, &poses[i], v[i], &mut outward);
        }
        self.aba_inward_and_accelerations(tau, work, a)
    }

    /// [`Self::aba_with_poses`] for n <= [`STACK_JOINTS`], its workspace
    /// built by the outward pass itself (not zeroed first).
    #[inline]
    fn aba_on_stack(&self, poses: &[Pose], v: &[f64], tau: &[f64], a: &mut [f64]) -> bool {
        let n = self.joints.len();
        let mut outward = AbaOutward::default();
        let mut work: [ArticulatedBody; STACK_JOINTS] = std::array::from_fn(|i| {
            if i < n {
                self.aba_body(i, &poses[i], v[i], &mut outward)
            } else {
                ArticulatedBody::unused()
            }
        });
        self.aba_inward_and_accelerations(tau, &mut work[..n], a)
    }

    /// The outward pass of [`Self::aba_with_poses`] for body i (called for
    /// i = 0, 1, .. in order): its motion subspace, velocity-product
    /// acceleration, spatial inertia (by its angular block and h) and bias
    /// force in base coordinates.
    #[inline(always)]
    fn aba_body(&self, i: usize, pose: &Pose, qd: f64, state: &mut AbaOutward) -> ArticulatedBody {
        let joint = &self.joints[i];
        state.pos += mat_vec(&state.rot, &pose.translation);
        state.rot *= pose.rotation;
        let (rot, pos) = (&state.rot, state.pos);
        let axis = base_axis(rot, &joint.axis);
        let (s_ang, s_lin) = match joint.kind {
            JointKind::Revolute => (axis, pos.cross(&axis)),
            JointKind::Prismatic => (Vector3::zeros(), axis),
        };
        let (sw, sv) = (s_ang * qd, s_lin * qd);
        state.w += sw;
        state.vo += sv;
        let (w, vo) = (state.w, state.vo);
        let b = &joint.body;
        let com = mat_vec(rot, &b.com) + pos;
        let h = com * b.mass;
        // R I_c R^T + m (c.c 1 - c c^T), the upper triangle.
        let mut inertia_o = Sym3::rotated(rot, &b.inertia);
        let cc = com.norm_squared();
        inertia_o.add_parallel_axis(b.mass, &com, cc);
        // I_i v_i, then v_i x* (I_i v_i).
        let n_o = inertia_o.mul(&w) + h.cross(&vo);
        let f = vo * b.mass - h.cross(&w);
        ArticulatedBody {
            s_ang,
            s_lin,
            inertia_o,
            h,
            mass: b.mass,
            p_ang: w.cross(&n_o) + vo.cross(&f),
            p_lin: w.cross(&f),
            bias_ang: w.cross(&sw),
            bias_lin: vo.cross(&sw) + w.cross(&sv),
            d: 0.0,
            u: 0.0,
        }
    }

    /// The inward pass and the accelerations of [`Self::aba_with_poses`]
    /// on the outward pass's bodies. What body i adds to its parent's
    /// articulated inertia and bias force is carried to the parent's step
    /// (not stored in the parent's entry); body i's own I^A_i is its
    /// spatial inertia [inertia_o, h x; -h x, m 1] plus that. U_i replaces
    /// p^A_i in body i's entry once used.
    #[inline(always)]
    fn aba_inward_and_accelerations(
        &self,
        tau: &[f64],
        work: &mut [ArticulatedBody],
        a: &mut [f64],
    ) -> bool {
        let n = work.len();
        let mut child = AbaToParent::default();
        let mut positive = true;
        for i in (0..n).rev() {
            let body = &mut work[i];
            let hx = body.h.cross_matrix();
            let (ia_aa, ia_al, ia_ll, p_ang, p_lin) = if i + 1 < n {
                let mut aa = body.inertia_o;
                aa.add(&child.aa);
                let mut ll = Sym3::diagonal(body.mass);
                ll.add(&child.ll);
                (
                    aa,
                    hx + child.al,
                    ll,
                    body.p_ang + child.p_ang,
                    body.p_lin + child.p_lin,
                )
            } else {
                (
                    body.inertia_o,
                    hx,
                    Sym3::diagonal(body.mass),
                    body.p_ang,
                    body.p_lin,
                )
            };
            let (s_ang, s_lin) = (body.s_ang, body.s_lin);
            let u_ang = ia_aa.mul(&s_ang) + mat_vec(&ia_al, &s_lin);
            let u_lin = tr_mat_vec(&ia_al, &s_ang) + ia_ll.mul(&s_lin);
            let d = s_ang.dot(&u_ang) + s_lin.dot(&u_lin);
            // Zero, negative or NaN: M(q) is not positive definite.
            if d.is_nan() || d <= 0.0 {
                positive = false;
                break;
            }
            let u = tau[i] - (s_ang.dot(&p_ang) + s_lin.dot(&p_lin));
            // U_i in place of p^A_i, which the accelerations do not need.
            body.p_ang = u_ang;
            body.p_lin = u_lin;
            body.d = d;
            body.u = u;
            if i == 0 {
                break;
            }
            let inv_d = 1.0 / d;
            let (ua_d, ul_d) = (u_ang * inv_d, u_lin * inv_d);
            let aa = ia_aa.minus_outer(&u_ang, &ua_d);
            let al = ia_al - u_ang * ul_d.transpose();
            let ll = ia_ll.minus_outer(&u_lin, &ul_d);
            child.p_ang = p_ang + aa.mul(&body.bias_ang) + mat_vec(&al, &body.bias_lin) + ua_d * u;
            child.p_lin =
                p_lin + tr_mat_vec(&al, &body.bias_ang) + ll.mul(&body.bias_lin) + ul_d * u;
            child.aa = aa;
            child.al = al;
            child.ll = ll;
        }
        if !positive {
            a.iter_mut().for_each(|x| *x = f64::NAN);
            return false;
        }
        // Outward: accelerations (p_ang, p_lin hold U_i now).
        let mut acc_ang = Vector3::zeros();
        let mut acc_lin = -self.gravity;
        for (i, body) in work.iter().enumerate() {
            acc_ang += body.bias_ang;
            acc_lin += body.bias_lin;
            let qdd = (body.u - body.p_ang.dot(&acc_ang) - body.p_lin.dot(&acc_lin)) / body.d;
            acc_ang += body.s_ang * qdd;
            acc_lin += body.s_lin * qdd;
            a[i] = qdd;
        }
        true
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

    /// Kinetic and potential energy at (q, v) (J) in one outward pass, in
    /// O(n) and without M(q): with (R_i, p_i) the pose of frame i in its
    /// parent's, frame i's angular velocity and origin velocity in its own
    /// axes are w_i = R_i^T w_(i-1) + s_i qd_i and
    /// v_i = R_i^T (v_(i-1) + w_(i-1) x p_i) (+ s_i qd_i for a prismatic
    /// joint), as in the Newton-Euler pass, and body i (mass m, centre c,
    /// inertia I_c about c) has T_i = (m |v_i + w_i x c|^2 + w_i . I_c w_i) / 2
    /// (Featherstone 2008, Sec. 2.13, the kinetic energy v^T I v / 2 of a
    /// spatial velocity), so T = sum T_i = v^T M v / 2. The potential is
    /// U = -sum m_i g . x_ci with the gravity in frame i's axes,
    /// g_i = R_i^T g_(i-1) (g_0 = g), and the height of its origin along g,
    /// e_i = e_(i-1) + g_(i-1) . p_i: g . x_ci = e_i + g_i . c_i.
    fn energies(&self, q: &[f64], v: &[f64]) -> (f64, f64) {
        let mut w = Vector3::zeros();
        let mut vo = Vector3::zeros();
        let mut g = self.gravity;
        let mut e = 0.0;
        let (mut kinetic, mut potential) = (0.0, 0.0);
        for (i, joint) in self.joints.iter().enumerate() {
            let pose = joint.pose(q[i]);
            let r = &pose.rotation;
            let p = &pose.translation;
            e += g.dot(p);
            g = tr_mat_vec(r, &g);
            vo = tr_mat_vec(r, &(vo + w.cross(p)));
            w = tr_mat_vec(r, &w);
            match joint.kind {
                JointKind::Revolute => w += joint.axis * v[i],
                JointKind::Prismatic => vo += joint.axis * v[i],
            }
            let b = &joint.body;
            let vc = vo + w.cross(&b.com);
            kinetic += 0.5 * (b.mass * vc.norm_squared() + w.dot(&mat_vec(&b.inertia, &w)));
            potential -= b.mass * (e + g.dot(&b.com));
        }
        (kinetic, potential)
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

    /// -sum m_i g . x_ci, zero with every centre of mass at the base
    /// frame's origin height (J), in one outward pass: gravity carried into
    /// each joint frame, g_i = R_i^T g_(i-1), and the height of its origin
    /// along g, e_i = e_(i-1) + g_(i-1) . p_i, so g . x_ci = e_i + g_i . c_i.
    fn potential_energy(&self, q: &DVector<f64>) -> f64 {
        self.check("q", q);
        let v = [0.0; STACK_JOINTS];
        if q.len() <= STACK_JOINTS {
            self.energies(q.as_slice(), &v[..q.len()]).1
        } else {
            self.energies(q.as_slice(), &vec![0.0; q.len()]).1
        }
    }

    /// v^T M(q) v / 2 (J) in one outward pass, without M(q): the sum of
    /// the bodies' (m |v_i + w_i x c_i|^2 + w_i . I_ci w_i) / 2 with the
    /// Newton-Euler pass's velocities in each joint frame.
    fn kinetic_energy(&self, q: &DVector<f64>, v: &DVector<f64>) -> f64 {
        self.check("q", q);
        self.check("v", v);
        self.energies(q.as_slice(), v.as_slice()).0
    }

    /// Kinetic plus potential energy (J), both from one outward pass.
    fn mechanical_energy(&self, q: &DVector<f64>, v: &DVector<f64>) -> f64 {
        self.check("q", q);
        self.check("v", v);
        let (kinetic, potential) = self.energies(q.as_slice(), v.as_slice());
        kinetic + potential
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

/// The controller's model terms without allocation ([`ModelTerms`]): for
/// up to [`STACK_JOINTS`] joints the poses, the Newton-Euler and
/// composite-body workspace and the velocities of the Christoffel columns
/// are on the stack, and every sum is the one of the allocating path
/// ([`Plant`]'s methods), so the results are the same bits; a longer chain
/// takes the allocating path and copies.
impl ModelTerms for SerialChain {
    fn gravity_into(&self, q: &DVector<f64>, g: &mut DVector<f64>) {
        let n = self.joints.len();
        if n > STACK_JOINTS {
            g.copy_from(&self.rnea_gravity(q));
            return;
        }
        self.check("q", q);
        let poses = self.stack_poses(q);
        let zeros = [0.0; STACK_JOINTS];
        self.rnea_on_stack(&poses[..n], &zeros[..n], None, true, g.as_mut_slice());
    }

    fn inverse_dynamics_into(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        tau: &mut DVector<f64>,
    ) {
        let n = self.joints.len();
        if n > STACK_JOINTS {
            tau.copy_from(&self.rnea_inverse_dynamics(q, v, a));
            return;
        }
        self.check("q", q);
        self.check("v", v);
        self.check("a", a);
        let poses = self.stack_poses(q);
        self.rnea_on_stack(
            &poses[..n],
            v.as_slice(),
            Some(a.as_slice()),
            true,
            tau.as_mut_slice(),
        );
    }

    fn mass_matrix_into(&self, q: &DVector<f64>, m: &mut DMatrix<f64>) {
        let n = self.joints.len();
        if n > STACK_JOINTS {
            m.copy_from(&self.crba(q));
            return;
        }
        self.check("q", q);
        let poses = self.stack_poses(q);
        let mut composite = [BodyInertia::zero(); STACK_JOINTS];
        self.crba_with_poses(&poses[..n], &mut composite[..n], m.as_mut_slice());
    }

    fn coriolis_into(&self, q: &DVector<f64>, v: &DVector<f64>, c: &mut DMatrix<f64>) {
        if self.joints.len() > STACK_JOINTS {
            c.copy_from(&self.christoffel_matrix(q, v));
            return;
        }
        self.check("q", q);
        self.check("v", v);
        let poses = self.stack_poses(q);
        self.christoffel_on_stack(&poses, v, c);
    }

    fn terms_into(&self, q: &DVector<f64>, v: &DVector<f64>, out: &mut TermsBuffer<Dyn>) {
        let n = self.joints.len();
        if n > STACK_JOINTS {
            let (m, c, g) = self.terms(q, v);
            out.m.copy_from(&m);
            out.c.copy_from(&c);
            out.g.copy_from(&g);
            return;
        }
        self.check("q", q);
        self.check("v", v);
        // One set of poses for the three (the same poses each algorithm
        // would compute for itself).
        let poses = self.stack_poses(q);
        let mut composite = [BodyInertia::zero(); STACK_JOINTS];
        self.crba_with_poses(&poses[..n], &mut composite[..n], out.m.as_mut_slice());
        self.christoffel_on_stack(&poses, v, &mut out.c);
        let zeros = [0.0; STACK_JOINTS];
        self.rnea_on_stack(&poses[..n], &zeros[..n], None, true, out.g.as_mut_slice());
    }

    fn terms_and_momentum_into(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        out: &mut TermsBuffer<Dyn>,
    ) {
        self.terms_into(q, v, out);
        // p = M v and C^T v - G as the allocating path forms them: nalgebra's
        // matrix-vector product (the columns of C^T, i.e. the rows of C,
        // summed in order), then the gravity subtracted.
        out.m.mul_to(v, &mut out.momentum);
        let n = self.joints.len();
        for i in 0..n {
            let mut y = out.c[(0, i)] * v[0];
            for k in 1..n {
                y += out.c[(k, i)] * v[k];
            }
            out.drift[i] = y - out.g[i];
        }
    }
}

impl SerialChain {
    /// The joint poses at q on the stack (the first n entries; n <=
    /// [`STACK_JOINTS`]).
    #[inline]
    fn stack_poses(&self, q: &DVector<f64>) -> [Pose; STACK_JOINTS] {
        let mut poses = [Pose::identity(); STACK_JOINTS];
        for (slot, pose) in poses.iter_mut().zip(self.poses(q.as_slice())) {
            *slot = pose;
        }
        poses
    }

    /// [`Self::rnea_with_poses`] with its workspace on the stack (n <=
    /// [`STACK_JOINTS`]).
    #[inline]
    fn rnea_on_stack(
        &self,
        poses: &[Pose],
        v: &[f64],
        a: Option<&[f64]>,
        with_gravity: bool,
        tau: &mut [f64],
    ) {
        let n = self.joints.len();
        let mut forces = [Vector3::zeros(); STACK_JOINTS];
        let mut moments = [Vector3::zeros(); STACK_JOINTS];
        self.rnea_with_poses(
            poses,
            v,
            a,
            with_gravity,
            &mut forces[..n],
            &mut moments[..n],
            tau,
        );
    }

    /// [`Self::christoffel_matrix`] into `c` from the poses, its velocities
    /// on the stack (n <= [`STACK_JOINTS`]): the same polarisation, column
    /// j = (h(v + t e_j) - h(v - t e_j)) / (4t).
    fn christoffel_on_stack(
        &self,
        poses: &[Pose; STACK_JOINTS],
        v: &DVector<f64>,
        c: &mut DMatrix<f64>,
    ) {
        let n = self.joints.len();
        let t = v.amax().max(1.0);
        let quarter = 4.0 * t;
        let mut plus = [0.0; STACK_JOINTS];
        let mut minus = [0.0; STACK_JOINTS];
        let mut h_plus = [0.0; STACK_JOINTS];
        let mut h_minus = [0.0; STACK_JOINTS];
        for j in 0..n {
            plus[..n].copy_from_slice(v.as_slice());
            minus[..n].copy_from_slice(v.as_slice());
            plus[j] += t;
            minus[j] -= t;
            self.rnea_on_stack(&poses[..n], &plus[..n], None, false, &mut h_plus[..n]);
            self.rnea_on_stack(&poses[..n], &minus[..n], None, false, &mut h_minus[..n]);
            for i in 0..n {
                c[(i, j)] = (h_plus[i] - h_minus[i]) / quarter;
            }
        }
    }
}

/// What the outward pass of the articulated-body algorithm carries from
/// body to body: the pose of the joint frame in the base frame (R, x) and
/// the spatial velocity (w; v_O), in base coordinates.
#[derive(Debug, Clone, Copy)]
struct AbaOutward {
    rot: Matrix3<f64>,
    pos: Vector3<f64>,
    w: Vector3<f64>,
    vo: Vector3<f64>,
}

impl Default for AbaOutward {
    fn default() -> Self {
        Self {
            rot: Matrix3::identity(),
            pos: Vector3::zeros(),
            w: Vector3::zeros(),
            vo: Vector3::zeros(),
        }
    }
}

/// One body's state in the articulated-body algorithm
/// ([`SerialChain::aba_with_poses`]), in the base frame's coordinates: the
/// motion subspace S (s_ang; s_lin), the body's spatial inertia
/// [inertia_o, h x; -h x, mass 1] about the base origin ([`Sym3`]: a
/// symmetric block by its upper triangle), its bias force (p_ang; p_lin)
/// (U_i = I^A_i S_i once the inward pass has used it), the
/// velocity-product acceleration c (bias_ang; bias_lin), D_i and u_i.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ArticulatedBody {
    s_ang: Vector3<f64>,
    s_lin: Vector3<f64>,
    inertia_o: Sym3,
    h: Vector3<f64>,
    mass: f64,
    p_ang: Vector3<f64>,
    p_lin: Vector3<f64>,
    bias_ang: Vector3<f64>,
    bias_lin: Vector3<f64>,
    d: f64,
    u: f64,
}

impl ArticulatedBody {
    /// An entry past the chain's last body (never read).
    fn unused() -> Self {
        let z = Vector3::zeros();
        Self {
            s_ang: z,
            s_lin: z,
            inertia_o: Sym3::diagonal(0.0),
            h: z,
            mass: 0.0,
            p_ang: z,
            p_lin: z,
            bias_ang: z,
            bias_lin: z,
            d: 0.0,
            u: 0.0,
        }
    }
}

/// What body i of [`SerialChain::aba_with_poses`]'s inward pass adds to its parent's
/// articulated inertia [aa, al; al^T, ll] and bias force (p_ang; p_lin),
/// in base coordinates.
#[derive(Debug, Clone, Copy)]
struct AbaToParent {
    aa: Sym3,
    al: Matrix3<f64>,
    ll: Sym3,
    p_ang: Vector3<f64>,
    p_lin: Vector3<f64>,
}

impl Default for AbaToParent {
    fn default() -> Self {
        Self {
            aa: Sym3::diagonal(0.0),
            al: Matrix3::zeros(),
            ll: Sym3::diagonal(0.0),
            p_ang: Vector3::zeros(),
            p_lin: Vector3::zeros(),
        }
    }
}

/// A symmetric 3 x 3 matrix by its upper triangle, (xx, yy, zz, xy, xz, yz):
/// the articulated-body algorithm's angular and linear diagonal blocks,
/// whose products and rank-one updates then take 6 entries instead of 9.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sym3([f64; 6]);

impl Sym3 {
    /// x 1.
    #[inline(always)]
    fn diagonal(x: f64) -> Self {
        Self([x, x, x, 0.0, 0.0, 0.0])
    }

    /// R I R^T for a symmetric I (its upper triangle read), the upper
    /// triangle of (R I) R^T.
    #[inline(always)]
    fn rotated(r: &Matrix3<f64>, i: &Matrix3<f64>) -> Self {
        let ri = r * i;
        let e = |a: usize, b: usize| {
            ri[(a, 0)] * r[(b, 0)] + ri[(a, 1)] * r[(b, 1)] + ri[(a, 2)] * r[(b, 2)]
        };
        Self([e(0, 0), e(1, 1), e(2, 2), e(0, 1), e(0, 2), e(1, 2)])
    }

    /// += m (c.c 1 - c c^T), `cc` = c.c: the parallel-axis term of a mass m
    /// at c.
    #[inline(always)]
    fn add_parallel_axis(&mut self, m: f64, c: &Vector3<f64>, cc: f64) {
        let x = &mut self.0;
        x[0] += (cc - c[0] * c[0]) * m;
        x[1] += (cc - c[1] * c[1]) * m;
        x[2] += (cc - c[2] * c[2]) * m;
        x[3] += (0.0 - c[0] * c[1]) * m;
        x[4] += (0.0 - c[0] * c[2]) * m;
        x[5] += (0.0 - c[1] * c[2]) * m;
    }

    /// self y.
    #[inline(always)]
    fn mul(&self, y: &Vector3<f64>) -> Vector3<f64> {
        let x = &self.0;
        Vector3::new(
            x[0] * y[0] + x[3] * y[1] + x[4] * y[2],
            x[3] * y[0] + x[1] * y[1] + x[5] * y[2],
            x[4] * y[0] + x[5] * y[1] + x[2] * y[2],
        )
    }

    /// self - u w^T for w parallel to u (u u^T / D: symmetric).
    #[inline(always)]
    fn minus_outer(&self, u: &Vector3<f64>, w: &Vector3<f64>) -> Self {
        let x = &self.0;
        Self([
            x[0] - u[0] * w[0],
            x[1] - u[1] * w[1],
            x[2] - u[2] * w[2],
            x[3] - u[0] * w[1],
            x[4] - u[0] * w[2],
            x[5] - u[1] * w[2],
        ])
    }

    /// self += other.
    #[inline(always)]
    fn add(&mut self, other: &Sym3) {
        for (x, y) in self.0.iter_mut().zip(&other.0) {
            *x += y;
        }
    }
}

/// R s_i, the joint axis in the base frame's axes (R: the joint frame's
/// rotation to the base): column k of R, with its sign, for a coordinate
/// axis +-e_k (the same bits as the product, whose other terms are zero).
#[inline(always)]
fn base_axis(r: &Matrix3<f64>, axis: &Vector3<f64>) -> Vector3<f64> {
    let signed = |k: usize, x: f64| {
        let column = r.column(k).into_owned();
        if x > 0.0 {
            column
        } else {
            -column
        }
    };
    match (axis[0], axis[1], axis[2]) {
        (x, y, z) if x.abs() == 1.0 && y == 0.0 && z == 0.0 => signed(0, x),
        (x, y, z) if y.abs() == 1.0 && z == 0.0 && x == 0.0 => signed(1, y),
        (x, y, z) if z.abs() == 1.0 && x == 0.0 && y == 0.0 => signed(2, z),
        _ => mat_vec(r, axis),
    }
}

/// Chains of up to this many joints keep the workspace of their dynamics on
/// the stack: no allocation inside the algorithms, the joint poses computed
/// once per configuration for the mass matrix and the Newton-Euler pass,
/// and M(q) with its Cholesky factor carried in the configuration
/// ([`ChainConfiguration`]). Their Cholesky factorisation and solve add in
/// the order of nalgebra's (whose dot products switch to eight partial sums
/// from eight terms on, out of reach below nine joints), so the results are
/// the same bits as the allocating path that longer chains take.
pub(crate) const STACK_JOINTS: usize = 8;

/// What the dynamics of a chain need of q alone ([`Configured`]): for up
/// to [`STACK_JOINTS`] joints the joint poses, M(q) and its Cholesky
/// factor, on the stack; for longer chains q.
// The stack variant is large on purpose: carried by value, it spares a
// right-hand side every allocation.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub(crate) enum ChainConfiguration {
    /// A chain of up to [`STACK_JOINTS`] joints.
    Stack(StackConfiguration),
    /// A chain of up to [`STACK_JOINTS`] joints at a stage of an
    /// integration step away from its start
    /// ([`Configured::configuration_near`]): the joint poses alone, for the
    /// articulated-body algorithm, which needs no M(q)
    /// ([`SerialChain::aba_with_poses`]).
    Poses(PosesConfiguration),
    /// A longer chain: q, everything else computed where it is needed.
    Heap(DVector<f64>),
}

/// An n x n matrix (n <= [`STACK_JOINTS`]) as its columns: `m[j][i]` is
/// row i of column j.
type Columns = [[f64; STACK_JOINTS]; STACK_JOINTS];

/// [`ChainConfiguration::Stack`].
#[derive(Debug, Clone)]
pub(crate) struct StackConfiguration {
    n: usize,
    q: [f64; STACK_JOINTS],
    /// (sin q_i, cos q_i) of the revolute joints (unused for prismatic ones).
    sin_cos: [(f64, f64); STACK_JOINTS],
    poses: [Pose; STACK_JOINTS],
    /// M(q), n x n, column after column (packed).
    mass: [f64; STACK_JOINTS * STACK_JOINTS],
    /// Its Cholesky factor L (the lower triangle), valid if `positive`.
    chol: Columns,
    /// Whether M(q) is positive definite.
    positive: bool,
}

/// [`ChainConfiguration::Poses`]: q and the joint poses alone.
#[derive(Debug, Clone)]
pub(crate) struct PosesConfiguration {
    n: usize,
    q: [f64; STACK_JOINTS],
    /// As [`StackConfiguration`]'s.
    sin_cos: [(f64, f64); STACK_JOINTS],
    poses: [Pose; STACK_JOINTS],
}

impl StackConfiguration {
    /// Whether this is the configuration at q, bit for bit.
    #[inline]
    fn is_at(&self, q: &[f64]) -> bool {
        same_q(&self.q[..self.n], q)
    }
}

/// The q and the revolute joints' (sin q, cos q) of a step's start, from
/// which a stage's are carried ([`SerialChain::poses_configuration`]).
type NearAngles<'a> = Option<(&'a [f64], &'a [(f64, f64)])>;

/// Whether two joint vectors are the same bits.
#[inline]
fn same_q(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// The Cholesky factorisation M = L L^T in place (the lower triangle read
/// and written): nalgebra's `Cholesky::new` step for step; false where M is
/// not positive definite.
#[inline]
fn cholesky_in_place(m: &mut Columns, n: usize) -> bool {
    let n = n.min(STACK_JOINTS);
    for j in 0..n {
        let (left, right) = m.split_at_mut(j);
        let col_j = &mut right[0];
        for col_k in left.iter() {
            let factor = -col_k[j];
            for i in j..n {
                col_j[i] += factor * col_k[i];
            }
        }
        let diag = col_j[j];
        // Zero, negative or NaN: not positive definite.
        if diag.is_nan() || diag <= 0.0 {
            return false;
        }
        let denom = diag.sqrt();
        col_j[j] = denom;
        for x in &mut col_j[j + 1..n] {
            *x /= denom;
        }
    }
    true
}

/// Solves L L^T x = b in place with a factor of [`cholesky_in_place`]:
/// nalgebra's `Cholesky::solve` step for step (for n <= [`STACK_JOINTS`]).
#[inline]
fn cholesky_solve(l: &Columns, n: usize, b: &mut [f64; STACK_JOINTS]) {
    let n = n.min(STACK_JOINTS);
    for i in 0..n {
        let coeff = b[i] / l[i][i];
        b[i] = coeff;
        for r in i + 1..n {
            b[r] -= coeff * l[i][r];
        }
    }
    for i in (0..n).rev() {
        let mut dot = 0.0;
        for k in i + 1..n {
            dot += l[i][k] * b[k];
        }
        b[i] = (b[i] - dot) / l[i][i];
    }
}

impl SerialChain {
    /// A stack configuration with the joint poses at q alone (n <=
    /// [`STACK_JOINTS`]): M(q) and its factor are not computed. With
    /// `near`, the q, sines and cosines of another configuration (a
    /// step's start), each revolute joint within [`NEAR_ANGLE`] of it
    /// takes sin q and cos q from them by the angle-addition formulas
    /// ([`super::rotate`], within about an ulp of the direct values)
    /// instead of a call to sin_cos; the others are computed afresh.
    fn poses_configuration(&self, q: &[f64], near: NearAngles<'_>) -> ChainConfiguration {
        let n = self.joints.len();
        assert_eq!(
            q.len(),
            n,
            "q has {} entries for a chain of {n} joints",
            q.len()
        );
        let mut c = PosesConfiguration {
            n,
            q: [0.0; STACK_JOINTS],
            sin_cos: [(0.0, 1.0); STACK_JOINTS],
            poses: [Pose::identity(); STACK_JOINTS],
        };
        c.q[..n].copy_from_slice(q);
        self.fill_poses(q, near, &mut c.sin_cos[..n], &mut c.poses[..n]);
        ChainConfiguration::Poses(c)
    }

    /// The joint poses at q into `poses` and the revolute joints' (sin q,
    /// cos q) into `sin_cos` (n entries each); `near` as in
    /// [`Self::poses_configuration`].
    #[inline]
    fn fill_poses(
        &self,
        q: &[f64],
        near: NearAngles<'_>,
        sin_cos_out: &mut [(f64, f64)],
        poses: &mut [Pose],
    ) {
        for (i, joint) in self.joints.iter().enumerate() {
            poses[i] = match joint.kind {
                JointKind::Revolute => {
                    let qi = q[i];
                    let (s, c) = match near {
                        Some((q0, sc0)) => {
                            let d = qi - q0[i];
                            // Written so that NaN falls back too.
                            if d.abs() <= NEAR_ANGLE {
                                rotate(sc0[i].0, sc0[i].1, d)
                            } else {
                                sin_cos(qi)
                            }
                        }
                        None => sin_cos(qi),
                    };
                    sin_cos_out[i] = (s, c);
                    joint.revolute_pose(s, c)
                }
                JointKind::Prismatic => joint.prismatic_pose(q[i]),
            };
        }
    }

    /// M(q)^-1 b with a stack configuration, or NaN where M(q) is not
    /// positive definite.
    #[inline]
    fn stack_solve(&self, c: &StackConfiguration, b: &mut [f64; STACK_JOINTS]) -> DVector<f64> {
        let n = c.n;
        if c.positive {
            cholesky_solve(&c.chol, n, b);
            DVector::from_column_slice(&b[..n])
        } else {
            DVector::from_element(n, f64::NAN)
        }
    }
}

impl Configured for SerialChain {
    type Configuration = ChainConfiguration;

    fn configuration(&self, q: &DVector<f64>) -> ChainConfiguration {
        let n = self.joints.len();
        if n > STACK_JOINTS {
            return ChainConfiguration::Heap(q.clone());
        }
        self.check("q", q);
        let mut c = StackConfiguration {
            n,
            q: [0.0; STACK_JOINTS],
            sin_cos: [(0.0, 1.0); STACK_JOINTS],
            poses: [Pose::identity(); STACK_JOINTS],
            mass: [0.0; STACK_JOINTS * STACK_JOINTS],
            chol: [[0.0; STACK_JOINTS]; STACK_JOINTS],
            positive: false,
        };
        c.q[..n].copy_from_slice(q.as_slice());
        self.fill_poses(q.as_slice(), None, &mut c.sin_cos[..n], &mut c.poses[..n]);
        let mut composite = [BodyInertia::zero(); STACK_JOINTS];
        self.crba_with_poses(&c.poses[..n], &mut composite[..n], &mut c.mass[..n * n]);
        for (j, col) in c.chol.iter_mut().enumerate().take(n) {
            col[..n].copy_from_slice(&c.mass[n * j..n * (j + 1)]);
        }
        c.positive = cholesky_in_place(&mut c.chol, n);
        ChainConfiguration::Stack(c)
    }

    /// The same configuration where q is the same bits (the first stage of
    /// a step, at the step's start), else the joint poses at q alone: a
    /// stage needs its accelerations only, which the articulated-body
    /// algorithm gives without M(q) ([`SerialChain::aba_with_poses`]).
    fn configuration_near(
        &self,
        base: &ChainConfiguration,
        q: &DVector<f64>,
    ) -> ChainConfiguration {
        match base {
            ChainConfiguration::Stack(c) if c.is_at(q.as_slice()) => base.clone(),
            ChainConfiguration::Stack(c) => {
                self.poses_configuration(q.as_slice(), Some((&c.q[..c.n], &c.sin_cos[..c.n])))
            }
            ChainConfiguration::Poses(c) => {
                self.poses_configuration(q.as_slice(), Some((&c.q[..c.n], &c.sin_cos[..c.n])))
            }
            ChainConfiguration::Heap(_) => self.configuration(q),
        }
    }

    fn is_configuration_at(&self, config: &ChainConfiguration, q: &DVector<f64>) -> bool {
        match config {
            ChainConfiguration::Stack(c) => c.is_at(q.as_slice()),
            ChainConfiguration::Poses(c) => same_q(&c.q[..c.n], q.as_slice()),
            ChainConfiguration::Heap(_) => false,
        }
    }

    fn forward_dynamics_at(
        &self,
        config: &ChainConfiguration,
        v: &DVector<f64>,
        tau: &DVector<f64>,
    ) -> DVector<f64> {
        let c = match config {
            ChainConfiguration::Stack(c) => c,
            ChainConfiguration::Poses(c) => {
                let n = c.n;
                self.check("v", v);
                self.check("tau", tau);
                let mut a = DVector::zeros(n);
                self.aba_on_stack(
                    &c.poses[..n],
                    v.as_slice(),
                    tau.as_slice(),
                    a.as_mut_slice(),
                );
                return a;
            }
            ChainConfiguration::Heap(q) => {
                let rhs = tau - self.nonlinear_effects(q, v);
                return match self.crba(q).cholesky() {
                    Some(chol) => chol.solve(&rhs),
                    None => DVector::from_element(self.joints.len(), f64::NAN),
                };
            }
        };
        let n = c.n;
        self.check("v", v);
        self.check("tau", tau);
        let mut forces = [Vector3::zeros(); STACK_JOINTS];
        let mut moments = [Vector3::zeros(); STACK_JOINTS];
        let mut rhs = [0.0; STACK_JOINTS];
        self.rnea_with_poses(
            &c.poses[..n],
            v.as_slice(),
            None,
            true,
            &mut forces[..n],
            &mut moments[..n],
            &mut rhs[..n],
        );
        for (r, t) in rhs.iter_mut().zip(tau.iter()) {
            *r = t - *r;
        }
        self.stack_solve(c, &mut rhs)
    }

    fn is_configuration_at_slice(&self, config: &ChainConfiguration, q: &[f64]) -> bool {
        match config {
            ChainConfiguration::Stack(c) => c.is_at(q),
            ChainConfiguration::Poses(c) => same_q(&c.q[..c.n], q),
            ChainConfiguration::Heap(_) => false,
        }
    }

    fn configuration_near_slice(&self, base: &ChainConfiguration, q: &[f64]) -> ChainConfiguration {
        match base {
            ChainConfiguration::Stack(c) if c.is_at(q) => base.clone(),
            ChainConfiguration::Stack(c) => {
                self.poses_configuration(q, Some((&c.q[..c.n], &c.sin_cos[..c.n])))
            }
            ChainConfiguration::Poses(c) => {
                self.poses_configuration(q, Some((&c.q[..c.n], &c.sin_cos[..c.n])))
            }
            ChainConfiguration::Heap(_) => self.configuration(&DVector::from_column_slice(q)),
        }
    }

    /// Into `a` without allocating for up to [`STACK_JOINTS`] joints: the
    /// same sums as [`Configured::forward_dynamics_at`].
    fn forward_dynamics_into(
        &self,
        config: &ChainConfiguration,
        v: &[f64],
        tau: &[f64],
        a: &mut [f64],
    ) {
        let n = self.joints.len();
        assert!(
            v.len() == n && tau.len() == n && a.len() == n,
            "v, tau and a need {n} entries each"
        );
        match config {
            ChainConfiguration::Stack(c) => {
                let mut forces = [Vector3::zeros(); STACK_JOINTS];
                let mut moments = [Vector3::zeros(); STACK_JOINTS];
                let mut rhs = [0.0; STACK_JOINTS];
                self.rnea_with_poses(
                    &c.poses[..n],
                    v,
                    None,
                    true,
                    &mut forces[..n],
                    &mut moments[..n],
                    &mut rhs[..n],
                );
                for (r, t) in rhs.iter_mut().zip(tau) {
                    *r = t - *r;
                }
                if c.positive {
                    cholesky_solve(&c.chol, n, &mut rhs);
                    a.copy_from_slice(&rhs[..n]);
                } else {
                    a.iter_mut().for_each(|x| *x = f64::NAN);
                }
            }
            ChainConfiguration::Poses(c) => {
                self.aba_on_stack(&c.poses[..n], v, tau, a);
            }
            ChainConfiguration::Heap(_) => {
                let acc = self.forward_dynamics_at(
                    config,
                    &DVector::from_column_slice(v),
                    &DVector::from_column_slice(tau),
                );
                a.copy_from_slice(acc.as_slice());
            }
        }
    }

    fn mass_solve_at(&self, config: &ChainConfiguration, b: &DVector<f64>) -> DVector<f64> {
        match config {
            ChainConfiguration::Stack(c) => {
                self.check("b", b);
                let mut x = [0.0; STACK_JOINTS];
                x[..c.n].copy_from_slice(b.as_slice());
                self.stack_solve(c, &mut x)
            }
            ChainConfiguration::Poses(c) => {
                let q = DVector::from_column_slice(&c.q[..c.n]);
                self.mass_solve_at(&self.configuration(&q), b)
            }
            ChainConfiguration::Heap(q) => match self.crba(q).cholesky() {
                Some(chol) => chol.solve(b),
                None => DVector::from_element(self.joints.len(), f64::NAN),
            },
        }
    }

    fn mass_matrix_at(&self, config: &ChainConfiguration, q: &DVector<f64>) -> DMatrix<f64> {
        match config {
            ChainConfiguration::Stack(c) if c.is_at(q.as_slice()) => {
                DMatrix::from_column_slice(c.n, c.n, &c.mass[..c.n * c.n])
            }
            _ => self.crba(q),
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
        fn written_out_products_are_nalgebras_bit_for_bit(
            m in proptest::array::uniform9(-1e3f64..1e3),
            x in proptest::array::uniform3(-1e3f64..1e3),
            scale in -30i32..30,
        ) {
            let r = Matrix3::from_row_slice(&m) * 2f64.powi(scale);
            let x = Vector3::from(x);
            let (a, b) = (mat_vec(&r, &x), r * x);
            prop_assert!(a.iter().zip(b.iter()).all(|(a, b)| a.to_bits() == b.to_bits()), "{a} {b}");
            let (a, b) = (tr_mat_vec(&r, &x), r.transpose() * x);
            prop_assert!(a.iter().zip(b.iter()).all(|(a, b)| a.to_bits() == b.to_bits()), "{a} {b}");
        }
    }

    fn panda() -> SerialChain {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/panda/panda.urdf");
        SerialChain::from_urdf_file(&path, Some("panda_hand")).unwrap()
    }

    fn same_bits(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn model_terms_into_buffers_are_the_public_ones_bit_for_bit(
            q in proptest::collection::vec(-3.0f64..3.0, 7),
            v in proptest::collection::vec(-4.0f64..4.0, 7),
            a in proptest::collection::vec(-20.0f64..20.0, 7),
        ) {
            let chain = panda();
            let (q, v, a) = (DVector::from_vec(q), DVector::from_vec(v), DVector::from_vec(a));
            let mut g = DVector::zeros(7);
            chain.gravity_into(&q, &mut g);
            prop_assert!(same_bits(g.as_slice(), chain.gravity(&q).as_slice()));
            let mut tau = DVector::zeros(7);
            chain.inverse_dynamics_into(&q, &v, &a, &mut tau);
            prop_assert!(same_bits(tau.as_slice(), chain.inverse_dynamics(&q, &v, &a).as_slice()));
            let mut m = DMatrix::zeros(7, 7);
            chain.mass_matrix_into(&q, &mut m);
            prop_assert!(same_bits(m.as_slice(), chain.mass_matrix(&q).as_slice()));
            let mut c = DMatrix::zeros(7, 7);
            chain.coriolis_into(&q, &v, &mut c);
            prop_assert!(same_bits(c.as_slice(), chain.coriolis(&q, &v).as_slice()));
            let mut out = TermsBuffer::new(Dyn(7));
            chain.terms_and_momentum_into(&q, &v, &mut out);
            let ((m, c, g), (p, drift)) = chain.terms_and_momentum(&q, &v);
            prop_assert!(same_bits(out.m.as_slice(), m.as_slice()));
            prop_assert!(same_bits(out.c.as_slice(), c.as_slice()));
            prop_assert!(same_bits(out.g.as_slice(), g.as_slice()));
            prop_assert!(same_bits(out.momentum.as_slice(), p.as_slice()));
            prop_assert!(same_bits(out.drift.as_slice(), drift.as_slice()));
            // M^-1 b in place, with the factor's storage reused.
            let mut x = DVector::zeros(7);
            let mut scratch = None;
            for b in [&a, &v] {
                super::super::solve_spd_into(&m, b, &mut x, &mut scratch);
                prop_assert!(same_bits(x.as_slice(), super::super::solve_spd(&m, b).as_slice()));
            }
            // Not positive definite: NaN, as solve_spd gives.
            let bad = -&m;
            super::super::solve_spd_into(&bad, &a, &mut x, &mut scratch);
            prop_assert!(x.iter().all(|x| x.is_nan()));
        }
    }

    fn shipped_arm(name: &str) -> SerialChain {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let (path, tip) = match name {
            "two-link" => ("robots/two-link/two-link.urdf", None),
            "panda" => ("robots/panda/panda.urdf", Some("panda_hand")),
            "ur5" => ("robots/ur5/ur5.urdf", None),
            "panda-finger" => ("robots/panda/panda.urdf", Some("panda_leftfinger")),
            "edge-tool" => ("crates/armctl/tests/data/edge.urdf", Some("tool")),
            "edge-side" => ("crates/armctl/tests/data/edge.urdf", Some("side2")),
            _ => unreachable!("{name}"),
        };
        SerialChain::from_urdf_file(&root.join(path), tip).unwrap()
    }

    /// max |x - y| / max |y|: norm-wise relative difference.
    fn relative(x: &DVector<f64>, y: &DVector<f64>) -> f64 {
        (x - y).amax() / y.amax().max(1e-300)
    }

    /// The shipped arms (2-link, Panda, UR5) and the test arms with a
    /// prismatic joint, rotated inertial frames and a locked branch.
    const ARM_NAMES: [&str; 6] = [
        "two-link",
        "panda",
        "ur5",
        "panda-finger",
        "edge-tool",
        "edge-side",
    ];

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        #[test]
        fn the_articulated_body_algorithm_is_the_cholesky_forward_dynamics(
            arm in 0usize..ARM_NAMES.len(),
            q in proptest::collection::vec(-3.0f64..3.0, 8),
            v in proptest::collection::vec(-4.0f64..4.0, 8),
            tau in proptest::collection::vec(-50.0f64..50.0, 8),
        ) {
            let chain = shipped_arm(ARM_NAMES[arm]);
            let n = chain.joints.len();
            let (q, v, tau) = (
                DVector::from_column_slice(&q[..n]),
                DVector::from_column_slice(&v[..n]),
                DVector::from_column_slice(&tau[..n]),
            );
            let cholesky = chain.try_forward_dynamics(&q, &v, &tau).unwrap();
            let aba = chain.articulated_body_forward_dynamics(&q, &v, &tau);
            let d = relative(&aba, &cholesky);
            prop_assert!(d < 1e-12, "{}: {d:e}\n{aba}\n{cholesky}", ARM_NAMES[arm]);
            // The stages' path: a configuration of the poses alone. Its
            // sines and cosines computed afresh give the same bits; carried
            // from a step's start (a joint within NEAR_ANGLE of it) they are
            // within about an ulp (tested in
            // stage_poses_carried_from_the_step_start_are_the_fresh_ones_within_an_ulp),
            // so the accelerations are only close.
            let stage = chain.poses_configuration(q.as_slice(), None);
            prop_assert!(matches!(&stage, ChainConfiguration::Poses(_)));
            let at_stage = chain.forward_dynamics_at(&stage, &v, &tau);
            prop_assert!(same_bits(at_stage.as_slice(), aba.as_slice()));
            let base = chain.configuration(&DVector::zeros(n));
            let carried = chain.configuration_near(&base, &q);
            prop_assert!(matches!(&carried, ChainConfiguration::Poses(_)));
            let at_carried = chain.forward_dynamics_at(&carried, &v, &tau);
            let d = relative(&at_carried, &aba);
            prop_assert!(d < 1e-12, "{}: carried {d:e}", ARM_NAMES[arm]);
            // What needs M there still gets it.
            let x = chain.mass_solve_at(&stage, &tau);
            let full = chain.configuration(&q);
            prop_assert!(same_bits(x.as_slice(), chain.mass_solve_at(&full, &tau).as_slice()));
            let m = chain.mass_matrix_at(&stage, &q);
            prop_assert!(same_bits(m.as_slice(), chain.mass_matrix(&q).as_slice()));
        }
    }

    #[test]
    fn the_articulated_body_algorithm_agrees_with_pinocchio_to_1e9() {
        // Written by bench/pinocchio/reference.py (Pinocchio 4.1.0).
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let vector = |v: &serde_json::Value| {
            DVector::from_vec(
                v.as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect(),
            )
        };
        for name in ARM_NAMES {
            let chain = shipped_arm(name);
            let path = root.join(format!("tests/data/pinocchio/{name}.json"));
            let doc: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
            let states = doc["states"].as_array().unwrap();
            assert!(!states.is_empty());
            let mut worst = 0.0f64;
            for state in states {
                let (q, v, tau) = (
                    vector(&state["q"]),
                    vector(&state["v"]),
                    vector(&state["tau"]),
                );
                let a = chain.articulated_body_forward_dynamics(&q, &v, &tau);
                worst = worst.max(relative(&a, &vector(&state["forward_dynamics"])));
            }
            assert!(worst < 1e-9, "{name}: {worst:e}");
        }
    }

    /// The pose by nalgebra's axis-angle rotation and product, as
    /// [`ChainJoint::pose`] was written before its coordinate-axis form.
    fn pose_by_nalgebra(joint: &ChainJoint, q: f64) -> Pose {
        let motion = Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(joint.axis), q);
        Pose {
            rotation: joint.origin.rotation * motion.into_inner(),
            translation: joint.origin.translation,
        }
    }

    proptest! {
        #[test]
        fn revolute_poses_are_nalgebras_axis_angle_rotations(
            k in 0usize..4, negative in proptest::bool::ANY,
            rpy in proptest::array::uniform3(-3.0f64..3.0),
            q in -10.0f64..10.0,
        ) {
            // A coordinate axis +-e_k (k < 3) or a general unit axis.
            let mut axis = Vector3::zeros();
            if k < 3 {
                axis[k] = 1.0;
            } else {
                axis = Vector3::new(0.3, -0.5, 0.7).normalize();
            }
            if negative {
                axis = -axis;
            }
            let joint = ChainJoint {
                axis,
                origin: Pose::from_xyz_rpy([0.1, -0.2, 0.3], rpy),
                ..pendulum(1.0, 1.0).joints[0].clone()
            };
            let pose = joint.pose(q);
            let reference = pose_by_nalgebra(&joint, q);
            // sin_cos (libm crate) against the platform's: within an ulp.
            let d = (pose.rotation - reference.rotation).amax();
            prop_assert!(d <= 4.5e-16, "k {k}: {d:e}");
            prop_assert_eq!(pose.translation, reference.translation);
            // Given the same sine and cosine, the same bits for a
            // coordinate axis (the zero terms left out change nothing).
            let (s, c) = q.sin_cos();
            let same = joint.revolute_pose(s, c);
            if k < 3 {
                prop_assert!(same_bits(same.rotation.as_slice(), reference.rotation.as_slice()));
            } else {
                prop_assert!((same.rotation - reference.rotation).amax() <= 2.3e-16);
            }
        }

        #[test]
        fn stage_poses_carried_from_the_step_start_are_the_fresh_ones_within_an_ulp(
            arm in 0usize..ARM_NAMES.len(),
            q0 in proptest::collection::vec(-10.0f64..10.0, 8),
            d in proptest::collection::vec(-NEAR_ANGLE..NEAR_ANGLE, 8),
        ) {
            let chain = shipped_arm(ARM_NAMES[arm]);
            let n = chain.joints.len();
            let q0 = DVector::from_column_slice(&q0[..n]);
            let q = &q0 + DVector::from_column_slice(&d[..n]);
            let base = chain.configuration(&q0);
            let (ChainConfiguration::Poses(near), ChainConfiguration::Poses(fresh)) =
                (chain.configuration_near(&base, &q), chain.poses_configuration(q.as_slice(), None))
            else {
                panic!("not a poses configuration");
            };
            for i in 0..n {
                let (a, b) = (near.sin_cos[i], fresh.sin_cos[i]);
                if chain.joints[i].kind == JointKind::Revolute {
                    // Against libm's sin_cos at q (the fresh values) and the
                    // platform's: an ulp of 1 (absolute, as the poses use them).
                    let (s, c) = q[i].sin_cos();
                    for (x, y) in [(a.0, b.0), (a.1, b.1), (a.0, s), (a.1, c)] {
                        prop_assert!((x - y).abs() <= 2.3e-16, "{i}: {x} vs {y}");
                    }
                }
                let dr = (near.poses[i].rotation - fresh.poses[i].rotation).amax();
                prop_assert!(dr <= 4.5e-16, "{i}: {dr:e}");
            }
            // A step of more than NEAR_ANGLE or NaN: computed afresh, the same bits.
            for step in [NEAR_ANGLE * 1.01, -0.5, f64::NAN] {
                let mut far = q0.clone();
                far[n - 1] += step;
                let (ChainConfiguration::Poses(a), ChainConfiguration::Poses(b)) =
                    (chain.configuration_near(&base, &far), chain.poses_configuration(far.as_slice(), None))
                else {
                    panic!("not a poses configuration");
                };
                prop_assert_eq!(format!("{:?}", a.poses[n - 1]), format!("{:?}", b.poses[n - 1]));
            }
        }

        #[test]
        fn energies_are_those_of_the_mass_matrix_and_the_joint_poses(
            arm in 0usize..ARM_NAMES.len(),
            q in proptest::collection::vec(-3.0f64..3.0, 8),
            v in proptest::collection::vec(-4.0f64..4.0, 8),
        ) {
            let chain = shipped_arm(ARM_NAMES[arm]);
            let n = chain.joints.len();
            let (q, v) = (DVector::from_column_slice(&q[..n]), DVector::from_column_slice(&v[..n]));
            let kinetic = 0.5 * v.dot(&(chain.crba(&q) * &v));
            // -sum m g . x_c with the centres of mass in the base frame.
            let potential: f64 = chain
                .joint_poses(&q)
                .iter()
                .zip(&chain.joints)
                .map(|(pose, j)| -j.body.mass * chain.gravity.dot(&(pose.rotation * j.body.com + pose.translation)))
                .sum();
            let scale = 1.0 + kinetic.abs() + potential.abs();
            let t = chain.kinetic_energy(&q, &v);
            let u = chain.potential_energy(&q);
            prop_assert!((t - kinetic).abs() <= 1e-13 * scale, "{t} vs {kinetic}");
            prop_assert!((u - potential).abs() <= 1e-13 * scale, "{u} vs {potential}");
            prop_assert!((chain.mechanical_energy(&q, &v) - (t + u)).abs() <= 1e-15 * scale);
            prop_assert!(t >= 0.0);
        }
    }

    proptest! {
        #[test]
        fn symmetric_blocks_are_the_full_matrices_products(
            rpy in proptest::array::uniform3(-3.0f64..3.0),
            diag in proptest::array::uniform3(0.01f64..2.0),
            off in proptest::array::uniform3(-0.5f64..0.5),
            c in proptest::array::uniform3(-1.0f64..1.0),
            y in proptest::array::uniform3(-3.0f64..3.0),
            m in 0.1f64..5.0,
        ) {
            let full = |x: &Sym3| {
                let e = &x.0;
                Matrix3::new(e[0], e[3], e[4], e[3], e[1], e[5], e[4], e[5], e[2])
            };
            let r = Pose::from_xyz_rpy([0.0; 3], rpy).rotation;
            let i = Matrix3::new(diag[0], off[0], off[1], off[0], diag[1], off[2], off[1], off[2], diag[2]);
            let (c, y) = (Vector3::from(c), Vector3::from(y));
            let mut x = Sym3::rotated(&r, &i);
            prop_assert!((full(&x) - r * i * r.transpose()).amax() <= 1e-15);
            x.add_parallel_axis(m, &c, c.norm_squared());
            let parallel = r * i * r.transpose()
                + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m;
            prop_assert!((full(&x) - parallel).amax() <= 1e-14);
            prop_assert!((x.mul(&y) - parallel * y).amax() <= 1e-14);
            let w = y * 0.37;
            prop_assert!((full(&x.minus_outer(&y, &w)) - (parallel - y * w.transpose())).amax() <= 1e-14);
            let mut sum = x;
            sum.add(&Sym3::diagonal(m));
            prop_assert!((full(&sum) - (parallel + Matrix3::identity() * m)).amax() <= 1e-14);
            // The axis in base coordinates: a column of R for +-e_k.
            for k in 0..3 {
                for sign in [1.0, -1.0] {
                    let mut axis = Vector3::zeros();
                    axis[k] = sign;
                    prop_assert!(same_bits(base_axis(&r, &axis).as_slice(), (r * axis).as_slice()));
                }
            }
        }
    }

    #[test]
    fn a_massless_tip_gives_nan_accelerations_as_the_cholesky_path() {
        let chain = pendulum(0.0, 0.5);
        let (q, v, tau) = (
            DVector::zeros(1),
            DVector::zeros(1),
            DVector::from_element(1, 1.0),
        );
        assert!(chain.try_forward_dynamics(&q, &v, &tau).is_err());
        let a = chain.articulated_body_forward_dynamics(&q, &v, &tau);
        assert!(a.iter().all(|x| x.is_nan()), "{a}");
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
