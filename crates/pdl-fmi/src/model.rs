//! The FMUs' variables and their `modelDescription.xml` (FMI 2.0), both from pdl's own tables,
//! no second list kept by hand (docs/model.md §12):
//!
//! - the valve: the inputs and outputs of `cosim::ValveCosim`, and every `valve.*`, `fluid.*`,
//!   `caliper.*` parameter and the solver's two tolerances from the registry `pdl params` uses;
//! - the braking plant: the HIL bus's signals (`pdl_hil::protocol`, docs/hil.md), the ECU's
//!   frames as inputs and the plant's as outputs, the run's KPIs as outputs, and every plant
//!   parameter of the registry (not the ECU's: `control.*` but its rate, `ecu.*`).
//!
//! Each parameter keeps its pdl path as its name, with its unit, its start value (the
//! parameters the FMU is written with) and its description.

use std::fmt::Write;

use pdl_core::control::command::Command;
use pdl_core::params::{Params, docs, paths};
use pdl_hil::protocol::{self, COMMAND_FRAMES, Encoding, Message, SENSOR_FRAMES};

/// The FMU's `modelIdentifier` (the shared library's name), one library for both models.
pub const MODEL_IDENTIFIER: &str = "pdl_fmi";

/// The parameters an FMU is written with, in its `resources/` (as `pdl params` writes them):
/// the library reads them at instantiation, so the start values and the model agree.
pub const PARAMS_FILE: &str = "params.toml";

/// Which model an FMU is: its GUID tells the library at instantiation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// The inlet valve and wheel cylinder (`cosim::ValveCosim`).
    Valve,
    /// The braking plant with its ECU outside (`cosim::BrakingCosim`).
    Braking,
}

impl Kind {
    /// Both models.
    pub const ALL: [Kind; 2] = [Kind::Valve, Kind::Braking];

    /// Its name on `pdl fmu --model`.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Valve => "valve",
            Kind::Braking => "braking",
        }
    }

    /// Look a model up by its name.
    pub fn from_name(name: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Its `modelName`.
    pub fn model_name(self) -> &'static str {
        match self {
            Kind::Valve => "pdl.valve",
            Kind::Braking => "pdl.braking",
        }
    }

    fn description(self) -> &'static str {
        match self {
            Kind::Valve => "The PDL inlet valve and wheel cylinder of Lv et al. (2014), docs/model.md",
            Kind::Braking => {
                "The braking plant of Lv et al. (2014) with its ECU outside: inputs the ECU's command per ECU period, outputs the sensors (docs/hil.md)"
            }
        }
    }

    /// The communication step of the default experiment (s): the valve's 1 ms, the plant's
    /// ECU period.
    pub fn step_size_s(self, params: &Params) -> f64 {
        match self {
            Kind::Valve => 1e-3,
            Kind::Braking => 1.0 / params.control.sample_hz,
        }
    }
}

/// The version of the standard an FMU is written for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Version {
    /// FMI 2.0 Co-Simulation.
    V2,
    /// FMI 3.0 Co-Simulation.
    V3,
}

impl Version {
    /// Both.
    pub const ALL: [Version; 2] = [Version::V2, Version::V3];

