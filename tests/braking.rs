//! The regenerative braking system: conservation laws, the paper's Table 3 in kind, signs.

use pdl_core::braking_run::{BrakingRun, simulate};
use pdl_core::params::{ControllerKind, Params, Profile, TyreModel};
use pdl_core::scenario::{BrakingScenario, PEDAL_TIME_S, with_pedal};
use pdl_core::solver::Recorder;
use pdl_core::system::Vector;
use pdl_core::system::braking::{BrakingMode, N, event, ix};

fn run(sc: BrakingScenario, controller: ControllerKind) -> BrakingRun {
    let mut p = sc.params(&Params::default());
    p.control.controller = controller;
    simulate(&p, PEDAL_TIME_S, &mut ()).expect("braking run finishes")
}

#[test]
fn energy_and_fluid_volume_close_in_every_scenario() {
    for sc in BrakingScenario::ALL {
        for c in [ControllerKind::Pdl, ControllerKind::Pwm] {
            let r = run(sc, c);
            let k = r.kpis;
            assert!(r.stopped, "{sc:?} {c:?}: the car must stop");
            assert!(
                k.energy_balance_error_rel < 1e-6,
                "{sc:?} {c:?}: energy balance {}",
                k.energy_balance_error_rel
            );
            assert!(k.volume_error_rel < 1e-6, "{sc:?} {c:?}: volume {}", k.volume_error_rel);
            let e = k.energy;
            // Every loss is a loss: none may be negative (a sign error would show here).
            for (name, v) in [
                ("friction", e.friction),
                ("aero", e.aero),
                ("rolling", e.rolling),
                ("slip", e.slip),
                ("motor", e.motor_loss),
                ("battery loss", e.battery_loss),
                ("battery", e.battery),
            ] {
                assert!(v >= 0.0, "{sc:?} {c:?}: {name} = {v}");
            }
            // The car stops: almost no kinetic energy is left.
            assert!(e.kinetic_end < 1e-3 * e.kinetic_start);
            // Motor losses are (1 − η)/η of what reaches the battery terminals.
            let terminals = e.battery + e.battery_loss;
            assert!((e.motor_loss - terminals * (1.0 - 0.9) / 0.9).abs() < 1e-6 * terminals);
        }
    }
}

#[test]
fn pdl_beats_the_tuned_pwm_where_the_demand_moves_and_decelerates_like_the_paper() {
    for sc in BrakingScenario::ALL {
        let (pwm, pdl) = (run(sc, ControllerKind::Pwm).kpis, run(sc, ControllerKind::Pdl).kpis);
        let improvement = 1.0 - pdl.rmse_mpa / pwm.rmse_mpa;
        println!(
            "{sc:?}: PWM {:.3e} PDL {:.3e} MPa, improvement {:.1} %",
            pwm.rmse_mpa,
            pdl.rmse_mpa,
            100.0 * improvement
        );
        // Table 3: the paper's 77-90 %. With the current-regulated driver (docs/model.md §10.1)
        // the coil's L/R no longer slows PWM, and PWM retuned for it (500 Hz) beats PDL in the
        // mild scenario (−17 %); PDL still wins the medium and dynamic ones by 25-26 % (§10.3).
        if sc == BrakingScenario::Mild {
            assert!(improvement < 0.0, "{sc:?}: improvement {improvement}");
        } else {
            assert!(improvement >= 0.2, "{sc:?}: improvement {improvement}");
        }
        // And PDL's own error is the paper's in size: 3.1 / 5.4 / 2.9e-3 MPa there.
        let (_, (_, paper_rmse)) = sc.paper_table3();
        assert!(
            pdl.rmse_mpa < 2.0 * paper_rmse,
            "{sc:?}: {} vs {paper_rmse}",
            pdl.rmse_mpa
        );
        let (_, (paper_decel, _)) = sc.paper_table3();
        assert!(
            (pdl.mean_decel_mps2 / paper_decel - 1.0).abs() <= 0.10,
            "{sc:?}: {} vs {paper_decel}",
            pdl.mean_decel_mps2
        );
        // The sensorless estimate p_m − p_regen tracks p_w.
        assert!(pdl.pw_estimate_rmse_mpa < 0.02, "{sc:?}: {}", pdl.pw_estimate_rmse_mpa);
    }
}

