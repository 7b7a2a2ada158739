//! `pdl valve --plot`: a valve run as the paper's Figs 7-10 show one: core position, Δp and
//! `p_w` with the static law, the flow into the wheel cylinder and the core's forces against
//! time; a scenario's cases side by side in each panel.

use std::path::Path;

use pdl_core::metrics::keys::{Summary, Value};
use pdl_core::trace::ValveColumns;

use crate::CliError;
use crate::plot::{PALETTE, Panel, Series, Style, draw as draw_panels};

fn real(s: &Summary, key: &str) -> f64 {
    s.iter()
        .find(|(k, _)| *k == key)
        .and_then(|(_, v)| v.number())
        .unwrap_or(f64::NAN)
}

fn text(s: &Summary, key: &str) -> String {
    match s.iter().find(|(k, _)| *k == key) {
        Some((_, Value::Text(t))) => t.clone(),
        _ => String::new(),
    }
}

/// Draw the runs `columns` (one per case, `labels` naming them; one unnamed run alone) with
/// their summaries.
pub fn draw(path: &Path, labels: &[&str], columns: &[ValveColumns], summaries: &[Summary]) -> Result<(), CliError> {
    let t = "time (s)";
    let line = |name: String, k: usize, ts: &[f64], ys: &[f64]| Series {
        name,
        color: PALETTE[k % PALETTE.len()],
        points: ts.iter().copied().zip(ys.iter().copied()).collect(),
        style: Style::Line,
    };
    let span = |c: &ValveColumns| {
        (
            c.t_s.first().copied().unwrap_or(0.0),
            c.t_s.last().copied().unwrap_or(0.0),
        )
    };
    let panels = if columns.len() == 1 {
        let (c, s) = (&columns[0], &summaries[0]);
        let (t0, t1) = span(c);
        let law = real(s, "dp_lim_static_mpa");
        vec![
            Panel::curves(
                "Core position (0 on the seat)",
                t,
                "x (mm)",
                vec![line("x".into(), 0, &c.t_s, &c.x_mm)],
            ),
            Panel::curves(
                "Pressures",
                t,
                "pressure (MPa)",
                vec![
                    line("p_m, inlet".into(), 0, &c.t_s, &c.pm_mpa),
                    line("p_w, wheel cylinder".into(), 1, &c.t_s, &c.pw_mpa),
                    line("Δp = p_m − p_w".into(), 2, &c.t_s, &c.dp_mpa),
                    line(format!("static law {law:.3} MPa"), 4, &[t0, t1], &[law, law]),
                ],
            ),
            Panel::curves(
                "Flow into the wheel cylinder",
                t,
                "flow (cm³/s)",
                vec![line("q".into(), 0, &c.t_s, &c.q_cm3_s)],
            ),
            Panel::curves(
                "Forces on the core",
                t,
                "force (N)",
                vec![
                    line("magnet (closing)".into(), 3, &c.t_s, &c.f_magnet_n),
                    line("spring (opening)".into(), 1, &c.t_s, &c.f_spring_n),
                    line("hydraulic (opening)".into(), 0, &c.t_s, &c.f_hydraulic_n),
                ]
                .into_iter()
                .chain(
                    c.f_friction_n
                        .iter()
                        .any(|&f| f != 0.0)
                        .then(|| line("dry friction (opening)".into(), 2, &c.t_s, &c.f_friction_n)),
                )
                .collect(),
            ),
        ]
    } else {
        let each = |f: &dyn Fn(&ValveColumns) -> &[f64]| -> Vec<Series> {
            columns
                .iter()
                .zip(labels)
                .enumerate()
                .map(|(k, (c, l))| line((*l).to_string(), k, &c.t_s, f(c)))
                .collect()
        };
        let mut dp = each(&|c| &c.dp_mpa);
        let (t0, t1) = columns.first().map_or((0.0, 1.0), span);
        let laws: Vec<f64> = summaries.iter().map(|s| real(s, "dp_lim_static_mpa")).collect();
        if laws.windows(2).all(|w| (w[0] - w[1]).abs() < 1e-9) {
            dp.push(line(
                format!("static law {:.3} MPa", laws[0]),
                4,
                &[t0, t1],
                &[laws[0], laws[0]],
            ));
        }
        vec![
            Panel::curves("Core position (0 on the seat)", t, "x (mm)", each(&|c| &c.x_mm)),
            Panel::curves("Δp = p_m − p_w", t, "pressure (MPa)", dp),
            Panel::curves("Wheel-cylinder pressure p_w", t, "pressure (MPa)", each(&|c| &c.pw_mpa)),
            Panel::curves("Flow into the wheel cylinder", t, "flow (cm³/s)", each(&|c| &c.q_cm3_s)),
        ]
    };
    let heading = if columns.len() == 1 {
        let s = &summaries[0];
        format!(
            "Valve at {:.0} mA, inlet to {} MPa: Δp {:.3} MPa, {} openings, {} seat contacts",
            real(s, "current_ma"),
            real(s, "pm_plateau_mpa"),
            real(s, "dp_final_mpa"),
            real(s, "openings"),
            real(s, "seat_contacts")
        )
    } else {
        let cases: Vec<String> = summaries
            .iter()
            .map(|s| format!("{}: {} openings", text(s, "case"), real(s, "openings")))
            .collect();
        format!("Valve scenario ({})", cases.join("; "))
    };
    draw_panels(path, &heading, &panels)
}
