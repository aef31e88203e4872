//! Reference cases: parameters and the scenario that go with a known answer.

use sweep::integrate::cpu;
use sweep::metrics::{InstanceResult, WindowMetrics};
use sweep::model::params::DrivelineParams;
use sweep::scenario::{Instance, RampSettings, Scenario, SteadySettings};

/// The thesis chapter-6 operating point: 1250 rpm, 150 N m mean torque, 5th gear.
pub fn steady_1250(slip_rpm: f64) -> DrivelineParams {
    let mut p = DrivelineParams::default();
    p.controller.slip_rpm = slip_rpm;
    p
}

pub fn run_steady(p: &DrivelineParams, dt: f64) -> InstanceResult {
    let inst =
        Instance::prepare(p, &Scenario::Steady(SteadySettings::default())).expect("equilibrium");
    cpu::run_instance::<f64>(&inst, dt, |_| {})
}

pub fn steady_window(p: &DrivelineParams, dt: f64) -> WindowMetrics {
    let r = run_steady(p, dt);
    assert_eq!(r.status.label(), "completed", "{:?}", r.status);
    r.windows[0].clone().expect("the window was filled")
}

/// The thesis ramp: flat road, 900 → 1600 rpm in 14 s, 10 rpm windows.
pub fn ramp(slip_rpm: f64) -> (Vec<[f64; 2]>, InstanceResult) {
    let mut p = DrivelineParams::default();
    p.controller.slip_rpm = slip_rpm;
    p.operating.load = sweep::model::params::LoadSpec::Grade;
    p.operating.grade_sin = 0.0;
    let settings = RampSettings::default();
    let inst =
        Instance::prepare(&p, &Scenario::Ramp(settings.clone())).expect("equilibrium at 900 rpm");
    (
        settings.windows_rpm(),
        cpu::run_instance::<f64>(&inst, 1e-4, |_| {}),
    )
}

/// A small deterministic generator (SplitMix64) so the random cases are reproducible.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.range(0.0, 1.0) < p
    }
}

/// `n` random steady instances spanning slips 0–60 rpm, loads, speeds 900–1600 rpm, damper angles
/// (including φ_1 > φ_2), open and partially applied clutches, side-shaft backlash and rigid tyres.
/// Instances without an equilibrium are skipped (the generator keeps drawing).
pub fn random_instances(n: usize, seed: u64, settings: SteadySettings) -> Vec<Instance> {
    use sweep::model::params::ControlLaw;
    let mut rng = Rng(seed);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let mut p = DrivelineParams::default();
        p.operating.speed_rpm = rng.range(900.0, 1600.0);
        p.operating.torque = rng.range(40.0, 250.0);
        p.damper.phi1_deg = rng.range(8.0, 30.0);
        p.damper.phi2_deg = rng.range(10.0, 30.0);
        p.controller.slip_rpm = if rng.chance(0.15) {
            0.0
        } else {
            rng.range(1.0, 60.0)
        };
        if rng.chance(0.1) {
            p.controller.law = ControlLaw::Fixed;
            p.controller.command = if rng.chance(0.3) {
                0.0
            } else {
                rng.range(0.2, 0.8)
            };
            p.operating.torque = rng.range(20.0, 70.0);
        }
        if rng.chance(0.2) {
            p.side_shafts.backlash_deg = rng.range(0.0, 2.0);
        }
        p.vehicle.rigid_tyres = rng.chance(0.1);
        if let Ok(inst) = Instance::prepare(&p, &Scenario::Steady(settings.clone())) {
            out.push(inst);
        }
    }
    out
}

/// The prepared steady instance at the 1250 rpm / 150 N m point with `slip_rpm`.
pub fn steady_instance(slip_rpm: f64) -> Instance {
    Instance::prepare(
        &steady_1250(slip_rpm),
        &Scenario::Steady(SteadySettings::default()),
    )
    .expect("equilibrium")
}

