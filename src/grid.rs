//! Grid files (issue 4): the text a study is written in, and the validated [`SweepPlan`] it becomes.
//!
//! ```toml
//! [sweep]
//! name = "quick"               # results/runs/<name>; default: the file's stem
//! scenario = "steady"          # or "ramp" ("jig" and "characteristic" are not grid scenarios yet)
//! step = 1e-4                  # seconds, or "auto" (MODEL 7); default 1e-4
//! backend = "auto"             # auto | gpu | cpu; `--backend` overrides it
//! batch = 256                  # instances per batch (and per durable journal append)
//! [sweep.steady]               # optional: settle_s (default 4), window_revs (default 40)
//! [sweep.ramp]                 # optional: from_rpm, to_rpm, duration_s, hold_s, window_rpm
//!
//! [base]                       # overrides of the defaults, by dotted parameter path
//! "operating.torque" = 150
//!
//! [axes]                       # swept parameters; the instances are their Cartesian product
//! "controller.slip_rpm" = [0, 10, 20, 30]           # explicit list
//! "operating.speed_rpm" = { linspace = [1000, 1500, 6] }
//! "damper.c1" = { range = [0.5, 2], step = 0.5 }     # lo, lo + step, …, ≤ hi
//! "damper.k_stop_nm_per_deg" = { logspace = [1e3, 1e5, 3] }  # end values, geometric spacing
//!
//! [[zip]]                      # a group of paths that vary together (one factor of the product)
//! "damper.phi1_deg" = [15.5, 12, 10]
//! "damper.phi2_deg" = [16.9, 16.9, 16.9]
//!
//! [objectives]                 # stored for the Pareto stage (MODEL 6)
//! minimise = ["fuel_index", "nvh_index"]
//! decision = ["controller.slip_rpm"]
//! [table]
//! rule = "min_subject_to"      # or "knee"
//! minimise = "fuel_index"
//! subject_to = { nvh_index = 0.04 }
//! ```
//!
//! Parsing works on toml's spanned document tree ([`toml::de::DeTable`]) rather than on a serde
//! mirror, because every error must name the file, line, column and key it is about, and suggest
//! the nearest valid key for a misspelling; serde's derive reports neither positions of semantic
//! errors nor suggestions. Parameter paths are checked against [`DrivelineParams`] itself
//! ([`DrivelineParams::set_path`] and [`DrivelineParams::validate`]), so the grid language never
//! keeps its own list of parameters.
//!
//! A plan never materialises its instances: instance `k` is a mixed-radix number over the factors
//! (first factor slowest), and its parameter set and id are computed on demand. Ids are 64-bit
//! FNV-1a hashes of the canonical JSON of the full resolved parameter set, the scenario and the
//! step, so they survive reordering of the grid file and partition shards deterministically.

// Errors carry their location and source snippet; they are built once per failed run, so their
// size does not matter.
#![allow(clippy::result_large_err)]

use std::ops::Range;
use std::path::Path;

use serde::Serialize;
use serde_json::Value as Json;
use toml::de::{DeString, DeTable, DeValue};
use toml::Spanned;

use crate::error::ParamError;
use crate::integrate::{Backend, StepSize};
use crate::metrics::WindowMetrics;
use crate::model::params::{nearest, DrivelineParams};
use crate::scenario::{RampSettings, Scenario, SteadySettings};

/// Most instances a grid may describe; a larger grid is refused before anything starts.
pub const MAX_INSTANCES: u128 = 100_000_000;
/// Most values one axis may generate (a `range`/`linspace`/`logspace`).
pub const MAX_AXIS_VALUES: usize = 1_000_000;
/// Most windows a ramp may define.
pub const MAX_RAMP_WINDOWS: usize = 10_000;
/// Step when `[sweep] step` is absent, s (MODEL 7: checked against 5e-5 s).
pub const DEFAULT_STEP_S: f64 = 1e-4;
/// Largest step accepted, s.
pub const MAX_STEP_S: f64 = 1e-2;
/// Default instances per batch.
pub const DEFAULT_BATCH: usize = 256;
/// Version of the canonical form hashed into instance ids; bump it to change the id scheme on purpose.
pub const ID_VERSION: u32 = 1;

const TOP_KEYS: &[&str] = &["sweep", "base", "axes", "zip", "objectives", "table"];
const SWEEP_KEYS: &[&str] = &[
    "name",
    "description",
    "scenario",
    "step",
    "backend",
    "batch",
    "steady",
    "ramp",
];
const STEADY_KEYS: &[&str] = &["settle_s", "window_revs"];
const RAMP_KEYS: &[&str] = &["from_rpm", "to_rpm", "duration_s", "hold_s", "window_rpm"];
const GENERATOR_KEYS: &[&str] = &["range", "step", "linspace", "logspace"];
const SCENARIOS: &[&str] = &["steady", "ramp", "jig", "characteristic"];
const BACKENDS: &[&str] = &["auto", "gpu", "cpu"];
const OBJECTIVE_KEYS: &[&str] = &["minimise", "minimize", "decision", "reference"];
const TABLE_KEYS: &[&str] = &["rule", "minimise", "minimize", "subject_to", "smooth"];
const TABLE_RULES: &[&str] = &["min_subject_to", "knee"];
const SMOOTH_KEYS: &[&str] = &["lambda", "s_min", "s_max", "max_step"];

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// A grid that cannot be used: where (file, 1-based line and column, key) and what.
#[derive(Debug, Clone, PartialEq)]
pub struct GridError {
    pub file: String,
    /// 1-based; 0 when the error has no position (an unreadable file).
    pub line: usize,
    /// 1-based, in characters.
    pub column: usize,
    /// The key the error is about, with its section: `[sweep] step`, `[axes] "controller.slip_rpm"`.
    pub key: String,
    pub kind: GridErrorKind,
    /// The source line and a caret underline (empty without a position).
    pub snippet: String,
}

impl std::fmt::Display for GridError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.line == 0 {
            return write!(f, "{}: {}", self.file, self.kind);
        }
        write!(f, "{}:{}:{}: ", self.file, self.line, self.column)?;
        if !self.key.is_empty() {
            write!(f, "{}: ", self.key)?;
        }
        write!(f, "{}", self.kind)?;
        if !self.snippet.is_empty() {
            write!(f, "\n{}", self.snippet)?;
        }
        Ok(())
    }
}

impl std::error::Error for GridError {}

fn did_you_mean(s: &Option<String>) -> String {
    s.as_ref()
        .map(|s| format!(" (did you mean `{s}`?)"))
        .unwrap_or_default()
}

/// What is wrong (the facts; [`GridError`] adds where).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridErrorKind {
    #[error("cannot read the grid file: {0}")]
    Io(String),
    #[error("TOML syntax error: {0}")]
    Syntax(String),
    #[error(
        "unknown key `{key}`{}; expected one of: {expected}",
        did_you_mean(suggestion)
    )]
    UnknownKey {
        key: String,
        suggestion: Option<String>,
        expected: String,
    },
    #[error("missing key `{key}`: expected {expected}")]
    MissingKey { key: String, expected: String },
    #[error("expected {expected}, found {found}")]
    Expected { expected: String, found: String },
    #[error(
        "unknown {what} `{found}`{}; expected {expected}",
        did_you_mean(suggestion)
    )]
    UnknownValue {
        what: String,
        found: String,
        suggestion: Option<String>,
        expected: String,
    },
    #[error("{0}")]
    Param(ParamError),
    #[error("axis `{0}` has no values; expected at least one")]
    EmptyAxis(String),
    #[error("`{path}` is already {first} (line {line}); a parameter may be swept only once, in [axes] or in one [[zip]] group, and not also set in [base]")]
    Duplicate {
        path: String,
        first: String,
        line: usize,
    },
    #[error("zip group: `{path}` has {len} values but `{first}` has {expected}; the paths of a zip group vary together and need equally many values")]
    ZipLength {
        path: String,
        len: usize,
        first: String,
        expected: usize,
    },
    #[error("`{path}` = {value} is given twice (entries {first} and {second}, counting from 1); a repeated value would run the same instance twice")]
    Repeated {
        path: String,
        value: String,
        first: usize,
        second: usize,
    },
    #[error("{0}")]
    Unsupported(String),
    #[error("{0}")]
    Invalid(String),
    #[error(
        "unknown metric `{name}`{}; expected a column of metrics.csv: {expected}",
        did_you_mean(suggestion)
    )]
    UnknownMetric {
        name: String,
        suggestion: Option<String>,
        expected: String,
    },
    #[error("the grid has {instances} instances ({factors}), more than the limit of {limit:e} (its ids alone would take ~{bytes}); coarsen an axis or split the study into several grids")]
    TooLarge {
        instances: String,
        factors: String,
        limit: f64,
        bytes: String,
    },
}

