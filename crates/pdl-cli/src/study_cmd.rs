//! `pdl sweep` and `pdl mc`: parameter sweeps and Monte Carlo tolerance studies.
//!
//! Both stream one CSV row per run to `--out` as chunks finish (so nothing is lost on Ctrl-C or
//! a crash), keep the study's definition beside it (`FILE.study.toml`), and continue an
//! interrupted study with `--resume`, checking the file first. Exit status: 0 every run
//! succeeded, 1 some runs failed (recorded, counted), 2 bad input (nothing written), 130
//! interrupted (what was done is kept).

use std::fs::File;
use std::io::Write;
use std::path::PathBuf;

use clap::{Args, ValueEnum};

use crate::progress::{ProgressMode, Reporter};
use pdl_core::batch::design::{
    Axis, DEFAULT_STEPS, Grid, MonteCarlo, TOLERANCE_CONVENTION, Tolerance, around, parse_value, spaced,
};
use pdl_core::batch::summary::{Collector, Retention, Slope, Spec, StudySummary, sweep_slopes};
use pdl_core::batch::{Completion, Design, RunRecord, Sampling, Study, StudyScenario, execute, robustness, table};
use pdl_core::params::paths;
use serde_json::{Value, json};

use crate::{CliError, flag_error};

/// Summary format on stdout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StudyFormat {
    /// Markdown tables.
    Table,
    /// One JSON object.
    Json,
}

/// Flags shared by `sweep` and `mc`.
#[derive(Debug, Args)]
pub struct CommonArgs {
    /// What each run simulates: valve (the parameters' inputs; default), fig7 (= fig7-3.5),
    /// fig7-1.5|2.5|3.5|4.5, fig9-130|150|170|190, mild, medium, dynamic, table3 (one unit
    /// braked in all three by PWM and PDL, the ECU nominal and end-of-line calibrated), or a
    /// pedal file FILE.csv (`t_s,pm_mpa`).
    #[arg(long, default_value = "valve")]
    scenario: String,
    /// KPIs to report, comma separated (default: the scenario's main ones).
    #[arg(long, value_delimiter = ',')]
    metric: Vec<String>,
    #[command(flatten)]
    model: crate::ParamArgs,
    #[command(flatten)]
    run: RunArgs,
    /// Summary format on stdout.
    #[arg(long, value_enum, default_value_t = StudyFormat::Table)]
    summary: StudyFormat,
    /// Draw the study as a PNG: a sweep's KPIs against its parameter (a heat map for two), a
    /// Monte Carlo study's histograms with P5 / P50 / P95 and the --spec limits.
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
}

/// Where a study's rows go and how it runs: flags of `sweep`, `mc` and `compare --tolerances`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Stream one row per run to this file: CSV (`pd.read_csv`), or Parquet (`pd.read_parquet`;
    /// rows stream to `FILE.parquet.partial.csv` until the study is done).
    #[arg(long, value_name = "FILE.csv|FILE.parquet")]
    out: Option<PathBuf>,
    /// Continue the interrupted study in `--out` (checked against this study first).
    #[arg(long, requires = "out")]
    resume: bool,
    /// Overwrite an existing `--out` and start over.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Worker threads (default: all cores; at most 4 per core). Results are identical for any value.
    #[arg(long, allow_hyphen_values = true)]
    jobs: Option<u64>,
    /// Progress on stderr.
    #[arg(long, value_enum, default_value_t = ProgressMode::Auto)]
    progress: ProgressMode,
    /// Largest summary held in memory (bytes; 8 per run and KPI, for exact percentiles); a
    /// larger study is refused before it starts [default: 8 GiB].
    #[arg(long, value_name = "BYTES", default_value_t = pdl_core::limits::MAX_SUMMARY_BYTES)]
    max_summary_bytes: u64,
    /// Keep no KPI value in memory, so memory stays flat however many runs: the summary gives
    /// counts, mean, sd, min, max and the --spec yield, no percentiles (--out has every run).
    #[arg(long, conflicts_with = "max_summary_bytes")]
    no_percentiles: bool,
}

