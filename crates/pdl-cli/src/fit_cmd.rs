//! `pdl fit`: calibration from a valve's measurements (docs/model.md §10.5, §10.7). A thin loop
//! over `pdl_core::fit`: the static fit of the ECU's law (`--static`), or the dynamic fit of
//! plant parameters to measured `p_w(t)` traces (`--traces`); read, fit, print, write.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use pdl_core::batch::{Sampling, Tolerance};
use pdl_core::trace_fit::{Bounds, FitEvent, FitOptions, Jacobian, Loss, MeasuredTrace, TraceModel};

use crate::atomic_file::AtomicFile;
use crate::{CliError, ParamArgs, flag_error};

/// Arguments of `pdl fit`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("data").required(true).args(["static_csv", "traces"])))]
pub struct FitArgs {
    /// Static fit: a CSV of measured points `i_ma,dp_mpa` (coil current in mA, limited Δp in
    /// MPa), rising and falling sweeps in the order measured.
    #[arg(long = "static", value_name = "FILE.csv")]
    static_csv: Option<PathBuf>,
    /// Dynamic fit: measured traces, comma separated, each a CSV holding `t_s,pm_mpa,i_ma,pw_mpa`
    /// (other columns ignored, so `pdl valve --out` files do), starting from rest.
    #[arg(long, value_name = "A.csv,B.csv", value_delimiter = ',', requires = "fit")]
    traces: Vec<PathBuf>,
    /// The plant parameters the dynamic fit estimates, comma separated, by path or unique
    /// suffix (`valve.ki,valve.x0,valve.damping_length`), started from their values in the
    /// parameters (defaults, --params, --set).
    #[arg(long, value_name = "PATHS", value_delimiter = ',', requires = "traces")]
    fit: Vec<String>,
    /// Bounds of a fitted parameter, `PATH=LO:HI` in SI or with a unit (`x0=2.9mm:3.4mm`,
    /// `damping_length=0.5mm:`); repeatable.
    #[arg(long = "bounds", value_name = "PATH=LO:HI", requires = "traces")]
    bounds: Vec<String>,
    /// Loss: linear (least squares), soft_l1, huber or cauchy (robust to outliers).
    #[arg(long, default_value = FitOptions::default().loss.name(), requires = "traces")]
    loss: String,
    /// Scale of a robust loss (MPa): residuals well below it count as in least squares.
    #[arg(
        long = "f-scale-mpa",
        value_name = "MPA",
        default_value_t = FitOptions::default().f_scale_pa * 1e-6,
        requires = "traces"
    )]
    f_scale_mpa: f64,
    /// Number of starts: the parameters' values, then draws from `--tol` (or uniform between
    /// the bounds); the best end is reported.
    #[arg(long, default_value_t = FitOptions::default().starts, requires = "traces")]
    starts: u64,
    /// The spread further starts are drawn from, `PATH=DIST:TOL` as `pdl mc --tol`; repeatable.
    #[arg(long = "tol", value_name = "PATH=DIST:TOL", requires = "traces")]
    tolerances: Vec<String>,
    /// Seed of the drawn starts.
    #[arg(long, default_value_t = FitOptions::default().seed, requires = "traces")]
    seed: u64,
    /// How the drawn starts fill the space: random, lhs or sobol.
    #[arg(long, default_value = FitOptions::default().sampling.name(), requires = "traces")]
    sampling: String,
    /// The Jacobian's differences: central (two runs per parameter and trace; robust at the
    /// kinks a hybrid valve's trajectory has) or forward (one).
    #[arg(long, default_value = FitOptions::default().jacobian.name(), requires = "traces")]
    jacobian: String,
    /// Difference step in the optimiser's (scaled) variables.
    #[arg(long = "diff-step", default_value_t = FitOptions::default().diff_step, requires = "traces")]
    diff_step: f64,
    /// Relative tolerance on the cost and the parameters (MINPACK's ftol and xtol).
    #[arg(long = "fit-tol", default_value_t = FitOptions::default().tol, requires = "traces")]
    fit_tol: f64,
    /// Most residual evaluations (runs of every trace) per start.
    #[arg(long = "max-evaluations", default_value_t = FitOptions::default().max_evaluations, requires = "traces")]
    max_evaluations: u64,
    /// Worker threads for the Jacobian's runs (default: every core).
    #[arg(long, value_name = "N")]
    jobs: Option<u64>,
    /// Draw the measured and fitted `p_w(t)` of every trace and their residuals as a PNG.
    #[arg(long, value_name = "FILE.png", requires = "traces")]
    plot: Option<PathBuf>,
    /// Write the result as a parameter file that `--params` reads: the static fit's `[ecu] ki,
    /// x0`, the dynamic fit's fitted parameters.
    #[arg(long, value_name = "FILE.toml")]
    out: Option<PathBuf>,
    /// The parameters: the ECU's geometry the static law is expressed with, the valve the
    /// dynamic fit starts from (defaults, a file, `--set`).
    #[command(flatten)]
    model: ParamArgs,
}

