//! Valve KPIs (docs/model.md §9), computed while the run goes.

use crate::solver::{DenseOutput, Recorder};
use crate::system::valve::{Core, VIN, VW, ValveMode, ValveSystem, X, event};
use crate::system::{HybridSystem, Vector};

/// Valve-level KPIs. Pressures in Pa, times in s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveKpis {
    /// `Δp = p_m − p_w` at the end of the run (Pa).
    pub dp_final_pa: f64,
    /// Wheel-cylinder pressure at the end (Pa).
    pub pw_final_pa: f64,
    /// Master-cylinder pressure at the end (Pa).
    pub pm_final_pa: f64,
    /// The static limit of eq 12 at the final current (Pa).
    pub dp_lim_static_pa: f64,
    /// First time from which `Δp` stays within the settling band of its final value (s); the band
    /// is ±2 % of the final `Δp`, at least ±1 kPa. Measured from `t = 0` on the step ends and
    /// events, interpolated linearly at the band edge.
    pub settle_time_s: f64,
    /// Peak `Δp` after the first lift-off, less the final `Δp` (Pa); 0 if the valve never opened.
    pub overshoot_pa: f64,
    /// Number of valve openings: departures of the core from the seat by more than
    /// [`OPEN_FRACTION`] of the stroke, whether it was held there (SEATED) or touched and left.
    pub openings: u64,
    /// Median time between successive openings (s): the dominant modulation period; NaN with
    /// fewer than two.
    pub modulation_period_s: f64,
    /// Contacts of the core with the seat (impacts, latched or not).
    pub seat_contacts: u64,
    /// Time the core spent at the open stop (within [`OPEN_FRACTION`] of it) after it first
    /// reached the seat (s): the fully-open periods of the modulation, not the de-energised
    /// start.
    pub full_open_time_s: f64,
    /// Time the core spent between the seat and the open stop, throttling (s).
    pub throttle_time_s: f64,
    /// Time of the last contact with the seat (s, from `t = 0`); NaN if it never closed.
    pub last_seat_s: f64,
    /// Median over the openings of the largest opening each reached before the core came back
    /// to the seat (or the run ended) (m): how wide the core modulates; NaN without openings.
    pub peak_opening_m: f64,
    /// Smallest and largest core position seen, at steps, events and samples (m).
    pub x_min_m: f64,
    /// See `x_min_m`.
    pub x_max_m: f64,
    /// `|V_in − V_w| / max(V_w, ε)` at the end: relative volume-conservation error (-).
    pub volume_error_rel: f64,
    /// Final core mode.
    pub final_mode: Core,
}

/// Records what the KPIs need: `Δp` at every step end and event, openings, the range of `x`.
///
/// The `Δp` history lives in a buffer of fixed capacity reserved before the run; when it fills,
/// every other sample is dropped, so recording never allocates inside the step loop and memory
/// per run is bounded whatever its length.
pub struct KpiTracker<'a> {
    sys: &'a ValveSystem,
    dp_samples: Vec<(f64, f64)>,
    /// Keep only every `stride`-th offered sample (doubles each time the buffer fills).
    stride: u64,
    offered: u64,
    first_lift_s: f64,
    last_open_s: f64,
    openings: u64,
    /// Intervals between successive openings (s), in a fixed buffer (no allocation): when full,
    /// every other one is dropped, which keeps the median representative.
    intervals: [f64; MAX_INTERVALS],
    n_intervals: usize,
    /// The largest opening of each opening that returned to the seat (m), kept as `intervals`.
    peaks: [f64; MAX_INTERVALS],
    n_peaks: usize,
    /// The largest `x` of the opening under way (m); NaN while at the seat.
    peak_now: f64,
    /// The core is at the seat (held, or touched and not yet left by `x_open`).
    at_seat: bool,
    /// The core has reached the seat at least once.
    closed_once: bool,
    /// The time of a lift-off event from SEATED not yet counted (the opening is counted when
    /// the core passes `x_open`, at the time it left the seat).
    lift_event_s: f64,
    seat_contacts: u64,
    last_seat_s: f64,
    full_open_s: f64,
    throttle_s: f64,
    /// `OPEN_FRACTION · x_m` (m).
    x_open: f64,
    x_m: f64,
    x_min: f64,
    x_max: f64,
}

/// Capacity of the `Δp` history (samples).
pub const KPI_HISTORY: usize = 4096;

/// Intervals between openings kept for the median modulation period.
const MAX_INTERVALS: usize = 256;

