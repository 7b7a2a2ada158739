//! The FMI 3.0 Co-Simulation C API (`fmi3Functions.h`), written by hand against the standard
//! over `instance::Instance`, the same instance FMI 2.0's functions use.
//!
//! Every function the header declares is exported, as the standard requires of a binary. The
//! FMUs are Co-Simulation only, without Event Mode, clocks, intermediate updates or structural
//! parameters: the functions of those (and of Model Exchange and Scheduled Execution) return
//! `fmi3Error` with the reason logged, the instantiations of the other interfaces `NULL`. A
//! variable type the FMUs have none of (`Float32`, the 8-, 16- and 64-bit integers, `String`,
//! `Binary`, `Clock`) takes no value reference: an empty call is `fmi3OK`, any other an unknown
//! reference.

use std::ffi::{CStr, CString, c_char, c_void};
use std::panic::catch_unwind;

use crate::instance::{
    Instance, Logger3, Resources, Sink, free_state, get_state, get_values, no_variables, set_state, set_values,
    unsupported, with, written_params,
};
use crate::model::{Type, Version};
use crate::slave::Stepped;
use crate::{DISCARD, ERROR, OK, Status};

/// `fmi3ValueReference`.
type Vr = u32;

/// `fmi3GetVersion`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// `fmi3SetDebugLogging`: on or off for every category (the categories are not told apart).
#[unsafe(no_mangle)]
pub extern "C" fn fmi3SetDebugLogging(
    c: *mut c_void,
    logging_on: bool,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> Status {
    with(c, |i| {
        i.logging_on = logging_on;
        OK
    })
}

/// The instance name as given, or `pdl`.
///
/// # Safety
/// `name` is null or NUL-terminated.
unsafe fn instance_name(name: *const c_char) -> CString {
    if name.is_null() {
        CString::from(c"pdl")
    } else {
        // SAFETY: the contract above.
        unsafe { CStr::from_ptr(name) }.to_owned()
    }
}

/// `fmi3InstantiateModelExchange`: not offered (the FMUs are Co-Simulation); `NULL`, logged.
///
/// # Safety
/// `name` is null or NUL-terminated.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    name: *const c_char,
    _token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    environment: *mut c_void,
    log_message: Option<Logger3>,
) -> *mut c_void {
    // SAFETY: the contract above.
    let name = unsafe { instance_name(name) };
    let _ = catch_unwind(|| {
        Sink::V3(log_message, environment).send(
            &name,
            ERROR,
            "logStatusError",
            "fmi3InstantiateModelExchange: this FMU is Co-Simulation only",
        )
    });
    std::ptr::null_mut()
}

/// `fmi3InstantiateScheduledExecution`: not offered; `NULL`, logged.
///
/// # Safety
/// `name` is null or NUL-terminated.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    name: *const c_char,
    _token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    environment: *mut c_void,
    log_message: Option<Logger3>,
    _clock_update: Option<unsafe extern "C" fn(*mut c_void)>,
    _lock_preemption: Option<unsafe extern "C" fn()>,
    _unlock_preemption: Option<unsafe extern "C" fn()>,
) -> *mut c_void {
    // SAFETY: the contract above.
    let name = unsafe { instance_name(name) };
    let _ = catch_unwind(|| {
        Sink::V3(log_message, environment).send(
            &name,
            ERROR,
            "logStatusError",
            "fmi3InstantiateScheduledExecution: this FMU is Co-Simulation only",
        )
    });
    std::ptr::null_mut()
}

