//! The 2-D slip map in the controller (issue 13 item 4): `controller.table_torque_nm` makes the
//! setpoint a bilinear map over the governor's mean engine speed and mean engine torque
//! (`SlipTable::at`, `codegen::slip_setpoint_2d`).
//!
//! The device test is named `gpu_vs_cpu_…` so that the GPU-vs-CPU filter (`cargo test --release
//! -- gpu_vs_cpu`) runs it with the others; without an adapter it prints a notice and passes,
//! with `CI` set it fails (`crate::gpu_vs_cpu::context`).

use sweep::integrate::{cpu, gpu};
use sweep::metrics::{InstanceResult, InstanceStatus};
use sweep::model::params::{ControlLaw, DrivelineParams, LoadSpec};
use sweep::scenario::{Instance, RampSettings, Scenario, SteadySettings};

use crate::gpu_vs_cpu::{compare_table_windows, context};

/// A map over 1000–1060 rpm × 30–130 N m whose setpoint moves along both axes: 10 rpm across the
/// speeds and 0.2 rpm per N m across the torques (20 rpm over the axis).
pub fn map(speeds: &[f64], torques: &[f64]) -> Vec<f64> {
    speeds
        .iter()
        .flat_map(|&n| {
            torques
                .iter()
                .map(move |&t| 25.0 + 10.0 * ((n - 1000.0) / 20.0).sin() + 0.2 * (t - 30.0))
        })
        .collect()
}

const SPEEDS: [f64; 4] = [1000.0, 1020.0, 1040.0, 1060.0];
const TORQUES: [f64; 3] = [30.0, 80.0, 130.0];

fn with_map(law: ControlLaw) -> DrivelineParams {
    let mut p = DrivelineParams::default();
    p.controller.law = law;
    p.controller.table_speed_rpm = SPEEDS.to_vec();
    p.controller.table_torque_nm = TORQUES.to_vec();
    p.controller.table_slip_rpm = map(&SPEEDS, &TORQUES);
    p
}

/// The CPU's setpoint at the window's mean speed and mean torque (what the map gives the controller
/// at the operating point; both are the governor's lagged means, so the window means equal them up
/// to the ripple the lags leave).
fn map_at(p: &DrivelineParams, speed_rpm: f64, torque_nm: f64) -> f64 {
    let c = sweep::model::control::Eccc::from_params(&p.controller, 400.0);
    c.setpoint_rpm(sweep::units::rpm_to_rad_s(speed_rpm), torque_nm)
}

