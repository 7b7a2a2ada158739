//! A parameter file: parsing never panics; a file that parses and validates writes back to TOML
//! that parses to the same parameters.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pdl_core::Params;

fuzz_target!(|text: &str| {
    let Ok(p) = Params::from_toml_str(text, "<fuzz>") else {
        return;
    };
    if p.validate().is_err() {
        return;
    }
    let again = Params::from_toml_str(&p.to_toml_string(), "<round trip>").expect("written parameters parse");
    assert_eq!(again, p, "parameters change through a TOML round trip");
});