    /// `fmiVersion`.
    pub fn number(self) -> &'static str {
        match self {
            Version::V2 => "2.0",
            Version::V3 => "3.0",
        }
    }

    /// Its name on `pdl fmu --fmi-version`.
    pub fn from_name(name: &str) -> Option<Version> {
        match name {
            "2" | "2.0" => Some(Version::V2),
            "3" | "3.0" => Some(Version::V3),
            _ => None,
        }
    }

    /// The prefix of its functions.
    pub fn prefix(self) -> &'static str {
        match self {
            Version::V2 => "fmi2",
            Version::V3 => "fmi3",
        }
    }

    /// What it calls the model's identity.
    pub fn token_name(self) -> &'static str {
        match self {
            Version::V2 => "GUID",
            Version::V3 => "instantiationToken",
        }
    }

    /// The folder under `binaries/` for this machine's library, with the library's extension.
    pub fn platform(self, os: &str, arch: &str) -> Option<(&'static str, &'static str)> {
        let ext = match os {
            "linux" => "so",
            "macos" => "dylib",
            "windows" => "dll",
            _ => return None,
        };
        Some(match (self, os, arch) {
            (Version::V2, "linux", "x86_64") => ("linux64", ext),
            (Version::V2, "linux", "x86") => ("linux32", ext),
            (Version::V2, "macos", _) => ("darwin64", ext),
            (Version::V2, "windows", "x86_64") => ("win64", ext),
            (Version::V3, "linux", "x86_64") => ("x86_64-linux", ext),
            (Version::V3, "linux", "aarch64") => ("aarch64-linux", ext),
            (Version::V3, "macos", "x86_64") => ("x86_64-darwin", ext),
            (Version::V3, "macos", "aarch64") => ("aarch64-darwin", ext),
            (Version::V3, "windows", "x86_64") => ("x86_64-windows", ext),
            _ => return None,
        })
    }
}

/// What a variable is to the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Time (FMI 3.0's independent variable).
    Independent,
    /// Set by the host at each communication point.
    Input,
    /// Read by the host.
    Output,
    /// Fixed before initialisation.
    Parameter,
}

/// A variable's FMI type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Type {
    /// `fmi2Real`.
    Real,
    /// `fmi2Integer`.
    Integer,
    /// `fmi2Boolean`.
    Boolean,
}

impl Type {
    /// Its element name in a description of `version` (and in messages).
    pub fn name(self, version: Version) -> &'static str {
        match (self, version) {
            (Type::Real, Version::V2) => "Real",
            (Type::Integer, Version::V2) => "Integer",
            (Type::Real, Version::V3) => "Float64",
            (Type::Integer, Version::V3) => "Int32",
            (Type::Boolean, _) => "Boolean",
        }
    }
}

/// A variable of an FMU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variable {
    /// Its name (a parameter's pdl path, a bus signal's name).
    pub name: &'static str,
    /// Its value reference.
    pub vr: u32,
    /// Input, output or parameter.
    pub causality: Causality,
    /// Its type.
    pub ty: Type,
    /// Its SI unit (`-` or empty: none).
    pub unit: &'static str,
    /// What it is.
    pub description: &'static str,
}

/// The valve's value references.
pub mod valve {
    /// Inlet pressure input (Pa).
    pub const PM: u32 = 0;
    /// Coil current input (A).
    pub const CURRENT: u32 = 1;
    /// Wheel pressure output (Pa).
    pub const PW: u32 = 2;
    /// `Δp` (Pa).
    pub const DP: u32 = 3;
    /// Core position (m).
    pub const X: u32 = 4;
    /// Core velocity (m/s).
    pub const V: u32 = 5;
    /// Flow (m³/s).
    pub const Q: u32 = 6;
    /// The core's mode (integer).
    pub const MODE: u32 = 7;
    /// The inlet pressure's rate over the next step (Pa/s), an input in FMI 3.0, which has no
    /// input derivatives.
    pub const PM_RATE: u32 = 8;
    /// The coil current's rate over the next step (A/s), likewise.
    pub const CURRENT_RATE: u32 = 9;
}

/// FMI 3.0's independent variable, time (s).
pub const TIME_VR: u32 = 99;

/// The braking plant's value references: the ECU's signals from [`braking::INPUTS`], the
/// sensors' from [`braking::SENSORS`], the KPIs from [`braking::KPIS`].
pub mod braking {
    use pdl_core::braking_run::{BrakingRun, SUMMARY};
    use pdl_core::metrics::keys::Key;

    /// First input: the signals of the ECU's frames in order.
    pub const INPUTS: u32 = 0;
    /// First output: the signals of the plant's frames in order.
    pub const SENSORS: u32 = 20;
    /// First KPI output, in the order of [`KPI_NAMES`].
    pub const KPIS: u32 = 40;
    /// The KPIs of the run so far, by their names in `pdl hil`'s summary
    /// (`braking_run::SUMMARY`, which gives their units, meanings and values; NaN before the
    /// first step).
    pub const KPI_NAMES: [&str; 6] = [
        "rmse_mpa",
        "stop_distance_m",
        "stop_time_s",
        "mean_decel_mps2",
        "regen_share",
        "energy_recovered_wh",
    ];

