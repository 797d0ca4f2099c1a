//! Sweep files: a base scenario, axes over any scenario value, a grid or
//! random samples, a seed. `docs/SWEEPS.md` documents the format.

use super::{read_file, ChainCache, Scenario, TomlDoc};
use crate::error::{Error, Result};
use crate::input::number;
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Most runs one sweep may have.
pub const MAX_RUNS: usize = 1_000_000;

/// Grid (every combination) or random samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SweepMode {
    /// The Cartesian product of the axes (the last axis fastest).
    #[default]
    Grid,
    /// `samples` independent draws of every axis.
    Random,
}

/// `range = { start, stop, steps }`: `steps` equally spaced values, both ends included.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeSpec {
    /// First value.
    pub start: f64,
    /// Last value.
    pub stop: f64,
    /// Number of values (>= 1; 1 only with `stop` equal to `start` in a
    /// grid, where both ends are values).
    pub steps: usize,
}

/// A distribution to draw from (random mode).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Distribution {
    /// Uniform on [low, high].
    Uniform {
        /// Lower end.
        low: f64,
        /// Upper end.
        high: f64,
    },
    /// Normal (Gaussian).
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (>= 0).
        std: f64,
    },
    /// exp(uniform on [ln low, ln high]), low > 0.
    LogUniform {
        /// Lower end (> 0).
        low: f64,
        /// Upper end.
        high: f64,
    },
}

/// One `[[axis]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    /// Dotted key of the scenario value, e.g. `friction.fs`, `plant.q0[1]`,
    /// `controller.observer.gain_small`. A scalar on an array key sets every element.
    pub key: String,
    /// A list of values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<f64>>,
    /// Equally spaced values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<RangeSpec>,
    /// A distribution (random mode only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distribution: Option<Distribution>,
    /// If true, each value multiplies the base scenario's value.
    #[serde(default)]
    pub relative: bool,
}

/// The sweep file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// Free text for the report.
    #[serde(default)]
    pub description: String,
    /// The base scenario's path, relative to the sweep file.
    pub base: String,
    /// Seeds the sampling and every run's own seed.
    #[serde(default)]
    pub seed: u64,
    /// "grid" or "random".
    #[serde(default)]
    pub mode: SweepMode,
    /// Number of runs in random mode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<usize>,
    /// The axes.
    #[serde(rename = "axis", default)]
    pub axes: Vec<AxisSpec>,
}

/// A loaded, validated sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The file's content.
    pub spec: SweepFile,
    /// The sweep file's path (for messages).
    pub source: String,
    /// The base scenario.
    pub base: Scenario,
    /// The base scenario's path.
    pub base_path: PathBuf,
    /// An identifier of the sweep's content (the bytes of the sweep file, its
    /// base scenario and the base's URDF), so that merged shards and resumed
    /// sweeps are known to be of the same content.
    pub fingerprint: u64,
    /// The base's URDF chain, read once for every run.
    chains: ChainCache,
    /// Per axis: whether it sets an integer key (`seed`,
    /// `sensor.counts_per_rev`, `sensor.delay_samples`, `sim.log_every`) to
    /// its value, which the run takes rounded to the nearest whole number
    /// ([`Sweep::run_values`]).
    integer_axes: Vec<bool>,
}

fn fnv1a(bytes: &[u8], mut h: u64) -> u64 {
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

/// SplitMix64: each run's own scenario seed from the sweep seed and the index.
pub fn run_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed.wrapping_add(0x9E3779B97F4A7C15u64.wrapping_mul(index as u64 + 1));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
    z ^ (z >> 31)
}

impl Sweep {
    /// Reads and validates a sweep file and its base scenario.
    pub fn from_path(path: &Path) -> Result<Self> {
        Self::from_bytes(&read_file(path)?, path)
    }

