//! `armctl._armctl`: the native half of the `armctl` Python package.
//!
//! Everything here binds the public API of the `armctl` and
//! `armctl-report` crates, so that a script gets what the CLI computes:
//! [`run`] is `armctl run` without the files (the trace's columns are
//! those of `trajectory.csv`, the summary is `summary.json`), [`sweep`] is
//! `armctl sweep`'s `runs.csv` (the rows come from the very function the
//! CLI writes), [`compare`] is `armctl compare`'s runs. The Python modules
//! beside it (`python/armctl/`) add the friendly signatures and the
//! docstrings an editor shows; `docs/PYTHON.md` is the user's guide.
//!
//! Long calls (a run, a sweep, a comparison) release the GIL.

#![warn(missing_docs)]

use armctl::control::{ControlOutput, Controller as CoreController, Measurement};
use armctl::friction::{
    CoulombViscousParameters, Friction, FrictionModel, LuGreParameters, StribeckParameters,
};
use armctl::joints::PerJoint;
use armctl::metrics::Metrics;
use armctl::plant::{Plant, SerialChain};
use armctl::scenario::sweep::Sweep;
use armctl::scenario::{Scenario as CoreScenario, ScenarioArm};
use armctl::sim::{Actuator, ActuatorConfig, ArmSimulation, Reference, SimResult};
use armctl::{JointDim, JointStorage, JointVector};
use nalgebra::{DefaultAllocator, U1};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// An `armctl-report` (or `armctl`) error as the Python exception the CLI's
/// exit code corresponds to, with the CLI's message: `ValueError` for bad
/// input (exit code 2), `OSError` for a file that cannot be read or written,
/// `RuntimeError` for anything else.
fn py_err(e: impl Into<armctl_report::Error>) -> PyErr {
    let e: armctl_report::Error = e.into();
    let message = e.to_string();
    match e {
        _ if e.is_bad_input() => PyValueError::new_err(message),
        armctl_report::Error::Io { .. } => PyOSError::new_err(message),
        _ => PyRuntimeError::new_err(message),
    }
}

fn bad(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// A 1-D float array or any sequence of numbers, as a vector.
fn floats(x: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    if let Ok(a) = x.extract::<PyReadonlyArray1<'_, f64>>() {
        return Ok(a.as_array().iter().copied().collect());
    }
    if let Ok(v) = x.extract::<f64>() {
        return Ok(vec![v]);
    }
    x.extract::<Vec<f64>>().map_err(|_| {
        bad(format!(
            "{name}: expected a 1-D array or a sequence of numbers"
        ))
    })
}

/// `values` as the joint vector of an arm of `dof` joints; `name` and the
/// joint names for the message when the length is wrong.
fn joint_vector<D: JointDim>(
    dof: D,
    values: &[f64],
    name: &str,
    joint_names: &dyn Fn() -> Vec<String>,
) -> PyResult<JointVector<D>>
where
    DefaultAllocator: JointStorage<D>,
{
    let n = dof.value();
    if values.len() != n {
        return Err(bad(format!(
            "{name}: {} values given, the arm has {n} joints ({})",
            values.len(),
            joint_names().join(", ")
        )));
    }
    Ok(JointVector::<D>::from_iterator_generic(
        dof,
        U1,
        values.iter().copied(),
    ))
}

fn finite(values: &[f64], name: &str) -> PyResult<()> {
    match values.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(bad(format!("{name}: {x} is not a finite number"))),
        None => Ok(()),
    }
}

fn json_to_py<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    PyModule::import(py, "json")?.call_method1("loads", (text,))
}

// ---------------------------------------------------------------- Scenario

/// A loaded, validated scenario (`armctl check` has accepted it).
#[pyclass(module = "armctl._armctl", frozen)]
#[derive(Clone)]
pub struct Scenario {
    inner: CoreScenario,
}

#[pymethods]
impl Scenario {
    /// Reads and validates a scenario file (TOML).
    #[staticmethod]
    fn from_file(py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self {
            inner: scenario_arg(py, path)?,
        })
    }

    /// Parses and validates TOML text; `label` names it in messages, and a
    /// relative `plant.urdf` is taken relative to the label's directory.
    #[staticmethod]
    #[pyo3(signature = (text, label = "<string>"))]
    fn from_toml(py: Python<'_>, text: &str, label: &str) -> PyResult<Self> {
        let inner = py
            .detach(|| CoreScenario::from_toml_str(text, label))
            .map_err(py_err)?;
        Ok(Self { inner })
    }

    /// The resolved scenario as TOML, every default spelled out (what
    /// `armctl run` writes to `scenario.toml`, after its two comment lines).
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    /// A new scenario with values set by dotted keys, as a sweep's axes set
    /// them, validated like a file.
    fn with_overrides(&self, py: Python<'_>, overrides: &Bound<'_, PyDict>) -> PyResult<Self> {
        let overrides: Vec<(String, f64)> = overrides
            .iter()
            .map(|(k, v)| {
                let key: String = k
                    .extract()
                    .map_err(|_| bad(format!("with_overrides: the key {k} is not a str")))?;
                let value: f64 = v
                    .extract()
                    .map_err(|_| bad(format!("{key}: {v} is not a number")))?;
                Ok((key, value))
            })
            .collect::<PyResult<_>>()?;
        let inner = py
            .detach(|| armctl::scenario::sweep::with_overrides(&self.inner, &overrides))
            .map_err(py_err)?;
        Ok(Self { inner })
    }

    /// Where the scenario came from (the path, or the label of `from_toml`).
    #[getter]
    fn source(&self) -> String {
        self.inner.source.clone()
    }

    /// The number of joints of the arm.
    #[getter]
    fn n_joints(&self) -> usize {
        self.inner.joints()
    }

    /// Simulated time (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.spec.duration
    }

    /// Control period (s).
    #[getter]
    fn control_period(&self) -> f64 {
        self.inner.spec.sim.control_period
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}, {} joints, {} s at {} s)",
            self.inner.source,
            self.inner.joints(),
            self.inner.spec.duration,
            self.inner.spec.sim.control_period
        )
    }
}

