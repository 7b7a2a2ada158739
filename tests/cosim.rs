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