/// Device against the CPU reference in f64 on 2-D table-driven instances: ramps 1000 → 1060 rpm
/// on three grades (mean torques across the map's torque axis) with the default law and one with
/// the thesis law, and steady points at torques between and beyond the map's points (the bilinear
/// interior, the held torque edge) at speeds inside the map. Window by window: F, ln N, mean slip,
/// the window's mean setpoint and the mean slip error.
///
/// Tolerances are those of the 1-D table test (`gpu_vs_cpu::table_driven_ramps_match_the_cpu_reference`),
/// for the same reasons; the map adds the torque lookup: T_m = x_g + K_g,P(ω_ref − ω̄_g) differs
/// between f32 and f64 by K_g,P (5 N m s/rad) times the f32 departure of ω̄_g (≤ 1e-3 rad/s on
/// these runs: the mean-slip tolerance's order) plus the rounding of x_g (2^-24 · 160 N m), so
/// ≤ 1e-2 N m; at the map's 0.2 rpm per N m that is 2e-3 rpm of setpoint, inside the 0.02 rpm of
/// the setpoint tolerance.
#[test]
fn gpu_vs_cpu_on_2d_table_driven_instances() {
    let Some(mut ctx) = context() else { return };
    let ramp = RampSettings {
        from_rpm: 1000.0,
        to_rpm: 1060.0,
        duration_s: 4.0,
        hold_s: 1.0,
        window_rpm: 6.0,
        ..Default::default()
    };
    let mut insts = Vec::new();
    let mut names = Vec::new();
    for (law, grade) in [
        (ControlLaw::Default, 0.0),
        (ControlLaw::Default, 0.04),
        (ControlLaw::Default, 0.07),
        (ControlLaw::Thesis, 0.04),
    ] {
        let mut p = with_map(law);
        p.operating.grade_sin = grade;
        insts.push(Instance::prepare(&p, &Scenario::Ramp(ramp.clone())).expect("equilibrium"));
        names.push(format!("ramp on grade {grade}, {law:?} law"));
    }
    let steady = SteadySettings {
        settle_s: 2.0,
        window_revs: 20,
        adaptive: None,
        ..Default::default()
    };
    for (speed, torque) in [(1010.0, 60.0), (1035.0, 110.0), (1050.0, 150.0)] {
        let mut p = with_map(ControlLaw::Default);
        p.operating.speed_rpm = speed;
        p.operating.load = LoadSpec::Torque;
        p.operating.torque = torque;
        insts.push(Instance::prepare(&p, &Scenario::Steady(steady.clone())).expect("equilibrium"));
        names.push(format!("steady {speed} rpm, {torque} N m"));
    }
    let dt = 1e-4;
    let (g, _) = gpu::run(&mut ctx, &insts, dt).expect("GPU run");
    let c64 = cpu::run_all::<f64>(&insts, dt);
    let c32 = cpu::run_all::<f32>(&insts, dt);
    let mut worst = [0.0f64; 5];
    let mut torques = Vec::new();
    for (k, ((a, b), c)) in g.iter().zip(&c64).zip(&c32).enumerate() {
        let name = &names[k];
        assert_eq!(a.status, InstanceStatus::Completed, "{name} on the GPU");
        assert_eq!(b.status, InstanceStatus::Completed, "{name} on the CPU");
        // The same comparison and tolerances as the 1-D table test.
        let compared = compare_table_windows(name, a, b, c, &mut worst);
        assert!(!compared.is_empty(), "{name}: no window compared");
        torques.extend(compared.iter().map(|y| y.engine_torque_mean));
    }
    // The runs cover the map's torque axis: mean torques below its middle point and above it,
    // so both torque cells are interpolated and the upper edge is held (steady at 150 N m).
    let (lo, hi) = torques
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &t| (a.min(t), b.max(t)));
    assert!(
        lo < TORQUES[1] && hi > TORQUES[2],
        "mean torques {lo}…{hi} N m"
    );
    // The setpoint is the map's at the operating point: on a steady point the window's mean
    // setpoint equals the map at the window's mean speed and torque (the lagged means the
    // controller reads equal the window means up to the firing ripple left after two lags: 0.05 rpm).
    for (k, r) in c64.iter().enumerate().skip(4) {
        let m = r.windows[0].as_ref().expect("the steady window");
        let p = with_map(ControlLaw::Default);
        let want = map_at(&p, m.mean_speed_rpm, m.engine_torque_mean);
        assert!(
            (m.slip_req_rpm - want).abs() < 0.05,
            "{}: window setpoint {} vs the map's {want} at ({}, {})",
            names[k],
            m.slip_req_rpm,
            m.mean_speed_rpm,
            m.engine_torque_mean
        );
    }
    eprintln!(
        "2-D table-driven instances, device vs CPU f64: max |ΔF| {:.3e}, max |Δln N| {:.3e}, max |Δ mean slip| {:.3e} rpm, \
         max |Δ setpoint| {:.3e} rpm, max |Δ slip error| {:.3e} rpm; mean torques {lo:.0}–{hi:.0} N m",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
}

