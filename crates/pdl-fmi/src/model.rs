//! The valve FMU's variables and its `modelDescription.xml` (FMI 2.0), both from pdl's own
//! tables: the inputs and outputs of `cosim::ValveCosim`, and every `valve.*`, `fluid.*`,
//! `caliper.*` parameter (and the solver's two tolerances) from the registry `pdl params` uses,
//! with its unit, its start value and its description. No second list is kept by hand.

use std::fmt::Write;

use pdl_core::params::{Params, docs, paths};

/// The model's name and the FMU's `modelIdentifier` (the shared library's name).
pub const MODEL_IDENTIFIER: &str = "pdl_fmi";
/// The model's name in the description.
pub const MODEL_NAME: &str = "pdl.valve";

/// What a variable is to the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set by the host at each communication point.
    Input,
    /// Read by the host.
    Output,
    /// Fixed before initialisation.
    Parameter,
}

/// A real or integer variable of the FMU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variable {
    /// Its name (a parameter's pdl path).
    pub name: &'static str,
    /// Its value reference.
    pub vr: u32,
    /// Input, output or parameter.
    pub causality: Causality,
    /// Its SI unit (`-` none).
    pub unit: &'static str,
    /// An integer (the core's mode), else a real.
    pub integer: bool,
    /// What it is.
    pub description: &'static str,
}

/// Value reference of the inlet pressure input (Pa).
pub const VR_PM: u32 = 0;
/// Value reference of the coil current input (A).
pub const VR_CURRENT: u32 = 1;
/// Value reference of the wheel pressure output (Pa).
pub const VR_PW: u32 = 2;
/// Value reference of `Δp` (Pa).
pub const VR_DP: u32 = 3;
/// Value reference of the core position (m).
pub const VR_X: u32 = 4;
/// Value reference of the core velocity (m/s).
pub const VR_V: u32 = 5;
/// Value reference of the flow (m³/s).
pub const VR_Q: u32 = 6;
/// Value reference of the core's mode (integer).
pub const VR_MODE: u32 = 7;
/// The first parameter's value reference; parameter `k` of [`parameters`] is `PARAMETER_VR + k`.
pub const PARAMETER_VR: u32 = 100;

/// The inputs and outputs.
pub const SIGNALS: [Variable; 8] = [
    signal(
        "pm_pa",
        VR_PM,
        Causality::Input,
        "Pa",
        false,
        "inlet (master-cylinder) pressure",
    ),
    signal(
        "current_a",
        VR_CURRENT,
        Causality::Input,
        "A",
        false,
        "inlet coil current",
    ),
    signal(
        "pw_pa",
        VR_PW,
        Causality::Output,
        "Pa",
        false,
        "wheel-cylinder pressure",
    ),
    signal(
        "dp_pa",
        VR_DP,
        Causality::Output,
        "Pa",
        false,
        "pressure difference across the valve, pm − pw",
    ),
    signal(
        "x_m",
        VR_X,
        Causality::Output,
        "m",
        false,
        "core position, 0 at the seat",
    ),
    signal("v_m_s", VR_V, Causality::Output, "m/s", false, "core velocity"),
    signal(
        "q_m3_s",
        VR_Q,
        Causality::Output,
        "m3/s",
        false,
        "flow into the wheel cylinder",
    ),
    signal(
        "mode",
        VR_MODE,
        Causality::Output,
        "-",
        true,
        "core mode: 0 seated, 1 free, 2 at the open stop, 3 stuck",
    ),
];

const fn signal(
    name: &'static str,
    vr: u32,
    causality: Causality,
    unit: &'static str,
    integer: bool,
    description: &'static str,
) -> Variable {
    Variable {
        name,
        vr,
        causality,
        unit,
        integer,
        description,
    }
}

/// The parameters the FMU exposes, in value-reference order: every registry path under
/// `valve.`, `fluid.`, `caliper.`, and `solver.rtol`, `solver.atol`.
pub fn parameters() -> Vec<&'static paths::ParamPath> {
    paths::all()
        .filter(|p| {
            ["valve.", "fluid.", "caliper."].iter().any(|s| p.path.starts_with(s))
                || p.path == "solver.rtol"
                || p.path == "solver.atol"
        })
        .collect()
}

/// Every variable: the signals, then the parameters.
pub fn variables() -> Vec<Variable> {
    let mut v = SIGNALS.to_vec();
    for (k, p) in parameters().into_iter().enumerate() {
        v.push(Variable {
            name: p.path,
            vr: PARAMETER_VR + k as u32,
            causality: Causality::Parameter,
            unit: p.unit,
            integer: false,
            description: docs::of(p.path).unwrap_or(""),
        });
    }
    v
}

