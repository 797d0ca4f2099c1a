//! Tuning files (`armctl tune`): training and held-out cases, the
//! parameters to tune per controller, and the objective. `docs/TUNING.md`
//! documents the format; this module reads and checks it and computes the
//! cost of a run from its [`Metrics`]. Running the tuning is the report
//! crate's.

use super::sweep::{keys_overlap, lookup, set};
use super::{Scenario, TomlDoc};
use crate::error::{Error, Result};
use crate::metrics::Metrics;
use crate::optimize::{Bound, Scale, MAX_BUDGET, MAX_DIMENSION, MAX_POPULATION};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Linear or log scale, as written in a tuning file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ScaleName {
    /// Uniform in the value.
    Linear,
    /// Uniform in the logarithm (0 < low).
    #[default]
    Log,
}

impl From<ScaleName> for Scale {
    fn from(s: ScaleName) -> Scale {
        match s {
            ScaleName::Linear => Scale::Linear,
            ScaleName::Log => Scale::Log,
        }
    }
}

/// One parameter to tune: a dotted key of the controller's scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParameterSpec {
    /// Dotted key, e.g. `controller.kp[0]` or `controller.alpha1`; a key
    /// naming a list sets every element.
    pub key: String,
    /// Smallest value.
    pub low: f64,
    /// Largest value.
    pub high: f64,
    /// `log` (the default) or `linear`.
    #[serde(default)]
    pub scale: ScaleName,
}

impl ParameterSpec {
    /// The checked bounds; `field` names the entry in errors.
    pub fn bound(&self, field: &str) -> Result<Bound> {
        Bound::new(field, self.low, self.high, self.scale.into())
    }
}

/// One training or held-out case: a scenario file with changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseSpec {
    /// Short name for the report.
    pub name: String,
    /// The scenario file, relative to the tuning file.
    pub scenario: String,
    /// Values to set: dotted key = a number, or a list of numbers (one per element).
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
    /// Values to multiply: dotted key = factor.
    #[serde(default)]
    pub scale: BTreeMap<String, f64>,
}

/// One weighted term of the objective.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Term {
    /// A metric of docs/METRICS.md ([`OBJECTIVE_METRICS`]); per-joint metrics
    /// are averaged over the joints.
    pub metric: String,
    /// Its weight (>= 0).
    pub weight: f64,
}

/// The constraints, as penalties added to the cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Constraints {
    /// A run that did not complete costs `diverged (2 - t_end / duration)`
    /// and its terms are not counted; a scenario the parameters make
    /// invalid costs `2 diverged`.
    pub diverged: f64,
    /// Per second outside the funnel (`time_outside_bound`), for the
    /// designs that have a funnel (the FAFTPC variants).
    pub funnel: f64,
    /// Apply the funnel penalty to every controller, not only to the
    /// designs that have one.
    pub funnel_for_all: bool,
    /// The torque limit per joint (N m): one number (every joint's) or one
    /// per joint; none: no torque penalty. A single number is read as a
    /// list of one.
    #[serde(deserialize_with = "one_or_per_joint")]
    pub torque_limit: Option<Vec<f64>>,
    /// Per unit of relative excess: `torque sum_i max(0, peak_i / limit_i - 1)`.
    pub torque: f64,
}

/// `torque_limit`: one number or a list of numbers (a number read as a
/// list of one).
fn one_or_per_joint<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Option<Vec<f64>>, D::Error> {
    struct V;
    impl<'de> serde::de::Visitor<'de> for V {
        type Value = Vec<f64>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("one number (every joint's limit) or a list of numbers, one per joint")
        }
        fn visit_f64<E: serde::de::Error>(self, x: f64) -> std::result::Result<Vec<f64>, E> {
            Ok(vec![x])
        }
        fn visit_i64<E: serde::de::Error>(self, x: i64) -> std::result::Result<Vec<f64>, E> {
            Ok(vec![x as f64])
        }
        fn visit_u64<E: serde::de::Error>(self, x: u64) -> std::result::Result<Vec<f64>, E> {
            Ok(vec![x as f64])
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(
            self,
            mut seq: A,
        ) -> std::result::Result<Vec<f64>, A::Error> {
            let mut v = Vec::new();
            while let Some(x) = seq.next_element::<f64>()? {
                v.push(x);
            }
            Ok(v)
        }
    }
    d.deserialize_any(V).map(Some)
}

