//! The columns of every CSV file in a results folder: name, unit, type and meaning, declared once.
//! The writers take their headers from here and `docs/results.md` lists the same (a unit test
//! checks that the two agree).
//!
//! metrics.csv is `id`, one column per swept parameter path (in the grid's axis order), then
//! [`METRICS_FRAME`] after the axes' and [`METRIC_COLUMNS`]; every metric column is a float in
//! every run, whatever the grid.

/// What a column holds, so that two runs' files concatenate with one dtype per column. The
/// Parquet type of each ([`super::parquet`]) follows from it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ColumnType {
    /// A number written by [`super::float_cell`]: always with a decimal point, empty when absent.
    Float,
    /// A whole number (counts, indices, ranks), never empty.
    Integer,
    /// `true`/`false`, empty when absent.
    Bool,
    /// Free text or a name.
    Text,
    /// A 64-bit instance id: 16 hex digits in CSV, an unsigned 64-bit integer in Parquet.
    Id,
}

/// One column of a CSV file of the results folder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Column {
    pub name: &'static str,
    /// SI or the unit in the name (`rpm`, `dB`, …); `1` for dimensionless, `-` for non-numbers.
    pub unit: &'static str,
    pub kind: ColumnType,
    pub meaning: &'static str,
}

const fn col(
    name: &'static str,
    unit: &'static str,
    kind: ColumnType,
    meaning: &'static str,
) -> Column {
    Column {
        name,
        unit,
        kind,
        meaning,
    }
}

use crate::orders::OrderSet;
use ColumnType::{Bool, Float, Id, Integer, Text};

/// metrics.csv before the swept axes.
pub const METRICS_ID: Column = col(
    "id",
    "-",
    Id,
    "the instance id: 16 hex digits of a 64-bit hash of its parameters, scenario and step",
);

/// metrics.csv between the swept axes and the metrics.
pub const METRICS_FRAME: [Column; 6] = [
    col("window", "-", Integer, "index of the measurement window (0 for a steady scenario, 0… for the ramp's engine-speed windows, 0 `before` and 1 `after` for a tip-in)"),
    col("window_lo_rpm", "rpm", Float, "lower engine-speed bound of a ramp window; empty for a steady scenario or a tip-in"),
    col("window_hi_rpm", "rpm", Float, "upper engine-speed bound of a ramp window; empty for a steady scenario or a tip-in"),
    col("settle_time_s", "s", Float, "steady: time of the revolution boundary the window starts at (the settling time); empty for a ramp or a window that never began"),
    col("settled", "-", Bool, "steady with settle = \"adaptive\": true when the instance settled before settle_s, false when it reached the bound unsettled (measured from there); empty for a fixed settle or a ramp"),
    col("status", "-", Text, "how the instance ended: completed, non_finite, step_limit or infeasible (the metrics of a window that did not close are empty)"),
];

