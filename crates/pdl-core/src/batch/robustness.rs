//! Table 3 under tolerances (docs/model.md §10.6): each run of the study is one manufactured
//! unit — a plant drawn from the tolerances — braked in the three scenarios by PWM and by PDL,
//! with the ECU at its nominal calibration and again end-of-line calibrated on that unit's own
//! static sweep ([`crate::fit::calibrate_end_of_line`]). The study's KPIs are named
//! `{scenario}_{controller}_{kpi}`, so `pdl mc` writes one row per unit and its percentiles are
//! the robustness table's; `pdl compare --tolerances` prints them as that table.

use std::sync::LazyLock;

use crate::braking_run;
use crate::error::PdlError;
use crate::params::{ControllerKind, Params};
use crate::scenario::{BrakingScenario, PEDAL_TIME_S};

use super::summary::StudySummary;

/// One controller with one ECU calibration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Arm {
    /// Name in the KPIs (`pwm`, `pwm_eol`, `pdl`, `pdl_eol`).
    pub name: &'static str,
    /// The controller.
    pub controller: ControllerKind,
    /// Whether the ECU is end-of-line calibrated on the unit (else at its nominal calibration).
    pub calibrated: bool,
}

/// The four arms, in column order. PWM's driver uses the ECU's coil resistance too, so it has
/// a calibrated arm as well.
pub const ARMS: [Arm; 4] = [
    Arm {
        name: "pwm",
        controller: ControllerKind::Pwm,
        calibrated: false,
    },
    Arm {
        name: "pwm_eol",
        controller: ControllerKind::Pwm,
        calibrated: true,
    },
    Arm {
        name: "pdl",
        controller: ControllerKind::Pdl,
        calibrated: false,
    },
    Arm {
        name: "pdl_eol",
        controller: ControllerKind::Pdl,
        calibrated: true,
    },
];

/// The braking KPIs reported per scenario and arm (keys of [`braking_run::SUMMARY`]).
pub const KPIS: [&str; 2] = ["rmse_mpa", "mean_decel_mps2"];

/// The end-of-line fit's results per unit: the fitted `K_i` (N/A), `x_0` (m), and the
/// residual RMS of the fit (Pa).
pub const EOL_KPIS: [&str; 3] = ["eol_ki_n_per_a", "eol_x0_m", "eol_residual_rms_pa"];

/// Every KPI name of the study, in column order: `{scenario}_{arm}_{kpi}` for the three
/// scenarios, four arms and [`KPIS`], then [`EOL_KPIS`].
pub fn metric_names() -> &'static [&'static str] {
    // Built once from the three tables rather than written out 27 times.
    static NAMES: LazyLock<Vec<&'static str>> = LazyLock::new(|| {
        let mut names: Vec<&'static str> = Vec::new();
        for sc in BrakingScenario::ALL {
            for arm in ARMS {
                for kpi in KPIS {
                    names.push(Box::leak(format!("{}_{}_{kpi}", sc.name(), arm.name).into_boxed_str()));
                }
            }
        }
        names.extend(EOL_KPIS);
        names
    });
    &NAMES
}

/// The `(scenario, arm, kpi)` of a KPI name, `None` for the end-of-line ones.
fn parse(name: &str) -> Option<(BrakingScenario, Arm, &'static str)> {
    for sc in BrakingScenario::ALL {
        for arm in ARMS {
            for kpi in KPIS {
                if name == format!("{}_{}_{kpi}", sc.name(), arm.name) {
                    return Some((sc, arm, kpi));
                }
            }
        }
    }
    None
}

