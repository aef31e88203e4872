//! The results contract (issue 12, item 6): the CSV schema holds across grids (every metric column
//! a float in every run, one column set — what lets two runs' files concatenate in pandas and
//! polars), and folders of an older or newer schema are handled as docs/results.md says.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use parquet::basic::{LogicalType, Repetition, Type as Physical};
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::record::Field;
use sweep::results::schema::{ColumnType, METRICS_FRAME, METRICS_ID, METRIC_COLUMNS};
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

/// The Parquet type of a column as (physical type, logical type, repetition).
pub(crate) type ParquetType = (Physical, Option<LogicalType>, Repetition);

/// metrics.parquet of `dir`: its column names with their Parquet types, the declarations of its
/// `sweep.columns` metadata, and its rows as fields.
pub(crate) fn read_parquet(
    dir: &Path,
) -> (
    Vec<(String, ParquetType)>,
    Vec<serde_json::Value>,
    Vec<Vec<Field>>,
) {
    read_parquet_file(dir, "metrics.parquet")
}

fn read_parquet_file(
    dir: &Path,
    name: &str,
) -> (
    Vec<(String, ParquetType)>,
    Vec<serde_json::Value>,
    Vec<Vec<Field>>,
) {
    let r = SerializedFileReader::new(fs::File::open(dir.join(name)).unwrap()).unwrap();
    let meta = r.metadata().file_metadata();
    let columns = meta
        .schema_descr()
        .columns()
        .iter()
        .map(|c| {
            let t = c.self_type();
            let info = t.get_basic_info();
            (
                c.name().to_string(),
                (
                    c.physical_type(),
                    info.logical_type_ref().cloned(),
                    info.repetition(),
                ),
            )
        })
        .collect();
    let kv = meta.key_value_metadata().expect("key-value metadata");
    let value = |key: &str| {
        kv.iter()
            .find(|k| k.key == key)
            .and_then(|k| k.value.clone())
            .unwrap_or_else(|| panic!("{}: no metadata `{key}`", dir.display()))
    };
    assert_eq!(value("sweep.schema_version"), SCHEMA_VERSION.to_string());
    let declared: Vec<serde_json::Value> = serde_json::from_str(&value("sweep.columns")).unwrap();
    let rows = r
        .get_row_iter(None)
        .unwrap()
        .map(|row| {
            row.unwrap()
                .get_column_iter()
                .map(|(_, f)| f.clone())
                .collect()
        })
        .collect();
    (columns, declared, rows)
}

/// The Parquet type a column of `kind` must have (src/results/parquet.rs).
pub(crate) fn parquet_type_of(kind: &str) -> ParquetType {
    match kind {
        "float" => (Physical::DOUBLE, None, Repetition::OPTIONAL),
        "integer" => (
            Physical::INT64,
            Some(LogicalType::integer(64, true)),
            Repetition::REQUIRED,
        ),
        "id" => (
            Physical::INT64,
            Some(LogicalType::integer(64, false)),
            Repetition::REQUIRED,
        ),
        "text" => (
            Physical::BYTE_ARRAY,
            Some(LogicalType::String),
            Repetition::REQUIRED,
        ),
        "bool" => (Physical::BOOLEAN, None, Repetition::OPTIONAL),
        k => panic!("unknown column type `{k}`"),
    }
}