impl Default for Constraints {
    /// diverged 1000, funnel 10 per s, no torque limit, torque 10.
    fn default() -> Self {
        Self {
            diverged: 1000.0,
            funnel: 10.0,
            funnel_for_all: false,
            torque_limit: None,
            torque: 10.0,
        }
    }
}

/// The objective: weighted metrics plus constraint penalties, averaged over
/// the training cases.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Objective {
    /// The weighted metrics.
    pub terms: Vec<Term>,
    /// The penalties.
    #[serde(default)]
    pub constraints: Constraints,
}

/// The metrics an objective may use: those every controller has.
pub const OBJECTIVE_METRICS: [&str; 12] = [
    "rms",
    "iae",
    "ise",
    "itae",
    "max_error_after_transient",
    "settling_time",
    "control_energy",
    "peak_torque",
    "torque_variation",
    "torque_ripple",
    "time_outside_bound",
    "worst_bound_ratio",
];

/// Metric `name` of `m` ([`OBJECTIVE_METRICS`]), per-joint ones averaged
/// over the joints.
pub fn metric_value(m: &Metrics, name: &str) -> Option<f64> {
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    Some(match name {
        "rms" => mean(&m.rms),
        "iae" => mean(&m.iae),
        "ise" => mean(&m.ise),
        "itae" => mean(&m.itae),
        "max_error_after_transient" => mean(&m.max_error_after_transient),
        "settling_time" => mean(&m.settling_time),
        "control_energy" => mean(&m.control_energy),
        "peak_torque" => mean(&m.peak_torque),
        "torque_variation" => mean(&m.torque_variation),
        "torque_ripple" => mean(&m.torque_ripple),
        "time_outside_bound" => m.time_outside_bound,
        "worst_bound_ratio" => m.worst_bound_ratio,
        _ => return None,
    })
}

/// A cost and its parts.
#[derive(Debug, Clone, PartialEq)]
pub struct Cost {
    /// The sum of the parts.
    pub total: f64,
    /// Each term, weighted, in the objective's order.
    pub terms: Vec<f64>,
    /// The penalty for not completing.
    pub diverged: f64,
    /// The funnel penalty.
    pub funnel: f64,
    /// The torque penalty.
    pub torque: f64,
}

impl Cost {
    /// The part-by-part mean of several costs (the cost over the training cases).
    pub fn mean(costs: &[Cost]) -> Cost {
        let n = costs.len().max(1) as f64;
        let k = costs.first().map_or(0, |c| c.terms.len());
        let avg = |f: &dyn Fn(&Cost) -> f64| costs.iter().map(f).sum::<f64>() / n;
        Cost {
            total: avg(&|c| c.total),
            terms: (0..k).map(|i| avg(&|c| c.terms[i])).collect(),
            diverged: avg(&|c| c.diverged),
            funnel: avg(&|c| c.funnel),
            torque: avg(&|c| c.torque),
        }
    }
}

impl Objective {
    /// The cost of a run that was not even started (its scenario invalid).
    pub fn rejected(&self) -> Cost {
        let d = 2.0 * self.constraints.diverged;
        Cost {
            total: d,
            terms: vec![0.0; self.terms.len()],
            diverged: d,
            funnel: 0.0,
            torque: 0.0,
        }
    }

    /// The torque penalty's raw excess: sum_i max(0, peak_i / limit_i - 1)
    /// (0 without a limit).
    pub fn torque_excess(&self, m: &Metrics) -> f64 {
        match &self.constraints.torque_limit {
            None => 0.0,
            Some(l) => m
                .peak_torque
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let lim = l[i.min(l.len() - 1)];
                    (p / lim - 1.0).max(0.0)
                })
                .sum(),
        }
    }

    /// The cost of one run of `duration` s; `has_funnel`: the design has a
    /// funnel (the funnel penalty applies).
    pub fn cost(&self, m: &Metrics, duration: f64, has_funnel: bool) -> Cost {
        let c = &self.constraints;
        if !m.completed {
            let frac = if duration > 0.0 {
                (m.t_end / duration).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = c.diverged * (2.0 - frac);
            return Cost {
                total: d,
                terms: vec![0.0; self.terms.len()],
                diverged: d,
                funnel: 0.0,
                torque: 0.0,
            };
        }
        let terms: Vec<f64> = self
            .terms
            .iter()
            .map(|t| t.weight * metric_value(m, &t.metric).unwrap_or(f64::NAN))
            .collect();
        let funnel = if has_funnel || c.funnel_for_all {
            c.funnel * m.time_outside_bound
        } else {
            0.0
        };
        let torque = c.torque * self.torque_excess(m);
        let total = terms.iter().sum::<f64>() + funnel + torque;
        Cost {
            total,
            terms,
            diverged: 0.0,
            funnel,
            torque,
        }
    }
}

