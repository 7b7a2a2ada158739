//! The model behind an FMU instance, whichever it is: the valve (`cosim::ValveCosim`) or the
//! braking plant (`cosim::BrakingCosim`), seen through the FMU's variables. The C API
//! (`lib.rs`) keeps the phase, the parameters and the checks common to both; this says what a
//! signal reads, what an input takes and what a step does.

use std::cell::OnceCell;

use pdl_core::cosim::{BrakingCosim, BrakingSnapshot, StepEnd, ValveCosim, ValveInputs};
use pdl_core::error::PdlError;
use pdl_core::metrics::keys::Value;
use pdl_core::params::Params;
use pdl_core::plant;
use pdl_hil::protocol::{self, COMMAND_FRAMES, Message, SENSOR_FRAMES};

use crate::model::{self, Causality, Kind, Type, Variable, Version, braking, valve};

/// How a step ended, for its status.
#[derive(Debug, Clone, PartialEq)]
pub enum Stepped {
    /// `fmi2OK`, at the communication point.
    Reached,
    /// `fmi2OK`, at the communication point, and the run has ended there.
    EndedAtPoint,
    /// The run ended at `t_s`, inside the step (the car stopped): FMI 2.0's `fmi2Discard` with
    /// `fmi2Terminated`, FMI 3.0's `terminateSimulation` with `lastSuccessfulTime`.
    Ended {
        /// When.
        t_s: f64,
        /// Why, for the log.
        why: String,
    },
    /// `fmi2Discard`: the step stopped early (the run ended inside it, or the solver failed
    /// and the slave is back at the step's start), with why.
    Discard(String),
    /// `fmi2Error`: the host's inputs or step are refused, nothing moved.
    Error(String),
}

/// The model of an instance, with its inputs as the host set them.
#[derive(Debug)]
pub enum Slave {
    /// The valve: its inputs and, from the end of initialisation, the slave.
    Valve {
        /// Values and slopes for the next step.
        inputs: ValveInputs,
        /// The slopes are inputs that stay as set (FMI 3.0); else input derivatives for one
        /// step, then zero (FMI 2.0).
        rates_held: bool,
        /// The slave.
        slave: Option<Box<ValveCosim>>,
    },
    /// The braking plant: the command datagram the inputs are written into and, from the end
    /// of initialisation, the slave.
    Braking {
        /// A command datagram (`pdl_hil::protocol`): each input is a placed signal of it.
        image: Vec<u8>,
        /// The slave.
        slave: Option<Box<BrakingCosim>>,
        /// The outputs at the current point, worked out at the first read after a step (a
        /// host reads them one by one, often all of them at every point).
        outputs: Cached,
    },
}

/// The braking plant's outputs at a communication point, each group computed once.
#[derive(Debug, Default)]
pub struct Cached {
    sensors: OnceCell<Vec<u8>>,
    kpis: OnceCell<[f64; 6]>,
}

/// A saved [`Slave`].
#[derive(Debug, Clone)]
pub enum SavedSlave {
    /// A copy of the valve.
    Valve(ValveInputs, bool, Option<Box<ValveCosim>>),
    /// The braking plant's inputs and its snapshot, restored by a re-run.
    Braking(Vec<u8>, Option<Box<BrakingSnapshot>>),
}

/// The valve's input `vr` as set.
fn valve_input(inputs: &ValveInputs, vr: u32) -> f64 {
    match vr {
        valve::PM => inputs.pm_pa,
        valve::CURRENT => inputs.current_a,
        valve::PM_RATE => inputs.pm_rate_pa_s,
        _ => inputs.current_rate_a_s,
    }
}

fn text(e: PdlError) -> String {
    e.to_string()
}

impl Slave {
    /// A fresh model of `kind` with its start inputs.
    pub fn new(kind: Kind, version: Version) -> Self {
        match kind {
            Kind::Valve => Slave::Valve {
                inputs: ValveInputs::held(0.0, 0.0),
                rates_held: version == Version::V3,
                slave: None,
            },
            Kind::Braking => Slave::Braking {
                image: model::command_image(&pdl_core::control::command::Command::SAFE),
                slave: None,
                outputs: Cached::default(),
            },
        }
    }

    /// The slave's time, once it exists.
    pub fn t_s(&self) -> Option<f64> {
        match self {
            Slave::Valve { slave, .. } => slave.as_ref().map(|s| s.t_s()),
            Slave::Braking { slave, .. } => slave.as_ref().map(|s| s.t_s()),
        }
    }

    /// The run has ended (the braking plant's car stopped): `fmi2Terminated`.
    pub fn ended(&self) -> bool {
        match self {
            Slave::Valve { .. } => false,
            Slave::Braking { slave, .. } => slave.as_ref().is_some_and(|s| s.ended()),
        }
    }

