//! The dynamic fit (docs/model.md §10.7, `pdl fit --traces`): plant parameters fitted to
//! measured wheel-pressure traces by nonlinear least squares on `p_w(t)`.
//!
//! The optimiser is MINPACK's Levenberg-Marquardt as the `levenberg-marquardt` crate ports it
//! (a trust region with adaptive diagonal scaling, pivoted QR); this module gives it what
//! MINPACK leaves to its caller:
//! - **bounds**, by MINUIT's transformations to an unbounded variable (`sin` between two bounds,
//!   `sqrt(u² + 1)` beside one), so every trial point is inside them;
//! - **scaling**: an unbounded parameter is varied relative to its start, `x = x_ref (1 + u)`;
//! - **a robust loss** (`soft_l1`, `huber`, `cauchy`), by giving the optimiser
//!   `r̃ = f sign(r) sqrt(ρ((r/f)²))`, whose squares sum to the robust cost;
//! - **the Jacobian** by central differences in the optimiser's variables ([`Jacobian`] says
//!   why not forward ones), every column's runs (two per parameter and trace) at once on the
//!   study engine's workers ([`Workers`]);
//! - **multi-start** from the Monte Carlo sampler, the best end kept;
//! - **the report**: estimates, standard errors and correlations from a central-difference
//!   Jacobian in the parameters themselves at the optimum, `cov = σ̂² (JᵀJ)⁻¹` with
//!   `σ̂² = Σr̃²/(m − p)`; residual RMS per trace; evaluations, iterations and runs.
//!
//! A trial point the valve cannot be simulated at (the solver fails) is given ten times the
//! last good residuals, so the optimiser rejects the step and shrinks its trust region.

use std::cell::{Cell, RefCell};
use std::sync::atomic::{AtomicBool, Ordering};

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, TerminationReason};
use nalgebra_lm::{DMatrix as LmMatrix, DVector as LmVector, Dyn, Owned};

pub mod measured;

use crate::batch::design::Distribution;
use crate::batch::{MonteCarlo, Sampling, Tolerance, Workers};
use crate::error::{ParamError, PdlError};
use crate::params::Params;
use crate::params::paths::ParamPath;
use measured::MAX_TRACE_ROWS;
pub use measured::MeasuredTrace;

/// Most parameters one fit may have.
pub const MAX_FIT_PARAMS: usize = 16;
/// Most starts of a multi-start fit.
pub const MAX_STARTS: u64 = 1000;

/// The sections of parameters a dynamic fit may fit: the valve run's plant. The ECU, the
/// inputs (the trace gives them) and the solver are not the valve's.
const FITTABLE: [&str; 4] = ["valve.", "fluid.", "caliper.", "check_valve."];

/// Bounds of a fitted parameter (SI); either side may be open.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Bounds {
    /// Lower bound.
    pub lo: Option<f64>,
    /// Upper bound.
    pub hi: Option<f64>,
}

impl Bounds {
    /// Parse `PATH=LO:HI` (`valve.ki=12:14`, `x0=3mm:3.3mm`, `damping_length=0.5mm:`), values
    /// in SI or with a unit, either side empty for none; the path as `--set` resolves it.
    pub fn parse(spec: &str) -> Result<(&'static ParamPath, Bounds), ParamError> {
        let (name, range) = spec.split_once('=').ok_or_else(|| {
            ParamError::invalid(
                "bounds",
                spec,
                "expected PATH=LO:HI, e.g. valve.ki=12:14 (either side may be empty)",
            )
        })?;
        let param = crate::params::paths::resolve(name.trim())?;
        let (lo, hi) = range.split_once(':').ok_or_else(|| {
            ParamError::invalid(
                param.path,
                range,
                "expected LO:HI, e.g. 12:14 (either side may be empty)",
            )
        })?;
        let side = |text: &str| -> Result<Option<f64>, ParamError> {
            let text = text.trim();
            if text.is_empty() {
                return Ok(None);
            }
            let v = crate::params::units::parse_value(text, param, param.path)?;
            if v.is_finite() {
                Ok(Some(v))
            } else {
                Err(ParamError::invalid(param.path, text, "a bound must be a finite number"))
            }
        };
        let b = Bounds {
            lo: side(lo)?,
            hi: side(hi)?,
        };
        if let (Some(lo), Some(hi)) = (b.lo, b.hi)
            && lo >= hi
        {
            return Err(ParamError::invalid(
                param.path,
                range,
                "bounds inverted or empty: the lower must be below the upper",
            ));
        }
        Ok((param, b))
    }
}

/// The robust loss `ρ(z)` of a squared scaled residual `z = (r/f)²` (scipy's names and forms).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Loss {
    /// `ρ = z`: least squares; the standard errors are then the textbook ones.
    #[default]
    Linear,
    /// `ρ = 2 (sqrt(1 + z) − 1)`: quadratic near 0, linear in |r| far out.
    SoftL1,
    /// `ρ = z` for `z ≤ 1`, `2 sqrt(z) − 1` beyond.
    Huber,
    /// `ρ = ln(1 + z)`: a far outlier barely counts.
    Cauchy,
}

impl Loss {
    /// Every loss, by name.
    pub const ALL: [Loss; 4] = [Loss::Linear, Loss::SoftL1, Loss::Huber, Loss::Cauchy];

