//! KPIs of a braking run (docs/model.md §9), computed at the ECU samples while the run goes.

use super::validity::Extremes;
use crate::solver::Recorder;
use crate::system::Vector;
use crate::system::braking::{BrakingMode, BrakingSystem, N, event, ix};

/// Braking-run KPIs. SI unless the name says otherwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrakingKpis {
    /// Blending error, eq 32: RMS of `p_regen + p_w − p_m` over the ECU samples of the braking
    /// event (MPa).
    pub rmse_mpa: f64,
    /// RMS error of the paper's sensorless estimate `p_m − p_regen` against `p_w` (MPa).
    pub pw_estimate_rmse_mpa: f64,
    /// RMS error of the PDL controller's model-based estimate `p̂_w` against `p_w` (MPa).
    pub pw_model_estimate_rmse_mpa: f64,
    /// Speed when the pedal is pressed (km/h).
    pub v_pedal_kmh: f64,
    /// Mean deceleration from the pedal to standstill (m/s²).
    pub mean_decel_mps2: f64,
    /// Mean fully developed deceleration, UN ECE R13-H (m/s²).
    pub mfdd_mps2: f64,
    /// Distance from the pedal to standstill (m).
    pub stop_distance_m: f64,
    /// Time from the pedal to standstill (s).
    pub stop_time_s: f64,
    /// Energy into the battery, `∫ V_oc I dt` (Wh).
    pub energy_recovered_wh: f64,
    /// Share of the braking work (motor + friction brakes) taken by the motor (-).
    pub regen_share: f64,
    /// `|KE_0 − KE_end − Σ losses − E_battery| / KE_0` (-).
    pub energy_balance_error_rel: f64,
    /// Kinetic energy at the start (J) and the terms of the balance (J).
    pub energy: EnergyBalance,
    /// `|V_in − V_w − V_lpa| / V_in` (-): fluid from the master cylinder is in the wheel or the
    /// accumulator.
    pub volume_error_rel: f64,
    /// Smallest and largest inlet current while the motor is asked for torque and the inlet
    /// modulates (neither open nor shut for a release) (mA).
    pub current_min_ma: f64,
    /// See `current_min_ma`.
    pub current_max_ma: f64,
    /// Last ECU sample with regenerative torque (s).
    pub regen_end_s: f64,
    /// Inlet current command at the end (mA).
    pub current_final_ma: f64,
    /// Fluid in the accumulator at the end (cm³).
    pub lpa_volume_cm3: f64,
    /// ECU samples in the braking event.
    pub samples: u64,
    /// Where the run went: largest coil current and inlet pressure, hottest coil, time
    /// supply-limited; the run's `warnings` are judged on them.
    pub extremes: Extremes,
}

/// The energy balance of a run (J).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyBalance {
    /// Kinetic energy at the start, translational and rotational.
    pub kinetic_start: f64,
    /// Kinetic energy left at the end.
    pub kinetic_end: f64,
    /// Friction-brake heat.
    pub friction: f64,
    /// Aerodynamic drag.
    pub aero: f64,
    /// Rolling resistance.
    pub rolling: f64,
    /// Tyre slip.
    pub slip: f64,
    /// Motor losses.
    pub motor_loss: f64,
    /// Battery resistive losses.
    pub battery_loss: f64,
    /// Stored in the battery.
    pub battery: f64,
}

/// Records the KPIs at the ECU samples.
pub struct BrakingTracker<'a> {
    sys: &'a BrakingSystem,
    pedal_s: f64,
    kinetic_start: f64,
    n: u64,
    sum_blend: f64,
    sum_est: f64,
    sum_model: f64,
    v_pedal: f64,
    s_pedal: f64,
    prev: Option<(f64, f64)>,
    s_at_80: f64,
    s_at_10: f64,
    t_end: f64,
    v_end: f64,
    s_end: f64,
    i_min: f64,
    i_max: f64,
    regen_end_s: f64,
    extremes: Extremes,
}

impl<'a> BrakingTracker<'a> {
    /// A tracker whose braking event starts at `pedal_s`.
    pub fn new(sys: &'a BrakingSystem, pedal_s: f64) -> Self {
        BrakingTracker {
            sys,
            pedal_s,
            kinetic_start: 0.0,
            n: 0,
            sum_blend: 0.0,
            sum_est: 0.0,
            sum_model: 0.0,
            v_pedal: f64::NAN,
            s_pedal: f64::NAN,
            prev: None,
            s_at_80: f64::NAN,
            s_at_10: f64::NAN,
            t_end: f64::NAN,
            v_end: f64::NAN,
            s_end: f64::NAN,
            i_min: f64::INFINITY,
            i_max: f64::NEG_INFINITY,
            regen_end_s: f64::NAN,
            extremes: Extremes::default(),
        }
    }