    /// Validates the content of a sweep file (which may be anything) as if
    /// read from `path`: its `base` is relative to `path`'s directory.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self> {
        let label = path.display().to_string();
        let err = |message: String| Error::Scenario {
            file: label.clone(),
            message,
        };
        let text = crate::input::utf8_text(bytes).map_err(err)?;
        Self::from_doc(TomlDoc::parse(text), path)
    }

    /// [`Self::from_bytes`] of text already parsed (`armctl check`, which
    /// parsed it to tell its kind).
    pub fn from_doc(doc: TomlDoc<'_>, path: &Path) -> Result<Self> {
        let label = path.display().to_string();
        let err = |message: String| Error::Scenario {
            file: label.clone(),
            message,
        };
        let bytes = doc.text().as_bytes();
        if doc.parses() {
            let scenario_keys = [
                "duration",
                "plant",
                "friction",
                "controller",
                "sim",
                "sensor",
                "actuator",
                "reference",
            ];
            let is_sweep = doc.keys().sweep.is_some();
            if let Some(key) = scenario_keys.iter().find(|k| doc.has(k)) {
                if !is_sweep {
                    return Err(err(format!(
                        "this is a scenario file (it has `{key}`), not a sweep: run it with `armctl run {label}`, or sweep it from a sweep file whose `base` names it (docs/SWEEPS.md)"
                    )));
                }
            }
        }
        let spec: SweepFile = doc.read().map_err(err)?;
        let base_path = path.parent().unwrap_or(Path::new(".")).join(&spec.base);
        // Read once: the scenario loaded is the one fingerprinted.
        let in_base = |e: Error| err(format!("base = {:?}: {e}", spec.base));
        let base_bytes = read_file(&base_path).map_err(in_base)?;
        let base =
            Scenario::from_bytes(&base_bytes, &base_path.display().to_string()).map_err(in_base)?;
        // Every file the runs depend on: the sweep file, the base scenario
        // and the URDF it names (the only other file a scenario reads; its
        // canonical path once loaded). A sweep without a URDF keeps the
        // fingerprint it had before the URDF was covered.
        let mut fingerprint = fnv1a(&base_bytes, fnv1a(bytes, 0xcbf29ce484222325));
        if let Some(urdf) = &base.spec.plant.urdf {
            let urdf = read_file(Path::new(urdf))?;
            fingerprint = fnv1a(
                &urdf,
                fnv1a(&(urdf.len() as u64).to_le_bytes(), fingerprint),
            );
        }
        let integer_axes = match toml::Value::try_from(&base.spec) {
            Ok(table) => spec
                .axes
                .iter()
                .map(|a| !a.relative && is_integer_at(&table, &a.key))
                .collect(),
            Err(_) => vec![false; spec.axes.len()],
        };
        let sweep = Sweep {
            spec,
            source: label.clone(),
            chains: base.chain_cache(),
            base,
            base_path,
            fingerprint,
            integer_axes,
        };
        sweep.validate().map_err(|e| e.in_file(&label))?;
        Ok(sweep)
    }

    fn validate(&self) -> Result<()> {
        let s = &self.spec;
        if s.axes.is_empty() {
            return Err(Error::invalid(
                "axis",
                "none",
                "a sweep needs at least one [[axis]]",
            ));
        }
        for (k, a) in s.axes.iter().enumerate() {
            let f = |n: &str| format!("axis[{k}].{n}");
            let given =
                a.values.is_some() as u8 + a.range.is_some() as u8 + a.distribution.is_some() as u8;
            if given != 1 {
                return Err(Error::invalid(
                    f("key"),
                    &a.key,
                    "each axis needs exactly one of `values`, `range`, `distribution`",
                ));
            }
            if let Some(v) = &a.values {
                if v.is_empty() || v.iter().any(|x| !x.is_finite()) {
                    return Err(Error::invalid(
                        f("values"),
                        format!("{v:?}"),
                        "a non-empty list of finite numbers",
                    ));
                }
            }
            if let Some(r) = &a.range {
                let shown = format!(
                    "{{ start = {}, stop = {}, steps = {} }}",
                    number(r.start),
                    number(r.stop),
                    r.steps
                );
                if !(r.start.is_finite() && r.stop.is_finite()) || r.steps == 0 {
                    return Err(Error::invalid(
                        f("range"),
                        shown,
                        "finite start and stop, steps >= 1",
                    ));
                }
                // A grid's range has both ends among its values: one step
                // holds both only if they are one.
                if s.mode == SweepMode::Grid && r.steps == 1 && r.start != r.stop {
                    return Err(Error::invalid(
                        f("range"),
                        shown,
                        format!(
                            "a range's values include both start and stop, so one step cannot hold two different ends: give `values = [{}]` for one value, or steps >= 2",
                            number(r.start)
                        ),
                    ));
                }
            }
            if a.relative && is_seed(&a.key) {
                return Err(Error::invalid(
                    f("relative"),
                    "true",
                    "a sweep sets each run's seed from its own `seed` (SplitMix64 of it and the run's index), so a factor would multiply that per-run seed, not the base scenario's: give the seeds themselves (`values = [1, 2, 3]` without `relative`), or change the sweep's `seed`",
                ));
            }
            match a.distribution {
                Some(_) if s.mode == SweepMode::Grid => {
                    return Err(Error::invalid(
                        f("distribution"),
                        &a.key,
                        "distributions need mode = \"random\" (a grid needs values or a range)",
                    ));
                }
                Some(Distribution::Uniform { low, high })
                    if !(low.is_finite() && high.is_finite() && low <= high) =>
                {
                    return Err(Error::invalid(
                        f("distribution"),
                        format!("uniform {}..{}", number(low), number(high)),
                        "finite low <= high",
                    ));
                }
                Some(Distribution::Normal { mean, std })
                    if !(mean.is_finite()
                        && std.is_finite()
                        && std >= 0.0
                        && (mean.abs() + NORMAL_MAX_Z * std).is_finite()) =>
                {
                    return Err(Error::invalid(
                        f("distribution"),
                        format!("normal {}, {}", number(mean), number(std)),
                        format!("finite mean, std >= 0, and |mean| + {NORMAL_MAX_Z} std finite (below 1.8e308: a draw is at most {NORMAL_MAX_Z} std from the mean)"),
                    ));
                }
                Some(Distribution::LogUniform { low, high })
                    if !(low > 0.0 && high.is_finite() && low <= high) =>
                {
                    return Err(Error::invalid(
                        f("distribution"),
                        format!("log-uniform {}..{}", number(low), number(high)),
                        "0 < low <= high",
                    ));
                }
                _ => {}
            }
            // The key must name a value of the scenario.
            let table = toml::Value::try_from(&self.base.spec)
                .map_err(|e| Error::invalid(f("key"), &a.key, e.to_string()))?;
            lookup(&table, &a.key).map_err(|m| Error::invalid(f("key"), &a.key, m))?;
        }
        // Two axes on one value (the same key, or an array and one of its
        // elements) would have the second silently win.
        for (j, b) in s.axes.iter().enumerate() {
            for (i, a) in s.axes[..j].iter().enumerate() {
                if keys_overlap(&a.key, &b.key) {
                    return Err(Error::invalid(
                        format!("axis[{j}].key"),
                        &b.key,
                        format!(
                            "axis[{i}] already sets `{}`; give each value one axis",
                            crate::input::echo(&a.key)
                        ),
                    ));
                }
            }
        }
        let total = self.total_runs_checked()?;
        if total == 0 || total > MAX_RUNS {
            return Err(Error::invalid(
                "samples",
                total,
                format!("a sweep has 1 to {MAX_RUNS} runs"),
            ));
        }
        Ok(())
    }

    fn axis_len(a: &AxisSpec) -> usize {
        a.values
            .as_ref()
            .map(|v| v.len())
            .or(a.range.map(|r| r.steps))
            .unwrap_or(1)
    }

    fn total_runs_checked(&self) -> Result<usize> {
        match self.spec.mode {
            SweepMode::Random => self.spec.samples.ok_or_else(|| {
                Error::invalid("samples", "missing", "mode = \"random\" needs samples")
            }),
            SweepMode::Grid => {
                if self.spec.samples.is_some() {
                    return Err(Error::invalid(
                        "samples",
                        self.spec.samples.unwrap_or(0),
                        "only with mode = \"random\"",
                    ));
                }
                let lengths: Vec<usize> = self.spec.axes.iter().map(Self::axis_len).collect();
                lengths
                    .iter()
                    .try_fold(1usize, |acc, n| acc.checked_mul(*n))
                    .filter(|&n| n <= MAX_RUNS)
                    .ok_or_else(|| {
                        let product: f64 = lengths.iter().map(|&n| n as f64).product();
                        Error::invalid(
                            "axis",
                            format!(
                                "{} values ({product:.3e} runs)",
                                lengths
                                    .iter()
                                    .map(|n| n.to_string())
                                    .collect::<Vec<_>>()
                                    .join(" x ")
                            ),
                            format!("a grid has the product of its axes' lengths as runs, at most {MAX_RUNS}"),
                        )
                    })
            }
        }
    }

    /// Number of runs.
    pub fn total_runs(&self) -> usize {
        self.total_runs_checked().unwrap_or(0)
    }

    /// The axes' keys (the runs.csv columns after `index`).
    pub fn keys(&self) -> Vec<String> {
        self.spec.axes.iter().map(|a| a.key.clone()).collect()
    }

    /// The axis values of run `index` (before `relative` scaling).
    pub fn values(&self, index: usize) -> Vec<f64> {
        match self.spec.mode {
            SweepMode::Grid => {
                let mut rest = index;
                let mut out = vec![0.0; self.spec.axes.len()];
                for (k, a) in self.spec.axes.iter().enumerate().rev() {
                    let n = Self::axis_len(a);
                    out[k] = grid_value(a, rest % n);
                    rest /= n;
                }
                out
            }
            SweepMode::Random => {
                // One stream per run: independent of threads and shards.
                let mut rng = ChaCha8Rng::seed_from_u64(self.spec.seed);
                rng.set_stream(index as u64);
                self.spec.axes.iter().map(|a| draw(a, &mut rng)).collect()
            }
        }
    }

    /// Per axis: whether it sets an integer key to its value (not as a
    /// factor); its runs take the value rounded ([`Self::run_values`]).
    pub fn integer_axes(&self) -> &[bool] {
        &self.integer_axes
    }

    /// The axis values of run `index` as the run takes them: those of
    /// [`Self::values`], where an axis sets an integer key (not as a
    /// factor) rounded to the nearest whole number, as [`set`] rounds it,
    /// if it is within +-[`MAX_EXACT_INTEGER`] (else as drawn: [`set`]
    /// refuses it and the run is invalid).
    pub fn run_values(&self, index: usize) -> Vec<f64> {
        let mut values = self.values(index);
        for (v, &integer) in values.iter_mut().zip(&self.integer_axes) {
            if integer && v.is_finite() && v.abs() <= MAX_EXACT_INTEGER {
                *v = v.round();
            }
        }
        values
    }

    /// The scenario of run `index`, or why it is invalid.
    pub fn scenario(&self, index: usize) -> Result<Scenario> {
        let mut table = toml::Value::try_from(&self.base.spec).map_err(|e| Error::Scenario {
            file: self.source.clone(),
            message: e.to_string(),
        })?;
        if let Some(t) = table.as_table_mut() {
            t.insert(
                "seed".into(),
                toml::Value::Integer((run_seed(self.spec.seed, index) >> 1) as i64),
            );
        }
        // The run is named by its index and axis values in every reason.
        let values = self.run_values(index);
        let run = || {
            let axes: Vec<String> = self
                .spec
                .axes
                .iter()
                .zip(&values)
                .map(|(a, v)| format!("{} = {}", crate::input::echo(&a.key), number(*v)))
                .collect();
            format!("{} [run {index}: {}]", self.source, axes.join(", "))
        };
        for (a, v) in self.spec.axes.iter().zip(&values) {
            set(&mut table, &a.key, *v, a.relative).map_err(|m| Error::Scenario {
                file: run(),
                message: Error::invalid(&a.key, v, m).scenario_message(),
            })?;
        }
        let text = toml::to_string(&table).map_err(|e| Error::Scenario {
            file: self.source.clone(),
            message: e.to_string(),
        })?;
        let label = format!("{} [run {index}]", self.source);
        Scenario::from_toml_str_cached(&text, &label, &self.chains).map_err(|e| {
            // The text is generated: its line numbers point into no file
            // the user has.
            match e {
                Error::Scenario { message, .. } => Error::Scenario {
                    file: run(),
                    message: without_line_numbers(&message),
                },
                Error::ScenarioValidation { message, cause, .. } => Error::ScenarioValidation {
                    file: run(),
                    message: without_line_numbers(&message),
                    cause,
                },
                other => other,
            }
        })
    }
}

