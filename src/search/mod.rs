//! The built-in optimiser (`[sweep] search`, docs/running.md): NSGA-II over a grid's decision
//! axes instead of their full product, every generation one batch on the chosen backend, every
//! generation journalled so that `--resume` after a kill continues to the same final front.
//!
//! Per window (a combination of the grid's other axes, e.g. the thesis's speed windows) one
//! population of `population` designs evolves for `generations` generations (the initial
//! population is the first); all windows' new designs of a generation are integrated together.
//! The stage by concept: [`rng`] (the seeded streams), [`nsga2`] (the algorithm's operators),
//! [`problem`] (genes ↔ instances, evaluation), [`state`] (state.json and the journal),
//! [`output`] (generations.csv, front.csv), [`compare`] (against an exhaustive run's exact
//! fronts).

#![allow(clippy::result_large_err)] // RunError carries a GridError (see grid.rs)

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::decide::pareto::{hypervolume, FrontEntry};
use crate::grid::{SearchSpec, SweepPlan};
use crate::integrate::{Backend, BackendInfo};
use crate::run::RunError;

pub mod compare;
pub mod nsga2;
pub mod output;
pub mod problem;
pub mod rng;
pub mod state;

use nsga2::{Bounds, Operators};
use problem::Problem;
use rng::Rng;
use state::{Journal, Population, Record, State, WindowRecord};

/// The search's folder inside a results folder.
pub const SEARCH_DIR: &str = "search";

/// How to run a search.
#[derive(Clone, Debug)]
pub struct SearchOptions {
    /// The results folder (the search writes `OUT/search/`).
    pub out: PathBuf,
    pub backend: Backend,
    pub resume: bool,
    /// Set (e.g. by a SIGINT handler) to stop after the generation in flight.
    pub stop: Option<Arc<AtomicBool>>,
}

/// What a search reports as it goes.
#[derive(Clone, Debug)]
pub enum SearchEvent {
    /// Designs of the generation in flight integrated so far, of `total`.
    Progress {
        generation: usize,
        done: usize,
        total: usize,
    },
    /// A generation finished (its journal line is on disk).
    Generation(Record),
    /// `--resume` found an incomplete last journal line and dropped it.
    DroppedTornLine,
}

/// How a search ended.
#[derive(Clone, Debug)]
pub struct SearchReport {
    /// The generations on disk (all of them when `complete`).
    pub records: Vec<Record>,
    pub complete: bool,
    /// The backend of this session's batches (none if it ran none).
    pub backend: Option<BackendInfo>,
    /// `OUT/search`.
    pub dir: PathBuf,
}

/// The abstract search the plan-level [`run`] drives (and the tests drive with analytic
/// objectives): windows × bounds, settings, the hypervolume reference if given.
pub struct Driver<'a> {
    pub spec: &'a SearchSpec,
    pub bounds: Bounds,
    pub windows: usize,
    /// `[objectives] reference`; else each window's worst objectives in its initial population.
    pub reference: Option<[f64; 2]>,
    /// Names the search in its files (resume refuses another's).
    pub id: String,
}

