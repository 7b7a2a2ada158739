//! Wheel-cylinder pressure against the fluid volume taken in (paper eq 24-25).
//!
//! Both the paper's two-phase law and a user table are a continuous piecewise-linear curve
//! `p_w(V)`; each knot is a located event (the caliper phase change), so the integrator never
//! steps across a kink. Below the first knot and beyond the last the end slopes continue.

use crate::params::CaliperParams;

/// Largest number of knots a caliper curve may have (stack storage, no allocation).
pub const MAX_KNOTS: usize = 32;

/// A continuous, strictly increasing piecewise-linear `p_w(V)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PvCurve {
    /// Knot volumes (m³), strictly increasing, `volume[0] = 0`.
    volume: [f64; MAX_KNOTS],
    /// Knot pressures (Pa).
    pressure: [f64; MAX_KNOTS],
    /// Slope of segment `k`, from knot `k` to knot `k + 1` (Pa/m³); the last continues to +∞.
    slope: [f64; MAX_KNOTS],
    /// Number of knots.
    len: usize,
}

impl PvCurve {
    /// The caliper's curve: the table if one is given, else the two-phase law.
    ///
    /// # Panics
    /// If the table has more than [`MAX_KNOTS`] points; `Params::validate` rejects that first.
    pub fn new(p: &CaliperParams) -> Self {
        let mut curve = PvCurve {
            volume: [0.0; MAX_KNOTS],
            pressure: [0.0; MAX_KNOTS],
            slope: [0.0; MAX_KNOTS],
            len: 0,
        };
        if p.pv_table_m3_pa.is_empty() {
            // Clearance phase: p = k_wp x_c, x_c = V/A_w; then pad compression with slope E/D.
            let v_clear = p.aw * p.xwm;
            curve.push(0.0, 0.0);
            curve.push(v_clear, p.kwp * p.xwm);
            curve.slope[0] = p.kwp / p.aw;
            curve.slope[1] = p.e_over_d / p.aw;
        } else {
            assert!(
                p.pv_table_m3_pa.len() <= MAX_KNOTS,
                "caliper table longer than {MAX_KNOTS}"
            );
            for pt in &p.pv_table_m3_pa {
                curve.push(pt[0], pt[1]);
            }
            for k in 0..curve.len - 1 {
                curve.slope[k] = (curve.pressure[k + 1] - curve.pressure[k]) / (curve.volume[k + 1] - curve.volume[k]);
            }
            curve.slope[curve.len - 1] = curve.slope[curve.len - 2];
        }
        curve
    }

    fn push(&mut self, v: f64, p: f64) {
        self.volume[self.len] = v;
        self.pressure[self.len] = p;
        self.len += 1;
    }

    /// Number of segments (= knots; the last one is unbounded above).
    pub fn segments(&self) -> usize {
        self.len
    }

    /// The segment holding volume `v_m3`; volumes below 0 belong to segment 0.
    pub fn segment_of(&self, v_m3: f64) -> usize {
        (1..self.len).rev().find(|&k| v_m3 >= self.volume[k]).unwrap_or(0)
    }

    /// Volume bounds `(low, high)` of segment `seg` (m³); ±∞ at the ends.
    #[inline]
    pub fn bounds(&self, seg: usize) -> (f64, f64) {
        let lo = if seg == 0 { f64::NEG_INFINITY } else { self.volume[seg] };
        let hi = if seg + 1 >= self.len {
            f64::INFINITY
        } else {
            self.volume[seg + 1]
        };
        (lo, hi)
    }

    /// Pressure (Pa) and its slope `dp/dV` (Pa/m³) at `v_m3` on segment `seg`.
    #[inline]
    pub fn pressure(&self, v_m3: f64, seg: usize) -> (f64, f64) {
        let s = self.slope[seg];
        (self.pressure[seg] + s * (v_m3 - self.volume[seg]), s)
    }

    /// The line of segment `seg`: its pressure at its first volume (Pa), its slope (Pa/m³) and
    /// that volume (m³), `p = p₀ + s (V − V₀)` ([`PvCurve::pressure`]).
    #[inline(always)]
    pub fn segment_line(&self, seg: usize) -> (f64, f64, f64) {
        (self.pressure[seg], self.slope[seg], self.volume[seg])
    }

    /// The volume (m³) that gives pressure `p_pa` (Pa): the inverse curve.
    pub fn volume_at(&self, p_pa: f64) -> f64 {
        let seg = (1..self.len).rev().find(|&k| p_pa >= self.pressure[k]).unwrap_or(0);
        self.volume[seg] + (p_pa - self.pressure[seg]) / self.slope[seg]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_phase_law_matches_eq_24_25() {
        let p = CaliperParams::default();
        let c = PvCurve::new(&p);
        let v_clear = p.aw * p.xwm;
        // End of clearance: 0.1 MPa (docs/model.md §4).
        let (p_end, _) = c.pressure(v_clear, 1);
        assert!((p_end - 0.1005e6).abs() < 1e2, "{p_end}");
        // 0.05 mm into pad compression: k_wp x_wm + E/D · 0.05 mm.
        let v = v_clear + p.aw * 0.05e-3;
        let (pw, slope) = c.pressure(v, c.segment_of(v));
        assert!((pw - (6.7e8 * 0.15e-3 + 4.5e10 * 0.05e-3)).abs() < 1e-6);
        assert!((slope - 4.5e10 / 2.1e-3).abs() < 1e-3);
        // Continuous at the knot and invertible.
        assert!((c.pressure(v_clear, 0).0 - c.pressure(v_clear, 1).0).abs() < 1e-9);
        assert!((c.volume_at(pw) - v).abs() < 1e-18);
    }

    #[test]
    fn table_is_used_when_given() {
        let p = CaliperParams {
            pv_table_m3_pa: vec![[0.0, 0.0], [1e-7, 1e5], [3e-7, 2e6]],
            ..CaliperParams::default()
        };
        let c = PvCurve::new(&p);
        assert_eq!(c.segments(), 3);
        assert!((c.pressure(2e-7, c.segment_of(2e-7)).0 - 1.05e6).abs() < 1e-6);
        assert!(
            (c.pressure(4e-7, c.segment_of(4e-7)).0 - 2.95e6).abs() < 1e-6,
            "extrapolates with the last slope"
        );
        assert_eq!(c.bounds(1), (1e-7, 3e-7));
    }
}
