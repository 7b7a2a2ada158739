//! What one run of a study simulates, and the KPIs it reports: the keys of the run kind's
//! summary table that a study may report ([`crate::valve_run::SUMMARY`],
//! [`crate::braking_run::SUMMARY`]), so a study's columns are the summary's names.

use crate::braking_run;
use crate::error::{ParamError, PdlError};
use crate::metrics::keys::{self, Key};
use crate::params::{Params, Profile};
use crate::scenario::{self, BrakingScenario, ValveScenario, pedal_time_s, with_pedal};
use crate::system::valve::ValveSystem;
use crate::valve_run;

use super::robustness;

/// KPIs reported when the user names none.
const VALVE_DEFAULT: [&str; 5] = [
    "dp_final_mpa",
    "dp_lim_static_mpa",
    "settle_time_s",
    "overshoot_mpa",
    "openings",
];
const HIL_DEFAULT: [&str; 5] = [
    "rmse_mpa",
    "mean_decel_mps2",
    "stop_distance_m",
    "energy_recovered_wh",
    "regen_share",
];

/// The simulation behind each run of a study.
#[derive(Debug, Clone, PartialEq)]
pub enum StudyScenario {
    /// The valve with the parameters' own inputs (defaults: 0 → 3.5 MPa at 140 mA, fig7's case).
    Valve,
    /// One case of the paper's valve figures, e.g. `fig7-2.5` (MPa) or `fig9-170` (mA).
    ValveCase {
        /// Name as written.
        name: String,
        /// Plateau inlet pressure (Pa).
        pm_pa: f64,
        /// Coil current (A).
        current_a: f64,
    },
    /// Table 3 under tolerances (`table3`): each run one unit braked in the three scenarios by
    /// PWM and PDL, the ECU nominal and end-of-line calibrated ([`super::robustness`]).
    Table3,
    /// A braking event of the whole system from 80 km/h.
    Braking {
        /// Scenario name (`mild`, `medium`, `dynamic`) or the pedal file's name.
        name: String,
        /// Master-cylinder pressure against time (Pa).
        pedal: Profile,
    },
}

impl StudyScenario {
    /// The names [`StudyScenario::from_name`] accepts, for help and errors.
    pub const NAMES: &'static str =
        "valve, fig7 (= fig7-3.5), fig7-1.5|2.5|3.5|4.5, fig9-130|150|170|190, mild, medium, dynamic, table3";

    /// A scenario by name, or a braking event from a pedal file `NAME.csv` (the resolver every
    /// surface uses: [`scenario::pedal`]).
    pub fn from_name(name: &str) -> Result<Self, ParamError> {
        let bad = || {
            ParamError::invalid(
                "scenario",
                name,
                format!("must be one of {}, or a pedal file NAME.csv", Self::NAMES),
            )
        };
        if name == "valve" {
            return Ok(StudyScenario::Valve);
        }
        if name == "table3" {
            return Ok(StudyScenario::Table3);
        }
        if BrakingScenario::from_name(name).is_some() || scenario::is_pedal_file(name) {
            let pedal = scenario::pedal(name)?;
            return Ok(StudyScenario::Braking {
                name: pedal.label,
                pedal: pedal.profile,
            });
        }
        let (fig, arg) = match name {
            "fig7" => (ValveScenario::Fig7, "3.5"),
            _ => {
                let (head, arg) = name.split_once('-').ok_or_else(bad)?;
                (ValveScenario::from_name(head).ok_or_else(bad)?, arg)
            }
        };
        let value: f64 = arg.parse().map_err(|_| bad())?;
        let case = fig
            .cases(&Params::default())
            .into_iter()
            .find(|c| match fig {
                ValveScenario::Fig7 => (c.pm_plateau_pa * 1e-6 - value).abs() < 1e-9,
                ValveScenario::Fig9 => (c.current_a * 1e3 - value).abs() < 1e-9,
            })
            .ok_or_else(bad)?;
        Ok(StudyScenario::ValveCase {
            name: name.to_string(),
            pm_pa: case.pm_plateau_pa,
            current_a: case.current_a,
        })
    }

    /// The scenario's name.
    pub fn name(&self) -> &str {
        match self {
            StudyScenario::Valve => "valve",
            StudyScenario::Table3 => "table3",
            StudyScenario::ValveCase { name, .. } | StudyScenario::Braking { name, .. } => name,
        }
    }

