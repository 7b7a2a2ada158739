//! The FMI 2.0 Co-Simulation C API (`fmi2Functions.h`), written by hand against the standard:
//! every function it lists for Co-Simulation, over `instance::Instance`.

use std::ffi::{CStr, CString, c_char, c_int, c_uint, c_void};
use std::panic::catch_unwind;

use crate::instance::{
    Instance, Logger2, Phase, Resources, Sink, free_state, get_state, get_values, no_variables, set_state, set_values,
    slice, unsupported, with, written_params,
};
use crate::model::{Type, Version};
use crate::slave::Stepped;
use crate::{DISCARD, ERROR, OK, Status};

/// `fmi2CallbackLogger`.
pub type Logger = Logger2;

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct CallbackFunctions {
    /// The logger.
    pub logger: Option<Logger>,
    /// `allocateMemory` (unused: the FMU allocates with Rust's allocator).
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    /// `freeMemory` (unused).
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    /// `stepFinished` (unused: steps are not asynchronous).
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    /// The host's environment, passed back to the logger.
    pub component_environment: *mut c_void,
}

/// `fmi2GetTypesPlatform`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// `fmi2GetVersion`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// `fmi2Instantiate`: a Co-Simulation instance of the model whose GUID `fmu_guid` is, with
/// the parameters the FMU was written with (`resources/params.toml`); `NULL` (and a logged
/// reason) for a Model Exchange request, an unknown GUID or unreadable resources.
///
/// # Safety
/// The strings are NUL-terminated or null; `functions` is null or valid for the instance's life.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    fmu_guid: *const c_char,
    fmu_resource_location: *const c_char,
    functions: *const CallbackFunctions,
    _visible: c_int,
    logging_on: c_int,
) -> *mut c_void {
    let result = catch_unwind(|| {
        // SAFETY: the contract above.
        let f = unsafe { functions.as_ref() };
        let name = if instance_name.is_null() {
            CString::from(c"pdl")
        } else {
            // SAFETY: a NUL-terminated string, by the contract.
            unsafe { CStr::from_ptr(instance_name) }.to_owned()
        };
        let logger = f.and_then(|f| f.logger);
        let environment = f.map_or(std::ptr::null_mut(), |f| f.component_environment);
        let fail = |why: &str| {
            Sink::V2(logger, environment).send(&name, ERROR, "logStatusError", why);
            None
        };
        if fmu_type != 1 {
            return fail("this FMU is Co-Simulation only (fmuType must be fmi2CoSimulation)");
        }
        let location = (!fmu_resource_location.is_null()).then(|| {
            // SAFETY: a NUL-terminated string, by the contract.
            unsafe { CStr::from_ptr(fmu_resource_location) }
                .to_string_lossy()
                .into_owned()
        });
        let params = match written_params(location.as_deref().map(Resources::Uri)) {
            Ok(p) => p,
            Err(why) => return fail(&format!("the FMU's parameters: {why}")),
        };
        if fmu_guid.is_null() {
            return fail("fmi2Instantiate: a null GUID");
        }
        // SAFETY: a NUL-terminated string, by the contract.
        let given = unsafe { CStr::from_ptr(fmu_guid) }.to_string_lossy().into_owned();
        match Instance::new(
            name.clone(),
            Sink::V2(logger, environment),
            logging_on != 0,
            Version::V2,
            &given,
            params,
        ) {
            Ok(inst) => Some(Box::into_raw(Box::new(inst)) as *mut c_void),
            Err(why) => fail(&why),
        }
    });
    result.ok().flatten().unwrap_or(std::ptr::null_mut())
}

/// `fmi2FreeInstance`.
///
/// # Safety
/// `c` is null or a live instance, not used again.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: *mut c_void) {
    if !c.is_null() {
        // SAFETY: `c` came from Box::into_raw in fmi2Instantiate and is freed once.
        drop(unsafe { Box::from_raw(c as *mut Instance) });
    }
}

/// `fmi2SetDebugLogging`: on or off for every category (the categories are not told apart).
#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetDebugLogging(
    c: *mut c_void,
    logging_on: c_int,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> Status {
    with(c, |i| {
        i.logging_on = logging_on != 0;
        OK
    })
}

