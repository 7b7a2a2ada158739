//! The same hybrid systems solved by the `diffsol` crate, as a Rust user would drive it: pdl's
//! right-hand side, Jacobian and guard functions handed to diffsol's closure builder, diffsol's
//! own root finding for the guards, and the resets and input breakpoints applied between its
//! steps. Bench-only: this is the peer pdl is measured against, not part of the engine.
//!
//! The discrete mode lives in a [`Cell`] the closures read, because diffsol's closures are `Fn`.
//! A Jacobian-vector product builds the full analytic Jacobian once per `(t, y, mode)` and keeps
//! it, so diffsol's column-by-column assembly costs one pdl Jacobian, not `N`.

use std::cell::{Cell, RefCell};

use diffsol::{
    NalgebraLU, NalgebraMat, NalgebraVec, OdeBuilder, OdeEquations, OdeSolverConfig, OdeSolverMethod, OdeSolverProblem,
    OdeSolverStopReason, Vector as _,
};
use pdl_core::system::{HybridSystem, MAX_GUARDS, Matrix, Vector};

/// The diffsol methods compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiffsolMethod {
    /// Variable-order BDF (NDF), ode15s / scipy style.
    Bdf,
    /// ESDIRK34 (Jørgensen et al. 2018), order 3 with an embedded 4.
    Esdirk34,
    /// TR-BDF2, order 2.
    TrBdf2,
    /// Tsitouras 5(4), explicit.
    Tsit45,
}

impl DiffsolMethod {
    /// Every method, in report order.
    pub const ALL: [DiffsolMethod; 4] = [Self::Bdf, Self::Esdirk34, Self::TrBdf2, Self::Tsit45];

    /// The name used in tables.
    pub fn name(self) -> &'static str {
        match self {
            Self::Bdf => "diffsol-bdf",
            Self::Esdirk34 => "diffsol-esdirk34",
            Self::TrBdf2 => "diffsol-tr-bdf2",
            Self::Tsit45 => "diffsol-tsit45",
        }
    }
}

/// What a diffsol run produced.
#[derive(Debug, Clone)]
pub struct DiffsolRun<const N: usize, M> {
    /// Final time (s).
    pub t: f64,
    /// Final state.
    pub y: Vector<N>,
    /// Final mode.
    pub mode: M,
    /// Accepted steps summed over every restart.
    pub steps: usize,
    /// Guard events applied.
    pub events: usize,
    /// Event times (s) and kinds.
    pub event_log: Vec<(f64, usize)>,
    /// The state interpolated on the requested sample times, with the mode it was in.
    pub samples: Vec<(Vector<N>, M)>,
}

type Mat = NalgebraMat<f64>;

/// The pdl system seen through diffsol's closures.
struct Adapter<'a, S: HybridSystem<N>, const N: usize> {
    sys: &'a S,
    mode: Cell<S::Mode>,
    jac: RefCell<Option<JacCache<S::Mode, N>>>,
}

/// The Jacobian at `(t, y, mode)`.
struct JacCache<M, const N: usize> {
    t: f64,
    y: Vector<N>,
    mode: M,
    jac: Matrix<N>,
}

/// Relative and absolute tolerance; the absolute one is a fraction of each state's scale, as in
/// pdl's `solver.atol`.
#[derive(Debug, Clone, Copy)]
pub struct Tolerance {
    /// Relative tolerance (-).
    pub rtol: f64,
    /// Absolute tolerance as a fraction of `HybridSystem::scales` (-).
    pub atol: f64,
}

impl<S: HybridSystem<N>, const N: usize> Adapter<'_, S, N> {
    fn rhs(&self, x: &[f64], t: f64, out: &mut [f64]) {
        let y = Vector::<N>::from_column_slice(x);
        out.copy_from_slice(self.sys.rhs(t, &y, &self.mode.get()).as_slice());
    }

    fn jac_mul(&self, x: &[f64], t: f64, v: &[f64], out: &mut [f64]) {
        let y = Vector::<N>::from_column_slice(x);
        let mode = self.mode.get();
        let mut cache = self.jac.borrow_mut();
        let fresh = matches!(&*cache, Some(c) if c.t == t && c.y == y && c.mode == mode);
        if !fresh {
            let mut jac = Matrix::<N>::zeros();
            let mut dfdt = Vector::<N>::zeros();
            self.sys.rhs_jac(t, &y, &mode, &mut jac, &mut dfdt);
            *cache = Some(JacCache { t, y, mode, jac });
        }
        let jac = &cache.as_ref().expect("filled above").jac;
        out.copy_from_slice((jac * Vector::<N>::from_column_slice(v)).as_slice());
    }

    /// pdl's guards fire from `≥ 0` to `< 0` and are `+∞` when inactive; diffsol fires on any sign
    /// change of a finite value, so an inactive guard is a constant `1`.
    fn roots(&self, x: &[f64], t: f64, out: &mut [f64]) {
        let y = Vector::<N>::from_column_slice(x);
        let g = self.sys.guards(t, &y, &self.mode.get());
        for (o, gi) in out.iter_mut().zip(g) {
            *o = if gi.is_finite() { gi } else { 1.0 };
        }
    }
}

