//! Criterion benchmark of the valve FMU (docs/model.md §12): the cost of one 1 ms communication
//! step of fig7 (3.5 MPa ramp, 140 mA), the whole 1.5 s run stepped, in the core's slave
//! (`cosim::ValveCosim`) and through the FMI 2.0 C API (`fmi2SetReal`,
//! `fmi2SetRealInputDerivatives`, `fmi2DoStep`, `fmi2GetReal` per step, as a host calls them),
//! and through the FMI 3.0 C API (the slope as the `pm_rate_pa_s` input), beside `pdl valve`'s
//! run integrated at once; and of the braking plant's 1 ms step, the mild
//! PDL stop (10 477 periods) stepped with the commands pdl's ECU gave, in the core's slave
//! (`cosim::BrakingCosim`) and through the C API (the 16 command signals set, the step, the 9
//! sensor reals read, per period), beside the run integrated at once.

// criterion_group! generates undocumented functions.
#![allow(missing_docs)]
#![allow(unsafe_code)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use pdl_core::control::ControllerState;
use pdl_core::control::command::Command;
use pdl_core::control::ecu::Ecu;
use pdl_core::cosim::{BrakingCosim, StepEnd, ValveCosim, ValveInputs};
use pdl_core::params::Params;
use pdl_fmi::model::valve::{CURRENT as VR_CURRENT, PM as VR_PM, PW as VR_PW};

const H: f64 = 1e-3;
const STEPS: usize = 1500;

fn ramp(t: f64) -> (f64, f64) {
    if t < 0.1 - 1e-12 {
        (0.0, 0.0)
    } else if t < 0.6 - 1e-12 {
        (7e6 * (t - 0.1), 7e6)
    } else {
        (3.5e6, 0.0)
    }
}

fn slave_run(p: &Params) -> f64 {
    let mut s = ValveCosim::new(p, 0.0, ValveInputs::held(0.0, 0.14)).unwrap();
    for k in 0..STEPS {
        let (v, d) = ramp(k as f64 * H);
        s.set_inputs(ValveInputs {
            pm_pa: v,
            pm_rate_pa_s: d,
            current_a: 0.14,
            current_rate_a_s: 0.0,
        })
        .unwrap();
        s.do_step(H).unwrap();
    }
    s.outputs().pw_pa
}

fn c_api_run() -> f64 {
    use pdl_fmi::*;
    let guid = std::ffi::CString::new(model::guid(model::Kind::Valve, model::Version::V2, &Params::default())).unwrap();
    // SAFETY: the FMI calling sequence with valid arrays and the instance freed at the end.
    unsafe {
        let c = fmi2Instantiate(
            c"b".as_ptr(),
            1,
            guid.as_ptr(),
            std::ptr::null(),
            std::ptr::null(),
            0,
            0,
        );
        assert!(!c.is_null());
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2SetReal(c, &VR_CURRENT, 1, &0.14), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        let mut pw = 0.0;
        for k in 0..STEPS {
            let t = k as f64 * H;
            let (v, d) = ramp(t);
            fmi2SetReal(c, &VR_PM, 1, &v);
            fmi2SetRealInputDerivatives(c, &VR_PM, 1, &1, &d);
            assert_eq!(fmi2DoStep(c, t, H, 1), OK);
            fmi2GetReal(c, &VR_PW, 1, &mut pw);
        }
        fmi2Terminate(c);
        fmi2FreeInstance(c);
        pw
    }
}

/// The mild PDL stop's commands, one per ECU period, as pdl's ECU gives them to the slave.
fn braking_commands(p: &Params) -> Vec<Command> {
    let ecu = Ecu::new(p);
    let mut memory = ControllerState::default();
    let mut s = BrakingCosim::new(p).unwrap();
    let mut out = Vec::new();
    while !s.ended() {
        let c = ecu.sample(&s.sensors().measurements(), &mut memory, s.periods() as u64);
        s.do_step(1e-3, &c).unwrap();
        out.push(c);
    }
    out
}

