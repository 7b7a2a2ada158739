//! Issue 19's core: the valve as a co-simulation slave (`cosim::ValveCosim`), driven at 1 ms
//! communication steps by its inputs' values and slopes, against `pdl valve` (docs/model.md §12).

use pdl_core::cosim::{ValveCosim, ValveInputs};
use pdl_core::input::Signal;
use pdl_core::params::{Params, Profile};
use pdl_core::valve_run::simulate_traced;

/// The slave driven by `p.inputs` sampled at each communication point (value and right slope,
/// as a host with input derivatives sets them): `(t, pw)` at every point.
fn cosim(p: &Params, h: f64) -> (Vec<(f64, f64)>, ValveCosim) {
    let (pm, i) = (Signal::new(&p.inputs.pm_pa), Signal::new(&p.inputs.current_a));
    let at = |t: f64| {
        let ((v, dv), (c, dc)) = (pm.eval(t), i.eval(t));
        ValveInputs {
            pm_pa: v,
            pm_rate_pa_s: dv,
            current_a: c,
            current_rate_a_s: dc,
        }
    };
    let mut s = ValveCosim::new(p, 0.0, at(0.0)).unwrap();
    let n = (p.inputs.t_end_s / h).round() as usize;
    let mut out = vec![(0.0, s.outputs().pw_pa)];
    for k in 0..n {
        let t = k as f64 * h;
        s.set_inputs(at(t)).unwrap();
        s.do_step(h).unwrap();
        out.push((s.t_s(), s.outputs().pw_pa));
    }
    (out, s)
}

/// `pdl valve`'s `p_w` at the grid times `k h` (its rows on the output grid, not its events).
fn reference(p: &Params, h: f64) -> Vec<(f64, f64)> {
    let run = simulate_traced(p, h, &mut ());
    run.run.unwrap();
    let c = run.columns;
    c.t_s
        .iter()
        .zip(&c.pw_mpa)
        .filter(|(t, _)| ((*t / h).round() * h - *t).abs() < 1e-12)
        .map(|(t, pw)| (*t, pw * 1e6))
        .collect()
}

fn worst(a: &[(f64, f64)], b: &[(f64, f64)]) -> f64 {
    let mut w: f64 = 0.0;

    let mut j = 0;
    for &(t, pw) in a {
        while j < b.len() && b[j].0 < t - 1e-12 {
            j += 1;
        }
        if j < b.len() && (b[j].0 - t).abs() < 1e-12 {
            w = w.max((b[j].1 - pw).abs());
        }
    }
    w
}

/// At the default tolerances the slave and `pdl valve` agree to what each run is accurate to
/// (`solver.atol` of the wheel volume sets it: `pdl valve` differs from itself at tight
/// tolerances by as much); at tight ones, to a ten-thousandth of a pascal.
#[test]
fn the_slave_at_1_ms_steps_follows_pdl_valve_on_fig7_and_fig9() {
    let h = 1e-3;
    let fig7 = Params::default();
    let mut fig9 = Params::default();
    fig9.inputs.pm_pa = Profile::paper_ramp(3.0e6);
    fig9.inputs.current_a = Profile::Constant { value: 0.19 };
    for (name, base) in [("fig7 140 mA", fig7), ("fig9 190 mA", fig9)] {
        let mut tight = base.clone();
        tight.solver.rtol = 1e-10;
        tight.solver.atol = 1e-12;
        let converged = reference(&tight, h);
        let (a, s) = cosim(&base, h);
        let b = reference(&base, h);
        let (at, _) = cosim(&tight, h);
        let (e, own, e_tight) = (worst(&a, &b), worst(&b, &converged), worst(&at, &converged));
        let slave_own = worst(&a, &converged);
        println!(
            "{name}: worst |Δp_w| against pdl valve {:.3e} MPa at the default tolerances (pdl valve against \
             itself converged: {:.3e} MPa, the slave: {:.3e} MPa), {:.3e} MPa at rtol 1e-10, atol 1e-12; {} points, {} slave steps",
            e * 1e-6,
            own * 1e-6,
            slave_own * 1e-6,
            e_tight * 1e-6,
            a.len(),
            s.stats().accepted
        );
        assert!(a.len() == 1501 && b.len() >= 1501, "{} {}", a.len(), b.len());
        // Each run at the default tolerances is accurate to some 10 Pa of 3 MPa (atol 1e-6 of the
        // clearance volume); the slave, restarted every 1 ms, to a few times that.
        assert!(slave_own < 100.0 && own < 100.0, "{name}: {slave_own} Pa, {own} Pa");
        assert!(e_tight < 1.0, "{name}: {e_tight} Pa");
    }
}