    /// Its name on every surface.
    pub fn name(self) -> &'static str {
        match self {
            Loss::Linear => "linear",
            Loss::SoftL1 => "soft_l1",
            Loss::Huber => "huber",
            Loss::Cauchy => "cauchy",
        }
    }

    /// The loss called `name`.
    pub fn from_name(name: &str) -> Result<Loss, ParamError> {
        Loss::ALL
            .into_iter()
            .find(|l| l.name() == name)
            .ok_or_else(|| ParamError::invalid("loss", name, "must be one of linear, soft_l1, huber, cauchy"))
    }

    fn rho(self, z: f64) -> f64 {
        match self {
            Loss::Linear => z,
            Loss::SoftL1 => 2.0 * ((1.0 + z).sqrt() - 1.0),
            Loss::Huber if z <= 1.0 => z,
            Loss::Huber => 2.0 * z.sqrt() - 1.0,
            Loss::Cauchy => z.ln_1p(),
        }
    }

    /// The residual whose square is the robust cost of `r` at scale `f`.
    fn transformed(self, r: f64, f: f64) -> f64 {
        match self {
            Loss::Linear => r,
            _ => f * r.signum() * self.rho((r / f).powi(2)).sqrt(),
        }
    }
}

/// How the optimiser's Jacobian is differenced.
///
/// The valve's trajectory is piecewise smooth: where a parameter adds or removes a bounce or a
/// modulation pulse, `p_w(t)` has a kink, and a one-sided difference there sees one side only.
/// Measured on the three-trace test of docs/model.md §10.7: forward differences stall on such a
/// kink at a residual RMS of 17.5-29 kPa (the noise is 5 kPa) for steps of 10⁻³ to 10⁻¹;
/// central ones reach the noise in 13 iterations, at twice the runs per iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Jacobian {
    /// `(r(u + h) − r(u − h)) / 2h`: two runs per parameter and trace.
    #[default]
    Central,
    /// `(r(u + h) − r(u)) / h`: one run per parameter and trace.
    Forward,
}

impl Jacobian {
    /// Both, by name.
    pub const ALL: [Jacobian; 2] = [Jacobian::Central, Jacobian::Forward];

    /// Its name on every surface.
    pub fn name(self) -> &'static str {
        match self {
            Jacobian::Central => "central",
            Jacobian::Forward => "forward",
        }
    }

    /// The scheme called `name`.
    pub fn from_name(name: &str) -> Result<Jacobian, ParamError> {
        Jacobian::ALL
            .into_iter()
            .find(|j| j.name() == name)
            .ok_or_else(|| ParamError::invalid("jacobian", name, "must be central or forward"))
    }
}

/// How the fit runs.
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// The loss. Default linear.
    pub loss: Loss,
    /// Scale `f` of the robust loss (Pa): residuals well below it count as in least squares.
    /// Default 10 kPa, twice a good pressure sensor's noise.
    pub f_scale_pa: f64,
    /// Number of starts: the first at the parameters' values, the rest drawn (default 1).
    pub starts: u64,
    /// The distributions the further starts are drawn from, one per fitted parameter that has
    /// one; a parameter without one is drawn uniformly between its bounds.
    pub start_tolerances: Vec<Tolerance>,
    /// Seed of the drawn starts.
    pub seed: u64,
    /// How the starts fill the space.
    pub sampling: Sampling,
    /// How the optimiser's Jacobian is differenced. Default central.
    pub jacobian: Jacobian,
    /// Difference step in the optimiser's variables (-), default 1e-3: above the solver's
    /// noise at its default `rtol` 1e-6 by three orders, small beside the curvature.
    pub diff_step: f64,
    /// Relative tolerance on the cost and on the parameters (MINPACK's `ftol`, `xtol`),
    /// default 1e-8.
    pub tol: f64,
    /// Most residual evaluations of one start (runs of every trace), default 200.
    pub max_evaluations: u64,
    /// Worker threads.
    pub jobs: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            loss: Loss::Linear,
            f_scale_pa: 1e4,
            starts: 1,
            start_tolerances: Vec::new(),
            seed: 1,
            sampling: Sampling::Random,
            jacobian: Jacobian::Central,
            diff_step: 1e-3,
            tol: 1e-8,
            max_evaluations: 200,
            jobs: 1,
        }
    }
}

impl FitOptions {
    /// Refuse options outside their ranges, naming the field.
    pub fn check(&self) -> Result<(), ParamError> {
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ParamError::invalid(field, v, "must be a finite number > 0"))
            }
        };
        positive("f_scale", self.f_scale_pa)?;
        positive("fit_tol", self.tol)?;
        if !(self.diff_step > 0.0 && self.diff_step <= 0.1) {
            return Err(ParamError::invalid("diff_step", self.diff_step, "must be in (0, 0.1]"));
        }
        if !(1..=MAX_STARTS).contains(&self.starts) {
            return Err(ParamError::invalid(
                "starts",
                self.starts,
                format!("must be in [1, {MAX_STARTS}]"),
            ));
        }
        if !(2..=100_000).contains(&self.max_evaluations) {
            return Err(ParamError::invalid(
                "max_evaluations",
                self.max_evaluations,
                "must be in [2, 100000]",
            ));
        }
        self.sampling.check(self.starts, MAX_FIT_PARAMS)
    }
}

