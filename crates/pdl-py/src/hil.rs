//! The ECU's side of the HIL protocol for Python (`pdl.hil`, docs/hil.md): a link to a
//! `pdl plant --udp`, and pdl's own controllers as a Python ECU can run them. The sensors and the
//! command cross as dicts of SI floats named as in docs/pdl-hil.dbc.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use pdl_core::control::ControllerState;
use pdl_core::control::command::{Command, Timed};
use pdl_core::control::ecu::Ecu;
use pdl_core::plant::{SENSOR_NAMES, Sensors};
use pdl_hil::client::{ClientError, Event, PlantLink};

use crate::{HilError, ParamError, PyParams, number, shown};

/// The command keys a dict may hold.
const COMMAND_KEYS: [&str; 8] = [
    "inlet_current_a",
    "inlet_edges",
    "outlet_open",
    "outlet_edges",
    "motor_torque_request_nm",
    "pump_on",
    "pw_estimate_pa",
    "releasing",
];

fn sensors_dict<'py>(py: Python<'py>, s: &Sensors) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in SENSOR_NAMES.iter().zip(s.values()) {
        d.set_item(*k, v)?;
    }
    Ok(d)
}

fn sensors_of(d: &Bound<'_, PyDict>) -> PyResult<Sensors> {
    let mut v = [0.0; 10];
    for (slot, k) in v.iter_mut().zip(SENSOR_NAMES) {
        *slot = match d.get_item(k)? {
            Some(x) => number(&format!("sensors[{k:?}]"), &x)?,
            None => {
                return Err(ParamError::new_err(format!(
                    "sensors: no {k:?}; a sensors dict holds {SENSOR_NAMES:?}"
                )));
            }
        };
    }
    Ok(Sensors::from_values(v))
}

fn command_dict<'py>(py: Python<'py>, c: &Command) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("inlet_current_a", c.inlet_current_a.level)?;
    d.set_item(
        "inlet_edges",
        PyList::new(py, c.inlet_current_a.edges().iter().copied())?,
    )?;
    d.set_item("outlet_open", c.outlet_open.level)?;
    d.set_item("outlet_edges", PyList::new(py, c.outlet_open.edges().iter().copied())?)?;
    d.set_item("motor_torque_request_nm", c.torque_request_nm)?;
    d.set_item("pump_on", c.pump_on)?;
    d.set_item("pw_estimate_pa", c.pw_estimate_pa)?;
    d.set_item("releasing", c.releasing)?;
    Ok(d)
}

fn flag(name: &str, v: &Bound<'_, PyAny>) -> PyResult<bool> {
    v.extract::<bool>()
        .map_err(|_| ParamError::new_err(format!("command[{name:?}] = {}: must be True or False", shown(v))))
}