impl RunArgs {
    /// The flags a user gave that only a study uses (for a command that runs one only on request).
    pub fn given(&self) -> Option<&'static str> {
        if self.out.is_some() {
            Some("--out")
        } else if self.jobs.is_some() {
            Some("--jobs")
        } else {
            None
        }
    }
}

/// A Monte Carlo design: flags of `mc` and `compare --tolerances`.
#[derive(Debug, Args)]
pub struct McDesignArgs {
    /// Number of runs [default: 1000 for `mc`, 200 units for `compare`].
    #[arg(long, allow_hyphen_values = true)]
    samples: Option<u64>,
    /// A tolerance `PATH=DIST:TOL`: DIST one of unif, norm, truncnorm, lognorm, triang; TOL
    /// relative (`5%`) or absolute with a unit (`±0.05mm`); ±TOL is 3σ for norm. Repeatable.
    #[arg(long)]
    tol: Vec<String>,
    /// A TOML file of tolerances: `[tolerances]` then `"valve.ks" = "norm:10%"` lines.
    #[arg(long, value_name = "FILE.toml")]
    tolerances: Option<PathBuf>,
    /// Seed: run i draws from ChaCha8 stream i of it.
    #[arg(long, default_value_t = 1, allow_hyphen_values = true)]
    seed: u64,
    /// How the samples fill the tolerance space.
    #[arg(long, default_value = "random", value_parser = ["random", "lhs", "sobol"])]
    sampling: String,
}

impl McDesignArgs {
    /// Whether any tolerance was given.
    pub fn any(&self) -> bool {
        !self.tol.is_empty() || self.tolerances.is_some()
    }

    /// `--samples`, if it was given.
    pub fn samples_given(&self) -> Option<&'static str> {
        self.samples.map(|_| "--samples")
    }

    /// The design over `nominal`, `default_samples` runs unless `--samples` says.
    fn design(&self, nominal: &pdl_core::Params, default_samples: u64) -> Result<Design, CliError> {
        let mut tolerances = Vec::new();
        if let Some(path) = &self.tolerances {
            let source = format!("--tolerances {}", path.display());
            let text = pdl_core::limits::read_input(path, &source).map_err(input)?;
            tolerances = Tolerance::parse_file(&text, &source, nominal).map_err(input)?;
        }
        for t in &self.tol {
            tolerances.push(Tolerance::parse(t, nominal).map_err(|e| flag_error(e, "--tol"))?);
        }
        if tolerances.is_empty() {
            return Err(CliError::Input(
                "no tolerances: give --tol PATH=DIST:TOL or --tolerances FILE.toml".into(),
            ));
        }
        let sampling = Sampling::from_name(&self.sampling).map_err(input)?;
        Ok(Design::MonteCarlo(MonteCarlo {
            tolerances,
            samples: self.samples.unwrap_or(default_samples),
            seed: self.seed,
            sampling,
        }))
    }
}

/// Flags of `pdl sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Parameter to sweep, by dotted path or unique suffix (`ks`, `valve.ks`, `vehicle.mass`).
    /// Alone: ±20 % about its nominal value in 11 points. `NAME=a,b,c` gives values,
    /// `NAME=FROM:TO:STEPS` a linear range (`…:log` logarithmic); values in SI or with a unit
    /// (`x0=3mm:3.2mm:5`). Repeat for a full grid (the last varies fastest).
    #[arg(long, required = true)]
    param: Vec<String>,
    /// Values of the (single) `--param`, comma separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, conflicts_with_all = ["from", "to", "steps"])]
    values: Vec<String>,
    /// Start of the range of the (single) `--param`.
    #[arg(long, allow_hyphen_values = true, requires = "to")]
    from: Option<String>,
    /// End of the range.
    #[arg(long, allow_hyphen_values = true, requires = "from")]
    to: Option<String>,
    /// Points in the range (default 11).
    #[arg(long, allow_hyphen_values = true)]
    steps: Option<usize>,
    /// Space the range logarithmically.
    #[arg(long)]
    log: bool,
    #[command(flatten)]
    common: CommonArgs,
}

