//! A pedal file for `pdl hil --scenario FILE.csv`: parsing never panics; a file that parses and
//! validates gives a master-pressure signal that is finite and non-negative everywhere.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pdl_core::Params;
use pdl_core::input::Signal;
use pdl_core::scenario;

fuzz_target!(|text: &str| {
    let Ok(profile) = scenario::pedal_from_csv(text, "<fuzz>") else {
        return;
    };
    let p = scenario::with_pedal(&Params::default(), profile.clone());
    if p.validate().is_err() {
        return;
    }
    let signal = Signal::new(&profile);
    let mut t = -1.0;
    while t < p.inputs.t_end_s {
        let (value, slope) = signal.eval(t);
        assert!(
            value.is_finite() && value >= 0.0 && slope.is_finite(),
            "p_m({t}) = {value}, slope {slope}"
        );
        let next = signal.next_breakpoint(t);
        assert!(next > t, "next breakpoint {next} not after {t}");
        t = next.min(t + 0.37);
    }
});