/// The metric columns of metrics.csv, in the order of [`crate::metrics::METRIC_COLUMNS`]; all
/// floats (the count `revolutions` too, so that every metric has one dtype).
pub const METRIC_COLUMNS: [Column; 31] = [
    col("revolutions", "1", Float, "whole crank revolutions in the window (a count, written as a float)"),
    col("duration_s", "s", Float, "duration of the window"),
    col("mean_speed_rpm", "rpm", Float, "mean engine (pump) speed over the window"),
    col("fuel_index", "1", Float, "F = ∫T_eo ω_p dt / ∫T_ss ω_d dt, engine output energy over side-shaft energy (1 = lossless)"),
    col("loss_power_w", "W", Float, "mean driveline loss power P_eo − P_ss"),
    col("converter_loss_w", "W", Float, "mean converter dissipation |Q|·P_L"),
    col("nvh_index", "1", Float, "N = rms(α_d − ᾱ_d) / rms(α_p − ᾱ_p), differential over engine angular-acceleration fluctuation"),
    col("nvh_abs", "1", Float, "N_abs = rms(α_d − ᾱ_d) / α_ref, the differential's fluctuation over the reference acceleration"),
    col("alpha_engine_rms", "rad/s²", Float, "rms of the engine angular acceleration about its mean"),
    col("alpha_diff_rms", "rad/s²", Float, "rms of the differential angular acceleration about its mean"),
    col("level_engine_db", "dB re 1 deg/s", Float, "second-order speed fluctuation level at the engine"),
    col("level_input_db", "dB re 1 deg/s", Float, "second-order speed fluctuation level at the transmission input"),
    col("level_diff_db", "dB re 1 deg/s", Float, "second-order speed fluctuation level at the differential"),
    col("level_rim_db", "dB re 1 deg/s", Float, "second-order speed fluctuation level at the wheel rim"),
    col("isolation_input_db", "dB", Float, "isolation engine → transmission input: level_engine_db − level_input_db"),
    col("isolation_diff_db", "dB", Float, "isolation engine → differential: level_engine_db − level_diff_db"),
    col("isolation_rim_db", "dB", Float, "isolation engine → rim: level_engine_db − level_rim_db"),
    col("slip_mean_rpm", "rpm", Float, "mean converter slip ω_p − ω_t"),
    col("slip_req_rpm", "rpm", Float, "the slip setpoint of the window"),
    col("slip_err_mean_rpm", "rpm", Float, "per-revolution mean slip minus setpoint: mean over the window's revolutions"),
    col("slip_err_rms_rpm", "rpm", Float, "per-revolution mean slip minus setpoint: rms over the window's revolutions"),
    col("slip_err_max_rpm", "rpm", Float, "per-revolution mean slip minus setpoint: largest magnitude over the window's revolutions"),
    col("u_mean", "1", Float, "mean lock-up clutch command u ∈ [0, 1]"),
    col("engine_torque_mean", "N m", Float, "mean engine torque T_m"),
    col("pump_torque_mean", "N m", Float, "mean torque the pump takes from the engine rotor, −τ̄_p"),
    col("lockup_torque_mean", "N m", Float, "mean torque through the lock-up clutch"),
    col("stick_fraction", "1", Float, "fraction of steps with the lock-up clutch stuck"),
    col("stator_free_fraction", "1", Float, "fraction of steps with the stator freewheeling"),
    col("stage2_fraction", "1", Float, "fraction of steps with the damper's second stage engaged (|φ| > φ_1)"),
    col("end_stop_fraction", "1", Float, "fraction of steps with the damper on its hard stop (|φ| > φ_2)"),
    col("full_load_fraction", "1", Float, "fraction of steps with the governor clamped at the full-load curve (above 0: the engine could not hold its speed, the window is not at its operating point)"),
];

/// The fuel columns of metrics.csv, after [`METRIC_COLUMNS`], in the order of
/// [`crate::metrics_fuel::FUEL_COLUMNS`]: only in a run whose plan has a fuel map
/// (`engine.fuel_map`, [`crate::metrics_fuel::plan_has_fuel`]; a column that would be empty in
/// every row has no type a CSV reader could infer), empty where the module doc of
/// [`crate::metrics_fuel`] says a value is not defined.
pub const FUEL_COLUMNS: [Column; 6] = [
    col("bsfc_g_per_kwh", "g/kWh", Float, "brake-specific fuel consumption of the fuel map at the window's mean speed and mean engine torque (bilinear, held at the map's edges)"),
    col("fuel_rate_g_per_h", "g/h", Float, "fuel rate BSFC(n̄, T̄)·ω̄ T̄ at the window's mean speed and mean engine torque"),
    col("vehicle_speed_kmh", "km/h", Float, "mean vehicle speed, from the mean turbine speed through the ratios and the tyre law (periodic steady state)"),
    col("fuel_l_per_100km", "L/100 km", Float, "fuel per distance, fuel_rate_g_per_h / (ρ_f · v̄), ρ_f = engine.fuel_density_kg_per_m3"),
    col("fuel_extra_g_per_h", "g/h", Float, "fuel rate minus that of the locked clutch at the same vehicle speed and road (the locked equilibrium at the mean turbine speed); steady scenario only"),
    col("fuel_extra_l_per_100km", "L/100 km", Float, "fuel_extra_g_per_h per distance at the window's mean vehicle speed; steady scenario only"),
];