/// Share of the stroke that separates "at a stop" from "between the stops" for the opening
/// count and the time shares (1 %: 3 µm of the default 0.3 mm, well above the event tolerance
/// and a penalty contact's penetration, well below any opening that passes flow that matters).
pub const OPEN_FRACTION: f64 = 0.01;

impl<'a> KpiTracker<'a> {
    /// A tracker for a run of the system `sys`.
    pub fn new(sys: &'a ValveSystem) -> Self {
        KpiTracker {
            sys,
            dp_samples: Vec::with_capacity(KPI_HISTORY),
            stride: 1,
            offered: 0,
            first_lift_s: f64::NAN,
            last_open_s: f64::NAN,
            openings: 0,
            intervals: [0.0; MAX_INTERVALS],
            n_intervals: 0,
            peaks: [0.0; MAX_INTERVALS],
            n_peaks: 0,
            peak_now: f64::NAN,
            at_seat: false,
            closed_once: false,
            lift_event_s: f64::NAN,
            seat_contacts: 0,
            last_seat_s: f64::NAN,
            full_open_s: 0.0,
            throttle_s: 0.0,
            x_open: OPEN_FRACTION * sys.valve_params().xm,
            x_m: sys.valve_params().xm,
            x_min: f64::INFINITY,
            x_max: f64::NEG_INFINITY,
        }
    }

    /// The core is at `x` at time `t`: a departure from the seat by more than `x_open` is an
    /// opening.
    fn see_opening(&mut self, t: f64, x: f64) {
        if self.at_seat && x > self.x_open {
            self.at_seat = false;
            // It left the seat at the lift-off event if there was one (a held core), else when
            // it passed x_open (a core that touched the seat and moved away).
            let t = if self.lift_event_s.is_nan() {
                t
            } else {
                self.lift_event_s
            };
            self.lift_event_s = f64::NAN;
            self.openings += 1;
            self.peak_now = x;
            if self.first_lift_s.is_nan() {
                self.first_lift_s = t;
            } else {
                push_thinned(&mut self.intervals, &mut self.n_intervals, t - self.last_open_s);
            }
            self.last_open_s = t;
        }
    }

    /// Attribute a step of `dt` (s) to the open stop or to throttling, by where the core was.
    fn see_share(&mut self, dt: f64, core: Core, x: f64) {
        if !self.closed_once {
            return;
        }
        match core {
            Core::Seated => {}
            Core::FullOpen => self.full_open_s += dt,
            Core::Free | Core::Stuck if x >= self.x_m - self.x_open => self.full_open_s += dt,
            Core::Free | Core::Stuck if x > self.x_open => self.throttle_s += dt,
            Core::Free | Core::Stuck => {}
        }
    }

    fn record(&mut self, t: f64, dp: f64) {
        self.offered += 1;
        if self.offered % self.stride != 0 {
            return;
        }
        if self.dp_samples.len() == self.dp_samples.capacity() {
            let mut k = 0;
            self.dp_samples.retain(|_| {
                k += 1;
                k % 2 == 0
            });
            self.stride *= 2;
        }
        self.dp_samples.push((t, dp));
    }

    fn dp(&self, t: f64, y: &Vector<4>, mode: &ValveMode) -> f64 {
        self.sys.pm_pa(t) - self.sys.pw_pa(y[VW], mode.segment)
    }

    fn see_x(&mut self, x: f64) {
        self.x_min = self.x_min.min(x);
        self.x_max = self.x_max.max(x);
        if !self.peak_now.is_nan() {
            self.peak_now = self.peak_now.max(x);
        }
    }

    /// The opening under way has ended (the core is back at the seat): keep its peak.
    fn end_opening(&mut self) {
        if !self.peak_now.is_nan() {
            push_thinned(&mut self.peaks, &mut self.n_peaks, self.peak_now);
            self.peak_now = f64::NAN;
        }
    }

