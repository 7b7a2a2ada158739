//! The plant as a UDP server (`pdl plant --udp`, docs/hil.md): it waits for an ECU's hello,
//! sends the sensors of each sample, applies the command that answers them and integrates one
//! ECU period, in lockstep (as fast as the ECU answers, deterministic) or paced in real time on
//! absolute deadlines. Whatever arrives is counted; nothing a datagram holds stops the plant.

use std::io::{self, Write};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};

use pdl_core::braking_run::TracedBrakingRun;
use pdl_core::control::command::Command;
use pdl_core::error::PdlError;
use pdl_core::params::Params;
use pdl_core::plant::{Plant, Sensors, initial_sensors};
use pdl_core::system::braking::BrakingSystem;

use crate::log::{self, Applied};
use crate::pacing::{now_ns, tighten_timer_slack, wait_readable, wait_until_ns};
use crate::protocol::{MAX_DATAGRAM_BYTES, Message, decode, encode};
use crate::stats::{Counters, Durations, Timing};

/// How long a wait for a command polls the socket before it blocks (ns): 200 µs, a fifth of an
/// ECU period. A blocked thread woken by a datagram costs 30-50 µs on a virtual machine; a
/// polling one sees it at once.
const SPIN_NS: i128 = 200_000;

/// How the plant keeps time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// Each period waits for its command: as fast as the ECU answers, deterministic.
    Lockstep,
    /// Each period starts on an absolute deadline, `start + k T`.
    Realtime,
}

impl Pacing {
    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Pacing::Lockstep => "lockstep",
            Pacing::Realtime => "realtime",
        }
    }
}

/// How the server runs (docs/hil.md; each with its default and why).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServeOptions {
    /// Lockstep or real time.
    pub pacing: Pacing,
    /// Consecutive periods without a command after which the plant goes to its safe state: 10,
    /// 10 ms at 1 kHz, a brake ECU's usual bus time-out.
    pub watchdog_periods: u32,
    /// Lockstep: wall time a period waits for its command before it counts as missing (s): 1 s,
    /// far beyond any answer on one machine, so a slow ECU on a loaded host costs no period.
    pub command_timeout_s: f64,
    /// Lockstep: the sensors are sent again after this long without an answer (s), in case a
    /// datagram was lost: 50 ms.
    pub retransmit_s: f64,
    /// Real time: how long after its deadline a period waits for its command (s); `None`: half
    /// the ECU period.
    pub command_budget_s: Option<f64>,
    /// How long the plant waits for the first hello and the first command (s): 60 s.
    pub connect_timeout_s: f64,
    /// A wheel-pressure sensor is fitted: `pw_pa` is sent (else NaN, `pw_valid` 0).
    pub pw_sensor: bool,
    /// Start of the KPI window (s): the paper's scenarios press the pedal at 1 s.
    pub pedal_time_s: f64,
}

impl Default for ServeOptions {
    fn default() -> Self {
        ServeOptions {
            pacing: Pacing::Lockstep,
            watchdog_periods: 10,
            command_timeout_s: 1.0,
            retransmit_s: 0.05,
            command_budget_s: None,
            connect_timeout_s: 60.0,
            pw_sensor: true,
            pedal_time_s: pdl_core::scenario::PEDAL_TIME_S,
        }
    }
}

impl ServeOptions {
    /// Check every option, naming the flag, the value and what is allowed.
    pub fn check(&self) -> Result<(), String> {
        let positive = |name: &str, v: f64, max: f64| {
            if v.is_finite() && v > 0.0 && v <= max {
                Ok(())
            } else {
                Err(format!("{name} = {v}: must be in (0, {max}] s"))
            }
        };
        if !(1..=1_000_000).contains(&self.watchdog_periods) {
            return Err(format!(
                "--watchdog-periods = {}: must be from 1 to 1000000",
                self.watchdog_periods
            ));
        }
        positive("--command-timeout-s", self.command_timeout_s, 3600.0)?;
        positive("--retransmit-s", self.retransmit_s, 3600.0)?;
        positive("--connect-timeout-s", self.connect_timeout_s, 86_400.0)?;
        if let Some(b) = self.command_budget_s {
            positive("--command-budget-s", b, 3600.0)?;
        }
        Ok(())
    }
}

