//! `pdl-fmi`: pdl's valve and braking plant as FMI 2.0 Co-Simulation FMUs (issue 19,
//! docs/model.md §12), one library for both: the GUID the host passes tells which.
//!
//! The C API of the standard's `fmi2Functions.h`, written by hand against it (no bindgen, so
//! the build needs no libclang): every function the standard lists for Co-Simulation. Each
//! checks its instance, its phase and its arguments, logs the reason of every `fmi2Error`
//! through the host's logger, and returns success only for what it did. No panic crosses the
//! boundary: each body runs under `catch_unwind`, a panic is `fmi2Fatal` with its message logged.
//!
//! `unsafe` is allowed in this crate alone: a C ABI hands over raw pointers, and each use says
//! what the standard guarantees about it.

#![allow(unsafe_code)]

pub mod model;
pub mod slave;

use std::ffi::{CStr, CString, c_char, c_int, c_uint, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};

use pdl_core::params::{Params, paths};

use model::{Causality, Kind, PARAMETER_VR, Type, Variable};
use slave::{SavedSlave, Slave, Stepped};

/// `fmi2Status`.
pub type Status = c_int;
/// `fmi2OK`.
pub const OK: Status = 0;
/// `fmi2Warning`.
pub const WARNING: Status = 1;
/// `fmi2Discard`.
pub const DISCARD: Status = 2;
/// `fmi2Error`.
pub const ERROR: Status = 3;
/// `fmi2Fatal`.
pub const FATAL: Status = 4;

/// `fmi2CallbackLogger`: `(environment, instance name, status, category, message, ...)`.
pub type Logger = unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...);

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

/// The instance's phase in the standard's state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Instantiated,
    Initialization,
    StepMode,
    Terminated,
}

/// What a saved FMU state holds.
#[derive(Debug, Clone)]
struct Saved {
    phase: Phase,
    params: Params,
    slave: SavedSlave,
    t_start: f64,
}

/// One FMU instance.
struct Instance {
    name: CString,
    logger: Option<Logger>,
    environment: *mut c_void,
    logging_on: bool,
    phase: Phase,
    kind: Kind,
    vars: Vec<Variable>,
    /// Signals first in `vars`; parameter `k` is `vars[signals + k]`.
    signals: usize,
    /// The parameters the FMU was written with (its `resources/`), for `fmi2Reset`.
    written: Params,
    params: Params,
    slave: Slave,
    t_start: f64,
}

impl Instance {
    /// Log `message` under `category` with `status` (every error, and the rest when logging is on).
    fn log(&self, status: Status, category: &str, message: &str) {
        if status < ERROR && !self.logging_on {
            return;
        }
        log_to(self.logger, self.environment, &self.name, status, category, message);
    }

    fn error(&self, message: &str) -> Status {
        self.log(ERROR, "logStatusError", message);
        ERROR
    }

    fn saved(&self) -> Saved {
        Saved {
            phase: self.phase,
            params: self.params.clone(),
            slave: self.slave.save(),
            t_start: self.t_start,
        }
    }

    fn restore(&mut self, s: &Saved) -> Result<(), String> {
        self.slave = Slave::restore(&s.slave)?;
        self.phase = s.phase;
        self.params = s.params.clone();
        self.t_start = s.t_start;
        Ok(())
    }

    /// The variable of value reference `vr`, of type `ty`.
    fn variable(&self, vr: u32, ty: Type) -> Result<Variable, String> {
        let found = if vr >= PARAMETER_VR {
            self.vars
                .get(self.signals + (vr - PARAMETER_VR) as usize)
                .filter(|v| v.vr == vr)
        } else {
            self.vars[..self.signals].iter().find(|v| v.vr == vr)
        };
        let v = *found.ok_or_else(|| unknown(vr))?;
        if v.ty != ty {
            return Err(format!(
                "value reference {vr} ({}) is a{} {}, not a{} {}",
                v.name,
                article(v.ty),
                v.ty.name(),
                article(ty),
                ty.name()
            ));
        }
        Ok(v)
    }

    fn get(&self, vr: u32, ty: Type) -> Result<f64, String> {
        let v = self.variable(vr, ty)?;
        match v.causality {
            Causality::Parameter => parameter(self.kind, vr)?.get(&self.params).map_err(|e| e.to_string()),
            Causality::Output if self.phase == Phase::Instantiated => Err(format!(
                "output {} read before fmi2EnterInitializationMode: it is calculated",
                v.name
            )),
            _ => self.slave.get(&v, &self.params, self.t_start),
        }
    }

