//! The vehicle body (docs/model.md §10): resistances and the load on the front axle.

use crate::params::VehicleParams;

/// Aerodynamic drag `½ ρ c_d A v²` (N).
#[inline]
pub fn aero_drag_n(veh: &VehicleParams, speed_m_s: f64) -> f64 {
    0.5 * veh.rho_air * veh.cd_aero * veh.frontal_area * speed_m_s * speed_m_s
}

/// Rolling resistance `c_rr m g` (N), constant while the car rolls.
#[inline]
pub fn rolling_resistance_n(veh: &VehicleParams) -> f64 {
    veh.c_rr * (veh.mass * veh.g)
}

/// Normal load on the front axle (N) with quasi-static load transfer, solved exactly with the
/// tyre forces it causes: the axle forces are `μ_f F_zf` and `μ_r F_zr` (μ < 0 braking), the
/// resistances `f_res` act at the ground, so
/// `F_zf = (W l_r / L − (h/L)(μ_r W − f_res)) / (1 + (h/L)(μ_f − μ_r))`.
#[inline]
pub fn front_load_n(veh: &VehicleParams, mu_front: f64, mu_rear: f64, f_res_n: f64) -> f64 {
    let weight = veh.mass * veh.g;
    let h_l = veh.cg_height / veh.wheelbase;
    let l_r = veh.wheelbase - veh.cg_to_front;
    (weight * l_r / veh.wheelbase - h_l * (mu_rear * weight - f_res_n)) / (1.0 + h_l * (mu_front - mu_rear))
}

/// Smooth sign of a wheel speed, `ω / sqrt(ω² + ω_s²)` (-): a friction torque's direction
/// that goes to zero continuously as the wheel stops, instead of a discontinuous `sign(ω)`.
#[inline]
pub fn friction_sign(omega_rad_s: f64, omega_smooth_rad_s: f64) -> f64 {
    omega_rad_s / (omega_rad_s * omega_rad_s + omega_smooth_rad_s * omega_smooth_rad_s).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resistances_by_hand() {
        let veh = VehicleParams::default();
        // 80 km/h: ½ · 1.2 · 0.32 · 2.4 · (22.22 m/s)² = 227.6 N.
        let v = 80.0 / 3.6;
        assert!((aero_drag_n(&veh, v) - 0.5 * 1.2 * 0.32 * 2.4 * v * v).abs() < 1e-12);
        assert!((aero_drag_n(&veh, v) - 227.56).abs() < 0.01);
        // 0.010 · 1250 kg · 9.81 m/s² = 122.625 N.
        assert!((rolling_resistance_n(&veh) - 122.625).abs() < 1e-9);
    }

    #[test]
    fn braking_moves_load_forward() {
        let veh = VehicleParams::default();
        let w = veh.mass * veh.g;
        // No tyre force, no resistance: the static share l_r / L = 1.5 / 2.5 = 60 %.
        assert!((front_load_n(&veh, 0.0, 0.0, 0.0) - 0.6 * w).abs() < 1e-9);
        // Braking at μ = −0.5 on both axles: deceleration 0.5 g, transfer W · 0.5 · h / L.
        let fz = front_load_n(&veh, -0.5, -0.5, 0.0);
        assert!((fz - (0.6 * w + w * 0.5 * 0.55 / 2.5)).abs() < 1e-9, "{fz}");
        assert!(fz > 0.6 * w);
        // Drive (μ > 0) moves it back.
        assert!(front_load_n(&veh, 0.3, 0.3, 0.0) < 0.6 * w);
    }

    #[test]
    fn friction_sign_is_smooth_and_odd() {
        assert_eq!(friction_sign(0.0, 0.05), 0.0);
        assert!((friction_sign(0.05, 0.05) - 0.5f64.sqrt()).abs() < 1e-15);
        assert!(friction_sign(50.0, 0.05) > 0.9999);
        assert_eq!(friction_sign(-3.0, 0.05), -friction_sign(3.0, 0.05));
    }
}