/// Line (1-based), column (1-based, characters) and the line's byte range for `offset`.
pub fn line_col(text: &str, offset: usize) -> (usize, usize, Range<usize>) {
    let mut off = offset.min(text.len());
    while !text.is_char_boundary(off) {
        off -= 1;
    }
    let start = text[..off].rfind('\n').map_or(0, |p| p + 1);
    let end = text[off..].find('\n').map_or(text.len(), |p| off + p);
    let line = text[..start].matches('\n').count() + 1;
    let column = text[start..off].chars().count() + 1;
    (line, column, start..end)
}

struct Ctx<'a> {
    file: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    fn err(&self, span: Range<usize>, key: impl Into<String>, kind: GridErrorKind) -> GridError {
        let (line, column, lr) = line_col(self.text, span.start);
        let src = self.text[lr.clone()].trim_end_matches('\r');
        let from = span.start.clamp(lr.start, lr.start + src.len());
        let to = span.end.clamp(from, lr.start + src.len());
        let carets = self
            .text
            .get(from..to)
            .map_or(0, |s| s.chars().count())
            .max(1);
        let num = line.to_string();
        let pad = " ".repeat(num.len());
        let snippet = format!(
            " {pad} |\n {num} | {src}\n {pad} | {}{}",
            " ".repeat(column - 1),
            "^".repeat(carets)
        );
        GridError {
            file: self.file.to_string(),
            line,
            column,
            key: key.into(),
            kind,
            snippet,
        }
    }

    fn syntax(&self, e: toml::de::Error) -> GridError {
        let span = e.span().unwrap_or(0..0);
        let key = key_on_line(self.text, span.start);
        self.err(span, key, GridErrorKind::Syntax(e.message().to_string()))
    }
}

/// The table header and key of the line holding `offset`, for errors raised by the TOML parser.
fn key_on_line(text: &str, offset: usize) -> String {
    let (_, _, lr) = line_col(text, offset);
    let header = text[..lr.start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .map(|l| l.split('#').next().unwrap_or(l).trim().to_string());
    let here = text[lr].trim();
    if here.starts_with('[') {
        return here.split('#').next().unwrap_or(here).trim().to_string();
    }
    let key = here
        .split_once('=')
        .map(|(k, _)| k.trim().to_string())
        .filter(|k| !k.is_empty());
    match (header, key) {
        (Some(h), Some(k)) => format!("{h} {k}"),
        (None, Some(k)) => k,
        (Some(h), None) => h,
        (None, None) => String::new(),
    }
}

// ---------------------------------------------------------------------------------------------
// The plan
// ---------------------------------------------------------------------------------------------

/// One factor of the Cartesian product: an `[axes]` entry (one path) or a `[[zip]]` group.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Factor {
    pub paths: Vec<String>,
    /// `rows[k][j]`: the value of `paths[j]` at step `k`, normalised to the parameter's JSON form.
    pub rows: Vec<Vec<Json>>,
    pub zip: bool,
}

/// `[objectives]`: what the Pareto stage minimises, over which axes (MODEL 6).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObjectivesSpec {
    /// Metric columns (of [`WindowMetrics::columns_names`]), all minimised.
    pub minimise: Vec<String>,
    /// Swept paths the fronts are taken over (default: every axis); the other axes group the fronts.
    pub decision: Vec<String>,
    /// Hypervolume reference point, one value per objective.
    pub reference: Option<Vec<f64>>,
}

/// `[table]` rule of the look-up table (MODEL 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TableRule {
    /// Minimise one metric subject to upper limits on others.
    MinSubjectTo,
    /// The knee of the front.
    Knee,
}

/// `[table.smooth]`: the QP smoothing settings (MODEL 6), stored for the smoothing stage.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SmoothSpec {
    pub lambda: Option<f64>,
    pub s_min: Option<f64>,
    pub s_max: Option<f64>,
    pub max_step: Option<f64>,
}

/// `[table]`: how the look-up table is read off the fronts.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TableSpec {
    pub rule: TableRule,
    /// The metric minimised (default: the first objective).
    pub minimise: Option<String>,
    /// `metric ≤ limit` constraints, in file order.
    pub subject_to: Vec<(String, f64)>,
    pub smooth: Option<SmoothSpec>,
}

/// A validated grid: scenario, step, backend, the resolved base parameters and the factors whose
/// product is the set of instances.
#[derive(Clone, Debug)]
pub struct SweepPlan {
    pub name: String,
    pub description: Option<String>,
    /// The grid file as named on the command line.
    pub file: String,
    /// The grid text as given.
    pub source: String,
    pub scenario: Scenario,
    pub step: StepSize,
    pub backend: Backend,
    pub batch_size: usize,
    /// Defaults with `[base]` applied.
    pub base: DrivelineParams,
    /// `[axes]` entries in file order, then `[[zip]]` groups in file order; the first varies slowest.
    pub factors: Vec<Factor>,
    pub objectives: Option<ObjectivesSpec>,
    pub table: Option<TableSpec>,
    base_tree: Json,
}

type Item<'i> = Spanned<DeValue<'i>>;
type Key<'i> = Spanned<DeString<'i>>;

