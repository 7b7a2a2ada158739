//! Regenerative brake blending (paper eq 26-31): how much of the driver's demand the motor takes.

use super::Measurements;
use crate::params::Params;

/// Constants of the blending strategy, computed once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blending {
    /// Front brake gain `k_b = 4 μ_b r_b A_w` (N·m/Pa): both front wheels' torque per wheel pressure.
    pub k_brake: f64,
    /// Front share `β`.
    pub beta: f64,
    /// Motor-to-wheel ratio `i_0 i_g`.
    pub ratio: f64,
    t_peak: f64,
    p_max: f64,
    omega_max: f64,
    eta: f64,
    fade_full_m_s: f64,
    fade_zero_m_s: f64,
    /// Largest electrical charging power the battery accepts (W): `(V_oc + R I_max) I_max`.
    p_charge_max: f64,
    soc_max: f64,
    /// Motor torque time constant (s) and ECU sample period (s), for the lag compensation.
    tau_s: f64,
    dt_s: f64,
    prefill_pa: f64,
    /// How far `p_m` must fall below what the wheel holds before the inlet opens for it (Pa).
    release_band_pa: f64,
    /// How far ahead the inlet is shut at the end of the pre-fill (s).
    engage_horizon_s: f64,
}

impl Blending {
    /// The strategy of a parameter set.
    pub fn new(p: &Params) -> Self {
        let b = &p.battery;
        Blending {
            k_brake: 4.0 * p.brake.mu_b * p.brake.r_b * p.caliper.aw,
            beta: p.brake.beta,
            ratio: p.motor.ratio(),
            t_peak: p.motor.t_peak_nm,
            p_max: p.motor.p_max_w,
            omega_max: p.motor.n_max_rpm * std::f64::consts::PI / 30.0,
            eta: p.motor.eta,
            fade_full_m_s: p.motor.fade_full_kmh / 3.6,
            fade_zero_m_s: p.motor.fade_zero_kmh / 3.6,
            p_charge_max: crate::physics::battery::charge_power_limit_w(b),
            soc_max: b.soc_max,
            tau_s: p.motor.tau_s,
            prefill_pa: p.control.prefill_pa,
            release_band_pa: p.control.release_band_pa,
            engage_horizon_s: p.ecu.coil(&p.coil).lag_s() + 0.5 / p.control.sample_hz + p.control.inlet_engage_lead_s,
            dt_s: 1.0 / p.control.sample_hz,
        }
    }

    /// Largest regenerative torque the motor, its fade and the battery allow now (N·m, shaft).
    pub fn capability_nm(&self, m: &Measurements) -> f64 {
        let w = m.motor_speed_rad_s.max(0.0);
        if w > self.omega_max || m.soc >= self.soc_max {
            return 0.0;
        }
        let curve = crate::physics::motor::torque_envelope_nm(self.t_peak, self.p_max, self.omega_max, w);
        // Generating, the battery receives η P_mech.
        let battery = if w > 0.0 {
            self.p_charge_max / (self.eta * w)
        } else {
            f64::INFINITY
        };
        let fade =
            ((m.vehicle_speed_m_s - self.fade_zero_m_s) / (self.fade_full_m_s - self.fade_zero_m_s)).clamp(0.0, 1.0);
        fade * curve.min(battery)
    }

    /// Front brake demand as motor-shaft torque (N·m): `β T_need / (i_0 i_g)`, with
    /// `T_need = k_b p_m / β` (eq 27), so the front share is `k_b p_m`.
    pub fn front_demand_nm(&self, pm_pa: f64) -> f64 {
        self.k_brake * pm_pa.max(0.0) / self.ratio
    }

    /// Regenerative torque command: the largest share of the front demand the motor can take,
    /// less the friction torque of `friction_floor_pa`, the wheel pressure the hydraulics cannot
    /// release (the accumulator's preload, or less if the wheel holds less), so that motor and
    /// friction brake add up to the demand instead of over-braking.
    ///
    /// The pre-fill share stays with the friction brake, but only as far as the controller
    /// knows the wheel holds it (`pw_known_pa`: PWM's sensor, PDL's model estimate): while the
    /// pads are still taking up their clearance the motor, 10× faster than the hydraulics,
    /// covers the rest of the demand.
    pub fn torque_command_nm(&self, m: &Measurements, friction_floor_pa: f64, pw_known_pa: f64) -> f64 {
        let prefill = self.prefill_pa.min(m.pm_pa).min(pw_known_pa.max(0.0));
        let floor = friction_floor_pa.max(prefill).max(0.0);
        let room = (m.pm_pa - floor).max(0.0);
        self.front_demand_nm(room).min(self.capability_nm(m))
    }

    /// Whether the driver asks for less than the wheel holds (`p_w` known to the controller
    /// above `p_m` by more than `control.release_band_pa`): then the inlet is de-energised and
    /// the wheel follows the pedal down through it (docs/model.md §10.2).
    pub fn pedal_below_wheel(&self, pm_pa: f64, pw_known_pa: f64) -> bool {
        pm_pa + self.release_band_pa < pw_known_pa
    }

