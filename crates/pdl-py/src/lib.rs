//! `pdl._pdl`: the compiled half of the Python package `pdl` (the Python half, in
//! `python/pdl/`, gives it its Pythonic shape). Every call validates its input and maps the
//! engine's typed errors onto the exception hierarchy under `pdl.PdlError`; long runs release
//! the GIL.

use std::sync::atomic::{AtomicBool, Ordering};

use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use pdl_core::batch::design::{Axis, Grid, MonteCarlo, Tolerance, around};
use pdl_core::batch::summary::sweep_slopes;
use pdl_core::batch::{Completion, Design, RunRecord, Sampling, Study, StudyScenario, ThreadsError, execute};
use pdl_core::braking_run::{self, BrakingRun};
use pdl_core::metrics::keys::{Summary, Value, solver_keys};
use pdl_core::params::paths;
use pdl_core::params::{ControllerKind, Params};
use pdl_core::solver::StopWhen;
use pdl_core::trace::{BrakingTrace, ColumnValues, ValveTrace};
use pdl_core::valve_run::{self, ValveRun};
use pdl_core::{ParamError as CoreParamError, PdlError as CorePdlError};

mod fit;
mod hil;

create_exception!(pdl, PdlError, PyException, "Base class of every error pdl raises.");
create_exception!(
    pdl,
    ParamError,
    PdlError,
    "A parameter, input file or argument that cannot be used."
);
create_exception!(
    pdl,
    SolverError,
    PdlError,
    "A run the solver could not finish (`kind` and `t_s` say why and when)."
);

create_exception!(
    pdl,
    HilError,
    PdlError,
    "A HIL link that could not go on: the plant silent past its time-out, or the socket failed."
);

create_exception!(
    pdl,
    InternalError,
    PdlError,
    "A bug in pdl (a Rust panic, caught before it could cross into Python); please report it."
);

/// Run engine code so that a panic in it comes back as an `InternalError` with its message,
/// not as pyo3's `PanicException` (a `BaseException` that `except Exception` would not catch).
fn shielded<T>(f: impl FnOnce() -> T) -> PyResult<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|payload| {
        let why = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        InternalError::new_err(format!("internal error (a bug in pdl, please report it): {why}"))
    })
}

/// Panics inside [`shielded`], so the tests can check that no panic reaches Python as such.
#[pyfunction]
fn _panic_for_tests() -> PyResult<()> {
    shielded(|| panic!("deliberate panic for the tests"))
}

fn param_err(e: CoreParamError) -> PyErr {
    ParamError::new_err(e.to_string())
}

/// The engine's error as a typed exception; a `SolverError` carries `kind`, `t_s` and `partial`,
/// the run up to the failure (the result dict of the call, without its summary).
fn pdl_err_with(py: Python<'_>, e: CorePdlError, partial: Option<Bound<'_, PyDict>>) -> PyErr {
    match e {
        CorePdlError::Param(p) => param_err(p),
        CorePdlError::Solver(s) => {
            let err = SolverError::new_err(s.to_string());
            let value = err.value(py);
            let _ = value.setattr("kind", s.kind());
            let _ = value.setattr("t_s", s.t_s());
            let _ = value.setattr("partial", partial);
            err
        }
    }
}

/// The whole parameter tree, with the defaults of docs/model.md (SI units, unit in every name).
#[pyclass(name = "_Params", module = "pdl._pdl", from_py_object)]
#[derive(Clone)]
pub struct PyParams {
    inner: Params,
}

/// `repr(value)`, cut to a readable length.
fn shown(value: &Bound<'_, PyAny>) -> String {
    let r = value.repr().map_or_else(|_| "?".to_string(), |r| r.to_string());
    pdl_core::limits::echo(&r)
}

/// Whether `value` is an instance of the abstract number class `numbers.<abc>` (`Real`,
/// `Integral`): Python's ints and floats and NumPy's scalars are; bools are excluded apart.
///
/// An error of the check itself (a `KeyboardInterrupt` raised inside the ABC's Python code) is
/// passed on, never mistaken for "not a number".
fn is_number(value: &Bound<'_, PyAny>, abc: &str) -> PyResult<bool> {
    let cls = value.py().import("numbers")?.getattr(abc)?;
    value.is_instance(&cls)
}

/// Whether `value` is a bool, Python's or NumPy's.
fn is_bool(value: &Bound<'_, PyAny>) -> bool {
    value.is_instance_of::<pyo3::types::PyBool>() || value.get_type().name().is_ok_and(|n| n == "bool" || n == "bool_")
}

