//! Study statistics: mean, standard deviation, percentiles with distribution-free confidence
//! intervals, yield against a spec with its Wilson interval, failures by kind, and how the
//! percentiles converge with the number of runs.
//!
//! The collector keeps one `f64` per run and KPI (8 MB per KPI per million runs) so that
//! percentiles are exact, or, asked to keep only moments ([`Retention::Moments`]), nothing that
//! grows with the runs: counts, mean, standard deviation, extremes and the spec's yield are
//! running sums either way, so the two give the same numbers for them. Everything else about a
//! run is streamed to the sink and dropped.

use std::collections::BTreeMap;

use super::RunRecord;
use crate::error::ParamError;

/// Percentiles reported for every KPI.
pub const PERCENTILES: [f64; 5] = [0.01, 0.05, 0.50, 0.95, 0.99];

/// A pass/fail spec on one KPI: `NAME in [LO,HI]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// KPI name.
    pub metric: String,
    /// Lower bound (inclusive).
    pub lo: f64,
    /// Upper bound (inclusive).
    pub hi: f64,
}

impl Spec {
    /// Parse `dp_final_mpa in [1.1,1.3]` (either bound may be `-inf`/`inf`).
    pub fn parse(text: &str, metrics: &[String]) -> Result<Spec, ParamError> {
        let bad = |why: &str| ParamError::invalid("spec", crate::limits::echo(text), why.to_string());
        let (name, range) = text
            .split_once(" in ")
            .ok_or_else(|| bad("expected `METRIC in [LO,HI]`"))?;
        let name = name.trim();
        if !metrics.iter().any(|m| m == name) {
            return Err(bad(&format!(
                "`{name}` is not a reported metric ({})",
                metrics.join(", ")
            )));
        }
        let inner = range
            .trim()
            .strip_prefix('[')
            .and_then(|r| r.strip_suffix(']'))
            .ok_or_else(|| bad("the range must be written [LO,HI]"))?;
        let (lo, hi) = inner
            .split_once(',')
            .ok_or_else(|| bad("the range must be written [LO,HI]"))?;
        let num = |s: &str| {
            s.trim()
                .parse::<f64>()
                .map_err(|_| bad(&format!("`{}` is not a number", s.trim())))
        };
        let (lo, hi) = (num(lo)?, num(hi)?);
        if !lo.is_finite() || !hi.is_finite() {
            // An open side is a bound far past any value, written as a number: JSON has no ∞.
            return Err(bad(
                "LO and HI must be finite numbers (for a one-sided spec use a bound far past the values)",
            ));
        }
        if lo > hi {
            return Err(bad("need LO ≤ HI"));
        }
        Ok(Spec {
            metric: name.to_string(),
            lo,
            hi,
        })
    }
}

/// One percentile with its 95 % confidence interval (order statistics, binomial).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Percentile {
    /// Probability, e.g. 0.05.
    pub q: f64,
    /// Estimate.
    pub value: f64,
    /// Lower end of the 95 % interval.
    pub lo: f64,
    /// Upper end of the 95 % interval.
    pub hi: f64,
}

/// Statistics of one KPI over the successful runs.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricSummary {
    /// KPI name.
    pub name: String,
    /// Finite values counted.
    pub n: u64,
    /// Runs whose value was NaN (e.g. a modulation period with fewer than two openings).
    pub nan: u64,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation.
    pub sd: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// P1, P5, P50, P95, P99 (none with [`Retention::Moments`]).
    pub percentiles: Vec<Percentile>,
}

/// Yield against a spec.
#[derive(Debug, Clone, PartialEq)]
pub struct Yield {
    /// The spec.
    pub spec: Spec,
    /// Runs inside it.
    pub pass: u64,
    /// Runs judged (successful runs; a failed run fails the spec too and is counted here).
    pub n: u64,
    /// `pass / n`.
    pub fraction: f64,
    /// Wilson 95 % interval of the fraction.
    pub lo: f64,
    /// See `lo`.
    pub hi: f64,
}

/// Percentiles of every KPI on the first `n` runs.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvergenceRow {
    /// Number of runs.
    pub n: u64,
    /// `(name, P5, P50, P95)` per KPI.
    pub metrics: Vec<(String, f64, f64, f64)>,
}

/// The whole summary of a study.
#[derive(Debug, Clone, PartialEq)]
pub struct StudySummary {
    /// Runs done.
    pub runs: u64,
    /// Runs that gave KPIs.
    pub ok: u64,
    /// Failed runs by kind.
    pub failures: BTreeMap<String, u64>,
    /// Per-KPI statistics.
    pub metrics: Vec<MetricSummary>,
    /// Yield, if a spec was given.
    pub yield_: Option<Yield>,
    /// Percentiles at N = 100, 1000, … and at all runs (none with [`Retention::Moments`]).
    pub convergence: Vec<ConvergenceRow>,
    /// What the collector kept: with [`Retention::Moments`] every `percentiles` is empty.
    pub retention: Retention,
}

