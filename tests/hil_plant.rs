//! Issue 18, item 1: the braking plant advanced one ECU period per command, its ECU outside
//! (docs/model.md §10.9), is the run integrated at once with the ECU inside, to the bit.

use pdl_core::braking_run::{TracedBrakingRun, simulate_traced};
use pdl_core::control::ControllerState;
use pdl_core::control::command::Command;
use pdl_core::control::ecu::Ecu;
use pdl_core::params::{ControllerKind, Params};
use pdl_core::plant::{Plant, initial_measurement};
use pdl_core::scenario::{BrakingScenario, PEDAL_TIME_S};
use pdl_core::system::braking::BrakingSystem;

fn scenario(s: BrakingScenario, controller: ControllerKind) -> Params {
    let mut p = s.params(&Params::default());
    p.control.controller = controller;
    p
}

/// The plant driven period by period by an ECU of its own, with the commands it sent.
fn plant_run(p: &Params) -> (TracedBrakingRun, Vec<Command>) {
    let ecu = Ecu::new(p);
    let mut memory = ControllerState::default();
    let first = ecu.sample(&initial_measurement(p), &mut memory, 0);
    let sys = BrakingSystem::with_external_ecu(p, first);
    let mut plant = Plant::new(&sys, PEDAL_TIME_S).expect("the plant starts");
    let mut sent = vec![first];
    while !plant.done() {
        let command = ecu.sample(&plant.measurement(), &mut memory, plant.sample());
        command
            .check(plant.t_s(), sys.sample_time(plant.sample() + 1), 10.0, 1e4)
            .expect("the ECU's own commands are well formed");
        sent.push(command);
        plant.apply(command).expect("a period");
    }
    (plant.finish(), sent)
}

#[test]
fn the_plant_advanced_by_commands_is_the_run_integrated_at_once_to_the_bit() {
    for controller in [ControllerKind::Pdl, ControllerKind::Pwm] {
        for s in [BrakingScenario::Mild, BrakingScenario::Dynamic] {
            let p = scenario(s, controller);
            let at_once = simulate_traced(&p, PEDAL_TIME_S, &mut ());
            let (stepped, sent) = plant_run(&p);
            let (a, b) = (at_once.run.expect("run"), stepped.run.expect("plant"));
            println!(
                "{controller:?} {s:?}: RMSE {:.6e} MPa both, {} steps, {} commands, {} with edges",
                a.kpis.rmse_mpa,
                a.stats.accepted,
                sent.len(),
                sent.iter()
                    .filter(|c| c.inlet_current_a.count + c.outlet_open.count > 0)
                    .count()
            );
            assert!(a.stopped && b.stopped);
            // Debug prints every bit that matters and compares NaN (PWM keeps no estimate) as equal.
            assert_eq!(format!("{:?}", a.kpis), format!("{:?}", b.kpis), "{controller:?} {s:?}");
            assert_eq!(
                a.stats, b.stats,
                "{controller:?} {s:?}: the same steps, the same events"
            );
            assert_eq!(a.y_end, b.y_end);
            assert_eq!(
                format!("{:?}", at_once.columns),
                format!("{:?}", stepped.columns),
                "the same trace"
            );
            // One command per sample the run took.
            assert_eq!(
                sent.len() as u64,
                b.stats.events[pdl_core::system::braking::event::CONTROL_SAMPLE] + 1
            );
        }
    }
}

/// The plant obeys the commands it is given, not an ECU of its own: held in the safe state the
/// whole stop, the motor never regenerates and the wheel follows the pedal.
#[test]
fn a_plant_in_the_safe_state_brakes_on_the_hydraulics_alone() {
    let p = scenario(BrakingScenario::Mild, ControllerKind::Pdl);
    let sys = BrakingSystem::with_external_ecu(&p, Command::SAFE);
    let mut plant = Plant::new(&sys, PEDAL_TIME_S).unwrap();
    while !plant.done() {
        plant.apply(Command::SAFE).unwrap();
    }
    let run = plant.finish();
    let r = run.run.unwrap();
    println!(
        "safe state: stop {:.2} m in {:.2} s, regen share {:.3}",
        r.kpis.stop_distance_m, r.kpis.stop_time_s, r.kpis.regen_share
    );
    assert!(r.stopped);
    assert!(
        r.kpis.energy_recovered_wh.abs() < 1e-9,
        "{}",
        r.kpis.energy_recovered_wh
    );
    let gap = run
        .columns
        .pm_mpa
        .iter()
        .zip(&run.columns.pw_mpa)
        .skip(run.columns.t_s.iter().position(|&t| t > 2.0).unwrap())
        .map(|(pm, pw)| (pm - pw).abs())
        .fold(0.0, f64::max);
    assert!(
        gap < 0.05,
        "the open inlet keeps p_w at p_m after the pads fill: {gap} MPa"
    );
}