/// A scenario argument: a `Scenario`, or the path of a scenario file (a
/// `str` or `os.PathLike`).
fn scenario_arg(py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<CoreScenario> {
    if let Ok(s) = x.cast::<Scenario>() {
        return Ok(s.get().inner.clone());
    }
    let path: PathBuf = x.extract().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "expected an armctl.Scenario or the path of a scenario file, got {}",
            x.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ))
    })?;
    if let Ok(text) = x.extract::<String>() {
        if text.contains('\n') && !path.exists() {
            return Err(bad(
                "this looks like TOML text, not the path of a file: give armctl.Scenario.from_toml(text)",
            ));
        }
    }
    py.detach(|| CoreScenario::from_path(&path)).map_err(py_err)
}

// --------------------------------------------------------------------- Run

/// The result of a run (see the Python `armctl.Run` documentation).
#[pyclass(module = "armctl._armctl", frozen)]
pub struct Run {
    /// Column name -> 1-D float64 array: the columns of `trajectory.csv`.
    #[pyo3(get)]
    trajectory: Py<PyDict>,
    /// The dict of `summary.json`.
    #[pyo3(get)]
    summary: Py<PyAny>,
    /// Whether the whole duration was simulated.
    #[pyo3(get)]
    completed: bool,
    /// The column names in the order of `trajectory.csv`.
    #[pyo3(get)]
    columns: Vec<String>,
}

#[pymethods]
impl Run {
    fn __len__(&self, py: Python<'_>) -> PyResult<usize> {
        let t = self.trajectory.bind(py).get_item("t")?;
        Ok(t.map(|t| t.len()).transpose()?.unwrap_or(0))
    }

    /// The trajectory as a pandas DataFrame, its columns in the order of
    /// `trajectory.csv` (needs pandas).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pandas = PyModule::import(py, "pandas").map_err(|_| {
            pyo3::exceptions::PyImportError::new_err(
                "Run.to_pandas needs pandas: pip install pandas",
            )
        })?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("columns", self.columns.clone())?;
        pandas.call_method("DataFrame", (self.trajectory.bind(py),), Some(&kwargs))
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let summary = self.summary.bind(py);
        Ok(format!(
            "Run({}, {} samples, t_end = {} s, completed = {})",
            summary.get_item("scenario")?.repr()?,
            summary.get_item("samples")?,
            summary.get_item("t_end")?,
            if self.completed { "True" } else { "False" }
        ))
    }
}

/// The summary's JSON, as `armctl run` writes it to `summary.json`.
fn summary_json(scenario: &CoreScenario, result: &SimResult) -> String {
    let summary = armctl_report::Summary::of(scenario, result);
    serde_json::to_string_pretty(&summary).expect("a summary serialises")
}

/// The trace's columns, one after the other in one buffer (column `c` is
/// `[c * rows, (c + 1) * rows)`), and the column names of `trajectory.csv`.
/// One allocation instead of one per column: the page faults and the
/// allocator's work on a 20 s run were a tenth of its simulation time.
fn trace_columns(result: &SimResult) -> (Vec<String>, Vec<f64>) {
    let names = result.trace.column_names();
    let rows = result.trace.len();
    let mut buffer = vec![0.0; names.len() * rows];
    for (k, row) in result.trace.rows().enumerate() {
        for (c, v) in row.values().iter().enumerate() {
            buffer[c * rows + k] = *v;
        }
    }
    (names, buffer)
}

/// A [`Run`] from a finished simulation (the GIL held only to build the
/// Python objects; the columns and the JSON are made before).
fn make_run(
    py: Python<'_>,
    names: Vec<String>,
    buffer: Vec<f64>,
    json: &str,
    completed: bool,
) -> PyResult<Run> {
    let rows = buffer.len() / names.len().max(1);
    // Each column a contiguous 1-D view of one (columns x rows) array.
    let all = PyArray1::from_vec(py, buffer).reshape([names.len(), rows])?;
    let trajectory = PyDict::new(py);
    for (c, name) in names.iter().enumerate() {
        trajectory.set_item(name, all.get_item(c)?)?;
    }
    Ok(Run {
        trajectory: trajectory.unbind(),
        summary: json_to_py(py, json)?.unbind(),
        completed,
        columns: names,
    })
}

/// Calls `callback(args)` from a thread without the GIL; the first error
/// raised is kept in `failed` (and raised when the long call returns).
fn call_back<A>(callback: &Py<PyAny>, args: A, failed: &Mutex<Option<PyErr>>)
where
    A: for<'py> pyo3::call::PyCallArgs<'py>,
{
    Python::attach(|py| {
        if let Err(e) = callback.call1(py, args) {
            failed
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .get_or_insert(e);
        }
    });
}