/// Inlet current and motor state at every ECU sample.
#[derive(Default)]
struct Trace(Vec<(f64, f64, f64, f64, f64)>);

impl Recorder<N, BrakingMode> for Trace {
    fn on_event(&mut self, t: f64, kind: usize, _: &Vector<N>, y: &Vector<N>, m: &BrakingMode) {
        if kind == event::CONTROL_SAMPLE {
            self.0.push((
                t,
                m.ctrl.inlet_current_a,
                y[ix::TORQUE],
                y[ix::SPEED],
                m.ctrl.torque_cmd_nm,
            ));
        }
    }
}

#[test]
fn mild_pdl_current_band_and_the_end_of_regeneration() {
    let p = BrakingScenario::Mild.params(&Params::default());
    let mut trace = Trace::default();
    let r = simulate(&p, PEDAL_TIME_S, &mut trace).unwrap();
    // On the 2 MPa plateau, while regeneration is fully available (above the 15 km/h fade), the
    // PDL current stays in the paper's band; in the fade it falls with p_regen to 88 mA, then 0.
    let plateau: Vec<f64> = trace
        .0
        .iter()
        .filter(|s| s.0 >= 2.5 && s.4 > 0.0 && s.3 * 3.6 > 15.0)
        .map(|s| s.1 * 1e3)
        .collect();
    assert!(plateau.len() > 1000);
    for i in &plateau {
        assert!((140.0..=190.0).contains(i), "current {i} mA on the plateau");
    }
    // Regeneration fades out at low speed (below 15 km/h, none below 5 km/h) and the valve
    // opens fully (0 mA) for the friction brake to take over.
    let last_regen = trace.0.iter().rev().find(|s| s.2 > 0.1).unwrap();
    assert!(last_regen.3 * 3.6 < 6.0, "regen until {} km/h", last_regen.3 * 3.6);
    // (Regeneration starts with the pedal: the motor covers the demand while the pads pre-fill.)
    assert!(
        trace
            .0
            .iter()
            .filter(|s| s.0 > 1.1 && s.3 * 3.6 > 16.0)
            .all(|s| s.4 > 0.0),
        "regen above the fade"
    );
    assert_eq!(r.kpis.current_final_ma, 0.0);
}

#[test]
fn signs_coasting_friction_only_and_the_no_slip_option() {
    // No pedal: the car coasts on aero and rolling resistance alone, nothing is recovered.
    let base = Params::default();
    let mut p = with_pedal(&base, Profile::Constant { value: 0.0 });
    p.inputs.t_end_s = 3.0;
    let r = simulate(&p, 0.0, &mut ()).unwrap();
    let v0 = base.vehicle.v0_kmh / 3.6;
    let v_mid = 0.5 * (v0 + r.y_end[ix::SPEED]);
    let drag = 0.5 * 1.2 * 0.32 * 2.4 * v_mid * v_mid + 0.01 * 1250.0 * 9.81;
    // The wheels and the motor rotor decelerate with the car: their inertia adds J/r² to the mass.
    let j_total = 4.0 * 0.8 + 0.0235 * (3.79f64 * 2.1).powi(2);
    let expected = drag / (1250.0 + j_total / 0.295f64.powi(2));
    let decel = (v0 - r.y_end[ix::SPEED]) / 3.0;
    assert!(
        (decel / expected - 1.0).abs() < 0.01,
        "coasting {decel} vs {expected} m/s²"
    );
    assert!(r.kpis.energy.battery.abs() < 1e-9 && r.kpis.energy.friction.abs() < 1e-6);
    // No motor: friction alone meets the same demand, and nothing reaches the battery.
    let mut p = BrakingScenario::Medium.params(&base);
    p.motor.t_peak_nm = 0.0;
    let friction_only = simulate(&p, PEDAL_TIME_S, &mut ()).unwrap().kpis;
    assert_eq!(friction_only.energy_recovered_wh, 0.0);
    // Without regen p_equiv = p_w, which lags p_m only while the caliper takes up its clearance.
    assert!(friction_only.rmse_mpa < 0.03, "{}", friction_only.rmse_mpa);
    let with_regen = run(BrakingScenario::Medium, ControllerKind::Pdl).kpis;
    assert!((friction_only.mean_decel_mps2 / with_regen.mean_decel_mps2 - 1.0).abs() < 0.05);
    // No-slip tyres: within a few per cent of the Magic Formula result.
    let mut p = BrakingScenario::Medium.params(&base);
    p.tyre.model = TyreModel::NoSlip;
    let no_slip = simulate(&p, PEDAL_TIME_S, &mut ()).unwrap().kpis;
    assert!((no_slip.mean_decel_mps2 / with_regen.mean_decel_mps2 - 1.0).abs() < 0.03);
    assert!(no_slip.energy.slip.abs() < 1e-6 * no_slip.energy.kinetic_start);
}

