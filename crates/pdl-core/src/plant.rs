//! The braking plant with its ECU outside (docs/model.md §10.9, docs/hil.md): advanced one ECU
//! period per command, the integrator adaptive inside the period and ending exactly on its next
//! sample, where it waits. The dense output never runs ahead of a command that has not arrived.
//!
//! Advanced period by period, the plant is the run `braking_run::simulate` integrates at once,
//! to the bit, when it gets the commands the ECU in the plant's process would give (a test): the
//! integration is one loop, held between commands.

use std::time::Instant;

use crate::braking_run::{self, BrakingRun, TracedBrakingRun};
use crate::control::Measurements;
use crate::control::command::Command;
use crate::error::PdlError;
use crate::metrics::braking::BrakingTracker;
use crate::params::Params;
use crate::solver::{self, Integration, Progress};
use crate::system::braking::{BrakingMode, BrakingSystem, N};
use crate::trace::BrakingTrace;

/// What the plant records: the KPI tracker and the trace at the ECU rate.
type Recorders<'a> = (BrakingTracker<'a>, BrakingTrace);

/// The ECU's view of the plant at its first sample, before a plant exists: the ECU's answer to
/// it is the plant's first command ([`BrakingSystem::with_external_ecu`]).
pub fn initial_measurement(params: &Params) -> Measurements {
    BrakingSystem::with_external_ecu(params, Command::SAFE).initial_measurement()
}

/// What the plant's sensors read at a sample, as it sends them to an ECU outside (docs/hil.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensors {
    /// Sample time (s).
    pub t_s: f64,
    /// Master-cylinder pressure (Pa).
    pub pm_pa: f64,
    /// Front wheel-cylinder pressure (Pa); NaN where no sensor is fitted.
    pub pw_pa: f64,
    /// Front wheels' speed (rad/s; left and right alike, one circuit is integrated).
    pub wheel_speed_front_rad_s: f64,
    /// Rear wheels' speed (rad/s).
    pub wheel_speed_rear_rad_s: f64,
    /// Vehicle speed (m/s).
    pub vehicle_speed_m_s: f64,
    /// Motor speed (rad/s).
    pub motor_speed_rad_s: f64,
    /// Motor regenerative torque on its shaft, as its controller reports it (N·m).
    pub motor_torque_nm: f64,
    /// Battery state of charge (-).
    pub battery_soc: f64,
    /// The charging current the battery accepts now (A): `battery.i_charge_max`, 0 once full.
    pub battery_charge_limit_a: f64,
}

/// The sensors' names, in the order of [`Sensors::values`]: the fields of [`Sensors`], the names
/// every surface gives them (the message log's columns, Python's `pdl.hil.Sensors`).
pub const SENSOR_NAMES: [&str; 10] = [
    "t_s",
    "pm_pa",
    "pw_pa",
    "wheel_speed_front_rad_s",
    "wheel_speed_rear_rad_s",
    "vehicle_speed_m_s",
    "motor_speed_rad_s",
    "motor_torque_nm",
    "battery_soc",
    "battery_charge_limit_a",
];

impl Sensors {
    /// The readings in the order of [`SENSOR_NAMES`].
    pub fn values(&self) -> [f64; 10] {
        [
            self.t_s,
            self.pm_pa,
            self.pw_pa,
            self.wheel_speed_front_rad_s,
            self.wheel_speed_rear_rad_s,
            self.vehicle_speed_m_s,
            self.motor_speed_rad_s,
            self.motor_torque_nm,
            self.battery_soc,
            self.battery_charge_limit_a,
        ]
    }

    /// The sensors of readings in the order of [`SENSOR_NAMES`].
    pub fn from_values(v: [f64; 10]) -> Self {
        Sensors {
            t_s: v[0],
            pm_pa: v[1],
            pw_pa: v[2],
            wheel_speed_front_rad_s: v[3],
            wheel_speed_rear_rad_s: v[4],
            vehicle_speed_m_s: v[5],
            motor_speed_rad_s: v[6],
            motor_torque_nm: v[7],
            battery_soc: v[8],
            battery_charge_limit_a: v[9],
        }
    }