fn kind_name(v: &DeValue) -> &'static str {
    match v {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a date-time",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

/// Entries in file order (the map itself is sorted by key).
fn entries<'t, 'i>(t: &'t DeTable<'i>) -> Vec<(&'t Key<'i>, &'t Item<'i>)> {
    let mut v: Vec<_> = t.iter().collect();
    v.sort_by_key(|(k, _)| k.span().start);
    v
}

fn quoted(path: &str) -> String {
    format!("\"{path}\"")
}

fn one_of(list: &[&str]) -> String {
    list.join(", ")
}

/// Shortest decimal that is the same f64 after removing binary noise beyond 13 significant digits
/// (so `0.1 * 3` is written `0.3`).
fn clean(x: f64) -> f64 {
    format!("{x:.12e}").parse().unwrap_or(x)
}

/// A parameter path set somewhere in the grid, for duplicate detection.
struct Claim {
    path: String,
    line: usize,
    what: String,
}

fn overlaps(a: &str, b: &str) -> bool {
    a == b
        || a.strip_prefix(b).is_some_and(|r| r.starts_with('.'))
        || b.strip_prefix(a).is_some_and(|r| r.starts_with('.'))
}

/// One swept path as written: where it is and its values (with their spans).
struct AxisEntry {
    path: String,
    key_span: Range<usize>,
    value_span: Range<usize>,
    values: SpannedValues,
    generated: bool,
}

impl SweepPlan {
    /// Reads and parses a grid file.
    pub fn load(path: &Path) -> Result<Self, GridError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| GridError {
            file: file.clone(),
            line: 0,
            column: 0,
            key: String::new(),
            kind: GridErrorKind::Io(e.to_string()),
            snippet: String::new(),
        })?;
        Self::parse(&text, &file)
    }

    /// Parses and validates grid text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, GridError> {
        let cx = Ctx { file, text };
        let root = DeTable::parse(text).map_err(|e| cx.syntax(e))?;
        let root = root.get_ref();
        for (k, _) in entries(root) {
            if !TOP_KEYS.contains(&k.get_ref().as_ref()) {
                return Err(unknown_key(&cx, k, "", TOP_KEYS));
            }
        }
        let stem = Path::new(file)
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let sweep = root.get("sweep").ok_or_else(|| {
            cx.err(
                0..0,
                "[sweep]",
                GridErrorKind::MissingKey {
                    key: "[sweep]".into(),
                    expected: "a [sweep] table with at least `scenario`".into(),
                },
            )
        })?;
        let sw = parse_sweep(&cx, sweep, &stem)?;

        // [base]
        let mut claims: Vec<Claim> = Vec::new();
        let mut base = DrivelineParams::default();
        let mut base_entries: Vec<(String, Range<usize>, Range<usize>)> = Vec::new();
        if let Some(b) = root.get("base") {
            let t = table_of(
                &cx,
                b,
                "[base]",
                "a table of parameter overrides (`\"path\" = value`)",
            )?;
            let mut flat = Vec::new();
            flatten_base(t, "", None, &mut flat);
            for (path, key_span, value) in flat {
                let key_name = format!("[base] {}", quoted(&path));
                let v = to_json(&cx, value, &key_name)?;
                base.set_path(&path, v)
                    .map_err(|e| param_err(&cx, &e, key_span.clone(), &key_name, value.span()))?;
                let line = line_col(text, key_span.start).0;
                claims.push(Claim {
                    path: path.clone(),
                    line,
                    what: "set in [base]".into(),
                });
                base_entries.push((path, key_span, value.span()));
            }
            if let Err(e) = base.validate() {
                let ep = err_path(&e);
                let at = base_entries.iter().rev().find(|(p, _, _)| overlaps(p, &ep));
                let (span, key) = match at {
                    Some((p, _, vs)) => (vs.clone(), format!("[base] {}", quoted(p))),
                    None => (b.span(), "[base]".into()),
                };
                return Err(cx.err(span, key, GridErrorKind::Param(e)));
            }
        }
        let base_tree = serde_json::to_value(&base).expect("parameters serialise");

        // [axes] and [[zip]]
        let mut factors: Vec<Factor> = Vec::new();
        let mut first_span: Option<Range<usize>> = None;
        if let Some(a) = root.get("axes") {
            first_span = Some(a.span());
            let t = table_of(
                &cx,
                a,
                "[axes]",
                "a table of swept parameters (`\"path\" = [values]`)",
            )?;
            let mut list = Vec::new();
            collect_axes(&cx, &base, t, "", None, "[axes]", &mut list)?;
            list.sort_by_key(|e| e.key_span.start);
            for e in list {
                claim(&cx, &mut claims, &e, "[axes]", "swept in [axes]")?;
                let values = normalise_axis(&cx, &base, &e, "[axes]")?;
                let rows: Vec<Vec<Json>> = values.into_iter().map(|v| vec![v]).collect();
                no_repeats(&cx, &rows, std::slice::from_ref(&e), "[axes]")?;
                factors.push(Factor {
                    paths: vec![e.path],
                    rows,
                    zip: false,
                });
            }
        }
        if let Some(z) = root.get("zip") {
            first_span.get_or_insert(z.span());
            let groups: Vec<&Item> =
                match z.get_ref() {
                    DeValue::Array(a) => a.iter().collect(),
                    other => return Err(cx.err(
                        z.span(),
                        "zip",
                        GridErrorKind::Expected {
                            expected:
                                "[[zip]] tables (an array of tables: paths → equal-length lists)"
                                    .into(),
                            found: kind_name(other).into(),
                        },
                    )),
                };
            for (g, item) in groups.iter().enumerate() {
                let section = format!("[[zip]] #{}", g + 1);
                let t = table_of(&cx, item, &section, "a table of paths → equal-length lists")?;
                let mut list = Vec::new();
                collect_axes(&cx, &base, t, "", None, &section, &mut list)?;
                list.sort_by_key(|e| e.key_span.start);
                if list.is_empty() {
                    return Err(cx.err(
                        item.span(),
                        section,
                        GridErrorKind::Invalid(
                            "empty zip group; expected at least one `\"path\" = [values]` entry"
                                .into(),
                        ),
                    ));
                }
                for e in &list {
                    claim(
                        &cx,
                        &mut claims,
                        e,
                        &section,
                        &format!("swept in zip group #{}", g + 1),
                    )?;
                }
                factors.push(zip_factor(&cx, &base, &list, &section)?);
            }
        }

        // Size check before anything is enumerated.
        let mut count: u128 = 1;
        for f in &factors {
            count = count.saturating_mul(f.rows.len() as u128);
        }
        if count > MAX_INSTANCES {
            let sizes: Vec<String> = factors
                .iter()
                .map(|f| format!("{} × {}", f.paths.join("+"), f.rows.len()))
                .collect();
            return Err(cx.err(
                first_span.unwrap_or(0..0),
                "[axes]",
                GridErrorKind::TooLarge {
                    instances: format!("{:.3e}", count as f64),
                    factors: sizes.join(", "),
                    limit: MAX_INSTANCES as f64,
                    bytes: human_bytes(count as f64 * 8.0),
                },
            ));
        }

        let axes: Vec<String> = factors
            .iter()
            .flat_map(|f| f.paths.iter().cloned())
            .collect();
        let objectives = match root.get("objectives") {
            Some(o) => Some(parse_objectives(&cx, o, &axes)?),
            None => None,
        };
        let table = match root.get("table") {
            Some(t) => Some(parse_table(&cx, t)?),
            None => None,
        };

        Ok(Self {
            name: sw.name,
            description: sw.description,
            file: file.to_string(),
            source: text.to_string(),
            scenario: sw.scenario,
            step: sw.step,
            backend: sw.backend,
            batch_size: sw.batch,
            base,
            factors,
            objectives,
            table,
            base_tree,
        })
    }

    /// Number of instances (≤ [`MAX_INSTANCES`]).
    pub fn len(&self) -> usize {
        self.factors.iter().map(|f| f.rows.len()).product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The swept paths in the order of the CSV columns.
    pub fn axes(&self) -> Vec<&str> {
        self.factors
            .iter()
            .flat_map(|f| f.paths.iter().map(String::as_str))
            .collect()
    }

    /// The defaults with `[base]` applied, as the JSON tree hashed into ids.
    pub fn base_tree(&self) -> &Json {
        &self.base_tree
    }

    /// Row of each factor for instance `index` (first factor slowest).
    pub fn digits(&self, mut index: usize) -> Vec<usize> {
        let mut d = vec![0; self.factors.len()];
        for (k, f) in self.factors.iter().enumerate().rev() {
            let n = f.rows.len();
            d[k] = index % n;
            index /= n;
        }
        d
    }

    /// The swept values of instance `index`, in the order of [`SweepPlan::axes`].
    pub fn point(&self, index: usize) -> Vec<&Json> {
        let d = self.digits(index);
        self.factors
            .iter()
            .zip(d)
            .flat_map(|(f, k)| f.rows[k].iter())
            .collect()
    }

    /// The full resolved parameter tree of instance `index` (canonical JSON form).
    pub fn tree(&self, index: usize) -> Json {
        let mut tree = self.base_tree.clone();
        for (path, v) in self.axes().into_iter().zip(self.point(index)) {
            if let Some(slot) = json_at_mut(&mut tree, path) {
                *slot = v.clone();
            }
        }
        tree
    }

    /// The parameters of instance `index`.
    pub fn params(&self, index: usize) -> Result<DrivelineParams, ParamError> {
        serde_json::from_value(self.tree(index)).map_err(|e| ParamError::Inconsistent {
            path: self.axes().join(", "),
            reason: format!("the swept values do not form a parameter set: {e}"),
        })
    }

    /// The canonical JSON hashed into the id of instance `index` at step `step_s`.
    pub fn canonical(&self, index: usize, step_s: f64) -> String {
        let doc = serde_json::json!({
            "id_version": ID_VERSION,
            "params": self.tree(index),
            "scenario": self.scenario,
            "step_s": step_s,
        });
        serde_json::to_string(&doc).expect("JSON serialises")
    }

    /// The id of instance `index`: FNV-1a 64 of [`SweepPlan::canonical`].
    pub fn id(&self, index: usize, step_s: f64) -> u64 {
        fnv1a64(self.canonical(index, step_s).as_bytes())
    }

    /// Ids of all instances, in plan order. Equal to [`SweepPlan::id`] for each index, but hashes a
    /// precomputed template (the canonical text with a hole per swept value), in parallel.
    pub fn ids(&self, step_s: f64) -> Vec<u64> {
        use rayon::prelude::*;
        let t = IdTemplate::new(self, step_s);
        (0..self.len())
            .into_par_iter()
            .map(|k| t.hash(&self.digits(k)))
            .collect()
    }

    /// Windows per instance (rows of metrics.csv per instance).
    pub fn window_bounds(&self) -> Vec<[f64; 2]> {
        match &self.scenario {
            Scenario::Ramp(r) => r.windows_rpm(),
            Scenario::Steady(_) => vec![[f64::NAN, f64::NAN]],
        }
    }

    /// The scenario's name.
    pub fn scenario_name(&self) -> &'static str {
        match self.scenario {
            Scenario::Steady(_) => "steady",
            Scenario::Ramp(_) => "ramp",
        }
    }
}

/// 64-bit FNV-1a (offset basis 0xcbf29ce484222325, prime 0x100000001b3).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h = Fnv::new();
    h.write(bytes);
    h.0
}

