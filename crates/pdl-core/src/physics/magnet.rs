//! Solenoid magnet force on the valve core (paper eq 3-5).

use crate::lanes::{Lanes, Real};
use crate::params::{MagnetLaw, ValveParams};

/// Magnet force law, closing the valve (acts in −x); `R` is `f64` or [`Lanes`] of several
/// trajectories' magnets of one law ([`Magnet::lanes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Magnet<R = f64> {
    law: MagnetLaw,
    /// `K_i` (N/A).
    ki: R,
    /// `K_xv` (N/m), linear law only.
    kxv: R,
    /// `l_0` (m), reluctance law only.
    l0: R,
    /// Saturation knee `I_k` (A) and span `I_w` (A).
    sat_knee_a: R,
    sat_span_a: R,
}

impl<const L: usize> Magnet<Lanes<L>> {
    /// The magnets of `L` trajectories, one per lane; `None` unless they share a law.
    pub fn lanes(each: [&Magnet; L]) -> Option<Self> {
        let law = each[0].law;
        each.iter().all(|m| m.law == law).then(|| Magnet {
            law,
            ki: Lanes::from_fn(|l| each[l].ki),
            kxv: Lanes::from_fn(|l| each[l].kxv),
            l0: Lanes::from_fn(|l| each[l].l0),
            sat_knee_a: Lanes::from_fn(|l| each[l].sat_knee_a),
            sat_span_a: Lanes::from_fn(|l| each[l].sat_span_a),
        })
    }
}

/// Magnet force and its partial derivatives at one operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagnetForce<R = f64> {
    /// Force magnitude `F_e` (N), closing.
    pub force_n: R,
    /// `∂F_e/∂x` (N/m).
    pub d_dx: R,
    /// `∂F_e/∂I` (N/A).
    pub d_di: R,
}

impl Magnet {
    /// The magnet of a valve parameter set.
    pub fn new(p: &ValveParams) -> Self {
        Magnet {
            law: p.magnet,
            ki: p.ki,
            kxv: p.kxv,
            l0: p.l0,
            sat_knee_a: p.sat_current_a,
            sat_span_a: p.sat_span_a,
        }
    }

    /// Whether `current_a` (A) is beyond the linear range (the saturation is an estimate there).
    pub fn saturates(&self, current_a: f64) -> bool {
        current_a.abs() > self.sat_knee_a
    }
}

impl<R: Real> Magnet<R> {
    /// The current the flux follows (A) and its derivative in `I` (-): `I` itself up to the knee
    /// `I_k`, then `I_k + I_w tanh((I − I_k)/I_w)` (odd in `I`), tangent to the line at the knee
    /// and bounded by `I_k + I_w`: the iron saturates (docs/model.md §2, "Saturation").
    #[inline(always)]
    pub fn effective_current(&self, current_a: R) -> (R, R) {
        let over = current_a.abs() - self.sat_knee_a;
        let linear = over.le(R::splat(0.0));
        let one = R::splat(1.0);
        if R::all(linear) {
            return (current_a, one);
        }
        let th = (over / self.sat_span_a).map(f64::tanh);
        let magnitude = self.sat_knee_a + self.sat_span_a * th;
        // `copysign` for a positive magnitude (a current beyond the knee is not ±0).
        let saturated = R::select(current_a.lt(R::splat(0.0)), -magnitude, magnitude);
        (
            R::select(linear, current_a, saturated),
            R::select(linear, one, one - th * th),
        )
    }

    /// Force at coil current `current_a` (A) and core position `x_m` (m).
    #[inline(always)]
    pub fn force(&self, current_a: R, x_m: R) -> MagnetForce<R> {
        let (current_a, slope) = self.effective_current(current_a);
        match self.law {
            MagnetLaw::Linear => MagnetForce {
                force_n: self.ki * current_a + self.kxv * x_m,
                d_dx: self.kxv,
                d_di: self.ki * slope,
            },
            MagnetLaw::Reluctance => {
                // F = K_i I (l0/(l0+x))²: the air gap grows with x, so the force falls.
                let r = self.l0 / (self.l0 + x_m);
                let r2 = r * r;
                MagnetForce {
                    force_n: self.ki * current_a * r2,
                    d_dx: self.ki * (-2.0) * current_a * r2 / (self.l0 + x_m),
                    d_di: self.ki * r2 * slope,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_force_saturates_above_the_knee_and_is_linear_below_it() {
        let p = ValveParams::default();
        let m = Magnet::new(&p);
        // Below the knee, exactly K_i I (bit for bit: the default runs do not move).
        assert_eq!(m.force(0.16, 0.0).force_n, 13.15 * 0.16);
        assert_eq!(m.force(0.5, 0.0).force_n, 13.15 * 0.5);
        // Above it, less than the line, rising, and bounded by K_i (I_k + I_w).
        let (f1, f2, f20) = (m.force(1.0, 0.0), m.force(2.0, 0.0), m.force(20.0, 0.0));
        assert!(f1.force_n < 13.15 * 1.0 && f2.force_n > f1.force_n, "{f1:?} {f2:?}");
        assert!(f20.force_n <= 13.15 * 1.0 + 1e-9 && f20.force_n > 13.15 * 0.999);
        // Tangent at the knee, the slope falling above it.
        let h = 1e-7;
        let d = (m.force(0.5 + h, 0.0).force_n - m.force(0.5, 0.0).force_n) / h;
        assert!((d / 13.15 - 1.0).abs() < 1e-5, "{d}");
        assert!((f1.d_di - (m.force(1.0 + h, 0.0).force_n - f1.force_n) / h).abs() < 1e-4 * f1.d_di);
        assert!(f2.d_di < f1.d_di && f1.d_di < 13.15);
    }

    #[test]
    fn linear_law_matches_hand_value_and_reluctance_falls_with_gap() {
        let p = ValveParams::default();
        let f = Magnet::new(&p).force(0.14, 0.0);
        assert!((f.force_n - 13.15 * 0.14).abs() < 1e-12);
        let rel = Magnet::new(&ValveParams {
            magnet: MagnetLaw::Reluctance,
            ..p
        });
        let at_seat = rel.force(0.14, 0.0);
        let open = rel.force(0.14, 0.3e-3);
        assert!(
            (at_seat.force_n - f.force_n).abs() < 1e-12,
            "both laws agree at the seat"
        );
        assert!(open.force_n < at_seat.force_n, "opening the gap weakens the magnet");
        let h = 1e-9;
        let fd = (rel.force(0.14, 0.1e-3 + h).force_n - rel.force(0.14, 0.1e-3 - h).force_n) / (2.0 * h);
        assert!((fd - rel.force(0.14, 0.1e-3).d_dx).abs() < 1e-6 * fd.abs());
    }
}
