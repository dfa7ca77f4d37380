//! Experiment files: the YAML schema (docs/experiments.md), its validation with located
//! errors (`file:line:col: field.path: message`), and its expansion into jobs with stable ids.
//!
//! An experiment names a case with parameters, a list of methods, axes (lists of values for
//! `particles`, `dt`, or any case or method parameter), `zip` groups of axes that move
//! together, `t_end` (unless the case sets its own run length, `Case::duration`), outputs and
//! figures. Expansion takes, per method, the product of the axes that apply to it (a method
//! entry may give its own values of an axis); a method parameter axis multiplies only the
//! methods that have it.
//! A job's id is a hash of its canonical resolved parameters, not of the file's text.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_yaml::{Mapping, Value};

use super::locate::Locations;
use super::registry;
use crate::methods::default_dt_tilde;

/// A located error in an experiment file.
#[derive(Debug, Clone, PartialEq)]
pub struct SpecError {
    /// File as given.
    pub file: String,
    /// Line (1-based), 0 if unknown.
    pub line: usize,
    /// Column (1-based), 0 if unknown.
    pub col: usize,
    /// Field path, e.g. `axes.particles[1]`.
    pub path: String,
    /// What is wrong, lower case, no final period.
    pub message: String,
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.col)?;
        }
        if !self.path.is_empty() {
            write!(f, ": {}", self.path)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for SpecError {}

/// Figure declarations (docs/experiments.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FigureSpec {
    /// A probe against t~, one curve per job, reference data overlaid.
    TimeHistory {
        /// Probe (series column).
        probe: String,
        /// Parameter whose value labels the curves (default: method and particles).
        #[serde(default)]
        group_by: Option<String>,
        /// Keep only jobs with these parameter values.
        #[serde(default)]
        filter: Mapping,
        /// File stem (default: the probe name).
        #[serde(default)]
        name: Option<String>,
        /// y axis limits [low, high] (default: every sample's range); curves are clipped to them.
        #[serde(default)]
        y_range: Option<[f64; 2]>,
    },
    /// A metric against the particle spacing s, log–log, one line per method.
    Convergence {
        /// Metric (summary column).
        metric: String,
        /// Keep only jobs with these parameter values.
        #[serde(default)]
        filter: Mapping,
        /// File stem.
        #[serde(default)]
        name: Option<String>,
    },
    /// A metric against CPU seconds, log–log, one line per method.
    ErrorVsCpu {
        /// Metric (summary column).
        metric: String,
        /// Keep only jobs with these parameter values.
        #[serde(default)]
        filter: Mapping,
        /// File stem.
        #[serde(default)]
        name: Option<String>,
    },
    /// A metric against any parameter (e.g. the patch test's `k`), one line per method; jobs
    /// that differ only in other parameters (seeds) are averaged, with their min–max as bars.
    MetricVsParameter {
        /// Metric (summary column).
        metric: String,
        /// Parameter on the x axis.
        x: String,
        /// Logarithmic x axis.
        #[serde(default)]
        log_x: bool,
        /// Logarithmic y axis.
        #[serde(default = "yes")]
        log_y: bool,
        /// Keep only jobs with these parameter values.
        #[serde(default)]
        filter: Mapping,
        /// File stem.
        #[serde(default)]
        name: Option<String>,
    },
    /// Histogram of a per-particle table column (e.g. the patch test's `error`), bars per
    /// method, averaged over the matching jobs (seeds) with their min–max as whiskers.
    Histogram {
        /// Column of values.parquet.
        column: String,
        /// Bin width (values are binned from 0).
        bin_width: f64,
        /// Number of bins; values beyond the last bin are counted in it.
        bins: usize,
        /// Keep only jobs with these parameter values.
        #[serde(default)]
        filter: Mapping,
        /// File stem.
        #[serde(default)]
        name: Option<String>,
    },
    /// A table (Markdown and CSV), per method: the spacing s or the CPU time at which a metric
    /// first falls to `10^log10_level` as the particle count grows, interpolated linearly in
    /// log10(x)–log10(metric) between the two particle counts that bracket the level, printed
    /// beside reference values (docs/experiments.md).
    LevelCrossing {
        /// Metric (summary column).
        metric: String,
        /// log10 of the level.
        log10_level: f64,
        /// What to report: `s` or `cpu`.
        x: CrossingAxis,
        /// Reference log10 x per method (e.g. the paper's), printed beside.
        #[serde(default)]
        reference: BTreeMap<String, f64>,
        /// Where the reference values come from (table caption).
        #[serde(default)]
        reference_label: Option<String>,
        /// Keep only jobs with these parameter values.
        #[serde(default)]
        filter: Mapping,
        /// File stem.
        #[serde(default)]
        name: Option<String>,
    },
    /// Cost per job (a table, failed jobs included): steps, wall and CPU seconds, seconds per
    /// step and the wall time projected to the planned steps, with the ratio to the job of
    /// `relative_to` at the same particle count and reference seconds beside (e.g. the paper's).
    CpuTable {
        /// Method whose wall time the ratios divide by.
        #[serde(default)]
        relative_to: Option<String>,
        /// Reference seconds per method, printed beside with their own ratios.
        #[serde(default)]
        reference: BTreeMap<String, f64>,
        /// Where the reference values come from (table caption).
        #[serde(default)]
        reference_label: Option<String>,
        /// Keep only jobs with these parameter values.
        #[serde(default)]
        filter: Mapping,
        /// File stem.
        #[serde(default)]
        name: Option<String>,
    },
    /// Convergence of a probe's history against the finest run (Fig. 13 of the paper): per method and
    /// time step, the finished job with the most particles is the reference, and every other finished
    /// job gets E_rp = (1/N_t) Σ |p − p_ref| / max |p_ref| (docs/method.md §13) over the reference's
    /// sample times inside both runs (the job's history linearly interpolated there). A log–log plot
    /// against s and a table (Markdown and CSV) beside it.
    PressureConvergence {
        /// Probe (series column), e.g. `p2`.
        probe: String,
        /// Keep only jobs with these parameter values.
        #[serde(default)]
        filter: Mapping,
        /// File stem.
        #[serde(default)]
        name: Option<String>,
    },
    /// Particles at the snapshot nearest `time` (t~), coloured by pressure, one panel per job.
    Snapshot {
        /// t~ of the snapshot.
        time: f64,
        /// Keep only jobs with these parameter values.
        #[serde(default)]
        filter: Mapping,
        /// File stem.
        #[serde(default)]
        name: Option<String>,
    },
}

