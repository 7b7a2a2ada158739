//! The PDL valve controller (paper eq 30-31, Fig 11): a steady inlet current from the inverse
//! linear law, so the valve itself limits `Δp = p_m − p_w` to the regenerative share.
//!
//! It needs no wheel-pressure sensor. To know when pressure must be *released* (the motor takes
//! more of the demand than before), it keeps a model-based estimate `p̂_w` that follows the valve's
//! own state machine: while the inlet limits, `p_w` can only rise to `p_m − Δp_lim(I)`; it falls
//! only through the outlet, which the estimate integrates with the same orifice, caliper and
//! accumulator laws as the plant. The valve's law, and its stable floor, are the ECU's own
//! calibration (`ecu.*`, docs/model.md §10.4), not the plant's parameters.
//!
//! The split (docs/model.md §10): regeneration first. When the wheel holds more friction than the
//! split wants (the motor can take more as the car slows), the inlet is shut (`i_close_a`) and the
//! motor complements the friction that is there; the outlet opens only when the friction alone
//! exceeds the driver's demand. The paper's sensorless estimate `p_m − p_regen` is reported
//! separately.

use super::blending::Blending;
use super::{ControllerState, Measurements};
use crate::params::Params;
use crate::physics::accumulator::Accumulator;
use crate::physics::caliper::PvCurve;
use crate::physics::inlet_valve::{StaticLaw, min_stable_dp_pa};
use crate::physics::orifice::Orifice;

/// Sub-steps of the estimate's outlet-flow integration per ECU sample.
const ESTIMATE_SUBSTEPS: usize = 4;

/// PDL with feedback: the rise of the measured `p_w` in one sample above which the inlet is
/// taken to pass fluid, so to sit at its limit (Pa): 1 kPa, twice a good sensor's noise.
const LIMITING_RISE_PA: f64 = 1e3;

/// PDL with feedback: how near the believed limit a `Δp` must be to be taken for the limit (-).
const NEAR_LIMIT: f64 = 0.2;

/// PDL with feedback: the largest law error it corrects (Pa): 0.5 MPa, a fifth of the largest
/// limit the scenarios command; beyond, the valve is not the one the ECU was built for.
const MAX_LAW_ERROR_PA: f64 = 0.5e6;

/// The PDL controller's constants.
#[derive(Debug, Clone)]
pub struct PdlController {
    /// The static law as the ECU believes it (its calibration, `ecu.*`).
    law: StaticLaw,
    i_close_a: f64,
    release_band_pa: f64,
    regen_off_pa: f64,
    /// Below the accumulator's preload the outlet cannot release anything.
    p_release_min_pa: f64,
    dt_s: f64,
    delay_s: f64,
    caliper: PvCurve,
    outlet: Orifice,
    outlet_area_m2: f64,
    /// The inlet seen as an orifice of its bore: the fastest the wheel can fill.
    inlet: Orifice,
    inlet_area_m2: f64,
    /// The check valve in parallel with the inlet: the wheel returns through it to
    /// `p_m + p_crack` whatever the coil does.
    check: crate::physics::check_valve::CheckValve,
    lpa: Accumulator,
    pump: crate::physics::accumulator::ReturnPump,
    /// Fraction of a current step the coil makes in one sample, `1 − exp(−Δt/τ)` with `τ` its
    /// `L/R`, or the current regulator's time constant (1: direct).
    coil_step: f64,
    /// Lead of the Δp target over the measured regen share (s): the coil's `L/R` (0 for a
    /// direct coil) plus half an ECU sample.
    lead_s: f64,
    /// The motor's torque time constant (s).
    motor_tau_s: f64,
    /// The smallest `Δp` limit the inlet is engaged or held shut at (Pa): the smallest stable
    /// `Δp` of the valve the ECU believes in (`ecu.*`) with the margin `control.stable_margin` (0 for
    /// a flat magnet). A seated core
    /// that first lifts off below it, with `p_m` rising, snaps open and passes a slug of fluid
    /// the estimate does not see; a core at the open stop is not pulled in by much less.
    dp_floor_pa: f64,
    /// With a wheel-pressure sensor (`control.pdl_feedback = measured`): the gain per sample of
    /// the law-error estimate, `1 − exp(−Δt/τ)`; `None` for the sensorless PDL.
    adapt_step: Option<f64>,
}

