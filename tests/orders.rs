//! Engine orders beyond 2 (`[sweep] orders`, docs/model.md §5): an engine with order-4 content only
//! gives order 4 and nothing at the other orders; order 2 in the list is today's order-2 metric,
//! and the list leaves every other metric as it was, on the CPU and on the device.

use sweep::grid::SweepPlan;
use sweep::integrate::{cpu, gpu};
use sweep::metrics::WindowMetrics;
use sweep::model::params::DrivelineParams;
use sweep::orders::OrderSet;
use sweep::scenario::{Instance, Scenario, SteadySettings};
use sweep::units::rad_to_deg;

use crate::gpu_vs_cpu::context;

fn steady(p: &DrivelineParams, orders: &OrderSet, settle_s: f64, revs: u32) -> Instance {
    let mut i = Instance::prepare(
        p,
        &Scenario::Steady(SteadySettings {
            settle_s,
            window_revs: revs,
            adaptive: None,
            start: sweep::model::periodic_start::Start::Periodic,
        }),
    )
    .expect("equilibrium");
    i.plant.orders = *orders;
    i
}

fn window(r: &sweep::metrics::InstanceResult) -> &WindowMetrics {
    r.windows[0].as_ref().expect("window filled")
}

/// The level of `order` at location `loc` (0 engine … 3 rim).
fn level(m: &WindowMetrics, orders: &OrderSet, loc: usize, order: f64) -> f64 {
    let v = orders.values();
    m.order_levels_db[loc * v.len() + v.iter().position(|&o| o == order).unwrap()]
}

/// The engine's combustion torque with only its order-4 harmonic (a_2 = a_6 = 0, no oscillating
/// mass, whose `J_osc ω² sin 2θ` is order 2): the engine speed carries order 4 at the level of the
/// engine rotor driven alone, and orders 1, 2 and 6 lie more than 40 dB below order 4 at every
/// location: the engine, the transmission input, the differential and the rim.
///
/// The known answer: at order 4 (≈ 80 Hz here) the damper is far above its resonance, so the rotor
/// ahead of it (crank, cover and pump, J_ep) sees the order-4 torque `(T_m + T_f)·a_4·sin(4θ − ψ_4)`
/// nearly alone: `|X_4| ≈ (T_m + T_f)·a_4 / (J_ep·4ω)`. What the spring, the converter and the
/// clutch add at order 4 is what the 1 dB covers (measured: 0.2 dB).
///
/// The rim: its order 4 is 63 dB below the engine's (the driveline isolates), at −26 dB re 1 deg/s.
/// The other orders there sit at −92 to −108 dB (measured) from the start on the periodic orbit.
/// From the unpulsed equilibrium the same 2 s left a floor of −62 dB at the rim: the slow
/// governor–vehicle transient leaking into the low orders, not order content. So the start is
/// named here, and it is what lets the rim be held to the same 40 dB as the other locations.
#[test]
fn an_engine_with_order_4_content_only_gives_order_4_alone() {
    let mut p = DrivelineParams::default();
    p.engine.order_amplitude = [0.0, 0.85, 0.0];
    p.engine.oscillating_inertia = 0.0;
    let orders = OrderSet::default();
    let inst = steady(&p, &orders, 2.0, 40);
    let r = cpu::run_all::<f64>(std::slice::from_ref(&inst), 1e-4);
    let m = window(&r[0]);
    let o4 = level(m, &orders, 0, 4.0);
    let w = m.mean_speed_rpm / sweep::units::RAD_S_TO_RPM;
    let rigid =
        (m.engine_torque_mean + p.engine.friction_torque) * 0.85 / (inst.plant.j_ep * 4.0 * w);
    let rigid_db = 20.0 * rad_to_deg(rigid).log10();
    eprintln!(
        "order 4 at the engine: {o4:.2} dB, rigid-rotor estimate {rigid_db:.2} dB; stick fraction {}",
        m.stick_fraction
    );
    for loc in 0..4 {
        let margin = 40.0;
        let top = level(m, &orders, loc, 4.0);
        for o in [1.0, 2.0, 6.0] {
            let l = level(m, &orders, loc, o);
            eprintln!("location {loc}: order {o} {l:.1} dB, order 4 {top:.1} dB");
            assert!(
                l < top - margin,
                "location {loc}: order {o} at {l} dB, order 4 at {top} dB"
            );
        }
    }
    assert!(
        (o4 - rigid_db).abs() < 1.0,
        "order 4 {o4} dB vs {rigid_db} dB"
    );
}

/// Every metric but the extra orders' levels is the same to the bit whatever the list (they read
/// their own accumulators), and order 2 in a list is `level_*_db` itself; on the CPU and the device.
#[test]
fn the_order_list_leaves_the_order_2_metric_and_all_others_unchanged() {
    let lists = [
        OrderSet::new(&[2.0]).unwrap(),
        OrderSet::default(),
        OrderSet::new(&[0.5, 2.0, 3.0, 8.0, 12.5]).unwrap(),
        OrderSet::new(&[4.0]).unwrap(),
    ];
    let p = DrivelineParams::default();
    let insts: Vec<Instance> = lists.iter().map(|o| steady(&p, o, 0.3, 6)).collect();
    let mut results = vec![("cpu", cpu::run_all::<f64>(&insts, 1e-4))];
    if let Some(mut ctx) = context() {
        results.push(("gpu", gpu::run(&mut ctx, &insts, 1e-4).expect("GPU run").0));
    }
    for (backend, r) in &results {
        let base = |k: usize| WindowMetrics {
            order_levels_db: vec![],
            ..window(&r[k]).clone()
        };
        for (k, orders) in lists.iter().enumerate() {
            assert_eq!(base(k), base(0), "{backend}: list {:?}", orders.values());
            let m = window(&r[k]);
            if orders.values().contains(&2.0) {
                let legacy = [
                    m.level_engine_db,
                    m.level_input_db,
                    m.level_diff_db,
                    m.level_rim_db,
                ];
                for (loc, &l) in legacy.iter().enumerate() {
                    assert_eq!(
                        level(m, orders, loc, 2.0).to_bits(),
                        l.to_bits(),
                        "{backend}"
                    );
                }
            }
            assert_eq!(m.order_levels_db.len(), 4 * orders.len());
        }
        // The same order from two lists (different slots, different phasor steps): the same level
        // to rounding.
        let (a, b) = (window(&r[1]), window(&r[3]));
        let d = (level(a, &lists[1], 0, 4.0) - level(b, &lists[3], 0, 4.0)).abs();
        assert!(
            d < 1e-3,
            "{backend}: order 4 differs by {d} dB between lists"
        );
    }
}