/// Streaming FNV-1a 64.
#[derive(Clone, Copy, Debug)]
pub struct Fnv(pub u64);

impl Fnv {
    pub fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    pub fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

impl Default for Fnv {
    fn default() -> Self {
        Self::new()
    }
}

/// The canonical text of an instance with a hole per swept value.
struct IdTemplate {
    /// `segments[i]` precedes hole `i`; the last segment follows the last hole.
    segments: Vec<String>,
    /// For hole `i`: (factor, position within the factor's row).
    holes: Vec<(usize, usize)>,
    /// `texts[f][k][j]`: JSON text of factor f, row k, path j.
    texts: Vec<Vec<Vec<String>>>,
}

impl IdTemplate {
    fn new(plan: &SweepPlan, step_s: f64) -> Self {
        let mut tree = plan.base_tree.clone();
        let mut markers = Vec::new();
        for (f, fac) in plan.factors.iter().enumerate() {
            for (j, path) in fac.paths.iter().enumerate() {
                let m = format!("\u{1}sweep-hole-{f}-{j}\u{1}");
                if let Some(slot) = json_at_mut(&mut tree, path) {
                    *slot = Json::String(m.clone());
                }
                markers.push((
                    serde_json::to_string(&Json::String(m)).expect("string"),
                    (f, j),
                ));
            }
        }
        let doc = serde_json::json!({ "id_version": ID_VERSION, "params": tree, "scenario": plan.scenario, "step_s": step_s });
        let mut rest = serde_json::to_string(&doc).expect("JSON serialises");
        // Cut the text at the markers, in the order they occur.
        let mut found: Vec<(usize, usize, (usize, usize))> = markers
            .iter()
            .filter_map(|(m, fj)| rest.find(m.as_str()).map(|p| (p, m.len(), *fj)))
            .collect();
        found.sort();
        let mut segments = Vec::new();
        let mut holes = Vec::new();
        let mut cut = 0;
        for (p, len, fj) in found {
            segments.push(rest[cut..p].to_string());
            holes.push(fj);
            cut = p + len;
        }
        segments.push(rest.split_off(cut));
        let texts = plan
            .factors
            .iter()
            .map(|f| {
                f.rows
                    .iter()
                    .map(|r| {
                        r.iter()
                            .map(|v| serde_json::to_string(v).expect("JSON"))
                            .collect()
                    })
                    .collect()
            })
            .collect();
        Self {
            segments,
            holes,
            texts,
        }
    }

    fn hash(&self, digits: &[usize]) -> u64 {
        let mut h = Fnv::new();
        for (seg, &(f, j)) in self.segments.iter().zip(&self.holes) {
            h.write(seg.as_bytes());
            h.write(self.texts[f][digits[f]][j].as_bytes());
        }
        h.write(self.segments.last().expect("one segment").as_bytes());
        h.0
    }
}

fn json_at_mut<'a>(tree: &'a mut Json, path: &str) -> Option<&'a mut Json> {
    let mut cur = tree;
    for seg in path.split('.') {
        cur = match cur {
            Json::Object(m) => m.get_mut(seg)?,
            Json::Array(a) => a.get_mut(seg.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(cur)
}

/// `1.5 GiB` etc.
pub fn human_bytes(b: f64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut x = b;
    let mut u = 0;
    while x >= 1024.0 && u + 1 < units.len() {
        x /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{x:.0} {}", units[u])
    } else {
        format!("{x:.1} {}", units[u])
    }
}

// ---------------------------------------------------------------------------------------------
// Sections
// ---------------------------------------------------------------------------------------------

fn unknown_key(cx: &Ctx, k: &Key, section: &str, allowed: &[&str]) -> GridError {
    let name = k.get_ref().to_string();
    let key = if section.is_empty() {
        name.clone()
    } else {
        format!("{section} {name}")
    };
    cx.err(
        k.span(),
        key,
        GridErrorKind::UnknownKey {
            suggestion: nearest(&name, allowed.iter().copied()),
            key: name,
            expected: one_of(allowed),
        },
    )
}

fn table_of<'t, 'i>(
    cx: &Ctx,
    v: &'t Item<'i>,
    key: &str,
    expected: &str,
) -> Result<&'t DeTable<'i>, GridError> {
    match v.get_ref() {
        DeValue::Table(t) => Ok(t),
        other => Err(cx.err(
            v.span(),
            key,
            GridErrorKind::Expected {
                expected: expected.into(),
                found: kind_name(other).into(),
            },
        )),
    }
}

fn expected(cx: &Ctx, v: &Item, key: &str, what: &str) -> GridError {
    cx.err(
        v.span(),
        key,
        GridErrorKind::Expected {
            expected: what.into(),
            found: describe(v),
        },
    )
}

/// `an integer (5)` / `a string ("x")`: the kind and, for scalars, the text.
fn describe(v: &Item) -> String {
    match v.get_ref() {
        DeValue::String(s) => format!("the string \"{s}\""),
        DeValue::Integer(i) => format!("the integer {i}"),
        DeValue::Float(f) => format!("the float {f}"),
        DeValue::Boolean(b) => format!("the boolean {b}"),
        other => kind_name(other).into(),
    }
}

fn number(cx: &Ctx, v: &Item, key: &str) -> Result<f64, GridError> {
    let x = match v.get_ref() {
        DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
            .ok()
            .map(|i| i as f64),
        DeValue::Float(f) => f.as_str().parse::<f64>().ok(),
        _ => return Err(expected(cx, v, key, "a number")),
    };
    match x {
        Some(x) if x.is_finite() => Ok(x),
        _ => Err(expected(cx, v, key, "a finite number")),
    }
}

fn integer(cx: &Ctx, v: &Item, key: &str) -> Result<i64, GridError> {
    match v.get_ref() {
        DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
            .map_err(|_| expected(cx, v, key, "an integer that fits 64 bits")),
        _ => Err(expected(cx, v, key, "an integer")),
    }
}

fn string<'t>(cx: &Ctx, v: &'t Item, key: &str, what: &str) -> Result<&'t str, GridError> {
    match v.get_ref() {
        DeValue::String(s) => Ok(s.as_ref()),
        _ => Err(expected(cx, v, key, what)),
    }
}

/// A TOML value as the JSON a parameter takes.
fn to_json(cx: &Ctx, v: &Item, key: &str) -> Result<Json, GridError> {
    Ok(match v.get_ref() {
        DeValue::String(s) => Json::String(s.to_string()),
        DeValue::Integer(_) => {
            let i = integer(cx, v, key)?;
            Json::from(i)
        }
        DeValue::Float(_) => Json::from(number(cx, v, key)?),
        DeValue::Boolean(b) => Json::Bool(*b),
        DeValue::Datetime(_) => {
            return Err(expected(cx, v, key, "a number, string, boolean or array"))
        }
        DeValue::Array(a) => Json::Array(
            a.iter()
                .map(|x| to_json(cx, x, key))
                .collect::<Result<_, _>>()?,
        ),
        DeValue::Table(t) => {
            let mut m = serde_json::Map::new();
            for (k, x) in entries(t) {
                m.insert(k.get_ref().to_string(), to_json(cx, x, key)?);
            }
            Json::Object(m)
        }
    })
}

/// The parameter path a [`ParamError`] is about.
fn err_path(e: &ParamError) -> String {
    match e {
        ParamError::OutOfRange { path, .. }
        | ParamError::UnknownPath { path, .. }
        | ParamError::WrongType { path, .. }
        | ParamError::Inconsistent { path, .. } => path.clone(),
    }
}

/// An unknown path points at the key; a bad value at the value.
fn param_err(
    cx: &Ctx,
    e: &ParamError,
    key_span: Range<usize>,
    key: &str,
    value_span: Range<usize>,
) -> GridError {
    let span = if matches!(e, ParamError::UnknownPath { .. }) {
        key_span
    } else {
        value_span
    };
    cx.err(span, key, GridErrorKind::Param(e.clone()))
}

struct SweepSection {
    name: String,
    description: Option<String>,
    scenario: Scenario,
    step: StepSize,
    backend: Backend,
    batch: usize,
}

