//! Sampled controllers of the brake ECU (docs/model.md §10.2): regenerative blending, the PDL valve
//! controller and the PWM baseline. Each is called at the ECU rate with measurements and keeps
//! its memory in a [`ControllerState`]; the [`ecu::Ecu`] turns a sample into the period's
//! [`command::Command`], all the plant sees of it (docs/model.md §10.9). The braking system keeps
//! the state in its mode so that a run stays a pure function of its inputs.

pub mod blending;
pub mod command;
pub mod ecu;
pub mod pdl;
pub mod pwm;

/// Most outlet-valve command changes the ECU holds scheduled at once.
pub const OUTLET_QUEUE: usize = 8;

/// What the controllers measure at a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurements {
    /// Sample time (s).
    pub t_s: f64,
    /// Master-cylinder pressure (Pa), the driver's demand.
    pub pm_pa: f64,
    /// Wheel-cylinder pressure (Pa): used by the PWM baseline only (PDL is sensorless).
    pub pw_pa: f64,
    /// Actual motor regenerative torque on the motor shaft (N·m), from the motor controller.
    pub motor_torque_nm: f64,
    /// Motor speed (rad/s).
    pub motor_speed_rad_s: f64,
    /// Vehicle speed (m/s).
    pub vehicle_speed_m_s: f64,
    /// Battery state of charge (-).
    pub soc: f64,
}

/// Every piece of controller memory, plain data (`Copy`) so it can live in the solver's mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerState {
    /// Inlet coil current command (A).
    pub inlet_current_a: f64,
    /// Outlet valve command, the last one scheduled (true = open).
    pub outlet_cmd: bool,
    /// The outlet command at the start of the coming ECU period (true = open).
    pub outlet_level: bool,
    /// Outlet command changes scheduled and not yet sent: `(time, new state)`, sorted by time
    /// (an output-compare timer's queue).
    pub outlet_queue: [(f64, bool); OUTLET_QUEUE],
    /// Number of entries in `outlet_queue`.
    pub outlet_pending: usize,
    /// Motor regenerative torque command (N·m, ≥ 0), after lag compensation.
    pub torque_cmd_nm: f64,
    /// The torque the split wants before lag compensation (N·m).
    pub torque_wanted_nm: f64,
    /// Equivalent pressure of the measured motor torque at the last sample (Pa), eq 28.
    pub p_regen_pa: f64,
    /// Target wheel pressure at the last sample (Pa), eq 31.
    pub pw_target_pa: f64,
    /// The wheel pressure the controller knew at the previous sample (Pa): PDL's estimate, PWM's
    /// measurement (for its rate of rise).
    pub pw_known_prev_pa: f64,
    /// PDL's model-based estimate of the wheel pressure (Pa).
    pub pw_hat_pa: f64,
    /// PDL's estimate of the wheel-cylinder volume while releasing (m³).
    pub vw_hat_m3: f64,
    /// PDL's estimate of the accumulator volume (m³).
    pub lpa_hat_m3: f64,
    /// PDL's estimate of the coil current (A): the command through the coil's `L/R` lag.
    pub coil_hat_a: f64,
    /// PDL with feedback: the plant's `Δp` limit less the ECU law's at the same current, as seen
    /// while the inlet passes fluid (Pa).
    pub law_error_pa: f64,
    /// PDL with feedback: the measured wheel pressure at the previous sample (Pa).
    pub pw_measured_prev_pa: f64,
    /// The wheel holds more friction than the split wants and the motor complements it.
    pub holding: bool,
    /// PDL is releasing pressure through the outlet.
    pub releasing: bool,
    /// The return pump runs: from the first outlet opening of the stop to its end (the ECU does
    /// not measure the accumulator; the pump takes what there is).
    pub pump_on: bool,
    /// Wheel pressure the current release aims at (Pa).
    pub release_goal_pa: f64,
    /// When the current release was commanded (s).
    pub release_started_s: f64,
    /// When the current release's outlet closing was commanded (s).
    pub release_close_s: f64,
    /// PWM: the inlet stays open until this time in the current period (s).
    pub pwm_inlet_until_s: f64,
    /// PWM: the outlet stays open until this time in the current period (s).
    pub pwm_outlet_until_s: f64,
    /// PWM: integral of the pressure error (MPa·s).
    pub pwm_integral: f64,
}

impl Default for ControllerState {
    fn default() -> Self {
        ControllerState {
            inlet_current_a: 0.0,
            outlet_cmd: false,
            outlet_level: false,
            outlet_queue: [(f64::INFINITY, false); OUTLET_QUEUE],
            outlet_pending: 0,
            torque_cmd_nm: 0.0,
            torque_wanted_nm: 0.0,
            p_regen_pa: 0.0,
            pw_target_pa: 0.0,
            pw_known_prev_pa: 0.0,
            pw_hat_pa: 0.0,
            vw_hat_m3: 0.0,
            lpa_hat_m3: 0.0,
            coil_hat_a: 0.0,
            law_error_pa: 0.0,
            pw_measured_prev_pa: 0.0,
            holding: false,
            releasing: false,
            pump_on: false,
            release_goal_pa: 0.0,
            release_started_s: f64::NEG_INFINITY,
            release_close_s: f64::NEG_INFINITY,
            pwm_inlet_until_s: f64::NEG_INFINITY,
            pwm_outlet_until_s: f64::NEG_INFINITY,
            pwm_integral: 0.0,
        }
    }
}

impl ControllerState {
    /// Command the outlet valve at `t` (s); a repeated command is a no-op.
    pub fn command_outlet(&mut self, open: bool, t: f64) {
        if open == self.outlet_cmd {
            return;
        }
        self.pump_on |= open;
        self.outlet_cmd = open;
        if self.outlet_pending == OUTLET_QUEUE {
            // The queue holds 8 changes, i.e. 8 switchings scheduled ahead: drop the oldest,
            // which only shortens a pulse shorter than the valve could follow anyway.
            self.outlet_queue.copy_within(1.., 0);
            self.outlet_pending -= 1;
        }
        self.outlet_queue[self.outlet_pending] = (t, open);
        self.outlet_pending += 1;
    }

    /// Command the outlet open at `t_open` and shut again at `t_close` (s): a timed pulse, as a
    /// hardware timer would produce it.
    pub fn pulse_outlet(&mut self, t_open: f64, t_close: f64) {
        self.command_outlet(true, t_open);
        self.command_outlet(false, t_close);
    }

    /// The outlet's command for the period `[t_s, t_next_s)`: the scheduled changes up to `t_s`
    /// make its level, those before `t_next_s` its edges; later ones stay scheduled. Changes
    /// beyond [`command::MAX_EDGES`] in one period act at the period's end.
    pub fn outlet_command(&mut self, t_s: f64, t_next_s: f64) -> command::Timed<bool> {
        let mut timed = command::Timed::steady(self.outlet_level);
        while self.outlet_pending > 0 && self.outlet_queue[0].0 < t_next_s {
            let (t, open) = self.outlet_queue[0];
            if t <= t_s {
                timed.level = open;
            } else if !timed.push(t, open) {
                break;
            }
            self.outlet_queue.copy_within(1.., 0);
            self.outlet_pending -= 1;
            self.outlet_queue[self.outlet_pending] = (f64::INFINITY, false);
        }
        self.outlet_level = timed.final_level();
        timed
    }
}
