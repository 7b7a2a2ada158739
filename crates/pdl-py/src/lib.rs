//! `pdl._pdl`: the compiled half of the Python package `pdl` (the Python half, in
//! `python/pdl/`, gives it its Pythonic shape). Every call validates its input and maps the
//! engine's typed errors onto the exception hierarchy under `pdl.PdlError`; long runs release
//! the GIL.

use numpy::IntoPyArray;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use pdl_core::batch::scenario::{HIL_METRICS, VALVE_METRICS};
use pdl_core::params::paths;
use pdl_core::params::{ControllerKind, Params};
use pdl_core::scenario::{BrakeScenario, pedal_time_s};
use pdl_core::system::HybridSystem;
use pdl_core::system::valve::ValveSystem;
use pdl_core::trace::ValveTrace;
use pdl_core::{ParamError as CoreParamError, PdlError as CorePdlError};

create_exception!(_pdl, PdlError, PyException, "Base class of every error pdl raises.");
create_exception!(
    _pdl,
    ParamError,
    PdlError,
    "A parameter, input file or argument that cannot be used."
);
create_exception!(
    _pdl,
    SolverError,
    PdlError,
    "A run the solver could not finish (`kind` and `t_s` say why and when)."
);

fn param_err(e: CoreParamError) -> PyErr {
    ParamError::new_err(e.to_string())
}

fn pdl_err(py: Python<'_>, e: CorePdlError) -> PyErr {
    match e {
        CorePdlError::Param(p) => param_err(p),
        CorePdlError::Solver(s) => {
            let err = SolverError::new_err(s.to_string());
            let value = err.value(py);
            let _ = value.setattr("kind", s.kind());
            let t = match s {
                pdl_core::SolverError::StepSizeTooSmall { t_s, .. }
                | pdl_core::SolverError::MaxStepsExceeded { t_s, .. }
                | pdl_core::SolverError::EventStorm { t_s, .. }
                | pdl_core::SolverError::NonFinite { t_s }
                | pdl_core::SolverError::SingularMatrix { t_s } => t_s,
            };
            let _ = value.setattr("t_s", t);
            err
        }
    }
}

/// The whole parameter tree, with MODEL.md's defaults (SI units, unit in every name).
#[pyclass(name = "_Params", module = "pdl._pdl", from_py_object)]
#[derive(Clone)]
pub struct PyParams {
    inner: Params,
}

/// A number from Python, or a ParamError naming the field (never a bare TypeError or a panic).
fn number(path: &str, value: &Bound<'_, PyAny>) -> PyResult<f64> {
    if value.is_instance_of::<pyo3::types::PyBool>() {
        return Err(ParamError::new_err(format!(
            "{path} = {value}: must be a number, not a bool"
        )));
    }
    value.extract::<f64>().map_err(|_| {
        let shown = value.repr().map_or_else(|_| "?".to_string(), |r| r.to_string());
        ParamError::new_err(format!("{path} = {shown}: must be a number"))
    })
}

#[pymethods]
impl PyParams {
    #[new]
    fn new() -> Self {
        PyParams {
            inner: Params::default(),
        }
    }

    /// Parse a (possibly partial) TOML document over the defaults.
    #[staticmethod]
    #[pyo3(signature = (text, source_name = "<string>"))]
    fn from_toml_str(text: &str, source_name: &str) -> PyResult<Self> {
        Params::from_toml_str(text, source_name)
            .map(|inner| PyParams { inner })
            .map_err(param_err)
    }

    /// The full parameter set as TOML.
    fn to_toml(&self) -> String {
        self.inner.to_toml_string()
    }

    /// The value at a dotted path or unique suffix (`"valve.ks"`, `"ks"`), SI.
    fn get(&self, path: &str) -> PyResult<f64> {
        let p = paths::resolve(path).map_err(param_err)?;
        p.get(&self.inner).map_err(param_err)
    }

    /// Set one value; it is validated at once and left unchanged if invalid.
    fn set(&mut self, path: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let p = paths::resolve(path).map_err(param_err)?;
        let v = number(p.path, value)?;
        let mut next = self.inner.clone();
        p.set(&mut next, v).map_err(param_err)?;
        next.validate().map_err(param_err)?;
        self.inner = next;
        Ok(())
    }

    /// Set several values at once (all or none), validated together.
    fn update(&mut self, values: &Bound<'_, PyDict>) -> PyResult<()> {
        let mut next = self.inner.clone();
        for (k, v) in values.iter() {
            let key: String = k
                .extract()
                .map_err(|_| ParamError::new_err(format!("{k}: parameter names are strings")))?;
            let p = paths::resolve(&key).map_err(param_err)?;
            p.set(&mut next, number(p.path, &v)?).map_err(param_err)?;
        }
        next.validate().map_err(param_err)?;
        self.inner = next;
        Ok(())
    }

    /// Check every field against its physical range.
    fn validate(&self) -> PyResult<()> {
        self.inner.validate().map_err(param_err)
    }

    /// The full dotted path a name resolves to.
    #[staticmethod]
    fn resolve(path: &str) -> PyResult<String> {
        paths::resolve(path).map(|p| p.path.to_string()).map_err(param_err)
    }