fn parse_sweep(cx: &Ctx, v: &Item, stem: &str) -> Result<SweepSection, GridError> {
    let t = table_of(cx, v, "[sweep]", "a table")?;
    for (k, _) in entries(t) {
        if !SWEEP_KEYS.contains(&k.get_ref().as_ref()) {
            return Err(unknown_key(cx, k, "[sweep]", SWEEP_KEYS));
        }
    }
    let name = match t.get("name") {
        Some(n) => {
            let s = string(
                cx,
                n,
                "[sweep] name",
                "a string (the results folder's name)",
            )?;
            let ok = !s.is_empty()
                && !s.starts_with('.')
                && s.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c));
            if !ok {
                return Err(expected(
                    cx,
                    n,
                    "[sweep] name",
                    "a name of letters, digits, `-`, `_` and `.` (it names the results folder)",
                ));
            }
            s.to_string()
        }
        None => {
            let s: String = stem
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || "-_".contains(c) {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            if s.is_empty() {
                "sweep".into()
            } else {
                s
            }
        }
    };
    let description = match t.get("description") {
        Some(d) => Some(string(cx, d, "[sweep] description", "a string")?.to_string()),
        None => None,
    };
    let scen = t.get("scenario").ok_or_else(|| {
        cx.err(
            v.span(),
            "[sweep] scenario",
            GridErrorKind::MissingKey {
                key: "scenario".into(),
                expected: "scenario = \"steady\" or \"ramp\"".into(),
            },
        )
    })?;
    let sname = string(cx, scen, "[sweep] scenario", "\"steady\" or \"ramp\"")?;
    let steady_t = t.get("steady");
    let ramp_t = t.get("ramp");
    let scenario = match sname {
        "steady" => {
            if let Some(r) = ramp_t {
                return Err(cx.err(r.span(), "[sweep.ramp]", GridErrorKind::Invalid(
                    "[sweep.ramp] settings are given but scenario = \"steady\"; expected [sweep.steady] (or scenario = \"ramp\")".into(),
                )));
            }
            Scenario::Steady(match steady_t {
                Some(s) => parse_steady(cx, s)?,
                None => SteadySettings::default(),
            })
        }
        "ramp" => {
            if let Some(s) = steady_t {
                return Err(cx.err(s.span(), "[sweep.steady]", GridErrorKind::Invalid(
                    "[sweep.steady] settings are given but scenario = \"ramp\"; expected [sweep.ramp] (or scenario = \"steady\")".into(),
                )));
            }
            Scenario::Ramp(match ramp_t {
                Some(r) => parse_ramp(cx, r)?,
                None => RampSettings::default(),
            })
        }
        "jig" | "characteristic" => {
            return Err(cx.err(scen.span(), "[sweep] scenario", GridErrorKind::Unsupported(format!(
                "scenario \"{sname}\" exercises the converter alone and is not supported in grid files yet; use `sweep {sname}`, or scenario = \"steady\" or \"ramp\""
            ))))
        }
        other => {
            return Err(cx.err(scen.span(), "[sweep] scenario", GridErrorKind::UnknownValue {
                what: "scenario".into(),
                found: other.into(),
                suggestion: nearest(other, SCENARIOS[..2].iter().copied()),
                expected: "\"steady\" or \"ramp\"".into(),
            }))
        }
    };
    let step = match t.get("step") {
        None => StepSize::Fixed(DEFAULT_STEP_S),
        Some(s) => match s.get_ref() {
            DeValue::String(x) if x.as_ref() == "auto" => StepSize::Auto,
            DeValue::Integer(_) | DeValue::Float(_) => {
                let what = format!("\"auto\" or a step in seconds within (0, {MAX_STEP_S}]");
                let x = number(cx, s, "[sweep] step")
                    .map_err(|_| expected(cx, s, "[sweep] step", &what))?;
                if !(x > 0.0 && x <= MAX_STEP_S) {
                    return Err(expected(cx, s, "[sweep] step", &what));
                }
                StepSize::Fixed(x)
            }
            _ => {
                return Err(expected(
                    cx,
                    s,
                    "[sweep] step",
                    &format!("\"auto\" or a step in seconds within (0, {MAX_STEP_S}]"),
                ))
            }
        },
    };
    let backend = match t.get("backend") {
        None => Backend::Auto,
        Some(b) => {
            let s = string(cx, b, "[sweep] backend", "\"auto\", \"gpu\" or \"cpu\"")?;
            s.parse().map_err(|_| {
                cx.err(
                    b.span(),
                    "[sweep] backend",
                    GridErrorKind::UnknownValue {
                        what: "backend".into(),
                        found: s.into(),
                        suggestion: nearest(s, BACKENDS.iter().copied()),
                        expected: "\"auto\", \"gpu\" or \"cpu\"".into(),
                    },
                )
            })?
        }
    };
    let batch = match t.get("batch") {
        None => DEFAULT_BATCH,
        Some(b) => {
            let n = integer(cx, b, "[sweep] batch")?;
            if !(1..=1_000_000).contains(&n) {
                return Err(expected(
                    cx,
                    b,
                    "[sweep] batch",
                    "a batch size within [1, 1000000] instances",
                ));
            }
            n as usize
        }
    };
    Ok(SweepSection {
        name,
        description,
        scenario,
        step,
        backend,
        batch,
    })
}

fn parse_steady(cx: &Ctx, v: &Item) -> Result<SteadySettings, GridError> {
    let t = table_of(cx, v, "[sweep.steady]", "a table (settle_s, window_revs)")?;
    let mut s = SteadySettings::default();
    for (k, x) in entries(t) {
        let key = format!("[sweep.steady] {}", k.get_ref());
        match k.get_ref().as_ref() {
            "settle_s" => {
                let y = number(cx, x, &key)?;
                if !(0.0..=3600.0).contains(&y) {
                    return Err(expected(cx, x, &key, "a settling time within [0, 3600] s"));
                }
                s.settle_s = y;
            }
            "window_revs" => {
                let n = integer(cx, x, &key)?;
                if !(1..=1_000_000).contains(&n) {
                    return Err(expected(
                        cx,
                        x,
                        &key,
                        "a whole number of crank revolutions within [1, 1000000]",
                    ));
                }
                s.window_revs = n as u32;
            }
            _ => return Err(unknown_key(cx, k, "[sweep.steady]", STEADY_KEYS)),
        }
    }
    Ok(s)
}

fn parse_ramp(cx: &Ctx, v: &Item) -> Result<RampSettings, GridError> {
    let t = table_of(
        cx,
        v,
        "[sweep.ramp]",
        "a table (from_rpm, to_rpm, duration_s, hold_s, window_rpm)",
    )?;
    let mut r = RampSettings::default();
    let mut spans: Vec<(String, Range<usize>)> = Vec::new();
    for (k, x) in entries(t) {
        let name = k.get_ref().as_ref();
        let key = format!("[sweep.ramp] {name}");
        let slot = match name {
            "from_rpm" => &mut r.from_rpm,
            "to_rpm" => &mut r.to_rpm,
            "duration_s" => &mut r.duration_s,
            "hold_s" => &mut r.hold_s,
            "window_rpm" => &mut r.window_rpm,
            _ => return Err(unknown_key(cx, k, "[sweep.ramp]", RAMP_KEYS)),
        };
        *slot = number(cx, x, &key)?;
        spans.push((name.to_string(), x.span()));
    }
    let at = |name: &str| {
        spans
            .iter()
            .find(|(n, _)| *n == name)
            .map_or(v.span(), |(_, s)| s.clone())
    };
    let bad = |name: &str, what: String| {
        cx.err(
            at(name),
            format!("[sweep.ramp] {name}"),
            GridErrorKind::Invalid(what),
        )
    };
    if !(300.0..=7000.0).contains(&r.from_rpm) {
        return Err(bad(
            "from_rpm",
            format!("from_rpm = {} must be within [300, 7000] rpm", r.from_rpm),
        ));
    }
    if !(r.to_rpm > r.from_rpm && r.to_rpm <= 7000.0) {
        return Err(bad(
            "to_rpm",
            format!(
                "to_rpm = {} must be > from_rpm ({}) and ≤ 7000 rpm",
                r.to_rpm, r.from_rpm
            ),
        ));
    }
    if !(r.duration_s > 0.0 && r.duration_s <= 3600.0) {
        return Err(bad(
            "duration_s",
            format!("duration_s = {} must be within (0, 3600] s", r.duration_s),
        ));
    }
    if !(0.0..=3600.0).contains(&r.hold_s) {
        return Err(bad(
            "hold_s",
            format!("hold_s = {} must be within [0, 3600] s", r.hold_s),
        ));
    }
    if r.window_rpm <= 0.0 || (r.to_rpm - r.from_rpm) / r.window_rpm > MAX_RAMP_WINDOWS as f64 {
        return Err(bad(
            "window_rpm",
            format!(
                "window_rpm = {} must be > 0 and give at most {MAX_RAMP_WINDOWS} windows",
                r.window_rpm
            ),
        ));
    }
    Ok(r)
}