    /// The summary key of KPI output `k`.
    pub fn kpi(k: usize) -> &'static Key<BrakingRun> {
        SUMMARY
            .iter()
            .find(|key| key.name == KPI_NAMES[k])
            .expect("every KPI output is a key of the braking summary")
    }

    /// The Boolean output: the run has ended (the car stopped, or `inputs.t_end_s`).
    pub const RUN_ENDED: u32 = KPIS + KPI_NAMES.len() as u32;
}

/// The first parameter's value reference; parameter `k` of [`parameters`] is `PARAMETER_VR + k`.
pub const PARAMETER_VR: u32 = 100;

const VALVE_SIGNALS: [Variable; 8] = [
    signal(
        "pm_pa",
        valve::PM,
        Causality::Input,
        Type::Real,
        "Pa",
        "inlet (master-cylinder) pressure",
    ),
    signal(
        "current_a",
        valve::CURRENT,
        Causality::Input,
        Type::Real,
        "A",
        "inlet coil current",
    ),
    signal(
        "pw_pa",
        valve::PW,
        Causality::Output,
        Type::Real,
        "Pa",
        "wheel-cylinder pressure",
    ),
    signal(
        "dp_pa",
        valve::DP,
        Causality::Output,
        Type::Real,
        "Pa",
        "pressure difference across the valve, pm − pw",
    ),
    signal(
        "x_m",
        valve::X,
        Causality::Output,
        Type::Real,
        "m",
        "core position, 0 at the seat",
    ),
    signal("v_m_s", valve::V, Causality::Output, Type::Real, "m/s", "core velocity"),
    signal(
        "q_m3_s",
        valve::Q,
        Causality::Output,
        Type::Real,
        "m3/s",
        "flow into the wheel cylinder",
    ),
    signal(
        "mode",
        valve::MODE,
        Causality::Output,
        Type::Integer,
        "-",
        "core mode: 0 seated, 1 free, 2 at the open stop, 3 stuck",
    ),
];

const fn signal(
    name: &'static str,
    vr: u32,
    causality: Causality,
    ty: Type,
    unit: &'static str,
    description: &'static str,
) -> Variable {
    Variable {
        name,
        vr,
        causality,
        ty,
        unit,
        description,
    }
}

/// A bus signal's FMI type: doubles are reals, flags Booleans, edge counts integers.
fn bus_type(e: Encoding) -> Type {
    match e {
        Encoding::Double => Type::Real,
        Encoding::Flag => Type::Boolean,
        Encoding::Count => Type::Integer,
    }
}

/// The registry groups of the braking plant's physics (the ECU's own are not the plant's).
const BRAKING_GROUPS: [&str; 13] = [
    "valve.",
    "fluid.",
    "caliper.",
    "coil.",
    "outlet.",
    "check_valve.",
    "lpa.",
    "pump.",
    "brake.",
    "tyre.",
    "vehicle.",
    "motor.",
    "battery.",
];

/// The parameters `kind` exposes, in value-reference order.
pub fn parameters(kind: Kind) -> Vec<&'static paths::ParamPath> {
    let solver = |p: &paths::ParamPath| p.path == "solver.rtol" || p.path == "solver.atol";
    paths::all()
        .filter(|p| match kind {
            Kind::Valve => ["valve.", "fluid.", "caliper."].iter().any(|s| p.path.starts_with(s)) || solver(p),
            Kind::Braking => {
                BRAKING_GROUPS.iter().any(|s| p.path.starts_with(s))
                    || p.path == "control.sample_hz"
                    || p.path == "inputs.t_end_s"
                    || solver(p)
            }
        })
        .collect()
}

