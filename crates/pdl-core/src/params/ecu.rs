//! The ECU's own calibration of the valve it drives (docs/model.md §10.4): the valve the PDL
//! controller's inverse law and its stable floor believe in, apart from the plant's parameters,
//! so a tolerance study of the plant leaves the ECU at its calibration.

use serde::{Deserialize, Serialize};

use super::{
    CaliperParams, CoilDriver, CoilModel, CoilParams, LpaParams, MagnetLaw, OutletParams, ParamError, Params,
    PumpParams, ValveParams, below, non_negative, positive,
};

/// Where the PDL ECU's valve model comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EcuModel {
    /// Its own calibration, the `ecu.*` values (a real ECU: nominal or end-of-line fitted).
    #[default]
    Calibrated,
    /// The plant's own parameters, whatever they are: an ECU that knows its valve exactly (pdl
    /// before issue 17; for comparison, and to separate the calibration's error from the rest).
    Plant,
}

/// The PDL ECU's calibration of the inlet valve (docs/model.md §10.4): the valve parameters its
/// law `I = (A_s Δp + k_s (x_0 + x_m)) / K_i` and its stable floor are computed from, under the
/// plant's names. Every default is the default valve's (`ValveParams::default()`), stated once.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EcuParams {
    /// Where the PDL ECU's valve model comes from. Default `calibrated` (the `ecu.*` values);
    /// `plant` reads the plant's own parameters (an ECU that knows its valve exactly).
    pub model: EcuModel,
    /// The ECU's current-force coefficient `K_i` (N/A). Default: `valve.ki`'s default.
    pub ki: f64,
    /// The ECU's return-spring stiffness `k_s` (N/m). Default: `valve.ks`'s default.
    pub ks: f64,
    /// The ECU's spring preload travel `x_0` (m); with `k_s` and `x_m` the law's offset
    /// `k_s (x_0 + x_m) / A_s`. Default: `valve.x0`'s default.
    pub x0: f64,
    /// The ECU's stroke `x_m` (m). Default: `valve.xm`'s default.
    pub xm: f64,
    /// The ECU's ball radius `R_v` (m), which with `φ` gives its pressure area
    /// `A_s = π R_v² cos²φ`. Default: `valve.rv`'s default.
    pub rv: f64,
    /// The ECU's seat half angle `φ` (degrees). Default: `valve.phi_deg`'s default.
    pub phi_deg: f64,
    /// The magnet law the ECU believes, which sets its stable floor (0 for a flat magnet).
    /// Default: `valve.magnet`'s default.
    pub magnet: MagnetLaw,
    /// The ECU's air gap `l_0` of the reluctance law (m). Default: `valve.l0`'s default.
    pub l0: f64,
    /// The coil resistance a voltage driver and the ECU's coil model assume (Ω), with
    /// `coil.driver = voltage`: the driver applies `R I_cmd`, and the ECU times the coil's `L/R`
    /// with it (a current regulator uses neither). Default: `coil.r_ohm`'s default (the coil at
    /// its reference temperature).
    pub coil_r_ohm: f64,
    /// The coil inductance the ECU's coil model assumes with a voltage driver (H). Default:
    /// `coil.inductance_h`'s default.
    pub coil_inductance_h: f64,
    /// What the voltage driver knows of the coil's temperature. Default `ignored` (it applies
    /// `R_ecu I_cmd`); `measured`: it applies `R_ecu (1 + α (T − T_ref)) I_cmd` with `T` the
    /// coil's temperature (a sensor on the valve block, or the coil's resistance measured from
    /// its current). A current driver needs neither.
    pub coil_temperature: CoilTemperature,
    /// The wheel cylinder the sensorless estimate integrates (`ecu.caliper.*`, the plant's
    /// names). Default: the default caliper.
    pub caliper: CaliperParams,
    /// The outlet valve the estimate and the model-timed release compute with (`ecu.outlet.*`).
    /// Default: the default outlet.
    pub outlet: OutletParams,
    /// The low-pressure accumulator the estimate fills and the release stops at
    /// (`ecu.lpa.*`). Default: the default accumulator.
    pub lpa: LpaParams,
    /// The return pump the estimate empties the accumulator with (`ecu.pump.*`). Default: the
    /// default pump.
    pub pump: PumpParams,
}

/// The hydraulics the PDL ECU's estimate and release compute with (docs/model.md §10.4).
#[derive(Debug, Clone, Copy)]
pub struct EcuHydraulics<'a> {
    /// The wheel cylinder.
    pub caliper: &'a CaliperParams,
    /// The outlet valve.
    pub outlet: &'a OutletParams,
    /// The accumulator.
    pub lpa: &'a LpaParams,
    /// The return pump.
    pub pump: &'a PumpParams,
}

/// What the ECU's voltage driver knows of the coil's temperature (docs/model.md §10.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CoilTemperature {
    /// Nothing: it applies `R_ecu I_cmd` (the default).
    #[default]
    Ignored,
    /// The coil's temperature: it corrects `R_ecu` for it.
    Measured,
}

/// The coil as the ECU and its driver believe it (docs/model.md §10.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EcuCoil {
    /// The resistance the driver's voltage `R I_cmd` is calibrated to (Ω).
    pub driver_r_ohm: f64,
    /// The resistance of the ECU's coil model (Ω).
    pub r_ohm: f64,
    /// The inductance of the ECU's coil model (H).
    pub inductance_h: f64,
    /// The coil follows its command at once (`coil.model = direct`).
    pub direct: bool,
    /// The current regulator's time constant (s), with `coil.driver = current`: the ECU knows
    /// its own output stage, so its coil model lags by this instead of `L/R`.
    pub regulator_tau_s: Option<f64>,
}

