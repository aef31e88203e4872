//! `converter.model = "inertias"` (thesis ch. 4, docs/model.md §2.2): the converter replaced by its
//! inertias only. With the clutch locked it has the dynamic model's total inertia and no fluid
//! torque, it runs on the device as on the CPU, and it refuses a slipping clutch.

use sweep::integrate::{cpu, gpu};
use sweep::metrics::{InstanceStatus, WindowMetrics};
use sweep::model::params::{ConverterModel, DrivelineParams};
use sweep::model::plant::{idx, Modes, Plant, SpeedReference};
use sweep::scenario::{Instance, Scenario, SteadySettings};

use crate::cases;

fn inertias(speed_rpm: f64) -> DrivelineParams {
    let mut p = cases::steady_1250(0.0);
    p.converter.model = ConverterModel::Inertias;
    p.operating.speed_rpm = speed_rpm;
    p
}

fn plant(p: &DrivelineParams) -> Plant<f64> {
    let w = SpeedReference {
        w0: 130.0,
        rate: 0.0,
        t_ramp: 0.0,
    };
    Plant::compile(p, w).unwrap()
}

#[test]
fn inertias_only_keeps_the_total_inertia_and_has_no_fluid_torque() {
    let (dynamic, only) = (plant(&cases::steady_1250(0.0)), plant(&inertias(1250.0)));
    let c = &DrivelineParams::default().converter;
    for k in 0..4 {
        let (d, o) = (&dynamic.blocks[k], &only.blocks[k]);
        let inertia = |b: &sweep::model::converter::FactoredBlock<f64>, i: usize| 1.0 / b.inv_d[i];
        // Engine rotor: the same (I_p stays on it); the hub takes the stator: I_t + J_in + I_s.
        assert_eq!(inertia(o, 0), inertia(d, 0), "block {k}");
        let hub = inertia(d, 1) + c.i_stator;
        assert!((inertia(o, 1) - hub).abs() < 1e-15, "block {k}");
        let total = |b| inertia(b, 0) + inertia(b, 1);
        assert!((total(o) - (total(d) + inertia(d, 2))).abs() < 1e-15);
        // No coupling of the rotors to the flow.
        assert_eq!(o.b, [0.0; 3], "block {k}");
    }
    // At any state, flow or not, slip or not: no fluid torque, no flow acceleration, no loss.
    let mut y = vec![0.0; only.layout.len()];
    (
        y[idx::W_P],
        y[idx::W_C],
        y[idx::W_T],
        y[idx::W_S],
        y[idx::Q],
    ) = (140.0, 140.0, 120.0, 30.0, 0.02);
    let mut dy = vec![0.0; y.len()];
    for stator_free in [false, true] {
        let m = Modes {
            stick: true,
            slip_dir: 1.0,
            stator_free,
        };
        let aux = only.rhs(0.0, &y, &m, &mut dy);
        assert_eq!(aux.tau, [0.0; 3]);
        assert_eq!(
            (aux.q_dot, aux.pressure_loss, dy[idx::W_S]),
            (0.0, 0.0, 0.0)
        );
    }
    // A run: the flow stays 0, the pump takes nothing, the converter dissipates nothing.
    let w = cases::steady_window(&inertias(1250.0), 1e-4);
    assert_eq!((w.pump_torque_mean, w.converter_loss_w), (0.0, 0.0));
    assert_eq!(w.stick_fraction, 1.0);
    let d = cases::steady_window(&cases::steady_1250(0.0), 1e-4);
    eprintln!(
        "1250 rpm, clutch locked: isolation to the rim {:.2} dB (dynamic) vs {:.2} dB (inertias); \
         N {:.4} vs {:.4}",
        d.isolation_rim_db, w.isolation_rim_db, d.nvh_index, w.nvh_index
    );
    // Locked, the fluid carries little mean torque (2.8 N m of 150 at 1250 rpm, measured), and the
    // mean operating point is the same.
    assert!(
        d.pump_torque_mean.abs() < 0.03 * d.engine_torque_mean,
        "{}",
        d.pump_torque_mean
    );
    assert!((d.engine_torque_mean - w.engine_torque_mean).abs() < 1e-3 * d.engine_torque_mean);
    // The fluid still couples pump and turbine across the damper (ω_p − ω_t = φ̇ oscillates with
    // the damper's twist, and the flow answers it), so the isolation differs by a couple of dB
    // (2.4 dB at 1250 rpm, measured: the line above); the thesis finds the rim "almost the same"
    // (its figs. 4.6 and 4.10). A bound on that difference, not a claim that it vanishes.
    assert!((d.isolation_rim_db - w.isolation_rim_db).abs() < 3.0);
}

#[test]
fn inertias_only_refuses_a_slipping_clutch() {
    let mut p = inertias(1250.0);
    p.controller.slip_rpm = 20.0;
    let e = p.validate().unwrap_err().to_string();
    assert!(
        e.contains("converter.model") && e.contains("slip_rpm = 0"),
        "{e}"
    );
    p.controller.slip_rpm = 0.0;
    p.controller.law = sweep::model::params::ControlLaw::Fixed;
    assert!(p.validate().is_err());
}

/// The device runs the inertias model with the dynamic path's code and these constants: the
/// same windows as the CPU reference within the random instances' tolerances (f32 against f64,
/// `gpu_vs_cpu`).
#[test]
fn inertias_only_runs_on_the_device_as_on_the_cpu() {
    let Some(mut ctx) = crate::gpu_vs_cpu::context() else {
        return;
    };
    let settings = Scenario::Steady(SteadySettings {
        settle_s: 1.0,
        window_revs: 8,
        adaptive: None,
        ..Default::default()
    });
    let insts: Vec<Instance> = [1000.0, 1250.0, 1500.0]
        .iter()
        .flat_map(|&n| {
            let mut dynamic = cases::steady_1250(0.0);
            dynamic.operating.speed_rpm = n;
            [inertias(n), dynamic]
        })
        .map(|p| Instance::prepare(&p, &settings).unwrap())
        .collect();
    let (g, _) = gpu::run(&mut ctx, &insts, 1e-4).unwrap();
    let c = cpu::run_all::<f64>(&insts, 1e-4);
    let checks: [(&str, fn(&WindowMetrics) -> f64, f64); 4] = [
        ("fuel index", |w| w.fuel_index, 1e-4),
        ("nvh index (relative)", |w| w.nvh_index.ln(), 0.01),
        ("level rim dB", |w| w.level_rim_db, 0.1),
        ("pump torque N m", |w| w.pump_torque_mean, 1e-3),
    ];
    for (k, (a, b)) in g.iter().zip(&c).enumerate() {
        assert_eq!(a.status, InstanceStatus::Completed, "device {k}");
        assert_eq!(b.status, InstanceStatus::Completed, "cpu {k}");
        let (wa, wb) = (
            a.windows[0].as_ref().unwrap(),
            b.windows[0].as_ref().unwrap(),
        );
        for (name, f, tol) in checks {
            let d = (f(wa) - f(wb)).abs();
            eprintln!("instance {k} {name}: device−CPU {d:.3e}");
            assert!(
                d <= tol,
                "instance {k} {name}: device {} CPU {}",
                f(wa),
                f(wb)
            );
        }
        if k % 2 == 0 {
            assert_eq!(
                wa.pump_torque_mean, 0.0,
                "inertias on the device: no fluid torque"
            );
        }
    }
}
