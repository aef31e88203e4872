//! The job-array recipe of docs/running.md on a real (single-node) Slurm: an array of 3 shards
//! with `--requeue`, one task requeued mid-run, a duplicate submission racing the original on the
//! same folder, then the documented merge, which must equal an unsharded run byte for byte
//! (tests/slurm/job-array.sh does the work; tests/slurm/start-cluster.sh starts the cluster, as
//! `.ci/run` does). Without a cluster the test prints a notice and passes, except when `CI` is set.

use std::process::Command;
use std::time::Instant;

use crate::cases::{text, BIN, ROOT};

fn cluster_is_up() -> Result<(), String> {
    let o = Command::new("sinfo")
        .args(["-h", "-o", "%t"])
        .output()
        .map_err(|e| format!("sinfo: {e}"))?;
    let states = String::from_utf8_lossy(&o.stdout);
    if o.status.success()
        && states
            .lines()
            .any(|s| ["idle", "mix", "alloc"].contains(&s.trim()))
    {
        Ok(())
    } else {
        Err(format!("no idle Slurm node: {}", text(&o)))
    }
}

#[test]
fn the_documented_job_array_survives_a_requeue_and_a_duplicate_and_merges_to_the_unsharded_run() {
    if let Err(why) = cluster_is_up() {
        if std::env::var_os("CI").is_some() {
            panic!("CI is set but Slurm is not running ({why}); .ci/run starts it with tests/slurm/start-cluster.sh");
        }
        eprintln!("NOTICE: skipping the Slurm job-array test ({why}); start a cluster with tests/slurm/start-cluster.sh");
        return;
    }
    let work = std::env::temp_dir().join(format!("sweep-slurm-{}", std::process::id()));
    let start = Instant::now();
    let o = Command::new("bash")
        .arg("tests/slurm/job-array.sh")
        .arg(BIN)
        .arg(&work)
        .current_dir(ROOT)
        .output()
        .expect("bash runs");
    eprintln!(
        "slurm job-array test: {:.1} s",
        start.elapsed().as_secs_f64()
    );
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("merged metrics.csv equals the unsharded run") && out.contains("requeued: 1"),
        "{out}"
    );
}
