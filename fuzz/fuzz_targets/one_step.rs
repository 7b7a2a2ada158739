//! A few milliseconds of integration from an arbitrary state, for every method, on the valve
//! (4 states) and on the braking system (19 states): never a panic; a run that ends without an
//! error ends finite with the core inside its stroke, and a failed run says when.
//!
//! Input layout: byte 0 picks the method, byte 1 the system (bit 0) and how the state is read
//! (bit 1: raw `f64` bits, NaN and ∞ included; otherwise a perturbation of up to ±10 typical
//! magnitudes about the nominal state), then one start time and the state, 8 bytes each.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pdl_core::Params;
use pdl_core::params::Method;
use pdl_core::solver::integrate;
use pdl_core::system::braking::BrakingSystem;
use pdl_core::system::valve::ValveSystem;
use pdl_core::system::{HybridSystem, Vector};

/// Simulated span of each run (s): two controller samples of the braking system.
const SPAN_S: f64 = 2e-3;

fn state<const N: usize>(nominal: Vector<N>, scales: Vector<N>, raw: bool, words: &[u64]) -> Vector<N> {
    let mut y = nominal;
    for (i, w) in words.iter().take(N).enumerate() {
        y[i] = if raw {
            f64::from_bits(*w)
        } else {
            nominal[i] + scales[i] * (*w as u16 as i16) as f64 / 3276.8
        };
    }
    y
}

fn check<S: HybridSystem<N>, const N: usize>(sys: &S, p: &Params, t0: f64, y0: Vector<N>) {
    match integrate(sys, t0, y0, t0 + SPAN_S, &p.solver, &mut ()) {
        Ok(sol) => {
            assert!(sol.y.iter().all(|v| v.is_finite()), "non-finite end state {:?}", sol.y);
            let x = sol.y[0];
            let slack = 1e-6 * p.valve.xm;
            assert!(
                (-slack..=p.valve.xm + slack).contains(&x),
                "core at {x} m outside the stroke"
            );
        }
        Err(failure) => {
            let t = failure.error.t_s();
            assert!(
                t.is_nan() || (t0..=t0 + SPAN_S).contains(&t),
                "failure at {t} s outside the run"
            );
        }
    }
}

fuzz_target!(|data: &[u8]| {
    if data.len() < 2 {
        return;
    }
    let mut p = Params::default();
    p.solver.method = Method::ALL[data[0] as usize % Method::ALL.len()];
    p.solver.max_steps = 5_000;
    let (brake, raw) = (data[1] & 1 == 1, data[1] & 2 == 2);
    let words: Vec<u64> = data[2..]
        .chunks_exact(8)
        .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    let Some((&t_word, rest)) = words.split_first() else {
        return;
    };
    // Start anywhere in the first 3 s (the valve's ramps and the braking run's pedal rise).
    let t0 = (t_word >> 11) as f64 / (1u64 << 53) as f64 * 3.0;
    if brake {
        let sys = BrakingSystem::new(&p);
        let y0 = state(sys.initial_state(), sys.scales(), raw, rest);
        check(&sys, &p, t0, y0);
    } else {
        let sys = ValveSystem::new(&p);
        let y0 = state(sys.initial_state(), sys.scales(), raw, rest);
        check(&sys, &p, t0, y0);
    }
});
