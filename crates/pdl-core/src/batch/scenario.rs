//! What one run of a study simulates, and the KPIs it reports (the same names as the CLI's JSON).

use crate::braking_run::{self, BrakingRun};
use crate::error::{ParamError, PdlError};
use crate::params::{Params, Profile};
use crate::scenario::{BrakingScenario, ValveScenario, pedal_time_s, with_pedal};
use crate::valve_run::{self, ValveRun};

/// A KPI a study can report, with its unit in the name.
#[derive(Debug, Clone, Copy)]
pub struct Metric<R> {
    /// Column name, e.g. `dp_final_mpa`.
    pub name: &'static str,
    /// What it is.
    pub doc: &'static str,
    /// Its value in a finished run.
    pub value: fn(&R) -> f64,
}

/// KPIs of a valve run.
pub const VALVE_METRICS: [Metric<ValveRun>; 12] = [
    Metric {
        name: "dp_final_mpa",
        doc: "limited Δp = p_m − p_w at the end",
        value: |r| r.kpis.dp_final_pa * 1e-6,
    },
    Metric {
        name: "pw_final_mpa",
        doc: "wheel pressure at the end",
        value: |r| r.kpis.pw_final_pa * 1e-6,
    },
    Metric {
        name: "dp_lim_static_mpa",
        doc: "static law eq 12 at the final current",
        value: |r| r.kpis.dp_lim_static_pa * 1e-6,
    },
    Metric {
        name: "settle_time_s",
        doc: "Δp within ±2 % of its final value from",
        value: |r| r.kpis.settle_time_s,
    },
    Metric {
        name: "overshoot_mpa",
        doc: "peak Δp after lift-off less the final",
        value: |r| r.kpis.overshoot_pa * 1e-6,
    },
    Metric {
        name: "openings",
        doc: "valve openings (lift-offs)",
        value: |r| r.kpis.openings as f64,
    },
    Metric {
        name: "modulation_period_s",
        doc: "mean time between openings (NaN with fewer than 2)",
        value: |r| r.kpis.modulation_period_s,
    },
    Metric {
        name: "x_min_mm",
        doc: "smallest core position",
        value: |r| r.kpis.x_min_m * 1e3,
    },
    Metric {
        name: "x_max_mm",
        doc: "largest core position",
        value: |r| r.kpis.x_max_m * 1e3,
    },
    Metric {
        name: "volume_error_rel",
        doc: "fluid volume closure error",
        value: |r| r.kpis.volume_error_rel,
    },
    Metric {
        name: "steps",
        doc: "accepted solver steps",
        value: |r| r.stats.accepted as f64,
    },
    Metric {
        name: "rhs_evals",
        doc: "right-hand-side evaluations",
        value: |r| r.stats.rhs_evals as f64,
    },
];

/// KPIs of a braking (HIL) run.
pub const BRAKING_METRICS: [Metric<BrakingRun>; 13] = [
    Metric {
        name: "rmse_mpa",
        doc: "blending error, eq 32",
        value: |r| r.kpis.rmse_mpa,
    },
    Metric {
        name: "mean_decel_mps2",
        doc: "mean deceleration, pedal to standstill",
        value: |r| r.kpis.mean_decel_mps2,
    },
    Metric {
        name: "mfdd_mps2",
        doc: "mean fully developed deceleration (R13-H)",
        value: |r| r.kpis.mfdd_mps2,
    },
    Metric {
        name: "stop_distance_m",
        doc: "distance from the pedal to standstill",
        value: |r| r.kpis.stop_distance_m,
    },
    Metric {
        name: "stop_time_s",
        doc: "time from the pedal to standstill",
        value: |r| r.kpis.stop_time_s,
    },
    Metric {
        name: "energy_recovered_wh",
        doc: "energy into the battery",
        value: |r| r.kpis.energy_recovered_wh,
    },
    Metric {
        name: "regen_share",
        doc: "motor share of the braking work",
        value: |r| r.kpis.regen_share,
    },
    Metric {
        name: "pw_estimate_rmse_mpa",
        doc: "error of the sensorless estimate p_m − p_regen",
        value: |r| r.kpis.pw_estimate_rmse_mpa,
    },
    Metric {
        name: "current_max_ma",
        doc: "largest modulating inlet current",
        value: |r| r.kpis.current_max_ma,
    },
    Metric {
        name: "energy_balance_error_rel",
        doc: "energy closure error",
        value: |r| r.kpis.energy_balance_error_rel,
    },
    Metric {
        name: "volume_error_rel",
        doc: "fluid volume closure error",
        value: |r| r.kpis.volume_error_rel,
    },
    Metric {
        name: "stopped",
        doc: "1 if the car came to rest",
        value: |r| f64::from(u8::from(r.stopped)),
    },
    Metric {
        name: "steps",
        doc: "accepted solver steps",
        value: |r| r.stats.accepted as f64,
    },
];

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
        "valve, fig7 (= fig7-3.5), fig7-1.5|2.5|3.5|4.5, fig9-130|150|170|190, mild, medium, dynamic";

    /// A named scenario (pedal files are made with [`StudyScenario::Braking`] directly).
    pub fn from_name(name: &str) -> Result<Self, ParamError> {
        let bad = || ParamError::invalid("--scenario", name, format!("must be one of {}", Self::NAMES));
        if name == "valve" {
            return Ok(StudyScenario::Valve);
        }
        if let Some(b) = BrakingScenario::from_name(name) {
            return Ok(StudyScenario::Braking {
                name: name.to_string(),
                pedal: b.pedal(),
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
            StudyScenario::ValveCase { name, .. } | StudyScenario::Braking { name, .. } => name,
        }
    }

    /// Whether runs simulate the braking system (else the valve alone).
    pub fn is_braking(&self) -> bool {
        matches!(self, StudyScenario::Braking { .. })
    }

    /// Names of every KPI this scenario can report.
    pub fn metric_names(&self) -> Vec<&'static str> {
        if self.is_braking() {
            BRAKING_METRICS.iter().map(|m| m.name).collect()
        } else {
            VALVE_METRICS.iter().map(|m| m.name).collect()
        }
    }

    /// The KPIs reported when none are named.
    pub fn default_metrics(&self) -> Vec<&'static str> {
        if self.is_braking() {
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
                    "--metric",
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
            StudyScenario::Valve => base.clone(),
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

    /// Simulate one parameter set and return the named KPIs, in order.
    pub fn run(&self, params: &Params, metrics: &[String]) -> Result<Vec<f64>, PdlError> {
        fn pick<R>(table: &[Metric<R>], run: &R, names: &[String]) -> Vec<f64> {
            names
                .iter()
                .map(|n| table.iter().find(|m| m.name == n).map_or(f64::NAN, |m| (m.value)(run)))
                .collect()
        }
        if self.is_braking() {
            let run = braking_run::simulate(params, pedal_time_s(&params.inputs.pm_pa), &mut ())?;
            Ok(pick(&BRAKING_METRICS, &run, metrics))
        } else {
            let run = valve_run::simulate(params, &mut ())?;
            Ok(pick(&VALVE_METRICS, &run, metrics))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
