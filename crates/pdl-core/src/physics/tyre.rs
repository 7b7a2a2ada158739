//! The longitudinal tyre (docs/model.md §10): slip and Pacejka's Magic Formula.

use crate::params::TyreParams;

/// Reference speed of the slip ratio, `sqrt(v² + v_floor²)` (m/s): the vehicle speed, kept
/// away from zero so the slip stays finite at standstill.
#[inline]
pub fn slip_reference_m_s(speed_m_s: f64, v_floor_m_s: f64) -> f64 {
    (speed_m_s * speed_m_s + v_floor_m_s * v_floor_m_s).sqrt()
}

/// Longitudinal slip `κ = (ω r − v) / v_ref` (-), negative when braking; `v_ref` from
/// [`slip_reference_m_s`].
#[inline]
pub fn slip(omega_rad_s: f64, radius_m: f64, speed_m_s: f64, v_ref_m_s: f64) -> f64 {
    (omega_rad_s * radius_m - speed_m_s) / v_ref_m_s
}

/// Friction coefficient at slip `κ`, `μ(κ) = D sin(C atan(Bκ − E(Bκ − atan Bκ)))` (-), odd in
/// `κ`, peaking at `D` (the road's μ).
#[inline]
pub fn magic_formula_mu(t: &TyreParams, kappa: f64) -> f64 {
    let bk = t.b * kappa;
    t.mu * (t.c * (bk - t.e * (bk - bk.atan())).atan()).sin()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn magic_formula_by_hand() {
        let t = TyreParams::default();
        assert_eq!(magic_formula_mu(&t, 0.0), 0.0);
        // κ = −0.1: Bκ = −1, atan(−1) = −π/4, so the argument of the outer atan is
        // −1 − E(−1 + π/4) = −1 + 0.97 · 0.214602 = −0.791836, and μ = 0.8 sin(1.9 atan(·)).
        let x = -1.0 - 0.97 * (-1.0 + std::f64::consts::FRAC_PI_4);
        assert!((x + 0.791836).abs() < 1e-6);
        let by_hand = 0.8 * (1.9 * x.atan()).sin();
        assert!((magic_formula_mu(&t, -0.1) - by_hand).abs() < 1e-15);
        assert!(
            magic_formula_mu(&t, -0.1) < -0.5,
            "braking slip gives a retarding force"
        );
        assert_eq!(magic_formula_mu(&t, 0.1), -magic_formula_mu(&t, -0.1));
        // The peak is D = μ, reached near κ ≈ 0.15 for these factors, and never exceeded.
        let peak = (1..400)
            .map(|k| magic_formula_mu(&t, k as f64 * 1e-3))
            .fold(0.0, f64::max);
        assert!(peak <= t.mu && peak > 0.999 * t.mu, "{peak}");
    }

    #[test]
    fn slip_by_hand() {
        // A wheel at 90 % of the road speed of 20 m/s: κ = (18 − 20) / sqrt(400 + 0.25).
        let v_ref = slip_reference_m_s(20.0, 0.5);
        assert_eq!(v_ref, 400.25f64.sqrt());
        assert_eq!(slip(18.0 / 0.3, 0.3, 20.0, v_ref), (18.0 / 0.3 * 0.3 - 20.0) / v_ref);
        assert!(slip(18.0 / 0.3, 0.3, 20.0, v_ref) < 0.0);
        // At standstill the floor keeps it finite.
        assert_eq!(slip_reference_m_s(0.0, 0.5), 0.5);
    }
}
