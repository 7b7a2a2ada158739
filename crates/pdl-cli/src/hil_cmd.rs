//! `pdl plant --udp` and `pdl ecu --udp`: the braking plant and the ECU in two processes over the
//! HIL protocol (docs/hil.md), and `pdl hil --replay` (in `braking_cmd`) re-running a plant's log.

use std::io::Write;
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;

use clap::Args;
use pdl_core::braking_run;
use pdl_core::control::ecu::Ecu;
use pdl_core::params::ControllerKind;
use pdl_core::scenario;
use pdl_core::trace::BrakingTrace;
use pdl_hil::client::{PlantLink, run_ecu};
use pdl_hil::server::{Pacing, ServeError, ServeOptions, serve};
use serde_json::json;

use crate::CliError;
use crate::atomic_file::AtomicFile;
use crate::summary_out;
use crate::valve_cmd::SummaryFormat;

/// Flags of `pdl plant`.
#[derive(Debug, Args)]
pub struct PlantArgs {
    /// Address to serve on, `IP:PORT` (`127.0.0.1:9870`; port 0 picks a free one, printed).
    #[arg(long, value_name = "ADDR:PORT")]
    udp: String,
    /// `mild`, `medium`, `dynamic`, or a pedal CSV file with columns `t_s,pm_mpa`.
    #[arg(long, default_value = "mild")]
    scenario: String,
    #[command(flatten)]
    model: crate::ParamArgs,
    /// `lockstep`: each period waits for its command (deterministic); `realtime`: each period
    /// starts on an absolute deadline of the monotonic clock.
    #[arg(long, default_value = "lockstep", value_parser = parse_pacing)]
    pacing: Pacing,
    /// Consecutive periods without a command before the plant goes to its safe state.
    #[arg(long, default_value_t = ServeOptions::default().watchdog_periods)]
    watchdog_periods: u32,
    /// Lockstep: wall time a period waits for its command (s).
    #[arg(long, default_value_t = ServeOptions::default().command_timeout_s)]
    command_timeout_s: f64,
    /// Lockstep: the sensors are sent again after this long without an answer (s).
    #[arg(long, default_value_t = ServeOptions::default().retransmit_s)]
    retransmit_s: f64,
    /// Real time: how long after its deadline a period waits for its command (s) [default:
    /// half the ECU period].
    #[arg(long)]
    command_budget_s: Option<f64>,
    /// How long to wait for the ECU's hello and first command (s).
    #[arg(long, default_value_t = ServeOptions::default().connect_timeout_s)]
    connect_timeout_s: f64,
    /// No wheel-pressure sensor: `pw_pa` is sent as NaN with `pw_valid` 0.
    #[arg(long)]
    no_pw_sensor: bool,
    /// Write the run at the ECU rate as CSV (the `pdl hil` columns).
    #[arg(long, value_name = "FILE.csv")]
    out: Option<PathBuf>,
    /// Write the message log: per period the sensors sent and the command applied.
    #[arg(long, value_name = "FILE.csv")]
    messages: Option<PathBuf>,
    /// Write the counters and the timing as JSON.
    #[arg(long, value_name = "FILE.json")]
    stats: Option<PathBuf>,
    /// Summary format.
    #[arg(long, value_enum, default_value_t = SummaryFormat::Table)]
    summary: SummaryFormat,
    /// No progress line per simulated second on stderr.
    #[arg(long)]
    quiet: bool,
    /// Largest trace held in memory (bytes); a longer run is refused before it starts
    /// [default: 2 GiB].
    #[arg(long, value_name = "BYTES", default_value_t = pdl_core::limits::MAX_TRACE_BYTES)]
    max_trace_bytes: u64,
}

/// Flags of `pdl ecu`.
#[derive(Debug, Args)]
pub struct EcuArgs {
    /// The plant's address, `IP:PORT`.
    #[arg(long, value_name = "ADDR:PORT")]
    udp: String,
    /// Valve modulation: pdl or pwm.
    #[arg(long, default_value = "pdl", value_parser = parse_controller)]
    controller: ControllerKind,
    #[command(flatten)]
    model: crate::ParamArgs,
    /// Longest wait for the plant (s): for its first sensors, and between two.
    #[arg(long, default_value_t = 30.0)]
    timeout_s: f64,
}

