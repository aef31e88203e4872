//! The results contract (issue 12, item 6): the CSV schema holds across grids (every metric column
//! a float in every run, one column set — what lets two runs' files concatenate in pandas and
//! polars), and folders of an older or newer schema are handled as docs/results.md says.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use sweep::results::schema::{ColumnType, METRICS_FRAME, METRIC_COLUMNS};
use sweep::results::{float_cell, CsvTable, Manifest, ResultsError, SCHEMA_VERSION};

use crate::cases::{copy_results, sweep, text};

/// A complete results folder of a shipped grid, run once per test process on the CPU.
fn shipped_run(grid: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "sweep-results-{}-{}",
        std::process::id(),
        Path::new(grid).file_stem().unwrap().to_string_lossy()
    ));
    let _ = fs::remove_dir_all(&d);
    let o = sweep(&[
        "run",
        grid,
        "--backend",
        "cpu",
        "--no-plots",
        "--out",
        d.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{grid}: {}", text(&o));
    d
}

/// grids/quick.toml (3 speeds × 16 slips) and grids/thesis-ch6.toml (5 speeds × 51 slips, with
/// [objectives] and [table]): about 1 s and 3 s on two cores.
fn two_shipped_runs() -> &'static [PathBuf; 2] {
    static RUNS: OnceLock<[PathBuf; 2]> = OnceLock::new();
    RUNS.get_or_init(|| {
        [
            shipped_run("grids/quick.toml"),
            shipped_run("grids/thesis-ch6.toml"),
        ]
    })
}

/// What a column's cells say its type is, over every row of a file.
fn inferred(t: &CsvTable, c: usize) -> &'static str {
    let cells: Vec<&str> = t
        .rows
        .iter()
        .map(|r| r[c].as_str())
        .filter(|c| !c.is_empty())
        .collect();
    if cells.is_empty() {
        "empty"
    } else if cells.iter().all(|c| c.parse::<i64>().is_ok()) {
        "integer"
    } else if cells.iter().all(|c| c.parse::<f64>().is_ok()) {
        "float"
    } else {
        "text"
    }
}

#[test]
fn metric_columns_are_floats_with_one_column_set_in_two_shipped_grids() {
    let runs = two_shipped_runs();
    let tables: Vec<CsvTable> = runs
        .iter()
        .map(|d| CsvTable::read(&d.join("metrics.csv")).unwrap())
        .collect();
    let tail = |t: &CsvTable| -> Vec<String> {
        let s = t.col("window").unwrap();
        t.header[s..].to_vec()
    };
    assert_eq!(
        tail(&tables[0]),
        tail(&tables[1]),
        "the same frame and metric columns"
    );
    assert_eq!(
        tables[0].header[..3],
        tables[1].header[..3],
        "both sweep operating.speed_rpm and controller.slip_rpm"
    );
    let mut types: Vec<Vec<(String, &str)>> = Vec::new();
    for (d, t) in runs.iter().zip(&tables) {
        assert!(t.rows.len() >= 48, "{}: {} rows", d.display(), t.rows.len());
        let mut these = Vec::new();
        for (c, name) in t.header.iter().enumerate() {
            let declared = METRIC_COLUMNS
                .iter()
                .chain(&METRICS_FRAME)
                .find(|m| m.name == name)
                .map(|m| m.kind);
            let is_axis = c > 0 && c < t.col("window").unwrap();
            if declared == Some(ColumnType::Float) || is_axis {
                // Every cell empty or a float in the contract's form (decimal point, round trip).
                for (r, row) in t.rows.iter().enumerate() {
                    let cell = &row[c];
                    if cell.is_empty() {
                        continue;
                    }
                    let x: f64 = cell.parse().unwrap_or_else(|_| {
                        panic!(
                            "{}:{}: {name} `{cell}` is not a float",
                            d.display(),
                            t.lines[r]
                        )
                    });
                    assert_eq!(
                        &float_cell(x),
                        cell,
                        "{}:{}: {name} is not written as a float",
                        d.display(),
                        t.lines[r]
                    );
                }
            }
            these.push((name.clone(), inferred(t, c)));
        }
        for m in &METRIC_COLUMNS {
            let k = these.iter().find(|(n, _)| n == m.name).unwrap().1;
            assert_eq!(
                k,
                "float",
                "{}: metric {} reads as {k}",
                d.display(),
                m.name
            );
        }
        types.push(these);
    }
    assert_eq!(types[0], types[1], "one type per column in both runs");

    // The same in pandas and polars: both files load and concatenate with no dtype conflict.
    python_check(&runs[0], &runs[1], true);
}

