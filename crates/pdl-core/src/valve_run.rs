//! One valve simulation from parameters to KPIs: the entry point the CLI, benches and Python
//! use, and the valve's summary vocabulary ([`SUMMARY`]).

use std::time::Instant;

use crate::error::PdlError;
use crate::metrics::keys::{self, Key, Summary, Value, join, real, shown, solver_keys};
use crate::metrics::{KpiTracker, ValveKpis};
use crate::params::{Method, Params};
use crate::solver::{self, Recorder, Stats};
use crate::system::valve::{ValveLanes, ValveMode, ValveSystem};
use crate::system::{HybridSystem, Vector};
use crate::trace::{ValveColumns, ValveTrace};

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
    /// Highest inlet pressure of the run's input, the plateau of a ramp (Pa).
    pub pm_plateau_pa: f64,
    /// Highest coil current of the run's input (A).
    pub current_a: f64,
    /// The integration method.
    pub method: Method,
    /// The relative tolerance.
    pub rtol: f64,
    /// Where the run's inputs leave the model's validity, one sentence each (docs/model.md §9).
    pub warnings: Vec<String>,
}

impl solver_keys::Work for ValveRun {
    fn stats(&self) -> &Stats {
        &self.stats
    }
    fn event_kinds(&self) -> &'static [&'static str] {
        <ValveSystem as HybridSystem<4>>::EVENT_KINDS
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

const MPA: f64 = 1e-6;

/// The valve's own keys, before the solver's.
const VALVE_KEYS: [Key<ValveRun>; 21] = [
    shown(
        "pm_plateau_mpa",
        "MPa",
        "highest inlet (master-cylinder) pressure of the input: the ramp's plateau",
        |r| Value::Real(r.pm_plateau_pa * MPA),
    ),
    shown("current_ma", "mA", "highest coil current of the input", |r| {
        Value::Real(r.current_a * 1e3)
    }),
    real(
        "dp_final_mpa",
        "MPa",
        "limited Δp = p_m − p_w at the end of the run (t = inputs.t_end_s)",
        |r| Value::Real(r.kpis.dp_final_pa * MPA),
        true,
    ),
    real(
        "pw_final_mpa",
        "MPa",
        "wheel-cylinder pressure at the end",
        |r| Value::Real(r.kpis.pw_final_pa * MPA),
        true,
    ),
    real(
        "pm_final_mpa",
        "MPa",
        "inlet pressure at the end (the input's value there)",
        |r| Value::Real(r.kpis.pm_final_pa * MPA),
        false,
    ),
    real(
        "dp_lim_static_mpa",
        "MPa",
        "the static law Δp_lim(I) of eq 12 at the final current",
        |r| Value::Real(r.kpis.dp_lim_static_pa * MPA),
        true,
    ),
    real(
        "settle_time_s",
        "s",
        "time from t = 0 (not from the ramp's start) after which Δp stays within ±2 % (at least ±1 kPa) of its final value",
        |r| Value::Real(r.kpis.settle_time_s),
        false,
    ),
    real(
        "overshoot_mpa",
        "MPa",
        "peak Δp after the first lift-off less the final Δp; 0 if the valve never opened",
        |r| Value::Real(r.kpis.overshoot_pa * MPA),
        true,
    ),
    real(
        "openings",
        "count",
        "departures of the core from the seat by more than 1 % of the stroke, held there or not",
        |r| Value::Count(r.kpis.openings),
        false,
    ),
    real(
        "seat_contacts",
        "count",
        "contacts of the core with the seat, latched or bouncing",
        |r| Value::Count(r.kpis.seat_contacts),
        false,
    ),
    real(
        "modulation_period_s",
        "s",
        "median time between successive openings, the dominant modulation period; none with fewer than two",
        |r| Value::Real(r.kpis.modulation_period_s),
        false,
    ),
    real(
        "modulation_hz",
        "Hz",
        "1 / modulation_period_s; none with fewer than two openings",
        |r| Value::Real(1.0 / r.kpis.modulation_period_s),
        false,
    ),
    real(
        "peak_opening_mm",
        "mm",
        "median over the openings of the largest opening each reached before the core returned to the seat; none without openings",
        |r| Value::Real(r.kpis.peak_opening_m * 1e3),
        false,
    ),
    real(
        "full_open_time_s",
        "s",
        "time at the open stop (within 1 % of the stroke) after the core first reached the seat",
        |r| Value::Real(r.kpis.full_open_time_s),
        false,
    ),
    real(
        "throttle_time_s",
        "s",
        "time between the seat and the open stop after the core first reached the seat",
        |r| Value::Real(r.kpis.throttle_time_s),
        false,
    ),
    real(
        "last_seat_s",
        "s",
        "time of the last contact with the seat, from t = 0; none if it never closed",
        |r| Value::Real(r.kpis.last_seat_s),
        false,
    ),
    shown(
        "final_mode",
        "text",
        "core mode at the end: seated, free, full_open or stuck",
        |r| Value::Text(r.kpis.final_mode.name().to_string()),
    ),
    real(
        "x_min_mm",
        "mm",
        "smallest core position (0 at the seat)",
        |r| Value::Real(r.kpis.x_min_m * 1e3),
        true,
    ),
    real(
        "x_max_mm",
        "mm",
        "largest core position (x_m at the open stop)",
        |r| Value::Real(r.kpis.x_max_m * 1e3),
        true,
    ),
    real(
        "volume_error_rel",
        "-",
        "|V_in − V_w| / V_w at the end: fluid conservation, a check of the integration",
        |r| Value::Real(r.kpis.volume_error_rel),
        false,
    ),
    shown(
        "warnings",
        "text",
        "where the run's inputs leave the model's validity (coil current, inlet pressure), `; ` between them; empty if nowhere",
        |r| Value::Text(crate::metrics::validity::joined(&r.warnings)),
    ),
];

/// Every key of a valve run's summary, in the order every surface shows them (`pdl valve
/// --summary json`, `pdl.simulate_valve().summary`; docs/keys.md).
pub const SUMMARY: [Key<ValveRun>; 31] = join(VALVE_KEYS, solver_keys::table());

/// The summary of `run`; `case` (a scenario's label, e.g. `pm 3.5 MPa`) first when given.
pub fn summary(run: &ValveRun, case: Option<&str>) -> Summary {
    keys::summarise(case.map(|c| ("case", c)), &SUMMARY, run)
}

/// A valve run with its trajectory.
#[derive(Debug, Clone)]
pub struct TracedValveRun {
    /// The run, or why it failed; the columns then hold the trajectory up to the failure.
    pub run: Result<ValveRun, PdlError>,
    /// Samples every `dt_out_s` and a row after every event ([`crate::trace::VALVE_COLUMNS`]).
    pub columns: ValveColumns,
    /// Every located event: its time (s) and kind.
    pub events: Vec<(f64, &'static str)>,
}

/// Simulate the valve of `params` and record its trajectory every `dt_out_s` (s) and at every
/// event; `recorder` sees the run too (a stop hook, say). The caller checks the trajectory's
/// size first ([`ValveTrace::check_size`]).
pub fn simulate_traced<R: Recorder<4, ValveMode>>(params: &Params, dt_out_s: f64, recorder: &mut R) -> TracedValveRun {
    if let Err(e) = params.validate() {
        return TracedValveRun {
            run: Err(e.into()),
            columns: ValveColumns::default(),
            events: Vec::new(),
        };
    }
    let sys = ValveSystem::new(params);
    let mut trace = ValveTrace::new(dt_out_s, params.inputs.t_end_s);
    let run = simulate_system(&sys, params, &mut (&mut trace, recorder));
    let kinds = <ValveSystem as HybridSystem<4>>::EVENT_KINDS;
    TracedValveRun {
        run,
        columns: trace.columns(&sys),
        events: trace.events().iter().map(|&(t, k)| (t, kinds[k])).collect(),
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
    // The KPI tracker first, then the caller's recorder (a pair records into both).
    let mut tee = (KpiTracker::new(sys), recorder);
    let start = Instant::now();
    let result = solver::integrate(sys, 0.0, sys.initial_state(), t_end, &params.solver, &mut tee);
    let wall_s = start.elapsed().as_secs_f64();
    finish(params, &tee.0, result, wall_s)
}

/// Simulate many valves at once, `L` to a vector register: each run's [`simulate_system`],
/// to the bit (docs/model.md §13), in the order given. `dp5`, `auto` and `rodas4` run in lanes
/// on the vector unit `isa` (default: the widest the CPU has; a wider one than the CPU has means
/// its widest), the other methods one by one. A run's `wall_s` is its share of the batch's wall time.
pub fn simulate_many<const L: usize>(
    runs: &[(&ValveSystem, &Params)],
    isa: Option<crate::lanes::Isa>,
) -> Vec<Result<ValveRun, PdlError>> {
    let mut out: Vec<Option<Result<ValveRun, PdlError>>> = (0..runs.len()).map(|_| None).collect();
    let mut methods: Vec<Method> = runs.iter().map(|r| r.1.solver.method).collect();
    methods.sort_by_key(|m| m.name());
    methods.dedup();
    let start = Instant::now();
    for method in methods {
        let mut jobs = runs
            .iter()
            .enumerate()
            .filter(|(_, (_, p))| p.solver.method == method)
            .map(|(tag, &(sys, params))| solver::lanes::LaneJob {
                sys,
                opts: &params.solver,
                t0: 0.0,
                y0: sys.initial_state(),
                t_end: params.inputs.t_end_s,
                recorder: KpiTracker::new(sys),
                tag,
            });
        solver::lanes::integrate_many::<ValveSystem, _, ValveLanes<'_, L>, 4, L>(
            method,
            isa,
            &mut jobs,
            &mut |tag, tracker, result| {
                let wall_s = start.elapsed().as_secs_f64() / runs.len() as f64;
                out[tag] = Some(finish(runs[tag].1, &tracker, result, wall_s));
            },
        );
    }
    out.into_iter().map(|r| r.expect("every run is done")).collect()
}

/// A run's result from its integration and KPI tracker: the KPIs at its end, refused if the
/// physics cannot produce them.
fn finish(
    params: &Params,
    tracker: &KpiTracker<'_>,
    result: solver::lanes::LaneResult<4, ValveMode>,
    wall_s: f64,
) -> Result<ValveRun, PdlError> {
    let sol = result.map_err(|f| PdlError::Solver(f.error))?;
    let kpis = tracker.finish(sol.t, &sol.y, &sol.mode);
    check_invariants(&kpis, params, sol.t)?;
    Ok(ValveRun {
        kpis,
        stats: sol.stats,
        wall_s,
        y_end: sol.y,
        pm_plateau_pa: params.inputs.pm_pa.max_value(),
        current_a: params.inputs.current_a.max_value(),
        method: params.solver.method,
        rtol: params.solver.rtol,
        warnings: crate::metrics::validity::Extremes {
            current_max_a: params.inputs.current_a.max_value(),
            pm_max_pa: params.inputs.pm_pa.max_value(),
            ..Default::default()
        }
        .warnings(params),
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
