//! Parameters of the regenerative braking system (docs/model.md §10).
//!
//! Each default states its source (the paper's Table 2, or docs/model.md); a value no source gives is an engineering one, marked so.

use serde::{Deserialize, Serialize};

use super::{below, in_half_open_range, in_open_range, non_negative, positive};
use crate::error::ParamError;

/// Outlet valve: normally closed on/off valve from the wheel cylinder to the accumulator (§4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutletParams {
    /// Bore diameter of the open valve (m). Default 0.6e-3 (docs/model.md §10.1).
    pub d_bore: f64,
    /// Discharge coefficient (-). Default 0.62, as the inlet valve.
    pub cd: f64,
    /// Delay from command to the valve actually switching (s). Default 3e-3 (docs/model.md §10.1).
    pub delay_s: f64,
}

impl Default for OutletParams {
    fn default() -> Self {
        OutletParams {
            d_bore: 0.6e-3,
            cd: 0.62,
            delay_s: 3e-3,
        }
    }
}

impl OutletParams {
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        positive("outlet.d_bore", self.d_bore, "m")?;
        in_half_open_range("outlet.cd", self.cd, 0.0, 1.0, "")?;
        non_negative("outlet.delay_s", self.delay_s, "s")
    }
}

/// Low-pressure accumulator: a spring-loaded piston, `p = p_preload + (p_full − p_preload) V/V_cap`,
/// between two hard stops, empty and full, each a located event (docs/model.md §10.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LpaParams {
    /// Capacity (m³). Default 2.5e-6 (docs/model.md §10.1).
    pub capacity_m3: f64,
    /// Spring preload pressure (Pa): the accumulator takes fluid only above it. Default 0.34e6.
    pub p_preload_pa: f64,
    /// Pressure when full (Pa). Default 0.6e6 (engineering value; the paper gives none).
    pub p_full_pa: f64,
}

impl Default for LpaParams {
    fn default() -> Self {
        LpaParams {
            capacity_m3: 2.5e-6,
            p_preload_pa: 0.34e6,
            p_full_pa: 0.6e6,
        }
    }
}

/// Whether the circuit has a return pump (docs/model.md §10.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PumpModel {
    /// A motor-driven piston pump returns the accumulator's fluid to the master-cylinder side.
    #[default]
    Fitted,
    /// None: what the outlet released stays in the accumulator.
    None,
}

/// The return pump: it draws from the low-pressure accumulator and delivers to the master
/// cylinder's side of the inlet valve, `q = q_nom (1 − (p_m − p_lpa)/p_stall)`, while the ECU
/// runs it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PumpParams {
    /// Fitted or not. Default `fitted`, as in production modulators.
    pub model: PumpModel,
    /// Delivery against no pressure rise (m³/s). Default 1.5e-6 (1.5 cm³/s: it empties a full
    /// accumulator in under 2 s; engineering value for one circuit of an ABS pump).
    pub q_nom_m3_s: f64,
    /// Pressure rise at which its motor stalls (Pa). Default 2e7.
    pub p_stall_pa: f64,
}

impl Default for PumpParams {
    fn default() -> Self {
        PumpParams {
            model: PumpModel::Fitted,
            q_nom_m3_s: 1.5e-6,
            p_stall_pa: 2e7,
        }
    }
}

impl PumpParams {
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        non_negative("pump.q_nom_m3_s", self.q_nom_m3_s, "m³/s")?;
        below("pump.q_nom_m3_s", self.q_nom_m3_s, 1e-3, "m³/s")?;
        positive("pump.p_stall_pa", self.p_stall_pa, "Pa")?;
        below("pump.p_stall_pa", self.p_stall_pa, 1e9, "Pa")
    }
}

impl LpaParams {
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        positive("lpa.capacity_m3", self.capacity_m3, "m³")?;
        positive("lpa.p_preload_pa", self.p_preload_pa, "Pa")?;
        positive("lpa.p_full_pa", self.p_full_pa, "Pa")?;
        if self.p_full_pa <= self.p_preload_pa {
            return Err(ParamError::invalid(
                "lpa.p_full_pa",
                self.p_full_pa,
                format!("must exceed lpa.p_preload_pa = {} Pa", self.p_preload_pa),
            ));
        }
        Ok(())
    }
}