/// Flags of `pdl mc`.
#[derive(Debug, Args)]
pub struct McArgs {
    #[command(flatten)]
    design: McDesignArgs,
    /// Yield spec: `"METRIC in [LO,HI]"`, e.g. `"dp_final_mpa in [1.1,1.3]"`.
    #[arg(long)]
    spec: Option<String>,
    #[command(flatten)]
    common: CommonArgs,
}

fn input(e: impl std::fmt::Display) -> CliError {
    CliError::Input(e.to_string())
}

/// A study that cannot be made: an unknown `--metric` names its flag.
fn study_error(e: pdl_core::ParamError) -> CliError {
    match e {
        pdl_core::ParamError::Invalid { ref path, .. } if path == "metric" => flag_error(e, "--metric"),
        other => input(other),
    }
}

fn scenario_of(name: &str) -> Result<StudyScenario, CliError> {
    StudyScenario::from_name(name).map_err(|e| flag_error(e, "--scenario"))
}

/// Parse one `--param` into an axis; a lone name takes `--values` / `--from --to` / `--steps`
/// / `--log` when it is the only axis ([`Axis::parse`] otherwise).
fn axis(spec: &str, single: Option<&SweepArgs>, nominal: &pdl_core::Params) -> Result<Axis, CliError> {
    let Some(a) = single.filter(|_| !spec.contains('=')) else {
        if let Some(a) = single
            && (!a.values.is_empty() || a.from.is_some() || a.steps.is_some() || a.log)
        {
            return Err(CliError::Input(format!(
                "--param {}: gives its values after `=`, so --values/--from/--to/--steps/--log would be ignored; use one or the other",
                pdl_core::limits::echo(spec)
            )));
        }
        return Axis::parse(spec, nominal).map_err(|e| match e {
            pdl_core::ParamError::Invalid { ref path, .. } if path == "parameter" => flag_error(e, "--param"),
            other => CliError::Input(format!("--param {other}")),
        });
    };
    let param = paths::resolve(spec.trim()).map_err(|e| flag_error(e, "--param"))?;
    let field = format!("--param {}", param.path);
    let value = |t: &str| parse_value(t, param, &field).map_err(input);
    let values = if !a.values.is_empty() {
        a.values.iter().map(|v| value(v)).collect::<Result<_, _>>()?
    } else if let (Some(from), Some(to)) = (&a.from, &a.to) {
        spaced(
            &field,
            value(from)?,
            value(to)?,
            a.steps.unwrap_or(DEFAULT_STEPS),
            a.log,
        )
        .map_err(input)?
    } else {
        let n = param.get(nominal).map_err(input)?;
        around(&field, n, a.steps.unwrap_or(DEFAULT_STEPS), a.log).map_err(input)?
    };
    Ok(Axis { param, values })
}

/// Run `pdl sweep`.
pub fn sweep(args: &SweepArgs) -> Result<(), CliError> {
    let c = &args.common;
    let base = c.model.load()?;
    let scenario = scenario_of(&c.scenario)?;
    let nominal = scenario.prepare(&base);
    let several = args.param.len() > 1;
    if several && (!args.values.is_empty() || args.from.is_some() || args.log || args.steps.is_some()) {
        return Err(CliError::Input(
            "--values/--from/--to/--steps/--log apply to a single --param; with several, write NAME=VALUES".into(),
        ));
    }
    let axes = args
        .param
        .iter()
        .map(|p| axis(p, if several { None } else { Some(args) }, &nominal))
        .collect::<Result<Vec<_>, _>>()?;
    let study = Study::new(&base, scenario, Design::Sweep(Grid { axes }), c.metric.clone()).map_err(study_error)?;
    run_study(&study, &c.run, c.plot.as_deref(), c.summary, None)
}

/// Run `pdl mc`.
pub fn monte_carlo(args: &McArgs) -> Result<(), CliError> {
    let c = &args.common;
    let base = c.model.load()?;
    let scenario = scenario_of(&c.scenario)?;
    let design = args.design.design(&scenario.prepare(&base), 1000)?;
    let study = Study::new(&base, scenario, design, c.metric.clone()).map_err(study_error)?;
    let spec = args
        .spec
        .as_deref()
        .map(|s| Spec::parse(s, &study.metrics))
        .transpose()
        .map_err(|e| flag_error(e, "--spec"))?;
    run_study(&study, &c.run, c.plot.as_deref(), c.summary, spec)
}

