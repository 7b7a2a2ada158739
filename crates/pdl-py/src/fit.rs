//! The calibration bindings (docs/model.md §10.5, §10.7): the static fit, the dynamic fit and
//! its residual model, which scipy's `least_squares` can drive with the batch engine as its
//! parallel map.

use std::sync::atomic::{AtomicBool, Ordering};

use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use pdl_core::batch::{Sampling, Tolerance, Workers};
use pdl_core::trace_fit::{Bounds, FitEvent, FitOptions, Jacobian, Loss, MeasuredTrace, TraceModel};

use crate::{PyParams, jobs_of, param_err, pdl_err_with, released, shielded};

/// End-of-line static fit (docs/model.md §10.5): the ECU's law fitted to measured points
/// (`i_ma` in mA, `dp_mpa` in MPa), expressed with `params`' ECU geometry.
#[pyfunction]
pub fn fit_static<'py>(
    py: Python<'py>,
    params: PyParams,
    i_ma: Vec<f64>,
    dp_mpa: Vec<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let fit = shielded(|| {
        let points = pdl_core::fit::static_points(&i_ma, &dp_mpa)?;
        pdl_core::fit::fit_static(&points, &params.inner.ecu)
    })?
    .map_err(param_err)?;
    let d = PyDict::new(py);
    let l = &fit.line;
    d.set_item("n", l.n)?;
    d.set_item("ki_n_per_a", fit.ki_n_per_a)?;
    d.set_item("ki_se_n_per_a", fit.ki_se_n_per_a)?;
    d.set_item("x0_m", fit.x0_m)?;
    d.set_item("x0_se_m", fit.x0_se_m)?;
    d.set_item("slope_mpa_per_a", l.slope_pa_per_a * 1e-6)?;
    d.set_item("slope_se_mpa_per_a", l.slope_se_pa_per_a * 1e-6)?;
    d.set_item("intercept_mpa", l.intercept_pa * 1e-6)?;
    d.set_item("intercept_se_mpa", l.intercept_se_pa * 1e-6)?;
    d.set_item("r2", fit.r2)?;
    d.set_item("residual_rms_mpa", fit.residual_rms_pa * 1e-6)?;
    d.set_item(
        "residuals_mpa",
        fit.residuals_pa.iter().map(|r| r * 1e-6).collect::<Vec<f64>>(),
    )?;
    d.set_item("hysteresis_mpa", fit.hysteresis_pa.map(|h| h * 1e-6))?;
    d.set_item("ecu_toml", fit.ecu_toml())?;
    Ok(d)
}

/// A trace as Python gives it: a CSV file's path, or `(name, t_s, pm_mpa, i_ma, pw_mpa)`.
#[derive(FromPyObject)]
pub enum TraceIn {
    /// A file holding `t_s,pm_mpa,i_ma,pw_mpa`.
    Path(std::path::PathBuf),
    /// Columns in the file's units.
    Columns(String, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>),
}

fn traces_of(items: Vec<TraceIn>) -> PyResult<Vec<MeasuredTrace>> {
    items
        .into_iter()
        .map(|item| match item {
            TraceIn::Path(path) => {
                let source = path.display().to_string();
                let text = pdl_core::limits::read_input(&path, &source)?;
                MeasuredTrace::from_csv(&text, &source)
            }
            TraceIn::Columns(name, t, pm, i, pw) => MeasuredTrace::from_columns(&name, &t, &pm, &i, &pw),
        })
        .collect::<Result<_, _>>()
        .map_err(param_err)
}

/// A trace's name and its columns `t_s, pm_mpa, i_ma, pw_mpa` in the file's units.
type TraceColumns = (String, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

/// A trace file read and checked as `pdl fit --traces` reads it: `(name, t_s, pm_mpa, i_ma,
/// pw_mpa)`.
#[pyfunction]
pub fn read_trace(path: std::path::PathBuf) -> PyResult<TraceColumns> {
    let source = path.display().to_string();
    let text = pdl_core::limits::read_input(&path, &source).map_err(param_err)?;
    // The file's own numbers, not a unit round trip of them: passed back, they are the file.
    let ([t, pm, i, pw], _) = MeasuredTrace::read_csv(&text, &source).map_err(param_err)?;
    Ok((source, t, pm, i, pw))
}

/// Residual rows and each row's `(kind, message)` error.
type Residuals<'py> = (Bound<'py, numpy::PyArray2<f64>>, Vec<Option<(String, String)>>);

