//! One braking run of the whole system, from parameters to KPIs (MODEL.md §9).

use std::time::Instant;

use crate::error::PdlError;
use crate::metrics::braking::{BrakingKpis, BrakingTracker};
use crate::params::Params;
use crate::solver::{self, Recorder, Stats, StopReason};
use crate::system::Vector;
use crate::system::braking::{BrakingMode, BrakingSystem, N};

/// A finished braking run.
#[derive(Debug, Clone, PartialEq)]
pub struct BrakingRun {
    /// KPIs.
    pub kpis: BrakingKpis,
    /// Solver work counters.
    pub stats: Stats,
    /// Wall time of the integration alone (s).
    pub wall_s: f64,
    /// Whether the vehicle came to rest (else the run hit its time limit).
    pub stopped: bool,
    /// Final state.
    pub y_end: Vector<N>,
}

/// Simulate the braking event of `params` (its `inputs.pm_pa` is the pedal); `pedal_time_s`
/// starts the KPI window.
pub fn simulate<R: Recorder<N, BrakingMode>>(
    params: &Params,
    pedal_time_s: f64,
    recorder: &mut R,
) -> Result<BrakingRun, PdlError> {
    params.validate()?;
    let sys = BrakingSystem::new(params);
    // The KPI tracker first, then the caller's recorder (a pair records into both).
    let mut tee = (BrakingTracker::new(&sys, pedal_time_s), recorder);
    let start = Instant::now();
    let result = solver::integrate(
        &sys,
        0.0,
        sys.initial_state(),
        params.inputs.t_end_s,
        &params.solver,
        &mut tee,
    );
    let wall_s = start.elapsed().as_secs_f64();
    let sol = result.map_err(|f| PdlError::Solver(f.error))?;
    Ok(BrakingRun {
        kpis: tee.0.finish(sol.t, &sol.y, &sol.mode),
        stats: sol.stats,
        wall_s,
        stopped: matches!(sol.reason, StopReason::Terminal { .. }),
        y_end: sol.y,
    })
}
