//! Trajectories for output (the valve's and the braking system's): samples on a fixed grid from the dense output plus the state
//! just after every event, turned into named columns (SI inside, unit in every name) after the
//! run, so recording costs the run almost nothing. The CLI writes them as CSV; Python gets them
//! as NumPy arrays.

use crate::error::ParamError;
use crate::limits;
use crate::metrics::keys::Column;
use crate::solver::{DenseOutput, Recorder};
use crate::system::Vector;
use crate::system::braking::{BrakingMode, BrakingSystem, N as BRAKE_N, event as brake_event, ix};
use crate::system::valve::{V, VW, ValveMode, ValveSystem, X};

/// Records `(t, y, mode)` every `dt_s` and at every event.
pub struct ValveTrace {
    dt_s: f64,
    next_index: u64,
    t_origin: f64,
    rows: Vec<(f64, Vector<4>, ValveMode)>,
    events: Vec<(f64, usize)>,
}

/// A valve trajectory as columns, in output units (named in each field).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ValveColumns {
    /// Time (s).
    pub t_s: Vec<f64>,
    /// Core position, 0 at the seat (mm).
    pub x_mm: Vec<f64>,
    /// Core velocity (mm/s).
    pub v_mm_s: Vec<f64>,
    /// Master-cylinder pressure (MPa).
    pub pm_mpa: Vec<f64>,
    /// Wheel-cylinder pressure (MPa).
    pub pw_mpa: Vec<f64>,
    /// `p_m − p_w` (MPa).
    pub dp_mpa: Vec<f64>,
    /// Flow into the wheel cylinder (cm³/s).
    pub q_cm3_s: Vec<f64>,
    /// Coil current (mA).
    pub i_ma: Vec<f64>,
    /// Magnet force, closing (N).
    pub f_magnet_n: Vec<f64>,
    /// Spring force, opening (N).
    pub f_spring_n: Vec<f64>,
    /// Hydraulic force: pressure less the steady and transient flow forces, opening (N).
    pub f_hydraulic_n: Vec<f64>,
    /// Dry friction on the core, opening (N).
    pub f_friction_n: Vec<f64>,
    /// Core mode (`seated`, `free`, `full_open`, `stuck`).
    pub mode: Vec<&'static str>,
}

/// The columns of a valve trajectory, in the order of `pdl valve --out` and
/// `pdl.simulate_valve().arrays` (docs/keys.md).
pub const VALVE_COLUMNS: [Column; 13] = [
    col("t_s", "s", "time from the start of the run"),
    col("x_mm", "mm", "core position, 0 on the seat"),
    col("v_mm_s", "mm/s", "core velocity, + opening"),
    col("pm_mpa", "MPa", "inlet (master-cylinder) pressure"),
    col("pw_mpa", "MPa", "wheel-cylinder pressure"),
    col("dp_mpa", "MPa", "Δp = p_m − p_w across the inlet valve"),
    col("q_cm3_s", "cm³/s", "flow into the wheel cylinder"),
    col("i_ma", "mA", "coil current"),
    col("f_magnet_n", "N", "magnet force on the core, closing (eq 4-5)"),
    col("f_spring_n", "N", "spring force on the core, opening (eq 6)"),
    col(
        "f_hydraulic_n",
        "N",
        "hydraulic force on the core, opening: A_s Δp less the steady and transient flow forces (eq 20-22)",
    ),
    col(
        "f_friction_n",
        "N",
        "dry friction on the core, opening: −F_c sign(v) while it slides, what holds it while stuck, 0 on a stop (docs/model.md §2.4)",
    ),
    col(
        "mode",
        "text",
        "core mode: seated, free, full_open or stuck (held mid-stroke by static friction)",
    ),
];

const fn col(name: &'static str, unit: &'static str, meaning: &'static str) -> Column {
    Column { name, unit, meaning }
}