/// A real number from Python (int, float, or a NumPy scalar of either), or a ParamError naming
/// the field: never a bool, a string or a complex number, never a bare TypeError or a panic.
fn number(path: &str, value: &Bound<'_, PyAny>) -> PyResult<f64> {
    if is_bool(value) {
        return Err(ParamError::new_err(format!(
            "{path} = {}: must be a number, not a bool",
            shown(value)
        )));
    }
    if !is_number(value, "Real")? {
        let kind = value
            .get_type()
            .name()
            .map_or_else(|_| "?".to_string(), |n| n.to_string());
        return Err(ParamError::new_err(format!(
            "{path} = {}: must be a number (an int or a float), not {kind}",
            shown(value)
        )));
    }
    value
        .extract::<f64>()
        .map_err(|_| ParamError::new_err(format!("{path} = {}: must be a number", shown(value))))
}

/// A whole number ≥ 0 from Python (int or NumPy integer; not a bool or a float), or a
/// ParamError naming the argument; too large for 64 bits is a ParamError too.
fn whole(name: &str, value: &Bound<'_, PyAny>) -> PyResult<u64> {
    let bad = |why: &str| ParamError::new_err(format!("{name} = {}: {why}", shown(value)));
    if is_bool(value) {
        return Err(bad("must be a whole number, not a bool"));
    }
    if !is_number(value, "Integral")? {
        return Err(bad("must be a whole number"));
    }
    let n: i128 = value
        .call_method0("__index__")
        .and_then(|i| i.extract())
        .map_err(|_| bad("must be a whole number below 2^64"))?;
    u64::try_from(n).map_err(|_| bad(if n < 0 { "must be ≥ 0" } else { "must be below 2^64" }))
}

/// Worker threads from Python: `None` for all cores, else a whole number in 1 ..= 4 per core.
fn jobs_of(n_jobs: Option<&Bound<'_, PyAny>>) -> PyResult<usize> {
    let n = n_jobs
        .filter(|v| !v.is_none())
        .map(|v| {
            whole("n_jobs", v).map_err(|e| {
                if v.lt(0).unwrap_or(false) {
                    ParamError::new_err(format!("n_jobs = {}: must be ≥ 1, or None for all cores", shown(v)))
                } else {
                    e
                }
            })
        })
        .transpose()?;
    pdl_core::limits::check_jobs("n_jobs", n).map_err(param_err)
}

/// Checks for Ctrl-C (a pending Python signal) at most every 20 ms of a run, taking the GIL
/// only then: a long single run stops within a step of the check (docs/python.md).
struct PythonSignals {
    last: std::time::Instant,
    steps: u32,
    raised: Option<PyErr>,
}

impl PythonSignals {
    fn new() -> Self {
        PythonSignals {
            last: std::time::Instant::now(),
            steps: 0,
            raised: None,
        }
    }

    /// Whether a signal is pending, asked every step: Python is asked at most every 20 ms.
    fn pending(&mut self) -> bool {
        if self.raised.is_some() {
            return true;
        }
        self.steps += 1;
        // The clock is read every 64 steps only (a step is ~0.1-1 µs).
        if self.steps % 64 != 0 || self.last.elapsed() < std::time::Duration::from_millis(20) {
            return false;
        }
        self.check_now()
    }

    /// Ask Python now (between a study's chunks): whether a signal is pending.
    fn check_now(&mut self) -> bool {
        if self.raised.is_some() {
            return true;
        }
        self.last = std::time::Instant::now();
        if let Err(e) = Python::attach(|py| py.check_signals()) {
            self.raised = Some(e);
            return true;
        }
        false
    }
}

