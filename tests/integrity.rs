//! Values that pass a type check but not the physics, and command-line numbers that make no sense:
//! each gets a clear error (exit 1, the bound named) within a bounded time — never a panic, a hang
//! or a fake result. Each test is named after the behaviour it pins down.

use std::fs;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::cases::{text, BIN, ROOT};

/// Runs `sweep ARGS` in the crate root and fails the test if it is still running after
/// `limit_s` seconds (a hang), killing it.
fn sweep_within(args: &[&str], limit_s: u64) -> Output {
    let mut child = Command::new(BIN)
        .args(args)
        .current_dir(ROOT)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the sweep binary runs");
    let start = Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            return child.wait_with_output().expect("output");
        }
        if start.elapsed() > Duration::from_secs(limit_s) {
            let _ = child.kill();
            let o = child.wait_with_output().expect("output");
            panic!(
                "`sweep {}` still running after {limit_s} s\n{}",
                args.join(" "),
                text(&o)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A grid file in a fresh scratch folder.
fn grid(name: &str, body: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sweep-integrity-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    let p = d.join(format!("{name}.toml"));
    fs::write(&p, body).unwrap();
    p
}

#[test]
fn a_density_that_breaks_the_converter_mass_matrix_is_refused_not_a_panic() {
    // Within their own ranges, a large flow area or a short flow path make the default density
    // too high for a positive-definite mass matrix; the refusal names the density bound.
    for set in ["converter.flow_area=1.0", "converter.path_length=1e-3"] {
        let o = sweep_within(&["point", "--set", set], 20);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{set}: {}", text(&o));
        assert!(
            e.contains("converter.density")
                && e.contains("positive definite")
                && !e.contains("panicked"),
            "{set}: {e}"
        );
    }
    // A density beyond any fluid's is refused by its own range first.
    let o = sweep_within(&["point", "--set", "converter.density=85000"], 20);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        stderr(&o).contains("within [100, 3000] kg/m³"),
        "{}",
        text(&o)
    );
    // Just inside the mass-matrix bound (7.94e2 kg/m³ with a 1 m² flow area) the instance is well
    // posed and runs.
    let o = sweep_within(
        &[
            "point",
            "--set",
            "converter.flow_area=1.0",
            "--set",
            "converter.density=790",
            "--dt",
            "1e-4",
        ],
        120,
    );
    assert!(
        matches!(o.status.code(), Some(0) | Some(2)) && !stderr(&o).contains("panicked"),
        "{}",
        text(&o)
    );
}

#[test]
fn a_grid_step_below_the_floor_is_refused() {
    for step in ["1e-300", "0", "-1e-4", "5e-8"] {
        let g = grid(
            "tiny-step",
            &format!("[sweep]\nscenario = \"steady\"\nstep = {step}\n[axes]\n\"controller.slip_rpm\" = [0, 10]\n"),
        );
        let o = sweep_within(&["plan", g.to_str().unwrap()], 20);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "step {step}: {}", text(&o));
        assert!(
            e.contains("tiny-step.toml:3:")
                && e.contains("[sweep] step")
                && e.contains("[1e-7, 1e-2]"),
            "step {step}: {e}"
        );
    }
}

#[test]
fn non_finite_or_non_positive_command_line_numbers_are_usage_errors() {
    let cases: &[&[&str]] = &[
        &["point", "--dt", "0"],
        &["point", "--dt", "-1"],
        &["point", "--dt", "NaN"],
        &["point", "--dt", "inf"],
        &["trace", "--dt", "1e-300"],
        &["trace", "--every", "0"],
        &["characteristic", "--pump-rpm", "0"],
        &["characteristic", "--pump-rpm", "-1000"],
        &["jig", "--every", "0"],
        &["bench", "--instances", "0"],
        &["bench", "--instances", "1e13"],
        &["bench", "--instances", "1.5"],
        &["bench", "--steps", "0"],
        &["table", "results", "--constant-slip", "NaN"],
        &["table", "results", "--ramp-grade", "5"],
        &["table", "results", "--nvh-max", "-0.1"],
        &["table", "results", "--smooth", "inf"],
        &["plan", "grids/quick.toml", "--batch", "0"],
    ];
    for args in cases {
        let o = sweep_within(args, 10);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", text(&o));
        assert!(
            e.contains("invalid value")
                && (e.contains("out of range") || e.contains("not finite") || e.contains("not in")),
            "{args:?}: {e}"
        );
    }
}

#[test]
fn a_base_value_under_a_swept_parent_is_refused_not_dropped() {
    let g = grid(
        "base-child",
        r#"[sweep]
scenario = "steady"
[base]
"transmission.stages.1.ratio" = 3.0
[axes]
"transmission.stages" = [[{ name = "a", stiffness = 1.5e4, damping = 0.5, ratio = 1.0, output_inertia = 0.02 }, { name = "b", stiffness = 2e6, damping = 5, ratio = 2.749, output_inertia = 0.06 }]]
"#,
    );
    let o = sweep_within(&["plan", g.to_str().unwrap()], 20);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        e.contains("base-child.toml:6:")
            && e.contains("transmission.stages.1.ratio")
            && e.contains("[base]"),
        "{e}"
    );
    // The other way round is a refinement, not a loss: [base] sets the whole curve, an axis one
    // point of it.
    let g = grid(
        "base-parent",
        "[sweep]\nscenario = \"steady\"\n[base]\n\"engine.order_amplitude\" = [2.3, 0.85, 0.27]\n[axes]\n\"engine.order_amplitude.1\" = [0.8, 0.9]\n",
    );
    let o = sweep_within(&["plan", g.to_str().unwrap()], 20);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