fn edges<T: Copy + PartialEq>(
    name: &str,
    level: T,
    v: Option<Bound<'_, PyAny>>,
    item: &dyn Fn(&Bound<'_, PyAny>) -> PyResult<T>,
) -> PyResult<Timed<T>> {
    let mut t = Timed::steady(level);
    let Some(v) = v else { return Ok(t) };
    let bad = || {
        ParamError::new_err(format!(
            "command[{name:?}] = {}: must be a list of at most {} (t_s, value) pairs",
            shown(&v),
            pdl_core::control::command::MAX_EDGES
        ))
    };
    for e in v.try_iter().map_err(|_| bad())? {
        let e = e?;
        let pair = e.cast::<PyTuple>().map_err(|_| bad())?;
        if pair.len() != 2 {
            return Err(bad());
        }
        let at = number(&format!("{name} time"), &pair.get_item(0)?)?;
        if !t.push(at, item(&pair.get_item(1)?)?) {
            return Err(bad());
        }
    }
    Ok(t)
}

/// A command from a dict: what it leaves out is the safe state's (inlet de-energised, outlet
/// shut, no torque, pump off, no estimate); an unknown key is an error naming it.
pub(crate) fn command_of(d: &Bound<'_, PyDict>) -> PyResult<Command> {
    for k in d.keys() {
        let k: String = k.extract()?;
        if !COMMAND_KEYS.contains(&k.as_str()) {
            return Err(ParamError::new_err(format!(
                "command: unknown key {k:?}; a command holds {COMMAND_KEYS:?}"
            )));
        }
    }
    let real = |k: &str, default: f64| -> PyResult<f64> {
        match d.get_item(k)? {
            Some(v) => number(&format!("command[{k:?}]"), &v),
            None => Ok(default),
        }
    };
    let boolean = |k: &str| -> PyResult<bool> {
        match d.get_item(k)? {
            Some(v) => flag(k, &v),
            None => Ok(false),
        }
    };
    let safe = Command::SAFE;
    Ok(Command {
        inlet_current_a: edges(
            "inlet_edges",
            real("inlet_current_a", 0.0)?,
            d.get_item("inlet_edges")?,
            &|v| number("inlet edge current", v),
        )?,
        outlet_open: edges(
            "outlet_edges",
            boolean("outlet_open")?,
            d.get_item("outlet_edges")?,
            &|v| flag("outlet edge", v),
        )?,
        torque_request_nm: real("motor_torque_request_nm", safe.torque_request_nm)?,
        pump_on: boolean("pump_on")?,
        pw_estimate_pa: real("pw_estimate_pa", f64::NAN)?,
        releasing: boolean("releasing")?,
    })
}

fn hil_err(e: ClientError) -> PyErr {
    HilError::new_err(e.to_string())
}

/// A link to a `pdl plant --udp` at `address` (`"127.0.0.1:9870"`), from an ephemeral port.
#[pyclass(name = "HilLink", module = "pdl._pdl")]
pub struct HilLink {
    inner: PlantLink,
}

#[pymethods]
impl HilLink {
    #[new]
    fn new(address: &str) -> PyResult<Self> {
        let addr = address.parse().map_err(|_| {
            ParamError::new_err(format!(
                "address = {}: must be IP:PORT, such as 127.0.0.1:9870",
                pdl_core::error::echo(address)
            ))
        })?;
        Ok(HilLink {
            inner: PlantLink::new(addr).map_err(hil_err)?,
        })
    }

    /// The plant's next sample as `(seq, sensors)`, or `None` at its end; raises `HilError` if
    /// it sends nothing within `timeout_s`. Waits with the GIL released, Ctrl-C checked every
    /// 0.1 s.
    #[pyo3(signature = (timeout_s = 30.0))]
    fn next<'py>(&mut self, py: Python<'py>, timeout_s: f64) -> PyResult<Option<(u64, Bound<'py, PyDict>)>> {
        if !(timeout_s.is_finite() && timeout_s > 0.0) {
            return Err(ParamError::new_err(format!("timeout_s = {timeout_s}: must be > 0 s")));
        }
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs_f64(timeout_s);
        loop {
            let left = deadline
                .saturating_duration_since(std::time::Instant::now())
                .as_secs_f64();
            let slice = left.clamp(1e-3, 0.1);
            let link = &mut self.inner;
            let got = py.detach(|| link.next(slice));
            match got {
                Ok(Event::Sensors { seq, sensors }) => return Ok(Some((seq, sensors_dict(py, &sensors)?))),
                Ok(Event::End) => return Ok(None),
                Err(ClientError::Silent(_)) if left > slice => py.check_signals()?,
                Err(ClientError::Silent(_)) => {
                    return Err(HilError::new_err(format!(
                        "the plant sent nothing within timeout_s = {timeout_s} s"
                    )));
                }
                Err(e) => return Err(hil_err(e)),
            }
        }
    }

    /// Send the command answering sample `seq` at `t_s` (a dict, see `pdl.hil.Command`).
    fn send(&mut self, seq: u64, t_s: f64, command: &Bound<'_, PyDict>) -> PyResult<()> {
        let c = command_of(command)?;
        self.inner.send(seq, t_s, &c).map_err(hil_err)
    }
}

/// pdl's own ECU (its `control.controller`, pdl or pwm) for a Python ECU to run.
#[pyclass(name = "HilController", module = "pdl._pdl")]
pub struct HilController {
    ecu: Ecu,
    memory: ControllerState,
}

#[pymethods]
impl HilController {
    #[new]
    fn new(params: PyRef<'_, PyParams>, controller: &str) -> PyResult<Self> {
        let mut p = params.inner.clone();
        p.control.controller = controller
            .parse()
            .map_err(|e: pdl_core::ParamError| ParamError::new_err(format!("controller: {e}")))?;
        p.validate().map_err(crate::param_err)?;
        Ok(HilController {
            ecu: Ecu::new(&p),
            memory: ControllerState::default(),
        })
    }

    /// The command for sample `seq` given its sensors (a dict as `HilLink.next` returns).
    fn step<'py>(&mut self, py: Python<'py>, seq: u64, sensors: &Bound<'py, PyDict>) -> PyResult<Bound<'py, PyDict>> {
        let s = sensors_of(sensors)?;
        let c = self.ecu.sample(&s.measurements(), &mut self.memory, seq);
        command_dict(py, &c)
    }
}

/// The DBC text of the protocol (docs/pdl-hil.dbc).
#[pyfunction]
pub fn hil_dbc() -> String {
    pdl_hil::dbc::dbc()
}