/// The valve of `base` with `paths` set to `x`, validated.
fn with_values(base: &Params, paths: &[&'static ParamPath], x: &[f64]) -> Result<Params, ParamError> {
    let mut p = base.clone();
    for (path, &v) in paths.iter().zip(x) {
        path.set(&mut p, v)?;
    }
    p.validate()?;
    Ok(p)
}

/// The residual model: the valve of `base` with named parameters set, simulated on each
/// measured trace, less the measured wheel pressure.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceModel {
    /// Everything not fitted.
    pub base: Params,
    /// The fitted parameters, in the order of every vector of values.
    pub paths: Vec<&'static ParamPath>,
    /// The measurements.
    pub traces: Vec<MeasuredTrace>,
}

impl TraceModel {
    /// A model of `traces` varying `paths` over `base`: each path must be a plant parameter
    /// of the valve run (`valve.*`, `fluid.*`, `caliper.*`, `check_valve.*`), named once; at
    /// least one trace, at most [`MAX_TRACE_ROWS`] rows in all.
    pub fn new(base: &Params, paths: Vec<&'static ParamPath>, traces: Vec<MeasuredTrace>) -> Result<Self, ParamError> {
        base.validate()?;
        if paths.is_empty() || paths.len() > MAX_FIT_PARAMS {
            return Err(ParamError::invalid(
                "fit",
                paths.len(),
                format!("name 1 to {MAX_FIT_PARAMS} parameters to fit"),
            ));
        }
        for (k, p) in paths.iter().enumerate() {
            if !FITTABLE.iter().any(|s| p.path.starts_with(s)) || p.is_count() {
                return Err(ParamError::invalid(
                    "fit",
                    p.path,
                    "a dynamic fit fits the valve run's plant: valve.*, fluid.*, caliper.*, check_valve.* (not the inputs, which the traces give, the ECU or the solver)",
                ));
            }
            if paths[..k].contains(p) {
                return Err(ParamError::invalid("fit", p.path, "is named twice"));
            }
        }
        if traces.is_empty() {
            return Err(ParamError::invalid("traces", 0, "give at least one measured trace"));
        }
        let rows: usize = traces.iter().map(MeasuredTrace::len).sum();
        if rows > MAX_TRACE_ROWS {
            return Err(ParamError::invalid(
                "traces",
                rows,
                format!("at most {MAX_TRACE_ROWS} rows in all; resample the traces (1 kHz is plenty for p_w)"),
            ));
        }
        Ok(TraceModel {
            base: base.clone(),
            paths,
            traces,
        })
    }

    /// [`TraceModel::new`] with the fitted parameters by name (a path or a unique suffix, as
    /// `--set` resolves it).
    pub fn from_names(base: &Params, names: &[&str], traces: Vec<MeasuredTrace>) -> Result<Self, ParamError> {
        let paths = names
            .iter()
            .map(|n| crate::params::paths::resolve(n))
            .collect::<Result<Vec<_>, _>>()?;
        TraceModel::new(base, paths, traces)
    }

    /// Bounds in the model's order from `(path, bounds)` pairs ([`Bounds::parse`]): each path
    /// must be a fitted one, once; the others are unbounded.
    pub fn bounds(&self, given: &[(&'static ParamPath, Bounds)]) -> Result<Vec<Bounds>, ParamError> {
        let mut out = vec![Bounds::default(); self.paths.len()];
        for (k, (path, b)) in given.iter().enumerate() {
            let j = self
                .paths
                .iter()
                .position(|p| p == path)
                .ok_or_else(|| ParamError::invalid("bounds", path.path, "is not a fitted parameter"))?;
            if given[..k].iter().any(|(q, _)| q == path) {
                return Err(ParamError::invalid("bounds", path.path, "is bounded twice"));
            }
            out[j] = *b;
        }
        Ok(out)
    }

    /// Number of residuals (every trace's rows).
    pub fn len(&self) -> usize {
        self.traces.iter().map(MeasuredTrace::len).sum()
    }

    /// Whether there are no residuals (never, once built).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The current values of the fitted parameters in `base`.
    pub fn values(&self) -> Result<Vec<f64>, ParamError> {
        self.paths.iter().map(|p| p.get(&self.base)).collect()
    }

    /// The residuals `p_w,sim − p_w,measured` (Pa) at each of `points` (values of the fitted
    /// parameters, SI), every trace's in turn: one run per point and trace, all on `workers`
    /// at once, in order.
    pub fn residuals(&self, workers: &Workers, points: &[Vec<f64>]) -> Vec<Result<Vec<f64>, PdlError>> {
        let n_tr = self.traces.len() as u64;
        let params: Vec<Result<Params, ParamError>> =
            points.iter().map(|x| with_values(&self.base, &self.paths, x)).collect();
        let runs: Vec<Result<Vec<f64>, PdlError>> = workers.map(0..points.len() as u64 * n_tr, |k| {
            let (point, trace) = ((k / n_tr) as usize, &self.traces[(k % n_tr) as usize]);
            let p = params[point].as_ref().map_err(|e| PdlError::Param(e.clone()))?;
            let pw = trace.simulate_pw_pa(p)?;
            Ok(pw.iter().zip(&trace.pw_pa).map(|(s, m)| s - m).collect::<Vec<f64>>())
        });
        runs.chunks(n_tr as usize)
            .map(|per_trace| {
                let mut all = Vec::with_capacity(self.len());
                for r in per_trace {
                    all.extend_from_slice(r.as_ref().map_err(Clone::clone)?);
                }
                Ok(all)
            })
            .collect()
    }
}

/// How a fitted parameter's value maps to the optimiser's unbounded variable `u`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Map {
    /// `x = x_ref (1 + u)`.
    Relative { x_ref: f64 },
    /// `x = lo + s (sqrt(u² + 1) − 1)`.
    Lower { lo: f64, s: f64 },
    /// `x = hi − s (sqrt(u² + 1) − 1)`.
    Upper { hi: f64, s: f64 },
    /// `x = lo + (hi − lo)(1 + sin u)/2`.
    Both { lo: f64, hi: f64 },
}

impl Map {
    fn new(path: &str, b: Bounds, x_ref: f64) -> Result<Map, ParamError> {
        let scale = |from: f64| {
            if x_ref.abs() > 0.0 {
                x_ref.abs()
            } else {
                from.abs().max(1e-12)
            }
        };
        Ok(match (b.lo, b.hi) {
            (None, None) if x_ref == 0.0 => {
                return Err(ParamError::invalid(
                    path,
                    0,
                    "starts at 0 with no bounds, so the fit has no scale for it; give it bounds",
                ));
            }
            (None, None) => Map::Relative { x_ref },
            (Some(lo), None) => Map::Lower { lo, s: scale(lo) },
            (None, Some(hi)) => Map::Upper { hi, s: scale(hi) },
            (Some(lo), Some(hi)) => Map::Both { lo, hi },
        })
    }

