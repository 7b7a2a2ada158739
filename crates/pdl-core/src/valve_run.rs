//! One valve simulation from parameters to KPIs: the entry point the CLI, benches and Python use.

use std::time::Instant;

use crate::error::PdlError;
use crate::metrics::{KpiTracker, ValveKpis};
use crate::params::Params;
use crate::solver::{self, Recorder, Stats};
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
    // The KPI tracker first, then the caller's recorder (a pair records into both).
    let mut tee = (KpiTracker::new(sys), recorder);
    let start = Instant::now();
    let result = solver::integrate(sys, 0.0, sys.initial_state(), t_end, &params.solver, &mut tee);
    let wall_s = start.elapsed().as_secs_f64();
    let sol = result.map_err(|f| PdlError::Solver(f.error))?;
    let kpis = tee.0.finish(sol.t, &sol.y, &sol.mode);
    check_invariants(&kpis, params, sol.t)?;
    Ok(ValveRun {
        kpis,
        stats: sol.stats,
        wall_s,
        y_end: sol.y,
    })
}

/// How far past a physical bound a result may lie before it is refused, relative to the bound's
/// scale: the integrator resolves states to about `rtol`, so ten times that, never less than
/// 10⁻³ and never more than 10 %, past which the result is not a result whatever the
/// tolerance (docs/reliability.md, "Plausibility").
fn invariant_slack(params: &Params) -> f64 {
    (10.0 * params.solver.rtol.max(params.solver.atol)).clamp(1e-3, 0.1)
}

/// How far a penalty contact may press the core past a stop, as a share of the stroke: the
/// penalty spring lets it in by `F / penalty_k` (about 1.5 % at the defaults), so 10 %.
const PENALTY_PENETRATION: f64 = 0.1;

/// Refuse a finished run whose result the physics cannot produce: the wheel cylinder above the
/// highest inlet pressure of the run at the end (the wheel fills only from the inlet, so it can
/// hold a pressure the inlet has since left, never one it never had), or the core outside its
/// stroke `[0, x_m]` at any step (hard stops; a penalty contact may press in a little).
fn check_invariants(k: &ValveKpis, params: &Params, t_s: f64) -> Result<(), PdlError> {
    let slack = invariant_slack(params);
    let xm = params.valve.xm;
    let pm_max = params.inputs.pm_pa.max_value();
    let stop_slack = match params.valve.contact {
        crate::params::ContactModel::Penalty => slack.max(PENALTY_PENETRATION),
        _ => slack,
    };
    let broken = if k.pw_final_pa > pm_max + slack * pm_max.max(1e5) {
        Some(format!(
            "wheel pressure {:.4} MPa above the highest inlet pressure {:.4} MPa (tolerances too loose: lower solver.rtol)",
            k.pw_final_pa * 1e-6,
            pm_max * 1e-6
        ))
    } else if k.x_min_m < -stop_slack * xm || k.x_max_m > xm * (1.0 + stop_slack) {
        Some(format!(
            "core travelled over [{:.4}, {:.4}] mm, outside its stroke [0, {:.4}] mm",
            k.x_min_m * 1e3,
            k.x_max_m * 1e3,
            xm * 1e3
        ))
    } else {
        None
    };
    match broken {
        Some(what) => Err(PdlError::Solver(crate::error::SolverError::Invariant { t_s, what })),
        None => Ok(()),
    }
}
