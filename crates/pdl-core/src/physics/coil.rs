//! The inlet valve's coil and its driver (docs/model.md §10.1, "Coil and driver"): the
//! electrical lag `L dI/dt = V − R(T) I`, the copper's temperature `C_th dT/dt = I² R(T) −
//! (T − T_block)/R_th` with `R(T) = R_ref (1 + α (T − T_ref))`, and the voltage the driver
//! applies: `R_ecu I_cmd` (a voltage driver), or a current regulator's, limited to the supply.

use crate::params::{CoilDriver, CoilParams};

/// Where a current regulator's output stage is (a mode of the hybrid system: the voltage limit
/// is a located switch, not a kink inside a step).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DriverStage {
    /// The regulator holds `dI/dt = (I_t − I)/τ`, its voltage within the supply.
    #[default]
    Regulating,
    /// At `+V_s`: the coil cannot follow the regulator up (a step up, or a hot coil).
    AtSupply,
    /// At `−V_s` (fast decay): the coil cannot follow it down.
    AtNegativeSupply,
}

/// The coil and its driver, with the constants derived once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coil {
    /// The coil's and driver's parameters (its resistance law and the regulator's target are
    /// theirs, [`CoilParams::resistance_at_ohm`], [`CoilParams::regulated_target_a`]).
    p: CoilParams,
    inv_inductance: f64,
    inv_capacity: f64,
    inv_thermal_resistance: f64,
    inv_tau: f64,
    /// The resistance the voltage driver is calibrated to (Ω), and whether it corrects it for
    /// the coil's temperature.
    r_driver_ohm: f64,
    temp_compensation: bool,
}

impl Coil {
    /// The coil of `p`, its voltage driver calibrated to `r_driver_ohm` (the ECU's belief,
    /// docs/model.md §10.4), corrected for temperature if `temp_compensation`.
    pub fn new(p: &CoilParams, r_driver_ohm: f64, temp_compensation: bool) -> Self {
        Coil {
            p: *p,
            inv_inductance: 1.0 / p.inductance_h,
            inv_capacity: 1.0 / p.thermal_capacity_j_per_k,
            inv_thermal_resistance: 1.0 / p.thermal_resistance_k_per_w,
            inv_tau: 1.0 / p.regulator_tau_s,
            r_driver_ohm,
            temp_compensation,
        }
    }

    /// Resistance at `temp_c` (°C) (Ω).
    #[inline]
    pub fn resistance_ohm(&self, temp_c: f64) -> f64 {
        self.p.resistance_at_ohm(temp_c)
    }

    /// The resistance a voltage driver applies its command through (Ω): the one it is
    /// calibrated to, corrected to the coil's temperature `temp_c` if it knows it.
    #[inline]
    fn voltage_driver_r_ohm(&self, temp_c: f64) -> f64 {
        if self.temp_compensation {
            self.r_driver_ohm * (1.0 + self.p.alpha_per_k * (temp_c - self.p.temp_ref_c))
        } else {
            self.r_driver_ohm
        }
    }

    /// The current regulator's target for a command (A), `I_cmd (1 + ε_g) + ε_0` and ≥ 0.
    #[inline]
    fn target_a(&self, cmd_a: f64) -> f64 {
        self.p.regulated_target_a(cmd_a)
    }

    /// The voltage a current regulator asks for at current `i_a` (A), coil temperature
    /// `temp_c` and command `cmd_a` (V): `R(T) I + L (I_t − I)/τ`.
    #[inline]
    fn regulator_voltage_v(&self, i_a: f64, temp_c: f64, cmd_a: f64) -> f64 {
        self.resistance_ohm(temp_c) * i_a + self.p.inductance_h * (self.target_a(cmd_a) - i_a) * self.inv_tau
    }