/// How a served run ended.
#[derive(Debug)]
pub struct ServeReport {
    /// The run and its trace at the ECU rate.
    pub run: TracedBrakingRun,
    /// What became of every datagram and period.
    pub counters: Counters,
    /// Real time only: deadlines, lateness and compute.
    pub timing: Option<Timing>,
    /// When the watchdog first put the plant in its safe state (s of simulation), if it did.
    pub first_safe_s: Option<f64>,
    /// The last period a command was received for (s of simulation).
    pub last_received_s: Option<f64>,
    /// A stop was asked for (a signal) before the run ended.
    pub interrupted: bool,
}

/// Why a served run could not go on.
#[derive(Debug)]
pub enum ServeError {
    /// No ECU said hello, or none answered the first sensors, in time.
    NoEcu(String),
    /// The socket failed beyond a datagram's error.
    Io(io::Error),
    /// The plant failed (bad parameters, the solver).
    Plant(PdlError),
    /// A stop was asked for before the first command.
    Interrupted,
    /// An option out of its range (the message names it).
    Options(String),
}

impl std::fmt::Display for ServeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ServeError::NoEcu(why) => write!(f, "{why}"),
            ServeError::Io(e) => write!(f, "socket: {e}"),
            ServeError::Plant(e) => write!(f, "{e}"),
            ServeError::Interrupted => write!(f, "stopped before the first command"),
            ServeError::Options(why) => write!(f, "{why}"),
        }
    }
}

/// Hold the last command for a few missing periods, then the safe state, until commands come
/// again (docs/hil.md, "Faults").
#[derive(Debug, Clone, Copy)]
struct Watchdog {
    limit: u32,
    missed: u32,
    last: Command,
}

impl Watchdog {
    fn period(&mut self, received: Option<Command>, counters: &mut Counters) -> (Command, Applied) {
        match received {
            Some(c) => {
                self.missed = 0;
                self.last = c;
                (c, Applied::Received)
            }
            None => {
                self.missed = self.missed.saturating_add(1);
                if self.missed >= self.limit {
                    if self.missed == self.limit {
                        counters.watchdog_trips += 1;
                    }
                    counters.safe += 1;
                    (Command::SAFE, Applied::Safe)
                } else {
                    counters.held += 1;
                    (self.last.held(), Applied::Held)
                }
            }
        }
    }

    fn tripped(&self) -> bool {
        self.missed >= self.limit
    }
}

/// The server's link: its socket, its ECU's address, what it counts.
struct Link<'a> {
    socket: &'a UdpSocket,
    peer: Option<SocketAddr>,
    counters: Counters,
    rx: Vec<u8>,
    tx: Vec<u8>,
    /// The sequence of the last command accepted.
    last_seq: Option<u64>,
    /// A hello arrived since this was last cleared.
    hello_seen: bool,
}

