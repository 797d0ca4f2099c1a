//! Scenario files: the TOML format, its validation, and the assembly of a
//! run's parts. This is the only module that knows about files and fields;
//! everything below it takes plain validated structs.
//!
//! The format is documented in `docs/SCENARIOS.md`.

mod friction;
mod locate;
mod preset;
pub mod sweep;
pub mod tuning;

pub use friction::{FrictionSection, JointFriction};
pub use preset::{FaftpcPreset, FaftpcSection};

/// Reads a `T` from a section's TOML tree; an error is (the dotted key under
/// `section` where reading stopped, what is wrong). The one way the sections
/// built from trees (the FAFTPC presets, per-joint friction) name a key.
fn read_tree<T: serde::de::DeserializeOwned>(
    tree: toml::Table,
    section: &str,
) -> std::result::Result<T, (String, String)> {
    serde_path_to_error::deserialize(toml::Value::Table(tree)).map_err(|e| {
        let path = e.path().to_string();
        let key = if path == "." {
            section.to_string()
        } else {
            format!("{section}.{path}")
        };
        (key, e.into_inner().message().trim_end().to_string())
    })
}

use crate::control::{
    Afsmc, AfsmcGains, ComputedTorque, Controller, CtcGains, Faftpc, PdController, PdGains,
    PidController, PidGains, SlidingMode, SmcGains, ZeroTorque,
};
use crate::error::{Error, Result};
#[cfg(test)]
use crate::friction::LuGreParameters;
use crate::input::{echo, number as echo_number};
use crate::integrate::IntegrationMethod;
use crate::joints::PerJoint;
use crate::plant::{ArmParameters, JointSpace, PhysicalParameters, Plant, SerialChain, TwoLinkArm};
use crate::sim::{
    ActuatorConfig, ArmSimulation, ArmWithFriction, QuinticMove, Reference, Sensor, SensorConfig,
    SimResult, SimSettings, Simulation, SineSum,
};
use crate::{JointStorage, JointVector};
use nalgebra::{DefaultAllocator, U1};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Longest simulated time accepted (s).
pub const MAX_DURATION: f64 = 3600.0;

/// Smallest `sim.atol` accepted: the smallest state scale (the bristle
/// deflection, LuGre's vs: 1e-3) times the machine epsilon (2.2e-16),
/// rounded up; a smaller tolerance asks for less than the state's rounding.
pub const MIN_ATOL: f64 = 1e-18;

/// Smallest `sim.atol / sim.rtol` accepted: below it the integrator's first
/// step from rest (about 0.01 (atol / rtol) / |acceleration|) is under the
/// 1e-14 s that counts as collapsed (the paper arm fails at <= 1e-14).
pub const MIN_ATOL_PER_RTOL: f64 = 1e-12;

/// Most control samples (trace rows) accepted in one run.
pub const MAX_SAMPLES: f64 = 2.0e6;

/// A scenario file, as written (all defaults filled in after loading).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Free text shown in reports.
    #[serde(default)]
    pub description: String,
    /// Simulated time (s).
    #[serde(default = "default_duration")]
    pub duration: f64,
    /// Seed of every random stream of the run (sensor noise).
    #[serde(default)]
    pub seed: u64,
    /// The arm and its initial state.
    #[serde(default)]
    pub plant: PlantSection,
    /// Joint friction (the same model on both joints).
    #[serde(default)]
    pub friction: FrictionSection,
    /// The controller (`kind` defaults to "faftpc").
    #[serde(default, deserialize_with = "controller_kind_default")]
    pub controller: ControllerSection,
    /// Loop and integrator settings.
    #[serde(default)]
    pub sim: SimSection,
    /// What is measured.
    #[serde(default)]
    pub sensor: SensorConfig,
    /// Torque limits.
    #[serde(default)]
    pub actuator: ActuatorSection,
    /// The reference trajectory: without the table, the paper's (Eq. 43)
    /// on the two-link arm and holding `plant.q0` on any other arm; a table
    /// without `kind` is the paper's.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "reference_kind_default"
    )]
    pub reference: Option<ReferenceSection>,
    /// What `armctl run` writes of the trajectory: without the table (the
    /// default), `trajectory.csv` with every column, and the resolved file
    /// leaves the table out.
    #[serde(default, skip_serializing_if = "OutputSection::is_default")]
    pub output: OutputSection,
}

/// `[output]`: the trajectory file `armctl run` writes.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSection {
    /// The trajectory's format.
    pub trajectory: TrajectoryFormat,
    /// The trajectory's columns, in the file's order (names of
    /// [`crate::sim::column_names`], each once, at least one); `None` (the
    /// default): every column, in the order of `docs/SCENARIOS.md`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub columns: Option<Vec<String>>,
}

impl OutputSection {
    /// Whether this is the default (`trajectory.csv`, every column).
    pub fn is_default(&self) -> bool {
        *self == OutputSection::default()
    }

    /// The file name of the trajectory in a run's directory.
    pub fn trajectory_file(&self) -> &'static str {
        match self.trajectory {
            TrajectoryFormat::Csv => "trajectory.csv",
            TrajectoryFormat::Npy => "trajectory.npy",
        }
    }

    /// The indices, into the columns of an arm of `joints` joints, of the
    /// trajectory's columns in file order; an error names
    /// `output.columns[i]`, the name and the names allowed.
    pub fn column_indices(&self, joints: usize) -> Result<Vec<usize>> {
        let all = crate::sim::column_names(joints);
        let Some(columns) = &self.columns else {
            return Ok((0..all.len()).collect());
        };
        if columns.is_empty() {
            return Err(Error::invalid(
                "output.columns",
                "[]",
                "at least one column (leave the key out for every column)",
            ));
        }
        let mut indices = Vec::with_capacity(columns.len());
        for (i, name) in columns.iter().enumerate() {
            let key = format!("output.columns[{i}]");
            let value = format!("\"{name}\"");
            let Some(index) = all.iter().position(|c| c == name) else {
                return Err(Error::invalid(
                    key,
                    value,
                    format!("a column of this {joints}-joint arm: {}", all.join(", ")),
                ));
            };
            if indices.contains(&index) {
                return Err(Error::invalid(key, value, "each column once"));
            }
            indices.push(index);
        }
        Ok(indices)
    }
}

/// The format of a run's trajectory file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrajectoryFormat {
    /// `trajectory.csv`: a header line of column names, then a line per
    /// row, each value the shortest text that reads back to the same bits.
    #[default]
    Csv,
    /// `trajectory.npy`: NumPy's format (version 1.0), a one-dimensional
    /// array of records with a little-endian f64 field per column, named as
    /// the CSV's header (`numpy.load` reads it, and `pandas.DataFrame` of
    /// it has the CSV's columns); the values' bits as simulated.
    Npy,
}

/// Reads a section chosen by `tag`, which defaults to `default` when the
/// table leaves it out (every key of a file is optional).
fn with_default_tag<'de, D: serde::Deserializer<'de>, T: serde::de::DeserializeOwned>(
    deserializer: D,
    tag: &str,
    default: &str,
) -> std::result::Result<T, D::Error> {
    use serde::de::Error as _;
    let mut table = toml::Table::deserialize(deserializer)?;
    let defaulted = !table.contains_key(tag);
    if defaulted {
        table.insert(tag.into(), toml::Value::String(default.into()));
    }
    T::deserialize(toml::Value::Table(table)).map_err(|e| {
        let m = e.message().trim_end();
        if defaulted {
            D::Error::custom(format!(
                "{m} (no `{tag}` given: the default, {tag} = \"{default}\", was read)"
            ))
        } else {
            D::Error::custom(m)
        }
    })
}

fn controller_kind_default<'de, D: serde::Deserializer<'de>>(
    deserializer: D,
) -> std::result::Result<ControllerSection, D::Error> {
    with_default_tag(deserializer, "kind", "faftpc")
}

fn reference_kind_default<'de, D: serde::Deserializer<'de>>(
    deserializer: D,
) -> std::result::Result<Option<ReferenceSection>, D::Error> {
    with_default_tag(deserializer, "kind", "paper").map(Some)
}

fn default_duration() -> f64 {
    20.0
}

/// Which arm parameters to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PlantPreset {
    /// The paper's lumped values (a = 6.7, b = 3.4, c = 3, d = 0, e1 = -7/12, e2 = 9.8).
    #[default]
    Paper,
    /// Physical link parameters from `[plant.physical]`.
    Physical,
    /// Lumped parameters from `[plant.lumped]`.
    Custom,
    /// A serial arm from the URDF file `plant.urdf` (implied by `urdf`).
    Urdf,
}

/// `[actuator]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ActuatorSection {
    /// `|tau_i| <= torque_limit[i]` (N m): one number for every joint or
    /// one per joint, `inf` for none. Not given: a URDF arm's `<limit
    /// effort>` (inf where it is 0 or absent), no limit on the two-link arm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque_limit: Option<PerJoint>,
}

fn zero_per_joint() -> PerJoint {
    PerJoint::all(0.0)
}

