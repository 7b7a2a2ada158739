//! Issue 17, item 3: the dynamic fit recovers a perturbed valve from noisy `p_w(t)` traces
//! (docs/model.md §10.7).

use std::sync::atomic::AtomicBool;

use pdl_core::batch::Sampling;
use pdl_core::params::{Params, paths};
use pdl_core::trace_fit::measured::identification_experiments;
use pdl_core::trace_fit::{Bounds, DynamicFit, FitEvent, FitOptions, MeasuredTrace, TraceModel, fit_dynamic};

/// The bench's measurement noise on `p_w` (Pa, one standard deviation).
const NOISE_PA: f64 = 5e3;

/// The fitted parameters: the static law's two and the core's damping (the valve's damping is
/// the transient flow force's, `valve.b` is 0 by default: docs/model.md §10.7).
const FITTED: [&str; 3] = ["valve.ki", "valve.x0", "valve.damping_length"];

/// The identification experiments of docs/model.md §10.7 (fig7 at 140 mA, fig9 at 190 mA, a
/// current ramp from 200 to 150 mA under 4 MPa).
fn experiments() -> Vec<Params> {
    identification_experiments(&Params::default())
}

/// Experiment `k` on `plant`, sampled every 1 ms, `p_w` with 5 kPa of noise (seed 17 + k).
fn measure(plant: &Params, exp: &Params, k: u64) -> MeasuredTrace {
    let mut p = exp.clone();
    p.valve = plant.valve.clone();
    MeasuredTrace::synthetic(&format!("exp {k}"), &p, 1e-3, NOISE_PA, 17 + k).expect("a trace")
}

/// The perturbed plant of issue 17: `K_i` −4 %, `x_0` +0.05 mm, the damping ×0.7.
fn perturbed() -> Params {
    let mut plant = Params::default();
    plant.valve.ki *= 0.96;
    plant.valve.x0 += 0.05e-3;
    plant.valve.damping_length *= 0.7;
    plant
}

/// The perturbed plant, its three noisy traces, and the model that fits them from the nominal
/// valve.
fn problem() -> (Params, TraceModel) {
    let nominal = Params::default();
    let plant = perturbed();
    let traces = experiments()
        .iter()
        .enumerate()
        .map(|(k, e)| measure(&plant, e, k as u64))
        .collect();
    let fitted = FITTED.iter().map(|n| paths::resolve(n).unwrap()).collect();
    (plant, TraceModel::new(&nominal, fitted, traces).expect("a model"))
}

/// `K_i` and `x_0` free, the damping length bounded to what a valve's geometry allows, 0.5-5 mm.
fn damping_bounded() -> [Bounds; 3] {
    [
        Bounds::default(),
        Bounds::default(),
        Bounds {
            lo: Some(0.5e-3),
            hi: Some(5e-3),
        },
    ]
}

fn check_recovered(fit: &DynamicFit, plant: &Params) {
    let truth = [plant.valve.ki, plant.valve.x0, plant.valve.damping_length];
    for (p, t) in fit.params.iter().zip(truth) {
        println!(
            "{} = {:.6e} ± {:.2e} (true {t:.6e}, {:.2} SE off; start {:.6e})",
            p.path,
            p.estimate,
            p.se,
            (p.estimate - t) / p.se,
            p.start
        );
    }
    println!(
        "residual RMS {:.0} Pa, {}, {} runs, {} iterations of the best start",
        fit.residual_rms_pa, fit.termination, fit.runs, fit.starts[fit.best].iterations
    );
    assert!(fit.converged, "{}", fit.termination);
    for (p, t) in fit.params.iter().zip(truth) {
        assert!(p.se.is_finite() && p.se > 0.0, "{}: se {}", p.path, p.se);
        assert!(
            (p.estimate - t).abs() < 2.0 * p.se,
            "{}: {} against {t} ± {}",
            p.path,
            p.estimate,
            p.se
        );
    }
    // What is left is the noise: the model is the plant.
    assert!(
        (fit.residual_rms_pa / NOISE_PA - 1.0).abs() < 0.05,
        "{}",
        fit.residual_rms_pa
    );
}