/// `fmi3InstantiateCoSimulation`: an instance of the model whose instantiation token `token`
/// is, with the parameters the FMU was written with (`resourcePath/params.toml`); `NULL` and a
/// logged reason for an unknown token, unreadable resources, or a request for Event Mode or
/// intermediate variables (the FMU declares neither).
///
/// # Safety
/// The strings are null or NUL-terminated; `required` points to `n_required` references.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    name: *const c_char,
    token: *const c_char,
    resource_path: *const c_char,
    _visible: bool,
    logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required: *const Vr,
    n_required: usize,
    environment: *mut c_void,
    log_message: Option<Logger3>,
    _intermediate_update: *const c_void,
) -> *mut c_void {
    let result = catch_unwind(|| {
        // SAFETY: the contract above.
        let name = unsafe { instance_name(name) };
        let sink = Sink::V3(log_message, environment);
        let fail = |why: &str| {
            sink.send(
                &name,
                ERROR,
                "logStatusError",
                &format!("fmi3InstantiateCoSimulation: {why}"),
            );
            None
        };
        if event_mode_used {
            return fail("eventModeUsed: this FMU has no Event Mode (hasEventMode is false)");
        }
        if n_required > 0 {
            return fail("requiredIntermediateVariables: this FMU provides no intermediate update");
        }
        let path = (!resource_path.is_null()).then(|| {
            // SAFETY: a NUL-terminated string, by the contract.
            unsafe { CStr::from_ptr(resource_path) }.to_string_lossy().into_owned()
        });
        let params = match written_params(path.as_deref().map(Resources::Path)) {
            Ok(p) => p,
            Err(why) => return fail(&format!("the FMU's parameters: {why}")),
        };
        if token.is_null() {
            return fail("a null instantiationToken");
        }
        // SAFETY: a NUL-terminated string, by the contract.
        let given = unsafe { CStr::from_ptr(token) }.to_string_lossy().into_owned();
        match Instance::new(name.clone(), sink, logging_on, Version::V3, &given, params) {
            Ok(inst) => Some(Box::into_raw(Box::new(inst)) as *mut c_void),
            Err(why) => fail(&why),
        }
    });
    result.ok().flatten().unwrap_or(std::ptr::null_mut())
}

/// `fmi3FreeInstance`.
///
/// # Safety
/// `c` is null or a live instance, not used again.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeInstance(c: *mut c_void) {
    if !c.is_null() {
        // SAFETY: `c` came from Box::into_raw in fmi3InstantiateCoSimulation, freed once.
        drop(unsafe { Box::from_raw(c as *mut Instance) });
    }
}

/// `fmi3EnterInitializationMode`: the tolerance, if given, is `solver.rtol`; the start time the
/// slave's; the stop time is the host's to keep.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3EnterInitializationMode(
    c: *mut c_void,
    tolerance_defined: bool,
    tolerance: f64,
    start_time: f64,
    _stop_time_defined: bool,
    _stop_time: f64,
) -> Status {
    with(c, |i| {
        let done = i
            .setup(tolerance_defined.then_some(tolerance), start_time)
            .and_then(|()| i.enter_initialization());
        match done {
            Ok(()) => OK,
            Err(why) => i.error(&format!("fmi3EnterInitializationMode: {why}")),
        }
    })
}

/// `fmi3ExitInitializationMode`: the slave at rest at the start time with the inputs set; the
/// instance is in Step Mode (there is no Event Mode).
#[unsafe(no_mangle)]
pub extern "C" fn fmi3ExitInitializationMode(c: *mut c_void) -> Status {
    with(c, |i| match i.exit_initialization() {
        Ok(()) => OK,
        Err(why) => i.error(&format!("fmi3ExitInitializationMode: {why}")),
    })
}

/// `fmi3EnterEventMode`: there is no Event Mode.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3EnterEventMode(c: *mut c_void) -> Status {
    unsupported(c, "fmi3EnterEventMode (hasEventMode is false)")
}

/// `fmi3EnterStepMode`: entered from Event Mode, which there is none of; Step Mode follows
/// `fmi3ExitInitializationMode` directly.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3EnterStepMode(c: *mut c_void) -> Status {
    unsupported(c, "fmi3EnterStepMode (there is no Event Mode to leave)")
}

/// `fmi3Terminate`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3Terminate(c: *mut c_void) -> Status {
    with(c, |i| {
        i.phase = crate::instance::Phase::Terminated;
        OK
    })
}

/// `fmi3Reset`: back to the instantiated state with the parameters the FMU was written with.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3Reset(c: *mut c_void) -> Status {
    with(c, |i| {
        i.reset();
        OK
    })
}

