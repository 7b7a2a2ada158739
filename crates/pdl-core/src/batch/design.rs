//! Study designs: full-factorial sweeps and Monte Carlo tolerance studies, each a pure function
//! from a run index to the parameter values of that run.

use statrs::distribution::{ContinuousCDF, Normal};

use super::sampling::{Sampling, unit_point};
use crate::error::ParamError;
use crate::params::Params;
use crate::params::paths::{self, ParamPath};
pub use crate::params::units::parse_value;

/// One swept parameter and its values (SI).
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The parameter.
    pub param: &'static ParamPath,
    /// Its values, in order.
    pub values: Vec<f64>,
}

/// Sweep points of an axis when only its name is given (±20 % about nominal).
pub const DEFAULT_STEPS: usize = 11;

impl Axis {
    /// Parse `NAME` (±20 % about its nominal value in `nominal`, [`DEFAULT_STEPS`] points),
    /// `NAME=a,b,c` or `NAME=FROM:TO:STEPS[:log]`; values may carry units (`300N/m`).
    pub fn parse(spec: &str, nominal: &Params) -> Result<Axis, ParamError> {
        let (name, values) = match spec.split_once('=') {
            Some((n, v)) => (n.trim(), Some(v.trim())),
            None => (spec.trim(), None),
        };
        let param = paths::resolve(name)?;
        // Errors name the parameter; a surface adds how the user gave it (`--param`).
        let field = param.path.to_string();
        let value = |t: &str| parse_value(t, param, &field);
        let values = match values {
            Some(v) if v.contains(':') => {
                let bad = |message: String| ParamError::Parse {
                    source_name: format!("{field}={v}"),
                    message,
                };
                let parts: Vec<&str> = v.split(':').collect();
                let log = parts.len() == 4 && parts[3] == "log";
                if !(parts.len() == 3 || log) {
                    return Err(bad("expected FROM:TO:STEPS or FROM:TO:STEPS:log".into()));
                }
                let steps = parts[2]
                    .parse()
                    .map_err(|_| bad(format!("STEPS `{}` is not a whole number", parts[2])))?;
                spaced(&field, value(parts[0])?, value(parts[1])?, steps, log)?
            }
            Some(v) => v.split(',').map(value).collect::<Result<_, _>>()?,
            None => around(&field, param.get(nominal)?, DEFAULT_STEPS, false)?,
        };
        if values.is_empty() {
            return Err(ParamError::invalid(&field, spec, "no values"));
        }
        Ok(Axis { param, values })
    }
}

/// A full-factorial grid over one or more axes; the last axis varies fastest.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// The axes.
    pub axes: Vec<Axis>,
}

impl Grid {
    /// Number of grid points, `None` if it overflows a `u64` ([`Design::check`] refuses that
    /// and anything past [`crate::limits::MAX_STUDY_RUNS`]).
    pub fn checked_len(&self) -> Option<u64> {
        self.axes
            .iter()
            .try_fold(1u64, |n, a| n.checked_mul(a.values.len() as u64))
    }

    /// Number of grid points (saturating; a checked study never saturates).
    pub fn len(&self) -> u64 {
        self.checked_len().unwrap_or(u64::MAX)
    }

    /// Whether the grid has no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The parameter values of point `index`, one per axis.
    pub fn point(&self, index: u64) -> Vec<f64> {
        let mut rest = index;
        let mut out = vec![0.0; self.axes.len()];
        for (k, axis) in self.axes.iter().enumerate().rev() {
            let n = axis.values.len() as u64;
            out[k] = axis.values[(rest % n) as usize];
            rest /= n;
        }
        out
    }
}

/// `steps` values from `from` to `to`, evenly spaced (`log`: evenly in logarithm).
pub fn spaced(name: &str, from: f64, to: f64, steps: usize, log: bool) -> Result<Vec<f64>, ParamError> {
    if steps < 1 {
        return Err(ParamError::invalid(name, steps, "steps must be at least 1"));
    }
    crate::limits::check_axis_points(name, steps as u64)?;
    if !from.is_finite() || !to.is_finite() {
        return Err(ParamError::invalid(
            name,
            format!("{from}..{to}"),
            "bounds must be finite",
        ));
    }
    if log && (from <= 0.0 || to <= 0.0) {
        return Err(ParamError::invalid(
            name,
            format!("{from}..{to}"),
            "a logarithmic range needs bounds > 0",
        ));
    }
    if steps == 1 {
        return Ok(vec![from]);
    }
    Ok((0..steps)
        .map(|k| {
            let s = k as f64 / (steps - 1) as f64;
            if k == steps - 1 {
                to
            } else if log {
                (from.ln() + s * (to.ln() - from.ln())).exp()
            } else {
                from + s * (to - from)
            }
        })
        .collect())
}

