//! Geometry of the inlet valve's ball-on-cone seat (paper eq 9, 19) and the static PDL law (eq 12).

use crate::params::ValveParams;

/// Derived geometry of the seat, computed once per parameter set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeatGeometry {
    /// Pressure area `A_s = π R_v² cos²φ` (m²), eq 9.
    pub pressure_area_m2: f64,
    /// Slope of the flow area `dA_j/dx = (π d_m/R_v)·sqrt(R_v² − d_m²/4)` (m), eq 19.
    pub flow_area_slope_m: f64,
    /// Bore area `π d_1²/4` (m²): the flow area cannot exceed it.
    pub bore_area_m2: f64,
    /// Opening at which the flow area reaches the bore area (m).
    pub x_cap_m: f64,
    /// `cos φ` of the half cone angle (-).
    pub cos_phi: f64,
}

impl SeatGeometry {
    /// The geometry of a valve parameter set.
    pub fn new(p: &ValveParams) -> Self {
        let phi = p.phi_deg.to_radians();
        let cos_phi = phi.cos();
        let d_m = 0.5 * (p.d1 + p.d2);
        let pressure_area_m2 = std::f64::consts::PI * p.rv * p.rv * cos_phi * cos_phi;
        let flow_area_slope_m = std::f64::consts::PI * d_m / p.rv * (p.rv * p.rv - 0.25 * d_m * d_m).sqrt();
        let bore_area_m2 = 0.25 * std::f64::consts::PI * p.d1 * p.d1;
        SeatGeometry {
            pressure_area_m2,
            flow_area_slope_m,
            bore_area_m2,
            x_cap_m: bore_area_m2 / flow_area_slope_m,
            cos_phi,
        }
    }
}

/// The static law of eq 12 as the three numbers it is made of, `Δp_lim = (K_i I − F_0) / A_s`
/// (both magnet laws give `K_i I` at the seat): a valve's own, or the ECU's belief of it
/// (`ecu.*`, docs/model.md §10.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticLaw {
    /// Current-force coefficient `K_i` (N/A).
    pub ki_n_per_a: f64,
    /// Spring force at the seat `F_0 = k_s (x_0 + x_m)` (N).
    pub spring_preload_n: f64,
    /// Pressure area `A_s` (m²).
    pub pressure_area_m2: f64,
}

impl StaticLaw {
    /// The law of the valve `p`.
    pub fn of_valve(p: &ValveParams) -> Self {
        StaticLaw {
            ki_n_per_a: p.ki,
            spring_preload_n: p.ks * (p.x0 + p.xm),
            pressure_area_m2: SeatGeometry::new(p).pressure_area_m2,
        }
    }

    /// The limited `Δp` (Pa) at coil current `current_a` (A); negative: the valve cannot close.
    #[inline]
    pub fn dp_limit_pa(&self, current_a: f64) -> f64 {
        (self.ki_n_per_a * current_a - self.spring_preload_n) / self.pressure_area_m2
    }

    /// The current (A) that limits `Δp` to `dp_pa` (Pa), the inverse law.
    #[inline]
    pub fn current_for_pa(&self, dp_pa: f64) -> f64 {
        (self.pressure_area_m2 * dp_pa + self.spring_preload_n) / self.ki_n_per_a
    }
}

/// The static pressure-difference limit of eq 12 (Pa) at current `current_a` (A):
/// the `Δp` at which the seated core is in critical balance (seat force 0),
/// `Δp_lim = (F_e(I, 0) − k_s (x_0 + x_m)) / A_s`. Negative means the valve cannot close.
pub fn static_dp_limit_pa(p: &ValveParams, current_a: f64) -> f64 {
    let g = SeatGeometry::new(p);
    let magnet = crate::physics::magnet::Magnet::new(p).force(current_a, 0.0).force_n;
    (magnet - p.ks * (p.x0 + p.xm)) / g.pressure_area_m2
}

/// The inverse of [`static_dp_limit_pa`]: the current (A) that limits `Δp` to `dp_pa` (Pa),
/// for the linear magnet law (`K_xv` does not act at the seat).
pub fn current_for_dp_limit_a(p: &ValveParams, dp_pa: f64) -> f64 {
    StaticLaw::of_valve(p).current_for_pa(dp_pa)
}

