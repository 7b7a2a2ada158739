//! End-of-line calibration (docs/model.md §10.5): the ECU's static law fitted to a valve's own
//! measured `(I, Δp)` points, as a production line calibrates each unit it builds.
//!
//! The law is linear in the current, `Δp = s I + c` with `s = K_i / A_s` and
//! `c = −k_s (x_0 + x_m) / A_s`, so the fit is ordinary least squares in closed form, with the
//! textbook standard errors (written out here: two sums, no optimiser or matrix library needed).
//! With the ECU's geometry (`A_s` from `ecu.rv`, `ecu.phi_deg`; `ecu.ks`, `ecu.xm`) the slope
//! gives `ecu.ki` and the intercept `ecu.x0`.

use crate::error::{ParamError, PdlError};
use crate::params::{EcuParams, Params, Profile};
use crate::physics::inlet_valve::StaticLaw;

/// One measured point of the static curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticPoint {
    /// Coil current (A).
    pub current_a: f64,
    /// Limited pressure difference (Pa).
    pub dp_pa: f64,
}

impl StaticPoint {
    /// A measured point from `i_ma` (mA, in [0, 10 000]) and `dp_mpa` (MPa, within ±100, finite),
    /// or why not: a brake valve's coil carries amperes at most, a kilobar is a typo.
    pub fn checked(i_ma: f64, dp_mpa: f64) -> Result<StaticPoint, String> {
        if !(0.0..=1e4).contains(&i_ma) {
            return Err(format!("i_ma {i_ma} must be in [0, 10000] mA"));
        }
        if dp_mpa.is_nan() || dp_mpa.abs() > 100.0 {
            return Err(format!("dp_mpa {dp_mpa} must be finite and within ±100 MPa"));
        }
        Ok(StaticPoint {
            current_a: i_ma * 1e-3,
            dp_pa: dp_mpa * 1e6,
        })
    }
}

/// Measured points from two equally long sequences (mA, MPa), checked as a file's rows are;
/// errors name the index (`i_ma[3]`).
pub fn static_points(i_ma: &[f64], dp_mpa: &[f64]) -> Result<Vec<StaticPoint>, ParamError> {
    if i_ma.len() != dp_mpa.len() {
        return Err(ParamError::invalid(
            "dp_mpa",
            dp_mpa.len() as f64,
            format!("must have as many points as i_ma ({})", i_ma.len()),
        ));
    }
    i_ma.iter()
        .zip(dp_mpa)
        .enumerate()
        .map(|(k, (&i, &dp))| {
            StaticPoint::checked(i, dp).map_err(|why| ParamError::invalid(&format!("point {k}"), i, why))
        })
        .collect()
}

/// A straight line fitted to points, with its standard errors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFit {
    /// Slope `s` (Pa/A).
    pub slope_pa_per_a: f64,
    /// Intercept `c`, the law's `Δp` at zero current (Pa).
    pub intercept_pa: f64,
    /// Standard error of the slope (Pa/A); NaN with two points.
    pub slope_se_pa_per_a: f64,
    /// Standard error of the intercept (Pa); NaN with two points.
    pub intercept_se_pa: f64,
    /// Number of points.
    pub n: usize,
}

impl LineFit {
    /// The line's `Δp` at `current_a` (Pa).
    pub fn at(&self, current_a: f64) -> f64 {
        self.intercept_pa + self.slope_pa_per_a * current_a
    }
}

/// The static fit of a valve and the ECU calibration it gives.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticFit {
    /// The line through every point.
    pub line: LineFit,
    /// Coefficient of determination (-).
    pub r2: f64,
    /// Root mean square of the residuals (Pa).
    pub residual_rms_pa: f64,
    /// Each point's residual, measured less fitted (Pa), in the file's order.
    pub residuals_pa: Vec<f64>,
    /// The lines through the rising-current and the falling-current points, when both have two
    /// currents or more.
    pub branches: Option<(LineFit, LineFit)>,
    /// Rising less falling branch at the mean current (Pa), when both exist.
    pub hysteresis_pa: Option<f64>,
    /// The fitted `K_i` (N/A): slope times the ECU's `A_s`.
    pub ki_n_per_a: f64,
    /// Its standard error (N/A).
    pub ki_se_n_per_a: f64,
    /// The fitted spring preload travel `x_0` (m), from the intercept with the ECU's `k_s`, `x_m`.
    pub x0_m: f64,
    /// Its standard error (m).
    pub x0_se_m: f64,
}

