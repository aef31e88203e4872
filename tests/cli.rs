//! The command line end to end (issue 4): the results folder of `sweep run`, `sweep plan`, the
//! corpus of malformed grids, a killed run resumed to identical results, shards merged to one run,
//! and a property test that the grid parser never panics.
//!
//! Every test runs the real binary (`CARGO_BIN_EXE_sweep`) in the crate root, on the CPU backend
//! (bit-reproducible), with small grids: the whole file takes seconds in release mode.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use proptest::prelude::*;
use sweep::grid::SweepPlan;

use crate::cases::s;
use crate::cases::{sweep, text, BIN, ROOT};

fn scratch(name: &str) -> PathBuf {
    crate::cases::scratch_dir("cli", name)
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
}

fn lines_sorted(csv: &str) -> Vec<&str> {
    let mut l: Vec<&str> = csv.lines().skip(1).collect();
    l.sort();
    l
}

#[test]
fn quick_grid_writes_a_complete_results_folder() {
    let dir = scratch("quick");
    let out = dir.join("run");
    let o = sweep(&[
        "run",
        "grids/quick.toml",
        "--out",
        s(&out),
        "--backend",
        "cpu",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let mut names: Vec<String> = fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "manifest.json",
            "metrics.csv",
            "metrics.parquet",
            "plots",
            "summary.md"
        ],
        "no journal or temp files left (plots/: tests/plot.rs)"
    );

    let csv = fs::read_to_string(out.join("metrics.csv")).unwrap();
    let (header, rows) = crate::cases::csv_rows(&out.join("metrics.csv"));
    assert_eq!(
        &header[..9],
        [
            "id",
            "operating.speed_rpm",
            "controller.slip_rpm",
            "window",
            "window_lo_rpm",
            "window_hi_rpm",
            "settle_time_s",
            "settled",
            "status"
        ]
    );
    for m in sweep::metrics::WindowMetrics::columns_names() {
        assert!(header.iter().any(|h| h == m), "column {m}");
    }
    assert_eq!(
        rows.len(),
        3 * 16,
        "one row per instance (steady: one window)"
    );
    let fuel = header.iter().position(|h| h == "fuel_index").unwrap();
    for r in &rows {
        assert_eq!(r.len(), header.len());
        assert_eq!(r[0].len(), 16, "64-bit hex id");
        assert_eq!(r[8], "completed");
        assert!(
            r[4].is_empty() && r[5].is_empty(),
            "steady windows have no rpm bounds: empty cells, not NaN"
        );
        let settle: f64 = r[6].parse().unwrap();
        assert!(
            (2.0..2.1).contains(&settle) && r[7].is_empty(),
            "a fixed settle: the window starts at the first boundary after settle_s = 2 s (the default), no flag"
        );
        let f: f64 = r[fuel].parse().unwrap();
        assert!((0.99..1.2).contains(&f), "fuel index {f}");
    }
    assert!(!csv.contains("NaN") && !csv.contains("inf"));
    // Plan order: speed slowest, slip fastest; swept numbers are written as floats.
    assert_eq!(
        (&*rows[0][1], &*rows[0][2], &*rows[1][2], &*rows[16][1]),
        ("1100.0", "0.0", "1.0", "1250.0")
    );

    let m = manifest(&out);
    assert_eq!(m["state"], "complete");
    assert_eq!(m["status_counts"]["completed"], 48);
    assert_eq!(m["instances"]["plan"], 48);
    assert_eq!(m["backend"]["kind"], "cpu-f64");
    // No `step` in grids/quick.toml: the automatic rule, its accuracy bound at 1400 rpm binding.
    let accuracy = 1.0 / (sweep::integrate::step_size::STEPS_PER_PERIOD * 6.0 * 1400.0 / 60.0);
    assert_eq!(m["step"]["source"], "default");
    let dt = m["step"]["dt_s"].as_f64().unwrap();
    assert!((dt / accuracy - 1.0).abs() < 1e-12, "{dt} vs {accuracy}");
    assert_eq!(m["resolved_base"]["operating"]["torque"], 150.0);
    assert!(
        m["grid"].as_str().unwrap().contains("[axes]"),
        "the grid as given"
    );
    // Every stage's time is recorded (its value is a duration, not something to assert).
    for stage in ["plan", "step", "prepare", "integrate", "write", "finalize"] {
        assert!(m["timings_s"][stage].is_f64(), "timing {stage}");
    }
    let summary = fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("| completed | 48 |"), "{summary}");

    // A second run into the same folder is refused; --resume finds nothing to do.
    let o = sweep(&[
        "run",
        "grids/quick.toml",
        "--out",
        s(&out),
        "--backend",
        "cpu",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("--resume"), "{}", text(&o));
    let o = sweep(&[
        "run",
        "grids/quick.toml",
        "--out",
        s(&out),
        "--backend",
        "cpu",
        "--resume",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("nothing to do"), "{}", text(&o));
    assert_eq!(fs::read_to_string(out.join("metrics.csv")).unwrap(), csv);
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn plan_and_dry_run_report_and_write_nothing() {
    let dir = scratch("plan");
    let o = sweep(&["plan", "grids/thesis-ch6.toml"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let t = text(&o);
    for want in [
        "instances: 255",
        "axis: controller.slip_rpm × 51",
        "s (default); the automatic rule gives",
        "the automatic rule gives",
        "estimate:",
        "memory:",
    ] {
        assert!(t.contains(want), "`{want}` in\n{t}");
    }
    let out = dir.join("dry");
    let o = sweep(&[
        "run",
        "grids/damper-endstops.toml",
        "--dry-run",
        "--out",
        s(&out),
        "--shard",
        "2/3",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(
        text(&o).contains("instances: 39, shard 2/3:"),
        "{}",
        text(&o)
    );
    assert!(!out.exists());
    // Usage errors are setup errors: exit 1.
    for args in [
        &["run"][..],
        &["run", "grids/quick.toml", "--shard", "4/3"],
        &["run", "grids/quick.toml", "--backend", "tpu"],
    ] {
        let o = sweep(args);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", text(&o));
    }
    fs::remove_dir_all(&dir).unwrap();
}

/// Each file of tests/data/bad starts with `# expect: LINE:COL: message`.
#[test]
fn malformed_grids_name_file_line_column_and_create_no_folder() {
    let dir = scratch("bad");
    let mut files: Vec<PathBuf> = fs::read_dir(Path::new(ROOT).join("tests/data/bad"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(files.len() >= 20, "a corpus of at least 20 malformed grids");
    let mut failures = Vec::new();
    for f in &files {
        let src = fs::read_to_string(f).unwrap();
        let expect = src
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{}: no expect line", f.display()));
        let (pos, message) = expect.split_at(expect.find(": ").unwrap());
        let rel = format!(
            "tests/data/bad/{}",
            f.file_name().unwrap().to_string_lossy()
        );
        let out = dir.join(f.file_stem().unwrap());
        let o = sweep(&["run", &rel, "--out", s(&out)]);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        let located = format!("{rel}:{pos}:");
        if o.status.code() != Some(1)
            || !err.contains(&located)
            || !err.contains(&message[2..])
            || out.exists()
        {
            failures.push(format!(
                "{rel}: want exit 1, `{located}` and `{}`, no folder; got {:?}, folder {}:\n{err}",
                &message[2..],
                o.status.code(),
                out.exists()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    fs::remove_dir_all(&dir).unwrap();
}

fn journal_lines(dir: &Path) -> usize {
    fs::read_to_string(dir.join("journal.jsonl"))
        .map(|t| t.lines().count())
        .unwrap_or(0)
}

/// Starts `sweep run` and returns once its journal holds `lines` lines (header included).
fn start_and_wait(args: &[&str], dir: &Path, lines: usize) -> std::process::Child {
    let mut child = Command::new(BIN)
        .args(args)
        .current_dir(ROOT)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while journal_lines(dir) < lines {
        if let Some(st) = child.try_wait().unwrap() {
            panic!("the run ended ({st}) before its journal reached {lines} lines");
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(5));
    }
    child
}

#[test]
fn interrupted_and_killed_runs_resume_to_identical_results_and_shards_merge_to_one_run() {
    let dir = scratch("resume");
    let grid = "tests/data/resume.toml";
    let reference = dir.join("reference");
    let o = sweep(&["run", grid, "--out", s(&reference)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let want = fs::read_to_string(reference.join("metrics.csv")).unwrap();
    assert_eq!(want.lines().count(), 1 + 480);

    // 1. Ctrl-C (SIGINT): stops after the batch in flight, exit 130, a resumable folder.
    let out = dir.join("interrupted");
    let run = ["run", grid, "--out", s(&out)];
    let child = start_and_wait(&run, &out, 1 + 2 * 16);
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    assert_eq!(manifest(&out)["state"], "interrupted");
    assert!(
        !out.join("metrics.csv").exists(),
        "metrics.csv only in a complete folder"
    );
    let after_int = journal_lines(&out);
    assert!(
        (1 + 2 * 16..1 + 480).contains(&after_int),
        "stopped midway: {after_int} journal lines"
    );

    // 2. SIGKILL during the resumed run, then a torn line as a kill mid-append would leave.
    let mut resume: Vec<&str> = run.to_vec();
    resume.push("--resume");
    let mut child = start_and_wait(&resume, &out, after_int + 32);
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(
        !out.join("metrics.csv").exists(),
        "the kill came before the end"
    );
    let killed_at = journal_lines(&out);
    assert!(killed_at < 1 + 480, "{killed_at}");
    let mut j = fs::OpenOptions::new()
        .append(true)
        .open(out.join("journal.jsonl"))
        .unwrap();
    std::io::Write::write_all(&mut j, b"{\"id\":\"00000000000").unwrap();
    drop(j);

    // 3. Resume to the end: the same bytes as the uninterrupted run.
    let o = sweep(&resume);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(
        text(&o).contains("dropped the incomplete last journal line"),
        "{}",
        text(&o)
    );
    let got = fs::read_to_string(out.join("metrics.csv")).unwrap();
    assert_eq!(lines_sorted(&got), lines_sorted(&want), "rows sorted by id");
    assert_eq!(got, want, "identical bytes (both in plan order)");
    let want_parquet = fs::read(reference.join("metrics.parquet")).unwrap();
    assert_eq!(
        fs::read(out.join("metrics.parquet")).unwrap(),
        want_parquet,
        "metrics.parquet too"
    );
    let m = manifest(&out);
    assert_eq!(m["state"], "complete");
    assert_eq!(
        m["sessions"].as_array().unwrap().len(),
        2,
        "the interrupted session and the last one (the killed one left no record)"
    );
    assert!(!out.join("journal.jsonl").exists());

    // 4. Shards 1/3, 2/3, 3/3 partition the plan; merged they equal the unsharded run.
    let mut shard_dirs = Vec::new();
    let mut total = 0;
    for k in 1..=3 {
        let d = dir.join(format!("shard-{k}"));
        let o = sweep(&["run", grid, "--out", s(&d), "--shard", &format!("{k}/3")]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        let n = fs::read_to_string(d.join("metrics.csv"))
            .unwrap()
            .lines()
            .count()
            - 1;
        assert!(n > 100 && n < 220, "shard {k} holds {n} of 480");
        total += n;
        shard_dirs.push(d);
    }
    assert_eq!(total, 480);
    let merged = dir.join("merged");
    let o = sweep(&[
        "merge",
        s(&shard_dirs[0]),
        s(&shard_dirs[1]),
        "--out",
        s(&merged),
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "two of three shards: {}",
        text(&o)
    );
    assert!(text(&o).contains("missing"), "{}", text(&o));
    assert!(!merged.join("metrics.csv").exists());
    let o = sweep(&[
        "merge",
        s(&shard_dirs[2]),
        s(&shard_dirs[0]),
        s(&shard_dirs[1]),
        "--out",
        s(&merged),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(
        fs::read_to_string(merged.join("metrics.csv")).unwrap(),
        want
    );
    let m = manifest(&merged);
    assert_eq!(
        (
            m["state"].as_str(),
            m["status_counts"]["completed"].as_u64()
        ),
        (Some("complete"), Some(480))
    );
    assert_eq!(m["merged_from"].as_array().unwrap().len(), 3);
    // The merge writes metrics.parquet too, the same bytes as the unsharded run's, with its checksum.
    assert_eq!(
        fs::read(merged.join("metrics.parquet")).unwrap(),
        want_parquet
    );
    assert!(
        m["files"]["fnv1a64"]["metrics.parquet"].is_string(),
        "{}",
        m["files"]
    );
    let csv_only = dir.join("merged-csv");
    let o = sweep(&[
        "merge",
        s(&shard_dirs[0]),
        s(&shard_dirs[1]),
        s(&shard_dirs[2]),
        "--out",
        s(&csv_only),
        "--format",
        "csv",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(!csv_only.join("metrics.parquet").exists());
    assert_eq!(
        fs::read_to_string(csv_only.join("metrics.csv")).unwrap(),
        want
    );
    fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------------------------------------
// The parser never panics
// ---------------------------------------------------------------------------------------------

const VALID: &[&str] = &[
    include_str!("../grids/quick.toml"),
    include_str!("../grids/thesis-ch6.toml"),
    include_str!("../grids/damper-endstops.toml"),
    include_str!("../grids/ramp.toml"),
    include_str!("data/resume.toml"),
    r#"[sweep]
scenario = "steady"
step = "auto"
[sweep.steady]
settle_s = 0.5
[base.damper]
c1 = 2
[axes]
controller.slip_rpm = { linspace = [0, 40, 5] }
"damper.k_stop_nm_per_deg" = { logspace = [1e3, 1e5, 3] }
"controller.law" = ["default", "thesis"]
[[zip]]
"operating.speed_rpm" = [1200, 1300]
"operating.torque" = [100, 120]
[objectives]
minimise = ["fuel_index", "nvh_index"]
reference = [1.2, 0.5]
[table]
rule = "knee"
"#,
];

/// A character TOML cares about, or any character.
fn toml_char() -> impl Strategy<Value = char> {
    prop_oneof![
        3 => prop::sample::select(vec!['[', ']', '{', '}', '"', '\'', '=', ',', '.', '\n', ' ', '#', '-', '+', 'e', '0', '1', '9', '_', 'a']),
        1 => any::<char>(),
    ]
}

#[derive(Clone, Debug)]
enum Mutation {
    Delete(usize, usize),
    Insert(usize, char),
    Replace(usize, char),
    DuplicateLine(usize),
    SwapLines(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 1usize..12).prop_map(|(p, n)| Mutation::Delete(p, n)),
        (any::<usize>(), toml_char()).prop_map(|(p, c)| Mutation::Insert(p, c)),
        (any::<usize>(), toml_char()).prop_map(|(p, c)| Mutation::Replace(p, c)),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
    ]
}

fn apply(text: &str, m: &Mutation) -> String {
    let chars: Vec<char> = text.chars().collect();
    let n = chars.len().max(1);
    let mut lines: Vec<&str> = text.lines().collect();
    match *m {
        Mutation::Delete(p, len) => {
            let p = p % n;
            chars[..p.min(chars.len())]
                .iter()
                .chain(chars.iter().skip(p + len))
                .collect()
        }
        Mutation::Insert(p, c) => {
            let mut v = chars.clone();
            v.insert(p % (chars.len() + 1), c);
            v.into_iter().collect()
        }
        Mutation::Replace(p, c) => {
            let mut v = chars.clone();
            if !v.is_empty() {
                let l = v.len();
                v[p % l] = c;
            }
            v.into_iter().collect()
        }
        Mutation::DuplicateLine(p) if !lines.is_empty() => {
            let l = lines[p % lines.len()];
            lines.insert(p % lines.len(), l);
            lines.join("\n")
        }
        Mutation::SwapLines(a, b) if !lines.is_empty() => {
            let k = lines.len();
            lines.swap(a % k, b % k);
            lines.join("\n")
        }
        _ => text.to_string(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn grid_parser_never_panics_on_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let text = String::from_utf8_lossy(&bytes);
        if let Err(e) = SweepPlan::parse(&text, "fuzz.toml") {
            let _ = e.to_string();
        }
    }

    #[test]
    fn grid_parser_never_panics_on_mutated_grids(which in 0..VALID.len(), muts in prop::collection::vec(mutation(), 1..6)) {
        let mut text = VALID[which].to_string();
        for m in &muts {
            text = apply(&text, m);
        }
        match SweepPlan::parse(&text, "mutated.toml") {
            Ok(plan) => {
                // A plan that parses can be enumerated.
                prop_assert!(!plan.is_empty());
                let _ = plan.params(plan.len() - 1);
            }
            Err(e) => {
                prop_assert!(e.line >= 1 && e.column >= 1, "{}", e);
                prop_assert!(e.to_string().starts_with("mutated.toml:"));
            }
        }
    }
}

#[test]
fn valid_grids_parse() {
    for (k, g) in VALID.iter().enumerate() {
        let p = SweepPlan::parse(g, "valid.toml").unwrap_or_else(|e| panic!("grid {k}: {e}"));
        assert!(!p.is_empty());
    }
}

// ---------------------------------------------------------------------------------------------
// Command-line conventions (issue 17): plan --json, completions, --version, progress, resume
// ---------------------------------------------------------------------------------------------

#[test]
fn plan_json_completions_and_version() {
    let o = sweep(&["plan", "grids/quick.toml", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let plan: serde_json::Value = serde_json::from_slice(&o.stdout).expect("plan --json is JSON");
    assert_eq!(plan["name"], "quick");
    assert_eq!(plan["instances"], 48);
    assert_eq!(plan["selected"], 48);
    assert!(plan["step"]["dt_s"].as_f64().unwrap() > 0.0);
    assert!(plan["estimate"]["instance_steps"].as_f64().unwrap() > 0.0);

    for (shell, mark) in [
        ("bash", "complete -F"),
        ("zsh", "#compdef sweep"),
        ("fish", "complete -c sweep"),
    ] {
        let o = sweep(&["completions", shell]);
        assert_eq!(o.status.code(), Some(0), "{shell}: {}", text(&o));
        let script = String::from_utf8_lossy(&o.stdout);
        assert!(script.contains(mark), "{shell}: no `{mark}`");
        assert!(
            script.contains("resume") && script.contains("merge"),
            "{shell}: subcommands and flags"
        );
    }
    assert_eq!(sweep(&["completions", "tcsh"]).status.code(), Some(1));

    let o = sweep(&["--version"]);
    let v = String::from_utf8_lossy(&o.stdout);
    assert!(
        v.starts_with(&format!("sweep {}", env!("CARGO_PKG_VERSION"))),
        "{v}"
    );
    // The commit build.rs embedded: 40 hex digits (with -dirty) in a checkout, else `unknown`.
    let commit = v
        .split("commit ")
        .nth(1)
        .and_then(|r| r.split(';').next())
        .unwrap_or("");
    let hex = commit.trim_end_matches("-dirty");
    assert!(
        commit == "unknown" || (hex.len() == 40 && hex.chars().all(|c| c.is_ascii_hexdigit())),
        "{v}"
    );
    assert!(v.contains("cpu-f64") && v.contains("gpu-f32"), "{v}");
}

/// A grid of one batch long enough (≈ 1 s on two cores) for progress reports within it.
const ONE_BATCH_GRID: &str = r#"
[sweep]
name = "one-batch"
scenario = "steady"
step = 2e-4
batch = 1000
[sweep.steady]
settle_s = 3.0
window_revs = 4
[base]
"operating.torque" = 120
[axes]
"operating.speed_rpm" = { linspace = [1150, 1500, 4] }
"controller.slip_rpm" = { range = [0, 59], step = 1 }
"#;

#[test]
fn progress_fits_a_narrow_terminal_updates_within_a_batch_and_is_plain_in_a_log() {
    let dir = scratch("progress");
    let grid = dir.join("grid.toml");
    fs::write(&grid, ONE_BATCH_GRID).unwrap();
    // On a terminal: `script` gives the run a pseudo-terminal (of no size: the width comes from
    // $COLUMNS).
    let out = dir.join("tty");
    let cmd = format!(
        "{BIN} run {} --backend cpu --no-plots --out {}",
        s(&grid),
        s(&out)
    );
    let o = Command::new("script")
        .args(["-qec", &cmd, "/dev/null"])
        .env("COLUMNS", "40")
        .current_dir(ROOT)
        .stdin(Stdio::null())
        .output();
    let o = match o {
        Ok(o) => o,
        Err(e) if std::env::var_os("CI").is_none() => {
            return eprintln!("notice: no `script` for a pseudo-terminal ({e}): skipped");
        }
        Err(e) => panic!("CI: `script` (util-linux) is needed: {e}"),
    };
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let screen = String::from_utf8_lossy(&o.stdout).replace("\r\n", "\n");
    let mut redraws = Vec::new();
    for line in screen.lines() {
        for seg in line.split('\r').filter(|g| g.starts_with("[1/1]")) {
            // Each redraw ends by erasing what an older, longer one left (no debris).
            let shown = seg
                .strip_suffix("\x1b[K")
                .unwrap_or_else(|| panic!("`{seg}` is not erased to the end"));
            assert!(
                shown.chars().count() <= 39,
                "`{shown}` does not fit 40 columns"
            );
            redraws.push(shown.to_string());
        }
    }
    let within: Vec<&String> = redraws
        .iter()
        .filter(|r| !r.starts_with("[1/1] 240/240"))
        .collect();
    assert!(
        !within.is_empty(),
        "no progress within the one batch: {redraws:?}"
    );
    assert!(
        redraws.last().unwrap().starts_with("[1/1] 240/240"),
        "{redraws:?}"
    );

    // Not on a terminal: no escape sequences, the batch's plain line.
    let out = dir.join("log");
    let o = sweep(&[
        "run",
        s(&grid),
        "--backend",
        "cpu",
        "--no-plots",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(!log.contains('\x1b') && !log.contains('\r'), "{log}");
    assert!(log.contains("[1/1] 240/240 instances (100.0 %)"), "{log}");
    fs::remove_dir_all(&dir).unwrap();
}

/// The backend kinds of a folder's sessions that ran instances.
fn session_backends(dir: &Path) -> Vec<String> {
    manifest(dir)["sessions"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["ran"].as_u64() > Some(0))
        .map(|s| s["backend"]["kind"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn a_resume_continues_on_the_backend_it_began_with_and_records_an_explicit_switch() {
    let dir = scratch("resume-backend");
    // resume.toml without its `backend = "cpu"`: the grid's default is auto (a GPU if any).
    let grid = dir.join("grid.toml");
    let auto = include_str!("data/resume.toml").replace("backend = \"cpu\"\n", "");
    assert!(!auto.contains("backend ="));
    fs::write(&grid, auto).unwrap();
    let interrupted = |name: &str| {
        let out = dir.join(name);
        let run = [
            "run",
            s(&grid),
            "--out",
            s(&out),
            "--backend",
            "cpu",
            "--no-plots",
        ];
        let mut child = start_and_wait(&run, &out, 1 + 2 * 16);
        let st = Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .unwrap();
        assert!(st.success());
        assert_eq!(
            child.wait().unwrap().code(),
            Some(130),
            "stopped after its batch"
        );
        out
    };
    // The hint repeats the options, the backend included.
    let out = dir.join("hint");
    let run = [
        "run",
        s(&grid),
        "--out",
        s(&out),
        "--backend",
        "cpu",
        "--batch",
        "16",
        "--no-plots",
    ];
    let mut child = Command::new(BIN)
        .args(run)
        .current_dir(ROOT)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while journal_lines(&out) < 1 + 2 * 16 {
        assert!(t0.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(5));
    }
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert_eq!(child.wait().unwrap().code(), Some(130), "{err}");
    assert!(
        err.contains(&format!(
            "sweep run {} --out {} --batch 16 --no-plots --backend cpu --resume",
            s(&grid),
            s(&out)
        )),
        "{err}"
    );

    // Resumed without --backend: on the CPU again, though the grid says auto.
    let out = interrupted("same");
    let o = sweep(&["run", s(&grid), "--out", s(&out), "--no-plots", "--resume"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let kinds = session_backends(&out);
    assert!(
        kinds.len() >= 2 && kinds.iter().all(|k| k == "cpu-f64"),
        "{kinds:?}"
    );
    assert_eq!(manifest(&out)["backend"]["kind"], "cpu-f64");

    // With an explicit other --backend: allowed, said, and recorded per session and in summary.md.
    let out = interrupted("switch");
    let o = sweep(&[
        "run",
        s(&grid),
        "--out",
        s(&out),
        "--no-plots",
        "--resume",
        "--backend",
        "gpu",
    ]);
    if o.status.code() == Some(1)
        && text(&o).contains("adapter")
        && std::env::var_os("CI").is_none()
    {
        return eprintln!("notice: no GPU adapter: the backend switch is not checked");
    }
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(
        text(&o).contains("rows so far were made on cpu-f64; this session runs on gpu-f32"),
        "{}",
        text(&o)
    );
    assert_eq!(session_backends(&out), ["cpu-f64", "gpu-f32"]);
    let summary = fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        summary.contains("cpu-f64") && summary.contains("gpu-f32"),
        "{summary}"
    );
    fs::remove_dir_all(&dir).unwrap();
}

/// A folder made at one step is never resumed at another (instance ids include the step): a grid
/// that gave no `step` ran at 1e-4 s before the automatic rule became the default, and resuming
/// such a folder with the same grid now is refused with both steps named and the way to resume it.
/// A folder made before the steady defaults changed (4 s from the equilibrium; its manifest
/// records those settings, and its ids differ) is refused on `--resume` with the same grid text,
/// naming each setting then and now and what to write to resume it; nothing is mixed in.
#[test]
fn resume_of_a_folder_made_with_the_old_steady_defaults_is_refused_naming_them() {
    let dir = scratch("resume-defaults");
    let grid = dir.join("g.toml");
    fs::write(
        &grid,
        "[sweep]\nname = \"s\"\nstep = 2e-4\nscenario = \"steady\"\nbackend = \"cpu\"\n[sweep.steady]\nwindow_revs = 2\n[axes]\n\"controller.slip_rpm\" = [0, 20]\n",
    )
    .unwrap();
    let out = dir.join("run");
    let o = sweep(&["run", s(&grid), "--out", s(&out), "--no-plots", "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let csv = fs::read_to_string(out.join("metrics.csv")).unwrap();
    // What the same grid recorded before 2026-12-24: the old defaults, another plan.
    let mut m = manifest(&out);
    assert_eq!(
        m["scenario"]["steady"]["start"], "periodic",
        "{}",
        m["scenario"]
    );
    m["scenario"] = serde_json::json!({ "steady": { "settle_s": 4.0, "window_revs": 2 } });
    m["plan_id"] = serde_json::json!("0123456789abcdef");
    fs::write(
        out.join("manifest.json"),
        serde_json::to_string_pretty(&m).unwrap(),
    )
    .unwrap();
    let o = sweep(&["run", s(&grid), "--out", s(&out), "--resume", "-q"]);
    assert_ne!(o.status.code(), Some(0), "{}", text(&o));
    for want in [
        "settle_s 4.0 then, 2.0 now",
        "start \"equilibrium\" then, \"periodic\" now",
        "give start = \"equilibrium\" and settle_s = 4 in [sweep.steady]",
    ] {
        assert!(text(&o).contains(want), "`{want}` in {}", text(&o));
    }
    assert_eq!(
        fs::read_to_string(out.join("metrics.csv")).unwrap(),
        csv,
        "nothing mixed in"
    );
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn resume_at_another_step_is_refused_with_both_steps_named() {
    let dir = scratch("resume-step");
    let body = "scenario = \"steady\"\nbackend = \"cpu\"\n[sweep.steady]\nsettle_s = 0.2\nwindow_revs = 2\n[axes]\n\"controller.slip_rpm\" = [0, 20]\n";
    let (old, new) = (dir.join("old.toml"), dir.join("new.toml"));
    fs::write(&old, format!("[sweep]\nname = \"s\"\nstep = 1e-4\n{body}")).unwrap();
    fs::write(&new, format!("[sweep]\nname = \"s\"\n{body}")).unwrap();
    let out = dir.join("run");
    let o = sweep(&["run", s(&old), "--out", s(&out), "--no-plots", "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let csv = fs::read_to_string(out.join("metrics.csv")).unwrap();
    let o = sweep(&["run", s(&new), "--out", s(&out), "--resume", "-q"]);
    assert_ne!(o.status.code(), Some(0), "{}", text(&o));
    for want in [
        "run at step 1e-4 s (given)",
        "s (default)",
        "give `step = 1e-4`",
    ] {
        assert!(text(&o).contains(want), "`{want}` in {}", text(&o));
    }
    assert_eq!(
        fs::read_to_string(out.join("metrics.csv")).unwrap(),
        csv,
        "nothing mixed in"
    );
    let o = sweep(&["run", s(&old), "--out", s(&out), "--resume", "-q"]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "the old step resumes: {}",
        text(&o)
    );
    fs::remove_dir_all(&dir).unwrap();
}
