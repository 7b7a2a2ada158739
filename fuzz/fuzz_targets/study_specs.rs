//! Study specifications as typed on the command line or in a tolerance file: `--param` axes,
//! `--tol` tolerances, `--tolerances` files and `--spec` yield ranges. Parsing never panics;
//! whatever parses is usable: finite axis values, finite quantiles inside the stated bounds.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pdl_core::Params;
use pdl_core::batch::design::{Axis, Distribution, Tolerance};
use pdl_core::batch::summary::Spec;

fuzz_target!(|text: &str| {
    let nominal = Params::default();
    if let Ok(axis) = Axis::parse(text, &nominal) {
        assert!(!axis.values.is_empty());
        assert!(axis.values.iter().all(|v| v.is_finite()), "{text}: {:?}", axis.values);
    }
    let mut tolerances: Vec<Tolerance> = Tolerance::parse(text, &nominal).into_iter().collect();
    if let Ok(file) = Tolerance::parse_file(text, "<fuzz>", &nominal) {
        tolerances.extend(file);
    }
    for t in &tolerances {
        for u in [1e-9, 0.01, 0.5, 0.99, 1.0 - 1e-9] {
            let x = t.dist.quantile(u);
            assert!(x.is_finite(), "{}: quantile({u}) = {x}", t.spec);
            if let Distribution::Unif { lo, hi } | Distribution::Truncnorm { lo, hi, .. } = t.dist {
                assert!(
                    lo <= x && x <= hi,
                    "{}: quantile({u}) = {x} outside [{lo}, {hi}]",
                    t.spec
                );
            }
        }
    }
    let metrics = ["dp_final_mpa".to_string(), "rmse_mpa".to_string()];
    if let Ok(spec) = Spec::parse(text, &metrics) {
        assert!(spec.lo <= spec.hi);
    }
});