fn yes() -> bool {
    true
}

/// The quantity a [`FigureSpec::LevelCrossing`] table reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CrossingAxis {
    /// Particle spacing s (m).
    S,
    /// CPU seconds of the job.
    Cpu,
}

/// What to record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Outputs {
    /// Probe interval in t~ (rounded to whole steps, at least one step).
    pub interval: f64,
    /// Snapshot times in t~.
    pub snapshots: Vec<f64>,
}

impl Default for Outputs {
    fn default() -> Self {
        Self { interval: 0.01, snapshots: Vec::new() }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CaseEntry {
    name: String,
    #[serde(default)]
    params: Mapping,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct MethodEntry {
    name: String,
    #[serde(default)]
    dt: Option<f64>,
    #[serde(default)]
    params: Mapping,
    /// Values of experiment axes for this method only (replacing the axis' values for it).
    #[serde(default)]
    axes: Mapping,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawExperiment {
    name: String,
    #[serde(default)]
    description: Option<String>,
    case: CaseEntry,
    #[serde(default)]
    methods: Vec<Value>,
    #[serde(default)]
    axes: Mapping,
    #[serde(default)]
    zip: Vec<Vec<String>>,
    #[serde(default)]
    t_end: Option<f64>,
    #[serde(default)]
    outputs: Outputs,
    #[serde(default)]
    figures: Vec<FigureSpec>,
}

/// One run: a method on a case with fully resolved parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    /// Stable id: `<method>-<12 hex digits>` of the canonical parameters.
    pub id: String,
    /// Position in the canonical job order (file order of methods, then axes).
    pub index: usize,
    /// Method name.
    pub method: String,
    /// Resolved method parameters.
    pub method_params: Mapping,
    /// Case name.
    pub case: String,
    /// Resolved case parameters.
    pub case_params: Mapping,
    /// Time step in t~.
    pub dt_tilde: f64,
    /// End time in t~.
    pub t_end: f64,
    /// What to record.
    pub outputs: Outputs,
    /// The axis values that made this job, in axis order (for tables and labels).
    pub axis_values: Vec<(String, Value)>,
    /// A case without a time loop (the patch test): one evaluation, no dt or t_end.
    pub static_case: bool,
}

impl Job {
    /// The canonical text the id is hashed from: case, method, dt~, t_end, outputs, and the case and
    /// method parameters that differ from this build's defaults. Leaving the defaults out keeps a job's id
    /// when a later build adds a parameter whose default keeps the old behaviour; a changed default is
    /// caught by comparing the stored record's parameters instead (`runner::record_matches`).
    pub fn canonical(&self) -> String {
        let mut m = Mapping::new();
        m.insert("case".into(), self.case.clone().into());
        let case_defaults = registry::case_defaults(&self.case).unwrap_or_default();
        m.insert("case_params".into(), Value::Mapping(without_defaults(&self.case_params, &case_defaults)));
        m.insert("method".into(), self.method.clone().into());
        let method_defaults = registry::method_defaults(&self.method).unwrap_or_default();
        m.insert(
            "method_params".into(),
            Value::Mapping(without_defaults(&self.method_params, &method_defaults)),
        );
        m.insert("dt_tilde".into(), self.dt_tilde.into());
        m.insert("t_end".into(), self.t_end.into());
        m.insert("outputs".into(), serde_yaml::to_value(&self.outputs).expect("outputs serialise"));
        canonical_text(&Value::Mapping(m))
    }

    /// Number of steps: round(t_end / dt~) (1 for a case without a time loop).
    pub fn n_steps(&self) -> u64 {
        if self.static_case {
            return 1;
        }
        (self.t_end / self.dt_tilde).round().max(1.0) as u64
    }
}

/// An expanded experiment.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// Name (results go to results/<name>/ by default).
    pub name: String,
    /// Free text.
    pub description: Option<String>,
    /// The file's text, stored beside the results.
    pub source: String,
    /// Jobs in canonical order.
    pub jobs: Vec<Job>,
    /// Figures to draw.
    pub figures: Vec<FigureSpec>,
    /// Names of the axes, in file order.
    pub axis_names: Vec<String>,
}

/// The entries of `params` whose value differs from (or is missing in) `defaults`.
fn without_defaults(params: &Mapping, defaults: &Mapping) -> Mapping {
    params.iter().filter(|(k, v)| defaults.get(*k) != Some(*v)).map(|(k, v)| (k.clone(), v.clone())).collect()
}

/// Deterministic text of a YAML value: mappings with sorted keys, floats in shortest
/// round-trip form.
pub fn canonical_text(v: &Value) -> String {
    fn go(v: &Value, out: &mut String) {
        match v {
            Value::Null => out.push_str("null"),
            Value::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
            Value::Number(n) => {
                if let Some(i) = n.as_i64() {
                    out.push_str(&i.to_string());
                } else if let Some(u) = n.as_u64() {
                    out.push_str(&u.to_string());
                } else {
                    out.push_str(&format!("{:?}", n.as_f64().unwrap_or(f64::NAN)));
                }
            }
            Value::String(s) => out.push_str(&format!("{s:?}")),
            Value::Sequence(seq) => {
                out.push('[');
                for (k, x) in seq.iter().enumerate() {
                    if k > 0 {
                        out.push(',');
                    }
                    go(x, out);
                }
                out.push(']');
            }
            Value::Mapping(m) => {
                let mut entries: Vec<(String, &Value)> =
                    m.iter().map(|(k, v)| (canonical_key(k), v)).collect();
                entries.sort_by(|a, b| a.0.cmp(&b.0));
                out.push('{');
                for (k, (key, x)) in entries.iter().enumerate() {
                    if k > 0 {
                        out.push(',');
                    }
                    out.push_str(key);
                    out.push(':');
                    go(x, out);
                }
                out.push('}');
            }
            Value::Tagged(t) => {
                out.push_str(&format!("!{}", t.tag));
                go(&t.value, out);
            }
        }
    }
    let mut s = String::new();
    go(v, &mut s);
    s
}

fn canonical_key(k: &Value) -> String {
    match k {
        Value::String(s) => s.clone(),
        other => canonical_text(other),
    }
}

/// FNV-1a, 64 bit: stable across platforms and versions.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Levenshtein distance, for did-you-mean hints.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, &cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != cb)).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// ", did you mean `x`?" for the closest candidate within a few edits, else "".
pub fn did_you_mean<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> String {
    let best = candidates
        .into_iter()
        .map(|c| (edit_distance(&word.to_lowercase(), &c.to_lowercase()), c))
        .min_by_key(|(d, _)| *d);
    match best {
        Some((d, c)) if d <= 2.max(word.len() / 3) => format!(" (did you mean `{c}`?)"),
        _ => String::new(),
    }
}

struct Ctx<'a> {
    file: &'a str,
    loc: Locations,
}

impl Ctx<'_> {
    fn err(&self, path: &str, message: impl Into<String>) -> SpecError {
        let (line, col) = self.loc.find(path).unwrap_or((0, 0));
        SpecError { file: self.file.into(), line, col, path: path.into(), message: message.into() }
    }
    fn err_value(&self, path: &str, message: impl Into<String>) -> SpecError {
        let (line, col) = self.loc.find_value(path).unwrap_or((0, 0));
        SpecError { file: self.file.into(), line, col, path: path.into(), message: message.into() }
    }
}