#[test]
fn the_dynamic_fit_recovers_a_perturbed_valve_within_two_standard_errors() {
    let (plant, model) = problem();
    let bounds = damping_bounded();
    let options = FitOptions {
        jobs: 2,
        ..FitOptions::default()
    };
    let fit = fit_dynamic(&model, &bounds, &options, &AtomicBool::new(false), &mut |_| {}).expect("a fit");
    check_recovered(&fit, &plant);
    // One thread gives the same fit to the last bit: the runs are pure, the map ordered.
    let serial = FitOptions { jobs: 1, ..options };
    let one = fit_dynamic(&model, &bounds, &serial, &AtomicBool::new(false), &mut |_| {}).expect("a fit");
    assert_eq!(one, fit);
    // Read back as a parameter file, the fit is the estimate.
    let back = Params::from_toml_str(&fit.params_toml(), "fit.toml").expect("a parameter file");
    assert_eq!(back.valve.ki, fit.params[0].estimate);
    assert_eq!(back.valve.x0, fit.params[1].estimate);
}

#[test]
fn multi_start_finds_the_valve_where_a_start_stops_in_a_local_minimum() {
    let (plant, model) = problem();
    // A box a line's spread would give: K_i 11-15 N/A, x_0 2.9-3.4 mm, the damping 0.5-5 mm.
    let bounds = [
        Bounds {
            lo: Some(11.0),
            hi: Some(15.0),
        },
        Bounds {
            lo: Some(2.9e-3),
            hi: Some(3.4e-3),
        },
        Bounds {
            lo: Some(0.5e-3),
            hi: Some(5e-3),
        },
    ];
    let options = FitOptions {
        jobs: 2,
        starts: 8,
        sampling: Sampling::Lhs,
        ..FitOptions::default()
    };
    let mut finished = Vec::new();
    let fit = fit_dynamic(&model, &bounds, &options, &AtomicBool::new(false), &mut |e| {
        if let FitEvent::Finished(s) = e {
            finished.push(s.cost);
        }
    })
    .expect("a fit");
    assert_eq!(finished.len(), 8);
    check_recovered(&fit, &plant);
    assert!(fit.starts.iter().all(|s| s.cost >= fit.starts[fit.best].cost));
    // Some starts end in the other valley, the damping held at its upper bound with K_i and
    // x_0 a little low: why one start is not enough.
    let rms = |cost: f64| (2.0 * cost / model.len() as f64).sqrt();
    let stuck = finished.iter().filter(|&&c| rms(c) > 1.3 * NOISE_PA).count();
    println!(
        "{stuck} of 8 starts in a local minimum; {} runs; start costs {finished:?}",
        fit.runs
    );
    assert!((1..8).contains(&stuck), "{stuck}");
}

/// How often the reported standard errors cover the truth: 20 noise draws of the same plant,
/// each fitted from the nominal start (a slow check, run by hand: `--ignored`).
#[test]
#[ignore]
fn the_standard_errors_cover_the_truth_about_as_often_as_they_should() {
    let nominal = Params::default();
    let plant = perturbed();
    let truth = [plant.valve.ki, plant.valve.x0, plant.valve.damping_length];
    let bounds = damping_bounded();
    let mut z = Vec::new();
    for draw in 0..20u64 {
        let traces = experiments()
            .iter()
            .enumerate()
            .map(|(k, e)| {
                let mut p = e.clone();
                p.valve = plant.valve.clone();
                MeasuredTrace::synthetic("exp", &p, 1e-3, NOISE_PA, 1000 * draw + k as u64).unwrap()
            })
            .collect();
        let fitted = FITTED.iter().map(|n| paths::resolve(n).unwrap()).collect();
        let model = TraceModel::new(&nominal, fitted, traces).unwrap();
        let options = FitOptions {
            jobs: 2,
            ..FitOptions::default()
        };
        let fit = fit_dynamic(&model, &bounds, &options, &AtomicBool::new(false), &mut |_| {}).unwrap();
        let zs: Vec<f64> = fit
            .params
            .iter()
            .zip(truth)
            .map(|(p, t)| (p.estimate - t) / p.se)
            .collect();
        println!("draw {draw}: rms {:.0} Pa, z {zs:.2?}", fit.residual_rms_pa);
        z.push((fit.residual_rms_pa, zs));
    }
    let near: Vec<&Vec<f64>> = z
        .iter()
        .filter(|(rms, _)| *rms < 1.1 * NOISE_PA)
        .map(|(_, z)| z)
        .collect();
    let covered = near.iter().flat_map(|z| z.iter()).filter(|z| z.abs() < 2.0).count();
    println!(
        "{} of 20 draws reached the noise; |z| < 2 in {covered} of {}",
        near.len(),
        3 * near.len()
    );
    assert!(near.len() >= 10, "{} of 20 draws reached the noise", near.len());
    assert!(covered as f64 >= 0.85 * (3 * near.len()) as f64);
}