/// The transient columns of metrics.csv in a tip-in run (`scenario = "tip_in"`), after
/// [`METRIC_COLUMNS`] and the fuel columns, in the order of [`crate::metrics_tip_in::TipInMetrics::cells`]:
/// the instance's transient metrics ([`crate::metrics_tip_in`]), the same on its `before` (window 0)
/// and `after` (window 1) rows; empty when the instance did not complete.
pub const TIP_IN_COLUMNS: [Column; 7] = [
    col("transient_revolutions", "1", Float, "tip-in: revolutions between the step and the `after` window (a count, written as a float)"),
    col("slip_err_peak_rpm", "rpm", Float, "after the step, the per-revolution slip error (mean slip − mean setpoint) of largest magnitude, signed"),
    col("slip_min_rpm", "rpm", Float, "after the step, the smallest per-revolution mean slip"),
    col("stick_fraction_max", "1", Float, "after the step, the largest fraction of a revolution the clutch was stuck (1: locked in)"),
    col("speed_dev_max_rpm", "rpm", Float, "after the step, the largest |per-revolution mean engine speed − reference|"),
    col("recovered", "-", Bool, "whether the per-revolution slip error is back within 0.5 rpm for good (the `after` window included); false also when the `after` window was not reached"),
    col("recovery_s", "s", Float, "from the step to the end of the last revolution beyond 0.5 rpm (half a revolution's resolution); empty when not recovered"),
];

/// What a swept-axis column of metrics.csv holds: the parameter at its dotted path, in the unit of
/// the path's suffix (`_rpm`, `_deg`, …, else SI). Numbers are floats; booleans `true`/`false`;
/// text as given (commas, quotes and line breaks replaced by `_`); arrays `[a;b;…]` of floats.
pub const AXIS_MEANING: &str =
    "a swept parameter at its dotted path, in the unit its name ends with (else SI)";

/// The type of each column of a metrics.csv `header` (axes are [`ColumnType::Text`]: a grid may
/// sweep text, booleans and arrays).
pub fn metrics_types<S: AsRef<str>>(header: &[S]) -> Vec<ColumnType> {
    header
        .iter()
        .map(|h| declared_metrics_type(h.as_ref()).unwrap_or(Text))
        .collect()
}

/// The declared type of metrics.csv column `name`: the id, the frame, the metrics, the fuel
/// columns and the order levels; `None` for a swept axis (its values decide).
pub fn declared_metrics_type(name: &str) -> Option<ColumnType> {
    [METRICS_ID]
        .iter()
        .chain(METRICS_FRAME.iter())
        .chain(METRIC_COLUMNS.iter())
        .chain(FUEL_COLUMNS.iter())
        .chain(TIP_IN_COLUMNS.iter())
        .find(|c| c.name == name)
        .map(|c| c.kind)
        .or_else(|| OrderSet::parse_column(name).map(|_| Float))
}

/// Why `cell` is not a value of column type `kind` as this contract writes it (floats finite or
/// empty — [`super::float_cell`] never writes NaN or ±∞ —, integers never empty, booleans
/// `true`/`false`/empty); `None` when it is.
pub fn cell_problem(kind: ColumnType, cell: &str) -> Option<String> {
    match kind {
        Float if cell.is_empty() => None,
        Float => match cell.parse::<f64>() {
            Ok(x) if x.is_finite() => None,
            Ok(_) => Some(format!("`{cell}` is not a finite number")),
            Err(_) => Some(format!("`{cell}` is not a number")),
        },
        Integer => cell
            .parse::<i64>()
            .err()
            .map(|_| format!("`{cell}` is not a whole number")),
        Bool => (!matches!(cell, "" | "true" | "false"))
            .then(|| format!("`{cell}` is not true or false")),
        Id => (cell.len() != 16 || u64::from_str_radix(cell, 16).is_err())
            .then(|| format!("`{cell}` is not an instance id (16 hex digits)")),
        Text => None,
    }
}

/// The header of metrics.csv for a grid whose swept paths are `axes`.
pub fn metrics_header<S: AsRef<str>>(axes: &[S]) -> Vec<String> {
    let mut h = vec![METRICS_ID.name.to_string()];
    h.extend(axes.iter().map(|a| a.as_ref().to_string()));
    h.extend(METRICS_FRAME.iter().map(|c| c.name.to_string()));
    h.extend(METRIC_COLUMNS.iter().map(|c| c.name.to_string()));
    h
}

/// What an order-level column `level_<location>_o<k>_db` of metrics.csv holds (one per location and
/// listed order, after [`METRIC_COLUMNS`], [`order_columns`]).
pub const ORDER_LEVEL_MEANING: &str =
    "level of engine order k (`[sweep] orders`; `o1_5` is order 1.5) in the speed at the location, re 1 deg/s; order 2 equals the level_<location>_db column";

/// The order-level columns of metrics.csv for `orders`, in the row's order
/// ([`OrderSet::columns`], `WindowMetrics::order_levels_db`).
pub fn order_columns(orders: &OrderSet) -> Vec<FileColumn> {
    orders
        .columns()
        .into_iter()
        .map(|name| FileColumn {
            name,
            unit: "dB".into(),
            kind: Float,
            meaning: ORDER_LEVEL_MEANING.into(),
        })
        .collect()
}