fn raise_kept(failed: Mutex<Option<PyErr>>) -> PyResult<()> {
    match failed.into_inner().unwrap_or_else(|e| e.into_inner()) {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// Runs a scenario (see `armctl.run`); `progress`, if given, is called with
/// the simulated time now and then.
#[pyfunction]
#[pyo3(signature = (scenario, progress = None))]
fn run(py: Python<'_>, scenario: &Bound<'_, PyAny>, progress: Option<Py<PyAny>>) -> PyResult<Run> {
    let scenario = scenario_arg(py, scenario)?;
    let failed = Mutex::new(None);
    let s = &scenario;
    let out = py.detach(|| {
        let mut report = |t: f64| {
            if let Some(cb) = &progress {
                call_back(cb, (t,), &failed);
            }
        };
        let result = s
            .assemble()
            .and_then(|mut sim| sim.run_with_progress(&mut report))?;
        let json = summary_json(s, &result);
        let (names, columns) = trace_columns(&result);
        Ok::<_, armctl::Error>((names, columns, json, result.completed()))
    });
    raise_kept(failed)?;
    let (names, columns, json, completed) = out.map_err(py_err)?;
    make_run(py, names, columns, &json, completed)
}

/// For the benchmark (bench/python/bench.py): the best of `repeat` wall
/// times (s) of what `armctl run` computes before it writes its files (the
/// scenario assembled, run, and its summary), inside Rust, without the GIL.
#[pyfunction]
#[pyo3(signature = (scenario, repeat = 5))]
fn _time_simulation(py: Python<'_>, scenario: &Bound<'_, PyAny>, repeat: usize) -> PyResult<f64> {
    let scenario = scenario_arg(py, scenario)?;
    py.detach(|| {
        let mut best = f64::INFINITY;
        for _ in 0..repeat.max(1) {
            let start = std::time::Instant::now();
            let result = scenario.assemble()?.run()?;
            std::hint::black_box(summary_json(&scenario, &result));
            best = best.min(start.elapsed().as_secs_f64());
        }
        Ok::<_, armctl::Error>(best)
    })
    .map_err(py_err)
}

// -------------------------------------------------------------- Controller

/// A scenario's controller with what the simulator puts around it: the
/// reference it is given and the actuator that limits its torque.
struct Stepper<D: JointDim>
where
    DefaultAllocator: JointStorage<D>,
{
    controller: Box<dyn CoreController<D>>,
    reference: Reference,
    actuator: Actuator<D>,
    dof: D,
    last: Option<(ControlOutput<D>, JointVector<D>)>,
}

impl<D: JointDim> Stepper<D>
where
    DefaultAllocator: JointStorage<D>,
{
    fn new(sim: &armctl::sim::Simulation<impl Plant<Dof = D>>, actuator: &ActuatorConfig) -> Self
    where
        DefaultAllocator: JointStorage<D>,
    {
        let dof = sim.plant().arm.dof();
        Self {
            controller: sim.controller().clone_box(),
            reference: sim.reference().clone(),
            actuator: actuator.actuator(dof).expect("the scenario validated it"),
            dof,
            last: None,
        }
    }

    /// One sample: the scenario's reference at t, the controller's update,
    /// the actuator's limit; the torque applied.
    fn update(
        &mut self,
        t: f64,
        q: &[f64],
        v: Option<&[f64]>,
        names: &dyn Fn() -> Vec<String>,
    ) -> PyResult<&JointVector<D>> {
        let q = joint_vector(self.dof, q, "q", names)?;
        let v = v
            .map(|v| joint_vector(self.dof, v, "v", names))
            .transpose()?;
        let r = self.reference.sample_for(t, self.dof);
        let out = self.controller.update(t, &Measurement { q, v }, &r);
        let tau = self.actuator.apply(&out.tau);
        self.last = Some((out, tau));
        Ok(&self.last.as_ref().expect("just set").1)
    }
}

enum AnyStepper {
    TwoLink(Stepper<nalgebra::U2>),
    Chain(Stepper<nalgebra::Dyn>),
}

macro_rules! each_stepper {
    ($self:expr, $s:ident => $body:expr) => {
        match $self {
            AnyStepper::TwoLink($s) => $body,
            AnyStepper::Chain($s) => $body,
        }
    };
}

/// A scenario's controller, to step in your own loop (see the Python
/// `armctl.Controller` documentation).
#[pyclass(module = "armctl._armctl", unsendable)]
pub struct Controller {
    stepper: AnyStepper,
    /// Whether the scenario's sensor measures velocity.
    measures_velocity: bool,
    name: &'static str,
    period: f64,
    joint_names: Vec<String>,
}

fn vector_to_py<'py, D: JointDim>(py: Python<'py>, v: &JointVector<D>) -> Bound<'py, PyArray1<f64>>
where
    DefaultAllocator: JointStorage<D>,
{
    PyArray1::from_slice(py, v.as_slice())
}

#[pymethods]
impl Controller {
    /// The controller of `scenario`, as the simulator would start it.
    #[staticmethod]
    fn from_scenario(py: Python<'_>, scenario: &Bound<'_, PyAny>) -> PyResult<Self> {
        let scenario = scenario_arg(py, scenario)?;
        let s = &scenario;
        let sim = s.assemble().map_err(py_err)?;
        let actuator = ActuatorConfig {
            torque_limit: s
                .spec
                .actuator
                .torque_limit
                .clone()
                .unwrap_or(PerJoint::all(f64::INFINITY)),
        };
        let (stepper, joint_names) = match &sim {
            ArmSimulation::TwoLink(sim) => (
                AnyStepper::TwoLink(Stepper::new(sim, &actuator)),
                vec!["joint1".to_string(), "joint2".to_string()],
            ),
            ArmSimulation::Chain(sim) => (
                AnyStepper::Chain(Stepper::new(sim, &actuator)),
                sim.plant()
                    .arm
                    .joint_names()
                    .iter()
                    .map(|s| s.to_string())
                    .collect(),
            ),
        };
        Ok(Self {
            stepper,
            measures_velocity: s.spec.sensor.velocity,
            name: sim.controller_name(),
            period: s.spec.sim.control_period,
            joint_names,
        })
    }

    /// One control sample at time `t` (s) from the measured positions `q`
    /// (and velocities `v`, exactly when the scenario's sensor measures
    /// them): the torque the actuator applies (N m).
    #[pyo3(signature = (t, q, v = None))]
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        t: f64,
        q: &Bound<'py, PyAny>,
        v: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if !t.is_finite() {
            return Err(bad(format!("t: {t} is not a finite number")));
        }
        match (v.is_some(), self.measures_velocity) {
            (true, false) => {
                return Err(bad(
                    "v: this scenario's sensor measures no velocity (sensor.velocity = false), so the simulator's controller gets none: call update(t, q) without v, or set sensor.velocity = true",
                ))
            }
            (false, true) => {
                return Err(bad(
                    "v: this scenario's sensor measures velocity (sensor.velocity = true): give the measured velocities, update(t, q, v)",
                ))
            }
            _ => {}
        }
        let q = floats(q, "q")?;
        let v = v.map(|v| floats(v, "v")).transpose()?;
        let joint_names = &self.joint_names;
        let names_of = || joint_names.clone();
        Ok(each_stepper!(&mut self.stepper, s => {
            vector_to_py(py, s.update(t, &q, v.as_deref(), &names_of)?)
        }))
    }

    /// Back to the state right after construction.
    fn reset(&mut self) {
        each_stepper!(&mut self.stepper, s => {
            s.controller.reset();
            s.last = None;
        })
    }

    /// The reference at time `t` (s): a dict of `q`, `v`, `a` and `jerk`
    /// arrays, what `update(t, ...)` tracks.
    fn reference<'py>(&self, py: Python<'py>, t: f64) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        each_stepper!(&self.stepper, s => {
            let r = s.reference.sample_for(t, s.dof);
            d.set_item("q", vector_to_py(py, &r.q))?;
            d.set_item("v", vector_to_py(py, &r.v))?;
            d.set_item("a", vector_to_py(py, &r.a))?;
            d.set_item("jerk", vector_to_py(py, &r.jerk))?;
        });
        Ok(d)
    }

    /// The number of joints.
    #[getter]
    fn n_joints(&self) -> usize {
        self.joint_names.len()
    }

    /// The control period (s): call `update` every `period` seconds.
    #[getter]
    fn period(&self) -> f64 {
        self.period
    }

    /// The controller's kind (`summary.json`'s `controller`).
    #[getter]
    fn name(&self) -> &'static str {
        self.name
    }

    /// The joint names, root to tip.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.joint_names.clone()
    }

    /// The last update's commanded torque, before the actuator's limit (N m).
    #[getter]
    fn tau_commanded<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        each_stepper!(&self.stepper, s => s.last.as_ref().map(|(o, _)| vector_to_py(py, &o.tau)))
    }

    /// The last update's applied torque (N m), None before the first.
    #[getter]
    fn tau<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        each_stepper!(&self.stepper, s => s.last.as_ref().map(|(_, t)| vector_to_py(py, t)))
    }

    /// The velocity the last update used, if the controller estimates one
    /// (rad/s; `trajectory.csv`'s `v_est`).
    #[getter]
    fn velocity_estimate<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        each_stepper!(&self.stepper, s => s
            .last
            .as_ref()
            .and_then(|(o, _)| o.velocity_estimate.as_ref().map(|v| vector_to_py(py, v))))
    }

    /// The last update's friction estimate, if the controller has one (N m;
    /// `friction_est`).
    #[getter]
    fn friction_estimate<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        each_stepper!(&self.stepper, s => s
            .last
            .as_ref()
            .and_then(|(o, _)| o.friction_estimate.as_ref().map(|v| vector_to_py(py, v))))
    }

    /// The prescribed performance bound sigma(t) at the last update (rad;
    /// `sigma`), None for controllers without one and before the first.
    #[getter]
    fn sigma(&self) -> Option<f64> {
        each_stepper!(&self.stepper, s => s.last.as_ref().and_then(|_| s.controller.performance_bound()))
    }

    fn __repr__(&self) -> String {
        format!(
            "Controller({:?}, {} joints, period = {} s)",
            self.name,
            self.joint_names.len(),
            self.period
        )
    }
}

