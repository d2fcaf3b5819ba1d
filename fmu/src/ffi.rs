//! The FMI 2.0 C interface: every Common and Co-Simulation function; and the
//! component, the call wrapper and the FMU-state functions that the FMI 3.0
//! interface ([`crate::ffi3`]) runs through too. With `ffi3`, all of the
//! crate's `unsafe`.
//!
//! Each exported function follows Reference-FMUs' `fmi2Functions.c`: it
//! checks for NULL, then the allowed-state mask of the function, then calls
//! one safe method of [`Instance`] and maps the `Result` to an `fmi2Status`.
//! A refused call logs why (category `logStatusError`) and moves the instance
//! to the error state; a panic is caught at the boundary (`catch_unwind`),
//! logged and reported as `fmi2Fatal`. The safety contract of every function
//! is the FMI 2.0 standard's: pointers are NULL or valid for the sizes
//! given, and a component is used by one thread at a time until
//! `fmi2FreeInstance`.
//!
//! The `const` block at the end checks every signature against fmi-sys's
//! bindgen types of the standard's headers, so a mismatch does not compile.
#![allow(
    clippy::missing_safety_doc,
    reason = "the safety contract is the FMI 2.0 standard's, stated in the module docs"
)]
#![allow(
    non_snake_case,
    reason = "function and argument names are the FMI 2.0 headers'"
)]

use crate::description;
use crate::error::FmuError;
use crate::instance::{Instance, allowed};
use crate::logging::{Category, LogSettings};
use crate::variables::{AccessType, Value};
use fmi_sys::fmi2::*;
use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::ptr::null_mut;

const OK: fmi2Status = fmi2Status_fmi2OK;
const DISCARD: fmi2Status = fmi2Status_fmi2Discard;
const ERROR: fmi2Status = fmi2Status_fmi2Error;
const FATAL: fmi2Status = fmi2Status_fmi2Fatal;

/// The importer's logger: FMI 2's takes the instance name and a format,
/// FMI 3's a plain message.
#[derive(Clone, Copy)]
pub(crate) enum Logger {
    /// `fmi2CallbackLogger` and its `componentEnvironment`.
    Fmi2(fmi2CallbackLogger, fmi2ComponentEnvironment),
    /// `fmi3LogMessageCallback` and its `instanceEnvironment`.
    Fmi3(
        fmi_sys::fmi3::fmi3LogMessageCallback,
        fmi_sys::fmi3::fmi3InstanceEnvironment,
    ),
}

/// What an `fmi2Component` (or an `fmi3Instance`) points to: both FMI
/// versions' functions run on the same component and the same [`Instance`].
pub(crate) struct Component {
    pub(crate) instance: Instance,
    pub(crate) log: LogSettings,
    pub(crate) logger: Logger,
    pub(crate) name: CString,
    /// Backing store of the strings fmi2GetString returned last: the standard
    /// keeps them valid until the next call.
    pub(crate) strings: Vec<CString>,
    /// FMU states this instance made and has not freed; a state pointer not
    /// in here is refused instead of dereferenced.
    pub(crate) states: Vec<*mut Instance>,
    /// FMI 3's configuration mode (a sub-state of instantiated in which
    /// structural parameters are set; FMI 2 has none).
    pub(crate) configuring: bool,
}

impl Component {
    /// A new instance's component, boxed as the FFI hands it out.
    pub(crate) fn boxed(name: CString, logger: Logger, logging_on: bool) -> Box<Self> {
        Box::new(Self {
            instance: Instance::new(),
            log: LogSettings::new(logging_on),
            logger,
            name,
            strings: Vec::new(),
            states: Vec::new(),
            configuring: false,
        })
    }

    /// Logs `message` if `category` is enabled; the text is only formatted
    /// then, so a disabled category costs no allocation on the hot path.
    pub(crate) fn log(
        &self,
        status: fmi2Status,
        category: Category,
        message: std::fmt::Arguments<'_>,
    ) {
        if self.log.enabled(category) {
            log_to(
                self.logger,
                &self.name,
                status,
                category,
                &message.to_string(),
            );
        }
    }