/// Parse a static-curve file: a header `i_ma,dp_mpa`, then rows of coil current (mA, ≥ 0) and
/// limited Δp (MPa), in the order measured (rising and falling sweeps allowed); blank lines
/// skipped. Errors name `source_name` and the line.
pub fn static_points_from_csv(text: &str, source_name: &str) -> Result<Vec<StaticPoint>, ParamError> {
    let bad = |message: String| crate::csv_in::parse_error(source_name, message);
    let mut points = Vec::new();
    for (lineno, row) in crate::csv_in::numeric_rows(text, source_name, &["i_ma", "dp_mpa"])? {
        points.push(StaticPoint::checked(row[0], row[1]).map_err(|why| bad(format!("line {lineno}: {why}")))?);
    }
    Ok(points)
}

/// Least squares through `points`; `None` with fewer than two distinct currents.
fn line(points: &[StaticPoint]) -> Option<LineFit> {
    let n = points.len();
    let nf = n as f64;
    let x_mean = points.iter().map(|p| p.current_a).sum::<f64>() / nf;
    let y_mean = points.iter().map(|p| p.dp_pa).sum::<f64>() / nf;
    let sxx: f64 = points.iter().map(|p| (p.current_a - x_mean).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.current_a - x_mean) * (p.dp_pa - y_mean)).sum();
    // Currents equal to rounding: no slope to fit.
    if n < 2 || sxx.is_nan() || sxx <= 1e-24 * nf * x_mean.abs().max(1e-3).powi(2) {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = y_mean - slope * x_mean;
    let ss_res: f64 = points
        .iter()
        .map(|p| (p.dp_pa - intercept - slope * p.current_a).powi(2))
        .sum();
    let s2 = if n > 2 { ss_res / (nf - 2.0) } else { f64::NAN };
    Some(LineFit {
        slope_pa_per_a: slope,
        intercept_pa: intercept,
        slope_se_pa_per_a: (s2 / sxx).sqrt(),
        intercept_se_pa: (s2 * (1.0 / nf + x_mean * x_mean / sxx)).sqrt(),
        n,
    })
}

/// Fit the static law to `points` and express it as the calibration of an ECU whose geometry
/// (`A_s`, `k_s`, `x_m`) is `ecu`'s. Needs three points or more at two currents or more.
pub fn fit_static(points: &[StaticPoint], ecu: &EcuParams) -> Result<StaticFit, ParamError> {
    if points.len() < 3 {
        return Err(ParamError::invalid(
            "points",
            points.len() as f64,
            "a static fit needs at least 3 points (2 parameters and their errors)",
        ));
    }
    let all = line(points).ok_or_else(|| {
        ParamError::invalid(
            "i_ma",
            points[0].current_a * 1e3,
            "every point has the same current; a static fit needs two currents or more",
        )
    })?;
    let residuals_pa: Vec<f64> = points.iter().map(|p| p.dp_pa - all.at(p.current_a)).collect();
    let ss_res: f64 = residuals_pa.iter().map(|r| r * r).sum();
    let y_mean = points.iter().map(|p| p.dp_pa).sum::<f64>() / points.len() as f64;
    let ss_tot: f64 = points.iter().map(|p| (p.dp_pa - y_mean).powi(2)).sum();
    let r2 = if ss_tot > 0.0 { 1.0 - ss_res / ss_tot } else { f64::NAN };
    // A point belongs to the sweep direction that reached it (the first, to the second's).
    let rising: Vec<bool> = (0..points.len())
        .map(|k| {
            let (a, b) = if k == 0 { (0, 1) } else { (k - 1, k) };
            points[b].current_a > points[a].current_a
        })
        .collect();
    let pick = |up: bool| -> Vec<StaticPoint> {
        points
            .iter()
            .zip(&rising)
            .filter(|(_, r)| **r == up)
            .map(|(p, _)| *p)
            .collect()
    };
    let branches = match (line(&pick(true)), line(&pick(false))) {
        (Some(up), Some(down)) => Some((up, down)),
        _ => None,
    };
    let x_mean = points.iter().map(|p| p.current_a).sum::<f64>() / points.len() as f64;
    let hysteresis_pa = branches.map(|(up, down)| up.at(x_mean) - down.at(x_mean));
    // The ECU's geometry turns the line into its calibration.
    // One valve for A_s, k_s and x_m: the ECU's (its calibration over the default valve).
    let v = ecu.valve(&crate::params::ValveParams::default());
    let law = StaticLaw::of_valve(&v);
    let a_s = law.pressure_area_m2;
    let preload_n = -all.intercept_pa * a_s;
    Ok(StaticFit {
        line: all,
        r2,
        residual_rms_pa: (ss_res / points.len() as f64).sqrt(),
        residuals_pa,
        branches,
        hysteresis_pa,
        ki_n_per_a: all.slope_pa_per_a * a_s,
        ki_se_n_per_a: all.slope_se_pa_per_a * a_s,
        x0_m: preload_n / v.ks - v.xm,
        x0_se_m: all.intercept_se_pa * a_s / v.ks,
    })
}

