//! Batches sized for the backend (issue 16, item 5): without `--batch` or `[sweep] batch`, a run
//! on the device takes its batch from the adapter's limits (`run::batching`, unit-tested there with
//! fake limits), and the run's first line and `sweep plan` name the size and where it came from.

use std::fs;

use sweep::grid::SweepPlan;
use sweep::integrate::{integrate, Backend};
use sweep::run::batching::{for_plan, BatchSource};

use crate::cases::{s, scratch_dir, sweep, text};

const GRID: &str = r#"
[sweep]
name = "batch-size"
scenario = "steady"
step = 2e-4

[sweep.steady]
settle_s = 0.1
window_revs = 2

[axes]
"operating.speed_rpm" = [1200, 1300]
"controller.slip_rpm" = [0, 20, 40]
"#;

/// On lavapipe (or whatever adapter is there) the plan and the run say the adapter's batch, the
/// one `run::batching` computes here from the same adapter; `--batch` and `[sweep] batch` win and
/// are named; the CPU keeps its default of 256.
#[test]
fn plan_and_run_name_the_batch_size_and_where_it_came_from() {
    let dir = scratch_dir("batch", "size");
    let grid = dir.join("grid.toml");
    fs::write(&grid, GRID).unwrap();
    let plan = SweepPlan::load(&grid).unwrap();
    match integrate(&[], 2e-4, Backend::Gpu) {
        Ok(_) => {}
        Err(e) if std::env::var_os("CI").is_none() => {
            eprintln!("NOTICE: skipping a GPU test (no adapter, CI not set): {e}");
            return;
        }
        Err(e) => panic!("CI is set but no GPU adapter is available: {e}"),
    }
    let want = for_plan(&plan, None, true);
    assert_eq!(want.source, BatchSource::Adapter, "{want:?}");
    assert!(want.size >= 1024, "{want:?}");
    let line = format!("batches of {} (from {want})", want.size);
    let o = sweep(&["plan", s(&grid), "--backend", "gpu"]);
    assert!(
        o.status.success() && text(&o).contains(&line),
        "{line}\n{}",
        text(&o)
    );
    let o = sweep(&[
        "run",
        s(&grid),
        "--backend",
        "gpu",
        "--out",
        s(&dir.join("gpu")),
        "--no-plots",
    ]);
    let first = format!("6 to run in 1 batch of ≤ {} (from {want})", want.size);
    assert!(
        o.status.success() && text(&o).contains(&first),
        "{first}\n{}",
        text(&o)
    );
    let o = sweep(&[
        "run",
        s(&grid),
        "--backend",
        "gpu",
        "--batch",
        "4",
        "--out",
        s(&dir.join("flag")),
        "--no-plots",
    ]);
    assert!(
        text(&o).contains("6 to run in 2 batches of ≤ 4 (from --batch)"),
        "{}",
        text(&o)
    );
    let o = sweep(&[
        "run",
        s(&grid),
        "--backend",
        "cpu",
        "--out",
        s(&dir.join("cpu")),
        "--no-plots",
    ]);
    assert!(
        text(&o).contains("1 batch of ≤ 256 (from CPU default 256)"),
        "{}",
        text(&o)
    );
    let given = dir.join("given.toml");
    fs::write(
        &given,
        GRID.replace("step = 2e-4", "step = 2e-4\nbatch = 5"),
    )
    .unwrap();
    let o = sweep(&["plan", s(&given), "--backend", "gpu"]);
    assert!(
        text(&o).contains("batches of 5 (from the grid's [sweep] batch)"),
        "{}",
        text(&o)
    );
    // The same rows whatever the batch.
    let rows = |d: &str| fs::read_to_string(dir.join(d).join("metrics.csv")).unwrap();
    assert_eq!(rows("gpu"), rows("flag"));
    fs::remove_dir_all(&dir).unwrap();
}
