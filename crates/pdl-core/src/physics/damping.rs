//! What damps the valve core: the fluid it moves through (docs/model.md §2.2).
//!
//! Three terms, all proportional to the fluid's dynamic viscosity `μ(T)`:
//! - **guide shear**: Couette flow in the radial clearance `c` of the armature (diameter `D`,
//!   length `L`) in its sleeve, `μ π D L / c`;
//! - **displacement**: the armature's solid cross-section `A_a = π (D² − d_b²)/4` pumps fluid
//!   from one end of the sleeve to the other, through the clearance annulus
//!   (`π D c³ / (12 μ L)`, Poiseuille) and the balance bore (`π d_b⁴ / (128 μ L)`) in parallel,
//!   `A_a² / (G_annulus + G_bore)`;
//! - **seat squeeze film**: the ball approaching its cone squeezes the film on the contact circle
//!   `r_c = R_v cos φ` (where `A_s = π r_c²`). Reynolds' line-contact solution (cylinder of radius
//!   `R_v` on a plane, normal gap `h = x sin φ`) integrated round the circle and projected on the
//!   axis gives `B_sq = 6√2 π² μ r_c R_v^{3/2} sin^{1/2}φ / (x + x_r)^{3/2}`, with the surfaces'
//!   roughness `h_r` keeping the gap finite at contact (`x_r = h_r / sin φ`).
//!
//! Plus any damping that is not the fluid's (`valve.b`: eddy currents, seals).

use crate::lanes::{Lanes, Real};
use crate::params::{FluidParams, SeatFilm, ValveParams};
use crate::physics::fluid::dynamic_viscosity_pa_s;

/// The core's viscous damping coefficient, with every constant computed once; `R` is `f64` or
/// [`Lanes`] of several trajectories' ([`CoreDamping::lanes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoreDamping<R = f64> {
    /// The part that does not depend on position (N·s/m): guide shear, displacement, `valve.b`.
    pub constant_n_s_m: R,
    /// `μ · 6√2 π² r_c R_v^{3/2} sin^{1/2}φ` (N·s·m^{1/2}); 0 without a squeeze film.
    squeeze_coef: R,
    /// Roughness offset `x_r = h_r / sin φ` of the squeeze film (m).
    x_rough_m: R,
}

impl CoreDamping {
    /// The damping of a valve in `fluid` at the fluid's temperature.
    pub fn new(v: &ValveParams, fluid: &FluidParams) -> Self {
        use std::f64::consts::PI;
        let mu = dynamic_viscosity_pa_s(fluid);
        let (d, len, c, d_b) = (v.armature_d, v.armature_len, v.guide_gap, v.balance_bore_d);
        let shear = PI * d * len / c;
        let solid_area = 0.25 * PI * (d * d - d_b * d_b);
        // Conductances per unit viscosity (m³/(Pa·s) · Pa·s = m³): annulus and bore in parallel.
        let passage = PI * d * c * c * c / (12.0 * len) + PI * d_b.powi(4) / (128.0 * len);
        let displacement = solid_area * solid_area / passage;
        let phi = v.phi_deg.to_radians();
        let squeeze_coef = match v.seat_film {
            SeatFilm::Squeeze => {
                let r_c = v.rv * phi.cos();
                mu * 6.0 * 2f64.sqrt() * PI * PI * r_c * v.rv.powf(1.5) * phi.sin().sqrt()
            }
            SeatFilm::None => 0.0,
        };
        CoreDamping {
            constant_n_s_m: v.b + mu * (shear + displacement),
            squeeze_coef,
            x_rough_m: v.seat_roughness / phi.sin(),
        }
    }
}

impl<const L: usize> CoreDamping<Lanes<L>> {
    /// The damping of `L` trajectories, one per lane.
    pub fn lanes(each: [&CoreDamping; L]) -> Self {
        CoreDamping {
            constant_n_s_m: Lanes::from_fn(|l| each[l].constant_n_s_m),
            squeeze_coef: Lanes::from_fn(|l| each[l].squeeze_coef),
            x_rough_m: Lanes::from_fn(|l| each[l].x_rough_m),
        }
    }
}