    /// A signal's value (an input as set, an output as it stands); before the slave exists the
    /// outputs are those of one built now from `params` at `t0_s`.
    pub fn get(&self, v: &Variable, params: &Params, t0_s: f64) -> Result<f64, String> {
        match self {
            Slave::Valve { inputs, slave, .. } => {
                let built;
                let s = match slave {
                    Some(s) => s,
                    None if v.causality == Causality::Input => return Ok(valve_input(inputs, v.vr)),
                    None => {
                        built = ValveCosim::new(params, t0_s, *inputs).map_err(text)?;
                        &built
                    }
                };
                let o = s.outputs();
                Ok(match v.vr {
                    valve::PM | valve::CURRENT | valve::PM_RATE | valve::CURRENT_RATE => valve_input(inputs, v.vr),
                    valve::PW => o.pw_pa,
                    valve::DP => o.dp_pa,
                    valve::X => o.x_m,
                    valve::V => o.v_m_s,
                    valve::Q => o.q_m3_s,
                    _ => f64::from(o.mode),
                })
            }
            Slave::Braking { image, slave, outputs } => {
                let vr = v.vr;
                if vr < braking::SENSORS {
                    let p = protocol::placed(&COMMAND_FRAMES).nth((vr - braking::INPUTS) as usize);
                    return Ok(p.expect("an input's signal").read(image));
                }
                if vr < braking::KPIS {
                    let datagram = || {
                        let sensors = match slave {
                            Some(s) => s.sensors(),
                            None => plant::initial_sensors(params, true),
                        };
                        let mut datagram = Vec::new();
                        protocol::encode(&Message::Sensors { seq: 0, sensors }, &mut datagram);
                        datagram
                    };
                    let p = protocol::placed(&SENSOR_FRAMES).nth((vr - braking::SENSORS) as usize);
                    let p = p.expect("an output's signal");
                    // Before the slave exists the parameters may still change: nothing is cached.
                    return Ok(match slave {
                        Some(_) => p.read(outputs.sensors.get_or_init(datagram)),
                        None => p.read(&datagram()),
                    });
                }
                if vr == braking::RUN_ENDED {
                    return Ok(f64::from(u8::from(self.ended())));
                }
                let Some(s) = slave else {
                    return Ok(f64::NAN);
                };
                let kpis = outputs.kpis.get_or_init(|| {
                    let run = s.run_so_far();
                    std::array::from_fn(|k| match run.as_ref().map(|r| (braking::kpi(k).value)(r)) {
                        Some(Value::Real(x)) => x,
                        _ => f64::NAN,
                    })
                });
                Ok(kpis[(vr - braking::KPIS) as usize])
            }
        }
    }

    /// Set input `v` to `value` (checked: on an error nothing changes).
    pub fn set(&mut self, v: &Variable, value: f64) -> Result<(), String> {
        match self {
            Slave::Valve { inputs, slave, .. } => {
                let mut next = *inputs;
                match v.vr {
                    valve::PM => next.pm_pa = value,
                    valve::CURRENT => next.current_a = value,
                    valve::PM_RATE => next.pm_rate_pa_s = value,
                    _ => next.current_rate_a_s = value,
                }
                next.check().map_err(|e| e.to_string())?;
                *inputs = next;
                if let Some(s) = slave.as_mut() {
                    s.set_inputs(next).map_err(|e| e.to_string())?;
                }
                Ok(())
            }
            Slave::Braking { image, .. } => {
                let p = protocol::placed(&COMMAND_FRAMES)
                    .nth((v.vr - braking::INPUTS) as usize)
                    .expect("an input's signal");
                let s = p.signal;
                // The bus's own range for each signal; NaN only where the bus means "none"
                // (the ECU's estimate of a pressure it does not keep).
                let none_allowed = s.name == protocol::report::PW_ESTIMATE.name && value.is_nan();
                if v.ty == Type::Real && !none_allowed && !(value.is_finite() && (s.min..=s.max).contains(&value)) {
                    return Err(format!(
                        "{} = {value}: must be a finite number in [{}, {}] {}",
                        s.name, s.min, s.max, s.unit
                    ));
                }
                p.write(image, value)
            }
        }
    }