    /// The nominal case in words, for a study's heading: the valve's current and inlet
    /// plateau, or the braking event's start speed, peak pedal pressure and controller.
    pub fn describe(&self, nominal: &Params) -> String {
        let i = &nominal.inputs;
        if *self == StudyScenario::Table3 {
            return format!(
                "mild, medium and dynamic braking from {} km/h, PWM and PDL, the ECU nominal and end-of-line calibrated",
                nominal.vehicle.v0_kmh
            );
        }
        if self.is_braking() {
            format!(
                "braking from {} km/h, pedal to {} MPa, {} controller",
                nominal.vehicle.v0_kmh,
                i.pm_pa.max_value() * 1e-6,
                nominal.control.controller.name()
            )
        } else {
            format!(
                "valve at {} mA, inlet to {} MPa",
                i.current_a.max_value() * 1e3,
                i.pm_pa.max_value() * 1e-6
            )
        }
    }

    /// Whether runs simulate the braking system (else the valve alone).
    pub fn is_braking(&self) -> bool {
        matches!(self, StudyScenario::Braking { .. } | StudyScenario::Table3)
    }

    /// Names of every KPI this scenario can report.
    pub fn metric_names(&self) -> Vec<&'static str> {
        if *self == StudyScenario::Table3 {
            robustness::metric_names().to_vec()
        } else if self.is_braking() {
            keys::study_names(&braking_run::SUMMARY)
        } else {
            keys::study_names(&valve_run::SUMMARY)
        }
    }

    /// Whether a sweep's slope of the KPI `name` means something (its key's `slope`).
    pub fn has_slope(&self, name: &str) -> bool {
        if *self == StudyScenario::Table3 {
            robustness::metric_names().contains(&name)
        } else if self.is_braking() {
            keys::find(&braking_run::SUMMARY, name).is_some_and(|k| k.slope)
        } else {
            keys::find(&valve_run::SUMMARY, name).is_some_and(|k| k.slope)
        }
    }

    /// The KPIs reported when none are named.
    pub fn default_metrics(&self) -> Vec<&'static str> {
        if *self == StudyScenario::Table3 {
            robustness::metric_names().to_vec()
        } else if self.is_braking() {
            HIL_DEFAULT.to_vec()
        } else {
            VALVE_DEFAULT.to_vec()
        }
    }

    /// Check KPI names against the scenario; the error lists what is available.
    pub fn check_metrics(&self, names: &[String]) -> Result<(), ParamError> {
        let all = self.metric_names();
        for n in names {
            if !all.contains(&n.as_str()) {
                return Err(ParamError::invalid(
                    "metric",
                    n,
                    format!("{} runs report {}", self.name(), all.join(", ")),
                ));
            }
        }
        Ok(())
    }

    /// `base` with the scenario's inputs: the nominal parameters that tolerances and sweep
    /// points are applied to.
    pub fn prepare(&self, base: &Params) -> Params {
        match self {
            StudyScenario::Valve | StudyScenario::Table3 => base.clone(),
            StudyScenario::ValveCase { pm_pa, current_a, .. } => {
                let mut p = base.clone();
                p.inputs.pm_pa = Profile::paper_ramp(*pm_pa);
                p.inputs.current_a = Profile::Constant { value: *current_a };
                p.inputs.t_end_s = 1.5;
                p
            }
            StudyScenario::Braking { pedal, .. } => with_pedal(base, pedal.clone()),
        }
    }

    /// Whether the scenario is one valve run ([`StudyScenario::run_valves`] runs many at once).
    pub fn is_valve(&self) -> bool {
        matches!(self, StudyScenario::Valve | StudyScenario::ValveCase { .. })
    }

    /// Simulate many parameter sets of a valve scenario at once, in the lanes of the vector unit
    /// (docs/model.md §13), and return each one's named KPIs: each [`StudyScenario::run`]'s
    /// result to the bit.
    pub fn run_valves(&self, params: &[Params], metrics: &[String]) -> Vec<Result<Vec<f64>, PdlError>> {
        debug_assert!(self.is_valve());
        let systems: Vec<ValveSystem> = params.iter().map(ValveSystem::new).collect();
        let runs: Vec<(&ValveSystem, &Params)> = systems.iter().zip(params).collect();
        valve_run::simulate_many::<STUDY_LANES>(&runs, Some(STUDY_ISA))
            .into_iter()
            .map(|r| r.map(|run| pick(&valve_run::SUMMARY, &run, metrics)))
            .collect()
    }

    /// Simulate one parameter set and return the named KPIs, in order.
    pub fn run(&self, params: &Params, metrics: &[String]) -> Result<Vec<f64>, PdlError> {
        if *self == StudyScenario::Table3 {
            robustness::run(params, metrics)
        } else if self.is_braking() {
            let run = braking_run::simulate(params, pedal_time_s(&params.inputs.pm_pa), &mut ())?;
            Ok(pick(&braking_run::SUMMARY, &run, metrics))
        } else {
            let run = valve_run::simulate(params, &mut ())?;
            Ok(pick(&valve_run::SUMMARY, &run, metrics))
        }
    }
}