/// What a study's summary keeps of each run's KPIs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Retention {
    /// Every value, 8 bytes a run and KPI (checked by [`crate::limits::check_summary`]): exact
    /// percentiles with their intervals, the convergence rows and the histograms.
    Values,
    /// Running moments only: memory flat in the number of runs, no percentiles (the study's
    /// table on disk has every value).
    Moments,
}

/// Accumulates run records into a [`StudySummary`].
#[derive(Debug, Clone)]
pub struct Collector {
    names: Vec<String>,
    retention: Retention,
    moments: Vec<Moments>,
    values: Vec<Vec<f64>>,
    ok: u64,
    runs: u64,
    failures: BTreeMap<String, u64>,
    spec: Option<(usize, Spec)>,
    pass: u64,
}

impl Collector {
    /// A collector for KPIs `names` (the study's order), with an optional spec, keeping every
    /// value for exact percentiles.
    pub fn new(names: &[String], spec: Option<Spec>) -> Collector {
        Collector::keeping(names, spec, Retention::Values)
    }

    /// A collector that keeps what `retention` says.
    pub fn keeping(names: &[String], spec: Option<Spec>, retention: Retention) -> Collector {
        let spec = spec.map(|s| {
            (
                names
                    .iter()
                    .position(|n| *n == s.metric)
                    .expect("spec checked against the metrics"),
                s,
            )
        });
        Collector {
            names: names.to_vec(),
            retention,
            moments: vec![Moments::default(); names.len()],
            values: vec![Vec::new(); names.len()],
            ok: 0,
            runs: 0,
            failures: BTreeMap::new(),
            spec,
            pass: 0,
        }
    }

    /// Count one run.
    pub fn add(&mut self, record: &RunRecord) {
        self.add_outcome(
            record
                .outcome
                .as_ref()
                .map(|v| v.as_slice())
                .map_err(|f| f.kind.as_str()),
        );
    }

    /// Count one run from its KPIs or its failure kind (also used when re-reading a file).
    pub fn add_outcome(&mut self, outcome: Result<&[f64], &str>) {
        self.runs += 1;
        match outcome {
            Ok(values) => {
                self.ok += 1;
                for (m, &v) in self.moments.iter_mut().zip(values) {
                    m.add(v);
                }
                if self.retention == Retention::Values {
                    for (col, &v) in self.values.iter_mut().zip(values) {
                        col.push(v);
                    }
                }
                if let Some((k, spec)) = &self.spec {
                    let v = values[*k];
                    if v >= spec.lo && v <= spec.hi {
                        self.pass += 1;
                    }
                }
            }
            Err(kind) => *self.failures.entry(kind.to_string()).or_insert(0) += 1,
        }
    }

    /// The values of KPI `k` (the study's order) counted so far: the successful runs', in the
    /// order they were counted (NaN where a run gave none); none with [`Retention::Moments`].
    pub fn values(&self, k: usize) -> &[f64] {
        &self.values[k]
    }

    /// The summary of everything counted so far.
    pub fn summary(&self) -> StudySummary {
        let ok = self.ok;
        let metrics = self
            .names
            .iter()
            .zip(&self.moments)
            .zip(&self.values)
            .map(|((n, m), v)| metric_summary(n, m, v, self.retention))
            .collect();
        let yield_ = self.spec.as_ref().map(|(_, spec)| {
            let n = self.runs;
            let (lo, hi) = wilson(self.pass, n);
            Yield {
                spec: spec.clone(),
                pass: self.pass,
                n,
                fraction: self.pass as f64 / n.max(1) as f64,
                lo,
                hi,
            }
        });
        // The table of percentiles at growing N needs the values; a moments-only study has none.
        let sizes: Vec<u64> = match self.retention {
            Retention::Values => std::iter::successors(Some(100u64), |n| n.checked_mul(10))
                .take_while(|&n| n < ok)
                .chain(std::iter::once(ok))
                .collect(),
            Retention::Moments => Vec::new(),
        };
        let convergence = sizes
            .into_iter()
            .filter(|&n| n > 0)
            .map(|n| ConvergenceRow {
                n,
                metrics: self
                    .names
                    .iter()
                    .zip(&self.values)
                    .map(|(name, v)| {
                        let mut s: Vec<f64> = v[..n as usize].iter().copied().filter(|x| !x.is_nan()).collect();
                        s.sort_by(f64::total_cmp);
                        (name.clone(), quantile(&s, 0.05), quantile(&s, 0.5), quantile(&s, 0.95))
                    })
                    .collect(),
            })
            .collect();
        StudySummary {
            runs: self.runs,
            ok,
            failures: self.failures.clone(),
            metrics,
            yield_,
            convergence,
            retention: self.retention,
        }
    }
}

