//! `pdl-fmi`: pdl's valve and braking plant as Co-Simulation FMUs of FMI 2.0 and 3.0 (issue
//! 19, docs/model.md §12.3), one library for both models and both versions: the GUID (the
//! instantiation token) the host passes tells which model, the function it calls which version.
//!
//! The C APIs of the standard's `fmi2Functions.h` ([`fmi2`]) and `fmi3Functions.h` ([`fmi3`]),
//! written by hand against them (no bindgen, so the build needs no libclang; `fmi-export` is
//! FMI 3.0 only and declares variables by a derive macro, pdl's come from its registry):
//! every function each standard lists. Each checks its instance, its phase and its arguments,
//! logs the reason of every error through the host's logger, and returns success only for what
//! it did. No panic crosses the boundary: each body runs under `catch_unwind`, a panic is
//! `fmi2Fatal` / `fmi3Fatal` with its message logged. [`instance`] is what both share.
//!
//! `unsafe` is allowed in this crate alone: a C ABI hands over raw pointers, and each use says
//! what the standard guarantees about it.

#![allow(unsafe_code)]

pub mod fmi2;
pub mod fmi3;
pub mod instance;
pub mod model;
pub mod slave;

pub use fmi2::*;
pub use instance::resource_dir;

/// `fmi2Status` and `fmi3Status` (the same values).
pub type Status = std::ffi::c_int;
/// `fmi2OK`.
pub const OK: Status = 0;
/// `fmi2Warning`.
pub const WARNING: Status = 1;
/// `fmi2Discard`.
pub const DISCARD: Status = 2;
/// `fmi2Error`.
pub const ERROR: Status = 3;
/// `fmi2Fatal`.
pub const FATAL: Status = 4;
