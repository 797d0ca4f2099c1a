//! `armctl tune`: every controller tuned by the same CMA-ES, with the same
//! budget, seed and objective, on the training cases of a tuning file
//! ([`armctl::scenario::tuning`]), then run on the held-out cases.
//! `docs/TUNING.md` documents it.
//!
//! Writes `tuned/<controller>.toml` (the first training case with the
//! tuned values, a complete scenario), `tuned.json` (the tuned values by
//! key, read by `armctl compare --tuned`), `tuning.csv` (one row per
//! evaluation), `convergence-<controller>.svg/png` and `report.md`, then
//! the manifest. The results are the same bytes for any thread count: each
//! generation's points come from the seed alone, and their costs are
//! gathered in order.

mod defaults;
mod render;

pub use defaults::{default_parameters, has_funnel};
pub use render::train_cost;

use crate::compare::{scenario_for, ALL_CONTROLLERS};
use crate::output::{Manifest, OutputDir};
use crate::sweep::MAX_THREADS;
use crate::{Error, Result};
use armctl::metrics::{MetricSettings, Metrics};
use armctl::optimize::{self, Bound, CmaSettings, Evaluation};
use armctl::scenario::tuning::{
    get_value, is_controller_key, set_value, Cost, ParameterSpec, Tuning,
};
use armctl::scenario::Scenario;
use rayon::prelude::*;
use std::path::Path;

/// Options of [`tune`].
pub struct TuneOptions<'a> {
    /// Controllers to tune (`armctl compare`'s names).
    pub controllers: Vec<String>,
    /// Evaluations per controller.
    pub budget: usize,
    /// Worker threads (None: all cores).
    pub threads: Option<usize>,
    /// Called after each batch of evaluations with (done, total) over all controllers.
    pub progress: &'a (dyn Fn(usize, usize) + Sync),
}

/// One parameter of a controller's problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// Dotted key.
    pub key: String,
    /// Bounds and scale.
    pub bound: Bound,
    /// The value in the controller's scenario before tuning (its rule).
    pub rule: f64,
}

/// One run of a controller on one case.
#[derive(Debug, Clone)]
pub struct CaseRun {
    /// The case's name.
    pub case: String,
    /// Its cost under the objective.
    pub cost: Cost,
    /// Its metrics (None if the scenario was rejected).
    pub metrics: Option<Metrics>,
    /// "completed", "diverged at t s" or "rejected: ...".
    pub status: String,
}

/// One evaluation with its cost's parts.
#[derive(Debug, Clone)]
pub struct Record {
    /// The evaluation (unit-box point, generation, cost).
    pub evaluation: Evaluation,
    /// The parameter values.
    pub values: Vec<f64>,
    /// The cost's parts (the mean over the training cases).
    pub cost: Cost,
}

/// A tuned controller.
#[derive(Debug, Clone)]
pub struct Tuned {
    /// Its name.
    pub name: String,
    /// Its parameters.
    pub parameters: Vec<Parameter>,
    /// The best values found.
    pub values: Vec<f64>,
    /// Every evaluation, in order (the first is the rule's values).
    pub records: Vec<Record>,
    /// The tuned values on each training case.
    pub train: Vec<CaseRun>,
    /// The tuned values on each held-out case.
    pub test: Vec<CaseRun>,
    /// The rule's values on each held-out case.
    pub test_rule: Vec<CaseRun>,
}

/// What [`tune`] returns.
#[derive(Debug, Clone)]
pub struct TuneOutcome {
    /// One per controller, in the order given.
    pub tuned: Vec<Tuned>,
    /// `report.md`.
    pub report: String,
    /// The manifest written.
    pub manifest: Manifest,
}