/// `[plant]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSection {
    /// "paper", "physical" or "custom" (the two-link arm), or "urdf" (the
    /// arm of `urdf`; implied when `urdf` is given).
    #[serde(default)]
    pub preset: PlantPreset,
    /// A URDF file (relative to the scenario file) describing a serial arm
    /// of any number of joints, instead of the two-link arm; the resolved
    /// scenario gives its absolute path.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub urdf: Option<String>,
    /// With `urdf`: the last link of the chain to simulate (joints past it
    /// or off it are locked, their links' inertia lumped into the link they
    /// hang from); needed where the arm branches.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tip_link: Option<String>,
    /// Initial positions (rad): one number for every joint or one per joint.
    #[serde(default = "zero_per_joint")]
    pub q0: PerJoint,
    /// Initial velocities (rad/s): one number for every joint or one per joint.
    #[serde(default = "zero_per_joint")]
    pub v0: PerJoint,
    /// Physical parameters (preset "physical").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physical: Option<PhysicalParameters>,
    /// Lumped parameters (preset "custom").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lumped: Option<ArmParameters>,
    /// The model the controllers use: "exact" (this plant's rigid body) or
    /// "paper" (the paper preset, whatever the two-link plant: model error).
    #[serde(default)]
    pub nominal: NominalModel,
}

/// Which rigid-body model the controllers are given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum NominalModel {
    /// The plant's own M, C, G.
    #[default]
    Exact,
    /// The paper preset's.
    Paper,
}

impl Default for PlantSection {
    fn default() -> Self {
        Self {
            preset: PlantPreset::Paper,
            urdf: None,
            tip_link: None,
            q0: zero_per_joint(),
            v0: zero_per_joint(),
            physical: None,
            lumped: None,
            nominal: NominalModel::Exact,
        }
    }
}

/// `[controller]`, selected by `kind`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ControllerSection {
    /// Zero torque.
    None {},
    /// PD with gravity compensation.
    Pd(PdGains),
    /// PID with gravity compensation and anti-windup.
    Pid(PidGains),
    /// Computed torque on the nominal model.
    Ctc(CtcGains),
    /// Classical sliding mode with a boundary layer.
    Smc(SmcGains),
    /// The textbook adaptive fuzzy sliding-mode controller.
    Afsmc(AfsmcGains),
    /// The paper's controller (preset "paper" or "repaired", with overrides).
    Faftpc(Box<FaftpcSection>),
}

impl Default for ControllerSection {
    /// The paper's controller as printed.
    fn default() -> Self {
        ControllerSection::Faftpc(Box::default())
    }
}

/// `[sim]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSection {
    /// Control period (s).
    pub control_period: f64,
    /// Integrator relative tolerance.
    pub rtol: f64,
    /// Integrator absolute tolerance.
    pub atol: f64,
    /// Speed above which the run counts as diverged (rad/s).
    pub max_speed: f64,
    /// Write one trajectory row every this many control periods.
    pub log_every: usize,
    /// "auto" (the default), "dormand-prince" or "rosenbrock".
    pub method: IntegrationMethod,
}

impl Default for SimSection {
    fn default() -> Self {
        let s = SimSettings::default();
        Self {
            control_period: s.control_period,
            rtol: s.rtol,
            atol: s.atol,
            max_speed: s.max_speed,
            log_every: s.log_every,
            method: s.method,
        }
    }
}

/// `[reference]`, selected by `kind`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ReferenceSection {
    /// The paper's Eq. 43.
    Paper {},
    /// A constant set point.
    Hold {
        /// Positions (rad): one number for every joint or one per joint.
        q: PerJoint,
    },
    /// Sums of sines per joint: `[[reference.joint]]`, one table per joint.
    Sines {
        /// One sum per joint, root to tip.
        joint: Vec<SineSum>,
    },
    /// A smooth point-to-point (quintic) move of every joint.
    Quintic(QuinticMove),
}

impl Default for ReferenceSection {
    fn default() -> Self {
        ReferenceSection::Paper {}
    }
}

/// The arm a scenario describes.
#[derive(Debug, Clone, PartialEq)]
pub enum ScenarioArm {
    /// The two-link arm in closed form.
    TwoLink(TwoLinkArm),
    /// A serial chain read from URDF.
    Chain(Arc<SerialChain>),
}

impl ScenarioArm {
    /// The number of joints.
    pub fn joints(&self) -> usize {
        match self {
            ScenarioArm::TwoLink(_) => 2,
            ScenarioArm::Chain(c) => c.joint_count(),
        }
    }
}

/// What [`Scenario::simulation`] is built from, validated.
struct Parts {
    friction: Vec<crate::friction::FrictionModel>,
    q0: Vec<f64>,
    v0: Vec<f64>,
    actuator: ActuatorConfig,
    reference: Reference,
}

/// URDF chains already read, by canonical path and tip link: a sweep reads
/// its base scenario's URDF once and shares the chain, read-only, with the
/// scenarios of all its runs on every thread (a run cannot change the
/// file: the axes set numbers).
#[derive(Debug, Clone, Default)]
pub(crate) struct ChainCache {
    chains: Arc<Vec<ChainEntry>>,
}

/// One URDF chain read: (canonical path, tip link, chain).
type ChainEntry = (PathBuf, Option<String>, Arc<SerialChain>);

impl ChainCache {
    /// The chain read from `path` (canonical) to `tip_link`, if read.
    fn get(&self, path: &Path, tip_link: Option<&str>) -> Option<Arc<SerialChain>> {
        self.chains
            .iter()
            .find(|(p, tip, _)| p == path && tip.as_deref() == tip_link)
            .map(|(_, _, chain)| chain.clone())
    }

    fn insert(&mut self, path: PathBuf, tip_link: Option<String>, chain: Arc<SerialChain>) {
        Arc::make_mut(&mut self.chains).push((path, tip_link, chain));
    }
}

/// A loaded, validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file's content with every default filled in.
    pub spec: ScenarioFile,
    /// Where it came from (for messages).
    pub source: String,
    /// The URDF chain of `plant.urdf`, read once.
    chain: Option<Arc<SerialChain>>,
}

/// A file's TOML text parsed once, for everything a load asks of it: its
/// kind ([`TomlDoc::keys`]), the checks on its tree and the struct read
/// from it. The tree is toml's own (values kept as written), so a file
/// whose values do not fit a number (a seed past 2^64 - 1, 1e400) still
/// has one.
pub struct TomlDoc<'a> {
    text: &'a str,
    doc: std::result::Result<toml::Spanned<toml::de::DeTable<'a>>, toml::de::Error>,
}

/// The keys that tell a file's kind, found in one pass over its top level:
/// `base` or `axis` make a sweep file, `train` or `objective` a tuning file.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FileKeys {
    /// The first of `base`, `axis` the file has at its top level.
    pub sweep: Option<&'static str>,
    /// The first of `train`, `objective` the file has at its top level.
    pub tuning: Option<&'static str>,
}

const SWEEP_KEYS: [&str; 2] = ["base", "axis"];
const TUNING_KEYS: [&str; 2] = ["train", "objective"];

impl<'a> TomlDoc<'a> {
    /// Parses `text` (once; a syntax error is kept for the reader to report).
    pub fn parse(text: &'a str) -> Self {
        Self {
            text,
            doc: toml::de::DeTable::parse(text),
        }
    }

