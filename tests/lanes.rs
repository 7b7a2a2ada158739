//! Runs in SIMD lanes against the scalar path (docs/model.md §13): every KPI, every work
//! counter, every event count and the end state to the bit, whatever the lane width, the vector
//! unit and which runs share the lanes.

use pdl_core::lanes::Isa;
use pdl_core::params::{ContactModel, Method, Params};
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

fn fingerprint(r: &Result<ValveRun, pdl_core::PdlError>) -> String {
    match r {
        Ok(run) => format!("{:?} {:?} {:?}", run.kpis, run.stats, run.y_end.as_slice()),
        Err(e) => format!("error: {e}"),
    }
}

fn check<const L: usize>(method: Method, isa: Option<Isa>) {
    let params = cases(method);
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
    assert!(events > 23 * 20, "the cases have events to get right: {events}");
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
