//! `sweep run` of a grid with `[table]` end to end (issue 16, "what it must show" 3): the table stage
//! runs beside the plots, and the figures are the same as `sweep plot` draws afterwards on its own;
//! the manifest records every phase.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use crate::cases::{s, sweep, text};

/// Every file of `dir/plots/` but the index (which holds timings), with its bytes.
fn plot_files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fs::read_dir(dir.join("plots"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap() != "index.json")
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                fs::read(&p).unwrap(),
            )
        })
        .collect()
}

#[test]
fn a_table_grid_run_draws_the_same_plots_as_sweep_plot_and_records_every_phase() {
    let dir = crate::cases::scratch_dir("end_to_end", "thesis-ch6");
    let out = dir.join("run");
    let o = sweep(&[
        "run",
        "grids/thesis-ch6.toml",
        "--out",
        s(&out),
        "--backend",
        "cpu",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let during = plot_files(&out);
    // The figures of the table's files were drawn after it had written them.
    for f in [
        "fronts.png",
        "slip_table.png",
        "closed_loop.png",
        "campbell.png",
    ] {
        assert!(during.contains_key(f), "{f} missing: {:?}", during.keys());
    }
    let m: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    for stage in ["device", "device_wait"] {
        assert!(m["timings_s"][stage].is_f64(), "timing {stage}");
    }
    let a = &m["after_run_s"];
    let t = |k: &str| {
        a[k].as_f64()
            .unwrap_or_else(|| panic!("after_run_s.{k}: {a}"))
    };
    // The table's closed loop ran (a duration > 0), within the table; the command's total holds
    // both the table and the plots (which ran beside each other).
    assert!(
        t("closed_loop") > 0.0 && t("closed_loop") <= t("table"),
        "{a}"
    );
    assert!(t("plots_wait") <= t("plots"), "{a}");
    assert!(t("total") >= t("table") && t("total") >= t("plots"), "{a}");
    assert!(m["plots"]["figures"].as_array().unwrap().len() >= 8, "{m}");

    // `sweep plot` on the finished folder, alone: the same files, byte for byte.
    let o = sweep(&["plot", s(&out)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let after = plot_files(&out);
    assert_eq!(
        during.keys().collect::<Vec<_>>(),
        after.keys().collect::<Vec<_>>()
    );
    for (name, bytes) in &during {
        assert!(
            after[name] == *bytes,
            "plots/{name} differs from sweep plot's"
        );
    }
    fs::remove_dir_all(&dir).unwrap();
}
