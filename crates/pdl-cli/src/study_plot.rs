//! `pdl sweep --plot` and `pdl mc --plot`: a study as pictures. A sweep of one parameter draws
//! each KPI against it (the simulated Δp beside the static law), of two a heat map per KPI; a
//! Monte Carlo study draws a histogram per KPI with its P5 / P50 / P95 and the `--spec` limits,
//! the yield in the title.

use std::path::Path;

use pdl_core::batch::summary::{Collector, StudySummary, histogram};
use pdl_core::batch::{Design, RunRecord, Study};

use crate::CliError;
use crate::plot::{Heat, Mark, PALETTE, Panel, Series, Style, draw};

/// Most runs a sweep's picture draws (each is a point or a cell).
pub const MAX_SWEEP_POINTS: u64 = 100_000;

/// Refuse, before any run, a picture this study cannot have.
pub fn check(study: &Study, path: &Path, resume: bool) -> Result<(), CliError> {
    crate::plot::check_png(path)?;
    let bad = |why: String| Err(CliError::Input(format!("--plot {}: {why}", path.display())));
    if let Design::Sweep(_) = study.design {
        let dims = study.design.params().len();
        if dims > 2 {
            return bad(format!("draws a sweep of one or two parameters, not {dims}"));
        }
        if study.len() > MAX_SWEEP_POINTS {
            return bad(format!(
                "draws at most {MAX_SWEEP_POINTS} runs of a sweep, not {}",
                study.len()
            ));
        }
        if resume {
            return bad("cannot draw a resumed sweep (its earlier rows are in the file, not in memory); draw it from the CSV, or run it again".into());
        }
    }
    Ok(())
}

/// The KPI values of the records, one column per KPI (NaN where a run failed).
fn columns(study: &Study, records: &[RunRecord]) -> Vec<Vec<f64>> {
    (0..study.metrics.len())
        .map(|k| {
            records
                .iter()
                .map(|r| r.outcome.as_ref().map_or(f64::NAN, |v| v[k]))
                .collect()
        })
        .collect()
}

/// Draw a sweep from its records (all of them, in run order).
pub fn sweep(study: &Study, records: &[RunRecord], path: &Path) -> Result<(), CliError> {
    let params = study.design.params();
    let kpis = columns(study, records);
    let heading = format!(
        "Sweep of {}, scenario {} ({}), {} runs",
        params.iter().map(|p| p.path).collect::<Vec<_>>().join(" × "),
        study.scenario.name(),
        study.scenario.describe(&study.nominal),
        records.len()
    );
    let axis = |p: &pdl_core::params::paths::ParamPath| format!("{} ({})", p.path, p.unit);
    let mut panels = Vec::new();
    if params.len() == 1 {
        let x: Vec<f64> = records.iter().map(|r| r.inputs[0]).collect();
        let static_law = study.metrics.iter().position(|m| m == "dp_lim_static_mpa");
        for (k, m) in study.metrics.iter().enumerate() {
            if Some(k) == static_law && study.metrics.iter().any(|m| m == "dp_final_mpa") {
                continue; // drawn beside Δp
            }
            let series = |name: &str, k: usize, c: usize| Series {
                name: name.to_string(),
                color: PALETTE[c],
                points: x.iter().copied().zip(kpis[k].iter().copied()).collect(),
                style: Style::Dots,
            };
            let mut s = vec![series(m, k, 0)];
            if m == "dp_final_mpa"
                && let Some(j) = static_law
            {
                s.push(series("static law, eq 12 (dp_lim_static_mpa)", j, 3));
            }
            panels.push(Panel::curves(m.clone(), axis(params[0]), m.clone(), s));
        }
    } else {
        // The last parameter varies fastest: columns; the first: rows.
        let xs = match &study.design {
            Design::Sweep(g) => (g.axes[1].values.clone(), g.axes[0].values.clone()),
            _ => unreachable!("checked: a sweep"),
        };
        for (k, m) in study.metrics.iter().enumerate() {
            let z: Vec<Vec<f64>> = kpis[k].chunks(xs.0.len()).map(<[f64]>::to_vec).collect();
            panels.push(Panel {
                title: m.clone(),
                x_label: axis(params[1]),
                y_label: axis(params[0]),
                series: Vec::new(),
                marks: Vec::new(),
                heat: Some(Heat {
                    xs: xs.0.clone(),
                    ys: xs.1.clone(),
                    z,
                }),
            });
        }
    }
    draw(path, &heading, &panels)
}

/// Draw a Monte Carlo study from what its collector holds (every run, resumed ones too).
pub fn monte_carlo(study: &Study, collector: &Collector, summary: &StudySummary, path: &Path) -> Result<(), CliError> {
    let mut heading = format!(
        "Monte Carlo, {} runs ({} ok), scenario {} ({})",
        summary.runs,
        summary.ok,
        study.scenario.name(),
        study.scenario.describe(&study.nominal)
    );
    if let Some(y) = &summary.yield_ {
        heading.push_str(&format!(
            "; yield {} in [{}, {}]: {:.2} %",
            y.spec.metric,
            y.spec.lo,
            y.spec.hi,
            100.0 * y.fraction
        ));
    }
    let mut panels = Vec::new();
    for (k, m) in summary.metrics.iter().enumerate() {
        let bins = histogram(collector.values(k), None);
        let width_ppm = if bins.len() > 1 {
            (0.9e6 / bins.len() as f64) as u32
        } else {
            50_000
        };
        let mut marks: Vec<Mark> = m
            .percentiles
            .iter()
            .filter(|p| [0.05, 0.5, 0.95].iter().any(|q| (p.q - q).abs() < 1e-9))
            .map(|p| Mark {
                x: p.value,
                name: format!("P{} {:.4}", (p.q * 100.0).round(), p.value),
                color: PALETTE[1],
            })
            .collect();
        if let Some(y) = summary.yield_.as_ref().filter(|y| y.spec.metric == m.name) {
            for (x, side) in [(y.spec.lo, "spec low"), (y.spec.hi, "spec high")] {
                marks.push(Mark {
                    x,
                    name: format!("{side} {x}"),
                    color: PALETTE[3],
                });
            }
        }
        panels.push(Panel {
            title: format!("{}: mean {:.4}, sd {:.3e}", m.name, m.mean, m.sd),
            x_label: m.name.clone(),
            y_label: "runs".into(),
            series: vec![Series {
                name: format!("{} runs", m.n),
                color: PALETTE[0],
                points: bins.iter().map(|&(x, c)| (x, c as f64)).collect(),
                style: Style::Bars { width_ppm },
            }],
            marks,
            heat: None,
        });
    }
    draw(path, &heading, &panels)
}
