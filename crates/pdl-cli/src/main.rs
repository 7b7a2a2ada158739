//! `pdl`: simulate pressure-difference-limiting brake valves from the shell.
//!
//! Exit status: 0 success, 1 a simulation (or some runs of a study) failed, 2 bad input (nothing
//! is written then), 130 / 143 / 129 stopped by SIGINT / SIGTERM / SIGHUP (a study keeps what
//! was done; a single run leaves no file).

#[macro_use]
mod console;
mod atomic_file;
mod braking_cmd;
mod csv_out;
mod fit_cmd;
mod fit_plot;
mod fmu_cmd;
mod hil_cmd;
mod parquet_out;
mod plot;
mod progress;
mod signals;
mod study_cmd;
mod study_plot;
mod summary_out;
mod tune_cmd;
mod valve_cmd;
mod valve_plot;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Simulate pressure-difference-limiting (PDL) brake valves (Lv et al. 2014).
#[derive(Debug, Parser)]
#[command(name = "pdl", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate the inlet valve and wheel cylinder: one run, or a paper scenario.
    Valve(valve_cmd::ValveArgs),
    /// Simulate a braking event of the regenerative system (vehicle, motor, battery, valves);
    /// `pdl hil` is the same command under the paper's name for its bench.
    #[command(visible_alias = "hil")]
    Braking(braking_cmd::BrakingArgs),
    /// The braking plant as a UDP server for an ECU in another process (docs/hil.md): lockstep
    /// or real time, with a watchdog, fault counters and a message log.
    Plant(hil_cmd::PlantArgs),
    /// pdl's PDL or PWM controller as an ECU process driving a `pdl plant` over UDP.
    Ecu(hil_cmd::EcuArgs),
    /// Write the valve as an FMI 2.0 Co-Simulation FMU (`--out valve.fmu`).
    Fmu(fmu_cmd::FmuArgs),
    /// Run every braking scenario with both controllers: Table 3 of the paper beside ours.
    Compare(braking_cmd::CompareArgs),
    /// Sweep parameters over a grid (`pdl sweep --param ks`): a table of the KPIs.
    Sweep(study_cmd::SweepArgs),
    /// Monte Carlo tolerance study: KPI distributions, percentiles, yield.
    Mc(study_cmd::McArgs),
    /// Tune the PWM baseline by a grid search for its lowest mean RMSE over the three scenarios.
    TunePwm(tune_cmd::TuneArgs),
    /// End-of-line calibration: fit the ECU's static law to a valve's measured points
    /// (`--static i_ma,dp_mpa.csv`) and write it as a parameter file.
    Fit(fit_cmd::FitArgs),
    /// Print the parameter set as TOML, each field's meaning, unit, default and source in a
    /// comment above it: the defaults, or a file and --set merged over them.
    Params {
        #[command(flatten)]
        model: ParamArgs,
    },
}

/// A failure and the exit status it maps to.
#[derive(Debug)]
pub enum CliError {
    /// Bad input: a flag, a file, a parameter. Exit 2.
    Input(String),
    /// A run that could not finish, or runs of a study that failed. Exit 1.
    Simulation(String),
    /// Stopped by SIGINT, SIGTERM or SIGHUP; what was done is kept, temporary files are
    /// removed. Exit 128 + the signal: 130, 143, 129.
    Interrupted(String),
}

impl CliError {
    fn exit_code(&self) -> u8 {
        match self {
            CliError::Input(_) => 2,
            CliError::Simulation(_) => 1,
            CliError::Interrupted(_) => signals::received().map_or(130, signals::exit_code),
        }
    }
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CliError::Input(m) | CliError::Simulation(m) | CliError::Interrupted(m) => f.write_str(m),
        }
    }
}

/// The words the core uses for a name it cannot resolve (`parameter = kss: …`), where the CLI
/// puts its flag instead.
const CONCEPTS: [&str; 10] = [
    "parameter",
    "tolerance",
    "scenario",
    "metric",
    "spec",
    "controller",
    "fit",
    "bounds",
    "loss",
    "jacobian",
];

/// A core error about user text given to `flag`: the core names the parameter (or says
/// `parameter` / `tolerance` when the name itself is wrong); the message names the flag.
pub fn flag_error(e: pdl_core::ParamError, flag: &str) -> CliError {
    match e {
        pdl_core::ParamError::Invalid { path, value, allowed } if CONCEPTS.contains(&path.as_str()) => {
            CliError::Input(format!("{flag} {value}: {allowed}"))
        }
        pdl_core::ParamError::Invalid { path, value, allowed } => {
            CliError::Input(format!("{flag} {path} = {value}: {allowed}"))
        }
        other => CliError::Input(other.to_string()),
    }
}