/// `message` without the ` (line N)` a located error adds.
fn without_line_numbers(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(at) = rest.find(" (line ") {
        let after = &rest[at + " (line ".len()..];
        let digits = after.bytes().take_while(u8::is_ascii_digit).count();
        out.push_str(&rest[..at]);
        if digits > 0 && after[digits..].starts_with(')') {
            rest = &after[digits + 1..];
        } else {
            out.push_str(" (line ");
            rest = after;
        }
    }
    out.push_str(rest);
    out
}

/// `base` with values set by dotted keys, as a sweep's axes set them
/// (`controller.k1`, `friction.fs`, `plant.q0[1]`; a key naming a list of
/// numbers sets every element), then validated as a file is
/// ([`Scenario::from_toml_str`], labelled with `base`'s source). A key that
/// names no number of the resolved scenario is an error naming the key,
/// with the message a sweep axis gets.
pub fn with_overrides(base: &Scenario, overrides: &[(String, f64)]) -> Result<Scenario> {
    let mut table = toml::Value::try_from(&base.spec).map_err(|e| Error::Scenario {
        file: base.source.clone(),
        message: e.to_string(),
    })?;
    for (key, value) in overrides {
        lookup(&table, key).map_err(|m| Error::invalid(key, value, m))?;
        set(&mut table, key, *value, false).map_err(|m| Error::invalid(key, value, m))?;
    }
    let text = toml::to_string(&table).map_err(|e| Error::Scenario {
        file: base.source.clone(),
        message: e.to_string(),
    })?;
    Scenario::from_toml_str(&text, &base.source)
}

