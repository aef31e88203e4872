//! An operating point the pulsed engine cannot hold: the governor at full load is flagged
//! (`full_load_fraction`), on the CPU and the device alike, reported by `sweep run` and left out of
//! the slip table (docs/model.md §5).
//!
//! At 1000 rpm and 160 N m the unpulsed equilibrium exists (its mean torque is below the full-load
//! curve), but the pulsed driveline needs a little more mean torque than the equilibrium: the
//! governor is clamped at T_wot and the engine lugs down slowly. At 150 N m the speed holds.

use sweep::integrate::cpu;
use sweep::integrate::gpu;
use sweep::metrics::{InstanceResult, WindowMetrics};
use sweep::model::engine::Engine;
use sweep::model::params::DrivelineParams;
use sweep::scenario::{Instance, Scenario, SteadySettings};

use std::path::{Path, PathBuf};

use crate::cases::{col, csv_rows, run_cpu, s, scratch_dir, sweep, text};
use crate::gpu_vs_cpu::context;

const DT: f64 = 1e-4;

/// A locked clutch at 1000 rpm and `torque_nm`, on the steady defaults.
fn at_1000_rpm(torque_nm: f64) -> Instance {
    let mut p = DrivelineParams::default();
    p.operating.speed_rpm = 1000.0;
    p.operating.torque = torque_nm;
    p.controller.slip_rpm = 0.0;
    Instance::prepare(&p, &Scenario::Steady(SteadySettings::default()))
        .expect("the unpulsed equilibrium exists at both torques")
}

/// `dir/lug.toml`: a steady grid at 160 N m over 1000 and 1100 rpm (full load at 1000 rpm, not at
/// 1100), with `sweep_extra` in `[sweep]` and `rest` after the speed axis (more axes, sections).
fn lug_grid(dir: &Path, sweep_extra: &str, rest: &str) -> PathBuf {
    let grid = dir.join("lug.toml");
    std::fs::write(
        &grid,
        format!(
            r#"[sweep]
name = "lug"
scenario = "steady"
{sweep_extra}

[base]
"operating.torque" = 160

[axes]
"operating.speed_rpm" = [1000, 1100]
{rest}"#
        ),
    )
    .unwrap();
    grid
}

fn window(r: &InstanceResult) -> &WindowMetrics {
    assert_eq!(r.status.label(), "completed", "{:?}", r.status);
    r.windows[0].as_ref().expect("window filled")
}

#[test]
fn a_load_the_pulsed_engine_cannot_hold_has_the_governor_at_full_load() {
    let insts = [at_1000_rpm(150.0), at_1000_rpm(160.0)];
    let cpu_results: Vec<InstanceResult> = insts
        .iter()
        .map(|i| cpu::run_instance::<f64>(i, DT, |_| {}))
        .collect();
    let (held, lugging) = (window(&cpu_results[0]), window(&cpu_results[1]));
    // The held point never reaches full load; its speed is within 2.5 rpm of the reference after
    // the 2 s settle (the slow governor–vehicle mode still closes the last rpm, measured 998.1).
    assert_eq!(held.full_load_fraction, 0.0);
    assert!(held.mean_speed_rpm > 997.5, "{}", held.mean_speed_rpm);
    // The lugging point is clamped in every step of its window, so its mean torque is the
    // full-load curve at its (lagged) speed: within 0.05 N m of T_wot at the window's mean speed
    // (the governor reads a speed lagged by 2τ_g, which moves T_wot by far less at ≈ 1.5 rpm/s).
    assert_eq!(lugging.full_load_fraction, 1.0);
    let engine = Engine::from_params(&DrivelineParams::default().engine);
    let wot = engine.wot(lugging.mean_speed_rpm * std::f64::consts::PI / 30.0);
    assert!(
        (lugging.engine_torque_mean - wot).abs() < 0.05,
        "mean torque {} vs T_wot {wot}",
        lugging.engine_torque_mean
    );
    assert!(
        lugging.mean_speed_rpm < 997.0,
        "the engine lugs down: {} rpm",
        lugging.mean_speed_rpm
    );
    // The device counts the same steps at full load (here all or none of them: exact).
    let Some(mut ctx) = context() else { return };
    let (g, _) = gpu::run(&mut ctx, &insts, DT).expect("GPU run");
    assert_eq!(window(&g[0]).full_load_fraction, 0.0);
    assert_eq!(window(&g[1]).full_load_fraction, 1.0);
}