    /// Wheel pressure the friction brake takes first, to take up the pads' clearance (Pa).
    pub fn prefill_pa(&self) -> f64 {
        self.prefill_pa
    }

    /// Whether the pads are still being pre-filled: the wheel holds less than the pre-fill
    /// pressure, and the motor covers the rest of the demand.
    pub fn prefilling(&self, pw_known_pa: f64) -> bool {
        pw_known_pa < self.prefill_pa
    }

    /// Whether a pre-filling inlet must start to shut now: `p_w`, rising at `pw_rate_pa_s`,
    /// reaches the pre-fill within the coil's `L/R`, half a sample and the core's travel
    /// (`control.inlet_engage_lead_s`). Before that the inlet stays wide open.
    pub fn engage_inlet(&self, pw_known_pa: f64, pw_rate_pa_s: f64) -> bool {
        pw_known_pa + self.engage_horizon_s * pw_rate_pa_s.max(0.0) >= self.prefill_pa
    }

    /// Lead compensation of the motor's first-order lag: command `T + τ dT/dt` for the wanted
    /// torque `T` in `st.torque_cmd_nm` (its rate from the previous sample), within what the
    /// motor can give, so that the delivered torque follows a ramping demand without the `τ·Ṫ`
    /// lag. The wanted torque is kept in `st.torque_wanted_nm`.
    pub fn compensate_lag(&self, m: &Measurements, st: &mut super::ControllerState) {
        let wanted = st.torque_cmd_nm;
        let rate = (wanted - st.torque_wanted_nm) / self.dt_s;
        st.torque_wanted_nm = wanted;
        if wanted > 0.0 {
            st.torque_cmd_nm = (wanted + self.tau_s * rate).clamp(0.0, self.capability_nm(m));
        }
    }

    /// Equivalent brake pressure of a motor torque (Pa), eq 28: `p_regen = i_0 i_g T / k_b`.
    pub fn p_regen_pa(&self, motor_torque_nm: f64) -> f64 {
        self.ratio * motor_torque_nm / self.k_brake
    }

    /// Rear brake torque (N·m, both rear wheels) at master pressure `pm_pa`: `(1 − β) T_need`.
    pub fn rear_torque_per_pa(&self) -> f64 {
        (1.0 - self.beta) / self.beta * self.k_brake
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meas(v_kmh: f64) -> Measurements {
        let p = Params::default();
        let w_wheel = v_kmh / 3.6 / p.tyre.radius;
        Measurements {
            t_s: 0.0,
            pm_pa: 2e6,
            pw_pa: 0.0,
            motor_torque_nm: 0.0,
            motor_speed_rad_s: w_wheel * p.motor.ratio(),
            vehicle_speed_m_s: v_kmh / 3.6,
            soc: 0.6,
        }
    }

    #[test]
    fn gains_match_model_md_and_capability_follows_speed() {
        let mut p = Params::default();
        p.control.prefill_pa = 0.0;
        let b = Blending::new(&p);
        // docs/model.md §10.1: 351 N·m/MPa for the two front brakes.
        assert!((b.k_brake * 1e6 - 351.1).abs() < 0.5, "{}", b.k_brake * 1e6);
        // 80 km/h: power-limited; the battery (34.2 kW electric) binds before the 45 kW motor.
        let c80 = b.capability_nm(&meas(80.0));
        let w80 = meas(80.0).motor_speed_rad_s;
        assert!((c80 - 34_200.0 / (0.9 * w80)).abs() < 1e-9, "{c80}");
        // Slower means more torque, up to the 150 N·m peak.
        assert!(b.capability_nm(&meas(40.0)) > c80);
        assert_eq!(b.capability_nm(&meas(20.0)), 150.0);
        // Fade: half at 10 km/h, none at 5 km/h.
        assert!((b.capability_nm(&meas(10.0)) - 75.0).abs() < 1e-9);
        assert_eq!(b.capability_nm(&meas(4.0)), 0.0);
        // A full battery takes nothing.
        assert_eq!(
            b.capability_nm(&Measurements {
                soc: 0.96,
                ..meas(40.0)
            }),
            0.0
        );
        // The command never exceeds the front demand, whose equivalent pressure is pm.
        let cmd = b.torque_command_nm(&meas(20.0), 0.0, 2e6);
        assert!((b.p_regen_pa(cmd) - 2e6).abs() < 1e-6);
        // A wheel pressure that cannot be released leaves the motor only the rest of the demand.
        let cmd = b.torque_command_nm(&meas(20.0), 0.34e6, 2e6);
        assert!((b.p_regen_pa(cmd) - 1.66e6).abs() < 1e-6);
        // The pre-fill share stays with the friction brake.
        let b = Blending::new(&Params::default());
        let cmd = b.torque_command_nm(&meas(20.0), 0.0, 2e6);
        assert!((b.p_regen_pa(cmd) - 1.9e6).abs() < 1e-6);
        // ... once the wheel holds it: before, the motor covers what the pads do not yet give.
        let cmd = b.torque_command_nm(&meas(20.0), 0.0, 0.04e6);
        assert!((b.p_regen_pa(cmd) - 1.96e6).abs() < 1e-6);
        assert!(b.prefilling(0.04e6) && !b.prefilling(0.1e6));
    }
}
