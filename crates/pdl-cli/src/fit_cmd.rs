//! `pdl fit`: end-of-line calibration of the ECU from a valve's measurements (docs/model.md
//! §10.5). A thin loop over `pdl_core::fit`: read, fit, print, write the calibration.

use std::io::Write as _;
use std::path::PathBuf;

use clap::Args;

use crate::atomic_file::AtomicFile;
use crate::{CliError, ParamArgs};

/// Arguments of `pdl fit`.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// Static fit: a CSV of measured points `i_ma,dp_mpa` (coil current in mA, limited Δp in
    /// MPa), rising and falling sweeps in the order measured.
    #[arg(long = "static", value_name = "FILE.csv")]
    static_csv: PathBuf,
    /// Write the calibration as a parameter file (`[ecu] ki, x0`) that `--params` reads.
    #[arg(long, value_name = "FILE.toml")]
    out: Option<PathBuf>,
    /// The ECU's geometry the law is expressed with (`ecu.rv`, `ecu.phi_deg`, `ecu.ks`,
    /// `ecu.xm`): defaults, a file, `--set`.
    #[command(flatten)]
    model: ParamArgs,
}

/// Run `pdl fit`.
pub fn run(args: &FitArgs) -> Result<(), CliError> {
    let params = args.model.load()?;
    let input = |e: pdl_core::ParamError| CliError::Input(format!("--static {e}"));
    let source = args.static_csv.display().to_string();
    let text = pdl_core::limits::read_input(&args.static_csv, &source).map_err(input)?;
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
    if let Some(mut f) = out {
        let target = f.target().display().to_string();
        f.writer()
            .write_all(fit.ecu_toml().as_bytes())
            .map_err(|e| CliError::Input(format!("--out {target}: write failed ({e})")))?;
        f.commit()?;
        outln!("  calibration written to {target} (use it with --params)");
    }
    Ok(())
}
