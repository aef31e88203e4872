//! `[sweep] search` end to end (the built-in NSGA-II, src/search/): the results it writes, its
//! designs being exactly the grid's instances (objectives equal to the exhaustive run's), a search
//! killed with SIGKILL and resumed ending with the same final front as an uninterrupted one, and
//! the grid errors of a search the grid cannot run.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use sweep::grid::SweepPlan;

use crate::cases::s;
use crate::cases::{col, csv_rows, run_cpu, sweep, text, BIN, ROOT};

fn scratch(name: &str) -> PathBuf {
    crate::cases::scratch_dir("search-cli", name)
}

/// Two speed windows × a damper stiffness × slip, short steady windows (a second of CPU).
const GRID: &str = r#"
[sweep]
name = "search-small"
scenario = "steady"
step = 1e-4
search = { method = "nsga2", population = 8, generations = 6, seed = 3 }
[sweep.steady]
settle_s = 0.5
window_revs = 4
[base]
"operating.torque" = 150
[axes]
"operating.speed_rpm" = [1250, 1400]
"damper.k1_nm_per_deg" = [10, 15, 20]
"controller.slip_rpm" = { range = [0, 50], step = 5 }
[objectives]
minimise = ["fuel_index", "nvh_index"]
decision = ["damper.k1_nm_per_deg", "controller.slip_rpm"]
"#;

fn journal_lines(out: &Path) -> usize {
    fs::read_to_string(out.join("search/journal.jsonl"))
        .map(|t| t.lines().count())
        .unwrap_or(0)
}

