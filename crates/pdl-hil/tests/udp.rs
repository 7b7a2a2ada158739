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
    let report = serve(p, &socket, &options, &stop, &mut log, &mut |_, _, _| {}).expect("the plant serves");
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

/// An ECU that answers like `pdl ecu` until `die_at_s` of simulation, then stops dead (its
/// thread returns, its socket closes, as a killed process's would).
fn ecu_until(p: &Params, die_at_s: f64) -> impl FnOnce(std::net::SocketAddr) + Send + 'static {
    let ecu = Ecu::new(p);
    move |addr| {
        let mut link = PlantLink::new(addr).unwrap();
        let mut memory = pdl_core::control::ControllerState::default();
        loop {
            match link.next(30.0).unwrap() {
                pdl_hil::client::Event::End => return,
                pdl_hil::client::Event::Sensors { seq, sensors } => {
                    if sensors.t_s >= die_at_s {
                        return;
                    }
                    let c = ecu.sample(&sensors.measurements(), &mut memory, seq);
                    link.send(seq, sensors.t_s, &c).unwrap();
                }
            }
        }
    }
}

#[test]
fn an_ecu_dead_at_3_s_leaves_the_plant_safe_within_the_watchdog_and_the_car_stops() {
    let p = mild(ControllerKind::Pdl);
    let options = ServeOptions {
        command_timeout_s: 0.05,
        ..ServeOptions::default()
    };
    let nominal = simulate_traced(&p, PEDAL_TIME_S, &mut ()).run.unwrap();
    let (report, _) = serve_with(&p, options, ecu_until(&p, 3.0));
    let run = report.run.run.as_ref().unwrap();
    let c = report.counters;
    let (last, safe) = (report.last_received_s.unwrap(), report.first_safe_s.unwrap());
    let dt = 1.0 / p.control.sample_hz;
    println!(
        "ECU dead at 3 s: last command for {last:.3} s, safe from {safe:.3} s; stopped in {:.2} m ({:.2} m with the ECU), {:.2} s; counters {c:?}",
        run.kpis.stop_distance_m, nominal.kpis.stop_distance_m, run.kpis.stop_time_s
    );
    assert!(run.stopped, "the car stops on its hydraulics");
    assert!((last - (3.0 - dt)).abs() < 1e-9, "{last}");
    // Held for 9 periods, safe from the 10th: within the 10 ms watchdog.
    let watchdog_s = f64::from(options.watchdog_periods) * dt;
    assert!(safe - last <= watchdog_s + 1e-9, "{safe} − {last} > {watchdog_s}");
    assert_eq!(c.held, u64::from(options.watchdog_periods) - 1);
    assert_eq!(c.watchdog_trips, 1);
    assert_eq!(c.held + c.safe, c.missing);
    // In the safe state the motor lets go and the open inlet gives the wheel the pedal.
    let cols = &report.run.columns;
    let after = cols.t_s.iter().position(|&t| t > safe + 0.5).unwrap();
    assert!(
        cols.t_motor_nm[after..].iter().all(|&t| t.abs() < 1.0),
        "motor torque gone"
    );
    let gap = (after..cols.t_s.len())
        .map(|i| (cols.pm_mpa[i] - cols.pw_mpa[i]).abs())
        .fold(0.0, f64::max);
    assert!(gap < 0.05, "p_w follows p_m within {gap} MPa");
    assert!(run.kpis.stop_distance_m > nominal.kpis.stop_distance_m - 5.0);
}

#[test]
fn a_restarted_ecu_says_hello_and_the_plant_resumes_with_it() {
    let p = mild(ControllerKind::Pdl);
    let options = ServeOptions {
        command_timeout_s: 0.2,
        ..ServeOptions::default()
    };
    let first = ecu_until(&p, 3.0);
    let q = p.clone();
    let (report, log) = serve_with(&p, options, move |addr| {
        first(addr);
        // The restarted ECU: a new port, a fresh memory, from the sample the plant is at.
        let mut link = PlantLink::new(addr).unwrap();
        run_ecu(&mut link, &Ecu::new(&q), 30.0, &|| false).unwrap();
    });
    let c = report.counters;
    println!("restart: counters {c:?}");
    assert_eq!(c.reconnects, 1);
    // The restarted ECU's hello comes within a period's wait: no period or only a few are
    // missed, none reaches the watchdog.
    assert!(c.missing < u64::from(options.watchdog_periods), "{c:?}");
    assert_eq!(c.safe, 0, "back before the watchdog acted");
    assert!(report.run.run.as_ref().unwrap().stopped);
    // After the restart every period runs on the new ECU's commands, to the car's stop.
    let rows: Vec<&str> = log.lines().skip(1 + 3000 + c.missing as usize).collect();
    assert!(rows.len() > 1000, "{} rows after the restart", rows.len());
    assert!(rows.iter().all(|l| l.contains(",received,")));
}