impl Link<'_> {
    fn send(&mut self, msg: &Message) {
        if let Some(peer) = self.peer {
            encode(msg, &mut self.tx);
            // A send that fails (the ECU's port closed) is the ECU's loss, counted as missing
            // commands; the plant goes on.
            let _ = self.socket.send_to(&self.tx, peer);
        }
    }

    /// Wait until `deadline_ns` for the command of sample `seq` at `t_s` (period up to
    /// `t_next_s`); `resend` is sent again every `retransmit_ns` without one (lockstep).
    /// `check` is the command's own check.
    fn command(
        &mut self,
        seq: u64,
        t_s: f64,
        deadline_ns: i128,
        retransmit_ns: Option<i128>,
        resend: &Message,
        check: &dyn Fn(&Command) -> Result<(), String>,
    ) -> Option<Command> {
        let mut next_resend = retransmit_ns.map(|r| now_ns() + r);
        let spin_from = now_ns();
        loop {
            // Everything already queued first (the socket does not block), then a wait.
            self.rx.resize(MAX_DATAGRAM_BYTES + 1, 0);
            match self.socket.recv_from(&mut self.rx) {
                Ok((n, src)) => {
                    if let Some(c) = self.take(seq, t_s, n, src, resend, check) {
                        return Some(c);
                    }
                    continue;
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {}
                Err(_) => {
                    self.counters.socket_errors += 1;
                    continue;
                }
            }
            let now = now_ns();
            if now >= deadline_ns {
                return None;
            }
            if let (Some(r), Some(at)) = (retransmit_ns, next_resend)
                && now >= at
            {
                self.send(resend);
                next_resend = Some(now + r);
            }
            // An answer usually comes within tens of microseconds: spin for it first, since
            // waking from a blocking wait costs as much again on a virtual machine.
            if now - spin_from < SPIN_NS {
                std::hint::spin_loop();
                continue;
            }
            wait_readable(self.socket, next_resend.map_or(deadline_ns, |r| r.min(deadline_ns)));
        }
    }

    /// Classify one datagram while waiting for the command of sample `seq`.
    fn take(
        &mut self,
        seq: u64,
        t_s: f64,
        n: usize,
        src: SocketAddr,
        resend: &Message,
        check: &dyn Fn(&Command) -> Result<(), String>,
    ) -> Option<Command> {
        let c = &mut self.counters;
        match decode(&self.rx[..n]) {
            Err(_) => c.malformed += 1,
            Ok(Message::Hello) => {
                if self.peer.is_some_and(|p| p != src) {
                    c.reconnects += 1;
                }
                self.peer = Some(src);
                self.hello_seen = true;
                self.send(resend);
            }
            Ok(Message::Command { .. }) if self.peer != Some(src) => c.stray += 1,
            Ok(Message::Command {
                seq: s,
                t_s: ts,
                command,
            }) => {
                if s == seq {
                    if ts.to_bits() != t_s.to_bits() || check(&command).is_err() {
                        c.malformed += 1;
                    } else {
                        c.received += 1;
                        self.last_seq = Some(s);
                        return Some(command);
                    }
                } else if s < seq {
                    if self.last_seq == Some(s) {
                        c.duplicate += 1;
                    } else {
                        c.late += 1;
                    }
                } else {
                    c.out_of_order += 1;
                }
            }
            Ok(_) => c.stray += 1,
        }
        None
    }
}