/// `[base]` entries as (dotted path, key, value); nested TOML tables extend the path.
/// A `[base]` entry: dotted path, the span of its key chain, its value.
type BaseEntry<'t, 'i> = (String, Range<usize>, &'t Item<'i>);

/// Each entry carries the span from the first key of its dotted chain to its own key.
fn flatten_base<'t, 'i>(
    t: &'t DeTable<'i>,
    prefix: &str,
    start: Option<usize>,
    out: &mut Vec<BaseEntry<'t, 'i>>,
) {
    for (k, v) in entries(t) {
        let path = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        let from = start.unwrap_or(k.span().start).min(k.span().start);
        match v.get_ref() {
            DeValue::Table(sub) => flatten_base(sub, &path, Some(from), out),
            _ => out.push((path, from..k.span().end, v)),
        }
    }
}

/// Whether `path` names a parameter that takes one value (not a table of parameters).
fn is_value_leaf(base: &DrivelineParams, path: &str) -> bool {
    match base.get_path(path) {
        Ok(Json::Object(_)) => false,
        Ok(Json::Array(a)) => !a.iter().any(Json::is_object),
        Ok(_) => true,
        Err(_) => false,
    }
}

/// Swept paths of an `[axes]` table or a `[[zip]]` group. A nested table extends the path unless it is
/// a generator (`{ linspace = … }`) or sits at a parameter that takes a value.
///
/// `start` is where the first key of a dotted chain begins (`controler` in `controler.slip_rpm`), so
/// an unknown path is underlined from there.
fn collect_axes(
    cx: &Ctx,
    base: &DrivelineParams,
    t: &DeTable,
    prefix: &str,
    start: Option<usize>,
    section: &str,
    out: &mut Vec<AxisEntry>,
) -> Result<(), GridError> {
    for (k, v) in entries(t) {
        let path = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        let from = start.unwrap_or(k.span().start).min(k.span().start);
        if let DeValue::Table(sub) = v.get_ref() {
            let generator = sub
                .iter()
                .any(|(gk, _)| GENERATOR_KEYS.contains(&gk.get_ref().as_ref()));
            if !generator && !is_value_leaf(base, &path) {
                collect_axes(cx, base, sub, &path, Some(from), section, out)?;
                continue;
            }
        }
        let key = format!("{section} {}", quoted(&path));
        if let Err(e) = base.get_path(&path) {
            return Err(cx.err(from..k.span().end, key, GridErrorKind::Param(e)));
        }
        let (values, generated) = axis_values(cx, v, &path, &key)?;
        out.push(AxisEntry {
            path,
            key_span: k.span(),
            value_span: v.span(),
            values,
            generated,
        });
    }
    Ok(())
}

const AXIS_FORMS: &str = "a list of values, { range = [lo, hi], step = s }, { linspace = [lo, hi, n] } or { logspace = [lo, hi, n] } (to fix a parameter at one value, set it in [base])";

/// Values of an axis, each with the span to blame for it.
type SpannedValues = Vec<(Json, Range<usize>)>;

/// The values an axis spec stands for, and whether they were generated (`linspace` …).
fn axis_values(
    cx: &Ctx,
    v: &Item,
    path: &str,
    key: &str,
) -> Result<(SpannedValues, bool), GridError> {
    match v.get_ref() {
        DeValue::Array(a) => {
            if a.is_empty() {
                return Err(cx.err(v.span(), key, GridErrorKind::EmptyAxis(path.into())));
            }
            if a.len() > MAX_AXIS_VALUES {
                return Err(expected(
                    cx,
                    v,
                    key,
                    &format!("at most {MAX_AXIS_VALUES} values"),
                ));
            }
            let vals = a
                .iter()
                .map(|x| Ok((to_json(cx, x, key)?, x.span())))
                .collect::<Result<_, GridError>>()?;
            Ok((vals, false))
        }
        DeValue::Table(t) => {
            for (k, _) in entries(t) {
                if !GENERATOR_KEYS.contains(&k.get_ref().as_ref()) {
                    let name = k.get_ref().to_string();
                    return Err(cx.err(
                        k.span(),
                        key,
                        GridErrorKind::UnknownKey {
                            suggestion: nearest(&name, GENERATOR_KEYS.iter().copied()),
                            key: name,
                            expected: "range (with step), linspace, logspace".into(),
                        },
                    ));
                }
            }
            let forms: Vec<&str> = ["range", "linspace", "logspace"]
                .into_iter()
                .filter(|f| t.get(*f).is_some())
                .collect();
            if forms.len() != 1 {
                return Err(cx.err(
                    v.span(),
                    key,
                    GridErrorKind::Invalid(format!(
                        "an axis table needs exactly one of range, linspace, logspace; found {}",
                        if forms.is_empty() {
                            "none".to_string()
                        } else {
                            forms.join(" and ")
                        }
                    )),
                ));
            }
            let form = forms[0];
            let spec = t.get(form).expect("present");
            let step = t.get("step");
            if form != "range" {
                if let Some(s) = step {
                    return Err(cx.err(
                        s.span(),
                        key,
                        GridErrorKind::Invalid(format!(
                            "`step` belongs to `range`; {form} = [lo, hi, n] takes a count instead"
                        )),
                    ));
                }
            }
            let parts: Vec<&Item> = match spec.get_ref() {
                DeValue::Array(a) => a.iter().collect(),
                _ => Vec::new(),
            };
            let shape = if form == "range" {
                "[lo, hi]"
            } else {
                "[lo, hi, n]"
            };
            let want = if form == "range" { 2 } else { 3 };
            if parts.len() != want {
                return Err(expected(cx, spec, key, &format!("{form} = {shape}")));
            }
            let lo = number(cx, parts[0], key)?;
            let hi = number(cx, parts[1], key)?;
            let span = v.span();
            let too_many = |n: f64| {
                cx.err(
                    span.clone(),
                    key,
                    GridErrorKind::Invalid(format!(
                        "{form} would give {n:.3e} values; at most {MAX_AXIS_VALUES} per axis"
                    )),
                )
            };
            let values: Vec<f64> = match form {
                "range" => {
                    let s = step.ok_or_else(|| {
                        cx.err(
                            v.span(),
                            key,
                            GridErrorKind::MissingKey {
                                key: "step".into(),
                                expected: "range = [lo, hi], step = s (s > 0)".into(),
                            },
                        )
                    })?;
                    let st = number(cx, s, key)?;
                    if st <= 0.0 {
                        return Err(expected(cx, s, key, "a step > 0"));
                    }
                    if hi < lo {
                        return Err(cx.err(
                            spec.span(),
                            key,
                            GridErrorKind::Invalid(format!(
                                "range = [{lo}, {hi}]: expected lo ≤ hi"
                            )),
                        ));
                    }
                    let n = ((hi - lo) / st * (1.0 + 1e-12) + 1e-9).floor() + 1.0;
                    if n > MAX_AXIS_VALUES as f64 {
                        return Err(too_many(n));
                    }
                    (0..n as usize).map(|k| clean(lo + k as f64 * st)).collect()
                }
                _ => {
                    let n = integer(cx, parts[2], key)?;
                    if n < 1 {
                        return Err(expected(cx, parts[2], key, "a count n ≥ 1"));
                    }
                    if n as u64 > MAX_AXIS_VALUES as u64 {
                        return Err(too_many(n as f64));
                    }
                    let n = n as usize;
                    if form == "logspace" && !(lo > 0.0 && hi > 0.0) {
                        return Err(cx.err(spec.span(), key, GridErrorKind::Invalid(format!(
                            "logspace = [{lo}, {hi}, {n}]: the end values must be > 0 (they are values, not exponents)"
                        ))));
                    }
                    let d = (n.max(2) - 1) as f64;
                    (0..n)
                        .map(|k| {
                            let w = k as f64 / d;
                            if k + 1 == n && n > 1 {
                                hi
                            } else if form == "linspace" {
                                clean(lo + (hi - lo) * w)
                            } else {
                                clean((lo.ln() + (hi.ln() - lo.ln()) * w).exp())
                            }
                        })
                        .collect()
                }
            };
            Ok((
                values
                    .into_iter()
                    .map(|x| (Json::from(x), span.clone()))
                    .collect(),
                true,
            ))
        }
        _ => Err(expected(cx, v, key, AXIS_FORMS)),
    }
}