/// pareto.csv of `sweep table`: one row per front point (ranks 1 and 2) and window. Its 4th and 5th
/// columns are named after the two objectives (default `fuel_index`, `nvh_index`); the decision
/// axes follow [`PARETO_IDS`].
pub const PARETO_LEAD: [Column; 3] = [
    col("window", "-", Text, "the window: `all`, or `name=value` of the grouping axes and the window index"),
    col("speed_rpm", "rpm", Float, "engine speed of the window (the swept operating speed or the ramp window's centre); empty if none"),
    col("rank", "1", Integer, "non-domination rank: 1 the Pareto front, 2 the next"),
];

/// The objective columns of pareto.csv (their names are the objectives').
pub const PARETO_OBJECTIVE_MEANING: &str =
    "the objective's value at the point (the metric of metrics.csv with that name)";

/// pareto.csv after the two objectives.
pub const PARETO_IDS: Column = col(
    "ids",
    "-",
    Text,
    "the ids of the metrics.csv rows at this point, `;`-separated (several when rows tie)",
);

/// slip_table.csv of `sweep table`: one row per window.
pub const SLIP_TABLE_COLUMNS: [Column; 14] = [
    col("window", "-", Text, "the window, as in pareto.csv"),
    col("speed_rpm", "rpm", Float, "engine speed of the window; empty if none"),
    col("points", "1", Integer, "completed rows (points) of the window"),
    col("raw_id", "-", Text, "id of the row the rule chose; empty when the window is infeasible"),
    col("raw_slip_rpm", "rpm", Float, "slip setpoint the rule chose on the front"),
    col("raw_F", "1", Float, "first objective (F) at the chosen point"),
    col("raw_N", "1", Float, "second objective (N) at the chosen point"),
    col("nvh_lower_bound_rpm", "rpm", Float, "least slip meeting the NVH limit on the window's slip line; empty without a limit"),
    col("smoothed_slip_rpm", "rpm", Float, "slip after the QP smoothing; empty when not smoothed"),
    col("smoothed_F", "1", Float, "F interpolated at the smoothed slip"),
    col("smoothed_N", "1", Float, "N interpolated at the smoothed slip"),
    col("smoothed_meets_limit", "-", Bool, "whether N at the smoothed slip meets the limit; empty without one"),
    col("active", "-", Text, "constraints active at the smoothed slip (`s_min`, `s_max`, `nvh`, `rate_up`, `rate_down`), `;`-separated"),
    col("infeasible", "-", Text, "why the rule selected nothing in this window; empty when feasible"),
];

/// closed_loop.csv of `sweep table --close-loop`: one row per variant and ramp window.
pub const CLOSED_LOOP_COLUMNS: [Column; 13] = [
    col(
        "variant",
        "-",
        Text,
        "what ran on the ramp: locked, constant slip, raw table, smoothed table (spaces as `_`)",
    ),
    col(
        "window_lo_rpm",
        "rpm",
        Float,
        "lower engine-speed bound of the ramp window",
    ),
    col(
        "window_hi_rpm",
        "rpm",
        Float,
        "upper engine-speed bound of the ramp window",
    ),
    col(
        "compared",
        "-",
        Bool,
        "whether the window is one the variants are compared over",
    ),
    col("mean_speed_rpm", "rpm", Float, "as in metrics.csv"),
    col("fuel_index", "1", Float, "as in metrics.csv"),
    col("nvh_index", "1", Float, "as in metrics.csv"),
    col("slip_mean_rpm", "rpm", Float, "as in metrics.csv"),
    col("slip_req_rpm", "rpm", Float, "as in metrics.csv"),
    col("slip_err_max_rpm", "rpm", Float, "as in metrics.csv"),
    col("u_mean", "1", Float, "as in metrics.csv"),
    col("engine_torque_mean", "N m", Float, "as in metrics.csv"),
    col(
        "duration_s",
        "s",
        Float,
        "as in metrics.csv: the time the window's revolutions took (the speed's rate along the ramp)",
    ),
];

/// closed_loop_tip_in.csv of `sweep table --close-loop`: one row per tip-in replay
/// (`decide::closed_loop_tip_in`; the transient metrics of `metrics_tip_in`).
pub const CLOSED_LOOP_TIP_IN_CSV: &str = "closed_loop_tip_in.csv";