impl<R: Real> CoreDamping<R> {
    /// Damping coefficient `B(x)` (N·s/m) at core position `x` (m) and its slope `dB/dx`
    /// (N·s/m²). Below the seat (penalty contact) the film stays at its contact value.
    #[inline(always)]
    pub fn coefficient(&self, x: R) -> (R, R) {
        let zero = R::splat(0.0);
        let no_film = self.squeeze_coef.eq(zero);
        if R::all(no_film) {
            return (self.constant_n_s_m, zero);
        }
        let gap = x.max(zero) + self.x_rough_m;
        let squeeze = self.squeeze_coef / (gap * gap.sqrt());
        let slope = R::select(x.gt(zero), squeeze * (-1.5) / gap, zero);
        (
            R::select(no_film, self.constant_n_s_m, self.constant_n_s_m + squeeze),
            R::select(no_film, zero, slope),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terms_match_a_hand_calculation() {
        let v = ValveParams::default();
        let f = FluidParams::default();
        let mu = dynamic_viscosity_pa_s(&f);
        let pi = std::f64::consts::PI;
        let (d, len, c, d_b) = (v.armature_d, v.armature_len, v.guide_gap, v.balance_bore_d);
        let a = pi / 4.0 * (d * d - d_b * d_b);
        let g = pi * d * c.powi(3) / (12.0 * mu * len) + pi * d_b.powi(4) / (128.0 * mu * len);
        let expect = v.b + mu * pi * d * len / c + a * a / g;
        let damping = CoreDamping::new(&v, &f);
        assert!((damping.constant_n_s_m - expect).abs() < 1e-12 * expect);
        // The film at contact, by hand: 6√2 π² μ r_c R_v^{3/2} sin^{1/2}φ / (h_r / sin φ)^{3/2}.
        let phi = v.phi_deg.to_radians();
        let film = 6.0 * 2f64.sqrt() * pi * pi * mu * v.rv * phi.cos() * v.rv.powf(1.5) * phi.sin().sqrt()
            / (v.seat_roughness / phi.sin()).powf(1.5);
        let (near, _) = damping.coefficient(0.0);
        assert!((near - expect - film).abs() < 1e-9 * near, "{near} {expect} {film}");
        // With the defaults (a 2.5 mm balance bore) the guide gives 0.087 N·s/m and the film
        // 3.8 N·s/m more at contact; at the open stop the film adds 0.003, 3 % of the guide's.
        assert!(
            (expect - 0.087).abs() < 0.001 && (film - 3.82).abs() < 0.01,
            "{expect} {film}"
        );
        let (far, _) = damping.coefficient(v.xm);
        assert!(far - expect < 0.05 * expect, "{far} {expect}");
        // With the 1.2 mm bore of the flat valve the guide gives 1.53, the old `B = 1.5`.
        let narrow = CoreDamping::new(
            &ValveParams {
                balance_bore_d: 1.2e-3,
                ..v.clone()
            },
            &f,
        );
        assert!((narrow.constant_n_s_m - 1.53).abs() < 0.01, "{}", narrow.constant_n_s_m);
    }

    #[test]
    fn the_film_slope_is_its_derivative_and_it_scales_with_viscosity() {
        let v = ValveParams::default();
        let damping = CoreDamping::new(&v, &FluidParams::default());
        for x in [1e-7, 1e-6, 1e-5, 1e-4] {
            let h = 1e-4 * x;
            let fd = (damping.coefficient(x + h).0 - damping.coefficient(x - h).0) / (2.0 * h);
            let (_, slope) = damping.coefficient(x);
            assert!((fd - slope).abs() < 1e-6 * slope.abs(), "{x}: {fd} {slope}");
            assert!(slope < 0.0, "the film weakens as the gap opens");
        }
        let cold = FluidParams {
            temp_c: -20.0,
            ..FluidParams::default()
        };
        let ratio = CoreDamping::new(&v, &cold).coefficient(1e-5).0 / damping.coefficient(1e-5).0;
        let nu_ratio = crate::physics::fluid::kinematic_viscosity_m2_s(&cold)
            / crate::physics::fluid::kinematic_viscosity_m2_s(&FluidParams::default());
        // With valve.b = 0 every term is the fluid's, so B scales exactly as ν.
        assert_eq!(v.b, 0.0);
        assert!((ratio - nu_ratio).abs() < 1e-9 * nu_ratio, "{ratio} {nu_ratio}");
        let none = CoreDamping::new(
            &ValveParams {
                seat_film: SeatFilm::None,
                ..v
            },
            &FluidParams::default(),
        );
        assert_eq!(none.coefficient(0.0), (none.constant_n_s_m, 0.0));
    }
}
