//! The regenerative braking system as one hybrid system (docs/model.md §10): the front brake circuit
//! (inlet valve, wheel cylinder, outlet valve, accumulator), the coil, the vehicle with its axles
//! and tyres, the motor and the battery, and the ECU sampled at `control.sample_hz`.
//!
//! Both front wheel circuits are identical and driven alike, so one circuit is integrated and its
//! `p_w` brakes both front wheels; the rear wheels get `p_m` unmodulated, sized by `β`. Energies
//! are integrated as quadrature states so the energy balance can be checked, not assumed.
//!
//! The Jacobian is by forward differences over the columns that can be non-zero (the quadrature
//! states feed nothing back), each column re-evaluating only the rows its state moves (the
//! circuit's or the vehicle's, docs/model.md §10.1): an analytic one for 20 states is future
//! work, and the Rosenbrock methods tolerate the `√ε` error of a difference Jacobian at the
//! tolerances used here.

use super::actuators::Actuators;
use super::inlet::{CORE_EVENT_KINDS, Core, G_CHECK, InletState, InletValve, Slide, Zone, event as core_event};
use super::{Guards, HybridSystem, MAX_GUARDS, Matrix, Vector};
use crate::control::blending::Blending;
use crate::control::command::Command;
use crate::control::ecu::Ecu;
use crate::control::{ControllerState, Measurements};
use crate::input::Signal;
use crate::params::{CoilModel, Params, TyreModel};
use crate::physics::accumulator::{Accumulator, LpaStop, ReturnPump};
use crate::physics::caliper::PvCurve;
use crate::physics::check_valve::CheckValve;
use crate::physics::coil::{Coil, DriverStage};
use crate::physics::orifice::Orifice;
use crate::physics::{battery, motor, tyre, vehicle};

/// Size of the braking system's state.
pub const N: usize = 20;

/// State indices (units in the doc of each).
pub mod ix {
    /// Inlet core position (m).
    pub const X: usize = 0;
    /// Inlet core velocity (m/s).
    pub const V: usize = 1;
    /// Wheel-cylinder fluid volume (m³).
    pub const VW: usize = 2;
    /// Fluid delivered by the master cylinder (m³).
    pub const VIN: usize = 3;
    /// Fluid in the low-pressure accumulator (m³).
    pub const VLPA: usize = 4;
    /// Inlet coil current (A).
    pub const COIL: usize = 5;
    /// Vehicle speed (m/s).
    pub const SPEED: usize = 6;
    /// Distance travelled (m).
    pub const DIST: usize = 7;
    /// Front axle speed (rad/s).
    pub const OMEGA_F: usize = 8;
    /// Rear axle speed (rad/s).
    pub const OMEGA_R: usize = 9;
    /// Motor regenerative torque on its shaft (N·m).
    pub const TORQUE: usize = 10;
    /// Battery state of charge (-).
    pub const SOC: usize = 11;
    /// Friction-brake heat (J).
    pub const E_FRICTION: usize = 12;
    /// Aerodynamic drag work (J).
    pub const E_AERO: usize = 13;
    /// Rolling-resistance work (J).
    pub const E_ROLL: usize = 14;
    /// Tyre slip losses (J).
    pub const E_SLIP: usize = 15;
    /// Motor losses (J).
    pub const E_MOTOR_LOSS: usize = 16;
    /// Battery resistive losses (J).
    pub const E_BATTERY_LOSS: usize = 17;
    /// Energy stored in the battery, `∫ V_oc I dt` (J).
    pub const E_BATTERY: usize = 18;
    /// Inlet coil temperature (°C).
    pub const T_COIL: usize = 19;
}
use ix::*;

/// The Jacobian's columns that can be non-zero: the states that feed back into the dynamics (the
/// energy integrals, the distance and the delivered volume feed nothing, and neither does the
/// state of charge: the battery's current is set by the power alone, docs/model.md §10.1, and the
/// ECU reads the SOC only at its samples).
pub const JACOBIAN_COLUMNS: [usize; 10] = [X, V, VW, VLPA, COIL, SPEED, OMEGA_F, OMEGA_R, TORQUE, T_COIL];

/// Event kinds of the braking system (the first ones are the inlet valve's).
pub mod event {
    pub use super::core_event::*;
    const CORE: usize = super::CORE_EVENT_KINDS.len();
    /// An ECU sample.
    pub const CONTROL_SAMPLE: usize = CORE;
    /// The outlet valve switched.
    pub const OUTLET_SWITCH: usize = CORE + 1;
    /// An edge of the ECU's command within its period (a PWM edge of the inlet).
    pub const COMMAND_EDGE: usize = CORE + 2;
    /// The vehicle came to rest (below `vehicle.v_stop_kmh`): ends the run.
    pub const VEHICLE_STOP: usize = CORE + 3;
    /// The accumulator reached its lower stop (emptied).
    pub const LPA_EMPTY: usize = CORE + 4;
    /// The accumulator reached its capacity.
    pub const LPA_FULL: usize = CORE + 5;
    /// The accumulator's piston left a stop.
    pub const LPA_LEAVES_STOP: usize = CORE + 6;
    /// The coil's current regulator reached its supply voltage (either sign).
    pub const DRIVER_AT_SUPPLY: usize = CORE + 7;
    /// The coil's current regulator is back within its supply.
    pub const DRIVER_REGULATES: usize = CORE + 8;
}

