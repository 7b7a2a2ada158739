//! Regression (issue 7): a core held at the seat with the valve exactly at its limit, where the
//! net lift-off force rests at zero. Checking that guard at the step midpoint fired false
//! lift-off / seat-impact pairs from the interpolant's rounding noise until the run died of an
//! event storm (10⁶ events) with DP5 and Tsit5; found by a random-parameter scan (and a fifth
//! case by the property tests).

mod presets;

use pdl_core::params::{Method, Profile};
use pdl_core::valve_run::simulate;

/// The four cases the scan found and a fifth from `tests/properties.rs`, `(k_s, K_i, x_0, x_m,
/// R_v, m, p_m, ramp, I)` in SI. The fifth: the core's force balance lay within rounding of the
/// seat, it oscillated through the seat by 10⁻¹⁶ m (far below `atol`), and with a zero event
/// threshold each pass fired an impact until the event-rate guard stopped the Tsit5 run at
/// 0.247 s; guards now fire below their resolution floor (docs/model.md §8).
const CASES: [[f64; 9]; 5] = [
    [
        295.81, 13.938, 2.9286e-3, 2.661e-4, 7.9325e-4, 2.819e-3, 5.8576e6, 0.4422, 0.2482,
    ],
    [
        437.61, 15.318, 2.9359e-3, 3.854e-4, 7.9221e-4, 2.482e-3, 4.4025e6, 0.3127, 0.2404,
    ],
    [
        251.90, 14.997, 3.0773e-3, 2.314e-4, 8.1458e-4, 2.776e-3, 4.8045e6, 0.0561, 0.2436,
    ],
    [
        250.06, 13.945, 2.9606e-3, 3.307e-4, 7.9109e-4, 2.955e-3, 5.7191e6, 0.0806, 0.2437,
    ],
    [
        354.291_894_297_586_74,
        15.209_814_871_651_563,
        3.091_462_352_254_024_7e-3,
        2.578_942_333_501_688e-4,
        7.658_561_407_688_559e-4,
        2.104_164_880_092_803_3e-3,
        5.469_640_799_015_179e6,
        0.078_168_594_534_347_31,
        0.243_012_645_969_758_25,
    ],
];

#[test]
fn a_core_held_at_its_limit_does_not_chatter() {
    for c in CASES {
        for method in Method::ALL {
            // The flat valve the cases were found on.
            let mut p = presets::flat_valve();
            // The regression is in the guards, not the damping: without the seat's squeeze film,
            // as the cases were found. (With it, DOP853 grazes the seat 106 times in the fifth
            // case, at its stability boundary in the film's 0.4 ms time constant; the run still
            // ends on the law. docs/model.md §8.)
            p.valve.seat_film = pdl_core::params::SeatFilm::None;
            (p.valve.ks, p.valve.ki, p.valve.x0, p.valve.xm, p.valve.rv, p.valve.m) =
                (c[0], c[1], c[2], c[3], c[4], c[5]);
            p.inputs.pm_pa = Profile::Ramp {
                t_start_s: 0.1,
                t_end_s: 0.1 + c[7],
                from: 0.0,
                to: c[6],
            };
            p.inputs.current_a = Profile::Constant { value: c[8] };
            p.solver.method = method;
            let run = simulate(&p, &mut ()).unwrap_or_else(|e| panic!("{} {c:?}: {e}", method.name()));
            let events = run.stats.total_events();
            assert!(events < 50, "{} {c:?}: {events} events", method.name());
            // The valve ends at its limit: Δp on the static law within 0.1 %.
            let (dp, lim) = (run.kpis.dp_final_pa, run.kpis.dp_lim_static_pa);
            assert!(
                (dp - lim).abs() < 1e-3 * lim,
                "{} {c:?}: Δp {dp} vs {lim}",
                method.name()
            );
        }
    }
}