/// The trajectory limit of a call: `max_trace_bytes` if given (bytes), else the default.
fn trace_limit(max_trace_bytes: Option<&Bound<'_, PyAny>>) -> PyResult<u64> {
    match max_trace_bytes.filter(|v| !v.is_none()) {
        Some(v) => whole("max_trace_bytes", v),
        None => Ok(pdl_core::limits::MAX_TRACE_BYTES),
    }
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

    /// Read a (possibly partial) TOML parameter file over the defaults: a regular file of at
    /// most the input limit (no pipes or devices), as the CLI reads `--params`.
    #[staticmethod]
    fn from_toml_file(path: std::path::PathBuf) -> PyResult<Self> {
        let source = path.display().to_string();
        let text = pdl_core::limits::read_input(&path, &source).map_err(param_err)?;
        Self::from_toml_str(&text, &source)
    }

    /// The value at a dotted path or unique suffix (`"valve.ks"`, `"ks"`), SI; a choice field
    /// (`"valve.magnet"`, `"solver.method"`) gives its text.
    fn get<'py>(&self, py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyAny>> {
        if let Some(text) = self.inner.choice(path) {
            return Ok(text.into_pyobject(py)?.into_any());
        }
        let p = paths::resolve(path).map_err(param_err)?;
        Ok(p.get(&self.inner).map_err(param_err)?.into_pyobject(py)?.into_any())
    }

    /// Set one value; it is validated at once and left unchanged if invalid. A choice field
    /// takes its option's name (`p["valve.magnet"] = "reluctance"`).
    ///
    /// Every Python call (reading `value`, which may run an ABC's `__instancecheck__` and so
    /// let another thread in) happens before the object is borrowed; the borrow itself covers
    /// Rust code only, so a run on another thread never meets it ("Already borrowed").
    fn set(slf: &Bound<'_, Self>, path: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let is_choice = slf.borrow().inner.choice(path).is_some();
        if is_choice {
            let text: String = value.extract().map_err(|_| {
                ParamError::new_err(format!(
                    "{path} = {}: a choice field takes the option's name, a string",
                    shown(value)
                ))
            })?;
            return slf.borrow_mut().inner.set_choice(path, &text).map_err(param_err);
        }
        let p = paths::resolve(path).map_err(param_err)?;
        let v = number(p.path, value)?;
        let mut this = slf.borrow_mut();
        let mut next = this.inner.clone();
        p.set(&mut next, v).map_err(param_err)?;
        next.validate().map_err(param_err)?;
        this.inner = next;
        Ok(())
    }

    /// Set several values at once (all or none), validated together.
    fn update(slf: &Bound<'_, Self>, values: &Bound<'_, PyDict>) -> PyResult<()> {
        let mut typed = Vec::with_capacity(values.len());
        for (k, v) in values.iter() {
            let key: String = k
                .extract()
                .map_err(|_| ParamError::new_err(format!("{}: parameter names are strings", shown(&k))))?;
            let p = paths::resolve(&key).map_err(param_err)?;
            typed.push((p, number(p.path, &v)?));
        }
        let mut this = slf.borrow_mut();
        let mut next = this.inner.clone();
        for (p, v) in typed {
            p.set(&mut next, v).map_err(param_err)?;
        }
        next.validate().map_err(param_err)?;
        this.inner = next;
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

    /// What a parameter is: its field's doc (meaning, unit, default and source); a name
    /// resolves as everywhere (a unique suffix will do).
    #[staticmethod]
    fn doc(path: &str) -> PyResult<String> {
        let full = match Params::default().choice(path) {
            Some(_) => path.to_string(),
            None => paths::resolve(path).map_err(param_err)?.path.to_string(),
        };
        pdl_core::params::docs::of(&full)
            .map(str::to_string)
            .ok_or_else(|| ParamError::new_err(format!("parameter = {path}: has no description")))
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

/// Run `f` with the GIL released, shielded from panics, with a checker of Python's signals it
/// polls ([`PythonSignals`]): the one way every long call runs. A `KeyboardInterrupt` it saw is
/// raised afterwards, before anything else touches Python.
fn released<T: Send>(py: Python<'_>, f: impl FnOnce(&mut PythonSignals) -> T + Send) -> PyResult<T> {
    let (value, raised) = py.detach(|| {
        shielded(|| {
            let mut signals = PythonSignals::new();
            let value = f(&mut signals);
            (value, signals.raised.take())
        })
    })?;
    match raised {
        Some(e) => Err(e),
        None => Ok(value),
    }
}

/// A summary value as Python sees it: a float (`None` if not finite, as JSON's `null`), an
/// int, a bool, a str, or a dict of counts.
fn value_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Real(x) if x.is_finite() => x.into_pyobject(py)?.into_any(),
        Value::Real(_) => py.None().into_bound(py),
        Value::Count(n) => n.into_pyobject(py)?.into_any(),
        Value::Flag(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Text(t) => t.into_pyobject(py)?.into_any(),
        Value::Counts(c) => {
            let d = PyDict::new(py);
            for (k, n) in c {
                d.set_item(*k, n)?;
            }
            d.into_any()
        }
    })
}