const G_SEG_LO: usize = 2;
const G_SEG_HI: usize = 3;
const G_STOP: usize = 5;
/// Guard slot of the accumulator's stops.
const G_LPA: usize = 7;
/// Guard slot of the coil driver's supply limit.
const G_DRIVER: usize = 9;
/// The time over which a flow off an accumulator stop is expressed as a volume for its guard (s).
const LPA_GUARD_TIME_S: f64 = 1e-3;

/// Discrete state: valve core, caliper segment, outlet valve, and the ECU's memory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrakingMode {
    /// Inlet core mode.
    pub core: Core,
    /// Inlet core position branch.
    pub zone: Zone,
    /// Inlet core sliding direction (meaningful while FREE, with friction).
    pub slide: Slide,
    /// Caliper P-V segment.
    pub segment: usize,
    /// The outlet valve is physically open.
    pub outlet_open: bool,
    /// The check valve in parallel with the inlet is off its seat.
    pub check_open: bool,
    /// Where the accumulator's piston is.
    pub lpa: LpaStop,
    /// Where the coil's current regulator is (always `Regulating` for a voltage driver).
    pub driver: DriverStage,
    /// The accumulator volumes at which its piston last reached its empty and its full stop
    /// (m³; 0 and the capacity to begin with, then within an event tolerance of them).
    pub lpa_low_m3: f64,
    /// See `lpa_low_m3`.
    pub lpa_high_m3: f64,
    /// The ECU's memory (unused when the ECU is outside the plant).
    pub ctrl: ControllerState,
    /// The ECU's commands as the plant's actuators hold them.
    pub act: Actuators,
}

/// Everything computed from the state at one instant, for the RHS, the recorder and the ECU.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Snapshot {
    /// Master-cylinder pressure (Pa).
    pub pm_pa: f64,
    /// Wheel-cylinder pressure (Pa).
    pub pw_pa: f64,
    /// Accumulator pressure (Pa).
    pub p_lpa_pa: f64,
    /// Flow from the master cylinder into the wheel cylinder (m³/s): the inlet's less the check
    /// valve's back.
    pub q_in: f64,
    /// Outlet flow (m³/s).
    pub q_out: f64,
    /// Front and rear friction brake torques (N·m, both wheels of the axle).
    pub t_brake_front_nm: f64,
    /// See `t_brake_front_nm`.
    pub t_brake_rear_nm: f64,
    /// Tyre forces on the vehicle, front and rear axle (N, + forward).
    pub fx_front_n: f64,
    /// See `fx_front_n`.
    pub fx_rear_n: f64,
    /// Vehicle acceleration (m/s²).
    pub accel_m_s2: f64,
    /// Motor mechanical power absorbed (W).
    pub p_mech_w: f64,
    /// Battery charging current (A).
    pub i_battery_a: f64,
}

/// The front and rear tyres' friction coefficients (Magic Formula).
#[derive(Debug, Clone, Copy)]
struct TyreMu {
    front: f64,
    rear: f64,
}

/// What the vehicle's rows of one right-hand side computed on the way, for the snapshot.
struct VehicleForces {
    t_bf: f64,
    t_br: f64,
    fx_f: f64,
    fx_r: f64,
    accel: f64,
    p_mech: f64,
    i_batt: f64,
}

/// The hydraulic part of one right-hand-side evaluation.
struct Hydraulics {
    /// Master-cylinder pressure (Pa).
    pm: f64,
    /// Wheel-cylinder pressure (Pa).
    pw: f64,
    /// Low-pressure accumulator pressure (Pa).
    p_lpa: f64,
    /// Outlet flow, wheel cylinder to accumulator (m³/s).
    q_out: f64,
    /// Check-valve flow, wheel cylinder back to the master cylinder (m³/s).
    q_back: f64,
    /// Return-pump flow, accumulator to the master cylinder's side (m³/s).
    q_pump: f64,
    /// Inlet flow (m³/s) and net core force (N).
    inlet: InletState,
}

/// The braking system of a validated parameter set.
#[derive(Debug, Clone)]
pub struct BrakingSystem {
    params: Params,
    inlet: InletValve,
    check: CheckValve,
    caliper: PvCurve,
    outlet: Orifice,
    outlet_area_m2: f64,
    lpa: Accumulator,
    pump: ReturnPump,
    pm: Signal,
    blending: Blending,
    /// The ECU in the plant's process, or `None` when its commands come from outside
    /// ([`BrakingSystem::with_external_ecu`]).
    ecu: Option<Ecu>,
    /// With the ECU outside: its command for the first sample, at the start of the run.
    initial_command: Command,
    /// The outlet valve's response to its command (s), the plant's own.
    outlet_delay_s: f64,
    /// Front and rear axle inertias (kg·m²); the front one carries the motor rotor.
    j_front: f64,
    j_rear: f64,
    /// The inlet coil and its driver.
    coil: Coil,
    dt_sample_s: f64,
    v_stop_m_s: f64,
    scales: Vector<N>,
}

impl BrakingSystem {
    /// Build the system with its ECU; `pm` is the driver's master-cylinder pressure against time.
    pub fn new(p: &Params) -> Self {
        Self::build(p, Some(Ecu::new(p)))
    }

    /// Build the plant alone: the ECU's command for the first sample is `initial_command` (its
    /// answer to [`BrakingSystem::initial_measurement`]); at every later sample the integration
    /// is paused ([`BrakingSystem::sample_due`]) and the caller puts the command in `mode.act.next`.
    pub fn with_external_ecu(p: &Params, initial_command: Command) -> Self {
        let mut sys = Self::build(p, None);
        sys.initial_command = initial_command;
        sys
    }

