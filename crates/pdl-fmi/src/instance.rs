//! One FMU instance, whichever version of the standard its host speaks: the phase of the
//! state machine, the parameters, the model behind it ([`Slave`]), the checks every call makes
//! and the messages it logs. `fmi2.rs` and `fmi3.rs` are the two C APIs over it.

use std::ffi::{CStr, CString, c_char, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};

use pdl_core::params::{Params, paths};

use crate::model::{self, Causality, Kind, PARAMETER_VR, Type, Variable, Version};
use crate::slave::{SavedSlave, Slave, Stepped};
use crate::{ERROR, FATAL, OK, Status};
use std::ffi::c_uint;

/// The instance's phase in the standard's state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Phase {
    Instantiated,
    Initialization,
    StepMode,
    Terminated,
}

/// What a saved FMU state holds.
#[derive(Debug, Clone)]
pub(crate) struct Saved {
    phase: Phase,
    params: Params,
    slave: SavedSlave,
    t_start: f64,
}

/// `fmi2CallbackLogger`: `(environment, instance name, status, category, message, ...)`.
pub type Logger2 = unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...);

/// `fmi3LogMessageCallback`: `(environment, status, category, message)`.
pub type Logger3 = unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char);

/// Where an instance's messages go: the host's logger of either version, and its environment.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Sink {
    /// FMI 2.0's printf-style logger.
    V2(Option<Logger2>, *mut c_void),
    /// FMI 3.0's message callback.
    V3(Option<Logger3>, *mut c_void),
}

impl Sink {
    /// Send `message` under `category` with `status`.
    pub(crate) fn send(&self, name: &CStr, status: Status, category: &str, message: &str) {
        let (cat, msg) = (cstring(category), cstring(message));
        match *self {
            // The message goes through "%s", so a '%' in it is text, not a format.
            // SAFETY: the host gave this logger for this instance; every pointer passed is a
            // NUL-terminated string alive for the call.
            Sink::V2(Some(logger), env) => unsafe {
                logger(env, name.as_ptr(), status, cat.as_ptr(), c"%s".as_ptr(), msg.as_ptr());
            },
            // SAFETY: as above.
            Sink::V3(Some(logger), env) => unsafe { logger(env, status, cat.as_ptr(), msg.as_ptr()) },
            _ => {}
        }
    }
}

/// One FMU instance.
pub(crate) struct Instance {
    pub(crate) name: CString,
    pub(crate) sink: Sink,
    pub(crate) logging_on: bool,
    pub(crate) phase: Phase,
    pub(crate) kind: Kind,
    pub(crate) version: Version,
    vars: Vec<Variable>,
    /// Signals first in `vars`; parameter `k` is `vars[signals + k]`.
    signals: usize,
    /// The parameters the FMU was written with (its `resources/`), for a reset.
    written: Params,
    pub(crate) params: Params,
    pub(crate) slave: Slave,
    pub(crate) t_start: f64,
    /// The host set `solver.rtol` as a parameter: the experiment's tolerance does not override
    /// it, whichever came first (FMI 2.0 hosts set up the experiment before the start values,
    /// FMI 3.0 hosts after).
    rtol_set: bool,
}

impl Instance {
    /// The instance of the model whose token (GUID) is `token` in `version`, with the parameters
    /// `params` the FMU was written with, or why there is none.
    pub(crate) fn new(
        name: CString,
        sink: Sink,
        logging_on: bool,
        version: Version,
        token: &str,
        params: Params,
    ) -> Result<Instance, String> {
        let Some(kind) = Kind::ALL
            .into_iter()
            .find(|k| model::guid(*k, version, &params) == token)
        else {
            let own: Vec<String> = Kind::ALL
                .iter()
                .map(|k| format!("{} {}", k.name(), model::guid(*k, version, &params)))
                .collect();
            return Err(format!(
                "{} {token} is not this FMU's ({}, with the parameters of its resources)",
                version.token_name(),
                own.join(", ")
            ));
        };
        let vars = model::variables(kind, version);
        let signals = vars.iter().take_while(|v| v.causality != Causality::Parameter).count();
        Ok(Instance {
            name,
            sink,
            logging_on,
            phase: Phase::Instantiated,
            kind,
            version,
            vars,
            signals,
            written: params.clone(),
            params,
            slave: Slave::new(kind, version),
            t_start: 0.0,
            rtol_set: false,
        })
    }