    fn own_state(&self, state: fmi2FMUstate) -> Result<*mut Instance, FmuError> {
        let state = state.cast::<Instance>();
        if state.is_null() || !self.states.contains(&state) {
            return Err(FmuError::UnknownState);
        }
        Ok(state)
    }

    /// Stores `snapshot` in `*slot`: in place if it already holds one of this
    /// instance's states, else as a new state.
    fn store_state(&mut self, slot: &mut fmi2FMUstate, snapshot: Instance) {
        let existing = slot.cast::<Instance>();
        if !existing.is_null() && self.states.contains(&existing) {
            // SAFETY: `existing` is a live state made by this instance (it is
            // in `states`, and freed states are removed from it).
            unsafe { *existing = snapshot };
        } else {
            let state = Box::into_raw(Box::new(snapshot));
            self.states.push(state);
            *slot = state.cast();
        }
    }
}

/// Sends one message to the importer's logger, if it gave one.
pub(crate) fn log_to(
    logger: Logger,
    instance_name: &CStr,
    status: fmi2Status,
    category: Category,
    message: &str,
) {
    if let Logger::Fmi3(logger, environment) = logger {
        let Some(logger) = logger else { return };
        // FMI 3 messages are plain text: no format, no escapes.
        let (Ok(text), Ok(category)) = (
            CString::new(message.replace('\0', "?")),
            CString::new(category.name()),
        ) else {
            return;
        };
        // SAFETY: `logger` is the importer's fmi3LogMessageCallback; both
        // strings are NUL-terminated and outlive the call.
        unsafe { logger(environment, status, category.as_ptr(), text.as_ptr()) };
        return;
    }
    let Logger::Fmi2(Some(logger), environment) = logger else {
        return;
    };
    // The message is passed as the format string itself, with no variadic
    // arguments: loggers that do not format (ctypes callbacks cannot read C
    // varargs) then still show the text. '%' is doubled so that loggers that
    // do format print it as is, and '#' is doubled because it starts a
    // value-reference escape in FMI log messages.
    let text = message
        .replace('%', "%%")
        .replace('#', "##")
        .replace('\0', "?");
    let (Ok(text), Ok(category)) = (CString::new(text), CString::new(category.name())) else {
        return;
    };
    // SAFETY: `logger` is the importer's fmi2CallbackLogger; every string is
    // NUL-terminated and outlives the call, and the format has no conversion
    // specifiers (every '%' is doubled), so no variadic argument is read.
    unsafe {
        logger(
            environment,
            instance_name.as_ptr(),
            status,
            category.as_ptr(),
            text.as_ptr(),
        );
    }
}

/// Runs one FMI call on the component behind `c`: NULL check, allowed-state
/// check, `body`, then logging and status mapping.
///
/// # Safety
/// `c` is NULL or a component from [`fmi2Instantiate`] not yet freed, and
/// no other call on it runs concurrently.
pub(crate) unsafe fn call(
    c: fmi2Component,
    function: &'static str,
    allowed: u8,
    body: impl FnOnce(&mut Component) -> Result<(), FmuError>,
) -> fmi2Status {
    if c.is_null() {
        return ERROR;
    }
    // SAFETY: by this function's contract `c` points to a live Component
    // that nobody else accesses during the call.
    let component = unsafe { &mut *c.cast::<Component>() };
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        component.instance.check_phase(function, allowed)?;
        body(component)
    }));
    match outcome {
        Ok(Ok(())) => {
            component.log(OK, Category::Calls, format_args!("{function}: ok"));
            OK
        }
        Ok(Err(e)) => {
            component.instance.fail();
            component.log(
                ERROR,
                Category::StatusError,
                format_args!("{function}: {e}"),
            );
            ERROR
        }
        Err(_) => {
            component.instance.fail_fatally();
            component.log(
                FATAL,
                Category::StatusError,
                format_args!("{function}: internal error (panic caught); only fmi2FreeInstance is allowed now"),
            );
            FATAL
        }
    }
}

