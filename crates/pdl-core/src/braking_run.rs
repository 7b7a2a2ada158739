//! One braking run of the whole system, from parameters to KPIs (docs/model.md §10), and the
//! braking summary's vocabulary ([`SUMMARY`]).

use std::time::Instant;

use crate::error::PdlError;
use crate::metrics::braking::{BrakingKpis, BrakingTracker};
use crate::metrics::keys::{self, Key, Summary, Value, join, real, shown, solver_keys};
use crate::params::{ControllerKind, Method, Params};
use crate::solver::{self, Recorder, Stats, StopReason};
use crate::system::braking::{BrakingMode, BrakingSystem, N};
use crate::system::{HybridSystem, Vector};
use crate::trace::{BrakingColumns, BrakingTrace};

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
    /// The valve modulation of the run.
    pub controller: ControllerKind,
    /// The integration method.
    pub method: Method,
    /// The relative tolerance.
    pub rtol: f64,
    /// Where the run left the model's validity, one sentence each (docs/model.md §9).
    pub warnings: Vec<String>,
}

impl solver_keys::Work for BrakingRun {
    fn stats(&self) -> &Stats {
        &self.stats
    }
    fn event_kinds(&self) -> &'static [&'static str] {
        <BrakingSystem as HybridSystem<N>>::EVENT_KINDS
    }
    fn wall_s(&self) -> f64 {
        self.wall_s
    }
    fn method(&self) -> &'static str {
        self.method.name()
    }
    fn rtol(&self) -> f64 {
        self.rtol
    }
}

/// The braking run's own keys, before the solver's.
const BRAKING_KEYS: [Key<BrakingRun>; 22] = [
    shown("controller", "text", "valve modulation: pdl or pwm", |r| {
        Value::Text(r.controller.name().to_string())
    }),
    real(
        "rmse_mpa",
        "MPa",
        "blending error of eq 32: RMS of p_regen + p_w − p_m over the ECU samples from the pedal on",
        |r| Value::Real(r.kpis.rmse_mpa),
        true,
    ),
    real(
        "mean_decel_mps2",
        "m/s²",
        "mean deceleration from the pedal to standstill",
        |r| Value::Real(r.kpis.mean_decel_mps2),
        true,
    ),
    real(
        "mfdd_mps2",
        "m/s²",
        "mean fully developed deceleration, UN ECE R13-H (between 80 % and 10 % of the speed at the pedal)",
        |r| Value::Real(r.kpis.mfdd_mps2),
        true,
    ),
    real(
        "stop_distance_m",
        "m",
        "distance from the pedal to standstill",
        |r| Value::Real(r.kpis.stop_distance_m),
        true,
    ),
    real(
        "stop_time_s",
        "s",
        "time from the pedal (not from t = 0) to standstill",
        |r| Value::Real(r.kpis.stop_time_s),
        true,
    ),
    real(
        "v_pedal_kmh",
        "km/h",
        "speed when the pedal is pressed",
        |r| Value::Real(r.kpis.v_pedal_kmh),
        false,
    ),
    real(
        "energy_recovered_wh",
        "Wh",
        "energy into the battery, ∫ V_oc I dt",
        |r| Value::Real(r.kpis.energy_recovered_wh),
        true,
    ),
    real(
        "regen_share",
        "-",
        "motor share of the braking work (motor + friction brakes)",
        |r| Value::Real(r.kpis.regen_share),
        true,
    ),
    real(
        "pw_estimate_rmse_mpa",
        "MPa",
        "RMS error of the paper's sensorless estimate p_m − p_regen against p_w",
        |r| Value::Real(r.kpis.pw_estimate_rmse_mpa),
        true,
    ),
    real(
        "pw_model_estimate_rmse_mpa",
        "MPa",
        "RMS error of the ECU's own estimate of p_w, as it reports it (PDL's model estimate; empty for PWM, which keeps none)",
        |r| Value::Real(r.kpis.pw_model_estimate_rmse_mpa),
        true,
    ),
    real(
        "energy_balance_error_rel",
        "-",
        "|KE_0 − KE_end − Σ losses − E_battery| / KE_0: energy closure, a check of the integration",
        |r| Value::Real(r.kpis.energy_balance_error_rel),
        false,
    ),
    real(
        "volume_error_rel",
        "-",
        "|V_in − V_w − V_lpa| / V_in at the end: fluid conservation",
        |r| Value::Real(r.kpis.volume_error_rel),
        false,
    ),
    real(
        "current_min_ma",
        "mA",
        "smallest inlet current while the motor regenerates and the inlet modulates",
        |r| Value::Real(r.kpis.current_min_ma),
        true,
    ),
    real(
        "current_max_ma",
        "mA",
        "largest inlet current while the motor regenerates and the inlet modulates",
        |r| Value::Real(r.kpis.current_max_ma),
        true,
    ),
    real(
        "regen_end_s",
        "s",
        "last ECU sample with regenerative torque, from t = 0 (the pedal is at 1 s in the paper's scenarios)",
        |r| Value::Real(r.kpis.regen_end_s),
        true,
    ),
    real(
        "current_final_ma",
        "mA",
        "inlet current command at the end",
        |r| Value::Real(r.kpis.current_final_ma),
        false,
    ),
    real(
        "lpa_volume_cm3",
        "cm³",
        "fluid in the low-pressure accumulator at the end",
        |r| Value::Real(r.kpis.lpa_volume_cm3),
        false,
    ),
    real(
        "stopped",
        "flag",
        "the car came to rest (else the run hit its time limit); 1 or 0 in a study",
        |r| Value::Flag(r.stopped),
        false,
    ),
    real(
        "coil_temp_max_c",
        "°C",
        "hottest the inlet coil got (its Joule heat, docs/model.md §10.1)",
        |r| Value::Real(r.kpis.extremes.coil_temp_max_c),
        true,
    ),
    real(
        "supply_limited_s",
        "s",
        "time the driver's supply kept the coil from its commanded current",
        |r| Value::Real(r.kpis.extremes.supply_limited_s),
        true,
    ),
    shown(
        "warnings",
        "text",
        "where the run left the model's validity (currents, pressures, temperatures), `; ` between them; empty if nowhere",
        |r| Value::Text(crate::metrics::validity::joined(&r.warnings)),
    ),
];