#[test]
fn a_saved_slave_steps_again_to_the_same_state_and_bad_input_is_refused() {
    let p = Params::default();
    let mut s = ValveCosim::new(&p, 0.0, ValveInputs::held(2e6, 0.14)).unwrap();
    for _ in 0..200 {
        s.do_step(1e-3).unwrap();
    }
    let saved = s.clone();
    s.do_step(1e-3).unwrap();
    let once = s.outputs();
    let mut again = saved.clone();
    again.do_step(1e-3).unwrap();
    assert_eq!(again.outputs(), once);
    assert_eq!(again.t_s(), s.t_s());
    for (bad, what) in [
        (ValveInputs::held(f64::NAN, 0.14), "pm_pa"),
        (ValveInputs::held(-1.0, 0.14), "pm_pa"),
        (ValveInputs::held(1e6, -0.1), "current_a"),
    ] {
        let e = s.set_inputs(bad).unwrap_err().to_string();
        assert!(e.contains(what), "{e}");
    }
    assert_eq!(
        s.inputs(),
        ValveInputs::held(2e6, 0.14),
        "a refused input leaves the old one"
    );
    for h in [0.0, -1e-3, f64::NAN] {
        assert!(s.do_step(h).unwrap_err().to_string().contains("communicationStepSize"));
    }
}

mod braking {
    //! The braking plant as a slave (`cosim::BrakingCosim`, docs/model.md §12.4), stepped at the
    //! ECU rate by pdl's own ECU: the run `pdl hil` integrates at once, to the bit.

    use pdl_core::braking_run::simulate;
    use pdl_core::control::ControllerState;
    use pdl_core::control::command::Command;
    use pdl_core::control::ecu::Ecu;
    use pdl_core::cosim::{BrakingCosim, StepEnd};
    use pdl_core::params::{ControllerKind, Params};
    use pdl_core::scenario::{BrakingScenario, PEDAL_TIME_S};

    fn params(s: BrakingScenario, c: ControllerKind) -> Params {
        let mut p = s.params(&Params::default());
        p.control.controller = c;
        p
    }

    /// The slave stepped by `periods` ECU periods a step by the ECU of `p`, sampled at each
    /// communication point; the commands it was given.
    fn stepped(p: &Params, periods: u64) -> (BrakingCosim, usize) {
        let ecu = Ecu::new(p);
        let mut memory = ControllerState::default();
        let mut s = BrakingCosim::new(p).unwrap();
        let h = periods as f64 * s.sample_time_s();
        let mut steps = 0;
        loop {
            let k = s.periods() as u64;
            let command = ecu.sample(&s.sensors().measurements(), &mut memory, k);
            steps += 1;
            match s.do_step(h, &command).unwrap() {
                StepEnd::Reached => {}
                StepEnd::Ended { t_s } => {
                    assert_eq!(t_s, s.t_s());
                    break;
                }
            }
        }
        (s, steps)
    }

    #[test]
    fn stepped_at_the_ecu_rate_it_is_pdl_hil_to_the_bit() {
        for c in [ControllerKind::Pdl, ControllerKind::Pwm] {
            let p = params(BrakingScenario::Mild, c);
            let at_once = simulate(&p, PEDAL_TIME_S, &mut ()).unwrap();
            let (s, steps) = stepped(&p, 1);
            let run = s.run_so_far().unwrap();
            println!(
                "{c:?}: {steps} steps of 1 ms, RMSE {:.6e} MPa, stop {:.3} m at {:.3} s",
                run.kpis.rmse_mpa, run.kpis.stop_distance_m, run.kpis.stop_time_s
            );
            assert!(run.stopped);
            assert_eq!(format!("{:?}", run.kpis), format!("{:?}", at_once.kpis), "{c:?}");
            assert_eq!(run.stats, at_once.stats);
            assert_eq!(run.y_end, at_once.y_end);
            // A second step after the end does nothing and says so.
            let t_end = s.t_s();
            let mut s = s;
            assert_eq!(s.do_step(1e-3, &Command::SAFE).unwrap(), StepEnd::Ended { t_s: t_end });
        }
    }

