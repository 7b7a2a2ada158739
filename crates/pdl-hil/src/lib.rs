//! `pdl-hil`: pdl's braking plant in the loop with an ECU in another process (docs/hil.md).
//!
//! [`protocol`] is the versioned little-endian datagram of CAN FD frames and [`dbc`] the same
//! frames as a DBC file; `server` runs the plant (`pdl plant --udp`): lockstep or paced in real
//! time, with its watchdog and fault counters, its message log; `client` is the ECU's side
//! (`pdl ecu --udp`, Python's `pdl.hil`). Those three and `stats` are the `udp` feature (on by
//! default, POSIX); without it the crate is pure Rust for any target, as the FMU needs.

#[cfg(feature = "udp")]
pub mod client;
pub mod dbc;
pub mod log;
#[cfg(feature = "udp")]
pub mod pacing;
pub mod protocol;
#[cfg(feature = "udp")]
pub mod server;
#[cfg(feature = "udp")]
pub mod stats;