    /// What the ECU measures at the start of the run, before its first sample.
    pub fn initial_measurement(&self) -> Measurements {
        let y = self.initial_state();
        let (pw, _) = self.caliper.pressure(y[VW], self.caliper.segment_of(y[VW]));
        self.measure_with_pw(0.0, &y, pw)
    }

    fn build(p: &Params, ecu: Option<Ecu>) -> Self {
        let clearance = p.caliper.aw * p.caliper.xwm;
        let v0 = p.vehicle.v0_kmh / 3.6;
        let omega0 = v0 / p.tyre.radius;
        let ratio = p.motor.ratio();
        let mut scales = Vector::<N>::repeat(1.0);
        scales[X] = p.valve.xm;
        scales[V] = p.valve.xm * 1e3;
        scales[VW] = clearance;
        scales[VIN] = clearance;
        scales[VLPA] = clearance;
        scales[COIL] = 0.1;
        scales[T_COIL] = 100.0;
        scales[SPEED] = v0;
        scales[DIST] = v0;
        scales[OMEGA_F] = omega0;
        scales[OMEGA_R] = omega0;
        scales[TORQUE] = p.motor.t_peak_nm.max(1.0);
        scales[SOC] = 1.0;
        let ke0 = 0.5 * p.vehicle.mass * v0 * v0;
        for i in E_FRICTION..=E_BATTERY {
            scales[i] = ke0;
        }
        BrakingSystem {
            params: p.clone(),
            inlet: InletValve::new(&p.valve, &p.fluid),
            check: CheckValve::new(&p.check_valve, &p.valve, &p.fluid),
            caliper: PvCurve::new(&p.caliper),
            outlet: Orifice::with(p.outlet.cd, p.valve.re_cr, p.valve.p_cr_floor, &p.fluid),
            outlet_area_m2: 0.25 * std::f64::consts::PI * p.outlet.d_bore * p.outlet.d_bore,
            lpa: Accumulator::new(&p.lpa),
            pump: ReturnPump::new(&p.pump),
            pm: Signal::new(&p.inputs.pm_pa),
            blending: Blending::new(p),
            ecu,
            initial_command: Command::SAFE,
            outlet_delay_s: p.outlet.delay_s,
            j_front: 2.0 * p.tyre.j_wheel + p.motor.j_rotor * ratio * ratio,
            j_rear: 2.0 * p.tyre.j_wheel,
            // A voltage driver applies R I_cmd with the resistance the ECU believes (docs/model.md §10.4).
            coil: Coil::new(
                &p.coil,
                p.ecu.coil(&p.coil).driver_r_ohm,
                p.ecu.coil_temperature == crate::params::CoilTemperature::Measured,
            ),
            dt_sample_s: 1.0 / p.control.sample_hz,
            v_stop_m_s: p.vehicle.v_stop_kmh / 3.6,
            scales,
        }
    }

    /// The parameters the system was built from.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The blending strategy (for `p_regen` and demands).
    pub fn blending(&self) -> &Blending {
        &self.blending
    }

    /// Initial state: cruising at `v0`, wheels rolling, valve open, caliper and accumulator empty.
    pub fn initial_state(&self) -> Vector<N> {
        let p = &self.params;
        let v0 = p.vehicle.v0_kmh / 3.6;
        let mut y = Vector::<N>::zeros();
        y[X] = p.valve.xm;
        y[SPEED] = v0;
        y[OMEGA_F] = v0 / p.tyre.radius;
        y[OMEGA_R] = v0 / p.tyre.radius;
        y[SOC] = p.battery.soc0;
        y[T_COIL] = p.coil.temp_c;
        y
    }

    /// Kinetic energy of the state, translational and rotational (J).
    pub fn kinetic_energy_j(&self, y: &Vector<N>) -> f64 {
        0.5 * self.params.vehicle.mass * y[SPEED] * y[SPEED]
            + 0.5 * self.j_front * y[OMEGA_F] * y[OMEGA_F]
            + 0.5 * self.j_rear * y[OMEGA_R] * y[OMEGA_R]
    }

    /// Master-cylinder pressure (Pa) at `t`.
    pub fn pm_pa(&self, t: f64) -> f64 {
        self.pm.eval(t).0
    }

    /// Everything derived from the state at `(t, y, mode)`.
    pub fn snapshot(&self, t: f64, y: &Vector<N>, mode: &BrakingMode) -> Snapshot {
        self.evaluate(t, y, mode).1
    }

    /// Front and rear Magic Formula friction coefficients: functions of the vehicle and wheel
    /// speeds only.
    #[inline]
    fn tyre_mu(&self, y: &Vector<N>) -> TyreMu {
        TyreMu {
            front: self.tyre_mu_of(y, OMEGA_F),
            rear: self.tyre_mu_of(y, OMEGA_R),
        }
    }

    /// The Magic Formula friction coefficient of the axle whose speed is state `omega` (`OMEGA_F`
    /// or `OMEGA_R`), the same number [`Self::tyre_mu`] gives for it.
    #[inline]
    fn tyre_mu_of(&self, y: &Vector<N>, omega: usize) -> f64 {
        let t = &self.params.tyre;
        let speed = y[SPEED];
        let v_ref = tyre::slip_reference_m_s(speed, t.v_floor);
        tyre::magic_formula_mu(t, tyre::slip(y[omega], t.radius, speed, v_ref))
    }