    fn x(self, u: f64) -> f64 {
        match self {
            Map::Relative { x_ref } => x_ref * (1.0 + u),
            Map::Lower { lo, s } => lo + s * ((u * u + 1.0).sqrt() - 1.0),
            Map::Upper { hi, s } => hi - s * ((u * u + 1.0).sqrt() - 1.0),
            Map::Both { lo, hi } => lo + (hi - lo) * (1.0 + u.sin()) / 2.0,
        }
    }

    /// The `u` of `x`, `x` first moved inside its bounds by 10⁻⁴ of the span (at a bound the
    /// transformation's slope is zero and the optimiser could not leave it).
    fn u(self, x: f64) -> f64 {
        match self {
            Map::Relative { x_ref } => x / x_ref - 1.0,
            Map::Lower { lo, s } => {
                let d = ((x - lo) / s).max(1e-4) + 1.0;
                (d * d - 1.0).sqrt()
            }
            Map::Upper { hi, s } => {
                let d = ((hi - x) / s).max(1e-4) + 1.0;
                (d * d - 1.0).sqrt()
            }
            Map::Both { lo, hi } => {
                let w = (2.0 * (x - lo) / (hi - lo) - 1.0).clamp(-1.0 + 1e-4, 1.0 - 1e-4);
                w.asin()
            }
        }
    }

    fn bounds(self) -> (f64, f64) {
        match self {
            Map::Relative { .. } => (f64::NEG_INFINITY, f64::INFINITY),
            Map::Lower { lo, .. } => (lo, f64::INFINITY),
            Map::Upper { hi, .. } => (f64::NEG_INFINITY, hi),
            Map::Both { lo, hi } => (lo, hi),
        }
    }
}

/// One fitted parameter in the report.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedParam {
    /// Its path.
    pub path: &'static str,
    /// Its SI unit.
    pub unit: &'static str,
    /// Where the best start began (SI).
    pub start: f64,
    /// The estimate (SI).
    pub estimate: f64,
    /// Its standard error (SI); infinite when the traces do not determine it.
    pub se: f64,
    /// The estimate lies within 10⁻³ of the span of a bound: the bound, not the data, holds it,
    /// and its standard error means little.
    pub at_bound: bool,
}

/// One start of a multi-start fit.
#[derive(Debug, Clone, PartialEq)]
pub struct StartReport {
    /// Where it began (SI, in the fit's order).
    pub start: Vec<f64>,
    /// Where it ended.
    pub estimate: Vec<f64>,
    /// Its final cost `½ Σ r̃²` (Pa²).
    pub cost: f64,
    /// Why the optimiser stopped, in words.
    pub termination: String,
    /// Whether that is convergence.
    pub converged: bool,
    /// Residual evaluations (each a run of every trace).
    pub evaluations: u64,
    /// Jacobians (the optimiser's outer iterations).
    pub iterations: u64,
}

/// A finished dynamic fit.
#[derive(Debug, Clone, PartialEq)]
pub struct DynamicFit {
    /// The fitted parameters.
    pub params: Vec<FittedParam>,
    /// Their correlation matrix (row-major, `p × p`).
    pub correlation: Vec<Vec<f64>>,
    /// RMS of the residuals over every trace at the estimate (Pa).
    pub residual_rms_pa: f64,
    /// Per trace: its name, rows and residual RMS (Pa).
    pub traces: Vec<(String, usize, f64)>,
    /// The fitted wheel pressure per trace at the estimate (Pa), for a picture.
    pub fitted_pw_pa: Vec<Vec<f64>>,
    /// Cost `½ Σ r̃²` at the estimate (Pa²).
    pub cost: f64,
    /// Whether the best start converged.
    pub converged: bool,
    /// Why the best start stopped.
    pub termination: String,
    /// Every start, in order; `best` is the one reported.
    pub starts: Vec<StartReport>,
    /// Index of the best start.
    pub best: usize,
    /// Every valve run the fit made (one per trace per point), the covariance's included.
    pub runs: u64,
    /// The loss and its scale (Pa).
    pub loss: (Loss, f64),
}

