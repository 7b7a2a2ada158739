//! Issue 16, item 1: honest valve KPIs. Every departure from the seat is an opening, latched or
//! not; seat contacts, the time at the open stop and throttling, the dominant modulation period
//! and the last seating are reported (docs/model.md §9).

mod presets;

use pdl_core::params::{MagnetLaw, Params, SeatFilm};
use pdl_core::scenario::ValveScenario;
use pdl_core::system::HybridSystem;
use pdl_core::system::valve::ValveSystem;
use pdl_core::valve_run::{ValveRun, simulate};

fn run(params: &Params) -> ValveRun {
    simulate(params, &mut ()).expect("run finishes")
}

fn lift_off_events(r: &ValveRun) -> u64 {
    let kinds = <ValveSystem as HybridSystem<4>>::EVENT_KINDS;
    r.stats.events[kinds.iter().position(|k| *k == "lift_off").unwrap()]
}

#[test]
fn a_chattering_core_counts_every_opening_not_only_latched_lift_offs() {
    // Light damping (no seat film, a wide balance bore, 0.5 N·s/m in all): the core touches the
    // seat and leaves it again tens of times without being held (the old count, lift-offs from
    // SEATED, said 2).
    let mut p = ValveScenario::Fig7.cases(&presets::flat_valve())[2].params.clone();
    p.valve.seat_film = SeatFilm::None;
    p.valve.balance_bore_d = 3e-3;
    p.valve.b = 0.45;
    let r = run(&p);
    let k = &r.kpis;
    assert!(lift_off_events(&r) <= 2, "latched lift-offs: {}", lift_off_events(&r));
    assert!(k.openings >= 30, "openings {}", k.openings);
    // Each opening starts from a seat contact (the first closing from the open start included).
    assert!(
        k.seat_contacts >= k.openings,
        "{} contacts, {} openings",
        k.seat_contacts,
        k.openings
    );
    // The cycles the trace shows: about 6.5 ms.
    assert!(
        (4e-3..9e-3).contains(&k.modulation_period_s),
        "{}",
        k.modulation_period_s
    );
    // It ends seated just after the ramp (0.6 s); it throttled for a good part of the ramp.
    assert!((0.59..0.65).contains(&k.last_seat_s), "{}", k.last_seat_s);
    assert!(
        k.throttle_time_s > 0.1 && k.throttle_time_s < 0.5,
        "{}",
        k.throttle_time_s
    );
}

#[test]
fn the_flat_valve_opens_as_often_as_it_lifts_off_and_never_reaches_the_open_stop_again() {
    for c in ValveScenario::Fig7.cases(&presets::flat_valve()) {
        let r = run(&c.params);
        assert_eq!(r.kpis.openings, lift_off_events(&r), "{}", c.label);
        assert_eq!(r.kpis.full_open_time_s, 0.0, "{}", c.label);
    }
}

#[test]
fn with_the_reluctance_magnet_the_fully_open_time_grows_with_the_inlet_pressure() {
    let mut base = presets::flat_valve();
    base.valve.magnet = MagnetLaw::Reluctance;
    base.valve.l0 = 3e-3;
    base.valve.balance_bore_d = 1.6e-3;
    let k: Vec<_> = ValveScenario::Fig7
        .cases(&base)
        .iter()
        .map(|c| run(&c.params).kpis)
        .collect();
    let open: Vec<f64> = k.iter().map(|k| k.full_open_time_s).collect();
    assert!(open[0] <= open[1] && open[1] < open[2] && open[2] < open[3], "{open:?}");
    assert!(open[3] > 0.01, "{open:?}");
    // More openings at higher inlet pressure, too.
    assert!(k[1].openings < k[2].openings && k[2].openings < k[3].openings);
}