/// After every controller sample and PWM edge of a braking run, the right-hand side the system
/// patches from the one before the breakpoint equals a full evaluation bit for bit (a row the
/// patch forgot, or one it should not keep, would differ), for both controllers and in every
/// row; the patch declines with the direct coil model, whose samples jump the state.
#[test]
fn the_patched_right_hand_side_after_a_breakpoint_is_the_full_one() {
    use pdl_core::params::CoilModel;
    use pdl_core::solver::{DenseOutput, integrate};
    use pdl_core::system::HybridSystem;
    use pdl_core::system::braking::BrakingSystem;

    struct Check<'a> {
        sys: &'a BrakingSystem,
        mode_before: Option<BrakingMode>,
        checked: usize,
    }
    impl Recorder<N, BrakingMode> for Check<'_> {
        fn on_step(&mut self, mode: &BrakingMode, _: &dyn DenseOutput<N>) {
            self.mode_before = Some(*mode);
        }
        fn on_event(&mut self, t: f64, kind: usize, before: &Vector<N>, after: &Vector<N>, mode: &BrakingMode) {
            let Some(mode_before) = self.mode_before.take() else {
                return;
            };
            if !(kind == event::CONTROL_SAMPLE || kind == event::COMMAND_EDGE || kind == event::OUTLET_SWITCH) {
                return;
            }
            assert_eq!(before, after, "a sample with the first-order coil leaves the state");
            let mut f = self.sys.rhs(t, before, &mode_before);
            assert!(self.sys.patch_rhs(t, after, mode, &mut f));
            let full = self.sys.rhs(t, after, mode);
            for i in 0..N {
                assert_eq!(
                    f[i].to_bits(),
                    full[i].to_bits(),
                    "row {i} at t = {t} s: {} vs {}",
                    f[i],
                    full[i]
                );
            }
            self.checked += 1;
        }
    }

    for controller in [ControllerKind::Pdl, ControllerKind::Pwm] {
        let mut p = BrakingScenario::Medium.params(&Params::default());
        p.control.controller = controller;
        let sys = BrakingSystem::new(&p);
        let mut check = Check {
            sys: &sys,
            mode_before: None,
            checked: 0,
        };
        integrate(&sys, 0.0, sys.initial_state(), p.inputs.t_end_s, &p.solver, &mut check).expect("run");
        assert!(
            check.checked > 3000,
            "{controller:?}: {} breakpoints checked",
            check.checked
        );

        p.coil.model = CoilModel::Direct;
        let direct = BrakingSystem::new(&p);
        let mut f = direct.rhs(0.5, &direct.initial_state(), &check_mode(&direct));
        assert!(!direct.patch_rhs(0.5, &direct.initial_state(), &check_mode(&direct), &mut f));
    }

    fn check_mode(sys: &BrakingSystem) -> BrakingMode {
        let mut y = sys.initial_state();
        sys.initial_mode(0.0, &mut y)
    }
}

