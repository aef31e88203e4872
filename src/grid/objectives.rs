//! `[objectives]` and `[table]`: what the decision stage minimises and how it picks.

use super::*;

pub(super) fn metric_name(cx: &Ctx, v: &Item, key: &str) -> Result<String, GridError> {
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

pub(super) fn parse_objectives(
    cx: &Ctx,
    v: &Item,
    axes: &[String],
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

pub(super) fn parse_table(cx: &Ctx, v: &Item) -> Result<TableSpec, GridError> {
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