/// `fmi2SetupExperiment`: the tolerance, if given, is the solver's relative tolerance; the start
/// time is the slave's.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetupExperiment(
    c: *mut c_void,
    tolerance_defined: c_int,
    tolerance: f64,
    start_time: f64,
    _stop_time_defined: c_int,
    _stop_time: f64,
) -> Status {
    with(c, |i| {
        match i.setup((tolerance_defined != 0).then_some(tolerance), start_time) {
            Ok(()) => OK,
            Err(why) => i.error(&format!("fmi2SetupExperiment: {why}")),
        }
    })
}

/// `fmi2EnterInitializationMode`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> Status {
    with(c, |i| match i.enter_initialization() {
        Ok(()) => OK,
        Err(why) => i.error(&format!("fmi2EnterInitializationMode: {why}")),
    })
}

/// `fmi2ExitInitializationMode`: the slave at rest at the start time with the inputs set.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> Status {
    with(c, |i| match i.exit_initialization() {
        Ok(()) => OK,
        Err(why) => i.error(&format!("fmi2ExitInitializationMode: {why}")),
    })
}

/// `fmi2Terminate`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2Terminate(c: *mut c_void) -> Status {
    with(c, |i| {
        i.phase = Phase::Terminated;
        OK
    })
}

/// `fmi2Reset`: back to the instantiated state with the parameters the FMU was written with.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2Reset(c: *mut c_void) -> Status {
    with(c, |i| {
        i.reset();
        OK
    })
}

/// `fmi2GetReal`: inputs, outputs (from the initialisation mode on) and parameters.
///
/// # Safety
/// `vr` and `value` point to `nvr` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetReal(c: *mut c_void, vr: *const c_uint, nvr: usize, value: *mut f64) -> Status {
    // SAFETY: the contract above.
    unsafe { get_values(c, "fmi2GetReal", Type::Real, vr, nvr, value, |x| x) }
}

/// `fmi2SetReal`: the inputs (any time) and the parameters (before the end of initialisation).
///
/// # Safety
/// `vr` and `value` point to `nvr` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetReal(c: *mut c_void, vr: *const c_uint, nvr: usize, value: *const f64) -> Status {
    // SAFETY: the contract above.
    unsafe { set_values(c, "fmi2SetReal", Type::Real, vr, nvr, value, |x| x) }
}

/// `fmi2GetInteger`: the valve's core mode, the plant's edge counts.
///
/// # Safety
/// `vr` and `value` point to `nvr` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetInteger(c: *mut c_void, vr: *const c_uint, nvr: usize, value: *mut c_int) -> Status {
    // SAFETY: the contract above.
    unsafe { get_values(c, "fmi2GetInteger", Type::Integer, vr, nvr, value, |x| x as c_int) }
}

/// `fmi2SetInteger`: the plant's edge counts (the valve has no integer input).
///
/// # Safety
/// `vr` and `value` point to `nvr` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetInteger(c: *mut c_void, vr: *const c_uint, nvr: usize, value: *const c_int) -> Status {
    // SAFETY: the contract above.
    unsafe { set_values(c, "fmi2SetInteger", Type::Integer, vr, nvr, value, f64::from) }
}

/// `fmi2GetBoolean`: the plant's flags (the valve has none).
///
/// # Safety
/// `vr` and `value` point to `nvr` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBoolean(c: *mut c_void, vr: *const c_uint, nvr: usize, value: *mut c_int) -> Status {
    // SAFETY: the contract above.
    unsafe {
        get_values(c, "fmi2GetBoolean", Type::Boolean, vr, nvr, value, |x| {
            c_int::from(x != 0.0)
        })
    }
}

/// `fmi2SetBoolean`: the plant's flags; `fmi2True` is any non-zero value.
///
/// # Safety
/// `vr` and `value` point to `nvr` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetBoolean(c: *mut c_void, vr: *const c_uint, nvr: usize, value: *const c_int) -> Status {
    // SAFETY: the contract above.
    unsafe {
        set_values(c, "fmi2SetBoolean", Type::Boolean, vr, nvr, value, |x| {
            f64::from(u8::from(x != 0))
        })
    }
}