/// The braking system's Jacobian (forward differences that reuse the tyres' friction where a
/// column cannot move it) agrees with central differences of the full right-hand side along a
/// run, column by column, to 1e-3 of each column in all but one column in 500 compared (1 of 909),
/// and to 1e-2 in every one. Where the regularised orifice law bends at Δp ≈ 0 a forward
/// difference errs by its truncation `h f''/2`: at one midpoint of the run (t = 10.013 s, the
/// core's acceleration in `V_w`) 3.6e-3, falling tenfold with each tenfold smaller step
/// (3.6e-4, 3.6e-5), so the curvature, not the Jacobian, is what differs there; before issue
/// 20's crossing rule moved the steps (docs/model.md §8) the largest seen was 3.6e-4. With a
/// stroke-sized step for the core's column it was 5e-2 just off the seat, where the slot flow
/// bends as x². A column that wrongly kept the tyres fixed loses the Magic Formula's slope and
/// differs by 100 % (tried: the rear wheel's column).
#[test]
fn the_braking_jacobian_matches_central_differences_of_the_full_rhs() {
    use pdl_core::solver::{DenseOutput, integrate};
    use pdl_core::system::braking::BrakingSystem;
    use pdl_core::system::{HybridSystem, Matrix};

    struct Check<'a> {
        sys: &'a BrakingSystem,
        steps: usize,
        worst: f64,
        /// Columns compared, and those that differ by more than 1e-3.
        columns: usize,
        over_1e3: usize,
    }
    impl Recorder<N, BrakingMode> for Check<'_> {
        fn on_step(&mut self, mode: &BrakingMode, dense: &dyn DenseOutput<N>) {
            self.steps += 1;
            if !self.steps.is_multiple_of(97) {
                return;
            }
            let t = 0.5 * (dense.t0() + dense.t1());
            let y = dense.eval(t);
            let (mut jac, mut dfdt) = (Matrix::<N>::zeros(), Vector::<N>::zeros());
            self.sys.rhs_jac(t, &y, mode, &mut jac, &mut dfdt);
            let scales = self.sys.scales();
            for j in 0..N {
                // The core's step is relative to x down to a thousandth of the stroke, as the
                // Jacobian's (just off the seat the slot flow bends as x²).
                let floor = if j == ix::X { 1e-3 * scales[j] } else { scales[j] };
                let h = 1e-7 * y[j].abs().max(floor);
                let (mut yp, mut ym) = (y, y);
                yp[j] += h;
                ym[j] -= h;
                // A volume or a stroke at its stop (0) is differenced into the side it can
                // take, to second order: `(4 (f(y + h) − f(y)) − (f(y + 2h) − f(y))) / 2h`.
                let central = if matches!(j, ix::X | ix::VLPA) && ym[j] < 0.0 {
                    let mut y2 = y;
                    y2[j] += 2.0 * h;
                    let f0 = self.sys.rhs(t, &y, mode);
                    ((self.sys.rhs(t, &yp, mode) - f0) * 4.0 - (self.sys.rhs(t, &y2, mode) - f0)) / (2.0 * h)
                } else {
                    (self.sys.rhs(t, &yp, mode) - self.sys.rhs(t, &ym, mode)) / (2.0 * h)
                };
                // Both columns in the units of the states: `∂f_i/∂y_j · scale_j / scale_i`.
                let norm = (0..N)
                    .map(|i| (central[i] * scales[j] / scales[i]).abs())
                    .fold(0.0, f64::max);
                let diff = (0..N)
                    .map(|i| ((jac[(i, j)] - central[i]) * scales[j] / scales[i]).abs())
                    .fold(0.0, f64::max);
                if norm > 1e-9 {
                    self.worst = self.worst.max(diff / norm);
                    self.columns += 1;
                    if diff > 1e-3 * norm {
                        self.over_1e3 += 1;
                    }
                }
            }
        }
    }

    let p = BrakingScenario::Mild.params(&Params::default());
    let sys = BrakingSystem::new(&p);
    let mut check = Check {
        sys: &sys,
        steps: 0,
        worst: 0.0,
        columns: 0,
        over_1e3: 0,
    };
    integrate(&sys, 0.0, sys.initial_state(), p.inputs.t_end_s, &p.solver, &mut check).expect("run");
    assert!(check.steps > 5000, "{} steps", check.steps);
    println!(
        "worst relative column difference {:.3e}; {} of {} columns over 1e-3",
        check.worst, check.over_1e3, check.columns
    );
    assert!(check.worst < 1e-2, "worst relative column difference {:e}", check.worst);
    assert!(
        check.over_1e3 * 500 <= check.columns,
        "{} of {} columns differ by more than 1e-3",
        check.over_1e3,
        check.columns
    );
}