/// Turn a serde error message about an unknown field into one with a did-you-mean hint.
fn improve_message(msg: &str) -> String {
    // serde: "unknown field `x`, expected one of `a`, `b`" / "expected `a` or `b`"
    let msg = msg.split(" at line ").next().unwrap_or(msg).to_string();
    if let Some(rest) = msg.strip_prefix("unknown field `") {
        if let Some((word, tail)) = rest.split_once('`') {
            let expected: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
            return format!("unknown key `{word}`{}", did_you_mean(word, expected.iter().copied()));
        }
    }
    if let Some(rest) = msg.strip_prefix("unknown variant `") {
        if let Some((word, tail)) = rest.split_once('`') {
            let expected: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
            return format!(
                "unknown value `{word}`{}; expected one of {}",
                did_you_mean(word, expected.iter().copied()),
                expected.join(", ")
            );
        }
    }
    msg
}

/// Read, validate and expand an experiment file.
pub fn load(path: &Path) -> Result<Experiment, SpecError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| SpecError {
        file: file.clone(),
        line: 0,
        col: 0,
        path: String::new(),
        message: format!("cannot read: {e}"),
    })?;
    parse(&text, &file)
}

/// Validate and expand an experiment given as text; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<Experiment, SpecError> {
    let cx = Ctx { file, loc: Locations::index(text) };
    let de = serde_yaml::Deserializer::from_str(text);
    let raw: RawExperiment = serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let path = if path == "." { String::new() } else { path };
        let inner = e.into_inner();
        let (line, col) =
            inner.location().map(|l| (l.line(), l.column())).or_else(|| cx.loc.find(&path)).unwrap_or((0, 0));
        SpecError { file: file.into(), line, col, path, message: improve_message(&inner.to_string()) }
    })?;
    expand(raw, text, &cx)
}