#[test]
fn a_search_writes_its_front_from_the_grids_own_instances_and_resumes_after_sigkill_to_the_same_front(
) {
    let dir = scratch("resume");
    let grid = dir.join("small.toml");
    fs::write(&grid, GRID).unwrap();
    let whole = dir.join("whole");
    let run = |out: &Path| {
        vec![
            "run".to_string(),
            s(&grid).into(),
            "--out".into(),
            s(out).into(),
            "--backend".into(),
            "cpu".into(),
        ]
    };
    let args = run(&whole);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = sweep(&args);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        stdout.trim(),
        format!(
            "results: {} (6 generations, 96 evaluations; front.csv, generations.csv)",
            whole.join("search").display()
        )
    );
    let front = fs::read_to_string(whole.join("search/front.csv")).unwrap();
    let generations = fs::read_to_string(whole.join("search/generations.csv")).unwrap();
    let (gh, grows) = csv_rows(&whole.join("search/generations.csv"));
    assert_eq!(
        gh,
        [
            "operating.speed_rpm",
            "generation",
            "evaluations",
            "front_size",
            "hypervolume",
            "reference_fuel_index",
            "reference_nvh_index"
        ]
    );
    assert_eq!(grows.len(), 2 * 6, "one row per window and generation");
    assert_eq!(grows[5][2], "48", "8 × 6 evaluations in a window");

    // Every front point is the grid's instance with the same objectives (value genes draw from
    // exactly the instances of the exhaustive run).
    let grid_out = dir.join("grid");
    let o = sweep(&[
        "run",
        s(&grid),
        "--exhaustive",
        "--out",
        s(&grid_out),
        "--backend",
        "cpu",
        "--no-plots",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let (mh, mrows) = csv_rows(&grid_out.join("metrics.csv"));
    assert_eq!(mrows.len(), 2 * 3 * 11);
    let (fh, frows) = csv_rows(&whole.join("search/front.csv"));
    assert!(!frows.is_empty());
    let keys = [
        "operating.speed_rpm",
        "damper.k1_nm_per_deg",
        "controller.slip_rpm",
        "fuel_index",
        "nvh_index",
    ];
    for r in &frows {
        let hit = mrows
            .iter()
            .any(|m| keys.iter().all(|k| m[col(&mh, k)] == r[col(&fh, k)]));
        assert!(
            hit,
            "front point {r:?} is no instance of the exhaustive run"
        );
    }

    // SIGKILL after two generations, a torn journal line, then --resume: the same files.
    let out = dir.join("killed");
    let args = run(&out);
    let mut child = Command::new(BIN)
        .args(&args)
        .current_dir(ROOT)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while journal_lines(&out) < 3 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the search ended before the kill"
        );
        assert!(t0.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(journal_lines(&out) < 7, "the kill came before the end");
    let mut j = fs::OpenOptions::new()
        .append(true)
        .open(out.join("search/journal.jsonl"))
        .unwrap();
    std::io::Write::write_all(&mut j, b"{\"generation\":9,\"wind").unwrap();
    drop(j);
    // Without --resume the folder is refused, not overwritten.
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = sweep(&args);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("--resume"), "{}", text(&o));
    let mut resume = args.clone();
    resume.push("--resume");
    let o = sweep(&resume);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(
        text(&o).contains("dropped the incomplete last line"),
        "{}",
        text(&o)
    );
    assert_eq!(
        fs::read_to_string(out.join("search/front.csv")).unwrap(),
        front
    );
    assert_eq!(
        fs::read_to_string(out.join("search/generations.csv")).unwrap(),
        generations
    );
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn a_search_the_grid_cannot_run_is_refused_with_its_line() {
    let with = |search: &str, extra: &str| {
        GRID.replace(
            "search = { method = \"nsga2\", population = 8, generations = 6, seed = 3 }",
            search,
        ) + extra
    };
    let cases = [
        (
            with("search = { method = \"nsga3\", population = 8, generations = 6, seed = 3 }", ""),
            "nsga2",
        ),
        (
            with("search = { method = \"nsga2\", population = 1, generations = 6, seed = 3 }", ""),
            "population size within [2, 1000000]",
        ),
        (
            with("search = { method = \"nsga2\", population = 8, generations = 6 }", ""),
            "seed",
        ),
        (
            with("search = { method = \"nsga2\", population = 8, generations = 6, seed = 1, eta = 3 }", ""),
            "crossover_eta",
        ),
        (
            GRID.replace(
                "minimise = [\"fuel_index\", \"nvh_index\"]",
                "minimise = [\"fuel_index\", \"nvh_index\", \"nvh_abs\"]",
            ),
            "exactly two objectives",
        ),
        (
            GRID.replace("decision = [\"damper.k1_nm_per_deg\", \"controller.slip_rpm\"]\n", "")
                .replace("minimise", "decision = []\nminimise"),
            "at least one decision axis",
        ),
    ];
    for (text, want) in cases {
        let e = SweepPlan::parse(&text, "g.toml").unwrap_err().to_string();
        assert!(
            e.contains("g.toml:") && e.contains(want),
            "want `{want}` in: {e}"
        );
    }
    let ok = SweepPlan::parse(GRID, "g.toml").unwrap();
    assert_eq!(ok.search.unwrap().population, 8);
}

/// A search may minimise a fuel metric (computed on the host from the fuel map) and an order level
/// (`[sweep] orders`): every front point is the exhaustive run's instance with the same two values.
#[test]
fn a_search_minimises_a_fuel_metric_and_an_order_level_as_the_exhaustive_run_has_them() {
    let dir = scratch("fuel-order");
    let grid = dir.join("fuel-order.toml");
    let map = Path::new(ROOT).join("maps/bsfc-advisor-saturn-1.9l.csv");
    fs::write(
        &grid,
        format!(
            r#"
[sweep]
name = "search-fuel-order"
scenario = "steady"
step = 1e-4
search = {{ method = "nsga2", population = 4, generations = 3, seed = 5 }}
[sweep.steady]
settle_s = 0.5
window_revs = 4
[base]
"operating.torque" = 150
"operating.speed_rpm" = 1250
"engine.fuel_map" = {{ file = "{}" }}
[axes]
"damper.k1_nm_per_deg" = [10, 20]
"controller.slip_rpm" = {{ range = [0, 50], step = 10 }}
[objectives]
minimise = ["fuel_extra_g_per_h", "level_rim_o4_db"]
decision = ["damper.k1_nm_per_deg", "controller.slip_rpm"]
"#,
            map.display()
        ),
    )
    .unwrap();
    let (searched, exhaustive) = (dir.join("search"), dir.join("grid"));
    for (out, extra) in [(&searched, &[][..]), (&exhaustive, &["--exhaustive"][..])] {
        let o = run_cpu(&grid, out, extra);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    }
    let (mh, mrows) = csv_rows(&exhaustive.join("metrics.csv"));
    let (fh, frows) = csv_rows(&searched.join("search/front.csv"));
    assert!(!frows.is_empty());
    let keys = [
        "damper.k1_nm_per_deg",
        "controller.slip_rpm",
        "fuel_extra_g_per_h",
        "level_rim_o4_db",
    ];
    for r in &frows {
        for k in &keys[2..] {
            let v: f64 = r[col(&fh, k)].parse().unwrap();
            assert!(v.is_finite(), "{k} = {v} in {r:?}");
        }
        let hit = mrows
            .iter()
            .any(|m| keys.iter().all(|k| m[col(&mh, k)] == r[col(&fh, k)]));
        assert!(
            hit,
            "front point {r:?} is no instance of the exhaustive run"
        );
    }
    let _ = fs::remove_dir_all(&dir);
}