fn grid_value(a: &AxisSpec, i: usize) -> f64 {
    if let Some(v) = &a.values {
        return v[i];
    }
    let r = a.range.expect("validated");
    if r.steps == 1 || i == 0 {
        return r.start;
    }
    if i == r.steps - 1 {
        return r.stop;
    }
    let (i, n) = (i as f64, (r.steps - 1) as f64);
    let step = (r.stop - r.start) * i;
    let x = if step.is_finite() {
        r.start + step / n
    } else {
        // The bounds' difference overflows (-1e308 to 1e308): a weighted
        // mean of the bounds, whose terms cannot.
        let t = i / n;
        r.start * (1.0 - t) + r.stop * t
    };
    x.clamp(r.start.min(r.stop), r.start.max(r.stop))
}

/// `low + (high - low) u` for u in [0, 1): finite for any finite bounds
/// (where `high - low` overflows, `low (1 - u) + high u`), in [low, high].
fn between(low: f64, high: f64, u: f64) -> f64 {
    let width = high - low;
    let x = if width.is_finite() {
        low + width * u
    } else {
        low * (1.0 - u) + high * u
    };
    x.clamp(low.min(high), low.max(high))
}

/// The largest |z| of a standard normal draw: u1 >= 2^-53 in Box-Muller,
/// sqrt(-2 ln 2^-53) = 8.57.
const NORMAL_MAX_Z: f64 = 8.6;

fn uniform01(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

fn draw(a: &AxisSpec, rng: &mut ChaCha8Rng) -> f64 {
    if let Some(v) = &a.values {
        return v[((uniform01(rng) * v.len() as f64) as usize).min(v.len() - 1)];
    }
    if let Some(r) = a.range {
        return between(r.start, r.stop, uniform01(rng));
    }
    match a.distribution.expect("validated") {
        Distribution::Uniform { low, high } => between(low, high, uniform01(rng)),
        Distribution::Normal { mean, std } => {
            let u1 = 1.0 - uniform01(rng);
            let u2 = uniform01(rng);
            mean + std * (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        }
        // exp(ln high) may round past high (to inf at f64::MAX).
        Distribution::LogUniform { low, high } => (low.ln()
            + (high.ln() - low.ln()) * uniform01(rng))
        .exp()
        .clamp(low, high),
    }
}

/// An index as written in a dotted key: a plain decimal (`0`, `1`, `12`),
/// without sign, spaces or leading zeros, so that one element has one
/// spelling and two keys on one value are seen to overlap.
fn parse_index(text: &str) -> Option<usize> {
    crate::input::is_plain_decimal(text)
        .then(|| text.parse().ok())
        .flatten()
}

/// Splits `a.b[1].c` into (name, optional index) parts.
fn parts(key: &str) -> std::result::Result<Vec<(String, Option<usize>)>, String> {
    key.split('.')
        .map(|p| match p.split_once('[') {
            Some((name, idx)) => {
                let i = idx.strip_suffix(']').and_then(parse_index).ok_or_else(|| {
                    format!(
                        "bad index in `{}`: an index is a plain decimal (0, 1, 2, ...) without sign or leading zeros, as in `plant.q0[1]`",
                        crate::input::echo(p)
                    )
                })?;
                Ok((name.to_string(), Some(i)))
            }
            None => Ok((p.to_string(), None)),
        })
        .collect()
}

/// Whether dotted keys `a` and `b` name one value or one inside the other
/// (`plant.q0` and `plant.q0[1]`, `controller` and `controller.kp`): setting
/// both would have the second silently win. Keys that do not parse
/// ([`lookup`] refuses them) compare as written.
pub fn keys_overlap(a: &str, b: &str) -> bool {
    let canonical = |k: &str| parts(k).map_err(|_| k.to_string());
    match (canonical(a), canonical(b)) {
        (Ok(x), Ok(y)) => {
            // Element by element: a name, then its index if it has one.
            let flat = |v: Vec<(String, Option<usize>)>| {
                v.into_iter()
                    .flat_map(|(n, i)| [Some(n), i.map(|i| format!("[{i}]"))])
                    .flatten()
                    .collect::<Vec<_>>()
            };
            let (x, y) = (flat(x), flat(y));
            x.starts_with(&y) || y.starts_with(&x)
        }
        (x, y) => x == y,
    }
}

/// The number (or list of numbers) at dotted `key` (`a.b[1].c`) of a
/// scenario as a TOML value, or why there is none.
pub fn lookup<'a>(v: &'a toml::Value, key: &str) -> std::result::Result<&'a toml::Value, String> {
    let mut cur = v;
    for (name, idx) in parts(key)? {
        let shown = crate::input::echo(&name);
        cur = cur.get(&name).ok_or_else(|| format!("the scenario has no key `{shown}` here (a typo, or a table that its preset does not have)"))?;
        if let Some(i) = idx {
            cur = cur
                .get(i)
                .ok_or_else(|| format!("`{shown}` has no element {i}"))?;
        }
    }
    match cur {
        toml::Value::Float(_) | toml::Value::Integer(_) => Ok(cur),
        toml::Value::Array(a) if a.iter().all(|x| x.is_float() || x.is_integer()) => Ok(cur),
        _ => Err("is not a number or a list of numbers".into()),
    }
}