    /// The text.
    pub fn text(&self) -> &'a str {
        self.text
    }

    /// The top-level table, where the text parses.
    fn table(&self) -> Option<&toml::de::DeTable<'a>> {
        self.doc.as_ref().ok().map(|d| d.get_ref())
    }

    /// Whether the text parses as TOML.
    pub(crate) fn parses(&self) -> bool {
        self.doc.is_ok()
    }

    /// Whether the text parses and has `key` at its top level.
    pub(crate) fn has(&self, key: &str) -> bool {
        self.table()
            .is_some_and(|t| t.iter().any(|(k, _)| k.get_ref() == key))
    }

    /// The keys that make the text a sweep or a tuning file, decided from
    /// the top-level keys and table headers alone: from the tree where the
    /// text parses; else from a scan of the lines before the first table
    /// header (`key = ...`) and of every table header (`[[axis]]`, `[axis]`,
    /// `[base.x]`), so that a file with a syntax error is still told apart.
    pub fn keys(&self) -> FileKeys {
        if self.table().is_some() {
            let first = |keys: &[&'static str]| keys.iter().copied().find(|k| self.has(k));
            return FileKeys {
                sweep: first(&SWEEP_KEYS),
                tuning: first(&TUNING_KEYS),
            };
        }
        let first_segment = |key: &str| -> String {
            let key = key.trim();
            let head = key.split('.').next().unwrap_or("").trim();
            head.trim_matches(|c| c == '"' || c == '\'').to_string()
        };
        let mut found = FileKeys::default();
        let mut top_level = true;
        for line in self.text.lines() {
            let line = line.trim_start();
            let key = if let Some(rest) = line.strip_prefix('[') {
                top_level = false;
                let rest = rest.strip_prefix('[').unwrap_or(rest);
                rest.split(']').next().map(first_segment)
            } else if top_level && !line.starts_with('#') {
                line.split_once('=').map(|(k, _)| first_segment(k))
            } else {
                None
            };
            if let Some(key) = key {
                let hit = |keys: &[&'static str]| keys.iter().copied().find(|k| *k == key);
                found.sweep = found.sweep.or_else(|| hit(&SWEEP_KEYS));
                found.tuning = found.tuning.or_else(|| hit(&TUNING_KEYS));
            }
            if found.sweep.is_some() && found.tuning.is_some() {
                break;
            }
        }
        found
    }

    /// The value of `plant.preset`, echoed, where `[plant]` has both
    /// `preset` and `urdf` and the preset is not "urdf"; None otherwise.
    /// `preset` defaults to "paper", so the struct read cannot tell a preset
    /// written beside `urdf` from none: the file's tree can.
    fn preset_beside_urdf(&self) -> Option<String> {
        let (_, plant) = self.table()?.iter().find(|(k, _)| k.get_ref() == "plant")?;
        let plant = plant.get_ref();
        let preset = plant.get("preset")?;
        plant.get("urdf")?;
        if preset.get_ref().as_str() == Some("urdf") {
            return None;
        }
        use serde::de::IntoDeserializer as _;
        let written = toml::Value::deserialize(preset.clone().into_deserializer())
            .map(|v| v.to_string())
            .unwrap_or_else(|_| {
                let span = preset.span();
                self.text.get(span).unwrap_or("").to_string()
            });
        Some(echo(&written))
    }

    /// Reads `T` from the tree (the messages of `locate::from_doc`).
    pub(crate) fn read<T: serde::de::DeserializeOwned>(self) -> std::result::Result<T, String> {
        locate::from_doc(self.text, self.doc)
    }
}

/// Largest magnitude of a joint position accepted, in `plant.q0` and
/// `armctl dynamics --q` (rad, or m for a prismatic joint).
pub const MAX_POSITION: f64 = 100.0;

/// The checks of an arm's state that `plant.q0` and `plant.v0` pass, and
/// `armctl dynamics --q --v` too: every position finite with abs <=
/// [`MAX_POSITION`], every velocity finite with abs <= `max_speed`
/// (`sim.max_speed`). `keys` name q and v in the message, each entry by
/// its index (`plant.q0[2]`, `--v[2]`).
pub fn check_state(q: &[f64], v: &[f64], max_speed: f64, keys: [&str; 2]) -> Result<()> {
    if let Some((i, x)) = q
        .iter()
        .enumerate()
        .find(|(_, x)| !(x.is_finite() && x.abs() <= MAX_POSITION))
    {
        return Err(Error::invalid(
            format!("{}[{i}]", keys[0]),
            x,
            format!("must be a finite position with abs <= {MAX_POSITION} rad (m for a prismatic joint)"),
        ));
    }
    if let Some((i, x)) = v
        .iter()
        .enumerate()
        .find(|(_, x)| !(x.is_finite() && x.abs() <= max_speed))
    {
        return Err(Error::invalid(
            format!("{}[{i}]", keys[1]),
            x,
            format!("must be a finite velocity with abs <= sim.max_speed = {max_speed} (rad/s, or m/s for a prismatic joint)"),
        ));
    }
    Ok(())
}

/// The start `q` (`key`, `plant.q0`) of a URDF arm within each joint's
/// `<limit lower upper>` where the file gives them (lower < upper; lower =
/// upper and a continuous joint read as none): armctl does not enforce
/// position limits (no joint-limit contact in the model), so a start
/// outside them would simulate an arm the file says cannot be there.
pub fn check_within_position_limits(chain: &SerialChain, q: &[f64], key: &str) -> Result<()> {
    for (i, (j, &x)) in chain.joints.iter().zip(q).enumerate() {
        let (lower, upper) = j.position_limits;
        if !(lower..=upper).contains(&x) {
            return Err(Error::invalid(
                format!("{key}[{i}]"),
                x,
                format!(
                    "outside joint `{}`'s position limits [{}, {}] (its URDF <limit lower upper>): armctl does not enforce position limits (there is no joint-limit contact in the model), so the start must be within them",
                    echo(&j.name),
                    crate::plant::written(lower),
                    crate::plant::written(upper)
                ),
            ));
        }
    }
    Ok(())
}

/// The key that makes `text` a sweep file (`base` or `axis`, at the top
/// level), if one does ([`TomlDoc::keys`], which tells both kinds in one
/// parse).
pub fn sweep_key(text: &str) -> Option<&'static str> {
    TomlDoc::parse(text).keys().sweep
}

/// The key that makes `text` a tuning file (`train` or `objective`, at the
/// top level, which a tuning file must have and a scenario or sweep cannot),
/// if one does; told apart as [`sweep_key`] tells a sweep file.
pub fn tuning_key(text: &str) -> Option<&'static str> {
    TomlDoc::parse(text).keys().tuning
}