fn claim(
    cx: &Ctx,
    claims: &mut Vec<Claim>,
    e: &AxisEntry,
    section: &str,
    what: &str,
) -> Result<(), GridError> {
    for c in claims.iter() {
        let clash = if c.what.contains("[base]") {
            c.path == e.path
        } else {
            overlaps(&c.path, &e.path)
        };
        if clash {
            return Err(cx.err(
                e.key_span.clone(),
                format!("{section} {}", quoted(&e.path)),
                GridErrorKind::Duplicate {
                    path: e.path.clone(),
                    first: if c.path == e.path {
                        c.what.clone()
                    } else {
                        format!("{} as `{}`", c.what, c.path)
                    },
                    line: c.line,
                },
            ));
        }
    }
    claims.push(Claim {
        path: e.path.clone(),
        line: line_col(cx.text, e.key_span.start).0,
        what: what.into(),
    });
    Ok(())
}

/// Type-checks and range-checks every value of an `[axes]` entry; returns the normalised values.
fn normalise_axis(
    cx: &Ctx,
    base: &DrivelineParams,
    e: &AxisEntry,
    section: &str,
) -> Result<Vec<Json>, GridError> {
    let key = format!("{section} {}", quoted(&e.path));
    let check = |v: &Json, span: &Range<usize>| -> Result<Json, GridError> {
        let mut p = base.clone();
        p.set_path(&e.path, v.clone())
            .map_err(|err| param_err(cx, &err, e.key_span.clone(), &key, span.clone()))?;
        p.validate()
            .map_err(|err| cx.err(span.clone(), key.clone(), GridErrorKind::Param(err)))?;
        Ok(p.get_path(&e.path).expect("the path was just set"))
    };
    if e.generated && e.values.len() > 2 {
        // Generated values are numbers: the type check on the first and the bound checks at both
        // ends cover the rest (every bound of `validate` is an interval in one parameter).
        let first = check(&e.values[0].0, &e.values[0].1)?;
        if first == e.values[0].0 {
            let lo = e
                .values
                .iter()
                .map(|(v, _)| v.as_f64().unwrap_or(0.0))
                .fold(f64::INFINITY, f64::min);
            let hi = e
                .values
                .iter()
                .map(|(v, _)| v.as_f64().unwrap_or(0.0))
                .fold(f64::NEG_INFINITY, f64::max);
            check(&Json::from(lo), &e.value_span)?;
            check(&Json::from(hi), &e.value_span)?;
            return Ok(e.values.iter().map(|(v, _)| v.clone()).collect());
        }
    }
    e.values.iter().map(|(v, s)| check(v, s)).collect()
}

/// A `[[zip]]` group: equal lengths, and every row valid as a whole.
fn zip_factor(
    cx: &Ctx,
    base: &DrivelineParams,
    list: &[AxisEntry],
    section: &str,
) -> Result<Factor, GridError> {
    let n = list[0].values.len();
    for e in &list[1..] {
        if e.values.len() != n {
            return Err(cx.err(
                e.value_span.clone(),
                format!("{section} {}", quoted(&e.path)),
                GridErrorKind::ZipLength {
                    path: e.path.clone(),
                    len: e.values.len(),
                    first: list[0].path.clone(),
                    expected: n,
                },
            ));
        }
    }
    let mut rows = Vec::with_capacity(n);
    for k in 0..n {
        let mut p = base.clone();
        for e in list {
            let key = format!("{section} {}", quoted(&e.path));
            p.set_path(&e.path, e.values[k].0.clone()).map_err(|err| {
                param_err(cx, &err, e.key_span.clone(), &key, e.values[k].1.clone())
            })?;
        }
        if let Err(err) = p.validate() {
            let ep = err_path(&err);
            let e = list
                .iter()
                .find(|e| overlaps(&e.path, &ep))
                .unwrap_or(&list[0]);
            return Err(cx.err(
                e.values[k].1.clone(),
                format!("{section} {}", quoted(&e.path)),
                GridErrorKind::Param(err),
            ));
        }
        rows.push(
            list.iter()
                .map(|e| p.get_path(&e.path).expect("set above"))
                .collect(),
        );
    }
    no_repeats(cx, &rows, list, section)?;
    Ok(Factor {
        paths: list.iter().map(|e| e.path.clone()).collect(),
        rows,
        zip: true,
    })
}

/// Rejects a factor with two equal rows (they would be one instance twice, with one id).
fn no_repeats(
    cx: &Ctx,
    rows: &[Vec<Json>],
    list: &[AxisEntry],
    section: &str,
) -> Result<(), GridError> {
    let mut seen: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    for (k, r) in rows.iter().enumerate() {
        let text = serde_json::to_string(r).expect("JSON");
        if let Some(&first) = seen.get(&text) {
            let e = &list[0];
            let value = match r.as_slice() {
                [Json::Number(n)] => n.as_f64().map_or(n.to_string(), |x| x.to_string()),
                [v] => v.to_string(),
                _ => text.clone(),
            };
            let path = list
                .iter()
                .map(|e| e.path.as_str())
                .collect::<Vec<_>>()
                .join(" + ");
            return Err(cx.err(
                e.values[k].1.clone(),
                format!("{section} {}", quoted(&e.path)),
                GridErrorKind::Repeated {
                    path,
                    value,
                    first: first + 1,
                    second: k + 1,
                },
            ));
        }
        seen.insert(text, k);
    }
    Ok(())
}

fn metric_name(cx: &Ctx, v: &Item, key: &str) -> Result<String, GridError> {
    let name = string(cx, v, key, "a metric name (a column of metrics.csv)")?;
    let cols = WindowMetrics::columns_names();
    if cols.contains(&name) {
        Ok(name.to_string())
    } else {
        Err(cx.err(
            v.span(),
            key,
            GridErrorKind::UnknownMetric {
                name: name.into(),
                suggestion: nearest(name, cols.iter().copied()),
                expected: cols.join(", "),
            },
        ))
    }
}

fn parse_objectives(cx: &Ctx, v: &Item, axes: &[String]) -> Result<ObjectivesSpec, GridError> {
    let t = table_of(
        cx,
        v,
        "[objectives]",
        "a table (minimise, decision, reference)",
    )?;
    let mut minimise = None;
    let mut decision = None;
    let mut reference = None;
    for (k, x) in entries(t) {
        let key = format!("[objectives] {}", k.get_ref());
        match k.get_ref().as_ref() {
            "minimise" | "minimize" => {
                let DeValue::Array(a) = x.get_ref() else {
                    return Err(expected(cx, x, &key, "a list of metric names"));
                };
                if a.is_empty() {
                    return Err(expected(cx, x, &key, "at least one metric"));
                }
                minimise = Some(
                    a.iter()
                        .map(|m| metric_name(cx, m, &key))
                        .collect::<Result<Vec<_>, _>>()?,
                );
            }
            "decision" => {
                let DeValue::Array(a) = x.get_ref() else {
                    return Err(expected(cx, x, &key, "a list of swept parameter paths"));
                };
                let mut d = Vec::new();
                for p in a.iter() {
                    let s = string(cx, p, &key, "a swept parameter path")?;
                    if !axes.iter().any(|ax| ax == s) {
                        return Err(cx.err(
                            p.span(),
                            key.clone(),
                            GridErrorKind::UnknownValue {
                                what: "decision axis".into(),
                                found: s.into(),
                                suggestion: nearest(s, axes.iter().map(String::as_str)),
                                expected: if axes.is_empty() {
                                    "a swept path, but the grid sweeps nothing".into()
                                } else {
                                    format!("one of the swept paths: {}", axes.join(", "))
                                },
                            },
                        ));
                    }
                    d.push(s.to_string());
                }
                decision = Some(d);
            }
            "reference" => {
                let DeValue::Array(a) = x.get_ref() else {
                    return Err(expected(
                        cx,
                        x,
                        &key,
                        "a list of numbers (one per objective)",
                    ));
                };
                reference = Some((
                    a.iter()
                        .map(|r| number(cx, r, &key))
                        .collect::<Result<Vec<_>, _>>()?,
                    x.span(),
                ));
            }
            _ => return Err(unknown_key(cx, k, "[objectives]", OBJECTIVE_KEYS)),
        }
    }
    let minimise = minimise.ok_or_else(|| {
        cx.err(
            v.span(),
            "[objectives] minimise",
            GridErrorKind::MissingKey {
                key: "minimise".into(),
                expected: "minimise = [\"fuel_index\", \"nvh_index\"]".into(),
            },
        )
    })?;
    if let Some((r, span)) = &reference {
        if r.len() != minimise.len() {
            return Err(cx.err(
                span.clone(),
                "[objectives] reference",
                GridErrorKind::Invalid(format!(
                    "the reference point has {} values but there are {} objectives",
                    r.len(),
                    minimise.len()
                )),
            ));
        }
    }
    Ok(ObjectivesSpec {
        minimise,
        decision: decision.unwrap_or_else(|| axes.to_vec()),
        reference: reference.map(|(r, _)| r),
    })
}

