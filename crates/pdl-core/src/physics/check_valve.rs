//! The check valve in parallel with the inlet valve (docs/model.md §2.3): a spring-loaded ball
//! that lets the wheel cylinder back to the master cylinder once `p_w` exceeds `p_m` by its
//! cracking pressure, so a pedal release is not trapped behind an energised inlet.

use crate::lanes::{Lanes, Real};
use crate::params::{CheckValveModel, CheckValveParams, FluidParams, ValveParams};
use crate::physics::caliper::PvCurve;
use crate::physics::orifice::Orifice;

/// The check valve, with its constants computed once; `R` is `f64` or [`Lanes`] of several
/// trajectories' ([`CheckValve::lanes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckValve<R = f64> {
    orifice: Orifice<R>,
    /// Fully open area (m²); 0 when none is fitted.
    area_m2: R,
    crack_pa: R,
    band_pa: R,
}

/// Flow back to the master cylinder and its slope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckFlow<R = f64> {
    /// Flow from the wheel cylinder to the master cylinder (m³/s, ≥ 0).
    pub q: R,
    /// `∂q/∂(p_w − p_m)` (m³/(s·Pa)).
    pub q_dp: R,
}

impl<const L: usize> CheckValve<Lanes<L>> {
    /// The check valves of `L` trajectories, one per lane.
    pub fn lanes(each: [&CheckValve; L]) -> Self {
        CheckValve {
            orifice: Orifice::lanes(each.map(|c| &c.orifice)),
            area_m2: Lanes::from_fn(|l| each[l].area_m2),
            crack_pa: Lanes::from_fn(|l| each[l].crack_pa),
            band_pa: Lanes::from_fn(|l| each[l].band_pa),
        }
    }
}

impl CheckValve {
    /// The check valve of a parameter set (the inlet's orifice transition and the fluid).
    pub fn new(cv: &CheckValveParams, valve: &ValveParams, fluid: &FluidParams) -> Self {
        CheckValve {
            orifice: Orifice::with(cv.cd, valve.re_cr, valve.p_cr_floor, fluid),
            area_m2: match cv.model {
                CheckValveModel::Fitted => 0.25 * std::f64::consts::PI * cv.d_bore * cv.d_bore,
                CheckValveModel::None => 0.0,
            },
            crack_pa: cv.crack_pa,
            band_pa: cv.band_pa,
        }
    }

    /// The cracking pressure `p_c` (Pa): the ball lifts once `p_w − p_m` exceeds it.
    pub fn crack_pa(&self) -> f64 {
        self.crack_pa
    }

    /// Whether one is fitted.
    pub fn fitted(&self) -> bool {
        self.area_m2 > 0.0
    }

    /// Whether a ball at back-pressure `dp_back_pa = p_w − p_m` (Pa) is off its seat: the mode a
    /// run starts in.
    pub fn opens_at(&self, dp_back_pa: f64) -> bool {
        self.fitted() && dp_back_pa > self.crack_pa
    }

    /// The guard of the ball's state (m³), for a wheel volume `vw_m3` behind `caliper` at inlet
    /// pressure `pm_pa`: the volume at which `p_w − p_m` is the cracking pressure less the present
    /// one while shut (it cracks when that turns negative), the other way round while open; +∞
    /// when none is fitted. A volume, so its resolution is the caliper's volume scale.
    pub fn guard_m3(&self, open: bool, vw_m3: f64, caliper: &PvCurve, pm_pa: f64) -> f64 {
        if !self.fitted() {
            return f64::INFINITY;
        }
        let v_crack = caliper.volume_at(pm_pa + self.crack_pa);
        if open { vw_m3 - v_crack } else { v_crack - vw_m3 }
    }
}

