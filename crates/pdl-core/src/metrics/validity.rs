//! Where a run left the range its laws are stated for (docs/model.md §9, "Warnings"): the
//! `warnings` of a summary, so a result outside the model's validity says so instead of
//! standing silent beside the others.

use crate::params::Params;
use crate::physics::magnet::Magnet;

/// Highest pressure the model is stated for (Pa): 20 MPa, the top of a passenger car's brake
/// circuit (the paper's data reach 4.5 MPa).
pub const PRESSURE_LIMIT_PA: f64 = 20e6;

/// Highest coil temperature (°C): 155, insulation class F (IEC 60085) of the winding.
pub const COIL_TEMP_LIMIT_C: f64 = 155.0;

/// The extremes of a run that its warnings are judged on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extremes {
    /// Largest coil current (A).
    pub current_max_a: f64,
    /// Largest inlet (master-cylinder) pressure (Pa).
    pub pm_max_pa: f64,
    /// Highest coil temperature (°C); NaN where it is not modelled (the valve alone).
    pub coil_temp_max_c: f64,
    /// Time the driver's supply kept the coil from its commanded current (s).
    pub supply_limited_s: f64,
}

impl Default for Extremes {
    fn default() -> Self {
        Extremes {
            current_max_a: 0.0,
            pm_max_pa: 0.0,
            coil_temp_max_c: f64::NAN,
            supply_limited_s: 0.0,
        }
    }
}

impl Extremes {
    /// The warnings of a run of `p` with these extremes, one sentence each (empty: none).
    pub fn warnings(&self, p: &Params) -> Vec<String> {
        let mut w = Vec::new();
        if Magnet::new(&p.valve).saturates(self.current_max_a) {
            w.push(format!(
                "coil current up to {:.0} mA, beyond the magnet's linear range (valve.sat_current_a = {:.0} mA): its saturation there is an estimate",
                self.current_max_a * 1e3,
                p.valve.sat_current_a * 1e3
            ));
        }
        if self.pm_max_pa > PRESSURE_LIMIT_PA {
            w.push(format!(
                "inlet pressure up to {:.1} MPa, beyond the {:.0} MPa of a car's brake circuit the model is stated for",
                self.pm_max_pa * 1e-6,
                PRESSURE_LIMIT_PA * 1e-6
            ));
        }
        if self.coil_temp_max_c > COIL_TEMP_LIMIT_C {
            w.push(format!(
                "coil temperature up to {:.0} °C, beyond its insulation class ({COIL_TEMP_LIMIT_C:.0} °C)",
                self.coil_temp_max_c
            ));
        }
        if self.supply_limited_s > 0.0 {
            w.push(format!(
                "for {:.3} s the supply (coil.supply_v = {} V) could not drive the commanded current through the coil",
                self.supply_limited_s, p.coil.supply_v
            ));
        }
        w
    }
}

/// The warnings as one line for a summary (`; ` between them, empty if none).
pub fn joined(warnings: &[String]) -> String {
    warnings.join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_limit_warns_by_name_and_a_run_inside_them_has_none() {
        let p = Params::default();
        let inside = Extremes {
            current_max_a: 0.5,
            pm_max_pa: 4.5e6,
            coil_temp_max_c: 60.0,
            supply_limited_s: 0.0,
        };
        assert!(inside.warnings(&p).is_empty());
        let out = Extremes {
            current_max_a: 2.0,
            pm_max_pa: 25e6,
            coil_temp_max_c: 170.0,
            supply_limited_s: 0.5,
        };
        let w = joined(&out.warnings(&p));
        for needle in ["2000 mA", "valve.sat_current_a", "25.0 MPa", "170 °C", "coil.supply_v"] {
            assert!(w.contains(needle), "{needle}: {w}");
        }
    }
}