/// The `n` elements at `ptr` (NULL allowed when `n` is 0).
///
/// # Safety
/// If `n > 0` and `ptr` is not NULL, `ptr` points to `n` initialized `T`
/// that stay valid and unmodified for `'a`.
pub(crate) unsafe fn slice<'a, T>(
    ptr: *const T,
    n: usize,
    argument: &'static str,
) -> Result<&'a [T], FmuError> {
    if n == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(FmuError::NullArgument { argument });
    }
    // SAFETY: non-NULL, and by the contract valid for `n` elements.
    Ok(unsafe { std::slice::from_raw_parts(ptr, n) })
}

/// The `n` writable elements at `ptr` (NULL allowed when `n` is 0).
///
/// # Safety
/// If `n > 0` and `ptr` is not NULL, `ptr` points to `n` writable `T` not
/// aliased by anything else for `'a`.
pub(crate) unsafe fn slice_mut<'a, T>(
    ptr: *mut T,
    n: usize,
    argument: &'static str,
) -> Result<&'a mut [T], FmuError> {
    if n == 0 {
        return Ok(&mut []);
    }
    if ptr.is_null() {
        return Err(FmuError::NullArgument { argument });
    }
    // SAFETY: non-NULL, and by the contract valid and unaliased for `n` elements.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
}

/// One writable `T` at `ptr`.
///
/// # Safety
/// `ptr` is NULL or points to a writable `T` not aliased for `'a`.
pub(crate) unsafe fn out<'a, T>(
    ptr: *mut T,
    argument: &'static str,
) -> Result<&'a mut T, FmuError> {
    // SAFETY: by the contract a non-NULL `ptr` is valid and unaliased.
    unsafe { ptr.as_mut() }.ok_or(FmuError::NullArgument { argument })
}

/// The UTF-8 string at `ptr`.
///
/// # Safety
/// `ptr` is NULL or points to a NUL-terminated string valid for `'a`.
pub(crate) unsafe fn text<'a>(
    ptr: *const c_char,
    argument: &'static str,
) -> Result<&'a str, FmuError> {
    if ptr.is_null() {
        return Err(FmuError::NullArgument { argument });
    }
    // SAFETY: non-NULL and NUL-terminated by the contract.
    let s = unsafe { CStr::from_ptr(ptr) };
    s.to_str().map_err(|_| FmuError::InvalidParameter {
        name: argument.to_owned(),
        value: s.to_string_lossy().into_owned(),
        allowed: "UTF-8 text".to_owned(),
    })
}

// ---- Common functions ------------------------------------------------------

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    fmi2TypesPlatform.as_ptr().cast()
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetVersion() -> *const c_char {
    fmi2Version.as_ptr().cast()
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe {
        set_debug_logging(
            c,
            "fmi2SetDebugLogging",
            loggingOn != 0,
            nCategories,
            categories,
        )
    }
}