impl PdlController {
    /// The controller of a parameter set.
    pub fn new(p: &Params) -> Self {
        // The valve as the ECU believes it (docs/model.md §10.4).
        let ecu_valve = p.ecu.valve(&p.valve);
        let coil = p.ecu.coil(&p.coil);
        let hydraulics = p.ecu.hydraulics(p);
        let (caliper, outlet, lpa, pump) = (hydraulics.caliper, hydraulics.outlet, hydraulics.lpa, hydraulics.pump);
        PdlController {
            law: StaticLaw::of_valve(&ecu_valve),
            i_close_a: p.control.i_close_a,
            release_band_pa: p.control.release_band_pa,
            regen_off_pa: p.control.regen_off_pa,
            p_release_min_pa: lpa.p_preload_pa,
            dt_s: 1.0 / p.control.sample_hz,
            delay_s: outlet.delay_s,
            caliper: PvCurve::new(caliper),
            outlet: Orifice::with(outlet.cd, ecu_valve.re_cr, ecu_valve.p_cr_floor, &p.fluid),
            outlet_area_m2: 0.25 * std::f64::consts::PI * outlet.d_bore * outlet.d_bore,
            inlet: Orifice::new(&ecu_valve, &p.fluid),
            inlet_area_m2: 0.25 * std::f64::consts::PI * ecu_valve.d1 * ecu_valve.d1,
            check: crate::physics::check_valve::CheckValve::new(&p.check_valve, &ecu_valve, &p.fluid),
            lpa: Accumulator::new(lpa),
            pump: crate::physics::accumulator::ReturnPump::new(pump),
            coil_step: match (coil.direct, coil.regulator_tau_s) {
                (true, _) => 1.0,
                (false, Some(tau_s)) => 1.0 - (-1.0 / (tau_s * p.control.sample_hz)).exp(),
                (false, None) => 1.0 - (-coil.r_ohm / coil.inductance_h / p.control.sample_hz).exp(),
            },
            motor_tau_s: p.motor.tau_s,
            lead_s: 0.5 / p.control.sample_hz + coil.lag_s(),
            dp_floor_pa: min_stable_dp_pa(&ecu_valve) * (1.0 + p.control.stable_margin),
            adapt_step: match p.control.pdl_feedback {
                crate::params::PdlFeedback::Off => None,
                crate::params::PdlFeedback::Measured => {
                    Some(1.0 - (-1.0 / (p.control.pdl_adapt_tau_s * p.control.sample_hz)).exp())
                }
            },
        }
    }

    /// The inlet current that limits `Δp` to `dp_pa` (A), the inverse linear law corrected by
    /// the law's error the controller has seen (`law_error_pa`, 0 without feedback); 0 (valve
    /// fully open) when there is nothing to limit.
    pub fn current_for(&self, dp_pa: f64, law_error_pa: f64) -> f64 {
        if dp_pa <= 0.0 {
            0.0
        } else {
            self.law.current_for_pa(dp_pa - law_error_pa).max(0.0)
        }
    }

    /// The current that limits `Δp` to `dp_pa`, but never below the valve's stable floor: a
    /// seated core held at the floor stays shut while `Δp` is below it (docs/model.md §10.2).
    fn current_at_least_floor(&self, dp_pa: f64, law_error_pa: f64) -> f64 {
        self.current_for(dp_pa.max(self.dp_floor_pa), law_error_pa)
    }