#[test]
fn signed_zeros_are_one_value() {
    let g = grid(
        "signed-zero",
        "[sweep]\nscenario = \"steady\"\n[axes]\n\"controller.slip_rpm\" = [0.0, -0.0, 10]\n",
    );
    let o = sweep_within(&["plan", g.to_str().unwrap()], 20);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        e.contains("signed-zero.toml:4:") && e.contains("given twice"),
        "{e}"
    );
    // −0.0 in [base] is 0.0: the same plan (and instance ids) as 0.0.
    let a = sweep::grid::SweepPlan::parse(
        "[sweep]\nscenario = \"steady\"\n[base]\n\"operating.grade_sin\" = -0.0\n[axes]\n\"controller.slip_rpm\" = [0, 10]\n",
        "a.toml",
    )
    .unwrap();
    let b = sweep::grid::SweepPlan::parse(
        "[sweep]\nscenario = \"steady\"\n[base]\n\"operating.grade_sin\" = 0.0\n[axes]\n\"controller.slip_rpm\" = [0, 10]\n",
        "b.toml",
    )
    .unwrap();
    assert_eq!(a.base_tree(), b.base_tree());
}

#[test]
fn a_grid_file_that_never_ends_is_refused() {
    let o = sweep_within(&["plan", "/dev/zero"], 30);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(e.contains("/dev/zero") && e.contains("larger than"), "{e}");
}

/// A radius of 1e299 m once sent the step rule's eigenvalue iteration into an endless loop (the
/// iteration now has a limit, `step_size::MAX_SCHUR_ITERATIONS`); such a value is now refused by its
/// range before any plant is built, with a fixed step as with the automatic one.
#[test]
fn an_absurd_radius_is_refused_by_its_range_not_a_hang() {
    for step in ["step = \"auto\"\n", ""] {
        let g = grid(
            "huge-radius",
            &format!(
                "[sweep]\nscenario = \"steady\"\n{step}[base]\n\"converter.r_pump\" = 1e299\n"
            ),
        );
        let o = sweep_within(&["plan", g.to_str().unwrap()], 60);
        assert_eq!(o.status.code(), Some(1), "{step:?}: {}", text(&o));
        let e = stderr(&o);
        assert!(
            e.contains("converter.r_pump") && e.contains("within [0.01, 1] m"),
            "{e}"
        );
    }
}

/// Within rounding of the mass-matrix bound, validation and the plant's factorisation may round
/// differently: either way the outcome is a clean result or a clean error, never a panic.
#[test]
fn densities_at_the_mass_matrix_bound_never_panic() {
    use sweep::model::params::DrivelineParams;
    use sweep::scenario::{Instance, Scenario, SteadySettings};
    // The bound for the default geometry, from the validation message.
    let mut p = DrivelineParams::default();
    // A 1 m² flow area puts the bound (≈ 794 kg/m³) inside the density's own range.
    p.converter.flow_area = 1.0;
    p.converter.density = 3000.0;
    let msg = p.validate().unwrap_err().to_string();
    let bound: f64 = msg
        .split("must be < ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no bound in {msg}"));
    let mut rho = bound * (1.0 - 64.0 * f64::EPSILON);
    let (mut ok, mut refused) = (0, 0);
    while rho < bound * (1.0 + 64.0 * f64::EPSILON) {
        p.converter.density = rho;
        match Instance::prepare(&p, &Scenario::Steady(SteadySettings::default())) {
            Ok(_) => ok += 1,
            Err(e) => {
                assert!(e.to_string().contains("converter.density"), "{e}");
                refused += 1;
            }
        }
        rho = f64::from_bits(rho.to_bits() + 7);
    }
    assert!(ok > 0 && refused > 0, "ok {ok}, refused {refused}");
}

#[test]
fn an_automatic_step_below_the_floor_is_refused() {
    let g = grid(
        "stiff-stop",
        // The stiffest, most damped input shaft on the lightest admitted inertia, all within their
        // ranges: |λ| ≈ 7.9e7 s⁻¹.
        "[sweep]\nscenario = \"steady\"\nstep = \"auto\"\n[base]\n\"transmission.input_inertia\" = 1e-6\n\"transmission.stages.0.stiffness\" = 1e10\n\"transmission.stages.0.damping\" = 1e6\n",
    );
    let o = sweep_within(&["plan", g.to_str().unwrap()], 60);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        e.contains("below the floor of 1e-7 s") && e.contains("fixed `step`"),
        "{e}"
    );
}

/// A grid far beyond any study (here 2e5 instances at the smallest step, 1.2e13 instance-steps) is
/// refused by `sweep run` with its estimate before any folder exists, unless `--force`; `sweep
/// plan` shows the plan and says that a run would need `--force`.
#[test]
fn a_grid_above_the_size_limit_is_refused_without_force_and_plan_says_so() {
    let g = grid(
        "too-large",
        // settle_s = 4 written out (the default until 2026-12-24): 1.2e13 instance-steps, above the
        // limit; with today's 2 s default the grid would be 8e12, below it.
        "[sweep]\nscenario = \"steady\"\nstep = 1e-7\n[sweep.steady]\nsettle_s = 4\n[axes]\n\"controller.slip_rpm\" = { linspace = [0, 80, 500] }\n\"operating.speed_rpm\" = { linspace = [1000, 1500, 400] }\n",
    );
    let out = g.with_file_name("out");
    let o = sweep_within(
        &[
            "run",
            g.to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ],
        120,
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        e.contains("1.2")
            && e.contains("instance-steps")
            && e.contains("limit of 1e13")
            && e.contains("--force"),
        "{e}"
    );
    assert!(!out.exists(), "a refused run made its folder");
    let o = sweep_within(&["plan", g.to_str().unwrap()], 120);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(
        stderr(&o).contains("note:") && stderr(&o).contains("--force"),
        "{}",
        text(&o)
    );
}
