//! Property tests (issue 7) over random valid parameter sets within physical bounds, for every
//! method: no panic, no NaN, and the invariants hold to what the solver resolves: the core
//! between its stops to 10⁻⁵ of its stroke, fluid volume conserved to 10⁻⁸, the wheel pressure
//! between 0 and the highest inlet pressure to 100 times what the solver resolves of it
//! ([`PRESSURE_SLACK`]), sampled at every step's start, midpoint and end on the dense output.
//!
//! `PROPTEST_CASES` sets the number of valve cases, the braking runs get 1/16 of it (CI: 512 and
//! 32 from a fixed seed); a longer local run with fresh cases:
//! `PROPTEST_CASES=20000 PROPTEST_RNG_SEED=$RANDOM cargo test --release -p pdl-tests --test properties`.

use pdl_core::params::{ControllerKind, Method, Params, Profile};
use pdl_core::scenario::with_pedal;
use pdl_core::solver::{DenseOutput, Recorder};
use pdl_core::system::HybridSystem;
use pdl_core::system::braking::{self, BrakingMode, BrakingSystem};
use pdl_core::system::valve::{self, ValveMode, ValveSystem};
use pdl_core::valve_run::simulate_system;
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

/// Valve cases: `PROPTEST_CASES`, or 512; a braking run costs ~20 valve runs, so it gets
/// 1/16 as many.
fn cases(divisor: u32) -> u32 {
    let valve = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(512);
    (valve / divisor).max(1)
}

/// How far the wheel pressure may leave `[0, p_max]`, in units of what the solver resolves of
/// it: the error control acts on the wheel *volume*, so `p_w` is resolved to
/// `(∂p_w/∂V_w)·(rtol·V_w + atol·scale_V)`, a hundred times `rtol·p_w` where the pads have just
/// touched.
///
/// A local tolerance bounds each step's error, not the global one, which grows over a run: the
/// largest seen in 1 300 valve and 90 braking cases was 19 (Tsit5, valve) and 42 (Tsit5, braking,
/// where the open valve ties p_w to p_m stiffly); the bound is 100 for every method.
const PRESSURE_SLACK: f64 = 100.0;
/// The same for an explicit method while the open inlet equalises the wheel with the pedal in
/// the braking system (see `braking_runs_stay_physical`).
const EXPLICIT_EQUALISATION_SLACK: f64 = 1000.0;

/// The core's stops may be passed by this fraction of the stroke (the position guard is resolved
/// to `atol` times the stroke; the largest seen was 9.8·10⁻⁷, DP5/Tsit5).
const STROKE_SLACK: f64 = 1e-5;