    /// The forward-difference step of the Jacobian's column `j`: `1e-7` of the state or of its
    /// scale. Just off the seat the laminar slot flow grows as x², so a step of the stroke's
    /// scale would be a large part of x: the core's column steps relative to x itself, down to a
    /// thousandth of the stroke (a forward difference of x² errs by h/2x).
    #[inline]
    pub fn difference_step(&self, y: &Vector<N>, j: usize) -> f64 {
        let floor = if j == X { 1e-3 * self.scales[j] } else { self.scales[j] };
        1e-7 * y[j].abs().max(floor)
    }

    /// The hydraulic circuit at `(t, y, mode)`: pressures, outlet flow and the inlet core.
    #[inline(always)]
    fn hydraulics(&self, t: f64, y: &Vector<N>, mode: &BrakingMode) -> Hydraulics {
        self.hydraulics_with(t, y, mode, self.inlet.friction_n(mode.core, mode.slide))
    }

    /// [`BrakingSystem::hydraulics`] with the inlet core's Coulomb friction `friction_n` (N)
    /// given: 0 for the force on a core at rest.
    #[inline(always)]
    fn hydraulics_with(&self, t: f64, y: &Vector<N>, mode: &BrakingMode, friction_n: f64) -> Hydraulics {
        let (pm, pm_dot) = self.pm.eval(t);
        let (pw, dpw_dv) = self.caliper.pressure(y[VW], mode.segment);
        let p_lpa = self.lpa.pressure_pa(y[VLPA]);
        let (q_natural, pump) = self.lpa_flows(pm, pw, p_lpa, mode);
        // On its stops the accumulator passes what the other side allows: empty, the pump takes
        // only what the outlet brings; full, the outlet passes only what the pump takes away
        // (docs/model.md §10.1).
        let (q_out, q_pump) = match mode.lpa {
            LpaStop::Empty => (q_natural.max(0.0), pump.min(q_natural.max(0.0))),
            LpaStop::Free => (q_natural, pump),
            LpaStop::Full => (q_natural.min(pump), pump),
        };
        let q_back = self.check.flow(mode.check_open, pw - pm).q;
        let inlet = self.inlet.state(
            mode.core,
            mode.zone,
            y[X],
            y[V],
            y[COIL],
            pm - pw,
            pm_dot + dpw_dv * (q_out + q_back),
            dpw_dv,
            friction_n,
        );
        Hydraulics {
            pm,
            pw,
            p_lpa,
            q_out,
            q_back,
            q_pump,
            inlet,
        }
    }

    /// The outlet's flow into the accumulator as the orifice law gives it (m³/s; negative when
    /// the accumulator pushes back) and the pump's delivery while running, before the stops act.
    #[inline(always)]
    fn lpa_flows(&self, pm: f64, pw: f64, p_lpa: f64, mode: &BrakingMode) -> (f64, f64) {
        let q = if mode.outlet_open {
            self.outlet.flow(self.outlet_area_m2, pw - p_lpa)
        } else {
            0.0
        };
        (q, self.pump.flow_m3_s(mode.act.command.pump_on, pm - p_lpa))
    }

    /// The rows a controller sample can change: the core, the hydraulic volumes, the coil
    /// current and the motor torque (everything that reads the mode's valve and command state).
    #[inline(always)]
    fn command_rows(&self, y: &Vector<N>, mode: &BrakingMode, h: &Hydraulics, f: &mut Vector<N>) {
        let (inlet, q_out, q_back, q_pump) = (h.inlet, h.q_out, h.q_back, h.q_pump);
        let p = &self.params;
        (f[X], f[V]) = if mode.core == Core::Free {
            (y[V], inlet.force_n * self.inlet.inv_mass)
        } else {
            (0.0, 0.0)
        };
        f[VW] = inlet.q - q_out - q_back;
        f[VIN] = inlet.q - q_back - q_pump;
        f[VLPA] = q_out - q_pump;
        f[COIL] = match p.coil.model {
            CoilModel::Direct => 0.0,
            CoilModel::FirstOrder => {
                self.coil
                    .current_rate_a_s(y[COIL], y[T_COIL], mode.act.inlet_current_a, mode.driver)
            }
        };
        f[TORQUE] = self.torque_row(y, mode);
    }

    /// The motor torque's row of `f`: the only row of the circuit's that reads `T_m`.
    #[inline(always)]
    fn torque_row(&self, y: &Vector<N>, mode: &BrakingMode) -> f64 {
        motor::torque_rate_nm_s(&self.params.motor, mode.act.command.torque_request_nm, y[TORQUE])
    }

    fn evaluate(&self, t: f64, y: &Vector<N>, mode: &BrakingMode) -> (Vector<N>, Snapshot) {
        self.evaluate_with(t, y, mode, None)
    }

    /// [`Self::evaluate`] with the tyres' friction coefficients given when the caller knows them
    /// (`y` differs from where they were computed only in states they do not depend on): the
    /// Magic Formula's four `atan` and two `sin` are a third of a right-hand side.
    #[inline(always)]
    fn evaluate_with(
        &self,
        t: f64,
        y: &Vector<N>,
        mode: &BrakingMode,
        known_mu: Option<TyreMu>,
    ) -> (Vector<N>, Snapshot) {
        let mut f = Vector::<N>::zeros();
        let h = self.circuit_rows(t, y, mode, &mut f);
        let Hydraulics {
            pm,
            pw,
            p_lpa,
            q_out,
            q_back,
            inlet,
            ..
        } = h;
        let mu = match self.params.tyre.model {
            TyreModel::MagicFormula => Some(known_mu.unwrap_or_else(|| self.tyre_mu(y))),
            TyreModel::NoSlip => None,
        };
        let v = self.vehicle_rows(y, pm, pw, mu, &mut f);
        let snap = Snapshot {
            pm_pa: pm,
            pw_pa: pw,
            p_lpa_pa: p_lpa,
            q_in: inlet.q - q_back,
            q_out,
            t_brake_front_nm: v.t_bf,
            t_brake_rear_nm: v.t_br,
            fx_front_n: v.fx_f,
            fx_rear_n: v.fx_r,
            accel_m_s2: v.accel,
            p_mech_w: v.p_mech,
            i_battery_a: v.i_batt,
        };
        (f, snap)
    }