/// The residual model of `traces` varying `names` over `params`.
fn model_of(params: &PyParams, names: &[String], traces: Vec<TraceIn>) -> PyResult<TraceModel> {
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    TraceModel::from_names(&params.inner, &names, traces_of(traces)?).map_err(param_err)
}

/// The residuals `p_w,sim − p_w,measured` (MPa) of every trace in turn at each row of `x`
/// (values of `names`, SI), all rows' runs in parallel on `n_jobs` threads: a `(k, m)` array
/// and each row's error as `(kind, message)` (`None` if it ran; kind `invalid_parameters` for
/// values the valve refuses, else the solver's).
#[pyfunction]
#[pyo3(signature = (params, x, names, traces, n_jobs = None))]
pub fn residuals<'py>(
    py: Python<'py>,
    params: PyParams,
    x: Vec<Vec<f64>>,
    names: Vec<String>,
    traces: Vec<TraceIn>,
    n_jobs: Option<&Bound<'py, PyAny>>,
) -> PyResult<Residuals<'py>> {
    let jobs = jobs_of(n_jobs)?;
    let model = model_of(&params, &names, traces)?;
    if let Some((i, row)) = x.iter().enumerate().find(|(_, r)| r.len() != names.len()) {
        return Err(crate::ParamError::new_err(format!(
            "x[{i}] has {} values; it must have one per name ({})",
            row.len(),
            names.len()
        )));
    }
    let workers = Workers::new(jobs).map_err(|e| crate::PdlError::new_err(e.to_string()))?;
    let results = released(py, |_| model.residuals(&workers, &x))?;
    let m = model.len();
    let mut flat = Vec::with_capacity(x.len() * m);
    let mut errors = Vec::with_capacity(x.len());
    for r in results {
        match r {
            Ok(r) => {
                flat.extend(r.iter().map(|v| v * 1e-6));
                errors.push(None);
            }
            Err(e) => {
                flat.extend(std::iter::repeat_n(f64::NAN, m));
                let kind = match &e {
                    pdl_core::PdlError::Param(_) => pdl_core::batch::INVALID_PARAMETERS,
                    pdl_core::PdlError::Solver(s) => s.kind(),
                };
                errors.push(Some((kind.to_string(), e.to_string())));
            }
        }
    }
    let arr = numpy::ndarray::Array2::from_shape_vec((x.len(), m), flat)
        .map_err(|e| crate::PdlError::new_err(e.to_string()))?;
    Ok((arr.into_pyarray(py), errors))
}