    /// The plant's sensors reading `m`, with the wheel speeds and the battery's limit of `params`.
    pub fn of(m: &Measurements, wheel_speeds_rad_s: (f64, f64), params: &Params, pw_sensor: bool) -> Self {
        let b = &params.battery;
        Sensors {
            t_s: m.t_s,
            pm_pa: m.pm_pa,
            pw_pa: if pw_sensor { m.pw_pa } else { f64::NAN },
            wheel_speed_front_rad_s: wheel_speeds_rad_s.0,
            wheel_speed_rear_rad_s: wheel_speeds_rad_s.1,
            vehicle_speed_m_s: m.vehicle_speed_m_s,
            motor_speed_rad_s: m.motor_speed_rad_s,
            motor_torque_nm: m.motor_torque_nm,
            battery_soc: m.soc,
            battery_charge_limit_a: if m.soc < b.soc_max { b.i_charge_max } else { 0.0 },
        }
    }

    /// What the ECU's controllers take of them.
    pub fn measurements(&self) -> Measurements {
        Measurements {
            t_s: self.t_s,
            pm_pa: self.pm_pa,
            pw_pa: self.pw_pa,
            motor_torque_nm: self.motor_torque_nm,
            motor_speed_rad_s: self.motor_speed_rad_s,
            vehicle_speed_m_s: self.vehicle_speed_m_s,
            soc: self.battery_soc,
        }
    }
}

/// The sensors at the first sample, before a plant exists ([`initial_measurement`]).
pub fn initial_sensors(params: &Params, pw_sensor: bool) -> Sensors {
    let sys = BrakingSystem::with_external_ecu(params, Command::SAFE);
    let y = sys.initial_state();
    let w = (
        y[crate::system::braking::ix::OMEGA_F],
        y[crate::system::braking::ix::OMEGA_R],
    );
    Sensors::of(&sys.initial_measurement(), w, params, pw_sensor)
}

/// The largest coil current a command may ask for (A): ten times the 0.5 A that shuts the
/// inlet; more is not a valve command but a corrupted one.
pub const MAX_COMMAND_CURRENT_A: f64 = 10.0;

/// The largest torque request, over the motor's peak torque (-): the motor delivers no more
/// than its envelope, so a request beyond ten times it is a corrupted one.
pub const MAX_TORQUE_OVER_PEAK: f64 = 10.0;

/// Check a command an ECU outside sent for the period `[t_s, t_next_s)` against what the plant
/// of `params` accepts: finite values, a current within [`MAX_COMMAND_CURRENT_A`], a torque
/// within [`MAX_TORQUE_OVER_PEAK`] times the motor's peak, edges inside the period
/// ([`Command::check`]). Every surface that takes commands from outside checks them here.
pub fn check_command(params: &Params, command: &Command, t_s: f64, t_next_s: f64) -> Result<(), String> {
    command.check(
        t_s,
        t_next_s,
        MAX_COMMAND_CURRENT_A,
        MAX_TORQUE_OVER_PEAK * params.motor.t_peak_nm.max(1.0),
    )
}

/// A braking plant paused at an ECU sample, waiting for its command.
pub struct Plant<'a> {
    sys: &'a BrakingSystem,
    run: Box<dyn Integration<BrakingSystem, Recorders<'a>, N> + 'a>,
    recorders: Recorders<'a>,
    done: bool,
    compute_s: f64,
}

impl<'a> Plant<'a> {
    /// Start the plant of `sys` (built with [`BrakingSystem::with_external_ecu`], so its first
    /// sample's command is in hand) and advance it to its second sample; `pedal_time_s` starts
    /// the KPI window. Fails on the parameters' validation or a solver failure before then.
    pub fn new(sys: &'a BrakingSystem, pedal_time_s: f64) -> Result<Self, PdlError> {
        let params = sys.params();
        params.validate()?;
        assert!(
            sys.ecu().is_none(),
            "a plant advanced by commands is built with BrakingSystem::with_external_ecu"
        );
        let mut recorders = (BrakingTracker::new(sys, pedal_time_s), BrakingTrace::default());
        let start = Instant::now();
        let run = solver::start(
            sys,
            0.0,
            sys.initial_state(),
            params.inputs.t_end_s,
            &params.solver,
            &mut recorders,
        )
        .map_err(|f| PdlError::Solver(f.error))?;
        let mut plant = Plant {
            sys,
            run,
            recorders,
            done: false,
            compute_s: start.elapsed().as_secs_f64(),
        };
        plant.advance()?;
        Ok(plant)
    }

