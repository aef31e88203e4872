//! `[objectives]` and `[table]`: what the decision stage minimises and how it picks.

use super::*;

use std::collections::BTreeMap;

/// `[objectives]` of a design study: `design` axes are hardware (one value for every window),
/// `calibration` axes are chosen per window (the slip); `window_weights` weigh the windows in a
/// design's scores (window order, default equal); `design_rule` picks the design.
#[derive(Clone, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct DesignSpec {
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub design: Vec<String>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub calibration: Vec<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window_weights: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design_rule: Option<DesignRule>,
    /// Upper limit on a design's worst-case N over the windows (`design_rule = "min_fuel"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design_nvh_max: Option<f64>,
}

/// How the design is chosen from the designs' front.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DesignRule {
    /// The knee of the front (weighted F, weighted N) over the feasible designs.
    Knee,
    /// Least weighted F subject to worst-case N ≤ `design_nvh_max`.
    MinFuel,
}

/// `[table] fill`: whether the QP fills the infeasible cells of the table.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fill {
    /// Infeasible cells are left out of the QP and stay empty.
    #[default]
    None,
    /// Infeasible cells enter the QP without a target and get the smoothest slip, flagged filled.
    Smooth,
}

impl Fill {
    pub fn is_none(&self) -> bool {
        *self == Fill::None
    }
}

/// `[table.smooth] axes."PATH"`: λ and rate limit along one axis of the table's grid.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct AxisSmoothing {
    pub lambda: Option<f64>,
    pub max_step: Option<f64>,
}

