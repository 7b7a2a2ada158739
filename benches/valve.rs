//! Criterion benchmarks of the fig7 3.5 MPa valve run: time per trajectory, with
//! `Throughput::Elements(accepted steps)` so criterion also reports steps per second, and the
//! pieces of one Rodas4 step (right-hand side, fused Jacobian, LU) against a bare step of the same
//! size on a linear system; group `peers_fig7` runs pdl and diffsol side by side (`--features peers`).
//!
//! `cargo bench -p pdl-benches` runs everything; `cargo bench -p pdl-benches -- ci` the CI-sized
//! group (10 samples).

// criterion_group! generates undocumented functions.
#![allow(missing_docs)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
#[cfg(feature = "peers")]
use pdl_benches::diffsol_peer::{self, DiffsolMethod, Tolerance};
use pdl_benches::{fig7_35, fig7_35_flat};
use pdl_core::params::{Method, SolverParams};
use pdl_core::solver::lu::Lu;
use pdl_core::solver::{integrate, stop_on_flag};
use pdl_core::system::valve::{Core, Slide, ValveMode, ValveSystem, Zone};
use pdl_core::system::{Guards, HybridSystem, MAX_GUARDS, Matrix, Vector};
use pdl_core::valve_run::simulate_system;

fn trajectory(c: &mut Criterion, group_name: &str, methods: &[Method], rtols: &[f64], ci: bool) {
    trajectory_of(c, group_name, fig7_35, methods, rtols, ci);
}

fn trajectory_of(
    c: &mut Criterion,
    group_name: &str,
    case: fn(Method, f64) -> pdl_core::params::Params,
    methods: &[Method],
    rtols: &[f64],
    ci: bool,
) {
    let mut group = c.benchmark_group(group_name);
    if ci {
        group
            .sample_size(10)
            .measurement_time(Duration::from_secs(1))
            .warm_up_time(Duration::from_millis(300));
    }
    for &method in methods {
        for &rtol in rtols {
            let p = case(method, rtol);
            let sys = ValveSystem::new(&p);
            let steps = simulate_system(&sys, &p, &mut ()).unwrap().stats.accepted;
            group.throughput(Throughput::Elements(steps));
            group.bench_with_input(BenchmarkId::new(method.name(), format!("rtol={rtol:e}")), &p, |b, p| {
                b.iter(|| black_box(simulate_system(&sys, p, &mut ()).unwrap().kpis.dp_final_pa))
            });
        }
    }
    group.finish();
}

fn fig7(c: &mut Criterion) {
    trajectory(c, "valve_fig7_3.5MPa", &Method::ALL, &[1e-6], false);
    trajectory_of(c, "valve_fig7_3.5MPa_flat", fig7_35_flat, &Method::ALL, &[1e-6], false);
    trajectory(
        c,
        "valve_fig7_3.5MPa_rtol",
        &[Method::Rodas4],
        &[1e-3, 1e-4, 1e-5, 1e-7, 1e-8, 1e-9],
        false,
    );
}