/// The 2-D map and the 1-D table agree where they must: a map with one torque point is its speed
/// curve at every torque, so a ramp with it gives the 1-D table's results exactly (the bilinear
/// arithmetic with g = 0 and `a` interpolated as the curve is; the CPU reference in f64).
#[test]
fn a_map_with_one_torque_point_runs_as_its_speed_curve() {
    let ramp = Scenario::Ramp(RampSettings {
        from_rpm: 1000.0,
        to_rpm: 1040.0,
        duration_s: 2.0,
        hold_s: 0.5,
        window_rpm: 10.0,
        ..Default::default()
    });
    let mut curve = DrivelineParams::default();
    curve.controller.table_speed_rpm = vec![1000.0, 1020.0, 1040.0];
    curve.controller.table_slip_rpm = vec![40.0, 20.0, 30.0];
    let mut one = curve.clone();
    one.controller.table_torque_nm = vec![150.0];
    let run = |p: &DrivelineParams| -> InstanceResult {
        cpu::run_all::<f64>(&[Instance::prepare(p, &ramp).unwrap()], 1e-4).remove(0)
    };
    let (a, b) = (run(&curve), run(&one));
    assert_eq!(a.status, InstanceStatus::Completed);
    let sp = |r: &InstanceResult| -> Vec<(f64, f64)> {
        r.windows
            .iter()
            .flatten()
            .map(|m| (m.slip_req_rpm, m.slip_mean_rpm))
            .collect()
    };
    let (sa, sb) = (sp(&a), sp(&b));
    assert!(sa.len() >= 3);
    for (x, y) in sa.iter().zip(&sb) {
        assert!(
            (x.0 - y.0).abs() < 1e-9 && (x.1 - y.1).abs() < 1e-9,
            "{x:?} vs {y:?}"
        );
    }
}

fn scratch(name: &str) -> std::path::PathBuf {
    crate::cases::scratch_dir("ctl2d", name)
}

const MAP_DCM: &str = "* a slip map\nKONSERVIERUNG_FORMAT 2.0\n\nKENNFELD slip_setpoint_rpm 3 2\n  LANGNAME \"slip\"\n  EINHEIT_X \"rpm\"\n  EINHEIT_Y \"N m\"\n  EINHEIT_W \"rpm\"\n  ST/X 1000 1200 1400\n  ST/Y 100\n  WERT 10 20 30\n  ST/Y 200\n  WERT 15 25 35\nEND\n";

const MAP_CSV: &str =
    "operating.speed_rpm \\ operating.torque,100,200\n1000,10,15\n1200,20,25\n1400,30,35\n";

/// A grid whose `[base]` names the map file `name` (in `dir/maps/`) for the slip table.
fn grid_with_map(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    std::fs::create_dir_all(dir.join("maps")).unwrap();
    std::fs::write(dir.join("maps").join(name), text).unwrap();
    let grid = dir.join("grid.toml");
    std::fs::write(
        &grid,
        format!(
            "[sweep]\nname = \"map-file\"\nscenario = \"steady\"\nstep = 2e-4\nbackend = \"cpu\"\n[sweep.steady]\nsettle_s = 0.3\nwindow_revs = 2\n[base]\n\"controller.table_slip_rpm\" = {{ file = \"maps/{name}\" }}\n[axes]\n\"operating.speed_rpm\" = [1100, 1300]\n"
        ),
    )
    .unwrap();
    grid
}