fn braking_slave_run(p: &Params, commands: &[Command]) -> f64 {
    let mut s = BrakingCosim::new(p).unwrap();
    for c in commands {
        if s.do_step(1e-3, c).unwrap() != StepEnd::Reached {
            break;
        }
        black_box(s.sensors());
    }
    s.run_so_far().unwrap().kpis.rmse_mpa
}

/// A command's signals as a host sets them: the reals, the Booleans and the integers, each with
/// its value references.
type Inputs = ([Vec<u32>; 3], Vec<(Vec<f64>, Vec<i32>, Vec<i32>)>);

fn braking_inputs(commands: &[Command]) -> Inputs {
    use pdl_fmi::model::{self, Type};
    let vars: Vec<_> = model::variables(model::Kind::Braking, model::Version::V2)
        .into_iter()
        .filter(|v| v.causality == model::Causality::Input)
        .collect();
    let of = |t: Type| vars.iter().filter(|v| v.ty == t).map(|v| v.vr).collect::<Vec<_>>();
    let vrs = [of(Type::Real), of(Type::Boolean), of(Type::Integer)];
    let placed: Vec<_> = pdl_hil::protocol::placed(&pdl_hil::protocol::COMMAND_FRAMES).collect();
    let values = commands
        .iter()
        .map(|c| {
            let image = model::command_image(c);
            let read = |vr: &u32| placed[*vr as usize].read(&image);
            (
                vrs[0].iter().map(read).collect(),
                vrs[1].iter().map(|v| read(v) as i32).collect(),
                vrs[2].iter().map(|v| read(v) as i32).collect(),
            )
        })
        .collect();
    (vrs, values)
}

fn braking_c_api_run(resources: &std::ffi::CStr, guid: &std::ffi::CStr, inputs: &Inputs) -> f64 {
    use pdl_fmi::model::braking::{KPIS, SENSORS};
    use pdl_fmi::*;
    let sensors: Vec<u32> = (SENSORS..SENSORS + 12).filter(|vr| *vr != SENSORS + 2).collect();
    let mut read = vec![0.0; sensors.len()];
    // SAFETY: the FMI calling sequence with valid arrays and the instance freed at the end.
    unsafe {
        let c = fmi2Instantiate(
            c"b".as_ptr(),
            1,
            guid.as_ptr(),
            resources.as_ptr(),
            std::ptr::null(),
            0,
            0,
        );
        assert!(!c.is_null());
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        let (vrs, values) = inputs;
        for (k, (r, b, i)) in values.iter().enumerate() {
            fmi2SetReal(c, vrs[0].as_ptr(), r.len(), r.as_ptr());
            fmi2SetBoolean(c, vrs[1].as_ptr(), b.len(), b.as_ptr());
            fmi2SetInteger(c, vrs[2].as_ptr(), i.len(), i.as_ptr());
            if fmi2DoStep(c, k as f64 * 1e-3, 1e-3, 1) != OK {
                break;
            }
            fmi2GetReal(c, sensors.as_ptr(), sensors.len(), read.as_mut_ptr());
        }
        let mut rmse = 0.0;
        fmi2GetReal(c, &KPIS, 1, &mut rmse);
        fmi2Terminate(c);
        fmi2FreeInstance(c);
        rmse
    }
}