/// Integrate `sys` from `(t0, y0)` to `t_end` with diffsol's `method` at `tol`, sampling the state
/// at `sample_times` (ascending).
pub fn integrate<S: HybridSystem<N>, const N: usize>(
    sys: &S,
    t0: f64,
    mut y0: Vector<N>,
    t_end: f64,
    tol: Tolerance,
    method: DiffsolMethod,
    sample_times: &[f64],
) -> Result<DiffsolRun<N, S::Mode>, String> {
    let mode0 = sys.initial_mode(t0, &mut y0);
    let adapter = Adapter {
        sys,
        mode: Cell::new(mode0),
        jac: RefCell::new(None),
    };
    let atol_v: Vec<f64> = (sys.scales() * tol.atol).iter().copied().collect();
    let y_init = y0;
    let problem = OdeBuilder::<Mat>::new()
        .t0(t0)
        .rtol(tol.rtol)
        .atol(atol_v)
        .rhs_implicit(
            |x: &[f64], _p: &[f64], t: f64, out: &mut [f64]| adapter.rhs(x, t, out),
            |x: &[f64], _p: &[f64], t: f64, v: &[f64], out: &mut [f64]| adapter.jac_mul(x, t, v, out),
        )
        .init(
            move |_p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(y_init.as_slice()),
            N,
        )
        .root(
            |x: &[f64], _p: &[f64], t: f64, out: &mut [f64]| adapter.roots(x, t, out),
            MAX_GUARDS,
        )
        .build()
        .map_err(|e| e.to_string())?;
    let err = |e: diffsol::DiffsolError| e.to_string();
    match method {
        DiffsolMethod::Bdf => drive(
            &problem,
            problem.bdf::<NalgebraLU<f64>>().map_err(err)?,
            &adapter,
            t_end,
            sample_times,
        ),
        DiffsolMethod::Esdirk34 => drive(
            &problem,
            problem.esdirk34::<NalgebraLU<f64>>().map_err(err)?,
            &adapter,
            t_end,
            sample_times,
        ),
        DiffsolMethod::TrBdf2 => drive(
            &problem,
            problem.tr_bdf2::<NalgebraLU<f64>>().map_err(err)?,
            &adapter,
            t_end,
            sample_times,
        ),
        DiffsolMethod::Tsit45 => drive(&problem, problem.tsit45().map_err(err)?, &adapter, t_end, sample_times),
    }
}