    /// `dI/dt` (A/s) at current `i_a`, temperature `temp_c`, command `cmd_a` and stage.
    #[inline]
    pub fn current_rate_a_s(&self, i_a: f64, temp_c: f64, cmd_a: f64, stage: DriverStage) -> f64 {
        let v = match (self.p.driver, stage) {
            (CoilDriver::Voltage, _) => (self.voltage_driver_r_ohm(temp_c) * cmd_a).min(self.p.supply_v),
            (CoilDriver::Current, DriverStage::Regulating) => return (self.target_a(cmd_a) - i_a) * self.inv_tau,
            (CoilDriver::Current, DriverStage::AtSupply) => self.p.supply_v,
            (CoilDriver::Current, DriverStage::AtNegativeSupply) => -self.p.supply_v,
        };
        (v - self.resistance_ohm(temp_c) * i_a) * self.inv_inductance
    }

    /// `dT/dt` (K/s) of the coil at current `i_a` and temperature `temp_c`: its Joule heat less
    /// what flows to the block.
    #[inline]
    pub fn heating_rate_k_s(&self, i_a: f64, temp_c: f64) -> f64 {
        (i_a * i_a * self.resistance_ohm(temp_c) - (temp_c - self.p.temp_c) * self.inv_thermal_resistance)
            * self.inv_capacity
    }

    /// The stage a current regulator is in at this state (its voltage within the supply, or at
    /// which end); always `Regulating` for a voltage driver.
    pub fn stage(&self, i_a: f64, temp_c: f64, cmd_a: f64) -> DriverStage {
        if self.p.driver == CoilDriver::Voltage {
            return DriverStage::Regulating;
        }
        let v = self.regulator_voltage_v(i_a, temp_c, cmd_a);
        if v > self.p.supply_v {
            DriverStage::AtSupply
        } else if v < -self.p.supply_v {
            DriverStage::AtNegativeSupply
        } else {
            DriverStage::Regulating
        }
    }

    /// The guard of the stage (V), positive while it holds: the margin to the supply while
    /// regulating, how far past it the regulator still asks while at a limit. Infinite for a
    /// voltage driver.
    pub fn guard_v(&self, i_a: f64, temp_c: f64, cmd_a: f64, stage: DriverStage) -> f64 {
        if self.p.driver == CoilDriver::Voltage {
            return f64::INFINITY;
        }
        let v = self.regulator_voltage_v(i_a, temp_c, cmd_a);
        match stage {
            DriverStage::Regulating => (self.p.supply_v - v).min(v + self.p.supply_v),
            DriverStage::AtSupply => v - self.p.supply_v,
            DriverStage::AtNegativeSupply => -self.p.supply_v - v,
        }
    }

    /// The stage after its guard fired.
    pub fn next_stage(&self, stage: DriverStage, i_a: f64, temp_c: f64, cmd_a: f64) -> DriverStage {
        match stage {
            DriverStage::Regulating => {
                if self.regulator_voltage_v(i_a, temp_c, cmd_a) >= 0.0 {
                    DriverStage::AtSupply
                } else {
                    DriverStage::AtNegativeSupply
                }
            }
            DriverStage::AtSupply | DriverStage::AtNegativeSupply => DriverStage::Regulating,
        }
    }

    /// Whether the supply keeps the coil from the current it is commanded to settle at: a
    /// regulator's target needs more than `V_s` through `R(T)`, or a voltage driver's `R_ecu
    /// I_cmd` is more than `V_s`.
    pub fn supply_limits(&self, temp_c: f64, cmd_a: f64) -> bool {
        match self.p.driver {
            CoilDriver::Current => self.target_a(cmd_a) * self.resistance_ohm(temp_c) > self.p.supply_v,
            CoilDriver::Voltage => self.voltage_driver_r_ohm(temp_c) * cmd_a > self.p.supply_v,
        }
    }