/// A copy of `dir` as the sweep before the contract wrote it: no `schema_version`, whole floats
/// without a decimal point (`150.0` → `150`).
fn as_legacy(dir: &Path, name: &str) -> PathBuf {
    let d = copy_results(dir, name);
    let t = CsvTable::read(&d.join("metrics.csv")).unwrap();
    let mut text = t.header.join(",") + "\n";
    for r in &t.rows {
        let cells: Vec<&str> = r
            .iter()
            .map(|c| c.strip_suffix(".0").unwrap_or(c))
            .collect();
        text.push_str(&cells.join(","));
        text.push('\n');
    }
    fs::write(d.join("metrics.csv"), text).unwrap();
    let mut m: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(d.join("manifest.json")).unwrap()).unwrap();
    m.as_object_mut().unwrap().remove("schema_version");
    // A folder of that age has no file checksums either.
    m["files"].as_object_mut().unwrap().remove("fnv1a64");
    fs::write(d.join("manifest.json"), m.to_string()).unwrap();
    d
}

#[test]
fn a_folder_without_schema_version_is_read_as_version_0_with_the_same_table() {
    let new = copy_results(&two_shipped_runs()[1], "contract-new");
    let old = as_legacy(&two_shipped_runs()[1], "contract-legacy");
    let m = Manifest::read(&old.join("manifest.json")).unwrap();
    assert_eq!(m.schema_version, 0);
    assert_eq!(
        Manifest::read(&new.join("manifest.json"))
            .unwrap()
            .schema_version,
        SCHEMA_VERSION
    );
    for d in [&new, &old] {
        let o = sweep(&["table", d.to_str().unwrap()]);
        assert!(matches!(o.status.code(), Some(0 | 2)), "{}", text(&o));
        let o = sweep(&["plot", d.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    }
    // The decision reads the same numbers and writes the same table and fronts.
    for f in ["slip_table.csv", "pareto.csv"] {
        assert_eq!(
            fs::read_to_string(new.join(f)).unwrap(),
            fs::read_to_string(old.join(f)).unwrap(),
            "{f} of the legacy folder"
        );
    }
    // The legacy metrics.csv is what the dtype check exists to catch: `revolutions` reads as int.
    python_check(&old, &new, false);
}

#[test]
fn a_newer_schema_or_a_malformed_manifest_is_refused_with_file_and_position() {
    let d = copy_results(&two_shipped_runs()[0], "contract-newer");
    let p = d.join("manifest.json");
    let good = fs::read_to_string(&p).unwrap();
    let newer = good.replacen(
        &format!("\"schema_version\": {SCHEMA_VERSION}"),
        "\"schema_version\": 99",
        1,
    );
    assert_ne!(newer, good);
    fs::write(&p, &newer).unwrap();
    assert!(matches!(
        Manifest::read(&p),
        Err(ResultsError::NewerSchema { found: 99, .. })
    ));
    for cmd in ["table", "plot"] {
        let o = sweep(&[cmd, d.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(1), "{cmd}: {}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("manifest.json has results schema version 99, newer than this sweep's 1"),
            "{cmd}: {err}"
        );
    }
    // A field of the wrong type: the error names the file, the line and the column.
    fs::write(
        &p,
        good.replacen("\"plan_id\": \"", "\"plan_id\": 7, \"x\": \"", 1),
    )
    .unwrap();
    let e = Manifest::read(&p).unwrap_err().to_string();
    let line = good
        .lines()
        .position(|l| l.contains("\"plan_id\""))
        .unwrap()
        + 1;
    assert!(
        e.contains(&format!("manifest.json:{line}:")) && e.contains("invalid manifest"),
        "{e}"
    );
}

/// Runs tests/results_dtypes.py on the folders `a` and `b`; `expect_pass` says which way it must
/// go. Without python3, pandas or polars the check fails under CI and is skipped with a notice
/// elsewhere.
fn python_check(a: &Path, b: &Path, expect_pass: bool) {
    let script = Path::new(crate::cases::ROOT).join("tests/results_dtypes.py");
    let out = Command::new("python3").arg(&script).arg(a).arg(b).output();
    let missing = |why: String| {
        if std::env::var_os("CI").is_some() {
            panic!("CI: the pandas/polars dtype check cannot run: {why} (.ci/run installs them)");
        }
        eprintln!("notice: pandas/polars dtype check skipped: {why}");
    };
    let o = match out {
        Ok(o) => o,
        Err(e) => return missing(format!("no python3 ({e})")),
    };
    if o.status.code() == Some(3) {
        return missing(String::from_utf8_lossy(&o.stderr).trim().to_string());
    }
    let said = text(&o);
    if expect_pass {
        assert_eq!(o.status.code(), Some(0), "{said}");
        assert!(said.contains("pandas") && said.contains("polars"), "{said}");
    } else {
        assert_eq!(o.status.code(), Some(1), "the check must catch it: {said}");
        assert!(said.contains("revolutions is int64"), "{said}");
    }
}
