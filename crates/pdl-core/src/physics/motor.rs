//! The traction motor used as a generator (docs/model.md §10): its torque-speed envelope,
//! efficiency and torque response.

use crate::params::MotorParams;

/// Largest torque the motor gives at shaft speed `omega_rad_s` (N·m): the peak torque up to
/// base speed, constant power above it, `min(T_peak, P_max / ω)`; nothing above the maximum
/// speed.
#[inline]
pub fn torque_envelope_nm(t_peak_nm: f64, p_max_w: f64, omega_max_rad_s: f64, omega_rad_s: f64) -> f64 {
    let w = omega_rad_s.max(0.0);
    if w > omega_max_rad_s {
        0.0
    } else if w * t_peak_nm > p_max_w {
        p_max_w / w
    } else {
        t_peak_nm
    }
}

/// Electrical power out of the motor generating from mechanical power `p_mech_w` (W): `η P`.
#[inline]
pub fn generated_power_w(m: &MotorParams, p_mech_w: f64) -> f64 {
    m.eta * p_mech_w
}

/// Rate of the shaft torque answering a command, a first-order lag `(T_cmd − T) / τ` (N·m/s).
#[inline]
pub fn torque_rate_nm_s(m: &MotorParams, command_nm: f64, torque_nm: f64) -> f64 {
    (command_nm - torque_nm) / m.tau_s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_by_hand() {
        // 150 N·m up to 45 kW / 150 N·m = 300 rad/s, then 45 kW / ω, nothing above 942 rad/s.
        let w_max = 9000.0 * std::f64::consts::PI / 30.0;
        assert_eq!(torque_envelope_nm(150.0, 45e3, w_max, 100.0), 150.0);
        assert_eq!(torque_envelope_nm(150.0, 45e3, w_max, 300.0), 150.0);
        assert_eq!(torque_envelope_nm(150.0, 45e3, w_max, 600.0), 75.0);
        assert_eq!(torque_envelope_nm(150.0, 45e3, w_max, 950.0), 0.0);
        // Standstill and reverse: the peak torque.
        assert_eq!(torque_envelope_nm(150.0, 45e3, w_max, -5.0), 150.0);
    }

    #[test]
    fn efficiency_and_lag() {
        let m = MotorParams::default();
        assert_eq!(generated_power_w(&m, 10_000.0), 9_000.0);
        // 20 ms lag: 100 N·m short of the command closes at 5000 N·m/s.
        assert!((torque_rate_nm_s(&m, 100.0, 0.0) - 5_000.0).abs() < 1e-9);
        assert!(torque_rate_nm_s(&m, 0.0, 100.0) < 0.0);
    }
}