    /// The index of the sample the plant waits at.
    pub fn sample(&self) -> u64 {
        self.run.mode().act.sample
    }

    /// The time of that sample (s).
    pub fn t_s(&self) -> f64 {
        self.run.t()
    }

    /// What the ECU measures there.
    pub fn measurement(&self) -> Measurements {
        self.sys.measure(self.run.t(), self.run.y(), self.run.mode())
    }

    /// What its sensors read there (`pw_sensor`: whether a wheel-pressure sensor is fitted).
    pub fn sensors(&self, pw_sensor: bool) -> Sensors {
        let y = self.run.y();
        let w = (
            y[crate::system::braking::ix::OMEGA_F],
            y[crate::system::braking::ix::OMEGA_R],
        );
        Sensors::of(&self.measurement(), w, self.sys.params(), pw_sensor)
    }

    /// The system's mode at the sample (the command in force, the valves' states).
    pub fn mode(&self) -> &BrakingMode {
        self.run.mode()
    }

    /// The run has ended: the car stopped, or the time ran out.
    pub fn done(&self) -> bool {
        self.done
    }

    /// Wall time spent integrating so far (s).
    pub fn compute_s(&self) -> f64 {
        self.compute_s
    }

    /// Apply `command` at the sample and advance to the next one or to the end (one ECU period:
    /// a caller that must stop, on a signal, stops between periods).
    pub fn apply(&mut self, command: Command) -> Result<(), PdlError> {
        if self.done {
            return Ok(());
        }
        self.run.mode_mut().act.next = Some(command);
        self.advance()
    }

    fn advance(&mut self) -> Result<(), PdlError> {
        let sys = self.sys;
        let start = Instant::now();
        let progress = self
            .run
            .advance(&mut self.recorders, &mut |t, mode| sys.sample_due(t, mode));
        self.compute_s += start.elapsed().as_secs_f64();
        match progress.map_err(|f| PdlError::Solver(f.error))? {
            Progress::Paused => {}
            Progress::Finished => self.done = true,
        }
        Ok(())
    }

    /// The run as it stands, with its trace at the ECU rate: the KPIs of a run the car finished,
    /// or of one stopped early (`stopped` false).
    pub fn finish(self) -> TracedBrakingRun {
        let sol = self.run.solution();
        let run = braking_run::finished(&self.recorders.0, self.sys.params(), &sol, self.compute_s);
        TracedBrakingRun {
            run: Ok(run),
            columns: self.recorders.1.columns(self.sys),
        }
    }

    /// The KPIs as they stand, without ending the run.
    pub fn run_so_far(&self) -> BrakingRun {
        braking_run::finished(
            &self.recorders.0,
            self.sys.params(),
            &self.run.solution(),
            self.compute_s,
        )
    }
}

/// Re-run the plant of `params` offline on `commands`, one per sample from the first (a message
/// log's, `pdl hil --replay`): the trace the plant wrote, to the bit. A log that ends before the
/// run does ends the run there (`stopped` false).
pub fn replay(params: &Params, pedal_time_s: f64, commands: &[Command]) -> Result<TracedBrakingRun, PdlError> {
    params.validate()?;
    let Some(&first) = commands.first() else {
        return Err(PdlError::Param(crate::ParamError::invalid(
            "replay",
            "an empty log",
            "one command per ECU sample, from sample 0",
        )));
    };
    let sys = BrakingSystem::with_external_ecu(params, first);
    let mut plant = Plant::new(&sys, pedal_time_s)?;
    while !plant.done() {
        let Some(&command) = commands.get(plant.sample() as usize) else {
            break;
        };
        plant.apply(command)?;
    }
    Ok(plant.finish())
}
