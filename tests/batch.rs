//! The batch engine against physics and its own guarantees: the sweep slope and the Monte
//! Carlo spread predicted by the static law, determinism whatever the threads and chunks,
//! failures recorded, and results files checked on resume.

use std::sync::atomic::AtomicBool;

use pdl_core::batch::design::{Axis, Grid, MonteCarlo, Tolerance};
use pdl_core::batch::summary::Collector;
use pdl_core::batch::{Completion, Design, RunRecord, Sampling, Study, StudyScenario, execute, table};
use pdl_core::params::{Params, paths};

fn run_all(study: &Study, jobs: usize) -> Vec<RunRecord> {
    let mut out = Vec::new();
    let cancel = AtomicBool::new(false);
    let done = execute::<pdl_core::batch::ThreadsError>(
        study,
        0..study.len(),
        jobs,
        &cancel,
        &mut |r: &[RunRecord]| {
            out.extend_from_slice(r);
            Ok(())
        },
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(done, Completion::Finished);
    out
}

/// A Monte Carlo of `scenario` over `base`, seed 2026, reporting `metrics`.
fn mc_study(scenario: &str, base: &Params, samples: u64, sampling: Sampling, tols: &[&str], metrics: &[&str]) -> Study {
    let scenario = StudyScenario::from_name(scenario).unwrap();
    let nominal = scenario.prepare(base);
    let tolerances = tols.iter().map(|t| Tolerance::parse(t, &nominal).unwrap()).collect();
    let design = Design::MonteCarlo(MonteCarlo {
        tolerances,
        samples,
        seed: 2026,
        sampling,
    });
    Study::new(base, scenario, design, metrics.iter().map(|m| m.to_string()).collect()).unwrap()
}

fn fig7_mc(samples: u64, sampling: Sampling, tols: &[&str]) -> Study {
    let metrics = ["dp_final_mpa", "dp_lim_static_mpa"];
    mc_study("fig7", &Params::default(), samples, sampling, tols, &metrics)
}

#[test]
fn raising_ks_lowers_the_limited_dp_by_the_static_law_slope() {
    let p = Params::default();
    let ks = paths::resolve("ks").unwrap();
    let values: Vec<f64> = (0..11).map(|k| 340.0 * (0.8 + 0.04 * k as f64)).collect();
    let design = Design::Sweep(Grid {
        axes: vec![Axis {
            param: ks,
            values: values.clone(),
        }],
    });
    let study = Study::new(&p, StudyScenario::Valve, design, vec!["dp_final_mpa".into()]).unwrap();
    let dp: Vec<f64> = run_all(&study, 2)
        .iter()
        .map(|r| r.outcome.as_ref().unwrap()[0] * 1e6)
        .collect();
    // Least-squares slope of the dynamic plateau against k_s.
    let n = values.len() as f64;
    let (mx, my) = (values.iter().sum::<f64>() / n, dp.iter().sum::<f64>() / n);
    let slope = values.iter().zip(&dp).map(|(x, y)| (x - mx) * (y - my)).sum::<f64>()
        / values.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
    // Static law: Δp_lim = (K_i I − k_s (x_0 + x_m)) / A_s, so dΔp/dk_s = −(x_0 + x_m)/A_s.
    let a_s = std::f64::consts::PI * p.valve.rv.powi(2) * p.valve.phi_deg.to_radians().cos().powi(2);
    let predicted = -(p.valve.x0 + p.valve.xm) / a_s;
    assert!(
        (slope / predicted - 1.0).abs() < 0.05,
        "slope {slope} Pa/(N/m), static law {predicted}"
    );
    assert!(dp.windows(2).all(|w| w[1] < w[0]), "Δp falls as k_s rises: {dp:?}");
}

#[test]
fn monte_carlo_spread_matches_the_linearised_static_law() {
    let tols = [
        "valve.ks=norm:10%",
        "valve.ki=norm:5%",
        "valve.x0=norm:±0.05mm",
        "valve.rv=norm:1%",
    ];
    let study = fig7_mc(3000, Sampling::Random, &tols);
    let records = run_all(&study, 2);
    let mut c = Collector::new(&study.metrics, None);
    records.iter().for_each(|r| c.add(r));
    let s = c.summary();
    assert_eq!(s.ok, 3000);
    let p = Params::default();
    let v = &p.valve;
    let i = 0.14;
    let a_s = std::f64::consts::PI * v.rv.powi(2) * v.phi_deg.to_radians().cos().powi(2);
    let dp = (v.ki * i - v.ks * (v.x0 + v.xm)) / a_s;
    // Sensitivities of the static law times each σ (3σ at the tolerance).
    let terms = [
        (v.x0 + v.xm) / a_s * (0.10 * v.ks / 3.0),
        i / a_s * (0.05 * v.ki / 3.0),
        v.ks / a_s * (0.05e-3 / 3.0),
        2.0 * dp / v.rv * (0.01 * v.rv / 3.0),
    ];
    let sd_lin = terms.iter().map(|t| t * t).sum::<f64>().sqrt() * 1e-6;
    for m in &s.metrics {
        // σ of a sample of 3000 has a relative standard error of 1.3 %.
        assert!(
            (m.sd / sd_lin - 1.0).abs() < 0.05,
            "{}: MC σ {} MPa, linearised {sd_lin}",
            m.name,
            m.sd
        );
        assert!((m.mean - dp * 1e-6).abs() < 0.02, "{}: mean {}", m.name, m.mean);
    }
}

#[test]
fn results_are_bit_identical_for_any_thread_count_and_sampling_is_index_pure() {
    for sampling in [Sampling::Random, Sampling::Lhs, Sampling::Sobol] {
        let study = fig7_mc(64, sampling, &["ks=norm:10%", "x0=unif:±0.05mm"]);
        let serial = run_all(&study, 1);
        for jobs in [2, 4] {
            assert_eq!(run_all(&study, jobs), serial, "{sampling:?} with {jobs} threads");
        }
        // Any run alone gives what it gave inside the study.
        assert_eq!(study.run(37), serial[37]);
    }
}

/// A worker takes many runs at a time only where they share its lanes: a braking run (tens of
/// milliseconds) or a run of a method not in lanes is a job of its own, so a chunk's handful of
/// braking runs spreads over the threads (issue 20's pieces of 64 had put each such chunk on one
/// thread: `pdl mc --scenario mild --jobs 2` took its `--jobs 1` time).
#[test]
fn only_studies_in_lanes_give_a_worker_several_runs_at_once() {
    for (scenario, method, metric, in_lanes) in [
        ("fig7", "rodas4", "dp_final_mpa", true),
        ("fig7", "dp5", "dp_final_mpa", true),
        ("fig7", "tsit5", "dp_final_mpa", false),
        ("mild", "rodas4", "rmse_mpa", false),
        ("dynamic", "dp5", "rmse_mpa", false),
    ] {
        let mut base = Params::default();
        base.solver.method = method.parse().unwrap();
        let study = mc_study(scenario, &base, 8, Sampling::Random, &["ks=norm:10%"], &[metric]);
        assert_eq!(study.runs_in_lanes(), in_lanes, "{scenario} with {method}");
        assert_eq!(study.piece_runs() > 1, in_lanes, "{scenario} with {method}");
    }
}

/// A study's chunks are whole rounds of pieces, one piece for each thread, from the first one
/// on: the first chunk of a study in lanes used to be four runs, one short piece on one thread.
#[test]
fn every_chunk_gives_each_thread_a_piece() {
    let study = fig7_mc(600, Sampling::Random, &["ks=norm:10%"]);
    let round = 2 * study.piece_runs();
    assert!(round > 4, "a study in lanes");
    let mut sizes = Vec::new();
    let done = execute::<pdl_core::batch::ThreadsError>(
        &study,
        0..study.len(),
        2,
        &AtomicBool::new(false),
        &mut |r: &[RunRecord]| {
            sizes.push(r.len() as u64);
            Ok(())
        },
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(done, Completion::Finished);
    assert_eq!(sizes.iter().sum::<u64>(), study.len());
    let (last, whole) = sizes.split_last().unwrap();
    assert!(!whole.is_empty(), "{sizes:?}: more than one chunk");
    assert_eq!(whole[0], round, "{sizes:?}");
    assert!(whole.iter().all(|n| n % round == 0), "{sizes:?}: whole rounds");
    assert!(*last <= 65_536 && *last > 0, "{sizes:?}");
}

/// With two threads a chunk is sunk while the next one computes. A cancel raised from the sink
/// (as Ctrl-C lands while a table is written) still ends the study with every run before the
/// first undone one sunk, once, in order, and the last progress at that run; a sink that fails
/// ends it with that error and nothing sunk after it.
#[test]
fn a_study_sunk_while_the_next_chunk_computes_stops_cleanly_on_cancel_and_on_a_failed_sink() {
    // Large enough that the second chunk is a full quarter second of work.
    let study = fig7_mc(4000, Sampling::Random, &["ks=norm:10%"]);
    let as_alone = |sunk: &[RunRecord]| {
        for (i, r) in sunk.iter().enumerate() {
            assert_eq!(r.index, i as u64, "sunk once each, in order");
        }
        for i in (0..sunk.len()).step_by(37).chain(sunk.len().checked_sub(1)) {
            assert_eq!(sunk[i], study.run(i as u64), "run {i} as it runs alone");
        }
    };

    let cancel = AtomicBool::new(false);
    let (mut sunk, mut calls, mut last_done) = (Vec::<RunRecord>::new(), 0, 0);
    let done = execute::<pdl_core::batch::ThreadsError>(
        &study,
        0..study.len(),
        2,
        &cancel,
        &mut |r: &[RunRecord]| {
            sunk.extend_from_slice(r);
            calls += 1;
            // The first chunk is a handful of runs; the second, sized for a quarter second,
            // is computing now.
            if calls == 1 {
                cancel.store(true, std::sync::atomic::Ordering::Relaxed);
            }
            Ok(())
        },
        &mut |p| {
            assert!(p.done >= last_done, "progress went back");
            last_done = p.done;
        },
    )
    .unwrap();
    let Completion::Cancelled { next } = done else {
        panic!("the cancel raised from the sink was not seen: {done:?}");
    };
    assert!(next < study.len(), "cancelled at {next} of {}", study.len());
    assert_eq!(sunk.len() as u64, next);
    assert_eq!(last_done, next);
    as_alone(&sunk);

    #[derive(Debug, PartialEq)]
    struct DiskFull;
    impl From<pdl_core::batch::ThreadsError> for DiskFull {
        fn from(_: pdl_core::batch::ThreadsError) -> Self {
            DiskFull
        }
    }
    // Overlapped with two threads, and serially with one.
    for jobs in [2, 1] {
        let (mut sunk, mut calls) = (Vec::<RunRecord>::new(), 0);
        let failed = execute::<DiskFull>(
            &study,
            0..study.len(),
            jobs,
            &AtomicBool::new(false),
            &mut |r: &[RunRecord]| {
                calls += 1;
                if calls == 2 {
                    return Err(DiskFull);
                }
                sunk.extend_from_slice(r);
                Ok(())
            },
            &mut |_| {},
        );
        assert_eq!(failed, Err(DiskFull), "{jobs} threads");
        assert_eq!(calls, 2, "nothing is sunk after a failed sink ({jobs} threads)");
        as_alone(&sunk);
    }
}

#[test]
fn failed_runs_are_recorded_with_their_kind_and_the_study_goes_on() {
    // A stroke toleranced so wide that some samples are negative.
    let study = fig7_mc(400, Sampling::Random, &["valve.xm=norm:±0.5mm"]);
    let records = run_all(&study, 2);
    assert_eq!(records.len(), 400);
    let failed: Vec<_> = records.iter().filter(|r| r.outcome.is_err()).collect();
    assert!(!failed.is_empty() && failed.len() < 40, "{} failed", failed.len());
    for r in &failed {
        let f = r.outcome.as_ref().unwrap_err();
        assert_eq!(f.kind, "invalid_parameters");
        assert!(f.message.contains("valve.xm") && r.inputs[0] <= 0.0, "{}", f.message);
    }
    let mut c = Collector::new(&study.metrics, None);
    records.iter().for_each(|r| c.add(r));
    assert_eq!(c.summary().failures["invalid_parameters"], failed.len() as u64);
}

#[test]
fn a_results_file_is_checked_before_it_is_resumed() {
    let study = fig7_mc(20, Sampling::Lhs, &["ks=norm:10%"]);
    let records = run_all(&study, 2);
    let mut text = format!("{}\n", table::header(&study));
    table::format_rows(&study, &records[..12], &mut text);
    let scan = |t: &str| table::scan(&study, std::io::Cursor::new(t.as_bytes().to_vec()), &mut |_| {});
    let full = scan(&text).unwrap();
    assert_eq!((full.rows, full.torn, full.good_len), (12, false, text.len() as u64));
    // A torn last line (a crash mid-write) is dropped ...
    let torn = &text[..text.len() - 7];
    let e = scan(torn).unwrap();
    assert_eq!((e.rows, e.torn), (11, true));
    // ... but a damaged complete line is corruption, not data.
    let lines: Vec<&str> = text.lines().collect();
    let swapped = format!("{}\n{}\n{}\n", lines[0], lines[2], lines[1]);
    assert!(scan(&swapped).unwrap_err().to_string().contains("line 2"));
    let garbled = text.replacen(",ok,", ",ok,x", 1);
    assert!(scan(&garbled).unwrap_err().to_string().contains("corrupted"));
    let other = fig7_mc(20, Sampling::Lhs, &["ki=norm:10%"]);
    let e = table::scan(&other, std::io::Cursor::new(text.into_bytes()), &mut |_| {}).unwrap_err();
    assert!(e.to_string().contains("header"), "{e}");
    // Values read back are the values written, bit for bit.
    let mut back = Vec::new();
    let mut t2 = format!("{}\n", table::header(&study));
    table::format_rows(&study, &records, &mut t2);
    table::scan(&study, std::io::Cursor::new(t2.into_bytes()), &mut |o| {
        back.push(o.unwrap().to_vec())
    })
    .unwrap();
    let orig: Vec<Vec<f64>> = records.iter().map(|r| r.outcome.clone().unwrap()).collect();
    assert_eq!(back, orig);
}