/// The summary as a dict (the keys and values of the CLI's `--summary json`), and `stats`, its
/// solver keys (`solver_keys`), under `out`.
fn put_summary<R: solver_keys::Work>(out: &Bound<'_, PyDict>, summary: &Summary) -> PyResult<()> {
    let py = out.py();
    let all = PyDict::new(py);
    let stats = PyDict::new(py);
    let solver: Vec<&str> = solver_keys::table::<R>().iter().map(|k| k.name).collect();
    for (k, v) in summary {
        let v = value_py(py, v)?;
        if solver.contains(k) {
            stats.set_item(*k, &v)?;
        }
        all.set_item(*k, v)?;
    }
    out.set_item("summary", all)?;
    out.set_item("stats", stats)
}

/// Simulate the valve; the trajectory every `dt_out_s` plus a row per event. `params` is taken
/// by value: the run works on a snapshot, so another thread may change the caller's object.
#[pyfunction]
#[pyo3(signature = (params, dt_out_s = None, max_trace_bytes = None))]
fn simulate_valve<'py>(
    py: Python<'py>,
    params: PyParams,
    dt_out_s: Option<&Bound<'py, PyAny>>,
    max_trace_bytes: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let dt_out_s = match dt_out_s.filter(|v| !v.is_none()) {
        Some(v) => number("dt_out_s", v)?,
        None => 1e-4,
    };
    if !(dt_out_s.is_finite() && dt_out_s > 0.0) {
        return Err(ParamError::new_err(format!("dt_out_s = {dt_out_s}: must be > 0 s")));
    }
    let p = params.inner;
    p.validate().map_err(param_err)?;
    ValveTrace::check_size(
        dt_out_s,
        p.inputs.t_end_s,
        trace_limit(max_trace_bytes)?,
        "dt_out_s",
        "a coarser dt_out_s, or max_trace_bytes=",
    )
    .map_err(param_err)?;
    let traced = released(py, |signals| {
        valve_run::simulate_traced(&p, dt_out_s, &mut StopWhen(|| signals.pending()))
    })?;
    let out = PyDict::new(py);
    let arrays = PyDict::new(py);
    for (column, values) in traced.columns.named() {
        match values {
            ColumnValues::Real(v) => arrays.set_item(column.name, v.to_vec().into_pyarray(py))?,
            ColumnValues::Text(v) => arrays.set_item(column.name, PyList::new(py, v)?)?,
        }
    }
    out.set_item("arrays", arrays)?;
    let events = &traced.events;
    out.set_item(
        "events_t_s",
        events.iter().map(|e| e.0).collect::<Vec<_>>().into_pyarray(py),
    )?;
    out.set_item("events_kind", PyList::new(py, events.iter().map(|e| e.1))?)?;
    // A failed run still returns what it computed, as `SolverError.partial`.
    let run = traced.run.map_err(|e| pdl_err_with(py, e, Some(out.clone())))?;
    put_summary::<ValveRun>(&out, &valve_run::summary(&run, None))?;
    Ok(out)
}

/// Simulate a braking event: `scenario` mild, medium, dynamic or a pedal file `NAME.csv`
/// (`t_s,pm_mpa` rows), `controller` pdl or pwm; the state at every ECU sample (the columns of
/// `pdl braking --out`).
#[pyfunction]
#[pyo3(signature = (params, scenario = "mild", controller = "pdl", max_trace_bytes = None))]
fn simulate_braking<'py>(
    py: Python<'py>,
    params: PyParams,
    scenario: &str,
    controller: &str,
    max_trace_bytes: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let pedal = pdl_core::scenario::pedal(scenario).map_err(param_err)?;
    let kind: ControllerKind = controller.parse().map_err(param_err)?;
    let mut p = pdl_core::scenario::with_pedal(&params.inner, pedal.profile);
    p.control.controller = kind;
    p.validate().map_err(param_err)?;
    BrakingTrace::check_size(
        &p,
        trace_limit(max_trace_bytes)?,
        "a lower control.sample_hz, or max_trace_bytes=",
    )
    .map_err(param_err)?;
    let traced = released(py, |signals| {
        braking_run::simulate_traced(&p, pedal.pedal_time_s, &mut StopWhen(|| signals.pending()))
    })?;
    let out = PyDict::new(py);
    let arrays = PyDict::new(py);
    for (column, values) in traced.columns.named() {
        arrays.set_item(column.name, values.to_vec().into_pyarray(py))?;
    }
    out.set_item("arrays", arrays)?;
    let run = traced.run.map_err(|e| pdl_err_with(py, e, Some(out.clone())))?;
    put_summary::<BrakingRun>(&out, &braking_run::summary(&run, &pedal.label))?;
    Ok(out)
}