/// One column's values: numbers, or names for the mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ColumnValues<'a> {
    /// Numbers in the column's unit.
    Real(&'a [f64]),
    /// Names.
    Text(&'a [&'static str]),
}

impl ValveColumns {
    /// Each column with its values, in the order of [`VALVE_COLUMNS`].
    pub fn named(&self) -> [(&'static Column, ColumnValues<'_>); 13] {
        use ColumnValues::{Real, Text};
        let c = &VALVE_COLUMNS;
        [
            (&c[0], Real(&self.t_s)),
            (&c[1], Real(&self.x_mm)),
            (&c[2], Real(&self.v_mm_s)),
            (&c[3], Real(&self.pm_mpa)),
            (&c[4], Real(&self.pw_mpa)),
            (&c[5], Real(&self.dp_mpa)),
            (&c[6], Real(&self.q_cm3_s)),
            (&c[7], Real(&self.i_ma)),
            (&c[8], Real(&self.f_magnet_n)),
            (&c[9], Real(&self.f_spring_n)),
            (&c[10], Real(&self.f_hydraulic_n)),
            (&c[11], Real(&self.f_friction_n)),
            (&c[12], Text(&self.mode)),
        ]
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }
}

impl ValveTrace {
    /// Sample every `dt_s` over a run of `t_end_s` (the buffer is reserved up front).
    pub fn new(dt_s: f64, t_end_s: f64) -> Self {
        let expected = (t_end_s / dt_s).ceil().min(1e7) as usize + 16;
        ValveTrace {
            dt_s,
            next_index: 0,
            t_origin: 0.0,
            rows: Vec::with_capacity(expected),
            events: Vec::new(),
        }
    }

    /// Memory one row costs (bytes): the recorded state and its twelve output columns.
    pub const ROW_BYTES: usize = std::mem::size_of::<(f64, Vector<4>, ValveMode)>()
        + 11 * std::mem::size_of::<f64>()
        + std::mem::size_of::<&str>();

    /// Refuse, before the run, a grid whose trajectory would exceed `limit_bytes` in memory
    /// (rows `t_end_s / dt_s + 1`; event rows come on top, bounded by `solver.max_events`).
    /// The error names `field` (how the caller spells `dt_out_s`) and says how to `raise` it.
    pub fn check_size(dt_s: f64, t_end_s: f64, limit_bytes: u64, field: &str, raise: &str) -> Result<(), ParamError> {
        limits::check_trace(field, dt_s, t_end_s / dt_s + 1.0, Self::ROW_BYTES, limit_bytes, raise)
    }

    /// Every event: its time (s) and kind (an index into the system's `EVENT_KINDS`).
    pub fn events(&self) -> &[(f64, usize)] {
        &self.events
    }

    /// The columns of the recorded rows.
    pub fn columns(&self, sys: &ValveSystem) -> ValveColumns {
        let mut c = ValveColumns::default();
        for (t, y, mode) in &self.rows {
            let t = *t;
            let pm = sys.pm_pa(t);
            let pw = sys.pw_pa(y[VW], mode.segment);
            c.t_s.push(t);
            c.x_mm.push(y[X] * 1e3);
            c.v_mm_s.push(y[V] * 1e3);
            c.pm_mpa.push(pm * 1e-6);
            c.pw_mpa.push(pw * 1e-6);
            c.dp_mpa.push((pm - pw) * 1e-6);
            c.q_cm3_s.push(sys.flow_m3_s(t, y, mode) * 1e6);
            c.i_ma.push(sys.current_a(t) * 1e3);
            let f = sys.core_forces(t, y, mode);
            c.f_magnet_n.push(f.magnet.force_n);
            c.f_spring_n.push(f.spring_n);
            c.f_hydraulic_n.push(f.pressure_coef_m2 * f.dp_pa + f.transient_n);
            c.f_friction_n.push(sys.friction_force_n(t, y, mode));
            c.mode.push(mode.core_name());
        }
        c
    }
}