/// The files `armctl tune` may write (beside the manifest).
pub fn tune_files() -> Vec<String> {
    let mut f: Vec<String> = ["report.md", "tuning.csv", "tuned.json"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for n in ALL_CONTROLLERS {
        f.push(format!("tuned/{n}.toml"));
        f.push(format!("convergence-{n}.svg"));
        f.push(format!("convergence-{n}.png"));
    }
    f
}

/// A controller's problem: its scenario on each training case as a TOML
/// tree, and its parameters.
struct Problem {
    name: String,
    parameters: Vec<Parameter>,
    train: Vec<toml::Value>,
    test: Vec<toml::Value>,
}

fn tree_of(s: &Scenario) -> Result<toml::Value> {
    toml::Value::try_from(&s.spec).map_err(|e| Error::Input {
        file: s.source.clone(),
        message: e.to_string(),
    })
}

impl Problem {
    fn new(tuning: &Tuning, name: &str) -> Result<Self> {
        let bad = |message: String| Error::Input {
            file: tuning.source.clone(),
            message,
        };
        let trees = |cases: &[armctl::scenario::tuning::Case]| -> Result<Vec<toml::Value>> {
            cases
                .iter()
                .map(|c| tree_of(&scenario_for(&c.scenario, name)?))
                .collect()
        };
        let train = trees(&tuning.train)?;
        let test = trees(&tuning.test)?;
        let (specs, origin): (Vec<ParameterSpec>, String) = match tuning.spec.parameters.get(name) {
            Some(p) => (p.clone(), format!("parameters.{name}")),
            None => (
                default_parameters(name, tuning.train[0].scenario.joints()),
                format!("the default parameters of {name} (docs/TUNING.md)"),
            ),
        };
        let mut parameters = Vec::new();
        for (k, p) in specs.iter().enumerate() {
            let field = format!("{origin}[{k}]");
            let bound = p.bound(&field)?;
            let rule = get_value(&train[0], &p.key).map_err(|m| {
                bad(format!(
                    "invalid value for `{field}.key`: {:?} ({m}; the key is read in {}'s scenario, `armctl run` writes one in full)",
                    armctl::input::echo(&p.key),
                    armctl::input::echo(name)
                ))
            })?;
            parameters.push(Parameter {
                key: p.key.clone(),
                bound,
                rule,
            });
        }
        Ok(Self {
            name: name.to_string(),
            parameters,
            train,
            test,
        })
    }

    /// The scenario of `tree` with `values` at the parameters' keys.
    fn scenario(&self, tree: &toml::Value, values: &[f64], label: &str) -> Result<Scenario> {
        let mut t = tree.clone();
        for (p, v) in self.parameters.iter().zip(values) {
            set_value(&mut t, &p.key, &toml::Value::Float(*v))
                .map_err(|m| Error::invalid(&p.key, v, m))?;
        }
        let text = toml::to_string(&t).map_err(|e| Error::Input {
            file: label.to_string(),
            message: e.to_string(),
        })?;
        Ok(Scenario::from_toml_str(&text, label)?)
    }

    fn run(&self, tuning: &Tuning, tree: &toml::Value, values: &[f64], case: &str) -> CaseRun {
        let o = &tuning.spec.objective;
        let label = format!("{} [{} on {case}]", tuning.source, self.name);
        let funnel = has_funnel(&self.name);
        match self
            .scenario(tree, values, &label)
            .and_then(|s| Ok((s.spec.duration, s.simulate()?)))
        {
            Ok((duration, r)) => {
                let m = Metrics::of(&r.trace, r.completed(), &MetricSettings::default());
                let status = match &r.status {
                    armctl::sim::RunStatus::Completed => "completed".to_string(),
                    armctl::sim::RunStatus::Diverged { t, .. } => format!("diverged at {t:.3} s"),
                };
                CaseRun {
                    case: case.to_string(),
                    cost: o.cost(&m, duration, funnel),
                    metrics: Some(m),
                    status,
                }
            }
            Err(e) => CaseRun {
                case: case.to_string(),
                cost: o.rejected(),
                metrics: None,
                status: format!("rejected: {e}"),
            },
        }
    }

    fn values(&self, point: &nalgebra::DVector<f64>) -> Vec<f64> {
        self.parameters
            .iter()
            .zip(point.iter())
            .map(|(p, u)| p.bound.from_unit(*u))
            .collect()
    }
}

/// Checks the controllers' names and the budget.
fn check_options(opts: &TuneOptions) -> Result<()> {
    if opts.controllers.is_empty() {
        return Err(Error::invalid(
            "--controllers",
            "",
            "at least one controller (or `controllers = [...]` in the tuning file)",
        ));
    }
    // `smc,` and `pd,,smc` hold an empty name: a typo, not a controller.
    if opts.controllers.iter().any(|n| n.trim().is_empty()) {
        return Err(Error::invalid(
            "--controllers",
            format!("{:?}", opts.controllers.join(",")),
            format!(
                "an empty name in the list; give comma-separated names without empty ones (known controllers: {})",
                ALL_CONTROLLERS.join(", ")
            ),
        ));
    }
    for (i, n) in opts.controllers.iter().enumerate() {
        if !ALL_CONTROLLERS.contains(&n.as_str()) {
            return Err(Error::invalid(
                "--controllers",
                n,
                format!("known controllers: {}", ALL_CONTROLLERS.join(", ")),
            ));
        }
        if opts.controllers[..i].contains(n) {
            return Err(Error::invalid(
                "--controllers",
                opts.controllers.join(","),
                format!("lists `{n}` twice; name each controller once"),
            ));
        }
    }
    // Every evaluation is kept and written (armctl::optimize::MAX_BUDGET).
    if !(1..=optimize::MAX_BUDGET).contains(&opts.budget) {
        return Err(Error::invalid(
            "--budget",
            opts.budget,
            format!(
                "1 to {} evaluations per controller (docs/TUNING.md; the tuning file's `budget` has the same range)",
                optimize::MAX_BUDGET
            ),
        ));
    }
    if let Some(t) = opts.threads {
        if !(1..=MAX_THREADS).contains(&t) {
            return Err(Error::invalid(
                "--threads",
                t,
                format!("must be in [1, {MAX_THREADS}]"),
            ));
        }
    }
    // A bad RAYON_NUM_THREADS, before anything is computed.
    crate::sweep::worker_threads(opts.threads)?;
    Ok(())
}

/// `text` cut to at most 80 characters, with "..." where it was cut (the
/// echo of a value in a message).
fn echo(text: &str) -> String {
    if text.chars().count() <= 80 {
        text.to_string()
    } else {
        format!("{}...", text.chars().take(77).collect::<String>())
    }
}

/// Checks that every `[parameters.<name>]` of the tuning file names a
/// controller (one not tuned in this run is allowed: `--controllers` may
/// leave it out).
fn check_parameters(tuning: &Tuning) -> Result<()> {
    for name in tuning.spec.parameters.keys() {
        if !ALL_CONTROLLERS.contains(&name.as_str()) {
            return Err(Error::Input {
                file: tuning.source.clone(),
                message: format!(
                    "invalid value for `parameters.{}`: {:?} (not a controller; [[parameters.<controller>]] takes one of {})",
                    echo(name),
                    echo(name),
                    ALL_CONTROLLERS.join(", ")
                ),
            });
        }
    }
    Ok(())
}

/// The checks of a tuning file that need the controllers' scenarios (`armctl
/// check` and `armctl tune` run the same ones): every `[parameters.<name>]`
/// names a controller, every parameter's key is read in that controller's
/// scenario on the first training case (whether or not this run tunes it),
/// and the file's `controllers` are known names with their keys (defaults
/// included) read the same way.
pub fn check(tuning: &Tuning) -> Result<()> {
    check_parameters(tuning)?;
    for (i, n) in tuning.spec.controllers.iter().enumerate() {
        if !ALL_CONTROLLERS.contains(&n.as_str()) {
            return Err(Error::Input {
                file: tuning.source.clone(),
                message: format!(
                    "invalid value for `controllers[{i}]`: {:?} (known controllers: {})",
                    echo(n),
                    ALL_CONTROLLERS.join(", ")
                ),
            });
        }
    }
    let mut names: Vec<&str> = tuning.spec.controllers.iter().map(|s| s.as_str()).collect();
    names.extend(tuning.spec.parameters.keys().map(|s| s.as_str()));
    for (i, n) in names.iter().enumerate() {
        if !names[..i].contains(n) {
            Problem::new(tuning, n)?;
        }
    }
    Ok(())
}

/// Tunes the controllers (nothing written).
pub fn tune_only(tuning: &Tuning, opts: &TuneOptions) -> Result<Vec<Tuned>> {
    check_options(opts)?;
    check_parameters(tuning)?;
    // Every problem is built (and every key checked) before any run.
    let problems: Vec<Problem> = opts
        .controllers
        .iter()
        .map(|n| Problem::new(tuning, n))
        .collect::<Result<_>>()?;
    // The file's parameters of a controller not tuned in this run are
    // checked the same (they are the user's, and another run may tune it):
    // the checks of `armctl check`.
    check(tuning)?;
    let threads = crate::sweep::worker_threads(opts.threads)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::invalid("--threads", threads, e.to_string()))?;
    let settings = CmaSettings {
        seed: tuning.spec.seed,
        sigma0: tuning.spec.sigma0,
        population: tuning.spec.population,
    };
    // At most MAX_BUDGET x ALL_CONTROLLERS.len() (checked above).
    let total = opts.budget * problems.len();
    let mut done = 0usize;
    let mut out = Vec::new();
    for p in &problems {
        let x0: Vec<f64> = p
            .parameters
            .iter()
            .map(|q| q.bound.to_unit(q.rule))
            .collect();
        // The start: the rule's values clamped into the bounds (docs/TUNING.md).
        let start: Vec<f64> = p
            .parameters
            .iter()
            .map(|q| q.rule.clamp(q.bound.low, q.bound.high))
            .collect();
        let rule: Vec<f64> = p.parameters.iter().map(|q| q.rule).collect();
        let mut costs: Vec<(Vec<f64>, Cost)> = Vec::new();
        // The first batch is the start alone: the clamped rule's values
        // exactly (not through the unit box and back).
        let mut first = true;
        let evals = optimize::minimize(&x0, &settings, opts.budget, |points| {
            let values: Vec<Vec<f64>> = if std::mem::take(&mut first) {
                vec![start.clone()]
            } else {
                points.iter().map(|pt| p.values(pt)).collect()
            };
            let jobs: Vec<(usize, usize)> = (0..points.len())
                .flat_map(|i| (0..p.train.len()).map(move |c| (i, c)))
                .collect();
            let runs: Vec<Cost> = pool.install(|| {
                jobs.par_iter()
                    .map(|&(i, c)| {
                        p.run(tuning, &p.train[c], &values[i], &tuning.train[c].name)
                            .cost
                    })
                    .collect()
            });
            let per_point: Vec<Cost> = runs.chunks(p.train.len()).map(Cost::mean).collect();
            let totals = per_point.iter().map(|c| c.total).collect();
            costs.extend(values.into_iter().zip(per_point));
            done += points.len();
            (opts.progress)(done, total);
            totals
        })?;
        let records: Vec<Record> = evals
            .into_iter()
            .zip(costs)
            .map(|(evaluation, (values, cost))| Record {
                evaluation,
                values,
                cost,
            })
            .collect();
        let best = optimize::best(
            &records
                .iter()
                .map(|r| r.evaluation.clone())
                .collect::<Vec<_>>(),
        )
        .map(|b| b.point.clone())
        .expect("a budget of at least one");
        let values = records
            .iter()
            .find(|r| r.evaluation.point == best)
            .map(|r| r.values.clone())
            .expect("the best is an evaluation");
        let (train, test, test_rule) = pool.install(|| {
            let on =
                |trees: &[toml::Value], cases: &[armctl::scenario::tuning::Case], v: &[f64]| {
                    trees
                        .par_iter()
                        .zip(cases)
                        .map(|(t, c)| p.run(tuning, t, v, &c.name))
                        .collect::<Vec<_>>()
                };
            (
                on(&p.train, &tuning.train, &values),
                on(&p.test, &tuning.test, &values),
                on(&p.test, &tuning.test, &rule),
            )
        });
        out.push(Tuned {
            name: p.name.clone(),
            parameters: p.parameters.clone(),
            values,
            records,
            train,
            test,
            test_rule,
        });
    }
    Ok(out)
}

