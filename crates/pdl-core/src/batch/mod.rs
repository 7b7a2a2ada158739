//! Studies: parameter sweeps and Monte Carlo tolerance studies, run in parallel with rayon.
//!
//! A study maps a run index to a result through one pure function ([`Study::run`]): the run's
//! parameter values come from its index alone (a grid point, or stream `i` of the seed), so the
//! results are bit-identical for any thread count and any chunking. [`execute`] runs a range of
//! indices in chunks, in parallel inside a chunk, and hands each chunk's results to a sink in
//! index order; memory is bounded by the chunk, whatever the number of runs.

pub mod design;
pub mod robustness;
pub mod sampling;
pub mod scenario;
pub mod summary;
pub mod table;
pub mod workers;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

pub use design::{Axis, Design, Distribution, Grid, MonteCarlo, Tolerance};
pub use sampling::Sampling;
pub use scenario::StudyScenario;
pub use workers::{ThreadsError, Workers};

use crate::error::{ParamError, PdlError};
use crate::params::Params;

/// A whole study: what is simulated, what varies, what is reported.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    /// Nominal parameters (the scenario's inputs applied).
    pub nominal: Params,
    /// The simulation of each run.
    pub scenario: StudyScenario,
    /// What varies.
    pub design: Design,
    /// KPI names, in column order.
    pub metrics: Vec<String>,
}

/// The failure kind of a run whose sampled parameters are invalid (the others are
/// [`crate::SolverError::KINDS`]).
pub const INVALID_PARAMETERS: &str = "invalid_parameters";

/// Why a run produced no KPIs.
#[derive(Debug, Clone, PartialEq)]
pub struct RunFailure {
    /// Machine-readable kind: `invalid_parameters` or the solver error's kind.
    pub kind: String,
    /// The error message.
    pub message: String,
}

/// The result of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// Run index (also its random stream).
    pub index: u64,
    /// The varied parameters' values (SI), in the design's order.
    pub inputs: Vec<f64>,
    /// The KPIs, or why there are none.
    pub outcome: Result<Vec<f64>, RunFailure>,
}

impl Study {
    /// A study of `design` on `scenario` over `base`; checks the KPI names (empty: the
    /// scenario's defaults) and that the nominal parameters are valid.
    pub fn new(
        base: &Params,
        scenario: StudyScenario,
        design: Design,
        metrics: Vec<String>,
    ) -> Result<Study, ParamError> {
        let nominal = scenario.prepare(base);
        nominal.validate()?;
        let metrics = if metrics.is_empty() {
            scenario.default_metrics().into_iter().map(String::from).collect()
        } else {
            metrics
        };
        scenario.check_metrics(&metrics)?;
        design.check()?;
        Ok(Study {
            nominal,
            scenario,
            design,
            metrics,
        })
    }

    /// Number of runs.
    pub fn len(&self) -> u64 {
        self.design.len()
    }

    /// Whether the study has no runs.
    pub fn is_empty(&self) -> bool {
        self.design.is_empty()
    }

    /// The parameters of run `index`, validated.
    pub fn params_of(&self, index: u64) -> (Vec<f64>, Result<Params, ParamError>) {
        let inputs = self.design.point(index);
        let mut p = self.nominal.clone();
        let applied = self
            .design
            .params()
            .iter()
            .zip(&inputs)
            .try_for_each(|(path, &v)| path.set(&mut p, v))
            .and_then(|()| p.validate())
            .map(|()| p);
        (inputs, applied)
    }

    /// Run `index`: a pure function of the study and the index.
    pub fn run(&self, index: u64) -> RunRecord {
        let (inputs, params) = self.params_of(index);
        let outcome = params
            .map_err(PdlError::from)
            .and_then(|p| self.scenario.run(&p, &self.metrics))
            .map_err(run_failure);
        RunRecord { index, inputs, outcome }
    }
}

impl Study {
    /// Whether [`Study::run_range`] runs several runs at a time in lanes: a valve study whose
    /// method runs in lanes ([`crate::solver::lanes::in_lanes`]).
    pub fn runs_in_lanes(&self) -> bool {
        self.scenario.is_valve() && crate::solver::lanes::in_lanes(self.nominal.solver.method)
    }

    /// Runs a worker takes at a time from a chunk: sixteen rounds of the study's lanes for a
    /// study in lanes, one for any other (a braking run is tens of milliseconds, so a piece of 64
    /// would give a chunk of a few runs to one thread).
    pub fn piece_runs(&self) -> u64 {
        if self.runs_in_lanes() { PIECE_RUNS } else { 1 }
    }

    /// Runs `range`, each [`Study::run`] to the bit: a study in lanes ([`Study::runs_in_lanes`])
    /// runs them several at a time in the lanes of the vector unit (docs/model.md §13), any
    /// other one by one.
    pub fn run_range(&self, range: std::ops::Range<u64>) -> Vec<RunRecord> {
        if !self.runs_in_lanes() {
            return range.map(|i| self.run(i)).collect();
        }
        // Each run's draw, with its parameter error if it has one; the valid sets, in order, go
        // to the lanes.
        let mut valid: Vec<Params> = Vec::with_capacity((range.end - range.start) as usize);
        let drawn: Vec<(u64, Vec<f64>, Option<ParamError>)> = range
            .map(|i| {
                let (inputs, params) = self.params_of(i);
                let invalid = match params {
                    Ok(p) => {
                        valid.push(p);
                        None
                    }
                    Err(e) => Some(e),
                };
                (i, inputs, invalid)
            })
            .collect();
        let mut simulated = self.scenario.run_valves(&valid, &self.metrics).into_iter();
        drawn
            .into_iter()
            .map(|(index, inputs, invalid)| {
                let outcome = match invalid {
                    None => simulated.next().expect("one result a valid run"),
                    Some(e) => Err(PdlError::from(e)),
                };
                RunRecord {
                    index,
                    inputs,
                    outcome: outcome.map_err(run_failure),
                }
            })
            .collect()
    }
}

