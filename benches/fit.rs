//! Criterion benchmark of the dynamic fit (docs/model.md §10.7, `pdl fit --traces`): four
//! parameters (`K_i`, `x_0`, the damping length, `C_d`) on the three identification
//! experiments with 5 kPa of noise, from the nominal valve: the flat valve (it throttles, its
//! cost is smooth) from one start on 1 and 2 threads, the default modulating valve from eight
//! Latin-hypercube starts in a box; and one residual evaluation (a run of every trace), the
//! cost of a point. What each fit finds, its runs and iterations are printed once, before the
//! timing.

// criterion_group! generates undocumented functions.
#![allow(missing_docs)]

use std::hint::black_box;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use pdl_core::batch::Workers;
use pdl_core::params::{Params, paths};
use pdl_core::trace_fit::measured::identification_experiments;
use pdl_core::trace_fit::{Bounds, FitOptions, MeasuredTrace, TraceModel, fit_dynamic};

const FITTED: [&str; 4] = ["valve.ki", "valve.x0", "valve.damping_length", "valve.cd"];

/// The plant of issue 17 (`K_i` −4 %, `x_0` +0.05 mm, damping ×0.7) with `C_d` +10 %, measured
/// by the three experiments; the model fits it from the nominal valve (the flat one of
/// docs/valve_flat.toml, or the default).
fn model(flat: bool) -> TraceModel {
    let nominal = if flat {
        Params::from_toml_str(include_str!("../docs/valve_flat.toml"), "docs/valve_flat.toml").unwrap()
    } else {
        Params::default()
    };
    let mut plant = nominal.valve.clone();
    plant.ki *= 0.96;
    plant.x0 += 0.05e-3;
    plant.damping_length *= 0.7;
    plant.cd *= 1.1;
    let traces = identification_experiments(&nominal)
        .into_iter()
        .enumerate()
        .map(|(k, mut p)| {
            p.valve = plant.clone();
            MeasuredTrace::synthetic(&format!("exp {k}"), &p, 1e-3, 5e3, 17 + k as u64).unwrap()
        })
        .collect();
    let names = FITTED.iter().map(|n| paths::resolve(n).unwrap()).collect();
    TraceModel::new(&nominal, names, traces).unwrap()
}

/// The box a line's spread would give: `K_i` 11-15 N/A, `x_0` 2.9-3.4 mm, the damping 0.5-5 mm,
/// `C_d` 0.5-0.75.
fn bounds() -> Vec<Bounds> {
    [(11.0, 15.0), (2.9e-3, 3.4e-3), (0.5e-3, 5e-3), (0.5, 0.75)]
        .iter()
        .map(|&(lo, hi)| Bounds {
            lo: Some(lo),
            hi: Some(hi),
        })
        .collect()
}

/// The fit from the nominal valve and `starts − 1` Latin-hypercube draws in the box (one start:
/// the damping bounded only).
fn fit(model: &TraceModel, jobs: usize, starts: u64) -> pdl_core::trace_fit::DynamicFit {
    let options = FitOptions {
        jobs,
        starts,
        sampling: pdl_core::batch::Sampling::Lhs,
        ..FitOptions::default()
    };
    let mut bounds = bounds();
    if starts == 1 {
        for (k, b) in bounds.iter_mut().enumerate() {
            if k != 2 {
                *b = Bounds::default();
            }
        }
    }
    fit_dynamic(model, &bounds, &options, &AtomicBool::new(false), &mut |_| {}).unwrap()
}

fn bench_fit(c: &mut Criterion) {
    // `cargo bench -- --test` (CI) only checks that the benches run.
    let testing = std::env::args().any(|a| a == "--test");
    let flat = model(true);
    let modulating = model(false);
    // What each fit finds, printed before the timing (not when only testing).
    let reports: &[(&str, &TraceModel, u64)] = if testing {
        &[]
    } else {
        &[
            ("flat", &flat, 1),
            ("default", &modulating, 1),
            ("default", &modulating, 8),
        ]
    };
    for &(valve, model, starts) in reports {
        let t0 = std::time::Instant::now();
        let once = fit(model, 2, starts);
        eprintln!(
            "{valve} valve, {} parameters, {} traces ({} samples), {starts} start(s), 2 threads: {:.2} s, {} valve runs, best start {} ({} iterations), residual RMS {:.0} Pa, {}",
            FITTED.len(),
            model.traces.len(),
            model.len(),
            t0.elapsed().as_secs_f64(),
            once.runs,
            once.best + 1,
            once.starts[once.best].iterations,
            once.residual_rms_pa,
            once.termination
        );
        for p in &once.params {
            eprintln!("  {} = {:.6e} ± {:.2e}", p.path, p.estimate, p.se);
        }
    }
    let mut g = c.benchmark_group("dynamic_fit_4_params_3_traces");
    g.sample_size(10).measurement_time(Duration::from_secs(30));
    for jobs in [1usize, 2] {
        g.bench_with_input(BenchmarkId::new("flat_valve_1_start_jobs", jobs), &jobs, |b, &jobs| {
            b.iter(|| black_box(fit(&flat, jobs, 1).cost))
        });
    }
    // `--test` (CI) only checks that the benches run: two starts there, eight when measured.
    let starts = if testing { 2 } else { 8 };
    g.bench_function("default_valve_8_starts_jobs/2", |b| {
        b.iter(|| black_box(fit(&modulating, 2, starts).cost))
    });
    g.finish();
    let model = &flat;
    let mut g = c.benchmark_group("fit_residuals_3_traces");
    let x = vec![model.values().unwrap()];
    let workers = Workers::new(1).unwrap();
    g.bench_function("one point", |b| {
        b.iter(|| black_box(model.residuals(&workers, &x)[0].as_ref().unwrap()[0]))
    });
    g.finish();
}

criterion_group!(benches, bench_fit);
criterion_main!(benches);