/// The largest magnitude a value set on an integer key may have: 2^53 - 1.
/// An axis value (a tuning case's `set` or `scale`) is an `f64`, in which
/// every whole number up to there is exact and no two literals share a
/// value; 2^53 is also the `f64` of 2^53 + 1, which would run as 2^53.
pub const MAX_EXACT_INTEGER: f64 = 9_007_199_254_740_991.0;

/// Whether dotted `key` names the scenario's `seed`, which a sweep sets
/// for every run from its own seed (so no axis may scale it).
pub fn is_seed(key: &str) -> bool {
    matches!(parts(key).as_deref(), Ok([(name, None)]) if name == "seed")
}

/// Whether the value at dotted `key` of a scenario as a TOML value is an
/// integer or a list of integers (false where there is no such key).
fn is_integer_at(v: &toml::Value, key: &str) -> bool {
    let Ok(parts) = parts(key) else {
        return false;
    };
    let mut cur = v;
    for (name, idx) in parts {
        let Some(next) = cur.get(&name) else {
            return false;
        };
        cur = next;
        if let Some(i) = idx {
            let Some(next) = cur.get(i) else {
                return false;
            };
            cur = next;
        }
    }
    match cur {
        toml::Value::Integer(_) => true,
        toml::Value::Array(a) => !a.is_empty() && a.iter().all(toml::Value::is_integer),
        _ => false,
    }
}

