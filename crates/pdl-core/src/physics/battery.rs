//! The traction battery (docs/model.md §10): an open-circuit voltage behind an internal
//! resistance.

use crate::params::BatteryParams;

/// Charging current (A) that takes electrical power `p_elec_w` into the battery: the positive
/// root of `R I² + V_oc I − P = 0` (the terminal voltage rises with the current), or `P / V_oc`
/// with no resistance.
#[inline]
pub fn charge_current_a(b: &BatteryParams, p_elec_w: f64) -> f64 {
    if b.r_int > 0.0 {
        (-b.v_oc + (b.v_oc * b.v_oc + 4.0 * b.r_int * p_elec_w).sqrt()) / (2.0 * b.r_int)
    } else {
        p_elec_w / b.v_oc
    }
}

/// Electrical power at the charge-current limit, `(V_oc + R I_max) I_max` (W): the most the
/// battery accepts.
#[inline]
pub fn charge_power_limit_w(b: &BatteryParams) -> f64 {
    (b.v_oc + b.r_int * b.i_charge_max) * b.i_charge_max
}

/// Rate of the state of charge for a charging current (1/s): `I / (3600 C)`, `C` in A·h.
#[inline]
pub fn soc_rate_per_s(b: &BatteryParams, current_a: f64) -> f64 {
    current_a / (3600.0 * b.capacity_ah)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn charging_by_hand() {
        let b = BatteryParams::default();
        // 33 kW into 330 V behind 0.12 Ω: I = (−330 + sqrt(330² + 4 · 0.12 · 33000)) / 0.24.
        let i = charge_current_a(&b, 33_000.0);
        assert!((i - (-330.0 + (108_900.0f64 + 15_840.0).sqrt()) / 0.24).abs() < 1e-9);
        // The terminal voltage times the current is the power, and the current is below P / V_oc.
        assert!(((b.v_oc + b.r_int * i) * i - 33_000.0).abs() < 1e-6);
        assert!(i < 100.0 && i > 95.0, "{i}");
        // The power limit is the power at the current limit.
        let p_max = charge_power_limit_w(&b);
        assert!((charge_current_a(&b, p_max) - b.i_charge_max).abs() < 1e-9);
        // No resistance: P / V.
        let ideal = BatteryParams {
            r_int: 0.0,
            ..b.clone()
        };
        assert_eq!(charge_current_a(&ideal, 3300.0), 10.0);
        // 50 A·h charged at 180 A gains 0.1 % of charge per second.
        assert!((soc_rate_per_s(&b, 180.0) - 1e-3).abs() < 1e-15);
    }
}