/// `nvr` scalars: each variable takes one value, so `n_values` must equal `nvr`.
fn scalars(c: *mut c_void, function: &str, nvr: usize, n_values: usize) -> Option<Status> {
    (nvr != n_values).then(|| {
        with(c, |i| {
            i.error(&format!(
                "{function}: nValues = {n_values} for {nvr} value references; every variable is a scalar"
            ))
        })
    })
}

/// The getters and setters of the FMUs' three types: each checks that every variable is a
/// scalar (`nValues` = `nValueReferences`) and converts through the shared helpers.
macro_rules! typed {
    ($($(#[$doc:meta])* $name:ident: $helper:ident, $ty:ident, $ptr:ty, $conv:expr;)*) => {$(
        $(#[$doc])*
        ///
        /// # Safety
        /// `vr` points to `nvr` values and `values` to `n_values`.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(c: *mut c_void, vr: *const Vr, nvr: usize, values: $ptr, n_values: usize) -> Status {
            if let Some(s) = scalars(c, stringify!($name), nvr, n_values) {
                return s;
            }
            // SAFETY: the contract above.
            unsafe { $helper(c, stringify!($name), Type::$ty, vr, nvr, values, $conv) }
        }
    )*};
}

typed! {
    /// `fmi3GetFloat64`: time, inputs, outputs (from the initialisation mode on) and parameters.
    fmi3GetFloat64: get_values, Real, *mut f64, |x| x;
    /// `fmi3SetFloat64`: the inputs (any time) and the parameters (before the end of
    /// initialisation).
    fmi3SetFloat64: set_values, Real, *const f64, |x| x;
    /// `fmi3GetInt32`: the valve's core mode, the plant's edge counts.
    fmi3GetInt32: get_values, Integer, *mut i32, |x| x as i32;
    /// `fmi3SetInt32`: the plant's edge counts.
    fmi3SetInt32: set_values, Integer, *const i32, f64::from;
    /// `fmi3GetBoolean`: the plant's flags.
    fmi3GetBoolean: get_values, Boolean, *mut bool, |x| x != 0.0;
    /// `fmi3SetBoolean`: the plant's flags (a C `bool` is 0 or 1, as Rust's).
    fmi3SetBoolean: set_values, Boolean, *const bool, |x| f64::from(u8::from(x));
}

/// Getters and setters of the types the FMUs have no variable of.
macro_rules! no_variables_of {
    ($($name:ident: $values:ty;)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: the FMUs have no variable of this type.")]
        #[unsafe(no_mangle)]
        pub extern "C" fn $name(c: *mut c_void, vr: *const Vr, nvr: usize, _values: $values, _n_values: usize) -> Status {
            no_variables(c, stringify!($name), vr, nvr)
        }
    )*};
}

no_variables_of! {
    fmi3GetFloat32: *mut f32;
    fmi3SetFloat32: *const f32;
    fmi3GetInt8: *mut i8;
    fmi3SetInt8: *const i8;
    fmi3GetUInt8: *mut u8;
    fmi3SetUInt8: *const u8;
    fmi3GetInt16: *mut i16;
    fmi3SetInt16: *const i16;
    fmi3GetUInt16: *mut u16;
    fmi3SetUInt16: *const u16;
    fmi3GetUInt32: *mut u32;
    fmi3SetUInt32: *const u32;
    fmi3GetInt64: *mut i64;
    fmi3SetInt64: *const i64;
    fmi3GetUInt64: *mut u64;
    fmi3SetUInt64: *const u64;
    fmi3GetString: *mut *const c_char;
    fmi3SetString: *const *const c_char;
}

/// `fmi3GetBinary`: the FMUs have no binary variable.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetBinary(
    c: *mut c_void,
    vr: *const Vr,
    nvr: usize,
    _sizes: *mut usize,
    _values: *mut *const u8,
    _n_values: usize,
) -> Status {
    no_variables(c, "fmi3GetBinary", vr, nvr)
}

/// `fmi3SetBinary`: the FMUs have no binary variable.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3SetBinary(
    c: *mut c_void,
    vr: *const Vr,
    nvr: usize,
    _sizes: *const usize,
    _values: *const *const u8,
    _n_values: usize,
) -> Status {
    no_variables(c, "fmi3SetBinary", vr, nvr)
}

