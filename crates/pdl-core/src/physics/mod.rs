//! Pure component laws with their analytic partial derivatives.
//!
//! No integrator, no I/O and no allocation here: each law is small enough to check against a hand
//! calculation, and each returns the derivatives the solver's analytic Jacobian needs.

pub mod accumulator;
pub mod caliper;
pub mod inlet_valve;
pub mod magnet;
pub mod orifice;
