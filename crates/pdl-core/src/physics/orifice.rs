//! Orifice flow with a laminar transition (paper eq 23, regularised as Simscape and Modelica do).
//!
//! Turbulent law: `q = C_d A sqrt(2|Δp|/ρ) sign(Δp)`, whose slope is infinite at `Δp = 0`.
//! Regularised: `q = C_d A sqrt(2/ρ) Δp / (Δp² + p_cr²)^(1/4)` with the transition pressure
//! `p_cr = (ρ/2)(Re_cr ν/(C_d D_h))²`, `D_h = sqrt(4A/π)`, smoothly floored:
//! `p_cr² = (c/A)² + p_floor²`, `c = (ρ/2)(Re_cr ν/C_d)² π/4`.
//!
//! Multiplying through by `A^(1/2)` gives the form evaluated here, finite down to `A = 0`:
//! `q = K Δp A^(3/2) T^(-1/4)`, `T = A²(Δp² + p_floor²) + c²`, `K = C_d sqrt(2/ρ)`.
//! For a closing gap (`c/A ≫ Δp`) it is laminar, `q ∝ A^(3/2) Δp`; for `Δp ≫ p_cr` it is the
//! turbulent law.

use crate::lanes::{Lanes, Real};
use crate::params::{FluidParams, ValveParams};

/// Orifice constants, computed once per parameter set; `R` is `f64`, or [`Lanes`] of several
/// trajectories' orifices ([`Orifice::lanes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orifice<R = f64> {
    /// `K = C_d sqrt(2/ρ)` (m^1.5/kg^0.5).
    k: R,
    /// `c²` of the laminar transition (Pa² m⁴).
    c2: R,
    /// `p_floor²` (Pa²).
    floor2: R,
}

/// Flow and its first and second partial derivatives in area `A` and pressure drop `Δp`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OrificeFlow<R = f64> {
    /// Volume flow `q` (m³/s), positive from inlet to outlet.
    pub q: R,
    /// `∂q/∂A` (m/s).
    pub q_a: R,
    /// `∂q/∂Δp` (m³/(s·Pa)).
    pub q_dp: R,
    /// `∂²q/∂A²`.
    pub q_aa: R,
    /// `∂²q/∂A∂Δp`.
    pub q_adp: R,
    /// `∂²q/∂Δp²`.
    pub q_dpdp: R,
}

impl<const L: usize> Orifice<Lanes<L>> {
    /// The orifices of `L` trajectories, one per lane.
    pub fn lanes(each: [&Orifice; L]) -> Self {
        Orifice {
            k: Lanes::from_fn(|l| each[l].k),
            c2: Lanes::from_fn(|l| each[l].c2),
            floor2: Lanes::from_fn(|l| each[l].floor2),
        }
    }
}

impl Orifice {
    /// The inlet valve's orifice.
    pub fn new(valve: &ValveParams, fluid: &FluidParams) -> Self {
        Self::with(valve.cd, valve.re_cr, valve.p_cr_floor, fluid)
    }

    /// An orifice of discharge coefficient `cd`, transition Reynolds number `re_cr` and transition
    /// pressure floor `p_cr_floor` (Pa) in `fluid`.
    pub fn with(cd: f64, re_cr: f64, p_cr_floor: f64, fluid: &FluidParams) -> Self {
        let k = cd * (2.0 / fluid.rho).sqrt();
        let re_nu_cd = re_cr * crate::physics::fluid::kinematic_viscosity_m2_s(fluid) / cd;
        let c = 0.5 * fluid.rho * re_nu_cd * re_nu_cd * std::f64::consts::FRAC_PI_4;
        Orifice {
            k,
            c2: c * c,
            floor2: p_cr_floor * p_cr_floor,
        }
    }

    /// The transition pressure `p_cr` (Pa) at area `area_m2`.
    pub fn p_cr_pa(&self, area_m2: f64) -> f64 {
        (self.c2 / (area_m2 * area_m2) + self.floor2).sqrt()
    }

    /// Flow only (m³/s) through `area_m2` (m², ≥ 0) at pressure drop `dp_pa` (Pa).
    #[inline]
    pub fn flow(&self, area_m2: f64, dp_pa: f64) -> f64 {
        if area_m2 <= 0.0 {
            return 0.0;
        }
        let t = area_m2 * area_m2 * (dp_pa * dp_pa + self.floor2) + self.c2;
        self.k * dp_pa * area_m2 * area_m2.sqrt() / t.sqrt().sqrt()
    }
}

