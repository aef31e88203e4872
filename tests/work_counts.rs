//! Counted work (issue 16, item 6): the instance-steps each instance integrated, split at its
//! measuring start (`Settling::steps`, `results::manifest::WorkCounts`), on the CPU and the device,
//! and their sums per session in manifest.json and per instance in summary.md.

use std::fs;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use sweep::integrate::{cpu, gpu};
use sweep::metrics::InstanceResult;
use sweep::model::params::DrivelineParams;
use sweep::results::manifest::{Manifest, WorkCounts};
use sweep::scenario::{AdaptiveSettle, Instance, RampSettings, Scenario, SteadySettings};

use crate::cases::{col, csv_rows, random_instances, s, scratch_dir, sweep, text, BIN, ROOT};

/// Steps begun up to time `t_s` on the grid of `dt`: the grid step `t_s` falls in counted, i.e.
/// ⌈t/dt⌉. `Settling::steps` is this count, taken from the step counter rather than from the time.
fn steps_begun(t_s: f64, dt: f64) -> u64 {
    (t_s / dt).ceil() as u64
}

fn settle_steps(r: &InstanceResult) -> u64 {
    r.settle.expect("measuring began").steps
}

/// A fixed settle of `settle_s` measures from the first revolution boundary after it: the steps
/// before are ⌈settle_time_s/dt⌉ (≥ settle_s/dt, less than a revolution more), the steps after are
/// the window's duration over dt; adaptive settling on the same instance counts fewer settling steps,
/// again ⌈settle_time_s/dt⌉; a ramp counts all its steps as measuring.
#[test]
fn instance_steps_split_at_the_measuring_start_on_the_cpu() {
    let dt = 1e-4;
    let settings = |adaptive| SteadySettings {
        settle_s: 4.0,
        window_revs: 4,
        adaptive,
        ..Default::default()
    };
    let p = DrivelineParams::default();
    let fixed = Instance::prepare(&p, &Scenario::Steady(settings(None))).unwrap();
    let adaptive = Instance::prepare(
        &p,
        &Scenario::Steady(settings(Some(AdaptiveSettle::default()))),
    )
    .unwrap();
    let r = cpu::run_all::<f64>(&[fixed, adaptive], dt);
    let rev_steps = 60.0 / p.operating.speed_rpm / dt;
    for (name, r) in [("fixed", &r[0]), ("adaptive", &r[1])] {
        let st = r.settle.unwrap();
        assert_eq!(st.steps, steps_begun(st.time_s, dt), "{name}: {st:?}");
        let w = WorkCounts::of_instance(r.steps, Some(st.steps), true);
        assert_eq!(w.total(), r.steps);
        let window = r.windows[0].as_ref().unwrap();
        let measured = window.duration_s / dt;
        assert!(
            (w.measuring as f64 - measured).abs() <= 1.0,
            "{name}: {} measuring steps, the window lasts {measured} steps",
            w.measuring
        );
        eprintln!(
            "{name}: settle at {} s, {} settling + {} measuring steps",
            st.time_s, w.settling, w.measuring
        );
    }
    let (f, a) = (settle_steps(&r[0]), settle_steps(&r[1]));
    assert!(
        f as f64 >= 4.0 / dt && (f as f64) < 4.0 / dt + 1.5 * rev_steps,
        "fixed: {f} settling steps for settle_s = 4 s"
    );
    assert!(
        r[1].settle.unwrap().settled == Some(true) && a < f,
        "adaptive {a} settling steps, fixed {f}"
    );
    // A ramp has no settling phase.
    let ramp = Instance::prepare(
        &p,
        &Scenario::Ramp(RampSettings {
            from_rpm: 1000.0,
            to_rpm: 1100.0,
            duration_s: 1.0,
            hold_s: 0.1,
            window_rpm: 50.0,
            ..Default::default()
        }),
    )
    .unwrap();
    let r = cpu::run_all::<f64>(&[ramp], dt);
    assert_eq!(r[0].settle, None);
    assert_eq!(
        WorkCounts::of_instance(r[0].steps, None, false),
        WorkCounts {
            settling: 0,
            measuring: r[0].steps
        }
    );
    assert_eq!(r[0].steps, (1.1 / dt).round() as u64);
}