/// The `sweep` binary under test and the crate root it runs in (tests/cli.rs, tests/table.rs).
pub const BIN: &str = env!("CARGO_BIN_EXE_sweep");
pub const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Runs `sweep ARGS` in the crate root.
pub fn sweep(args: &[&str]) -> std::process::Output {
    std::process::Command::new(BIN)
        .args(args)
        .current_dir(ROOT)
        .output()
        .expect("the sweep binary runs")
}

/// `sweep run GRID --backend cpu --out OUT --no-plots -q EXTRA…`: the quiet CPU run of a test grid.
pub fn run_cpu(
    grid: &std::path::Path,
    out: &std::path::Path,
    extra: &[&str],
) -> std::process::Output {
    let mut args = vec![
        "run",
        s(grid),
        "--backend",
        "cpu",
        "--out",
        s(out),
        "--no-plots",
        "-q",
    ];
    args.extend(extra);
    sweep(&args)
}

/// Both output streams of a run, for assertion messages.
pub fn text(o: &std::process::Output) -> String {
    format!(
        "stdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A private copy of the results folder `src` named `name` beside it (tests run in parallel and
/// write into their copies).
pub fn copy_results(src: &std::path::Path, name: &str) -> std::path::PathBuf {
    let d = src.with_file_name(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    for f in ["metrics.csv", "manifest.json", "summary.md"] {
        std::fs::copy(src.join(f), d.join(f)).unwrap();
    }
    if src.join("metrics.parquet").exists() {
        std::fs::copy(src.join("metrics.parquet"), d.join("metrics.parquet")).unwrap();
    }
    d
}

/// Header and rows of a small CSV file, read through the results contract.
pub fn csv_rows(p: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let t = sweep::results::CsvTable::read(p).unwrap_or_else(|e| panic!("{e}"));
    (t.header, t.rows)
}

/// The index of column `name`.
pub fn col(h: &[String], name: &str) -> usize {
    h.iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

/// A JSON file.
/// A fresh, empty scratch folder `sweep-{group}-{pid}-{name}` in the system's temp directory (any
/// leftover of an earlier run removed).
pub fn scratch_dir(group: &str, name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("sweep-{group}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A path as text (the tests' paths are UTF-8).
pub fn s(p: &std::path::Path) -> &str {
    p.to_str().unwrap()
}

pub fn json(p: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// A tiny steady study (2 speeds × 6 slips, short settling: about a second on the CPU), run once
/// per test process by the real binary with its plots; the table and plot tests work on copies.
pub const TINY_GRID: &str = r#"
[sweep]
name = "tiny-study"
scenario = "steady"
step = 1e-4

[sweep.steady]
settle_s = 0.5
window_revs = 4

[base]
"operating.torque" = 150

[axes]
"operating.speed_rpm" = [1250, 1350]
"controller.slip_rpm" = [0, 10, 20, 30, 40, 50]
"#;

/// The results folder of [`TINY_GRID`], run once (CPU backend, plots on).
pub fn tiny_study() -> &'static std::path::Path {
    static DIR: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("sweep-tiny-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let grid = d.join("grid.toml");
        std::fs::write(&grid, TINY_GRID).unwrap();
        let out = d.join("run");
        let o = sweep(&[
            "run",
            grid.to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        assert!(text(&o).contains("plots: "), "{}", text(&o));
        out
    })
}

/// Records the current metrics.csv of the complete folder `dir` in its manifest's checksums, as a
/// run that wrote those rows would have (for tests that plant rows of their own).
pub fn reseal(dir: &std::path::Path) {
    let mp = dir.join("manifest.json");
    let mut m = json(&mp);
    let sum = sweep::grid::fnv1a64(&std::fs::read(dir.join("metrics.csv")).unwrap());
    m["files"]["fnv1a64"]["metrics.csv"] = format!("{sum:016x}").into();
    std::fs::write(&mp, serde_json::to_string_pretty(&m).unwrap()).unwrap();
}
