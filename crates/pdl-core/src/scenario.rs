//! The paper's named valve scenarios (MODEL.md §6): each case is a parameter set and a label.

use crate::params::{Params, Profile};

/// One run of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ValveCase {
    /// What varies, e.g. `pm 3.5 MPa` or `I 170 mA`.
    pub label: String,
    /// Plateau inlet pressure (Pa).
    pub pm_plateau_pa: f64,
    /// Coil current (A).
    pub current_a: f64,
    /// The complete parameters of the run.
    pub params: Params,
}

/// A named valve scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValveScenario {
    /// Fig 7: 140 mA, inlet plateaus 1.5 / 2.5 / 3.5 / 4.5 MPa.
    Fig7,
    /// Fig 9: 3 MPa plateau, currents 130 / 150 / 170 / 190 mA.
    Fig9,
}

impl ValveScenario {
    /// Every named scenario.
    pub const ALL: [ValveScenario; 2] = [ValveScenario::Fig7, ValveScenario::Fig9];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            ValveScenario::Fig7 => "fig7",
            ValveScenario::Fig9 => "fig9",
        }
    }

    /// Look a scenario up by name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The runs of the scenario on top of `base` (its valve, fluid, caliper and solver settings;
    /// the inputs are the scenario's: ramp over 0.1-0.6 s, run to 1.5 s).
    pub fn cases(self, base: &Params) -> Vec<ValveCase> {
        let case = |pm_pa: f64, current_a: f64, label: String| {
            let mut params = base.clone();
            params.inputs.pm_pa = Profile::paper_ramp(pm_pa);
            params.inputs.current_a = Profile::Constant { value: current_a };
            params.inputs.t_end_s = 1.5;
            ValveCase {
                label,
                pm_plateau_pa: pm_pa,
                current_a,
                params,
            }
        };
        match self {
            ValveScenario::Fig7 => [1.5, 2.5, 3.5, 4.5]
                .into_iter()
                .map(|pm| case(pm * 1e6, 0.14, format!("pm {pm} MPa")))
                .collect(),
            ValveScenario::Fig9 => [130.0, 150.0, 170.0, 190.0]
                .into_iter()
                .map(|i| case(3.0e6, i * 1e-3, format!("I {i} mA")))
                .collect(),
        }
    }
}
