//! The PWM baseline (docs/model.md §10.2): inlet and outlet valves switched fully open or shut by a PWM
//! signal at a fixed frequency, the duty from a PI controller on the measured wheel pressure.
//!
//! Each PWM period starts on an ECU sample: the error `e = p_w,target − p_w` (MPa) gives
//! `u = K_p e + K_i ∫e`; `u > 0` opens the inlet for `u·T` of the period (outlet shut), `u < 0`
//! opens the outlet for `|u|·T` (inlet shut); inside the dead band both stay shut. The switching
//! edges are exact times within the ECU period (hardware PWM), not rounded to the ECU sample.
//! Its frequency and gains are tuned for its own best RMSE (`pdl tune-pwm`, docs/model.md).

use super::blending::Blending;
use super::command::Timed;
use super::{ControllerState, Measurements};
use crate::params::Params;

/// The PWM controller's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PwmController {
    period_s: f64,
    samples_per_period: u64,
    kp: f64,
    ki: f64,
    deadband_mpa: f64,
    i_close_a: f64,
    regen_off_pa: f64,
    hold_band_pa: f64,
    p_release_min_pa: f64,
}

impl PwmController {
    /// The controller of a parameter set. The period is rounded to a whole number of ECU samples.
    pub fn new(p: &Params) -> Self {
        let c = &p.control;
        let samples_per_period = (c.sample_hz / c.pwm_hz).round().max(1.0) as u64;
        PwmController {
            period_s: samples_per_period as f64 / c.sample_hz,
            samples_per_period,
            kp: c.pwm_kp_per_mpa,
            ki: c.pwm_ki_per_mpa_s,
            deadband_mpa: c.pwm_deadband_pa * 1e-6,
            i_close_a: c.i_close_a,
            regen_off_pa: c.regen_off_pa,
            hold_band_pa: c.pwm_hold_band_pa,
            p_release_min_pa: p.lpa.p_preload_pa,
        }
    }

    /// One ECU sample; `sample_index` counts samples from the start of the run.
    pub fn sample(&self, m: &Measurements, blending: &Blending, st: &mut ControllerState, sample_index: u64) {
        st.p_regen_pa = blending.p_regen_pa(m.motor_torque_nm).max(0.0);
        // The same split as PDL's, with the measured wheel pressure: regeneration first, and when
        // the wheel holds more friction than wanted the motor complements it.
        let full_regen = blending.torque_command_nm(m, 0.0, m.pw_pa);
        let pw_wanted = (m.pm_pa - blending.p_regen_pa(full_regen)).max(0.0);
        let band = self.hold_band_pa;
        let held = m.pw_pa.min(m.pm_pa).min(self.p_release_min_pa + band).max(0.0);
        if st.holding {
            st.holding = pw_wanted <= held + band;
        } else {
            st.holding = pw_wanted < held - band;
        }
        st.torque_cmd_nm = if st.holding {
            blending.torque_command_nm(m, held, m.pw_pa)
        } else {
            full_regen
        };
        st.pw_target_pa = (m.pm_pa - blending.p_regen_pa(st.torque_cmd_nm)).max(0.0);
        blending.compensate_lag(m, st);
        let regen_on = full_regen > 0.0 || st.p_regen_pa > self.regen_off_pa;
        // While the pads are pre-filled the inlet stays wide open until the measured `p_w`
        // reaches the pre-fill. PDL's earlier engagement (`Blending::engage_inlet`) does not
        // suit PWM: its PI cannot deliver the last few kPa by short pulses, and it made its
        // RMSE 5× worse (docs/model.md §10), so the baseline keeps its best rule.
        // Inlet wide open too when the driver asks for less than the wheel holds: the wheel
        // follows the pedal down through it.
        let wide_open = blending.prefilling(m.pw_pa) || blending.pedal_below_wheel(m.pm_pa, m.pw_pa);
        if !regen_on || wide_open {
            // No regeneration, or the pads still taking up their clearance: inlet open and
            // outlet shut, a conventional brake.
            st.holding = false;
            if !regen_on {
                st.torque_cmd_nm = 0.0;
            }
            st.pwm_integral = 0.0;
            st.pwm_inlet_until_s = f64::INFINITY;
            st.pwm_outlet_until_s = f64::NEG_INFINITY;
        } else if sample_index % self.samples_per_period == 0 || st.pwm_inlet_until_s == f64::INFINITY {
            let e = (st.pw_target_pa - m.pw_pa) * 1e-6;
            let u = if e.abs() < self.deadband_mpa {
                0.0
            } else {
                st.pwm_integral += e * self.period_s;
                if self.ki > 0.0 {
                    st.pwm_integral = st.pwm_integral.clamp(-1.0 / self.ki, 1.0 / self.ki);
                }
                self.kp * e + self.ki * st.pwm_integral
            };
            st.pwm_inlet_until_s = m.t_s + u.clamp(0.0, 1.0) * self.period_s;
            st.pwm_outlet_until_s = m.t_s + (-u).clamp(0.0, 1.0) * self.period_s;
        }
        self.apply(m.t_s, st);
    }

    /// Set the valve commands for time `t` within the current period.
    pub fn apply(&self, t: f64, st: &mut ControllerState) {
        st.inlet_current_a = if t < st.pwm_inlet_until_s { 0.0 } else { self.i_close_a };
        st.command_outlet(t < st.pwm_outlet_until_s, t);
    }

    /// The PWM edges within the ECU period `(t_s, t_next_s)`, as the hardware PWM produces them:
    /// the inlet's into `inlet` (the inlet is shut at its edge), the outlet's into the ECU's
    /// outlet schedule (it shuts at its edge). The edges are exact times, not rounded to the ECU
    /// sample.
    pub fn edges(&self, t_s: f64, t_next_s: f64, st: &mut ControllerState, inlet: &mut Timed<f64>) {
        let within = |e: f64| e > t_s && e < t_next_s;
        if within(st.pwm_inlet_until_s) {
            inlet.push(st.pwm_inlet_until_s, self.i_close_a);
        }
        if within(st.pwm_outlet_until_s) {
            st.command_outlet(false, st.pwm_outlet_until_s);
        }
    }
}
