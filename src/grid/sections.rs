//! The `[sweep]` section and its scenario settings (`[sweep.steady]`, `[sweep.ramp]`,
//! `[sweep.tip_in]`).

use super::*;

pub(super) struct SweepSection {
    pub(super) name: String,
    pub(super) description: Option<String>,
    pub(super) scenario: Scenario,
    pub(super) step: StepSize,
    pub(super) backend: Backend,
    pub(super) batch: Option<usize>,
    /// `vehicle = "…"`: the parameter file as written and the span of its value.
    pub(super) vehicle: Option<(String, Range<usize>)>,
    /// `orders = [...]`: the engine orders analysed (default [`crate::orders::DEFAULT_ORDERS`]).
    pub(super) orders: crate::orders::OrderSet,
    /// `search = { … }` and its span (checked against the rest of the grid in `plan`).
    pub(super) search: Option<(SearchSpec, Range<usize>)>,
}

pub(super) fn parse_sweep(cx: &Ctx, v: &Item, stem: &str) -> Result<SweepSection, GridError> {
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
                expected: "scenario = \"steady\", \"ramp\" or \"tip_in\"".into(),
            },
        )
    })?;
    let sname = string(
        cx,
        scen,
        "[sweep] scenario",
        "\"steady\", \"ramp\" or \"tip_in\"",
    )?;
    let steady_t = t.get("steady");
    let ramp_t = t.get("ramp");
    let tip_in_t = t.get("tip_in");
    // A settings table of another scenario than the one named is a mistake, not something to ignore.
    for (table, name) in [(steady_t, "steady"), (ramp_t, "ramp"), (tip_in_t, "tip_in")] {
        if let (Some(x), true) = (table, name != sname && SCENARIOS[..3].contains(&sname)) {
            return Err(cx.err(
                x.span(),
                format!("[sweep.{name}]"),
                GridErrorKind::Invalid(format!(
                    "[sweep.{name}] settings are given but scenario = \"{sname}\"; expected [sweep.{sname}] (or scenario = \"{name}\")"
                )),
            ));
        }
    }
    let scenario = match sname {
        "steady" => {
            Scenario::Steady(match steady_t {
                Some(s) => parse_steady(cx, s)?,
                None => SteadySettings::default(),
            })
        }
        "ramp" => Scenario::Ramp(match ramp_t {
            Some(r) => parse_ramp(cx, r)?,
            None => RampSettings::default(),
        }),
        "tip_in" => Scenario::TipIn(match tip_in_t {
            Some(r) => parse_tip_in(cx, r)?,
            None => TipInSettings::default(),
        }),
        "jig" | "characteristic" => {
            return Err(cx.err(scen.span(), "[sweep] scenario", GridErrorKind::Unsupported(format!(
                "scenario \"{sname}\" exercises the converter alone and is not supported in grid files yet; use `sweep {sname}`, or scenario = \"steady\", \"ramp\" or \"tip_in\""
            ))))
        }
        other => {
            return Err(cx.err(scen.span(), "[sweep] scenario", GridErrorKind::UnknownValue {
                what: "scenario".into(),
                found: other.into(),
                suggestion: nearest(other, SCENARIOS[..3].iter().copied()),
                expected: "\"steady\", \"ramp\" or \"tip_in\"".into(),
            }))
        }
    };
    let step = match t.get("step") {
        None => StepSize::Default,
        Some(s) => match s.get_ref() {
            DeValue::String(x) if x.as_ref() == "auto" => StepSize::Auto,
            DeValue::Integer(_) | DeValue::Float(_) => {
                let what = format!(
                    "\"auto\" or a step in seconds within [{MIN_STEP_S:e}, {MAX_STEP_S:e}]"
                );
                let x = number(cx, s, "[sweep] step")
                    .map_err(|_| expected(cx, s, "[sweep] step", &what))?;
                if !(MIN_STEP_S..=MAX_STEP_S).contains(&x) {
                    return Err(expected(cx, s, "[sweep] step", &what));
                }
                StepSize::Fixed(x)
            }
            _ => {
                return Err(expected(
                    cx,
                    s,
                    "[sweep] step",
                    &format!(
                        "\"auto\" or a step in seconds within [{MIN_STEP_S:e}, {MAX_STEP_S:e}]"
                    ),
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
        None => None,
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
            Some(n as usize)
        }
    };
    let vehicle = match t.get("vehicle") {
        Some(v) => Some((
            string(
                cx,
                v,
                "[sweep] vehicle",
                "a path to a parameter file, relative to the grid file",
            )?
            .to_string(),
            v.span(),
        )),
        None => None,
    };
    let orders = match t.get("orders") {
        None => crate::orders::OrderSet::default(),
        Some(o) => parse_orders(cx, o)?,
    };
    let search = match t.get("search") {
        Some(s) => Some(parse_search(cx, s)?),
        None => None,
    };
    Ok(SweepSection {
        orders,
        search,
        vehicle,
        name,
        description,
        scenario,
        step,
        backend,
        batch,
    })
}

/// `[sweep] orders`: 1 to MAX_ORDERS distinct orders in (0, MAX_ORDER], multiples of ½.
fn parse_orders(cx: &Ctx, v: &Item) -> Result<crate::orders::OrderSet, GridError> {
    use crate::orders::{OrderSet, MAX_ORDER, MAX_ORDERS};
    let key = "[sweep] orders";
    let what = format!(
        "a list of 1 to {MAX_ORDERS} distinct engine orders within (0, {MAX_ORDER}], multiples of 0.5 (e.g. [1, 2, 4, 6])"
    );
    let DeValue::Array(a) = v.get_ref() else {
        return Err(expected(cx, v, key, &what));
    };
    let mut list = Vec::with_capacity(a.len());
    for x in a.iter() {
        let o = number(cx, x, key).map_err(|_| expected(cx, x, key, &what))?;
        // Each order on its own is checked here, so the error points at the bad one.
        if let Err(why) = OrderSet::new(&[o]) {
            return Err(cx.err(
                x.span(),
                key,
                GridErrorKind::Invalid(format!("{why}; expected {what}")),
            ));
        }
        list.push(o);
    }
    OrderSet::new(&list).map_err(|why| {
        cx.err(
            v.span(),
            key,
            GridErrorKind::Invalid(format!("{why}; expected {what}")),
        )
    })
}

pub(super) fn parse_steady(cx: &Ctx, v: &Item) -> Result<SteadySettings, GridError> {
    let t = table_of(
        cx,
        v,
        "[sweep.steady]",
        "a table (settle_s, window_revs, settle, settle_revs, settle_tol_*, start)",
    )?;
    let mut s = SteadySettings::default();
    let mut mode = None;
    let mut criteria = AdaptiveSettle::default();
    let mut given = Vec::new();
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
            "start" => s.start = parse_start(cx, x, &key)?,
            "settle" => match string(cx, x, &key, "\"fixed\" or \"adaptive\"")? {
                "fixed" => mode = Some((false, x.span())),
                "adaptive" => mode = Some((true, x.span())),
                _ => return Err(expected(cx, x, &key, "\"fixed\" or \"adaptive\"")),
            },
            // Adaptive settling's criteria (scenario::AdaptiveSettle, with its bounds).
            "settle_revs" => {
                let n = integer(cx, x, &key)?;
                let (lo, hi) = AdaptiveSettle::REVS;
                if !(lo as i64..=hi as i64).contains(&n) {
                    return Err(expected(
                        cx,
                        x,
                        &key,
                        "a whole number of revolutions within [1, 10000]",
                    ));
                }
                criteria.revs = n as u32;
                given.push(x.span());
            }
            "settle_tol_rpm" | "settle_tol_u" | "settle_tol_rel" => {
                let y = number(cx, x, &key)?;
                let (slot, (lo, hi), what) = match k.get_ref().as_ref() {
                    "settle_tol_rpm" => (
                        &mut criteria.tol_rpm,
                        AdaptiveSettle::TOL_RPM,
                        "a tolerance within [0, 100] rpm",
                    ),
                    "settle_tol_u" => (
                        &mut criteria.tol_u,
                        AdaptiveSettle::TOL_U,
                        "a tolerance within [0, 1]",
                    ),
                    _ => (
                        &mut criteria.tol_rel,
                        AdaptiveSettle::TOL_REL,
                        "a relative tolerance within [0, 1]",
                    ),
                };
                if !(lo..=hi).contains(&y) {
                    return Err(expected(cx, x, &key, what));
                }
                *slot = y;
                given.push(x.span());
            }
            _ => return Err(unknown_key(cx, k, "[sweep.steady]", STEADY_KEYS)),
        }
    }
    match mode {
        Some((true, _)) => s.adaptive = Some(criteria),
        _ => {
            if let Some(span) = given.first() {
                return Err(cx.err(span.clone(), "[sweep.steady]", GridErrorKind::Invalid(
                    "settle_revs and settle_tol_* are the criteria of adaptive settling; expected settle = \"adaptive\" beside them".into(),
                )));
            }
        }
    }
    Ok(s)
}

