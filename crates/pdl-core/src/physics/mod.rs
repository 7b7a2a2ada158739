//! Pure component laws with their analytic partial derivatives where the solver needs them.
//!
//! No integrator, no I/O and no allocation here: each law is small enough to check against a hand
//! calculation, and each returns the derivatives the solver's analytic Jacobian needs.

pub mod accumulator;
pub mod battery;
pub mod caliper;
pub mod check_valve;
pub mod coil;
pub mod damping;
pub mod fluid;
pub mod inlet_valve;
pub mod magnet;
pub mod motor;
pub mod orifice;
pub mod tyre;
pub mod vehicle;