/// `fmi2GetString`: the FMU has no string variable.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetString(c: *mut c_void, vr: *const c_uint, nvr: usize, _value: *mut *const c_char) -> Status {
    no_variables(c, "fmi2GetString", vr, nvr)
}

/// `fmi2SetString`: the FMU has no string variable.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetString(c: *mut c_void, vr: *const c_uint, nvr: usize, _value: *const *const c_char) -> Status {
    no_variables(c, "fmi2SetString", vr, nvr)
}

/// `fmi2GetFMUstate`: a copy of the whole instance (phase, parameters, inputs, slave).
///
/// # Safety
/// `state` points to a writable pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(c: *mut c_void, state: *mut *mut c_void) -> Status {
    // SAFETY: the contract above.
    unsafe { get_state(c, "fmi2GetFMUstate", state) }
}

/// `fmi2SetFMUstate`: back to a saved state.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetFMUstate(c: *mut c_void, state: *mut c_void) -> Status {
    set_state(c, "fmi2SetFMUstate", state)
}

/// `fmi2FreeFMUstate`.
///
/// # Safety
/// `state` is null or points to a state this FMU made (or null).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: *mut c_void, state: *mut *mut c_void) -> Status {
    // SAFETY: the contract above.
    unsafe { free_state(c, state) }
}

/// `fmi2SerializedFMUstateSize`: not supported (`canSerializeFMUstate="false"`).
#[unsafe(no_mangle)]
pub extern "C" fn fmi2SerializedFMUstateSize(c: *mut c_void, _state: *mut c_void, _size: *mut usize) -> Status {
    unsupported(c, "fmi2SerializedFMUstateSize (canSerializeFMUstate is false)")
}

/// `fmi2SerializeFMUstate`: not supported.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2SerializeFMUstate(
    c: *mut c_void,
    _state: *mut c_void,
    _bytes: *mut c_char,
    _size: usize,
) -> Status {
    unsupported(c, "fmi2SerializeFMUstate (canSerializeFMUstate is false)")
}

/// `fmi2DeSerializeFMUstate`: not supported.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2DeSerializeFMUstate(
    c: *mut c_void,
    _bytes: *const c_char,
    _size: usize,
    _state: *mut *mut c_void,
) -> Status {
    unsupported(c, "fmi2DeSerializeFMUstate (canSerializeFMUstate is false)")
}

/// `fmi2GetDirectionalDerivative`: not supported (`providesDirectionalDerivative="false"`).
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetDirectionalDerivative(
    c: *mut c_void,
    _unknown: *const c_uint,
    _n_unknown: usize,
    _known: *const c_uint,
    _n_known: usize,
    _dv_known: *const f64,
    _dv_unknown: *mut f64,
) -> Status {
    unsupported(
        c,
        "fmi2GetDirectionalDerivative (providesDirectionalDerivative is false)",
    )
}

/// `fmi2GetRealOutputDerivatives`: not supported (`maxOutputDerivativeOrder="0"`).
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetRealOutputDerivatives(
    c: *mut c_void,
    _vr: *const c_uint,
    _nvr: usize,
    _order: *const c_int,
    _value: *mut f64,
) -> Status {
    unsupported(c, "fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder is 0)")
}

/// `fmi2SetRealInputDerivatives`: first derivatives of the valve's inputs, for the next step
/// (`canInterpolateInputs`); higher orders, and the braking plant's held commands, are refused.
///
/// # Safety
/// `vr`, `order` and `value` point to `nvr` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: *mut c_void,
    vr: *const c_uint,
    nvr: usize,
    order: *const c_int,
    value: *const f64,
) -> Status {
    with(c, |i| {
        // SAFETY: the contract above.
        let (Some(vrs), Some(ord), Some(vals)) = (unsafe { slice(vr, nvr) }, unsafe { slice(order, nvr) }, unsafe {
            slice(value, nvr)
        }) else {
            return i.error("fmi2SetRealInputDerivatives: a null array with nvr > 0");
        };
        for ((v, o), x) in vrs.iter().zip(ord).zip(vals) {
            if *o != 1 {
                return i.error(&format!(
                    "fmi2SetRealInputDerivatives: order {o}; this FMU takes first derivatives"
                ));
            }
            if !x.is_finite() {
                return i.error(&format!(
                    "fmi2SetRealInputDerivatives: derivative {x} of {v} must be finite"
                ));
            }
            if let Err(why) = i.slave.set_derivative(*v, *x) {
                return i.error(&format!("fmi2SetRealInputDerivatives: {why}"));
            }
        }
        OK
    })
}

