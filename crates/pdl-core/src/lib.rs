//! `pdl-core`: simulation of pressure-difference-limiting (PDL) brake valves.
//!
//! Layers, each depending only on those before it: [`error`], [`limits`], [`csv_in`], [`params`] (plain
//! data) → [`physics`] (component laws), [`input`] → [`control`] (the ECU) → [`system`] (hybrid
//! ODE systems) → [`solver`] (the integrator) → [`metrics`] (KPIs and their vocabulary) →
//! [`trace`] → [`scenario`] → [`valve_run`], [`braking_run`] (runs and their summary tables) →
//! [`fit`] (end-of-line calibration) → [`batch`] (studies) → [`trace_fit`] (the dynamic fit on
//! the batch engine). See `ARCHITECTURE.md` (the order, checked against the imports) and
//! `docs/model.md` (the specification).
//!
//! ```
//! let params = pdl_core::params::Params::default();
//! let run = pdl_core::valve_run::simulate(&params, &mut ()).unwrap();
//! // The 140 mA valve limits Δp near the static law's 1.17 MPa.
//! assert!((run.kpis.dp_final_pa * 1e-6 - 1.17).abs() < 0.06);
//! ```

pub mod batch;
pub mod braking_run;
pub mod control;
pub mod cosim;
pub mod csv_in;
pub mod error;
pub mod fit;
pub mod trace_fit;

pub mod input;
pub mod lanes;
pub mod limits;
pub mod metrics;
pub mod params;
pub mod physics;
pub mod plant;
pub mod scenario;
pub mod solver;
pub mod system;
pub mod trace;
pub mod valve_run;

pub use error::{ParamError, PdlError, SolverError};
pub use params::Params;