impl EcuCoil {
    /// The coil current's time constant behind its command (s): `L/R`, 0 for a direct coil.
    pub fn lag_s(&self) -> f64 {
        match (self.direct, self.regulator_tau_s) {
            (true, _) => 0.0,
            (false, Some(tau_s)) => tau_s,
            (false, None) => self.inductance_h / self.r_ohm,
        }
    }
}

impl Default for EcuParams {
    fn default() -> Self {
        EcuParams::calibrated_to(&ValveParams::default())
    }
}

impl EcuParams {
    /// An ECU calibrated exactly to the valve `v`.
    pub fn calibrated_to(v: &ValveParams) -> Self {
        let coil = CoilParams::default();
        EcuParams {
            coil_r_ohm: coil.r_ohm,
            coil_inductance_h: coil.inductance_h,
            coil_temperature: CoilTemperature::Ignored,
            model: EcuModel::Calibrated,
            ki: v.ki,
            ks: v.ks,
            x0: v.x0,
            xm: v.xm,
            rv: v.rv,
            phi_deg: v.phi_deg,
            magnet: v.magnet,
            l0: v.l0,
            caliper: CaliperParams::default(),
            outlet: OutletParams::default(),
            lpa: LpaParams::default(),
            pump: PumpParams::default(),
        }
    }

    /// The hydraulics the estimate computes with: the ECU's calibration, or with `model =
    /// plant` the plant's own.
    pub fn hydraulics<'a>(&'a self, plant: &'a Params) -> EcuHydraulics<'a> {
        match self.model {
            EcuModel::Calibrated => EcuHydraulics {
                caliper: &self.caliper,
                outlet: &self.outlet,
                lpa: &self.lpa,
                pump: &self.pump,
            },
            EcuModel::Plant => EcuHydraulics {
                caliper: &plant.caliper,
                outlet: &plant.outlet,
                lpa: &plant.lpa,
                pump: &plant.pump,
            },
        }
    }

    /// The valve the ECU computes with: its calibration over the default valve, or with
    /// `model = plant` the plant's own.
    pub fn valve(&self, plant: &ValveParams) -> ValveParams {
        match self.model {
            EcuModel::Calibrated => ValveParams {
                ki: self.ki,
                ks: self.ks,
                x0: self.x0,
                xm: self.xm,
                rv: self.rv,
                phi_deg: self.phi_deg,
                magnet: self.magnet,
                l0: self.l0,
                ..ValveParams::default()
            },
            EcuModel::Plant => plant.clone(),
        }
    }

    /// The coil the ECU believes it drives: its calibration, or with `model = plant` the
    /// plant's (the driver calibrated to the coil's reference resistance, the coil model at the
    /// coil's actual temperature: pdl before issue 17).
    pub fn coil(&self, plant: &CoilParams) -> EcuCoil {
        let direct = plant.model == CoilModel::Direct;
        let regulator_tau_s = (plant.driver == CoilDriver::Current).then_some(plant.regulator_tau_s);
        match self.model {
            EcuModel::Calibrated => EcuCoil {
                driver_r_ohm: self.coil_r_ohm,
                r_ohm: self.coil_r_ohm,
                inductance_h: self.coil_inductance_h,
                direct,
                regulator_tau_s,
            },
            EcuModel::Plant => EcuCoil {
                driver_r_ohm: plant.r_ohm,
                r_ohm: plant.resistance_ohm(),
                inductance_h: plant.inductance_h,
                direct,
                regulator_tau_s,
            },
        }
    }

    pub(crate) fn validate(&self) -> Result<(), ParamError> {
        positive("ecu.coil_r_ohm", self.coil_r_ohm, "Ω")?;
        below("ecu.coil_r_ohm", self.coil_r_ohm, 1e4, "Ω")?;
        positive("ecu.coil_inductance_h", self.coil_inductance_h, "H")?;
        below("ecu.coil_inductance_h", self.coil_inductance_h, 10.0, "H")?;
        // The plant's own plausibility bounds (a typo, not a calibration).
        positive("ecu.ki", self.ki, "N/A")?;
        below("ecu.ki", self.ki, 1e3, "N/A")?;
        positive("ecu.ks", self.ks, "N/m")?;
        below("ecu.ks", self.ks, 1e5, "N/m")?;
        non_negative("ecu.x0", self.x0, "m")?;
        below("ecu.x0", self.x0, 1.0, "m")?;
        positive("ecu.xm", self.xm, "m")?;
        below("ecu.xm", self.xm, 0.1, "m")?;
        positive("ecu.rv", self.rv, "m")?;
        below("ecu.rv", self.rv, 0.1, "m")?;
        super::in_open_range("ecu.phi_deg", self.phi_deg, 0.0, 90.0, "degrees")?;
        positive("ecu.l0", self.l0, "m")?;
        below("ecu.l0", self.l0, 1.0, "m")?;
        // The plant's checks, under the ECU's names.
        let ecu_named = |e: ParamError| match e {
            ParamError::Invalid { path, value, allowed } => ParamError::Invalid {
                path: format!("ecu.{path}"),
                value,
                allowed,
            },
            other => other,
        };
        self.caliper.validate().map_err(ecu_named)?;
        self.outlet.validate().map_err(ecu_named)?;
        self.lpa.validate().map_err(ecu_named)?;
        self.pump.validate().map_err(ecu_named)?;
        Ok(())
    }
}