// ------------------------------------------------------------ sweep, compare

/// One row of `runs.csv` as `armctl_report::sweep::run_row_with` writes it
/// (the index and the axis values, the status at field `status_at`, the
/// quoted reason, which holds no quote, then the metrics) split into its
/// fields, the reason unquoted; None if it is not of that form.
fn split_row(line: &str, status_at: usize) -> Option<Vec<String>> {
    let mut fields: Vec<String> = Vec::new();
    let mut rest = line;
    for _ in 0..=status_at {
        let (f, r) = rest.split_once(',')?;
        fields.push(f.to_string());
        rest = r;
    }
    let rest = rest.strip_prefix('"')?;
    let (reason, rest) = rest.split_once('"')?;
    fields.push(reason.to_string());
    if let Some(rest) = rest.strip_prefix(',') {
        fields.extend(rest.split(',').map(str::to_string));
    }
    Some(fields)
}

/// Runs a sweep (or one shard of it) in memory: the columns of `runs.csv`.
#[pyfunction]
#[pyo3(signature = (path, threads = None, shard = None, progress = None))]
fn sweep<'py>(
    py: Python<'py>,
    path: PathBuf,
    threads: Option<i64>,
    shard: Option<(i64, i64)>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let max = armctl_report::sweep::MAX_THREADS;
    if let Some(t) = threads {
        if !(1..=max as i64).contains(&t) {
            return Err(py_err(armctl::Error::invalid(
                "--threads",
                t,
                format!("must be in [1, {max}] (more threads than cores only add overhead)"),
            )));
        }
    }
    let shard = match shard {
        None => None,
        Some((k, n)) if k >= 1 && k <= n => Some((k as usize, n as usize)),
        Some((k, n)) => {
            return Err(bad(format!(
                "--shard: `{k}/{n}` {}",
                armctl_report::sweep::SHARD_FORM
            )))
        }
    };
    let failed = Mutex::new(None);
    let out = py.detach(|| -> Result<_, armctl_report::Error> {
        let sweep = Sweep::from_path(&path)?;
        let total = sweep.total_runs();
        let indices: Vec<usize> = match shard {
            Some((k, n)) => (0..total).filter(|i| i % n == k - 1).collect(),
            None => (0..total).collect(),
        };
        let mut pool = rayon::ThreadPoolBuilder::new();
        if let Some(t) = threads {
            pool = pool.num_threads(t as usize);
        }
        let pool = pool.build().map_err(|e| {
            armctl_report::Error::invalid("--threads", threads.unwrap_or(0), e.to_string())
        })?;
        let table = armctl_report::sweep::reference_table(&sweep);
        let done = AtomicUsize::new(0);
        let rows: Vec<String> = pool.install(|| {
            use rayon::prelude::*;
            indices
                .par_iter()
                .map(|&i| {
                    let row = armctl_report::sweep::run_row_with(&sweep, i, table.as_ref());
                    let finished = done.fetch_add(1, Ordering::Relaxed) + 1;
                    if let Some(cb) = &progress {
                        call_back(cb, (finished, indices.len()), &failed);
                    }
                    row
                })
                .collect()
        });
        let header = armctl_report::sweep::header(&sweep);
        Ok((header, sweep.keys().len(), rows))
    });
    raise_kept(failed)?;
    let (header, keys, rows) = out.map_err(py_err)?;
    let names: Vec<&str> = header.split(',').collect();
    let status_at = 1 + keys;
    let mut table: Vec<Vec<String>> = vec![Vec::with_capacity(rows.len()); names.len()];
    for line in &rows {
        let fields = split_row(line, status_at)
            .filter(|f| f.len() == names.len())
            .ok_or_else(|| {
                PyRuntimeError::new_err(format!(
                    "a row of the sweep does not match its header: {line}"
                ))
            })?;
        for (c, f) in table.iter_mut().zip(fields) {
            c.push(f);
        }
    }
    let d = PyDict::new(py);
    for (i, (name, column)) in names.iter().zip(table).enumerate() {
        if i == 0 {
            let index: Vec<i64> = column.iter().map(|x| x.parse().unwrap_or(-1)).collect();
            d.set_item(*name, PyArray1::from_vec(py, index))?;
        } else if i == status_at || i == status_at + 1 {
            d.set_item(*name, PyList::new(py, column)?)?;
        } else {
            let values: Vec<f64> = column
                .iter()
                .map(|x| x.parse::<f64>().unwrap_or(f64::NAN))
                .collect();
            d.set_item(*name, PyArray1::from_vec(py, values))?;
        }
    }
    Ok(d)
}

