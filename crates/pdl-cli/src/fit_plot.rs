//! `pdl fit --traces --plot`: each measured trace's `p_w(t)` beside the fitted valve's, with the
//! inlet pressure it was driven by, and every trace's residuals.

use std::path::Path;

use pdl_core::trace_fit::{DynamicFit, TraceModel};

use crate::CliError;
use crate::plot::{PALETTE, Panel, Series, Style, draw as draw_panels};

/// Draw `fit` of `model`'s traces.
pub fn draw(path: &Path, model: &TraceModel, fit: &DynamicFit) -> Result<(), CliError> {
    let mpa = |t: &[f64], v: &[f64]| t.iter().zip(v).map(|(&t, &v)| (t, v * 1e-6)).collect::<Vec<_>>();
    let line = |name: &str, k: usize, points: Vec<(f64, f64)>| Series {
        name: name.to_string(),
        color: PALETTE[k % PALETTE.len()],
        points,
        style: Style::Line,
    };
    let mut panels: Vec<Panel> = model
        .traces
        .iter()
        .zip(&fit.fitted_pw_pa)
        .map(|(tr, fitted)| {
            Panel::curves(
                format!("{}: wheel pressure", tr.name),
                "time (s)",
                "pressure (MPa)",
                vec![
                    line("p_m, inlet (applied)", 0, mpa(&tr.t_s, &tr.pm_pa)),
                    line("p_w, measured", 1, mpa(&tr.t_s, &tr.pw_pa)),
                    line("p_w, fitted", 2, mpa(&tr.t_s, fitted)),
                ],
            )
        })
        .collect();
    let residuals = model
        .traces
        .iter()
        .zip(&fit.fitted_pw_pa)
        .enumerate()
        .map(|(k, (tr, fitted))| {
            let r: Vec<f64> = fitted.iter().zip(&tr.pw_pa).map(|(f, m)| (f - m) * 1e-3).collect();
            line(&tr.name, k, tr.t_s.iter().copied().zip(r).collect())
        })
        .collect();
    panels.push(Panel::curves(
        "Residuals, fitted less measured",
        "time (s)",
        "residual (kPa)",
        residuals,
    ));
    let title = format!(
        "pdl fit: {} — residual RMS {:.2} kPa",
        fit.params
            .iter()
            .map(|p| format!("{} = {:.4e} ± {:.1e} {}", p.path, p.estimate, p.se, p.unit))
            .collect::<Vec<_>>()
            .join(", "),
        fit.residual_rms_pa * 1e-3
    );
    draw_panels(path, &title, &panels)
}
