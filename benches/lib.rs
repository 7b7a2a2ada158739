//! Shared set-up of the benchmarks, and the diffsol peer they are measured against (feature
//! `peers`).

#[cfg(feature = "peers")]
pub mod diffsol_peer;

use pdl_core::params::{Method, Params};

/// Says, where a bench's peer group would run, that it was left out of a build without the
/// `peers` feature (diffsol's linear algebra is most of the crate's compile time).
#[cfg(not(feature = "peers"))]
pub fn peers_left_out(group: &str) {
    eprintln!("{group} left out: `cargo bench -p pdl-benches --features peers` runs pdl and diffsol side by side");
}

/// The fig7 3.5 MPa case of the paper with `method` at `rtol` (atol alike).
pub fn fig7_35(method: Method, rtol: f64) -> Params {
    on_base(Params::default(), method, rtol)
}

/// The same case on the flat valve of `docs/valve_flat.toml`, which throttles instead of
/// modulating: what the default's open-close cycles cost.
pub fn fig7_35_flat(method: Method, rtol: f64) -> Params {
    let flat = Params::from_toml_str(include_str!("../docs/valve_flat.toml"), "docs/valve_flat.toml")
        .expect("the committed preset is valid");
    on_base(flat, method, rtol)
}

fn on_base(mut p: Params, method: Method, rtol: f64) -> Params {
    p.solver.method = method;
    p.solver.rtol = rtol;
    p.solver.atol = rtol;
    p
}

/// The issue-20 tolerance study (`valve.ks` ±10 %, `ki` ±5 %, `x0` ±0.05 mm, `rv` ±1 %, normal
/// with 3σ at the tolerance, seed 1) of `samples` runs of `scenario` with `method`: the study
/// `pdl mc` runs with those four `--tol`s, for the batch and lane benches.
pub fn tolerance_study(scenario: &str, samples: u64, method: Method) -> pdl_core::batch::Study {
    use pdl_core::batch::design::{MonteCarlo, Tolerance};
    use pdl_core::batch::{Design, Sampling, Study, StudyScenario};
    let scenario = StudyScenario::from_name(scenario).unwrap();
    let mut base = Params::default();
    base.solver.method = method;
    let nominal = scenario.prepare(&base);
    let tolerances = [
        "valve.ks=norm:10%",
        "valve.ki=norm:5%",
        "valve.x0=norm:±0.05mm",
        "valve.rv=norm:1%",
    ]
    .iter()
    .map(|t| Tolerance::parse(t, &nominal).unwrap())
    .collect();
    let design = Design::MonteCarlo(MonteCarlo {
        tolerances,
        samples,
        seed: 1,
        sampling: Sampling::Random,
    });
    Study::new(&base, scenario, design, Vec::new()).unwrap()
}
