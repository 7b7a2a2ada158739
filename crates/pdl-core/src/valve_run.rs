//! One valve simulation from parameters to KPIs: the entry point the CLI, benches and Python use.

use std::time::Instant;

use crate::error::PdlError;
use crate::metrics::{KpiTracker, ValveKpis};
use crate::params::Params;
use crate::solver::{self, DenseOutput, Recorder, Stats};
use crate::system::Vector;
use crate::system::valve::{ValveMode, ValveSystem};

/// A finished valve run.
#[derive(Debug, Clone, PartialEq)]
pub struct ValveRun {
    /// KPIs of the run.
    pub kpis: ValveKpis,
    /// Solver work counters.
    pub stats: Stats,
    /// Wall time of the integration alone, without set-up and output (s).
    pub wall_s: f64,
    /// Final state `[x, v, V_w, V_in]`.
    pub y_end: Vector<4>,
}

/// Forwards every callback to the KPI tracker and to the caller's recorder.
struct Tee<'a, 'b, R> {
    kpis: KpiTracker<'a>,
    user: &'b mut R,
}

impl<R: Recorder<4, ValveMode>> Recorder<4, ValveMode> for Tee<'_, '_, R> {
    fn on_start(&mut self, t: f64, y: &Vector<4>, mode: &ValveMode) {
        self.kpis.on_start(t, y, mode);
        self.user.on_start(t, y, mode);
    }
    fn on_step(&mut self, mode: &ValveMode, dense: &dyn DenseOutput<4>) {
        self.kpis.on_step(mode, dense);
        self.user.on_step(mode, dense);
    }
    fn on_event(&mut self, t: f64, kind: usize, before: &Vector<4>, after: &Vector<4>, mode: &ValveMode) {
        self.kpis.on_event(t, kind, before, after, mode);
        self.user.on_event(t, kind, before, after, mode);
    }
}

/// Simulate the valve of `params` (validated first) from the paper's initial state.
pub fn simulate<R: Recorder<4, ValveMode>>(params: &Params, recorder: &mut R) -> Result<ValveRun, PdlError> {
    params.validate()?;
    let sys = ValveSystem::new(params);
    simulate_system(&sys, params, recorder)
}

/// Simulate an already built system (`params` must be the ones it was built from).
pub fn simulate_system<R: Recorder<4, ValveMode>>(
    sys: &ValveSystem,
    params: &Params,
    recorder: &mut R,
) -> Result<ValveRun, PdlError> {
    let t_end = params.inputs.t_end_s;
    let mut tee = Tee {
        kpis: KpiTracker::new(sys),
        user: recorder,
    };
    let start = Instant::now();
    let result = solver::integrate(sys, 0.0, sys.initial_state(), t_end, &params.solver, &mut tee);
    let wall_s = start.elapsed().as_secs_f64();
    let sol = result.map_err(|f| PdlError::Solver(f.error))?;
    Ok(ValveRun {
        kpis: tee.kpis.finish(sol.t, &sol.y, &sol.mode),
        stats: sol.stats,
        wall_s,
        y_end: sol.y,
    })
}
