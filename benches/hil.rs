//! Criterion benchmark of a whole braking run: the mild scenario (about 9.5 s of driving from
//! 80 km/h) with each controller. Time per run gives the real-time factor; the throughput is in
//! accepted steps.

// criterion_group! generates undocumented functions.
#![allow(missing_docs)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use pdl_core::hil_run::simulate;
use pdl_core::params::{ControllerKind, Params};
use pdl_core::scenario::{BrakeScenario, PEDAL_TIME_S};

fn mild(c: &mut Criterion) {
    let mut group = c.benchmark_group("hil_mild");
    group.sample_size(10).measurement_time(Duration::from_secs(5));
    for controller in [ControllerKind::Pdl, ControllerKind::Pwm] {
        let mut p = BrakeScenario::Mild.params(&Params::default());
        p.control.controller = controller;
        let steps = simulate(&p, PEDAL_TIME_S, &mut ()).unwrap().stats.accepted;
        group.throughput(Throughput::Elements(steps));
        group.bench_with_input(
            BenchmarkId::from_parameter(format!("{controller:?}").to_lowercase()),
            &p,
            |b, p| b.iter(|| black_box(simulate(p, PEDAL_TIME_S, &mut ()).unwrap().kpis.rmse_mpa)),
        );
    }
    group.finish();
}

criterion_group!(benches, mild);
criterion_main!(benches);