/// Every variable of `kind` in `version`: the signals, then the parameters. FMI 3.0 adds time
/// and, for the valve, its inputs' rates (FMI 2.0 sets them as input derivatives).
pub fn variables(kind: Kind, version: Version) -> Vec<Variable> {
    let mut v = match kind {
        Kind::Valve => {
            let mut v = VALVE_SIGNALS.to_vec();
            if version == Version::V3 {
                v.push(signal(
                    "pm_rate_pa_s",
                    valve::PM_RATE,
                    Causality::Input,
                    Type::Real,
                    "Pa/s",
                    "rate of pm_pa over the next step (first-order hold), 0 to hold it",
                ));
                v.push(signal(
                    "current_rate_a_s",
                    valve::CURRENT_RATE,
                    Causality::Input,
                    Type::Real,
                    "A/s",
                    "rate of current_a over the next step, 0 to hold it",
                ));
            }
            v
        }
        Kind::Braking => {
            let mut v = Vec::new();
            for (k, p) in protocol::placed(&COMMAND_FRAMES).enumerate() {
                let s = p.signal;
                v.push(signal(
                    s.name,
                    braking::INPUTS + k as u32,
                    Causality::Input,
                    bus_type(s.encoding),
                    s.unit,
                    s.comment,
                ));
            }
            for (k, p) in protocol::placed(&SENSOR_FRAMES).enumerate() {
                let s = p.signal;
                v.push(signal(
                    s.name,
                    braking::SENSORS + k as u32,
                    Causality::Output,
                    bus_type(s.encoding),
                    s.unit,
                    s.comment,
                ));
            }
            for k in 0..braking::KPI_NAMES.len() {
                let key = braking::kpi(k);
                v.push(signal(
                    key.name,
                    braking::KPIS + k as u32,
                    Causality::Output,
                    Type::Real,
                    key.unit,
                    key.meaning,
                ));
            }
            v.push(signal(
                "run_ended",
                braking::RUN_ENDED,
                Causality::Output,
                Type::Boolean,
                "",
                "the run has ended (the car stopped, or inputs.t_end_s): later steps are discarded",
            ));
            v
        }
    };
    if version == Version::V3 {
        v.insert(
            0,
            signal(
                "time",
                TIME_VR,
                Causality::Independent,
                Type::Real,
                "s",
                "simulation time",
            ),
        );
    }
    for (k, p) in parameters(kind).into_iter().enumerate() {
        v.push(Variable {
            name: p.path,
            vr: PARAMETER_VR + k as u32,
            causality: Causality::Parameter,
            ty: Type::Real,
            unit: p.unit,
            description: docs::of(p.path).unwrap_or(""),
        });
    }
    v
}

/// The datagram of a command, whose placed signals are the braking FMU's inputs: the safe
/// command (`Command::SAFE`) at the start.
pub fn command_image(command: &Command) -> Vec<u8> {
    let mut out = Vec::new();
    protocol::encode(
        &Message::Command {
            seq: 0,
            t_s: 0.0,
            command: *command,
        },
        &mut out,
    );
    out
}

/// An input's start value, as the FMU starts with it.
fn input_start(kind: Kind, v: &Variable) -> f64 {
    match kind {
        Kind::Valve => 0.0,
        Kind::Braking => {
            let image = command_image(&Command::SAFE);
            protocol::placed(&COMMAND_FRAMES)
                .nth((v.vr - braking::INPUTS) as usize)
                .map_or(0.0, |p| p.read(&image))
        }
    }
}