impl StaticFit {
    /// The calibration as a parameter file that `--params` reads (`[ecu] ki, x0`).
    pub fn ecu_toml(&self) -> String {
        format!(
            "# End-of-line calibration by `pdl fit --static` (docs/model.md §10.5):\n\
             # K_i = {:.6} ± {:.2e} N/A, x_0 = {:.6e} ± {:.2e} m, R² = {:.6}, residual RMS {:.3e} Pa.\n\
             [ecu]\nki = {:?}\nx0 = {:?}\n",
            self.ki_n_per_a,
            self.ki_se_n_per_a,
            self.x0_m,
            self.x0_se_m,
            self.r2,
            self.residual_rms_pa,
            self.ki_n_per_a,
            self.x0_m,
        )
    }
}

/// The end-of-line rig's coil currents (A): 120 to 210 mA in 10 mA steps, one limit each, the
/// span of limits (0.7-2.5 MPa) the ECU commands in the three braking scenarios.
pub const EOL_CURRENTS_A: [f64; 10] = [0.12, 0.13, 0.14, 0.15, 0.16, 0.17, 0.18, 0.19, 0.2, 0.21];
/// The inlet pressure the rig ramps to at each current (Pa): 6 MPa, well above the largest limit.
pub const EOL_INLET_PEAK_PA: f64 = 6e6;
/// The rig's inlet ramp (s): 2 MPa/s, slow beside the valve's 8-12 ms modulation period, so the
/// settled Δp is the quasi-static curve a production line measures.
pub const EOL_RAMP_S: f64 = 3.0;
/// The rig's wait after the ramp before it reads Δp (s).
pub const EOL_SETTLE_S: f64 = 0.4;
/// The rig's fluid temperature (°C): 20, the paper's bench. The coil sits at its reference
/// temperature `coil.temp_ref_c`, where the line also measures its resistance.
pub const EOL_FLUID_TEMP_C: f64 = 20.0;

/// The valve `unit` on the end-of-line rig (docs/model.md §10.6): the unit's own valve, fluid and
/// caliper, at the rig's conditions (fluid at [`EOL_FLUID_TEMP_C`], the coil at its reference
/// temperature), the inlet ramped from 0 to [`EOL_INLET_PEAK_PA`] over [`EOL_RAMP_S`] at one
/// current.
pub fn end_of_line_rig(unit: &Params, current_a: f64) -> Params {
    let mut p = unit.clone();
    p.fluid.temp_c = EOL_FLUID_TEMP_C;
    p.coil.temp_c = p.coil.temp_ref_c;
    p.inputs.current_a = Profile::Constant { value: current_a };
    p.inputs.pm_pa = Profile::Ramp {
        t_start_s: 0.1,
        t_end_s: 0.1 + EOL_RAMP_S,
        from: 0.0,
        to: EOL_INLET_PEAK_PA,
    };
    p.inputs.t_end_s = 0.1 + EOL_RAMP_S + EOL_SETTLE_S;
    p
}