/// The bytes of a file the scenario code reads (a scenario, sweep or
/// tuning file): a regular file of at most [`crate::input::MAX_FILE_BYTES`]
/// (`/dev/zero` would fill the memory); an error names the file.
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    crate::input::read_bounded(path).map_err(|message| Error::Scenario {
        file: echo(&path.display().to_string()),
        message,
    })
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn from_path(path: &Path) -> Result<Self> {
        Self::from_bytes(&read_file(path)?, &path.display().to_string())
    }

    /// Parses and validates raw bytes (which may be anything).
    pub fn from_bytes(bytes: &[u8], label: &str) -> Result<Self> {
        let text = crate::input::utf8_text(bytes).map_err(|message| Error::Scenario {
            file: label.into(),
            message,
        })?;
        Self::from_toml_str(text, label)
    }

    /// Parses and validates TOML text.
    pub fn from_toml_str(text: &str, label: &str) -> Result<Self> {
        Self::from_toml_str_cached(text, label, &ChainCache::default())
    }

    /// [`Self::from_toml_str`], taking a URDF chain from `chains` where it
    /// holds the file and tip link already (a sweep's runs).
    pub(crate) fn from_toml_str_cached(
        text: &str,
        label: &str,
        chains: &ChainCache,
    ) -> Result<Self> {
        Self::from_doc_cached(TomlDoc::parse(text), label, chains)
    }

    /// [`Self::from_toml_str`] of text already parsed (`armctl check`, which
    /// parsed it to tell its kind).
    pub fn from_doc(doc: TomlDoc<'_>, label: &str) -> Result<Self> {
        Self::from_doc_cached(doc, label, &ChainCache::default())
    }

    fn from_doc_cached(doc: TomlDoc<'_>, label: &str, chains: &ChainCache) -> Result<Self> {
        let text = doc.text();
        let err = |message: String| Error::Scenario {
            file: label.into(),
            message,
        };
        let has_content = text.lines().any(|l| {
            let l = l.trim();
            !l.is_empty() && !l.starts_with('#')
        });
        if !has_content {
            return Err(err(
                "the file is empty: a scenario needs at least one key (for example `duration = 20.0`)".into(),
            ));
        }
        let keys = doc.keys();
        if let Some(key) = keys.sweep {
            return Err(err(format!(
                "this is a sweep file (it has `{key}`), not a scenario: run it with `armctl sweep {label}` (`armctl check` checks a sweep file with its base scenario)"
            )));
        }
        if let Some(key) = keys.tuning {
            return Err(err(format!(
                "this is a tuning file (it has `{key}`), not a scenario: run it with `armctl tune {label}` (`armctl check` checks a tuning file with its cases' scenarios)"
            )));
        }
        // Taken from the tree before reading the struct takes it, reported
        // after (an error of the struct comes first, as it always has).
        let preset_beside_urdf = doc.preset_beside_urdf();
        let mut spec: ScenarioFile = doc.read().map_err(err)?;
        if let Some(preset) = preset_beside_urdf {
            let cause = Error::invalid(
                "plant.preset",
                preset,
                "a URDF arm takes no preset (leave it out, or write \"urdf\"): `plant.urdf` is the arm, and the presets describe the two-link arm",
            );
            return Err(Error::ScenarioValidation {
                file: label.into(),
                message: cause.scenario_message(),
                cause: Box::new(cause),
            });
        }
        if spec.plant.preset == PlantPreset::Physical && spec.plant.physical.is_none() {
            spec.plant.physical = Some(PhysicalParameters::default());
        }
        Self::from_spec_cached(spec, label, chains)
    }

    /// Validates an in-memory scenario (for programs that build or modify
    /// one); a relative `plant.urdf` is taken relative to the directory of
    /// `label` (a file's path).
    pub fn from_spec(spec: ScenarioFile, label: &str) -> Result<Self> {
        Self::from_spec_cached(spec, label, &ChainCache::default())
    }

    fn from_spec_cached(spec: ScenarioFile, label: &str, chains: &ChainCache) -> Result<Self> {
        let invalid = |cause: Error| Error::ScenarioValidation {
            file: label.into(),
            message: cause.scenario_message(),
            cause: Box::new(cause),
        };
        let mut scenario = Scenario {
            spec,
            source: label.into(),
            chain: None,
        };
        scenario.load_chain(chains).map_err(invalid)?;
        scenario.spell_out().map_err(invalid)?;
        scenario.assemble().map_err(invalid)?;
        scenario
            .spec
            .output
            .column_indices(scenario.joints())
            .map_err(invalid)?;
        // Spell out the baselines' default gains, which follow from the
        // controllers' model.
        let gains = |c: &mut ControllerSection, arm: &ScenarioArm| match (c, arm) {
            (ControllerSection::Pd(g), ScenarioArm::TwoLink(m)) => *g = g.resolved(m),
            (ControllerSection::Pd(g), ScenarioArm::Chain(m)) => *g = g.resolved(&**m),
            (ControllerSection::Pid(g), ScenarioArm::TwoLink(m)) => *g = g.resolved(m),
            (ControllerSection::Pid(g), ScenarioArm::Chain(m)) => *g = g.resolved(&**m),
            _ => {}
        };
        let model = scenario.nominal_arm().expect("it assembled");
        gains(&mut scenario.spec.controller, &model);
        Ok(scenario)
    }

    /// Reads `plant.urdf`, if given (or takes its chain from `chains`), and
    /// records its absolute path.
    fn load_chain(&mut self, chains: &ChainCache) -> Result<()> {
        let p = &self.spec.plant;
        let Some(urdf) = p.urdf.clone() else {
            if p.preset == PlantPreset::Urdf {
                return Err(Error::invalid(
                    "plant.preset",
                    "\"urdf\"",
                    "needs plant.urdf = \"PATH\" (the URDF file, relative to the scenario file)",
                ));
            }
            if p.tip_link.is_some() {
                return Err(Error::invalid(
                    "plant.tip_link",
                    format!("{:?}", p.tip_link.as_deref().unwrap_or_default()),
                    "only with plant.urdf",
                ));
            }
            return Ok(());
        };
        let preset_given = !matches!(p.preset, PlantPreset::Paper | PlantPreset::Urdf);
        if preset_given || p.physical.is_some() || p.lumped.is_some() {
            return Err(Error::invalid(
                "plant.urdf",
                format!("{urdf:?}"),
                "a URDF arm takes no preset, [plant.physical] or [plant.lumped] (those describe the two-link arm)",
            ));
        }
        if p.nominal != NominalModel::Exact {
            return Err(Error::invalid(
                "plant.nominal",
                "\"paper\"",
                "the paper's model is a two-link arm; a URDF arm's controllers use its own model (\"exact\")",
            ));
        }
        let allowed = "must be the path of a URDF file (relative to the scenario file's directory)";
        if urdf.is_empty() {
            // Joined to the scenario's directory, "" would name the directory.
            return Err(Error::invalid(
                "plant.urdf",
                "\"\"",
                format!("{allowed}, not empty"),
            ));
        }
        let mut path = PathBuf::from(&urdf);
        if path.is_relative() {
            if let Some(dir) = Path::new(&self.source).parent() {
                // The scenario's path is known here as text (its label): a
                // directory whose path is not UTF-8 is shown with U+FFFD,
                // a path that does not exist. Refused saying so (not "No
                // such file" for a file that is there); a directory whose
                // name holds U+FFFD itself exists and is taken.
                if self.source.contains(char::REPLACEMENT_CHARACTER) && !dir.is_dir() {
                    return Err(Error::invalid(
                        "plant.urdf",
                        format!("{urdf:?}"),
                        format!(
                            "is relative to the scenario file's directory, whose path is not valid UTF-8 ({}, U+FFFD shown for the bytes that are not): armctl resolves plant.urdf and records its absolute path as text (scenario.toml is UTF-8), so it cannot be used from there; move the files to a directory whose path is UTF-8, or give plant.urdf as an absolute path",
                            echo(&dir.display().to_string())
                        ),
                    ));
                }
                path = dir.join(path);
            }
        }
        let path = path.canonicalize().map_err(|e| {
            Error::invalid(
                "plant.urdf",
                format!("{urdf:?}"),
                format!("cannot read {}: {e}", echo(&path.display().to_string())),
            )
        })?;
        if !path.is_file() {
            return Err(Error::invalid(
                "plant.urdf",
                format!("{urdf:?}"),
                format!(
                    "{allowed}; {} is {}",
                    echo(&path.display().to_string()),
                    if path.is_dir() {
                        "a directory"
                    } else {
                        "not a regular file (a device, FIFO or socket)"
                    }
                ),
            ));
        }
        let chain = match chains.get(&path, p.tip_link.as_deref()) {
            Some(chain) => chain,
            None => Arc::new(
                SerialChain::from_urdf_file(&path, p.tip_link.as_deref())
                    .map_err(|e| e.within("plant.urdf"))?,
            ),
        };
        // (The URDF reader refuses a chain of more than MAX_JOINTS joints.)
        let Some(absolute) = path.to_str() else {
            return Err(Error::invalid(
                "plant.urdf",
                format!("{urdf:?}"),
                format!(
                    "resolves to {}, whose path is not valid UTF-8 (U+FFFD shown for the bytes that are not): armctl records the URDF's absolute path as text (scenario.toml is UTF-8); move it to (or link it from) a path that is UTF-8",
                    echo(&path.display().to_string())
                ),
            ));
        };
        self.spec.plant.urdf = Some(absolute.to_string());
        self.spec.plant.preset = PlantPreset::Urdf;
        self.chain = Some(chain);
        Ok(())
    }

    /// The URDF chains this scenario read, for [`Self::from_toml_str_cached`].
    pub(crate) fn chain_cache(&self) -> ChainCache {
        let mut cache = ChainCache::default();
        if let (Some(chain), Some(path)) = (&self.chain, &self.spec.plant.urdf) {
            cache.insert(
                PathBuf::from(path),
                self.spec.plant.tip_link.clone(),
                chain.clone(),
            );
        }
        cache
    }

    /// Spells out what depends on the arm: per-joint arrays of n values,
    /// the friction section, the URDF's torque limits and friction.
    fn spell_out(&mut self) -> Result<()> {
        let n = self.joints();
        let spec = &mut self.spec;
        spec.plant.q0 = PerJoint::each(spec.plant.q0.resolve_vec(n, "plant.q0")?);
        spec.plant.v0 = PerJoint::each(spec.plant.v0.resolve_vec(n, "plant.v0")?);
        let urdf = self.chain.as_deref();
        spec.friction = spec.friction.resolved(n, urdf)?;
        let limit = match (&spec.actuator.torque_limit, urdf) {
            (Some(l), _) => l.resolve_vec(n, "actuator.torque_limit")?,
            (None, Some(chain)) => chain.joints.iter().map(|j| j.effort_limit).collect(),
            (None, None) => vec![f64::INFINITY; n],
        };
        spec.actuator.torque_limit = Some(PerJoint::each(limit));
        let reference = spec.reference.get_or_insert_with(|| {
            if n == 2 {
                ReferenceSection::Paper {}
            } else {
                ReferenceSection::Hold {
                    q: spec.plant.q0.clone(),
                }
            }
        });
        if let ReferenceSection::Hold { q } = reference {
            *q = PerJoint::each(q.resolve_vec(n, "reference.q")?);
        }
        if n != 2 && self.spec.controller == ControllerSection::default() {
            return Err(Error::invalid(
                "controller",
                "the default (the paper's printed FAFTPC)",
                format!(
                    "an arm of {n} joints needs a [controller] section: the default design's P = diag(5, 7) is the two-link arm's (kind = \"none\", \"pd\", \"pid\", \"ctc\", \"smc\", \"afsmc\" or \"faftpc\" with its per-joint values)"
                ),
            ));
        }
        Ok(())
    }

    /// The number of joints of the arm.
    pub fn joints(&self) -> usize {
        self.chain.as_ref().map_or(2, |c| c.joint_count())
    }

    /// The resolved scenario as TOML, every default spelled out.
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.spec).expect("a scenario always serialises")
    }

    /// The simulation settings.
    pub fn settings(&self) -> SimSettings {
        let s = &self.spec.sim;
        SimSettings {
            duration: self.spec.duration,
            control_period: s.control_period,
            rtol: s.rtol,
            atol: s.atol,
            max_speed: s.max_speed,
            log_every: s.log_every,
            mechanical_energy: true,
            method: s.method,
        }
    }

    /// The arm (rigid-body part) of the plant.
    pub fn arm(&self) -> Result<ScenarioArm> {
        match &self.chain {
            Some(chain) => Ok(ScenarioArm::Chain(chain.clone())),
            None => self.two_link_arm().map(ScenarioArm::TwoLink),
        }
    }

    /// The two-link arm of a scenario without `plant.urdf` (an error naming
    /// `plant.urdf` for a URDF arm).
    pub fn two_link_arm(&self) -> Result<TwoLinkArm> {
        let p = &self.spec.plant;
        if let Some(urdf) = &p.urdf {
            return Err(Error::invalid(
                "plant.urdf",
                format!("{urdf:?}"),
                "this needs the two-link arm",
            ));
        }
        match p.preset {
            PlantPreset::Paper => {
                if p.physical.is_some() || p.lumped.is_some() {
                    return Err(Error::invalid(
                        "plant.preset",
                        "\"paper\"",
                        "the paper preset takes no [plant.physical] or [plant.lumped] table; use preset = \"physical\" or \"custom\"",
                    ));
                }
                Ok(TwoLinkArm::paper())
            }
            PlantPreset::Physical => {
                if p.lumped.is_some() {
                    return Err(Error::invalid(
                        "plant.lumped",
                        "table",
                        "only with preset = \"custom\"",
                    ));
                }
                let phys = p.physical.unwrap_or_default();
                TwoLinkArm::from_physical(&phys).map_err(|e| e.within("plant.physical"))
            }
            PlantPreset::Custom => {
                if p.physical.is_some() {
                    return Err(Error::invalid(
                        "plant.physical",
                        "table",
                        "only with preset = \"physical\"",
                    ));
                }
                let lumped = p.lumped.ok_or_else(|| {
                    Error::invalid(
                        "plant.lumped",
                        "missing",
                        "preset = \"custom\" needs [plant.lumped] with a, b, c, d, e1, e2",
                    )
                })?;
                TwoLinkArm::new(lumped).map_err(|e| e.within("plant.lumped"))
            }
            PlantPreset::Urdf => Err(Error::invalid(
                "plant.preset",
                "\"urdf\"",
                "needs plant.urdf = \"PATH\"",
            )),
        }
    }

    /// The rigid-body model the controllers are given: the plant's own
    /// (`plant.nominal = "exact"`) or the paper preset's.
    pub fn nominal_arm(&self) -> Result<ScenarioArm> {
        match self.spec.plant.nominal {
            NominalModel::Exact => self.arm(),
            NominalModel::Paper => Ok(ScenarioArm::TwoLink(TwoLinkArm::paper())),
        }
    }

    /// Builds every part of the run, validating every value.
    pub fn assemble(&self) -> Result<ArmSimulation> {
        let s = &self.spec;
        let d = s.duration;
        if !(d.is_finite() && d > 0.0 && d <= MAX_DURATION) {
            return Err(Error::invalid(
                "duration",
                d,
                format!("must be in (0, {MAX_DURATION}] s"),
            ));
        }
        let ts = s.sim.control_period;
        if !(ts.is_finite() && (1e-6..=0.1).contains(&ts)) {
            return Err(Error::invalid(
                "sim.control_period",
                ts,
                "must be in [1e-6, 0.1] s",
            ));
        }
        if d / ts > MAX_SAMPLES {
            return Err(Error::invalid(
                "sim.control_period",
                ts,
                format!(
                    "duration / control_period = {} samples exceeds the limit of {MAX_SAMPLES:.0}",
                    crate::input::fixed(d / ts, 0)
                ),
            ));
        }
        if s.sim.log_every == 0 || s.sim.log_every > 1_000_000 {
            return Err(Error::invalid(
                "sim.log_every",
                s.sim.log_every,
                "must be in [1, 1000000]",
            ));
        }
        let k = d / ts;
        if k.round() < 1.0 {
            return Err(Error::invalid(
                "duration",
                d,
                format!(
                    "must be at least one control period (sim.control_period = {} s)",
                    echo_number(ts)
                ),
            ));
        }
        // Relative rounding of d / ts is about 1e-16; 1e-9 rejects any
        // duration that would be rounded to another number of samples
        // (3000.002 s at 10 ms is 300000.2 periods).
        if (k - k.round()).abs() > 1e-9 * k {
            return Err(Error::invalid(
                "duration",
                d,
                format!(
                    "must be a whole number of control periods (sim.control_period = {} s)",
                    echo_number(ts)
                ),
            ));
        }
        if !(s.sim.rtol.is_finite() && (1e-13..=0.1).contains(&s.sim.rtol)) {
            return Err(Error::invalid(
                "sim.rtol",
                s.sim.rtol,
                "must be in [1e-13, 0.1]",
            ));
        }
        // Below `MIN_ATOL` the tolerance is under the rounding of the
        // smallest state scale (the bristle deflection and LuGre's vs,
        // 1e-3, times eps = 2.2e-16); below `MIN_ATOL_PER_RTOL` times rtol
        // the integrator's starting step from rest, about 0.01 (atol /
        // rtol) / |acceleration|, falls under the 1e-14 s that counts as a
        // collapsed step, and the run fails at t = 0 as a divergence
        // (measured on the paper arm at atol / rtol <= 1e-14; 1e-12 keeps a
        // factor 100).
        let min_atol = MIN_ATOL.max(MIN_ATOL_PER_RTOL * s.sim.rtol);
        if !(s.sim.atol.is_finite() && s.sim.atol >= min_atol && s.sim.atol <= 1.0) {
            return Err(Error::invalid(
                "sim.atol",
                s.sim.atol,
                format!(
                    "must be in [max({MIN_ATOL:e}, {MIN_ATOL_PER_RTOL:e} sim.rtol), 1] = [{min_atol:e}, 1] at sim.rtol = {}: a smaller one is below the rounding of the state or makes the integrator's first step collapse",
                    crate::input::number(s.sim.rtol)
                ),
            ));
        }
        if !(s.sim.max_speed.is_finite() && s.sim.max_speed > 0.0) {
            return Err(Error::invalid(
                "sim.max_speed",
                s.sim.max_speed,
                "must be a finite number > 0 (rad/s)",
            ));
        }
        let n = self.joints();
        let q0 = s.plant.q0.resolve_vec(n, "plant.q0")?;
        let v0 = s.plant.v0.resolve_vec(n, "plant.v0")?;
        check_state(&q0, &v0, s.sim.max_speed, ["plant.q0", "plant.v0"])?;
        if let Some(chain) = &self.chain {
            check_within_position_limits(chain, &q0, "plant.q0")?;
        }
        let friction = s.friction.models(n)?;
        s.sensor.validate().map_err(|e| e.within("sensor"))?;
        let actuator = ActuatorConfig {
            torque_limit: s
                .actuator
                .torque_limit
                .clone()
                .unwrap_or(PerJoint::all(f64::INFINITY)),
        };
        actuator.validate().map_err(|e| e.within("actuator"))?;
        let reference = match s.reference.as_ref().unwrap_or(&ReferenceSection::Paper {}) {
            ReferenceSection::Paper {} => Reference::Paper,
            ReferenceSection::Hold { q } => Reference::Hold(q.resolve_vec(n, "reference.q")?),
            ReferenceSection::Sines { joint } => {
                if joint.iter().map(|j| j.terms.len()).sum::<usize>() > 1000 {
                    return Err(Error::invalid(
                        "reference",
                        "too many terms",
                        "at most 1000 sine terms",
                    ));
                }
                Reference::Sines(joint.clone())
            }
            ReferenceSection::Quintic(m) => Reference::Quintic(m.clone()),
        };
        reference.validate(n).map_err(|e| e.within("reference"))?;
        // A move shorter than a control period is a step the controller
        // sees as one sample of velocity d / T (1e109 rad/s for T = 1e-110 s).
        if let Reference::Quintic(m) = &reference {
            if m.duration < ts {
                return Err(Error::invalid(
                    "reference.duration",
                    m.duration,
                    format!(
                        "must be at least one control period (sim.control_period = {} s)",
                        echo_number(ts)
                    ),
                ));
            }
        }
        let parts = Parts {
            friction,
            q0,
            v0,
            actuator,
            reference,
        };
        Ok(match (self.arm()?, self.nominal_arm()?) {
            (ScenarioArm::TwoLink(plant), ScenarioArm::TwoLink(model)) => {
                ArmSimulation::TwoLink(self.simulation(plant, model, parts)?)
            }
            (ScenarioArm::Chain(plant), ScenarioArm::Chain(model)) => {
                ArmSimulation::Chain(self.simulation((*plant).clone(), (*model).clone(), parts)?)
            }
            _ => unreachable!("plant.nominal = \"paper\" is refused for a URDF arm"),
        })
    }

    /// The run on the arm `plant`, its controller on the model `model`.
    fn simulation<P: Plant>(&self, plant: P, model: P, parts: Parts) -> Result<Simulation<P>>
    where
        DefaultAllocator: JointStorage<P::Dof>,
    {
        let s = &self.spec;
        let ts = s.sim.control_period;
        let dof = plant.dof();
        let Parts {
            friction,
            q0,
            v0,
            actuator,
            reference,
        } = parts;
        let q0v = JointVector::<P::Dof>::from_iterator_generic(dof, U1, q0.iter().copied());
        let in_section = |e: Error| e.within("controller");
        // A baseline told to take the sensor's velocity would otherwise run
        // the observer when the sensor measures none (silently another
        // controller); refused as the FAFTPC's `velocity = "measured"` is.
        let baseline_velocity = match &s.controller {
            ControllerSection::Pd(g) => Some(g.velocity),
            ControllerSection::Pid(g) => Some(g.velocity),
            ControllerSection::Ctc(g) => Some(g.velocity),
            ControllerSection::Smc(g) => Some(g.velocity),
            ControllerSection::Afsmc(g) => Some(g.velocity),
            ControllerSection::None {} | ControllerSection::Faftpc(_) => None,
        };
        if baseline_velocity == Some(crate::control::VelocityChoice::Measured) && !s.sensor.velocity
        {
            return Err(Error::invalid(
                "controller.velocity",
                "\"measured\"",
                "needs sensor.velocity = true (the sensor must measure velocity); without it use \"auto\", \"difference\" or \"observer\"",
            ));
        }
        let controller: Box<dyn Controller<P::Dof>> = match &s.controller {
            ControllerSection::None {} => Box::new(ZeroTorque::new(ts).map_err(in_section)?),
            ControllerSection::Pd(g) => {
                Box::new(PdController::new(g.clone(), model, ts).map_err(in_section)?)
            }
            ControllerSection::Pid(g) => {
                Box::new(PidController::new(g.clone(), model, ts).map_err(in_section)?)
            }
            ControllerSection::Ctc(g) => {
                Box::new(ComputedTorque::new(g.clone(), model, ts).map_err(in_section)?)
            }
            ControllerSection::Smc(g) => {
                Box::new(SlidingMode::new(g.clone(), model, ts).map_err(in_section)?)
            }
            ControllerSection::Afsmc(g) => {
                Box::new(Afsmc::new(g.clone(), model, ts).map_err(in_section)?)
            }
            ControllerSection::Faftpc(f) => {
                let c = Faftpc::new(f.parameters.clone(), model, ts).map_err(in_section)?;
                c.check_initial_error(&q0v, &reference.sample_for(0.0, dof).q)?;
                if c.parameters().velocity == crate::control::faftpc::VelocitySource::Measured
                    && !s.sensor.velocity
                {
                    return Err(Error::invalid(
                        "controller.velocity",
                        "\"measured\"",
                        "needs sensor.velocity = true (the sensor must measure velocity)",
                    ));
                }
                Box::new(c)
            }
        };
        let sensor = Sensor::new(s.sensor, s.seed)?;
        let plant = ArmWithFriction::new(plant, &friction)?;
        let x0 = plant.initial_state(&q0, &v0)?;
        Ok(Simulation::new(plant, x0, controller)
            .with_sensor(sensor)
            .with_actuator(actuator)
            .with_reference(reference)
            .with_settings(self.settings()))
    }

    /// Runs the scenario: [`Self::assemble`], then [`ArmSimulation::run`].
    pub fn simulate(&self) -> Result<SimResult> {
        self.assemble()?.run()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<Scenario> {
        Scenario::from_toml_str(text, "test.toml")
    }

    #[test]
    fn a_preset_beside_urdf_is_refused_whatever_the_files_numbers() {
        // Was accepted when another value did not fit toml's own tree (a
        // seed past 2^63 - 1, which `seed`, a u64, takes): the check read
        // that tree, which then did not parse. It reads the one parse now.
        let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../robots/ur5/ur5.urdf");
        for seed in ["1", "9223372036854775808", "18446744073709551615"] {
            let text = format!(
                "seed = {seed}\nduration = 0.01\n[plant]\nurdf = {urdf:?}\npreset = \"paper\"\nq0 = [0.0, -1.2, 1.2, -1.57, -1.57, 0.0]\n[controller]\nkind = \"pd\"\n"
            );
            let e = load(&text).unwrap_err().to_string();
            assert!(
                e.contains("plant.preset")
                    && e.contains("\"paper\"")
                    && e.contains("takes no preset"),
                "{seed}: {e}"
            );
            let ok = text.replace("preset = \"paper\"", "preset = \"urdf\"");
            assert_eq!(load(&ok).unwrap().spec.seed.to_string(), seed);
        }
    }

    #[test]
    fn one_parse_tells_both_kinds_from_the_tree_or_the_lines() {
        let keys = |text: &str| TomlDoc::parse(text).keys();
        let k = keys("base = \"b.toml\"\n[[axis]]\nkey = \"duration\"\n");
        assert_eq!((k.sweep, k.tuning), (Some("base"), None));
        let k = keys("[objective]\nterms = []\n[[train]]\nname = \"a\"\n");
        assert_eq!((k.sweep, k.tuning), (None, Some("train")));
        // A syntax error: the lines, each kind's first key in the file.
        let k = keys("x = = 1\n[[axis]]\n[objective]\n[base.y]\n");
        assert_eq!((k.sweep, k.tuning), (Some("axis"), Some("objective")));
        // A value past every number toml holds still parses as a tree.
        let k = keys("seed = 99999999999999999999999\nbase = \"b.toml\"\n");
        assert_eq!(k.sweep, Some("base"));
        assert_eq!(keys("duration = 1.0\n"), FileKeys::default());
    }

    #[test]
    fn defaults_are_the_papers() {
        let s = load("duration = 1.0").unwrap();
        assert_eq!(
            s.spec.friction.models(2).unwrap(),
            vec![crate::friction::FrictionModel::LuGre(LuGreParameters::default()); 2]
        );
        assert_eq!(s.spec.sim.control_period, 1e-3);
        assert_eq!(s.spec.reference, Some(ReferenceSection::Paper {}));
        assert_eq!(s.two_link_arm().unwrap(), TwoLinkArm::paper());
    }

    #[test]
    fn unknown_keys_are_errors_naming_the_key() {
        for (text, key) in [
            ("duration = 1.0\ndurration = 2.0", "durration"),
            ("[friction]\nmodel = \"lugre\"\nmu9 = 1.0", "mu9"),
            ("[controller]\nkind = \"pd\"\nkq = [1.0, 2.0]", "kq"),
            ("[controller]\nkind = \"none\"\nkp = [1.0, 2.0]", "kp"),
            ("[friction]\nmodel = \"none\"\nfc = 1.0", "fc"),
            ("[sim]\ncontrol_perod = 0.001", "control_perod"),
            ("[sensor]\nnoise = 0.1", "noise"),
            ("[plant]\nq00 = [0.0, 0.0]", "q00"),
        ] {
            let msg = load(text).unwrap_err().to_string();
            assert!(
                msg.contains(key) && msg.starts_with("test.toml"),
                "{text}: {msg}"
            );
        }
    }

    #[test]
    fn the_atol_bound_names_rtol_in_short_form() {
        // Was "at sim.rtol = 0.0000000000001".
        let e = Scenario::from_toml_str(
            "duration = 0.01\n[sim]\nrtol = 1e-13\natol = 1e-25\n",
            "t.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("`sim.atol`: 1e-25") && e.contains("at sim.rtol = 1e-13:"),
            "{e}"
        );
    }

    #[test]
    fn bad_values_name_field_value_and_range() {
        for (text, needle) in [
            ("duration = -1.0", "duration"),
            ("duration = 1e9", "duration"),
            ("[sim]\ncontrol_period = 0.0", "sim.control_period"),
            ("duration = 3000.0\n[sim]\ncontrol_period = 1e-6", "samples"),
            ("[friction]\nmodel = \"lugre\"\nmu0 = -5.0", "friction.mu0"),
            ("[friction]\nmodel = \"lugre\"\nfs = 0.5", "friction.fs"),
            ("[friction]\nmodel = \"dahl\"", "dahl"),
            ("[plant]\nq0 = [0.5, nan]", "plant.q0[1]"),
            ("[plant]\npreset = \"custom\"", "plant.lumped"),
            ("[plant]\npreset = \"custom\"\n[plant.lumped]\na = 1.0\nb = 3.4\nc = 3.0\nd = 0.0\ne1 = 0.0\ne2 = 9.8", "positive definite"),
            ("[actuator]\ntorque_limit = [0.0, 1.0]", "actuator.torque_limit[0]"),
            ("[sim]\nrtol = 0.0", "sim.rtol"),
            ("[controller]\nkind = \"pd\"\nkp = [-1.0, 1.0]", "controller.kp[0]"),
            ("duration = \"long\"", "duration"),
            ("duration = 1e-9", "at least one control period"),
            ("[reference]\nkind = \"hold\"\nq = [1e300, 0.0]", "reference.q[0]"),
            ("[reference]\nkind = \"sines\"\n[[reference.joint]]\noffset = 1e308\nterms = []\n[[reference.joint]]\noffset = 0.0\nterms = []", "reference.joint[0].offset"),
            ("[reference]\nkind = \"sines\"\n[[reference.joint]]\noffset = 0.0\nterms = [{ amplitude = 1e200, frequency = 1.0, phase = 0.0 }]\n[[reference.joint]]\noffset = 0.0\nterms = []", "must stay within 100 rad"),
            ("[reference]\nkind = \"sines\"\n[[reference.joint]]\noffset = 0.0\nterms = [{ amplitude = 0.1, frequency = 1e100, phase = 0.0 }]\n[[reference.joint]]\noffset = 0.0\nterms = []", "reference.joint[0].terms[0].frequency"),
            ("[reference]\nkind = \"sines\"\n[[reference.joint]]\noffset = 0.0\nterms = []", "`reference.joint`: 1 given (must have exactly one per joint: 2)"),
            ("duration = 3000.002\n[sim]\ncontrol_period = 0.01", "whole number of control periods"),
            ("[plant]\nq0 = [0.1, 0.2, 0.3]", "`plant.q0`: [0.1, 0.2, 0.3] (must be one number for every joint or exactly 2 values (one per joint); found 3)"),
            ("[plant]\nv0 = [0.1]", "found 1"),
            ("[plant]\nq0 = [0.1, 0.2, \"junk\"]", "q0"),
            ("[actuator]\ntorque_limit = [1.0, 2.0, 3.0]", "torque_limit"),
            ("[reference]\nkind = \"hold\"\nq = [0.0]", "reference.q"),
            ("[plant]\ntip_link = \"hand\"", "plant.tip_link"),
            ("[plant]\nurdf = \"no-such-arm.urdf\"", "plant.urdf"),
            ("[friction]\nmodel = \"urdf\"", "needs plant.urdf"),
            ("[controller]\nkind = \"pd\"\nkp = [1.0, 2.0, 3.0, 4.0]", "controller.kp"),
            ("[actuator]\ntorque_limit = [1.0]", "actuator.torque_limit"),
            ("[controller]\nkind = \"pd\"\nkp = [1.0, 2.0, 3.0]", "found 3"),
            ("[controller]\nkind = \"faftpc\"\n[controller.inertia]\np = [1.0, 2.0, 3.0]", "`controller.inertia.p`: [1.0, 2.0, 3.0] (must be one number for every joint or exactly 2 values"),
            ("[controller]\nkind = \"faftpc\"\nk2 = \"20\"", "`controller.k2`"),
            ("[controller]\nkind = \"faftpc\"\n[controller.switching]\ngamma = 2.0", "controller.switching.gamma"),
            ("[controller]\nkind = \"faftpc\"\n[controller.fuzzy]\ninitial_weight = 9.0\nweight_bound = 5.0", "controller.fuzzy.initial_weight"),
            ("[controller]\nkind = \"faftpc\"\npreset = \"repaired\"\n[controller.observer]\nq1 = -1.0", "controller.observer.q1"),
            ("[controller]\nkind = \"faftpc\"\npreset = \"fixed\"", "controller.preset"),
            ("[controller]\nkind = \"faftpc\"\npreset = \"repaired\"\n[controller.torque_limit]\nlimit = [0.0, 1.0]", "controller.torque_limit.limit[0]"),
            ("[sensor]\nposition_noise = -1.0", "sensor.position_noise"),
            ("[reference]\nkind = \"hold\"\nq = [0.0, inf]", "reference.q[1]"),
        ] {
            let msg = load(text).unwrap_err().to_string();
            assert!(msg.contains(needle), "{text}: {msg}");
        }
    }

    #[test]
    fn messages_inside_mode_tables_name_the_key_the_value_and_what_is_allowed() {
        let faftpc = "[controller]\nkind = \"faftpc\"\n";
        let sines = |joint1: &str| {
            format!("[reference]\nkind = \"sines\"\n[[reference.joint]]\n{joint1}\n[[reference.joint]]\noffset = 0.0\nterms = []\n")
        };
        let cases: Vec<(String, &str)> = vec![
            (format!("{faftpc}k2 = \"20\""), "`controller.k2` = \"20\" (line 3): invalid type: string \"20\", expected a number"),
            (format!("{faftpc}law = \"bogus\""), "`controller.law` = \"bogus\" (line 3): unknown variant `bogus`, expected `paper` or `exact`"),
            (format!("{faftpc}error_mode = \"x\""), "`controller.error_mode` = \"x\" (line 3): unknown variant `x`, expected one of `none`, `scaled`, `barrier`"),
            (format!("{faftpc}inertia = \"x\""), "`controller.inertia` = \"x\" (line 3): unknown variant `x`, expected `diagonal` or `model`"),
            (format!("{faftpc}torque_limit = {{ kind = \"x\" }}"), "`controller.torque_limit.kind` = \"x\" (line 3): unknown variant `x`, expected one of `none`, `clamp`, `scale-feedback`"),
            (format!("{faftpc}performance = 3"), "`controller.performance` = 3 (line 3): invalid type: integer `3`, expected a table with `kind` (or the kind's name as a string); kinds: `finite-time` or `exponential`"),
            (format!("{faftpc}[controller.switching]\ngama = 0.1"), "`controller.switching.gama` = 0.1 (line 4): unknown field `gama`, expected `gamma` or `delta`"),
            (format!("{faftpc}[controller.switching]\ngamma = \"x\""), "`controller.switching.gamma` = \"x\" (line 4)"),
            (format!("{faftpc}[controller.switching]\nkind = \"fal\"\ngamma = 0.1\n[controller.inertia]\nkind = \"diagonal\"\np = [1.0, true]"), "`controller.inertia.p[1]` = true (line 8)"),
            (format!("{faftpc}friction_learning = {{ kind = \"residual\", rate = 1.0 }}"), "`controller.friction_learning.momentum_gain` is missing"),
            (format!("{faftpc}[controller.observer]\nform = \"x\""), "`controller.observer.form` = \"x\" (line 4): unknown variant `x`, expected `fal` or `sign`"),
            (format!("{faftpc}[controller.fuzzy]\ninputs = 1"), "`controller.fuzzy.inputs` = 1 (line 4)"),
            ("[controller]\nkind = \"pd\"\nkp = [1.0, 2.0, 3.0]".into(), "`controller.kp`: [1.0, 2.0, 3.0] (must be one number for every joint or exactly 2 values (one per joint); found 3)"),
            ("[controller]\nkind = \"pd\"\nkp = [1.0, \"x\"]".into(), "`controller.kp[1]` = \"x\" (line 3)"),
            ("[controller]\nkind = \"pid\"\nvelocity = \"x\"".into(), "`controller.velocity` = \"x\" (line 3): unknown variant `x`, expected one of `auto`, `observer`, `measured`, `difference`"),
            ("[controller]\nkind = \"smc\"\nkp = 1.0".into(), "`controller.kp` = 1.0 (line 3): unknown field `kp`"),
            ("[controller]\nkind = \"lqr\"".into(), "`controller.kind` = \"lqr\" (line 2): unknown variant `lqr`, expected one of"),
            ("[friction]\nmodel = \"lugre\"\nfc = \"2\"".into(), "`friction.fc` = \"2\" (line 3): invalid type: string \"2\", expected a number"),
            ("[friction]\nmodel = \"lugre\"\nfc = [1.0, \"2\"]".into(), "`friction.fc[1]` = \"2\" (line 3)"),
            ("[friction]\nmodel = \"stribeck\"\nmu0 = 1.0".into(), "`friction.mu0` = 1.0 (line 3): unknown field `mu0`"),
            ("[friction]\nmodel = \"dahl\"".into(), "`friction.model` = \"dahl\" (line 2): unknown variant `dahl`"),
            ("[reference]\nkind = \"hold\"\nq = \"x\"".into(), "`reference.q` = \"x\" (line 3): invalid type: string \"x\", expected a number (every joint) or an array of numbers (one per joint)"),
            ("[reference]\nkind = \"hold\"".into(), "`reference.q` is missing"),
            ("[reference]\nkind = \"circle\"".into(), "`reference.kind` = \"circle\" (line 2): unknown variant `circle`, expected one of `paper`, `hold`, `sines`"),
            (sines("offset = \"x\"\nterms = []"), "`reference.joint[0].offset` = \"x\" (line 4)"),
            (sines("offset = 0.0\nterms = [{ amplitude = 1.0, frequency = 1.0, phase = 0.0 }, { amplitude = 1.0, frequency = \"x\", phase = 0.0 }]"), "`reference.joint[0].terms[1].frequency` = \"x\" (line 5)"),
            (sines("offset = 0.0\nterms = [{ amplitude = 1.0, frequency = 1.0 }]"), "`reference.joint[0].terms[0].phase` is missing"),
            ("[sensor]\ndelay_samples = -1".into(), "`sensor.delay_samples` = -1 (line 2): invalid value: integer `-1`, expected a whole number >= 0"),
        ];
        for (text, expected) in cases {
            let e = load(&text).unwrap_err();
            assert!(e.is_bad_input());
            let msg = e.to_string();
            assert!(
                msg.starts_with("test.toml: ") && msg.contains(expected),
                "{text}\n{msg}\nexpected: {expected}"
            );
        }
    }

    #[test]
    fn a_table_without_its_kind_or_model_takes_the_documented_default() {
        // Every key is optional: [controller] without kind is the FAFTPC
        // (paper preset), [friction] without model LuGre, [reference]
        // without kind Eq. 43; the resolved file names the kind.
        let s = load("[controller]\nk2 = 30.0\n[friction]\nfc = 0.5\n[reference]\n").unwrap();
        let ControllerSection::Faftpc(f) = &s.spec.controller else {
            panic!("{:?}", s.spec.controller)
        };
        assert_eq!(f.parameters.k2, 30.0);
        assert_eq!(f.preset, FaftpcPreset::Paper);
        let crate::friction::FrictionModel::LuGre(p) = s.spec.friction.models(2).unwrap()[0] else {
            panic!()
        };
        assert_eq!((p.fc, p.fs), (0.5, LuGreParameters::default().fs));
        assert_eq!(s.spec.reference, Some(ReferenceSection::Paper {}));
        let text = s.to_toml();
        assert!(
            text.contains("kind = \"faftpc\"") && text.contains("model = \"lugre\""),
            "{text}"
        );
        // A key of another kind says which kind was read.
        let e = load("[controller]\nkp = [1.0, 2.0]")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`controller.kp`")
                && e.contains("no `kind` given: the default, kind = \"faftpc\", was read"),
            "{e}"
        );
        let e = load("[reference]\nq = [0.1, 0.1]").unwrap_err().to_string();
        assert!(
            e.contains("`reference.q`") && e.contains("kind = \"paper\""),
            "{e}"
        );
    }

    #[test]
    fn a_sweep_file_is_told_apart_and_long_lines_are_not_echoed() {
        for text in [
            "base = \"s.toml\"",
            "[[axis]]\nkey = \"friction.fc\"\nvalues = [1.0]",
        ] {
            let e = load(text).unwrap_err().to_string();
            assert!(
                e.contains("this is a sweep file") && e.contains("armctl sweep"),
                "{e}"
            );
        }
        for text in [
            format!("duration = {}{}", "[".repeat(20_000), "]".repeat(20_000)),
            format!(
                "duration = 1.0\nx = {}{}",
                "{ a = ".repeat(5_000),
                "}".repeat(5_000)
            ),
            format!("description = \"{}", "x".repeat(100_000)),
        ] {
            let e = load(&text).unwrap_err().to_string();
            assert!(
                e.len() < 400,
                "{} bytes: {}",
                e.len(),
                &e[..400.min(e.len())]
            );
            assert!(e.contains("line "), "{e}");
        }
        let e = load(&format!(
            "description = {}\nduration = \"x\"",
            "1".repeat(300)
        ))
        .unwrap_err()
        .to_string();
        assert!(e.len() < 400 && e.contains("description"), "{e}");
    }

    #[test]
    fn empty_and_binary_files_are_errors() {
        assert!(Scenario::from_bytes(b"", "e.toml")
            .unwrap_err()
            .to_string()
            .contains("empty"));
        assert!(Scenario::from_bytes(b"# only a comment\n", "e.toml").is_err());
        assert!(Scenario::from_bytes(&[0xff, 0xfe, 0x00, 0x41], "b.toml")
            .unwrap_err()
            .to_string()
            .contains("UTF-8"));
        assert!(Scenario::from_bytes(&[0x00, 0x01, 0x02], "b.toml").is_err());
    }

    #[test]
    fn resolved_scenario_round_trips() {
        let s = load("duration = 2.0\nseed = 5\n[controller]\nkind = \"pd\"\n[sensor]\nposition_noise = 1e-4").unwrap();
        let text = s.to_toml();
        let again = load(&text).unwrap();
        assert_eq!(s.spec, again.spec);
        for key in [
            "control_period",
            "rtol",
            "mu0",
            "kappa",
            "torque_limit",
            "kp",
            "model = \"lugre\"",
        ] {
            assert!(text.contains(key), "{key} missing from\n{text}");
        }
    }

    #[test]
    fn resolved_faftpc_section_round_trips_and_keeps_overrides() {
        let s = load("[controller]\nkind = \"faftpc\"\npreset = \"repaired\"\nk2 = 30.0\nfriction_learning = { rate = 7.0 }\nswitching = \"sign\"").unwrap();
        let text = s.to_toml();
        let again = load(&text).unwrap();
        assert_eq!(s.spec, again.spec);
        let ControllerSection::Faftpc(f) = &again.spec.controller else {
            panic!("{text}")
        };
        let mut expected = crate::control::FaftpcParameters::repaired();
        expected.k2 = 30.0;
        expected.switching = crate::control::faftpc::Switching::Sign {};
        expected.friction_learning = crate::control::faftpc::repaired_friction_learning();
        if let crate::control::faftpc::FrictionLearning::LugreObserver { rate, .. } =
            &mut expected.friction_learning
        {
            *rate = 7.0;
        }
        assert_eq!(f.parameters, expected);
        for key in [
            "preset = \"repaired\"",
            "[controller.friction_learning]",
            "kind = \"lugre-observer\"",
            "[controller.friction_learning.nominal]",
            "[controller.eso]",
            "bandwidth = 300.0",
            "[controller.fuzzy]",
        ] {
            assert!(text.contains(key), "{key} missing from\n{text}");
        }
    }

    #[test]
    fn physical_preset_spells_out_and_uses_consistent_e1() {
        let s = load("[plant]\npreset = \"physical\"\n[plant.physical]\nm1 = 1.0\nl1 = 1.0\nlc1 = 0.5\ni1 = 0.0833333333333\nme = 3.0\nlce = 1.0\nie = 0.4\nde = 0.0\ng = 9.8").unwrap();
        let arm = s.two_link_arm().unwrap();
        assert!((arm.parameters().e1 - 1.0 / 6.0).abs() < 1e-9);
    }

    /// The field an invalid-parameter message names, or None.
    fn named_field(err: &Error) -> Option<String> {
        match err {
            Error::InvalidParameter { field, .. } => Some(field.clone()),
            Error::ScenarioValidation { cause, .. } => named_field(cause),
            _ => None,
        }
    }

    #[test]
    fn a_long_unknown_key_is_quoted_shortened() {
        // Found by the sweep fuzz target: an unknown key of 1200 bytes was
        // echoed whole (twice) in the message.
        let key = "W".repeat(5000);
        for text in [
            format!("{key} = 1.0\n"),
            format!("[controller]\nkind = \"pd\"\n{key} = 1.0\n"),
            format!("[plant]\n{key} = 1.0\n"),
        ] {
            let err = load(&text).unwrap_err().to_string();
            assert!(
                err.len() < 1000 && err.contains("WWW…(5000 characters)"),
                "{} bytes: {}",
                err.len(),
                &err[..200]
            );
        }
    }

    #[test]
    fn arm_errors_name_keys_of_their_own_table() {
        // Issue 15: the physical arm's lumped-stage errors named
        // `plant.physical.a`, not a key of [plant.physical].
        let physical = |fields: &str| {
            let mut values = vec![
                ("m1", "1.0"),
                ("l1", "1.0"),
                ("lc1", "0.5"),
                ("i1", "0.1"),
                ("me", "3.0"),
                ("lce", "1.0"),
                ("ie", "0.4"),
                ("de", "0.0"),
                ("g", "9.8"),
            ];
            for pair in fields.split(',') {
                let (k, v) = pair.split_once('=').unwrap();
                values.iter_mut().find(|(key, _)| *key == k).unwrap().1 = v;
            }
            let table: String = values.iter().map(|(k, v)| format!("{k} = {v}\n")).collect();
            format!("[plant]\npreset = \"physical\"\n[plant.physical]\n{table}")
        };
        for (change, key, value) in [
            // b = ie + me lce^2 = 0.
            ("ie=0.0,lce=0.0", "plant.physical.ie", 0.0),
            // Link 1 without inertia and a point-mass end: M(q) singular.
            ("ie=0.0,i1=0.0,lc1=0.0", "plant.physical.ie", 0.0),
            // Overflow of a lumped value: the largest term's key.
            ("m1=1e300,lc1=1e200", "plant.physical.m1", 1e300),
            ("me=1e300,l1=1e300", "plant.physical.me", 1e300),
            // e2 = g / l1 overflows for a subnormal l1.
            ("l1=1e-320", "plant.physical.l1", 1e-320),
            // Checked on the physical value itself.
            ("m1=-1.0", "plant.physical.m1", -1.0),
        ] {
            let err = load(&physical(change)).unwrap_err();
            assert_eq!(named_field(&err).as_deref(), Some(key), "{change}: {err}");
            assert!(
                err.to_string().contains(&format!("{key}`: {value}"))
                    || err.to_string().contains(&format!("{key}`: {value:e}")),
                "{change}: {err}"
            );
        }
        // The lumped arm's errors name its keys, a to e2.
        let lumped = |a: &str, b: &str, e2: &str| {
            format!(
                "[plant]\npreset = \"custom\"\n[plant.lumped]\na = {a}\nb = {b}\nc = 3.0\nd = 0.0\ne1 = 0.0\ne2 = {e2}"
            )
        };
        for (text, key) in [
            (lumped("1.0", "3.4", "9.8"), "plant.lumped.a"),
            (lumped("6.7", "0.0", "9.8"), "plant.lumped.b"),
            (lumped("6.7", "3.4", "inf"), "plant.lumped.e2"),
        ] {
            let err = load(&text).unwrap_err();
            assert_eq!(named_field(&err).as_deref(), Some(key), "{text}: {err}");
        }
    }

    #[test]
    fn baseline_gains_are_spelled_out_for_the_controllers_model() {
        use crate::control::{PdGains, PidGains};
        let physical = "[plant]\npreset = \"physical\"\n";
        for (text, model) in [
            ("", TwoLinkArm::paper()),
            (
                physical,
                TwoLinkArm::from_physical(&PhysicalParameters::default()).unwrap(),
            ),
            (
                "[plant]\npreset = \"physical\"\nnominal = \"paper\"\n",
                TwoLinkArm::paper(),
            ),
        ] {
            let s = load(&format!("{text}[controller]\nkind = \"pd\"\n")).unwrap();
            assert_eq!(
                s.spec.controller,
                ControllerSection::Pd(PdGains::default().resolved(&model)),
                "{text}"
            );
            let s = load(&format!(
                "{text}[controller]\nkind = \"pid\"\nkd = [1.0, 2.0]\n"
            ))
            .unwrap();
            let given = PidGains {
                kd: Some([1.0, 2.0].into()),
                ..PidGains::default()
            };
            assert_eq!(
                s.spec.controller,
                ControllerSection::Pid(given.resolved(&model))
            );
            assert_eq!(load(&s.to_toml()).unwrap().spec, s.spec);
        }
    }
}