/// How the coil current follows its command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CoilModel {
    /// The commanded current acts at once (the paper's valve simulations).
    Direct,
    /// `L dI/dt = V − R(T) I`, the voltage `V` from the driver (`coil.driver`); the default: a
    /// switched valve cannot be judged without its `L/R` of 2.7 ms.
    #[default]
    FirstOrder,
}

/// The coil driver of the ECU's output stage (docs/model.md §10.1, "Coil and driver").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CoilDriver {
    /// Applies `V = R_ecu I_cmd` (at most the supply): the current settles at `I_cmd R_ecu /
    /// R(T)`, so it falls as the coil warms (2 % at +5 K); pdl's driver before issue 17.
    Voltage,
    /// A current regulator (shunt feedback, `I → I_t = I_cmd (1 + ε_g) + ε_0` with time
    /// constant `coil.regulator_tau_s`), its voltage limited to `±coil.supply_v`: where the
    /// coil's `R(T) I_t` or the wanted slew needs more, the current follows `L dI/dt = ±V_s −
    /// R(T) I` (a located event). The default: a PDL valve needs its current, whatever the
    /// coil's temperature, and a brake ECU's valve stage regulates it.
    #[default]
    Current,
}

/// Inlet-valve coil and its driver (docs/model.md §10.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CoilParams {
    /// Coil model. Default `first_order` (see [`CoilModel`]).
    pub model: CoilModel,
    /// Driver. Default `current` (see [`CoilDriver`]).
    pub driver: CoilDriver,
    /// Inductance `L` (H). Default 0.02 (range 5-60 mH).
    pub inductance_h: f64,
    /// Resistance at the reference temperature (Ω). Default 7.4 (Table 1).
    pub r_ohm: f64,
    /// Coil temperature at the start of a run, and of its surroundings (the valve block) (°C).
    /// Default 20.
    pub temp_c: f64,
    /// Reference temperature of `r_ohm` and of the driver's calibration (°C). Default 20.
    pub temp_ref_c: f64,
    /// Temperature coefficient of resistance (1/K). Default 0.0039 (copper).
    pub alpha_per_k: f64,
    /// Heat capacity `C_th` of the coil and the iron it heats (J/K):
    /// `C_th dT/dt = I² R(T) − (T − T_block)/R_th`. Default 15: about 10 g of copper winding
    /// (3.9 J/K) and 25 g of steel yoke and armature (11 J/K); an estimate.
    pub thermal_capacity_j_per_k: f64,
    /// Thermal resistance `R_th` from the coil to the valve block (K/W). Default 10 (a coil
    /// pressed onto the aluminium block; 5-20 K/W for such solenoids); an estimate.
    pub thermal_resistance_k_per_w: f64,
    /// Supply voltage of the driver (V). Default 13.5 (a 12 V car's system running, 12-14 V).
    pub supply_v: f64,
    /// Closed-loop time constant of the current regulator (s), `coil.driver = current`.
    /// Default 0.5e-3 (a loop of about 300 Hz, a solenoid driver's few-kHz PWM current
    /// control); an estimate.
    pub regulator_tau_s: f64,
    /// Gain error `ε_g` of the current regulator (-): it regulates to `I_cmd (1 + ε_g) + ε_0`.
    /// Default 0 (a shunt's 1 % is `norm:±0.01` in a study).
    pub gain_error: f64,
    /// Offset error `ε_0` of the current regulator (A). Default 0.
    pub offset_a: f64,
}