/// Runs `armctl compare`'s controllers on a scenario, in memory.
#[pyfunction]
#[pyo3(signature = (scenario, controllers = None))]
fn compare<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    controllers: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario = scenario_arg(py, scenario)?;
    use armctl_report::compare::{run_entries, scenario_for, ALL_CONTROLLERS};
    let names: Vec<String> = controllers
        .unwrap_or_else(|| ALL_CONTROLLERS.iter().map(|s| s.to_string()).collect())
        .into_iter()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect();
    let base = &scenario;
    type Done = (
        String,
        String,
        String,
        Option<Vec<(String, f64)>>,
        Option<(Vec<String>, Vec<f64>, String, bool)>,
    );
    let done: Vec<Done> = py
        .detach(|| -> armctl_report::Result<Vec<Done>> {
            let entries = run_entries(base, &names, None)?;
            entries
                .into_iter()
                .map(|e| {
                    let run = match &e.result {
                        Some(r) => {
                            let s = scenario_for(base, &e.name)?;
                            let (n, c) = trace_columns(r);
                            Some((n, c, summary_json(&s, r), r.completed()))
                        }
                        None => None,
                    };
                    Ok((
                        e.name,
                        e.velocity,
                        e.status,
                        e.metrics.map(|m| m.columns()),
                        run,
                    ))
                })
                .collect()
        })
        .map_err(py_err)?;
    let d = PyDict::new(py);
    for (name, velocity, status, metrics, run) in done {
        let entry = PyDict::new(py);
        entry.set_item("velocity", velocity)?;
        entry.set_item("status", status)?;
        match metrics {
            Some(m) => {
                let md = PyDict::new(py);
                for (k, v) in m {
                    md.set_item(k, v)?;
                }
                entry.set_item("metrics", md)?;
            }
            None => entry.set_item("metrics", py.None())?,
        }
        match run {
            Some((n, c, json, completed)) => {
                entry.set_item("run", Py::new(py, make_run(py, n, c, &json, completed)?)?)?
            }
            None => entry.set_item("run", py.None())?,
        }
        d.set_item(name, entry)?;
    }
    Ok(d)
}