/// The tuned scenario of a controller: its first training case with the
/// tuned values.
pub fn tuned_scenario(tuning: &Tuning, t: &Tuned) -> Result<Scenario> {
    let p = Problem::new(tuning, &t.name)?;
    p.scenario(
        &p.train[0],
        &t.values,
        &format!("{} [{} tuned]", tuning.source, t.name),
    )
}

/// Tunes the controllers and writes the outputs into `out` (the manifest
/// last; `inputs`, the files read, are never overwritten).
pub fn tune(
    tuning: &Tuning,
    out: &Path,
    opts: &TuneOptions,
    inputs: &[&Path],
) -> Result<TuneOutcome> {
    check_options(opts)?;
    check_parameters(tuning)?;
    crate::output::check_inputs(out, "tune", &tune_files(), inputs)?;
    let tuned = tune_only(tuning, opts)?;
    // A box of which every evaluated value was refused ([-5, -1] for a gain
    // that must be > 0) has no tuned scenario to write: refused, naming the
    // controller, its box and the validation's message, before any output.
    for t in &tuned {
        if let Some(first) = t.train.first().filter(|r| r.metrics.is_none()) {
            let boxes: Vec<String> = t
                .parameters
                .iter()
                .map(|p| {
                    format!(
                        "{} in [{}, {}]",
                        p.key,
                        armctl::input::number(p.bound.low),
                        armctl::input::number(p.bound.high)
                    )
                })
                .collect();
            return Err(Error::Input {
                file: tuning.source.clone(),
                message: format!(
                    "the best of the {} evaluations of {} is refused by the scenario's validation (every one was, or all the others cost more), so there is no tuned scenario: give bounds the scenario accepts for {} (the best values, {}: {})",
                    t.records.len(),
                    t.name,
                    boxes.join(", "),
                    t.values.iter().map(|v| armctl::input::number(*v)).collect::<Vec<_>>().join(", "),
                    first.status
                ),
            });
        }
    }
    let dir = OutputDir::begin(out, "tune", &tune_files(), inputs)?;
    let mut json = serde_json::Map::new();
    for t in &tuned {
        let mut s = tuned_scenario(tuning, t)?;
        s.spec.description = format!(
            "{} tuned by armctl tune on {} (case {})",
            t.name, tuning.source, tuning.train[0].name
        );
        let mut text = format!(
            "# Written by `armctl tune` from {}: {} with its tuned parameters\n# (budget {} evaluations, seed {}, cost on the training cases {:?}):\n",
            tuning.source,
            t.name,
            opts.budget,
            tuning.spec.seed,
            render::train_cost(t)
        );
        for (p, v) in t.parameters.iter().zip(&t.values) {
            text.push_str(&format!("#   {} = {v:?} (rule {:?})\n", p.key, p.rule));
        }
        text.push_str("# Every default spelled out; `armctl run` and `armctl check` accept it.\n");
        text.push_str(&s.to_toml());
        dir.write(&format!("tuned/{}.toml", t.name), text.as_bytes())?;
        let params: Vec<serde_json::Value> = t
            .parameters
            .iter()
            .zip(&t.values)
            .map(|(p, v)| serde_json::json!({ "key": p.key, "value": v }))
            .collect();
        json.insert(t.name.clone(), serde_json::Value::Array(params));
        crate::plot::write_figure(
            &render::convergence(t),
            &dir,
            &format!("convergence-{}", t.name),
        )?;
    }
    let doc = serde_json::json!({
        "tuning_file": tuning.source,
        "budget": opts.budget,
        "seed": tuning.spec.seed,
        // The arm's: `armctl compare --tuned` refuses another arm's scenario.
        "joints": tuning.train[0].scenario.joints(),
        "controllers": json,
    });
    let mut text = serde_json::to_string_pretty(&doc).expect("json");
    text.push('\n');
    dir.write("tuned.json", text.as_bytes())?;
    dir.write("tuning.csv", render::csv(tuning, &tuned).as_bytes())?;
    let report = render::report(tuning, &tuned, opts.budget);
    dir.write("report.md", report.as_bytes())?;
    let manifest = dir.finish()?;
    Ok(TuneOutcome {
        tuned,
        report,
        manifest,
    })
}