impl Default for CoilParams {
    fn default() -> Self {
        CoilParams {
            model: CoilModel::FirstOrder,
            driver: CoilDriver::Current,
            inductance_h: 0.02,
            r_ohm: 7.4,
            temp_c: 20.0,
            temp_ref_c: 20.0,
            alpha_per_k: 0.0039,
            thermal_capacity_j_per_k: 15.0,
            thermal_resistance_k_per_w: 10.0,
            supply_v: 13.5,
            regulator_tau_s: 0.5e-3,
            gain_error: 0.0,
            offset_a: 0.0,
        }
    }
}

impl CoilParams {
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        positive("coil.inductance_h", self.inductance_h, "H")?;
        positive("coil.r_ohm", self.r_ohm, "Ω")?;
        in_open_range("coil.temp_c", self.temp_c, -60.0, 250.0, "°C")?;
        in_open_range("coil.temp_ref_c", self.temp_ref_c, -60.0, 250.0, "°C")?;
        non_negative("coil.alpha_per_k", self.alpha_per_k, "1/K")?;
        below("coil.alpha_per_k", self.alpha_per_k, 0.1, "1/K")?;
        positive("coil.thermal_capacity_j_per_k", self.thermal_capacity_j_per_k, "J/K")?;
        positive(
            "coil.thermal_resistance_k_per_w",
            self.thermal_resistance_k_per_w,
            "K/W",
        )?;
        positive("coil.supply_v", self.supply_v, "V")?;
        below("coil.supply_v", self.supply_v, 1000.0, "V")?;
        positive("coil.regulator_tau_s", self.regulator_tau_s, "s")?;
        below("coil.regulator_tau_s", self.regulator_tau_s, 1.0, "s")?;
        in_open_range("coil.gain_error", self.gain_error, -0.5, 0.5, "")?;
        in_open_range("coil.offset_a", self.offset_a, -1.0, 1.0, "A")
    }

    /// Resistance at temperature `temp_c` (°C) (Ω).
    #[inline]
    pub fn resistance_at_ohm(&self, temp_c: f64) -> f64 {
        self.r_ohm * (1.0 + self.alpha_per_k * (temp_c - self.temp_ref_c))
    }

    /// Resistance at the coil's starting temperature (Ω).
    pub fn resistance_ohm(&self) -> f64 {
        self.resistance_at_ohm(self.temp_c)
    }

    /// The current the regulator drives to for a command `cmd_a` (A): `I_cmd (1 + ε_g) + ε_0`,
    /// not below 0 (the stage cannot reverse the current).
    #[inline]
    pub fn regulated_target_a(&self, cmd_a: f64) -> f64 {
        (cmd_a * (1.0 + self.gain_error) + self.offset_a).max(0.0)
    }
}

/// Vehicle body (Table 2 and docs/model.md §10.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// Total mass (kg). Default 1250 (Table 2).
    pub mass: f64,
    /// Wheelbase (m). Default 2.50 (Table 2).
    pub wheelbase: f64,
    /// Centre of gravity behind the front axle (m). Default 1.0 (docs/model.md §10.1).
    pub cg_to_front: f64,
    /// Centre-of-gravity height (m). Default 0.55 (docs/model.md §10.1).
    pub cg_height: f64,
    /// Frontal area (m²). Default 2.40 (Table 2).
    pub frontal_area: f64,
    /// Aerodynamic drag coefficient (-). Default 0.32 (Table 2).
    pub cd_aero: f64,
    /// Air density (kg/m³). Default 1.20.
    pub rho_air: f64,
    /// Rolling-resistance coefficient (-). Default 0.010.
    pub c_rr: f64,
    /// Gravity (m/s²). Default 9.81.
    pub g: f64,
    /// Initial speed (km/h). Default 80 (the paper's HIL tests).
    pub v0_kmh: f64,
    /// The braking event ends below this speed (km/h). Default 1.
    pub v_stop_kmh: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        VehicleParams {
            mass: 1250.0,
            wheelbase: 2.5,
            cg_to_front: 1.0,
            cg_height: 0.55,
            frontal_area: 2.4,
            cd_aero: 0.32,
            rho_air: 1.2,
            c_rr: 0.010,
            g: 9.81,
            v0_kmh: 80.0,
            v_stop_kmh: 1.0,
        }
    }
}

