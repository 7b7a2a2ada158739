//! Runs in SIMD lanes against the scalar path (docs/model.md §13): every KPI, every work
//! counter, every event count and the end state to the bit, whatever the lane width, the vector
//! unit and which runs share the lanes.

use pdl_core::lanes::Isa;
use pdl_core::params::{ContactModel, Method, Params, Profile};
use pdl_core::system::valve::ValveSystem;
use pdl_core::valve_run::{self, ValveRun};

/// A fig7-like tolerance spread over `ks`, `ki`, `x0` and `rv`, plus runs of other structure
/// (penalty contact, friction, the reluctance magnet) and lengths, so lanes refill at
/// different times and some runs cannot share lanes with the others.
fn cases(method: Method) -> Vec<Params> {
    let mut out = Vec::new();
    for i in 0..23 {
        let u = |k: u32| ((i * 7919 + k as usize * 104_729) % 1000) as f64 / 1000.0 - 0.5;
        let mut p = Params::default();
        p.solver.method = method;
        p.valve.ks *= 1.0 + 0.2 * u(1);
        p.valve.ki *= 1.0 + 0.1 * u(2);
        p.valve.x0 += 1e-4 * u(3);
        p.valve.rv *= 1.0 + 0.02 * u(4);
        p.inputs.t_end_s = 0.6 + 0.9 * (u(5) + 0.5);
        match i % 7 {
            3 => p.valve.stiction_n = 0.05,
            5 => p.valve.magnet = pdl_core::params::MagnetLaw::Reluctance,
            6 => p.valve.contact = ContactModel::Penalty,
            _ => {}
        }
        if i % 7 == 3 {
            p.valve.friction_n = 0.03;
        }
        p.validate().expect("a valid case");
        out.push(p);
    }
    out
}

/// Inputs of every kind the lanes read through their windows, with more breakpoints than a
/// fig7 run: the current stepped up, down to zero (the de-energised inlet opens fully) and
/// chopped by a 60-knot table; `p_m` stepped at once, and a table that presses, releases (the
/// check valve opens) and presses again.
fn input_cases(method: Method) -> Vec<Params> {
    let mut out = Vec::new();
    for i in 0..18 {
        let u = |k: u32| ((i * 6151 + k as usize * 7_283) % 1000) as f64 / 1000.0;
        let mut p = Params::default();
        p.solver.method = method;
        p.valve.ks *= 0.9 + 0.2 * u(1);
        p.inputs.t_end_s = 1.2;
        p.inputs.current_a = match i % 3 {
            0 => Profile::Step {
                t_s: 0.3 + 0.5 * u(2),
                before: 0.14,
                after: 0.12 + 0.08 * u(3),
            },
            1 => Profile::Step {
                t_s: 0.5 + 0.4 * u(2),
                before: 0.13 + 0.04 * u(3),
                after: 0.0,
            },
            _ => Profile::Table {
                points: (0..60)
                    .map(|k| [0.02 * k as f64, if k % 2 == 0 { 0.12 } else { 0.16 + 0.02 * u(4) }])
                    .collect(),
            },
        };
        p.inputs.pm_pa = match i % 2 {
            0 => Profile::Step {
                t_s: 0.05 + 0.1 * u(5),
                before: 0.0,
                after: (2.0 + 2.5 * u(6)) * 1e6,
            },
            _ => Profile::Table {
                points: vec![
                    [0.1, 0.0],
                    [0.4, 4.0e6 * (0.6 + 0.4 * u(6))],
                    [0.7, 0.5e6],
                    [0.75, 0.5e6],
                    [1.0, 3.0e6],
                ],
            },
        };
        p.validate().expect("a valid case");
        out.push(p);
    }
    out
}

fn fingerprint(r: &Result<ValveRun, pdl_core::PdlError>) -> String {
    match r {
        Ok(run) => format!("{:?} {:?} {:?}", run.kpis, run.stats, run.y_end.as_slice()),
        Err(e) => format!("error: {e}"),
    }
}