/// FMI's name for a pdl unit, with its SI base-unit exponents `(kg, m, s, A, K, rad)`, factor
/// and offset, or `None` for a dimensionless value.
fn unit_definition(unit: &str) -> Option<(&'static str, [i32; 6], f64, f64)> {
    use std::f64::consts::PI;
    Some(match unit {
        "Pa" => ("Pa", [1, -1, -2, 0, 0, 0], 1.0, 0.0),
        "MPa" => ("MPa", [1, -1, -2, 0, 0, 0], 1e6, 0.0),
        "A" => ("A", [0, 0, 0, 1, 0, 0], 1.0, 0.0),
        "A·h" => ("A.h", [0, 0, 1, 1, 0, 0], 3600.0, 0.0),
        "m" => ("m", [0, 1, 0, 0, 0, 0], 1.0, 0.0),
        "s" => ("s", [0, 0, 1, 0, 0, 0], 1.0, 0.0),
        "Hz" => ("Hz", [0, 0, -1, 0, 0, 0], 1.0, 0.0),
        "1/s" => ("1/s", [0, 0, -1, 0, 0, 0], 1.0, 0.0),
        "m/s" => ("m/s", [0, 1, -1, 0, 0, 0], 1.0, 0.0),
        "Pa/s" => ("Pa/s", [1, -1, -3, 0, 0, 0], 1.0, 0.0),
        "A/s" => ("A/s", [0, 0, -1, 1, 0, 0], 1.0, 0.0),
        "km/h" => ("km/h", [0, 1, -1, 0, 0, 0], 1.0 / 3.6, 0.0),
        "m/s²" => ("m/s2", [0, 1, -2, 0, 0, 0], 1.0, 0.0),
        "m3/s" | "m³/s" => ("m3/s", [0, 3, -1, 0, 0, 0], 1.0, 0.0),
        "m³" => ("m3", [0, 3, 0, 0, 0, 0], 1.0, 0.0),
        "m²" => ("m2", [0, 2, 0, 0, 0, 0], 1.0, 0.0),
        "m²/s" => ("m2/s", [0, 2, -1, 0, 0, 0], 1.0, 0.0),
        "N" => ("N", [1, 1, -2, 0, 0, 0], 1.0, 0.0),
        "N·m" | "N.m" => ("N.m", [1, 2, -2, 0, 0, 0], 1.0, 0.0),
        "N/A" => ("N/A", [1, 1, -2, -1, 0, 0], 1.0, 0.0),
        "N/m" => ("N/m", [1, 0, -2, 0, 0, 0], 1.0, 0.0),
        "N·s/m" => ("N.s/m", [1, 0, -1, 0, 0, 0], 1.0, 0.0),
        "Pa/m" => ("Pa/m", [1, -2, -2, 0, 0, 0], 1.0, 0.0),
        "1/MPa" => ("1/MPa", [-1, 1, 2, 0, 0, 0], 1e-6, 0.0),
        "1/(MPa·s)" => ("1/(MPa.s)", [-1, 1, 1, 0, 0, 0], 1e-6, 0.0),
        "deg" => ("deg", [0, 0, 0, 0, 0, 1], PI / 180.0, 0.0),
        "rad/s" => ("rad/s", [0, 0, -1, 0, 0, 1], 1.0, 0.0),
        "rpm" => ("rpm", [0, 0, -1, 0, 0, 1], 2.0 * PI / 60.0, 0.0),
        "kg" => ("kg", [1, 0, 0, 0, 0, 0], 1.0, 0.0),
        "kg/m³" => ("kg/m3", [1, -3, 0, 0, 0, 0], 1.0, 0.0),
        "kg·m²" => ("kg.m2", [1, 2, 0, 0, 0, 0], 1.0, 0.0),
        "V" => ("V", [1, 2, -3, -1, 0, 0], 1.0, 0.0),
        "Ω" => ("Ohm", [1, 2, -3, -2, 0, 0], 1.0, 0.0),
        "H" => ("H", [1, 2, -2, -2, 0, 0], 1.0, 0.0),
        "W" => ("W", [1, 2, -3, 0, 0, 0], 1.0, 0.0),
        "Wh" => ("Wh", [1, 2, -2, 0, 0, 0], 3600.0, 0.0),
        "J/K" => ("J/K", [1, 2, -2, 0, -1, 0], 1.0, 0.0),
        "K/W" => ("K/W", [-1, -2, 3, 0, 1, 0], 1.0, 0.0),
        "1/K" => ("1/K", [0, 0, 0, 0, -1, 0], 1.0, 0.0),
        "°C" => ("degC", [0, 0, 0, 0, 1, 0], 1.0, 273.15),
        _ => return None,
    })
}