impl VehicleParams {
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        positive("vehicle.mass", self.mass, "kg")?;
        positive("vehicle.wheelbase", self.wheelbase, "m")?;
        in_open_range("vehicle.cg_to_front", self.cg_to_front, 0.0, self.wheelbase, "m")?;
        non_negative("vehicle.cg_height", self.cg_height, "m")?;
        non_negative("vehicle.frontal_area", self.frontal_area, "m²")?;
        non_negative("vehicle.cd_aero", self.cd_aero, "")?;
        non_negative("vehicle.rho_air", self.rho_air, "kg/m³")?;
        non_negative("vehicle.c_rr", self.c_rr, "")?;
        positive("vehicle.g", self.g, "m/s²")?;
        in_open_range("vehicle.v0_kmh", self.v0_kmh, 0.0, 400.0, "km/h")?;
        in_open_range("vehicle.v_stop_kmh", self.v_stop_kmh, 0.0, self.v0_kmh, "km/h")
    }
}

/// Tyre model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TyreModel {
    /// Longitudinal Magic Formula with wheel spin dynamics (default).
    #[default]
    MagicFormula,
    /// Wheels roll without slip: one degree of freedom, faster.
    NoSlip,
}

/// Tyres and wheels (docs/model.md §10.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TyreParams {
    /// Model. Default `magic_formula`.
    pub model: TyreModel,
    /// Rolling radius (m). Default 0.295 (Table 2).
    pub radius: f64,
    /// Inertia of one wheel (kg·m²). Default 0.8.
    pub j_wheel: f64,
    /// Magic Formula stiffness factor `B` (-). Default 10.
    pub b: f64,
    /// Shape factor `C` (-). Default 1.9.
    pub c: f64,
    /// Peak factor `D` = road friction μ (-). Default 0.8 (dry road).
    pub mu: f64,
    /// Curvature factor `E` (-). Default 0.97.
    pub e: f64,
    /// Speed floor of the slip denominator, `κ = (ωr − v)/sqrt(v² + v_floor²)` (m/s). Default 0.5.
    pub v_floor: f64,
}

impl Default for TyreParams {
    fn default() -> Self {
        TyreParams {
            model: TyreModel::MagicFormula,
            radius: 0.295,
            j_wheel: 0.8,
            b: 10.0,
            c: 1.9,
            mu: 0.8,
            e: 0.97,
            v_floor: 0.5,
        }
    }
}

impl TyreParams {
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        positive("tyre.radius", self.radius, "m")?;
        positive("tyre.j_wheel", self.j_wheel, "kg·m²")?;
        positive("tyre.b", self.b, "")?;
        positive("tyre.c", self.c, "")?;
        in_open_range("tyre.mu", self.mu, 0.0, 2.0, "")?;
        in_open_range("tyre.e", self.e, -10.0, 1.0 + 1e-12, "")?;
        positive("tyre.v_floor", self.v_floor, "m/s")
    }
}

/// Friction brakes (docs/model.md §10.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BrakeParams {
    /// Pad friction coefficient `μ_b` (-). Default 0.38.
    pub mu_b: f64,
    /// Effective brake radius `r_b` (m). Default 0.110.
    pub r_b: f64,
    /// Front share of the brake force `β` (-). Default 0.79 (Table 2).
    pub beta: f64,
    /// Wheel speed below which the brake torque is smoothed to zero, `T·ω/sqrt(ω² + ω_s²)`
    /// (rad/s). Default 0.05.
    pub omega_smooth: f64,
}

impl Default for BrakeParams {
    fn default() -> Self {
        BrakeParams {
            mu_b: 0.38,
            r_b: 0.110,
            beta: 0.79,
            omega_smooth: 0.05,
        }
    }
}

impl BrakeParams {
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        positive("brake.mu_b", self.mu_b, "")?;
        positive("brake.r_b", self.r_b, "m")?;
        in_half_open_range("brake.beta", self.beta, 0.0, 1.0, "")?;
        positive("brake.omega_smooth", self.omega_smooth, "rad/s")
    }
}