/// The tuning file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TuningFile {
    /// Free text for the report.
    #[serde(default)]
    pub description: String,
    /// Seeds the optimiser (the same for every controller).
    #[serde(default)]
    pub seed: u64,
    /// Evaluations per controller when `--budget` is not given.
    #[serde(default)]
    pub budget: Option<usize>,
    /// Controllers when `--controllers` is not given (`armctl compare`'s names).
    #[serde(default)]
    pub controllers: Vec<String>,
    /// CMA-ES initial step size in unit-box coordinates (default 0.3).
    #[serde(default = "default_sigma0")]
    pub sigma0: f64,
    /// CMA-ES points per generation (default 4 + floor(3 ln n)).
    #[serde(default)]
    pub population: Option<usize>,
    /// The training cases (at least one).
    pub train: Vec<CaseSpec>,
    /// The held-out cases.
    #[serde(default)]
    pub test: Vec<CaseSpec>,
    /// The objective.
    pub objective: Objective,
    /// Parameters per controller, replacing that controller's defaults.
    #[serde(default)]
    pub parameters: BTreeMap<String, Vec<ParameterSpec>>,
}

fn default_sigma0() -> f64 {
    0.3
}

/// A case with its scenario loaded and changed.
#[derive(Debug, Clone)]
pub struct Case {
    /// Its name.
    pub name: String,
    /// The scenario file as written in the tuning file.
    pub file: String,
    /// The scenario, changes applied.
    pub scenario: Scenario,
}

/// A loaded, checked tuning file.
#[derive(Debug, Clone)]
pub struct Tuning {
    /// The file's content.
    pub spec: TuningFile,
    /// The file's path (for messages).
    pub source: String,
    /// The training cases.
    pub train: Vec<Case>,
    /// The held-out cases.
    pub test: Vec<Case>,
}

/// Whether dotted `key` names a value of the `[controller]` section
/// (`controller.kp[0]`, `controller.eso.bandwidth`): the only keys a tuning
/// may tune (docs/TUNING.md).
pub fn is_controller_key(key: &str) -> bool {
    key.strip_prefix("controller.")
        .is_some_and(|rest| !rest.is_empty())
}

/// Sets dotted `key` of a scenario tree to a number, or element by element
/// to a list of numbers.
pub fn set_value(
    tree: &mut toml::Value,
    key: &str,
    value: &toml::Value,
) -> std::result::Result<(), String> {
    lookup(tree, key)?;
    let num = |v: &toml::Value| {
        v.as_float()
            .or(v.as_integer().map(|i| i as f64))
            .filter(|x| x.is_finite())
    };
    match value {
        toml::Value::Array(items) => {
            let len = lookup(tree, key)?.as_array().map(|a| a.len());
            if len != Some(items.len()) {
                return Err(format!(
                    "a list of {} numbers for a value with {}",
                    items.len(),
                    len.map_or("one number".into(), |n| format!("{n} elements"))
                ));
            }
            for (i, x) in items.iter().enumerate() {
                let x = num(x).ok_or("a list of finite numbers")?;
                set(tree, &format!("{key}[{i}]"), x, false)?;
            }
            Ok(())
        }
        v => set(
            tree,
            key,
            num(v).ok_or("a finite number or a list of them")?,
            false,
        ),
    }
}

/// The number at dotted `key` of a scenario tree (the first element of a list).
pub fn get_value(tree: &toml::Value, key: &str) -> std::result::Result<f64, String> {
    let v = lookup(tree, key)?;
    let first = match v {
        toml::Value::Array(a) => a.first().ok_or("an empty list")?,
        x => x,
    };
    first
        .as_float()
        .or(first.as_integer().map(|i| i as f64))
        .ok_or_else(|| "is not a number".into())
}

impl Tuning {
    /// Reads and checks a tuning file and its scenarios (relative to it).
    pub fn from_path(path: &Path) -> Result<Self> {
        let label = path.display().to_string();
        let bytes = super::read_file(path)?;
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Self::from_bytes(&bytes, &label, &|rel: &str| {
            Scenario::from_path(&dir.join(rel))
        })
    }