impl DynamicFit {
    /// The fitted values as a parameter file that `--params` reads, with the fit's report in
    /// its comments.
    pub fn params_toml(&self) -> String {
        let mut out = format!(
            "# Dynamic fit by `pdl fit --traces` (docs/model.md §10.7): {} trace(s), residual RMS {:.3e} Pa, {}.\n",
            self.traces.len(),
            self.residual_rms_pa,
            if self.converged {
                "converged".to_string()
            } else {
                format!("NOT converged ({}), the best estimate", self.termination)
            }
        );
        for p in &self.params {
            out.push_str(&format!("# {} = {:e} ± {:.2e} {}\n", p.path, p.estimate, p.se, p.unit));
        }
        let mut sections: Vec<(&str, Vec<(&str, f64)>)> = Vec::new();
        for p in &self.params {
            let (section, key) = p.path.split_once('.').unwrap_or(("", p.path));
            match sections.iter_mut().find(|(s, _)| *s == section) {
                Some((_, keys)) => keys.push((key, p.estimate)),
                None => sections.push((section, vec![(key, p.estimate)])),
            }
        }
        for (section, keys) in sections {
            out.push_str(&format!("[{section}]\n"));
            for (key, v) in keys {
                out.push_str(&format!("{key} = {v:?}\n"));
            }
        }
        out
    }
}

/// What a running fit reports, as it happens.
#[derive(Debug, Clone, Copy)]
pub enum FitEvent<'a> {
    /// Start `start` (0-based) evaluated its residuals once more (one run of every trace at one
    /// point, or of the Jacobian's points): its evaluations and best cost so far (Pa²).
    Evaluated {
        /// Which start.
        start: usize,
        /// Its residual evaluations so far.
        evaluations: u64,
        /// Its lowest cost `½ Σ r̃²` so far (Pa²).
        cost: f64,
    },
    /// A start finished.
    Finished(&'a StartReport),
}

/// What the optimiser's callbacks share.
struct Context<'a> {
    model: &'a TraceModel,
    maps: Vec<Map>,
    options: &'a FitOptions,
    workers: &'a Workers,
    cancel: &'a AtomicBool,
    runs: Cell<u64>,
    /// The caller's progress (it may raise `cancel`, e.g. on a pending Ctrl-C).
    on_event: RefCell<&'a mut dyn FnMut(FitEvent<'_>)>,
    /// The start running, its evaluations and best cost.
    current: Cell<(usize, u64, f64)>,
}

impl Context<'_> {
    /// Count one evaluation of the running start at `cost` and tell the caller.
    fn evaluated(&self, cost: f64) {
        let (start, evaluations, best) = self.current.get();
        let best = best.min(cost);
        self.current.set((start, evaluations + 1, best));
        (self.on_event.borrow_mut())(FitEvent::Evaluated {
            start,
            evaluations: evaluations + 1,
            cost: best,
        });
    }

    fn x_of(&self, u: &[f64]) -> Vec<f64> {
        self.maps.iter().zip(u).map(|(m, &u)| m.x(u)).collect()
    }

    /// The optimiser's residuals `r̃` at each of `us`.
    fn evaluate(&self, us: &[Vec<f64>]) -> Vec<Result<Vec<f64>, PdlError>> {
        let xs: Vec<Vec<f64>> = us.iter().map(|u| self.x_of(u)).collect();
        self.runs
            .set(self.runs.get() + xs.len() as u64 * self.model.traces.len() as u64);
        let (loss, f) = (self.options.loss, self.options.f_scale_pa);
        self.model
            .residuals(self.workers, &xs)
            .into_iter()
            .map(|r| r.map(|r| r.into_iter().map(|r| loss.transformed(r, f)).collect()))
            .collect()
    }
}