fn scenario_of(name: &str) -> PyResult<StudyScenario> {
    StudyScenario::from_name(name).map_err(param_err)
}

/// A study's results as columns, filled chunk by chunk (the run records are dropped as they
/// come): one per varied parameter and KPI (NaN where a run failed), status and error.
struct Columns {
    run: Vec<u64>,
    inputs: Vec<Vec<f64>>,
    values: Vec<Vec<f64>>,
    status: Vec<String>,
    errors: Vec<Option<String>>,
}

impl Columns {
    /// The columns as a dict of NumPy arrays (`status` and `error` as lists), with the study's
    /// shape under `_params` (resolved paths), `_metrics` and `_runs` (its total number of runs).
    fn into_dict<'py>(self, py: Python<'py>, study: &Study) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        let params: Vec<&str> = study.design.params().iter().map(|p| p.path).collect();
        out.set_item("_params", PyList::new(py, params)?)?;
        out.set_item("_metrics", PyList::new(py, &study.metrics)?)?;
        out.set_item("_runs", study.len())?;
        out.set_item("run", self.run.into_pyarray(py))?;
        for (p, col) in study.design.params().iter().zip(self.inputs) {
            out.set_item(p.path, col.into_pyarray(py))?;
        }
        for (m, col) in study.metrics.iter().zip(self.values) {
            out.set_item(m, col.into_pyarray(py))?;
        }
        out.set_item("status", PyList::new(py, self.status)?)?;
        out.set_item("error", PyList::new(py, self.errors)?)?;
        Ok(out)
    }
}

/// Run `study` on `n_jobs` threads with the GIL released, checking for Ctrl-C between chunks.
/// The runs are those the CLI would make for the same study.
fn run_columns(py: Python<'_>, study: &Study, jobs: usize, range: Option<(u64, u64)>) -> PyResult<Columns> {
    let runs = match range {
        None => 0..study.len(),
        Some((a, b)) if a <= b && b <= study.len() => a..b,
        Some((a, b)) => {
            return Err(ParamError::new_err(format!(
                "runs {a}..{b}: must lie within 0..{}",
                study.len()
            )));
        }
    };
    // The columns are held in memory: refuse, before any run, a study they cannot fit in.
    let columns = 1 + study.design.params().len() + study.metrics.len();
    pdl_core::limits::check_table(
        runs.end - runs.start,
        columns,
        "run it in slices with runs=(a, b), or from the CLI, which streams to a file",
    )
    .map_err(param_err)?;
    let cancel = AtomicBool::new(false);
    // Columns filled chunk by chunk: the records themselves are dropped as they come.
    let n = (runs.end - runs.start).min(1 << 24) as usize;
    let n_params = study.design.params().len();
    let mut run: Vec<u64> = Vec::with_capacity(n);
    let mut inputs: Vec<Vec<f64>> = vec![Vec::with_capacity(n); n_params];
    let mut values: Vec<Vec<f64>> = vec![Vec::with_capacity(n); study.metrics.len()];
    let mut status: Vec<String> = Vec::with_capacity(n);
    let mut errors: Vec<Option<String>> = Vec::with_capacity(n);
    let done = released(py, |signals| {
        execute::<ThreadsError>(
            study,
            runs.clone(),
            jobs,
            &cancel,
            &mut |records: &[RunRecord]| {
                for r in records {
                    run.push(r.index);
                    for (col, v) in inputs.iter_mut().zip(&r.inputs) {
                        col.push(*v);
                    }
                    match &r.outcome {
                        Ok(kpis) => {
                            for (col, v) in values.iter_mut().zip(kpis) {
                                col.push(*v);
                            }
                            status.push("ok".into());
                            errors.push(None);
                        }
                        Err(f) => {
                            values.iter_mut().for_each(|col| col.push(f64::NAN));
                            status.push(f.kind.clone());
                            errors.push(Some(f.message.clone()));
                        }
                    }
                }
                Ok(())
            },
            &mut |_| {
                if signals.check_now() {
                    cancel.store(true, Ordering::SeqCst);
                }
            },
        )
    })?;
    // A cancelled study was cancelled by a signal, which `released` has raised already.
    let _: Completion = done.map_err(|e| PdlError::new_err(e.to_string()))?;
    Ok(Columns {
        run,
        inputs,
        values,
        status,
        errors,
    })
}