#[test]
fn a_run_reports_full_load_rows_and_the_table_leaves_them_out() {
    let dir = scratch_dir("full-load", "run");
    let grid = lug_grid(
        &dir,
        "",
        r#""controller.slip_rpm" = [0, 20]

[table]
rule = "knee"
"#,
    );
    let out = dir.join("out");
    let o = run_cpu(&grid, &out, &[]);
    // Exit 0: every instance completed (the run's exit code counts statuses; a flagged row is a
    // completed one, reported by the warning; `sweep table` on the folder exits 2 for the
    // infeasible window).
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("warning: 2 rows (2 instances) had the governor at full load"),
        "{}",
        text(&o)
    );
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        summary.contains("2 rows (2 instances) had the governor at full load"),
        "{summary}"
    );
    let (h, rows) = csv_rows(&out.join("metrics.csv"));
    let (speed, fl) = (
        col(&h, "operating.speed_rpm"),
        col(&h, "full_load_fraction"),
    );
    for r in &rows {
        let at_full_load: f64 = r[fl].parse().unwrap();
        if r[speed].starts_with("1000") {
            assert!(at_full_load > 0.0, "{r:?}");
        } else {
            assert_eq!(at_full_load, 0.0, "{r:?}");
        }
    }
    let (h, rows) = csv_rows(&out.join("slip_table.csv"));
    let (points, why) = (col(&h, "points"), col(&h, "infeasible"));
    assert_eq!(rows.len(), 2, "{rows:?}");
    assert_eq!(rows[0][points], "0");
    assert!(
        rows[0][why].starts_with("the governor was at full load in all 2 rows"),
        "{:?}",
        rows[0]
    );
    assert_eq!(rows[1][points], "2");
    assert_eq!(rows[1][why], "");
    let t = sweep(&["table", s(&out)]);
    assert_eq!(t.status.code(), Some(2), "{}", text(&t));
}

/// A search scores a design at full load as one that did not complete (+∞, +∞): the 1000 rpm
/// window, where every design lugs at 160 N m, has no front; the 1100 rpm window has one, of
/// designs that are the exhaustive run's rows with the governor below full load.
#[test]
fn a_search_keeps_designs_at_full_load_off_its_front() {
    let dir = scratch_dir("full-load", "search");
    let grid = lug_grid(
        &dir,
        r#"search = { method = "nsga2", population = 4, generations = 2, seed = 7 }"#,
        r#""damper.k1_nm_per_deg" = [10, 20]
"controller.slip_rpm" = [0, 10, 20]

[objectives]
minimise = ["fuel_index", "nvh_index"]
decision = ["damper.k1_nm_per_deg", "controller.slip_rpm"]
"#,
    );
    let (searched, exhaustive) = (dir.join("search"), dir.join("grid"));
    for (out, extra) in [(&searched, &[][..]), (&exhaustive, &["--exhaustive"][..])] {
        let o = run_cpu(&grid, out, extra);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    }
    let (mh, mrows) = csv_rows(&exhaustive.join("metrics.csv"));
    let (m_speed, m_fl) = (
        col(&mh, "operating.speed_rpm"),
        col(&mh, "full_load_fraction"),
    );
    let lugging = |r: &Vec<String>| r[m_fl].parse::<f64>().unwrap() > 0.0;
    // The premise: every 1000 rpm row is at full load, no 1100 rpm row is.
    for r in &mrows {
        assert_eq!(lugging(r), r[m_speed].starts_with("1000"), "{r:?}");
    }
    let (fh, frows) = csv_rows(&searched.join("search/front.csv"));
    let speed = col(&fh, "operating.speed_rpm");
    assert!(
        frows.iter().all(|r| r[speed].starts_with("1100")),
        "a design at full load on the front: {frows:?}"
    );
    assert!(!frows.is_empty(), "the 1100 rpm window has a front");
    let keys = [
        "operating.speed_rpm",
        "damper.k1_nm_per_deg",
        "controller.slip_rpm",
        "fuel_index",
        "nvh_index",
    ];
    for r in &frows {
        assert!(
            mrows
                .iter()
                .any(|m| !lugging(m) && keys.iter().all(|k| m[col(&mh, k)] == r[col(&fh, k)])),
            "front point {r:?} is no row of the exhaustive run below full load"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