/// The static curve the end-of-line rig measures on `unit`: the settled Δp at each of
/// [`EOL_CURRENTS_A`], noise-free (the study's spread is the plant's, not the rig's).
pub fn end_of_line_points(unit: &Params) -> Result<Vec<StaticPoint>, PdlError> {
    EOL_CURRENTS_A
        .iter()
        .map(|&current_a| {
            let run = crate::valve_run::simulate(&end_of_line_rig(unit, current_a), &mut ())?;
            Ok(StaticPoint {
                current_a,
                dp_pa: run.kpis.dp_final_pa,
            })
        })
        .collect()
}

/// The ECU of `unit` calibrated at the end of its line (docs/model.md §10.6): its static curve
/// measured on the rig and fitted ([`fit_static`], giving `ecu.ki`, `ecu.x0`), and its coil's
/// resistance measured at the reference temperature (`ecu.coil_r_ohm`); the rest of the ECU
/// is `unit.ecu` as it was. Returns the ECU and the fit.
pub fn calibrate_end_of_line(unit: &Params) -> Result<(EcuParams, StaticFit), PdlError> {
    let fit = fit_static(&end_of_line_points(unit)?, &unit.ecu)?;
    let ecu = EcuParams {
        ki: fit.ki_n_per_a,
        x0: fit.x0_m,
        coil_r_ohm: unit.coil.r_ohm,
        ..unit.ecu.clone()
    };
    Ok((ecu, fit))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;
    use crate::physics::inlet_valve::static_dp_limit_pa;

    #[test]
    fn an_exact_law_is_fitted_exactly_and_maps_back_to_the_valve() {
        let p = Params::default();
        let pts: Vec<StaticPoint> = [0.12, 0.14, 0.16, 0.18, 0.2]
            .iter()
            .map(|&i| StaticPoint {
                current_a: i,
                dp_pa: static_dp_limit_pa(&p.valve, i),
            })
            .collect();
        let f = fit_static(&pts, &p.ecu).unwrap();
        assert!((f.ki_n_per_a / p.valve.ki - 1.0).abs() < 1e-12, "{}", f.ki_n_per_a);
        assert!((f.x0_m - p.valve.x0).abs() < 1e-12, "{}", f.x0_m);
        assert!(f.residual_rms_pa < 1e-6 && (f.r2 - 1.0).abs() < 1e-12);
        // Read back as a parameter file, it is the calibration.
        let back = Params::from_toml_str(&f.ecu_toml(), "fit").unwrap();
        assert!((back.ecu.ki - f.ki_n_per_a).abs() == 0.0 && back.ecu.x0 == f.x0_m);
    }

    #[test]
    fn up_and_down_sweeps_report_their_hysteresis_with_its_sign() {
        let p = Params::default();
        let band = 17e3;
        let mut pts = Vec::new();
        for &i in &[0.12, 0.14, 0.16, 0.18, 0.2] {
            pts.push(StaticPoint {
                current_a: i,
                dp_pa: static_dp_limit_pa(&p.valve, i) + band,
            });
        }
        for &i in &[0.19, 0.17, 0.15, 0.13] {
            pts.push(StaticPoint {
                current_a: i,
                dp_pa: static_dp_limit_pa(&p.valve, i) - band,
            });
        }
        let f = fit_static(&pts, &p.ecu).unwrap();
        let h = f.hysteresis_pa.expect("both branches");
        assert!((h - 2.0 * band).abs() < 1.0, "{h}");
    }

    #[test]
    fn too_few_points_or_one_current_are_refused_by_name() {
        let ecu = Params::default().ecu;
        let pt = |i: f64| StaticPoint {
            current_a: i,
            dp_pa: 1e6,
        };
        let e = fit_static(&[pt(0.1), pt(0.2)], &ecu).unwrap_err().to_string();
        assert!(e.contains("at least 3 points"), "{e}");
        let e = fit_static(&[pt(0.1), pt(0.1), pt(0.1)], &ecu).unwrap_err().to_string();
        assert!(e.contains("same current"), "{e}");
        for bad in [
            "",
            "i_ma,dp\n1,2\n",
            "i_ma,dp_mpa\n140,nan\n",
            "i_ma,dp_mpa\n140\n",
            "i_ma,dp_mpa\n-1,1\n",
        ] {
            assert!(static_points_from_csv(bad, "f.csv").is_err(), "{bad:?}");
        }
    }
}