fn bench_braking(c: &mut Criterion) {
    let p = pdl_core::scenario::BrakingScenario::Mild.params(&Params::default());
    let commands = braking_commands(&p);
    let dir = std::env::temp_dir().join(format!("pdl-bench-fmu-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(pdl_fmi::model::PARAMS_FILE), p.to_toml_string()).unwrap();
    let resources = std::ffi::CString::new(format!("file://{}", dir.display())).unwrap();
    let guid = std::ffi::CString::new(pdl_fmi::model::guid(
        pdl_fmi::model::Kind::Braking,
        pdl_fmi::model::Version::V2,
        &p,
    ))
    .unwrap();
    let inputs = braking_inputs(&commands);
    let at_once = pdl_core::braking_run::simulate(&p, pdl_core::scenario::PEDAL_TIME_S, &mut ()).unwrap();
    assert_eq!(
        braking_slave_run(&p, &commands),
        at_once.kpis.rmse_mpa,
        "the slave is pdl hil"
    );
    assert_eq!(
        braking_c_api_run(&resources, &guid, &inputs),
        at_once.kpis.rmse_mpa,
        "the C API is too"
    );
    println!("braking: {} periods of 1 ms", commands.len());
    let mut g = c.benchmark_group("fmu_braking_mild_1ms");
    g.sample_size(10).measurement_time(Duration::from_secs(8));
    g.bench_function("pdl_hil_at_once", |b| {
        b.iter(|| black_box(pdl_core::braking_run::simulate(&p, pdl_core::scenario::PEDAL_TIME_S, &mut ()).unwrap()))
    });
    g.bench_function("slave_10477_steps", |b| {
        b.iter(|| black_box(braking_slave_run(&p, &commands)))
    });
    g.bench_function("c_api_10477_steps", |b| {
        b.iter(|| black_box(braking_c_api_run(&resources, &guid, &inputs)))
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

/// The same run through the FMI 3.0 C API: the ramp's slope as the `pm_rate_pa_s` input.
fn c_api_fmi3_run() -> f64 {
    use pdl_fmi::fmi3::*;
    use pdl_fmi::model::valve::PM_RATE;
    let guid = std::ffi::CString::new(model_guid(pdl_fmi::model::Version::V3)).unwrap();
    // SAFETY: the FMI calling sequence with valid arrays and the instance freed at the end.
    unsafe {
        let c = fmi3InstantiateCoSimulation(
            c"b".as_ptr(),
            guid.as_ptr(),
            std::ptr::null(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            None,
            std::ptr::null(),
        );
        assert!(!c.is_null());
        assert_eq!(fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0), pdl_fmi::OK);
        assert_eq!(fmi3SetFloat64(c, &VR_CURRENT, 1, &0.14, 1), pdl_fmi::OK);
        assert_eq!(fmi3ExitInitializationMode(c), pdl_fmi::OK);
        let (mut pw, mut t_last) = (0.0, 0.0);
        let (mut event, mut terminate, mut early) = (false, false, false);
        let vrs = [VR_PM, PM_RATE];
        for k in 0..STEPS {
            let t = k as f64 * H;
            let (v, d) = ramp(t);
            fmi3SetFloat64(c, vrs.as_ptr(), 2, [v, d].as_ptr(), 2);
            let s = fmi3DoStep(c, t, H, true, &mut event, &mut terminate, &mut early, &mut t_last);
            assert_eq!(s, pdl_fmi::OK);
            fmi3GetFloat64(c, &VR_PW, 1, &mut pw, 1);
        }
        fmi3Terminate(c);
        fmi3FreeInstance(c);
        pw
    }
}

fn model_guid(version: pdl_fmi::model::Version) -> String {
    pdl_fmi::model::guid(pdl_fmi::model::Kind::Valve, version, &Params::default())
}

fn bench_fmu(c: &mut Criterion) {
    let p = Params::default();
    assert!((slave_run(&p) - c_api_run()).abs() < 1e-9, "the C API is the slave");
    assert_eq!(c_api_run(), c_api_fmi3_run(), "FMI 3.0's API is FMI 2.0's");
    let mut g = c.benchmark_group("fmu_valve_fig7_1ms");
    g.sample_size(20).measurement_time(Duration::from_secs(5));
    g.bench_function("pdl_valve_at_once", |b| {
        b.iter(|| black_box(pdl_core::valve_run::simulate(&p, &mut ()).unwrap()))
    });
    g.bench_function("slave_1500_steps", |b| b.iter(|| black_box(slave_run(&p))));
    g.bench_function("c_api_1500_steps", |b| b.iter(|| black_box(c_api_run())));
    g.bench_function("c_api_fmi3_1500_steps", |b| b.iter(|| black_box(c_api_fmi3_run())));
    g.finish();
}

criterion_group!(benches, bench_fmu, bench_braking);
criterion_main!(benches);