    /// Log `message` under `category` with `status` (every error, and the rest when logging is on).
    pub(crate) fn log(&self, status: Status, category: &str, message: &str) {
        if status < ERROR && !self.logging_on {
            return;
        }
        self.sink.send(&self.name, status, category, message);
    }

    /// Log `message` as an error: `fmi2Error` / `fmi3Error`.
    pub(crate) fn error(&self, message: &str) -> Status {
        self.log(ERROR, "logStatusError", message);
        ERROR
    }

    pub(crate) fn saved(&self) -> Saved {
        Saved {
            phase: self.phase,
            params: self.params.clone(),
            slave: self.slave.save(),
            t_start: self.t_start,
        }
    }

    pub(crate) fn restore(&mut self, s: &Saved) -> Result<(), String> {
        self.slave = Slave::restore(&s.slave)?;
        self.phase = s.phase;
        self.params = s.params.clone();
        self.t_start = s.t_start;
        Ok(())
    }

    /// Set up the experiment: the tolerance, if given, is `solver.rtol` unless the host set that
    /// parameter itself; the start time is the slave's. Only before the initialisation.
    pub(crate) fn setup(&mut self, tolerance: Option<f64>, start_time: f64) -> Result<(), String> {
        if self.phase != Phase::Instantiated {
            return Err("the experiment is set up once, before the initialisation mode".into());
        }
        if !start_time.is_finite() {
            return Err(format!("startTime = {start_time}: must be finite"));
        }
        if let Some(tol) = tolerance.filter(|_| !self.rtol_set) {
            let mut next = self.params.clone();
            next.solver.rtol = tol;
            next.validate().map_err(|e| format!("tolerance: {e}"))?;
            self.params = next;
        }
        self.t_start = start_time;
        Ok(())
    }

    /// Enter the initialisation mode.
    pub(crate) fn enter_initialization(&mut self) -> Result<(), String> {
        if self.phase != Phase::Instantiated {
            return Err("the initialisation mode is entered once, after instantiation".into());
        }
        self.phase = Phase::Initialization;
        Ok(())
    }

    /// Leave it: the slave at rest at the start time with the inputs set.
    pub(crate) fn exit_initialization(&mut self) -> Result<(), String> {
        if self.phase != Phase::Initialization {
            return Err("outside the initialisation mode".into());
        }
        let params = self.params.clone();
        self.slave.start(&params, self.t_start)?;
        self.phase = Phase::StepMode;
        Ok(())
    }

    /// Back to the instantiated state with the parameters the FMU was written with.
    pub(crate) fn reset(&mut self) {
        self.phase = Phase::Instantiated;
        self.params = self.written.clone();
        self.slave = Slave::new(self.kind, self.version);
        self.t_start = 0.0;
        self.rtol_set = false;
    }