/// The default valve snaps open below its stable Δp (docs/model.md §2, §7), so PDL engages and
/// holds it at no less than `(1 + control.stable_margin)` times that Δp (§10.2): the current
/// after the pre-fill never falls below the law's current at the floor until regeneration
/// fades, and without the margin the blend error is several times larger.
#[test]
fn pdl_engages_a_snap_acting_valve_at_its_stable_floor() {
    use pdl_core::braking_run::simulate_traced;
    use pdl_core::physics::inlet_valve::{current_for_dp_limit_a, min_stable_dp_pa};
    let p = BrakingScenario::Mild.params(&Params::default());
    let stable = min_stable_dp_pa(&p.valve);
    assert!(
        (0.3e6..0.4e6).contains(&stable),
        "the default valve snaps below {stable} Pa"
    );
    let floor_ma = 1e3 * current_for_dp_limit_a(&p.valve, (1.0 + p.control.stable_margin) * stable);
    let traced = simulate_traced(&p, PEDAL_TIME_S, &mut ());
    let rmse = traced.run.expect("run finishes").kpis.rmse_mpa;
    let c = &traced.columns;
    let engaged = (0..c.t_s.len()).find(|&i| c.i_ma[i] > 0.0).expect("the inlet engages");
    // From the engagement until the motor's share starts to fade (9 s in mild).
    let lowest = (engaged..c.t_s.len())
        .filter(|&i| c.t_s[i] < 9.0)
        .map(|i| c.i_ma[i])
        .fold(f64::INFINITY, f64::min);
    // (The trace has the coil current, which reaches the command through its L/R.)
    assert!(
        lowest >= floor_ma * (1.0 - 1e-6),
        "{lowest} mA below the floor's {floor_ma} mA"
    );
    // The spring alone would take 88 mA: the floor is well above it.
    assert!(floor_ma > 110.0, "{floor_ma}");
    let mut bare = p.clone();
    bare.control.stable_margin = 0.0;
    let bare_rmse = simulate(&bare, PEDAL_TIME_S, &mut ()).unwrap().kpis.rmse_mpa;
    assert!(bare_rmse > 3.0 * rmse, "margin 0: {bare_rmse} vs {rmse} MPa");
}

#[test]
fn dry_friction_the_ecu_does_not_know_costs_open_loop_pdl_and_not_closed_loop_pwm() {
    // The PDL ECU sets a Δp limit by the inverse law, open loop; dry friction puts the valve's
    // true limit anywhere within ±F_st / A_s of it (8.5 kPa at 5 mN). PWM measures p_w and
    // corrects (docs/model.md §2.4).
    let with_friction = |c: ControllerKind, f: f64| {
        let mut p = BrakingScenario::Mild.params(&Params::default());
        p.control.controller = c;
        (p.valve.friction_n, p.valve.stiction_n) = (f, f);
        let r = simulate(&p, PEDAL_TIME_S, &mut ()).expect("braking run finishes");
        assert!(r.kpis.volume_error_rel < 1e-6);
        r.kpis.rmse_mpa
    };
    let (pdl0, pdl1) = (
        with_friction(ControllerKind::Pdl, 0.0),
        with_friction(ControllerKind::Pdl, 5e-3),
    );
    let (pwm0, pwm1) = (
        with_friction(ControllerKind::Pwm, 0.0),
        with_friction(ControllerKind::Pwm, 5e-3),
    );
    println!("PDL {pdl0:.3e} → {pdl1:.3e} MPa, PWM {pwm0:.3e} → {pwm1:.3e} MPa");
    assert!(pdl1 > 1.5 * pdl0, "PDL {pdl0} → {pdl1}");
    assert!((pwm1 / pwm0 - 1.0).abs() < 0.1, "PWM {pwm0} → {pwm1}");
}

