//! The validated plan: factors, objectives, table spec, and the parse of a whole grid file.

use super::*;

/// One factor of the Cartesian product: an `[axes]` entry (one path) or a `[[zip]]` group.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Factor {
    pub paths: Vec<String>,
    /// `rows[k][j]`: the value of `paths[j]` at step `k`, normalised to the parameter's JSON form.
    pub rows: Vec<Vec<Json>>,
    pub zip: bool,
}

/// `[objectives]`: what the Pareto stage minimises, over which axes (docs/model.md §6).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObjectivesSpec {
    /// Metric columns (of [`WindowMetrics::columns_names`]), all minimised.
    pub minimise: Vec<String>,
    /// Swept paths the fronts are taken over (default: every axis); the other axes group the fronts.
    pub decision: Vec<String>,
    /// Hypervolume reference point, one value per objective.
    pub reference: Option<Vec<f64>>,
    /// Design (hardware) and calibration (per window) axes, window weights and the design rule.
    pub design: DesignSpec,
}

/// `[table]` rule of the look-up table (docs/model.md §6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TableRule {
    /// Minimise one metric subject to upper limits on others.
    MinSubjectTo,
    /// The knee of the front.
    Knee,
}

/// `[table.smooth]`: the QP smoothing settings (docs/model.md §6), stored for the smoothing stage.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SmoothSpec {
    pub lambda: Option<f64>,
    pub s_min: Option<f64>,
    pub s_max: Option<f64>,
    pub max_step: Option<f64>,
    /// Per grid axis (path, or `window` for a ramp's windows): its own λ and rate limit.
    pub axes: std::collections::BTreeMap<String, AxisSmoothing>,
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
    /// Whether the QP fills infeasible cells (`fill = "smooth"`) or leaves them out.
    pub fill: Fill,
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
    /// `[sweep] batch`; `None`: sized for the backend (`run::batching`).
    pub batch_size: Option<usize>,
    /// `[sweep] orders`: the engine orders every instance analyses (one set per run: they are columns).
    pub orders: crate::orders::OrderSet,
    /// Defaults with the vehicle file and `[base]` applied.
    pub base: DrivelineParams,
    /// `[axes]` entries in file order, then `[[zip]]` groups in file order; the first varies slowest.
    pub factors: Vec<Factor>,
    pub objectives: Option<ObjectivesSpec>,
    pub table: Option<TableSpec>,
    /// `[sweep] search`: a built-in optimiser over the axes instead of their product.
    pub search: Option<SearchSpec>,
    /// The parameter file and maps the grid's values came from (none for a grid without them).
    pub inputs: Vec<InputFile>,
    pub(super) base_tree: Json,
}

pub(super) type Item<'i> = Spanned<DeValue<'i>>;
pub(super) type Key<'i> = Spanned<DeString<'i>>;

pub(super) fn kind_name(v: &DeValue) -> &'static str {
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
pub(super) fn entries<'t, 'i>(t: &'t DeTable<'i>) -> Vec<(&'t Key<'i>, &'t Item<'i>)> {
    let mut v: Vec<_> = t.iter().collect();
    v.sort_by_key(|(k, _)| k.span().start);
    v
}

pub(super) fn quoted(path: &str) -> String {
    format!("\"{path}\"")
}

pub(super) fn one_of(list: &[&str]) -> String {
    list.join(", ")
}

/// Reads a text file of at most `limit` bytes. Reads through `take`, so a device that never ends
/// (`/dev/zero`) is refused at the limit instead of filling memory. (A FIFO whose writer never
/// writes still blocks in `read`.)
pub(super) fn read_bounded(path: &Path, limit: u64) -> Result<String, String> {
    use std::io::Read;
    let f = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let mut bytes = Vec::new();
    f.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > limit {
        return Err(format!(
            "larger than {} (a grid is a short text file)",
            human_bytes(limit as f64)
        ));
    }
    String::from_utf8(bytes).map_err(|e| format!("not UTF-8 text ({e})"))
}

/// Shortest decimal that is the same f64 after removing binary noise beyond 13 significant digits
/// (so `0.1 * 3` is written `0.3`).
pub(super) fn clean(x: f64) -> f64 {
    let c: f64 = format!("{x:.12e}").parse().unwrap_or(x);
    // −0.0 and 0.0 are one value.
    if c == 0.0 {
        0.0
    } else {
        c
    }
}

