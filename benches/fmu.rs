//! Criterion benchmark of the valve FMU (docs/model.md §12): the cost of one 1 ms communication
//! step of fig7 (3.5 MPa ramp, 140 mA), the whole 1.5 s run stepped, in the core's slave
//! (`cosim::ValveCosim`) and through the FMI 2.0 C API (`fmi2SetReal`,
//! `fmi2SetRealInputDerivatives`, `fmi2DoStep`, `fmi2GetReal` per step, as a host calls them),
//! beside `pdl valve`'s run integrated at once.

// criterion_group! generates undocumented functions.
#![allow(missing_docs)]
#![allow(unsafe_code)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use pdl_core::cosim::{ValveCosim, ValveInputs};
use pdl_core::params::Params;
use pdl_fmi::model::{VR_CURRENT, VR_PM, VR_PW};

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
    let guid = std::ffi::CString::new(model::guid(&Params::default())).unwrap();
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

fn bench_fmu(c: &mut Criterion) {
    let p = Params::default();
    assert!((slave_run(&p) - c_api_run()).abs() < 1e-9, "the C API is the slave");
    let mut g = c.benchmark_group("fmu_valve_fig7_1ms");
    g.sample_size(20).measurement_time(Duration::from_secs(5));
    g.bench_function("pdl_valve_at_once", |b| {
        b.iter(|| black_box(pdl_core::valve_run::simulate(&p, &mut ()).unwrap()))
    });
    g.bench_function("slave_1500_steps", |b| b.iter(|| black_box(slave_run(&p))));
    g.bench_function("c_api_1500_steps", |b| b.iter(|| black_box(c_api_run())));
    g.finish();
}

criterion_group!(benches, bench_fmu);
criterion_main!(benches);