/// fmi2SetDebugLogging and fmi3SetDebugLogging.
///
/// # Safety
/// `c` as for [`call`]; `categories` holds `n` NUL-terminated strings.
pub(crate) unsafe fn set_debug_logging(
    c: fmi2Component,
    function: &'static str,
    on: bool,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: forwarded contract for `c`.
    unsafe {
        call(c, function, allowed::SET_DEBUG_LOGGING, |comp| {
            // SAFETY: the standard requires `categories` to hold `n` strings.
            let pointers = slice(categories, n, "categories")?;
            let names = pointers
                .iter()
                // SAFETY: each element is a NUL-terminated category name.
                .map(|&p| text(p, "categories"))
                .collect::<Result<Vec<_>, _>>()?;
            comp.log.set(on, &names)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    _fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    let made = catch_unwind(|| {
        if functions.is_null() {
            return null_mut();
        }
        // SAFETY: non-NULL; the standard requires it to point to callback
        // functions valid for the instance's life. Only plain fields are copied.
        let (logger, environment) =
            unsafe { ((*functions).logger, (*functions).componentEnvironment) };
        let name = (!instanceName.is_null())
            // SAFETY: a non-NULL instanceName is a NUL-terminated string.
            .then(|| unsafe { CStr::from_ptr(instanceName) }.to_owned());
        let log_name = name.clone().unwrap_or_else(|| c"?".to_owned());
        let logger = Logger::Fmi2(logger, environment);
        let refuse = |why: String| {
            let message = format!("fmi2Instantiate: {why}");
            log_to(logger, &log_name, ERROR, Category::StatusError, &message);
            null_mut()
        };
        let Some(name) = name else {
            return refuse("argument instanceName is NULL".to_owned());
        };
        if fmuType != fmi2Type_fmi2CoSimulation {
            return refuse(format!(
                "fmuType = {fmuType} is invalid: this FMU supports co-simulation only ({})",
                fmi2Type_fmi2CoSimulation
            ));
        }
        // SAFETY: a non-NULL fmuGUID is a NUL-terminated string.
        let guid = match unsafe { text(fmuGUID, "fmuGUID") } {
            Ok(g) => g,
            Err(e) => return refuse(e.to_string()),
        };
        if guid != description::guid() {
            return refuse(format!(
                "fmuGUID {guid} is not this FMU's GUID {}: the modelDescription.xml belongs to another build",
                description::guid()
            ));
        }
        let component = Component::boxed(name, logger, loggingOn != 0);
        component.log(OK, Category::Calls, format_args!("fmi2Instantiate: ok"));
        Box::into_raw(component).cast()
    });
    made.unwrap_or(null_mut())
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe { free_instance(c, "fmi2FreeInstance") }
}

/// Frees a component and every FMU state it still owns.
///
/// # Safety
/// `c` is NULL or a component not yet freed; it is not used afterwards.
pub(crate) unsafe fn free_instance(c: fmi2Component, function: &'static str) {
    if c.is_null() {
        return;
    }
    let _ = catch_unwind(|| {
        // SAFETY: `c` came from an instantiate function and is freed exactly
        // once here; the standard forbids any use of it afterwards.
        let component = unsafe { Box::from_raw(c.cast::<Component>()) };
        component.log(OK, Category::Calls, format_args!("{function}: ok"));
        for &state in &component.states {
            // SAFETY: every pointer in `states` came from Box::into_raw and
            // was not freed (fmi2FreeFMUstate removes what it frees).
            drop(unsafe { Box::from_raw(state) });
        }
    });
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    _toleranceDefined: fmi2Boolean,
    _tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    let stop = (stopTimeDefined != 0).then_some(stopTime);
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe {
        call(
            c,
            "fmi2SetupExperiment",
            allowed::SETUP_EXPERIMENT,
            |comp| comp.instance.setup_experiment(startTime, stop),
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe {
        call(
            c,
            "fmi2EnterInitializationMode",
            allowed::ENTER_INITIALIZATION_MODE,
            |comp| comp.instance.enter_initialization_mode(),
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe {
        call(
            c,
            "fmi2ExitInitializationMode",
            allowed::EXIT_INITIALIZATION_MODE,
            |comp| comp.instance.exit_initialization_mode(),
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe {
        call(c, "fmi2Terminate", allowed::TERMINATE, |comp| {
            comp.instance.terminate()
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe { call(c, "fmi2Reset", allowed::RESET, |comp| comp.instance.reset()) }
}

/// The four getters: look each value reference up and convert.
///
/// # Safety
/// FMI 2.0 contract: `c` as for [`call`], `vr` and `value` hold `nvr` elements.
unsafe fn get_values<T>(
    c: fmi2Component,
    function: &'static str,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut T,
    access: AccessType,
    mut convert: impl FnMut(&mut Vec<CString>, Value) -> Result<T, FmuError>,
) -> fmi2Status {
    // SAFETY: forwarded contract for `c`.
    unsafe {
        call(c, function, allowed::GET, |comp| {
            // SAFETY: the standard requires `nvr` value references and `nvr` outputs.
            let vrs = slice(vr, nvr, "vr")?;
            // SAFETY: as above; `value` does not alias `vr` (different types).
            let values = slice_mut(value, nvr, "value")?;
            comp.strings.clear();
            for (&r, slot) in vrs.iter().zip(values) {
                let v = comp.instance.get(r, access)?;
                *slot = convert(&mut comp.strings, v)?;
            }
            Ok(())
        })
    }
}

/// A value of another access type than the getter's: impossible, because
/// [`Instance::get`] looked the variable up with the getter's access type.
fn wrong(v: Value) -> ! {
    unreachable!("the table lookup checked the access type, got {v:?}")
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe {
        get_values(
            c,
            "fmi2GetReal",
            vr,
            nvr,
            value,
            AccessType::Real,
            |_, v| match v {
                Value::Real(x) => Ok(x),
                other => wrong(other),
            },
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe {
        get_values(
            c,
            "fmi2GetInteger",
            vr,
            nvr,
            value,
            AccessType::Integer,
            |_, v| match v {
                Value::Integer(x) => Ok(x),
                other => wrong(other),
            },
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe {
        get_values(
            c,
            "fmi2GetBoolean",
            vr,
            nvr,
            value,
            AccessType::Boolean,
            |_, v| match v {
                Value::Boolean(x) => Ok(if x { fmi2True } else { fmi2False } as fmi2Boolean),
                other => wrong(other),
            },
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe {
        get_values(
            c,
            "fmi2GetString",
            vr,
            nvr,
            value,
            AccessType::String,
            |strings, v| match v {
                Value::String(s) => {
                    // Parameters come from fmi2SetString, which took C strings, so no NUL inside.
                    let s = CString::new(s)
                        .map_err(|_| FmuError::StateFormat("NUL in a string".into()))?;
                    let p = s.as_ptr();
                    // The CString's heap buffer does not move when the Vec grows.
                    strings.push(s);
                    Ok(p)
                }
                other => wrong(other),
            },
        )
    }
}

/// The four setters.
///
/// # Safety
/// FMI 2.0 contract: `c` as for [`call`], `vr` and `value` hold `nvr` elements.
unsafe fn set_values<T: Copy>(
    c: fmi2Component,
    function: &'static str,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const T,
    convert: impl Fn(T) -> Result<Value, FmuError>,
) -> fmi2Status {
    // SAFETY: forwarded contract for `c`.
    unsafe {
        call(c, function, allowed::SET, |comp| {
            // SAFETY: the standard requires `nvr` value references and `nvr` values.
            let vrs = slice(vr, nvr, "vr")?;
            // SAFETY: as above.
            let values = slice(value, nvr, "value")?;
            for (&r, &v) in vrs.iter().zip(values) {
                comp.instance.set(r, convert(v)?)?;
            }
            Ok(())
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe { set_values(c, "fmi2SetReal", vr, nvr, value, |v| Ok(Value::Real(v))) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe {
        set_values(c, "fmi2SetInteger", vr, nvr, value, |v| {
            Ok(Value::Integer(v))
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe {
        set_values(c, "fmi2SetBoolean", vr, nvr, value, |v| {
            Ok(Value::Boolean(v != 0))
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe {
        set_values(c, "fmi2SetString", vr, nvr, value, |p| {
            // SAFETY: each value is NULL or a NUL-terminated string.
            Ok(Value::String(text(p, "value")?.to_owned()))
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe { get_fmu_state(c, "fmi2GetFMUstate", FMUstate) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe { set_fmu_state(c, "fmi2SetFMUstate", FMUstate) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe { free_fmu_state(c, "fmi2FreeFMUstate", FMUstate) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe { serialized_fmu_state_size(c, "fmi2SerializedFMUstateSize", FMUstate, size) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe {
        serialize_fmu_state(
            c,
            "fmi2SerializeFMUstate",
            FMUstate,
            serializedState.cast(),
            size,
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs).
    unsafe {
        deserialize_fmu_state(
            c,
            "fmi2DeSerializeFMUstate",
            serializedState.cast(),
            size,
            FMUstate,
        )
    }
}

// ---- FMU states, for both FMI versions (an fmi3FMUState is an fmi2FMUstate:
// both are `void *`) ---------------------------------------------------------

/// fmi2GetFMUstate and fmi3GetFMUState.
///
/// # Safety
/// `c` as for [`call`]; `FMUstate` points to a writable state pointer.
pub(crate) unsafe fn get_fmu_state(
    c: fmi2Component,
    function: &'static str,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: forwarded contract for `c`.
    unsafe {
        call(c, function, allowed::FMU_STATE, |comp| {
            // SAFETY: the standard requires FMUstate to point to a writable state pointer.
            let slot = out(FMUstate, "FMUstate")?;
            let snapshot = comp.instance.clone();
            comp.store_state(slot, snapshot);
            Ok(())
        })
    }
}

/// fmi2SetFMUstate and fmi3SetFMUState.
///
/// # Safety
/// `c` as for [`call`].
pub(crate) unsafe fn set_fmu_state(
    c: fmi2Component,
    function: &'static str,
    FMUstate: fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: forwarded contract for `c`.
    unsafe {
        call(c, function, allowed::FMU_STATE, |comp| {
            let state = comp.own_state(FMUstate)?;
            // SAFETY: own_state checked that this is a live state of this instance.
            comp.instance = (*state).clone();
            Ok(())
        })
    }
}

/// fmi2FreeFMUstate and fmi3FreeFMUState.
///
/// # Safety
/// `c` as for [`call`]; `FMUstate` points to a state pointer.
pub(crate) unsafe fn free_fmu_state(
    c: fmi2Component,
    function: &'static str,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: forwarded contract for `c`.
    unsafe {
        call(c, function, allowed::FMU_STATE, |comp| {
            // SAFETY: the standard requires FMUstate to point to a state pointer.
            let slot = out(FMUstate, "FMUstate")?;
            if slot.is_null() {
                return Ok(()); // freeing NULL is allowed and does nothing
            }
            let state = comp.own_state(*slot)?;
            comp.states.retain(|&s| s != state);
            // SAFETY: the pointer came from Box::into_raw, was live (own_state)
            // and is now removed from `states`, so it is freed exactly once.
            drop(Box::from_raw(state));
            *slot = null_mut();
            Ok(())
        })
    }
}

/// fmi2SerializedFMUstateSize and fmi3SerializedFMUStateSize.
///
/// # Safety
/// `c` as for [`call`]; `size` is writable.
pub(crate) unsafe fn serialized_fmu_state_size(
    c: fmi2Component,
    function: &'static str,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: forwarded contract for `c`.
    unsafe {
        call(c, function, allowed::FMU_STATE, |comp| {
            let state = comp.own_state(FMUstate)?;
            // SAFETY: the standard requires `size` to be writable.
            let size = out(size, "size")?;
            // SAFETY: own_state checked that this is a live state of this instance.
            *size = crate::state::encode(&*state).len();
            Ok(())
        })
    }
}

/// fmi2SerializeFMUstate and fmi3SerializeFMUState.
///
/// # Safety
/// `c` as for [`call`]; `serialized` holds `size` writable bytes.
pub(crate) unsafe fn serialize_fmu_state(
    c: fmi2Component,
    function: &'static str,
    FMUstate: fmi2FMUstate,
    serialized: *mut u8,
    size: usize,
) -> fmi2Status {
    // SAFETY: forwarded contract for `c`.
    unsafe {
        call(c, function, allowed::FMU_STATE, |comp| {
            let state = comp.own_state(FMUstate)?;
            // SAFETY: own_state checked that this is a live state of this instance.
            let bytes = crate::state::encode(&*state);
            if size < bytes.len() {
                return Err(FmuError::BufferTooSmall {
                    needed: bytes.len(),
                    given: size,
                });
            }
            // SAFETY: the standard requires `size` writable bytes at
            // `serialized`, and `size` is at least the state's length: only
            // those bytes are written (a `size` larger than the buffer is
            // never made a slice of).
            let buffer = slice_mut(serialized, bytes.len(), "serializedState")?;
            buffer.copy_from_slice(&bytes);
            Ok(())
        })
    }
}

/// fmi2DeSerializeFMUstate and fmi3DeserializeFMUState.
///
/// # Safety
/// `c` as for [`call`]; `serialized` holds `size` readable bytes and
/// `FMUstate` points to a writable state pointer.
pub(crate) unsafe fn deserialize_fmu_state(
    c: fmi2Component,
    function: &'static str,
    serialized: *const u8,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: forwarded contract for `c`.
    unsafe {
        call(c, function, allowed::FMU_STATE, |comp| {
            // SAFETY: the standard requires `size` readable bytes at `serialized`.
            let bytes = slice(serialized, size, "serializedState")?;
            // SAFETY: the standard requires FMUstate to point to a writable state pointer.
            let slot = out(FMUstate, "FMUstate")?;
            let restored = crate::state::decode(bytes)?;
            comp.store_state(slot, restored);
            Ok(())
        })
    }
}

pub(crate) fn unsupported(function: &'static str, reason: &'static str) -> Result<(), FmuError> {
    Err(FmuError::Unsupported { function, reason })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _vUnknown_ref: *const fmi2ValueReference,
    _nUnknown: usize,
    _vKnown_ref: *const fmi2ValueReference,
    _nKnown: usize,
    _dvKnown: *const fmi2Real,
    _dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    const F: &str = "fmi2GetDirectionalDerivative";
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe {
        call(c, F, allowed::GET_DIRECTIONAL_DERIVATIVE, |_| {
            unsupported(
                F,
                "providesDirectionalDerivative is false (a discrete-time model)",
            )
        })
    }
}

// ---- Co-simulation functions -----------------------------------------------

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    const F: &str = "fmi2SetRealInputDerivatives";
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe {
        call(c, F, allowed::SET_REAL_INPUT_DERIVATIVES, |_| {
            unsupported(
                F,
                "canInterpolateInputs is false: inputs are held over a step",
            )
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    const F: &str = "fmi2GetRealOutputDerivatives";
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe {
        call(c, F, allowed::GET_REAL_OUTPUT_DERIVATIVES, |_| {
            unsupported(F, "maxOutputDerivativeOrder is 0")
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe {
        call(c, "fmi2DoStep", allowed::DO_STEP, |comp| {
            comp.instance
                .do_step(currentCommunicationPoint, communicationStepSize)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    const F: &str = "fmi2CancelStep";
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe {
        call(c, F, allowed::CANCEL_STEP, |_| {
            unsupported(
                F,
                "steps are never asynchronous (canRunAsynchronuously is false)",
            )
        })
    }
}

/// Runs one status getter (FMI 2.0 section 4.2.3): `answer` writes the
/// value and returns `true`, or returns `false` for a status kind this FMU
/// cannot give, which is `fmi2Discard` (logged under logCalls) and leaves
/// the instance's state as it was.
///
/// # Safety
/// As for [`call`].
unsafe fn status_call(
    c: fmi2Component,
    function: &'static str,
    kind: fmi2StatusKind,
    answer: impl FnOnce(&mut Component) -> Result<bool, FmuError>,
) -> fmi2Status {
    let mut available = true;
    // SAFETY: forwarded contract for `c`.
    let status = unsafe {
        call(c, function, allowed::GET_STATUS, |comp| {
            available = answer(comp)?;
            Ok(())
        })
    };
    if status != OK || available {
        return status;
    }
    // SAFETY: `call` returned OK, so `c` is a live component (contract).
    let component = unsafe { &*c.cast::<Component>() };
    component.log(
        DISCARD,
        Category::Calls,
        format_args!(
            "{function}: status kind {kind} is not available from this FMU (steps never \
             return fmi2Pending): fmi2Discard"
        ),
    );
    DISCARD
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe {
        status_call(c, "fmi2GetStatus", s, |_| {
            if s != fmi2StatusKind_fmi2DoStepStatus {
                return Ok(false);
            }
            // SAFETY: the standard requires `value` to be writable.
            let value = out(value, "value")?;
            // Every step completes within fmi2DoStep.
            *value = OK;
            Ok(true)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe {
        status_call(c, "fmi2GetRealStatus", s, |comp| {
            if s != fmi2StatusKind_fmi2LastSuccessfulTime {
                return Ok(false);
            }
            // SAFETY: the standard requires `value` to be writable.
            let value = out(value, "value")?;
            *value = comp.instance.time();
            Ok(true)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe { status_call(c, "fmi2GetIntegerStatus", s, |_| Ok(false)) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe {
        status_call(c, "fmi2GetBooleanStatus", s, |_| {
            if s != fmi2StatusKind_fmi2Terminated {
                return Ok(false);
            }
            // SAFETY: the standard requires `value` to be writable.
            let value = out(value, "value")?;
            // The slave never asks to end the simulation early.
            *value = fmi2False as fmi2Boolean;
            Ok(true)
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: FMI 2.0 contract (module docs) for `c`.
    unsafe { status_call(c, "fmi2GetStringStatus", s, |_| Ok(false)) }
}

// Every exported function has exactly the signature of the standard's header.
const _: () = {
    let _: fmi2GetTypesPlatformTYPE = Some(fmi2GetTypesPlatform);
    let _: fmi2GetVersionTYPE = Some(fmi2GetVersion);
    let _: fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);
    let _: fmi2InstantiateTYPE = Some(fmi2Instantiate);
    let _: fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);
    let _: fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);
    let _: fmi2EnterInitializationModeTYPE = Some(fmi2EnterInitializationMode);
    let _: fmi2ExitInitializationModeTYPE = Some(fmi2ExitInitializationMode);
    let _: fmi2TerminateTYPE = Some(fmi2Terminate);
    let _: fmi2ResetTYPE = Some(fmi2Reset);
    let _: fmi2GetRealTYPE = Some(fmi2GetReal);
    let _: fmi2GetIntegerTYPE = Some(fmi2GetInteger);
    let _: fmi2GetBooleanTYPE = Some(fmi2GetBoolean);
    let _: fmi2GetStringTYPE = Some(fmi2GetString);
    let _: fmi2SetRealTYPE = Some(fmi2SetReal);
    let _: fmi2SetIntegerTYPE = Some(fmi2SetInteger);
    let _: fmi2SetBooleanTYPE = Some(fmi2SetBoolean);
    let _: fmi2SetStringTYPE = Some(fmi2SetString);
    let _: fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);
    let _: fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);
    let _: fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);
    let _: fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);
    let _: fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);
    let _: fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);
    let _: fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);
    let _: fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);
    let _: fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);
    let _: fmi2DoStepTYPE = Some(fmi2DoStep);
    let _: fmi2CancelStepTYPE = Some(fmi2CancelStep);
    let _: fmi2GetStatusTYPE = Some(fmi2GetStatus);
    let _: fmi2GetRealStatusTYPE = Some(fmi2GetRealStatus);
    let _: fmi2GetIntegerStatusTYPE = Some(fmi2GetIntegerStatus);
    let _: fmi2GetBooleanStatusTYPE = Some(fmi2GetBooleanStatus);
    let _: fmi2GetStringStatusTYPE = Some(fmi2GetStringStatus);
};