/// `start = "equilibrium" | "periodic"` (`model::periodic_start::Start`).
fn parse_start(
    cx: &Ctx,
    x: &Item,
    key: &str,
) -> Result<crate::model::periodic_start::Start, GridError> {
    use crate::model::periodic_start::Start;
    const WHAT: &str = "\"equilibrium\" or \"periodic\"";
    match string(cx, x, key, WHAT)? {
        "equilibrium" => Ok(Start::Equilibrium),
        "periodic" => Ok(Start::Periodic),
        _ => Err(expected(cx, x, key, WHAT)),
    }
}

pub(super) fn parse_ramp(cx: &Ctx, v: &Item) -> Result<RampSettings, GridError> {
    let t = table_of(
        cx,
        v,
        "[sweep.ramp]",
        "a table (from_rpm, to_rpm, duration_s, hold_s, window_rpm, start)",
    )?;
    let mut r = RampSettings::default();
    let mut spans: Vec<(String, Range<usize>)> = Vec::new();
    for (k, x) in entries(t) {
        let name = k.get_ref().as_ref();
        let key = format!("[sweep.ramp] {name}");
        if name == "start" {
            r.start = parse_start(cx, x, &key)?;
            continue;
        }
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

/// `[sweep.tip_in]`: the keys of [`TipInSettings`], each within its bound
/// ([`TipInSettings::BOUNDS`]), and the `before` window after the start (`window_s ≤ step_s`).
/// Every instance steps from its own `operating` load to `to_torque_nm` at its own speed.
pub(super) fn parse_tip_in(cx: &Ctx, v: &Item) -> Result<TipInSettings, GridError> {
    let t = table_of(
        cx,
        v,
        "[sweep.tip_in]",
        "a table (to_torque_nm, step_s, rise_s, after_s, window_s)",
    )?;
    let mut s = TipInSettings::default();
    let mut spans: Vec<(String, Range<usize>)> = Vec::new();
    for (k, x) in entries(t) {
        let name = k.get_ref().as_ref();
        let key = format!("[sweep.tip_in] {name}");
        let Some(&(_, lo, hi)) = TipInSettings::BOUNDS.iter().find(|b| b.0 == name) else {
            return Err(unknown_key(cx, k, "[sweep.tip_in]", TIP_IN_KEYS));
        };
        let y = number(cx, x, &key)?;
        if !(lo..=hi).contains(&y) {
            let unit = if name.ends_with("_nm") { "N m" } else { "s" };
            return Err(expected(
                cx,
                x,
                &key,
                &format!("a value within [{lo}, {hi}] {unit}"),
            ));
        }
        let slot = match name {
            "to_torque_nm" => &mut s.to_torque_nm,
            "step_s" => &mut s.step_s,
            "rise_s" => &mut s.rise_s,
            "after_s" => &mut s.after_s,
            _ => &mut s.window_s,
        };
        *slot = y;
        spans.push((name.to_string(), x.span()));
    }
    // The cross-check (window_s ≤ step_s), at the window's line if given, else the step's.
    if let Err(why) = s.validate() {
        let at = ["window_s", "step_s"]
            .iter()
            .find_map(|n| spans.iter().find(|(m, _)| m == n))
            .map_or(v.span(), |(_, sp)| sp.clone());
        return Err(cx.err(at, "[sweep.tip_in]", GridErrorKind::Invalid(why)));
    }
    Ok(s)
}

/// `[base]` entries as (dotted path, key, value); nested TOML tables extend the path.
/// A `[base]` entry: dotted path, the span of its key chain, its value.
pub(super) type BaseEntry<'t, 'i> = (String, Range<usize>, &'t Item<'i>);