    fn set(&mut self, vr: u32, ty: Type, value: f64) -> Result<(), String> {
        let v = self.variable(vr, ty)?;
        match v.causality {
            Causality::Output => Err(format!(
                "{} (value reference {vr}) is an output: it cannot be set",
                v.name
            )),
            Causality::Input => self.slave.set(&v, value),
            Causality::Parameter => {
                let p = parameter(self.kind, vr)?;
                if !matches!(self.phase, Phase::Instantiated | Phase::Initialization) {
                    return Err(format!(
                        "{} = {value}: a parameter is set before fmi2ExitInitializationMode, not after",
                        p.path
                    ));
                }
                let mut next = self.params.clone();
                p.set(&mut next, value).map_err(|e| e.to_string())?;
                next.validate().map_err(|e| e.to_string())?;
                self.params = next;
                Ok(())
            }
        }
    }
}

fn article(t: Type) -> &'static str {
    match t {
        Type::Integer => "n",
        _ => "",
    }
}

/// Log through the host's `logger`, the message passed as a `"%s"` argument so a '%' in it is
/// text, not a format.
fn log_to(
    logger: Option<Logger>,
    environment: *mut c_void,
    name: &CStr,
    status: Status,
    category: &str,
    message: &str,
) {
    if let Some(logger) = logger {
        let (cat, msg) = (cstring(category), cstring(message));
        // SAFETY: the host gave this logger for this instance (fmi2Instantiate); every pointer
        // passed is a NUL-terminated string alive for the call.
        unsafe {
            logger(
                environment,
                name.as_ptr(),
                status,
                cat.as_ptr(),
                c"%s".as_ptr(),
                msg.as_ptr(),
            );
        }
    }
}

/// The registry path of parameter value reference `vr` of `kind`.
fn parameter(kind: Kind, vr: u32) -> Result<&'static paths::ParamPath, String> {
    let k = vr.checked_sub(PARAMETER_VR).ok_or_else(|| unknown(vr))? as usize;
    model::parameters(kind).get(k).copied().ok_or_else(|| unknown(vr))
}

fn unknown(vr: u32) -> String {
    format!("unknown value reference {vr} (see modelDescription.xml)")
}

fn cstring(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}

/// Run `f` on the instance behind `c`, a panic turned into `fmi2Fatal`.
fn with(c: *mut c_void, f: impl FnOnce(&mut Instance) -> Status) -> Status {
    if c.is_null() {
        return ERROR;
    }
    // SAFETY: a non-null component is one fmi2Instantiate returned and fmi2FreeInstance has not
    // freed (the standard forbids the host any other); the host calls one function at a time.
    let inst = unsafe { &mut *(c as *mut Instance) };
    match catch_unwind(AssertUnwindSafe(|| f(inst))) {
        Ok(s) => s,
        Err(panic) => {
            let why = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            inst.log(
                FATAL,
                "logStatusFatal",
                &format!("internal error (a bug in pdl, please report it): {why}"),
            );
            FATAL
        }
    }
}

/// The `n` values at `p` as a slice (empty for `n` = 0, whatever `p`).
///
/// # Safety
/// `p` points to `n` values, as the standard requires of every array argument.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        return Some(&[]);
    }
    if p.is_null() {
        return None;
    }
    // SAFETY: the caller's contract.
    Some(unsafe { std::slice::from_raw_parts(p, n) })
}

/// The `n` values at `p` to write (empty for `n` = 0).
///
/// # Safety
/// `p` points to `n` writable values.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        return Some(&mut []);
    }
    if p.is_null() {
        return None;
    }
    // SAFETY: the caller's contract.
    Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// The file a `fmuResourceLocation` URI names (`file:///dir`, `file:/dir`,
