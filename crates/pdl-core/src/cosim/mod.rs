//! Co-simulation slaves (issue 19, docs/model.md §12): pdl's models advanced by communication
//! steps a host chooses, the integrator adaptive inside each step, events located inside it and
//! never across it, every step ending exactly on its communication point. These are what an FMU
//! (`crates/pdl-fmi`) or any other host steps; they do no I/O.
//!
//! - [`valve`]: the inlet valve and wheel cylinder, its inputs a value and a slope per step.
//! - [`braking`]: the braking plant with its ECU outside, its inputs an ECU command per step.

pub mod braking;
pub mod valve;

pub use braking::{BrakingCosim, BrakingSnapshot, StepEnd};
pub use valve::{ValveCosim, ValveInputs, ValveOutputs};