/// An output's direct dependencies on the inputs (their value references), empty for "depends
/// on none directly". The valve's `Δp` and flow read the inlet pressure at the communication
/// point; every other output depends on the inputs only through the integration.
fn dependencies(kind: Kind, v: &Variable) -> &'static [u32] {
    match (kind, v.vr) {
        (Kind::Valve, valve::DP | valve::Q) => &[valve::PM],
        _ => &[],
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The GUID (FMI 3.0: the instantiation token) of `kind`'s FMU in `version` with the start
/// values of `params`: a digest of its description without it, so a changed model or changed
/// start values are a new token.
pub fn guid(kind: Kind, version: Version, params: &Params) -> String {
    // FNV-1a over the description: two 64-bit halves, as a GUID's 32 hex digits (a digest, not
    // a security measure; no crate needed for 10 lines).
    let body = description_body(kind, version, params, "");
    let mut h1: u64 = 0xcbf2_9ce4_8422_2325;
    let mut h2: u64 = 0x8422_2325_cbf2_9ce4;
    for b in body.bytes() {
        h1 = (h1 ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3);
        h2 = (h2 ^ u64::from(b.rotate_left(3))).wrapping_mul(0x0000_0100_0000_01B3);
    }
    let x = format!("{h1:016x}{h2:016x}");
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &x[0..8],
        &x[8..12],
        &x[12..16],
        &x[16..20],
        &x[20..32]
    )
}

/// `kind`'s `modelDescription.xml` in `version` with the start values of `params`.
pub fn model_description(kind: Kind, version: Version, params: &Params) -> String {
    description_body(kind, version, params, &guid(kind, version, params))
}