    /// The circuit's rows of `f` (the core, the hydraulic volumes, the coil's current and
    /// temperature, the motor torque): functions of `t` and of `X, V, V_w, V_lpa, I, T_coil, T_m`
    /// only, never of the vehicle's states, and `T_m` only in its own row
    /// ([`Self::torque_row`]); the difference Jacobian relies on both.
    #[inline(always)]
    fn circuit_rows(&self, t: f64, y: &Vector<N>, mode: &BrakingMode, f: &mut Vector<N>) -> Hydraulics {
        let h = self.hydraulics(t, y, mode);
        self.command_rows(y, mode, &h, f);
        f[T_COIL] = self.coil.heating_rate_k_s(y[COIL], y[T_COIL]);
        h
    }

    /// The vehicle's rows of `f` (speed, distance, axle speeds, state of charge and the energy
    /// integrals) at inlet and wheel pressures `pm`, `pw` (Pa), with the tyres' friction
    /// coefficients `mu` (`None` for the no-slip model): functions of `p_m`, `p_w` and of
    /// `v, ω_f, ω_r, T_m` only.
    #[inline(always)]
    fn vehicle_rows(&self, y: &Vector<N>, pm: f64, pw: f64, mu: Option<TyreMu>, f: &mut Vector<N>) -> VehicleForces {
        let p = &self.params;
        let veh = &p.vehicle;
        let r = p.tyre.radius;
        let speed = y[SPEED];
        let weight = veh.mass * veh.g;
        let f_aero = vehicle::aero_drag_n(veh, speed);
        let f_roll = vehicle::rolling_resistance_n(veh);
        let f_res = f_aero + f_roll;
        let sign_f = vehicle::friction_sign(y[OMEGA_F], p.brake.omega_smooth);
        let sign_r = vehicle::friction_sign(y[OMEGA_R], p.brake.omega_smooth);
        let t_bf = self.blending.k_brake * pw.max(0.0) * sign_f;
        let t_br = self.blending.rear_torque_per_pa() * pm.max(0.0) * sign_r;
        let ratio = self.blending.ratio;
        let t_motor_axle = y[TORQUE] * ratio * sign_f;
        let (fx_f, fx_r, accel, omega_f_dot, omega_r_dot) = match mu {
            Some(TyreMu {
                front: mu_f,
                rear: mu_r,
            }) => {
                let fz_f = vehicle::front_load_n(veh, mu_f, mu_r, f_res);
                let fz_r = weight - fz_f;
                let (fx_f, fx_r) = (mu_f * fz_f, mu_r * fz_r);
                let accel = (fx_f + fx_r - f_res) / veh.mass;
                let wf = (-t_bf - t_motor_axle - fx_f * r) / self.j_front;
                let wr = (-t_br - fx_r * r) / self.j_rear;
                (fx_f, fx_r, accel, wf, wr)
            }
            None => {
                let m_eff = veh.mass + (self.j_front + self.j_rear) / (r * r);
                let accel = (-(t_bf + t_br + t_motor_axle) / r - f_res) / m_eff;
                // The tyre forces that make the wheels decelerate with the vehicle.
                let fx_f = (-t_bf - t_motor_axle - self.j_front * accel / r) / r;
                let fx_r = (-t_br - self.j_rear * accel / r) / r;
                (fx_f, fx_r, accel, accel / r, accel / r)
            }
        };
        f[SPEED] = accel;
        f[DIST] = speed;
        f[OMEGA_F] = omega_f_dot;
        f[OMEGA_R] = omega_r_dot;

        // Motor and battery.
        let p_mech = t_motor_axle * y[OMEGA_F];
        let p_elec = motor::generated_power_w(&p.motor, p_mech);
        let b = &p.battery;
        let i_batt = battery::charge_current_a(b, p_elec);
        f[SOC] = battery::soc_rate_per_s(b, i_batt);
        f[E_FRICTION] = t_bf * y[OMEGA_F] + t_br * y[OMEGA_R];
        f[E_AERO] = f_aero * speed;
        f[E_ROLL] = f_roll * speed;
        f[E_SLIP] = fx_f * (y[OMEGA_F] * r - speed) + fx_r * (y[OMEGA_R] * r - speed);
        f[E_MOTOR_LOSS] = p_mech - p_elec;
        f[E_BATTERY_LOSS] = i_batt * i_batt * b.r_int;
        f[E_BATTERY] = b.v_oc * i_batt;
        VehicleForces {
            t_bf,
            t_br,
            fx_f,
            fx_r,
            accel,
            p_mech,
            i_batt,
        }
    }

    /// The solver's resolution of the accumulator's guard (m³): its scale times `atol`.
    fn lpa_floor_m3(&self) -> f64 {
        self.params.solver.atol * self.scales[VW]
    }