/// Every key of a braking run's summary, in the order every surface shows them (`pdl braking
/// --summary json`, `pdl.simulate_braking().summary`; docs/keys.md).
pub const SUMMARY: [Key<BrakingRun>; 32] = join(BRAKING_KEYS, solver_keys::table());

/// The summary of `run` of the scenario `scenario` (its name or pedal file), which comes first.
pub fn summary(run: &BrakingRun, scenario: &str) -> Summary {
    keys::summarise(Some(("scenario", scenario)), &SUMMARY, run)
}

/// A braking run with its trajectory at the ECU rate.
#[derive(Debug, Clone)]
pub struct TracedBrakingRun {
    /// The run, or why it failed; the columns then hold the trajectory up to the failure.
    pub run: Result<BrakingRun, PdlError>,
    /// One row per ECU sample and one at the stop ([`crate::trace::BRAKING_COLUMNS`]).
    pub columns: BrakingColumns,
}

/// [`simulate`] recording the state at every ECU sample; the caller checks the trace's size
/// first ([`BrakingTrace::check_size`]).
pub fn simulate_traced<R: Recorder<N, BrakingMode>>(
    params: &Params,
    pedal_time_s: f64,
    recorder: &mut R,
) -> TracedBrakingRun {
    if let Err(e) = params.validate() {
        return TracedBrakingRun {
            run: Err(e.into()),
            columns: BrakingColumns::default(),
        };
    }
    let sys = BrakingSystem::new(params);
    let mut trace = BrakingTrace::default();
    let run = simulate_system(&sys, params, pedal_time_s, &mut (&mut trace, recorder));
    TracedBrakingRun {
        run,
        columns: trace.columns(&sys),
    }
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
    simulate_system(&sys, params, pedal_time_s, recorder)
}

/// Simulate an already built system (`params` must be the ones it was built from).
fn simulate_system<R: Recorder<N, BrakingMode>>(
    sys: &BrakingSystem,
    params: &Params,
    pedal_time_s: f64,
    recorder: &mut R,
) -> Result<BrakingRun, PdlError> {
    // The KPI tracker first, then the caller's recorder (a pair records into both).
    let mut tee = (BrakingTracker::new(sys, pedal_time_s), recorder);
    let start = Instant::now();
    let result = solver::integrate(
        sys,
        0.0,
        sys.initial_state(),
        params.inputs.t_end_s,
        &params.solver,
        &mut tee,
    );
    let wall_s = start.elapsed().as_secs_f64();
    let sol = result.map_err(|f| PdlError::Solver(f.error))?;
    Ok(finished(&tee.0, params, &sol, wall_s))
}

/// The run a finished integration of the braking system makes, from its KPI tracker.
pub(crate) fn finished(
    tracker: &BrakingTracker<'_>,
    params: &Params,
    sol: &solver::Solution<N, BrakingMode>,
    wall_s: f64,
) -> BrakingRun {
    let kpis = tracker.finish(sol.t, &sol.y, &sol.mode);
    BrakingRun {
        warnings: kpis.extremes.warnings(params),
        kpis,
        stats: sol.stats,
        wall_s,
        stopped: matches!(sol.reason, StopReason::Terminal { .. }),
        y_end: sol.y,
        controller: params.control.controller,
        method: params.solver.method,
        rtol: params.solver.rtol,
    }
}
