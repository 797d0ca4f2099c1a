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
        let text = crate::input::utf8_text(&bytes).map_err(err)?;
        Self::from_urdf_str(text, tip_link, &label)
    }

    /// Parses URDF text; `label` names it in errors.
    pub fn from_urdf_str(text: &str, tip_link: Option<&str>, label: &str) -> Result<Self> {
        let err = |message: String| Error::Robot {
            file: label.into(),
            message,
        };
        let robot = urdf_rs::read_from_string(text).map_err(|e| {
            err(match locate_bad_attribute(text) {
                Some(at) => format!("not a valid URDF file: {at}"),
                None => format!("not a valid URDF file: {e}"),
            })
        })?;
        build(&robot, tip_link).map_err(err)
    }
}

/// A numeric attribute: its name, how many numbers it holds, and whether
/// its element needs it.
type NumericAttribute = (&'static str, usize, bool);

/// The numeric attributes of URDF elements armctl reads.
const NUMERIC_ATTRIBUTES: &[(&str, &[NumericAttribute])] = &[
    ("origin", &[("xyz", 3, false), ("rpy", 3, false)]),
    ("axis", &[("xyz", 3, true)]),
    ("mass", &[("value", 1, true)]),
    (
        "inertia",
        &[
            ("ixx", 1, true),
            ("ixy", 1, true),
            ("ixz", 1, true),
            ("iyy", 1, true),
            ("iyz", 1, true),
            ("izz", 1, true),
        ],
    ),
    (
        "limit",
        &[
            ("lower", 1, false),
            ("upper", 1, false),
            ("effort", 1, false),
            ("velocity", 1, false),
        ],
    ),
    ("dynamics", &[("damping", 1, false), ("friction", 1, false)]),
    ("mimic", &[("multiplier", 1, false), ("offset", 1, false)]),
];

/// Where a URDF text that urdf-rs refuses with a bare serde message
/// ("invalid float literal", "missing field `value`") is wrong, if it is a
/// numeric attribute: the link or joint, the element, the attribute, its
/// value and line, and what it must be. None where the fault is elsewhere
/// (the XML itself, a structure urdf-rs expects), for urdf-rs's message.
fn locate_bad_attribute(text: &str) -> Option<String> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    // The innermost <link> or <joint> and its name.
    let mut owner: Vec<(String, String)> = Vec::new();
    let line_at = |pos: u64| {
        text.as_bytes()[..(pos as usize).min(text.len())]
            .iter()
            .filter(|b| **b == b'\n')
            .count()
            + 1
    };
    loop {
        let start = reader.buffer_position();
        let (element, empty) = match reader.read_event().ok()? {
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            Event::End(e) => {
                if matches!(e.name().as_ref(), b"link" | b"joint") {
                    owner.pop();
                }
                continue;
            }
            Event::Eof => return None,
            _ => continue,
        };
        let tag = String::from_utf8_lossy(element.name().as_ref()).into_owned();
        let attributes: Vec<(String, String)> = element
            .attributes()
            .filter_map(|a| a.ok())
            .map(|a| {
                let value = a
                    .unescape_value()
                    .map(|v| v.into_owned())
                    .unwrap_or_default();
                (String::from_utf8_lossy(a.key.as_ref()).into_owned(), value)
            })
            .collect();
        if (tag == "link" || tag == "joint") && !empty {
            let name = attributes
                .iter()
                .find(|(k, _)| k == "name")
                .map(|(_, v)| v.clone())
                .unwrap_or_default();
            owner.push((tag.clone(), name));
        }
        let Some((_, wanted)) = NUMERIC_ATTRIBUTES.iter().find(|(t, _)| *t == tag) else {
            continue;
        };
        // A <limit> or <axis> outside a joint, an <origin> of a <visual>:
        // all the same form.
        let whose = match owner.last() {
            Some((kind, name)) => format!("{kind} `{}`: ", echo(name)),
            None => String::new(),
        };
        let line = line_at(start);
        for (name, count, required) in *wanted {
            let numbers = if *count == 1 {
                "a number".to_string()
            } else {
                format!("{count} numbers separated by spaces")
            };
            match attributes.iter().find(|(k, _)| k == name) {
                None if *required => {
                    return Some(format!(
                        "{whose}<{tag}> (line {line}) has no `{name}`: it needs {numbers}"
                    ))
                }
                None => {}
                Some((_, value)) => {
                    let parts: Vec<&str> = value.split_whitespace().collect();
                    if parts.len() != *count || parts.iter().any(|p| p.parse::<f64>().is_err()) {
                        return Some(format!(
                            "{whose}<{tag} {name}=\"{}\"> (line {line}): `{name}` must be {numbers} (such as {})",
                            echo(value),
                            if *count == 1 { "0.25 or 1e-3" } else { "\"0 0 0.1\"" }
                        ));
                    }
                }
            }
        }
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

/// Largest mass of a link accepted (kg).
pub const MAX_LINK_MASS: f64 = 1e6;

/// Largest magnitude of an inertia tensor's entry accepted (kg m^2).
pub const MAX_LINK_INERTIA: f64 = 1e6;

/// Largest magnitude of an origin's coordinate accepted (m), of a joint's
/// or an inertial frame's.
pub const MAX_ORIGIN: f64 = 1e3;

/// Largest magnitude of an origin's roll, pitch or yaw accepted (rad).
pub const MAX_RPY: f64 = 100.0;

/// Largest magnitude of an axis component accepted; the axis is
/// normalised, so its length only has to be representable.
pub const MAX_AXIS: f64 = 1e6;

/// Smallest length of an axis accepted (below it the direction is noise).
pub const MIN_AXIS_NORM: f64 = 1e-9;

/// Relative slack of the triangle inequality on the principal moments, of
/// their sum: URDF files print inertias to 6 or so digits, and a thin rod's
/// (I1 + I2 = I3 exactly) may come out a rounding below.
const TRIANGLE_SLACK: f64 = 1e-6;

/// A number of the file as a message writes it: shortest round-trip form,
/// in exponent form when it is very large or small (1e200, not 201 digits).
pub(crate) fn written(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-5..1e16).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A link's mass and inertia: mass finite in [0, MAX_LINK_MASS]; a link of
/// mass 0 (a frame) has no inertia; else the tensor's entries are finite,
/// at most MAX_LINK_INERTIA in magnitude, it is positive definite and its
/// principal moments satisfy the triangle inequality (I1 + I2 >= I3), as a
/// rigid body's do.
fn check_link(link: &urdf_rs::Link) -> std::result::Result<(), String> {
    let name = echo(&link.name);
    let m = link.inertial.mass.value;
    if !(m.is_finite() && (0.0..=MAX_LINK_MASS).contains(&m)) {
        return Err(format!(
            "link `{name}`: <mass value=\"{}\">: must be a finite mass in [0, {MAX_LINK_MASS:e}] kg",
            written(m)
        ));
    }
    check_origin(&format!("link `{name}`: <inertial>"), &link.inertial.origin)?;
    let i = &link.inertial.inertia;
    let entries = [
        ("ixx", i.ixx),
        ("iyy", i.iyy),
        ("izz", i.izz),
        ("ixy", i.ixy),
        ("ixz", i.ixz),
        ("iyz", i.iyz),
    ];
    for (attr, x) in entries {
        if !(x.is_finite() && x.abs() <= MAX_LINK_INERTIA) {
            return Err(format!(
                "link `{name}`: <inertia {attr}=\"{}\">: must be finite with abs <= {MAX_LINK_INERTIA:e} kg m^2",
                written(x)
            ));
        }
    }
    let tensor = entries
        .iter()
        .map(|(a, x)| format!("{a}=\"{}\"", written(*x)))
        .collect::<Vec<_>>()
        .join(" ");
    if m == 0.0 {
        if entries.iter().any(|(_, x)| *x != 0.0) {
            return Err(format!(
                "link `{name}`: <mass value=\"0\"> with <inertia {tensor}>: a link of mass 0 (a frame) has no inertia; give its mass (> 0) or zero inertia"
            ));
        }
        return Ok(());
    }
    for (attr, x) in &entries[..3] {
        if *x <= 0.0 {
            return Err(format!(
                "link `{name}`: <inertia {attr}=\"{}\">: a moment of inertia of a link of mass {} kg must be > 0 kg m^2",
                written(*x),
                written(m)
            ));
        }
    }
    let matrix = Matrix3::new(
        i.ixx, i.ixy, i.ixz, //
        i.ixy, i.iyy, i.iyz, //
        i.ixz, i.iyz, i.izz,
    );
    let mut moments: Vec<f64> = matrix.symmetric_eigenvalues().iter().copied().collect();
    moments.sort_by(f64::total_cmp);
    let listed = moments
        .iter()
        .map(|x| written(*x))
        .collect::<Vec<_>>()
        .join(", ");
    if matrix.cholesky().is_none() || moments[0] <= 0.0 {
        return Err(format!(
            "link `{name}`: <inertia {tensor}>: the tensor must be positive definite (its principal moments are {listed} kg m^2)"
        ));
    }
    let sum: f64 = moments.iter().sum();
    if moments[0] + moments[1] < moments[2] - TRIANGLE_SLACK * sum {
        return Err(format!(
            "link `{name}`: <inertia {tensor}>: the principal moments {listed} kg m^2 break the triangle inequality (each at most the sum of the other two), which every rigid body's satisfy"
        ));
    }
    Ok(())
}

/// An `<origin xyz rpy>`: finite, |xyz| <= MAX_ORIGIN m, |rpy| <= MAX_RPY rad.
fn check_origin(what: &str, origin: &urdf_rs::Pose) -> std::result::Result<(), String> {
    for (attr, values, bound, unit) in [
        ("xyz", origin.xyz.0, MAX_ORIGIN, "m"),
        ("rpy", origin.rpy.0, MAX_RPY, "rad"),
    ] {
        if !values.iter().all(|x| x.is_finite() && x.abs() <= bound) {
            return Err(format!(
                "{what} <origin {attr}=\"{}\">: every value must be finite with abs <= {bound} {unit}",
                values.map(written).join(" ")
            ));
        }
    }
    Ok(())
}

/// A movable joint's `<axis xyz>`: finite components of magnitude at most
/// MAX_AXIS, of length at least MIN_AXIS_NORM; and its `<dynamics>`.
fn check_joint(j: &urdf_rs::Joint) -> std::result::Result<(), String> {
    let name = echo(&j.name);
    let axis = j.axis.xyz.0;
    let norm = Vector3::from(axis).norm();
    if !(axis.iter().all(|x| x.is_finite() && x.abs() <= MAX_AXIS) && norm >= MIN_AXIS_NORM) {
        return Err(format!(
            "joint `{name}`: <axis xyz=\"{}\">: the components must be finite with abs <= {MAX_AXIS:e} and the axis of length >= {MIN_AXIS_NORM:e}",
            axis.map(written).join(" ")
        ));
    }
    if let Some(d) = &j.dynamics {
        for (attr, x) in [("damping", d.damping), ("friction", d.friction)] {
            if !(x.is_finite() && x >= 0.0) {
                return Err(format!(
                    "joint `{name}`: <dynamics {attr}=\"{}\">: must be finite and >= 0",
                    written(x)
                ));
            }
        }
    }
    Ok(())
}

/// A movable joint's `<limit lower upper>`: each a number (not NaN),
/// lower finite or -inf and upper finite or inf (URDF 1.2 writes an absent
/// one as -inf or inf), and lower <= upper but on a continuous joint
/// (whose position limits URDF ignores).
fn check_position_limits(j: &urdf_rs::Joint, continuous: bool) -> std::result::Result<(), String> {
    let (lower, upper) = (j.limit.lower, j.limit.upper);
    let attrs = format!(
        "joint `{}`: <limit lower=\"{}\" upper=\"{}\">",
        echo(&j.name),
        written(lower),
        written(upper)
    );
    if lower.is_nan() || upper.is_nan() || lower == f64::INFINITY || upper == f64::NEG_INFINITY {
        return Err(format!(
            "{attrs}: lower must be a finite number or -inf, upper a finite number or inf (rad or m)"
        ));
    }
    if !continuous && lower > upper {
        return Err(format!("{attrs}: lower is above upper"));
    }
    Ok(())
}

/// Every link's parent joints lead up to a root: a joint whose parent link
/// is its own child, or joints that close a cycle, are refused (their links
/// hang from no root, and would be left out of the arm without a word).
fn check_no_cycle(
    robot: &urdf_rs::Robot,
    parent_joint: &HashMap<&str, &urdf_rs::Joint>,
) -> std::result::Result<(), String> {
    if let Some(j) = robot.joints.iter().find(|j| j.parent.link == j.child.link) {
        let link = echo(&j.child.link);
        return Err(format!(
            "joint `{}`: <parent link=\"{link}\"> is its <child link=\"{link}\">: a cycle of one joint (a link cannot be its own parent); a URDF's joints form a tree from one root link",
            echo(&j.name)
        ));
    }
    // Links whose parent joints are known to lead to a root.
    let mut rooted: std::collections::HashSet<&str> = std::collections::HashSet::new();
    for start in &robot.links {
        // The links of this walk up, and the joint above each.
        let mut walk: HashMap<&str, usize> = HashMap::new();
        let mut above: Vec<&urdf_rs::Joint> = Vec::new();
        let mut link = start.name.as_str();
        loop {
            if rooted.contains(link) {
                break;
            }
            if let Some(&at) = walk.get(link) {
                // above[at..] is the cycle, child to parent.
                let cycle: Vec<&urdf_rs::Joint> = above[at..].iter().rev().copied().collect();
                let mut listed: Vec<String> = cycle
                    .iter()
                    .take(20)
                    .map(|j| {
                        format!(
                            "`{}` (`{}` -> `{}`)",
                            echo(&j.name),
                            echo(&j.parent.link),
                            echo(&j.child.link)
                        )
                    })
                    .collect();
                if cycle.len() > 20 {
                    listed.push(format!("and {} more", cycle.len() - 20));
                }
                return Err(format!(
                    "the joints {} form a cycle (parent link -> child link; each one's child is the next one's parent, the last one's child the first one's parent): a URDF's joints form a tree from one root link",
                    listed.join(", ")
                ));
            }
            walk.insert(link, above.len());
            match parent_joint.get(link) {
                Some(j) => {
                    above.push(j);
                    link = j.parent.link.as_str();
                }
                None => break,
            }
        }
        rooted.extend(walk.into_keys());
    }
    Ok(())
}

/// `<mimic>`: armctl moves every joint of the chain on its own, so a
/// movable joint of the chain with a `<mimic>` (coupled to another joint)
/// is refused; off the chain every joint is locked at zero, whatever its
/// `<mimic>` (the Panda's right finger, to `panda_leftfinger`). A `<mimic>`
/// must name a joint of the file.
fn check_mimic(
    robot: &urdf_rs::Robot,
    path: &[&urdf_rs::Joint],
    on_path: &std::collections::HashSet<&str>,
) -> std::result::Result<(), String> {
    for j in &robot.joints {
        let Some(mimic) = &j.mimic else { continue };
        if !robot.joints.iter().any(|k| k.name == mimic.joint) {
            return Err(format!(
                "joint `{}`: <mimic joint=\"{}\">: the file has no joint of that name",
                echo(&j.name),
                echo(&mimic.joint)
            ));
        }
    }
    if let Some(j) = path.iter().find(|j| movable(j) && j.mimic.is_some()) {
        let leader = j.mimic.as_ref().map_or("", |m| m.joint.as_str());
        let on = if on_path.contains(leader) {
            "on the chain too"
        } else {
            "off the chain, locked at zero"
        };
        return Err(format!(
            "joint `{}`: <mimic joint=\"{}\"> (that joint is {on}): armctl does not simulate coupled (mimic) joints; every joint of the chain moves on its own. Remove the <mimic> to simulate the joint on its own, or end the chain before it with `tip_link`",
            echo(&j.name),
            echo(leader)
        ));
    }
    Ok(())
}

/// At most the first 20 of `count` names, each shortened as every name of
/// the file a message echoes ([`echo`]), then "and N more": a message
/// stays short whatever the file holds.
fn first_names<'a>(names: impl Iterator<Item = &'a str>, count: usize) -> String {
    let mut listed: Vec<String> = names.take(20).map(echo).collect();
    if count > 20 {
        listed.push(format!("and {} more", count - 20));
    }
    listed.join(", ")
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
    let mut links: HashMap<&str, &urdf_rs::Link> = HashMap::new();
    for l in &robot.links {
        // The later of two would silently take the other's place.
        if links.insert(l.name.as_str(), l).is_some() {
            return Err(format!(
                "two <link>s are named `{}`: a link's name must be unique",
                echo(&l.name)
            ));
        }
    }
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    let mut joint_names = std::collections::HashSet::new();
    for j in &robot.joints {
        if !joint_names.insert(j.name.as_str()) {
            return Err(format!(
                "two joints are named `{}`: a joint's name must be unique",
                echo(&j.name)
            ));
        }
        for end in [&j.parent.link, &j.child.link] {
            if !links.contains_key(end.as_str()) {
                return Err(format!(
                    "joint `{}` names link `{}`, which the file does not define",
                    echo(&j.name),
                    echo(end)
                ));
            }
        }
        if parent_joint.insert(j.child.link.as_str(), j).is_some() {
            return Err(format!(
                "link `{}` is the child of two joints",
                echo(&j.child.link)
            ));
        }
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    check_no_cycle(robot, &parent_joint)?;
    for link in &robot.links {
        check_link(link)?;
    }
    for j in &robot.joints {
        check_origin(&format!("joint `{}`:", echo(&j.name)), &j.origin)?;
        if movable(j) {
            check_joint(j)?;
        }
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !parent_joint.contains_key(l))
        .collect();
    let root = match roots.as_slice() {
        [one] => *one,
        // No cycle, yet every link is some joint's child: no links at
        // all, or a joint's parent is not among them.
        [] => {
            return Err(if robot.links.is_empty() {
                "the file has no <link>: an arm needs a root link and one per joint".to_string()
            } else {
                "no root link: every <link> is some joint's child (a joint's parent link is missing from the file?)".to_string()
            })
        }
        many => {
            return Err(format!(
                "the links do not form one tree: {} roots, links that are no joint's child ({}); a URDF's joints form a tree from one root link",
                many.len(),
                first_names(many.iter().copied(), many.len())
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
                return Err(format!(
                    "tip_link `{}` is not a link of the file (links: {})",
                    echo(tip),
                    first_names(names.iter().copied(), names.len())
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
    check_mimic(robot, &path, &on_path)?;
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
            // check_joint has bounded the axis: its norm is finite and > 0.
            let axis = Vector3::from(j.axis.xyz.0);
            let norm = axis.norm();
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
            check_position_limits(j, continuous)?;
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
                position_limits: if continuous || limit.lower >= limit.upper {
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
    if joints.len() > crate::joints::MAX_JOINTS {
        return Err(format!(
            "the chain from `{}` to `{}` has {} revolute, continuous or prismatic joints (`{}` to `{}`); armctl simulates at most {}",
            echo(root),
            echo(link),
            joints.len(),
            echo(&joints[0].name),
            echo(&joints[joints.len() - 1].name),
            crate::joints::MAX_JOINTS
        ));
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
    let chain = SerialChain::new(robot.name.clone(), joints).map_err(|e| e.to_string())?;
    check_mass_matrix(&chain)?;
    Ok(chain)
}

/// The chain's mass matrix at q = 0 is finite and positive definite: every
/// joint moves some mass, with inertia about its axis. The first joint
/// whose leading block is not names the problem (a chain whose links are
/// all frames of mass 0, a point mass on a revolute joint's axis).
fn check_mass_matrix(chain: &SerialChain) -> std::result::Result<(), String> {
    use super::{JointSpace, Plant};
    let n = chain.joint_count();
    let m = chain.mass_matrix(&nalgebra::DVector::zeros(n));
    for k in 1..=n {
        let block = m.view((0, 0), (k, k)).into_owned();
        let finite = block.iter().all(|x| x.is_finite());
        if !finite || block.cholesky().is_none() {
            let j = &chain.joints[k - 1];
            return Err(format!(
                "joint `{}`: the links it moves have no mass or inertia along it (the mass matrix at q = 0 is not {}: M[{}][{}] = {}); give them <mass> and <inertia>",
                echo(&j.name),
                if finite { "positive definite" } else { "finite" },
                k - 1,
                k - 1,
                written(m[(k - 1, k - 1)])
            ));
        }
    }
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_LINK: &str = include_str!("../../../../robots/two-link/two-link.urdf");

    /// The two-link URDF with each `from` replaced by `to` (each found once).
    fn two_link(changes: &[(&str, &str)]) -> String {
        let mut text = TWO_LINK.to_string();
        for (from, to) in changes {
            assert_eq!(text.matches(from).count(), 1, "{from}");
            text = text.replacen(from, to, 1);
        }
        text
    }

    /// The message of a URDF text that must be refused as bad input.
    fn refused(text: &str, tip: Option<&str>) -> String {
        let e = SerialChain::from_urdf_str(text, tip, "arm.urdf").unwrap_err();
        assert!(e.is_bad_input(), "{e}");
        let m = e.to_string();
        assert!(m.starts_with("arm.urdf: "), "{m}");
        m
    }

    const JOINT2_PARENT: &str = "<parent link=\"link1\"/>\n    <child link=\"link2\"/>";

    #[test]
    fn a_joint_whose_parent_is_its_child_is_a_cycle_not_a_dropped_link() {
        // Was: joint2 and link2's 3 kg silently left out (a 1-joint arm).
        let text = two_link(&[(
            JOINT2_PARENT,
            "<parent link=\"link2\"/>\n    <child link=\"link2\"/>",
        )]);
        for tip in [None, Some("link2"), Some("tip")] {
            let m = refused(&text, tip);
            assert!(
                m.contains("joint `joint2`") && m.contains("cycle") && m.contains("its own parent"),
                "{m}"
            );
        }
    }

    #[test]
    fn no_root_link_without_a_cycle_is_refused_not_a_panic() {
        // Found by the urdf fuzz target: was `unreachable!` ("a tree
        // without cycles has a root").
        let m = refused(r#"<robot name="r"></robot>"#, None);
        assert!(m.contains("no <link>"), "{m}");
        let ghost = r#"<robot name="r">
  <link name="a"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j" type="revolute"><parent link="ghost"/><child link="a"/><axis xyz="0 0 1"/><limit effort="1" velocity="1" lower="-1" upper="1"/></joint>
</robot>"#;
        let m = refused(ghost, None);
        assert!(m.contains("no root link") || m.contains("ghost"), "{m}");
    }

    #[test]
    fn a_number_urdf_rs_cannot_read_is_named_with_its_link_element_and_line() {
        // Was: "not a valid URDF file: custom: invalid float literal".
        let mass = TWO_LINK
            .lines()
            .find(|l| l.contains("<mass"))
            .unwrap()
            .trim()
            .to_string();
        let line = TWO_LINK.lines().position(|l| l.contains("<mass")).unwrap() + 1;
        for (to, needle) in [
            (
                "<mass value=\"1,5\"/>".to_string(),
                format!(
                    "link `link1`: <mass value=\"1,5\"> (line {line}): `value` must be a number"
                ),
            ),
            (
                "<mass value=\"\"/>".to_string(),
                format!("link `link1`: <mass value=\"\"> (line {line}): `value` must be a number"),
            ),
            (
                "<mass/>".to_string(),
                format!("link `link1`: <mass> (line {line}) has no `value`: it needs a number"),
            ),
        ] {
            let m = refused(&TWO_LINK.replacen(&mass, &to, 1), None);
            assert!(m.contains(&needle), "{needle:?} not in {m}");
        }
        let axis = TWO_LINK
            .lines()
            .find(|l| l.contains("<axis"))
            .unwrap()
            .trim();
        let m = refused(&TWO_LINK.replacen(axis, "<axis xyz=\"0 1\"/>", 1), None);
        assert!(
            m.contains("joint `joint1`: <axis xyz=\"0 1\">")
                && m.contains("3 numbers separated by spaces"),
            "{m}"
        );
        // Not a number's fault: urdf-rs's own message.
        let m = refused(&TWO_LINK.replacen("</robot>", "<link", 1), None);
        assert!(m.contains("not a valid URDF file: "), "{m}");
    }

    #[test]
    fn two_links_of_one_name_are_refused() {
        // Was: the later one silently took the other's place (its mass in
        // the arm), while two joints of one name were refused.
        let text = TWO_LINK.replacen("<link name=\"link2\"", "<link name=\"link1\"", 1);
        let m = refused(&text, None);
        assert!(m.contains("two <link>s are named `link1`"), "{m}");
        let m = refused(
            &TWO_LINK.replacen("name=\"joint2\"", "name=\"joint1\"", 1),
            None,
        );
        assert!(m.contains("two joints are named `joint1`"), "{m}");
    }

    #[test]
    fn many_roots_are_counted_and_the_first_twenty_named() {
        // Was: every root listed, 225 KB for 3001 of them.
        let orphans: String = (0..3000)
            .map(|i| format!("<link name=\"orphan_{i:05}_{}\"/>\n", "x".repeat(60)))
            .collect();
        let text = TWO_LINK.replacen("</robot>", &format!("{orphans}</robot>"), 1);
        let m = refused(&text, None);
        assert!(m.contains("3001 roots"), "{m}");
        assert!(m.contains("and 2981 more"), "{m}");
        assert!(m.len() < 2500, "{} bytes", m.len());
    }

    #[test]
    fn joints_that_close_a_cycle_are_named_as_a_cycle() {
        // joint1 hangs link1 from `tip`: tip -> link1 -> link2 -> tip. Was:
        // "no revolute, continuous or prismatic joint from `base` to `base`".
        let text = two_link(&[("<parent link=\"base\"/>", "<parent link=\"tip\"/>")]);
        for tip in [None, Some("link2")] {
            let m = refused(&text, tip);
            assert!(m.contains("form a cycle"), "{m}");
            for part in [
                "`joint1` (`tip` -> `link1`)",
                "`joint2` (`link1` -> `link2`)",
                "`tip_joint` (`link2` -> `tip`)",
            ] {
                assert!(m.contains(part), "{part} not in {m}");
            }
        }
        // Every link some joint's child: a cycle too.
        let text = two_link(&[
            ("<parent link=\"base\"/>", "<parent link=\"tip\"/>"),
            ("<link name=\"base\"/>", ""),
        ]);
        assert!(refused(&text, None).contains("form a cycle"));
    }

    #[test]
    fn a_mimic_joint_on_the_chain_is_refused_and_off_it_locked() {
        let mimic =
            "<axis xyz=\"0 -1 0\"/>\n    <limit lower=\"-3.14159\" upper=\"3.14159\" effort=\"75\"";
        let text = two_link(&[(
            mimic,
            &mimic.replace(
                "<axis xyz=\"0 -1 0\"/>",
                "<axis xyz=\"0 -1 0\"/><mimic joint=\"joint1\" multiplier=\"2\"/>",
            ),
        )]);
        let m = refused(&text, None);
        assert!(
            m.contains("joint `joint2`")
                && m.contains("<mimic joint=\"joint1\">")
                && m.contains("coupled"),
            "{m}"
        );
        // Off the chain (past tip_link link1) it is locked at zero, as any
        // joint there is: the arm is joint1 alone.
        let chain = SerialChain::from_urdf_str(&text, Some("link1"), "arm.urdf").unwrap();
        assert_eq!(chain.joint_names(), ["joint1"]);
        // A mimic must name a joint of the file.
        let text = two_link(&[(
            mimic,
            &mimic.replace(
                "<axis xyz=\"0 -1 0\"/>",
                "<axis xyz=\"0 -1 0\"/><mimic joint=\"nope\"/>",
            ),
        )]);
        let m = refused(&text, Some("link1"));
        assert!(
            m.contains("<mimic joint=\"nope\">") && m.contains("no joint"),
            "{m}"
        );
    }

    #[test]
    fn position_limits_must_be_numbers_in_order() {
        let limit = "<limit lower=\"-3.14159\" upper=\"3.14159\" effort=\"75\"";
        for (lower, upper, needle) in [
            ("NaN", "0.1", "lower=\"NaN\" upper=\"0.1\""),
            ("-0.1", "nan", "upper=\"NaN\""),
            ("inf", "inf", "lower=\"inf\""),
            ("-inf", "-inf", "upper=\"-inf\""),
            ("0.2", "0.1", "lower is above upper"),
        ] {
            let text = two_link(&[(
                limit,
                &format!("<limit lower=\"{lower}\" upper=\"{upper}\" effort=\"75\""),
            )]);
            let m = refused(&text, None);
            assert!(m.contains("joint `joint2`") && m.contains(needle), "{m}");
        }
        // Infinite bounds of the right sign (URDF 1.2's absent limits), a
        // one-sided limit and lower = upper (none) load.
        for (lower, upper, limits) in [
            ("-inf", "inf", (f64::NEG_INFINITY, f64::INFINITY)),
            ("-inf", "0.5", (f64::NEG_INFINITY, 0.5)),
            ("0.3", "0.3", (f64::NEG_INFINITY, f64::INFINITY)),
            ("-0.1", "0.1", (-0.1, 0.1)),
        ] {
            let text = two_link(&[(
                limit,
                &format!("<limit lower=\"{lower}\" upper=\"{upper}\" effort=\"75\""),
            )]);
            let chain = SerialChain::from_urdf_str(&text, None, "arm.urdf").unwrap();
            assert_eq!(chain.joints[1].position_limits, limits, "{lower} {upper}");
        }
        let v12 = TWO_LINK.replace(
            "<robot name=\"two_link\">",
            "<robot name=\"two_link\" version=\"1.2\">",
        );
        let v12 = v12.replacen(limit, "<limit effort=\"75\"", 1);
        let chain = SerialChain::from_urdf_str(&v12, None, "arm.urdf").unwrap();
        assert_eq!(
            chain.joints[1].position_limits,
            (f64::NEG_INFINITY, f64::INFINITY)
        );
    }

    /// A chain of `n` revolute joints.
    fn chain_of(n: usize) -> String {
        let mut text = String::from("<robot name=\"many\"><link name=\"base\"/>");
        for i in 0..n {
            let parent = if i == 0 {
                "base".to_string()
            } else {
                format!("l{}", i - 1)
            };
            text += &format!(
                "<link name=\"l{i}\"><inertial><mass value=\"1\"/><inertia ixx=\"0.1\" iyy=\"0.1\" izz=\"0.1\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial></link><joint name=\"j{i}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"l{i}\"/><axis xyz=\"0 0 1\"/><origin xyz=\"0 0 0.1\"/></joint>"
            );
        }
        text + "</robot>"
    }

    #[test]
    fn a_chain_of_more_than_64_joints_is_refused_when_read() {
        let max = crate::joints::MAX_JOINTS;
        let chain = SerialChain::from_urdf_str(&chain_of(max), None, "arm.urdf").unwrap();
        assert_eq!(chain.joints.len(), max);
        let m = refused(&chain_of(70), None);
        assert!(
            m.contains("70 revolute, continuous or prismatic joints")
                && m.contains("`j0` to `j69`")
                && m.contains("at most 64"),
            "{m}"
        );
    }
}