    /// Check a step from `t` by `h` and take it; `Err` is a refused call (nothing moved).
    pub(crate) fn step(&mut self, t: f64, h: f64) -> Result<Stepped, String> {
        if self.phase != Phase::StepMode {
            let f = self.version.prefix();
            return Err(format!(
                "outside the step mode (after {f}ExitInitializationMode, before {f}Terminate)"
            ));
        }
        if !(h.is_finite() && h > 0.0) {
            return Err(format!("communicationStepSize = {h}: must be a finite number > 0 s"));
        }
        let Some(now) = self.slave.t_s() else {
            return Err("no slave (initialisation did not finish)".into());
        };
        if (t - now).abs() > 1e-9 * now.abs().max(1.0) {
            return Err(format!("currentCommunicationPoint = {t} s, the FMU is at {now} s"));
        }
        Ok(self.slave.do_step(h))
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
            let (is, asked) = (v.ty.name(self.version), ty.name(self.version));
            return Err(format!(
                "value reference {vr} ({}) is a{} {is}, not a{} {asked}",
                v.name,
                article(is),
                article(asked),
            ));
        }
        Ok(v)
    }

    /// The value of `vr` (of type `ty`) as a double.
    pub(crate) fn get(&self, vr: u32, ty: Type) -> Result<f64, String> {
        let v = self.variable(vr, ty)?;
        match v.causality {
            Causality::Parameter => parameter(self.kind, vr)?.get(&self.params).map_err(|e| e.to_string()),
            Causality::Independent => Ok(self.slave.t_s().unwrap_or(self.t_start)),
            Causality::Output if self.phase == Phase::Instantiated => Err(format!(
                "output {} read before the initialisation mode: it is calculated",
                v.name
            )),
            _ => self.slave.get(&v, &self.params, self.t_start),
        }
    }

    /// Set `vr` (of type `ty`) to `value`.
    pub(crate) fn set(&mut self, vr: u32, ty: Type, value: f64) -> Result<(), String> {
        let v = self.variable(vr, ty)?;
        match v.causality {
            Causality::Output | Causality::Independent => Err(format!(
                "{} (value reference {vr}) is an output: it cannot be set",
                v.name
            )),
            Causality::Input => self.slave.set(&v, value),
            Causality::Parameter => {
                let p = parameter(self.kind, vr)?;
                if !matches!(self.phase, Phase::Instantiated | Phase::Initialization) {
                    return Err(format!(
                        "{} = {value}: a parameter is set before {}ExitInitializationMode, not after",
                        p.path,
                        self.version.prefix()
                    ));
                }
                let mut next = self.params.clone();
                p.set(&mut next, value).map_err(|e| e.to_string())?;
                next.validate().map_err(|e| e.to_string())?;
                self.params = next;
                self.rtol_set |= p.path == "solver.rtol";
                Ok(())
            }
        }
    }
}

fn article(type_name: &str) -> &'static str {
    if type_name.starts_with(['I', 'U']) { "n" } else { "" }
}

/// The registry path of parameter value reference `vr` of `kind`.
pub(crate) fn parameter(kind: Kind, vr: u32) -> Result<&'static paths::ParamPath, String> {
    let k = vr.checked_sub(PARAMETER_VR).ok_or_else(|| unknown(vr))? as usize;
    model::parameters(kind).get(k).copied().ok_or_else(|| unknown(vr))
}

pub(crate) fn unknown(vr: u32) -> String {
    format!("unknown value reference {vr} (see modelDescription.xml)")
}

pub(crate) fn cstring(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}