impl Recorder<4, ValveMode> for ValveTrace {
    fn on_start(&mut self, t: f64, _y: &Vector<4>, _mode: &ValveMode) {
        self.t_origin = t;
        self.next_index = 0;
    }

    fn on_step(&mut self, mode: &ValveMode, dense: &dyn DenseOutput<4>) {
        loop {
            // Multiply rather than accumulate, so the grid does not drift.
            let t = self.t_origin + self.next_index as f64 * self.dt_s;
            if t > dense.t1() {
                break;
            }
            self.rows.push((t, dense.eval(t), *mode));
            self.next_index += 1;
        }
    }

    fn on_event(&mut self, t: f64, kind: usize, _before: &Vector<4>, after: &Vector<4>, mode: &ValveMode) {
        self.rows.push((t, *after, *mode));
        self.events.push((t, kind));
    }
}

/// Records the braking system's state at every ECU sample and at the stop.
#[derive(Default)]
pub struct BrakingTrace {
    rows: Vec<(f64, Vector<BRAKE_N>, BrakingMode)>,
}

/// A braking run as columns at the ECU rate, in output units (named in each field).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BrakingColumns {
    /// Time (s).
    pub t_s: Vec<f64>,
    /// Vehicle speed (km/h).
    pub v_kmh: Vec<f64>,
    /// Master-cylinder pressure, the driver's demand (MPa).
    pub pm_mpa: Vec<f64>,
    /// Front wheel-cylinder pressure (MPa).
    pub pw_mpa: Vec<f64>,
    /// Equivalent pressure of the motor's regenerative torque, eq 28 (MPa).
    pub p_regen_mpa: Vec<f64>,
    /// `p_regen + p_w`, what eq 32 compares with `p_m` (MPa).
    pub p_equiv_mpa: Vec<f64>,
    /// The paper's sensorless estimate `p_m − p_regen` (MPa).
    pub pw_est_mpa: Vec<f64>,
    /// Inlet coil current (mA).
    pub i_ma: Vec<f64>,
    /// Motor regenerative torque (N·m).
    pub t_motor_nm: Vec<f64>,
    /// Battery state of charge (-).
    pub soc: Vec<f64>,
    /// Deceleration (m/s²).
    pub decel_mps2: Vec<f64>,
    /// Outlet valve open (1) or shut (0).
    pub outlet_open: Vec<f64>,
    /// Distance travelled (m).
    pub dist_m: Vec<f64>,
    /// Inlet coil current command (mA).
    pub i_cmd_ma: Vec<f64>,
    /// Inlet coil temperature (°C).
    pub t_coil_c: Vec<f64>,
}

/// The columns of a braking run at the ECU rate, in the order of `pdl braking --out` and
/// `pdl.simulate_braking().arrays` (docs/keys.md).
pub const BRAKING_COLUMNS: [Column; 15] = [
    col(
        "t_s",
        "s",
        "time from the start of the run (the pedal is at 1 s in the paper's scenarios)",
    ),
    col("v_kmh", "km/h", "vehicle speed"),
    col("pm_mpa", "MPa", "master-cylinder pressure, the driver's demand"),
    col("pw_mpa", "MPa", "front wheel-cylinder pressure"),
    col(
        "p_regen_mpa",
        "MPa",
        "equivalent pressure of the motor's regenerative torque, eq 28",
    ),
    col("p_equiv_mpa", "MPa", "p_regen + p_w, what eq 32 compares with p_m"),
    col("pw_est_mpa", "MPa", "the paper's sensorless estimate p_m − p_regen"),
    col("i_ma", "mA", "inlet coil current"),
    col("t_motor_nm", "N·m", "motor regenerative torque on its shaft"),
    col("soc", "-", "battery state of charge"),
    col("decel_mps2", "m/s²", "vehicle deceleration"),
    col("outlet_open", "flag", "outlet valve open (1) or shut (0)"),
    col("dist_m", "m", "distance travelled"),
    col("i_cmd_ma", "mA", "inlet coil current the ECU commands"),
    col("t_coil_c", "°C", "inlet coil temperature"),
];