/// The metric column names of `summary.json`'s metrics and `runs.csv`, for
/// an arm of `joints` joints.
#[pyfunction]
fn metric_names(joints: usize) -> Vec<String> {
    Metrics::column_names(joints)
}

// --------------------------------------------------------------------- Arm

/// An arm's rigid-body dynamics (see the Python `armctl.Arm` documentation).
#[pyclass(module = "armctl._armctl", frozen)]
pub struct Arm {
    arm: ScenarioArm,
    name: String,
    joint_names: Vec<String>,
}

macro_rules! each_arm {
    ($self:expr, $a:ident => $body:expr) => {
        match &$self.arm {
            ScenarioArm::TwoLink($a) => $body,
            ScenarioArm::Chain(chain) => {
                let $a: &SerialChain = chain;
                $body
            }
        }
    };
}

fn matrix_to_py<'py, D: JointDim>(
    py: Python<'py>,
    m: &armctl::JointMatrix<D>,
) -> PyResult<Bound<'py, PyArray2<f64>>>
where
    DefaultAllocator: JointStorage<D>,
{
    let rows: Vec<Vec<f64>> = (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect();
    Ok(PyArray2::from_vec2(py, &rows)?)
}

impl Arm {
    fn vector<P: Plant>(
        &self,
        arm: &P,
        x: &Bound<'_, PyAny>,
        name: &str,
    ) -> PyResult<JointVector<P::Dof>>
    where
        DefaultAllocator: JointStorage<P::Dof>,
    {
        let values = floats(x, name)?;
        let v = joint_vector(arm.dof(), &values, name, &|| self.joint_names.clone())?;
        finite(&values, name)?;
        Ok(v)
    }
}

#[pymethods]
impl Arm {
    /// A serial chain read from a URDF file; `tip_link` names the chain's
    /// last link where the arm branches (e.g. `panda_hand`).
    #[staticmethod]
    #[pyo3(signature = (path, tip_link = None))]
    fn from_urdf(path: PathBuf, tip_link: Option<&str>) -> PyResult<Self> {
        let chain = SerialChain::from_urdf_file(&path, tip_link).map_err(py_err)?;
        Ok(Self::of(
            ScenarioArm::Chain(Arc::new(chain)),
            &path.display().to_string(),
        ))
    }

    /// The arm of a scenario (its `[plant]` section).
    #[staticmethod]
    fn from_scenario(py: Python<'_>, scenario: &Bound<'_, PyAny>) -> PyResult<Self> {
        let scenario = scenario_arg(py, scenario)?;
        let arm = scenario.arm().map_err(py_err)?;
        Ok(Self::of(arm, &scenario.source))
    }

    /// The arm's name (the URDF's robot name, or `two-link arm of ...`).
    #[getter]
    fn name(&self) -> String {
        self.name.clone()
    }

    /// The number of joints.
    #[getter]
    fn n_joints(&self) -> usize {
        self.joint_names.len()
    }

    /// The joint names, root to tip.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.joint_names.clone()
    }

    /// The mass matrix M(q) (n x n, kg m^2).
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        each_arm!(self, a => {
            let q = self.vector(a, q, "q")?;
            matrix_to_py(py, &a.mass_matrix(&q))
        })
    }

    /// The Coriolis and centrifugal matrix C(q, v) (n x n); C(q, v) @ v is
    /// the vector `armctl dynamics` prints.
    fn coriolis<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        each_arm!(self, a => {
            let q = self.vector(a, q, "q")?;
            let v = self.vector(a, v, "v")?;
            matrix_to_py(py, &a.coriolis(&q, &v))
        })
    }

    /// The gravity torques G(q) (N m).
    fn gravity<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        each_arm!(self, a => {
            let q = self.vector(a, q, "q")?;
            Ok(vector_to_py(py, &a.gravity(&q)))
        })
    }

    /// The joint accelerations M(q)^-1 (tau - C(q, v) v - G(q)), friction
    /// left out (rad/s^2).
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        each_arm!(self, a => {
            let q = self.vector(a, q, "q")?;
            let v = self.vector(a, v, "v")?;
            let tau = self.vector(a, tau, "tau")?;
            if a.mass_matrix(&q).cholesky().is_none() {
                return Err(bad(format!(
                    "{}: the mass matrix is not positive definite at this q (a massless joint?)",
                    self.name
                )));
            }
            Ok(vector_to_py(py, &a.forward_dynamics(&q, &v, &tau)))
        })
    }

    /// The joint torques M(q) a + C(q, v) v + G(q) (N m), friction left out.
    fn inverse_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
        a: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let acc = a;
        each_arm!(self, a => {
            let q = self.vector(a, q, "q")?;
            let v = self.vector(a, v, "v")?;
            let acc = self.vector(a, acc, "a")?;
            Ok(vector_to_py(py, &a.inverse_dynamics(&q, &v, &acc)))
        })
    }

    fn __repr__(&self) -> String {
        format!("Arm({:?}, {} joints)", self.name, self.joint_names.len())
    }
}