/// A sweep: `axes` is a list of `(path, values)`, spanning a full grid (the last fastest); a
/// `None` for the values sweeps ±20 % about the nominal in 11 points, as the CLI does.
#[pyfunction]
#[pyo3(signature = (params, axes, scenario = "valve", metrics = Vec::new(), n_jobs = None, runs = None))]
fn sweep<'py>(
    py: Python<'py>,
    params: PyParams,
    axes: Vec<(String, Option<Vec<f64>>)>,
    scenario: &str,
    metrics: Vec<String>,
    n_jobs: Option<&Bound<'py, PyAny>>,
    runs: Option<(u64, u64)>,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario = scenario_of(scenario)?;
    let nominal = scenario.prepare(&params.inner);
    let mut grid = Vec::new();
    for (name, values) in axes {
        let param = paths::resolve(&name).map_err(param_err)?;
        let values = match values {
            Some(v) => v,
            None => around(param.path, param.get(&nominal).map_err(param_err)?, 11, false).map_err(param_err)?,
        };
        grid.push(Axis { param, values });
    }
    let study = Study::new(&params.inner, scenario, Design::Sweep(Grid { axes: grid }), metrics).map_err(param_err)?;
    let cols = run_columns(py, &study, jobs_of(n_jobs)?, runs)?;
    let slopes = match cols.inputs.first() {
        Some(x) => sweep_slopes(&study, x, &cols.values),
        None => Vec::new(),
    };
    let out = cols.into_dict(py, &study)?;
    let d = PyDict::new(py);
    for s in slopes {
        d.set_item(s.metric, s.slope)?;
    }
    out.set_item("_slopes", d)?;
    Ok(out)
}

/// A Monte Carlo study: `tolerances` as the CLI writes them (`"valve.ks=norm:5%"`); `runs`
/// `(a, b)` runs only those indices (one task of a cluster), with the same results.
#[pyfunction]
#[pyo3(signature = (params, tolerances, samples = None, seed = None, sampling = "random", scenario = "valve", metrics = Vec::new(), n_jobs = None, runs = None))]
#[allow(clippy::too_many_arguments)]
fn monte_carlo<'py>(
    py: Python<'py>,
    params: PyParams,
    tolerances: Vec<String>,
    samples: Option<&Bound<'py, PyAny>>,
    seed: Option<&Bound<'py, PyAny>>,
    sampling: &str,
    scenario: &str,
    metrics: Vec<String>,
    n_jobs: Option<&Bound<'py, PyAny>>,
    runs: Option<(u64, u64)>,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario = scenario_of(scenario)?;
    let design = mc_design(
        &scenario.prepare(&params.inner),
        &tolerances,
        samples,
        seed,
        sampling,
        1000,
    )?;
    let study = Study::new(&params.inner, scenario, design, metrics).map_err(param_err)?;
    let out = run_columns(py, &study, jobs_of(n_jobs)?, runs)?.into_dict(py, &study)?;
    out.set_item("stream", out.get_item("run")?)?;
    Ok(out)
}

/// A Monte Carlo design over `nominal` from the CLI's tolerance strings; `default_samples` runs
/// unless `samples` says.
fn mc_design(
    nominal: &Params,
    tolerances: &[String],
    samples: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
    sampling: &str,
    default_samples: u64,
) -> PyResult<Design> {
    let tolerances: Vec<Tolerance> = tolerances
        .iter()
        .map(|t| Tolerance::parse(t, nominal))
        .collect::<Result<_, _>>()
        .map_err(param_err)?;
    let sampling = Sampling::from_name(sampling).map_err(param_err)?;
    Ok(Design::MonteCarlo(MonteCarlo {
        tolerances,
        samples: samples.map_or(Ok(default_samples), |v| whole("samples", v))?,
        seed: seed.map_or(Ok(1), |v| whole("seed", v))?,
        sampling,
    }))
}

