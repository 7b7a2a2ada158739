//! The ECU's own calibration of the valve it drives (docs/model.md §10.4): the valve the PDL
//! controller's inverse law and its stable floor believe in, apart from the plant's parameters,
//! so a tolerance study of the plant leaves the ECU at its calibration.

use serde::{Deserialize, Serialize};

use super::{MagnetLaw, ParamError, ValveParams, below, non_negative, positive};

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
}

impl Default for EcuParams {
    fn default() -> Self {
        EcuParams::calibrated_to(&ValveParams::default())
    }
}

impl EcuParams {
    /// An ECU calibrated exactly to the valve `v`.
    pub fn calibrated_to(v: &ValveParams) -> Self {
        EcuParams {
            model: EcuModel::Calibrated,
            ki: v.ki,
            ks: v.ks,
            x0: v.x0,
            xm: v.xm,
            rv: v.rv,
            phi_deg: v.phi_deg,
            magnet: v.magnet,
            l0: v.l0,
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

    pub(crate) fn validate(&self) -> Result<(), ParamError> {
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
        Ok(())
    }
}