    /// Set the first derivative of input `vr` for the next step.
    pub fn set_derivative(&mut self, vr: u32, value: f64) -> Result<(), String> {
        match self {
            Slave::Valve { inputs, slave, .. } => {
                let mut next = *inputs;
                match vr {
                    valve::PM => next.pm_rate_pa_s = value,
                    valve::CURRENT => next.current_rate_a_s = value,
                    other => return Err(format!("{other} is not a real input")),
                }
                next.check().map_err(|e| e.to_string())?;
                *inputs = next;
                if let Some(s) = slave.as_mut() {
                    s.set_inputs(next).map_err(|e| e.to_string())?;
                }
                Ok(())
            }
            Slave::Braking { .. } => {
                Err("the braking plant's inputs are commands held over a step (canInterpolateInputs is false)".into())
            }
        }
    }

    /// End the initialisation: the slave of `params` at `t0_s` with the inputs set.
    pub fn start(&mut self, params: &Params, t0_s: f64) -> Result<(), String> {
        match self {
            Slave::Valve { inputs, slave, .. } => {
                *slave = Some(Box::new(ValveCosim::new(params, t0_s, *inputs).map_err(text)?));
            }
            Slave::Braking { slave, outputs, .. } => {
                *outputs = Cached::default();
                if t0_s != 0.0 {
                    return Err(format!(
                        "startTime = {t0_s} s: the braking plant starts at 0 s (its ECU samples are k / control.sample_hz)"
                    ));
                }
                *slave = Some(Box::new(BrakingCosim::new(params).map_err(text)?));
            }
        }
        Ok(())
    }

    /// Advance by `h_s` from the slave's time (the caller has checked the point and the step's
    /// sign).
    pub fn do_step(&mut self, h_s: f64) -> Stepped {
        match self {
            Slave::Valve {
                inputs,
                slave,
                rates_held,
            } => {
                let Some(s) = slave.as_mut() else {
                    return Stepped::Error("no slave (initialisation did not finish)".into());
                };
                let t = s.t_s();
                if let Err(e) = s.set_inputs(*inputs) {
                    return Stepped::Error(e.to_string());
                }
                match s.do_step(h_s) {
                    Ok(()) => {
                        // FMI 2.0's derivatives were for this step: the next holds the inputs at
                        // the values the host set unless it sets slopes again.
                        if !*rates_held {
                            inputs.pm_rate_pa_s = 0.0;
                            inputs.current_rate_a_s = 0.0;
                        }
                        Stepped::Reached
                    }
                    Err(e) => Stepped::Discard(format!("from {t} s by {h_s} s: {e}")),
                }
            }
            Slave::Braking { image, slave, outputs } => {
                // Whatever the step does, the outputs are worked out again.
                *outputs = Cached::default();
                let Some(s) = slave.as_mut() else {
                    return Stepped::Error("no slave (initialisation did not finish)".into());
                };
                let t = s.t_s();
                if s.ended() {
                    return Stepped::Discard(format!("the run ended at {t} s (run_ended): there is nothing to step"));
                }
                let command = match protocol::decode(image) {
                    Ok(Message::Command { command, .. }) => command,
                    Ok(_) => unreachable!("the image is a command datagram"),
                    Err(e) => return Stepped::Error(format!("the command inputs: {e}")),
                };
                match s.do_step(h_s, &command) {
                    Ok(StepEnd::Reached) => Stepped::Reached,
                    Ok(StepEnd::Ended { t_s }) if t_s >= t + h_s - 1e-9 * h_s => Stepped::EndedAtPoint,
                    Ok(StepEnd::Ended { t_s }) => Stepped::Ended {
                        t_s,
                        why: format!(
                            "the run ended at {t_s} s, inside the step from {t} s by {h_s} s (the car stopped)"
                        ),
                    },
                    Err(PdlError::Param(e)) => Stepped::Error(e.to_string()),
                    Err(e) => Stepped::Discard(format!("from {t} s by {h_s} s: {e}")),
                }
            }
        }
    }

    /// Save the model.
    pub fn save(&self) -> SavedSlave {
        match self {
            Slave::Valve {
                inputs,
                slave,
                rates_held,
            } => SavedSlave::Valve(*inputs, *rates_held, slave.clone()),
            Slave::Braking { image, slave, .. } => {
                SavedSlave::Braking(image.clone(), slave.as_ref().map(|s| Box::new(s.snapshot())))
            }
        }
    }

    /// The model of a saved state.
    pub fn restore(saved: &SavedSlave) -> Result<Slave, String> {
        Ok(match saved {
            SavedSlave::Valve(inputs, rates_held, slave) => Slave::Valve {
                inputs: *inputs,
                rates_held: *rates_held,
                slave: slave.clone(),
            },
            SavedSlave::Braking(image, snapshot) => Slave::Braking {
                image: image.clone(),
                slave: match snapshot {
                    Some(s) => Some(Box::new(BrakingCosim::restore(s).map_err(text)?)),
                    None => None,
                },
                outputs: Cached::default(),
            },
        })
    }
}