/// Table 3 of the nominal unit, and with `tolerances` over a Monte Carlo of units, each with
/// the ECU nominal and end-of-line calibrated (docs/model.md §10.6), as `pdl compare
/// [--tolerances]` computes it: `rows` (one per scenario, controller and ECU: the nominal unit's
/// KPIs, their P5 / P50 / P95 over the units, the paper's Table 3 for the nominal ECU) and
/// `units` (every unit's columns, as `monte_carlo` gives them; `None` without tolerances).
#[pyfunction]
#[pyo3(signature = (params, tolerances, samples = None, seed = None, sampling = "random", n_jobs = None))]
fn compare<'py>(
    py: Python<'py>,
    params: PyParams,
    tolerances: Vec<String>,
    samples: Option<&Bound<'py, PyAny>>,
    seed: Option<&Bound<'py, PyAny>>,
    sampling: &str,
    n_jobs: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    use pdl_core::batch::robustness;
    use pdl_core::batch::summary::Collector;
    let scenario = StudyScenario::Table3;
    let jobs = jobs_of(n_jobs)?;
    let names: Vec<String> = robustness::metric_names().iter().map(|s| s.to_string()).collect();
    let base = params.inner.clone();
    base.validate().map_err(param_err)?;
    let study = if tolerances.is_empty() {
        None
    } else {
        let design = mc_design(&scenario.prepare(&base), &tolerances, samples, seed, sampling, 200)?;
        Some(Study::new(&base, scenario.clone(), design, Vec::new()).map_err(param_err)?)
    };
    let nominal = released(py, |_| scenario.run(&base, &names))?.map_err(|e| pdl_err_with(py, e, None))?;
    let out = PyDict::new(py);
    let mut table = Vec::new();
    match &study {
        Some(study) => {
            let cols = run_columns(py, study, jobs, None)?;
            let mut collector = Collector::new(&study.metrics, None);
            for (k, status) in cols.status.iter().enumerate() {
                if status == "ok" {
                    let row: Vec<f64> = cols.values.iter().map(|c| c[k]).collect();
                    collector.add_outcome(Ok(&row));
                } else {
                    collector.add_outcome(Err(status));
                }
            }
            table = robustness::table(&collector.summary());
            out.set_item("units", cols.into_dict(py, study)?)?;
        }
        None => out.set_item("units", py.None())?,
    }
    let rows = PyList::empty(py);
    for sc in pdl_core::scenario::BrakingScenario::ALL {
        for arm in robustness::ARMS {
            let d = PyDict::new(py);
            d.set_item("scenario", sc.name())?;
            d.set_item("controller", arm.controller.name())?;
            d.set_item("ecu", if arm.calibrated { "end-of-line" } else { "nominal" })?;
            let spread = table.iter().find(|r| r.scenario == sc && r.arm == arm);
            d.set_item("units", spread.map_or(0, |r| r.n))?;
            for (kpi, q) in [
                ("rmse_mpa", spread.map(|r| r.rmse_mpa)),
                ("mean_decel_mps2", spread.map(|r| r.mean_decel_mps2)),
            ] {
                let name = format!("{}_{}_{kpi}", sc.name(), arm.name);
                let k = names.iter().position(|n| *n == name).expect("a table3 KPI");
                d.set_item(format!("{kpi}_nominal"), nominal[k])?;
                let q = q.unwrap_or([f64::NAN; 3]);
                for (p, v) in ["p5", "p50", "p95"].iter().zip(q) {
                    d.set_item(format!("{kpi}_{p}"), v)?;
                }
            }
            let ((pwm_decel, pwm_rmse), (pdl_decel, pdl_rmse)) = sc.paper_table3();
            let (decel, rmse) = match (arm.controller, arm.calibrated) {
                (_, true) => (None, None),
                (ControllerKind::Pwm, false) => (Some(pwm_decel), Some(pwm_rmse)),
                (ControllerKind::Pdl, false) => (Some(pdl_decel), Some(pdl_rmse)),
            };
            d.set_item("paper_rmse_mpa", rmse)?;
            d.set_item("paper_mean_decel_mps2", decel)?;
            rows.append(d)?;
        }
    }
    out.set_item("rows", rows)?;
    Ok(out)
}

/// The KPIs of `evaluate`, (N, k), and each row's error message (`None` if it ran).
type Evaluated<'py> = (Bound<'py, PyArray2<f64>>, Vec<Option<String>>);