/// pdl and diffsol side by side in one run, on the same model and tolerances; which pairs match
/// in achieved error is in BENCHMARKS.md (from `benches/peers/work_precision.py`).
#[cfg(feature = "peers")]
fn peers(c: &mut Criterion) {
    let mut group = c.benchmark_group("peers_fig7");
    for rtol in [1e-6, 1e-8] {
        for method in [Method::Bs3, Method::Dp5, Method::Tsit5, Method::Dop853, Method::Rodas4] {
            let p = fig7_35(method, rtol);
            let sys = ValveSystem::new(&p);
            let steps = integrate(&sys, 0.0, sys.initial_state(), 1.5, &p.solver, &mut ())
                .unwrap()
                .stats
                .accepted;
            group.throughput(Throughput::Elements(steps));
            group.bench_function(
                BenchmarkId::new(format!("pdl-{}", method.name()), format!("rtol={rtol:e}")),
                |b| {
                    b.iter(|| {
                        black_box(
                            integrate(&sys, 0.0, sys.initial_state(), 1.5, &p.solver, &mut ())
                                .unwrap()
                                .y,
                        )
                    })
                },
            );
        }
        let p = fig7_35(Method::Rodas4, rtol);
        let sys = ValveSystem::new(&p);
        let tol = Tolerance { rtol, atol: rtol };
        for method in [DiffsolMethod::Bdf, DiffsolMethod::Esdirk34, DiffsolMethod::Tsit45] {
            let run = || diffsol_peer::integrate(&sys, 0.0, sys.initial_state(), 1.5, tol, method, &[]).unwrap();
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
    pdl_benches::peers_left_out("peers_fig7");
}

/// The cost of being stoppable (issue 14): the fig7 run with the plain recorder against the same
/// run through `stop_on_flag` (one relaxed atomic load per step, as `pdl valve` runs it), for an
/// implicit and an explicit method. Same binary, same run, so the difference is the check.
fn stop_check(c: &mut Criterion) {
    let mut group = c.benchmark_group("stop_check_fig7");
    let flag = std::sync::atomic::AtomicBool::new(false);
    for method in [Method::Rodas4, Method::Tsit5] {
        let p = fig7_35(method, 1e-6);
        let sys = ValveSystem::new(&p);
        let steps = simulate_system(&sys, &p, &mut ()).unwrap().stats.accepted;
        group.throughput(Throughput::Elements(steps));
        group.bench_function(BenchmarkId::new(method.name(), "plain"), |b| {
            b.iter(|| black_box(simulate_system(&sys, &p, &mut ()).unwrap().kpis.dp_final_pa))
        });
        group.bench_function(BenchmarkId::new(method.name(), "stop_on_flag"), |b| {
            b.iter(|| {
                black_box(
                    simulate_system(&sys, &p, &mut ((), stop_on_flag(&flag)))
                        .unwrap()
                        .kpis
                        .dp_final_pa,
                )
            })
        });
    }
    group.finish();
}

fn ci(c: &mut Criterion) {
    trajectory(c, "ci_valve_fig7", &[Method::Rodas4], &[1e-6], true);
}

/// `y' = A y` with a fixed, well-conditioned 4 × 4 `A`: the integrator's own cost per step.
struct Linear4 {
    a: Matrix<4>,
}

impl HybridSystem<4> for Linear4 {
    type Mode = ();
    const EVENT_KINDS: &'static [&'static str] = &["breakpoint"];
    const BREAKPOINT_KIND: usize = 0;
    #[inline]
    fn rhs(&self, _: f64, y: &Vector<4>, _: &()) -> Vector<4> {
        self.a * y
    }
    #[inline]
    fn rhs_jac(&self, _: f64, y: &Vector<4>, _: &(), jac: &mut Matrix<4>, dfdt: &mut Vector<4>) -> Vector<4> {
        *jac = self.a;
        dfdt.fill(0.0);
        self.a * y
    }
    fn guards(&self, _: f64, _: &Vector<4>, _: &()) -> Guards {
        [f64::INFINITY; MAX_GUARDS]
    }
    fn on_event(&self, _: f64, _: &mut Vector<4>, _: &mut (), _: usize) -> usize {
        0
    }
    fn initial_mode(&self, _: f64, _: &mut Vector<4>) {}
    fn next_breakpoint(&self, _: f64, _: &()) -> f64 {
        f64::INFINITY
    }
    fn scales(&self) -> Vector<4> {
        Vector::<4>::repeat(1.0)
    }
}

fn per_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("step_cost");
    // A bare Rodas4 step of the same size: 1000 fixed steps of a linear 4-state system.
    let lin = Linear4 {
        a: Matrix::<4>::new(
            -2.0, 1.0, 0.0, 0.0, 1.0, -3.0, 1.0, 0.0, 0.0, 1.0, -4.0, 1.0, 0.0, 0.0, 1.0, -5.0,
        ),
    };
    for method in Method::ALL {
        let opts = SolverParams {
            method,
            fixed_step_s: 1e-3,
            ..SolverParams::default()
        };
        group.throughput(Throughput::Elements(1000));
        group.bench_function(BenchmarkId::new("linear4_1000_steps", method.name()), |b| {
            b.iter(|| {
                black_box(
                    integrate(&lin, 0.0, Vector::<4>::repeat(1.0), 1.0, &opts, &mut ())
                        .unwrap()
                        .y,
                )
            })
        });
    }
    // The valve system's pieces, at a throttling state mid-ramp.
    let p = fig7_35(Method::Rodas4, 1e-6);
    let sys = ValveSystem::new(&p);
    let y = Vector::<4>::new(0.05e-3, 0.01, 4e-7, 4e-7);
    let mode = ValveMode {
        core: Core::Free,
        zone: Zone::Throttling,
        slide: Slide::Opening,
        segment: 1,
        check_open: false,
    };
    group.throughput(Throughput::Elements(1));
    group.bench_function("valve_rhs", |b| {
        b.iter(|| black_box(sys.rhs(black_box(0.3), black_box(&y), &mode)))
    });
    group.bench_function("valve_rhs_jac", |b| {
        b.iter(|| {
            let mut jac = Matrix::<4>::zeros();
            let mut dfdt = Vector::<4>::zeros();
            black_box(sys.rhs_jac(black_box(0.3), black_box(&y), &mode, &mut jac, &mut dfdt));
            black_box(jac)
        })
    });
    group.bench_function("valve_guards", |b| {
        b.iter(|| black_box(sys.guards(black_box(0.3), black_box(&y), &mode)))
    });
    let w = Matrix::<4>::identity() * 4e4 - lin.a;
    group.bench_function("lu4_factor_solve", |b| {
        b.iter(|| black_box(Lu::factor(black_box(w)).unwrap().solve(black_box(&y))))
    });
    group.finish();
}

criterion_group!(benches, fig7, per_step, peers, stop_check);
criterion_group!(ci_benches, ci);
criterion_main!(benches, ci_benches);
