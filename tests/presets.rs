//! The committed parameter presets, shared by the test targets that compare against them.

use pdl_core::params::Params;

/// The flat valve of `docs/valve_flat.toml` (linear magnet, 1.2 mm balance bore): the default
/// before the modulating valve, which throttles where the default opens and closes.
pub fn flat_valve() -> Params {
    Params::from_toml_str(include_str!("../docs/valve_flat.toml"), "docs/valve_flat.toml")
        .expect("the committed preset is valid")
}