impl Driver<'_> {
    fn operators(&self) -> Operators {
        Operators {
            crossover_eta: self.spec.crossover_eta,
            mutation_eta: self.spec.mutation_eta,
            crossover_probability: self.spec.crossover_probability,
        }
    }

    /// Runs (or with `resume`, continues) the search in `dir`: `evaluate` gives the objectives of
    /// (window, genes) designs, one call per generation; `on_generation` sees every record on
    /// disk after each generation. Returns the records and whether all generations are done
    /// (false: `stop` was set).
    pub fn drive(
        &self,
        dir: &Path,
        resume: bool,
        stop: Option<&AtomicBool>,
        evaluate: &mut dyn FnMut(usize, &[(usize, Vec<f64>)]) -> Result<Vec<[f64; 2]>, RunError>,
        on_generation: &mut dyn FnMut(&[Record], bool) -> Result<(), RunError>,
    ) -> Result<(Vec<Record>, bool), RunError> {
        let (mut journal, mut records, mut state) = match State::load(dir, &self.id)? {
            Some(s) if resume => {
                let (mut j, mut records, dropped) = Journal::resume(dir, &self.id)?;
                // A kill between state.json and the journal line leaves the state one ahead.
                if s.generation == records.len() + 1 {
                    let r = self.record(&s);
                    j.append(&r)?;
                    records.push(r);
                }
                if s.generation != records.len() {
                    return Err(RunError::Mismatch {
                        path: dir.to_path_buf(),
                        what: format!(
                            "state.json is at generation {} and the journal at {}",
                            s.generation,
                            records.len()
                        ),
                    });
                }
                on_generation(&records, dropped)?;
                (j, records, Some(s))
            }
            _ => (Journal::create(dir, &self.id)?, Vec::new(), None),
        };
        let op = self.operators();
        let n = self.spec.population;
        while records.len() < self.spec.generations {
            if stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
                return Ok((records, false));
            }
            let generation = records.len() + 1;
            let next = match state.take() {
                None => {
                    let mut rngs: Vec<Rng> = (0..self.windows)
                        .map(|w| Rng::new(self.spec.seed, w as u64))
                        .collect();
                    let genes: Vec<Vec<Vec<f64>>> = rngs
                        .iter_mut()
                        .map(|r| nsga2::initial(r, n, &self.bounds))
                        .collect();
                    let objectives = self.evaluate_all(generation, &genes, evaluate)?;
                    let windows = genes
                        .into_iter()
                        .zip(objectives)
                        .zip(rngs)
                        .map(|((genes, objectives), rng)| Population {
                            reference: self.reference.unwrap_or_else(|| worst_finite(&objectives)),
                            evaluations: genes.len(),
                            genes,
                            objectives,
                            rng,
                        })
                        .collect();
                    State {
                        generation,
                        windows,
                    }
                }
                Some(mut s) => {
                    let children: Vec<Vec<Vec<f64>>> = s
                        .windows
                        .iter_mut()
                        .map(|p| {
                            nsga2::offspring(
                                &mut p.rng,
                                &p.genes,
                                &p.objectives,
                                n,
                                &self.bounds,
                                &op,
                            )
                        })
                        .collect();
                    let objectives = self.evaluate_all(generation, &children, evaluate)?;
                    for ((p, genes), obj) in s.windows.iter_mut().zip(children).zip(objectives) {
                        p.evaluations += genes.len();
                        p.genes.extend(genes);
                        p.objectives.extend(obj);
                        let keep = nsga2::survive(&p.objectives, n);
                        p.genes = keep.iter().map(|&k| p.genes[k].clone()).collect();
                        p.objectives = keep.iter().map(|&k| p.objectives[k]).collect();
                    }
                    s.generation = generation;
                    s
                }
            };
            next.save(dir, &self.id)?;
            let r = self.record(&next);
            journal.append(&r)?;
            records.push(r);
            on_generation(&records, false)?;
            state = Some(next);
        }
        Ok((records, true))
    }

    /// All windows' designs in one call of `evaluate`, split back per window.
    fn evaluate_all(
        &self,
        generation: usize,
        genes: &[Vec<Vec<f64>>],
        evaluate: &mut dyn FnMut(usize, &[(usize, Vec<f64>)]) -> Result<Vec<[f64; 2]>, RunError>,
    ) -> Result<Vec<Vec<[f64; 2]>>, RunError> {
        let designs: Vec<(usize, Vec<f64>)> = genes
            .iter()
            .enumerate()
            .flat_map(|(w, g)| g.iter().map(move |x| (w, x.clone())))
            .collect();
        let mut all = evaluate(generation, &designs)?.into_iter();
        Ok(genes
            .iter()
            .map(|g| all.by_ref().take(g.len()).collect())
            .collect())
    }

    /// The journal's record of a state: per window the population's front (distinct designs) and
    /// its hypervolume.
    fn record(&self, s: &State) -> Record {
        let windows = s
            .windows
            .iter()
            .map(|p| {
                let rank = nsga2::ranks(&p.objectives);
                // The front's designs, each once (a duplicate kept by the survival is no new design).
                let mut front: Vec<Vec<f64>> = Vec::new();
                for i in 0..p.genes.len() {
                    let finite = p.objectives[i].iter().all(|x| x.is_finite());
                    if rank[i] == 0
                        && finite
                        && !front
                            .iter()
                            .any(|m| m[..p.genes[i].len()] == p.genes[i][..])
                    {
                        let mut m = p.genes[i].clone();
                        m.extend(p.objectives[i]);
                        front.push(m);
                    }
                }
                let g = self.bounds.lo.len();
                WindowRecord {
                    evaluations: p.evaluations,
                    hypervolume: hypervolume_of(&front, g, p.reference),
                    reference: p.reference,
                    front,
                }
            })
            .collect();
        Record {
            generation: s.generation,
            windows,
        }
    }
}