/// Running count, mean, variance and extremes of one KPI's non-NaN values, in the order they
/// come (so the same for any thread count: the engine hands results over in run order).
///
/// The sums are of `x − K`, `K` the first value (inside the spread, so `Σ(x−K)²` does not
/// cancel), each compensated (Neumaier): as exact as a two-pass mean and variance without a
/// second pass.
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    n: u64,
    nan: u64,
    shift: f64,
    sum: Compensated,
    sum_sq: Compensated,
    min: f64,
    max: f64,
}

impl Moments {
    fn add(&mut self, x: f64) {
        if x.is_nan() {
            self.nan += 1;
            return;
        }
        if self.n == 0 {
            (self.shift, self.min, self.max) = (x, x, x);
        }
        self.n += 1;
        let d = x - self.shift;
        self.sum.add(d);
        self.sum_sq.add(d * d);
        // By the order the percentiles sort in (`total_cmp`: −0 before +0).
        if x.total_cmp(&self.min).is_lt() {
            self.min = x;
        }
        if x.total_cmp(&self.max).is_gt() {
            self.max = x;
        }
    }

    fn mean(&self) -> f64 {
        if self.n == 0 {
            return f64::NAN;
        }
        self.shift + self.sum.value() / self.n as f64
    }

    /// Sample standard deviation (`n − 1`).
    fn sd(&self) -> f64 {
        if self.n < 2 {
            return f64::NAN;
        }
        let n = self.n as f64;
        let s = self.sum.value();
        ((self.sum_sq.value() - s * s / n).max(0.0) / (n - 1.0)).sqrt()
    }
}

/// A sum with Neumaier's compensation: the rounding error of each addition is kept and added
/// back, so a long sum is good to about one rounding whatever its length. Written here: it is
/// six lines, and the crates that offer it bring a numeric tower with them.
#[derive(Debug, Clone, Copy, Default)]
struct Compensated {
    sum: f64,
    error: f64,
}

impl Compensated {
    fn add(&mut self, x: f64) {
        let t = self.sum + x;
        self.error += if self.sum.abs() >= x.abs() {
            (self.sum - t) + x
        } else {
            (x - t) + self.sum
        };
        self.sum = t;
    }

    fn value(&self) -> f64 {
        self.sum + self.error
    }
}

fn metric_summary(name: &str, m: &Moments, values: &[f64], retention: Retention) -> MetricSummary {
    let percentiles = match retention {
        Retention::Values => {
            let mut s: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
            s.sort_by(f64::total_cmp);
            PERCENTILES
                .iter()
                .map(|&q| {
                    let (lo, hi) = order_statistic_ci(&s, q);
                    Percentile {
                        q,
                        value: quantile(&s, q),
                        lo,
                        hi,
                    }
                })
                .collect()
        }
        Retention::Moments => Vec::new(),
    };
    MetricSummary {
        name: name.to_string(),
        n: m.n,
        nan: m.nan,
        mean: m.mean(),
        sd: m.sd(),
        min: if m.n > 0 { m.min } else { f64::NAN },
        max: if m.n > 0 { m.max } else { f64::NAN },
        percentiles,
    }
}

/// Linear-interpolated quantile of sorted values (NumPy's default, "linear").
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let h = q * (n - 1) as f64;
            let k = (h.floor() as usize).min(n - 2);
            sorted[k] + (h - k as f64) * (sorted[k + 1] - sorted[k])
        }
    }
}

/// Distribution-free 95 % interval of the `q` quantile: order statistics at
/// `n q ∓ 1.96 sqrt(n q (1 − q))` (normal approximation of the binomial); NaN ends where the
/// sample is too small to bound the quantile.
fn order_statistic_ci(sorted: &[f64], q: f64) -> (f64, f64) {
    let n = sorted.len() as f64;
    let half = 1.96 * (n * q * (1.0 - q)).sqrt();
    let lo = (n * q - half).floor();
    let hi = (n * q + half).ceil();
    let at = |r: f64| {
        if r >= 1.0 && r <= n {
            sorted[r as usize - 1]
        } else {
            f64::NAN
        }
    };
    (at(lo), at(hi))
}

