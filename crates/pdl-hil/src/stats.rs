//! What a HIL run counts and times (docs/hil.md, "Statistics"): every datagram by what became of
//! it, and in real time the wake-up lateness and compute time per step, in bounded memory.

use hdrhistogram::Histogram;
use serde::Serialize;

/// The datagrams and periods of a run, by what became of them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Counters {
    /// ECU periods the plant integrated.
    pub steps: u64,
    /// Commands accepted, one per period at most.
    pub received: u64,
    /// Periods without a command in time.
    pub missing: u64,
    /// Commands for a period already past.
    pub late: u64,
    /// A command for a period that already had one.
    pub duplicate: u64,
    /// Commands for a period not yet reached.
    pub out_of_order: u64,
    /// Datagrams refused: not this protocol or version, truncated, oversized, bad frames or
    /// values, or a command that fails its check.
    pub malformed: u64,
    /// Well-formed datagrams from an address that did not say hello, or of a kind a plant does
    /// not take.
    pub stray: u64,
    /// Periods run on the last command held.
    pub held: u64,
    /// Periods run in the safe state.
    pub safe: u64,
    /// Times the watchdog put the plant in the safe state.
    pub watchdog_trips: u64,
    /// Hellos from a new address after the first (an ECU restarted).
    pub reconnects: u64,
    /// Receive errors of the socket (counted, never fatal).
    pub socket_errors: u64,
}

/// p50, p99 and the maximum of a duration (s).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Spread {
    /// Median (s).
    pub p50_s: f64,
    /// 99th percentile (s).
    pub p99_s: f64,
    /// Largest (s).
    pub max_s: f64,
    /// How many.
    pub count: u64,
}

/// Durations in nanoseconds, 3 significant digits, up to 100 s: a few tens of kB however long
/// the run.
#[derive(Debug, Clone)]
pub struct Durations(Histogram<u64>);

impl Default for Durations {
    fn default() -> Self {
        Durations(Histogram::new_with_bounds(1, 100_000_000_000, 3).expect("valid bounds"))
    }
}

impl Durations {
    /// Record `ns` (clamped into the histogram's range).
    pub fn record_ns(&mut self, ns: i128) {
        let v = ns.clamp(1, 100_000_000_000) as u64;
        self.0.saturating_record(v);
    }

    /// Its spread.
    pub fn spread(&self) -> Spread {
        let s = |ns: u64| ns as f64 * 1e-9;
        if self.0.is_empty() {
            return Spread::default();
        }
        Spread {
            p50_s: s(self.0.value_at_quantile(0.5)),
            p99_s: s(self.0.value_at_quantile(0.99)),
            max_s: s(self.0.max()),
            count: self.0.len(),
        }
    }
}

/// The timing of a real-time run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timing {
    /// The ECU period (s).
    pub period_s: f64,
    /// Periods whose work (waiting for the command, integrating) ended after the next deadline.
    pub deadline_misses: u64,
    /// How late the plant woke after each deadline.
    pub lateness: Spread,
    /// Integration time per step.
    pub compute: Spread,
    /// The period over the median compute time: how much faster than real time the plant
    /// could run.
    pub realtime_factor_available: f64,
}