/// The default sweep of a parameter: ±20 % about its nominal value `n` in `steps` points (11 by
/// convention), evenly or logarithmically spaced.
pub fn around(name: &str, n: f64, steps: usize, log: bool) -> Result<Vec<f64>, ParamError> {
    if n == 0.0 {
        return Err(ParamError::invalid(
            name,
            n,
            "nominal value is 0, so ±20 % is empty; give the values or a range",
        ));
    }
    let (lo, hi) = (0.8 * n, 1.2 * n);
    spaced(name, lo.min(hi), lo.max(hi), steps, log)
}

/// A tolerance distribution about a nominal value (SALib's names).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    /// Uniform on `[lo, hi]`.
    Unif {
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// Normal.
    Norm {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        sd: f64,
    },
    /// Normal truncated to `[lo, hi]`.
    Truncnorm {
        /// Mean of the parent normal.
        mean: f64,
        /// Standard deviation of the parent normal.
        sd: f64,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// Log-normal: `ln X` normal with median `exp(mu)`.
    Lognorm {
        /// Mean of `ln X`.
        mu: f64,
        /// Standard deviation of `ln X`.
        sigma: f64,
    },
    /// Triangular on `[lo, hi]` with its mode.
    Triang {
        /// Lower bound.
        lo: f64,
        /// Mode.
        mode: f64,
        /// Upper bound.
        hi: f64,
    },
}

fn std_normal() -> Normal {
    Normal::new(0.0, 1.0).expect("the standard normal exists")
}

impl Distribution {
    /// The value at cumulative probability `u` in (0, 1) (the inverse CDF).
    pub fn quantile(&self, u: f64) -> f64 {
        match *self {
            Distribution::Unif { lo, hi } => lo + u * (hi - lo),
            Distribution::Norm { mean, sd } => mean + sd * std_normal().inverse_cdf(u),
            Distribution::Truncnorm { mean, sd, lo, hi } => {
                let n = std_normal();
                let (a, b) = (n.cdf((lo - mean) / sd), n.cdf((hi - mean) / sd));
                (mean + sd * n.inverse_cdf(a + u * (b - a))).clamp(lo, hi)
            }
            Distribution::Lognorm { mu, sigma } => (mu + sigma * std_normal().inverse_cdf(u)).exp(),
            Distribution::Triang { lo, mode, hi } => {
                let f = (mode - lo) / (hi - lo);
                if u < f {
                    lo + (u * (hi - lo) * (mode - lo)).sqrt()
                } else {
                    hi - ((1.0 - u) * (hi - lo) * (hi - mode)).sqrt()
                }
            }
        }
    }

    /// Standard deviation (for the linearised prediction and the summary).
    pub fn sd(&self) -> f64 {
        match *self {
            Distribution::Unif { lo, hi } => (hi - lo) / 12f64.sqrt(),
            Distribution::Norm { sd, .. } => sd,
            Distribution::Truncnorm { mean, sd, lo, hi } => {
                let n = std_normal();
                let (a, b) = ((lo - mean) / sd, (hi - mean) / sd);
                let z = n.cdf(b) - n.cdf(a);
                let pdf = |x: f64| (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
                let var = 1.0 + (a * pdf(a) - b * pdf(b)) / z - ((pdf(a) - pdf(b)) / z).powi(2);
                sd * var.sqrt()
            }
            Distribution::Lognorm { mu, sigma } => {
                ((sigma * sigma).exp() - 1.0).sqrt() * (mu + 0.5 * sigma * sigma).exp()
            }
            Distribution::Triang { lo, mode, hi } => {
                ((lo * lo + mode * mode + hi * hi - lo * mode - lo * hi - mode * hi) / 18.0).sqrt()
            }
        }
    }
}

/// One toleranced parameter of a Monte Carlo study.
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerance {
    /// The parameter.
    pub param: &'static ParamPath,
    /// Its distribution (SI).
    pub dist: Distribution,
    /// The tolerance as written, e.g. `norm:5%`.
    pub spec: String,
}

/// The convention the tolerances follow, stated in every summary.
pub const TOLERANCE_CONVENTION: &str = "a tolerance ±t is a manufacturing tolerance about the nominal value: \
unif = uniform on ±t; norm = normal with 3σ = t; truncnorm = that normal cut at ±t; \
lognorm = log-normal with median at nominal and 3σ of ln X = ln(1 + t/nominal); \
triang = triangular on ±t with its mode at nominal. t is relative with %, absolute with a unit.";

impl Tolerance {
    /// Parse `path=dist:amount` (`valve.ks=norm:5%`, `x0=unif:±0.05mm`, `ki=triang:0.2N/A`)
    /// about the nominal values in `nominal`.
    pub fn parse(text: &str, nominal: &Params) -> Result<Tolerance, ParamError> {
        let (name, spec) = text
            .split_once('=')
            .ok_or_else(|| ParamError::invalid("tolerance", text, "expected PATH=DIST:TOL, e.g. valve.ks=norm:5%"))?;
        let param = paths::resolve(name.trim())?;
        Self::from_spec(param, spec.trim(), nominal)
    }

    /// Parse a tolerance file: one `[tolerances]` table of `"valve.ks" = "norm:10%"` entries.
    /// Errors name `source_name` and the entry.
    pub fn parse_file(text: &str, source_name: &str, nominal: &Params) -> Result<Vec<Tolerance>, ParamError> {
        let bad = |message: String| ParamError::Parse {
            source_name: source_name.to_string(),
            message,
        };
        let doc: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| bad(e.message().trim().to_string()))?;
        if let Some(key) = doc.keys().find(|k| *k != "tolerances") {
            return Err(bad(format!("unknown section `{key}`; expected [tolerances]")));
        }
        let table = doc
            .get("tolerances")
            .and_then(|t| t.as_table())
            .ok_or_else(|| bad("expected a [tolerances] table".into()))?;
        let mut out = Vec::with_capacity(table.len());
        for (name, spec) in table {
            let spec = spec
                .as_str()
                .ok_or_else(|| bad(format!("{name}: the tolerance must be a string like \"norm:5%\"")))?;
            let param = paths::resolve(name).map_err(|e| bad(e.to_string()))?;
            out.push(Self::from_spec(param, spec, nominal).map_err(|e| bad(e.to_string()))?);
        }
        Ok(out)
    }

    /// The tolerance `spec` (`norm:5%`) of `param` about its value in `nominal`.
    pub fn from_spec(param: &'static ParamPath, spec: &str, nominal: &Params) -> Result<Tolerance, ParamError> {
        let field = param.path;
        let bad = |why: String| ParamError::invalid(field, spec, why);
        let (dist, amount) = spec
            .split_once(':')
            .ok_or_else(|| bad("expected DIST:TOL with DIST one of unif, norm, truncnorm, lognorm, triang".into()))?;
        let n = param.get(nominal)?;
        let amount = amount.trim().trim_start_matches('±').trim_start_matches("+-").trim();
        let t = if let Some(pct) = amount.strip_suffix('%') {
            let r: f64 = pct
                .trim()
                .parse()
                .map_err(|_| bad(format!("`{pct}` is not a number")))?;
            r / 100.0 * n.abs()
        } else {
            parse_value(amount, param, field).map_err(|e| match e {
                ParamError::Invalid { allowed, .. } => bad(allowed),
                other => other,
            })?
        };
        if !t.is_finite() {
            return Err(bad("the tolerance must be a finite number".into()));
        }
        if t <= 0.0 {
            return Err(bad(format!("the tolerance must be > 0 (nominal {n} {})", param.unit)));
        }
        let dist = match dist.trim() {
            "unif" => Distribution::Unif { lo: n - t, hi: n + t },
            "norm" => Distribution::Norm { mean: n, sd: t / 3.0 },
            "truncnorm" => Distribution::Truncnorm {
                mean: n,
                sd: t / 3.0,
                lo: n - t,
                hi: n + t,
            },
            "lognorm" => {
                if n <= 0.0 {
                    return Err(bad(format!("lognorm needs a nominal > 0, {} is {n}", param.path)));
                }
                Distribution::Lognorm {
                    mu: n.ln(),
                    sigma: (1.0 + t / n).ln() / 3.0,
                }
            }
            "triang" => Distribution::Triang {
                lo: n - t,
                mode: n,
                hi: n + t,
            },
            other => {
                return Err(bad(format!(
                    "unknown distribution `{other}`; use unif, norm, truncnorm, lognorm or triang"
                )));
            }
        };
        Ok(Tolerance {
            param,
            dist,
            spec: spec.to_string(),
        })
    }
}

/// A Monte Carlo tolerance study: `samples` runs, run `i` drawing from stream `i` of `seed`.
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarlo {
    /// The toleranced parameters.
    pub tolerances: Vec<Tolerance>,
    /// Number of runs.
    pub samples: u64,
    /// Seed of every stream.
    pub seed: u64,
    /// How the unit hypercube is filled.
    pub sampling: Sampling,
}

impl MonteCarlo {
    /// The parameter values of run `index`, one per tolerance.
    pub fn point(&self, index: u64) -> Vec<f64> {
        let u = unit_point(self.sampling, self.seed, index, self.samples, self.tolerances.len());
        self.tolerances.iter().zip(u).map(|(t, u)| t.dist.quantile(u)).collect()
    }
}

/// What varies from run to run.
#[derive(Debug, Clone, PartialEq)]
pub enum Design {
    /// A full-factorial sweep.
    Sweep(Grid),
    /// A Monte Carlo tolerance study.
    MonteCarlo(MonteCarlo),
    /// Explicit points (e.g. from SALib): row `i` holds the values of `params` for run `i`.
    Points {
        /// The parameters, in column order.
        params: Vec<&'static ParamPath>,
        /// One row of values per run.
        rows: Vec<Vec<f64>>,
    },
}

impl Design {
    /// Number of runs.
    pub fn len(&self) -> u64 {
        match self {
            Design::Sweep(g) => g.len(),
            Design::MonteCarlo(m) => m.samples,
            Design::Points { rows, .. } => rows.len() as u64,
        }
    }

    /// Whether there are no runs.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Check what every front end would otherwise check again: at least one parameter and
    /// one run, each parameter once, finite sweep values, a sampling that fits.
    pub fn check(&self) -> Result<(), ParamError> {
        let params = self.params();
        if params.is_empty() {
            return Err(ParamError::invalid(
                "study",
                "no parameters",
                "vary at least one parameter (no tolerances or axes given)",
            ));
        }
        for (k, p) in params.iter().enumerate() {
            if params[..k].contains(p) {
                return Err(ParamError::invalid(
                    p.path,
                    "given twice",
                    "each parameter may be varied once",
                ));
            }
        }
        match self {
            Design::Sweep(g) => {
                let sizes: Vec<String> = g.axes.iter().map(|a| a.values.len().to_string()).collect();
                crate::limits::check_runs("grid", g.checked_len(), &sizes.join(" × "))?;
                for a in &g.axes {
                    crate::limits::check_axis_points(a.param.path, a.values.len() as u64)?;
                    if a.values.is_empty() || a.values.iter().any(|v| !v.is_finite()) {
                        return Err(ParamError::invalid(
                            a.param.path,
                            format!("{:?}", a.values),
                            "sweep values must be finite and not empty",
                        ));
                    }
                }
            }
            Design::MonteCarlo(m) => {
                if m.samples == 0 {
                    return Err(ParamError::invalid("samples", 0, "need at least 1 run"));
                }
                crate::limits::check_runs("samples", Some(m.samples), &m.samples.to_string())?;
                m.sampling.check(m.samples, m.tolerances.len())?;
            }
            Design::Points { params, rows } => {
                if let Some(r) = rows.iter().position(|r| r.len() != params.len()) {
                    return Err(ParamError::invalid(
                        "points",
                        format!("row {r}"),
                        format!("every row needs {} values", params.len()),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The varied parameters, in column order.
    pub fn params(&self) -> Vec<&'static ParamPath> {
        match self {
            Design::Sweep(g) => g.axes.iter().map(|a| a.param).collect(),
            Design::MonteCarlo(m) => m.tolerances.iter().map(|t| t.param).collect(),
            Design::Points { params, .. } => params.clone(),
        }
    }

    /// The parameter values of run `index`.
    pub fn point(&self, index: u64) -> Vec<f64> {
        match self {
            Design::Sweep(g) => g.point(index),
            Design::MonteCarlo(m) => m.point(index),
            Design::Points { rows, .. } => rows[index as usize].clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_points_are_row_major() {
        let ks = paths::resolve("ks").unwrap();
        let x0 = paths::resolve("x0").unwrap();
        let g = Grid {
            axes: vec![
                Axis {
                    param: ks,
                    values: vec![1.0, 2.0],
                },
                Axis {
                    param: x0,
                    values: vec![10.0, 20.0, 30.0],
                },
            ],
        };
        assert_eq!(g.len(), 6);
        assert_eq!(g.point(0), vec![1.0, 10.0]);
        assert_eq!(g.point(2), vec![1.0, 30.0]);
        assert_eq!(g.point(3), vec![2.0, 10.0]);
        assert_eq!(
            spaced("x", 1.0, 100.0, 3, true).unwrap(),
            vec![1.0, 10.000000000000002, 100.0]
        );
        assert_eq!(
            spaced("x", 0.0, 1.0, 5, false).unwrap(),
            vec![0.0, 0.25, 0.5, 0.75, 1.0]
        );
        assert!(spaced("x", 0.0, 1.0, 5, true).is_err());
    }

    #[test]
    fn tolerances_follow_the_stated_convention() {
        let p = Params::default();
        let t = Tolerance::parse("valve.ks=norm:5%", &p).unwrap();
        assert_eq!(
            t.dist,
            Distribution::Norm {
                mean: 340.0,
                sd: 340.0 * 0.05 / 3.0
            }
        );
        let t = Tolerance::parse("x0=unif:±0.05mm", &p).unwrap();
        match t.dist {
            Distribution::Unif { lo, hi } => {
                assert!(
                    (lo - 3.05e-3).abs() < 1e-15 && (hi - 3.15e-3).abs() < 1e-15,
                    "{lo} {hi}"
                );
            }
            d => panic!("{d:?}"),
        }
        // 3σ of a normal at the tolerance: 99.87 % quantile at nominal + t.
        let t = Tolerance::parse("rv=norm:1%", &p).unwrap();
        let q = t
            .dist
            .quantile(statrs::distribution::Normal::new(0.0, 1.0).unwrap().cdf(3.0));
        assert!((q / 0.794e-3 - 1.01).abs() < 1e-9, "{q}");
        // Truncation, log-normal median, triangle bounds.
        let t = Tolerance::parse("ki=truncnorm:5%", &p).unwrap();
        assert!((t.dist.quantile(1e-12) - 13.15 * 0.95).abs() < 1e-9);
        let t = Tolerance::parse("ki=lognorm:10%", &p).unwrap();
        assert!((t.dist.quantile(0.5) - 13.15).abs() < 1e-12);
        let t = Tolerance::parse("ki=triang:1.315N/A", &p).unwrap();
        assert!((t.dist.quantile(1e-16) - 13.15 * 0.9).abs() < 1e-6 && (t.dist.quantile(0.5) - 13.15).abs() < 1e-12);
        // Errors name the field and say what is allowed.
        for (bad, needle) in [
            ("valve.ks=norm", "DIST:TOL"),
            ("valve.ks=gauss:5%", "unknown distribution"),
            ("x0=unif:0.05MPa", "does not fit valve.x0 [m]"),
            ("ks=norm:-5%", "must be > 0"),
            ("kss=norm:5%", "valve.ks"),
            ("ks", "PATH=DIST:TOL"),
        ] {
            let e = Tolerance::parse(bad, &p).unwrap_err().to_string();
            assert!(e.contains(needle), "{bad}: {e}");
        }
        // Values with units.
        let x0 = paths::resolve("x0").unwrap();
        assert!((parse_value("3.1mm", x0, "f").unwrap() - 3.1e-3).abs() < 1e-18);
        assert_eq!(parse_value("3.1e-3", x0, "f").unwrap(), 3.1e-3);
        assert_eq!(parse_value("-2e-3m", x0, "f").unwrap(), -2e-3);
        assert!(
            parse_value("3.1 kg", x0, "f")
                .unwrap_err()
                .to_string()
                .contains("m, cm, mm")
        );
        assert!(parse_value("abc", x0, "f").is_err());
        // Standard deviations: closed forms against sampling-free checks.
        assert!((Distribution::Unif { lo: 0.0, hi: 1.0 }.sd() - 0.288_675_134_594_812_9).abs() < 1e-15);
        let tn = Distribution::Truncnorm {
            mean: 0.0,
            sd: 1.0,
            lo: -1e9,
            hi: 1e9,
        };
        assert!((tn.sd() - 1.0).abs() < 1e-12);
    }
}