fn check<const L: usize>(method: Method, isa: Option<Isa>) {
    check_cases::<L>(method, isa, cases(method), 23 * 20, 0);
}

/// `params` in lanes against one by one; `failing` of them must stop with an error.
fn check_cases<const L: usize>(method: Method, isa: Option<Isa>, params: Vec<Params>, min_events: u64, failing: usize) {
    let systems: Vec<ValveSystem> = params.iter().map(ValveSystem::new).collect();
    let scalar: Vec<String> = params
        .iter()
        .map(|p| fingerprint(&valve_run::simulate(p, &mut ())))
        .collect();
    let runs: Vec<(&ValveSystem, &Params)> = systems.iter().zip(&params).collect();
    let lanes = valve_run::simulate_many::<L>(&runs, isa);
    for (i, (s, l)) in scalar.iter().zip(&lanes).enumerate() {
        assert_eq!(
            s,
            &fingerprint(l),
            "{method:?}, {L} lanes on {isa:?}: run {i} differs from the scalar path"
        );
    }
    let events: u64 = lanes
        .iter()
        .map(|r| r.as_ref().map_or(0, |r| r.stats.total_events()))
        .sum();
    assert!(events > min_events, "the cases have events to get right: {events}");
    let failed = lanes.iter().filter(|r| r.is_err()).count();
    assert_eq!(failed, failing, "the cases that stop with an error");
}

#[test]
fn dp5_in_lanes_is_the_scalar_path_to_the_bit_at_every_width_and_unit() {
    for isa in [None, Some(Isa::Avx2), Some(Isa::Baseline)] {
        check::<1>(Method::Dp5, isa);
        check::<4>(Method::Dp5, isa);
        check::<8>(Method::Dp5, isa);
    }
}

/// Rodas4 in lanes: the Jacobian, each lane's own pivoting in the LU and the six stages.
#[test]
fn rodas4_in_lanes_is_the_scalar_path_to_the_bit_at_every_width_and_unit() {
    for isa in [None, Some(Isa::Avx2), Some(Isa::Baseline)] {
        check::<1>(Method::Rodas4, isa);
        check::<4>(Method::Rodas4, isa);
        check::<8>(Method::Rodas4, isa);
    }
}

#[test]
fn every_lane_method_is_the_scalar_path_to_the_bit() {
    for method in [Method::Auto, Method::Tsit5, Method::Rodas4] {
        check::<8>(method, None);
    }
}

/// Steps, tables and a current that falls to zero, in lanes as one by one (`input_cases`).
#[test]
fn inputs_of_every_kind_in_lanes_are_the_scalar_path_to_the_bit() {
    for method in [Method::Rodas4, Method::Dp5] {
        let cases = input_cases(method);
        let min_events = 18 * 20;
        check_cases::<4>(method, None, cases.clone(), min_events, 0);
        check_cases::<8>(method, Some(Isa::Baseline), cases, min_events, 0);
    }
}

/// A lane whose run stops with an error (too many steps, too many events, a step below
/// `h_min_s` where the core meets its seat) stops as it does alone, with the same error at the
/// same time, and its neighbours and the runs refilled after it are untouched.
#[test]
fn a_lane_that_fails_fails_as_the_run_alone_and_spares_its_neighbours() {
    for method in [Method::Rodas4, Method::Dp5] {
        let mut params = cases(method);
        let mut failing = 0;
        for (i, p) in params.iter_mut().enumerate() {
            match i % 5 {
                1 => p.solver.max_steps = 40 + 7 * i as u64,
                2 => p.solver.max_events = 3 + (i as u64 % 4),
                3 => p.solver.h_min_s = 2e-5,
                _ => continue,
            }
            failing += 1;
        }
        check_cases::<4>(method, None, params.clone(), 0, failing);
        check_cases::<8>(method, Some(Isa::Baseline), params, 0, failing);
    }
}