fn parse_pacing(s: &str) -> Result<Pacing, String> {
    match s {
        "lockstep" => Ok(Pacing::Lockstep),
        "realtime" => Ok(Pacing::Realtime),
        _ => Err(format!("`{}`: must be lockstep or realtime", pdl_core::limits::echo(s))),
    }
}

fn parse_controller(s: &str) -> Result<ControllerKind, String> {
    s.parse::<ControllerKind>().map_err(|e| e.to_string())
}

/// `--udp ADDR:PORT`, checked.
fn address(text: &str) -> Result<SocketAddr, CliError> {
    text.parse::<SocketAddr>().map_err(|_| {
        CliError::Input(format!(
            "--udp {}: must be IP:PORT, such as 127.0.0.1:9870",
            pdl_core::limits::echo(text)
        ))
    })
}

/// Run `pdl plant`.
pub fn plant(args: &PlantArgs) -> Result<(), CliError> {
    let base = args.model.load()?;
    let pedal = scenario::pedal(&args.scenario).map_err(|e| crate::flag_error(e, "--scenario"))?;
    let p = scenario::with_pedal(&base, pedal.profile.clone());
    p.validate().map_err(|e| CliError::Input(e.to_string()))?;
    let options = ServeOptions {
        pacing: args.pacing,
        watchdog_periods: args.watchdog_periods,
        command_timeout_s: args.command_timeout_s,
        retransmit_s: args.retransmit_s,
        command_budget_s: args.command_budget_s,
        connect_timeout_s: args.connect_timeout_s,
        pw_sensor: !args.no_pw_sensor,
        pedal_time_s: pedal.pedal_time_s,
    };
    options.check().map_err(CliError::Input)?;
    BrakingTrace::check_size(
        &p,
        args.max_trace_bytes,
        "a lower control.sample_hz, or --max-trace-bytes",
    )
    .map_err(|e| CliError::Input(e.to_string()))?;
    let addr = address(&args.udp)?;
    let mut out = args.out.as_deref().map(AtomicFile::create).transpose()?;
    let mut messages = args.messages.as_deref().map(AtomicFile::create).transpose()?;
    let mut stats = args.stats.as_deref().map(AtomicFile::create).transpose()?;
    let socket = UdpSocket::bind(addr).map_err(|e| CliError::Input(format!("--udp {addr}: cannot bind it ({e})")))?;
    let local = socket.local_addr().map_err(|e| CliError::Simulation(e.to_string()))?;
    errln!(
        "pdl plant: {} on udp {local}, {}, waiting for an ECU (protocol v{})",
        pedal.label,
        args.pacing.name(),
        pdl_hil::protocol::VERSION
    );
    let mut sink = std::io::sink();
    let log: &mut dyn Write = match messages.as_mut() {
        Some(f) => f.writer(),
        None => &mut sink,
    };
    let quiet = args.quiet;
    let mut progress = |t: f64, v: f64, c: &pdl_hil::stats::Counters| {
        if !quiet {
            errln!(
                "pdl plant: t = {t:.3} s, v = {:.1} km/h, commands {} (missing {}, safe {})",
                v * 3.6,
                c.received,
                c.missing,
                c.safe
            );
        }
    };
    let report =
        serve(&p, &socket, &options, crate::signals::stop_flag(), log, &mut progress).map_err(|e| match e {
            ServeError::Options(why) => CliError::Input(why),
            ServeError::Plant(pdl_core::PdlError::Param(e)) => CliError::Input(e.to_string()),
            ServeError::Interrupted => {
                let sig = crate::signals::received().unwrap_or(2);
                CliError::Interrupted(format!(
                    "pdl plant: stopped by {} before an ECU connected; no file written",
                    crate::signals::name(sig)
                ))
            }
            other => CliError::Simulation(format!("pdl plant: {other}")),
        })?;
    let run = report
        .run
        .run
        .as_ref()
        .map_err(|e| CliError::Simulation(e.to_string()))?;
    if let Some(f) = out.as_mut() {
        crate::csv_out::write_braking(&report.run.columns, f.writer())
            .map_err(|e| crate::atomic_file::write_failed(f.target(), e))?;
    }
    let summary = braking_run::summary(run, &pedal.label);
    if let Some(f) = stats.as_mut() {
        let v = json!({
            "pacing": args.pacing.name(),
            "counters": report.counters,
            "timing": report.timing,
            "last_received_s": report.last_received_s,
            "first_safe_s": report.first_safe_s,
            "interrupted": report.interrupted,
            "summary": summary_out::to_json(&summary),
        });
        writeln!(f.writer(), "{v:#}").map_err(|e| crate::atomic_file::write_failed(f.target(), e))?;
    }
    // On a signal too: the run so far and its statistics are what the bench recorded.
    for f in [out, messages, stats].into_iter().flatten() {
        f.commit()?;
    }
    print_report(&report);
    match args.summary {
        SummaryFormat::Json => outln!("{}", summary_out::to_json(&summary)),
        SummaryFormat::Table => summary_out::print_table(&summary, &braking_run::SUMMARY),
    }
    if report.interrupted {
        let sig = crate::signals::received().unwrap_or(2);
        return Err(CliError::Interrupted(format!(
            "pdl plant: stopped by {} at t = {:.3} s; the run so far is written",
            crate::signals::name(sig),
            report.run.columns.t_s.last().copied().unwrap_or(0.0)
        )));
    }
    Ok(())
}

