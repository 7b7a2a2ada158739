//! Shared set-up of the benchmarks, and the diffsol peer they are measured against.

pub mod diffsol_peer;

use pdl_core::params::{Method, Params};

/// The fig7 3.5 MPa case of the paper with `method` at `rtol` (atol alike).
pub fn fig7_35(method: Method, rtol: f64) -> Params {
    let mut p = Params::default();
    p.solver.method = method;
    p.solver.rtol = rtol;
    p.solver.atol = rtol;
    p
}