/// The smallest `Δp` (Pa) the valve limits stably: below it the magnet's negative stiffness at
/// the law's current exceeds the spring's and the steady flow force's stiffness at the seat,
/// `k_s + 2 C_d² cos φ (dA_j/dx) Δp + ∂F_e/∂x (I(Δp), 0) > 0`, so a core that lifts off snaps
/// open instead of throttling (docs/model.md §2). 0 when every `Δp` is stable;
/// `f64::INFINITY` when none is.
pub fn min_stable_dp_pa(p: &ValveParams) -> f64 {
    let g = SeatGeometry::new(p);
    let flow_stiffness_per_pa = 2.0 * p.cd * p.cd * g.cos_phi * g.flow_area_slope_m;
    let magnet = crate::physics::magnet::Magnet::new(p);
    // ∂F_e/∂x at the seat is linear in I, and I(Δp) is linear in Δp: the margin is linear in Δp.
    let margin = |dp: f64| p.ks + flow_stiffness_per_pa * dp + magnet.force(current_for_dp_limit_a(p, dp), 0.0).d_dx;
    let (at0, at1) = (margin(0.0), margin(1e6));
    if at0 > 0.0 {
        0.0
    } else if at1 <= at0 {
        f64::INFINITY
    } else {
        -at0 / (at1 - at0) * 1e6
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry_matches_model_md() {
        let g = SeatGeometry::new(&ValveParams::default());
        // docs/model.md §2: A_s = 0.5875 mm², cap reached at x ≈ 0.14 mm.
        assert!(
            (g.pressure_area_m2 * 1e6 - 0.5875).abs() < 5e-4,
            "{}",
            g.pressure_area_m2 * 1e6
        );
        assert!((g.x_cap_m * 1e3 - 0.14).abs() < 0.005, "{}", g.x_cap_m * 1e3);
    }

    #[test]
    fn the_reluctance_magnet_limits_stably_only_above_a_hand_calculated_dp() {
        let p = ValveParams {
            magnet: crate::params::MagnetLaw::Reluctance,
            ..ValveParams::default()
        };
        // (2 F_s0 / l0 − k_s) / (2 C_d² cos φ a − 2 A_s / l0) with the defaults: 0.343 MPa.
        let g = SeatGeometry::new(&p);
        let f_s0 = p.ks * (p.x0 + p.xm);
        let c_f = 2.0 * p.cd * p.cd * g.cos_phi * g.flow_area_slope_m;
        let hand = (2.0 * f_s0 / p.l0 - p.ks) / (c_f - 2.0 * g.pressure_area_m2 / p.l0);
        assert!(
            (min_stable_dp_pa(&p) - hand).abs() < 1e-6 * hand,
            "{} {hand}",
            min_stable_dp_pa(&p)
        );
        assert!((hand * 1e-6 - 0.343).abs() < 0.005, "{hand}");
        let linear = ValveParams {
            magnet: crate::params::MagnetLaw::Linear,
            ..p
        };
        assert_eq!(min_stable_dp_pa(&linear), 0.0, "a flat magnet is stable at every Δp");
    }

    #[test]
    fn static_law_reproduces_paper_points_and_inverts() {
        let p = ValveParams::default();
        for (i_ma, dp_mpa) in [(130.0, 0.94), (140.0, 1.17), (190.0, 2.29)] {
            let dp = static_dp_limit_pa(&p, i_ma * 1e-3) * 1e-6;
            assert!((dp - dp_mpa).abs() < 0.01, "{i_ma} mA: {dp} MPa");
            let back = current_for_dp_limit_a(&p, dp * 1e6) * 1e3;
            assert!((back - i_ma).abs() < 1e-9);
        }
        // Slope 22.38 MPa/A and offset −1.968 MPa (docs/model.md §2), linear up to the knee.
        let slope = (static_dp_limit_pa(&p, 0.5) - static_dp_limit_pa(&p, 0.0)) * 2e-6;
        assert!((slope - 22.38).abs() < 0.02, "{slope}");
        assert!((static_dp_limit_pa(&p, 0.0) * 1e-6 + 1.968).abs() < 0.002);
    }

    #[test]
    fn the_static_law_by_its_three_numbers_is_the_valves_to_the_bit_and_inverts() {
        for magnet in [crate::params::MagnetLaw::Linear, crate::params::MagnetLaw::Reluctance] {
            let p = ValveParams {
                magnet,
                ..ValveParams::default()
            };
            let law = StaticLaw::of_valve(&p);
            for i_ma in [0.0, 130.0, 161.3, 190.0, 500.0] {
                let i = i_ma * 1e-3;
                assert_eq!(law.dp_limit_pa(i), static_dp_limit_pa(&p, i), "{magnet:?} {i_ma} mA");
                assert!((law.current_for_pa(law.dp_limit_pa(i)) - i).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn the_default_ecu_is_calibrated_to_the_default_valve_and_its_own_paths_move_only_it() {
        use crate::params::{EcuModel, EcuParams, Params};
        let v = ValveParams::default();
        assert_eq!(EcuParams::default().valve(&v), v);
        let mut p = Params::default();
        p.valve.ki *= 0.97;
        assert_eq!(p.ecu.valve(&p.valve).ki, v.ki, "the plant moved, the ECU did not");
        p.ecu.model = EcuModel::Plant;
        assert_eq!(p.ecu.valve(&p.valve).ki, p.valve.ki, "the oracle reads the plant");
        p.ecu.ki = -1.0;
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("ecu.ki"), "{e}");
    }
}
