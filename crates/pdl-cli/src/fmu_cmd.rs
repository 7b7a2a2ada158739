//! `pdl fmu`: the valve as an FMI 2.0 Co-Simulation FMU (docs/model.md §12): the zip of its
//! `modelDescription.xml` (from the parameter registry, with the start values of the parameters
//! given) and the `pdl-fmi` shared library built beside `pdl`.

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::Args;

use crate::CliError;
use crate::atomic_file::AtomicFile;

/// Flags of `pdl fmu`.
#[derive(Debug, Args)]
pub struct FmuArgs {
    /// The model: `valve` (the inlet valve and wheel cylinder).
    #[arg(long, default_value = "valve")]
    model: String,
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

/// The platform folder of `binaries/` this build's library goes in.
fn platform() -> Result<(&'static str, &'static str), CliError> {
    match (std::env::consts::OS, std::env::consts::ARCH) {
        ("linux", "x86_64") => Ok(("linux64", "so")),
        ("linux", "x86") => Ok(("linux32", "so")),
        ("macos", _) => Ok(("darwin64", "dylib")),
        ("windows", "x86_64") => Ok(("win64", "dll")),
        (os, arch) => Err(CliError::Input(format!(
            "pdl fmu: no FMI 2.0 platform folder for {os}/{arch}"
        ))),
    }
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
    if args.model != "valve" {
        return Err(CliError::Input(format!(
            "--model {}: must be valve (the braking plant's FMU is not written yet)",
            pdl_core::limits::echo(&args.model)
        )));
    }
    let ext_ok = args.out.extension().is_some_and(|e| e == "fmu");
    if !ext_ok {
        return Err(CliError::Input(format!(
            "--out {}: must end in .fmu",
            args.out.display()
        )));
    }
    let params = args.params.load()?;
    params.validate().map_err(|e| CliError::Input(e.to_string()))?;
    let (folder, ext) = platform()?;
    let library = match &args.library {
        Some(p) => p.clone(),
        None => default_library(ext).ok_or_else(|| CliError::Input("pdl fmu: cannot find pdl's own path".into()))?,
    };
    let binary = read_library(&library)?;
    let mut out = AtomicFile::create(&args.out)?;
    let description = pdl_fmi::model::model_description(&params);
    write_zip(out.writer(), &description, folder, ext, &binary)
        .map_err(|e| crate::atomic_file::write_failed(&args.out, e))?;
    out.commit()?;
    errln!(
        "pdl fmu: wrote {} (FMI 2.0 Co-Simulation, {} variables, binaries/{folder})",
        args.out.display(),
        pdl_fmi::model::variables().len()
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

fn write_zip(out: &mut dyn Write, description: &str, folder: &str, ext: &str, binary: &[u8]) -> std::io::Result<()> {
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut z = zip::ZipWriter::new(&mut buf);
        let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        z.start_file("modelDescription.xml", opts)
            .map_err(std::io::Error::other)?;
        z.write_all(description.as_bytes())?;
        let lib = format!("binaries/{folder}/{}.{ext}", pdl_fmi::model::MODEL_IDENTIFIER);
        z.start_file(lib, opts.unix_permissions(0o755))
            .map_err(std::io::Error::other)?;
        z.write_all(binary)?;
        z.finish().map_err(std::io::Error::other)?;
    }
    out.write_all(&buf.into_inner())
}