    /// The KPIs at the end state `(t, y, mode)`.
    pub fn finish(&self, t: f64, y: &Vector<4>, mode: &ValveMode) -> ValveKpis {
        let dp_final = self.dp(t, y, mode);
        let band = (0.02 * dp_final.abs()).max(1e3);
        let outside = |dp: f64| (dp - dp_final).abs() > band;
        let settle_time_s = match self.dp_samples.iter().rposition(|&(_, dp)| outside(dp)) {
            None => 0.0,
            Some(k) if k + 1 == self.dp_samples.len() => t,
            Some(k) => {
                // Interpolate where Δp entered the band between the last sample outside it and the next.
                let ((t0, d0), (t1, d1)) = (self.dp_samples[k], self.dp_samples[k + 1]);
                let edge = if d0 > dp_final {
                    dp_final + band
                } else {
                    dp_final - band
                };
                let frac = ((edge - d0) / (d1 - d0)).clamp(0.0, 1.0);
                t0 + frac * (t1 - t0)
            }
        };
        let overshoot_pa = if self.openings == 0 {
            0.0
        } else {
            let peak = self
                .dp_samples
                .iter()
                .filter(|(ts, _)| *ts >= self.first_lift_s)
                .map(|(_, dp)| *dp)
                .fold(dp_final, f64::max);
            peak - dp_final
        };
        let modulation_period_s = median(self.intervals, self.n_intervals);
        // The opening still under way at the end counts with the peak it reached.
        let (mut peaks, mut n_peaks) = (self.peaks, self.n_peaks);
        if !self.peak_now.is_nan() {
            push_thinned(&mut peaks, &mut n_peaks, self.peak_now);
        }
        let peak_opening_m = median(peaks, n_peaks);
        let vw = y[VW];
        let scale = self.sys.scales()[VW];
        ValveKpis {
            dp_final_pa: dp_final,
            pw_final_pa: self.sys.pw_pa(vw, mode.segment),
            pm_final_pa: self.sys.pm_pa(t),
            dp_lim_static_pa: crate::physics::inlet_valve::static_dp_limit_pa(
                self.sys.valve_params(),
                self.sys.current_a(t),
            ),
            settle_time_s,
            overshoot_pa,
            openings: self.openings,
            modulation_period_s,
            seat_contacts: self.seat_contacts,
            full_open_time_s: self.full_open_s,
            throttle_time_s: self.throttle_s,
            last_seat_s: self.last_seat_s,
            peak_opening_m,
            x_min_m: self.x_min,
            x_max_m: self.x_max,
            volume_error_rel: (y[VIN] - vw).abs() / vw.abs().max(1e-12 * scale),
            final_mode: mode.core,
        }
    }
}

/// Append `value` to the first `*n` entries of `buf`; a full buffer first keeps every other entry
/// (no allocation, and the median stays representative).
fn push_thinned(buf: &mut [f64; MAX_INTERVALS], n: &mut usize, value: f64) {
    if *n == MAX_INTERVALS {
        for k in 0..MAX_INTERVALS / 2 {
            buf[k] = buf[2 * k + 1];
        }
        *n = MAX_INTERVALS / 2;
    }
    buf[*n] = value;
    *n += 1;
}

/// The median of the first `n` entries; NaN when there are none.
fn median(mut buf: [f64; MAX_INTERVALS], n: usize) -> f64 {
    if n == 0 {
        return f64::NAN;
    }
    let sorted = &mut buf[..n];
    sorted.sort_unstable_by(f64::total_cmp);
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    }
}

impl Recorder<4, ValveMode> for KpiTracker<'_> {
    fn on_start(&mut self, t: f64, y: &Vector<4>, mode: &ValveMode) {
        self.see_x(y[X]);
        self.at_seat = mode.core == Core::Seated || y[X] <= self.x_open;
        self.closed_once = self.at_seat;
        self.record(t, self.dp(t, y, mode));
    }

    fn on_step(&mut self, mode: &ValveMode, dense: &dyn DenseOutput<4>) {
        let (t0, t1) = (dense.t0(), dense.t1());
        let y1 = dense.eval(t1);
        if mode.core == Core::Free {
            // The extremes of x inside a step: check the midpoint too (the interpolant is cubic).
            let mid = dense.eval(0.5 * (t0 + t1))[X];
            self.see_x(mid);
            self.see_x(y1[X]);
            self.see_opening(0.5 * (t0 + t1), mid);
            self.see_share(t1 - t0, mode.core, mid);
            self.see_opening(t1, y1[X]);
        } else {
            self.see_share(t1 - t0, mode.core, y1[X]);
        }
        self.record(t1, self.dp(t1, &y1, mode));
    }

    fn on_event(&mut self, t: f64, kind: usize, _before: &Vector<4>, after: &Vector<4>, mode: &ValveMode) {
        self.see_x(after[X]);
        self.record(t, self.dp(t, after, mode));
        match kind {
            event::SEAT_IMPACT => {
                self.end_opening();
                self.seat_contacts += 1;
                self.last_seat_s = t;
                self.at_seat = true;
                self.closed_once = true;
                self.lift_event_s = f64::NAN;
            }
            event::LIFT_OFF => {
                self.at_seat = true;
                self.lift_event_s = t;
            }
            _ => {}
        }
    }
}