/// A parameter path set somewhere in the grid, for duplicate detection.
pub(super) struct Claim {
    pub(super) path: String,
    pub(super) line: usize,
    pub(super) what: String,
}

pub(super) fn overlaps(a: &str, b: &str) -> bool {
    a == b
        || a.strip_prefix(b).is_some_and(|r| r.starts_with('.'))
        || b.strip_prefix(a).is_some_and(|r| r.starts_with('.'))
}

/// One swept path as written: where it is and its values (with their spans).
pub(super) struct AxisEntry {
    pub(super) path: String,
    pub(super) key_span: Range<usize>,
    pub(super) value_span: Range<usize>,
    pub(super) values: SpannedValues,
    pub(super) generated: bool,
}

impl SweepPlan {
    /// Reads and parses a grid file.
    pub fn load(path: &Path) -> Result<Self, GridError> {
        let file = path.display().to_string();
        let io = |what: String| GridError {
            file: file.clone(),
            line: 0,
            column: 0,
            key: String::new(),
            kind: GridErrorKind::Io(what),
            snippet: String::new(),
        };
        let text = read_bounded(path, MAX_GRID_BYTES).map_err(io)?;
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

        // The vehicle file, then [base] over it.
        let dir = Path::new(file).parent().unwrap_or(Path::new(""));
        let mut inputs: Vec<InputFile> = Vec::new();
        let mut base = DrivelineParams::default();
        if let Some((name, span)) = &sw.vehicle {
            let (line, column, _) = line_col(text, span.start);
            let vehicle = ParamFile::load_named(
                &joined(dir, name),
                format!("{file}:{line}:{column} [sweep] vehicle"),
                |kind| cx.err(span.clone(), "[sweep] vehicle", kind),
            )?;
            base = vehicle.params;
            inputs.extend(vehicle.inputs);
        }
        let mut claims: Vec<Claim> = Vec::new();
        if let Some(b) = root.get("base") {
            let t = table_of(
                &cx,
                b,
                "[base]",
                "a table of parameter overrides (`\"path\" = value`)",
            )?;
            let set = apply_overrides(&cx, t, "[base]", b.span(), dir, &mut base, &mut inputs)?;
            for (path, key_span) in set {
                claims.push(Claim {
                    path,
                    line: line_col(text, key_span.start).0,
                    what: "set in [base]".into(),
                });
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
        let names = MetricNames {
            orders: sw.orders,
            has_fuel: crate::metrics_fuel::has_fuel(&base, &axes),
        };
        // The Pareto and table stages choose among windows of the same kind (steady points, ramp
        // windows); a tip-in's rows are a `before` and an `after` window with the transient
        // metrics beside them, which those stages do not read (yet).
        if matches!(sw.scenario, Scenario::TipIn(_)) {
            for section in ["objectives", "table"] {
                if let Some(x) = root.get(section) {
                    return Err(cx.err(x.span(), format!("[{section}]"), GridErrorKind::Unsupported(format!(
                        "[{section}] is not supported with scenario = \"tip_in\" yet (the Pareto and table stages read steady or ramp windows, not the transient metrics); run the grid without it and filter metrics.csv on the tip-in columns (e.g. slip_min_rpm >= 5, then the least fuel_index where window = 1)"
                    ))));
                }
            }
        }
        let objectives = match root.get("objectives") {
            Some(o) => Some(parse_objectives(&cx, o, &axes, &names)?),
            None => None,
        };
        let table = match root.get("table") {
            Some(t) => Some(parse_table(&cx, t, &names)?),
            None => None,
        };
        if let Some((_, span)) = &sw.search {
            check_search(&cx, span, &sw.scenario, &factors, objectives.as_ref())?;
        }

        Ok(Self {
            name: sw.name,
            description: sw.description,
            file: file.to_string(),
            source: text.to_string(),
            scenario: sw.scenario,
            step: sw.step,
            backend: sw.backend,
            batch_size: sw.batch,
            orders: sw.orders,
            base,
            factors,
            objectives,
            table,
            search: sw.search.map(|(s, _)| s),
            inputs,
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
            // `before` (window 0) and `after` (window 1): time windows, no speed bounds.
            Scenario::TipIn(_) => vec![[f64::NAN, f64::NAN]; 2],
        }
    }

    /// The scenario's name.
    pub fn scenario_name(&self) -> &'static str {
        match self.scenario {
            Scenario::Steady(_) => "steady",
            Scenario::Ramp(_) => "ramp",
            Scenario::TipIn(_) => "tip_in",
        }
    }
}
