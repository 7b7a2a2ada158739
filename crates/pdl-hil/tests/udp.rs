//! Issue 18: the plant over UDP loopback against an ECU in another thread (docs/hil.md). Every
//! socket binds 127.0.0.1, every loop ends by itself (the plant's end, or a time-out).

use std::net::UdpSocket;
use std::sync::atomic::AtomicBool;
use std::thread;

use pdl_core::braking_run::{TracedBrakingRun, simulate_traced};
use pdl_core::control::ecu::Ecu;
use pdl_core::params::{ControllerKind, Params};
use pdl_core::scenario::{BrakingScenario, PEDAL_TIME_S};
use pdl_hil::client::{PlantLink, run_ecu};
use pdl_hil::server::{ServeOptions, ServeReport, serve};

fn mild(controller: ControllerKind) -> Params {
    let mut p = BrakingScenario::Mild.params(&Params::default());
    p.control.controller = controller;
    p
}

/// Serve `p` on a loopback port while `ecu` (given the plant's address) runs in another
/// thread; the plant's report and its message log.
fn serve_with(
    p: &Params,
    options: ServeOptions,
    ecu: impl FnOnce(std::net::SocketAddr) + Send + 'static,
) -> (ServeReport, String) {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = socket.local_addr().unwrap();
    let ecu = thread::spawn(move || ecu(addr));
    let mut log = Vec::new();
    let stop = AtomicBool::new(false);
    let report = serve(p, &socket, &options, &stop, &mut log).expect("the plant serves");
    ecu.join().expect("the ECU thread");
    (report, String::from_utf8(log).unwrap())
}

fn same_run(a: &TracedBrakingRun, b: &TracedBrakingRun) {
    let (ra, rb) = (a.run.as_ref().unwrap(), b.run.as_ref().unwrap());
    assert_eq!(format!("{:?}", ra.kpis), format!("{:?}", rb.kpis));
    assert_eq!(ra.stats, rb.stats);
    assert_eq!(format!("{:?}", a.columns), format!("{:?}", b.columns));
}

#[test]
fn lockstep_over_loopback_is_the_run_in_one_process_and_its_log_replays_it() {
    for controller in [ControllerKind::Pdl, ControllerKind::Pwm] {
        let p = mild(controller);
        let reference = simulate_traced(&p, PEDAL_TIME_S, &mut ());
        let q = p.clone();
        let (report, log) = serve_with(&p, ServeOptions::default(), move |addr| {
            let mut link = PlantLink::new(addr).unwrap();
            run_ecu(&mut link, &Ecu::new(&q), 30.0, &|| false).expect("the ECU runs to the end");
        });
        let c = report.counters;
        println!(
            "{controller:?}: {} steps, {} commands, RMSE {:.6e} MPa, counters {c:?}",
            c.steps,
            c.received,
            report.run.run.as_ref().unwrap().kpis.rmse_mpa
        );
        assert_eq!(c.received, c.steps, "one command per period");
        assert_eq!((c.missing, c.malformed, c.held, c.safe, c.late), (0, 0, 0, 0, 0));
        same_run(&reference, &report.run);
        // The log replays the trace.
        let commands = pdl_hil::log::read_commands(&log).unwrap();
        assert_eq!(commands.len() as u64, c.steps);
        let replayed = pdl_core::plant::replay(&p, PEDAL_TIME_S, &commands).unwrap();
        same_run(&reference, &replayed);
    }
}