/// The least-squares problem one start hands the optimiser.
struct Target<'c, 'a> {
    ctx: &'c Context<'a>,
    u: LmVector<f64>,
    /// `r̃` at `u`, `None` when it could not be simulated.
    r: Option<LmVector<f64>>,
    /// The last point that could be simulated and its residuals (the optimiser re-sets a
    /// rejected step's predecessor; that costs no run).
    last_good: Option<(LmVector<f64>, LmVector<f64>)>,
    evaluations: u64,
    /// Jacobians computed (the optimiser's outer iterations).
    iterations: Cell<u64>,
    /// The last Jacobian and the point it was taken at (the check for blind parameters takes
    /// the first one; the optimiser's first iteration then reuses it).
    jacobian: RefCell<Option<(LmVector<f64>, LmMatrix<f64>)>>,
    failed: Option<PdlError>,
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Target<'_, '_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, u: &LmVector<f64>) {
        self.u.copy_from(u);
        if let Some((good_u, good_r)) = &self.last_good
            && good_u == u
        {
            self.r = Some(good_r.clone());
            return;
        }
        if self.ctx.cancel.load(Ordering::Relaxed) {
            self.r = None;
            return;
        }
        self.evaluations += 1;
        let result = self.ctx.evaluate(&[u.as_slice().to_vec()]).pop().expect("one point");
        match result {
            Ok(r) => {
                let r = LmVector::from_vec(r);
                self.ctx.evaluated(0.5 * r.norm_squared());
                self.last_good = Some((u.clone(), r.clone()));
                self.r = Some(r);
            }
            Err(e) => {
                self.r = None;
                self.failed = Some(e);
            }
        }
    }

    fn params(&self) -> LmVector<f64> {
        self.u.clone()
    }

    fn residuals(&self) -> Option<LmVector<f64>> {
        if self.ctx.cancel.load(Ordering::Relaxed) {
            return None;
        }
        match (&self.r, &self.last_good) {
            (Some(r), _) => Some(r.clone()),
            // A point that cannot be run costs more than any that can: the step is rejected.
            (None, Some((_, good))) => Some(good * 10.0),
            (None, None) => None,
        }
    }

    fn jacobian(&self) -> Option<LmMatrix<f64>> {
        if let Some((u, j)) = &*self.jacobian.borrow()
            && *u == self.u
        {
            return Some(j.clone());
        }
        let r0 = self.r.as_ref()?;
        self.iterations.set(self.iterations.get() + 1);
        let (m, p) = (r0.len(), self.u.len());
        let h = self.ctx.options.diff_step;
        // The point `sign` steps along u_j, and the step taken.
        let step = |j: usize, sign: f64| {
            let mut u = self.u.as_slice().to_vec();
            u[j] += sign * h * u[j].abs().max(1.0);
            (u[j] - self.u[j], u)
        };
        let central = self.ctx.options.jacobian == Jacobian::Central;
        let mut points: Vec<Vec<f64>> = (0..p).map(|j| step(j, 1.0).1).collect();
        if central {
            points.extend((0..p).map(|j| step(j, -1.0).1));
        }
        let cols = self.ctx.evaluate(&points);
        let mut data = Vec::with_capacity(m * p);
        for j in 0..p {
            let (ahead, behind) = (step(j, 1.0).0, step(j, -1.0).0);
            let forward = cols[j].as_ref().ok();
            let backward = if central { cols[p + j].as_ref().ok() } else { None };
            let column: Vec<f64> = match (forward, backward) {
                (Some(a), Some(b)) => a.iter().zip(b).map(|(a, b)| (a - b) / (ahead - behind)).collect(),
                (Some(a), None) => a.iter().zip(r0.iter()).map(|(a, r)| (a - r) / ahead).collect(),
                (None, Some(b)) => b.iter().zip(r0.iter()).map(|(b, r)| (b - r) / behind).collect(),
                // Central: neither side runs. Forward: the point that cannot be run is taken
                // backwards, once.
                (None, None) if central => return None,
                (None, None) => {
                    let b = self.ctx.evaluate(&[step(j, -1.0).1]).pop().expect("one point").ok()?;
                    b.iter().zip(r0.iter()).map(|(b, r)| (b - r) / behind).collect()
                }
            };
            data.extend(column);
        }
        let j = LmMatrix::from_column_slice(m, p, &data);
        *self.jacobian.borrow_mut() = Some((self.u.clone(), j.clone()));
        Some(j)
    }
}