/// SplitMix64: the fuzzer's bytes, seeded, so a failure replays.
struct Mix(u64);

impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// Malformed datagrams of every kind the decoder refuses, from a thrower that never said hello
/// (its well-formed ones are strays), sent in bursts the plant can drain.
fn throw(addr: std::net::SocketAddr, n: u64, template: &[u8], seed: u64) -> [u64; 2] {
    use pdl_hil::protocol::{FRAME_BYTES, HEADER_BYTES};
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut rng = Mix(seed);
    let (mut malformed, mut stray) = (0, 0);
    for i in 0..n {
        let mut d = template.to_vec();
        match rng.below(6) {
            // Random bytes of a random length, up to twice the largest datagram.
            0 => {
                d = (0..rng.below(650)).map(|_| rng.next() as u8).collect();
                if d.len() >= 4 && d[..4] == pdl_hil::protocol::MAGIC {
                    d[0] ^= 1;
                }
            }
            // Truncated anywhere.
            1 => d.truncate(rng.below(d.len() as u64) as usize),
            // Oversized: trailing bytes, or a jumbo.
            2 => {
                if rng.below(2) == 0 {
                    d.extend((0..1 + rng.below(200)).map(|_| rng.next() as u8));
                } else {
                    d = vec![0xA5; 1400];
                }
            }
            // A header field wrong: version, kind, frame count.
            3 => {
                let at = [4usize, 6, 7][rng.below(3) as usize];
                d[at] = d[at].wrapping_add(1 + rng.below(200) as u8);
            }
            // A frame wrong: its id, its length, a flag or count byte out of range.
            4 => {
                let f = HEADER_BYTES + FRAME_BYTES * rng.below(4) as usize;
                match rng.below(3) {
                    0 => d[f] ^= 0x10,
                    1 => d[f + 4] = d[f + 4].wrapping_add(1),
                    _ => d[HEADER_BYTES + FRAME_BYTES + 8 + 19] = 3 + rng.below(250) as u8,
                }
            }
            // Well formed, from an address that never said hello.
            _ => {
                stray += 1;
                socket.send_to(&d, addr).unwrap();
                continue;
            }
        }
        malformed += 1;
        socket.send_to(&d, addr).unwrap();
        if i % 32 == 31 {
            thread::sleep(std::time::Duration::from_micros(100));
        }
    }
    [malformed, stray]
}

/// UDP datagrams this machine's kernel has dropped on receipt since boot (`InErrors` of
/// `/proc/net/snmp`: a full receive buffer, mostly), or `None` where that table is not readable.
/// Loopback drops a datagram when the receiver is descheduled longer than its buffer lasts,
/// which a loaded 2-core machine does; the count says how many the plant never saw.
fn udp_receive_drops() -> Option<u64> {
    let table = std::fs::read_to_string("/proc/net/snmp").ok()?;
    let mut rows = table.lines().filter(|l| l.starts_with("Udp:"));
    let (names, values) = (rows.next()?, rows.next()?);
    let at = names.split_whitespace().position(|n| n == "InErrors")?;
    values.split_whitespace().nth(at)?.parse().ok()
}