/// A run's error as its record states it.
fn run_failure(e: PdlError) -> RunFailure {
    RunFailure {
        kind: match &e {
            PdlError::Param(_) => INVALID_PARAMETERS.to_string(),
            PdlError::Solver(s) => s.kind().to_string(),
        },
        message: e.to_string(),
    }
}

/// Runs a worker takes at a time from the chunk of a study in lanes ([`Study::piece_runs`]):
/// sixteen rounds of the study's lanes, so a piece's last runs leave its lanes idle for a few
/// percent of it.
const PIECE_RUNS: u64 = 16 * crate::batch::scenario::STUDY_LANES as u64;

/// How [`execute`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Completion {
    /// Every run in the range was done.
    Finished,
    /// The cancel flag was raised; the runs before `next` are done and written.
    Cancelled {
        /// First run not done.
        next: u64,
    },
}

/// Progress of a running study, for bars and logs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Runs done (including those done before a resume).
    pub done: u64,
    /// Runs in the study.
    pub total: u64,
    /// Runs that failed so far (this session).
    pub failed: u64,
    /// Seconds since this session started.
    pub elapsed_s: f64,
}

/// Wall time a chunk aims at: long enough to amortise the hand-over, short enough for prompt
/// progress and cancellation.
const CHUNK_TARGET_S: f64 = 0.25;

/// Run the indices `runs` (within `0..study.len()`) with `jobs` threads (1: serially on this
/// thread, through the same code), handing each chunk's records, in index order, to `sink`;
/// `progress` after each chunk. Raising `cancel` stops between runs; the runs before the first
/// undone one are still sunk. A range is what a resumed study or one task of a cluster runs.
///
/// With more than one thread, a chunk is sunk on this thread while the workers compute the
/// next one, so writing a table never leaves them idle.
pub fn execute<E>(
    study: &Study,
    runs: std::ops::Range<u64>,
    jobs: usize,
    cancel: &AtomicBool,
    sink: &mut dyn FnMut(&[RunRecord]) -> Result<(), E>,
    progress: &mut dyn FnMut(Progress),
) -> Result<Completion, E>
where
    E: From<ThreadsError>,
{
    let workers = Workers::new(jobs)?;
    let jobs = workers.jobs();
    let total = runs.end.min(study.len());
    let began = Instant::now();
    let mut next = runs.start;
    // A round: one piece of runs for each thread. The first chunk is two rounds of single runs
    // or one round of pieces (a study in lanes: 2·jobs runs were one short piece, on one
    // thread), and every chunk whole rounds, so no thread starts a chunk without a piece.
    let piece_runs = study.piece_runs();
    let round = jobs as u64 * piece_runs;
    let mut chunk = round.max(2 * jobs as u64);
    let mut failed = 0;
    // The chunk computed last and not yet sunk, with the runs done and failed once it is.
    let mut behind: Option<(Vec<RunRecord>, u64, u64)> = None;
    let mut sink_behind = |behind: Option<(Vec<RunRecord>, u64, u64)>| -> Result<(), E> {
        if let Some((records, done, failed)) = behind {
            sink(&records)?;
            progress(Progress {
                done,
                total,
                failed,
                elapsed_s: began.elapsed().as_secs_f64(),
            });
        }
        Ok(())
    };
    while next < total {
        let end = (next + chunk).min(total);
        let t0 = Instant::now();
        let piece = |runs: std::ops::Range<u64>| {
            if cancel.load(Ordering::Relaxed) {
                runs.map(|_| None).collect()
            } else {
                study.run_range(runs).into_iter().map(Some).collect()
            }
        };
        let compute = || {
            let results: Vec<Option<RunRecord>> = workers.map_pieces(next..end, piece_runs, piece);
            (results, t0.elapsed())
        };
        let previous = behind.take();
        let ((results, compute_time), sunk) = if jobs > 1 && previous.is_some() {
            std::thread::scope(|scope| {
                let computing = scope.spawn(compute);
                let sunk = sink_behind(previous);
                // A worker's panic goes on as itself, as it did through the pool alone.
                let computed = computing
                    .join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
                (computed, sunk)
            })
        } else {
            // Serially, a failed sink ends the study before the next chunk is computed.
            sink_behind(previous)?;
            (compute(), Ok(()))
        };
        sunk?;
        let done: Vec<RunRecord> = results.into_iter().map_while(|r| r).collect();
        failed += done.iter().filter(|r| r.outcome.is_err()).count() as u64;
        let n_done = done.len() as u64;
        next += n_done;
        if next < end {
            sink_behind(Some((done, next, failed)))?;
            return Ok(Completion::Cancelled { next });
        }
        behind = Some((done, next, failed));
        // Size the next chunk for about CHUNK_TARGET_S of work, in whole rounds.
        let rate = n_done as f64 / compute_time.as_secs_f64().max(1e-9);
        let want = (rate * CHUNK_TARGET_S).clamp(jobs as f64, 65_536.0) as u64;
        chunk = want.div_ceil(round) * round;
    }
    sink_behind(behind)?;
    Ok(Completion::Finished)
}