/// `controller.table_slip_rpm = { file = … }` reads a DCM KENNFELD and the matrix CSV of `sweep
/// table` into the 2-D map (speed-major), records the file (hashed: editing it changes the ids),
/// and a malformed or mislabelled file is refused naming the file and line.
#[test]
fn a_dcm_or_matrix_file_gives_the_controller_its_2d_map() {
    use sweep::grid::SweepPlan;
    let dir = scratch("files");
    for (name, text) in [("map.dcm", MAP_DCM), ("slip_table_matrix.csv", MAP_CSV)] {
        let plan =
            SweepPlan::load(&grid_with_map(&dir, name, text)).unwrap_or_else(|e| panic!("{e}"));
        let c = &plan.base.controller;
        assert_eq!(c.table_speed_rpm, [1000.0, 1200.0, 1400.0], "{name}");
        assert_eq!(c.table_torque_nm, [100.0, 200.0], "{name}");
        assert_eq!(
            c.table_slip_rpm,
            [10.0, 15.0, 20.0, 25.0, 30.0, 35.0],
            "{name}"
        );
        let m = plan
            .inputs
            .iter()
            .find(|i| i.role == "map")
            .expect("recorded");
        assert!(m.path.ends_with(name), "{}", m.path);
        assert_eq!(
            m.fnv1a64,
            format!("{:016x}", sweep::grid::fnv1a64(text.as_bytes()))
        );
        // Editing the file changes the instance ids.
        let ids = plan.ids(2e-4);
        let edited = text.replace("35", "36");
        let again = SweepPlan::load(&grid_with_map(&dir, name, &edited)).unwrap();
        assert_ne!(again.ids(2e-4), ids, "{name}");
    }
    // A 1-D matrix (a ramp study's table): speeds and setpoints, no torque axis.
    let one = "speed_rpm \\ slip_setpoint_rpm,slip_setpoint_rpm\n1000,40\n1500,20\n";
    let plan = SweepPlan::load(&grid_with_map(&dir, "line.csv", one)).unwrap();
    assert_eq!(plan.base.controller.table_slip_rpm, [40.0, 20.0]);
    assert!(plan.base.controller.table_torque_nm.is_empty());
    // Errors name the file and line.
    let cases = [
        (
            "bad.dcm",
            MAP_DCM.replace("WERT 15 25 35", "WERT 15 25"),
            14,
            "values at y point 2",
        ),
        (
            "units.dcm",
            MAP_DCM.replace("EINHEIT_Y \"N m\"", "EINHEIT_Y \"kW\""),
            7,
            "EINHEIT_Y \"kW\"",
        ),
        (
            "hole.csv",
            MAP_CSV.replace("1200,20,25", "1200,,25"),
            3,
            "no value at speed 1200 rpm, torque 100 N m",
        ),
        (
            "axes.csv",
            MAP_CSV.replace("operating.torque", "damper.c2"),
            1,
            "mean engine torque",
        ),
        (
            "range.dcm",
            MAP_DCM.replace("WERT 10 20 30", "WERT 10 20 600"),
            0,
            "controller.table_slip_rpm.4",
        ),
    ];
    for (name, text, line, what) in cases {
        let e = SweepPlan::load(&grid_with_map(&dir, name, &text)).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(what), "{name}: {msg}");
        if line > 0 {
            assert!(e.file.ends_with(name) && e.line == line, "{name}: {msg}");
        } else {
            // A bound on one value: the reference in the grid, with the entry's path.
            assert!(e.file.ends_with("grid.toml"), "{name}: {msg}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The closed loop on the 2-D map of `grids/slip-map-2d.toml` (issue 13 item 4): `sweep run` on the
/// CPU writes `closed_loop.csv` with, at each of the map's torques, locked, constant-slip and
/// map-driven ramps; the map-driven controller holds the map's setpoint. Per revolution the slip
/// error stays within 1 rpm in every compared window (as for the 1-D table: the setpoint moves along
/// the ramp, ≤ 0.075 rpm/rpm × 50 rpm/s ≈ 4 rpm/s, and the integral law follows with a velocity
/// lag; measured below), and the window's mean setpoint is the map's at the governor's operating
/// point: at the window's mean torque and its mean speed less the lag of the governor's two
/// first-order lags on a ramp, 2 τ_g × ṅ, within 0.3 rpm in every undisturbed window (the speed
/// changes by a window, 10 rpm, within a window, and early in the ramp the torque by up to 16 N m,
/// across the map's kink at 150 N m: the map's bilinear cross term and the torque's change move the
/// window's time mean off the point value by less than that; measured ≤ 0.11 rpm), and within
/// 0.05 rpm once settled (the torque steady, < 2 N m, from one window to the next: then only the
/// firing ripple the two lags leave in ω̄_g and T_m remains, the bound of the steady check in
/// `gpu_vs_cpu_on_2d_table_driven_instances`; measured ≤ 0.005 rpm).
///
/// ṅ is the engine speed's own rate, not the reference's 50 rpm/s: on the grades of the map's
/// torques the governor reaches full load early in the ramp (the torque then follows the full-load
/// curve, about 1 N m per 10 rpm), and the speed rises only as fast as the torque left over the
/// road load accelerates the vehicle, ṅ = (T_wot − T_road)/J_v: about 10 rpm/s on the 150 N m
/// grade (its ramp ends near 1200 rpm, not 1500), so the lag is 2 rpm, not 10. Taking the
/// reference's rate put the lookup 8 rpm too low in speed, 0.6 rpm of setpoint at the map's
/// −0.075 rpm/rpm. ṅ is measured per window from the neighbouring windows' mean speeds and the
/// windows' durations (`duration_s`; the windows follow each other in time on a rising speed).
#[test]
fn the_2d_map_runs_in_the_closed_loop_of_slip_map_2d() {
    use crate::cases::{col, csv_rows};
    let (dir, out) = run_slip_map_2d("closed-loop", &[]);
    let (h, rows) = csv_rows(&out.join("closed_loop.csv"));
    let (cv, cc, cs, cm, cr, ce, ct) = (
        col(&h, "variant"),
        col(&h, "compared"),
        col(&h, "mean_speed_rpm"),
        col(&h, "slip_mean_rpm"),
        col(&h, "slip_req_rpm"),
        col(&h, "slip_err_max_rpm"),
        col(&h, "engine_torque_mean"),
    );
    let names: std::collections::BTreeSet<&str> = rows.iter().map(|r| r[cv].as_str()).collect();
    for t in ["100.0", "150.0"] {
        for v in ["locked", "constant", "map"] {
            assert!(
                names.contains(format!("{v}_at_{t}_N_m").as_str()),
                "{names:?}"
            );
        }
    }
    let map = sweep::results::calibration::read_dcm(&out.join("slip_table.dcm")).unwrap();
    let mut p = DrivelineParams::default();
    p.controller.table_speed_rpm = map.x.points.clone();
    p.controller.table_torque_nm = map.y.as_ref().unwrap().points.clone();
    p.controller.table_slip_rpm = map.values.iter().map(|v| v.unwrap()).collect();
    let cw = col(&h, "duration_s");
    let window_lo = |r: &Vec<String>| r[col(&h, "window_lo_rpm")].parse::<f64>().unwrap();
    // The engine speed's rate at row j of `rows`, rpm/s: between the centres (in time) of the
    // windows before and after it, of the same variant and adjacent (one-sided at an end).
    let rate_rpm_s = |j: usize| -> f64 {
        let v = |r: &Vec<String>, i: usize| r[i].parse::<f64>().unwrap();
        let window_hi = |r: &Vec<String>| r[col(&h, "window_hi_rpm")].parse::<f64>().unwrap();
        let next_to = |a: &Vec<String>, b: &Vec<String>| {
            a[cv] == b[cv] && (window_lo(b) - window_hi(a)).abs() < 1e-9
        };
        let lo = if j > 0 && next_to(&rows[j - 1], &rows[j]) {
            j - 1
        } else {
            j
        };
        let hi = if j + 1 < rows.len() && next_to(&rows[j], &rows[j + 1]) {
            j + 1
        } else {
            j
        };
        assert!(lo < hi, "{:?} has no adjacent window", rows[j]);
        let dt: f64 = 0.5 * v(&rows[lo], cw)
            + (lo + 1..hi).map(|k| v(&rows[k], cw)).sum::<f64>()
            + 0.5 * v(&rows[hi], cw);
        (v(&rows[hi], cs) - v(&rows[lo], cs)) / dt
    };
    // A plant transient both policies see (the governor reaching full load on the ramp moves the
    // slip of the constant-slip policy by up to 60 rpm for a revolution, measured): windows where
    // the constant-slip ramp at the same torque departs by more than 1 rpm are not the map's.
    let disturbed = |torque: &str, lo: &str| {
        rows.iter().any(|r| {
            let v = |i: usize| r[i].parse::<f64>().unwrap();
            r[cv] == format!("constant_at_{torque}")
                && r[col(&h, "window_lo_rpm")] == lo
                && (v(ce) > 1.0 || (v(cm) - v(cr)).abs() > 1.0)
        })
    };
    let (mut worst_err, mut worst_sp, mut n, mut skipped) = (0.0f64, 0.0f64, 0, 0);
    let mut worst_any = 0.0f64;
    let mut prev: Option<(String, f64)> = None;
    let mut settled_n = 0;
    let (mut rate_lo, mut rate_hi) = (f64::MAX, f64::MIN);
    for (j, r) in rows
        .iter()
        .enumerate()
        .filter(|(_, r)| r[cv].starts_with("map_at_") && r[cc] == "true")
    {
        let v = |i: usize| r[i].parse::<f64>().unwrap();
        // Settled: the torque moved by < 2 N m since the window before (at the ramp's start the
        // governor raises it by 10–16 N m a window, across the map's kink at 150 N m, so the
        // window's mean setpoint departs from the map at the window's mean torque).
        let settled = prev
            .as_ref()
            .is_some_and(|(name, t): &(String, f64)| *name == r[cv] && (v(ct) - t).abs() < 2.0);
        prev = Some((r[cv].clone(), v(ct)));
        if disturbed(&r[cv]["map_at_".len()..], &r[col(&h, "window_lo_rpm")]) {
            skipped += 1;
            continue;
        }
        let rate = rate_rpm_s(j);
        (rate_lo, rate_hi) = (rate_lo.min(rate), rate_hi.max(rate));
        let lag_rpm = 2.0 * p.governor.tau * rate;
        let want = map_at(&p, v(cs) - lag_rpm, v(ct));
        let off = (v(cr) - want).abs();
        worst_any = worst_any.max(off);
        assert!(off <= 0.3, "setpoint {} vs the map's {want}: {r:?}", v(cr));
        if settled {
            settled_n += 1;
            worst_sp = worst_sp.max(off);
            assert!(
                off <= 0.05,
                "settled: setpoint {} vs the map's {want}: {r:?}",
                v(cr)
            );
        }
        worst_err = worst_err.max(v(ce)).max((v(cm) - v(cr)).abs());
        n += 1;
        assert!(v(ce) <= 1.0 && (v(cm) - v(cr)).abs() <= 1.0, "{r:?}");
    }
    assert!(skipped <= 2, "{skipped} windows disturbed");
    assert!(settled_n >= 8, "only {settled_n} settled map windows");
    assert!(n >= 10, "only {n} undisturbed compared map windows");
    // The ramps ran at full load below the reference's rate (the reason the lag uses ṅ), and no
    // faster than it.
    assert!(
        rate_lo < 25.0 && rate_hi < 55.0,
        "speed rates {rate_lo}…{rate_hi} rpm/s"
    );
    eprintln!("2-D closed loop: {n} compared map windows ({skipped} disturbed for both policies), {settled_n} settled, worst slip error {worst_err:.3} rpm, worst setpoint vs map {worst_any:.3} rpm ({worst_sp:.3} settled); engine speed rates {rate_lo:.1}–{rate_hi:.1} rpm/s");
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("### Closed loop"), "{summary}");
    assert!(out.join("plots/closed_loop.png").exists());
    // The tip-in replays' figure beside it: the cases that ran (the 200 N m steps below 1500 rpm
    // are beyond full load).
    let tip_ins = sweep::plot::closed_loop_tip_in::TipIns::load(&out)
        .unwrap()
        .expect("tip-in replays");
    assert_eq!(tip_ins.variants, ["locked", "constant", "map"]);
    assert!(tip_ins.cases.len() >= 3 && tip_ins.not_run >= 1);
    crate::plot::check_png(
        &out.join("plots/closed_loop_tip_in.png"),
        sweep::plot::closed_loop_tip_in::SIZE,
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The tip-in replays of the closed loop on the 2-D map of `grids/slip-map-2d.toml` (issue 13 item
/// 4): `closed_loop_tip_in.csv` has, at the map's speeds, tip-ins between its torque rows as
/// `locked`, `constant` and `map`. The locked clutch never slips (stuck in every revolution after
/// the step, and its mean ω_p − ω_t, the damper's twist rate, back to 0 after the transient); the
/// map-driven controller recovers: its per-revolution slip error is back within 0.5 rpm of the
/// setpoint for good, and that setpoint is the map's at the operating point after the step (the
/// reference speed, which the governor holds, and the new torque) within 0.3 rpm.
///
/// The replays' `after` window starts 2/σ after the step (`closed_loop_tip_in::after_s`, 15.4 s
/// for this vehicle), σ the decay rate of the governor–vehicle mode: with the map the clutch slips
/// 7 rpm more at 150 N m than at 100, so the vehicle must slow by that at the turbine, which the
/// feedforward does not give and the governor's PI does against the vehicle's inertia (1/σ =
/// 2 J_v/K_P = 7.7 s). At the default 3 s the map case was still 3.7 N m short of the new torque
/// and 1.4 rpm fast, its setpoint 0.67 rpm below the map's at the new point (the load itself was
/// right: the grade of the equilibrium at 150 N m). At 2/σ the residual is ≤ 1.1 N m and 0.8 rpm
/// (measured: 151.1, 150.9, 150.9 N m at 1100, 1300, 1500 rpm), worth ≤ 0.08 rpm at the map's
/// gradients (0.075 rpm/rpm; 0.015 rpm/N m above 150 N m, where the overshoot lies); the torque is
/// checked within 2 N m of the new one, about twice the residual.
#[test]
fn the_2d_map_recovers_from_tip_ins_in_the_closed_loop_of_slip_map_2d() {
    use crate::cases::{col, csv_rows};
    let (dir, out) = run_slip_map_2d("closed-loop-tip-in", &["--no-plots"]);
    let (h, rows) = csv_rows(&out.join("closed_loop_tip_in.csv"));
    let c = |name: &str| col(&h, name);
    let map = sweep::results::calibration::read_dcm(&out.join("slip_table.dcm")).unwrap();
    let mut p = DrivelineParams::default();
    p.controller.table_speed_rpm = map.x.points.clone();
    p.controller.table_torque_nm = map.y.as_ref().unwrap().points.clone();
    p.controller.table_slip_rpm = map.values.iter().map(|v| v.unwrap()).collect();
    let (mut locked, mut mapped) = (0, 0);
    for r in &rows {
        let v = |name: &str| r[c(name)].parse::<f64>().unwrap();
        if r[c("status")] != "completed" {
            continue;
        }
        match r[c("variant")].as_str() {
            "locked" => {
                locked += 1;
                assert_eq!(v("stick_fraction_max"), 1.0, "{r:?}");
                assert!(v("slip_mean_after_rpm").abs() <= 0.01, "{r:?}");
            }
            "map" => {
                mapped += 1;
                assert_eq!(r[c("recovered")], "true", "{r:?}");
                assert!(
                    (v("slip_mean_after_rpm") - v("slip_req_after_rpm")).abs() <= 0.5,
                    "{r:?}"
                );
                assert!(
                    (v("engine_torque_after_nm") - v("to_torque_nm")).abs() <= 2.0,
                    "{r:?}"
                );
                let want = map_at(&p, v("speed_rpm"), v("to_torque_nm"));
                assert!(
                    (v("slip_req_after_rpm") - want).abs() <= 0.3,
                    "{want}: {r:?}"
                );
                // The step moved the slip (the map's setpoint changes with the torque, and the
                // transient disturbs it), so the recovery is a measurement, not a formality.
                assert!(v("slip_err_peak_rpm").abs() > 0.5, "{r:?}");
                eprintln!(
                    "map tip-in at {} rpm, {} → {} N m: setpoint {:.2} → {:.2} rpm (the map's {want:.2} at the new point), torque after {:.2} N m, peak error {:+.2} rpm, min slip {:.2} rpm, recovered after {} s",
                    v("speed_rpm"), v("from_torque_nm"), v("to_torque_nm"),
                    v("slip_req_before_rpm"), v("slip_req_after_rpm"), v("engine_torque_after_nm"), v("slip_err_peak_rpm"),
                    v("slip_min_rpm"), v("recovery_s")
                );
            }
            _ => {}
        }
    }
    assert!(
        locked >= 3 && mapped >= 3,
        "locked {locked}, map {mapped}: {rows:?}"
    );
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        summary.contains("Tip-ins (a torque step at constant speed"),
        "{summary}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `sweep run grids/slip-map-2d.toml --backend cpu EXTRA` into a scratch folder `name`: (the
/// folder, the results folder). Exit 2 is expected: the map's 200 N m cells below 1500 rpm are
/// beyond full load.
fn run_slip_map_2d(name: &str, extra: &[&str]) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = scratch(name);
    let out = dir.join("run");
    let mut args = vec!["run", "grids/slip-map-2d.toml", "--backend", "cpu"];
    args.extend(extra);
    args.extend(["--out", out.to_str().unwrap()]);
    let o = crate::cases::sweep(&args);
    assert!(
        matches!(o.status.code(), Some(0 | 2)),
        "{}",
        crate::cases::text(&o)
    );
    (dir, out)
}