/// FMI's name for a pdl unit, with its SI base-unit exponents `(kg, m, s, A, K, rad)`, factor
/// and offset, or `None` for a dimensionless value.
fn unit_definition(unit: &str) -> Option<(&'static str, [i32; 6], f64, f64)> {
    Some(match unit {
        "Pa" => ("Pa", [1, -1, -2, 0, 0, 0], 1.0, 0.0),
        "A" => ("A", [0, 0, 0, 1, 0, 0], 1.0, 0.0),
        "m" => ("m", [0, 1, 0, 0, 0, 0], 1.0, 0.0),
        "m/s" => ("m/s", [0, 1, -1, 0, 0, 0], 1.0, 0.0),
        "m3/s" | "m³/s" => ("m3/s", [0, 3, -1, 0, 0, 0], 1.0, 0.0),
        "N" => ("N", [1, 1, -2, 0, 0, 0], 1.0, 0.0),
        "N/A" => ("N/A", [1, 1, -2, -1, 0, 0], 1.0, 0.0),
        "N/m" => ("N/m", [1, 0, -2, 0, 0, 0], 1.0, 0.0),
        "N·s/m" => ("N.s/m", [1, 0, -1, 0, 0, 0], 1.0, 0.0),
        "Pa/m" => ("Pa/m", [1, -2, -2, 0, 0, 0], 1.0, 0.0),
        "deg" => ("deg", [0, 0, 0, 0, 0, 1], std::f64::consts::PI / 180.0, 0.0),
        "kg" => ("kg", [1, 0, 0, 0, 0, 0], 1.0, 0.0),
        "kg/m³" => ("kg/m3", [1, -3, 0, 0, 0, 0], 1.0, 0.0),
        "m²" => ("m2", [0, 2, 0, 0, 0, 0], 1.0, 0.0),
        "m²/s" => ("m2/s", [0, 2, -1, 0, 0, 0], 1.0, 0.0),
        "°C" => ("degC", [0, 0, 0, 0, 1, 0], 1.0, 273.15),
        _ => return None,
    })
}

/// An output's direct dependencies on the inputs: `Δp` and the flow read the inlet pressure at
/// the communication point; the states (and the mode) depend on the inputs only through the
/// integration.
fn dependencies(v: &Variable) -> &'static str {
    match v.vr {
        VR_DP | VR_Q => r#" dependencies="1" dependenciesKind="dependent""#,
        _ => r#" dependencies="""#,
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The FMU's GUID: a digest of its description without it, so a changed model is a new GUID.
pub fn guid(params: &Params) -> String {
    // FNV-1a over the variables and start values: two 64-bit halves, as a GUID's 32 hex digits.
    let body = description_body(params, "");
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

/// `modelDescription.xml` with the start values of `params`.
pub fn model_description(params: &Params) -> String {
    description_body(params, &guid(params))
}

fn description_body(params: &Params, guid: &str) -> String {
    let vars = variables();
    let mut s = String::new();
    let _ = writeln!(s, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        s,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="{MODEL_NAME}" guid="{guid}" description="The PDL inlet valve and wheel cylinder of Lv et al. (2014), docs/model.md" generationTool="pdl {}" variableNamingConvention="flat" numberOfEventIndicators="0">"#,
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        s,
        r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="true" maxOutputDerivativeOrder="0" canGetAndSetFMUstate="true" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>"#
    );
    let mut units: Vec<(&str, [i32; 6], f64, f64)> = vars.iter().filter_map(|v| unit_definition(v.unit)).collect();
    units.sort_by(|a, b| a.0.cmp(b.0));
    units.dedup_by(|a, b| a.0 == b.0);
    s.push_str("  <UnitDefinitions>\n");
    for (name, e, factor, offset) in &units {
        let mut base = String::new();
        for (k, sym) in ["kg", "m", "s", "A", "K", "rad"].iter().enumerate() {
            if e[k] != 0 {
                let _ = write!(base, r#" {sym}="{}""#, e[k]);
            }
        }
        if *factor != 1.0 {
            let _ = write!(base, r#" factor="{factor}""#);
        }
        if *offset != 0.0 {
            let _ = write!(base, r#" offset="{offset}""#);
        }
        let _ = writeln!(s, r#"    <Unit name="{}"><BaseUnit{base}/></Unit>"#, xml_escape(name));
    }
    s.push_str("  </UnitDefinitions>\n");
    s.push_str(&format!(
        "  <DefaultExperiment startTime=\"0\" stopTime=\"{}\" tolerance=\"{}\" stepSize=\"0.001\"/>\n",
        params.inputs.t_end_s, params.solver.rtol
    ));
    s.push_str("  <ModelVariables>\n");
    let mut outputs = Vec::new();
    for (index, v) in vars.iter().enumerate() {
        let (causality, variability, initial) = match v.causality {
            Causality::Input => ("input", if v.integer { "discrete" } else { "continuous" }, ""),
            Causality::Output => (
                "output",
                if v.integer { "discrete" } else { "continuous" },
                r#" initial="calculated""#,
            ),
            Causality::Parameter => ("parameter", "fixed", ""),
        };
        if v.causality == Causality::Output {
            outputs.push(index + 1);
        }
        let unit = unit_definition(v.unit)
            .map(|u| format!(r#" unit="{}""#, xml_escape(u.0)))
            .unwrap_or_default();
        let start = match v.causality {
            Causality::Input => " start=\"0\"".to_string(),
            Causality::Parameter => {
                let p = paths::resolve(v.name).expect("a registry path");
                format!(" start=\"{}\"", p.get(params).unwrap_or(0.0))
            }
            Causality::Output => String::new(),
        };
        let _ = writeln!(
            s,
            r#"    <ScalarVariable name="{}" valueReference="{}" causality="{causality}" variability="{variability}"{initial} description="{}">"#,
            xml_escape(v.name),
            v.vr,
            xml_escape(v.description.lines().next().unwrap_or(""))
        );
        if v.integer {
            let _ = writeln!(s, "      <Integer{start}/>");
        } else {
            let _ = writeln!(s, "      <Real{unit}{start}/>");
        }
        s.push_str("    </ScalarVariable>\n");
    }
    s.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    for k in &outputs {
        let _ = writeln!(s, "      <Unknown index=\"{k}\"{}/>", dependencies(&vars[*k - 1]));
    }
    s.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for k in &outputs {
        let _ = writeln!(s, "      <Unknown index=\"{k}\"{}/>", dependencies(&vars[*k - 1]));
    }
    s.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    s
}