/// The columns of [`CLOSED_LOOP_TIP_IN_CSV`].
pub const CLOSED_LOOP_TIP_IN_COLUMNS: [Column; 21] = [
    col(
        "variant",
        "-",
        Text,
        "the controller: locked, constant (slip), map (2-D) or table (1-D)",
    ),
    col("speed_rpm", "rpm", Float, "the governor's constant reference"),
    col("from_torque_nm", "N m", Float, "mean engine torque before the step (the equilibrium's)"),
    col("to_torque_nm", "N m", Float, "mean engine torque the load steps to"),
    col("status", "-", Text, "completed, another instance status, or not_run (no equilibrium at a torque)"),
    col("slip_req_before_rpm", "rpm", Float, "mean setpoint over the `before` window"),
    col("slip_mean_before_rpm", "rpm", Float, "mean slip ω_p − ω_t over the `before` window"),
    col("engine_torque_before_nm", "N m", Float, "mean engine torque over the `before` window"),
    col("fuel_index_before", "1", Float, "F over the `before` window"),
    col("nvh_index_before", "1", Float, "N over the `before` window"),
    col("slip_req_after_rpm", "rpm", Float, "mean setpoint over the `after` window"),
    col("slip_mean_after_rpm", "rpm", Float, "mean slip over the `after` window"),
    col("engine_torque_after_nm", "N m", Float, "mean engine torque over the `after` window"),
    col("fuel_index_after", "1", Float, "F over the `after` window"),
    col("nvh_index_after", "1", Float, "N over the `after` window"),
    col(
        "slip_err_peak_rpm",
        "rpm",
        Float,
        "after the step, the per-revolution slip error (mean slip − mean setpoint) of largest magnitude, signed",
    ),
    col("slip_min_rpm", "rpm", Float, "after the step, the smallest per-revolution mean slip"),
    col(
        "stick_fraction_max",
        "1",
        Float,
        "after the step, the largest fraction of a revolution the clutch was stuck (1: locked in)",
    ),
    col(
        "speed_dev_max_rpm",
        "rpm",
        Float,
        "after the step, the largest |per-revolution mean engine speed − reference|",
    ),
    col(
        "recovered",
        "-",
        Bool,
        "whether the per-revolution slip error is back within 0.5 rpm for good (the `after` window included)",
    ),
    col(
        "recovery_s",
        "s",
        Float,
        "from the step to the end of the last revolution beyond 0.5 rpm (half a revolution's resolution); empty when not recovered",
    ),
];

/// designs.csv of `sweep table` on a design study: one row per design.
pub const DESIGNS_CSV: &str = "designs.csv";

/// designs.csv before the design axes (one column each, named by its path, as in metrics.csv).
pub const DESIGNS_LEAD: [Column; 1] = [col(
    "design",
    "-",
    Text,
    "the design: `path=value` of every design axis, space-separated",
)];

/// designs.csv after the design axes.
pub const DESIGNS_COLUMNS: [Column; 8] = [
    col("feasible", "-", Bool, "whether the table rule selected a point in every window of weight > 0"),
    col("F_weighted", "1", Float, "first objective at each window's chosen point, weighted over the windows; empty when infeasible"),
    col("N_weighted", "1", Float, "second objective at each window's chosen point, weighted over the windows; empty when infeasible"),
    col("N_worst", "1", Float, "largest second objective over the windows of weight > 0; empty when infeasible"),
    col("on_front", "-", Bool, "on the Pareto front (F_weighted, N_weighted) of the feasible designs"),
    col("chosen", "-", Bool, "the design the rule chose (its calibration is slip_table.csv)"),
    col("failed_windows", "-", Text, "the windows where the table rule selected nothing, `;`-separated"),
    col("why", "-", Text, "why each failed window failed, `;`-separated in the same order"),
];

/// The columns of a designs.csv with `header`: the lead, the design axes (numbers, so floats as in
/// metrics.csv, with the parameter's unit and meaning), then the scores.
pub fn designs_columns<S: AsRef<str>>(header: &[S]) -> Vec<FileColumn> {
    header
        .iter()
        .map(|h| {
            let h = h.as_ref();
            DESIGNS_LEAD
                .iter()
                .chain(DESIGNS_COLUMNS.iter())
                .find(|c| c.name == h)
                .map_or_else(|| axis_column(h, []), FileColumn::from)
        })
        .collect()
}

