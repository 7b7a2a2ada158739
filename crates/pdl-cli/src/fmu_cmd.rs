//! `pdl fmu`: the valve or the braking plant as an FMI 2.0 Co-Simulation FMU (docs/model.md
//! §12): the zip of its `modelDescription.xml` (from the parameter registry and the HIL bus's
//! signals, with the start values of the parameters given), those parameters in full as
//! `resources/params.toml` (the library reads them, so model and description agree) and the
//! `pdl-fmi` shared library built beside `pdl`.

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::Args;
use pdl_fmi::model::{self, Kind, Version};

use crate::CliError;
use crate::atomic_file::AtomicFile;

/// Flags of `pdl fmu`.
#[derive(Debug, Args)]
pub struct FmuArgs {
    /// The model: `valve` (the inlet valve and wheel cylinder) or `braking` (the braking plant
    /// with its ECU outside, the HIL plant of `pdl plant`).
    #[arg(long, default_value = "valve")]
    model: String,
    /// The braking plant's pedal: `mild`, `medium`, `dynamic`, or a pedal CSV file
    /// (`t_s,pm_mpa`) [default: mild]; the valve's inputs are the host's.
    #[arg(long)]
    scenario: Option<String>,
    /// The standard: `2` (FMI 2.0 Co-Simulation) or `3` (FMI 3.0 Co-Simulation).
    #[arg(long, default_value = "2")]
    fmi_version: String,
    /// The FMU to write.
    #[arg(long, value_name = "FILE.fmu")]
    out: PathBuf,
    #[command(flatten)]
    params: crate::ParamArgs,
    /// The FMU's shared library [default: `libpdl_fmi.so` beside the `pdl` executable, built by
    /// `cargo build --release -p pdl-fmi`].
    #[arg(long, value_name = "FILE.so")]
    library: Option<PathBuf>,
}

/// The platform folder of `binaries/` this build's library goes in, and its extension.
fn platform(version: Version) -> Result<(&'static str, &'static str), CliError> {
    let (os, arch) = (std::env::consts::OS, std::env::consts::ARCH);
    version.platform(os, arch).ok_or_else(|| {
        CliError::Input(format!(
            "pdl fmu: no FMI {} platform folder for {os}/{arch}",
            version.number()
        ))
    })
}

fn default_library(ext: &str) -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let name = if ext == "dll" {
        "pdl_fmi.dll".to_string()
    } else {
        format!("libpdl_fmi.{ext}")
    };
    Some(exe.parent()?.join(name))
}

/// Run `pdl fmu`.
pub fn run(args: &FmuArgs) -> Result<(), CliError> {
    let Some(kind) = Kind::from_name(&args.model) else {
        return Err(CliError::Input(format!(
            "--model {}: must be valve or braking",
            pdl_core::limits::echo(&args.model)
        )));
    };
    let Some(version) = Version::from_name(&args.fmi_version) else {
        return Err(CliError::Input(format!(
            "--fmi-version {}: must be 2 or 3",
            pdl_core::limits::echo(&args.fmi_version)
        )));
    };
    let ext_ok = args.out.extension().is_some_and(|e| e == "fmu");
    if !ext_ok {
        return Err(CliError::Input(format!(
            "--out {}: must end in .fmu",
            args.out.display()
        )));
    }
    let mut params = args.params.load()?;
    match (kind, &args.scenario) {
        (Kind::Valve, Some(_)) => {
            return Err(CliError::Input(
                "--scenario: the valve FMU takes its pressure and current from the host; a scenario is for --model braking".into(),
            ));
        }
        (Kind::Valve, None) => {}
        (Kind::Braking, scenario) => {
            let pedal = pdl_core::scenario::pedal(scenario.as_deref().unwrap_or("mild"))
                .map_err(|e| crate::flag_error(e, "--scenario"))?;
            params = pdl_core::scenario::with_pedal(&params, pedal.profile);
        }
    }
    params.validate().map_err(|e| CliError::Input(e.to_string()))?;
    let (folder, ext) = platform(version)?;
    let library = match &args.library {
        Some(p) => p.clone(),
        None => default_library(ext).ok_or_else(|| CliError::Input("pdl fmu: cannot find pdl's own path".into()))?,
    };
    let binary = read_library(&library)?;
    let mut out = AtomicFile::create(&args.out)?;
    let description = model::model_description(kind, version, &params);
    let files = [
        ("modelDescription.xml".to_string(), description.into_bytes(), 0o644),
        (
            format!("resources/{}", model::PARAMS_FILE),
            params.to_toml_string().into_bytes(),
            0o644,
        ),
        (
            format!("binaries/{folder}/{}.{ext}", model::MODEL_IDENTIFIER),
            binary,
            0o755,
        ),
    ];
    write_zip(out.writer(), &files).map_err(|e| crate::atomic_file::write_failed(&args.out, e))?;
    out.commit()?;
    errln!(
        "pdl fmu: wrote {} ({}, FMI {} Co-Simulation, {} variables, binaries/{folder})",
        args.out.display(),
        kind.model_name(),
        version.number(),
        model::variables(kind, version).len()
    );
    Ok(())
}

fn read_library(path: &Path) -> Result<Vec<u8>, CliError> {
    std::fs::read(path).map_err(|e| {
        CliError::Input(format!(
            "--library {}: {e}; build it with `cargo build --release -p pdl-fmi` (it lands beside pdl) or give --library",
            path.display()
        ))
    })
}

/// Write the zip of `(name, bytes, mode)` files.
fn write_zip(out: &mut dyn Write, files: &[(String, Vec<u8>, u32)]) -> std::io::Result<()> {
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut z = zip::ZipWriter::new(&mut buf);
        let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        for (name, bytes, mode) in files {
            z.start_file(name.as_str(), opts.unix_permissions(*mode))
                .map_err(std::io::Error::other)?;
            z.write_all(bytes)?;
        }
        z.finish().map_err(std::io::Error::other)?;
    }
    out.write_all(&buf.into_inner())
}