/// Sets the number at dotted `key` of a scenario as a TOML value to `value`
/// (times the value there if `relative`); a list takes it in every element.
pub fn set(
    v: &mut toml::Value,
    key: &str,
    value: f64,
    relative: bool,
) -> std::result::Result<(), String> {
    let mut cur = v;
    for (name, idx) in parts(key)? {
        cur = cur
            .get_mut(&name)
            .ok_or_else(|| format!("no key `{}`", crate::input::echo(&name)))?;
        if let Some(i) = idx {
            cur = cur.get_mut(i).ok_or_else(|| format!("no element {i}"))?;
        }
    }
    fn put(x: &mut toml::Value, value: f64, relative: bool) -> std::result::Result<(), String> {
        match x {
            toml::Value::Float(f) => {
                *f = if relative { *f * value } else { value };
                Ok(())
            }
            toml::Value::Integer(i) => {
                let nv = if relative { *i as f64 * value } else { value };
                if !(nv.is_finite() && nv.abs() <= MAX_EXACT_INTEGER) {
                    let after = if relative {
                        format!(
                            "a factor: {} x the base's {i} gives {}, and ",
                            number(value),
                            number(nv)
                        )
                    } else {
                        String::new()
                    };
                    return Err(format!(
                        "{after}an integer key takes whole values from -{MAX_EXACT_INTEGER:.0} to {MAX_EXACT_INTEGER:.0} (2^53 - 1) here: a value is a 64-bit float, every whole number exact up to there (2^53 + 1 would read as 2^53); it is rounded to the nearest"
                    ));
                }
                *i = nv.round() as i64;
                Ok(())
            }
            _ => Err("is not a number".into()),
        }
    }
    match cur {
        toml::Value::Array(a) => a.iter_mut().try_for_each(|x| put(x, value, relative)),
        other => put(other, value, relative),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_set_dotted_keys_and_are_validated_like_a_file() {
        let base =
            Scenario::from_toml_str("duration = 0.1\n[controller]\nkind = \"pd\"\n", "base.toml")
                .unwrap();
        let s = with_overrides(
            &base,
            &[("friction.fs".into(), 2.0), ("plant.q0[1]".into(), 0.25)],
        )
        .unwrap();
        let t = s.to_toml();
        assert!(t.contains("fs = 2.0"), "{t}");
        assert_eq!(s.spec.plant.q0.values()[1], 0.25);
        assert_eq!(s.source, "base.toml");
        // Nothing else changes: no overrides give the base back.
        assert_eq!(
            with_overrides(&base, &[]).unwrap().to_toml(),
            base.to_toml()
        );
        let e = with_overrides(&base, &[("controller.nope".into(), 1.0)]).unwrap_err();
        assert!(e.to_string().contains("controller.nope"), "{e}");
        assert!(e.to_string().contains("no key `nope`"), "{e}");
        let e = with_overrides(&base, &[("duration".into(), -1.0)]).unwrap_err();
        assert!(e.to_string().contains("duration"), "{e}");
    }

    fn axis(dist: Distribution) -> AxisSpec {
        AxisSpec {
            key: "friction.fs".into(),
            values: None,
            range: None,
            distribution: Some(dist),
            relative: false,
        }
    }

    #[test]
    fn samples_follow_their_distributions() {
        let n = 20_000;
        let stats = |a: &AxisSpec, f: fn(f64) -> f64| {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let xs: Vec<f64> = (0..n).map(|_| f(draw(a, &mut rng))).collect();
            let m = xs.iter().sum::<f64>() / n as f64;
            let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64;
            (m, v)
        };
        let (m, v) = stats(
            &axis(Distribution::Uniform {
                low: 1.0,
                high: 3.0,
            }),
            |x| x,
        );
        assert!(
            (m - 2.0).abs() < 0.02 && (v - 4.0 / 12.0).abs() < 0.01,
            "{m} {v}"
        );
        let (m, v) = stats(
            &axis(Distribution::Normal {
                mean: -1.0,
                std: 0.5,
            }),
            |x| x,
        );
        assert!((m + 1.0).abs() < 0.02 && (v - 0.25).abs() < 0.01, "{m} {v}");
        // log-uniform: ln x uniform on [ln 1e-3, ln 1e1].
        let (m, v) = stats(
            &axis(Distribution::LogUniform {
                low: 1e-3,
                high: 10.0,
            }),
            f64::ln,
        );
        let (lo, hi) = (1e-3f64.ln(), 10f64.ln());
        assert!(
            (m - 0.5 * (lo + hi)).abs() < 0.05 && (v - (hi - lo).powi(2) / 12.0).abs() < 0.1,
            "{m} {v}"
        );
    }

    #[test]
    fn extreme_bounds_give_finite_values_and_exact_ends() {
        let m = f64::MAX;
        let range = |start: f64, stop: f64, steps: usize| AxisSpec {
            key: "controller.k1".into(),
            values: None,
            range: Some(RangeSpec { start, stop, steps }),
            distribution: None,
            relative: false,
        };
        for (start, stop) in [
            (-m, m),
            (m, -m),
            (0.0, m),
            (-1e308, 1e308),
            (-m, -m),
            (0.1, 0.7),
        ] {
            for steps in [2, 3, 5, 1000] {
                let a = range(start, stop, steps);
                let v: Vec<f64> = (0..steps).map(|i| grid_value(&a, i)).collect();
                assert_eq!(
                    (v[0], v[steps - 1]),
                    (start, stop),
                    "{start} {stop} {steps}"
                );
                for w in v.windows(2) {
                    assert!(
                        w.iter().all(|x| x.is_finite()),
                        "{start} {stop} {steps}: {w:?}"
                    );
                    // Monotone from start to stop.
                    assert!((w[1] - w[0]) * (stop - start).signum() >= 0.0 || w[1] == w[0]);
                }
                let mut rng = ChaCha8Rng::seed_from_u64(1);
                for _ in 0..200 {
                    let x = draw(&a, &mut rng);
                    assert!(x.is_finite() && x >= start.min(stop) && x <= start.max(stop));
                }
            }
        }
        // -1e308, 0, 1e308 (were NaN, inf, inf).
        let a = range(-1e308, 1e308, 3);
        assert_eq!(grid_value(&a, 1), 0.0);
        // An ordinary range keeps its values (start + (stop - start) i / (n - 1)).
        let a = range(0.5, 2.0, 4);
        assert_eq!(grid_value(&a, 1), 0.5 + 1.5 * 1.0 / 3.0);
        for dist in [
            Distribution::Uniform { low: -m, high: m },
            Distribution::Uniform { low: 0.0, high: m },
            Distribution::LogUniform {
                low: 1e-300,
                high: m,
            },
            Distribution::LogUniform { low: m, high: m },
            Distribution::Normal {
                mean: 1e307,
                std: 1e306,
            },
        ] {
            let a = axis(dist);
            let mut rng = ChaCha8Rng::seed_from_u64(2);
            for _ in 0..2000 {
                let x = draw(&a, &mut rng);
                assert!(x.is_finite(), "{dist:?}: {x}");
            }
        }
        // A normal whose draws can overflow is refused at validation.
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/panda");
        for (dist, ok) in [
            ("kind = \"normal\", mean = 1e307, std = 1e306", true),
            ("kind = \"normal\", mean = 0.0, std = 1e308", false),
            ("kind = \"normal\", mean = -1.7e308, std = 1e300", true),
            (
                "kind = \"uniform\", low = -1.7976931348623157e308, high = 1.7976931348623157e308",
                true,
            ),
        ] {
            let sweep = format!("base = \"open-loop.toml\"\nmode = \"random\"\nsamples = 2\n[[axis]]\nkey = \"plant.q0[1]\"\ndistribution = {{ {dist} }}\n");
            let r = Sweep::from_bytes(sweep.as_bytes(), &dir.join("sweep.toml"));
            assert_eq!(
                r.is_ok(),
                ok,
                "{dist}: {:?}",
                r.err().map(|e| e.to_string())
            );
            if let Err(e) = r {
                let e = e.to_string();
                assert!(
                    e.contains("axis[0].distribution") && e.contains("normal 0, 1e308"),
                    "{e}"
                );
            }
        }
    }

    #[test]
    fn integer_keys_take_every_exact_whole_value_and_say_the_limit() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/panda");
        // 2^53 - 1, 2^53, 2^53 + 1 (whose f64 is 2^53: it ran as 2^53),
        // 2^53 + 2 and 1e300.
        let sweep = "base = \"open-loop.toml\"\n[[axis]]\nkey = \"seed\"\nvalues = [9007199254740991, 9007199254740992, 9007199254740993, 9007199254740994, 1e300, -9007199254740991]\n";
        let s = Sweep::from_bytes(sweep.as_bytes(), &dir.join("sweep.toml")).unwrap();
        assert_eq!(s.scenario(0).unwrap().spec.seed, 9_007_199_254_740_991);
        for (i, v) in [
            (1, "9007199254740992"),
            (2, "9007199254740992"),
            (3, "9007199254740994"),
            (4, "1e300"),
        ] {
            let e = s.scenario(i).unwrap_err().to_string();
            assert!(
                e.starts_with(&format!(
                    "{} [run {i}: seed = {v}]: invalid value for `seed`: {v} (",
                    dir.join("sweep.toml").display()
                )),
                "{e}"
            );
            assert!(
                e.contains("-9007199254740991 to 9007199254740991 (2^53 - 1)"),
                "{e}"
            );
        }
        // The seed is unsigned: -(2^53 - 1) is in the range set() takes
        // and refused by the scenario.
        assert!(s.scenario(5).is_err());
        // set() itself, as a tuning case's `set` calls it.
        let base = Scenario::from_toml_str("duration = 0.1\n", "t").unwrap();
        let mut v = toml::Value::try_from(&base.spec).unwrap();
        set(&mut v, "seed", 9_007_199_254_740_991.0, false).unwrap();
        assert_eq!(v["seed"].as_integer(), Some(9_007_199_254_740_991));
        let literal: f64 = "9007199254740993".parse().unwrap();
        assert!(set(&mut v, "seed", literal, false).is_err());
        assert_eq!(v["seed"].as_integer(), Some(9_007_199_254_740_991));
    }

    #[test]
    fn a_relative_seed_and_a_one_step_range_of_two_ends_are_refused() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/panda");
        let load = |body: &str| {
            Sweep::from_bytes(
                format!("base = \"open-loop.toml\"\n{body}").as_bytes(),
                &dir.join("sweep.toml"),
            )
            .map_err(|e| e.to_string())
        };
        let e = load("[[axis]]\nkey = \"plant.q0[1]\"\nvalues = [0.1]\n[[axis]]\nkey = \"seed\"\nrelative = true\nvalues = [1.0, 2.0]\n")
            .unwrap_err();
        assert!(
            e.contains("axis[1].relative")
                && e.contains("per-run seed")
                && e.contains("values = [1, 2, 3]"),
            "{e}"
        );
        // A value axis on the seed, and a factor on another key, stay.
        load("[[axis]]\nkey = \"seed\"\nvalues = [1.0, 2.0]\n").unwrap();
        load("[[axis]]\nkey = \"friction.fs\"\nrelative = true\nvalues = [1.0, 2.0]\n").unwrap();
        let e = load("[[axis]]\nkey = \"controller.kp[0]\"\nrange = { start = 100, stop = 200, steps = 1 }\n")
            .unwrap_err();
        assert!(
            e.contains("axis[0].range")
                && e.contains("{ start = 100, stop = 200, steps = 1 }")
                && e.contains("`values = [100]`")
                && e.contains("steps >= 2"),
            "{e}"
        );
        // One step of one end is that value; random mode draws on [start, stop].
        let s = load(
            "[[axis]]\nkey = \"plant.q0[1]\"\nrange = { start = 0.25, stop = 0.25, steps = 1 }\n",
        )
        .unwrap();
        assert_eq!((s.total_runs(), s.values(0)), (1, vec![0.25]));
        load("mode = \"random\"\nsamples = 2\n[[axis]]\nkey = \"plant.q0[1]\"\nrange = { start = 0.1, stop = 0.2, steps = 1 }\n").unwrap();
    }

    #[test]
    fn a_factor_on_an_integer_key_out_of_range_says_the_value_after_it() {
        let base =
            Scenario::from_toml_str("duration = 0.1\n[sensor]\ncounts_per_rev = 1000\n", "t")
                .unwrap();
        let mut v = toml::Value::try_from(&base.spec).unwrap();
        let e = set(&mut v, "sensor.counts_per_rev", 1e20, true).unwrap_err();
        assert!(
            e.contains("1e20 x the base's 1000 gives 1e23, and an integer key")
                && e.contains("(2^53 - 1)"),
            "{e}"
        );
        set(&mut v, "sensor.counts_per_rev", 1.0015, true).unwrap();
        assert_eq!(v["sensor"]["counts_per_rev"].as_integer(), Some(1002));
    }

    #[test]
    fn huge_numbers_in_messages_are_in_exponent_form() {
        let e = Scenario::from_toml_str(
            "duration = 0.1\n[friction]\nfc = 1e308\nfs = 1.5\n",
            "t.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("1.5 (must be >= fc = 1e308)"), "{e}");
        assert!(e.len() < 200, "{e}");
    }

    #[test]
    fn a_sweep_reads_its_urdf_once_for_every_run() {
        use std::sync::Arc;
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/panda");
        let sweep = "base = \"open-loop.toml\"\n[[axis]]\nkey = \"plant.q0[1]\"\nvalues = [0.1, 0.2, 0.3]\n";
        let s = Sweep::from_bytes(sweep.as_bytes(), &dir.join("sweep.toml")).unwrap();
        let base = s.base.chain.clone().expect("a URDF arm");
        for i in 0..s.total_runs() {
            let run = s.scenario(i).unwrap();
            let chain = run.chain.clone().expect("a URDF arm");
            assert!(Arc::ptr_eq(&chain, &base), "run {i} read the URDF again");
            assert_eq!(run.spec.plant.q0.values()[1], [0.1, 0.2, 0.3][i]);
        }
        // The same scenario without the cache reads the file: an equal chain.
        let text = toml::to_string(&s.scenario(0).unwrap().spec).unwrap();
        let fresh = Scenario::from_toml_str(&text, "fresh")
            .unwrap()
            .chain
            .unwrap();
        assert!(!Arc::ptr_eq(&fresh, &base));
        assert_eq!(format!("{fresh:?}"), format!("{base:?}"));
    }

    #[test]
    fn an_index_has_one_spelling_and_overlapping_axes_are_refused() {
        let s = Scenario::from_toml_str("duration = 1.0\n[plant]\nq0 = [0.1, 0.2]\n", "t").unwrap();
        let v = toml::Value::try_from(&s.spec).unwrap();
        assert!(lookup(&v, "plant.q0[1]").is_ok());
        assert!(lookup(&v, "plant.q0[0]").is_ok());
        for bad in [
            "plant.q0[01]",
            "plant.q0[+1]",
            "plant.q0[0001]",
            "plant.q0[ 1]",
            "plant.q0[]",
        ] {
            let e = lookup(&v, bad).unwrap_err();
            assert!(e.contains("plain decimal"), "{bad}: {e}");
        }
        assert!(keys_overlap("plant.q0", "plant.q0[1]"));
        assert!(keys_overlap("plant.q0[1]", "plant.q0[1]"));
        assert!(!keys_overlap("plant.q0[0]", "plant.q0[1]"));
        assert!(!keys_overlap("plant.q", "plant.q0"));
        assert!(keys_overlap("controller", "controller.kp[0]"));
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/panda");
        for (first, second) in [("plant.q0[01]", "plant.q0[1]"), ("plant.q0", "plant.q0[1]")] {
            let sweep = format!("base = \"open-loop.toml\"\n[[axis]]\nkey = \"{first}\"\nvalues = [0.1, 0.2]\n[[axis]]\nkey = \"{second}\"\nvalues = [0.1]\n");
            let e = Sweep::from_bytes(sweep.as_bytes(), &dir.join("sweep.toml"))
                .unwrap_err()
                .to_string();
            assert!(e.contains("sweep.toml") && e.contains("axis["), "{e}");
        }
    }

    #[test]
    fn a_huge_key_is_echoed_shortened() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/panda");
        let huge = "z".repeat(100_000);
        for key in [
            huge.clone(),
            format!("controller.kp[{}]", "9".repeat(100_000)),
        ] {
            let sweep =
                format!("base = \"open-loop.toml\"\n[[axis]]\nkey = \"{key}\"\nvalues = [0.1]\n");
            let e = Sweep::from_bytes(sweep.as_bytes(), &dir.join("sweep.toml"))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("axis[0].key") && e.contains("zzz") || e.contains("999"),
                "{}",
                &e[..200.min(e.len())]
            );
            assert!(e.len() < 600, "{} bytes: {}", e.len(), &e[..300]);
        }
    }

    #[test]
    fn an_invalid_run_is_named_by_index_and_values_and_a_range_as_written() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/panda");
        let sweep =
            "base = \"open-loop.toml\"\n[[axis]]\nkey = \"duration\"\nvalues = [1.0, -1.0]\n";
        let s = Sweep::from_bytes(sweep.as_bytes(), &dir.join("sweep.toml")).unwrap();
        let e = s.scenario(1).unwrap_err().to_string();
        assert!(e.contains("[run 1: duration = -1]"), "{e}");
        assert!(!e.contains("(line "), "{e}");
        assert_eq!(
            without_line_numbers("a (line 3): b (line x) (line 12)"),
            "a: b (line x)"
        );
        let sweep = "base = \"open-loop.toml\"\n[[axis]]\nkey = \"duration\"\nrange = { start = 1.0, stop = 2.0, steps = 0 }\n";
        let e = Sweep::from_bytes(sweep.as_bytes(), &dir.join("sweep.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("{ start = 1, stop = 2, steps = 0 }") && !e.contains("RangeSpec"),
            "{e}"
        );
    }

    #[test]
    fn the_fingerprint_covers_the_urdf() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let dir = std::env::temp_dir().join(format!("armctl-fp-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let urdf = std::fs::read_to_string(root.join("robots/panda/panda.urdf")).unwrap();
        std::fs::write(dir.join("arm.urdf"), &urdf).unwrap();
        let base = std::fs::read_to_string(root.join("scenarios/panda/open-loop.toml"))
            .unwrap()
            .replace("../../robots/panda/panda.urdf", "arm.urdf");
        std::fs::write(dir.join("base.toml"), base).unwrap();
        let sweep = "base = \"base.toml\"\n[[axis]]\nkey = \"plant.q0[1]\"\nvalues = [0.1, 0.2]\n";
        std::fs::write(dir.join("sweep.toml"), sweep).unwrap();
        let before = Sweep::from_path(&dir.join("sweep.toml"))
            .unwrap()
            .fingerprint;
        let again = Sweep::from_path(&dir.join("sweep.toml"))
            .unwrap()
            .fingerprint;
        assert_eq!(before, again);
        // One mass changed: another arm, another sweep.
        let at = urdf.find("<mass value=\"").unwrap() + "<mass value=\"".len();
        let heavier = format!("{}9{}", &urdf[..at], &urdf[at..]);
        std::fs::write(dir.join("arm.urdf"), heavier).unwrap();
        let after = Sweep::from_path(&dir.join("sweep.toml"))
            .unwrap()
            .fingerprint;
        let _ = std::fs::remove_dir_all(&dir);
        assert_ne!(before, after);
    }

    #[test]
    fn dotted_keys_set_scalars_elements_and_arrays() {
        let s = Scenario::from_toml_str("duration = 1.0\n[plant]\nq0 = [0.1, 0.2]\n", "t").unwrap();
        let mut v = toml::Value::try_from(&s.spec).unwrap();
        set(&mut v, "friction.fs", 2.0, false).unwrap();
        set(&mut v, "plant.q0[1]", 0.5, false).unwrap();
        set(&mut v, "actuator.torque_limit", 10.0, false).unwrap();
        set(&mut v, "friction.mu0", 0.5, true).unwrap();
        assert_eq!(lookup(&v, "friction.fs").unwrap().as_float(), Some(2.0));
        assert_eq!(lookup(&v, "plant.q0[1]").unwrap().as_float(), Some(0.5));
        assert_eq!(lookup(&v, "friction.mu0").unwrap().as_float(), Some(500.0));
        assert!(lookup(&v, "friction.fss").is_err());
        assert!(lookup(&v, "plant.preset").is_err());
        assert!(lookup(&v, "plant.q0[5]").is_err());
    }
}