    /// The accumulator's guard (m³) at inlet pressure `pm` (Pa): between its stops the distance to the nearer one; on a
    /// stop, what would move it off, as the volume it would move in `LPA_GUARD_TIME_S`: on the
    /// empty stop the outlet's inflow beyond what the pump takes, on the full one the pump's
    /// draw beyond what the outlet brings.
    fn lpa_guard(&self, pm: f64, y: &Vector<N>, mode: &BrakingMode) -> f64 {
        let v = y[VLPA];
        if mode.lpa == LpaStop::Free {
            // From the volumes at which the piston last reached its stops: a stop's event fires
            // once the volume is past it by the guard's resolution, and the piston leaving that
            // stop must not see itself still past it (an event cascade). No volume is reset.
            return (v - mode.lpa_low_m3).min(mode.lpa_high_m3 - v);
        }
        let pw = self.caliper.pressure(y[VW], mode.segment).0;
        let (q, pump) = self.lpa_flows(pm, pw, self.lpa.pressure_pa(v), mode);
        // One resolution floor above zero, so a piston resting on its stop with nothing moving
        // (outlet shut, pump off) has a guard strictly positive, not one sitting on zero. The
        // stop modes' flows are those of the free piston once it would move off (the
        // accumulator fills on its empty stop when the outlet brings more than the pump takes),
        // so the offset changes no flow, only when the mode is named.
        let floor = self.lpa_floor_m3();
        match mode.lpa {
            LpaStop::Empty => (pump - q) * LPA_GUARD_TIME_S + floor,
            _ => (q - pump) * LPA_GUARD_TIME_S + floor,
        }
    }

    /// Net inlet-core force (N), friction aside, if the core were free at `x` on `zone` with `v = 0`.
    fn core_force_at(&self, t: f64, y: &Vector<N>, mode: &BrakingMode, x: f64, zone: Zone) -> f64 {
        let mut y = *y;
        y[X] = x;
        y[V] = 0.0;
        let free = BrakingMode {
            core: Core::Free,
            zone,
            ..*mode
        };
        // The hydraulics alone: the vehicle (tyre atan/sin) does not act on the core, and this
        // runs at every guard evaluation while the core is held.
        self.hydraulics_with(t, &y, &free, 0.0).inlet.force_n
    }

    /// What the ECU measures at `(t, y, mode)`.
    pub fn measure(&self, t: f64, y: &Vector<N>, mode: &BrakingMode) -> Measurements {
        let (pw, _) = self.caliper.pressure(y[VW], mode.segment);
        self.measure_with_pw(t, y, pw)
    }

    fn measure_with_pw(&self, t: f64, y: &Vector<N>, pw: f64) -> Measurements {
        Measurements {
            t_s: t,
            pm_pa: self.pm_pa(t),
            pw_pa: pw,
            motor_torque_nm: y[TORQUE],
            motor_speed_rad_s: y[OMEGA_F] * self.blending.ratio,
            vehicle_speed_m_s: y[SPEED],
            soc: y[SOC],
        }
    }

    /// Time of ECU sample `k` (s), by multiplication so the grid does not drift.
    pub fn sample_time(&self, k: u64) -> f64 {
        k as f64 * self.dt_sample_s
    }

    /// Whether the ECU's next sample is due at `t` (to rounding): the breakpoint at which a plant
    /// with its ECU outside pauses for the command.
    pub fn sample_due(&self, t: f64, mode: &BrakingMode) -> bool {
        t >= self.sample_time(mode.act.sample) - 1e-12
    }

    /// The ECU in the plant's process, if there is one.
    pub fn ecu(&self) -> Option<&Ecu> {
        self.ecu.as_ref()
    }

    /// The coil follows a new command at once in the direct model; a current regulator's stage
    /// is the one the new command puts it in.
    fn apply_current(&self, y: &mut Vector<N>, mode: &mut BrakingMode) {
        match self.params.coil.model {
            CoilModel::Direct => y[COIL] = mode.act.inlet_current_a,
            CoilModel::FirstOrder => {
                mode.driver = self.coil.stage(y[COIL], y[T_COIL], mode.act.inlet_current_a);
            }
        }
    }

    /// Whether the driver's supply keeps the coil from its command at this state.
    pub fn supply_limits(&self, y: &Vector<N>, mode: &BrakingMode) -> bool {
        self.params.coil.model == CoilModel::FirstOrder && self.coil.supply_limits(y[T_COIL], mode.act.inlet_current_a)
    }

    /// The guard of the driver's stage (V): infinite unless a current regulator drives a
    /// first-order coil.
    fn driver_guard(&self, y: &Vector<N>, mode: &BrakingMode) -> f64 {
        match self.params.coil.model {
            CoilModel::Direct => f64::INFINITY,
            CoilModel::FirstOrder => self
                .coil
                .guard_v(y[COIL], y[T_COIL], mode.act.inlet_current_a, mode.driver),
        }
    }
}

impl HybridSystem<N> for BrakingSystem {
    type Mode = BrakingMode;