/// Run `f` on the instance behind `c`, a panic turned into `fmi2Fatal`.
pub(crate) fn with(c: *mut c_void, f: impl FnOnce(&mut Instance) -> Status) -> Status {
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
pub(crate) unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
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
pub(crate) unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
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

/// Where a host says the FMU's resources are: FMI 2.0 gives a `file:` URI, FMI 3.0 a path.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Resources<'a> {
    /// `fmuResourceLocation`.
    Uri(&'a str),
    /// `resourcePath`.
    Path(&'a str),
}

/// The parameters an FMU was written with: its `resources/params.toml`, or the defaults when
/// the host gives no resource location or the folder has no such file.
pub(crate) fn written_params(location: Option<Resources<'_>>) -> Result<Params, String> {
    let dir = match location {
        None => return Ok(Params::default()),
        Some(Resources::Uri(uri)) => {
            resource_dir(uri).ok_or_else(|| format!("fmuResourceLocation {uri}: not a file: URI"))?
        }
        Some(Resources::Path(p)) => std::path::PathBuf::from(p),
    };
    let file = dir.join(model::PARAMS_FILE);
    match std::fs::read_to_string(&file) {
        Ok(text) => Params::from_toml_str(&text, &file.display().to_string()).map_err(|e| e.to_string()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Params::default()),
        Err(e) => Err(format!("{}: {e}", file.display())),
    }
}

/// Get `nvr` values of type `ty` into `values`, each converted to the C type by `from`.
///
/// # Safety
/// `vr` points to `nvr` values and `values` to `nvr` writable ones.
pub(crate) unsafe fn get_values<T>(
    c: *mut c_void,
    function: &str,
    ty: Type,
    vr: *const c_uint,
    nvr: usize,
    values: *mut T,
    from: fn(f64) -> T,
) -> Status {
    with(c, |i| {
        // SAFETY: the contract above.
        let (Some(vrs), Some(out)) = (unsafe { slice(vr, nvr) }, unsafe { slice_mut(values, nvr) }) else {
            return i.error(&format!("{function}: a null array with nvr > 0"));
        };
        for (v, o) in vrs.iter().zip(out.iter_mut()) {
            match i.get(*v, ty) {
                Ok(x) => *o = from(x),
                Err(why) => return i.error(&format!("{function}: {why}")),
            }
        }
        OK
    })
}

/// Set `nvr` values of type `ty` from `values`, each converted from the C type by `into`. A
/// refused value stops there: those before it are set, as the standard allows (the status is
/// an error).
///
/// # Safety
/// `vr` and `values` point to `nvr` values.
pub(crate) unsafe fn set_values<T: Copy>(
    c: *mut c_void,
    function: &str,
    ty: Type,
    vr: *const c_uint,
    nvr: usize,
    values: *const T,
    into: fn(T) -> f64,
) -> Status {
    with(c, |i| {
        // SAFETY: the contract above.
        let (Some(vrs), Some(vals)) = (unsafe { slice(vr, nvr) }, unsafe { slice(values, nvr) }) else {
            return i.error(&format!("{function}: a null array with nvr > 0"));
        };
        if i.phase == Phase::Terminated {
            return i.error(&format!("{function} after {}Terminate", i.version.prefix()));
        }
        for (v, x) in vrs.iter().zip(vals) {
            if let Err(why) = i.set(*v, ty, into(*x)) {
                return i.error(&format!("{function}: {why}"));
            }
        }
        OK
    })
}

/// A getter or setter of a type the FMU has no variable of: `nvr` = 0 is a no-op, anything
/// else an unknown reference.
pub(crate) fn no_variables(c: *mut c_void, function: &str, vr: *const c_uint, nvr: usize) -> Status {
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

/// `GetFMUState`: a copy of the whole instance into `*state` (a new one, or the old one
/// overwritten in place, as the standard allows).
///
/// # Safety
/// `state` is null or points to a writable pointer that is null or a state this FMU made.
pub(crate) unsafe fn get_state(c: *mut c_void, function: &str, state: *mut *mut c_void) -> Status {
    with(c, |i| {
        if state.is_null() {
            return i.error(&format!("{function}: a null state pointer"));
        }
        let saved = Box::new(i.saved());
        // SAFETY: the contract above.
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

/// `SetFMUState`: back to a saved state.
pub(crate) fn set_state(c: *mut c_void, function: &str, state: *mut c_void) -> Status {
    with(c, |i| {
        if state.is_null() {
            return i.error(&format!("{function}: a null state"));
        }
        // SAFETY: a non-null state is one GetFMUState made and FreeFMUState has not freed.
        let saved = unsafe { &*(state as *const Saved) };
        match i.restore(saved) {
            Ok(()) => OK,
            Err(why) => i.error(&format!("{function}: {why}")),
        }
    })
}

/// `FreeFMUState`.
///
/// # Safety
/// `state` is null or points to a pointer that is null or a state this FMU made.
pub(crate) unsafe fn free_state(c: *mut c_void, state: *mut *mut c_void) -> Status {
    with(c, |_| {
        if !state.is_null() {
            // SAFETY: `*state` is null or from Box::into_raw in get_state, freed once.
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

pub(crate) fn unsupported(c: *mut c_void, what: &str) -> Status {
    with(c, |i| i.error(&format!("not supported: {what}")))
}