/// Run the plant of `params` on `socket` until the car stops, the time runs out or `stop` is
/// raised; `log` receives the message log (header first), `progress` the simulation time, the
/// vehicle speed (m/s) and the counters once per simulated second.
pub fn serve(
    params: &Params,
    socket: &UdpSocket,
    options: &ServeOptions,
    stop: &AtomicBool,
    log: &mut dyn Write,
    progress: &mut dyn FnMut(f64, f64, &Counters),
) -> Result<ServeReport, ServeError> {
    options.check().map_err(ServeError::Options)?;
    params.validate().map_err(|e| ServeError::Plant(e.into()))?;
    let period_ns = (1e9 / params.control.sample_hz).round() as i128;
    socket.set_nonblocking(true).map_err(ServeError::Io)?;
    let mut link = Link {
        socket,
        peer: None,
        counters: Counters::default(),
        rx: Vec::with_capacity(MAX_DATAGRAM_BYTES + 1),
        tx: Vec::with_capacity(MAX_DATAGRAM_BYTES),
        last_seq: None,
        hello_seen: false,
    };
    let limits = |c: &Command, t: f64, t_next: f64| pdl_core::plant::check_command(params, c, t, t_next);
    let dt = 1.0 / params.control.sample_hz;
    let sample_time = |k: u64| k as f64 * dt;
    let _ = log::write_header(log);

    // First contact: a hello, then the first sample's command, before the plant exists.
    let sensors0 = initial_sensors(params, options.pw_sensor);
    let first_msg = Message::Sensors {
        seq: 0,
        sensors: sensors0,
    };
    let connect_deadline = now_ns() + (options.connect_timeout_s * 1e9) as i128;
    let mut first = None;
    while first.is_none() {
        if stop.load(Ordering::Relaxed) {
            return Err(ServeError::Interrupted);
        }
        if now_ns() >= connect_deadline {
            return Err(ServeError::NoEcu(format!(
                "no ECU {} within --connect-timeout-s = {} s",
                if link.peer.is_some() {
                    "answered the first sensors"
                } else {
                    "said hello"
                },
                options.connect_timeout_s
            )));
        }
        // Wait in slices, so a stop is seen.
        let slice = (now_ns() + 100_000_000).min(connect_deadline);
        first = link.command(
            0,
            0.0,
            slice,
            Some((options.retransmit_s * 1e9) as i128),
            &first_msg,
            &|c| limits(c, 0.0, sample_time(1)),
        );
    }
    let first = first.expect("the loop ends with a command");
    let _ = log::write_row(log, 0, &sensors0, &first, Applied::Received);
    let sys = BrakingSystem::with_external_ecu(params, first);
    let mut plant = Plant::new(&sys, options.pedal_time_s).map_err(ServeError::Plant)?;
    link.counters.steps = 1;
    let mut watchdog = Watchdog {
        limit: options.watchdog_periods,
        missed: 0,
        last: first,
    };
    let mut report_safe = None;
    let mut last_received = Some(0.0);
    let mut lateness = Durations::default();
    let mut compute = Durations::default();
    let mut deadline_misses = 0;
    let budget_ns = (options.command_budget_s.unwrap_or(0.5 * dt) * 1e9) as i128;
    if options.pacing == Pacing::Realtime {
        // Best effort: on a kernel that refuses it the plant runs with the default slack.
        tighten_timer_slack();
    }
    let start_ns = now_ns();
    let mut interrupted = false;
    let per_second = (params.control.sample_hz.round() as u64).max(1);

    while !plant.done() {
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let k = plant.sample();
        let t = plant.t_s();
        let t_next = sample_time(k + 1);
        let deadline_k = start_ns + i128::from(k as i64) * period_ns;
        if options.pacing == Pacing::Realtime {
            wait_until_ns(deadline_k);
            lateness.record_ns(now_ns() - deadline_k);
        }
        let sensors: Sensors = plant.sensors(options.pw_sensor);
        if k % per_second == 0 {
            progress(t, sensors.vehicle_speed_m_s, &link.counters);
        }
        let msg = Message::Sensors { seq: k, sensors };
        link.send(&msg);
        let received = match options.pacing {
            // Once the watchdog has acted, lockstep does not wait for a dead ECU: it listens
            // without blocking, so a reconnecting one is heard, and runs on in the safe state.
            Pacing::Lockstep if watchdog.tripped() => {
                link.hello_seen = false;
                let polled = link.command(k, t, now_ns(), None, &msg, &|c| limits(c, t, t_next));
                if polled.is_none() && link.hello_seen {
                    // A restarted ECU said hello and has these sensors: wait for its answer.
                    link.command(
                        k,
                        t,
                        now_ns() + (options.command_timeout_s * 1e9) as i128,
                        Some((options.retransmit_s * 1e9) as i128),
                        &msg,
                        &|c| limits(c, t, t_next),
                    )
                } else {
                    polled
                }
            }
            Pacing::Lockstep => link.command(
                k,
                t,
                now_ns() + (options.command_timeout_s * 1e9) as i128,
                Some((options.retransmit_s * 1e9) as i128),
                &msg,
                &|c| limits(c, t, t_next),
            ),
            // The budget runs from when the sensors went out: a plant catching up after a stall
            // of its own still gives the ECU its time to answer.
            Pacing::Realtime => {
                let sent = now_ns().max(deadline_k);
                link.command(k, t, sent + budget_ns, None, &msg, &|c| limits(c, t, t_next))
            }
        };
        if received.is_none() {
            link.counters.missing += 1;
        } else {
            last_received = Some(t);
        }
        let (command, applied) = watchdog.period(received, &mut link.counters);
        if applied == Applied::Safe && report_safe.is_none() {
            report_safe = Some(t);
        }
        let _ = log::write_row(log, k, &sensors, &command, applied);
        let before = now_ns();
        plant.apply(command).map_err(ServeError::Plant)?;
        let after = now_ns();
        compute.record_ns(after - before);
        link.counters.steps += 1;
        if options.pacing == Pacing::Realtime && after > deadline_k + period_ns {
            deadline_misses += 1;
        }
    }
    let end = Message::End {
        seq: plant.sample(),
        t_s: plant.t_s(),
    };
    for _ in 0..3 {
        link.send(&end);
    }
    let _ = log.flush();
    let timing = (options.pacing == Pacing::Realtime).then(|| {
        let c = compute.spread();
        Timing {
            period_s: dt,
            deadline_misses,
            lateness: lateness.spread(),
            compute: c,
            realtime_factor_available: if c.p50_s > 0.0 { dt / c.p50_s } else { f64::INFINITY },
        }
    });
    Ok(ServeReport {
        run: plant.finish(),
        counters: link.counters,
        timing,
        first_safe_s: report_safe,
        last_received_s: last_received,
        interrupted,
    })
}