/// Run `pdl compare --tolerances`: Table 3 over `design`'s units (docs/model.md §10.6).
pub fn robustness(
    base: &pdl_core::Params,
    design: &McDesignArgs,
    run: &RunArgs,
    format: StudyFormat,
) -> Result<(), CliError> {
    let scenario = StudyScenario::Table3;
    let design = design.design(&scenario.prepare(base), 200)?;
    let study = Study::new(base, scenario, design, Vec::new()).map_err(study_error)?;
    run_study(&study, run, None, format, None)
}

/// The results file of a study: its sidecar, and the writer positioned after the done runs.
struct Output {
    file: File,
    path: PathBuf,
    start: u64,
}

/// Open `--out` for this study: fresh (refusing to clobber without `--force`) or resumed.
fn open_output(study: &Study, c: &RunArgs, collector: &mut Collector) -> Result<Option<Output>, CliError> {
    let Some(out) = &c.out else { return Ok(None) };
    let bad = |why: String| CliError::Input(format!("--out {}: {why}", out.display()));
    if !matches!(out.extension().and_then(|e| e.to_str()), Some("csv" | "parquet")) {
        return Err(bad("must end in .csv or .parquet".into()));
    }
    crate::atomic_file::check_target(out, "--out")?;
    let path = table::rows_path(out);
    let side = table::definition_path(out);
    if table::is_parquet(out) && out.exists() && !c.force {
        return Err(bad(if c.resume && !path.exists() {
            "is complete; nothing to resume (--force starts over)".into()
        } else {
            "exists; pass --force to start over".into()
        }));
    }
    if c.resume && path.exists() {
        let on_disk = std::fs::read_to_string(&side).map_err(|e| {
            bad(format!(
                "cannot resume: {} is missing or unreadable ({e})",
                side.display()
            ))
        })?;
        table::check_definition(&on_disk, study)
            .map_err(|diff| bad(format!("cannot resume: a different study ({diff})")))?;
        let (file, existing) = table::resume(study, &path, &mut |o| collector.add_outcome(o))
            .map_err(|e| bad(format!("cannot resume: {e}")))?;
        if existing.torn {
            errln!("note: dropped a torn last line of {}", path.display());
        }
        errln!("resuming at run {} of {}", existing.rows, study.len());
        return Ok(Some(Output {
            file,
            path,
            start: existing.rows,
        }));
    }
    if path.exists() && !c.force && !c.resume {
        return Err(bad(format!(
            "{} exists; pass --resume to continue that study or --force to start over",
            if path == *out {
                "it".to_string()
            } else {
                path.display().to_string()
            }
        )));
    }
    // The definition first, whole (temporary file renamed), then the table's header.
    let mut def = crate::atomic_file::AtomicFile::create(&side)?;
    def.writer()
        .write_all(table::fingerprint(study).as_bytes())
        .map_err(|e| bad(e.to_string()))?;
    def.commit()?;
    let file = table::start(study, &path).map_err(|e| bad(e.to_string()))?;
    Ok(Some(Output { file, path, start: 0 }))
}

/// Rows of a sweep kept for the printed table (a larger grid is summarised only).
const SWEEP_TABLE_ROWS: u64 = 1000;