    /// With a sensor: take the measured `p_w` as the controller's knowledge, and learn the law's
    /// error from it while the inlet passes fluid (`p_w` rising with the coil energised and the
    /// outlet shut): the valve then sits at its limit, so `p_m − p_w` is the plant's `Δp` limit
    /// at the coil's current, and the difference from the ECU's law is the error to correct.
    fn use_measurement(&self, m: &Measurements, st: &mut ControllerState, step: f64) {
        let rising = m.pw_pa - st.pw_measured_prev_pa > LIMITING_RISE_PA;
        st.pw_measured_prev_pa = m.pw_pa;
        let believed = self.law.dp_limit_pa(st.coil_hat_a);
        // A wide-open or closing inlet passes fluid too, at a Δp short of its limit: only a Δp
        // within a fifth of the believed limit is taken for one (a 5 % `K_i` error moves it 10 %).
        let near_limit = believed > 0.0 && ((m.pm_pa - m.pw_pa) - believed).abs() < NEAR_LIMIT * believed;
        if rising && near_limit && st.coil_hat_a > 1e-4 && !st.releasing && !st.outlet_cmd {
            let seen = (m.pm_pa - m.pw_pa) - believed;
            st.law_error_pa += step * (seen - st.law_error_pa);
            st.law_error_pa = st.law_error_pa.clamp(-MAX_LAW_ERROR_PA, MAX_LAW_ERROR_PA);
        }
        // The estimate keeps the valve's model and is pulled towards the sensor (an observer with
        // the same time constant), so the modulation's ripple does not reach the blend.
        st.pw_hat_pa += step * (m.pw_pa.max(0.0) - st.pw_hat_pa);
        st.vw_hat_m3 = self.caliper.volume_at(st.pw_hat_pa);
    }

    /// The coil command that brings a rising coil current to `target_a` by the next sample
    /// through its `L/R` lag (deadbeat on the ECU's own coil model, at most `i_close_a`); a
    /// falling current is commanded directly.
    fn coil_boost_a(&self, target_a: f64, st: &ControllerState) -> f64 {
        let deadbeat = st.coil_hat_a + (target_a - st.coil_hat_a) / self.coil_step;
        deadbeat.min(self.i_close_a).max(target_a)
    }

    fn pw_of(&self, v: f64) -> f64 {
        self.caliper.pressure(v, self.caliper.segment_of(v)).0
    }

    fn update_estimate(&self, m: &Measurements, st: &mut ControllerState) {
        if st.releasing {
            st.coil_hat_a += (st.inlet_current_a - st.coil_hat_a) * self.coil_step;
            // Outflow acts while the outlet is physically open: the pulse, `delay_s` later.
            let open_from = (m.t_s - self.dt_s).max(st.release_started_s + self.delay_s);
            let open_to = m.t_s.min(st.release_close_s + self.delay_s);
            let h = (open_to - open_from).max(0.0) / ESTIMATE_SUBSTEPS as f64;
            for _ in 0..ESTIMATE_SUBSTEPS {
                let q = self.outlet_flow(self.pw_of(st.vw_hat_m3), st.lpa_hat_m3);
                st.vw_hat_m3 -= q * h;
                st.lpa_hat_m3 += q * h;
            }
            if m.t_s >= st.release_close_s + self.delay_s {
                st.releasing = false;
            }
        } else {
            // The inlet passes fluid while Δp exceeds its limit, until p_w = p_m − Δp_lim(I) (the
            // whole p_m when de-energised), and no faster than its bore allows.
            // The valve sees the coil's current, which lags the command by L/R.
            st.coil_hat_a += (st.inlet_current_a - st.coil_hat_a) * self.coil_step;
            let limit = if st.coil_hat_a <= 1e-4 {
                0.0
            } else {
                self.law.dp_limit_pa(st.coil_hat_a).max(0.0)
            };
            let goal = (m.pm_pa - limit).max(0.0);
            let v_goal = self.caliper.volume_at(goal);
            let pw = self.pw_of(st.vw_hat_m3);
            let q_max = self.inlet.flow(self.inlet_area_m2, (m.pm_pa - pw).abs()).abs();
            let dv = (v_goal - st.vw_hat_m3).clamp(-q_max * self.dt_s, q_max * self.dt_s);
            // Flow back through the inlet only when it is wide open.
            if dv > 0.0 || st.coil_hat_a <= 1e-4 {
                st.vw_hat_m3 += dv;
            }
            // And through the check valve, down to p_m + p_crack, at its flow.
            let pw = self.pw_of(st.vw_hat_m3);
            let back = self.check.flow(true, pw - m.pm_pa).q;
            if back > 0.0 {
                let v_floor = self.caliper.volume_at(m.pm_pa + self.check.crack_pa());
                st.vw_hat_m3 = (st.vw_hat_m3 - back * self.dt_s).max(v_floor.min(st.vw_hat_m3));
            }
        }
        // The return pump empties the accumulator once the ECU runs it.
        let drawn = self
            .pump
            .flow_m3_s(st.pump_on, m.pm_pa - self.lpa.pressure_pa(st.lpa_hat_m3))
            * self.dt_s;
        st.lpa_hat_m3 = (st.lpa_hat_m3 - drawn).max(0.0);
        st.pw_hat_pa = self.pw_of(st.vw_hat_m3).max(0.0);
    }