impl Arm {
    fn of(arm: ScenarioArm, source: &str) -> Self {
        let (name, joint_names) = match &arm {
            ScenarioArm::TwoLink(_) => (
                format!("two-link arm of {source}"),
                vec!["joint1".to_string(), "joint2".to_string()],
            ),
            ScenarioArm::Chain(c) => (
                c.name.clone(),
                c.joint_names().iter().map(|s| s.to_string()).collect(),
            ),
        };
        Self {
            arm,
            name,
            joint_names,
        }
    }
}

// ---------------------------------------------------------------- friction

/// Applies `f` elementwise to an array or a number, returning the same kind.
fn map1<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    name: &str,
    f: impl Fn(f64) -> f64,
) -> PyResult<Bound<'py, PyAny>> {
    if let Ok(v) = x.extract::<f64>() {
        if !x.hasattr("shape")? || x.getattr("shape")?.len()? == 0 {
            return Ok(f(v).into_pyobject(py)?.into_any());
        }
    }
    let a = x
        .extract::<numpy::PyReadonlyArrayDyn<'py, f64>>()
        .or_else(|_| {
            let np = PyModule::import(py, "numpy")?;
            np.call_method1("asarray", (x, "float64"))?
                .extract::<numpy::PyReadonlyArrayDyn<'py, f64>>()
        })
        .map_err(|_| bad(format!("{name}: expected a number or an array of numbers")))?;
    let out = a.as_array().mapv(f);
    Ok(numpy::PyArrayDyn::from_owned_array(py, out).into_any())
}

/// Applies `f` elementwise to two broadcast-compatible arrays or numbers.
fn map2<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    f: impl Fn(f64, f64) -> f64,
) -> PyResult<Bound<'py, PyAny>> {
    let np = PyModule::import(py, "numpy")?;
    let b = np.call_method1(
        "broadcast_arrays",
        (
            np.call_method1("asarray", (x, "float64"))?,
            np.call_method1("asarray", (y, "float64"))?,
        ),
    )?;
    let shape: Vec<usize> = b.get_item(0)?.getattr("shape")?.extract()?;
    let flat = |a: Bound<'py, PyAny>| -> PyResult<Vec<f64>> {
        np.call_method1("ravel", (a,))?.extract::<Vec<f64>>()
    };
    let xs = flat(b.get_item(0)?)?;
    let ys = flat(b.get_item(1)?)?;
    let values: Vec<f64> = xs.iter().zip(&ys).map(|(a, b)| f(*a, *b)).collect();
    if shape.is_empty() {
        return Ok(values[0].into_pyobject(py)?.into_any());
    }
    let out = PyArray1::from_vec(py, values).reshape(shape)?;
    Ok(out.into_any())
}

/// The friction torque of `m` at (v, z).
fn model_torque(m: &FrictionModel, v: f64, z: f64) -> f64 {
    m.torque(v, z)
}

/// The response of the LuGre state to a velocity held over each interval
/// [t_k, t_{k+1}) at v_k: exact, since with v constant dz/dt = v - a z
/// (a = mu0 |v| / h(v)) is linear: z(t + dt) = z_ss + (z - z_ss) e^(-a dt).
fn held_response(p: &LuGreParameters, t: &[f64], v: &[f64], z0: f64) -> (Vec<f64>, Vec<f64>) {
    let m = FrictionModel::LuGre(*p);
    let mut z = z0;
    let mut torque = Vec::with_capacity(t.len());
    let mut zs = Vec::with_capacity(t.len());
    for k in 0..t.len() {
        torque.push(m.torque(v[k], z));
        zs.push(z);
        if k + 1 < t.len() {
            let dt = t[k + 1] - t[k];
            let a = p.mu0 * v[k].abs() / p.stribeck(v[k]);
            if a > 0.0 {
                let z_ss = m.steady_state_deflection(v[k]);
                z = z_ss + (z - z_ss) * (-a * dt).exp();
            }
        }
    }
    (torque, zs)
}

/// Two NumPy arrays (a LuGre response: the torque and the deflection).
type TwoArrays<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

macro_rules! friction_class {
    ($name:ident, $doc:literal, { $($extra:tt)* }) => {
        #[doc = $doc]
        #[pyclass(module = "armctl._armctl", frozen)]
        pub struct $name {
            model: FrictionModel,
        }

        #[pymethods]
        impl $name {
            /// The torque in steady sliding at constant velocity `v` (N m),
            /// elementwise.
            fn steady_state<'py>(&self, py: Python<'py>, v: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
                let m = self.model;
                map1(py, v, "v", move |v| m.steady_state_torque(v))
            }

            /// The friction torque at velocity `v` and bristle deflection `z`
            /// (N m; `z` matters for LuGre only), elementwise.
            #[pyo3(signature = (v, z = None))]
            fn torque<'py>(&self, py: Python<'py>, v: &Bound<'py, PyAny>, z: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyAny>> {
                let m = self.model;
                match z {
                    None => map1(py, v, "v", move |v| model_torque(&m, v, 0.0)),
                    Some(z) => map2(py, v, z, move |v, z| model_torque(&m, v, z)),
                }
            }

            fn __repr__(&self) -> String {
                format!("{:?}", self.model)
            }

            $($extra)*
        }
    };
}