/// `fmi3GetClock`: the FMUs have no clock.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetClock(c: *mut c_void, vr: *const Vr, nvr: usize, _values: *mut bool) -> Status {
    no_variables(c, "fmi3GetClock", vr, nvr)
}

/// `fmi3SetClock`: the FMUs have no clock.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3SetClock(c: *mut c_void, vr: *const Vr, nvr: usize, _values: *const bool) -> Status {
    no_variables(c, "fmi3SetClock", vr, nvr)
}

/// `fmi3GetFMUState`: a copy of the whole instance (phase, parameters, inputs, slave).
///
/// # Safety
/// `state` points to a writable pointer, null or a state this FMU made.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetFMUState(c: *mut c_void, state: *mut *mut c_void) -> Status {
    // SAFETY: the contract above.
    unsafe { get_state(c, "fmi3GetFMUState", state) }
}

/// `fmi3SetFMUState`: back to a saved state.
#[unsafe(no_mangle)]
pub extern "C" fn fmi3SetFMUState(c: *mut c_void, state: *mut c_void) -> Status {
    set_state(c, "fmi3SetFMUState", state)
}

/// `fmi3FreeFMUState`.
///
/// # Safety
/// `state` is null or points to a pointer that is null or a state this FMU made.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeFMUState(c: *mut c_void, state: *mut *mut c_void) -> Status {
    // SAFETY: the contract above.
    unsafe { free_state(c, state) }
}

/// `fmi3DoStep`: from `current_communication_point` (the slave's time) by `step` (> 0). The
/// braking plant's run ending inside the step is `fmi3OK` with `terminateSimulation` and
/// `lastSuccessfulTime` at the stop (the standard's way to ask the importer to end, without an
/// early return, which this FMU does not make); a step after the end is `fmi3Discard`, nothing
/// moved; a refused step `fmi3Error`, nothing moved.
///
/// # Safety
/// The four output pointers are null or writable.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3DoStep(
    c: *mut c_void,
    current_communication_point: f64,
    step: f64,
    _no_prior: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    with(c, |i| {
        let result = i.step(current_communication_point, step);
        let t_now = i.slave.t_s().unwrap_or(i.t_start);
        let ended = i.slave.ended();
        // SAFETY: the contract above: each is null or writable.
        unsafe {
            for (p, v) in [
                (event_handling_needed, false),
                (early_return, false),
                (terminate_simulation, ended),
            ] {
                if !p.is_null() {
                    *p = v;
                }
            }
            if !last_successful_time.is_null() {
                *last_successful_time = t_now;
            }
        }
        match result {
            Ok(Stepped::Reached) => OK,
            Ok(Stepped::EndedAtPoint) => {
                i.log(OK, "logEvents", &format!("the run ended at {t_now} s"));
                OK
            }
            Ok(Stepped::Ended { why, .. }) => {
                i.log(
                    OK,
                    "logEvents",
                    &format!("fmi3DoStep: {why}: terminateSimulation, lastSuccessfulTime {t_now} s"),
                );
                OK
            }
            Ok(Stepped::Discard(why)) => {
                i.log(DISCARD, "logStatusDiscard", &format!("fmi3DoStep: {why}"));
                DISCARD
            }
            Ok(Stepped::Error(why)) | Err(why) => i.error(&format!("fmi3DoStep: {why}")),
        }
    })
}

/// Functions of what the FMUs do not offer: each `fmi3Error` with the reason logged.
macro_rules! not_offered {
    ($($name:ident($($arg:ident: $ty:ty),*) => $why:expr;)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: not offered (", $why, ").")]
        #[unsafe(no_mangle)]
        pub extern "C" fn $name(c: *mut c_void $(, $arg: $ty)*) -> Status {
            $(let _ = $arg;)*
            unsupported(c, concat!(stringify!($name), " (", $why, ")"))
        }
    )*};
}

