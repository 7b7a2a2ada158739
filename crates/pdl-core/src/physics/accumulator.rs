//! Low-pressure accumulator: a spring-loaded piston behind the outlet valve (docs/model.md §10.1).

use crate::params::LpaParams;

/// Slope multiplier of the stop beyond the accumulator's capacity.
const WALL_FACTOR: f64 = 100.0;

/// Pressure against stored volume: `p_preload` when empty, rising linearly to `p_full` at
/// capacity, then a stop 100 times stiffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accumulator {
    p0: f64,
    slope: f64,
    capacity: f64,
}

impl Accumulator {
    /// The accumulator of a parameter set.
    pub fn new(p: &LpaParams) -> Self {
        Accumulator {
            p0: p.p_preload_pa,
            slope: (p.p_full_pa - p.p_preload_pa) / p.capacity_m3,
            capacity: p.capacity_m3,
        }
    }

    /// Pressure (Pa) at stored volume `v_m3` (clamped at 0: an empty accumulator sits at preload).
    #[inline]
    pub fn pressure_pa(&self, v_m3: f64) -> f64 {
        let v = v_m3.max(0.0);
        if v <= self.capacity {
            self.p0 + self.slope * v
        } else {
            self.p0 + self.slope * (self.capacity + WALL_FACTOR * (v - self.capacity))
        }
    }

    /// Whether the accumulator is empty (its piston on the stop), so it cannot give fluid back.
    #[inline]
    pub fn is_empty(&self, v_m3: f64) -> bool {
        v_m3 <= 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preload_full_and_wall() {
        let a = Accumulator::new(&LpaParams::default());
        assert_eq!(a.pressure_pa(0.0), 0.34e6);
        assert!((a.pressure_pa(2.5e-6) - 0.6e6).abs() < 1e-6);
        assert!(a.pressure_pa(2.6e-6) - 0.6e6 > 50.0 * (a.pressure_pa(2.5e-6) - a.pressure_pa(2.4e-6)));
    }
}