friction_class!(LuGre, "LuGre friction (paper Eq. 7-9).", {
    /// LuGre with the paper's Table 1 values by default.
    #[new]
    #[pyo3(signature = (fc = 1.0, fs = 1.5, mu0 = 1e3, mu1 = 1e5f64.sqrt(), mu2 = 0.4, vs = 1e-3, kappa = 1.0))]
    fn new(fc: f64, fs: f64, mu0: f64, mu1: f64, mu2: f64, vs: f64, kappa: f64) -> PyResult<Self> {
        let p = LuGreParameters {
            fc,
            fs,
            mu0,
            mu1,
            mu2,
            vs,
            kappa,
        };
        Ok(Self {
            model: validated(FrictionModel::LuGre(p))?,
        })
    }

    /// The bristle deflection in steady sliding at `v` (rad), elementwise.
    fn steady_state_deflection<'py>(
        &self,
        py: Python<'py>,
        v: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let m = self.model;
        map1(py, v, "v", move |v| m.steady_state_deflection(v))
    }

    /// dz/dt at velocity `v` and deflection `z` (rad/s), elementwise.
    fn deflection_rate<'py>(
        &self,
        py: Python<'py>,
        v: &Bound<'py, PyAny>,
        z: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let m = self.model;
        map2(py, v, z, move |v, z| m.deflection_rate(v, z))
    }

    /// The response to a velocity signal: the torque and the deflection at
    /// each sample of `t`, with `v[k]` held over [t[k], t[k+1]).
    #[pyo3(signature = (t, v, z0 = 0.0))]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
        z0: f64,
    ) -> PyResult<TwoArrays<'py>> {
        let t = floats(t, "t")?;
        let v = floats(v, "v")?;
        if t.len() != v.len() {
            return Err(bad(format!(
                "t and v: {} and {} samples; give one velocity per time",
                t.len(),
                v.len()
            )));
        }
        finite(&t, "t")?;
        finite(&v, "v")?;
        if !z0.is_finite() {
            return Err(bad(format!("z0: {z0} is not a finite number")));
        }
        if let Some(k) = (1..t.len()).find(|&k| t[k] <= t[k - 1]) {
            return Err(bad(format!(
                "t: must increase strictly (t[{k}] = {} after t[{}] = {})",
                t[k],
                k - 1,
                t[k - 1]
            )));
        }
        let FrictionModel::LuGre(p) = self.model else {
            unreachable!("a LuGre holds a LuGre model")
        };
        let (torque, z) = py.detach(|| held_response(&p, &t, &v, z0));
        Ok((PyArray1::from_vec(py, torque), PyArray1::from_vec(py, z)))
    }

    /// The parameters as a dict.
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let FrictionModel::LuGre(p) = self.model else {
            unreachable!()
        };
        let d = PyDict::new(py);
        for (k, v) in [
            ("fc", p.fc),
            ("fs", p.fs),
            ("mu0", p.mu0),
            ("mu1", p.mu1),
            ("mu2", p.mu2),
            ("vs", p.vs),
            ("kappa", p.kappa),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }
});
friction_class!(
    CoulombViscous,
    "Coulomb + viscous friction, regularised at v = 0.",
    {
        /// Coulomb + viscous with Table 1's fc and mu2 by default.
        #[new]
        #[pyo3(signature = (fc = 1.0, viscous = 0.4, v_reg = 1e-3))]
        fn new(fc: f64, viscous: f64, v_reg: f64) -> PyResult<Self> {
            let p = CoulombViscousParameters { fc, viscous, v_reg };
            Ok(Self {
                model: validated(FrictionModel::CoulombViscous(p))?,
            })
        }
    }
);
friction_class!(
    Stribeck,
    "Static Stribeck friction, regularised at v = 0.",
    {
        /// Static Stribeck with Table 1's values by default.
        #[new]
        #[pyo3(signature = (fc = 1.0, fs = 1.5, vs = 1e-3, viscous = 0.4, v_reg = 1e-4))]
        fn new(fc: f64, fs: f64, vs: f64, viscous: f64, v_reg: f64) -> PyResult<Self> {
            let p = StribeckParameters {
                fc,
                fs,
                vs,
                viscous,
                v_reg,
            };
            Ok(Self {
                model: validated(FrictionModel::Stribeck(p))?,
            })
        }
    }
);

fn validated(model: FrictionModel) -> PyResult<FrictionModel> {
    model
        .validate()
        .map_err(|e| bad(format!("friction: {e}")))?;
    Ok(model)
}

/// The native module.
#[pymodule]
fn _armctl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scenario>()?;
    m.add_class::<Run>()?;
    m.add_class::<Controller>()?;
    m.add_class::<Arm>()?;
    m.add_class::<LuGre>()?;
    m.add_class::<CoulombViscous>()?;
    m.add_class::<Stribeck>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(metric_names, m)?)?;
    m.add_function(wrap_pyfunction!(_time_simulation, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
