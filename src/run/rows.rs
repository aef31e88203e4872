//! An instance's rows of metrics.csv: one per window, cells in the order of
//! [`crate::results::schema::metrics_header`], numbers by [`float_cell`].

use serde_json::Value as Json;

use crate::grid::SweepPlan;
use crate::metrics::{InstanceResult, METRIC_COLUMNS};
use crate::metrics_fuel::{instance_fuel, plan_has_fuel, FUEL_COLUMNS};
use crate::metrics_tip_in::TipInMetrics;
use crate::results::float_cell;
use crate::results::schema::{metrics_header, TIP_IN_COLUMNS};
use crate::scenario::Scenario;

/// The header of metrics.csv for `plan`.
pub fn header(plan: &SweepPlan) -> Vec<String> {
    let mut h = metrics_header(&plan.axes());
    if plan_has_fuel(plan) {
        h.extend(FUEL_COLUMNS.iter().map(|c| c.to_string()));
    }
    if is_tip_in(plan) {
        h.extend(TIP_IN_COLUMNS.iter().map(|c| c.name.to_string()));
    }
    h.extend(plan.orders.columns());
    h
}

/// Whether `plan`'s rows carry the transient columns ([`TIP_IN_COLUMNS`]).
pub fn is_tip_in(plan: &SweepPlan) -> bool {
    matches!(plan.scenario, Scenario::TipIn(_))
}

/// A swept value as a CSV cell: numbers as floats ([`float_cell`]), arrays `[a;b]`, text with
/// commas, quotes and line breaks replaced by `_` (so a cell never needs quoting).
pub fn axis_cell(v: &Json) -> String {
    match v {
        Json::Number(n) => n.as_f64().map(float_cell).unwrap_or_else(|| n.to_string()),
        Json::String(s) => s.replace([',', '\n', '\r', '"'], "_"),
        Json::Bool(b) => b.to_string(),
        Json::Null => String::new(),
        Json::Array(a) => format!(
            "[{}]",
            a.iter().map(axis_cell).collect::<Vec<_>>().join(";")
        ),
        Json::Object(_) => v.to_string().replace(',', ";"),
    }
}

/// 16 lowercase hex digits.
pub fn id_hex(id: u64) -> String {
    format!("{id:016x}")
}

/// The rows of instance `k` (id `id`) of `plan` with result `r`, one per window of `bounds` (rpm);
/// a window the instance did not close has empty metric cells. In a tip-in run every row also
/// carries the instance's transient metrics `tip_in` (empty cells for `None`).
pub fn instance_rows(
    plan: &SweepPlan,
    k: usize,
    id: u64,
    r: &InstanceResult,
    bounds: &[[f64; 2]],
    tip_in: Option<&TipInMetrics>,
) -> Vec<Vec<String>> {
    let tip_in_cells = is_tip_in(plan).then(|| TipInMetrics::cells(tip_in));
    // The instance's parameters are rebuilt only for a study with a fuel map.
    let with_fuel = plan_has_fuel(plan);
    let fuel = if with_fuel {
        plan.params(k)
            .map(|p| instance_fuel(&p, &plan.scenario, &r.windows))
            .unwrap_or_default()
    } else {
        Vec::new()
    };
    let mut prefix = vec![id_hex(id)];
    prefix.extend(plan.point(k).into_iter().map(axis_cell));
    bounds
        .iter()
        .enumerate()
        .map(|(w, b)| {
            let mut row = prefix.clone();
            row.extend([
                w.to_string(),
                float_cell(b[0]),
                float_cell(b[1]),
                r.settle.map_or(String::new(), |s| float_cell(s.time_s)),
                r.settle
                    .and_then(|s| s.settled)
                    .map_or(String::new(), |b| b.to_string()),
                r.status.label().to_string(),
            ]);
            // The fixed columns first (metrics, fuel), then the run's order levels.
            let window = r.windows.get(w).and_then(|m| m.as_ref());
            match window {
                Some(m) => row.extend(m.values().iter().map(|&v| float_cell(v))),
                None => row.extend(std::iter::repeat_n(String::new(), METRIC_COLUMNS.len())),
            }
            match fuel.get(w).and_then(|f| f.as_ref()) {
                _ if !with_fuel => {}
                Some(f) => row.extend(
                    f.values()
                        .iter()
                        .map(|v| v.map(float_cell).unwrap_or_default()),
                ),
                None => row.extend(std::iter::repeat_n(String::new(), FUEL_COLUMNS.len())),
            }
            if let Some(cells) = &tip_in_cells {
                row.extend(cells.iter().cloned());
            }
            match window {
                Some(m) => row.extend(m.order_levels_db.iter().map(|&v| float_cell(v))),
                None => row.extend(std::iter::repeat_n(
                    String::new(),
                    plan.orders.columns().len(),
                )),
            }
            row
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn axis_cells_are_floats_or_text() {
        assert_eq!(axis_cell(&json!(150.0)), "150.0");
        assert_eq!(
            axis_cell(&json!(150)),
            "150.0",
            "a whole number is still a float"
        );
        assert_eq!(axis_cell(&json!(0.1)), "0.1");
        assert_eq!(axis_cell(&json!("thesis")), "thesis");
        assert_eq!(axis_cell(&json!("a,b")), "a_b");
        assert_eq!(axis_cell(&json!([1.0, 2.5])), "[1.0;2.5]");
        assert_eq!(axis_cell(&json!(true)), "true");
    }
}