#[test]
fn the_ecu_calibration_and_the_plant_are_separate_paths() {
    // docs/model.md §10.4: `valve.*` is the valve on the bench, `ecu.*` what the PDL ECU
    // believes of it; by default the ECU holds the default valve's nominal calibration.
    let mild = |set: &dyn Fn(&mut Params)| {
        let mut p = BrakingScenario::Mild.params(&Params::default());
        set(&mut p);
        simulate(&p, PEDAL_TIME_S, &mut ()).expect("braking run finishes").kpis
    };
    let nominal = mild(&|_| {});
    let oracle = mild(&|p| p.ecu.model = pdl_core::params::EcuModel::Plant);
    assert_eq!(
        nominal.rmse_mpa, oracle.rmse_mpa,
        "the nominal calibration is the default valve's"
    );
    // A plant whose K_i is 3 % low: the calibrated ECU commands the nominal current, the valve
    // limits a smaller Δp, the wheel brakes harder than the split wants.
    let ki = 0.97 * Params::default().valve.ki;
    let weak = mild(&|p| p.valve.ki = ki);
    assert!(
        weak.rmse_mpa > 10.0 * nominal.rmse_mpa,
        "{} vs {}",
        weak.rmse_mpa,
        nominal.rmse_mpa
    );
    assert!(weak.mean_decel_mps2 > nominal.mean_decel_mps2 + 0.05);
    // An ECU that knows the plant (the oracle, or its K_i set to the plant's) does not see it.
    let knows = mild(&|p| (p.valve.ki, p.ecu.model) = (ki, pdl_core::params::EcuModel::Plant));
    let tracks = mild(&|p| (p.valve.ki, p.ecu.ki) = (ki, ki));
    assert!(
        (knows.rmse_mpa / nominal.rmse_mpa - 1.0).abs() < 1e-5,
        "{}",
        knows.rmse_mpa
    );
    assert_eq!(knows.rmse_mpa, tracks.rmse_mpa);
    // The ECU's belief alone: K_i believed 3 % high commands too little current (more friction,
    // a harder stop), 3 % low too much (a softer one).
    let high = mild(&|p| p.ecu.ki = 1.03 * p.valve.ki);
    let low = mild(&|p| p.ecu.ki = 0.97 * p.valve.ki);
    assert!(
        high.mean_decel_mps2 > nominal.mean_decel_mps2 + 0.05,
        "{}",
        high.mean_decel_mps2
    );
    assert!(
        low.mean_decel_mps2 < nominal.mean_decel_mps2 - 0.05,
        "{}",
        low.mean_decel_mps2
    );
    assert!(high.current_max_ma < nominal.current_max_ma && low.current_max_ma > nominal.current_max_ma);
    // The coil: a current regulator does not use the resistance the ECU believes ...
    let hot_belief = mild(&|p| p.ecu.coil_r_ohm = 1.02 * p.coil.r_ohm);
    assert_eq!(hot_belief.rmse_mpa, nominal.rmse_mpa);
    // ... but a voltage driver that believes it 2 % high applies 2 % more voltage, so 2 % more
    // current flows than commanded, the valve limits more Δp and the wheel brakes less.
    let voltage = |p: &mut Params| p.coil.driver = pdl_core::params::CoilDriver::Voltage;
    let v_nominal = mild(&voltage);
    let v_hot_belief = mild(&|p| {
        voltage(p);
        p.ecu.coil_r_ohm = 1.02 * p.coil.r_ohm;
    });
    assert!(
        v_hot_belief.mean_decel_mps2 < v_nominal.mean_decel_mps2 - 0.03,
        "{}",
        v_hot_belief.mean_decel_mps2
    );
    assert!(v_hot_belief.rmse_mpa > 10.0 * v_nominal.rmse_mpa);
}

#[test]
fn the_estimate_s_hydraulics_are_the_ecu_s_own_too() {
    // docs/model.md §10.4: the sensorless estimate integrates the ECU's caliper, outlet,
    // accumulator and pump (`ecu.caliper.*`, ...), not the plant's: a stiffer plant caliper
    // moves the plant only.
    let mild = |set: &dyn Fn(&mut Params)| {
        let mut p = BrakingScenario::Mild.params(&Params::default());
        set(&mut p);
        simulate(&p, PEDAL_TIME_S, &mut ())
            .expect("braking run finishes")
            .kpis
            .rmse_mpa
    };
    let stiff = |p: &mut Params| p.caliper.kwp *= 1.3;
    let nominal_ecu = mild(&stiff);
    let knows = mild(&|p| {
        stiff(p);
        p.ecu.model = pdl_core::params::EcuModel::Plant;
    });
    let tracks = mild(&|p| {
        stiff(p);
        p.ecu.caliper.kwp = p.caliper.kwp;
    });
    println!("mild, plant k_wp +30 %: ECU nominal {nominal_ecu:.4e}, knows the plant {knows:.4e}");
    assert_ne!(nominal_ecu, knows);
    // An ECU whose caliper is the plant's is the ECU that knows the plant (the valve is nominal).
    assert_eq!(tracks, knows);
    // Setting the ECU's caliper alone moves nothing of the plant: PWM does not read it.
    let pwm = |set: &dyn Fn(&mut Params)| {
        let mut p = BrakingScenario::Mild.params(&Params::default());
        p.control.controller = pdl_core::params::ControllerKind::Pwm;
        set(&mut p);
        simulate(&p, PEDAL_TIME_S, &mut ())
            .expect("braking run finishes")
            .kpis
            .rmse_mpa
    };
    assert_eq!(pwm(&|_| {}), pwm(&|p| p.ecu.caliper.kwp *= 1.3));
}

