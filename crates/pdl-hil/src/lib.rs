//! `pdl-hil`: pdl's braking plant in the loop with an ECU in another process (docs/hil.md).
//!
//! [`protocol`] is the versioned little-endian datagram of CAN FD frames and [`dbc`] the same
//! frames as a DBC file; `server` runs the plant (`pdl plant --udp`): lockstep or paced in real
//! time, with its watchdog and fault counters, its message log; `client` is the ECU's side
//! (`pdl ecu --udp`, Python's `pdl.hil`).

pub mod client;
pub mod dbc;
pub mod log;
pub mod pacing;
pub mod protocol;
pub mod server;
pub mod stats;