/// `file://localhost/dir`, percent-encoded), or `None` for another scheme. By hand: the FMI
/// standard fixes this one form, and a URL crate would bring its IDNA tables into every FMU.
pub fn resource_dir(uri: &str) -> Option<std::path::PathBuf> {
    let rest = uri.strip_prefix("file:")?;
    let path = if let Some(r) = rest.strip_prefix("//") {
        let slash = r.find('/')?;
        match &r[..slash] {
            "" | "localhost" => &r[slash..],
            _ => return None,
        }
    } else {
        rest
    };
    let bytes = path.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    let mut s = String::from_utf8(out).ok()?;
    // A Windows drive (`file:///C:/dir`) is `C:/dir`.
    if s.len() > 2 && s.as_bytes()[0] == b'/' && s.as_bytes()[2] == b':' {
        s.remove(0);
    }
    Some(std::path::PathBuf::from(s))
}

/// The parameters an FMU was written with: its `resources/params.toml`, or the defaults when
/// the host gives no resource location.
fn written_params(location: Option<&str>) -> Result<Params, String> {
    let Some(uri) = location else {
        return Ok(Params::default());
    };
    let dir = resource_dir(uri).ok_or_else(|| format!("fmuResourceLocation {uri}: not a file: URI"))?;
    let file = dir.join(model::PARAMS_FILE);
    match std::fs::read_to_string(&file) {
        Ok(text) => Params::from_toml_str(&text, &file.display().to_string()).map_err(|e| e.to_string()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Params::default()),
        Err(e) => Err(format!("{}: {e}", file.display())),
    }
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
            log_to(logger, environment, &name, ERROR, "logStatusError", why);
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
        let params = match written_params(location.as_deref()) {
            Ok(p) => p,
            Err(why) => return fail(&format!("the FMU's parameters: {why}")),
        };
        if fmu_guid.is_null() {
            return fail("fmi2Instantiate: a null GUID");
        }
        // SAFETY: a NUL-terminated string, by the contract.
        let given = unsafe { CStr::from_ptr(fmu_guid) }.to_string_lossy().into_owned();
        let Some(kind) = Kind::ALL.into_iter().find(|k| model::guid(*k, &params) == given) else {
            let own: Vec<String> = Kind::ALL
                .iter()
                .map(|k| format!("{} {}", k.name(), model::guid(*k, &params)))
                .collect();
            return fail(&format!(
                "GUID {given} is not this FMU's ({}, with the parameters of its resources)",
                own.join(", ")
            ));
        };
        let vars = model::variables(kind);
        let signals = vars.iter().take_while(|v| v.causality != Causality::Parameter).count();
        let inst = Instance {
            name,
            logger,
            environment,
            logging_on: logging_on != 0,
            phase: Phase::Instantiated,
            kind,
            vars,
            signals,
            written: params.clone(),
            params,
            slave: Slave::new(kind),
            t_start: 0.0,
        };
        Some(Box::into_raw(Box::new(inst)) as *mut c_void)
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
        if i.phase != Phase::Instantiated {
            return i.error("fmi2SetupExperiment is called once, before fmi2EnterInitializationMode");
        }
        if !start_time.is_finite() {
            return i.error(&format!("startTime = {start_time}: must be finite"));
        }
        if tolerance_defined != 0 {
            let mut next = i.params.clone();
            next.solver.rtol = tolerance;
            if let Err(e) = next.validate() {
                return i.error(&format!("tolerance: {e}"));
            }
            i.params = next;
        }
        i.t_start = start_time;
        OK
    })
}

/// `fmi2EnterInitializationMode`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> Status {
    with(c, |i| {
        if i.phase != Phase::Instantiated {
            return i.error("fmi2EnterInitializationMode after it already was");
        }
        i.phase = Phase::Initialization;
        OK
    })
}

/// `fmi2ExitInitializationMode`: the slave at rest at the start time with the inputs set.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> Status {
    with(c, |i| {
        if i.phase != Phase::Initialization {
            return i.error("fmi2ExitInitializationMode outside the initialisation mode");
        }
        let params = i.params.clone();
        match i.slave.start(&params, i.t_start) {
            Ok(()) => {
                i.phase = Phase::StepMode;
                OK
            }
            Err(e) => i.error(&e),
        }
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
        i.phase = Phase::Instantiated;
        i.params = i.written.clone();
        i.slave = Slave::new(i.kind);
        i.t_start = 0.0;
        OK
    })
}