/// Evaluate the KPIs at the rows of `x` (N, D), column `j` being parameter `names[j]`:
/// returns (N, k) for k metrics. Runs that fail give NaN rows and their messages.
#[pyfunction]
#[pyo3(signature = (params, x, names, scenario = "valve", metrics = Vec::new(), n_jobs = None))]
fn evaluate<'py>(
    py: Python<'py>,
    params: PyParams,
    x: &Bound<'py, PyAny>,
    names: Vec<String>,
    scenario: &str,
    metrics: Vec<String>,
    n_jobs: Option<&Bound<'py, PyAny>>,
) -> PyResult<Evaluated<'py>> {
    let x: PyReadonlyArray2<'py, f64> = x
        .extract()
        .map_err(|_| ParamError::new_err("X must be a 2-D array of floats, shape (N, D) with D = len(names)"))?;
    let view = x.as_array();
    let (n, d) = view.dim();
    if d != names.len() {
        return Err(ParamError::new_err(format!(
            "X has {d} columns but {} names were given; X must be (N, {})",
            names.len(),
            names.len()
        )));
    }
    let params_paths = names
        .iter()
        .map(|n| paths::resolve(n))
        .collect::<Result<Vec<_>, _>>()
        .map_err(param_err)?;
    let rows: Vec<Vec<f64>> = (0..n).map(|i| view.row(i).to_vec()).collect();
    if let Some((i, j)) = rows
        .iter()
        .enumerate()
        .find_map(|(i, r)| r.iter().position(|v| !v.is_finite()).map(|j| (i, j)))
    {
        return Err(ParamError::new_err(format!(
            "X[{i}, {j}] = {}: must be finite ({})",
            rows[i][j], params_paths[j].path
        )));
    }
    let study = Study::new(
        &params.inner,
        scenario_of(scenario)?,
        Design::Points {
            params: params_paths,
            rows,
        },
        metrics,
    )
    .map_err(param_err)?;
    let cols = run_columns(py, &study, jobs_of(n_jobs)?, None)?;
    let k = study.metrics.len();
    let flat: Vec<f64> = (0..n).flat_map(|i| cols.values.iter().map(move |c| c[i])).collect();
    let arr = numpy::ndarray::Array2::from_shape_vec((n, k), flat).map_err(|e| PdlError::new_err(e.to_string()))?;
    Ok((arr.into_pyarray(py), cols.errors))
}

/// The vocabulary of a run kind, `(name, unit, meaning)`: `valve` and `braking` summaries,
/// `valve_columns` and `braking_columns` trajectories.
#[pyfunction]
fn vocabulary(kind: &str) -> PyResult<Vec<(&'static str, &'static str, &'static str)>> {
    fn keys<R>(t: &[pdl_core::metrics::keys::Key<R>]) -> Vec<(&'static str, &'static str, &'static str)> {
        t.iter().map(|k| (k.name, k.unit, k.meaning)).collect()
    }
    let cols = |t: &[pdl_core::metrics::keys::Column]| t.iter().map(|k| (k.name, k.unit, k.meaning)).collect();
    match kind {
        "valve" => Ok(keys(&valve_run::SUMMARY)),
        "braking" => Ok(keys(&braking_run::SUMMARY)),
        "valve_columns" => Ok(cols(&pdl_core::trace::VALVE_COLUMNS)),
        "braking_columns" => Ok(cols(&pdl_core::trace::BRAKING_COLUMNS)),
        other => Err(ParamError::new_err(format!(
            "kind = {other:?}: must be valve, braking, valve_columns or braking_columns"
        ))),
    }
}

/// How this process runs a valve study's lanes on this CPU (`pdl.simd()`): the same report as
/// `pdl --version`'s `simd:` line, as a dict.
#[pyfunction]
fn simd(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let s = pdl_core::batch::scenario::StudySimd::detect();
    let d = PyDict::new(py);
    d.set_item("isa", s.used.name())?;
    d.set_item("lanes", s.lanes)?;
    d.set_item("detected_isa", s.detected.name())?;
    d.set_item("avx512_built", s.avx512_built)?;
    d.set_item("description", s.to_string())?;
    Ok(d)
}

/// The compiled module.
#[pymodule]
fn _pdl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    // Load NumPy's C API now: loaded lazily, on the first array after a run, it imports Python
    // code, and a Ctrl-C pending then made the numpy crate panic ("Failed to access NumPy array
    // API capsule: KeyboardInterrupt").
    let _ = Vec::<f64>::new().into_pyarray(py);
    m.add_class::<PyParams>()?;
    m.add_function(wrap_pyfunction!(simulate_valve, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_braking, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(vocabulary, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_static, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit, m)?)?;
    m.add_function(wrap_pyfunction!(fit::residuals, m)?)?;
    m.add_function(wrap_pyfunction!(fit::read_trace, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_class::<hil::HilLink>()?;
    m.add_class::<hil::HilController>()?;
    m.add_function(wrap_pyfunction!(hil::hil_dbc, m)?)?;
    m.add("HilError", py.get_type::<HilError>())?;
    m.add("PdlError", py.get_type::<PdlError>())?;
    m.add("ParamError", py.get_type::<ParamError>())?;
    m.add("SolverError", py.get_type::<SolverError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add_function(wrap_pyfunction!(simd, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