/// Run `pdl fit`.
pub fn run(args: &FitArgs) -> Result<(), CliError> {
    match &args.static_csv {
        Some(path) => run_static(args, path),
        None => run_dynamic(args),
    }
}

fn write_out(out: Option<AtomicFile>, text: &str, what: &str) -> Result<(), CliError> {
    if let Some(mut f) = out {
        let target = f.target().display().to_string();
        f.writer()
            .write_all(text.as_bytes())
            .map_err(|e| CliError::Input(format!("--out {target}: write failed ({e})")))?;
        f.commit()?;
        outln!("  {what} written to {target} (use it with --params)");
    }
    Ok(())
}

fn run_static(args: &FitArgs, static_csv: &Path) -> Result<(), CliError> {
    let params = args.model.load()?;
    let input = |e: pdl_core::ParamError| CliError::Input(format!("--static {e}"));
    let source = static_csv.display().to_string();
    let text = pdl_core::limits::read_input(static_csv, &source).map_err(input)?;
    let points = pdl_core::fit::static_points_from_csv(&text, &source).map_err(input)?;
    let fit = pdl_core::fit::fit_static(&points, &params.ecu)
        .map_err(|e| CliError::Input(format!("--static {source}: {e}")))?;
    // Created before anything is printed, so an unwritable target fails with nothing done.
    let out = args.out.as_deref().map(AtomicFile::create).transpose()?;
    let l = &fit.line;
    outln!("static fit of {} points ({source}):", l.n);
    outln!(
        "  slope      {:.6} ± {:.2e} MPa/A   K_i = {:.6} ± {:.2e} N/A",
        l.slope_pa_per_a * 1e-6,
        l.slope_se_pa_per_a * 1e-6,
        fit.ki_n_per_a,
        fit.ki_se_n_per_a
    );
    outln!(
        "  intercept  {:.6} ± {:.2e} MPa       x_0 = {:.6} ± {:.2e} mm",
        l.intercept_pa * 1e-6,
        l.intercept_se_pa * 1e-6,
        fit.x0_m * 1e3,
        fit.x0_se_m * 1e3
    );
    outln!("  R² {:.6}, residual RMS {:.3} kPa", fit.r2, fit.residual_rms_pa * 1e-3);
    match (fit.branches, fit.hysteresis_pa) {
        (Some((up, down)), Some(h)) => outln!(
            "  hysteresis {:.3} kPa (rising {} points, slope {:.4} MPa/A; falling {} points, slope {:.4} MPa/A)",
            h * 1e-3,
            up.n,
            up.slope_pa_per_a * 1e-6,
            down.n,
            down.slope_pa_per_a * 1e-6
        ),
        _ => outln!("  hysteresis: not measured (one sweep direction)"),
    }
    write_out(out, &fit.ecu_toml(), "calibration")
}

/// A fit option's error, named by its flag (a parameter's: `--bounds`, which the error is about).
fn fit_flag(e: pdl_core::ParamError) -> CliError {
    const FLAGS: [(&str, &str); 6] = [
        ("f_scale", "--f-scale-mpa"),
        ("fit_tol", "--fit-tol"),
        ("diff_step", "--diff-step"),
        ("starts", "--starts"),
        ("max_evaluations", "--max-evaluations"),
        ("start_tolerance", "--tol"),
    ];
    match e {
        pdl_core::ParamError::Invalid { path, value, allowed } => match FLAGS.iter().find(|(f, _)| *f == path) {
            Some((_, flag)) => CliError::Input(format!("{flag} {value}: {allowed}")),
            None => CliError::Input(format!("--bounds {path} = {value}: {allowed}")),
        },
        other => CliError::Input(other.to_string()),
    }
}

