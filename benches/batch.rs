//! Criterion benchmark of the batch engine: trajectories per second of a Monte Carlo study of
//! the fig7 valve and of the mild braking run, with 1 and 2 worker threads, through the same
//! `execute` that `pdl mc` uses (KPIs only, nothing written). The throughput is in runs, so
//! criterion's elements/s are trajectories/s; parallel efficiency = (2-thread rate) / (2 ×
//! 1-thread rate). Group `batch_ceiling_fig7` is the machine's own ceiling in the same run: the
//! same number of nominal fig7 runs split over 1 or 2 plain threads that share nothing (no
//! rayon, no study, no results), so a VM whose two vCPUs do not give twice the work shows it
//! there and not as the batch engine's loss. Valve studies run in SIMD lanes (docs/model.md §13),
//! so the ceiling's threads run their share in the engine's lanes too (`STUDY_LANES` on
//! `STUDY_ISA`). `batch_fig7_dp5_lanes` and `batch_ceiling_fig7_dp5_lanes` are the same with DP5.

// criterion_group! generates undocumented functions.
#![allow(missing_docs)]

use std::hint::black_box;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use pdl_benches::tolerance_study;
use pdl_core::batch::scenario::{STUDY_ISA, STUDY_LANES};
use pdl_core::batch::{RunRecord, Study, StudyScenario, execute};
use pdl_core::params::{Method, Params};
use pdl_core::system::valve::ValveSystem;
use pdl_core::valve_run::{simulate_many, simulate_system};

/// Run the whole study, keeping only a checksum of the first KPI (constant memory).
fn run(study: &Study, jobs: usize) -> f64 {
    let cancel = AtomicBool::new(false);
    let mut sum = 0.0;
    execute::<pdl_core::batch::ThreadsError>(
        study,
        0..study.len(),
        jobs,
        &cancel,
        &mut |r: &[RunRecord]| {
            sum += r.iter().map(|r| r.outcome.as_ref().map_or(0.0, |v| v[0])).sum::<f64>();
            Ok(())
        },
        &mut |_| {},
    )
    .unwrap();
    sum
}

fn bench(c: &mut Criterion, group_name: &str, scenario: &str, samples: u64, secs: u64, method: Method) {
    let s = tolerance_study(scenario, samples, method);
    let mut group = c.benchmark_group(group_name);
    group.sample_size(10).measurement_time(Duration::from_secs(secs));
    group.throughput(Throughput::Elements(samples));
    for jobs in [1, 2] {
        group.bench_with_input(BenchmarkId::new("jobs", jobs), &jobs, |b, &jobs| {
            b.iter(|| black_box(run(&s, jobs)))
        });
    }
    group.finish();
}

/// `runs` nominal fig7 trajectories split over `threads` independent threads, one by one or,
/// with `lanes`, `STUDY_LANES` at a time (the study engine's width).
fn independent(runs: u64, threads: u64, method: Method, lanes: bool) -> f64 {
    let mut base = Params::default();
    base.solver.method = method;
    let p = StudyScenario::from_name("fig7").unwrap().prepare(&base);
    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                let p = &p;
                scope.spawn(move || {
                    let sys = ValveSystem::new(p);
                    if lanes {
                        let share: Vec<(&ValveSystem, &Params)> = (0..runs / threads).map(|_| (&sys, p)).collect();
                        return simulate_many::<STUDY_LANES>(&share, Some(STUDY_ISA))
                            .into_iter()
                            .map(|r| r.unwrap().kpis.dp_final_pa)
                            .sum::<f64>();
                    }
                    (0..runs / threads)
                        .map(|_| simulate_system(&sys, p, &mut ()).unwrap().kpis.dp_final_pa)
                        .sum::<f64>()
                })
            })
            .collect();
        workers.into_iter().map(|w| w.join().unwrap()).sum()
    })
}

fn ceiling(c: &mut Criterion, group_name: &str, method: Method, lanes: bool) {
    let mut group = c.benchmark_group(group_name);
    group.sample_size(10).measurement_time(Duration::from_secs(8));
    group.throughput(Throughput::Elements(2000));
    for threads in [1, 2] {
        group.bench_with_input(BenchmarkId::new("independent_threads", threads), &threads, |b, &t| {
            b.iter(|| black_box(independent(2000, t, method, lanes)))
        });
    }
    group.finish();
}

fn batch(c: &mut Criterion) {
    bench(c, "batch_fig7", "fig7", 2000, 8, Method::Rodas4);
    bench(c, "batch_mild", "mild", 8, 10, Method::Rodas4);
    ceiling(c, "batch_ceiling_fig7", Method::Rodas4, true);
    // DP5 beside its own ceiling.
    bench(c, "batch_fig7_dp5_lanes", "fig7", 2000, 8, Method::Dp5);
    ceiling(c, "batch_ceiling_fig7_dp5_lanes", Method::Dp5, true);
}

criterion_group!(benches, batch);
criterion_main!(benches);