/// Fixed seed for CI (`PROPTEST_RNG_SEED` overrides it) so a CI failure reproduces.
fn config(divisor: u32) -> ProptestConfig {
    let seed = std::env::var("PROPTEST_RNG_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2026);
    // Failures are kept as regression tests of their own (tests/issue_7_*), not in files.
    ProptestConfig {
        cases: cases(divisor),
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// Extremes over every step's start, midpoint and end on the dense output: the core position
/// (m), and how far the wheel pressure leaves `[0, p_max]` in units of its resolution.
struct Range {
    p_max: f64,
    x: (f64, f64),
    pw_excess: f64,
    finite: bool,
}

impl Range {
    fn new(p_max: f64) -> Self {
        Range {
            p_max,
            x: (f64::INFINITY, f64::NEG_INFINITY),
            pw_excess: f64::NEG_INFINITY,
            finite: true,
        }
    }
    /// `pw(v)` is the wheel pressure at volume `v`; `tol_v` the volume the solver resolves there.
    fn see(&mut self, x: f64, vw: f64, tol_v: f64, pw: impl Fn(f64) -> f64, all_finite: bool) {
        self.finite &= all_finite;
        self.x = (self.x.0.min(x), self.x.1.max(x));
        let p = pw(vw);
        let resolution = (pw(vw + tol_v) - pw(vw - tol_v)).abs() / 2.0;
        let outside = (p - self.p_max).max(-p);
        self.pw_excess = self.pw_excess.max(outside / resolution.max(1e-300));
    }
}

struct ValveRange<'a>(&'a ValveSystem, &'a Params, Range);
impl Recorder<4, ValveMode> for ValveRange<'_> {
    fn on_step(&mut self, mode: &ValveMode, dense: &dyn DenseOutput<4>) {
        let (t0, t1) = (dense.t0(), dense.t1());
        let scale = self.0.scales()[valve::VW];
        for t in [t0, 0.5 * (t0 + t1), t1] {
            let y = dense.eval(t);
            let vw = y[valve::VW];
            let tol_v = self.1.solver.rtol * vw.abs() + self.1.solver.atol * scale;
            let pw = |v: f64| self.0.pw_pa(v, mode.segment);
            self.2.see(y[valve::X], vw, tol_v, pw, y.iter().all(|v| v.is_finite()));
        }
    }
}

struct BrakeRange<'a>(&'a BrakingSystem, &'a Params, Range);
impl Recorder<{ braking::N }, BrakingMode> for BrakeRange<'_> {
    fn on_step(&mut self, mode: &BrakingMode, dense: &dyn DenseOutput<{ braking::N }>) {
        let (t0, t1) = (dense.t0(), dense.t1());
        let scale = self.0.scales()[braking::ix::VW];
        for t in [t0, 0.5 * (t0 + t1), t1] {
            let y = dense.eval(t);
            let vw = y[braking::ix::VW];
            let tol_v = self.1.solver.rtol * vw.abs() + self.1.solver.atol * scale;
            let pw = |v: f64| {
                let mut yv = y;
                yv[braking::ix::VW] = v;
                self.0.snapshot(t, &yv, mode).pw_pa
            };
            self.2
                .see(y[braking::ix::X], vw, tol_v, pw, y.iter().all(|v| v.is_finite()));
        }
    }
}

proptest! {
    #![proptest_config(config(1))]

    /// The valve alone over the issue-5 ranges (Table 1 ± 30 % and more), any ramp and current.
    #[test]
    fn valve_runs_stay_physical(
        ks in 250.0..450.0f64,
        ki in 11.0..15.5f64,
        x0 in 2.9e-3..3.3e-3f64,
        xm in 0.2e-3..0.4e-3f64,
        rv in 0.75e-3..0.84e-3f64,
        mass in 1.5e-3..3.0e-3f64,
        pm_mpa in 0.5..6.0f64,
        ramp_s in 0.05..0.8f64,
        current_a in 0.09..0.25f64,
        method in 0..Method::ALL.len(),
        dry in any::<bool>(),
        friction_n in 0.0..0.02f64,
        stiction_ratio in 1.0..2.0f64,
    ) {
        let method = Method::ALL[method];
        let mut p = Params::default();
        (p.valve.ks, p.valve.ki, p.valve.x0, p.valve.xm, p.valve.rv, p.valve.m) = (ks, ki, x0, xm, rv, mass);
        // Half the cases with dry friction and stiction (docs/model.md §2.4), up to 20 / 40 mN.
        if dry {
            (p.valve.friction_n, p.valve.stiction_n) = (friction_n, friction_n * stiction_ratio);
        }
        p.inputs.pm_pa = Profile::Ramp { t_start_s: 0.1, t_end_s: 0.1 + ramp_s, from: 0.0, to: pm_mpa * 1e6 };
        p.inputs.current_a = Profile::Constant { value: current_a };
        p.solver.method = method;
        prop_assume!(p.validate().is_ok());
        let sys = ValveSystem::new(&p);
        let mut range = ValveRange(&sys, &p, Range::new(pm_mpa * 1e6));
        let run = simulate_system(&sys, &p, &mut range);
        prop_assert!(run.is_ok(), "{}: {:?}", method.name(), run.err());
        let k = run.unwrap().kpis;
        let r = range.2;
        prop_assert!(r.finite, "{}: NaN or ∞ in the trajectory", method.name());
        let slack_x = STROKE_SLACK * xm;
        prop_assert!(r.x.0 >= -slack_x && r.x.1 <= xm + slack_x, "{}: x in [{:e}, {:e}] of {xm:e}", method.name(), r.x.0, r.x.1);
        prop_assert!(k.volume_error_rel < 1e-8, "{}: volume error {:e}", method.name(), k.volume_error_rel);
        prop_assert!(r.pw_excess <= PRESSURE_SLACK,
            "{}: p_w leaves [0, p_m] by {:.2} times its resolution", method.name(), r.pw_excess);
        let p_max = pm_mpa * 1e6;
        // The valve limits Δp from above: it opens whenever Δp exceeds the static law (plus
        // the static friction's F_st / A_s), so the final Δp cannot sit above it (a fast ramp
        // may leave it below: the valve cannot take fluid back once the wheel overfilled before
        // the core seated).
        let lim = k.dp_lim_static_pa;
        let band = p.valve.stiction_n / pdl_core::physics::inlet_valve::SeatGeometry::new(&p.valve).pressure_area_m2;
        if lim > 0.0 && p_max > lim + band {
            prop_assert!(k.dp_final_pa <= 1.01 * lim + 1e3 + band, "{}: Δp {} above the static limit {lim} + {band}", method.name(), k.dp_final_pa);
        }
    }
}

proptest! {
    #![proptest_config(config(16))]

    /// The braking system with either controller, any pedal plateau and ramp, vehicle mass and
    /// speed: the car stops, energy and fluid volume close, the core stays in its stroke and the
    /// wheel pressure between 0 and the pedal's.
    #[test]
    fn braking_runs_stay_physical(
        plateau_mpa in 0.5..4.0f64,
        ramp_s in 0.2..2.0f64,
        mass_kg in 1200.0..2200.0f64,
        v0_kmh in 30.0..120.0f64,
        pwm in any::<bool>(),
        method in 0..Method::ALL.len(),
        dry in any::<bool>(),
        friction_n in 0.0..0.02f64,
        voltage_driver in any::<bool>(),
        gain_error in -0.05..0.05f64,
        supply_v in 6.0..16.0f64,
    ) {
        let method = Method::ALL[method];
        let pedal = Profile::Table { points: vec![[1.0, 0.0], [1.0 + ramp_s, plateau_mpa * 1e6]] };
        let mut p = with_pedal(&Params::default(), pedal);
        // A 0.5 MPa pedal stops a 2.2 t car from 120 km/h in about a minute, longer than the
        // scenarios' run limit (found by a long run of this test): give every case the time.
        p.inputs.t_end_s = 150.0;
        p.vehicle.mass = mass_kg;
        p.vehicle.v0_kmh = v0_kmh;
        p.control.controller = if pwm { ControllerKind::Pwm } else { ControllerKind::Pdl };
        p.solver.method = method;
        if dry {
            (p.valve.friction_n, p.valve.stiction_n) = (friction_n, 1.5 * friction_n);
        }
        // The coil's driver (docs/model.md §10.1): either kind, the regulator's gain off by up
        // to 5 %, a supply from a weak battery's 6 V (the regulator then spends long at its
        // limit) to 16 V.
        if voltage_driver {
            p.coil.driver = pdl_core::params::CoilDriver::Voltage;
        }
        (p.coil.gain_error, p.coil.supply_v) = (gain_error, supply_v);
        prop_assume!(p.validate().is_ok());
        let sys = BrakingSystem::new(&p);
        let mut range = BrakeRange(&sys, &p, Range::new(plateau_mpa * 1e6));
        let run = pdl_core::braking_run::simulate(&p, 1.0, &mut range);
        prop_assert!(run.is_ok(), "{}: {:?}", method.name(), run.err());
        let run = run.unwrap();
        let r = range.2;
        prop_assert!(run.stopped, "{}: the car must stop", method.name());
        prop_assert!(r.finite, "{}: NaN or ∞ in the trajectory", method.name());
        let k = run.kpis;
        prop_assert!(k.energy_balance_error_rel < 1e-6, "{}: energy balance {:e}", method.name(), k.energy_balance_error_rel);
        prop_assert!(k.volume_error_rel < 1e-6, "{}: volume {:e}", method.name(), k.volume_error_rel);
        // The supply bounds the coil current, `I ≤ V_s / R(T_0)` (the coil only warms), and the
        // coil warms by its Joule heat alone: not below where it started, and by at most all of
        // `I_max² R(T_max)` over the whole run with none lost to the block.
        let x = k.extremes;
        let reach = supply_v / p.coil.resistance_ohm();
        prop_assert!(x.current_max_a <= reach * (1.0 + 1e-6), "{}: I up to {} A, V_s/R = {reach} A", method.name(), x.current_max_a);
        let heat_bound_k = x.current_max_a.powi(2) * p.coil.resistance_at_ohm(x.coil_temp_max_c)
            * (k.stop_time_s + 1.0) / p.coil.thermal_capacity_j_per_k;
        prop_assert!(x.coil_temp_max_c >= p.coil.temp_c && x.coil_temp_max_c <= p.coil.temp_c + heat_bound_k * (1.0 + 1e-6),
            "{}: coil to {} °C, at most +{heat_bound_k} K", method.name(), x.coil_temp_max_c);
        let xm = p.valve.xm;
        prop_assert!(r.x.0 >= -STROKE_SLACK * xm && r.x.1 <= xm * (1.0 + STROKE_SLACK), "{}: x in [{:e}, {:e}]", method.name(), r.x.0, r.x.1);
        // When the de-energised inlet opens wide the wheel equalises with the pedal with a time
        // constant of about 60 µs (the laminar end of the orifice law, 1 / (∂q/∂Δp · p_w')), far
        // below the 1 ms ECU sample: the explicit methods step at their stability boundary there
        // and p_w oscillates about p_m by up to a few hundred resolutions (1.7 kPa on a 0.52 MPa
        // pedal, DOP853 at rtol 1e-6; docs/model.md §8). Rosenbrock and auto stay within 100.
        let explicit = matches!(method, Method::Dp5 | Method::Tsit5 | Method::Bs3 | Method::Dop853);
        let slack = if explicit { EXPLICIT_EQUALISATION_SLACK } else { PRESSURE_SLACK };
        prop_assert!(r.pw_excess <= slack,
            "{}: p_w leaves [0, p_m] by {:.2} times its resolution", method.name(), r.pw_excess);
    }
}