/// Get `nvr` values of type `ty` through `put` (which converts each to the C type).
///
/// # Safety
/// `vr` points to `nvr` values.
unsafe fn get_values(
    c: *mut c_void,
    function: &str,
    ty: Type,
    vr: *const c_uint,
    nvr: usize,
    mut put: impl FnMut(usize, f64) -> bool,
) -> Status {
    with(c, |i| {
        // SAFETY: the contract above.
        let Some(vrs) = (unsafe { slice(vr, nvr) }) else {
            return i.error(&format!("{function}: a null array with nvr > 0"));
        };
        for (k, v) in vrs.iter().enumerate() {
            match i.get(*v, ty) {
                Ok(x) => {
                    if !put(k, x) {
                        return i.error(&format!("{function}: a null value array with nvr > 0"));
                    }
                }
                Err(why) => return i.error(&format!("{function}: {why}")),
            }
        }
        OK
    })
}

/// Set `nvr` values of type `ty`, each read by `value(k)`. A refused value stops there: those
/// before it are set, as the standard allows (the status is `fmi2Error`).
///
/// # Safety
/// `vr` points to `nvr` values.
unsafe fn set_values(
    c: *mut c_void,
    function: &str,
    ty: Type,
    vr: *const c_uint,
    nvr: usize,
    value: impl Fn(usize) -> Option<f64>,
) -> Status {
    with(c, |i| {
        // SAFETY: the contract above.
        let Some(vrs) = (unsafe { slice(vr, nvr) }) else {
            return i.error(&format!("{function}: a null array with nvr > 0"));
        };
        if i.phase == Phase::Terminated {
            return i.error(&format!("{function} after fmi2Terminate"));
        }
        for (k, v) in vrs.iter().enumerate() {
            let Some(x) = value(k) else {
                return i.error(&format!("{function}: a null value array with nvr > 0"));
            };
            if let Err(why) = i.set(*v, ty, x) {
                return i.error(&format!("{function}: {why}"));
            }
        }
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
    let out = unsafe { slice_mut(value, nvr) };
    let mut out = out;
    // SAFETY: the contract above.
    unsafe {
        get_values(c, "fmi2GetReal", Type::Real, vr, nvr, |k, x| match out.as_deref_mut() {
            Some(o) => {
                o[k] = x;
                true
            }
            None => false,
        })
    }
}

/// `fmi2SetReal`: the inputs (any time) and the parameters (before the end of initialisation).
///
/// # Safety
/// `vr` and `value` point to `nvr` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetReal(c: *mut c_void, vr: *const c_uint, nvr: usize, value: *const f64) -> Status {
    // SAFETY: the contract above.
    let vals = unsafe { slice(value, nvr) };
    // SAFETY: the contract above.
    unsafe { set_values(c, "fmi2SetReal", Type::Real, vr, nvr, |k| vals.map(|v| v[k])) }
}

/// `fmi2GetInteger`: the valve's core mode, the plant's edge counts.
///
/// # Safety
/// `vr` and `value` point to `nvr` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetInteger(c: *mut c_void, vr: *const c_uint, nvr: usize, value: *mut c_int) -> Status {
    // SAFETY: the contract above.
    let mut out = unsafe { slice_mut(value, nvr) };
    // SAFETY: the contract above.
    unsafe {
        get_values(c, "fmi2GetInteger", Type::Integer, vr, nvr, |k, x| {
            match out.as_deref_mut() {
                Some(o) => {
                    o[k] = x as c_int;
                    true
                }
                None => false,
            }
        })
    }
}

/// `fmi2SetInteger`: the plant's edge counts (the valve has no integer input).
///
/// # Safety
/// `vr` and `value` point to `nvr` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetInteger(c: *mut c_void, vr: *const c_uint, nvr: usize, value: *const c_int) -> Status {
    // SAFETY: the contract above.
    let vals = unsafe { slice(value, nvr) };
    // SAFETY: the contract above.
    unsafe {
        set_values(c, "fmi2SetInteger", Type::Integer, vr, nvr, |k| {
            vals.map(|v| f64::from(v[k]))
        })
    }
}