    /// The supply voltage (V), the scale of the stage's guard.
    pub fn supply_v(&self) -> f64 {
        self.p.supply_v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn current_driver() -> CoilParams {
        CoilParams {
            driver: CoilDriver::Current,
            ..CoilParams::default()
        }
    }

    #[test]
    fn a_current_regulator_holds_its_target_whatever_the_coil_temperature() {
        let c = Coil::new(&current_driver(), 7.4, false);
        for temp_c in [20.0, 60.0, 120.0] {
            // At the target the current does not move, hot or cold (the voltage driver's does).
            assert_eq!(c.current_rate_a_s(0.16, temp_c, 0.16, DriverStage::Regulating), 0.0);
            assert_eq!(c.stage(0.16, temp_c, 0.16), DriverStage::Regulating);
        }
        let voltage = CoilParams {
            driver: CoilDriver::Voltage,
            ..CoilParams::default()
        };
        let v = Coil::new(&voltage, 7.4, false);
        assert_eq!(v.current_rate_a_s(0.16, 20.0, 0.16, DriverStage::Regulating), 0.0);
        assert!(v.current_rate_a_s(0.16, 60.0, 0.16, DriverStage::Regulating) < 0.0);
        // With the temperature known, the voltage driver holds it too.
        let comp = Coil::new(&voltage, 7.4, true);
        assert!(comp.current_rate_a_s(0.16, 60.0, 0.16, DriverStage::Regulating).abs() < 1e-9);
    }

    #[test]
    fn a_step_needs_more_than_the_supply_and_the_coil_then_rises_at_its_limit() {
        let c = Coil::new(&current_driver(), 7.4, false);
        // 0 → 0.5 A asks L ΔI / τ = 20 V of a 13.5 V supply.
        assert_eq!(c.stage(0.0, 20.0, 0.5), DriverStage::AtSupply);
        let rate = c.current_rate_a_s(0.0, 20.0, 0.5, DriverStage::AtSupply);
        assert!((rate - 13.5 / 0.02).abs() < 1e-9, "{rate}");
        assert!(c.guard_v(0.0, 20.0, 0.5, DriverStage::AtSupply) > 0.0);
        // Near the target the regulator takes over: the guard crosses zero on the way.
        assert!(c.guard_v(0.45, 20.0, 0.5, DriverStage::AtSupply) < 0.0);
        assert_eq!(
            c.next_stage(DriverStage::AtSupply, 0.45, 20.0, 0.5),
            DriverStage::Regulating
        );
        // Down: the fast decay at −V_s.
        assert_eq!(c.stage(0.5, 20.0, 0.0), DriverStage::AtNegativeSupply);
        // A target beyond V_s / R cannot be reached: the stage stays at the supply.
        assert_eq!(c.stage(13.5 / 7.4 * 0.999, 20.0, 2.5), DriverStage::AtSupply);
        // The gain and offset errors move the target.
        let off = Coil::new(
            &CoilParams {
                gain_error: 0.02,
                offset_a: -0.001,
                ..current_driver()
            },
            7.4,
            false,
        );
        let settled = 0.16 * 1.02 - 0.001;
        assert!(off.current_rate_a_s(settled, 20.0, 0.16, DriverStage::Regulating).abs() < 1e-12);
    }

    #[test]
    fn the_coil_warms_with_its_joule_heat_and_cools_to_the_block() {
        let c = Coil::new(&CoilParams::default(), 7.4, false);
        // 0.5 A in 7.4 Ω: 1.85 W into 15 J/K.
        assert!((c.heating_rate_k_s(0.5, 20.0) - 1.85 / 15.0).abs() < 1e-12);
        assert!(c.heating_rate_k_s(0.0, 30.0) < 0.0);
        // The steady temperature rise is P R_th (with R(T) rising, a little more).
        let mut t = 20.0;
        for _ in 0..200_000 {
            t += 0.01 * c.heating_rate_k_s(0.5, t);
        }
        let p = 0.25 * c.resistance_ohm(t);
        assert!((t - 20.0 - 10.0 * p).abs() < 1e-3, "{t}");
    }
}
