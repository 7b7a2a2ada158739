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