    fn sample(&mut self, t: f64, y: &Vector<N>, mode: &BrakingMode) {
        let snap = self.sys.snapshot(t, y, mode);
        let x = &mut self.extremes;
        x.current_max_a = x.current_max_a.max(y[ix::COIL].abs());
        x.pm_max_pa = x.pm_max_pa.max(snap.pm_pa);
        x.coil_temp_max_c = x.coil_temp_max_c.max(y[ix::T_COIL]);
        if self.sys.supply_limits(y, mode) {
            x.supply_limited_s += 1.0 / self.sys.params().control.sample_hz;
        }
        let p_regen = self.sys.blending().p_regen_pa(y[ix::TORQUE]);
        if p_regen > 1.0 {
            self.regen_end_s = t;
        }
        if t < self.pedal_s - 1e-9 {
            return;
        }
        let (v, s) = (y[ix::SPEED], y[ix::DIST]);
        if self.v_pedal.is_nan() {
            self.v_pedal = v;
            self.s_pedal = s;
        }
        if let Some((v0, s0)) = self.prev {
            for (frac, slot) in [(0.8, &mut self.s_at_80), (0.1, &mut self.s_at_10)] {
                let vc = frac * self.v_pedal;
                if slot.is_nan() && v0 > vc && v <= vc {
                    *slot = s0 + (s - s0) * (v0 - vc) / (v0 - v);
                }
            }
        }
        self.prev = Some((v, s));
        self.n += 1;
        let e_blend = (p_regen + snap.pw_pa - snap.pm_pa) * 1e-6;
        let e_est = (snap.pm_pa - p_regen - snap.pw_pa) * 1e-6;
        // The ECU's own estimate, as it reports it with its command (NaN if it keeps none).
        let e_model = (mode.act.command.pw_estimate_pa - snap.pw_pa) * 1e-6;
        self.sum_blend += e_blend * e_blend;
        self.sum_est += e_est * e_est;
        self.sum_model += e_model * e_model;
        let (command, i) = (&mode.act.command, mode.act.inlet_current_a);
        if command.torque_request_nm > 0.0 && !command.releasing && i > 0.0 && i < self.sys.params().control.i_close_a {
            self.i_min = self.i_min.min(i);
            self.i_max = self.i_max.max(i);
        }
    }

    /// The KPIs at the end state.
    pub fn finish(&self, t: f64, y: &Vector<N>, mode: &BrakingMode) -> BrakingKpis {
        let (t_end, v_end, s_end) = if self.t_end.is_nan() {
            (t, y[ix::SPEED], y[ix::DIST])
        } else {
            (self.t_end, self.v_end, self.s_end)
        };
        let n = self.n.max(1) as f64;
        let energy = EnergyBalance {
            kinetic_start: self.kinetic_start,
            kinetic_end: self.sys.kinetic_energy_j(y),
            friction: y[ix::E_FRICTION],
            aero: y[ix::E_AERO],
            rolling: y[ix::E_ROLL],
            slip: y[ix::E_SLIP],
            motor_loss: y[ix::E_MOTOR_LOSS],
            battery_loss: y[ix::E_BATTERY_LOSS],
            battery: y[ix::E_BATTERY],
        };
        let accounted = energy.kinetic_end
            + energy.friction
            + energy.aero
            + energy.rolling
            + energy.slip
            + energy.motor_loss
            + energy.battery_loss
            + energy.battery;
        let regen_work = energy.motor_loss + energy.battery_loss + energy.battery;
        let kmh = |v: f64| v * 3.6;
        let (vb, ve) = (0.8 * kmh(self.v_pedal), 0.1 * kmh(self.v_pedal));
        let v_in = y[ix::VIN];
        BrakingKpis {
            rmse_mpa: (self.sum_blend / n).sqrt(),
            pw_estimate_rmse_mpa: (self.sum_est / n).sqrt(),
            pw_model_estimate_rmse_mpa: (self.sum_model / n).sqrt(),
            v_pedal_kmh: kmh(self.v_pedal),
            mean_decel_mps2: (self.v_pedal - v_end) / (t_end - self.pedal_s),
            mfdd_mps2: (vb * vb - ve * ve) / (25.92 * (self.s_at_10 - self.s_at_80)),
            stop_distance_m: s_end - self.s_pedal,
            stop_time_s: t_end - self.pedal_s,
            energy_recovered_wh: energy.battery / 3600.0,
            regen_share: regen_work / (regen_work + energy.friction),
            energy_balance_error_rel: (energy.kinetic_start - accounted).abs() / energy.kinetic_start,
            energy,
            volume_error_rel: (v_in - y[ix::VW] - y[ix::VLPA]).abs() / v_in.abs().max(1e-15),
            current_min_ma: self.i_min * 1e3,
            current_max_ma: self.i_max * 1e3,
            regen_end_s: self.regen_end_s,
            current_final_ma: mode.act.inlet_current_a * 1e3,
            lpa_volume_cm3: y[ix::VLPA] * 1e6,
            samples: self.n,
            extremes: self.extremes,
        }
    }
}

impl Recorder<N, BrakingMode> for BrakingTracker<'_> {
    fn on_start(&mut self, _t: f64, y: &Vector<N>, _mode: &BrakingMode) {
        self.kinetic_start = self.sys.kinetic_energy_j(y);
    }

    fn on_event(&mut self, t: f64, kind: usize, _before: &Vector<N>, after: &Vector<N>, mode: &BrakingMode) {
        match kind {
            event::CONTROL_SAMPLE => self.sample(t, after, mode),
            event::VEHICLE_STOP => {
                self.t_end = t;
                self.v_end = after[ix::SPEED];
                self.s_end = after[ix::DIST];
            }
            _ => {}
        }
    }
}
