//! Criterion benchmark of a whole braking run: the mild scenario (about 9.5 s of driving from
//! 80 km/h) with each controller. Time per run gives the real-time factor; the throughput is in
//! accepted steps. Group `peers_hil_mild` runs pdl and diffsol side by side on the same model
//! (`--features peers`).

// criterion_group! generates undocumented functions.
#![allow(missing_docs)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
#[cfg(feature = "peers")]
use pdl_benches::diffsol_peer::{self, DiffsolMethod, Tolerance};
use pdl_core::braking_run::simulate;
use pdl_core::params::{ControllerKind, Params};
use pdl_core::scenario::{BrakingScenario, PEDAL_TIME_S};
#[cfg(feature = "peers")]
use pdl_core::{params::Method, solver::integrate, system::braking::BrakingSystem};

fn mild(c: &mut Criterion) {
    let mut group = c.benchmark_group("hil_mild");
    group.sample_size(10).measurement_time(Duration::from_secs(5));
    for controller in [ControllerKind::Pdl, ControllerKind::Pwm] {
        let mut p = BrakingScenario::Mild.params(&Params::default());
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

/// The PDL mild run with pdl's solvers and diffsol's on the same right-hand side, side by side.
#[cfg(feature = "peers")]
fn peers(c: &mut Criterion) {
    let mut group = c.benchmark_group("peers_hil_mild");
    group.sample_size(10).measurement_time(Duration::from_secs(3));
    let base = BrakingScenario::Mild.params(&Params::default());
    let t_end = base.inputs.t_end_s;
    for rtol in [1e-6, 1e-8] {
        for method in [Method::Bs3, Method::Dp5, Method::Tsit5, Method::Rodas4] {
            let mut p = base.clone();
            p.solver.method = method;
            p.solver.rtol = rtol;
            p.solver.atol = rtol;
            let sys = BrakingSystem::new(&p);
            let run = || integrate(&sys, 0.0, sys.initial_state(), t_end, &p.solver, &mut ()).unwrap();
            group.throughput(Throughput::Elements(run().stats.accepted));
            group.bench_function(
                BenchmarkId::new(format!("pdl-{}", method.name()), format!("rtol={rtol:e}")),
                |b| b.iter(|| black_box(run().y)),
            );
        }
        let sys = BrakingSystem::new(&base);
        let tol = Tolerance { rtol, atol: rtol };
        for method in [DiffsolMethod::Esdirk34, DiffsolMethod::Tsit45] {
            let run = || diffsol_peer::integrate(&sys, 0.0, sys.initial_state(), t_end, tol, method, &[]).unwrap();
            group.throughput(Throughput::Elements(run().steps as u64));
            group.bench_function(BenchmarkId::new(method.name(), format!("rtol={rtol:e}")), |b| {
                b.iter(|| black_box(run().y))
            });
        }
    }
    group.finish();
}

#[cfg(not(feature = "peers"))]
fn peers(_: &mut Criterion) {
    pdl_benches::peers_left_out("peers_hil_mild");
}

criterion_group!(benches, mild, peers);
criterion_main!(benches);