/// Fit `model`'s parameters from their values in `model.base`, each within its `bounds`
/// (in the model's order; empty: none), by `options`. `cancel` stops the fit between runs
/// with its best estimate so far. A fit that does not converge is still a result
/// ([`DynamicFit::converged`] false); an error is input the fit cannot start from.
pub fn fit_dynamic(
    model: &TraceModel,
    bounds: &[Bounds],
    options: &FitOptions,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(FitEvent<'_>),
) -> Result<DynamicFit, PdlError> {
    let (maps, starts, bounds) = setup(model, bounds, options)?;
    let p = model.paths.len();
    let workers = Workers::new(options.jobs).map_err(|e| ParamError::invalid("jobs", options.jobs, e.to_string()))?;
    let ctx = Context {
        model,
        maps,
        options,
        workers: &workers,
        cancel,
        runs: Cell::new(0),
        on_event: RefCell::new(progress),
        current: Cell::new((0, 0, f64::INFINITY)),
    };
    let lm = LevenbergMarquardt::new()
        .with_ftol(options.tol)
        .with_xtol(options.tol)
        .with_gtol(0.0)
        .with_patience((options.max_evaluations as usize).div_ceil(p + 1).max(1));
    let mut reports: Vec<StartReport> = Vec::with_capacity(starts.len());
    let mut best: Option<(usize, Vec<f64>)> = None;
    for (k, start) in starts.iter().enumerate() {
        if cancel.load(Ordering::Relaxed) && best.is_some() {
            break;
        }
        ctx.current.set((k, 0, f64::INFINITY));
        let u0: Vec<f64> = ctx.maps.iter().zip(start).map(|(m, &x)| m.u(x)).collect();
        let mut target = Target {
            ctx: &ctx,
            u: LmVector::from_vec(u0.clone()),
            r: None,
            last_good: None,
            evaluations: 0,
            iterations: Cell::new(0),
            jacobian: RefCell::new(None),
            failed: None,
        };
        target.set_params(&LmVector::from_vec(u0));
        if target.r.is_none() {
            match target.failed.take() {
                // The very start cannot be run: say why (an invalid value, a solver failure).
                Some(e) if reports.is_empty() => return Err(e),
                _ => continue,
            }
        }
        // Parameters the traces do not see make the problem singular: refuse them by name.
        if reports.is_empty()
            && let Some(j) = blind_column(&target)
        {
            return Err(ParamError::invalid(
                "fit",
                model.paths[j].path,
                "does not change p_w on these traces (the valve run does not use it, or the traces never excite it)",
            )
            .into());
        }
        let (target, report) = lm.minimize(target);
        let x_end = ctx.x_of(target.u.as_slice());
        let cost = target
            .last_good
            .as_ref()
            .map_or(f64::INFINITY, |(_, r)| 0.5 * r.norm_squared());
        let (termination, converged) = describe(&report.termination, cancel.load(Ordering::Relaxed));
        let start_report = StartReport {
            start: start.clone(),
            estimate: x_end.clone(),
            cost,
            termination,
            converged,
            evaluations: target.evaluations,
            iterations: target.iterations.get(),
        };
        (ctx.on_event.borrow_mut())(FitEvent::Finished(&start_report));
        if best.as_ref().is_none_or(|(b, _)| cost < reports[*b].cost) {
            best = Some((reports.len(), x_end));
        }
        reports.push(start_report);
    }
    let Some((best_index, x_hat)) = best else {
        return Err(ParamError::invalid("starts", options.starts, "no start could be simulated").into());
    };
    covariance_report(&ctx, &bounds, &x_hat, &reports, best_index)
}

/// Every check a fit makes before its first run: the options, the bounds (finite, not inverted,
/// holding the start), each parameter's scale, the starts' spreads. Errors name the field.
pub fn check(model: &TraceModel, bounds: &[Bounds], options: &FitOptions) -> Result<(), ParamError> {
    setup(model, bounds, options).map(|_| ())
}

/// The optimiser's variables of each parameter, the starts (SI) and the bounds (one per
/// parameter), checked.
type Setup = (Vec<Map>, Vec<Vec<f64>>, Vec<Bounds>);

/// Every check before the first run, and what the fit starts from.
fn setup(model: &TraceModel, bounds: &[Bounds], options: &FitOptions) -> Result<Setup, ParamError> {
    options.check()?;
    let p = model.paths.len();
    let bounds: Vec<Bounds> = if bounds.is_empty() {
        vec![Bounds::default(); p]
    } else {
        bounds.to_vec()
    };
    if bounds.len() != p {
        return Err(ParamError::invalid(
            "bounds",
            bounds.len(),
            format!("give one per fitted parameter ({p})"),
        ));
    }
    let nominal = model.values()?;
    let mut maps = Vec::with_capacity(p);
    for ((path, b), &x) in model.paths.iter().zip(&bounds).zip(&nominal) {
        for v in [b.lo, b.hi].into_iter().flatten() {
            if !v.is_finite() {
                return Err(ParamError::invalid(path.path, v, "a bound must be a finite number"));
            }
        }
        if let (Some(lo), Some(hi)) = (b.lo, b.hi)
            && lo >= hi
        {
            return Err(ParamError::invalid(
                path.path,
                format!("{lo}:{hi}"),
                "bounds inverted or empty: the lower must be below the upper",
            ));
        }
        if b.lo.is_some_and(|lo| x < lo) || b.hi.is_some_and(|hi| x > hi) {
            return Err(ParamError::invalid(
                path.path,
                x,
                format!(
                    "its start lies outside its bounds [{}, {}] {}",
                    b.lo.map_or("-inf".into(), |v| v.to_string()),
                    b.hi.map_or("inf".into(), |v| v.to_string()),
                    path.unit
                ),
            ));
        }
        maps.push(Map::new(path.path, *b, x)?);
    }
    let starts = start_points(model, &maps, &nominal, options)?;
    Ok((maps, starts, bounds))
}

/// The first column of the Jacobian at the target's point that is exactly zero.
fn blind_column(target: &Target<'_, '_>) -> Option<usize> {
    let j = target.jacobian()?;
    (0..j.ncols()).find(|&c| j.column(c).iter().all(|v| *v == 0.0))
}

fn describe(t: &TerminationReason, cancelled: bool) -> (String, bool) {
    if cancelled {
        return ("interrupted".into(), false);
    }
    let text = match t {
        TerminationReason::Converged { ftol: true, xtol: true } => "converged (cost and parameters)".into(),
        TerminationReason::Converged { ftol: true, .. } => {
            "converged (relative reduction of the cost below tol)".into()
        }
        TerminationReason::Converged { .. } => "converged (relative change of the parameters below tol)".into(),
        TerminationReason::ResidualsZero => "converged (residuals zero)".into(),
        TerminationReason::Orthogonal => "converged (residuals orthogonal to the Jacobian)".into(),
        TerminationReason::LostPatience => "stopped: the evaluation budget ran out".into(),
        TerminationReason::NoImprovementPossible(what) => {
            format!("stopped: no improvement possible ({what} too small)")
        }
        TerminationReason::Numerical(what) => format!("stopped: {what} not finite"),
        TerminationReason::User(what) => format!("stopped: the {what} could not be computed"),
        other => format!("stopped: {other:?}"),
    };
    (text, t.was_successful())
}

/// The starts: the parameters' own values, then `starts − 1` drawn by the Monte Carlo sampler.
fn start_points(
    model: &TraceModel,
    maps: &[Map],
    nominal: &[f64],
    options: &FitOptions,
) -> Result<Vec<Vec<f64>>, ParamError> {
    let mut out = vec![nominal.to_vec()];
    if options.starts <= 1 {
        return Ok(out);
    }
    let mut tolerances = Vec::with_capacity(maps.len());
    for (path, map) in model.paths.iter().zip(maps) {
        if let Some(t) = options.start_tolerances.iter().find(|t| t.param == *path) {
            tolerances.push(t.clone());
            continue;
        }
        let (lo, hi) = map.bounds();
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(ParamError::invalid(
                "starts",
                options.starts,
                format!("drawing starts needs a spread or both bounds for {}", path.path),
            ));
        }
        tolerances.push(Tolerance {
            param: path,
            dist: Distribution::Unif { lo, hi },
            spec: "unif over its bounds".into(),
        });
    }
    if let Some(extra) = options
        .start_tolerances
        .iter()
        .find(|t| !model.paths.contains(&t.param))
    {
        return Err(ParamError::invalid(
            "start_tolerance",
            extra.param.path,
            "spreads a parameter that is not fitted",
        ));
    }
    let mc = MonteCarlo {
        tolerances,
        samples: options.starts - 1,
        seed: options.seed,
        sampling: options.sampling,
    };
    for k in 0..mc.samples {
        let x = mc.point(k);
        // A draw beyond a bound starts just inside it.
        out.push(maps.iter().zip(x).map(|(m, x)| m.x(m.u(x))).collect());
    }
    Ok(out)
}

