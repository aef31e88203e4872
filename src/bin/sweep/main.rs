//! `sweep`: command-line front end. Parses arguments, runs, maps outcomes to the exit code. One
//! Args struct and one function per subcommand, grouped by what they work on: [`study`] (a
//! results folder), [`single`] (one instance or component), [`bench`]; [`numbers`] checks the
//! numbers they take.

/// `--quiet`: set once from the command line, read by [`log!`] and the progress display.
static QUIET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether `--quiet` was given.
pub(crate) fn quiet() -> bool {
    QUIET.load(std::sync::atomic::Ordering::Relaxed)
}

/// A log line on stderr (a note, an equilibrium, a timing), dropped under `--quiet`. Errors and
/// warnings are not logs: they use `eprintln!` and always appear.
macro_rules! log {
    ($($t:tt)*) => {
        if !crate::quiet() {
            eprintln!($($t)*);
        }
    };
}

mod bench;
mod converter;
mod numbers;
mod progress;
mod search;
mod single;
mod study;

use bench::*;
use converter::*;
use single::*;
use study::*;

use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

/// `--version`: the version, the commit the binary was built from (embedded by build.rs; `-dirty`
/// with local changes, `unknown` outside a git checkout) and the backends it can run.
const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (commit ",
    env!("SWEEP_GIT_COMMIT"),
    "; backends: gpu-f32 via wgpu (Vulkan, GL, Metal, DX12), cpu-f64)"
);

#[derive(Parser)]
#[command(
    name = "sweep",
    version = VERSION,
    about = "GPU-batched parameter sweeps of an automatic-transmission driveline"
)]
struct Cli {
    /// No progress and no log lines on stderr (errors and warnings still appear); stdout, the
    /// results and paths, is the same.
    #[arg(long, short, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate one instance and print its metrics as JSON.
    Point(PointArgs),
    /// Run the converter test jig (thesis 3.1) and print sampled CSV.
    Jig(JigArgs),
    /// Print the converter's steady characteristic (torque ratio, capacity factor, efficiency).
    Characteristic(CharacteristicArgs),
    /// The converter from data: `sweep converter fit TABLE.csv` fits its geometry to a K/TR table.
    Converter(ConverterArgs),
    /// Simulate one instance and write a decimated time series as CSV.
    Trace(TraceArgs),
    /// Run a sweep described by a grid file and write a results folder.
    Run(RunArgs),
    /// Print what a grid would run: instances, step, estimated time and memory.
    Plan(PlanArgs),
    /// Time the same instances on every available backend (instance-steps per second, per stage).
    Bench(BenchArgs),
    /// Pareto fronts per window and the slip look-up table (optionally QP-smoothed) of a results
    /// folder; writes pareto.csv, slip_table.csv, slip_table.json and a summary.md section.
    /// Exit 0: every window feasible; 2: some window infeasible or the QP unsolved; 1: error.
    Table(TableArgs),
    /// Pictures of a results folder into RESULTS_DIR/plots/: heatmaps of F, N (and --metric) over
    /// pairs of swept axes, order-2 level/isolation vs engine speed, and (after `sweep table`) the
    /// Pareto fronts and the slip table. With --trace, a `sweep trace` CSV as stacked time plots.
    /// Exit 0: every figure written; 2: some figure failed (warnings); 1: error.
    Plot(PlotArgs),
    /// Merge complete shard folders of one grid into one results folder.
    Merge(MergeArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish or powershell) on stdout, e.g.
    /// `sweep completions bash > ~/.local/share/bash-completion/completions/sweep`.
    Completions(CompletionsArgs),
    /// List the model's parameters: dotted path, unit, default, bounds and meaning (the paths a
    /// grid's `[base]`/`[axes]` and `--set` accept).
    Params(ParamsArgs),
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Point(a) => cmd_point(a),
        Command::Characteristic(a) => cmd_characteristic(a),
        Command::Converter(a) => cmd_converter(a),
        Command::Trace(a) => cmd_trace(a),
        Command::Run(a) => cmd_run(a),
        Command::Plan(a) => cmd_plan(a),
        Command::Bench(a) => cmd_bench(a),
        Command::Table(a) => cmd_table(a),
        Command::Plot(a) => cmd_plot(a),
        Command::Merge(a) => cmd_merge(a),
        Command::Jig(a) => cmd_jig(a),
        Command::Params(a) => cmd_params(a),
        Command::Completions(a) => {
            use clap::CommandFactory;
            clap_complete::generate(
                a.shell,
                &mut Cli::command(),
                "sweep",
                &mut std::io::stdout(),
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// Print a shell completion script on stdout.
#[derive(clap::Args)]
struct CompletionsArgs {
    /// bash, zsh, fish, elvish or powershell.
    shell: clap_complete::Shell,
}

fn main() -> ExitCode {
    // `sweep … | head` closes the pipe early: end quietly, as other Unix tools do, instead of
    // panicking in `println!` (the Rust runtime ignores SIGPIPE by default). Every results file is
    // written atomically, so a run ended this way loses nothing it had finished.
    #[cfg(unix)]
    // SAFETY: called first in main, before any other thread exists; SIG_DFL is a valid handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // Mesa's software drivers complain on stderr unless XDG_RUNTIME_DIR names a private directory.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let dir = std::env::temp_dir().join(format!("sweep-xdg-{}", std::process::id()));
        if std::fs::create_dir_all(&dir).is_ok() {
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
            }
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
    // Usage errors exit 1 (setup error), like every other error before a run starts.
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 1 } else { 0 });
        }
    };
    QUIET.store(cli.quiet, std::sync::atomic::Ordering::Relaxed);
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