/// `[sweep] orders` is read and checked with file, line and key.
#[test]
fn the_order_list_of_a_grid_is_read_and_checked() {
    let grid = |orders: &str| {
        format!("[sweep]\nscenario = \"steady\"\n{orders}\n[base]\n\"controller.slip_rpm\" = 20\n")
    };
    let p = SweepPlan::parse(&grid(""), "g.toml").unwrap();
    assert_eq!(p.orders.values(), vec![1.0, 2.0, 4.0, 6.0]);
    let p = SweepPlan::parse(&grid("orders = [6, 1.5, 2]"), "g.toml").unwrap();
    assert_eq!(p.orders.values(), vec![1.5, 2.0, 6.0]);
    for (bad, says) in [
        ("orders = [1, 0, 2]", "order 0 is not within (0, 24]"),
        ("orders = [1, 2.25]", "not a multiple of 0.5"),
        ("orders = [1, 25]", "not within (0, 24]"),
        ("orders = [2, 2]", "listed twice"),
        ("orders = []", "a list of 1 to 8 orders"),
        (
            "orders = [1, 2, 3, 4, 5, 6, 7, 8, 9]",
            "a list of 1 to 8 orders",
        ),
        ("orders = 4", "a list of 1 to 8"),
        ("orders = [\"x\"]", "a list of 1 to 8"),
    ] {
        let e = SweepPlan::parse(&grid(bad), "g.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("g.toml:3:"), "{bad}: {e}");
        assert!(
            e.contains("[sweep] orders") && e.contains(says),
            "{bad}: {e}"
        );
    }
}

/// An order level of the grid's `[sweep] orders` is a metric like the others for `[objectives]`
/// and `[table]`; an order not in the list, and a fuel metric without a fuel map, are refused at
/// their line with the reason. The table's pick on an order level equals a filter of metrics.csv.
#[test]
fn an_order_level_is_an_objective_and_a_table_metric() {
    let grid = |orders: &str, minimise: &str| {
        format!(
            r#"[sweep]
name = "order-objective"
scenario = "steady"
step = 1e-4
{orders}
[sweep.steady]
settle_s = 0.5
window_revs = 4
[base]
"operating.torque" = 150
[axes]
"operating.speed_rpm" = [1100, 1400]
"controller.slip_rpm" = [0, 10, 30, 60]
[objectives]
minimise = ["fuel_index", "{minimise}"]
decision = ["controller.slip_rpm"]
[table]
rule = "min_subject_to"
minimise = "level_rim_o4_db"
subject_to = {{ fuel_index = 1.03 }}
"#
        )
    };
    let p = SweepPlan::parse(&grid("", "level_rim_o4_db"), "g.toml").unwrap();
    assert_eq!(p.objectives.unwrap().minimise[1], "level_rim_o4_db");
    let e = SweepPlan::parse(&grid("orders = [2, 3]", "level_rim_o4_db"), "g.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("g.toml:15:") && e.contains("unknown metric `level_rim_o4_db`"),
        "{e}"
    );
    let e = SweepPlan::parse(&grid("", "fuel_rate_g_per_h"), "g.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("g.toml:15:") && e.contains("no fuel map"),
        "{e}"
    );

    let d = crate::cases::scratch_dir("orders", "objective");
    let file = d.join("g.toml");
    std::fs::write(&file, grid("", "level_rim_o4_db")).unwrap();
    let out = d.join("run");
    let o = crate::cases::sweep(&[
        "run",
        file.to_str().unwrap(),
        "--backend",
        "cpu",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", crate::cases::text(&o));
    let (h, rows) = crate::cases::csv_rows(&out.join("metrics.csv"));
    let c = |n: &str| crate::cases::col(&h, n);
    let (th, table) = crate::cases::csv_rows(&out.join("slip_table.csv"));
    assert_eq!(table.len(), 2, "one row per speed");
    let num = |r: &Vec<String>, k: usize| r[k].parse::<f64>().unwrap();
    for t in &table {
        let speed = num(t, crate::cases::col(&th, "speed_rpm"));
        let best = rows
            .iter()
            .filter(|r| {
                num(r, c("operating.speed_rpm")) == speed && num(r, c("fuel_index")) <= 1.03
            })
            .min_by(|a, b| {
                let l = c("level_rim_o4_db");
                num(a, l).total_cmp(&num(b, l))
            })
            .expect("a feasible row");
        assert_eq!(
            num(t, crate::cases::col(&th, "raw_slip_rpm")),
            num(best, c("controller.slip_rpm")),
            "{speed} rpm"
        );
    }
}