    /// Outlet flow (m³/s) the model expects at wheel pressure `pw` with `lpa` in the accumulator.
    fn outlet_flow(&self, pw: f64, lpa: f64) -> f64 {
        let dp = pw - self.lpa.pressure_pa(lpa);
        if self.lpa.is_empty(lpa) && dp < 0.0 {
            0.0
        } else {
            self.outlet.flow(self.outlet_area_m2, dp)
        }
    }

    /// How long the outlet must stay open to bring `p̂_w` down to `goal_pa` (s): the model's
    /// volume to release over its flow at the mid pressure.
    fn release_time_s(&self, st: &ControllerState, goal_pa: f64) -> f64 {
        let dv = st.vw_hat_m3 - self.caliper.volume_at(goal_pa);
        let q = self.outlet_flow(0.5 * (st.pw_hat_pa + goal_pa), st.lpa_hat_m3);
        if dv <= 0.0 || q <= 0.0 { 0.0 } else { dv / q }
    }

    /// One ECU sample: update the estimate, split the demand between motor and friction, and
    /// command the inlet current and the outlet.
    pub fn sample(&self, m: &Measurements, blending: &Blending, st: &mut ControllerState) {
        self.update_estimate(m, st);
        if let Some(step) = self.adapt_step {
            self.use_measurement(m, st, step);
        }
        let e = st.law_error_pa;
        let p_regen_prev = st.p_regen_pa;
        st.p_regen_pa = blending.p_regen_pa(m.motor_torque_nm).max(0.0);
        // Regeneration first: the wheel pressure wanted if the motor takes all it can.
        let full_regen = blending.torque_command_nm(m, 0.0, st.pw_hat_pa);
        let pw_wanted = (m.pm_pa - blending.p_regen_pa(full_regen)).max(0.0);
        let band = self.release_band_pa;
        let pw = st.pw_hat_pa;
        // Part of p_w that only covers the motor's lag behind its command (eq 30 uses the measured
        // torque, so the friction brake fills in while the motor catches up).
        let lag_fill = (blending.p_regen_pa(st.torque_wanted_nm) - st.p_regen_pa).max(0.0);
        // More friction in the wheel than the split wants: hold it (inlet shut) and let the motor
        // complement it; release what the accumulator's preload allows.
        let excess = pw - lag_fill - pw_wanted;
        if st.holding {
            st.holding = excess >= -band;
        } else {
            st.holding = excess > band;
        }
        let regen_on = full_regen > 0.0 || st.p_regen_pa > self.regen_off_pa;
        if !regen_on {
            st.holding = false;
            st.torque_cmd_nm = 0.0;
            st.inlet_current_a = 0.0;
        } else if blending.pedal_below_wheel(m.pm_pa, pw) && !st.releasing {
            // The driver asks for less than the wheel holds: the inlet is de-energised, so the
            // wheel follows the pedal down through it, and the motor complements what is left.
            st.holding = true;
            st.inlet_current_a = 0.0;
            st.torque_cmd_nm = blending.torque_command_nm(m, pw, pw);
        } else if st.holding || st.releasing {
            // Friction the hydraulics cannot release stays and the motor complements it; above the
            // accumulator's preload, a release pulse brings p_w to what the split wants.
            let floor = self.p_release_min_pa + band;
            // Aim a half band above the split's wish, so the release does not undershoot into a
            // refill.
            let goal = (pw_wanted + 0.5 * band).max(floor);
            // What the hold keeps is the whole estimated friction (releases take it to the goal).
            st.torque_cmd_nm = blending.torque_command_nm(m, pw, pw);
            // While releasing, the inlet is held shut by the law's current a band above the Δp
            // the release ends on: a steady current, as PDL drives it, not a hard shut.
            let release_current = |goal: f64| self.current_at_least_floor((m.pm_pa - goal).max(0.0) + band, e);
            if st.releasing {
                st.inlet_current_a = release_current(st.release_goal_pa);
                st.torque_cmd_nm = blending.torque_command_nm(m, st.release_goal_pa, pw);
            } else if pw > goal + band {
                // A timed outlet pulse, as long as the model says it takes to reach the goal.
                // The motor is commanded to take over now; it rises as `1 − e^(−t/τ)`, so the
                // pressure drop is centred at `τ ln 2` after the command, where the rising torque
                // crosses half the step: that halves the blend error of the hand-over.
                let dt = self.release_time_s(st, goal);
                let wait = (std::f64::consts::LN_2 * self.motor_tau_s - self.delay_s - 0.5 * dt).max(0.0);
                st.releasing = true;
                st.release_goal_pa = goal;
                st.release_started_s = m.t_s + wait;
                st.release_close_s = m.t_s + wait + dt;
                st.inlet_current_a = release_current(goal);
                st.pulse_outlet(m.t_s + wait, m.t_s + wait + dt);
                st.torque_cmd_nm = blending.torque_command_nm(m, goal, pw);
            } else {
                // Hold: the inverse law a band above the Δp now across the valve, so the inlet
                // stays shut unless the driver presses harder by more than the band.
                st.inlet_current_a = self.current_at_least_floor((m.pm_pa - pw).max(0.0) + band, e);
            }
        } else if blending.prefilling(pw) {
            // The pads take up their clearance through the open inlet while the motor covers the
            // rest of the demand. Just before they reach the pre-fill the inlet is energised,
            // boosted through the coil's lag, to limit to the split the pre-fill ends on,
            // `p_m − p_prefill`; once energised it stays so (the limiting slows the rise).
            st.torque_cmd_nm = full_regen;
            let rate = (pw - st.pw_known_prev_pa) / self.dt_s;
            let target = self.current_at_least_floor(m.pm_pa - blending.prefill_pa(), e);
            st.inlet_current_a = if st.inlet_current_a > 0.0 || blending.engage_inlet(pw, rate) {
                self.coil_boost_a(target, st)
            } else {
                0.0
            };
        } else {
            st.torque_cmd_nm = full_regen;
            // Eq 30: Δp_tgt = p_regen of the measured motor torque; at least the spring's current,
            // so the valve holds (Δp_lim = 0) rather than opening wide while regeneration is on.
            // The target leads the measured p_regen by the coil's L/R and half a sample (the
            // command is held for one), so the limit follows a changing regen share on time.
            let rate = (st.p_regen_pa - p_regen_prev) / self.dt_s;
            let dp = (st.p_regen_pa + self.lead_s * rate).max(0.0);
            st.inlet_current_a = self.current_for(dp, e).max(self.current_for(1.0, e));
        }
        st.pw_target_pa = (m.pm_pa - blending.p_regen_pa(st.torque_cmd_nm)).max(0.0);
        st.pw_known_prev_pa = pw;
        blending.compensate_lag(m, st);
    }
}
