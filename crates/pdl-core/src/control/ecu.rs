//! The brake ECU as one unit (docs/model.md §10.9): a sample's measurements in, the period's
//! [`Command`] out. The braking system calls it at every sample when the ECU runs in the plant's
//! process; `pdl ecu` calls the same code in a process of its own, across the HIL protocol
//! (docs/hil.md), so both give the same commands to the bit.

use super::blending::Blending;
use super::command::{Command, Timed};
use super::pdl::PdlController;
use super::pwm::PwmController;
use super::{ControllerState, Measurements};
use crate::params::{ControllerKind, Params};

/// The ECU of a parameter set: its controller, its blending and its sample period.
#[derive(Debug, Clone)]
pub struct Ecu {
    kind: ControllerKind,
    blending: Blending,
    pdl: PdlController,
    pwm: PwmController,
    dt_sample_s: f64,
}

impl Ecu {
    /// The ECU of `p` (its `control.*` and `ecu.*`, and what it knows of the car).
    pub fn new(p: &Params) -> Self {
        Ecu {
            kind: p.control.controller,
            blending: Blending::new(p),
            pdl: PdlController::new(p),
            pwm: PwmController::new(p),
            dt_sample_s: 1.0 / p.control.sample_hz,
        }
    }

    /// Which valve modulation it runs.
    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    /// The blending strategy (for `p_regen`).
    pub fn blending(&self) -> &Blending {
        &self.blending
    }

    /// Time of sample `k` (s), by multiplication so the grid does not drift; the plant's grid.
    pub fn sample_time(&self, k: u64) -> f64 {
        k as f64 * self.dt_sample_s
    }

    /// Sample `k` (at `m.t_s`): update the controller's memory `st` and return the command for
    /// the period up to sample `k + 1`.
    pub fn sample(&self, m: &Measurements, st: &mut ControllerState, k: u64) -> Command {
        let t_next = self.sample_time(k + 1);
        let mut inlet = match self.kind {
            ControllerKind::Pdl => {
                self.pdl.sample(m, &self.blending, st);
                Timed::steady(st.inlet_current_a)
            }
            ControllerKind::Pwm => {
                self.pwm.sample(m, &self.blending, st, k);
                Timed::steady(st.inlet_current_a)
            }
        };
        if self.kind == ControllerKind::Pwm {
            self.pwm.edges(m.t_s, t_next, st, &mut inlet);
        }
        Command {
            inlet_current_a: inlet,
            outlet_open: st.outlet_command(m.t_s, t_next),
            torque_request_nm: st.torque_cmd_nm,
            pump_on: st.pump_on,
            pw_estimate_pa: match self.kind {
                ControllerKind::Pdl => st.pw_hat_pa,
                ControllerKind::Pwm => f64::NAN,
            },
            releasing: st.releasing,
        }
    }
}