    #[test]
    fn a_step_of_five_periods_is_its_command_then_four_periods_of_its_final_levels() {
        let p = params(BrakingScenario::Dynamic, ControllerKind::Pwm);
        let ecu = Ecu::new(&p);
        let (mut five, mut one) = (BrakingCosim::new(&p).unwrap(), BrakingCosim::new(&p).unwrap());
        let mut memory = ControllerState::default();
        let mut with_edges = 0;
        while !five.ended() {
            let c = ecu.sample(&five.sensors().measurements(), &mut memory, five.periods() as u64);
            with_edges += usize::from(c.inlet_current_a.count + c.outlet_open.count > 0);
            five.do_step(5e-3, &c).unwrap();
            one.do_step(1e-3, &c).unwrap();
            for _ in 1..5 {
                one.do_step(1e-3, &c.held()).unwrap();
            }
        }
        let (a, b) = (five.run_so_far().unwrap(), one.run_so_far().unwrap());
        println!(
            "PWM dynamic, its ECU every 5 ms: {} periods, {with_edges} commands with edges, RMSE {:.4e} MPa",
            five.periods(),
            a.kpis.rmse_mpa
        );
        assert!(with_edges > 100, "PWM's edges fall inside the first period of a step");
        assert_eq!(five.periods(), one.periods());
        assert_eq!(format!("{:?}", a.kpis), format!("{:?}", b.kpis));
        assert_eq!(a.y_end, b.y_end);
    }

    #[test]
    fn a_restored_snapshot_steps_to_the_same_bits_and_bad_steps_change_nothing() {
        let p = params(BrakingScenario::Mild, ControllerKind::Pdl);
        let ecu = Ecu::new(&p);
        let mut memory = ControllerState::default();
        let mut s = BrakingCosim::new(&p).unwrap();
        for _ in 0..1800 {
            let c = ecu.sample(&s.sensors().measurements(), &mut memory, s.periods() as u64);
            s.do_step(1e-3, &c).unwrap();
        }
        let saved = s.snapshot();
        let memory_saved = memory;
        let run = |s: &mut BrakingCosim, memory: &mut ControllerState| {
            for _ in 0..700 {
                let c = ecu.sample(&s.sensors().measurements(), memory, s.periods() as u64);
                s.do_step(1e-3, &c).unwrap();
            }
            s.sensors()
        };
        let first = run(&mut s, &mut memory);
        let mut again = BrakingCosim::restore(&saved).unwrap();
        assert_eq!(again.t_s(), 1.8);
        let second = run(&mut again, &mut { memory_saved });
        assert_eq!(format!("{first:?}"), format!("{second:?}"));
        assert!(first.pm_pa > 1e6, "mid-stop: the pedal is pressed");

        // Refused: not a whole number of periods, zero, negative, NaN; a command out of range
        // or with an edge outside its period. None moves the slave.
        let t = again.t_s();
        for h in [1.5e-3, 0.0, -1e-3, f64::NAN, 1e-4] {
            let e = again.do_step(h, &Command::SAFE).unwrap_err().to_string();
            assert!(e.contains("communicationStepSize"), "{e}");
        }
        let mut bad = Command::SAFE;
        bad.inlet_current_a.level = f64::NAN;
        let e = again.do_step(1e-3, &bad).unwrap_err().to_string();
        assert!(e.contains("inlet_current_a") && e.contains("command"), "{e}");
        let mut late = Command::SAFE;
        late.inlet_current_a.push(t + 2e-3, 0.1);
        let e = again.do_step(1e-3, &late).unwrap_err().to_string();
        assert!(e.contains("edge"), "{e}");
        assert_eq!(again.t_s(), t);
        assert_eq!(format!("{:?}", again.sensors()), format!("{second:?}"));
    }
}