    /// [`Self::from_path`] of a file read and parsed already (`armctl
    /// check`, which parsed it to tell its kind).
    pub fn from_doc_at(doc: TomlDoc<'_>, path: &Path) -> Result<Self> {
        let label = path.display().to_string();
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Self::from_doc(doc, &label, &|rel: &str| {
            Scenario::from_path(&dir.join(rel))
        })
    }

    /// Checks a tuning file's content (labelled `label` in messages);
    /// `load` reads a case's scenario from its path as written.
    pub fn from_bytes(
        bytes: &[u8],
        label: &str,
        load: &dyn Fn(&str) -> Result<Scenario>,
    ) -> Result<Self> {
        let err = |message: String| Error::Scenario {
            file: label.to_string(),
            message,
        };
        let text = crate::input::utf8_text(bytes).map_err(err)?;
        Self::from_doc(TomlDoc::parse(text), label, load)
    }

    /// [`Self::from_bytes`] of text already parsed.
    pub fn from_doc(
        doc: TomlDoc<'_>,
        label: &str,
        load: &dyn Fn(&str) -> Result<Scenario>,
    ) -> Result<Self> {
        let err = |message: String| Error::Scenario {
            file: label.to_string(),
            message,
        };
        // The field (it may hold a key as written) and the value echoed
        // shortened, as everywhere.
        let invalid = |field: &str, value: &dyn std::fmt::Display, allowed: &str| {
            err(format!(
                "invalid value for `{}`: {} ({allowed})",
                crate::input::echo(field),
                crate::input::echo(&value.to_string())
            ))
        };
        let spec: TuningFile = doc.read().map_err(err)?;
        if spec.train.is_empty() {
            return Err(invalid("train", &"none", "at least one [[train]] case"));
        }
        if !(spec.sigma0 > 0.0 && spec.sigma0 <= 1.0) {
            return Err(invalid("sigma0", &spec.sigma0, "0 < sigma0 <= 1"));
        }
        if let Some(p) = spec.population {
            if !(2..=MAX_POPULATION).contains(&p) {
                return Err(invalid(
                    "population",
                    &p,
                    &format!("2 to {MAX_POPULATION} points per generation"),
                ));
            }
        }
        // Every evaluation is kept and written: the budget sizes memory and
        // output (crate::optimize::MAX_BUDGET says why this cap).
        if let Some(b) = spec.budget {
            if !(1..=MAX_BUDGET).contains(&b) {
                return Err(invalid(
                    "budget",
                    &b,
                    &format!(
                        "1 to {MAX_BUDGET} evaluations per controller (docs/TUNING.md; --budget has the same range)"
                    ),
                ));
            }
        }
        let o = &spec.objective;
        if o.terms.is_empty() {
            return Err(invalid(
                "objective.terms",
                &"[]",
                "at least one { metric, weight }",
            ));
        }
        for (k, t) in o.terms.iter().enumerate() {
            if !OBJECTIVE_METRICS.contains(&t.metric.as_str()) {
                return Err(invalid(
                    &format!("objective.terms[{k}].metric"),
                    &format!("{:?}", t.metric),
                    &format!("one of {}", OBJECTIVE_METRICS.join(", ")),
                ));
            }
            if !(t.weight.is_finite() && t.weight >= 0.0) {
                return Err(invalid(
                    &format!("objective.terms[{k}].weight"),
                    &t.weight,
                    "a finite number >= 0",
                ));
            }
        }
        let c = &o.constraints;
        for (name, v) in [
            ("diverged", c.diverged),
            ("funnel", c.funnel),
            ("torque", c.torque),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(
                    &format!("objective.constraints.{name}"),
                    &v,
                    "a finite number >= 0",
                ));
            }
        }
        if let Some(l) = &c.torque_limit {
            if l.is_empty() || l.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
                return Err(invalid(
                    "objective.constraints.torque_limit",
                    &format!("{l:?}"),
                    "positive finite numbers: one (every joint's limit), or one per joint",
                ));
            }
        }
        for (name, params) in &spec.parameters {
            if params.is_empty() {
                return Err(invalid(
                    &format!("parameters.{name}"),
                    &"[]",
                    "at least one parameter, or leave the controller out for its defaults",
                ));
            }
            if params.len() > MAX_DIMENSION {
                return Err(invalid(
                    &format!("parameters.{name}"),
                    &format!("{} parameters", params.len()),
                    &format!("at most {MAX_DIMENSION} parameters per controller"),
                ));
            }
            for (k, p) in params.iter().enumerate() {
                let field = format!("parameters.{name}[{k}]");
                // Only the controller's own values: a tuned plant, sensor
                // or seed would run each controller on another case, and
                // `armctl compare --tuned` would compare them on different
                // scenarios.
                if !is_controller_key(&p.key) {
                    return Err(invalid(
                        &format!("{field}.key"),
                        &format!("{:?}", crate::input::echo(&p.key)),
                        &format!(
                            "a key of {}'s [controller] section, `controller.<name>` (e.g. `controller.kp[0]`, `controller.eso.bandwidth`): tuning changes only the controller, so that every controller runs the same cases; change a case's plant, sensor or seed with `set` or `scale` in its [[train]] or [[test]] (docs/TUNING.md)",
                            crate::input::echo(name)
                        ),
                    ));
                }
                p.bound(&field).map_err(|e| e.in_file(label))?;
                if let Some(q) = params[..k].iter().find(|q| keys_overlap(&q.key, &p.key)) {
                    return Err(invalid(
                        &format!("{field}.key"),
                        &format!("{:?}", crate::input::echo(&p.key)),
                        &format!(
                            "each value once: an earlier parameter sets {:?} (the same value, or one holding or inside it)",
                            crate::input::echo(&q.key)
                        ),
                    ));
                }
            }
        }
        let load_cases = |section: &str, cases: &[CaseSpec]| -> Result<Vec<Case>> {
            let mut out: Vec<Case> = Vec::new();
            for (k, cs) in cases.iter().enumerate() {
                let field = |n: &str| format!("{section}[{k}].{n}");
                if cs.name.trim().is_empty() || out.iter().any(|c| c.name == cs.name) {
                    return Err(invalid(
                        &field("name"),
                        &format!("{:?}", cs.name),
                        &format!("a non-empty name, unique within [[{section}]]"),
                    ));
                }
                // The case's name and path echoed shortened, as everywhere:
                // no message grows with the input.
                let name = crate::input::echo(&cs.name);
                let base = load(&cs.scenario).map_err(|e| {
                    err(format!(
                        "`{}` = {:?}: {e}",
                        field("scenario"),
                        crate::input::echo(&cs.scenario)
                    ))
                })?;
                let mut tree = toml::Value::try_from(&base.spec)
                    .map_err(|e| err(format!("{}: {e}", field("scenario"))))?;
                // Two keys on one value (`plant.q0` and `plant.q0[0]`)
                // would have the later silently win.
                let set_keys: Vec<(&String, String)> =
                    cs.set.iter().map(|(k, v)| (k, v.to_string())).collect();
                let scale_keys: Vec<(&String, String)> =
                    cs.scale.iter().map(|(k, f)| (k, f.to_string())).collect();
                for (table, keys) in [("set", set_keys), ("scale", scale_keys)] {
                    for (j, (b, value)) in keys.iter().enumerate() {
                        if let Some((a, _)) = keys[..j].iter().find(|(a, _)| keys_overlap(a, b)) {
                            return Err(invalid(
                                &format!("{}.\"{}\"", field(table), crate::input::echo(b)),
                                &crate::input::echo(value),
                                &format!(
                                    "`{table}` also names \"{}\", the same value or one holding or inside it; give each value one key",
                                    crate::input::echo(a)
                                ),
                            ));
                        }
                    }
                }
                // Each controller's scenario on the case replaces its
                // [controller] (docs/TUNING.md): a change there would be
                // checked, then discarded.
                for key in cs.set.keys().chain(cs.scale.keys()) {
                    if key.split(['.', '[']).next() == Some("controller") {
                        let kind = if cs.set.contains_key(key) {
                            "set"
                        } else {
                            "scale"
                        };
                        return Err(invalid(
                            &format!("{}.\"{}\"", field(kind), crate::input::echo(key)),
                            &format!("{:?}", crate::input::echo(key)),
                            "not a key under `controller`: each tuned controller's scenario on the case replaces the case's [controller] with its own, so the change would have no effect; tune a controller's values with [[parameters.<controller>]] (docs/TUNING.md)",
                        ));
                    }
                }
                for (key, v) in &cs.set {
                    // A number echoed as messages write numbers (1e16, not
                    // 10000000000000000.0).
                    let shown = match v {
                        toml::Value::Float(x) => crate::input::number(*x),
                        other => other.to_string(),
                    };
                    set_value(&mut tree, key, v)
                        .map_err(|m| invalid(&format!("{}.\"{key}\"", field("set")), &shown, &m))?;
                }
                for (key, f) in &cs.scale {
                    let r = if f.is_finite() {
                        lookup(&tree, key)
                            .map(|_| ())
                            .and_then(|_| set(&mut tree, key, *f, true))
                    } else {
                        Err("a finite factor".into())
                    };
                    r.map_err(|m| {
                        invalid(
                            &format!("{}.\"{key}\"", field("scale")),
                            &crate::input::number(*f),
                            &m,
                        )
                    })?;
                }
                let text = toml::to_string(&tree).map_err(|e| err(e.to_string()))?;
                // Its errors name the file and the case once: `t.toml [test b]: ...`.
                let scenario =
                    Scenario::from_toml_str(&text, &format!("{label} [{section} {name}]"))?;
                out.push(Case {
                    name: cs.name.clone(),
                    file: cs.scenario.clone(),
                    scenario,
                });
            }
            Ok(out)
        };
        let train = load_cases("train", &spec.train)?;
        let test = load_cases("test", &spec.test)?;
        let joints = train[0].scenario.joints();
        if let Some(l) = &c.torque_limit {
            if l.len() != 1 && l.len() != joints {
                return Err(invalid(
                    "objective.constraints.torque_limit",
                    &format!("{l:?}"),
                    &format!("one number, or one per joint ({joints})"),
                ));
            }
        }
        if let Some(c) = train
            .iter()
            .chain(&test)
            .find(|c| c.scenario.joints() != joints)
        {
            return Err(err(format!(
                "case {:?} has {} joints, the first training case {joints}: every case needs the same arm's joint count",
                crate::input::echo(&c.name),
                c.scenario.joints()
            )));
        }
        Ok(Tuning {
            spec,
            source: label.to_string(),
            train,
            test,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(_: &str) -> Result<Scenario> {
        Scenario::from_toml_str("duration = 1.0\n[plant]\nq0 = [0.1, 0.2]\n", "base")
    }

    const GOOD: &str = r#"
seed = 3
[[train]]
name = "a"
scenario = "base.toml"
set = { "plant.q0" = [0.3, 0.4], "friction.fs" = 2.0 }
scale = { "friction.mu2" = 2.0 }
[objective]
terms = [{ metric = "rms", weight = 1.0 }]
constraints = { torque_limit = [150.0, 75.0] }
[[parameters.pd]]
key = "controller.kp[0]"
low = 1.0
high = 10.0
"#;

    #[test]
    fn a_good_file_loads_with_its_changes() {
        let t = Tuning::from_bytes(GOOD.as_bytes(), "t.toml", &load).unwrap();
        let s = &t.train[0].scenario.spec;
        let tree = toml::Value::try_from(s).unwrap();
        assert_eq!(get_value(&tree, "plant.q0[1]").unwrap(), 0.4);
        assert_eq!(get_value(&tree, "friction.fs").unwrap(), 2.0);
        assert_eq!(t.spec.parameters["pd"][0].scale, ScaleName::Log);
        assert_eq!(t.spec.sigma0, 0.3);
    }

    #[test]
    fn errors_name_the_file_the_key_and_the_value() {
        let cases = [
            (GOOD.replace("seed = 3", "seed = 3\nbudgett = 4"), "budgett"),
            (
                GOOD.replace("\"rms\"", "\"rmss\""),
                "objective.terms[0].metric",
            ),
            (
                GOOD.replace("high = 10.0", "high = 0.5"),
                "parameters.pd[0]",
            ),
            (GOOD.replace("low = 1.0", "low = -1.0"), "parameters.pd[0]"),
            (
                GOOD.replace("\"friction.fs\"", "\"friction.fss\""),
                "train[0].set.\"friction.fss\"",
            ),
            (
                GOOD.replace("weight = 1.0", "weight = -1.0"),
                "objective.terms[0].weight",
            ),
            (
                GOOD.replace(
                    "torque_limit = [150.0, 75.0]",
                    "torque_limit = [150.0, 75.0, 1.0]",
                ),
                "objective.constraints.torque_limit",
            ),
            (
                GOOD.replace("[0.3, 0.4]", "[0.3]"),
                "train[0].set.\"plant.q0\"",
            ),
            // The case's [controller] is replaced by each tuned one's.
            (
                GOOD.replace("\"friction.fs\" = 2.0", "\"controller.k1\" = 1e5"),
                "train[0].set.\"controller.k1\"",
            ),
            (
                GOOD.replace("\"friction.mu2\"", "\"controller.kp[0]\""),
                "train[0].scale.\"controller.kp[0]\"",
            ),
        ];
        for (text, key) in cases {
            let e = Tuning::from_bytes(text.as_bytes(), "t.toml", &load)
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("t.toml"), "{e}");
            assert!(e.contains(key), "{key}: {e}");
            assert!(Error::Scenario {
                file: String::new(),
                message: String::new()
            }
            .is_bad_input());
        }
    }

    #[test]
    fn a_parameter_outside_the_controllers_section_is_refused() {
        // Was tuned: `plant.q0[0]` moved the start of pd's runs only.
        for key in [
            "plant.q0[0]",
            "seed",
            "controller",
            "controllerx.kp",
            "sensor.delay_samples",
        ] {
            let text = GOOD.replace("\"controller.kp[0]\"", &format!("{key:?}"));
            let e = Tuning::from_bytes(text.as_bytes(), "t.toml", &load)
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("t.toml: invalid value for `parameters.pd[0].key`")
                    && e.contains(key)
                    && e.contains("[controller] section, `controller.<name>`"),
                "{key}: {e}"
            );
        }
        assert!(is_controller_key("controller.eso.bandwidth"));
        assert!(!is_controller_key("controller."));
    }

    #[test]
    fn a_torque_limit_is_one_number_or_one_per_joint() {
        for (written, read) in [
            ("100.0", vec![100.0]),
            ("100", vec![100.0]),
            ("[100.0, 50]", vec![100.0, 50.0]),
        ] {
            let text = GOOD.replace("[150.0, 75.0]", written);
            let t = Tuning::from_bytes(text.as_bytes(), "t.toml", &load).unwrap();
            assert_eq!(t.spec.objective.constraints.torque_limit, Some(read));
        }
        for (written, says) in [
            (
                "\"x\"",
                "one number (every joint's limit) or a list of numbers",
            ),
            ("[1.0, 2.0, 3.0]", "one number, or one per joint (2)"),
            ("0.0", "positive finite numbers: one"),
        ] {
            let text = GOOD.replace("[150.0, 75.0]", written);
            let e = Tuning::from_bytes(text.as_bytes(), "t.toml", &load)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("objective.constraints.torque_limit") && e.contains(says),
                "{written}: {e}"
            );
        }
    }

    #[test]
    fn set_values_are_echoed_as_numbers_and_big_seeds_name_sets_range() {
        let text = GOOD.replace("\"friction.fs\" = 2.0", "\"seed\" = 1e16");
        let e = Tuning::from_bytes(text.as_bytes(), "t.toml", &load)
            .unwrap_err()
            .to_string();
        // Was "10000000000000000.0".
        assert!(e.contains("`train[0].set.\"seed\"`: 1e16 ("), "{e}");
        let text = GOOD.replace("\"friction.fs\" = 2.0", "\"seed\" = 18446744073709551615");
        let e = Tuning::from_bytes(text.as_bytes(), "t.toml", &load)
            .unwrap_err()
            .to_string();
        // Was "taken only by a whole-number key that allows it (`seed`, up
        // to 2^64 - 1)", though the key was seed.
        assert!(
            e.contains("train[0].set.seed")
                && e.contains("-9007199254740991 to 9007199254740991 (2^53 - 1)")
                && !e.contains("taken only by"),
            "{e}"
        );
    }

    #[test]
    fn a_case_refused_by_the_scenario_is_named_once() {
        let text = GOOD.replace("\"friction.fs\" = 2.0", "\"duration\" = -1.0");
        let e = Tuning::from_bytes(text.as_bytes(), "t.toml", &load)
            .unwrap_err()
            .to_string();
        // Was `t.toml: train case "a": t.toml [train a]: ...`.
        assert!(e.starts_with("t.toml [train a]: "), "{e}");
        assert_eq!(e.matches("t.toml").count(), 1, "{e}");
        assert!(e.contains("`duration`: -1"), "{e}");
    }

    #[test]
    fn a_set_seed_is_exact_up_to_2_pow_53_minus_1() {
        let with = |seed: &str| {
            let text = GOOD.replace("\"friction.fs\" = 2.0", &format!("\"seed\" = {seed}"));
            Tuning::from_bytes(text.as_bytes(), "t.toml", &load).map_err(|e| e.to_string())
        };
        let t = with("9007199254740991").unwrap();
        assert_eq!(t.train[0].scenario.spec.seed, 9_007_199_254_740_991);
        // 2^53 + 1 reads as the f64 2^53: refused, not run as 2^53.
        for seed in ["9007199254740993", "9007199254740992"] {
            let e = with(seed).unwrap_err();
            assert!(
                e.contains("train[0].set.\"seed\"") && e.contains("9007199254740991 (2^53 - 1)"),
                "{seed}: {e}"
            );
        }
    }

    #[test]
    fn one_value_named_twice_is_refused_in_parameters_and_set() {
        let twice_param = GOOD.replace(
            "high = 10.0\n",
            "high = 10.0\n[[parameters.pd]]\nkey = \"controller.kp\"\nlow = 1.0\nhigh = 10.0\n",
        );
        let twice_set = GOOD.replace(
            "\"friction.fs\" = 2.0",
            "\"plant.q0[0]\" = 0.2, \"friction.fs\" = 2.0",
        );
        for (text, says) in [
            (twice_param, "parameters.pd[1].key"),
            (twice_set, "train[0].set.\"plant.q0[0]\""),
        ] {
            let e = Tuning::from_bytes(text.as_bytes(), "t.toml", &load)
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("t.toml") && e.contains(says), "{says}: {e}");
        }
        // An index has one spelling.
        let e = Tuning::from_bytes(
            GOOD.replace("\"friction.fs\"", "\"plant.q0[+1]\"")
                .as_bytes(),
            "t.toml",
            &load,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("plain decimal"), "{e}");
    }

    #[test]
    fn huge_keys_and_metrics_are_echoed_shortened() {
        let huge = "z".repeat(100_000);
        for text in [
            GOOD.replace("\"friction.fs\"", &format!("\"{huge}\"")),
            GOOD.replace("\"rms\"", &format!("\"{huge}\"")),
        ] {
            let e = Tuning::from_bytes(text.as_bytes(), "t.toml", &load)
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("t.toml") && e.contains("zzz"),
                "{}",
                &e[..200]
            );
            assert!(e.len() < 600, "{} bytes: {}", e.len(), &e[..300]);
        }
    }

    #[test]
    fn a_huge_case_name_or_scenario_path_is_echoed_shortened() {
        let huge = "z".repeat(100_000);
        // A case whose changed scenario is refused names the case (twice:
        // the case and the scenario's label).
        let bad_case = GOOD
            .replace("name = \"a\"", &format!("name = \"{huge}\""))
            .replace("\"friction.fs\" = 2.0", "duration = -1.0");
        // A scenario that cannot be read is named as written.
        let unreadable = |rel: &str| -> Result<Scenario> {
            Err(Error::Scenario {
                file: crate::input::echo(rel),
                message: "cannot read the file".into(),
            })
        };
        let path = GOOD.replace("\"base.toml\"", &format!("\"{huge}\""));
        for (text, load) in [
            (bad_case, &load as &dyn Fn(&str) -> Result<Scenario>),
            (path, &unreadable),
        ] {
            let e = Tuning::from_bytes(text.as_bytes(), "t.toml", load)
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("t.toml") && e.contains("zzz"),
                "{}",
                &e[..200]
            );
            assert!(e.len() < 1000, "{} bytes: {}", e.len(), &e[..300]);
        }
    }

    #[test]
    fn costs_add_terms_and_penalties() {
        let t = Tuning::from_bytes(GOOD.as_bytes(), "t.toml", &load).unwrap();
        let o = &t.spec.objective;
        let mut m = Metrics {
            completed: true,
            t_end: 1.0,
            rms: vec![0.1, 0.3],
            peak_torque: vec![300.0, 10.0],
            time_outside_bound: 0.5,
            ..metrics_template()
        };
        let c = o.cost(&m, 1.0, true);
        assert!((c.terms[0] - 0.2).abs() < 1e-12);
        assert!((c.funnel - 5.0).abs() < 1e-12);
        assert!((c.torque - 10.0).abs() < 1e-12);
        assert!((c.total - 15.2).abs() < 1e-12);
        assert_eq!(o.cost(&m, 1.0, false).funnel, 0.0);
        m.completed = false;
        m.t_end = 0.25;
        assert_eq!(o.cost(&m, 1.0, true).total, 1750.0);
        assert_eq!(o.rejected().total, 2000.0);
    }

    fn metrics_template() -> Metrics {
        let s = load("").unwrap().simulate().unwrap();
        Metrics::of(&s.trace, true, &Default::default())
    }
}