/// Everything the dynamic fit needs, checked before any run.
fn dynamic_inputs(args: &FitArgs) -> Result<(TraceModel, Vec<Bounds>, FitOptions), CliError> {
    let base = args.model.load()?;
    let mut traces = Vec::with_capacity(args.traces.len());
    for path in &args.traces {
        let source = path.display().to_string();
        let input = |e: pdl_core::ParamError| CliError::Input(format!("--traces {e}"));
        let text = pdl_core::limits::read_input(path, &source).map_err(input)?;
        traces.push(MeasuredTrace::from_csv(&text, &source).map_err(input)?);
    }
    let names: Vec<&str> = args.fit.iter().map(String::as_str).collect();
    let model = TraceModel::from_names(&base, &names, traces).map_err(|e| flag_error(e, "--fit"))?;
    let given = args
        .bounds
        .iter()
        .map(|b| Bounds::parse(b))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| flag_error(e, "--bounds"))?;
    let bounds = model.bounds(&given).map_err(|e| flag_error(e, "--bounds"))?;
    let start_tolerances = args
        .tolerances
        .iter()
        .map(|t| Tolerance::parse(t, &base))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| flag_error(e, "--tol"))?;
    let options = FitOptions {
        loss: Loss::from_name(&args.loss).map_err(|e| flag_error(e, "--loss"))?,
        f_scale_pa: args.f_scale_mpa * 1e6,
        starts: args.starts,
        start_tolerances,
        seed: args.seed,
        sampling: Sampling::from_name(&args.sampling).map_err(|e| flag_error(e, "--sampling"))?,
        jacobian: Jacobian::from_name(&args.jacobian).map_err(|e| flag_error(e, "--jacobian"))?,
        diff_step: args.diff_step,
        tol: args.fit_tol,
        max_evaluations: args.max_evaluations,
        jobs: pdl_core::limits::check_jobs("--jobs", args.jobs).map_err(|e| CliError::Input(e.to_string()))?,
    };
    pdl_core::trace_fit::check(&model, &bounds, &options).map_err(fit_flag)?;
    Ok((model, bounds, options))
}

fn run_dynamic(args: &FitArgs) -> Result<(), CliError> {
    let (model, bounds, options) = dynamic_inputs(args)?;
    if let Some(p) = &args.plot {
        crate::plot::check_png(p)?;
    }
    let out = args.out.as_deref().map(AtomicFile::create).transpose()?;
    let rows: usize = model.traces.iter().map(MeasuredTrace::len).sum();
    errln!(
        "fitting {} parameter(s) to {} trace(s) ({rows} samples), {} start(s), {} thread(s)",
        model.paths.len(),
        model.traces.len(),
        options.starts,
        options.jobs
    );
    let began = Instant::now();
    let stop = crate::signals::stop_flag();
    let mut k = 0;
    let fit = pdl_core::trace_fit::fit_dynamic(&model, &bounds, &options, stop, &mut |event| {
        if let FitEvent::Finished(s) = event {
            k += 1;
            errln!(
                "  start {k}: residual RMS {:.3} kPa after {} iterations, {} evaluations: {}",
                (2.0 * s.cost / rows as f64).sqrt() * 1e-3,
                s.iterations,
                s.evaluations,
                s.termination
            );
        }
    })
    .map_err(|e| match e {
        pdl_core::PdlError::Param(p) => flag_error(p, "--fit"),
        other => CliError::Simulation(format!("fit: {other}")),
    })?;
    let wall_s = began.elapsed().as_secs_f64();
    if options.starts == 1 {
        errln!(
            "  tip: a residual RMS well above the sensors' noise can be a local minimum (a hybrid valve has them); --starts 8 with --tol spreads restarts from the Monte Carlo sampler"
        );
    }
    outln!(
        "dynamic fit of {} parameter(s) to {} trace(s), loss {}:",
        fit.params.len(),
        fit.traces.len(),
        fit.loss.0.name()
    );
    outln!("| parameter | estimate | standard error | start | unit |");
    outln!("|---|---|---|---|---|");
    for p in &fit.params {
        outln!(
            "| {} | {:.6e} | {:.2e}{} | {:.6e} | {} |",
            p.path,
            p.estimate,
            p.se,
            if p.at_bound { " (at a bound)" } else { "" },
            p.start,
            p.unit
        );
    }
    if fit.params.len() > 1 {
        outln!("correlation:");
        for (p, row) in fit.params.iter().zip(&fit.correlation) {
            let cells: Vec<String> = row.iter().map(|c| format!("{c:+.3}")).collect();
            outln!("  {:<28} {}", p.path, cells.join("  "));
        }
    }
    for (name, n, rms) in &fit.traces {
        outln!("  {name}: {n} samples, residual RMS {:.3} kPa", rms * 1e-3);
    }
    outln!(
        "  residual RMS {:.3} kPa; {}; best of {} start(s) (start {}): {} iterations; {} valve runs in {:.2} s",
        fit.residual_rms_pa * 1e-3,
        fit.termination,
        fit.starts.len(),
        fit.best + 1,
        fit.starts[fit.best].iterations,
        fit.runs,
        wall_s
    );
    if let Some(p) = &args.plot {
        crate::fit_plot::draw(p, &model, &fit)?;
        outln!("  picture written to {}", p.display());
    }
    write_out(out, &fit.params_toml(), "fitted parameters")?;
    if let Some(signal) = crate::signals::received() {
        return Err(CliError::Interrupted(format!(
            "pdl fit: stopped by {}; the best estimate so far is above{}",
            crate::signals::name(signal),
            if args.out.is_some() { " and in --out" } else { "" }
        )));
    }
    if !fit.converged {
        return Err(CliError::Simulation(format!(
            "pdl fit: did not converge ({}); the best estimate is above{}",
            fit.termination,
            if args.out.is_some() { " and in --out" } else { "" }
        )));
    }
    Ok(())
}