/// Simulate one unit and return the named KPIs, in order: only the runs they need (the
/// end-of-line calibration only if a calibrated arm or an `eol_` KPI is asked for). A failed
/// run fails the unit, its message naming the scenario and arm.
pub fn run(unit: &Params, metrics: &[String]) -> Result<Vec<f64>, PdlError> {
    let wanted: Vec<Option<(BrakingScenario, Arm, &str)>> = metrics.iter().map(|m| parse(m)).collect();
    let needs_eol = wanted.iter().any(|w| w.is_none_or(|(_, arm, _)| arm.calibrated));
    let calibration = if needs_eol {
        Some(crate::fit::calibrate_end_of_line(unit).map_err(|e| in_context(e, "end-of-line calibration"))?)
    } else {
        None
    };
    let mut done: Vec<((BrakingScenario, Arm), braking_run::BrakingRun)> = Vec::new();
    let mut out = Vec::with_capacity(metrics.len());
    for (name, w) in metrics.iter().zip(&wanted) {
        let Some((sc, arm, kpi)) = *w else {
            let (_, fit) = calibration.as_ref().expect("computed when an eol KPI is asked for");
            out.push(match name.as_str() {
                "eol_ki_n_per_a" => fit.ki_n_per_a,
                "eol_x0_m" => fit.x0_m,
                _ => fit.residual_rms_pa,
            });
            continue;
        };
        let run = match done.iter().find(|(k, _)| *k == (sc, arm)) {
            Some((_, run)) => run,
            None => {
                let mut p = sc.params(unit);
                p.control.controller = arm.controller;
                if arm.calibrated {
                    p.ecu = calibration.as_ref().expect("computed for a calibrated arm").0.clone();
                }
                let run = braking_run::simulate(&p, PEDAL_TIME_S, &mut ())
                    .map_err(|e| in_context(e, &format!("{} {}", sc.name(), arm.name)))?;
                done.push(((sc, arm), run));
                &done.last().expect("just pushed").1
            }
        };
        let key = crate::metrics::keys::find(&braking_run::SUMMARY, kpi).expect("KPIS are summary keys");
        out.push((key.value)(run).number().unwrap_or(f64::NAN));
    }
    Ok(out)
}

/// `e` with where it happened in the unit's runs, for a parameter error (a solver error keeps
/// its kind and time, which the study counts by).
fn in_context(e: PdlError, what: &str) -> PdlError {
    match e {
        PdlError::Param(p) => PdlError::Param(crate::error::ParamError::invalid("unit", what, p.to_string())),
        solver => solver,
    }
}

/// One row of the robustness table: a scenario and an arm, the distribution of each KPI over the
/// units (P5, P50, P95).
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The scenario.
    pub scenario: BrakingScenario,
    /// The controller and its ECU.
    pub arm: Arm,
    /// Units that gave this KPI.
    pub n: u64,
    /// RMSE of the equivalent pressure against the demand (MPa): P5, P50, P95.
    pub rmse_mpa: [f64; 3],
    /// Mean deceleration (m/s²): P5, P50, P95.
    pub mean_decel_mps2: [f64; 3],
}

/// The robustness table from a study's summary: a row per scenario and arm whose KPIs the
/// study reported.
pub fn table(summary: &StudySummary) -> Vec<Row> {
    let pct = |name: &str| -> Option<(u64, [f64; 3])> {
        let m = summary.metrics.iter().find(|m| m.name == name)?;
        let at = |q: f64| {
            m.percentiles
                .iter()
                .find(|p| (p.q - q).abs() < 1e-12)
                .map_or(f64::NAN, |p| p.value)
        };
        Some((m.n, [at(0.05), at(0.5), at(0.95)]))
    };
    let mut rows = Vec::new();
    for scenario in BrakingScenario::ALL {
        for arm in ARMS {
            let name = |kpi: &str| format!("{}_{}_{kpi}", scenario.name(), arm.name);
            if let (Some((n, rmse_mpa)), Some((_, mean_decel_mps2))) =
                (pct(&name("rmse_mpa")), pct(&name("mean_decel_mps2")))
            {
                rows.push(Row {
                    scenario,
                    arm,
                    n,
                    rmse_mpa,
                    mean_decel_mps2,
                });
            }
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_are_unique() {
        let names = metric_names();
        assert_eq!(names.len(), 3 * 4 * 2 + 3);
        for (k, n) in names.iter().enumerate() {
            assert!(!names[..k].contains(n), "{n} twice");
            assert_eq!(parse(n).is_none(), n.starts_with("eol_"), "{n}");
        }
        let (sc, arm, kpi) = parse("medium_pdl_eol_rmse_mpa").unwrap();
        assert_eq!(
            (sc, arm.name, arm.calibrated, kpi),
            (BrakingScenario::Medium, "pdl_eol", true, "rmse_mpa")
        );
        assert!(parse("mild_pdl_rmse").is_none());
    }
}
