//! A [`SerialChain`] from a URDF file (parsed with `urdf-rs`).
//!
//! The chain runs from the root link (the one link that is no joint's
//! child) to `tip_link`, or, without one, down the only branch that has
//! revolute, continuous or prismatic joints. Fixed joints on the chain merge
//! their child links into the link they hang from. Everything off the chain
//! (other branches, whatever their joint types, and everything past the
//! tip) is locked at zero and lumped, as load, into the link it hangs from:
//! so the Panda's hand and fingers are load on its flange. Links before the
//! first actuated joint sit on the fixed base and do not enter the dynamics.

use super::chain::{BodyInertia, ChainJoint, JointKind, Pose, SerialChain};
use crate::error::{Error, Result};
use crate::input::echo;
use nalgebra::{Matrix3, Vector3};
use std::collections::HashMap;
use std::path::Path;

impl SerialChain {
    /// Reads a URDF file; `tip_link` picks the chain's last link.
    /// The file must be a regular file of at most
    /// [`crate::input::MAX_FILE_BYTES`] of UTF-8 text.
    pub fn from_urdf_file(path: &Path, tip_link: Option<&str>) -> Result<Self> {
        let label = echo(&path.display().to_string());
        let err = |message: String| Error::Robot {
            file: label.clone(),
            message,
        };
        let bytes = crate::input::read_bounded(path).map_err(err)?;
        let text = String::from_utf8(bytes).map_err(|e| {
            err(format!(
                "not a UTF-8 text file (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ))
        })?;
        Self::from_urdf_str(&text, tip_link, &label)
    }

    /// Parses URDF text; `label` names it in errors.
    pub fn from_urdf_str(text: &str, tip_link: Option<&str>, label: &str) -> Result<Self> {
        let err = |message: String| Error::Robot {
            file: label.into(),
            message,
        };
        let robot = urdf_rs::read_from_string(text)
            .map_err(|e| err(format!("not a valid URDF file: {e}")))?;
        build(&robot, tip_link).map_err(err)
    }
}

fn pose_of(p: &urdf_rs::Pose) -> Pose {
    Pose::from_xyz_rpy(p.xyz.0, p.rpy.0)
}

fn inertia_of(link: &urdf_rs::Link) -> BodyInertia {
    let i = &link.inertial.inertia;
    let tensor = Matrix3::new(
        i.ixx, i.ixy, i.ixz, //
        i.ixy, i.iyy, i.iyz, //
        i.ixz, i.iyz, i.izz,
    );
    BodyInertia {
        mass: link.inertial.mass.value,
        com: Vector3::zeros(),
        inertia: tensor,
    }
    .transformed(&pose_of(&link.inertial.origin))
}

fn movable(j: &urdf_rs::Joint) -> bool {
    matches!(
        j.joint_type,
        urdf_rs::JointType::Revolute
            | urdf_rs::JointType::Continuous
            | urdf_rs::JointType::Prismatic
    )
}

fn build(
    robot: &urdf_rs::Robot,
    tip_link: Option<&str>,
) -> std::result::Result<SerialChain, String> {
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    let mut joint_names = std::collections::HashSet::new();
    for j in &robot.joints {
        if !joint_names.insert(j.name.as_str()) {
            return Err(format!("two joints are named `{}`", j.name));
        }
        for end in [&j.parent.link, &j.child.link] {
            if !links.contains_key(end.as_str()) {
                return Err(format!(
                    "joint `{}` names link `{end}`, which the file does not define",
                    j.name
                ));
            }
        }
        if parent_joint.insert(j.child.link.as_str(), j).is_some() {
            return Err(format!(
                "link `{}` is the child of two joints",
                j.child.link
            ));
        }
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !parent_joint.contains_key(l))
        .collect();
    let root = match roots.as_slice() {
        [one] => *one,
        [] => return Err("every link is some joint's child: the joints form a loop".into()),
        many => {
            return Err(format!(
                "the links do not form one tree: {} roots ({})",
                many.len(),
                many.join(", ")
            ))
        }
    };
    // The joints from the root to the tip, fixed ones included.
    let path: Vec<&urdf_rs::Joint> = match tip_link {
        Some(tip) => {
            if !links.contains_key(tip) {
                let mut names: Vec<&str> = links.keys().copied().collect();
                names.sort_unstable();
                // The file's names are input too: each echoed, at most 20.
                let mut listed: Vec<String> = names.iter().take(20).map(|n| echo(n)).collect();
                if names.len() > 20 {
                    listed.push(format!("and {} more", names.len() - 20));
                }
                return Err(format!(
                    "tip_link `{}` is not a link of the file (links: {})",
                    echo(tip),
                    listed.join(", ")
                ));
            }
            let mut path = Vec::new();
            let mut link = tip;
            while let Some(j) = parent_joint.get(link) {
                path.push(*j);
                link = j.parent.link.as_str();
            }
            path.reverse();
            path
        }
        None => {
            let mut path = Vec::new();
            let mut link = root;
            loop {
                let branches: Vec<&urdf_rs::Joint> = children
                    .get(link)
                    .map(|c| {
                        c.iter()
                            .copied()
                            .filter(|j| subtree_moves(j, &children))
                            .collect()
                    })
                    .unwrap_or_default();
                match branches.as_slice() {
                    [] => break,
                    [one] => {
                        path.push(*one);
                        link = one.child.link.as_str();
                    }
                    many => {
                        return Err(format!(
                            "the arm branches at link `{link}` (joints {}): give `tip_link` (`--tip-link` of `armctl dynamics`), the last link of the chain to simulate",
                            many.iter().map(|j| format!("`{}`", j.name)).collect::<Vec<_>>().join(", ")
                        ))
                    }
                }
            }
            path
        }
    };
    let on_path: std::collections::HashSet<&str> = path.iter().map(|j| j.name.as_str()).collect();
    let mut joints: Vec<ChainJoint> = Vec::new();
    // The body being built and the pose of the current link in its frame;
    // before the first actuated joint the body is the fixed base (dropped).
    let mut body = BodyInertia::zero();
    let mut link_pose = Pose::identity();
    let mut link = root;
    let mut steps = path.iter().peekable();
    loop {
        // This link and every branch hanging off it, locked at zero.
        body = body.combined(&inertia_of(links[link]).transformed(&link_pose));
        for j in children.get(link).into_iter().flatten() {
            if !on_path.contains(j.name.as_str()) {
                let branch = subtree_inertia(j, &links, &children);
                body = body.combined(&branch.transformed(&link_pose.then(&pose_of(&j.origin))));
            }
        }
        let Some(j) = steps.next() else { break };
        let origin = link_pose.then(&pose_of(&j.origin));
        if movable(j) {
            if let Some(last) = joints.last_mut() {
                last.body = body;
            }
            let axis = Vector3::from(j.axis.xyz.0);
            let norm = axis.norm();
            if !(norm.is_finite() && norm > 0.0) {
                return Err(format!("joint `{}` has a zero axis", j.name));
            }
            let limit = &j.limit;
            for (what, x) in [("effort", limit.effort), ("velocity", limit.velocity)] {
                if x.is_nan() || x < 0.0 {
                    return Err(format!(
                        "joint `{}`: <limit {what}=\"{x}\"> must be >= 0 (0 or absent: no limit)",
                        j.name
                    ));
                }
            }
            let continuous = j.joint_type == urdf_rs::JointType::Continuous;
            if !continuous && limit.lower > limit.upper {
                return Err(format!(
                    "joint `{}`: <limit lower=\"{}\" upper=\"{}\">: lower is above upper",
                    j.name, limit.lower, limit.upper
                ));
            }
            let positive_or_inf = |x: f64| if x > 0.0 { x } else { f64::INFINITY };
            joints.push(ChainJoint {
                name: j.name.clone(),
                kind: if j.joint_type == urdf_rs::JointType::Prismatic {
                    JointKind::Prismatic
                } else {
                    JointKind::Revolute
                },
                axis: axis / norm,
                origin,
                body: BodyInertia::zero(),
                effort_limit: positive_or_inf(limit.effort),
                velocity_limit: positive_or_inf(limit.velocity),
                position_limits: if continuous || limit.lower >= limit.upper || limit.lower.is_nan()
                {
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    (limit.lower, limit.upper)
                },
                damping: j.dynamics.as_ref().map_or(0.0, |d| d.damping),
                friction: j.dynamics.as_ref().map_or(0.0, |d| d.friction),
            });
            body = BodyInertia::zero();
            link_pose = Pose::identity();
        } else if j.joint_type == urdf_rs::JointType::Fixed {
            link_pose = origin;
        } else {
            return Err(format!(
                "joint `{}` on the chain is {:?}: only revolute, continuous, prismatic and fixed joints can be simulated",
                j.name, j.joint_type
            ));
        }
        link = j.child.link.as_str();
    }
    match joints.last_mut() {
        Some(last) => last.body = body,
        None => {
            return Err(format!(
                "no revolute, continuous or prismatic joint from `{root}` to `{}`",
                tip_link.unwrap_or(link)
            ))
        }
    }
    SerialChain::new(robot.name.clone(), joints).map_err(|e| e.to_string())
}

/// Whether a joint or anything below it can move.
fn subtree_moves(j: &urdf_rs::Joint, children: &HashMap<&str, Vec<&urdf_rs::Joint>>) -> bool {
    movable(j)
        || children
            .get(j.child.link.as_str())
            .is_some_and(|c| c.iter().any(|k| subtree_moves(k, children)))
}

/// The inertia of a joint's child link and everything below it, locked at
/// zero, in the joint's frame.
fn subtree_inertia(
    j: &urdf_rs::Joint,
    links: &HashMap<&str, &urdf_rs::Link>,
    children: &HashMap<&str, Vec<&urdf_rs::Joint>>,
) -> BodyInertia {
    let link = j.child.link.as_str();
    let mut body = inertia_of(links[link]);
    for k in children.get(link).into_iter().flatten() {
        body = body.combined(&subtree_inertia(k, links, children).transformed(&pose_of(&k.origin)));
    }
    body
}
