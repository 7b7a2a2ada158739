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
    /// Number of valve openings (lift-offs from the seat).
    pub openings: u64,
    /// Mean time between successive openings (s); NaN with fewer than two.
    pub modulation_period_s: f64,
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
    last_lift_s: f64,
    openings: u64,
    x_min: f64,
    x_max: f64,
}

/// Capacity of the `Δp` history (samples).
pub const KPI_HISTORY: usize = 4096;

impl<'a> KpiTracker<'a> {
    /// A tracker for a run of the system `sys`.
    pub fn new(sys: &'a ValveSystem) -> Self {
        KpiTracker {
            sys,
            dp_samples: Vec::with_capacity(KPI_HISTORY),
            stride: 1,
            offered: 0,
            first_lift_s: f64::NAN,
            last_lift_s: f64::NAN,
            openings: 0,
            x_min: f64::INFINITY,
            x_max: f64::NEG_INFINITY,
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
        let modulation_period_s = if self.openings >= 2 {
            (self.last_lift_s - self.first_lift_s) / (self.openings - 1) as f64
        } else {
            f64::NAN
        };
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
            x_min_m: self.x_min,
            x_max_m: self.x_max,
            volume_error_rel: (y[VIN] - vw).abs() / vw.abs().max(1e-12 * scale),
            final_mode: mode.core,
        }
    }
}

impl Recorder<4, ValveMode> for KpiTracker<'_> {
    fn on_start(&mut self, t: f64, y: &Vector<4>, mode: &ValveMode) {
        self.see_x(y[X]);
        self.record(t, self.dp(t, y, mode));
    }

    fn on_step(&mut self, mode: &ValveMode, dense: &dyn DenseOutput<4>) {
        let t1 = dense.t1();
        let y1 = dense.eval(t1);
        if mode.core == Core::Free {
            // The extremes of x inside a step: check the midpoint too (the interpolant is cubic).
            self.see_x(dense.eval(0.5 * (dense.t0() + t1))[X]);
            self.see_x(y1[X]);
        }
        self.record(t1, self.dp(t1, &y1, mode));
    }

    fn on_event(&mut self, t: f64, kind: usize, _before: &Vector<4>, after: &Vector<4>, mode: &ValveMode) {
        self.see_x(after[X]);
        self.record(t, self.dp(t, after, mode));
        if kind == event::LIFT_OFF {
            self.openings += 1;
            if self.first_lift_s.is_nan() {
                self.first_lift_s = t;
            }
            self.last_lift_s = t;
        }
    }
}