/// The tuned values of a tuned directory (its `tuned.json`), for `armctl
/// compare --tuned`.
#[derive(Debug, Clone)]
pub struct TunedGains {
    /// The directory.
    pub dir: String,
    /// The tuning file it came from.
    pub tuning_file: String,
    /// The tuned arm's number of joints.
    pub joints: usize,
    /// Per controller, its (key, value) pairs.
    pub controllers: Vec<(String, Vec<(String, f64)>)>,
    /// The directory's files (its manifest and every file it lists): the
    /// inputs a comparison must not overwrite.
    pub files: Vec<std::path::PathBuf>,
}

impl TunedGains {
    /// Reads `dir/tuned.json` (written by `armctl tune`).
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join("tuned.json");
        let label = path.display().to_string();
        let bad = |message: String| Error::Input {
            file: label.clone(),
            message,
        };
        if let Err(e) = std::fs::metadata(dir) {
            return Err(Error::Input {
                file: dir.display().to_string(),
                message: format!(
                    "--tuned takes a directory written by `armctl tune`: {}",
                    if e.kind() == std::io::ErrorKind::NotFound {
                        "it does not exist".to_string()
                    } else {
                        format!("cannot read it ({e})")
                    }
                ),
            });
        }
        // Only a finished tuning: its manifest complete and listing tuned.json.
        let manifest =
            crate::output::check_whole(dir, &["tune"], &["tuned.json"]).map_err(|m| {
                bad(format!(
                    "--tuned takes a directory written by `armctl tune` (its tuned.json): {m}"
                ))
            })?;
        let text = std::fs::read_to_string(&path).map_err(|e| {
            bad(format!(
                "cannot read it ({e}): --tuned takes a directory written by `armctl tune`"
            ))
        })?;
        let v: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
        // Gains by joint index only fit the arm they were tuned on.
        let joints = v["joints"]
            .as_u64()
            .and_then(|j| usize::try_from(j).ok())
            .filter(|j| *j >= 1)
            .ok_or_else(|| {
                bad(format!(
                    "`joints` = {}: the tuned arm's number of joints (1 or more) is needed, to check the compared scenario's; a tuned.json without it was written by an older armctl tune: tune again",
                    echo(&v["joints"].to_string())
                ))
            })?;
        let mut controllers = Vec::new();
        let map = v["controllers"]
            .as_object()
            .ok_or_else(|| bad("no `controllers` object".into()))?;
        for (name, params) in map {
            // A name compare does not know would be silently left out.
            if !ALL_CONTROLLERS.contains(&name.as_str()) {
                return Err(bad(format!(
                    "invalid value for `controllers.{}`: not a controller (known controllers: {})",
                    echo(name),
                    ALL_CONTROLLERS.join(", ")
                )));
            }
            let list = params
                .as_array()
                .ok_or_else(|| bad(format!("controllers.{name}: not a list")))?;
            let mut kv = Vec::new();
            for p in list {
                match (p["key"].as_str(), p["value"].as_f64()) {
                    // As the tuning file: only the controller's own values,
                    // so that every controller runs the compared scenario.
                    (Some(k), Some(_)) if !is_controller_key(k) => {
                        return Err(bad(format!(
                            "invalid value for `controllers.{name}`: the key {:?} (a tuned value sets a key of the controller's section, `controller.<name>`, so that every controller runs the compared scenario; this tuned.json was not written by armctl tune as it is)",
                            echo(k)
                        )))
                    }
                    (Some(k), Some(x)) => kv.push((k.to_string(), x)),
                    _ => {
                        return Err(bad(format!(
                            "controllers.{name}: an entry without key and value"
                        )))
                    }
                }
            }
            controllers.push((name.clone(), kv));
        }
        let files = std::iter::once(dir.join(crate::output::MANIFEST))
            .chain(manifest.files.iter().map(|f| dir.join(&f.path)))
            .collect();
        Ok(Self {
            dir: dir.display().to_string(),
            tuning_file: v["tuning_file"].as_str().unwrap_or("").to_string(),
            joints,
            controllers,
            files,
        })
    }

    /// The directory's files as inputs (for [`crate::output::OutputDir::begin`]).
    pub fn inputs(&self) -> Vec<&Path> {
        self.files.iter().map(|p| p.as_path()).collect()
    }

    /// Refuses (a bad-input error) a scenario whose arm has another number
    /// of joints than the tuned one: the gains are set by joint index
    /// (`controller.kp[1]`), so they would land on the wrong joints or
    /// fail.
    pub fn check_arm(&self, scenario: &Scenario) -> Result<()> {
        let n = scenario.joints();
        if n == self.joints {
            return Ok(());
        }
        Err(Error::Input {
            file: format!("{}/tuned.json", self.dir),
            message: format!(
                "`joints` = {}: the gains were tuned on an arm of {} joints (on `{}`), and the compared scenario {} has {n}; --tuned takes a tuning of the compared arm",
                self.joints, self.joints, self.tuning_file, scenario.source
            ),
        })
    }

    /// The controllers with tuned values.
    pub fn names(&self) -> Vec<&str> {
        self.controllers.iter().map(|(n, _)| n.as_str()).collect()
    }

    /// `scenario` (controller `name`'s, from [`scenario_for`]) with the tuned
    /// values, if `name` was tuned.
    pub fn apply(&self, name: &str, scenario: Scenario) -> Result<Scenario> {
        let Some((_, kv)) = self.controllers.iter().find(|(n, _)| n == name) else {
            return Ok(scenario);
        };
        let file = format!("{}/tuned.json", self.dir);
        let mut t = tree_of(&scenario)?;
        for (k, v) in kv {
            set_value(&mut t, k, &toml::Value::Float(*v)).map_err(|m| Error::Input {
                file: file.clone(),
                message: format!(
                    "controllers.{name}: `{}` = {}: {m}",
                    echo(k),
                    armctl::input::number(*v)
                ),
            })?;
        }
        let text = toml::to_string(&t).map_err(|e| Error::Input {
            file: scenario.source.clone(),
            message: e.to_string(),
        })?;
        // A value the scenario refuses is the tuned.json's fault (armctl
        // tune writes only values its runs accepted): an input error, not a
        // rejected row.
        Scenario::from_toml_str(&text, &format!("{} (tuned)", scenario.source)).map_err(|e| {
            Error::Input {
                file,
                message: format!(
                    "controllers.{name}: the tuned values make {name}'s scenario invalid ({e}); tune again"
                ),
            }
        })
    }

    /// The tuned (key, value) pairs of controller `name`, if it was tuned.
    pub fn values(&self, name: &str) -> Option<&[(String, f64)]> {
        self.controllers
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, kv)| kv.as_slice())
    }

    /// A line for the comparison saying which gains are tuned.
    pub fn note(&self) -> String {
        format!(
            "Tuned gains from `{}` (armctl tune on `{}`) for: {}; the others keep their rule's gains.",
            self.dir,
            self.tuning_file,
            self.names().join(", ")
        )
    }
}

/// `scenario` with `tuned`'s values for controller `name`, if any (the
/// hook of [`crate::compare::compare_with`]).
pub fn with_tuned(tuned: Option<&TunedGains>, name: &str, scenario: Scenario) -> Result<Scenario> {
    match tuned {
        Some(t) => t.apply(name, scenario),
        None => Ok(scenario),
    }
}

/// A comparison's Markdown with [`TunedGains::note`] after its title.
pub fn note_tuned(markdown: String, tuned: Option<&TunedGains>) -> String {
    match (tuned, markdown.split_once("\n\n")) {
        (Some(t), Some((title, rest))) => format!("{title}\n\n{}\n\n{rest}", t.note()),
        _ => markdown,
    }
}