/// The step loop: samples, breakpoints as stop times, guard roots with pdl's resets.
fn drive<'p, Eqn, M, S, const N: usize>(
    _problem: &'p OdeSolverProblem<Eqn>,
    mut solver: M,
    adapter: &Adapter<'_, S, N>,
    t_end: f64,
    sample_times: &[f64],
) -> Result<DiffsolRun<N, S::Mode>, String>
where
    Eqn: OdeEquations<T = f64, V = NalgebraVec<f64>> + 'p,
    M: OdeSolverMethod<'p, Eqn>,
    S: HybridSystem<N>,
{
    let sys = adapter.sys;
    let err = |e: diffsol::DiffsolError| e.to_string();
    // diffsol stops after 5000 steps by default; pdl's own limit is 10⁷.
    *solver.config_mut().as_base_mut().maximum_number_timesteps = 10_000_000;
    let mut run = DiffsolRun {
        t: solver.state().t,
        y: Vector::<N>::from_column_slice(solver.state().y.batch_as_slice(0)),
        mode: adapter.mode.get(),
        steps: 0,
        events: 0,
        event_log: Vec::new(),
        samples: Vec::with_capacity(sample_times.len()),
    };
    let mut next_sample = 0;
    let mut buf = NalgebraVec::zeros(N, Default::default());
    let set_stop = |solver: &mut M, t: f64| -> Result<f64, String> {
        let stop = sys.next_breakpoint(t, &adapter.mode.get()).min(t_end);
        solver.set_stop_time(stop).map_err(err)?;
        Ok(stop)
    };
    // Sample every requested time up to `t` from the current step's interpolant.
    let sample_until =
        |solver: &M, t: f64, next: &mut usize, out: &mut Vec<(Vector<N>, S::Mode)>, buf: &mut NalgebraVec<f64>| {
            while *next < sample_times.len() && sample_times[*next] <= t {
                solver
                    .interpolate_inplace(sample_times[*next], buf)
                    .expect("inside the step");
                out.push((
                    Vector::<N>::from_column_slice(buf.batch_as_slice(0)),
                    adapter.mode.get(),
                ));
                *next += 1;
            }
        };
    // Replace the state after a reset: `dy` from the new mode, so the method restarts cleanly.
    let restart = |solver: &mut M, y: &Vector<N>, t: f64| {
        let state = solver.state_mut();
        state.y.batch_as_mut_slice(0).copy_from_slice(y.as_slice());
        adapter.rhs(y.as_slice(), t, state.dy.batch_as_mut_slice(0));
    };
    set_stop(&mut solver, run.t)?;
    loop {
        match solver.step().map_err(err)? {
            OdeSolverStopReason::InternalTimestep => {
                run.steps += 1;
                sample_until(&solver, solver.state().t, &mut next_sample, &mut run.samples, &mut buf);
            }
            OdeSolverStopReason::TstopReached => {
                run.steps += 1;
                let t = solver.state().t;
                sample_until(&solver, t, &mut next_sample, &mut run.samples, &mut buf);
                if t >= t_end {
                    break;
                }
                let mut y = Vector::<N>::from_column_slice(solver.state().y.batch_as_slice(0));
                let mut mode = adapter.mode.get();
                sys.on_breakpoint(t, &mut y, &mut mode);
                adapter.mode.set(mode);
                restart(&mut solver, &y, t);
                set_stop(&mut solver, t)?;
            }
            OdeSolverStopReason::RootFound(t_root, guard) => {
                run.steps += 1;
                sample_until(&solver, t_root, &mut next_sample, &mut run.samples, &mut buf);
                solver.state_mut_back(t_root).map_err(err)?;
                let mut y = Vector::<N>::from_column_slice(solver.state().y.batch_as_slice(0));
                let mut mode = adapter.mode.get();
                let mut fired = guard;
                let mut terminal = false;
                // Cascading resets, as pdl applies them: a new mode's guard that is already
                // negative fires at once.
                for _ in 0..16 {
                    let kind = sys.on_event(t_root, &mut y, &mut mode, fired);
                    run.events += 1;
                    run.event_log.push((t_root, kind));
                    terminal |= sys.is_terminal(kind);
                    match sys.guards(t_root, &y, &mode).iter().position(|g| *g < 0.0) {
                        Some(next) => fired = next,
                        None => break,
                    }
                }
                adapter.mode.set(mode);
                restart(&mut solver, &y, t_root);
                if terminal {
                    run.t = t_root;
                    run.y = y;
                    run.mode = mode;
                    return Ok(run);
                }
                set_stop(&mut solver, t_root)?;
            }
        }
    }
    run.t = solver.state().t;
    run.y = Vector::<N>::from_column_slice(solver.state().y.batch_as_slice(0));
    run.mode = adapter.mode.get();
    Ok(run)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pdl_core::params::{Method, Params, SolverParams};
    use pdl_core::solver;
    use pdl_core::system::valve::{VW, ValveSystem, event};

    /// The peer solves the same hybrid problem: on fig7 (the modulating default valve) every
    /// diffsol method ends on pdl's final wheel pressure and sees as many lift-offs, the first
    /// and the last at the same times.
    #[test]
    fn diffsol_solves_the_same_fig7_run_as_pdl() {
        let p = Params::default();
        let sys = ValveSystem::new(&p);
        let opts = SolverParams {
            method: Method::Rodas4,
            rtol: 1e-9,
            atol: 1e-9,
            ..p.solver.clone()
        };
        /// The times of pdl's lift-offs.
        struct LiftOffs(Vec<f64>);
        impl<const N: usize, M> solver::Recorder<N, M> for LiftOffs {
            fn on_event(&mut self, t: f64, kind: usize, _: &Vector<N>, _: &Vector<N>, _: &M) {
                if kind == event::LIFT_OFF {
                    self.0.push(t);
                }
            }
        }
        let mut ref_lifts = LiftOffs(Vec::new());
        let reference = solver::integrate(&sys, 0.0, sys.initial_state(), 1.5, &opts, &mut ref_lifts).unwrap();
        let ref_lifts = ref_lifts.0;
        let pw_ref = sys.pw_pa(reference.y[VW], reference.mode.segment);
        let n_lifts = reference.stats.events[event::LIFT_OFF];
        assert!(n_lifts > 10, "the default valve modulates: {n_lifts} lift-offs");
        for method in DiffsolMethod::ALL {
            let tol = Tolerance { rtol: 1e-8, atol: 1e-8 };
            let run = integrate(&sys, 0.0, sys.initial_state(), 1.5, tol, method, &[]).unwrap();
            let pw = sys.pw_pa(run.y[VW], run.mode.segment);
            // 20 open-close cycles amplify each method's own error: the last seating moves by
            // up to 4 µs and p_w by up to 27 Pa (1e-5 of it) at these tolerances.
            assert!((pw - pw_ref).abs() < 50.0, "{}: p_w {pw} vs {pw_ref} Pa", method.name());
            let lifts: Vec<f64> = run
                .event_log
                .iter()
                .filter(|e| e.1 == event::LIFT_OFF)
                .map(|e| e.0)
                .collect();
            assert_eq!(lifts.len() as u64, n_lifts, "{}: lift-offs {lifts:?}", method.name());
            for (a, b) in [
                (lifts[0], ref_lifts[0]),
                (lifts[lifts.len() - 1], ref_lifts[ref_lifts.len() - 1]),
            ] {
                assert!((a - b).abs() < 1e-5, "{}: lift-off at {a} s vs {b} s", method.name());
            }
            assert!((run.t - 1.5).abs() < 1e-12);
        }
    }
}