fn positive(cx: &Ctx, path: &str, v: f64) -> Result<(), SpecError> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(cx.err_value(path, format!("must be positive, got {v}")))
    }
}

/// Where an axis applies.
#[derive(Debug, Clone, PartialEq)]
enum Target {
    Dt,
    Case,
    Method,
}

fn expand(raw: RawExperiment, text: &str, cx: &Ctx) -> Result<Experiment, SpecError> {
    if raw.name.trim().is_empty() || raw.name.contains(['/', '\\']) || raw.name.starts_with('.') {
        return Err(cx.err_value("name", "must be a non-empty name without slashes or a leading dot"));
    }
    let static_case = registry::is_static_case(&raw.case.name);
    // the run length: `t_end`, or the case's own duration parameter (checked per job below)
    match (raw.t_end, static_case) {
        (Some(t), false) => positive(cx, "t_end", t)?,
        (Some(_), true) => {
            return Err(cx.err("t_end", format!("case `{}` has no time loop: remove `t_end`", raw.case.name)))
        }
        (None, _) => {}
    }
    positive(cx, "outputs.interval", raw.outputs.interval)?;
    // case
    let case_name = raw.case.name.as_str();
    let Some(case_defaults) = registry::case_defaults(case_name) else {
        return Err(cx.err_value(
            "case.name",
            format!("unknown case `{case_name}`{}", did_you_mean(case_name, registry::CASES.iter().copied())),
        ));
    };
    registry::resolve_case(case_name, &raw.case.params)
        .map_err(|e| cx.err(&join("case.params", &e.path), improve_message(&e.message)))?;
    // methods
    if static_case && !raw.methods.is_empty() {
        return Err(cx.err(
            "methods",
            format!(
                "case `{}` evaluates operators, not methods: sweep its `operator` parameter instead",
                raw.case.name
            ),
        ));
    }
    if !static_case && raw.methods.is_empty() {
        return Err(cx.err_value("methods", "needs at least one method"));
    }
    let mut methods: Vec<MethodEntry> = Vec::new();
    for (k, v) in raw.methods.iter().enumerate() {
        let path = format!("methods[{k}]");
        let entry = match v {
            Value::String(name) => {
                MethodEntry { name: name.clone(), dt: None, params: Mapping::new(), axes: Mapping::new() }
            }
            Value::Mapping(_) => {
                serde_path_to_error::deserialize::<_, MethodEntry>(v.clone()).map_err(|e| {
                    let p = e.path().to_string();
                    cx.err(
                        &join(&path, if p == "." { "" } else { &p }),
                        improve_message(&e.into_inner().to_string()),
                    )
                })?
            }
            _ => return Err(cx.err_value(&path, "expected a method name or a mapping with `name`")),
        };
        if registry::method_defaults(&entry.name).is_none() {
            return Err(cx.err_value(
                &format!("{path}.name").replace(".name", if v.is_string() { "" } else { ".name" }),
                format!(
                    "unknown method `{}`{}",
                    entry.name,
                    did_you_mean(&entry.name, registry::METHODS.iter().copied())
                ),
            ));
        }
        if let Some(dt) = entry.dt {
            positive(cx, &format!("{path}.dt"), dt)?;
        }
        registry::resolve_method(&entry.name, &entry.params)
            .map_err(|e| cx.err(&join(&format!("{path}.params"), &e.path), improve_message(&e.message)))?;
        if methods.iter().any(|m| m.name == entry.name) {
            return Err(cx.err_value(&path, format!("method `{}` is listed twice", entry.name)));
        }
        methods.push(entry);
    }
    // axes
    let method_keys: BTreeMap<String, Vec<String>> = methods
        .iter()
        .map(|m| {
            let keys = registry::method_defaults(&m.name)
                .unwrap()
                .keys()
                .filter_map(|k| k.as_str().map(String::from))
                .collect();
            (m.name.clone(), keys)
        })
        .collect();
    let case_keys: Vec<String> = case_defaults.keys().filter_map(|k| k.as_str().map(String::from)).collect();
    let mut axes: Vec<(String, Vec<Value>, Target)> = Vec::new();
    for (k, v) in &raw.axes {
        let Some(key) = k.as_str() else {
            return Err(cx.err("axes", "axis names must be strings"));
        };
        let key = if key == "M" { "particles" } else { key };
        let path = format!("axes.{key}");
        let Value::Sequence(values) = v else {
            return Err(cx.err_value(&path, "an axis is a list of values"));
        };
        if values.is_empty() {
            return Err(cx.err_value(&path, "an axis needs at least one value"));
        }
        let target = if key == "dt" {
            for (i, x) in values.iter().enumerate() {
                let Some(f) = x.as_f64() else {
                    return Err(cx.err_value(&format!("{path}[{i}]"), "dt must be a number"));
                };
                positive(cx, &format!("{path}[{i}]"), f)?;
            }
            Target::Dt
        } else if case_keys.iter().any(|c| c == key) {
            Target::Case
        } else if method_keys.values().any(|ks| ks.iter().any(|c| c == key)) {
            Target::Method
        } else {
            let mut known: Vec<&str> = vec!["dt"];
            known.extend(case_keys.iter().map(String::as_str));
            for ks in method_keys.values() {
                known.extend(ks.iter().map(String::as_str));
            }
            return Err(cx.err(
                &path,
                format!(
                    "unknown axis `{key}`: not `dt`, a parameter of case `{case_name}` or of the methods listed{}",
                    did_you_mean(key, known)
                ),
            ));
        };
        if axes.iter().any(|a| a.0 == key) {
            return Err(cx.err(&path, format!("axis `{key}` is given twice")));
        }
        axes.push((key.to_string(), values.clone(), target));
    }
    // per-method axis values: `methods[k].axes.<axis>` replaces that axis' values for method k
    let mut overrides: Vec<Vec<Option<Vec<Value>>>> = Vec::new();
    for (k, m) in methods.iter().enumerate() {
        let mut mine: Vec<Option<Vec<Value>>> = vec![None; axes.len()];
        for (key, v) in &m.axes {
            let key = key.as_str().unwrap_or("");
            let key = if key == "M" { "particles" } else { key };
            let path = format!("methods[{k}].axes.{key}");
            let Some(a) = axes.iter().position(|x| x.0 == key) else {
                return Err(cx.err(
                    &path,
                    format!(
                        "`{key}` is not an axis of the experiment{}: a method's `axes` only replace the values of axes given under `axes`",
                        did_you_mean(key, axes.iter().map(|a| a.0.as_str()))
                    ),
                ));
            };
            if raw.zip.iter().flatten().any(|n| n == key || (n == "M" && key == "particles")) {
                return Err(
                    cx.err(&path, format!("axis `{key}` is zipped: it cannot take other values per method"))
                );
            }
            let Value::Sequence(values) = v else {
                return Err(cx.err_value(&path, "an axis is a list of values"));
            };
            if values.is_empty() {
                return Err(cx.err_value(&path, "an axis needs at least one value"));
            }
            if axes[a].2 == Target::Dt {
                for (i, x) in values.iter().enumerate() {
                    let Some(f) = x.as_f64() else {
                        return Err(cx.err_value(&format!("{path}[{i}]"), "dt must be a number"));
                    };
                    positive(cx, &format!("{path}[{i}]"), f)?;
                }
            }
            mine[a] = Some(values.clone());
        }
        overrides.push(mine);
    }
    // zip groups: factors of the product
    let mut factor_of: Vec<Option<usize>> = vec![None; axes.len()];
    for (g, group) in raw.zip.iter().enumerate() {
        let gpath = format!("zip[{g}]");
        if group.len() < 2 {
            return Err(cx.err_value(&gpath, "a zip group names at least two axes"));
        }
        let mut len = None;
        for (k, name) in group.iter().enumerate() {
            let name = if name == "M" { "particles" } else { name.as_str() };
            let Some(a) = axes.iter().position(|a| a.0 == name) else {
                return Err(cx.err_value(
                    &format!("{gpath}[{k}]"),
                    format!(
                        "`{name}` is not an axis{}",
                        did_you_mean(name, axes.iter().map(|a| a.0.as_str()))
                    ),
                ));
            };
            if factor_of[a].is_some() {
                return Err(
                    cx.err_value(&format!("{gpath}[{k}]"), format!("axis `{name}` is in two zip groups"))
                );
            }
            factor_of[a] = Some(g);
            let n = axes[a].1.len();
            if *len.get_or_insert(n) != n {
                return Err(cx.err_value(
                    &format!("{gpath}[{k}]"),
                    format!(
                        "zipped axes must have equal lengths: `{name}` has {n}, the group's first has {}",
                        len.unwrap()
                    ),
                ));
            }
        }
    }
    // factors in order of first appearance: each a list of axis indices
    let mut factors: Vec<Vec<usize>> = Vec::new();
    let mut seen_group: BTreeMap<usize, usize> = BTreeMap::new();
    for a in 0..axes.len() {
        match factor_of[a] {
            None => factors.push(vec![a]),
            Some(g) => match seen_group.get(&g) {
                Some(&f) => factors[f].push(a),
                None => {
                    seen_group.insert(g, factors.len());
                    factors.push(vec![a]);
                }
            },
        }
    }
    // expand per method (one pseudo-method, resolved from the case, for a static case)
    let mut jobs: Vec<Job> = Vec::new();
    let mut seen_ids: BTreeMap<String, usize> = BTreeMap::new();
    if static_case {
        methods.push(MethodEntry {
            name: String::new(),
            dt: Some(1.0),
            params: Mapping::new(),
            axes: Mapping::new(),
        });
    }
    for (mi, m) in methods.iter().enumerate() {
        let values_of =
            |a: usize| -> &Vec<Value> { overrides.get(mi).and_then(|o| o[a].as_ref()).unwrap_or(&axes[a].1) };
        let applies = |a: usize| match axes[a].2 {
            Target::Dt | Target::Case => true,
            Target::Method => method_keys.get(&m.name).is_some_and(|ks| ks.iter().any(|k| *k == axes[a].0)),
        };
        let my_factors: Vec<Vec<usize>> = factors
            .iter()
            .map(|f| f.iter().copied().filter(|&a| applies(a)).collect::<Vec<_>>())
            .filter(|f| !f.is_empty())
            .collect();
        let sizes: Vec<usize> = my_factors.iter().map(|f| values_of(f[0]).len()).collect();
        let total: usize = sizes.iter().product();
        for combo in 0..total {
            // mixed-radix digits, last factor fastest
            let mut digits = vec![0usize; sizes.len()];
            let mut rest = combo;
            for k in (0..sizes.len()).rev() {
                digits[k] = rest % sizes[k];
                rest /= sizes[k];
            }
            let mut case_params = raw.case.params.clone();
            let mut method_params = m.params.clone();
            let mut dt = m.dt.or_else(|| default_dt_tilde(&m.name));
            let mut axis_values = Vec::new();
            for (f, &d) in my_factors.iter().zip(&digits) {
                for &a in f {
                    let (name, _, target) = &axes[a];
                    let v = values_of(a)[d].clone();
                    match target {
                        Target::Dt => dt = v.as_f64(),
                        Target::Case => {
                            case_params.insert(name.clone().into(), v.clone());
                        }
                        Target::Method => {
                            method_params.insert(name.clone().into(), v.clone());
                        }
                    }
                    axis_values.push((name.clone(), v));
                }
            }
            let value_path = |name: &str| -> String {
                let a = axes.iter().position(|x| x.0 == name).unwrap();
                let f = my_factors.iter().position(|f| f.contains(&a)).unwrap();
                if overrides.get(mi).is_some_and(|o| o[a].is_some()) {
                    format!("methods[{mi}].axes.{name}[{}]", digits[f])
                } else {
                    format!("axes.{name}[{}]", digits[f])
                }
            };
            registry::prefer_wall_offset(&case_defaults, &mut case_params, &m.name);
            let case_resolved = registry::resolve_case(case_name, &case_params).map_err(|e| {
                let top = e.path.split(['.', '[']).next().unwrap_or("").to_string();
                let path = if axes.iter().any(|a| a.0 == top && a.2 == Target::Case) {
                    value_path(&top)
                } else {
                    join("case.params", &e.path)
                };
                cx.err_value(&path, improve_message(&e.message))
            })?;
            let method_resolved = if static_case {
                Ok(Mapping::new())
            } else {
                registry::resolve_method(&m.name, &method_params)
            };
            let method_resolved = method_resolved.map_err(|e| {
                let top = e.path.split(['.', '[']).next().unwrap_or("").to_string();
                let path = if axes.iter().any(|a| a.0 == top) { value_path(&top) } else { "methods".into() };
                cx.err_value(&path, improve_message(&e.message))
            })?;
            // the case must be able to build its geometry
            let case =
                registry::make_case(case_name, &case_resolved).map_err(|e| cx.err("case", e.message))?;
            if let Err(e) = case.validate() {
                // the path names the field, so an invalid parameter's message is its reason alone
                let msg = match &e {
                    crate::cases::CaseError::Invalid { reason, .. } => reason.clone(),
                    other => other.to_string(),
                };
                let field = match &e {
                    crate::cases::CaseError::NoLattice { .. } => "particles".to_string(),
                    crate::cases::CaseError::Invalid { field, .. } => field.clone(),
                };
                let path = if axes.iter().any(|a| a.0 == field) {
                    value_path(&field)
                } else {
                    format!("case.params.{field}")
                };
                return Err(cx.err_value(&path, msg));
            }
            // what the method needs of the case (ISPH_R: a neighbour radius that covers its stencil)
            if !static_case {
                registry::check_method_on_case(&m.name, &method_resolved, &case_resolved).map_err(|e| {
                    let fields: Vec<&str> = e.path.split(',').collect();
                    let path = if let Some(f) = fields.iter().find(|f| axes.iter().any(|a| a.0 == **f)) {
                        value_path(f)
                    } else if let Some(f) = fields.iter().find(|f| raw.case.params.contains_key(**f)) {
                        format!("case.params.{f}")
                    } else {
                        "methods".into()
                    };
                    cx.err_value(&path, e.message)
                })?;
            }
            let t_end = match (raw.t_end, case.duration()) {
                _ if static_case => 0.0,
                (Some(t), None) => t,
                (None, Some(d)) => d,
                (None, None) => return Err(cx.err("", "missing field `t_end`")),
                (Some(_), Some(_)) => {
                    return Err(cx.err(
                        "t_end",
                        format!(
                            "case `{case_name}` sets its own run length from its parameters (docs/experiments.md): remove `t_end`"
                        ),
                    ))
                }
            };
            if !static_case {
                for (k, &t) in raw.outputs.snapshots.iter().enumerate() {
                    if !(t >= 0.0 && t <= t_end) {
                        return Err(cx.err_value(
                            &format!("outputs.snapshots[{k}]"),
                            format!("must lie in [0, t_end = {t_end}], got {t}"),
                        ));
                    }
                }
            }
            let Some(dt) = dt else {
                return Err(cx.err(
                    &format!("methods"),
                    format!(
                        "method `{}` has no default time step: give `dt` in its entry or as an axis",
                        m.name
                    ),
                ));
            };
            // a static case names its jobs by what it evaluates (the patch test: the operator)
            let method_name = if static_case {
                case_resolved.get("operator").and_then(|v| v.as_str()).unwrap_or(case_name).to_string()
            } else {
                m.name.clone()
            };
            let mut job = Job {
                id: String::new(),
                index: 0,
                method: method_name,
                method_params: method_resolved,
                case: case_name.to_string(),
                case_params: case_resolved,
                dt_tilde: if static_case { 0.0 } else { dt },
                t_end,
                outputs: raw.outputs.clone(),
                axis_values,
                static_case,
            };
            job.id = format!("{}-{:012x}", job.method, fnv1a64(job.canonical().as_bytes()) >> 16);
            if seen_ids.contains_key(&job.id) {
                continue;
            }
            job.index = jobs.len();
            seen_ids.insert(job.id.clone(), job.index);
            jobs.push(job);
        }
    }
    // figures refer to known probes/metrics only at plot time; check parameter filters now
    for (k, f) in raw.figures.iter().enumerate() {
        let filter = match f {
            FigureSpec::TimeHistory { filter, .. }
            | FigureSpec::Convergence { filter, .. }
            | FigureSpec::ErrorVsCpu { filter, .. }
            | FigureSpec::MetricVsParameter { filter, .. }
            | FigureSpec::Histogram { filter, .. }
            | FigureSpec::LevelCrossing { filter, .. }
            | FigureSpec::CpuTable { filter, .. }
            | FigureSpec::PressureConvergence { filter, .. }
            | FigureSpec::Snapshot { filter, .. } => filter,
        };
        if let FigureSpec::TimeHistory { y_range: Some([lo, hi]), .. } = f {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(cx.err(
                    &format!("figures[{k}].y_range"),
                    format!("[{lo}, {hi}] is not a range: two finite numbers, low < high"),
                ));
            }
        }
        if let FigureSpec::CpuTable { relative_to: Some(m), .. } = f {
            if !jobs.iter().any(|j| &j.method == m) {
                return Err(cx.err(
                    &format!("figures[{k}].relative_to"),
                    format!("no job of method `{m}` in this experiment"),
                ));
            }
        }
        for key in filter.keys() {
            let key = key.as_str().unwrap_or("");
            let known = key == "method"
                || key == "dt"
                || case_keys.iter().any(|c| c == key)
                || method_keys.values().any(|ks| ks.iter().any(|c| c == key));
            if !known {
                return Err(
                    cx.err(&format!("figures[{k}].filter.{key}"), format!("unknown parameter `{key}`"))
                );
            }
        }
    }
    Ok(Experiment {
        name: raw.name,
        description: raw.description,
        source: text.to_string(),
        jobs,
        figures: raw.figures,
        axis_names: axes.iter().map(|a| a.0.clone()).collect(),
    })
}

fn join(a: &str, b: &str) -> String {
    match (a.is_empty(), b.is_empty()) {
        (_, true) => a.to_string(),
        (true, false) => b.to_string(),
        _ => format!("{a}.{b}"),
    }
}