/// Traction motor, used as a generator when braking (docs/model.md §10.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorParams {
    /// Peak torque up to base speed (N·m). Default 150.
    pub t_peak_nm: f64,
    /// Constant power above base speed (W). Default 45 000.
    pub p_max_w: f64,
    /// Maximum speed (rpm). Default 9000.
    pub n_max_rpm: f64,
    /// Efficiency, motor and generator (-). Default 0.90.
    pub eta: f64,
    /// Time constant of the torque response (s). Default 0.020.
    pub tau_s: f64,
    /// Vehicle speed above which regeneration is fully available (km/h). Default 15.
    pub fade_full_kmh: f64,
    /// Vehicle speed below which there is no regeneration (km/h). Default 5.
    pub fade_zero_kmh: f64,
    /// Rotor inertia (kg·m²), acting on the front axle through `i_0 i_g`. Default 0.0235.
    pub j_rotor: f64,
    /// Final drive ratio `i_0` (-). Default 3.79 (Table 2).
    pub i0: f64,
    /// Gear ratio `i_g` (-). Default 2.10 (Table 2).
    pub ig: f64,
}

impl Default for MotorParams {
    fn default() -> Self {
        MotorParams {
            t_peak_nm: 150.0,
            p_max_w: 45_000.0,
            n_max_rpm: 9000.0,
            eta: 0.90,
            tau_s: 0.020,
            fade_full_kmh: 15.0,
            fade_zero_kmh: 5.0,
            j_rotor: 0.0235,
            i0: 3.79,
            ig: 2.10,
        }
    }
}

impl MotorParams {
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        non_negative("motor.t_peak_nm", self.t_peak_nm, "N·m")?;
        non_negative("motor.p_max_w", self.p_max_w, "W")?;
        positive("motor.n_max_rpm", self.n_max_rpm, "rpm")?;
        in_half_open_range("motor.eta", self.eta, 0.0, 1.0, "")?;
        positive("motor.tau_s", self.tau_s, "s")?;
        non_negative("motor.fade_zero_kmh", self.fade_zero_kmh, "km/h")?;
        if self.fade_full_kmh <= self.fade_zero_kmh {
            return Err(ParamError::invalid(
                "motor.fade_full_kmh",
                self.fade_full_kmh,
                format!("must exceed motor.fade_zero_kmh = {} km/h", self.fade_zero_kmh),
            ));
        }
        non_negative("motor.j_rotor", self.j_rotor, "kg·m²")?;
        positive("motor.i0", self.i0, "")?;
        positive("motor.ig", self.ig, "")
    }

    /// Overall ratio motor shaft to wheel, `i_0 i_g`.
    pub fn ratio(&self) -> f64 {
        self.i0 * self.ig
    }
}

/// Traction battery (docs/model.md §10.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BatteryParams {
    /// Open-circuit voltage (V). Default 330.
    pub v_oc: f64,
    /// Capacity (A·h). Default 50.
    pub capacity_ah: f64,
    /// Internal resistance (Ω). Default 0.12.
    pub r_int: f64,
    /// Charge-current limit (A). Default 100.
    pub i_charge_max: f64,
    /// No regeneration above this state of charge (-). Default 0.95.
    pub soc_max: f64,
    /// Initial state of charge (-). Default 0.6 (engineering value).
    pub soc0: f64,
}

impl Default for BatteryParams {
    fn default() -> Self {
        BatteryParams {
            v_oc: 330.0,
            capacity_ah: 50.0,
            r_int: 0.12,
            i_charge_max: 100.0,
            soc_max: 0.95,
            soc0: 0.6,
        }
    }
}

impl BatteryParams {
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        positive("battery.v_oc", self.v_oc, "V")?;
        positive("battery.capacity_ah", self.capacity_ah, "A·h")?;
        non_negative("battery.r_int", self.r_int, "Ω")?;
        non_negative("battery.i_charge_max", self.i_charge_max, "A")?;
        in_half_open_range("battery.soc_max", self.soc_max, 0.0, 1.0, "")?;
        if !(0.0..=1.0).contains(&self.soc0) {
            return Err(ParamError::invalid("battery.soc0", self.soc0, "must be in [0, 1]"));
        }
        Ok(())
    }
}