/// The device counts its own steps (its step counter, and the count at the measuring start kept
/// in its control block): on fixed-settle instances, adaptive ones and ramps the counts equal the
/// CPU reference's. In f32 a revolution boundary near a grid point may fall one step later or
/// earlier (tests/gpu_vs_cpu.rs holds the total steps to 1 for the same reason), and an adaptive
/// instance may settle a revolution apart (its per-revolution means near a tolerance): those are
/// counted and bounded, the rest must be equal.
#[test]
fn device_step_counts_equal_the_cpu_reference() {
    let Some(mut ctx) = crate::gpu_vs_cpu::context() else {
        return;
    };
    let dt = 1e-4;
    let mut insts = random_instances(
        48,
        77,
        SteadySettings {
            settle_s: 0.5,
            window_revs: 4,
            ..Default::default()
        },
    );
    let adaptive = random_instances(
        16,
        78,
        SteadySettings {
            settle_s: 1.5,
            window_revs: 4,
            adaptive: Some(AdaptiveSettle {
                revs: 4,
                ..Default::default()
            }),
            ..Default::default()
        },
    );
    insts.extend(adaptive);
    let ramp = RampSettings {
        from_rpm: 1000.0,
        to_rpm: 1100.0,
        duration_s: 0.6,
        hold_s: 0.1,
        window_rpm: 50.0,
        ..Default::default()
    };
    for slip in [0.0, 20.0] {
        let mut p = DrivelineParams::default();
        p.controller.slip_rpm = slip;
        insts.push(Instance::prepare(&p, &Scenario::Ramp(ramp.clone())).unwrap());
    }
    let (g, _) = gpu::run(&mut ctx, &insts, dt).expect("GPU run");
    let c = cpu::run_all::<f64>(&insts, dt);
    let (mut equal, mut near) = (0, 0);
    for (k, (a, b)) in g.iter().zip(&c).enumerate() {
        let (sa, sb) = (a.settle.map(|x| x.steps), b.settle.map(|x| x.steps));
        assert_eq!(sa.is_some(), sb.is_some(), "instance {k}");
        if sa == sb && a.steps == b.steps {
            equal += 1;
            continue;
        }
        let same_start = match (a.settle, b.settle) {
            (Some(x), Some(y)) => (x.time_s - y.time_s).abs() < 1e-3,
            _ => true,
        };
        if same_start {
            // The same boundary, moved across a grid point by f32 rounding.
            assert!(
                sa.unwrap_or(0).abs_diff(sb.unwrap_or(0)) <= 1 && a.steps.abs_diff(b.steps) <= 1,
                "instance {k}: GPU {sa:?}/{} CPU {sb:?}/{}",
                a.steps,
                b.steps
            );
            near += 1;
        } else {
            assert!(
                k >= 48,
                "instance {k}: a fixed settle starts at the same boundary"
            );
        }
    }
    let n = insts.len();
    eprintln!("device step counts: {equal}/{n} equal to the CPU's, {near} one step apart");
    assert!(equal * 10 >= 9 * n, "{equal} of {n} equal");
    // The two ramps integrate their whole schedule on both.
    for (a, b) in g[n - 2..].iter().zip(&c[n - 2..]) {
        assert_eq!((a.steps, a.settle), (b.steps, b.settle));
    }
}

fn journal_lines(dir: &Path) -> usize {
    fs::read_to_string(dir.join("journal.jsonl"))
        .map(|t| t.lines().count())
        .unwrap_or(0)
}

/// The instance-steps of the journal's records so far (the header skipped).
fn journal_work(dir: &Path) -> (usize, WorkCounts) {
    let mut w = WorkCounts::default();
    let mut n = 0;
    for line in fs::read_to_string(dir.join("journal.jsonl"))
        .unwrap()
        .lines()
        .skip(1)
    {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let (steps, settling) = (
            v["steps"].as_u64().unwrap(),
            v["settling_steps"].as_u64().unwrap(),
        );
        w.add(&WorkCounts {
            settling,
            measuring: steps - settling,
        });
        n += 1;
    }
    (n, w)
}

fn session_work(m: &Manifest) -> Vec<WorkCounts> {
    m.sessions
        .iter()
        .map(|x| x.instance_steps.expect("counted"))
        .collect()
}