/// Wilson score 95 % interval of a binomial proportion.
fn wilson(pass: u64, n: u64) -> (f64, f64) {
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let (z, n, p) = (1.96f64, n as f64, pass as f64 / n as f64);
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_of_a_known_sample() {
        let names = vec!["a".to_string()];
        let mut c = Collector::new(&names, Some(Spec::parse("a in [10,89]", &names).unwrap()));
        for i in 0..100 {
            c.add_outcome(Ok(&[i as f64]));
        }
        c.add_outcome(Err("event_storm"));
        let s = c.summary();
        assert_eq!((s.runs, s.ok), (101, 100));
        assert_eq!(s.failures["event_storm"], 1);
        let m = &s.metrics[0];
        assert_eq!(m.mean, 49.5);
        assert!((m.sd - 29.011_491_975_882_016).abs() < 1e-12);
        assert_eq!(m.percentiles[2].value, 49.5);
        assert!((m.percentiles[1].value - 4.95).abs() < 1e-12);
        // The 95 % interval of the median of 100 values spans ranks 40-60.
        assert_eq!((m.percentiles[2].lo, m.percentiles[2].hi), (39.0, 59.0));
        let y = s.yield_.unwrap();
        assert_eq!((y.pass, y.n), (80, 101));
        assert!(y.lo < y.fraction && y.fraction < y.hi);
        assert_eq!(s.convergence.last().unwrap().n, 100);
        for bad in ["a in [2,1]", "b in [1,2]", "a [1,2]", "a in 1,2"] {
            assert!(Spec::parse(bad, &names).is_err(), "{bad}");
        }
    }

    /// A collector of each retention fed the same runs.
    fn both(names: &[String], runs: &[Result<Vec<f64>, &str>]) -> (StudySummary, StudySummary) {
        let spec = || Some(Spec::parse("a in [0,1]", names).unwrap());
        let mut values = Collector::keeping(names, spec(), Retention::Values);
        let mut moments = Collector::keeping(names, spec(), Retention::Moments);
        for r in runs {
            let outcome = r.as_ref().map(|v| v.as_slice()).map_err(|k| *k);
            values.add_outcome(outcome);
            moments.add_outcome(outcome);
        }
        (values.summary(), moments.summary())
    }

    #[test]
    fn keeping_moments_only_gives_the_same_numbers_without_percentiles() {
        let names = vec!["a".to_string(), "b".to_string()];
        // Uneven values, a NaN KPI, a failed run, signed zeros at the extremes.
        let mut runs: Vec<Result<Vec<f64>, &str>> = (0..2500)
            .map(|i| {
                let x = ((i * 7919) % 1000) as f64 / 997.0;
                Ok(vec![x, if i % 10 == 3 { f64::NAN } else { 1.0 / (1.0 + x) }])
            })
            .collect();
        runs.push(Err("event_storm"));
        runs.push(Ok(vec![-0.0, 0.0]));
        let (v, m) = both(&names, &runs);
        assert_eq!(v.retention, Retention::Values);
        assert_eq!(m.retention, Retention::Moments);
        assert_eq!((m.runs, m.ok, &m.failures), (v.runs, v.ok, &v.failures));
        assert_eq!((m.runs, m.ok), (2502, 2501));
        assert_eq!(m.yield_, v.yield_);
        for (a, b) in v.metrics.iter().zip(&m.metrics) {
            assert_eq!(a.percentiles.len(), 5);
            assert!(b.percentiles.is_empty(), "{}", b.name);
            let same = |x: f64, y: f64| x.to_bits() == y.to_bits();
            assert!(same(a.mean, b.mean) && same(a.sd, b.sd), "{}", a.name);
            assert!(same(a.min, b.min) && same(a.max, b.max), "{}", a.name);
            assert_eq!((a.n, a.nan), (b.n, b.nan));
        }
        assert_eq!(m.metrics[1].nan, 250);
        assert!(m.metrics[0].min.is_sign_negative() && m.metrics[0].min == 0.0);
        assert!(v.convergence.len() > 1 && m.convergence.is_empty());
    }

    #[test]
    fn the_running_moments_are_as_exact_as_two_passes() {
        // Far from zero and first value an outlier: a naive Σx² − (Σx)²/n would lose every digit.
        let names = vec!["a".to_string()];
        let xs: Vec<f64> = std::iter::once(1e9 + 40.0)
            .chain((0..1000).map(|i| 1e9 + (i % 7) as f64))
            .collect();
        let runs: Vec<Result<Vec<f64>, &str>> = xs.iter().map(|&x| Ok(vec![x])).collect();
        let (_, m) = both(&names, &runs);
        let n = xs.len() as f64;
        let mean = xs.iter().map(|x| x - 1e9).sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - 1e9 - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let got = &m.metrics[0];
        assert!(
            (got.mean - (1e9 + mean)).abs() <= 1e9 * f64::EPSILON,
            "{} {}",
            got.mean,
            1e9 + mean
        );
        assert!(
            (got.sd - var.sqrt()).abs() < 1e-12 * var.sqrt(),
            "{} {}",
            got.sd,
            var.sqrt()
        );
        assert!((got.min, got.max) == (1e9, 1e9 + 40.0));
    }
}