/// Which valve modulation the brake controller uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Pressure-difference limiting: steady inlet current from the inverse linear law (default).
    #[default]
    Pdl,
    /// PWM baseline: inlet and outlet switched fully, duty from feedback on measured `p_w`.
    Pwm,
}

impl ControllerKind {
    /// Every controller.
    pub const ALL: [ControllerKind; 2] = [ControllerKind::Pdl, ControllerKind::Pwm];

    /// The name used in TOML, on the command line and in Python.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Pdl => "pdl",
            ControllerKind::Pwm => "pwm",
        }
    }
}

/// The one parser of a controller's name, for every surface.
impl std::str::FromStr for ControllerKind {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .ok_or_else(|| ParamError::invalid("controller", s, "must be pdl or pwm"))
    }
}

/// What the PDL controller knows of the wheel pressure (docs/model.md §10.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PdlFeedback {
    /// The paper's PDL: sensorless, its model-based estimate of `p_w` (the default).
    #[default]
    Off,
    /// A wheel-pressure sensor, as PWM has: the controller blends on the measured `p_w` and
    /// corrects its current by the error of its law it sees while the inlet limits.
    Measured,
}

/// The ECU: sampling, blending and the two valve controllers (docs/model.md §10.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlParams {
    /// Valve modulation. Default `pdl`.
    pub controller: ControllerKind,
    /// ECU sample rate (Hz). Default 1000.
    pub sample_hz: f64,
    /// Inlet current that holds the valve shut whatever the pressure (A). Default 0.5
    /// (`Δp_lim` 9.3 MPa).
    pub i_close_a: f64,
    /// PDL: release through the outlet when the estimated `p_w` exceeds its target by this (Pa),
    /// and the hysteresis of its hold state. Default 0.01e6: the blend error is within 6 % of its
    /// best from 7.5 to 12.5 kPa; below, release pulses chatter (docs/model.md §10).
    pub release_band_pa: f64,
    /// Pad pre-fill: friction pressure kept whenever the driver brakes (Pa), so the pads stay on
    /// the disc and the friction brake can take over at once when the motor saturates; below it
    /// the caliper would first have to travel its clearance (about 0.1 s). Default 0.1e6, the end
    /// of the clearance phase (`k_wp x_wm`).
    pub prefill_pa: f64,
    /// End of the pre-fill: how much earlier than the coil's lag (the current regulator's time
    /// constant, or `L/R` with a voltage driver) and half a sample the inlet is shut before `p_w`
    /// (rising) reaches the pre-fill, for the core's travel from the open stop (s). Default
    /// 0.005: the blend error is flat within 10 % from 3 to 20 ms (docs/model.md §10).
    pub inlet_engage_lead_s: f64,
    /// PDL: the inlet is engaged at the end of the pre-fill, and held shut, at a `Δp` limit of
    /// no less than `1 +` this margin times the valve's smallest stable `Δp`
    /// (`physics::inlet_valve::min_stable_dp_pa`; 0 for a flat magnet) (-). A snap-acting core
    /// that first lifts off lower, while `p_m` rises, flies open and passes fluid the ECU's
    /// estimate does not see. Default 0.75: the lowest mean blend error of 0, 0.25, 0.5, 0.75
    /// and 1.0 (docs/model.md §10.2).
    pub stable_margin: f64,
    /// When the motor is asked for no torque, regenerative share below which the valves act as a
    /// plain brake (inlet fully open) (Pa). Default 5e3.
    pub regen_off_pa: f64,
    /// PDL with feedback: `off` (the paper's sensorless PDL, default) or `measured` (blend on
    /// the measured `p_w` and correct the current by the law's error it sees while the inlet
    /// limits; docs/model.md §10.8).
    pub pdl_feedback: PdlFeedback,
    /// PDL with feedback: time constant of the law-error estimate, learned while the inlet
    /// passes fluid (s). Default 0.02: twenty ECU samples, two modulation periods.
    pub pdl_adapt_tau_s: f64,
    /// PWM frequency (Hz). Default: the tuned value (see `pdl tune-pwm` and docs/model.md).
    pub pwm_hz: f64,
    /// PWM proportional gain: duty per MPa of `p_w` error (1/MPa). Default: tuned.
    pub pwm_kp_per_mpa: f64,
    /// PWM integral gain: duty per MPa·s of `p_w` error (1/(MPa·s)). Default: tuned.
    pub pwm_ki_per_mpa_s: f64,
    /// PWM dead band on the `p_w` error, inside which both valves stay closed (Pa). Default: tuned.
    pub pwm_deadband_pa: f64,
    /// PWM: hysteresis of its hold state, in which the wheel keeps more friction than the split
    /// wants and the motor complements it (Pa). Default: tuned.
    pub pwm_hold_band_pa: f64,
}

