//! Shared set-up of the benchmarks, and the diffsol peer they are measured against.

pub mod diffsol_peer;

use pdl_core::params::{Method, Params};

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
