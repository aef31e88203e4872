//! Grid files (issue 4): the text a study is written in, and the validated [`SweepPlan`] it becomes.
//!
//! ```toml
//! [sweep]
//! name = "quick"               # results/runs/<name>; default: the file's stem
//! scenario = "steady"          # or "ramp", "tip_in" ("jig" and "characteristic" are not grid scenarios yet)
//! step = 1e-4                  # seconds, or "auto" (docs/model.md §7); default: the automatic rule
//! backend = "auto"             # auto | gpu | cpu; `--backend` overrides it
//! batch = 256                  # instances per batch; default: sized for the backend (run::batching)
//! vehicle = "../vehicles/x.toml" # a parameter file under [base] (relative to this file)
//! [sweep.steady]               # optional: settle_s (default 2), window_revs (default 40), start ("periodic")
//! [sweep.ramp]                 # optional: from_rpm, to_rpm, duration_s, hold_s, window_rpm
//! [sweep.tip_in]               # optional: to_torque_nm, step_s, rise_s, after_s, window_s
//!
//! [base]                       # overrides of the defaults (and the vehicle), by dotted path
//! "operating.torque" = 150
//! "engine.wot_torque" = { file = "../maps/wot.csv" }   # a curve from a CSV map (map_file)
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
//! [objectives]                 # stored for the Pareto stage (docs/model.md §6)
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
use crate::scenario::{AdaptiveSettle, RampSettings, Scenario, SteadySettings, TipInSettings};

/// Most instances a grid may describe; a larger grid is refused before anything starts.
mod axes;
mod diagnostics;
mod fields;
mod ids;
pub mod map_file;
mod objectives;
mod param_file;
mod plan;
mod search;
mod sections;
pub mod table_file;

pub use diagnostics::{line_col, GridError, GridErrorKind};
pub use ids::{fnv1a64, human_bytes, Fnv};
pub use objectives::{AxisSmoothing, DesignRule, DesignSpec, Fill};
pub use param_file::{changed_inputs, InputFile, ParamFile};
pub use plan::{Factor, ObjectivesSpec, SmoothSpec, SweepPlan, TableRule, TableSpec};
pub use search::{GeneKind, SearchSpec};
#[allow(unused_imports)]
use {
    axes::*, diagnostics::*, fields::*, ids::*, objectives::*, param_file::*, plan::*, search::*,
    sections::*,
};

pub const MAX_INSTANCES: u128 = 100_000_000;
/// Most values one axis may generate (a `range`/`linspace`/`logspace`).
pub const MAX_AXIS_VALUES: usize = 1_000_000;
/// Most windows a ramp may define.
pub const MAX_RAMP_WINDOWS: usize = 10_000;
/// Step when `[sweep] step` is absent and the automatic rule cannot be evaluated on the grid (no
/// feasible instance in its sample, or an instance it cannot linearise), s: the step every run used
/// by default before the automatic rule became the default (docs/model.md §7).
pub const FALLBACK_STEP_S: f64 = 1e-4;
/// Largest step accepted, s.
pub const MAX_STEP_S: f64 = 1e-2;
/// Smallest step accepted, s. The stiffest law of the model (the bare tanh clutch law) needs
/// ≈ 2e-6 s; a step twenty times smaller than that only makes a run that never ends (and on the
/// device, whose clock is f32, steps below ≈ 1e-6 s at t ≈ 20 s are lost in rounding anyway).
pub const MIN_STEP_S: f64 = 1e-7;
/// Largest grid file read, bytes (a grid is a short text; this only stops a runaway read).
pub const MAX_GRID_BYTES: u64 = 16 << 20;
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
    "vehicle",
    "steady",
    "ramp",
    "tip_in",
    "orders",
    "search",
];
const STEADY_KEYS: &[&str] = &[
    "settle_s",
    "window_revs",
    "settle",
    "settle_revs",
    "settle_tol_rpm",
    "settle_tol_u",
    "settle_tol_rel",
    "start",
];
const RAMP_KEYS: &[&str] = &[
    "from_rpm",
    "to_rpm",
    "duration_s",
    "hold_s",
    "window_rpm",
    "start",
];
const TIP_IN_KEYS: &[&str] = &["to_torque_nm", "step_s", "rise_s", "after_s", "window_s"];
const GENERATOR_KEYS: &[&str] = &["range", "step", "linspace", "logspace"];
const SCENARIOS: &[&str] = &["steady", "ramp", "tip_in", "jig", "characteristic"];
const BACKENDS: &[&str] = &["auto", "gpu", "cpu"];
const OBJECTIVE_KEYS: &[&str] = &[
    "minimise",
    "minimize",
    "decision",
    "reference",
    "design",
    "calibration",
    "window_weights",
    "design_rule",
    "design_nvh_max",
];
const TABLE_KEYS: &[&str] = &[
    "rule",
    "minimise",
    "minimize",
    "subject_to",
    "smooth",
    "fill",
];
const TABLE_RULES: &[&str] = &["min_subject_to", "knee"];
const SMOOTH_KEYS: &[&str] = &["lambda", "s_min", "s_max", "max_step", "axes"];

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

    /// `settle = "adaptive"` takes its criteria, bounded; the criteria alone (without it) and
    /// out-of-range values are errors naming the key; a fixed settle keeps the instance ids.
    #[test]
    fn adaptive_settling_is_opt_in_with_bounded_criteria() {
        let grid = |steady: &str| {
            format!("[sweep]\nscenario = \"steady\"\n[sweep.steady]\n{steady}\n[axes]\n\"controller.slip_rpm\" = [10, 20]\n")
        };
        let adaptive = |p: &SweepPlan| match &p.scenario {
            Scenario::Steady(s) => s.adaptive,
            _ => panic!("steady"),
        };
        let p =
            SweepPlan::parse(&grid("settle = \"adaptive\"\nsettle_revs = 5"), "t.toml").unwrap();
        assert_eq!(
            adaptive(&p),
            Some(AdaptiveSettle {
                revs: 5,
                ..Default::default()
            })
        );
        let fixed = SweepPlan::parse(&grid("settle = \"fixed\""), "t.toml").unwrap();
        let default_settle = format!(
            "settle_s = {}",
            crate::scenario::SteadySettings::DEFAULT_SETTLE_S
        );
        let plain = SweepPlan::parse(&grid(&default_settle), "t.toml").unwrap();
        assert_eq!(adaptive(&fixed), None);
        assert_eq!(fixed.ids(1e-4), plain.ids(1e-4));
        assert_ne!(p.ids(1e-4), plain.ids(1e-4));
        for (steady, needle) in [
            ("settle_tol_rpm = 0.2", "settle = \"adaptive\""),
            ("settle = \"adaptive\"\nsettle_revs = 0", "settle_revs"),
            (
                "settle = \"adaptive\"\nsettle_tol_rel = 2",
                "settle_tol_rel",
            ),
            ("settle = \"soon\"", "\"fixed\" or \"adaptive\""),
        ] {
            let e = SweepPlan::parse(&grid(steady), "t.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle) && e.contains("t.toml:"), "{steady}: {e}");
        }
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