/// `fmi2GetBoolean`: the plant's flags (the valve has none).
///
/// # Safety
/// `vr` and `value` point to `nvr` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBoolean(c: *mut c_void, vr: *const c_uint, nvr: usize, value: *mut c_int) -> Status {
    // SAFETY: the contract above.
    let mut out = unsafe { slice_mut(value, nvr) };
    // SAFETY: the contract above.
    unsafe {
        get_values(c, "fmi2GetBoolean", Type::Boolean, vr, nvr, |k, x| {
            match out.as_deref_mut() {
                Some(o) => {
                    o[k] = c_int::from(x != 0.0);
                    true
                }
                None => false,
            }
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
    let vals = unsafe { slice(value, nvr) };
    // SAFETY: the contract above.
    unsafe {
        set_values(c, "fmi2SetBoolean", Type::Boolean, vr, nvr, |k| {
            vals.map(|v| f64::from(u8::from(v[k] != 0)))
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

/// A getter or setter of a type the FMU has no variable of: `nvr` = 0 is a no-op, anything
/// else an unknown reference.
fn no_variables(c: *mut c_void, function: &str, vr: *const c_uint, nvr: usize) -> Status {
    with(c, |i| {
        if nvr == 0 {
            return OK;
        }
        // SAFETY: `vr` points to `nvr` values, as the standard requires.
        let first = unsafe { slice(vr, nvr) }.and_then(|v| v.first().copied());
        i.error(&format!(
            "{function}: {} (this FMU has no variable of that type)",
            first.map_or("a null array".to_string(), unknown)
        ))
    })
}

/// `fmi2GetFMUstate`: a copy of the whole instance (phase, parameters, inputs, slave).
///
/// # Safety
/// `state` points to a writable pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(c: *mut c_void, state: *mut *mut c_void) -> Status {
    with(c, |i| {
        if state.is_null() {
            return i.error("fmi2GetFMUstate: a null state pointer");
        }
        let saved = Box::new(i.saved());
        // SAFETY: `state` is writable; a non-null old state is one this FMU gave, overwritten
        // in place as the standard allows.
        unsafe {
            let old = *state;
            if old.is_null() {
                *state = Box::into_raw(saved) as *mut c_void;
            } else {
                *(old as *mut Saved) = *saved;
            }
        }
        OK
    })
}

/// `fmi2SetFMUstate`: back to a saved state.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetFMUstate(c: *mut c_void, state: *mut c_void) -> Status {
    with(c, |i| {
        if state.is_null() {
            return i.error("fmi2SetFMUstate: a null state");
        }
        // SAFETY: a non-null state is one fmi2GetFMUstate made and fmi2FreeFMUstate has not freed.
        let saved = unsafe { &*(state as *const Saved) };
        match i.restore(saved) {
            Ok(()) => OK,
            Err(why) => i.error(&format!("fmi2SetFMUstate: {why}")),
        }
    })
}

/// `fmi2FreeFMUstate`.
///
/// # Safety
/// `state` is null or points to a state this FMU made (or null).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: *mut c_void, state: *mut *mut c_void) -> Status {
    with(c, |_| {
        if !state.is_null() {
            // SAFETY: `*state` is null or from Box::into_raw in fmi2GetFMUstate, freed once.
            unsafe {
                if !(*state).is_null() {
                    drop(Box::from_raw(*state as *mut Saved));
                }
                *state = std::ptr::null_mut();
            }
        }
        OK
    })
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

fn unsupported(c: *mut c_void, what: &str) -> Status {
    with(c, |i| i.error(&format!("not supported: {what}")))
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
    with(c, |i| {
        if i.phase != Phase::StepMode {
            return i
                .error("fmi2DoStep outside the step mode (after fmi2ExitInitializationMode, before fmi2Terminate)");
        }
        if !(step.is_finite() && step > 0.0) {
            return i.error(&format!(
                "fmi2DoStep: communicationStepSize = {step}: must be a finite number > 0 s"
            ));
        }
        let Some(t) = i.slave.t_s() else {
            return i.error("fmi2DoStep: no slave (initialisation did not finish)");
        };
        if (current_communication_point - t).abs() > 1e-9 * t.abs().max(1.0) {
            let msg =
                format!("fmi2DoStep: currentCommunicationPoint = {current_communication_point} s, the FMU is at {t} s");
            return i.error(&msg);
        }
        match i.slave.do_step(step) {
            Stepped::Reached => OK,
            Stepped::EndedAtPoint => {
                i.log(OK, "logEvents", &format!("the run ended at {} s", t + step));
                OK
            }
            Stepped::Discard(why) => {
                i.log(DISCARD, "logStatusDiscard", &format!("fmi2DoStep: {why}"));
                DISCARD
            }
            Stepped::Error(why) => i.error(&format!("fmi2DoStep: {why}")),
        }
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