    const EVENT_KINDS: &'static [&'static str] = &[
        CORE_EVENT_KINDS[0],
        CORE_EVENT_KINDS[1],
        CORE_EVENT_KINDS[2],
        CORE_EVENT_KINDS[3],
        CORE_EVENT_KINDS[4],
        CORE_EVENT_KINDS[5],
        CORE_EVENT_KINDS[6],
        CORE_EVENT_KINDS[7],
        CORE_EVENT_KINDS[8],
        CORE_EVENT_KINDS[9],
        CORE_EVENT_KINDS[10],
        "control_sample",
        "outlet_switch",
        "command_edge",
        "vehicle_stop",
        "lpa_empty",
        "lpa_full",
        "lpa_leaves_stop",
        "driver_at_supply",
        "driver_regulates",
    ];
    const BREAKPOINT_KIND: usize = event::INPUT_BREAKPOINT;

    fn rhs(&self, t: f64, y: &Vector<N>, mode: &BrakingMode) -> Vector<N> {
        self.evaluate(t, y, mode).0
    }

    fn rhs_jac(
        &self,
        t: f64,
        y: &Vector<N>,
        mode: &BrakingMode,
        jac: &mut Matrix<N>,
        dfdt: &mut Vector<N>,
    ) -> Vector<N> {
        let mu = matches!(self.params.tyre.model, TyreModel::MagicFormula).then(|| self.tyre_mu(y));
        let f0 = self.evaluate_with(t, y, mode, mu).0;
        jac.fill(0.0);
        let (pm, pw) = (self.pm.eval(t).0, self.caliper.pressure(y[VW], mode.segment).0);
        for &j in &JACOBIAN_COLUMNS {
            let h = self.difference_step(y, j);
            let mut yp = *y;
            yp[j] += h;
            // Each column re-evaluates only the rows its state can move (`circuit_rows`,
            // `vehicle_rows`); the others keep `f0`'s values, so their differences are the exact
            // zeros a full evaluation gives (tested to the bit against one).
            let fp = match j {
                X | V | VLPA | COIL | T_COIL => {
                    let mut fp = f0;
                    self.circuit_rows(t, &yp, mode, &mut fp);
                    fp
                }
                SPEED | OMEGA_F | OMEGA_R | TORQUE => {
                    // A wheel's speed moves its own tyre only; the vehicle's moves both.
                    let mu = mu.map(|base| match j {
                        OMEGA_F => TyreMu {
                            front: self.tyre_mu_of(&yp, OMEGA_F),
                            ..base
                        },
                        OMEGA_R => TyreMu {
                            rear: self.tyre_mu_of(&yp, OMEGA_R),
                            ..base
                        },
                        SPEED => self.tyre_mu(&yp),
                        _ => base,
                    });
                    let mut fp = f0;
                    if j == TORQUE {
                        fp[TORQUE] = self.torque_row(&yp, mode);
                    }
                    self.vehicle_rows(&yp, pm, pw, mu, &mut fp);
                    fp
                }
                // V_w (through p_w) moves both.
                _ => self.evaluate_with(t, &yp, mode, mu).0,
            };
            for i in 0..N {
                jac[(i, j)] = (fp[i] - f0[i]) / h;
            }
        }
        let ht = 1e-7 * t.abs().max(1e-3);
        *dfdt = (self.evaluate_with(t + ht, y, mode, mu).0 - f0) / ht;
        f0
    }

    fn guards(&self, t: f64, y: &Vector<N>, mode: &BrakingMode) -> Guards {
        let mut g = [f64::INFINITY; MAX_GUARDS];
        let (v_lo, v_hi) = self.caliper.bounds(mode.segment);
        g[G_SEG_LO] = y[VW] - v_lo;
        g[G_SEG_HI] = v_hi - y[VW];
        g[G_STOP] = y[SPEED] - self.v_stop_m_s;
        let pm = self.pm.eval(t).0;
        g[G_CHECK] = self.check.guard_m3(mode.check_open, y[VW], &self.caliper, pm);
        g[G_LPA] = self.lpa_guard(pm, y, mode);
        g[G_DRIVER] = self.driver_guard(y, mode);
        let held = || {
            let (x, _, zone) = self.inlet.effective(mode.core, mode.zone, y[X], 0.0);
            self.core_force_at(t, y, mode, x, zone)
        };
        self.inlet
            .guards(mode.core, mode.zone, mode.slide, y[X], y[V], held, &mut g);
        g
    }

    fn on_event(&self, t: f64, y: &mut Vector<N>, mode: &mut BrakingMode, guard: usize) -> usize {
        match guard {
            G_SEG_LO => {
                mode.segment -= 1;
                event::CALIPER_PHASE
            }
            G_SEG_HI => {
                mode.segment += 1;
                event::CALIPER_PHASE
            }
            G_STOP => event::VEHICLE_STOP,
            G_DRIVER => {
                mode.driver = self
                    .coil
                    .next_stage(mode.driver, y[COIL], y[T_COIL], mode.act.inlet_current_a);
                if mode.driver == DriverStage::Regulating {
                    event::DRIVER_REGULATES
                } else {
                    event::DRIVER_AT_SUPPLY
                }
            }
            G_CHECK => {
                mode.check_open = !mode.check_open;
                event::CHECK_VALVE
            }
            G_LPA => match mode.lpa {
                // The stop's event fired one resolution floor past it; it is remembered 0.99 of a
                // floor back, so the piston leaving it is not past it at once (its guard starts
                // at −0.99 floor) and the next arrival is past it by 1 % of a floor more, not a
                // whole floor: no cascade, and no ratchet.
                LpaStop::Free if y[VLPA] < 0.5 * self.lpa.capacity_m3() => {
                    let back = 0.99 * self.lpa_floor_m3();
                    (mode.lpa, mode.lpa_low_m3) = (LpaStop::Empty, (y[VLPA] + back).min(0.0));
                    event::LPA_EMPTY
                }
                LpaStop::Free => {
                    let back = 0.99 * self.lpa_floor_m3();
                    let cap = self.lpa.capacity_m3();
                    (mode.lpa, mode.lpa_high_m3) = (LpaStop::Full, (y[VLPA] - back).max(cap));
                    event::LPA_FULL
                }
                LpaStop::Empty | LpaStop::Full => {
                    mode.lpa = LpaStop::Free;
                    event::LPA_LEAVES_STOP
                }
            },
            _ => {
                let (ys, ms) = (*y, *mode);
                let force_at = |x: f64, zone: Zone| self.core_force_at(t, &ys, &ms, x, zone);
                let (mut x, mut v) = (y[X], y[V]);
                let kind = self.inlet.on_event(
                    guard,
                    &mut x,
                    &mut v,
                    &mut mode.core,
                    &mut mode.zone,
                    &mut mode.slide,
                    force_at,
                );
                (y[X], y[V]) = (x, v);
                kind
            }
        }
    }

    fn initial_mode(&self, t: f64, y: &mut Vector<N>) -> BrakingMode {
        let mut mode = BrakingMode {
            core: Core::Free,
            zone: self.inlet.zone_of(y[X]),
            slide: Slide::Opening,
            segment: self.caliper.segment_of(y[VW]),
            outlet_open: false,
            check_open: false,
            lpa: LpaStop::Empty,
            lpa_low_m3: 0.0,
            lpa_high_m3: self.lpa.capacity_m3(),
            driver: DriverStage::Regulating,
            ctrl: ControllerState::default(),
            act: Actuators::default(),
        };
        let pw = self.caliper.pressure(y[VW], mode.segment).0;
        mode.check_open = self.check.opens_at(pw - self.pm.eval(t).0);
        mode.lpa = if y[VLPA] <= 0.0 {
            LpaStop::Empty
        } else if y[VLPA] >= self.lpa.capacity_m3() {
            LpaStop::Full
        } else {
            LpaStop::Free
        };
        // The ECU samples on the grid k/f_s; its first sample is the first grid time at or after
        // the start (at t itself when a run starts on the grid, as from t = 0).
        mode.act.sample = ((t - 1e-12) / self.dt_sample_s).ceil().max(0.0) as u64;
        if self.ecu.is_none() {
            mode.act.next = Some(self.initial_command);
        }
        self.on_breakpoint(t, y, &mut mode);
        let (ys, ms) = (*y, mode);
        let force_at = |x: f64, zone: Zone| self.core_force_at(t, &ys, &ms, x, zone);
        let (mut x, mut v) = (y[X], y[V]);
        let (core, zone, slide) = self.inlet.initial(&mut x, &mut v, force_at);
        (y[X], y[V]) = (x, v);
        BrakingMode {
            core,
            zone,
            slide,
            ..mode
        }
    }

    fn next_breakpoint(&self, t: f64, mode: &BrakingMode) -> f64 {
        let act = &mode.act;
        let next = self.pm.next_breakpoint(t).min(self.sample_time(act.sample));
        next.min(act.next_outlet_switch_s()).min(act.next_inlet_edge_s())
    }

    fn on_breakpoint(&self, t: f64, y: &mut Vector<N>, mode: &mut BrakingMode) -> usize {
        let mut kind = Self::BREAKPOINT_KIND;
        // Once the piston has left a stop, that stop is at its volume again for the next
        // arrival, so repeated arrivals do not ratchet the volume past it (`lpa_guard`).
        if mode.lpa == LpaStop::Free {
            let cap = self.lpa.capacity_m3();
            if y[VLPA] > 0.0 {
                mode.lpa_low_m3 = 0.0;
            }
            if y[VLPA] < cap {
                mode.lpa_high_m3 = cap;
            }
        }
        if let Some(open) = mode.act.take_outlet_switches(t) {
            mode.outlet_open = open;
            kind = event::OUTLET_SWITCH;
        }
        if self.sample_due(t, mode) {
            let k = mode.act.sample;
            let command = match &self.ecu {
                Some(ecu) => {
                    let m = self.measure(t, y, mode);
                    ecu.sample(&m, &mut mode.ctrl, k)
                }
                None => mode.act.next.take().unwrap_or(Command::SAFE),
            };
            mode.act.apply(command, t, self.outlet_delay_s);
            mode.act.sample += 1;
            kind = event::CONTROL_SAMPLE;
        } else if mode.act.take_inlet_edges(t) && kind == Self::BREAKPOINT_KIND {
            kind = event::COMMAND_EDGE;
        }
        // A command that acts with no delay is due now.
        if let Some(open) = mode.act.take_outlet_switches(t) {
            mode.outlet_open = open;
        }
        self.apply_current(y, mode);
        kind
    }

    fn patch_rhs(&self, t: f64, y: &Vector<N>, mode: &BrakingMode, f: &mut Vector<N>) -> bool {
        // A breakpoint changes the outlet and the commands, and with the direct coil model the
        // coil current in `y`; the vehicle, tyre, motor-speed and energy rows read none of them
        // (the caliper segment they read through p_w only changes at events).
        if self.params.coil.model == CoilModel::Direct {
            return false;
        }
        let h = self.hydraulics(t, y, mode);
        self.command_rows(y, mode, &h, f);
        true
    }

    fn scales(&self) -> Vector<N> {
        self.scales
    }

    fn guard_scales(&self) -> Guards {
        let mut g = [f64::INFINITY; MAX_GUARDS];
        self.inlet.guard_scales(&mut g);
        g[G_SEG_LO] = self.scales[VW];
        g[G_SEG_HI] = self.scales[VW];
        g[G_STOP] = self.scales[SPEED];
        g[G_CHECK] = self.scales[VW];
        g[G_LPA] = self.scales[VW];
        g[G_DRIVER] = self.coil.supply_v();
        g
    }

    fn is_terminal(&self, kind: usize) -> bool {
        kind == event::VEHICLE_STOP
    }
}