/// The parameter set of a command: the defaults, a file over them, then `--set` assignments
/// (the dedicated flags of a command come after, in the command).
#[derive(Debug, clap::Args)]
pub struct ParamArgs {
    /// Parameter file (TOML) merged over the defaults; names only what it changes (see `pdl params`).
    #[arg(long, value_name = "FILE.toml")]
    params: Option<std::path::PathBuf>,
    /// Set one parameter, `PATH=VALUE` (`valve.ks=320`, `x0=3.05mm`, `valve.magnet=reluctance`),
    /// by dotted path or unique suffix, in SI or with a unit. Repeatable. Precedence: defaults,
    /// then --params, then --set, then the command's dedicated flags.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<String>,
}

impl ParamArgs {
    /// Load defaults, then the file over them, then each `--set PATH=VALUE` in order.
    pub fn load(&self) -> Result<pdl_core::Params, CliError> {
        load_params(self.params.as_deref(), &self.set)
    }
}

fn load_params(path: Option<&std::path::Path>, sets: &[String]) -> Result<pdl_core::Params, CliError> {
    let mut p = match path {
        None => pdl_core::Params::default(),
        Some(path) => {
            let text = pdl_core::limits::read_input(path, &format!("--params {}", path.display()))
                .map_err(|e| CliError::Input(e.to_string()))?;
            pdl_core::Params::from_toml_str(&text, &path.display().to_string())
                .map_err(|e| CliError::Input(format!("--params {e}")))?
        }
    };
    for spec in sets {
        pdl_core::params::paths::assign(&mut p, spec).map_err(|e| {
            let spec = pdl_core::limits::echo(spec);
            match e {
                // The name itself is unknown: the assignment says which.
                pdl_core::ParamError::Invalid { path, allowed, .. } if path == "parameter" => {
                    CliError::Input(format!("--set {spec}: {allowed}"))
                }
                other => CliError::Input(format!("--set {spec}: {other}")),
            }
        })?;
    }
    if !sets.is_empty() {
        p.validate().map_err(|e| CliError::Input(format!("--set ({e})")))?;
    }
    Ok(p)
}

fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Valve(args) => valve_cmd::run(&args),
        Command::Braking(args) => braking_cmd::run(&args),
        Command::Compare(args) => braking_cmd::compare(&args),
        Command::Plant(args) => hil_cmd::plant(&args),
        Command::Fmu(args) => fmu_cmd::run(&args),
        Command::Ecu(args) => hil_cmd::ecu(&args),
        Command::TunePwm(args) => tune_cmd::run(&args),
        Command::Fit(args) => fit_cmd::run(&args),
        Command::Sweep(args) => study_cmd::sweep(&args),
        Command::Mc(args) => study_cmd::monte_carlo(&args),
        Command::Params { model } => {
            let p = model.load()?;
            out!("{}", pdl_core::params::docs::annotated_toml(&p));
            Ok(())
        }
    }
}

/// A clap error as one line: the lines before the first blank one, joined, and clap's
/// `tip:` lines (`a similar subcommand exists: 'valve'`) after them.
fn one_line(text: &str) -> String {
    let mut lines = text.lines().take_while(|l| !l.trim().is_empty()).map(str::trim);
    let mut out = lines.next().unwrap_or("error: bad arguments").to_string();
    let rest: Vec<&str> = lines.collect();
    if !rest.is_empty() {
        out = format!("{} {}", out, rest.join(", "));
    }
    let tips: Vec<&str> = text
        .lines()
        .take_while(|l| !l.starts_with("Usage:"))
        .map(str::trim)
        .filter(|l| l.starts_with("tip:"))
        .collect();
    for tip in tips {
        out = format!("{out}; {tip}");
    }
    out
}

/// `pdl --version`: the version, and how this binary runs a study's lanes on this CPU.
fn long_version() -> String {
    format!(
        "{}\nsimd: {}",
        env!("CARGO_PKG_VERSION"),
        pdl_core::batch::scenario::StudySimd::detect()
    )
}

fn main() -> ExitCode {
    use clap::{CommandFactory, FromArgMatches};
    let parsed = Cli::command()
        .long_version(long_version())
        .try_get_matches()
        .and_then(|m| Cli::from_arg_matches(&m));
    let cli = match parsed {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help and --version.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // One line, like every other error of pdl: clap's message up to its usage block,
            // with a list of conflicting flags joined onto it.
            errln!("{} (see --help)", one_line(&e.render().to_string()));
            return ExitCode::from(2);
        }
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            errln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
