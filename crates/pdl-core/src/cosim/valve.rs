//! The valve as a co-simulation slave (docs/model.md §12.1): the inlet valve and wheel
//! cylinder advanced by communication steps whose inputs a host sets at each step's start, as a
//! value and a slope (FMI's input derivatives), so a piecewise-linear input with its knots on
//! communication points is followed exactly. The integrator is adaptive inside a step, events
//! are located inside it, never across it, and the step ends exactly on its communication point.
//!
//! A step's inputs are a new system (`ValveSystem::with_inputs`); the integration resumes from
//! the state and the hybrid mode where the last step left them (`solver::resume`), so the
//! mode is carried, not classified again. The whole slave is plain data: cloning it is the FMU
//! state a host saves and restores.

use crate::error::{ParamError, PdlError};
use crate::input::Signal;
use crate::params::{Params, Profile};
use crate::solver::{self, Stats};
use crate::system::valve::{V, ValveMode, ValveSystem, X};
use crate::system::{HybridSystem, Vector};

/// The inputs over a communication step: their values at its start and their slopes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveInputs {
    /// Inlet (master-cylinder) pressure (Pa).
    pub pm_pa: f64,
    /// Its rate (Pa/s).
    pub pm_rate_pa_s: f64,
    /// Coil current (A).
    pub current_a: f64,
    /// Its rate (A/s).
    pub current_rate_a_s: f64,
}

impl ValveInputs {
    /// Inputs held constant.
    pub fn held(pm_pa: f64, current_a: f64) -> Self {
        ValveInputs {
            pm_pa,
            pm_rate_pa_s: 0.0,
            current_a,
            current_rate_a_s: 0.0,
        }
    }

    /// Check them: finite, a pressure and a current not negative; the error names the input.
    pub fn check(&self) -> Result<(), ParamError> {
        let finite = |name: &str, v: f64, unit: &str| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(ParamError::invalid(
                    name,
                    v,
                    format!("must be a finite number ({unit})"),
                ))
            }
        };
        finite("pm_pa", self.pm_pa, "Pa")?;
        finite("pm_rate_pa_s", self.pm_rate_pa_s, "Pa/s")?;
        finite("current_a", self.current_a, "A")?;
        finite("current_rate_a_s", self.current_rate_a_s, "A/s")?;
        if self.pm_pa < 0.0 {
            return Err(ParamError::invalid(
                "pm_pa",
                self.pm_pa,
                "must be ≥ 0 Pa (a gauge pressure)",
            ));
        }
        if self.current_a < 0.0 {
            return Err(ParamError::invalid("current_a", self.current_a, "must be ≥ 0 A"));
        }
        Ok(())
    }

    /// The step's signals over `[t, t + h]`: linear from the values at `t` with their slopes.
    fn signals(&self, t: f64, h: f64) -> (Signal, Signal) {
        let ramp = |v: f64, rate: f64| {
            Signal::new(&Profile::Ramp {
                t_start_s: t,
                t_end_s: t + h,
                from: v,
                to: v + rate * h,
            })
        };
        (
            ramp(self.pm_pa, self.pm_rate_pa_s),
            ramp(self.current_a, self.current_rate_a_s),
        )
    }
}

/// What the valve shows at a communication point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveOutputs {
    /// Wheel-cylinder pressure (Pa).
    pub pw_pa: f64,
    /// `p_m − p_w` across the valve (Pa).
    pub dp_pa: f64,
    /// Core position, 0 at the seat (m).
    pub x_m: f64,
    /// Core velocity (m/s).
    pub v_m_s: f64,
    /// Flow into the wheel cylinder (m³/s).
    pub q_m3_s: f64,
    /// The core's mode: 0 seated, 1 free, 2 at the open stop, 3 stuck (`ValveMode::core_code`).
    pub mode: i32,
}

/// The valve slave.
#[derive(Debug, Clone)]
pub struct ValveCosim {
    params: Params,
    t_s: f64,
    y: Vector<4>,
    mode: ValveMode,
    inputs: ValveInputs,
    stats: Stats,
}

impl ValveCosim {
    /// The valve of `params` (validated) at rest at `t0_s` with `inputs`: the paper's initial
    /// state, its mode classified there.
    pub fn new(params: &Params, t0_s: f64, inputs: ValveInputs) -> Result<Self, PdlError> {
        params.validate()?;
        inputs.check()?;
        let (pm, current) = inputs.signals(t0_s, 1.0);
        let sys = ValveSystem::with_inputs(params, pm, current);
        let mut y = sys.initial_state();
        let mode = sys.initial_mode(t0_s, &mut y);
        Ok(ValveCosim {
            params: params.clone(),
            t_s: t0_s,
            y,
            mode,
            inputs,
            stats: Stats::default(),
        })
    }

    /// Set the inputs for the next step (checked; on an error the old ones stay).
    pub fn set_inputs(&mut self, inputs: ValveInputs) -> Result<(), ParamError> {
        inputs.check()?;
        self.inputs = inputs;
        Ok(())
    }

    /// The inputs in force.
    pub fn inputs(&self) -> ValveInputs {
        self.inputs
    }

    /// Advance by `h_s` (> 0) to the next communication point. On a solver failure the slave
    /// keeps the state it had before the step, so a host may retry with a shorter one.
    pub fn do_step(&mut self, h_s: f64) -> Result<(), PdlError> {
        if !(h_s.is_finite() && h_s > 0.0) {
            return Err(ParamError::invalid("communicationStepSize", h_s, "must be a finite number > 0 s").into());
        }
        let (pm, current) = self.inputs.signals(self.t_s, h_s);
        let sys = ValveSystem::with_inputs(&self.params, pm, current);
        let t_end = self.t_s + h_s;
        let sol = solver::resume(&sys, self.t_s, self.y, self.mode, t_end, &self.params.solver, &mut ())
            .map_err(|f| PdlError::Solver(f.error))?;
        self.t_s = t_end;
        self.y = sol.y;
        self.mode = sol.mode;
        add(&mut self.stats, &sol.stats);
        Ok(())
    }

    /// The time of the slave (s).
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    /// The parameters it runs.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The solver's work so far.
    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// The outputs at the current communication point.
    pub fn outputs(&self) -> ValveOutputs {
        let (pm, current) = self.inputs.signals(self.t_s, 1.0);
        let sys = ValveSystem::with_inputs(&self.params, pm, current);
        let pw = sys.pw_pa(self.y[crate::system::valve::VW], self.mode.segment);
        ValveOutputs {
            pw_pa: pw,
            dp_pa: self.inputs.pm_pa - pw,
            x_m: self.y[X],
            v_m_s: self.y[V],
            q_m3_s: sys.flow_m3_s(self.t_s, &self.y, &self.mode),
            mode: self.mode.core_code(),
        }
    }
}

fn add(total: &mut Stats, s: &Stats) {
    total.accepted += s.accepted;
    total.rejected += s.rejected;
    total.rhs_evals += s.rhs_evals;
    total.jac_evals += s.jac_evals;
    total.lu_decomps += s.lu_decomps;
    total.method_switches += s.method_switches;
    for (a, b) in total.events.iter_mut().zip(&s.events) {
        *a += b;
    }
}