impl BrakingColumns {
    /// Each column with its values, in the order of [`BRAKING_COLUMNS`].
    pub fn named(&self) -> [(&'static Column, &[f64]); 15] {
        let c = &BRAKING_COLUMNS;
        [
            (&c[0], &self.t_s),
            (&c[1], &self.v_kmh),
            (&c[2], &self.pm_mpa),
            (&c[3], &self.pw_mpa),
            (&c[4], &self.p_regen_mpa),
            (&c[5], &self.p_equiv_mpa),
            (&c[6], &self.pw_est_mpa),
            (&c[7], &self.i_ma),
            (&c[8], &self.t_motor_nm),
            (&c[9], &self.soc),
            (&c[10], &self.decel_mps2),
            (&c[11], &self.outlet_open),
            (&c[12], &self.dist_m),
            (&c[13], &self.i_cmd_ma),
            (&c[14], &self.t_coil_c),
        ]
    }
}

impl BrakingTrace {
    /// Memory one row costs (bytes): the recorded state and its output columns.
    pub const ROW_BYTES: usize =
        std::mem::size_of::<(f64, Vector<BRAKE_N>, BrakingMode)>() + BRAKING_COLUMNS.len() * std::mem::size_of::<f64>();

    /// Refuse, before the run, a braking run whose trace (one row per ECU sample up to
    /// `inputs.t_end_s`) would exceed `limit_bytes` in memory; `raise` says how to raise it.
    pub fn check_size(params: &crate::params::Params, limit_bytes: u64, raise: &str) -> Result<(), ParamError> {
        let rows = params.inputs.t_end_s * params.control.sample_hz + 2.0;
        limits::check_trace(
            "control.sample_hz",
            params.control.sample_hz,
            rows,
            Self::ROW_BYTES,
            limit_bytes,
            &format!("one row per sample over {} s; {raise}", params.inputs.t_end_s),
        )
    }

    /// The columns of the recorded samples.
    pub fn columns(&self, sys: &BrakingSystem) -> BrakingColumns {
        let mut c = BrakingColumns::default();
        for (t, y, mode) in &self.rows {
            let s = sys.snapshot(*t, y, mode);
            let p_regen = sys.blending().p_regen_pa(y[ix::TORQUE]);
            c.t_s.push(*t);
            c.v_kmh.push(y[ix::SPEED] * 3.6);
            c.pm_mpa.push(s.pm_pa * 1e-6);
            c.pw_mpa.push(s.pw_pa * 1e-6);
            c.p_regen_mpa.push(p_regen * 1e-6);
            c.p_equiv_mpa.push((p_regen + s.pw_pa) * 1e-6);
            c.pw_est_mpa.push((s.pm_pa - p_regen) * 1e-6);
            c.i_ma.push(y[ix::COIL] * 1e3);
            c.t_motor_nm.push(y[ix::TORQUE]);
            c.soc.push(y[ix::SOC]);
            c.decel_mps2.push(-s.accel_m_s2);
            c.outlet_open.push(f64::from(u8::from(mode.outlet_open)));
            c.dist_m.push(y[ix::DIST]);
            c.i_cmd_ma.push(mode.act.inlet_current_a * 1e3);
            c.t_coil_c.push(y[ix::T_COIL]);
        }
        c
    }
}

impl Recorder<BRAKE_N, BrakingMode> for BrakingTrace {
    fn on_step(&mut self, _mode: &BrakingMode, _dense: &dyn DenseOutput<BRAKE_N>) {}
    fn on_event(
        &mut self,
        t: f64,
        kind: usize,
        _before: &Vector<BRAKE_N>,
        after: &Vector<BRAKE_N>,
        mode: &BrakingMode,
    ) {
        if kind == brake_event::CONTROL_SAMPLE || kind == brake_event::VEHICLE_STOP {
            self.rows.push((t, *after, *mode));
        }
    }
}