#[test]
fn a_hundred_thousand_bad_datagrams_are_counted_and_cost_no_step() {
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::{Arc, Barrier};
    let p = mild(ControllerKind::Pdl);
    let reference = simulate_traced(&p, PEDAL_TIME_S, &mut ());
    const THROWN: u64 = 80_000;
    const REPLAYED: u64 = 20_000;
    let ecu = Ecu::new(&p);
    let thrown = Arc::new([AtomicU64::new(0), AtomicU64::new(0)]);
    let counted_thrown = Arc::clone(&thrown);
    let options = ServeOptions {
        // The ECU pauses while the datagrams fly: a period may wait that long.
        command_timeout_s: 120.0,
        ..ServeOptions::default()
    };
    let start = std::time::Instant::now();
    let drops_before = udp_receive_drops();
    let (report, _) = serve_with(&p, options, move |addr| {
        let mut link = PlantLink::new(addr).unwrap();
        let mut memory = pdl_core::control::ControllerState::default();
        let mut sent = Vec::new();
        let mut buf = Vec::new();
        let barrier = Arc::new(Barrier::new(2));
        loop {
            match link.next(120.0).unwrap() {
                pdl_hil::client::Event::End => break,
                pdl_hil::client::Event::Sensors { seq, sensors } => {
                    if sent.len() as u64 > seq {
                        // Sent again by the plant: answer again.
                        let (t, c) = sent[seq as usize];
                        link.send(seq, t, &c).unwrap();
                        continue;
                    }
                    let c = ecu.sample(&sensors.measurements(), &mut memory, seq);
                    if seq == 2000 {
                        // Mid-run, with the plant waiting for this answer: the thrower's
                        // datagrams, and this ECU's own replays of old and future commands.
                        pdl_hil::protocol::encode(
                            &pdl_hil::protocol::Message::Command {
                                seq,
                                t_s: sensors.t_s,
                                command: c,
                            },
                            &mut buf,
                        );
                        let template = buf.clone();
                        let b = Arc::clone(&barrier);
                        let counts = Arc::clone(&counted_thrown);
                        let thrower = thread::spawn(move || {
                            b.wait();
                            let [m, s] = throw(addr, THROWN, &template, 18);
                            counts[0].store(m, Ordering::SeqCst);
                            counts[1].store(s, Ordering::SeqCst);
                        });
                        barrier.wait();
                        thrower.join().unwrap();
                        for r in 0..REPLAYED {
                            let old = (r % 2000) as usize;
                            let (s, t, cmd) = if r % 4 == 3 {
                                (seq + 1 + r, sensors.t_s, c)
                            } else {
                                (old as u64, sent[old].0, sent[old].1)
                            };
                            link.send(s, t, &cmd).unwrap();
                            if r % 32 == 31 {
                                thread::sleep(std::time::Duration::from_micros(100));
                            }
                        }
                    }
                    link.send(seq, sensors.t_s, &c).unwrap();
                    sent.push((sensors.t_s, c));
                }
            }
        }
    });
    let c = report.counters;
    // Dropped by the kernel on this machine while the test ran (other sockets' drops too, which
    // only loosen the bound below).
    let dropped = drops_before.zip(udp_receive_drops()).map(|(a, b)| b.saturating_sub(a));
    let [malformed, stray] = [thrown[0].load(Ordering::SeqCst), thrown[1].load(Ordering::SeqCst)];
    let (late_sent, ahead_sent) = (REPLAYED - REPLAYED / 4, REPLAYED / 4);
    println!(
        "{THROWN} thrown ({malformed} malformed, {stray} strays) and {REPLAYED} replayed ({late_sent} old, {ahead_sent} ahead) in {:.2} s, {dropped:?} dropped by the kernel: counters {c:?}",
        start.elapsed().as_secs_f64()
    );
    // Every step the reference run took, the same run: nothing the datagrams held reached it.
    same_run(&reference, &report.run);
    assert_eq!(c.received, c.steps);
    assert_eq!((c.missing, c.held, c.safe), (0, 0, 0));
    // Each counted once, as what it was (loopback may drop a datagram under load, never invent one).
    assert!(c.malformed <= malformed && c.stray <= stray && c.out_of_order <= ahead_sent);
    // Replays of the command last accepted are duplicates, as are the ECU's answers to sensors
    // the plant sent again while it waited: the late ones are at most the old replays.
    assert!(c.late <= late_sent, "{c:?}");
    let counted = c.malformed + c.stray + c.late + c.duplicate + c.out_of_order;
    let sent = THROWN + REPLAYED;
    match dropped {
        // Every datagram the kernel delivered is counted: none vanishes inside the plant.
        Some(dropped) => assert!(
            counted + dropped >= sent && counted > 0,
            "{counted} of {sent} counted, {dropped} dropped by the kernel"
        ),
        // Without the kernel's count, loopback's losses on an idle machine are a few percent.
        None => assert!(counted as f64 >= 0.95 * sent as f64, "{counted} of {sent} counted"),
    }
}