/// The dynamic fit, as `pdl fit --traces` runs it (docs/model.md §10.7): `names` of `params`
/// fitted to `traces`. `bounds` are `PATH=LO:HI` specs, `tolerances` the starts' spreads
/// (`PATH=DIST:TOL`). Returns the report as a dict; Ctrl-C stops it (KeyboardInterrupt).
#[pyfunction]
#[pyo3(signature = (params, traces, names, bounds, tolerances, loss = None, f_scale_mpa = None, starts = None, seed = None, sampling = None, jacobian = None, diff_step = None, tol = None, max_evaluations = None, n_jobs = None))]
#[allow(clippy::too_many_arguments)]
pub fn fit<'py>(
    py: Python<'py>,
    params: PyParams,
    traces: Vec<TraceIn>,
    names: Vec<String>,
    bounds: Vec<String>,
    tolerances: Vec<String>,
    loss: Option<&str>,
    f_scale_mpa: Option<f64>,
    starts: Option<u64>,
    seed: Option<u64>,
    sampling: Option<&str>,
    jacobian: Option<&str>,
    diff_step: Option<f64>,
    tol: Option<f64>,
    max_evaluations: Option<u64>,
    n_jobs: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let jobs = jobs_of(n_jobs)?;
    let model = model_of(&params, &names, traces)?;
    let given = bounds
        .iter()
        .map(|b| Bounds::parse(b))
        .collect::<Result<Vec<_>, _>>()
        .map_err(param_err)?;
    let bounds = model.bounds(&given).map_err(param_err)?;
    // What is not given is the core's default (`FitOptions::default()`), stated once.
    let d = FitOptions::default();
    let options = FitOptions {
        loss: loss.map_or(Ok(d.loss), Loss::from_name).map_err(param_err)?,
        f_scale_pa: f_scale_mpa.map_or(d.f_scale_pa, |f| f * 1e6),
        starts: starts.unwrap_or(d.starts),
        start_tolerances: tolerances
            .iter()
            .map(|t| Tolerance::parse(t, &params.inner))
            .collect::<Result<Vec<_>, _>>()
            .map_err(param_err)?,
        seed: seed.unwrap_or(d.seed),
        sampling: sampling
            .map_or(Ok(d.sampling), Sampling::from_name)
            .map_err(param_err)?,
        jacobian: jacobian
            .map_or(Ok(d.jacobian), Jacobian::from_name)
            .map_err(param_err)?,
        diff_step: diff_step.unwrap_or(d.diff_step),
        tol: tol.unwrap_or(d.tol),
        max_evaluations: max_evaluations.unwrap_or(d.max_evaluations),
        jobs,
    };
    pdl_core::trace_fit::check(&model, &bounds, &options).map_err(param_err)?;
    let cancel = AtomicBool::new(false);
    let result = released(py, |signals| {
        pdl_core::trace_fit::fit_dynamic(&model, &bounds, &options, &cancel, &mut |event| {
            if matches!(event, FitEvent::Evaluated { .. }) && signals.check_now() {
                cancel.store(true, Ordering::SeqCst);
            }
        })
    })?;
    let fit = result.map_err(|e| pdl_err_with(py, e, None))?;
    let d = PyDict::new(py);
    let fitted = PyList::empty(py);
    for p in &fit.params {
        let row = PyDict::new(py);
        row.set_item("parameter", p.path)?;
        row.set_item("estimate", p.estimate)?;
        row.set_item("se", p.se)?;
        row.set_item("start", p.start)?;
        row.set_item("unit", p.unit)?;
        row.set_item("at_bound", p.at_bound)?;
        fitted.append(row)?;
    }
    d.set_item("params", fitted)?;
    d.set_item("correlation", fit.correlation.clone())?;
    d.set_item("residual_rms_mpa", fit.residual_rms_pa * 1e-6)?;
    let traces = PyList::empty(py);
    for ((name, rows, rms), pw) in fit.traces.iter().zip(&fit.fitted_pw_pa) {
        let row = PyDict::new(py);
        row.set_item("name", name)?;
        row.set_item("rows", rows)?;
        row.set_item("residual_rms_mpa", rms * 1e-6)?;
        row.set_item("fitted_pw_mpa", pw.iter().map(|v| v * 1e-6).collect::<Vec<f64>>())?;
        traces.append(row)?;
    }
    d.set_item("traces", traces)?;
    let starts = PyList::empty(py);
    for s in &fit.starts {
        let row = PyDict::new(py);
        row.set_item("start", s.start.clone())?;
        row.set_item("estimate", s.estimate.clone())?;
        row.set_item("cost", s.cost)?;
        row.set_item("termination", &s.termination)?;
        row.set_item("converged", s.converged)?;
        row.set_item("evaluations", s.evaluations)?;
        row.set_item("iterations", s.iterations)?;
        starts.append(row)?;
    }
    d.set_item("starts", starts)?;
    d.set_item("best", fit.best)?;
    d.set_item("converged", fit.converged)?;
    d.set_item("termination", &fit.termination)?;
    d.set_item("runs", fit.runs)?;
    d.set_item("loss", fit.loss.0.name())?;
    d.set_item("params_toml", fit.params_toml())?;
    Ok(d)
}