/// A sweep's sensitivity of one KPI to its one parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Slope {
    /// The KPI.
    pub metric: String,
    /// The least-squares slope over the runs that gave a finite value (KPI unit per parameter
    /// unit); NaN with fewer than two.
    pub slope: f64,
}

/// The slopes of a one-parameter sweep: `x` the swept values, `kpis[k]` the values of
/// `study.metrics[k]` (NaN where a run failed), one slope per KPI whose key says a slope means
/// something ([`crate::metrics::keys::Key::slope`]: not a count, a flag, a closure error or a
/// settling time). None for a grid of several parameters or a Monte Carlo study.
pub fn sweep_slopes(study: &super::Study, x: &[f64], kpis: &[Vec<f64>]) -> Vec<Slope> {
    if !matches!(study.design, super::Design::Sweep(_)) || study.design.params().len() != 1 {
        return Vec::new();
    }
    study
        .metrics
        .iter()
        .zip(kpis)
        .filter(|(m, _)| study.scenario.has_slope(m))
        .map(|(m, y)| Slope {
            metric: m.clone(),
            slope: least_squares_slope(x, y),
        })
        .collect()
}

/// Least-squares slope of `y` on `x` over the finite pairs; NaN with fewer than two.
pub fn least_squares_slope(x: &[f64], y: &[f64]) -> f64 {
    let pts: Vec<(f64, f64)> = x
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .collect();
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return f64::NAN;
    }
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

#[cfg(test)]
mod slope_tests {
    use super::*;

    #[test]
    fn slope_of_a_line_and_its_gaps() {
        assert_eq!(least_squares_slope(&[0.0, 1.0, 2.0], &[1.0, 3.0, 5.0]), 2.0);
        // A failed run (NaN) is left out, not counted as zero.
        assert_eq!(least_squares_slope(&[0.0, 1.0, 2.0], &[1.0, f64::NAN, 5.0]), 2.0);
        assert_eq!(least_squares_slope(&[0.0, 1.0], &[-1.0, -3.0]), -2.0);
        assert!(least_squares_slope(&[1.0], &[1.0]).is_nan());
    }
}

/// A histogram of the finite `values`: `(bin centre, count)` over `bins` equal bins spanning
/// their range (one bin if they are all equal); the square-root rule, 10 to 60 bins, when
/// `bins` is `None`.
pub fn histogram(values: &[f64], bins: Option<usize>) -> Vec<(f64, u64)> {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let (lo, hi) = finite
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    if finite.is_empty() {
        return Vec::new();
    }
    if hi <= lo {
        return vec![(lo, finite.len() as u64)];
    }
    let n = bins
        .unwrap_or_else(|| ((finite.len() as f64).sqrt().round() as usize).clamp(10, 60))
        .max(1);
    let width = (hi - lo) / n as f64;
    let mut counts = vec![0u64; n];
    for v in finite {
        counts[(((v - lo) / width) as usize).min(n - 1)] += 1;
    }
    counts
        .into_iter()
        .enumerate()
        .map(|(i, c)| (lo + (i as f64 + 0.5) * width, c))
        .collect()
}

#[cfg(test)]
mod histogram_tests {
    use super::*;

    #[test]
    fn bins_count_every_finite_value_once() {
        let v: Vec<f64> = (0..100).map(f64::from).chain([f64::NAN]).collect();
        let h = histogram(&v, Some(10));
        assert_eq!(h.len(), 10);
        assert_eq!(h.iter().map(|b| b.1).sum::<u64>(), 100);
        assert!(h.iter().all(|b| b.1 == 10), "{h:?}");
        assert!((h[0].0 - 4.95).abs() < 1e-12);
        assert_eq!(histogram(&[2.0, 2.0], None), vec![(2.0, 2)]);
        assert!(histogram(&[f64::NAN], None).is_empty());
        // The square-root rule: 400 values, 20 bins.
        let w: Vec<f64> = (0..400).map(|i| f64::from(i) * 0.5).collect();
        assert_eq!(histogram(&w, None).len(), 20);
    }
}