impl Default for ControlParams {
    fn default() -> Self {
        ControlParams {
            controller: ControllerKind::Pdl,
            sample_hz: 1000.0,
            i_close_a: 0.5,
            release_band_pa: 0.01e6,
            prefill_pa: 0.1e6,
            inlet_engage_lead_s: 0.005,
            stable_margin: 0.75,
            regen_off_pa: 5e3,
            pdl_feedback: PdlFeedback::Off,
            pdl_adapt_tau_s: 0.02,
            // Tuned for the lowest worst-case (over the regulator's time constant, 0.3-1 ms) mean
            // RMSE over mild/medium/dynamic by grid searches refined until the optimum was
            // inside the grid (docs/model.md §10.2, `pdl tune-pwm`).
            pwm_hz: 500.0,
            pwm_kp_per_mpa: 6.0,
            pwm_ki_per_mpa_s: 512.0,
            pwm_deadband_pa: 0.0,
            pwm_hold_band_pa: 2e3,
        }
    }
}

impl ControlParams {
    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        in_open_range("control.sample_hz", self.sample_hz, 0.0, 1e6, "Hz")?;
        positive("control.i_close_a", self.i_close_a, "A")?;
        non_negative("control.release_band_pa", self.release_band_pa, "Pa")?;
        non_negative("control.regen_off_pa", self.regen_off_pa, "Pa")?;
        in_open_range("control.pdl_adapt_tau_s", self.pdl_adapt_tau_s, 0.0, 100.0, "s")?;
        non_negative("control.prefill_pa", self.prefill_pa, "Pa")?;
        non_negative("control.inlet_engage_lead_s", self.inlet_engage_lead_s, "s")?;
        below("control.inlet_engage_lead_s", self.inlet_engage_lead_s, 1.0, "s")?;
        non_negative("control.stable_margin", self.stable_margin, "-")?;
        below("control.stable_margin", self.stable_margin, 10.0, "-")?;
        // A PWM period spans at least two ECU samples (one edge each): at most half the rate.
        let half = 0.5 * self.sample_hz;
        if !(self.pwm_hz.is_finite() && self.pwm_hz > 0.0 && self.pwm_hz <= half * (1.0 + 1e-12)) {
            return Err(ParamError::invalid(
                "control.pwm_hz",
                self.pwm_hz,
                format!(
                    "must be in (0, {half}] Hz, at most half the sample rate control.sample_hz = {} Hz",
                    self.sample_hz
                ),
            ));
        }
        non_negative("control.pwm_kp_per_mpa", self.pwm_kp_per_mpa, "1/MPa")?;
        non_negative("control.pwm_ki_per_mpa_s", self.pwm_ki_per_mpa_s, "1/(MPa·s)")?;
        non_negative("control.pwm_deadband_pa", self.pwm_deadband_pa, "Pa")?;
        non_negative("control.pwm_hold_band_pa", self.pwm_hold_band_pa, "Pa")
    }
}