/// A list of swept paths (`[objectives] decision`, `design`, `calibration`).
fn swept_paths(cx: &Ctx, x: &Item, key: &str, axes: &[String]) -> Result<Vec<String>, GridError> {
    let DeValue::Array(a) = x.get_ref() else {
        return Err(expected(cx, x, key, "a list of swept parameter paths"));
    };
    let mut d = Vec::new();
    for p in a.iter() {
        let s = string(cx, p, key, "a swept parameter path")?;
        if !axes.iter().any(|ax| ax == s) {
            return Err(cx.err(
                p.span(),
                key.to_string(),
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
    Ok(d)
}

/// The metrics an objective or a table rule may name: the window metrics, the order levels of
/// the plan's `[sweep] orders` and, when the plan has a fuel map, the fuel metrics.
#[derive(Clone, Copy, Debug)]
pub(super) struct MetricNames {
    pub orders: crate::orders::OrderSet,
    pub has_fuel: bool,
}

impl MetricNames {
    /// Every name a plan with these orders may name (the fuel columns included).
    fn all(&self) -> Vec<String> {
        let mut v: Vec<String> = WindowMetrics::columns_names()
            .into_iter()
            .map(String::from)
            .collect();
        v.extend(crate::metrics_fuel::FUEL_COLUMNS.map(String::from));
        v.extend(self.orders.columns());
        v
    }

    /// `name` if it is one of [`Self::all`] and, for a fuel column, the plan has a fuel map.
    fn check(
        &self,
        cx: &Ctx,
        span: Range<usize>,
        key: &str,
        name: &str,
    ) -> Result<String, GridError> {
        let cols = self.all();
        if !cols.iter().any(|c| c == name) {
            return Err(cx.err(
                span,
                key,
                GridErrorKind::UnknownMetric {
                    name: name.into(),
                    suggestion: nearest(name, cols.iter().map(String::as_str)),
                    expected: cols.join(", "),
                },
            ));
        }
        if !self.has_fuel && crate::metrics_fuel::FUEL_COLUMNS.contains(&name) {
            return Err(cx.err(
                span,
                key,
                GridErrorKind::Invalid(format!(
                    "{name} is a fuel metric, and this grid has no fuel map: give `\"engine.fuel_map\" = {{ file = \"…\" }}` in [base] or the vehicle file (docs/model.md §5.1)"
                )),
            ));
        }
        Ok(name.to_string())
    }
}

fn metric_name(cx: &Ctx, v: &Item, key: &str, names: &MetricNames) -> Result<String, GridError> {
    let name = string(cx, v, key, "a metric name (a column of metrics.csv)")?;
    names.check(cx, v.span(), key, name)
}

pub(super) fn parse_objectives(
    cx: &Ctx,
    v: &Item,
    axes: &[String],
    names: &MetricNames,
) -> Result<ObjectivesSpec, GridError> {
    let t = table_of(
        cx,
        v,
        "[objectives]",
        "a table (minimise, decision, reference)",
    )?;
    let mut minimise = None;
    let mut decision = None;
    let mut reference = None;
    let mut design = DesignSpec::default();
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
                        .map(|m| metric_name(cx, m, &key, names))
                        .collect::<Result<Vec<_>, _>>()?,
                );
            }
            "decision" => decision = Some(swept_paths(cx, x, &key, axes)?),
            "design" => design.design = swept_paths(cx, x, &key, axes)?,
            "calibration" => design.calibration = swept_paths(cx, x, &key, axes)?,
            "window_weights" => {
                let DeValue::Array(a) = x.get_ref() else {
                    return Err(expected(cx, x, &key, "a list of weights, one per window"));
                };
                let mut w = Vec::new();
                for v in a.iter() {
                    let n = number(cx, v, &key)?;
                    if !(n.is_finite() && n >= 0.0) {
                        return Err(expected(cx, v, &key, "a weight >= 0"));
                    }
                    w.push(n);
                }
                if !w.iter().any(|&v| v > 0.0) {
                    return Err(expected(cx, x, &key, "at least one weight > 0"));
                }
                design.window_weights = Some(w);
            }
            "design_rule" => {
                design.design_rule = Some(match string(cx, x, &key, "\"knee\" or \"min_fuel\"")? {
                    "knee" => DesignRule::Knee,
                    "min_fuel" => DesignRule::MinFuel,
                    other => {
                        return Err(cx.err(
                            x.span(),
                            key,
                            GridErrorKind::UnknownValue {
                                what: "design rule".into(),
                                found: other.into(),
                                suggestion: nearest(other, ["knee", "min_fuel"].into_iter()),
                                expected: "\"knee\" or \"min_fuel\"".into(),
                            },
                        ))
                    }
                })
            }
            "design_nvh_max" => design.design_nvh_max = Some(number(cx, x, &key)?),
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
    if let Some(p) = design
        .design
        .iter()
        .find(|p| design.calibration.contains(p))
    {
        return Err(cx.err(
            v.span(),
            "[objectives] design",
            GridErrorKind::Invalid(format!(
                "{p} is both a design axis (one value for all windows) and a calibration axis (one per window)"
            )),
        ));
    }
    if design.design_rule == Some(DesignRule::MinFuel) && design.design_nvh_max.is_none() {
        return Err(cx.err(
            v.span(),
            "[objectives] design_rule",
            GridErrorKind::MissingKey {
                key: "design_nvh_max".into(),
                expected: "design_nvh_max = 0.07 (the limit on a design's worst-case N)".into(),
            },
        ));
    }
    // A design study's fronts are over the calibration axes (the design is fixed per front).
    let decision = decision.unwrap_or_else(|| {
        if design.calibration.is_empty() {
            axes.to_vec()
        } else {
            design.calibration.clone()
        }
    });
    Ok(ObjectivesSpec {
        minimise,
        decision,
        reference: reference.map(|(r, _)| r),
        design,
    })
}

pub(super) fn parse_table(cx: &Ctx, v: &Item, names: &MetricNames) -> Result<TableSpec, GridError> {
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
        fill: Fill::None,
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
            "minimise" | "minimize" => spec.minimise = Some(metric_name(cx, x, &key, names)?),
            "subject_to" => {
                let st = table_of(cx, x, &key, "a table metric = upper limit")?;
                for (mk, mv) in entries(st) {
                    let m = names.check(cx, mk.span(), &key, mk.get_ref())?;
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
                    axes: BTreeMap::new(),
                };
                for (sk, sv) in entries(st) {
                    let skey = format!("[table.smooth] {}", sk.get_ref());
                    if sk.get_ref().as_ref() == "axes" {
                        s.axes = parse_smooth_axes(cx, sv)?;
                        continue;
                    }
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
            "fill" => {
                spec.fill = match string(cx, x, &key, "\"smooth\" or \"none\"")? {
                    "smooth" => Fill::Smooth,
                    "none" => Fill::None,
                    other => {
                        return Err(cx.err(
                            x.span(),
                            key,
                            GridErrorKind::UnknownValue {
                                what: "fill".into(),
                                found: other.into(),
                                suggestion: nearest(other, ["smooth", "none"].into_iter()),
                                expected: "\"smooth\" or \"none\"".into(),
                            },
                        ))
                    }
                }
            }
            _ => return Err(unknown_key(cx, k, "[table]", TABLE_KEYS)),
        }
    }
    Ok(spec)
}

/// `[table.smooth] axes = { "PATH" = { lambda = …, max_step = … } }`.
fn parse_smooth_axes(cx: &Ctx, v: &Item) -> Result<BTreeMap<String, AxisSmoothing>, GridError> {
    let key = "[table.smooth] axes";
    let t = table_of(cx, v, key, "a table of axis path = { lambda, max_step }")?;
    let mut out = BTreeMap::new();
    for (ak, av) in entries(t) {
        let akey = format!("{key}.{}", ak.get_ref());
        let at = table_of(cx, av, &akey, "a table (lambda, max_step)")?;
        let mut a = AxisSmoothing::default();
        for (fk, fv) in entries(at) {
            let fkey = format!("{akey}.{}", fk.get_ref());
            let slot = match fk.get_ref().as_ref() {
                "lambda" => &mut a.lambda,
                "max_step" => &mut a.max_step,
                _ => return Err(unknown_key(cx, fk, &akey, &["lambda", "max_step"])),
            };
            let x = number(cx, fv, &fkey)?;
            if !(x.is_finite() && x >= 0.0) {
                return Err(expected(cx, fv, &fkey, "a finite number >= 0"));
            }
            *slot = Some(x);
        }
        out.insert(ak.get_ref().to_string(), a);
    }
    Ok(out)
}