fn print_report(r: &pdl_hil::server::ServeReport) {
    let c = &r.counters;
    errln!(
        "pdl plant: {} steps; commands {} received, {} missing ({} held, {} safe, {} watchdog trips); \
         datagrams {} late, {} duplicate, {} out of order, {} malformed, {} stray; {} reconnects",
        c.steps,
        c.received,
        c.missing,
        c.held,
        c.safe,
        c.watchdog_trips,
        c.late,
        c.duplicate,
        c.out_of_order,
        c.malformed,
        c.stray,
        c.reconnects
    );
    if let Some(t) = &r.timing {
        let us = |s: f64| s * 1e6;
        errln!(
            "pdl plant: real time at {:.0} Hz: {} deadline misses; wake-up lateness p50 {:.1} / p99 {:.1} / max {:.1} µs; \
             compute per step p50 {:.1} / p99 {:.1} / max {:.1} µs; real-time factor available {:.1}",
            1.0 / t.period_s,
            t.deadline_misses,
            us(t.lateness.p50_s),
            us(t.lateness.p99_s),
            us(t.lateness.max_s),
            us(t.compute.p50_s),
            us(t.compute.p99_s),
            us(t.compute.max_s),
            t.realtime_factor_available
        );
    }
}

/// Run `pdl ecu`.
pub fn ecu(args: &EcuArgs) -> Result<(), CliError> {
    let mut p = args.model.load()?;
    p.control.controller = args.controller;
    p.validate().map_err(|e| CliError::Input(e.to_string()))?;
    if !(args.timeout_s.is_finite() && args.timeout_s > 0.0 && args.timeout_s <= 86_400.0) {
        return Err(CliError::Input(format!(
            "--timeout-s = {}: must be in (0, 86400] s",
            args.timeout_s
        )));
    }
    let addr = address(&args.udp)?;
    let mut link = PlantLink::new(addr).map_err(|e| CliError::Input(format!("--udp {addr}: {e}")))?;
    let stop = crate::signals::stop_flag();
    let report = run_ecu(&mut link, &Ecu::new(&p), args.timeout_s, &|| {
        stop.load(std::sync::atomic::Ordering::Relaxed)
    })
    .map_err(|e| CliError::Simulation(format!("pdl ecu: {e}")))?;
    errln!(
        "pdl ecu: {} samples answered ({} sent again on request, {} stale ignored)",
        report.answered,
        report.repeated,
        report.stale
    );
    if let Some(sig) = crate::signals::received() {
        return Err(CliError::Interrupted(format!(
            "pdl ecu: stopped by {}",
            crate::signals::name(sig)
        )));
    }
    Ok(())
}
