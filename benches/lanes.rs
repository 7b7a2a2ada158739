//! Criterion benchmark of the lane integrator (docs/model.md §13): fig7 trajectories per second
//! on one core, the scalar path against `L` = 1, 2, 4, 8 runs in the lanes of a vector register,
//! on the unit the run-time dispatch chose (printed first) and on the narrower ones. The same
//! 64 runs of the tolerance study each time (`valve.ks` ±10 %, `ki` ±5 %, `x0`
//! ±0.05 mm, `rv` ±1 %, normal with 3σ at the tolerance), built once; criterion's elements/s
//! are trajectories/s. `PDL_BENCH_METHOD` picks the method (default dp5); `--features avx512`
//! adds the AVX-512 rows on a CPU that has it.

// criterion_group! generates undocumented functions.
#![allow(missing_docs)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use pdl_core::lanes::{Isa, detected_isa};
use pdl_core::params::{Method, Params};
use pdl_core::system::valve::ValveSystem;
use pdl_core::valve_run::{self, ValveRun};

const RUNS: usize = 64;

/// The tolerance study's first `RUNS` parameter sets: the draws `pdl mc` makes for
/// runs 0..64.
fn fig7_runs(method: Method) -> Vec<Params> {
    let study = pdl_benches::tolerance_study("fig7", RUNS as u64, method);
    (0..RUNS as u64).map(|i| study.params_of(i).1.unwrap()).collect()
}

fn checksum(runs: &[Result<ValveRun, pdl_core::PdlError>]) -> (f64, u64) {
    runs.iter().fold((0.0, 0), |(s, n), r| {
        let r = r.as_ref().unwrap();
        (s + r.kpis.dp_final_pa, n + r.stats.accepted)
    })
}

fn lanes(c: &mut Criterion) {
    let method = std::env::var("PDL_BENCH_METHOD")
        .ok()
        .map_or(Method::Dp5, |m| m.parse().expect("a method name"));
    let params = fig7_runs(method);
    let systems: Vec<ValveSystem> = params.iter().map(ValveSystem::new).collect();
    let runs: Vec<(&ValveSystem, &Params)> = systems.iter().zip(&params).collect();
    let scalar: Vec<_> = params.iter().map(|p| valve_run::simulate(p, &mut ())).collect();
    let (_, accepted) = checksum(&scalar);
    let isa = detected_isa();
    println!(
        "lanes: {} fig7 runs of {}, {} accepted steps in all; dispatch chose {}",
        RUNS,
        method.name(),
        accepted,
        isa.name()
    );
    let mut group = c.benchmark_group(format!("lanes_fig7_{}", method.name()));
    group.throughput(Throughput::Elements(RUNS as u64));
    group.measurement_time(Duration::from_secs(4));
    group.sample_size(15);
    group.bench_function("scalar", |b| {
        b.iter(|| {
            let out: Vec<_> = runs
                .iter()
                .map(|(sys, p)| valve_run::simulate_system(sys, p, &mut ()))
                .collect();
            black_box(checksum(&out))
        })
    });
    let units: Vec<Isa> = [Isa::Avx512, Isa::Avx2, Isa::Baseline]
        .into_iter()
        .filter(|u| u.natural_lanes() <= isa.natural_lanes())
        .collect();
    for unit in units {
        macro_rules! width {
            ($($l:literal)*) => {$(
                let out = valve_run::simulate_many::<$l>(&runs, Some(unit));
                assert_eq!(checksum(&out), checksum(&scalar), "lanes are the scalar path");
                group.bench_with_input(BenchmarkId::new(unit.name(), $l), &$l, |b, _| {
                    b.iter(|| black_box(checksum(&valve_run::simulate_many::<$l>(&runs, Some(unit)))))
                });
            )*};
        }
        width!(1 2 4 8);
    }
    group.finish();
}

criterion_group!(benches, lanes);
criterion_main!(benches);