#[test]
fn metrics_parquet_holds_every_csv_value_typed_by_the_declarations() {
    let runs = two_shipped_runs();
    let mut types: Vec<Vec<(String, ParquetType)>> = Vec::new();
    for d in runs {
        let csv = CsvTable::read(&d.join("metrics.csv")).unwrap();
        let (columns, declared, rows) = read_parquet(d);
        let names: Vec<&String> = columns.iter().map(|(n, _)| n).collect();
        assert_eq!(
            names,
            csv.header.iter().collect::<Vec<_>>(),
            "{}: the CSV's columns",
            d.display()
        );
        // The metadata holds each column's declaration of src/results/schema.rs, in order.
        assert_eq!(declared.len(), columns.len());
        for (c, (name, t)) in declared.iter().zip(&columns) {
            assert_eq!(c["name"], name.as_str());
            assert_eq!(*t, parquet_type_of(c["type"].as_str().unwrap()), "{name}");
        }
        for decl in [METRICS_ID]
            .iter()
            .chain(&METRICS_FRAME)
            .chain(&METRIC_COLUMNS)
        {
            let c = declared.iter().find(|c| c["name"] == decl.name).unwrap();
            assert_eq!(c["unit"], decl.unit, "{}", decl.name);
            assert_eq!(c["meaning"], decl.meaning, "{}", decl.name);
        }
        // float64 metrics and bounds (also the all-empty window bounds of a steady run), uint64
        // ids, strings only for the status; the swept axes are numbers, so float64 too.
        let type_of = |n: &str| &columns.iter().find(|(c, _)| c == n).unwrap().1;
        for m in METRIC_COLUMNS.iter().map(|c| c.name).chain([
            "window_lo_rpm",
            "operating.speed_rpm",
            "controller.slip_rpm",
        ]) {
            assert_eq!(type_of(m).0, Physical::DOUBLE, "{m}");
        }
        assert_eq!(*type_of("id"), parquet_type_of("id"));
        let strings: Vec<&str> = columns
            .iter()
            .filter(|(_, t)| t.0 == Physical::BYTE_ARRAY)
            .map(|(n, _)| n.as_str())
            .collect();
        assert_eq!(strings, ["status"]);
        // Every value, against the CSV cell: a float prints back to the very cell (exact round
        // trip), an empty cell is null, the id is the cell's hex.
        assert_eq!(rows.len(), csv.rows.len());
        for ((row, cells), line) in rows.iter().zip(&csv.rows).zip(&csv.lines) {
            for ((f, cell), name) in row.iter().zip(cells).zip(&csv.header) {
                let same = match f {
                    Field::Null => cell.is_empty(),
                    Field::Double(x) => float_cell(*x) == *cell,
                    Field::ULong(id) => format!("{id:016x}") == *cell,
                    Field::Long(k) => k.to_string() == *cell,
                    Field::Str(s) => s == cell,
                    other => panic!("{name}: unexpected field {other:?}"),
                };
                assert!(
                    same,
                    "{}:{line}: {name}: parquet {f:?}, csv `{cell}`",
                    d.display()
                );
            }
        }
        types.push(columns);
    }
    // The two grids' files concatenate: every column they share has one type in both.
    for (name, t) in &types[0] {
        if let Some((_, u)) = types[1].iter().find(|(n, _)| n == name) {
            assert_eq!(
                t, u,
                "column {name} differs between the two runs' metrics.parquet"
            );
        }
    }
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

/// A design study's designs.csv has a typed copy: the design axes and scores float64, the flags
/// boolean, the design's name and the failure texts strings, every value the CSV's.
#[test]
fn designs_parquet_is_designs_csv_typed() {
    let d = shipped_run("grids/damper-design.toml");
    let csv = CsvTable::read(&d.join("designs.csv")).unwrap();
    let (columns, declared, rows) = read_parquet_file(&d, "designs.parquet");
    let names: Vec<&String> = columns.iter().map(|(n, _)| n).collect();
    assert_eq!(names, csv.header.iter().collect::<Vec<_>>());
    assert_eq!(declared.len(), columns.len());
    let physical = |n: &str| columns.iter().find(|(c, _)| c == n).unwrap().1 .0;
    for n in [
        "F_weighted",
        "N_weighted",
        "N_worst",
        "damper.k1_nm_per_deg",
    ] {
        assert_eq!(physical(n), Physical::DOUBLE, "{n}");
    }
    for n in ["feasible", "on_front", "chosen"] {
        assert_eq!(physical(n), Physical::BOOLEAN, "{n}");
    }
    assert_eq!(physical("design"), Physical::BYTE_ARRAY);
    assert_eq!(rows.len(), csv.rows.len());
    assert!(!rows.is_empty());
    for (row, cells) in rows.iter().zip(&csv.rows) {
        for ((f, cell), name) in row.iter().zip(cells).zip(&csv.header) {
            let same = match f {
                Field::Null => cell.is_empty(),
                Field::Double(x) => float_cell(*x) == *cell,
                Field::Bool(b) => b.to_string() == *cell,
                Field::Str(s) => s == cell,
                other => panic!("{name}: unexpected field {other:?}"),
            };
            assert!(same, "{name}: parquet {f:?}, csv `{cell}`");
        }
    }
}