/// `fmi2DoStep`: from `current_communication_point` (the slave's time) by `step` (> 0): the
/// valve's inputs linear over it, the plant's command for its first ECU period. A refused step
/// leaves the slave where it was (`fmi2Error`); one the slave could not finish is
/// `fmi2Discard` (the plant's run ended inside it; a solver failure, the slave back at the
/// step's start).
#[unsafe(no_mangle)]
pub extern "C" fn fmi2DoStep(c: *mut c_void, current_communication_point: f64, step: f64, _no_prior: c_int) -> Status {
    with(c, |i| match i.step(current_communication_point, step) {
        Ok(Stepped::Reached) => OK,
        Ok(Stepped::EndedAtPoint) => {
            i.log(
                OK,
                "logEvents",
                &format!("the run ended at {} s", current_communication_point + step),
            );
            OK
        }
        Ok(Stepped::Ended { t_s, why }) => {
            i.log(
                DISCARD,
                "logStatusDiscard",
                &format!("fmi2DoStep: {why}: fmi2GetRealStatus(fmi2LastSuccessfulTime) is {t_s} s, run_ended and fmi2Terminated are true"),
            );
            DISCARD
        }
        Ok(Stepped::Discard(why)) => {
            i.log(DISCARD, "logStatusDiscard", &format!("fmi2DoStep: {why}"));
            DISCARD
        }
        Ok(Stepped::Error(why)) | Err(why) => i.error(&format!("fmi2DoStep: {why}")),
    })
}

/// `fmi2CancelStep`: steps are not asynchronous, so there is none to cancel.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2CancelStep(c: *mut c_void) -> Status {
    unsupported(c, "fmi2CancelStep (steps are not asynchronous)")
}

/// `fmi2GetStatus`: steps are not asynchronous.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetStatus(c: *mut c_void, _kind: c_int, _value: *mut Status) -> Status {
    unsupported(c, "fmi2GetStatus (steps are not asynchronous)")
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` (2) is the slave's time.
///
/// # Safety
/// `value` is writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealStatus(c: *mut c_void, kind: c_int, value: *mut f64) -> Status {
    with(c, |i| {
        if kind != 2 || value.is_null() {
            return i.error("fmi2GetRealStatus: only fmi2LastSuccessfulTime, into a non-null value");
        }
        let t = i.slave.t_s().unwrap_or(i.t_start);
        // SAFETY: `value` is writable, by the contract.
        unsafe { *value = t };
        OK
    })
}

/// `fmi2GetIntegerStatus`: none.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetIntegerStatus(c: *mut c_void, _kind: c_int, _value: *mut c_int) -> Status {
    unsupported(c, "fmi2GetIntegerStatus")
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` (3): the braking plant's run has ended (the valve
/// never asks to end the simulation).
///
/// # Safety
/// `value` is writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBooleanStatus(c: *mut c_void, kind: c_int, value: *mut c_int) -> Status {
    with(c, |i| {
        if kind != 3 || value.is_null() {
            return i.error("fmi2GetBooleanStatus: only fmi2Terminated, into a non-null value");
        }
        // SAFETY: `value` is writable, by the contract.
        unsafe { *value = c_int::from(i.slave.ended()) };
        OK
    })
}

/// `fmi2GetStringStatus`: none.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetStringStatus(c: *mut c_void, _kind: c_int, _value: *mut *const c_char) -> Status {
    unsupported(c, "fmi2GetStringStatus")
}