/// The `UnitDefinitions` element of `vars` (the same in FMI 2.0 and 3.0).
fn unit_definitions(vars: &[Variable]) -> String {
    let mut units: Vec<(&str, [i32; 6], f64, f64)> = vars.iter().filter_map(|v| unit_definition(v.unit)).collect();
    units.sort_by(|a, b| a.0.cmp(b.0));
    units.dedup_by(|a, b| a.0 == b.0);
    let mut s = String::from("  <UnitDefinitions>\n");
    for (name, e, factor, offset) in &units {
        let mut base = String::new();
        for (k, sym) in ["kg", "m", "s", "A", "K", "rad"].iter().enumerate() {
            if e[k] != 0 {
                let _ = write!(base, r#" {sym}="{}""#, e[k]);
            }
        }
        if *factor != 1.0 {
            let _ = write!(base, r#" factor="{factor:e}""#);
        }
        if *offset != 0.0 {
            let _ = write!(base, r#" offset="{offset}""#);
        }
        let _ = writeln!(s, r#"    <Unit name="{}"><BaseUnit{base}/></Unit>"#, xml_escape(name));
    }
    s.push_str("  </UnitDefinitions>\n");
    s
}

/// A variable's attributes shared by both versions: causality, variability, initial, unit, start.
fn attributes(kind: Kind, params: &Params, v: &Variable) -> (String, String, String) {
    let continuous = v.ty == Type::Real;
    let (causality, variability, initial) = match v.causality {
        Causality::Independent => ("independent", "continuous", ""),
        Causality::Input => ("input", if continuous { "continuous" } else { "discrete" }, ""),
        Causality::Output => (
            "output",
            if continuous { "continuous" } else { "discrete" },
            r#" initial="calculated""#,
        ),
        Causality::Parameter => ("parameter", "fixed", ""),
    };
    let unit = unit_definition(v.unit)
        .filter(|_| v.ty == Type::Real)
        .map(|u| format!(r#" unit="{}""#, xml_escape(u.0)))
        .unwrap_or_default();
    let start = match v.causality {
        Causality::Input => Some(input_start(kind, v)),
        Causality::Parameter => {
            let p = paths::resolve(v.name).expect("a registry path");
            Some(p.get(params).unwrap_or(0.0))
        }
        Causality::Output | Causality::Independent => None,
    };
    let start = start.map_or(String::new(), |x| match v.ty {
        Type::Real => format!(" start=\"{x:e}\""),
        Type::Integer => format!(" start=\"{}\"", x as i64),
        Type::Boolean => format!(" start=\"{}\"", x != 0.0),
    });
    (
        format!(r#"causality="{causality}" variability="{variability}"{initial}"#),
        unit,
        start,
    )
}

fn description_body(kind: Kind, version: Version, params: &Params, token: &str) -> String {
    let vars = variables(kind, version);
    let mut s = String::new();
    let _ = writeln!(s, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let (tool, what) = (env!("CARGO_PKG_VERSION"), xml_escape(kind.description()));
    let name = kind.model_name();
    // The valve's inputs may ramp over a step (FMI 2.0's input derivatives, FMI 3.0's rate
    // inputs); the plant's are commands, held, and its steps are whole ECU periods.
    match version {
        Version::V2 => {
            let interpolate = kind == Kind::Valve;
            let _ = writeln!(
                s,
                r#"<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{token}" description="{what}" generationTool="pdl {tool}" variableNamingConvention="flat" numberOfEventIndicators="0">"#
            );
            let _ = writeln!(
                s,
                r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="{interpolate}" maxOutputDerivativeOrder="0" canGetAndSetFMUstate="true" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>"#
            );
        }
        Version::V3 => {
            let _ = writeln!(
                s,
                r#"<fmiModelDescription fmiVersion="3.0" modelName="{name}" instantiationToken="{token}" description="{what}" generationTool="pdl {tool}" variableNamingConvention="flat">"#
            );
            let _ = writeln!(
                s,
                r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true" canSerializeFMUState="false" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>"#
            );
        }
    }
    s.push_str(&unit_definitions(&vars));
    let _ = writeln!(
        s,
        "  <DefaultExperiment startTime=\"0\" stopTime=\"{}\" tolerance=\"{}\" stepSize=\"{}\"/>",
        params.inputs.t_end_s,
        params.solver.rtol,
        kind.step_size_s(params)
    );
    s.push_str("  <ModelVariables>\n");
    for v in &vars {
        let (attrs, unit, start) = attributes(kind, params, v);
        let (name, vr) = (xml_escape(v.name), v.vr);
        let what = xml_escape(v.description.lines().next().unwrap_or(""));
        match version {
            Version::V2 => {
                let _ = writeln!(
                    s,
                    r#"    <ScalarVariable name="{name}" valueReference="{vr}" {attrs} description="{what}">"#
                );
                let _ = writeln!(s, "      <{}{unit}{start}/>", v.ty.name(version));
                s.push_str("    </ScalarVariable>\n");
            }
            Version::V3 => {
                let _ = writeln!(
                    s,
                    r#"    <{} name="{name}" valueReference="{vr}" {attrs} description="{what}"{unit}{start}/>"#,
                    v.ty.name(version)
                );
            }
        }
    }
    s.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    let outputs: Vec<(usize, &Variable)> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .collect();
    // FMI 2.0 names variables by their 1-based index in ModelVariables, FMI 3.0 by reference.
    let index_of = |vr: u32| vars.iter().position(|v| v.vr == vr).expect("a variable") + 1;
    let deps = |v: &Variable| {
        let d = dependencies(kind, v);
        let list: Vec<String> = d
            .iter()
            .map(|vr| match version {
                Version::V2 => index_of(*vr).to_string(),
                Version::V3 => vr.to_string(),
            })
            .collect();
        if list.is_empty() {
            r#" dependencies="""#.to_string()
        } else {
            let kinds = vec!["dependent"; list.len()].join(" ");
            format!(r#" dependencies="{}" dependenciesKind="{kinds}""#, list.join(" "))
        }
    };
    match version {
        Version::V2 => {
            for section in ["Outputs", "InitialUnknowns"] {
                let _ = writeln!(s, "    <{section}>");
                for (k, v) in &outputs {
                    let _ = writeln!(s, "      <Unknown index=\"{}\"{}/>", k + 1, deps(v));
                }
                let _ = writeln!(s, "    </{section}>");
            }
        }
        Version::V3 => {
            for element in ["Output", "InitialUnknown"] {
                for (_, v) in &outputs {
                    let _ = writeln!(s, "    <{element} valueReference=\"{}\"{}/>", v.vr, deps(v));
                }
            }
        }
    }
    s.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    s
}
