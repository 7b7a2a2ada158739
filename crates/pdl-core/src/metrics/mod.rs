//! Key performance indicators of a finished run (docs/model.md §9), computed while it runs, and
//! the vocabulary that names them for every surface.

pub mod braking;
pub mod keys;
pub mod validity;
pub mod valve;

pub use valve::{KPI_HISTORY, KpiTracker, ValveKpis};