/// Lanes a valve study runs in: four, on every vector unit. Four fill one AVX2 register and were
/// the fastest width for both methods (docs/model.md §13; BENCHMARKS.md, "Lanes"), and every
/// width is one more copy of the lane loop in the binary.
pub const STUDY_LANES: usize = 4;

/// The widest vector unit a valve study's lanes use: AVX2, which matters only in a build with
/// the `avx512` feature, whose AVX-512 loop was slower for both methods (docs/model.md §13;
/// BENCHMARKS.md, "Lanes"). Results do not depend on it.
pub const STUDY_ISA: crate::lanes::Isa = crate::lanes::Isa::Avx2;

/// How this process runs a valve study's lanes on this CPU: what `pdl --version` and
/// `pdl.simd()` report. Results never depend on it (docs/model.md §13); speed does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StudySimd {
    /// The widest vector unit of this CPU that this build can dispatch to.
    pub detected: crate::lanes::Isa,
    /// The unit a valve study's lanes run on: `detected`, at most [`STUDY_ISA`].
    pub used: crate::lanes::Isa,
    /// Runs side by side in one lane group ([`STUDY_LANES`]).
    pub lanes: usize,
    /// Whether the build has the AVX-512 loop (pdl-core's `avx512` feature, off by default).
    pub avx512_built: bool,
}

impl StudySimd {
    /// What this process does.
    pub fn detect() -> Self {
        StudySimd {
            detected: crate::lanes::detected_isa(),
            used: crate::lanes::dispatched_isa(Some(STUDY_ISA)),
            lanes: STUDY_LANES,
            avx512_built: cfg!(feature = "avx512"),
        }
    }
}

impl std::fmt::Display for StudySimd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "valve studies run {} runs side by side on {} (this CPU's widest unit in this build: {}; AVX-512 loop {})",
            self.lanes,
            self.used.name(),
            self.detected.name(),
            if self.avx512_built { "built" } else { "not built" }
        )
    }
}

/// The KPIs `names` of a run from its summary table.
fn pick<R>(table: &[Key<R>], run: &R, names: &[String]) -> Vec<f64> {
    names
        .iter()
        .map(|n| {
            keys::find(table, n)
                .and_then(|k| (k.value)(run).number())
                .unwrap_or(f64::NAN)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The report never names a unit wider than the study's or than the CPU's, and says it.
    #[test]
    fn the_report_names_the_study_s_unit() {
        let report = StudySimd::detect();
        assert!(report.used.natural_lanes() <= STUDY_ISA.natural_lanes());
        assert!(report.used.natural_lanes() <= report.detected.natural_lanes());
        assert_eq!(report.lanes, STUDY_LANES);
        assert!(
            report
                .to_string()
                .contains(&format!("side by side on {}", report.used.name()))
        );
    }

    #[test]
    fn names_resolve_and_cases_match_the_figures() {
        assert_eq!(StudyScenario::from_name("valve").unwrap(), StudyScenario::Valve);
        match StudyScenario::from_name("fig7").unwrap() {
            StudyScenario::ValveCase { pm_pa, current_a, .. } => {
                assert_eq!((pm_pa, current_a), (3.5e6, 0.14));
            }
            other => panic!("{other:?}"),
        }
        match StudyScenario::from_name("fig9-170").unwrap() {
            StudyScenario::ValveCase { pm_pa, current_a, .. } => assert_eq!((pm_pa, current_a), (3.0e6, 0.17)),
            other => panic!("{other:?}"),
        }
        assert!(StudyScenario::from_name("mild").unwrap().is_braking());
        for bad in ["fig7-3", "fig8", "fig9-x", "wet"] {
            let e = StudyScenario::from_name(bad).unwrap_err().to_string();
            assert!(e.contains(bad) && e.contains("fig7-1.5"), "{e}");
        }
        // The default valve inputs are fig7's 3.5 MPa case.
        let p = Params::default();
        assert_eq!(
            StudyScenario::from_name("fig7").unwrap().prepare(&p),
            StudyScenario::Valve.prepare(&p)
        );
        let e = StudyScenario::Valve
            .check_metrics(&["rmse_mpa".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("dp_final_mpa"), "{e}");
    }
}