/// A column of one file as written: a declared [`Column`], or one named at run time (a swept
/// axis, an objective of pareto.csv) with the unit and meaning of what it holds. Parquet files
/// carry these in their metadata.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct FileColumn {
    pub name: String,
    pub unit: String,
    #[serde(rename = "type")]
    pub kind: ColumnType,
    pub meaning: String,
}

impl From<&Column> for FileColumn {
    fn from(c: &Column) -> Self {
        Self {
            name: c.name.into(),
            unit: c.unit.into(),
            kind: c.kind,
            meaning: c.meaning.into(),
        }
    }
}

/// The column of swept path `path` whose values in the plan are `values`: a float column when
/// every value is a number (as every numeric parameter's is), booleans when all are, else text
/// (arrays, choices); unit and meaning from the parameter's declaration when it has one.
pub fn axis_column<'a>(
    path: &str,
    values: impl IntoIterator<Item = &'a serde_json::Value>,
) -> FileColumn {
    let values: Vec<&serde_json::Value> = values.into_iter().collect();
    let kind = if values.iter().all(|v| v.is_number()) {
        Float
    } else if values.iter().all(|v| v.is_boolean()) {
        Bool
    } else {
        Text
    };
    let declared = crate::model::params::DrivelineParams::listing()
        .into_iter()
        .find(|p| p.path == path);
    FileColumn {
        name: path.into(),
        unit: declared.as_ref().map_or("-", |p| p.unit).to_string(),
        kind,
        meaning: declared.map_or(AXIS_MEANING.to_string(), |p| p.meaning),
    }
}

/// The columns of metrics.csv (and metrics.parquet) for the swept axes `axes`, in the header's
/// order ([`metrics_header`]).
pub fn metrics_columns(axes: Vec<FileColumn>) -> Vec<FileColumn> {
    let mut c = vec![FileColumn::from(&METRICS_ID)];
    c.extend(axes);
    c.extend(METRICS_FRAME.iter().map(FileColumn::from));
    c.extend(METRIC_COLUMNS.iter().map(FileColumn::from));
    c
}

/// The columns of a pareto.csv with `header`: the lead, the two objectives (the metrics they
/// name, with their units), the ids, then the decision axes (floats, as in metrics.csv).
pub fn pareto_columns<S: AsRef<str>>(header: &[S]) -> Vec<FileColumn> {
    header
        .iter()
        .map(|h| {
            let h = h.as_ref();
            if let Some(c) = PARETO_LEAD
                .iter()
                .chain([&PARETO_IDS])
                .find(|c| c.name == h)
            {
                return FileColumn::from(c);
            }
            match METRIC_COLUMNS
                .iter()
                .chain(&FUEL_COLUMNS)
                .find(|c| c.name == h)
            {
                Some(m) => FileColumn {
                    meaning: format!("{PARETO_OBJECTIVE_MEANING}: {}", m.meaning),
                    ..FileColumn::from(m)
                },
                // A decision axis: numbers only (the fronts are taken over numeric axes).
                None => axis_column(h, []),
            }
        })
        .collect()
}

/// The names of `columns`.
pub fn names(columns: &[Column]) -> Vec<&'static str> {
    columns.iter().map(|c| c.name).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metric_schema_follows_the_measure_stage() {
        assert_eq!(
            names(&METRIC_COLUMNS),
            crate::metrics::METRIC_COLUMNS.to_vec()
        );
        assert!(METRIC_COLUMNS.iter().all(|c| c.kind == Float));
        assert_eq!(
            names(&FUEL_COLUMNS),
            crate::metrics_fuel::FUEL_COLUMNS.to_vec()
        );
    }

    #[test]
    fn docs_list_every_column_with_its_unit() {
        let doc = include_str!("../../docs/results.md");
        let all = [METRICS_ID]
            .iter()
            .chain(&METRICS_FRAME)
            .chain(&METRIC_COLUMNS)
            .chain(&FUEL_COLUMNS)
            .chain(&TIP_IN_COLUMNS)
            .chain(&PARETO_LEAD)
            .chain([&PARETO_IDS])
            .chain(&SLIP_TABLE_COLUMNS)
            .chain(&CLOSED_LOOP_COLUMNS)
            .chain(&CLOSED_LOOP_TIP_IN_COLUMNS)
            .chain(&DESIGNS_LEAD)
            .chain(&DESIGNS_COLUMNS);
        for c in all {
            let row = format!("| `{}` | {} |", c.name, c.unit);
            assert!(doc.contains(&row), "docs/results.md lacks the row `{row}`");
        }
    }
}
