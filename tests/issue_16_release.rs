//! Issue 16, item 3: releasing the pedal releases the wheel. The check valve in parallel with
//! the inlet lets the wheel back to the master cylinder whatever the coil does, and the ECU
//! de-energises the inlet when the driver asks for less than the wheel holds
//! (docs/model.md §2.3, §10.2).

use pdl_core::braking_run::simulate_traced;
use pdl_core::params::{CheckValveModel, ControllerKind, Params, Profile};
use pdl_core::scenario::with_pedal;

/// Pedal 0 → 2 MPa over 1-2.5 s, held, released to 0.2 MPa over 5.0-5.5 s.
fn release_pedal() -> Profile {
    Profile::Table {
        points: vec![[1.0, 0.0], [2.5, 2.0e6], [5.0, 2.0e6], [5.5, 0.2e6]],
    }
}

/// Time (s) after the pedal reaches 0.2 MPa until `p_w` is within 10 kPa of `p_m` and stays there.
fn follow_time_s(p: &Params) -> f64 {
    let traced = simulate_traced(p, 1.0, &mut ());
    let run = traced.run.expect("run finishes");
    assert!(run.kpis.volume_error_rel < 1e-9, "{}", run.kpis.volume_error_rel);
    let c = &traced.columns;
    let last_out = (0..c.t_s.len())
        .filter(|&i| c.t_s[i] >= 5.5 && (c.pw_mpa[i] - c.pm_mpa[i]).abs() > 0.01)
        .map(|i| c.t_s[i])
        .fold(5.5, f64::max);
    last_out - 5.5
}

#[test]
fn a_released_pedal_releases_the_wheel_within_50_ms_under_either_controller() {
    for controller in [ControllerKind::Pdl, ControllerKind::Pwm] {
        let mut p = with_pedal(&Params::default(), release_pedal());
        p.control.controller = controller;
        let t = follow_time_s(&p);
        assert!(t < 0.05, "{controller:?}: p_w follows after {t} s");
        // Either path alone does it: without the check valve the ECU's open inlet releases,
        // and (below) the check valve releases a wheel the ECU keeps energised.
        p.check_valve.model = CheckValveModel::None;
        let t = follow_time_s(&p);
        assert!(t < 0.05, "{controller:?} without the check valve: {t} s");
    }
}

#[test]
fn the_check_valve_alone_brings_the_wheel_to_the_pedal_plus_its_cracking_pressure() {
    // The valve alone, energised at 140 mA, inlet 3.5 MPa → 0.5 MPa: the inlet valve stays shut
    // (Δp < 0 presses its ball into the seat) and the wheel returns through the check valve.
    let mut p = Params::default();
    p.inputs.pm_pa = Profile::Table {
        points: vec![[0.1, 0.0], [0.6, 3.5e6], [0.8, 3.5e6], [1.0, 0.5e6]],
    };
    let k = pdl_core::valve_run::simulate(&p, &mut ()).unwrap().kpis;
    let over = k.pw_final_pa - 0.5e6;
    assert!(
        over > 0.0 && over < p.check_valve.crack_pa + 0.1 * p.check_valve.band_pa,
        "{over}"
    );
    p.check_valve.crack_pa = 0.1e6;
    let k = pdl_core::valve_run::simulate(&p, &mut ()).unwrap().kpis;
    let over_stiff = k.pw_final_pa - 0.5e6;
    assert!(
        over_stiff > over + 0.07e6,
        "a stiffer spring holds more: {over_stiff} vs {over}"
    );
}

/// The accumulator's volume at every step's ends and midpoint (m³).
struct LpaRange(f64, f64);
impl pdl_core::solver::Recorder<{ pdl_core::system::braking::N }, pdl_core::system::braking::BrakingMode> for LpaRange {
    fn on_step(
        &mut self,
        _mode: &pdl_core::system::braking::BrakingMode,
        dense: &dyn pdl_core::solver::DenseOutput<{ pdl_core::system::braking::N }>,
    ) {
        let (t0, t1) = (dense.t0(), dense.t1());
        for t in [t0, 0.5 * (t0 + t1), t1] {
            let v = dense.eval(t)[pdl_core::system::braking::ix::VLPA];
            (self.0, self.1) = (self.0.min(v), self.1.max(v));
        }
    }
}