fn run_study(
    study: &Study,
    c: &RunArgs,
    plot: Option<&std::path::Path>,
    format: StudyFormat,
    spec: Option<Spec>,
) -> Result<(), CliError> {
    let jobs = pdl_core::limits::check_jobs("--jobs", c.jobs).map_err(input)?;
    let retention = if c.no_percentiles {
        Retention::Moments
    } else {
        Retention::Values
    };
    match retention {
        Retention::Values => pdl_core::limits::check_summary(
            study.len(),
            study.metrics.len(),
            c.max_summary_bytes,
            "fewer runs or --metric, --max-summary-bytes, or --no-percentiles",
        )
        .map_err(input)?,
        Retention::Moments if study.scenario == StudyScenario::Table3 => {
            return Err(CliError::Input(
                "--no-percentiles: the table3 robustness table is made of percentiles (P5 / P50 / P95); leave it out"
                    .into(),
            ));
        }
        Retention::Moments if plot.is_some() && !matches!(study.design, Design::Sweep(_)) => {
            return Err(CliError::Input(
                "--no-percentiles: --plot draws histograms of every run's KPIs, which it does not keep; leave out one of the two".into(),
            ));
        }
        Retention::Moments => {}
    }
    if let Some(p) = plot {
        crate::study_plot::check(study, p, c.resume)?;
    }
    let mut collector = Collector::keeping(&study.metrics, spec, retention);
    let mut output = open_output(study, c, &mut collector)?;
    let start = output.as_ref().map_or(0, |o| o.start);
    let stop = crate::signals::stop_flag();
    let reporter = Reporter::new(c.progress, study.len(), start, "runs");
    let is_sweep = matches!(study.design, Design::Sweep(_));
    let plot_sweep = is_sweep && plot.is_some();
    let keep = is_sweep && (study.len() <= SWEEP_TABLE_ROWS || plot_sweep);
    let mut kept: Vec<RunRecord> = Vec::new();
    let mut text = String::new();
    let mut sink = |records: &[RunRecord]| -> Result<(), CliError> {
        for r in records {
            collector.add(r);
        }
        if let Some(out) = &mut output {
            text.clear();
            table::format_rows(study, records, &mut text);
            // An output that cannot take the rows (a full disk) is the environment's fault, not
            // a run's: exit 2, with what was kept and how to go on.
            table::append(&mut out.file, &text).map_err(|e| {
                CliError::Input(format!(
                    "--out {}: write failed ({e}); runs before this chunk are kept, continue with --resume",
                    out.path.display()
                ))
            })?;
        }
        if keep {
            kept.extend_from_slice(records);
        }
        Ok(())
    };
    let completion = execute(study, start..study.len(), jobs, stop, &mut sink, &mut |p| {
        reporter.update(&p)
    })?;
    reporter.finish();
    let summary = collector.summary();
    let table_rows = if kept.len() as u64 <= SWEEP_TABLE_ROWS {
        &kept[..]
    } else {
        &[]
    };
    if study.scenario == StudyScenario::Table3 && matches!(completion, Completion::Finished) {
        // The nominal unit beside the spread: one more unit, as the table's reference.
        let nominal = study.scenario.run(&study.nominal, &study.metrics).ok();
        print_robustness(study, &summary, nominal.as_deref(), format);
    } else {
        print_summary(study, &summary, table_rows, format);
    }
    if let (Some(path), Completion::Finished) = (plot, &completion) {
        if is_sweep {
            crate::study_plot::sweep(study, &kept, path)?;
        } else {
            crate::study_plot::monte_carlo(study, &collector, &summary, path)?;
        }
    }
    if let Completion::Cancelled { next } = completion {
        return Err(CliError::Interrupted(format!(
            "stopped by {} after {next} of {} runs{}",
            crate::signals::received().map_or("a signal", crate::signals::name),
            study.len(),
            c.out.as_ref().map_or(String::new(), |p| format!(
                "; {} keeps them, continue with --resume",
                p.display()
            ))
        )));
    }
    if let (Some(out), Some(o)) = (&c.out, &output) {
        if table::is_parquet(out) {
            // The journal stays until the Parquet file is whole: a failure here (a full disk)
            // loses nothing, and --resume finds every run done and only converts.
            crate::parquet_out::convert(study, &o.path, out).map_err(|e| {
                CliError::Input(format!(
                    "{e}; every run is kept in {}: free space and run the same command with --resume to write {}",
                    o.path.display(),
                    out.display()
                ))
            })?;
            std::fs::remove_file(&o.path).map_err(|e| {
                CliError::Simulation(format!("--out {}: cannot remove the journal ({e})", o.path.display()))
            })?;
        }
    }
    let failed: u64 = summary.failures.values().sum();
    if failed > 0 {
        let kinds: Vec<String> = summary.failures.iter().map(|(k, n)| format!("{n} {k}")).collect();
        return Err(CliError::Simulation(format!(
            "{failed} of {} runs failed ({})",
            summary.runs,
            kinds.join(", ")
        )));
    }
    Ok(())
}

