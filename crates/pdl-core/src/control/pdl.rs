//! The PDL valve controller (paper eq 30-31, Fig 11): a steady inlet current from the inverse
//! linear law, so the valve itself limits `Δp = p_m − p_w` to the regenerative share.
//!
//! It needs no wheel-pressure sensor. To know when pressure must be *released* (the motor takes
//! more of the demand than before), it keeps a model-based estimate `p̂_w` that follows the valve's
//! own state machine: while the inlet limits, `p_w` can only rise to `p_m − Δp_lim(I)`; it falls
//! only through the outlet, which the estimate integrates with the same orifice, caliper and
//! accumulator laws as the plant (the ECU knows its hardware).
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
use crate::physics::inlet_valve::{current_for_dp_limit_a, static_dp_limit_pa};
use crate::physics::orifice::Orifice;

/// Sub-steps of the estimate's outlet-flow integration per ECU sample.
const ESTIMATE_SUBSTEPS: usize = 4;

/// The PDL controller's constants.
#[derive(Debug, Clone)]
pub struct PdlController {
    valve: crate::params::ValveParams,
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
    lpa: Accumulator,
}

impl PdlController {
    /// The controller of a parameter set.
    pub fn new(p: &Params) -> Self {
        PdlController {
            valve: p.valve.clone(),
            i_close_a: p.control.i_close_a,
            release_band_pa: p.control.release_band_pa,
            regen_off_pa: p.control.regen_off_pa,
            p_release_min_pa: p.lpa.p_preload_pa,
            dt_s: 1.0 / p.control.sample_hz,
            delay_s: p.outlet.delay_s,
            caliper: PvCurve::new(&p.caliper),
            outlet: Orifice::with(p.outlet.cd, p.valve.re_cr, p.valve.p_cr_floor, &p.fluid),
            outlet_area_m2: 0.25 * std::f64::consts::PI * p.outlet.d_bore * p.outlet.d_bore,
            lpa: Accumulator::new(&p.lpa),
        }
    }

    /// The inlet current that limits `Δp` to `dp_pa` (A), the inverse linear law; 0 (valve fully
    /// open) when there is nothing to limit.
    pub fn current_for(&self, dp_pa: f64) -> f64 {
        if dp_pa <= 0.0 {
            0.0
        } else {
            current_for_dp_limit_a(&self.valve, dp_pa).max(0.0)
        }
    }

    fn update_estimate(&self, m: &Measurements, st: &mut ControllerState) {
        if st.releasing {
            // Outflow acts once the outlet has opened, `delay_s` after the release command.
            let open_from = (m.t_s - self.dt_s).max(st.release_started_s + self.delay_s);
            let open_time = (m.t_s - open_from).max(0.0);
            let h = open_time / ESTIMATE_SUBSTEPS as f64;
            for _ in 0..ESTIMATE_SUBSTEPS {
                let pw = self
                    .caliper
                    .pressure(st.vw_hat_m3, self.caliper.segment_of(st.vw_hat_m3))
                    .0;
                let dp = pw - self.lpa.pressure_pa(st.lpa_hat_m3);
                let q = if self.lpa.is_empty(st.lpa_hat_m3) && dp < 0.0 {
                    0.0
                } else {
                    self.outlet.flow(self.outlet_area_m2, dp)
                };
                st.vw_hat_m3 -= q * h;
                st.lpa_hat_m3 += q * h;
            }
            st.pw_hat_pa = self
                .caliper
                .pressure(st.vw_hat_m3, self.caliper.segment_of(st.vw_hat_m3))
                .0
                .max(0.0);
        } else if st.inlet_current_a <= 0.0 {
            // A de-energised inlet is wide open: the wheel follows the master cylinder both ways.
            st.pw_hat_pa = m.pm_pa;
        } else {
            let limit = static_dp_limit_pa(&self.valve, st.inlet_current_a);
            st.pw_hat_pa = st.pw_hat_pa.max(m.pm_pa - limit.max(0.0));
        }
    }

    /// One ECU sample: update the estimate, split the demand between motor and friction, and
    /// command the inlet current and the outlet.
    pub fn sample(&self, m: &Measurements, blending: &Blending, st: &mut ControllerState) {
        self.update_estimate(m, st);
        st.p_regen_pa = blending.p_regen_pa(m.motor_torque_nm).max(0.0);
        // Regeneration first: the wheel pressure wanted if the motor takes all it can.
        let full_regen = blending.torque_command_nm(m, 0.0);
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
        let mut outlet_open = false;
        if !regen_on {
            st.holding = false;
            st.releasing = false;
            st.torque_cmd_nm = 0.0;
            st.inlet_current_a = 0.0;
        } else if st.holding {
            st.torque_cmd_nm = blending.torque_command_nm(m, pw);
            // Still the inverse law, a band above the Δp now across the valve, so the inlet stays
            // shut unless the driver presses harder by more than the band.
            st.inlet_current_a = self.current_for((m.pm_pa - pw).max(0.0) + band);
            // Release only what the motor cannot absorb by giving up torque: friction above the
            // whole demand. Releasing more would gain regeneration but lose accuracy, because one
            // millisecond of the open outlet drops p_w by about 0.15 MPa.
            if pw > m.pm_pa + band && pw > self.p_release_min_pa + band {
                if !st.releasing {
                    st.releasing = true;
                    st.release_started_s = m.t_s;
                    st.vw_hat_m3 = self.caliper.volume_at(pw);
                }
                outlet_open = true;
                st.inlet_current_a = self.i_close_a;
            } else {
                st.releasing = false;
            }
        } else {
            st.releasing = false;
            st.torque_cmd_nm = full_regen;
            // Eq 30: Δp_tgt = p_regen of the measured motor torque; at least the spring's current,
            // so the valve holds (Δp_lim = 0) rather than opening wide while regeneration is on.
            st.inlet_current_a = self.current_for(st.p_regen_pa).max(self.current_for(1.0));
        }
        st.pw_target_pa = (m.pm_pa - blending.p_regen_pa(st.torque_cmd_nm)).max(0.0);
        blending.compensate_lag(m, st);
        st.command_outlet(outlet_open, m.t_s, self.delay_s);
    }
}