impl<R: Real> CheckValve<R> {
    /// Flow at `dp_back_pa = p_w − p_m` (Pa) with the ball off its seat where `open` (a mode of
    /// the system, switched by a located event at the cracking pressure, so no step straddles
    /// it). The ball's opening area rises from 0 at the cracking pressure to the bore's over
    /// `band_pa` as a smoothstep `u² (3 − 2u)`.
    #[inline(always)]
    pub fn flow(&self, open: R::Mask, dp_back_pa: R) -> CheckFlow<R> {
        let zero = R::splat(0.0);
        let u = (dp_back_pa - self.crack_pa) / self.band_pa;
        let shut = !open | self.area_m2.eq(zero) | u.le(zero);
        if R::all(shut) {
            return CheckFlow { q: zero, q_dp: zero };
        }
        let one = R::splat(1.0);
        let full = u.ge(one);
        let s = R::select(full, one, u * u * (R::splat(3.0) - u * 2.0));
        let s_u = R::select(full, zero, u * 6.0 * (one - u));
        let area = self.area_m2 * s;
        let of = self.orifice.flow_with_derivatives(area, dp_back_pa);
        CheckFlow {
            q: R::select(shut, zero, of.q),
            q_dp: R::select(shut, zero, of.q_dp + of.q_a * self.area_m2 * s_u / self.band_pa),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn valve() -> CheckValve {
        CheckValve::new(
            &CheckValveParams::default(),
            &ValveParams::default(),
            &FluidParams::default(),
        )
    }

    #[test]
    fn shut_below_cracking_open_above_and_the_slope_is_the_derivative() {
        let cv = valve();
        for dp in [-3e6, 0.0, 1.9e4, 2e4] {
            assert_eq!(cv.flow(true, dp).q, 0.0, "{dp}");
        }
        // Fully open at 1 MPa back-pressure: the orifice law on the 0.8 mm bore, by hand.
        let area = 0.25 * std::f64::consts::PI * 0.8e-3 * 0.8e-3;
        let hand = 0.62 * area * (2.0 * 1e6 / 1040.0f64).sqrt();
        assert!(
            (cv.flow(true, 1e6).q - hand).abs() < 1e-4 * hand,
            "{} {hand}",
            cv.flow(true, 1e6).q
        );
        for dp in [2.5e4, 4e4, 6e4, 6.9e4, 1e5, 5e5] {
            let h = 1.0;
            let fd = (cv.flow(true, dp + h).q - cv.flow(true, dp - h).q) / (2.0 * h);
            assert!(
                (fd - cv.flow(true, dp).q_dp).abs() < 1e-5 * fd.abs(),
                "{dp}: {fd} {}",
                cv.flow(true, dp).q_dp
            );
            assert!(cv.flow(true, dp).q > 0.0 && cv.flow(true, dp).q_dp > 0.0);
        }
        let none = CheckValve::new(
            &CheckValveParams {
                model: CheckValveModel::None,
                ..CheckValveParams::default()
            },
            &ValveParams::default(),
            &FluidParams::default(),
        );
        assert_eq!(none.flow(true, 1e6).q, 0.0);
        assert!(!none.opens_at(1e6) && cv.opens_at(2.1e4) && !cv.opens_at(1.9e4));
        assert_eq!(cv.flow(false, 1e6).q, 0.0, "a shut ball passes nothing");
        // Its guard: positive while the wheel is below p_m + p_c and the ball shut, negative
        // once above; the open ball's is the opposite; none fitted, never.
        let caliper = PvCurve::new(&crate::params::CaliperParams::default());
        let (pm, v_at) = (1e6, |p: f64| caliper.volume_at(p));
        assert!(cv.guard_m3(false, v_at(pm + 1.9e4), &caliper, pm) > 0.0);
        assert!(cv.guard_m3(false, v_at(pm + 2.1e4), &caliper, pm) < 0.0);
        assert!(cv.guard_m3(true, v_at(pm + 2.1e4), &caliper, pm) > 0.0);
        assert_eq!(none.guard_m3(false, v_at(pm + 1e6), &caliper, pm), f64::INFINITY);
    }
}