/// End to end on the CPU (`tests/data/resume.toml`, 480 instances in batches of 16): the session's
/// instance-steps are the sum over its instances (settling: ⌈settle_time_s/dt⌉ from metrics.csv
/// exactly; measuring: each window's duration over dt, to a step); summary.md shows the mean and
/// maximum per instance; a run stopped after a few batches and resumed records in its first
/// session what its journal then held and in its second only the rest; a manifest without the
/// counts (an older folder) still reads.
#[test]
fn sessions_count_what_they_integrated_and_summary_md_shows_it_per_instance() {
    let dir = scratch_dir("work", "resume");
    let grid = "tests/data/resume.toml";
    let dt = 2e-4;
    let reference = dir.join("reference");
    let o = sweep(&["run", grid, "--out", s(&reference), "--no-plots"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let m = Manifest::read(&reference.join("manifest.json")).unwrap();
    let [whole] = session_work(&m)[..] else {
        panic!("one session: {:?}", m.sessions)
    };
    let (h, rows) = csv_rows(&reference.join("metrics.csv"));
    let (ct, cd) = (col(&h, "settle_time_s"), col(&h, "duration_s"));
    let settling: u64 = rows
        .iter()
        .map(|r| steps_begun(r[ct].parse().unwrap(), dt))
        .sum();
    let measured: f64 = rows
        .iter()
        .map(|r| r[cd].parse::<f64>().unwrap() / dt)
        .sum();
    assert_eq!(whole.settling, settling);
    assert!(
        (whole.measuring as f64 - measured).abs() <= rows.len() as f64,
        "{} measuring steps, the windows last {measured}",
        whole.measuring
    );
    let per = m.instance_steps.expect("per instance");
    assert_eq!((per.instances, per.sum), (480, whole));
    assert!(per.max.settling >= (0.5 / dt) as u64 && per.max.measuring > 0);
    let summary = fs::read_to_string(reference.join("summary.md")).unwrap();
    let (mean_s, mean_m) = per.mean();
    for want in [
        format!("| mean | {mean_s:.1} | {mean_m:.1} |"),
        format!("| max | {} | {} |", per.max.settling, per.max.measuring),
        format!(
            "| run | 480 | {} | {} | {:.3e} |",
            whole.settling,
            whole.measuring,
            whole.total() as f64 / m.sessions[0].timings_s.integrate
        ),
    ] {
        assert!(summary.contains(&want), "{want} in\n{summary}");
    }

    // Stopped by SIGINT after a few batches, then resumed.
    let out = dir.join("resumed");
    let args = ["run", grid, "--out", s(&out), "--no-plots"];
    let mut child = Command::new(BIN)
        .args(args)
        .current_dir(ROOT)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while journal_lines(&out) < 1 + 3 * 16 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "ended before 3 batches"
        );
        assert!(t0.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(5));
    }
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    assert_eq!(child.wait().unwrap().code(), Some(130));
    let (first_n, first) = journal_work(&out);
    assert!(first_n < 480, "stopped midway: {first_n}");
    let m1 = Manifest::read(&out.join("manifest.json")).unwrap();
    assert_eq!(session_work(&m1), vec![first]);
    assert_eq!(m1.instance_steps, None, "per instance only when complete");
    let mut resume = args.to_vec();
    resume.push("--resume");
    let o = sweep(&resume);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let m2 = Manifest::read(&out.join("manifest.json")).unwrap();
    let sessions = session_work(&m2);
    let rest = WorkCounts {
        settling: whole.settling - first.settling,
        measuring: whole.measuring - first.measuring,
    };
    assert_eq!(
        sessions,
        vec![first, rest],
        "the resume counts only its own"
    );
    assert_eq!(m2.sessions[1].ran, 480 - first_n);
    assert_eq!(m2.instance_steps, m.instance_steps);

    // A manifest of a folder written before the counts.
    let mut v: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("instance_steps");
    for x in v["sessions"].as_array_mut().unwrap() {
        x.as_object_mut().unwrap().remove("instance_steps");
    }
    let old = Manifest::parse(Path::new("old.json"), &v.to_string()).unwrap();
    assert!(old.instance_steps.is_none() && old.sessions[0].instance_steps.is_none());
    fs::remove_dir_all(&dir).unwrap();
}