impl<R: Real> Orifice<R> {
    /// Flow with first and second derivatives (for the Jacobian of the transient flow force);
    /// all 0 where the area is not positive.
    #[inline(always)]
    pub fn flow_with_derivatives(&self, area_m2: R, dp_pa: R) -> OrificeFlow<R> {
        let shut = area_m2.le(R::splat(0.0));
        if R::all(shut) {
            let zero = R::splat(0.0);
            return OrificeFlow {
                q: zero,
                q_a: zero,
                q_dp: zero,
                q_aa: zero,
                q_adp: zero,
                q_dpdp: zero,
            };
        }
        let (w, u, k) = (area_m2, dp_pa, self.k);
        let w2 = w * w;
        let sw = w.sqrt();
        let pp = u * u + self.floor2;
        let t = w2 * pp + self.c2;
        // One division, started alongside the two square roots instead of after them.
        let inv_t = R::splat(1.0) / t;
        let t_m14 = inv_t.sqrt().sqrt(); // T^(-1/4)
        let t_m54 = t_m14 * inv_t; // T^(-5/4)
        let t_m94 = t_m54 * inv_t; // T^(-9/4)
        let half_u2 = u * u * 0.5;
        let n1 = w2 * (half_u2 + self.floor2) + self.c2; // T − A²Δp²/2
        let n2 = t + self.c2 * 0.5;
        let w32 = w * sw;
        let flow = OrificeFlow {
            q: k * u * w32 * t_m14,
            q_dp: k * w32 * t_m54 * n1,
            q_a: k * u * sw * t_m54 * n2,
            q_dpdp: k * w32 * w2 * u * t_m94 * (w2 * 1.25 * u * u - t * 1.5),
            q_adp: k * sw * t_m94 * (t * 1.5 * n1 - w2 * 2.5 * pp * n1 + w2 * 2.0 * (half_u2 + self.floor2) * t),
            q_aa: k * u / sw * t_m94 * (t * 0.5 * n2 - w2 * 2.5 * pp * n2 + w2 * 2.0 * pp * t),
        };
        if !R::any(shut) {
            return flow;
        }
        let zero = R::splat(0.0);
        let pick = |v: R| R::select(shut, zero, v);
        OrificeFlow {
            q: pick(flow.q),
            q_a: pick(flow.q_a),
            q_dp: pick(flow.q_dp),
            q_aa: pick(flow.q_aa),
            q_adp: pick(flow.q_adp),
            q_dpdp: pick(flow.q_dpdp),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn orifice() -> Orifice {
        Orifice::new(&ValveParams::default(), &FluidParams::default())
    }

    #[test]
    fn turbulent_limit_is_the_paper_law_and_flow_is_odd_in_dp() {
        let o = orifice();
        let a = 0.25 * std::f64::consts::PI * 0.65e-3f64.powi(2);
        let dp: f64 = 1.2e6;
        let turbulent = 0.62 * a * (2.0 * dp / 1040.0).sqrt();
        let q = o.flow(a, dp);
        assert!((q / turbulent - 1.0).abs() < 1e-6, "{q} vs {turbulent}");
        assert_eq!(o.flow(a, -dp), -q);
        assert!(q > 0.0, "flow runs from high to low pressure");
        assert_eq!(o.flow(0.0, dp), 0.0);
    }

    #[test]
    fn slope_is_finite_at_zero_dp_and_laminar_near_the_seat() {
        let o = orifice();
        let a = 3e-7;
        let f = o.flow_with_derivatives(a, 0.0);
        let expected = 0.62 * (2.0f64 / 1040.0).sqrt() * a / o.p_cr_pa(a).sqrt();
        assert!((f.q_dp / expected - 1.0).abs() < 1e-12);
        // Tiny gap: q ∝ A^(3/2) (laminar), so halving A divides q by 2^1.5.
        let ratio = o.flow(2e-13, 1e3) / o.flow(1e-13, 1e3);
        assert!((ratio - 2f64.powf(1.5)).abs() < 1e-3, "{ratio}");
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let o = orifice();
        for &(a, dp) in &[(3e-7, 1.2e6), (1e-9, 5e5), (2e-11, 3e3), (3e-7, -40.0), (5e-8, 150.0)] {
            let f = o.flow_with_derivatives(a, dp);
            let (ha, hp) = (a * 1e-6, dp.abs().max(1.0) * 1e-6);
            let fa = |aa: f64| o.flow_with_derivatives(aa, dp);
            let fp = |pp: f64| o.flow_with_derivatives(a, pp);
            // Central differences carry round-off of about ε·|g|/h on top of their O(h²) error.
            let close = |x: f64, y: f64, noise: f64, what: &str| {
                let tol = 1e-5 * x.abs().max(y.abs()) + 2e-15 * noise + 1e-30;
                assert!((x - y).abs() <= tol, "{what} at ({a}, {dp}): {x} vs {y}")
            };
            let q = f.q.abs();
            close(
                f.q_a,
                (o.flow(a + ha, dp) - o.flow(a - ha, dp)) / (2.0 * ha),
                q / ha,
                "q_a",
            );
            close(
                f.q_dp,
                (o.flow(a, dp + hp) - o.flow(a, dp - hp)) / (2.0 * hp),
                q / hp,
                "q_dp",
            );
            close(
                f.q_aa,
                (fa(a + ha).q_a - fa(a - ha).q_a) / (2.0 * ha),
                f.q_a.abs() / ha,
                "q_aa",
            );
            close(
                f.q_adp,
                (fa(a + ha).q_dp - fa(a - ha).q_dp) / (2.0 * ha),
                f.q_dp.abs() / ha,
                "q_adp",
            );
            close(
                f.q_adp,
                (fp(dp + hp).q_a - fp(dp - hp).q_a) / (2.0 * hp),
                f.q_a.abs() / hp,
                "q_dpa",
            );
            close(
                f.q_dpdp,
                (fp(dp + hp).q_dp - fp(dp - hp).q_dp) / (2.0 * hp),
                f.q_dp.abs() / hp,
                "q_dpdp",
            );
        }
    }
}
