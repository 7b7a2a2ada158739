//! Solenoid magnet force on the valve core (paper eq 3-5).

use crate::params::{MagnetLaw, ValveParams};

/// Magnet force law, closing the valve (acts in −x).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Magnet {
    law: MagnetLaw,
    /// `K_i` (N/A).
    ki: f64,
    /// `K_xv` (N/m), linear law only.
    kxv: f64,
    /// `l_0` (m), reluctance law only.
    l0: f64,
}

/// Magnet force and its partial derivatives at one operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagnetForce {
    /// Force magnitude `F_e` (N), closing.
    pub force_n: f64,
    /// `∂F_e/∂x` (N/m).
    pub d_dx: f64,
    /// `∂F_e/∂I` (N/A).
    pub d_di: f64,
}

impl Magnet {
    /// The magnet of a valve parameter set.
    pub fn new(p: &ValveParams) -> Self {
        Magnet {
            law: p.magnet,
            ki: p.ki,
            kxv: p.kxv,
            l0: p.l0,
        }
    }

    /// Force at coil current `current_a` (A) and core position `x_m` (m).
    #[inline]
    pub fn force(&self, current_a: f64, x_m: f64) -> MagnetForce {
        match self.law {
            MagnetLaw::Linear => MagnetForce {
                force_n: self.ki * current_a + self.kxv * x_m,
                d_dx: self.kxv,
                d_di: self.ki,
            },
            MagnetLaw::Reluctance => {
                // F = K_i I (l0/(l0+x))²: the air gap grows with x, so the force falls.
                let r = self.l0 / (self.l0 + x_m);
                let r2 = r * r;
                MagnetForce {
                    force_n: self.ki * current_a * r2,
                    d_dx: -2.0 * self.ki * current_a * r2 / (self.l0 + x_m),
                    d_di: self.ki * r2,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