    /// Every scalar parameter path and its SI unit.
    #[staticmethod]
    fn paths() -> Vec<(String, String)> {
        paths::all().map(|p| (p.path.to_string(), p.unit.to_string())).collect()
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }
}

/// Simulate the valve; the trajectory every `dt_out_s` plus a row per event.
#[pyfunction]
#[pyo3(signature = (params, dt_out_s = 1e-4))]
fn simulate_valve<'py>(py: Python<'py>, params: &PyParams, dt_out_s: f64) -> PyResult<Bound<'py, PyDict>> {
    if !(dt_out_s.is_finite() && dt_out_s > 0.0) {
        return Err(ParamError::new_err(format!("dt_out_s = {dt_out_s}: must be > 0 s")));
    }
    let p = params.inner.clone();
    p.validate().map_err(param_err)?;
    let (run, columns, events) = py
        .detach(|| {
            let sys = ValveSystem::new(&p);
            let mut trace = ValveTrace::new(dt_out_s, p.inputs.t_end_s);
            let run = pdl_core::valve_run::simulate_system(&sys, &p, &mut trace)?;
            Ok::<_, CorePdlError>((run, trace.columns(&sys), trace.events().to_vec()))
        })
        .map_err(|e| pdl_err(py, e))?;
    let out = PyDict::new(py);
    let arrays = PyDict::new(py);
    for (name, col) in [
        ("t_s", columns.t_s),
        ("x_mm", columns.x_mm),
        ("v_mm_s", columns.v_mm_s),
        ("pm_mpa", columns.pm_mpa),
        ("pw_mpa", columns.pw_mpa),
        ("dp_mpa", columns.dp_mpa),
        ("q_cm3_s", columns.q_cm3_s),
        ("i_ma", columns.i_ma),
    ] {
        arrays.set_item(name, col.into_pyarray(py))?;
    }
    arrays.set_item("mode", PyList::new(py, columns.mode)?)?;
    out.set_item("arrays", arrays)?;
    let kinds = <ValveSystem as HybridSystem<4>>::EVENT_KINDS;
    out.set_item(
        "events_t_s",
        events.iter().map(|e| e.0).collect::<Vec<_>>().into_pyarray(py),
    )?;
    out.set_item("events_kind", PyList::new(py, events.iter().map(|e| kinds[e.1]))?)?;
    let summary = PyDict::new(py);
    for m in &VALVE_METRICS {
        summary.set_item(m.name, (m.value)(&run))?;
    }
    summary.set_item("wall_s", run.wall_s)?;
    out.set_item("summary", summary)?;
    out.set_item("stats", stats_dict(py, &run.stats, kinds)?)?;
    Ok(out)
}

fn stats_dict<'py>(py: Python<'py>, s: &pdl_core::solver::Stats, kinds: &[&str]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("accepted", s.accepted)?;
    d.set_item("rejected", s.rejected)?;
    d.set_item("rhs_evals", s.rhs_evals)?;
    d.set_item("jac_evals", s.jac_evals)?;
    d.set_item("lu_decomps", s.lu_decomps)?;
    d.set_item("method_switches", s.method_switches)?;
    let ev = PyDict::new(py);
    for (k, n) in kinds.iter().zip(s.events) {
        ev.set_item(*k, n)?;
    }
    d.set_item("events", ev)?;
    Ok(d)
}

/// Simulate a braking event: `scenario` mild, medium or dynamic, `controller` pdl or pwm.
#[pyfunction]
#[pyo3(signature = (params, scenario = "mild", controller = "pdl"))]
fn simulate_hil<'py>(
    py: Python<'py>,
    params: &PyParams,
    scenario: &str,
    controller: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = BrakeScenario::from_name(scenario)
        .ok_or_else(|| ParamError::new_err(format!("scenario = {scenario:?}: must be one of mild, medium, dynamic")))?;
    let kind = match controller {
        "pdl" => ControllerKind::Pdl,
        "pwm" => ControllerKind::Pwm,
        other => {
            return Err(ParamError::new_err(format!(
                "controller = {other:?}: must be pdl or pwm"
            )));
        }
    };
    let mut p = sc.params(&params.inner);
    p.control.controller = kind;
    let run = py
        .detach(|| pdl_core::hil_run::simulate(&p, pedal_time_s(&p.inputs.pm_pa), &mut ()))
        .map_err(|e| pdl_err(py, e))?;
    let out = PyDict::new(py);
    let summary = PyDict::new(py);
    for m in &HIL_METRICS {
        summary.set_item(m.name, (m.value)(&run))?;
    }
    summary.set_item("wall_s", run.wall_s)?;
    out.set_item("summary", summary)?;
    out.set_item("stats", stats_dict(py, &run.stats, &[])?)?;
    Ok(out)
}

/// The compiled module.
#[pymodule]
fn _pdl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<PyParams>()?;
    m.add_function(wrap_pyfunction!(simulate_valve, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_hil, m)?)?;
    m.add("PdlError", py.get_type::<PdlError>())?;
    m.add("ParamError", py.get_type::<ParamError>())?;
    m.add("SolverError", py.get_type::<SolverError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
