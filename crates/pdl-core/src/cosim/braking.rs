//! The braking plant as a co-simulation slave (docs/model.md §12.2): the plant of `pdl plant`
//! (`plant::Plant`, docs/hil.md) advanced by communication steps of whole ECU periods, its
//! input at each step the ECU's command for the step's first period (with its timed edges)
//! and its outputs the sensors the plant sends an ECU outside.
//!
//! A step of `k` periods applies the command for the first and holds its final levels for the
//! other `k − 1` ([`Command::held`]), as a bus holds the last frame; a host that steps at the
//! ECU rate gives a command per period and the slave is the plant of `pdl plant` to the bit.
//!
//! The integration is the plant's one loop, held between steps with its step size and stages,
//! so it cannot be copied; a saved state ([`BrakingSnapshot`]) is the parameters and the
//! commands applied, and restoring one re-runs the plant on them, to the bit (the replay of
//! `pdl hil --replay`). Saving costs a copy of the command log (about 130 bytes per period),
//! restoring the run so far (about 5 µs per period).

use crate::braking_run::BrakingRun;
use crate::control::command::Command;
use crate::error::{ParamError, PdlError};
use crate::params::Params;
use crate::plant::{self, Plant, Sensors};
use crate::scenario;
use crate::system::braking::BrakingSystem;

self_cell::self_cell!(
    /// The plant's system and the plant integrating it (which borrows it), owned together.
    struct PlantCell {
        owner: BrakingSystem,
        #[not_covariant]
        dependent: Plant,
    }
);

/// How a step ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepEnd {
    /// At its communication point, the run going on.
    Reached,
    /// The run ended at `t_s` (the car stopped, or `inputs.t_end_s`), at or before the
    /// communication point: later steps do nothing.
    Ended {
        /// When it ended (s).
        t_s: f64,
    },
}

/// A saved state of a [`BrakingCosim`]: its parameters and the commands it applied, one per
/// ECU period from the first.
#[derive(Debug, Clone, PartialEq)]
pub struct BrakingSnapshot {
    params: Params,
    commands: Vec<Command>,
}

/// The braking plant slave.
pub struct BrakingCosim {
    params: Params,
    pedal_time_s: f64,
    dt_s: f64,
    /// One per period applied, from sample 0.
    commands: Vec<Command>,
    /// `None` until the first step: the system is built on its first command.
    plant: Option<PlantCell>,
}

impl std::fmt::Debug for BrakingCosim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BrakingCosim")
            .field("t_s", &self.t_s())
            .field("periods", &self.commands.len())
            .field("ended", &self.ended())
            .finish()
    }
}

impl BrakingCosim {
    /// The plant of `params` (validated; its pedal is `inputs.pm_pa`, the KPI window opens when
    /// it is first pressed, `scenario::pedal_time_s`) at rest at its first sample, `t = 0`.
    pub fn new(params: &Params) -> Result<Self, PdlError> {
        params.validate()?;
        Ok(BrakingCosim {
            pedal_time_s: scenario::pedal_time_s(&params.inputs.pm_pa),
            dt_s: 1.0 / params.control.sample_hz,
            params: params.clone(),
            commands: Vec::new(),
            plant: None,
        })
    }

    /// The ECU period (s): a step is a whole number of them.
    pub fn sample_time_s(&self) -> f64 {
        self.dt_s
    }

    /// The parameters it runs.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The time of the slave (s): its sample, or where the run ended.
    pub fn t_s(&self) -> f64 {
        self.plant.as_ref().map_or(0.0, |c| c.with_dependent(|_, p| p.t_s()))
    }

    /// The run has ended (the car stopped, or the time ran out).
    pub fn ended(&self) -> bool {
        self.plant.as_ref().is_some_and(|c| c.with_dependent(|_, p| p.done()))
    }

    /// Periods applied so far.
    pub fn periods(&self) -> usize {
        self.commands.len()
    }

    /// What the plant's sensors read now (a wheel-pressure sensor fitted).
    pub fn sensors(&self) -> Sensors {
        match &self.plant {
            Some(c) => c.with_dependent(|_, p| p.sensors(true)),
            None => plant::initial_sensors(&self.params, true),
        }
    }