fn parse_table(cx: &Ctx, v: &Item) -> Result<TableSpec, GridError> {
    let t = table_of(
        cx,
        v,
        "[table]",
        "a table (rule, minimise, subject_to, smooth)",
    )?;
    let mut spec = TableSpec {
        rule: TableRule::MinSubjectTo,
        minimise: None,
        subject_to: Vec::new(),
        smooth: None,
    };
    for (k, x) in entries(t) {
        let key = format!("[table] {}", k.get_ref());
        match k.get_ref().as_ref() {
            "rule" => {
                let s = string(cx, x, &key, "\"min_subject_to\" or \"knee\"")?;
                spec.rule = match s {
                    "min_subject_to" => TableRule::MinSubjectTo,
                    "knee" => TableRule::Knee,
                    other => {
                        return Err(cx.err(
                            x.span(),
                            key,
                            GridErrorKind::UnknownValue {
                                what: "table rule".into(),
                                found: other.into(),
                                suggestion: nearest(other, TABLE_RULES.iter().copied()),
                                expected: "\"min_subject_to\" or \"knee\"".into(),
                            },
                        ))
                    }
                };
            }
            "minimise" | "minimize" => spec.minimise = Some(metric_name(cx, x, &key)?),
            "subject_to" => {
                let st = table_of(cx, x, &key, "a table metric = upper limit")?;
                for (mk, mv) in entries(st) {
                    let m = mk.get_ref().to_string();
                    let cols = WindowMetrics::columns_names();
                    if !cols.contains(&m.as_str()) {
                        return Err(cx.err(
                            mk.span(),
                            key.clone(),
                            GridErrorKind::UnknownMetric {
                                suggestion: nearest(&m, cols.iter().copied()),
                                name: m,
                                expected: cols.join(", "),
                            },
                        ));
                    }
                    let limit = number(cx, mv, &format!("{key}.{m}"))?;
                    spec.subject_to.push((m, limit));
                }
            }
            "smooth" => {
                let st = table_of(cx, x, &key, "a table (lambda, s_min, s_max, max_step)")?;
                let mut s = SmoothSpec {
                    lambda: None,
                    s_min: None,
                    s_max: None,
                    max_step: None,
                };
                for (sk, sv) in entries(st) {
                    let skey = format!("[table.smooth] {}", sk.get_ref());
                    let slot = match sk.get_ref().as_ref() {
                        "lambda" => &mut s.lambda,
                        "s_min" => &mut s.s_min,
                        "s_max" => &mut s.s_max,
                        "max_step" => &mut s.max_step,
                        _ => return Err(unknown_key(cx, sk, "[table.smooth]", SMOOTH_KEYS)),
                    };
                    *slot = Some(number(cx, sv, &skey)?);
                }
                spec.smooth = Some(s);
            }
            _ => return Err(unknown_key(cx, k, "[table]", TABLE_KEYS)),
        }
    }
    Ok(spec)
}

#[cfg(test)]
mod tests {
    use super::*;

    const GRID: &str = r#"
[sweep]
name = "t"
scenario = "steady"
[base]
"operating.torque" = 150
[axes]
"operating.speed_rpm" = [1100, 1250]
controller.slip_rpm = { range = [0, 0.3], step = 0.1 }
[[zip]]
"damper.phi1_deg" = [15.5, 12]
"damper.phi2_deg" = [16.9, 14]
"#;

    #[test]
    fn product_order_and_values() {
        let p = SweepPlan::parse(GRID, "t.toml").unwrap();
        assert_eq!(
            p.axes(),
            [
                "operating.speed_rpm",
                "controller.slip_rpm",
                "damper.phi1_deg",
                "damper.phi2_deg"
            ]
        );
        assert_eq!(p.len(), 2 * 4 * 2);
        let slips: Vec<f64> = p.factors[1]
            .rows
            .iter()
            .map(|r| r[0].as_f64().unwrap())
            .collect();
        assert_eq!(slips, [0.0, 0.1, 0.2, 0.3]);
        // Last factor fastest.
        assert_eq!(p.point(1)[2], &Json::from(12.0));
        assert_eq!(p.point(2)[1], &Json::from(0.1));
        let q = p.params(15).unwrap();
        assert_eq!(
            (
                q.operating.speed_rpm,
                q.controller.slip_rpm,
                q.damper.phi2_deg
            ),
            (1250.0, 0.3, 14.0)
        );
    }

    #[test]
    fn template_ids_equal_direct_ids_and_the_tree_is_canonical() {
        let p = SweepPlan::parse(GRID, "t.toml").unwrap();
        let ids = p.ids(1e-4);
        for (k, id) in ids.iter().enumerate() {
            assert_eq!(*id, p.id(k, 1e-4));
            assert_eq!(
                serde_json::to_value(p.params(k).unwrap()).unwrap(),
                p.tree(k)
            );
        }
        let mut sorted = ids.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), ids.len());
        assert_ne!(p.id(0, 1e-4), p.id(0, 5e-5));
    }

    #[test]
    fn ids_do_not_depend_on_how_the_grid_is_written() {
        let a = SweepPlan::parse(
            "[sweep]\nscenario = \"steady\"\n[axes]\n\"controller.slip_rpm\" = [10, 20]\n",
            "a.toml",
        )
        .unwrap();
        let b = SweepPlan::parse("[sweep]\nscenario = \"steady\"\nname = \"b\"\n[base]\n\"damper.c1\" = 1\n[axes.controller]\nslip_rpm = { linspace = [10.0, 20.0, 2] }\n", "b.toml").unwrap();
        assert_eq!(a.ids(1e-4), b.ids(1e-4));
    }

    #[test]
    fn fnv_known_values() {
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x85944171f73967e8);
    }

    #[test]
    fn line_and_column() {
        let t = "ab\ncdé\nf";
        assert_eq!(line_col(t, 0).0, 1);
        let (l, c, _) = line_col(t, 4);
        assert_eq!((l, c), (2, 2));
        assert_eq!(line_col(t, 7).1, 4, "columns count characters, not bytes");
        let (l, c, _) = line_col(t, 8);
        assert_eq!((l, c), (3, 1));
    }

    fn err(text: &str) -> GridError {
        SweepPlan::parse(text, "g.toml").unwrap_err()
    }

    #[test]
    fn errors_name_line_column_key_and_suggest() {
        let e = err("[sweep]\nscenario = \"steady\"\n[axes]\n\"damper.ph1_deg\" = [1]\n");
        assert_eq!((e.line, e.column), (4, 1));
        assert!(
            e.to_string().contains("did you mean `damper.phi1_deg`"),
            "{e}"
        );
        let e = err("[sweep]\nscenaro = \"steady\"\n");
        assert_eq!((e.line, e.column), (2, 1));
        assert!(e.to_string().contains("did you mean `scenario`"), "{e}");
        let e = err("[sweep]\nscenario = \"steady\"\n[axes]\n\"damper.phi2_deg\" = [10, 95]\n");
        assert_eq!((e.line, e.column), (4, 26));
        assert!(e.to_string().contains("(0, 90)"), "{e}");
    }

    #[test]
    fn generated_axes_check_their_ends() {
        let e = err("[sweep]\nscenario = \"steady\"\n[axes]\n\"damper.phi2_deg\" = { linspace = [10, 95, 20] }\n");
        assert!(e.to_string().contains("(0, 90)"), "{e}");
        let e = err("[sweep]\nscenario = \"steady\"\n[axes]\n\"controller.law\" = { linspace = [1, 2, 3] }\n");
        assert!(
            matches!(e.kind, GridErrorKind::Param(ParamError::WrongType { .. })),
            "{e}"
        );
    }
}