not_offered! {
    fmi3GetNumberOfVariableDependencies(vr: Vr, n: *mut usize) => "the dependencies are in modelDescription.xml";
    fmi3GetVariableDependencies(dependent: Vr, ei_dep: *mut usize, independents: *mut Vr, ei_ind: *mut usize, kinds: *mut i32, n: usize) => "the dependencies are in modelDescription.xml";
    fmi3SerializedFMUStateSize(state: *mut c_void, size: *mut usize) => "canSerializeFMUState is false";
    fmi3SerializeFMUState(state: *mut c_void, bytes: *mut u8, size: usize) => "canSerializeFMUState is false";
    fmi3DeserializeFMUState(bytes: *const u8, size: usize, state: *mut *mut c_void) => "canSerializeFMUState is false";
    fmi3GetDirectionalDerivative(unknowns: *const Vr, nu: usize, knowns: *const Vr, nk: usize, seed: *const f64, ns: usize, sens: *mut f64, nsens: usize) => "providesDirectionalDerivatives is false";
    fmi3GetAdjointDerivative(unknowns: *const Vr, nu: usize, knowns: *const Vr, nk: usize, seed: *const f64, ns: usize, sens: *mut f64, nsens: usize) => "providesAdjointDerivatives is false";
    fmi3EnterConfigurationMode() => "the FMUs have no structural parameter";
    fmi3ExitConfigurationMode() => "the FMUs have no structural parameter";
    fmi3GetIntervalDecimal(vr: *const Vr, n: usize, intervals: *mut f64, qualifiers: *mut i32) => "the FMUs have no clock";
    fmi3GetIntervalFraction(vr: *const Vr, n: usize, counters: *mut u64, resolutions: *mut u64, qualifiers: *mut i32) => "the FMUs have no clock";
    fmi3GetShiftDecimal(vr: *const Vr, n: usize, shifts: *mut f64) => "the FMUs have no clock";
    fmi3GetShiftFraction(vr: *const Vr, n: usize, counters: *mut u64, resolutions: *mut u64) => "the FMUs have no clock";
    fmi3SetIntervalDecimal(vr: *const Vr, n: usize, intervals: *const f64) => "the FMUs have no clock";
    fmi3SetIntervalFraction(vr: *const Vr, n: usize, counters: *const u64, resolutions: *const u64) => "the FMUs have no clock";
    fmi3SetShiftDecimal(vr: *const Vr, n: usize, shifts: *const f64) => "the FMUs have no clock";
    fmi3SetShiftFraction(vr: *const Vr, n: usize, counters: *const u64, resolutions: *const u64) => "the FMUs have no clock";
    fmi3EvaluateDiscreteStates() => "hasEventMode is false";
    fmi3UpdateDiscreteStates(need_update: *mut bool, terminate: *mut bool, nominals: *mut bool, values: *mut bool, next_defined: *mut bool, next: *mut f64) => "hasEventMode is false";
    fmi3EnterContinuousTimeMode() => "Model Exchange is not offered";
    fmi3CompletedIntegratorStep(no_prior: bool, enter_event_mode: *mut bool, terminate: *mut bool) => "Model Exchange is not offered";
    fmi3SetTime(time: f64) => "Model Exchange is not offered";
    fmi3SetContinuousStates(x: *const f64, n: usize) => "Model Exchange is not offered";
    fmi3GetContinuousStateDerivatives(dx: *mut f64, n: usize) => "Model Exchange is not offered";
    fmi3GetEventIndicators(z: *mut f64, n: usize) => "Model Exchange is not offered";
    fmi3GetContinuousStates(x: *mut f64, n: usize) => "Model Exchange is not offered";
    fmi3GetNominalsOfContinuousStates(nominals: *mut f64, n: usize) => "Model Exchange is not offered";
    fmi3GetNumberOfEventIndicators(n: *mut usize) => "Model Exchange is not offered";
    fmi3GetNumberOfContinuousStates(n: *mut usize) => "Model Exchange is not offered";
    fmi3GetOutputDerivatives(vr: *const Vr, nvr: usize, orders: *const i32, values: *mut f64, n_values: usize) => "maxOutputDerivativeOrder is 0";
    fmi3ActivateModelPartition(clock: Vr, time: f64) => "Scheduled Execution is not offered";
}