/// Hypervolume of front members (genes, then objectives at `g`, `g + 1`) from `reference`
/// ([`hypervolume`]).
pub fn hypervolume_of(front: &[Vec<f64>], g: usize, reference: [f64; 2]) -> f64 {
    let entries: Vec<FrontEntry> = front
        .iter()
        .map(|m| FrontEntry {
            f: m[g],
            n: m[g + 1],
            ids: vec![],
        })
        .collect();
    hypervolume(&entries, (reference[0], reference[1]))
}

/// The largest finite value of each objective (NaN when none is finite: hypervolume 0).
fn worst_finite(objectives: &[[f64; 2]]) -> [f64; 2] {
    let mut w = [f64::NAN; 2];
    for o in objectives
        .iter()
        .filter(|o| o.iter().all(|x| x.is_finite()))
    {
        for m in 0..2 {
            w[m] = if w[m].is_nan() { o[m] } else { w[m].max(o[m]) };
        }
    }
    w
}

/// How designs are scored beyond their objectives, part of the search's identity: a search begun
/// under another rule (before designs at full load scored (+∞, +∞)) does not resume under this
/// one, whose fronts would mix the two.
const SCORING: &str = "incomplete or at full load: (+inf, +inf)";

/// The search's identity: a hash of everything its designs' objectives depend on (the base
/// parameters, the axes, the scenario, the step, the objectives) and of its settings.
pub fn search_id(plan: &SweepPlan, dt_s: f64) -> String {
    let doc = serde_json::json!({
        "base": plan.base_tree(),
        "factors": plan.factors,
        "scenario": crate::run::step::scenario_text(&plan.scenario),
        "step_s": dt_s,
        "objectives": plan.objectives,
        "search": plan.search,
        "scoring": SCORING,
    });
    crate::run::id_hex(crate::grid::fnv1a64(doc.to_string().as_bytes()))
}

/// `sweep run` of a grid with `[sweep] search`: the search into `OUT/search/` (locked, resumable).
pub fn run(
    plan: &SweepPlan,
    opts: &SearchOptions,
    on_event: &mut dyn FnMut(SearchEvent),
) -> Result<SearchReport, RunError> {
    let spec = plan
        .search
        .as_ref()
        .expect("run::search needs a grid with [sweep] search");
    let problem = Problem::of(plan);
    let dt_s = crate::run::resolve_step(plan, false)?.dt_s;
    use crate::run::error::io_err as io;
    std::fs::create_dir_all(&opts.out).map_err(io(&opts.out))?;
    let _lock =
        crate::run::lock::FolderLock::acquire(&opts.out, &crate::run::execute::command_line())?;
    let dir = opts.out.join(SEARCH_DIR);
    let started = dir.join(state::JOURNAL).exists();
    if started && !opts.resume {
        return Err(RunError::Exists {
            path: opts.out.clone(),
            what: format!("{}/{}", SEARCH_DIR, state::JOURNAL),
        });
    }
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let reference = plan
        .objectives
        .as_ref()
        .and_then(|o| o.reference.as_ref())
        .map(|r| [r[0], r[1]]);
    let driver = Driver {
        spec,
        bounds: problem.bounds(),
        windows: problem.windows.len(),
        reference,
        id: search_id(plan, dt_s),
    };
    let mut backend_used = None;
    let on_event = std::cell::RefCell::new(on_event);
    let (records, complete) = driver.drive(
        &dir,
        opts.resume,
        opts.stop.as_deref(),
        &mut |generation, designs| {
            let total = designs.len();
            let (objectives, info) =
                problem.evaluate(plan, designs, dt_s, opts.backend, &mut |done| {
                    (on_event.borrow_mut())(SearchEvent::Progress {
                        generation,
                        done,
                        total,
                    })
                })?;
            backend_used = Some(info);
            Ok(objectives)
        },
        &mut |records, dropped| {
            if dropped {
                (on_event.borrow_mut())(SearchEvent::DroppedTornLine);
            }
            if let Some(last) = records.last() {
                output::write_tables(&dir, &problem, records)?;
                (on_event.borrow_mut())(SearchEvent::Generation(last.clone()));
            }
            Ok(())
        },
    )?;
    Ok(SearchReport {
        records,
        complete,
        backend: backend_used,
        dir,
    })
}

#[cfg(test)]
mod tests;
