//! The paper's named valve scenarios (docs/model.md §5): each case is a parameter set and a label.

use crate::error::ParamError;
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

/// The paper's vehicle-level braking scenarios (docs/model.md §5): from 80 km/h, pedal at 1.0 s.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BrakingScenario {
    /// `p_m` 0 → 2.0 MPa over 1.0-2.5 s, then held.
    Mild,
    /// `p_m` 0 → 3.0 MPa over 1.0-2.0 s, then held.
    Medium,
    /// Piecewise linear: (1.0, 0) (1.5, 2.5) (3.0, 2.5) (3.5, 1.0) (5.0, 1.0) (5.5, 3.0) (6.5, 3.0) (7.0, 1.5) MPa.
    Dynamic,
}

/// Time the driver presses the pedal in the paper's scenarios (s).
pub const PEDAL_TIME_S: f64 = 1.0;

/// Longest a braking run may last before it is cut (s).
pub const BRAKE_RUN_LIMIT_S: f64 = 60.0;

impl BrakingScenario {
    /// Every named scenario.
    pub const ALL: [BrakingScenario; 3] = [BrakingScenario::Mild, BrakingScenario::Medium, BrakingScenario::Dynamic];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            BrakingScenario::Mild => "mild",
            BrakingScenario::Medium => "medium",
            BrakingScenario::Dynamic => "dynamic",
        }
    }

    /// Look a scenario up by name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The master-cylinder pressure profile (Pa).
    pub fn pedal(self) -> Profile {
        let mpa = |pts: &[(f64, f64)]| Profile::Table {
            points: pts.iter().map(|&(t, p)| [t, p * 1e6]).collect(),
        };
        match self {
            BrakingScenario::Mild => mpa(&[(1.0, 0.0), (2.5, 2.0)]),
            BrakingScenario::Medium => mpa(&[(1.0, 0.0), (2.0, 3.0)]),
            BrakingScenario::Dynamic => mpa(&[
                (1.0, 0.0),
                (1.5, 2.5),
                (3.0, 2.5),
                (3.5, 1.0),
                (5.0, 1.0),
                (5.5, 3.0),
                (6.5, 3.0),
                (7.0, 1.5),
            ]),
        }
    }

    /// The parameters of the scenario on top of `base` (its pedal profile and run limit).
    pub fn params(self, base: &Params) -> Params {
        with_pedal(base, self.pedal())
    }

    /// Table 3 of the paper: mean deceleration (m/s²) and RMSE (MPa) for (PWM, PDL).
    pub fn paper_table3(self) -> ((f64, f64), (f64, f64)) {
        match self {
            BrakingScenario::Mild => ((1.907, 1.349e-2), (2.33, 3.105e-3)),
            BrakingScenario::Medium => ((3.18, 5.292e-2), (3.49, 5.385e-3)),
            BrakingScenario::Dynamic => ((2.06, 2.520e-2), (2.14, 2.866e-3)),
        }
    }
}

/// A braking event's pedal: where it comes from, the master-cylinder pressure against time and
/// when the driver presses it.
#[derive(Debug, Clone, PartialEq)]
pub struct Pedal {
    /// The scenario's name (`mild`) or the pedal file as given.
    pub label: String,
    /// Master-cylinder pressure against time (Pa).
    pub profile: Profile,
    /// When the pedal is first pressed (s): the KPI window starts here ([`pedal_time_s`]).
    pub pedal_time_s: f64,
}

/// The one resolver of a braking scenario for every surface: a paper scenario by name (`mild`,
/// `medium`, `dynamic`) or a pedal file `NAME.csv` (header `t_s,pm_mpa`, [`pedal_from_csv`]),
/// read within the input limits ([`crate::limits::read_input`]).
pub fn pedal(scenario: &str) -> Result<Pedal, ParamError> {
    if let Some(sc) = BrakingScenario::from_name(scenario) {
        return Ok(Pedal {
            label: sc.name().to_string(),
            profile: sc.pedal(),
            pedal_time_s: PEDAL_TIME_S,
        });
    }
    let path = std::path::Path::new(scenario);
    if !is_pedal_file(scenario) {
        return Err(ParamError::invalid(
            "scenario",
            scenario,
            "must be one of mild, medium, dynamic, or a pedal file NAME.csv (`t_s,pm_mpa` rows)",
        ));
    }
    if !path.exists() {
        return Err(ParamError::invalid(
            "scenario",
            scenario,
            "not mild, medium or dynamic, and no such pedal file",
        ));
    }
    let source = format!("scenario {}", crate::limits::echo(scenario));
    let text = crate::limits::read_input(path, &source)?;
    let profile = pedal_from_csv(&text, &source)?;
    Ok(Pedal {
        label: scenario.to_string(),
        pedal_time_s: pedal_time_s(&profile),
        profile,
    })
}

/// Whether a scenario names a pedal file rather than a scenario: it ends in `.csv` or is an
/// existing path.
pub fn is_pedal_file(scenario: &str) -> bool {
    let path = std::path::Path::new(scenario);
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) || path.exists()
}

/// `base` with the pedal profile `pedal` (Pa) and the braking run limit.
pub fn with_pedal(base: &Params, pedal: Profile) -> Params {
    let mut p = base.clone();
    p.inputs.pm_pa = pedal;
    p.inputs.t_end_s = BRAKE_RUN_LIMIT_S;
    p
}

/// The time the pedal is first pressed in a profile: the last time `p_m` is still 0 before it
/// rises (s); 0 if it starts pressed.
pub fn pedal_time_s(profile: &Profile) -> f64 {
    match profile {
        Profile::Constant { .. } => 0.0,
        Profile::Ramp { t_start_s, from, .. } => {
            if *from > 0.0 {
                0.0
            } else {
                *t_start_s
            }
        }
        Profile::Step { t_s, before, .. } => {
            if *before > 0.0 {
                0.0
            } else {
                *t_s
            }
        }
        Profile::Table { points } => {
            let first_pressed = points.iter().position(|p| p[1] > 0.0);
            match first_pressed {
                None | Some(0) => 0.0,
                Some(k) => points[k - 1][0],
            }
        }
    }
}

/// Parse a pedal file: a header `t_s,pm_mpa`, then rows of time (s, increasing) and master
/// pressure (MPa, ≥ 0); blank lines are skipped. Errors name `source_name` and the line.
pub fn pedal_from_csv(text: &str, source_name: &str) -> Result<Profile, ParamError> {
    let bad = |message: String| crate::csv_in::parse_error(source_name, message);
    let mut points: Vec<[f64; 2]> = Vec::new();
    for (lineno, row) in crate::csv_in::numeric_rows(text, source_name, &["t_s", "pm_mpa"])? {
        let (t, p) = (row[0], row[1]);
        if p < 0.0 {
            return Err(bad(format!("line {lineno}: pm_mpa {p} must be ≥ 0 MPa")));
        }
        if let Some(last) = points.last().map(|q| q[0])
            && t <= last
        {
            return Err(bad(format!(
                "line {lineno}: t_s {t} must be after the previous row's {last}"
            )));
        }
        points.push([t, p * 1e6]);
    }
    if points.is_empty() {
        return Err(bad("no data rows".into()));
    }
    Ok(Profile::Table { points })
}