/// Standard errors and correlations at `x_hat` from a central-difference Jacobian in the
/// parameters themselves (a step that would leave a bound is taken one-sided, inwards).
fn covariance_report(
    ctx: &Context<'_>,
    bounds: &[Bounds],
    x_hat: &[f64],
    starts: &[StartReport],
    best: usize,
) -> Result<DynamicFit, PdlError> {
    let p = x_hat.len();
    let model = ctx.model;
    let steps: Vec<(f64, f64)> = (0..p)
        .map(|j| {
            let (lo, hi) = ctx.maps[j].bounds();
            let scale = if x_hat[j] != 0.0 {
                x_hat[j].abs()
            } else {
                (hi - lo).abs().min(1.0)
            };
            let h = ctx.options.diff_step * scale;
            // Forward and backward offsets, each kept inside the bounds.
            (h.min(hi - x_hat[j]).max(0.0), h.min(x_hat[j] - lo).max(0.0))
        })
        .collect();
    let mut points = vec![x_hat.to_vec()];
    for (j, &(up, down)) in steps.iter().enumerate() {
        let mut a = x_hat.to_vec();
        a[j] += up;
        let mut b = x_hat.to_vec();
        b[j] -= down;
        points.push(a);
        points.push(b);
    }
    ctx.runs
        .set(ctx.runs.get() + points.len() as u64 * model.traces.len() as u64);
    let (loss, f) = (ctx.options.loss, ctx.options.f_scale_pa);
    let evaluated = model.residuals(ctx.workers, &points);
    let mut evaluated = evaluated.into_iter();
    let raw = evaluated.next().expect("the estimate")?;
    let r: Vec<f64> = raw.iter().map(|&r| loss.transformed(r, f)).collect();
    let m = r.len();
    let mut jac = nalgebra::DMatrix::<f64>::zeros(m, p);
    for (j, &(up, down)) in steps.iter().enumerate() {
        let a = evaluated.next().expect("forward");
        let b = evaluated.next().expect("backward");
        let (a, b) = (a?, b?);
        for i in 0..m {
            let ra = loss.transformed(a[i], f);
            let rb = loss.transformed(b[i], f);
            jac[(i, j)] = if up + down > 0.0 { (ra - rb) / (up + down) } else { 0.0 };
        }
    }
    let ss: f64 = r.iter().map(|v| v * v).sum();
    let dof = m.saturating_sub(p).max(1) as f64;
    let sigma2 = ss / dof;
    let jtj = jac.transpose() * &jac;
    let cov = jtj.clone().try_inverse().map(|inv| inv * sigma2);
    let se: Vec<f64> = (0..p)
        .map(|j| cov.as_ref().map_or(f64::INFINITY, |c| c[(j, j)].max(0.0).sqrt()))
        .collect();
    let correlation: Vec<Vec<f64>> = (0..p)
        .map(|a| {
            (0..p)
                .map(|b| match &cov {
                    Some(c) => c[(a, b)] / (c[(a, a)] * c[(b, b)]).sqrt(),
                    None => f64::NAN,
                })
                .collect()
        })
        .collect();
    let mut fitted_pw_pa = Vec::with_capacity(model.traces.len());
    let mut per_trace = Vec::with_capacity(model.traces.len());
    let mut offset = 0;
    for tr in &model.traces {
        let res = &raw[offset..offset + tr.len()];
        offset += tr.len();
        let rms = (res.iter().map(|v| v * v).sum::<f64>() / tr.len() as f64).sqrt();
        per_trace.push((tr.name.clone(), tr.len(), rms));
        fitted_pw_pa.push(tr.pw_pa.iter().zip(res).map(|(m, r)| m + r).collect());
    }
    let params = model
        .paths
        .iter()
        .zip(x_hat)
        .zip(&se)
        .zip(bounds)
        .enumerate()
        .map(|(j, (((path, &x), &se), b))| {
            let span = match (b.lo, b.hi) {
                (Some(lo), Some(hi)) => hi - lo,
                _ => x.abs().max(1e-300),
            };
            let near = |bound: Option<f64>| bound.is_some_and(|v| (x - v).abs() <= 1e-3 * span);
            FittedParam {
                path: path.path,
                unit: path.unit,
                start: starts[best].start[j],
                estimate: x,
                se,
                at_bound: near(b.lo) || near(b.hi),
            }
        })
        .collect();
    Ok(DynamicFit {
        params,
        correlation,
        residual_rms_pa: (raw.iter().map(|v| v * v).sum::<f64>() / m as f64).sqrt(),
        traces: per_trace,
        fitted_pw_pa,
        cost: 0.5 * ss,
        converged: starts[best].converged,
        termination: starts[best].termination.clone(),
        starts: starts.to_vec(),
        best,
        runs: ctx.runs.get(),
        loss: (loss, f),
    })
}
