//! The command line's conventions for every subcommand (issue 17): results and paths on stdout,
//! logs and progress on stderr, `--json` output that is exactly one JSON document, and `--quiet`
//! silencing stderr except for errors and warnings.

use std::fs;
use std::path::PathBuf;

use crate::cases::s;
use crate::cases::{sweep, text};

fn scratch(name: &str) -> PathBuf {
    crate::cases::scratch_dir("conv", name)
}

/// Runs `sweep ARGS`, expects exit 0 and an empty stderr, and returns stdout.
fn quiet_ok(args: &[&str]) -> String {
    let o = sweep(args);
    assert_eq!(o.status.code(), Some(0), "{args:?}: {}", text(&o));
    assert!(
        o.stderr.is_empty(),
        "{args:?}: stderr is not empty under --quiet: {}",
        text(&o)
    );
    String::from_utf8(o.stdout).unwrap()
}

/// stdout is one JSON document and nothing else.
fn json(stdout: &str, what: &str) -> serde_json::Value {
    serde_json::from_str(stdout)
        .unwrap_or_else(|e| panic!("{what}: stdout is not JSON ({e}): {stdout}"))
}

/// stdout is a CSV table: a header, then rows of the header's width.
fn csv(stdout: &str, what: &str) {
    let mut lines = stdout.lines();
    let width = lines.next().unwrap_or_default().split(',').count();
    assert!(width > 2, "{what}: no CSV header: {stdout}");
    let mut rows = 0;
    for l in lines {
        assert_eq!(l.split(',').count(), width, "{what}: {l}");
        rows += 1;
    }
    assert!(rows > 0, "{what}: no rows");
}

#[test]
fn every_subcommand_writes_its_result_on_stdout_and_nothing_on_stderr_under_quiet() {
    let dir = scratch("all");
    let run = dir.join("run");

    // run: exactly the folder line (progress, the plan and the plots' line would be elsewhere).
    let out = quiet_ok(&[
        "run",
        "grids/quick.toml",
        "--out",
        s(&run),
        "--backend",
        "cpu",
        "--no-plots",
        "--quiet",
    ]);
    assert_eq!(
        out,
        format!("results: {} (48 instances: completed 48)\n", run.display())
    );
    // Without --quiet the same stdout, and the progress on stderr.
    let again = dir.join("run-loud");
    let o = sweep(&[
        "run",
        "grids/quick.toml",
        "--out",
        s(&again),
        "--backend",
        "cpu",
        "--no-plots",
    ]);
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        format!(
            "results: {} (48 instances: completed 48)\n",
            again.display()
        )
    );
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("48 instances"),
        "{}",
        text(&o)
    );

    let plan = json(
        &quiet_ok(&["plan", "grids/quick.toml", "--json", "-q"]),
        "plan --json",
    );
    assert_eq!(plan["instances"], 48, "{plan}");

    let table = json(
        &quiet_ok(&["table", s(&run), "--json", "--no-closed-loop", "--quiet"]),
        "table --json",
    );
    assert_eq!(
        table["windows"].as_array().map(Vec::len),
        Some(3),
        "{table}"
    );
    assert!(run.join("pareto.csv").exists());

    let bench = json(
        &quiet_ok(&[
            "bench",
            "--backend",
            "cpu",
            "--instances",
            "10",
            "--steps",
            "10",
            "--json",
            "--quiet",
        ]),
        "bench --json",
    );
    assert!(bench.as_array().is_some_and(|r| !r.is_empty()), "{bench}");

    let point = json(
        &quiet_ok(&["point", "--set", "controller.slip_rpm=20", "--quiet"]),
        "point",
    );
    assert_eq!(point["status"]["status"], "completed", "{point}");

    csv(&quiet_ok(&["characteristic", "--quiet"]), "characteristic");
    csv(&quiet_ok(&["jig", "--quiet"]), "jig");

    let trace = dir.join("trace.csv");
    let out = quiet_ok(&["trace", "--out", s(&trace), "--every", "100", "--quiet"]);
    assert!(
        out.starts_with(&format!("trace: {} (", trace.display()))
            && out.ends_with("status completed\n"),
        "{out}"
    );
    assert!(trace.exists());

    // plot: the folder line only (notes are logs).
    let out = quiet_ok(&["plot", s(&run), "--quiet"]);
    assert_eq!(out.lines().count(), 1, "{out}");
    assert!(
        out.starts_with(&format!("plots: ")) && out.contains(s(&run.join("plots"))),
        "{out}"
    );

    // merge: the merged folder.
    for k in ["1/2", "2/2"] {
        let shard = dir.join(format!("shard{}", &k[..1]));
        quiet_ok(&[
            "run",
            "grids/quick.toml",
            "--out",
            s(&shard),
            "--backend",
            "cpu",
            "--shard",
            k,
            "--no-plots",
            "-q",
        ]);
    }
    let merged = dir.join("merged");
    let out = quiet_ok(&[
        "merge",
        s(&dir.join("shard1")),
        s(&dir.join("shard2")),
        "--out",
        s(&merged),
        "-q",
    ]);
    assert!(
        out.starts_with("merged 2 folders: 48 instances") && out.trim_end().ends_with(s(&merged)),
        "{out}"
    );

    assert!(quiet_ok(&["params", "-q"]).contains("controller.slip_rpm"));
    assert!(quiet_ok(&["completions", "bash", "-q"]).contains("_sweep"));
    assert!(quiet_ok(&["--version"]).starts_with("sweep "));
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn quiet_never_hides_an_error() {
    let o = sweep(&["run", "grids/no-such-grid.toml", "--quiet"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(o.stdout.is_empty(), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).starts_with("error: "),
        "{}",
        text(&o)
    );
}

/// `sweep … | head -1`: a reader that closes the pipe early ends the output quietly (SIGPIPE, as
/// other Unix tools), never with a panic (exit 101) and a backtrace on stderr. The pipe's read end
/// is closed before the child starts, so its first write fails whatever the pipe buffer's size.
#[cfg(unix)]
#[test]
fn a_closed_pipe_ends_the_output_without_a_panic() {
    use std::os::fd::{FromRawFd, OwnedFd};
    use std::os::unix::process::ExitStatusExt;
    use std::process::{Command, Stdio};
    let mut fds = [0i32; 2];
    // SAFETY: `fds` has room for the two descriptors pipe(2) writes.
    assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
    // SAFETY: both descriptors were just opened by pipe(2) and are owned here alone.
    let (read_end, write_end) =
        unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) };
    drop(read_end);
    let o = Command::new(crate::cases::BIN)
        .args(["params"])
        .current_dir(crate::cases::ROOT)
        .stdout(Stdio::from(write_end))
        .stderr(Stdio::piped())
        .output()
        .expect("the sweep binary runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.signal(),
        Some(libc::SIGPIPE),
        "{:?}: {err}",
        o.status
    );
    assert!(!err.contains("panicked"), "{err}");
}