fn panic_stop(controller: ControllerKind) -> Params {
    let mut p = with_pedal(
        &Params::default(),
        Profile::Table {
            points: vec![[1.0, 0.0], [1.3, 6.0e6]],
        },
    );
    p.control.controller = controller;
    p
}

#[test]
fn in_a_6_mpa_panic_stop_the_accumulator_stays_within_its_stops_and_the_pump_empties_it() {
    for controller in [ControllerKind::Pdl, ControllerKind::Pwm] {
        let p = panic_stop(controller);
        let mut range = LpaRange(f64::INFINITY, f64::NEG_INFINITY);
        let run = pdl_core::braking_run::simulate(&p, 1.0, &mut range).expect("run finishes");
        // Within its stops to the solver's resolution of the volume (atol × clearance volume).
        let tol = p.solver.atol * p.caliper.aw * p.caliper.xwm;
        assert!(range.0 >= -2.0 * tol, "{controller:?}: V_lpa down to {:e}", range.0);
        assert!(
            range.1 <= p.lpa.capacity_m3 + 2.0 * tol,
            "{controller:?}: V_lpa up to {:e}",
            range.1
        );
        assert!(run.kpis.volume_error_rel < 1e-9);
    }
    // PDL's releases are small: the pump has returned them by the end, the accumulator is empty.
    let p = panic_stop(ControllerKind::Pdl);
    let tol = p.solver.atol * p.caliper.aw * p.caliper.xwm;
    let run = pdl_core::braking_run::simulate(&p, 1.0, &mut ()).unwrap();
    assert!(
        (run.kpis.lpa_volume_cm3 * 1e-6).abs() <= 2.0 * tol,
        "{} cm³",
        run.kpis.lpa_volume_cm3
    );
    // PWM releases through the outlet until the accumulator is full (its stop, an event); the
    // pump takes some of it back by the end of the stop (2.32 of 2.50 cm³ left with the
    // current-regulated driver and PWM at 500 Hz; half before), and with no pump it all stays.
    let mut p = panic_stop(ControllerKind::Pwm);
    let run = pdl_core::braking_run::simulate(&p, 1.0, &mut ()).unwrap();
    assert!(
        run.stats.events[event_index("lpa_full")] >= 1,
        "PWM's panic stop fills the accumulator"
    );
    let pumped = run.kpis.lpa_volume_cm3 * 1e-6;
    p.pump.model = pdl_core::params::PumpModel::None;
    let run = pdl_core::braking_run::simulate(&p, 1.0, &mut ()).unwrap();
    let kept = run.kpis.lpa_volume_cm3 * 1e-6;
    assert!(
        kept > 0.9 * p.lpa.capacity_m3 && pumped < 0.97 * kept,
        "{pumped:e} vs {kept:e} m³"
    );
}

fn event_index(kind: &str) -> usize {
    use pdl_core::system::HybridSystem;
    <pdl_core::system::braking::BrakingSystem as HybridSystem<{ pdl_core::system::braking::N }>>::EVENT_KINDS
        .iter()
        .position(|k| *k == kind)
        .unwrap()
}

#[test]
fn in_a_6_mpa_panic_stop_pdl_never_brakes_more_than_5_percent_above_the_demand() {
    let traced = simulate_traced(&panic_stop(ControllerKind::Pdl), 1.0, &mut ());
    traced.run.expect("run finishes");
    let c = &traced.columns;
    // After the first 200 ms from the pedal, while the driver brakes: regeneration plus friction
    // (p_regen + p_w, eq 32) against the demand p_m.
    let worst = (0..c.t_s.len())
        .filter(|&i| c.t_s[i] > 1.2 && c.pm_mpa[i] > 0.5)
        .map(|i| c.p_equiv_mpa[i] / c.pm_mpa[i] - 1.0)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(worst < 0.05, "PDL over-brakes by {:.1} %", 100.0 * worst);
}
