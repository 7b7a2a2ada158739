//! Criterion benchmark of the HIL plant (docs/hil.md): the mild PDL stop (10 477 ECU periods)
//! integrated at once, advanced period by period with the ECU's commands in the same process
//! (`plant::Plant`: what pausing at every sample costs), and in lockstep over UDP loopback with
//! the ECU in another thread (what the protocol and two sockets add per period). Each prints its
//! periods per second once; the real-time mode's timing is measured by `pdl plant --pacing
//! realtime` (BENCHMARKS.md, "HIL").

// criterion_group! generates undocumented functions.
#![allow(missing_docs)]

use std::hint::black_box;
use std::net::UdpSocket;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use pdl_core::braking_run::simulate;
use pdl_core::control::ControllerState;
use pdl_core::control::ecu::Ecu;
use pdl_core::params::Params;
use pdl_core::plant::{Plant, initial_measurement};
use pdl_core::scenario::{BrakingScenario, PEDAL_TIME_S};
use pdl_core::system::braking::BrakingSystem;
use pdl_hil::client::{PlantLink, run_ecu};
use pdl_hil::server::{ServeOptions, serve};

fn mild() -> Params {
    BrakingScenario::Mild.params(&Params::default())
}

/// The plant advanced by the commands of an ECU of its own; the periods it ran.
fn stepped(p: &Params) -> u64 {
    let ecu = Ecu::new(p);
    let mut memory = ControllerState::default();
    let first = ecu.sample(&initial_measurement(p), &mut memory, 0);
    let sys = BrakingSystem::with_external_ecu(p, first);
    let mut plant = Plant::new(&sys, PEDAL_TIME_S).unwrap();
    let mut periods = 1;
    while !plant.done() {
        let c = ecu.sample(&plant.measurement(), &mut memory, plant.sample());
        plant.apply(c).unwrap();
        periods += 1;
    }
    periods
}

/// The plant served on the loopback in lockstep, `pdl ecu`'s loop in another thread.
fn over_udp(p: &Params) -> u64 {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = socket.local_addr().unwrap();
    let q = p.clone();
    let ecu = std::thread::spawn(move || {
        let mut link = PlantLink::new(addr).unwrap();
        run_ecu(&mut link, &Ecu::new(&q), 30.0, &|| false).unwrap();
    });
    let stop = AtomicBool::new(false);
    let report = serve(
        p,
        &socket,
        &ServeOptions::default(),
        &stop,
        &mut std::io::sink(),
        &mut |_, _, _| {},
    )
    .unwrap();
    ecu.join().unwrap();
    report.counters.steps
}

fn report(name: &str, periods: u64, f: impl Fn() -> u64) {
    let start = Instant::now();
    let n = f();
    let s = start.elapsed().as_secs_f64();
    assert_eq!(n, periods);
    println!(
        "{name}: {n} periods in {:.3} s, {:.0} periods/s ({:.1} µs each), {:.0}× real time",
        s,
        n as f64 / s,
        s / n as f64 * 1e6,
        n as f64 * 1e-3 / s
    );
}

fn bench_hil(c: &mut Criterion) {
    let p = mild();
    let periods = stepped(&p);
    if !std::env::args().any(|a| a == "--test") {
        report("mild PDL at once", periods, || {
            simulate(&p, PEDAL_TIME_S, &mut ()).unwrap();
            periods
        });
        report("mild PDL, plant advanced by commands", periods, || stepped(&p));
        report("mild PDL, lockstep over UDP loopback", periods, || over_udp(&p));
    }
    let mut g = c.benchmark_group("hil_mild_pdl");
    g.sample_size(10).measurement_time(Duration::from_secs(8));
    g.bench_function("at_once", |b| {
        b.iter(|| black_box(simulate(&p, PEDAL_TIME_S, &mut ()).unwrap()))
    });
    g.bench_function("plant_by_commands", |b| b.iter(|| black_box(stepped(&p))));
    g.bench_function("lockstep_udp", |b| b.iter(|| black_box(over_udp(&p))));
    g.finish();
}

criterion_group!(benches, bench_hil);
criterion_main!(benches);