/// At the end and the middle of every step of a braking run, the difference Jacobian, whose
/// columns re-evaluate only the rows their state can move (docs/model.md §10.1), equals the
/// full difference Jacobian (every column a whole right-hand side, with the same steps) bit for
/// bit: a row a column's state does reach, left out, would differ. Both controllers, both tyre
/// models, the dynamic scenario (press, release, press again) to the stop.
#[test]
fn the_split_difference_jacobian_is_the_full_one_to_the_bit() {
    use pdl_core::solver::{DenseOutput, integrate};
    use pdl_core::system::braking::{BrakingSystem, JACOBIAN_COLUMNS};
    use pdl_core::system::{HybridSystem, Matrix};

    fn full_difference_jacobian(sys: &BrakingSystem, t: f64, y: &Vector<N>, mode: &BrakingMode) -> Matrix<N> {
        let f0 = sys.rhs(t, y, mode);
        let mut jac = Matrix::<N>::zeros();
        for &j in &JACOBIAN_COLUMNS {
            let h = sys.difference_step(y, j);
            let mut yp = *y;
            yp[j] += h;
            let fp = sys.rhs(t, &yp, mode);
            for i in 0..N {
                jac[(i, j)] = (fp[i] - f0[i]) / h;
            }
        }
        jac
    }
    struct Check<'a> {
        sys: &'a BrakingSystem,
        checked: usize,
        nonzero: usize,
    }
    impl Recorder<N, BrakingMode> for Check<'_> {
        fn on_step(&mut self, mode: &BrakingMode, dense: &dyn DenseOutput<N>) {
            for t in [dense.t1(), 0.5 * (dense.t0() + dense.t1())] {
                let y = dense.eval(t);
                let (mut jac, mut dfdt) = (Matrix::<N>::zeros(), Vector::zeros());
                let f = self.sys.rhs_jac(t, &y, mode, &mut jac, &mut dfdt);
                assert_eq!(f, self.sys.rhs(t, &y, mode));
                let full = full_difference_jacobian(self.sys, t, &y, mode);
                for i in 0..N {
                    for j in 0..N {
                        assert_eq!(
                            jac[(i, j)].to_bits(),
                            full[(i, j)].to_bits(),
                            "∂f{i}/∂y{j} at t = {t} s ({:?}, segment {}): {} vs {}",
                            mode.core,
                            mode.segment,
                            jac[(i, j)],
                            full[(i, j)]
                        );
                    }
                }
                self.nonzero += jac.iter().filter(|v| **v != 0.0).count();
                self.checked += 1;
            }
        }
    }
    for (controller, tyre) in [
        (ControllerKind::Pdl, TyreModel::MagicFormula),
        (ControllerKind::Pwm, TyreModel::MagicFormula),
        (ControllerKind::Pdl, TyreModel::NoSlip),
    ] {
        let mut p = BrakingScenario::Dynamic.params(&Params::default());
        p.control.controller = controller;
        p.tyre.model = tyre;
        let sys = BrakingSystem::new(&p);
        let mut check = Check {
            sys: &sys,
            checked: 0,
            nonzero: 0,
        };
        integrate(&sys, 0.0, sys.initial_state(), p.inputs.t_end_s, &p.solver, &mut check).expect("run");
        assert!(
            check.checked > 10_000,
            "{controller:?}: {} states checked",
            check.checked
        );
        // Not a Jacobian of zeros: about 30 entries a state are non-zero.
        assert!(check.nonzero > 20 * check.checked, "{} non-zero", check.nonzero);
    }
}
