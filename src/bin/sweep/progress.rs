//! `sweep run`'s progress on stderr. On a terminal: one line, redrawn in place while a batch
//! integrates (every [`sweep::run::PROGRESS_INTERVAL_S`]) and after each batch, cut to the
//! terminal's width so that it never wraps, and erased before any other message. Not on a
//! terminal (a log file, a Slurm job): no escape sequences, one plain line per batch.

use std::collections::BTreeMap;

use sweep::run::{human_duration, Event};

/// The progress display of one run.
pub(crate) struct Progress {
    tty: bool,
    /// `--quiet`: nothing at all (errors are not progress: they still reach stderr).
    quiet: bool,
    /// Whether a progress line is on the screen (to be erased before other output).
    drawn: bool,
}

/// The terminal's width in columns: the window size of stderr, else `$COLUMNS`, else 80.
fn terminal_columns() -> usize {
    #[cfg(unix)]
    {
        let mut ws = libc::winsize {
            ws_row: 0,
            ws_col: 0,
            ws_xpixel: 0,
            ws_ypixel: 0,
        };
        // SAFETY: TIOCGWINSZ writes one `winsize` into the struct passed; fd 2 is stderr.
        let ok = unsafe { libc::ioctl(2, libc::TIOCGWINSZ, &mut ws) } == 0;
        if ok && ws.ws_col > 0 {
            return ws.ws_col as usize;
        }
    }
    std::env::var("COLUMNS")
        .ok()
        .and_then(|c| c.parse().ok())
        .filter(|&c| c > 0)
        .unwrap_or(80)
}

/// `line` cut to `width − 1` characters (a line that fills the last column makes some terminals
/// wrap), with `…` as its last character when cut.
pub(crate) fn fit(line: &str, width: usize) -> String {
    let room = width.saturating_sub(1).max(1);
    if line.chars().count() <= room {
        return line.to_string();
    }
    let mut s: String = line.chars().take(room - 1).collect();
    s.push('…');
    s
}

/// `[batch/batches] done/to_run (p %), elapsed, ETA` of the instances of this session.
fn status_line(batch: usize, batches: usize, done: usize, to_run: usize, elapsed_s: f64) -> String {
    let frac = done as f64 / to_run.max(1) as f64;
    let eta = if done > 0 {
        human_duration(elapsed_s * (1.0 - frac) / frac)
    } else {
        "–".into()
    };
    format!(
        "[{batch}/{batches}] {done}/{to_run} instances ({:.1} %), {} elapsed, ETA {eta}",
        100.0 * frac,
        human_duration(elapsed_s),
    )
}

pub(crate) fn counts_text(counts: &BTreeMap<String, usize>) -> String {
    counts
        .iter()
        .map(|(k, n)| format!("{k} {n}"))
        .collect::<Vec<_>>()
        .join(", ")
}

impl Progress {
    pub(crate) fn new(tty: bool, quiet: bool) -> Self {
        Self {
            tty,
            quiet,
            drawn: false,
        }
    }

    /// Draws `line` over the progress line (terminal only).
    fn draw(&mut self, line: &str) {
        eprint!("\r{}\x1b[K", fit(line, terminal_columns()));
        self.drawn = true;
    }

    /// Erases the progress line, so that a message starts on a clean line.
    fn clear(&mut self) {
        if self.drawn {
            eprint!("\r\x1b[K");
            self.drawn = false;
        }
    }

    /// A message on its own line (the progress line erased first).
    fn say(&mut self, msg: &str) {
        self.clear();
        eprintln!("{msg}");
    }

    pub(crate) fn show(&mut self, e: &Event) {
        if self.quiet {
            return;
        }
        match e {
            Event::Started {
                name,
                selected,
                done_before,
                to_run,
                batches,
                batch,
                step,
                backend,
                estimate,
                dropped_tail,
            } => {
                if *dropped_tail {
                    self.say("note: dropped the incomplete last journal line (the batch in flight when the run was killed)");
                }
                self.say(&format!(
                    "sweep `{name}`: {selected} instances, {done_before} finished before, {to_run} to run in {batches} batch{} of ≤ {} (from {batch})",
                    if *batches == 1 { "" } else { "es" },
                    batch.size
                ));
                self.say(&format!(
                    "step {:e} s ({}), backend {} ({}); estimate ≈ {} on the CPU reference. Ctrl-C stops after the current batch.",
                    step.dt_s,
                    step.source,
                    backend.kind,
                    backend.description,
                    human_duration(estimate.cpu_wall_s * *to_run as f64 / (*selected).max(1) as f64)
                ));
            }
            Event::BackendSwitch { began, now } => self.say(&format!(
                "note: this folder's rows so far were made on {began}; this session runs on {now} (--backend), recorded in its session"
            )),
            Event::Progress {
                batch,
                batches,
                done,
                to_run,
                elapsed_s,
            } => {
                if self.tty {
                    self.draw(&status_line(*batch, *batches, *done, *to_run, *elapsed_s));
                }
            }
            Event::Batch {
                batch,
                batches,
                done,
                to_run,
                elapsed_s,
                counts,
            } => {
                let line = format!(
                    "{}; {}",
                    status_line(*batch, *batches, *done, *to_run, *elapsed_s),
                    counts_text(counts)
                );
                if self.tty {
                    self.draw(&line);
                    if batch == batches {
                        eprintln!();
                        self.drawn = false;
                    }
                } else {
                    eprintln!("{line}");
                }
            }
            Event::Stopping { done, to_run } => self.say(&format!(
                "stopping: {done} of {to_run} instances of this session are finished and journalled"
            )),
            Event::Finalizing => self.clear(),
        }
    }
}

impl Progress {
    /// A search's progress: within a generation (terminal only) the designs integrated so far,
    /// after each one line with the evaluations, front sizes and hypervolumes of its windows.
    pub(crate) fn show_search(&mut self, e: &sweep::search::SearchEvent, generations: usize) {
        use sweep::search::SearchEvent;
        if self.quiet {
            return;
        }
        match e {
            SearchEvent::Progress {
                generation,
                done,
                total,
            } => {
                if self.tty {
                    self.draw(&format!(
                        "generation {generation}/{generations}: {done}/{total} designs ({:.1} %)",
                        100.0 * *done as f64 / (*total).max(1) as f64
                    ));
                }
            }
            SearchEvent::Generation(r) => {
                let list = |f: &dyn Fn(&sweep::search::state::WindowRecord) -> String| {
                    r.windows.iter().map(f).collect::<Vec<_>>().join(" ")
                };
                self.say(&format!(
                    "generation {}/{generations}: {} evaluations per window; front points {}; hypervolume {}",
                    r.generation,
                    r.windows.first().map_or(0, |w| w.evaluations),
                    list(&|w| w.front.len().to_string()),
                    list(&|w| format!("{:.4e}", w.hypervolume)),
                ));
            }
            SearchEvent::DroppedTornLine => self.say(
                "note: dropped the incomplete last line of the search journal (the generation in flight when the run was killed)",
            ),
        }
    }
}