    /// The KPIs as they stand (`None` before the first step).
    pub fn run_so_far(&self) -> Option<BrakingRun> {
        self.plant.as_ref().map(|c| c.with_dependent(|_, p| p.run_so_far()))
    }

    /// Advance by `h_s`, a whole number `k ≥ 1` of ECU periods: `command` for the first period
    /// (checked by `plant::check_command`), its final levels held for the rest. A refused
    /// command or step size changes nothing; on a solver failure the slave is back where the
    /// step started, so a host may retry.
    pub fn do_step(&mut self, h_s: f64, command: &Command) -> Result<StepEnd, PdlError> {
        let t = self.t_s();
        if self.ended() {
            return Ok(StepEnd::Ended { t_s: t });
        }
        let k = self.periods_in(h_s)?;
        let t_next = (self.commands.len() + 1) as f64 * self.dt_s;
        plant::check_command(&self.params, command, t, t_next).map_err(|message| ParamError::Parse {
            source_name: format!("the command for the period from {t} s"),
            message,
        })?;
        let before = self.commands.len();
        match self.apply(command, k) {
            Ok(()) => Ok(if self.ended() {
                StepEnd::Ended { t_s: self.t_s() }
            } else {
                StepEnd::Reached
            }),
            Err(e) => {
                self.commands.truncate(before);
                let commands = std::mem::take(&mut self.commands);
                self.plant = None;
                self.replay(&commands)
                    .expect("a replay of periods that ran before runs again");
                Err(e)
            }
        }
    }

    /// `h_s` in ECU periods, or why it is not a whole number of them.
    fn periods_in(&self, h_s: f64) -> Result<u64, ParamError> {
        let k = (h_s / self.dt_s).round();
        if !(h_s.is_finite() && k >= 1.0 && (h_s - k * self.dt_s).abs() <= 1e-9 * self.dt_s.max(h_s)) {
            return Err(ParamError::invalid(
                "communicationStepSize",
                format!("{h_s} s"),
                format!(
                    "must be a whole number ≥ 1 of ECU periods of {} s (control.sample_hz = {} Hz): the plant takes commands at the ECU's samples",
                    self.dt_s, self.params.control.sample_hz
                ),
            ));
        }
        Ok(k as u64)
    }

    /// Apply `command` for one period and its held levels for `k − 1` more, or until the end.
    fn apply(&mut self, command: &Command, k: u64) -> Result<(), PdlError> {
        self.period(*command)?;
        let held = command.held();
        for _ in 1..k {
            if self.ended() {
                break;
            }
            self.period(held)?;
        }
        Ok(())
    }

    /// One period of `command`: the first builds the system on it.
    fn period(&mut self, command: Command) -> Result<(), PdlError> {
        match &mut self.plant {
            None => {
                let pedal = self.pedal_time_s;
                let sys = BrakingSystem::with_external_ecu(&self.params, command);
                self.plant = Some(PlantCell::try_new(sys, |sys| Plant::new(sys, pedal))?);
            }
            Some(c) => c.with_dependent_mut(|_, p| p.apply(command))?,
        }
        self.commands.push(command);
        Ok(())
    }

    /// Run the plant on `commands` from its first sample.
    fn replay(&mut self, commands: &[Command]) -> Result<(), PdlError> {
        for c in commands {
            if self.ended() {
                break;
            }
            self.period(*c)?;
        }
        Ok(())
    }

    /// Save the state: the parameters and the commands applied.
    pub fn snapshot(&self) -> BrakingSnapshot {
        BrakingSnapshot {
            params: self.params.clone(),
            commands: self.commands.clone(),
        }
    }

    /// The slave of a saved state, re-run on its commands (the same to the bit).
    pub fn restore(snapshot: &BrakingSnapshot) -> Result<Self, PdlError> {
        let mut s = BrakingCosim::new(&snapshot.params)?;
        s.replay(&snapshot.commands)?;
        Ok(s)
    }
}