impl From<pdl_core::batch::ThreadsError> for CliError {
    fn from(e: pdl_core::batch::ThreadsError) -> Self {
        CliError::Simulation(e.to_string())
    }
}

fn fmt(x: f64) -> String {
    if x.is_nan() {
        "—".into()
    } else if x == 0.0 || (1e-3..1e5).contains(&x.abs()) {
        format!("{:.6}", x)
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    } else {
        format!("{x:.4e}")
    }
}

/// The first lines of a study's table: what was simulated, how many `noun` ran and failed.
fn print_heading(study: &Study, s: &StudySummary, noun: &str) {
    outln!(
        "scenario {} ({}), {} {noun}: {} ok, {} failed",
        study.scenario.name(),
        study.scenario.describe(&study.nominal),
        s.runs,
        s.ok,
        s.runs - s.ok
    );
    for (kind, n) in &s.failures {
        outln!("  failed: {n} {kind}");
    }
}

fn print_summary(study: &Study, s: &StudySummary, kept: &[RunRecord], format: StudyFormat) {
    let params = study.design.params();
    let sweep_slopes: Vec<Slope> = if params.len() == 1 && !kept.is_empty() {
        let x: Vec<f64> = kept.iter().map(|r| r.inputs[0]).collect();
        let kpis: Vec<Vec<f64>> = (0..study.metrics.len())
            .map(|k| {
                kept.iter()
                    .map(|r| r.outcome.as_ref().map_or(f64::NAN, |v| v[k]))
                    .collect()
            })
            .collect();
        sweep_slopes(study, &x, &kpis)
    } else {
        Vec::new()
    };
    match format {
        StudyFormat::Json => outln!("{}", summary_json(study, s, kept, &sweep_slopes)),
        StudyFormat::Table => {
            print_heading(study, s, "runs");
            if !kept.is_empty() {
                let head: Vec<String> = params
                    .iter()
                    .map(|p| format!("{} ({})", p.path, p.unit))
                    .chain(study.metrics.iter().cloned())
                    .collect();
                outln!("\n| {} |", head.join(" | "));
                outln!("|{}", "---|".repeat(head.len()));
                for r in kept {
                    let mut cells: Vec<String> = r.inputs.iter().map(|&v| fmt(v)).collect();
                    match &r.outcome {
                        Ok(v) => cells.extend(v.iter().map(|&x| fmt(x))),
                        Err(f) => cells.extend(std::iter::repeat_n(format!("failed: {}", f.kind), study.metrics.len())),
                    }
                    outln!("| {} |", cells.join(" | "));
                }
                for Slope { metric, slope } in &sweep_slopes {
                    outln!(
                        "slope d({metric})/d({}) = {} per {}",
                        params[0].path,
                        fmt(*slope),
                        params[0].unit
                    );
                }
            }
            if let Design::MonteCarlo(mc) = &study.design {
                outln!(
                    "\nsampling {}, seed {} (run i draws from ChaCha8 stream i)",
                    mc.sampling.name(),
                    mc.seed
                );
                outln!(
                    "tolerances: {}",
                    mc.tolerances
                        .iter()
                        .map(|t| format!("{}={}", t.param.path, t.spec))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
                outln!("convention: {TOLERANCE_CONVENTION}");
            }
            // A sweep's table above already lists every run; otherwise the study's distribution.
            let distribution = !matches!(study.design, Design::Sweep(_)) || kept.is_empty();
            if distribution && s.retention == Retention::Moments {
                outln!("\n| metric | n | mean | sd | min | max |");
                outln!("|---|---|---|---|---|---|");
                for m in &s.metrics {
                    outln!(
                        "| {} | {} | {} | {} | {} | {} |",
                        m.name,
                        m.n,
                        fmt(m.mean),
                        fmt(m.sd),
                        fmt(m.min),
                        fmt(m.max)
                    );
                }
                outln!("\npercentiles: not kept (--no-percentiles; --out keeps every run's KPIs)");
            } else if distribution {
                outln!("\n| metric | n | mean | sd | P1 | P5 | P50 | P95 | P99 | min | max |");
                outln!("|---|---|---|---|---|---|---|---|---|---|---|");
                for m in &s.metrics {
                    let p: Vec<String> = m.percentiles.iter().map(|p| fmt(p.value)).collect();
                    outln!(
                        "| {} | {} | {} | {} | {} | {} | {} |",
                        m.name,
                        m.n,
                        fmt(m.mean),
                        fmt(m.sd),
                        p.join(" | "),
                        fmt(m.min),
                        fmt(m.max)
                    );
                }
                outln!("\n95 % confidence of the percentiles (order statistics):");
                for m in &s.metrics {
                    let p: Vec<String> = m
                        .percentiles
                        .iter()
                        .map(|p| format!("P{}: [{}, {}]", (p.q * 100.0).round(), fmt(p.lo), fmt(p.hi)))
                        .collect();
                    outln!("  {}: {}", m.name, p.join("  "));
                }
                if s.convergence.len() > 1 {
                    outln!("\nconvergence with N (P5 / P50 / P95):");
                    for row in &s.convergence {
                        let cells: Vec<String> = row
                            .metrics
                            .iter()
                            .map(|(n, a, b, c)| format!("{n} {} / {} / {}", fmt(*a), fmt(*b), fmt(*c)))
                            .collect();
                        outln!("  N = {:>8}: {}", row.n, cells.join("; "));
                    }
                }
            }
            if let Some(y) = &s.yield_ {
                outln!(
                    "\nyield {} in [{}, {}]: {} of {} = {:.2} % (95 %: {:.2}-{:.2} %)",
                    y.spec.metric,
                    fmt(y.spec.lo),
                    fmt(y.spec.hi),
                    y.pass,
                    y.n,
                    100.0 * y.fraction,
                    100.0 * y.lo,
                    100.0 * y.hi
                );
            }
        }
    }
}

/// The robustness table of a `table3` study (docs/model.md §10.6): per scenario and arm, the
/// nominal unit's RMSE and mean deceleration beside their P5 / P50 / P95 over the units.
fn print_robustness(study: &Study, s: &StudySummary, nominal: Option<&[f64]>, format: StudyFormat) {
    let rows = robustness::table(s);
    let at = |name: String| -> f64 {
        nominal
            .and_then(|v| study.metrics.iter().position(|m| *m == name).map(|k| v[k]))
            .unwrap_or(f64::NAN)
    };
    let name = |r: &robustness::Row, kpi: &str| format!("{}_{}_{kpi}", r.scenario.name(), r.arm.name);
    let ecu = |r: &robustness::Row| if r.arm.calibrated { "end-of-line" } else { "nominal" };
    match format {
        StudyFormat::Json => {
            let mut out = summary_json(study, s, &[], &[]);
            out["robustness"] = rows
                .iter()
                .map(|r| {
                    let q = |nom: f64, p: [f64; 3]| json!({"nominal": num(nom), "p5": num(p[0]), "p50": num(p[1]), "p95": num(p[2])});
                    json!({
                        "scenario": r.scenario.name(),
                        "controller": r.arm.controller.name(),
                        "ecu": ecu(r),
                        "units": r.n,
                        "rmse_mpa": q(at(name(r, "rmse_mpa")), r.rmse_mpa),
                        "mean_decel_mps2": q(at(name(r, "mean_decel_mps2")), r.mean_decel_mps2),
                    })
                })
                .collect();
            outln!("{out}");
        }
        StudyFormat::Table => {
            print_heading(study, s, "units");
            if let Design::MonteCarlo(mc) = &study.design {
                outln!(
                    "tolerances: {}; sampling {}, seed {}",
                    mc.tolerances
                        .iter()
                        .map(|t| format!("{}={}", t.param.path, t.spec))
                        .collect::<Vec<_>>()
                        .join(", "),
                    mc.sampling.name(),
                    mc.seed
                );
            }
            outln!(
                "\n| scenario | controller | ECU | RMSE nominal unit (MPa) | P5 | P50 | P95 | mean decel nominal unit (m/s²) | P5 | P50 | P95 |"
            );
            outln!("|---|---|---|---|---|---|---|---|---|---|---|");
            for r in &rows {
                let e = |x: f64| if x.is_nan() { "—".into() } else { format!("{x:.3e}") };
                let d = |x: f64| if x.is_nan() { "—".into() } else { format!("{x:.3}") };
                outln!(
                    "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    r.scenario.name(),
                    r.arm.controller.name().to_uppercase(),
                    ecu(r),
                    e(at(name(r, "rmse_mpa"))),
                    e(r.rmse_mpa[0]),
                    e(r.rmse_mpa[1]),
                    e(r.rmse_mpa[2]),
                    d(at(name(r, "mean_decel_mps2"))),
                    d(r.mean_decel_mps2[0]),
                    d(r.mean_decel_mps2[1]),
                    d(r.mean_decel_mps2[2]),
                );
            }
            let eol: Vec<String> = s
                .metrics
                .iter()
                .filter(|m| m.name.starts_with("eol_"))
                .map(|m| {
                    let p: Vec<String> = m
                        .percentiles
                        .iter()
                        .filter(|p| [0.05, 0.5, 0.95].contains(&p.q))
                        .map(|p| fmt(p.value))
                        .collect();
                    format!("{} {}", m.name, p.join(" / "))
                })
                .collect();
            if !eol.is_empty() {
                outln!("\nend-of-line fit over the units (P5 / P50 / P95): {}", eol.join("; "));
            }
            outln!("every unit's KPIs: --out FILE.csv, or --json");
        }
    }
}

fn num(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

fn summary_json(study: &Study, s: &StudySummary, kept: &[RunRecord], slopes: &[Slope]) -> Value {
    let metrics: Vec<Value> = s
        .metrics
        .iter()
        .map(|m| {
            let mut o = json!({"name": m.name, "n": m.n, "nan": m.nan, "mean": num(m.mean), "sd": num(m.sd), "min": num(m.min), "max": num(m.max)});
            for p in &m.percentiles {
                let key = format!("p{}", (p.q * 100.0).round());
                o[&key] = num(p.value);
                o[format!("{key}_ci")] = json!([num(p.lo), num(p.hi)]);
            }
            o
        })
        .collect();
    let mut out = json!({
        "scenario": study.scenario.name(),
        "runs": s.runs,
        "ok": s.ok,
        "failures": s.failures,
        "metrics": metrics,
        "percentiles_kept": s.retention == Retention::Values,
    });
    if let Design::MonteCarlo(mc) = &study.design {
        out["sampling"] = json!(mc.sampling.name());
        out["seed"] = json!(mc.seed);
        out["tolerances"] = mc
            .tolerances
            .iter()
            .map(|t| json!({"param": t.param.path, "spec": t.spec, "sd": t.dist.sd()}))
            .collect();
        out["convention"] = json!(TOLERANCE_CONVENTION);
        out["convergence"] = s
            .convergence
            .iter()
            .map(|r| {
                let mut o = json!({"n": r.n});
                for (name, a, b, c) in &r.metrics {
                    o[name] = json!({"p5": num(*a), "p50": num(*b), "p95": num(*c)});
                }
                o
            })
            .collect();
    }
    if let Some(y) = &s.yield_ {
        out["yield"] = json!({"metric": y.spec.metric, "lo": y.spec.lo, "hi": y.spec.hi, "pass": y.pass, "n": y.n, "fraction": y.fraction, "ci": [y.lo, y.hi]});
    }
    if !kept.is_empty() {
        let params = study.design.params();
        out["rows"] = kept
            .iter()
            .map(|r| {
                let mut o = json!({"run": r.index});
                for (p, v) in params.iter().zip(&r.inputs) {
                    o[p.path] = json!(v);
                }
                match &r.outcome {
                    Ok(v) => {
                        for (m, x) in study.metrics.iter().zip(v) {
                            o[m] = num(*x);
                        }
                    }
                    Err(f) => o["error"] = json!({"kind": f.kind, "message": f.message}),
                }
                o
            })
            .collect();
        out["slopes"] = slopes
            .iter()
            .map(|b| json!({"metric": b.metric, "per": study.design.params()[0].path, "slope": num(b.slope)}))
            .collect();
    }
    out
}
