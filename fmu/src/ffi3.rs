//! The FMI 3.0 C interface: every Common and Co-Simulation function of
//! `stopgo-fmi3.fmu`, on the same components as the FMI 2.0 interface.
//!
//! One shared library exports both `fmi2*` and `fmi3*` symbols (their names
//! differ, so one file serves both FMUs; each FMU's description makes the
//! importer call one set). An `fmi3Instance` points to the same
//! `Component` as an `fmi2Component`, each function runs through the same
//! `call` (NULL check, allowed-state mask, `catch_unwind`, logging, error
//! state) and the same safe [`Instance`](crate::Instance) methods; only the
//! argument lists differ. Arrays are read through [`crate::fmi3`], which
//! maps them onto the table's per-vehicle elements. The safety contract of
//! every function is the FMI 3.0 standard's: pointers are NULL or valid for
//! the sizes given, and an instance is used by one thread at a time until
//! `fmi3FreeInstance`.
//!
//! Functions of features the FMU does not declare (event mode, clocks,
//! directional and adjoint derivatives, output derivatives, variable
//! dependencies, types it has no variable of) return `fmi3Error` with a log
//! line saying why. The `const` block at the end checks every signature
//! against fmi-sys's bindgen types of the standard's headers.
#![allow(
    clippy::missing_safety_doc,
    reason = "the safety contract is the FMI 3.0 standard's, stated in the module docs"
)]
#![allow(
    non_snake_case,
    reason = "function and argument names are the FMI 3.0 headers'"
)]

use crate::description;
use crate::error::FmuError;
use crate::ffi::{self, Component, Logger, call, log_to, out, slice, slice_mut, text, unsupported};
use crate::fmi3::{self as view, Type3};
use crate::instance::{Phase, allowed};
use crate::logging::Category;
use crate::variables::Value;
use fmi_sys::fmi3::*;
use std::ffi::{CStr, CString, c_char};
use std::panic::catch_unwind;
use std::ptr::null_mut;

const ERROR: fmi3Status = fmi3Status_fmi3Error;

// ---- Common functions ------------------------------------------------------

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetVersion() -> *const c_char {
    fmi3Version.as_ptr().cast()
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: fmi3Instance,
    loggingOn: fmi3Boolean,
    nCategories: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        ffi::set_debug_logging(
            instance,
            "fmi3SetDebugLogging",
            loggingOn,
            nCategories,
            categories,
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instanceName: fmi3String,
    instantiationToken: fmi3String,
    _resourcePath: fmi3String,
    _visible: fmi3Boolean,
    loggingOn: fmi3Boolean,
    eventModeUsed: fmi3Boolean,
    _earlyReturnAllowed: fmi3Boolean,
    _requiredIntermediateVariables: *const fmi3ValueReference,
    _nRequiredIntermediateVariables: usize,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
    _intermediateUpdate: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    let made = catch_unwind(|| {
        let logger = Logger::Fmi3(logMessage, instanceEnvironment);
        let name = (!instanceName.is_null())
            // SAFETY: a non-NULL instanceName is a NUL-terminated string.
            .then(|| unsafe { CStr::from_ptr(instanceName) }.to_owned());
        let log_name = name.clone().unwrap_or_else(|| c"?".to_owned());
        let refuse = |why: String| {
            let message = format!("fmi3InstantiateCoSimulation: {why}");
            log_to(logger, &log_name, ERROR, Category::StatusError, &message);
            null_mut()
        };
        let Some(name) = name else {
            return refuse("argument instanceName is NULL".to_owned());
        };
        if eventModeUsed {
            return refuse(
                "eventModeUsed = true is invalid: the FMU has no event mode (hasEventMode is \
                 false)"
                    .to_owned(),
            );
        }
        // SAFETY: a non-NULL instantiationToken is a NUL-terminated string.
        let token = match unsafe { text(instantiationToken, "instantiationToken") } {
            Ok(t) => t,
            Err(e) => return refuse(e.to_string()),
        };
        if token != description::instantiation_token() {
            return refuse(format!(
                "instantiationToken {token} is not this FMU's {}: the modelDescription.xml \
                 belongs to another build",
                description::instantiation_token()
            ));
        }
        let component = Component::boxed(name, logger, loggingOn);
        component.log(
            fmi3Status_fmi3OK,
            Category::Calls,
            format_args!("fmi3InstantiateCoSimulation: ok"),
        );
        Box::into_raw(component).cast()
    });
    made.unwrap_or(null_mut())
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeInstance(instance: fmi3Instance) {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe { ffi::free_instance(instance, "fmi3FreeInstance") }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: fmi3Instance,
    _toleranceDefined: fmi3Boolean,
    _tolerance: fmi3Float64,
    startTime: fmi3Float64,
    stopTimeDefined: fmi3Boolean,
    stopTime: fmi3Float64,
) -> fmi3Status {
    const F: &str = "fmi3EnterInitializationMode";
    let stop = stopTimeDefined.then_some(stopTime);
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        call(instance, F, allowed::ENTER_INITIALIZATION_MODE, |comp| {
            if comp.configuring {
                return Err(FmuError::IllegalCall {
                    function: F,
                    phase: "configurationMode",
                });
            }
            comp.instance.setup_experiment(startTime, stop)?;
            comp.instance.enter_initialization_mode()
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: fmi3Instance) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        call(
            instance,
            "fmi3ExitInitializationMode",
            allowed::EXIT_INITIALIZATION_MODE,
            |comp| comp.instance.exit_initialization_mode(),
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3EnterConfigurationMode(instance: fmi3Instance) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe { configuration_mode(instance, "fmi3EnterConfigurationMode", true) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3ExitConfigurationMode(instance: fmi3Instance) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe { configuration_mode(instance, "fmi3ExitConfigurationMode", false) }
}

/// Enters (`enter`) or leaves configuration mode, a sub-state of
/// instantiated.
///
/// # Safety
/// As for [`call`].
unsafe fn configuration_mode(
    instance: fmi3Instance,
    function: &'static str,
    enter: bool,
) -> fmi3Status {
    // SAFETY: forwarded contract for `instance`.
    unsafe {
        call(
            instance,
            function,
            allowed::ENTER_INITIALIZATION_MODE,
            |comp| {
                if comp.configuring == enter {
                    let phase = if enter {
                        "configurationMode"
                    } else {
                        "instantiated"
                    };
                    return Err(FmuError::IllegalCall { function, phase });
                }
                comp.configuring = enter;
                Ok(())
            },
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Terminate(instance: fmi3Instance) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        call(instance, "fmi3Terminate", allowed::TERMINATE, |comp| {
            comp.instance.terminate()
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Reset(instance: fmi3Instance) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        call(instance, "fmi3Reset", allowed::RESET, |comp| {
            comp.configuring = false;
            comp.instance.reset()
        })
    }
}

// ---- Getting and setting variable values -----------------------------------

/// The getters of the types the FMU has: every value reference's values
/// (one, or `vehicles` for an array), then the `nValues` check.
///
/// # Safety
/// FMI 3.0 contract: `instance` as for [`call`], `vr` holds `nvr` value
/// references and `values` has room for `n_values` values.
#[allow(clippy::too_many_arguments, reason = "the FMI 3.0 getter's arguments")]
unsafe fn get_values<T>(
    instance: fmi3Instance,
    function: &'static str,
    used: Type3,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut T,
    n_values: usize,
    mut convert: impl FnMut(&mut Vec<CString>, u32, Value) -> Result<T, FmuError>,
) -> fmi3Status {
    // SAFETY: forwarded contract for `instance`.
    unsafe {
        call(instance, function, allowed::GET_FMI3, |comp| {
            // In instantiated, only configuration mode reads (parameters);
            // after an error there, the error state's reads apply.
            let configuring = comp.configuring && comp.instance.phase() == Phase::Instantiated;
            if !configuring {
                comp.instance.check_phase(function, allowed::GET)?;
            }
            // SAFETY: the standard requires `nvr` value references.
            let vrs = slice(vr, nvr, "valueReferences")?;
            // `nValues` is the caller's claim, checked below: it bounds the
            // allocation only up to what the references can have (a wrong
            // huge count must be an error, not a capacity-overflow panic
            // or an aborting allocation).
            let room = n_values.min(vrs.len().saturating_mul(crate::variables::CAPACITY));
            let mut got = Vec::with_capacity(room);
            let mut owners = Vec::with_capacity(room);
            for &r in vrs {
                if configuring {
                    view::readable_configuring(r, used)?;
                }
                view::get(&mut comp.instance, r, used, &mut got)?;
                // Which reference each value came from, for messages.
                owners.resize(got.len(), r);
            }
            if got.len() != n_values {
                return Err(FmuError::ValueCount {
                    function,
                    given: n_values,
                    needed: got.len(),
                });
            }
            // SAFETY: the standard requires room for `nValues` values, which
            // do not alias the value references (different types).
            let slots = slice_mut(values, n_values, "values")?;
            comp.strings.clear();
            for ((slot, v), r) in slots.iter_mut().zip(got).zip(owners) {
                *slot = convert(&mut comp.strings, r, v)?;
            }
            Ok(())
        })
    }
}

/// A value of another type than the getter's: impossible, because
/// [`view::get`] looked the variable up with the getter's type.
fn wrong(v: Value) -> ! {
    unreachable!("the table lookup checked the type, got {v:?}")
}

/// The getter and the setter of a type whose values convert one to one.
macro_rules! get_set {
    ($($get:ident $set:ident $ty:ident $type3:ident $value:ident;)*) => {$(
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $get(
            instance: fmi3Instance,
            valueReferences: *const fmi3ValueReference,
            nValueReferences: usize,
            values: *mut $ty,
            nValues: usize,
        ) -> fmi3Status {
            // SAFETY: FMI 3.0 contract (module docs).
            unsafe {
                get_values(
                    instance,
                    stringify!($get),
                    Type3::$type3,
                    valueReferences,
                    nValueReferences,
                    values,
                    nValues,
                    |_, _, v| match v {
                        Value::$value(x) => Ok(x),
                        other => wrong(other),
                    },
                )
            }
        }

        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $set(
            instance: fmi3Instance,
            valueReferences: *const fmi3ValueReference,
            nValueReferences: usize,
            values: *const $ty,
            nValues: usize,
        ) -> fmi3Status {
            // SAFETY: FMI 3.0 contract (module docs).
            unsafe {
                set_values(
                    instance,
                    stringify!($set),
                    Type3::$type3,
                    valueReferences,
                    nValueReferences,
                    values,
                    nValues,
                    |_, v| Ok(Value::$value(v)),
                )
            }
        }
    )*};
}

get_set! {
    fmi3GetFloat64 fmi3SetFloat64 fmi3Float64 Float64 Real;
    fmi3GetInt32 fmi3SetInt32 fmi3Int32 Int32 Integer;
    fmi3GetBoolean fmi3SetBoolean fmi3Boolean Boolean Boolean;
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetUInt64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3UInt64,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        get_values(
            instance,
            "fmi3GetUInt64",
            Type3::UInt64,
            valueReferences,
            nValueReferences,
            values,
            nValues,
            |_, r, v| match v {
                Value::Integer(x) => view::as_uint64(r, x),
                other => wrong(other),
            },
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetString(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3String,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        get_values(
            instance,
            "fmi3GetString",
            Type3::String,
            valueReferences,
            nValueReferences,
            values,
            nValues,
            |strings, _, v| match v {
                Value::String(s) => {
                    // Parameters come from C strings, so no NUL inside.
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

/// The setters: one value per value reference (every settable variable is
/// a scalar).
///
/// # Safety
/// FMI 3.0 contract: `instance` as for [`call`], `vr` holds `nvr` value
/// references and `values` holds `n_values` values.
#[allow(clippy::too_many_arguments, reason = "the FMI 3.0 setter's arguments")]
unsafe fn set_values<T: Copy>(
    instance: fmi3Instance,
    function: &'static str,
    used: Type3,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const T,
    n_values: usize,
    convert: impl Fn(u32, T) -> Result<Value, FmuError>,
) -> fmi3Status {
    // SAFETY: forwarded contract for `instance`.
    unsafe {
        call(instance, function, allowed::SET, |comp| {
            // SAFETY: the standard requires `nvr` value references and `nValues` values.
            let vrs = slice(vr, nvr, "valueReferences")?;
            // The count first: a wrong `nValues` must not size a slice.
            if n_values != nvr {
                // An array among the references is refused as not settable.
                for &r in vrs {
                    view::scalar(r, used)?;
                }
                return Err(FmuError::ValueCount {
                    function,
                    given: n_values,
                    needed: nvr,
                });
            }
            // SAFETY: the standard requires `nValues` values, and it is `nvr`.
            let given = slice(values, n_values, "values")?;
            let configuring = comp.configuring;
            for (&r, &v) in vrs.iter().zip(given) {
                view::set(&mut comp.instance, r, used, convert(r, v)?, configuring)?;
            }
            Ok(())
        })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetUInt64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3UInt64,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        set_values(
            instance,
            "fmi3SetUInt64",
            Type3::UInt64,
            valueReferences,
            nValueReferences,
            values,
            nValues,
            view::uint64_value,
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetString(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3String,
    nValues: usize,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        set_values(
            instance,
            "fmi3SetString",
            Type3::String,
            valueReferences,
            nValueReferences,
            values,
            nValues,
            |_, p| {
                // SAFETY: each value is NULL or a NUL-terminated string.
                Ok(Value::String(text(p, "values")?.to_owned()))
            },
        )
    }
}

/// A get or set call of a type no variable of this FMU has: refused,
/// naming the first value reference's variable and its type.
///
/// # Safety
/// FMI 3.0 contract: `instance` as for [`call`], `vr` holds `nvr` value references.
unsafe fn no_such_type(
    instance: fmi3Instance,
    function: &'static str,
    allowed: u8,
    used: &'static str,
    vr: *const fmi3ValueReference,
    nvr: usize,
) -> fmi3Status {
    // SAFETY: forwarded contract for `instance`.
    unsafe {
        call(instance, function, allowed, |_| {
            // SAFETY: the standard requires `nvr` value references.
            let vrs = slice(vr, nvr, "valueReferences")?;
            match vrs.first() {
                Some(&r) => Err(view::refuse_type(r, used)),
                None => Ok(()),
            }
        })
    }
}

/// The getters and setters of the types without variables.
macro_rules! no_variables_of_type {
    ($($get:ident $set:ident $ty:ident $name:literal;)*) => {$(
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $get(
            instance: fmi3Instance,
            valueReferences: *const fmi3ValueReference,
            nValueReferences: usize,
            _values: *mut $ty,
            _nValues: usize,
        ) -> fmi3Status {
            // SAFETY: FMI 3.0 contract (module docs).
            unsafe {
                no_such_type(
                    instance,
                    stringify!($get),
                    allowed::GET,
                    $name,
                    valueReferences,
                    nValueReferences,
                )
            }
        }

        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $set(
            instance: fmi3Instance,
            valueReferences: *const fmi3ValueReference,
            nValueReferences: usize,
            _values: *const $ty,
            _nValues: usize,
        ) -> fmi3Status {
            // SAFETY: FMI 3.0 contract (module docs).
            unsafe {
                no_such_type(
                    instance,
                    stringify!($set),
                    allowed::SET,
                    $name,
                    valueReferences,
                    nValueReferences,
                )
            }
        }
    )*};
}

no_variables_of_type! {
    fmi3GetFloat32 fmi3SetFloat32 fmi3Float32 "Float32";
    fmi3GetInt8 fmi3SetInt8 fmi3Int8 "Int8";
    fmi3GetUInt8 fmi3SetUInt8 fmi3UInt8 "UInt8";
    fmi3GetInt16 fmi3SetInt16 fmi3Int16 "Int16";
    fmi3GetUInt16 fmi3SetUInt16 fmi3UInt16 "UInt16";
    fmi3GetUInt32 fmi3SetUInt32 fmi3UInt32 "UInt32";
    fmi3GetInt64 fmi3SetInt64 fmi3Int64 "Int64";
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetBinary(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    _valueSizes: *mut usize,
    _values: *mut fmi3Binary,
    _nValues: usize,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        no_such_type(
            instance,
            "fmi3GetBinary",
            allowed::GET,
            "Binary",
            valueReferences,
            nValueReferences,
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetBinary(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    _valueSizes: *const usize,
    _values: *const fmi3Binary,
    _nValues: usize,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        no_such_type(
            instance,
            "fmi3SetBinary",
            allowed::SET,
            "Binary",
            valueReferences,
            nValueReferences,
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetClock(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    _values: *mut fmi3Clock,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        no_such_type(
            instance,
            "fmi3GetClock",
            allowed::GET,
            "Clock",
            valueReferences,
            nValueReferences,
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetClock(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    _values: *const fmi3Clock,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        no_such_type(
            instance,
            "fmi3SetClock",
            allowed::SET,
            "Clock",
            valueReferences,
            nValueReferences,
        )
    }
}

// ---- FMU states: the FMI 2 code, under FMI 3 names -------------------------

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetFMUState(
    instance: fmi3Instance,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe { ffi::get_fmu_state(instance, "fmi3GetFMUState", FMUState) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetFMUState(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    let status = unsafe { ffi::set_fmu_state(instance, "fmi3SetFMUState", FMUState) };
    // The restored state is the FMU's whole state: one taken after
    // initialization is out of configuration mode (an FMU state holds no
    // configuration flag; configuration mode is a sub-state of instantiated).
    // SAFETY: FMI 3.0 contract: a non-NULL `instance` is live and this
    // thread's.
    if let Some(comp) = unsafe { instance.cast::<Component>().as_mut() }
        && comp.instance.phase() != Phase::Instantiated
    {
        comp.configuring = false;
    }
    status
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeFMUState(
    instance: fmi3Instance,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe { ffi::free_fmu_state(instance, "fmi3FreeFMUState", FMUState) }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        ffi::serialized_fmu_state_size(instance, "fmi3SerializedFMUStateSize", FMUState, size)
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SerializeFMUState(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
    serializedState: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        ffi::serialize_fmu_state(
            instance,
            "fmi3SerializeFMUState",
            FMUState,
            serializedState,
            size,
        )
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    instance: fmi3Instance,
    serializedState: *const fmi3Byte,
    size: usize,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        ffi::deserialize_fmu_state(
            instance,
            "fmi3DeserializeFMUState",
            serializedState,
            size,
            FMUState,
        )
    }
}

// ---- Co-simulation -----------------------------------------------------------

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3DoStep(
    instance: fmi3Instance,
    currentCommunicationPoint: fmi3Float64,
    communicationStepSize: fmi3Float64,
    _noSetFMUStatePriorToCurrentPoint: fmi3Boolean,
    eventHandlingNeeded: *mut fmi3Boolean,
    terminateSimulation: *mut fmi3Boolean,
    earlyReturn: *mut fmi3Boolean,
    lastSuccessfulTime: *mut fmi3Float64,
) -> fmi3Status {
    // SAFETY: FMI 3.0 contract (module docs).
    unsafe {
        call(instance, "fmi3DoStep", allowed::DO_STEP, |comp| {
            // SAFETY: the standard requires the four out-arguments to be writable.
            let flags = [
                out(eventHandlingNeeded, "eventHandlingNeeded")?,
                out(terminateSimulation, "terminateSimulation")?,
                out(earlyReturn, "earlyReturn")?,
            ];
            // SAFETY: as above.
            let last = out(lastSuccessfulTime, "lastSuccessfulTime")?;
            let stepped = comp
                .instance
                .do_step(currentCommunicationPoint, communicationStepSize);
            // No events, never an early return or a request to stop; a
            // refused step changed nothing, so the last successful time is
            // the FMU's time either way.
            for flag in flags {
                *flag = false;
            }
            *last = comp.instance.time();
            stepped
        })
    }
}

/// Functions of features the FMU does not declare.
macro_rules! unsupported_functions {
    ($($name:ident ($($arg:ident: $ty:ty),*) $mask:ident $why:literal;)*) => {$(
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(instance: fmi3Instance $(, $arg: $ty)*) -> fmi3Status {
            $(let _ = $arg;)*
            // SAFETY: FMI 3.0 contract (module docs).
            unsafe {
                call(instance, stringify!($name), allowed::$mask, |_| {
                    unsupported(stringify!($name), $why)
                })
            }
        }
    )*};
}

unsupported_functions! {
    fmi3EnterEventMode() GET_STATUS "hasEventMode is false";
    fmi3EnterStepMode() GET_STATUS "hasEventMode is false: the FMU is in step mode after \
        fmi3ExitInitializationMode";
    fmi3EvaluateDiscreteStates() GET_STATUS "hasEventMode is false";
    fmi3UpdateDiscreteStates(
        _discreteStatesNeedUpdate: *mut fmi3Boolean,
        _terminateSimulation: *mut fmi3Boolean,
        _nominalsOfContinuousStatesChanged: *mut fmi3Boolean,
        _valuesOfContinuousStatesChanged: *mut fmi3Boolean,
        _nextEventTimeDefined: *mut fmi3Boolean,
        _nextEventTime: *mut fmi3Float64
    ) GET_STATUS "hasEventMode is false";
    fmi3GetNumberOfVariableDependencies(
        _valueReference: fmi3ValueReference,
        _nDependencies: *mut usize
    ) GET "the model structure declares no dependencies (every output depends on all inputs)";
    fmi3GetVariableDependencies(
        _dependent: fmi3ValueReference,
        _elementIndicesOfDependent: *mut usize,
        _independents: *mut fmi3ValueReference,
        _elementIndicesOfIndependents: *mut usize,
        _dependencyKinds: *mut fmi3DependencyKind,
        _nDependencies: usize
    ) GET "the model structure declares no dependencies (every output depends on all inputs)";
    fmi3GetDirectionalDerivative(
        _unknowns: *const fmi3ValueReference,
        _nUnknowns: usize,
        _knowns: *const fmi3ValueReference,
        _nKnowns: usize,
        _seed: *const fmi3Float64,
        _nSeed: usize,
        _sensitivity: *mut fmi3Float64,
        _nSensitivity: usize
    ) GET_DIRECTIONAL_DERIVATIVE "providesDirectionalDerivatives is false (a discrete-time model)";
    fmi3GetAdjointDerivative(
        _unknowns: *const fmi3ValueReference,
        _nUnknowns: usize,
        _knowns: *const fmi3ValueReference,
        _nKnowns: usize,
        _seed: *const fmi3Float64,
        _nSeed: usize,
        _sensitivity: *mut fmi3Float64,
        _nSensitivity: usize
    ) GET_DIRECTIONAL_DERIVATIVE "providesAdjointDerivatives is false (a discrete-time model)";
    fmi3GetOutputDerivatives(
        _valueReferences: *const fmi3ValueReference,
        _nValueReferences: usize,
        _orders: *const fmi3Int32,
        _values: *mut fmi3Float64,
        _nValues: usize
    ) GET_REAL_OUTPUT_DERIVATIVES "maxOutputDerivativeOrder is 0";
    fmi3GetIntervalDecimal(
        _valueReferences: *const fmi3ValueReference,
        _nValueReferences: usize,
        _intervals: *mut fmi3Float64,
        _qualifiers: *mut fmi3IntervalQualifier
    ) GET "the FMU has no clocks";
    fmi3GetIntervalFraction(
        _valueReferences: *const fmi3ValueReference,
        _nValueReferences: usize,
        _counters: *mut fmi3UInt64,
        _resolutions: *mut fmi3UInt64,
        _qualifiers: *mut fmi3IntervalQualifier
    ) GET "the FMU has no clocks";
    fmi3GetShiftDecimal(
        _valueReferences: *const fmi3ValueReference,
        _nValueReferences: usize,
        _shifts: *mut fmi3Float64
    ) GET "the FMU has no clocks";
    fmi3GetShiftFraction(
        _valueReferences: *const fmi3ValueReference,
        _nValueReferences: usize,
        _counters: *mut fmi3UInt64,
        _resolutions: *mut fmi3UInt64
    ) GET "the FMU has no clocks";
    fmi3SetIntervalDecimal(
        _valueReferences: *const fmi3ValueReference,
        _nValueReferences: usize,
        _intervals: *const fmi3Float64
    ) SET "the FMU has no clocks";
    fmi3SetIntervalFraction(
        _valueReferences: *const fmi3ValueReference,
        _nValueReferences: usize,
        _counters: *const fmi3UInt64,
        _resolutions: *const fmi3UInt64
    ) SET "the FMU has no clocks";
    fmi3SetShiftDecimal(
        _valueReferences: *const fmi3ValueReference,
        _nValueReferences: usize,
        _shifts: *const fmi3Float64
    ) SET "the FMU has no clocks";
    fmi3SetShiftFraction(
        _valueReferences: *const fmi3ValueReference,
        _nValueReferences: usize,
        _counters: *const fmi3UInt64,
        _resolutions: *const fmi3UInt64
    ) SET "the FMU has no clocks";
}

// ---- Model Exchange and Scheduled Execution ----------------------------------
// Not interfaces of this FMU, but exported too: importers such as fmpy load
// every function of the header when they open the library.

unsupported_functions! {
    fmi3EnterContinuousTimeMode() GET_STATUS "the FMU is co-simulation only";
    fmi3CompletedIntegratorStep(
        _noSetFMUStatePriorToCurrentPoint: fmi3Boolean,
        _enterEventMode: *mut fmi3Boolean,
        _terminateSimulation: *mut fmi3Boolean
    ) GET_STATUS "the FMU is co-simulation only";
    fmi3SetTime(_time: fmi3Float64) GET_STATUS "the FMU is co-simulation only";
    fmi3SetContinuousStates(
        _continuousStates: *const fmi3Float64,
        _nContinuousStates: usize
    ) GET_STATUS "the FMU is co-simulation only";
    fmi3GetContinuousStateDerivatives(
        _derivatives: *mut fmi3Float64,
        _nContinuousStates: usize
    ) GET "the FMU is co-simulation only";
    fmi3GetEventIndicators(
        _eventIndicators: *mut fmi3Float64,
        _nEventIndicators: usize
    ) GET "the FMU is co-simulation only";
    fmi3GetContinuousStates(
        _continuousStates: *mut fmi3Float64,
        _nContinuousStates: usize
    ) GET "the FMU is co-simulation only";
    fmi3GetNominalsOfContinuousStates(
        _nominals: *mut fmi3Float64,
        _nContinuousStates: usize
    ) GET "the FMU is co-simulation only";
    fmi3GetNumberOfEventIndicators(_nEventIndicators: *mut usize) GET
        "the FMU is co-simulation only";
    fmi3GetNumberOfContinuousStates(_nContinuousStates: *mut usize) GET
        "the FMU is co-simulation only";
    fmi3ActivateModelPartition(
        _clockReference: fmi3ValueReference,
        _activationTime: fmi3Float64
    ) GET_STATUS "the FMU is co-simulation only";
}

/// Refuses an instantiation of an interface the FMU does not have.
fn refuse_interface(function: &str, instance_name: fmi3String, logger: Logger) -> fmi3Instance {
    let name = if instance_name.is_null() {
        c"?".to_owned()
    } else {
        // SAFETY: a non-NULL instanceName is a NUL-terminated string.
        unsafe { CStr::from_ptr(instance_name) }.to_owned()
    };
    let message = format!("{function}: the FMU is co-simulation only");
    log_to(logger, &name, ERROR, Category::StatusError, &message);
    null_mut()
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    instanceName: fmi3String,
    _instantiationToken: fmi3String,
    _resourcePath: fmi3String,
    _visible: fmi3Boolean,
    _loggingOn: fmi3Boolean,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
) -> fmi3Instance {
    let logger = Logger::Fmi3(logMessage, instanceEnvironment);
    catch_unwind(|| refuse_interface("fmi3InstantiateModelExchange", instanceName, logger))
        .unwrap_or(null_mut())
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    instanceName: fmi3String,
    _instantiationToken: fmi3String,
    _resourcePath: fmi3String,
    _visible: fmi3Boolean,
    _loggingOn: fmi3Boolean,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
    _clockUpdate: fmi3ClockUpdateCallback,
    _lockPreemption: fmi3LockPreemptionCallback,
    _unlockPreemption: fmi3UnlockPreemptionCallback,
) -> fmi3Instance {
    let logger = Logger::Fmi3(logMessage, instanceEnvironment);
    catch_unwind(|| refuse_interface("fmi3InstantiateScheduledExecution", instanceName, logger))
        .unwrap_or(null_mut())
}

// Every exported function has exactly the signature of the standard's header.
const _: () = {
    let _: fmi3GetVersionTYPE = Some(fmi3GetVersion);
    let _: fmi3SetDebugLoggingTYPE = Some(fmi3SetDebugLogging);
    let _: fmi3InstantiateCoSimulationTYPE = Some(fmi3InstantiateCoSimulation);
    let _: fmi3FreeInstanceTYPE = Some(fmi3FreeInstance);
    let _: fmi3EnterInitializationModeTYPE = Some(fmi3EnterInitializationMode);
    let _: fmi3ExitInitializationModeTYPE = Some(fmi3ExitInitializationMode);
    let _: fmi3EnterEventModeTYPE = Some(fmi3EnterEventMode);
    let _: fmi3TerminateTYPE = Some(fmi3Terminate);
    let _: fmi3ResetTYPE = Some(fmi3Reset);
    let _: fmi3GetFloat32TYPE = Some(fmi3GetFloat32);
    let _: fmi3GetFloat64TYPE = Some(fmi3GetFloat64);
    let _: fmi3GetInt8TYPE = Some(fmi3GetInt8);
    let _: fmi3GetUInt8TYPE = Some(fmi3GetUInt8);
    let _: fmi3GetInt16TYPE = Some(fmi3GetInt16);
    let _: fmi3GetUInt16TYPE = Some(fmi3GetUInt16);
    let _: fmi3GetInt32TYPE = Some(fmi3GetInt32);
    let _: fmi3GetUInt32TYPE = Some(fmi3GetUInt32);
    let _: fmi3GetInt64TYPE = Some(fmi3GetInt64);
    let _: fmi3GetUInt64TYPE = Some(fmi3GetUInt64);
    let _: fmi3GetBooleanTYPE = Some(fmi3GetBoolean);
    let _: fmi3GetStringTYPE = Some(fmi3GetString);
    let _: fmi3GetBinaryTYPE = Some(fmi3GetBinary);
    let _: fmi3GetClockTYPE = Some(fmi3GetClock);
    let _: fmi3SetFloat32TYPE = Some(fmi3SetFloat32);
    let _: fmi3SetFloat64TYPE = Some(fmi3SetFloat64);
    let _: fmi3SetInt8TYPE = Some(fmi3SetInt8);
    let _: fmi3SetUInt8TYPE = Some(fmi3SetUInt8);
    let _: fmi3SetInt16TYPE = Some(fmi3SetInt16);
    let _: fmi3SetUInt16TYPE = Some(fmi3SetUInt16);
    let _: fmi3SetInt32TYPE = Some(fmi3SetInt32);
    let _: fmi3SetUInt32TYPE = Some(fmi3SetUInt32);
    let _: fmi3SetInt64TYPE = Some(fmi3SetInt64);
    let _: fmi3SetUInt64TYPE = Some(fmi3SetUInt64);
    let _: fmi3SetBooleanTYPE = Some(fmi3SetBoolean);
    let _: fmi3SetStringTYPE = Some(fmi3SetString);
    let _: fmi3SetBinaryTYPE = Some(fmi3SetBinary);
    let _: fmi3SetClockTYPE = Some(fmi3SetClock);
    let _: fmi3GetNumberOfVariableDependenciesTYPE = Some(fmi3GetNumberOfVariableDependencies);
    let _: fmi3GetVariableDependenciesTYPE = Some(fmi3GetVariableDependencies);
    let _: fmi3GetFMUStateTYPE = Some(fmi3GetFMUState);
    let _: fmi3SetFMUStateTYPE = Some(fmi3SetFMUState);
    let _: fmi3FreeFMUStateTYPE = Some(fmi3FreeFMUState);
    let _: fmi3SerializedFMUStateSizeTYPE = Some(fmi3SerializedFMUStateSize);
    let _: fmi3SerializeFMUStateTYPE = Some(fmi3SerializeFMUState);
    let _: fmi3DeserializeFMUStateTYPE = Some(fmi3DeserializeFMUState);
    let _: fmi3GetDirectionalDerivativeTYPE = Some(fmi3GetDirectionalDerivative);
    let _: fmi3GetAdjointDerivativeTYPE = Some(fmi3GetAdjointDerivative);
    let _: fmi3EnterConfigurationModeTYPE = Some(fmi3EnterConfigurationMode);
    let _: fmi3ExitConfigurationModeTYPE = Some(fmi3ExitConfigurationMode);
    let _: fmi3GetIntervalDecimalTYPE = Some(fmi3GetIntervalDecimal);
    let _: fmi3GetIntervalFractionTYPE = Some(fmi3GetIntervalFraction);
    let _: fmi3GetShiftDecimalTYPE = Some(fmi3GetShiftDecimal);
    let _: fmi3GetShiftFractionTYPE = Some(fmi3GetShiftFraction);
    let _: fmi3SetIntervalDecimalTYPE = Some(fmi3SetIntervalDecimal);
    let _: fmi3SetIntervalFractionTYPE = Some(fmi3SetIntervalFraction);
    let _: fmi3SetShiftDecimalTYPE = Some(fmi3SetShiftDecimal);
    let _: fmi3SetShiftFractionTYPE = Some(fmi3SetShiftFraction);
    let _: fmi3EvaluateDiscreteStatesTYPE = Some(fmi3EvaluateDiscreteStates);
    let _: fmi3UpdateDiscreteStatesTYPE = Some(fmi3UpdateDiscreteStates);
    let _: fmi3EnterStepModeTYPE = Some(fmi3EnterStepMode);
    let _: fmi3GetOutputDerivativesTYPE = Some(fmi3GetOutputDerivatives);
    let _: fmi3DoStepTYPE = Some(fmi3DoStep);
    let _: fmi3EnterContinuousTimeModeTYPE = Some(fmi3EnterContinuousTimeMode);
    let _: fmi3CompletedIntegratorStepTYPE = Some(fmi3CompletedIntegratorStep);
    let _: fmi3SetTimeTYPE = Some(fmi3SetTime);
    let _: fmi3SetContinuousStatesTYPE = Some(fmi3SetContinuousStates);
    let _: fmi3GetContinuousStateDerivativesTYPE = Some(fmi3GetContinuousStateDerivatives);
    let _: fmi3GetEventIndicatorsTYPE = Some(fmi3GetEventIndicators);
    let _: fmi3GetContinuousStatesTYPE = Some(fmi3GetContinuousStates);
    let _: fmi3GetNominalsOfContinuousStatesTYPE = Some(fmi3GetNominalsOfContinuousStates);
    let _: fmi3GetNumberOfEventIndicatorsTYPE = Some(fmi3GetNumberOfEventIndicators);
    let _: fmi3GetNumberOfContinuousStatesTYPE = Some(fmi3GetNumberOfContinuousStates);
    let _: fmi3ActivateModelPartitionTYPE = Some(fmi3ActivateModelPartition);
    let _: fmi3InstantiateModelExchangeTYPE = Some(fmi3InstantiateModelExchange);
    let _: fmi3InstantiateScheduledExecutionTYPE = Some(fmi3InstantiateScheduledExecution);
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::{Param, VehicleQuantity, vehicle_vr};

    /// A fresh instance, as fmi3InstantiateCoSimulation makes it (no logger).
    fn instantiate() -> fmi3Instance {
        let logger = Logger::Fmi3(None, null_mut());
        Box::into_raw(Component::boxed(c"test".to_owned(), logger, false)).cast()
    }

    fn phase(instance: fmi3Instance) -> &'static str {
        // SAFETY: a live instance from `instantiate`, used by this thread only.
        unsafe { &*instance.cast::<Component>() }
            .instance
            .phase()
            .name()
    }

    const OK: fmi3Status = fmi3Status_fmi3OK;

    #[test]
    fn the_structural_parameter_can_be_read_in_configuration_mode() {
        let instance = instantiate();
        let vehicles = Param::Vehicles.index() as u32;
        let mut n: u64 = 0;
        // SAFETY: a live instance; one value reference, room for one value.
        unsafe {
            assert_eq!(fmi3EnterConfigurationMode(instance), OK);
            assert_eq!(fmi3SetUInt64(instance, &vehicles, 1, &9, 1), OK);
            assert_eq!(fmi3GetUInt64(instance, &vehicles, 1, &mut n, 1), OK);
            assert_eq!(n, 9);
            // Another parameter reads too; a computed variable has no value
            // before initialization mode.
            let sigma = Param::Sigma.index() as u32;
            let mut x = [0.0; 9];
            assert_eq!(fmi3GetFloat64(instance, &sigma, 1, x.as_mut_ptr(), 1), OK);
            assert_eq!(x[0], 0.25);
            let speed = vehicle_vr(VehicleQuantity::Speed, 0);
            assert_eq!(
                fmi3GetFloat64(instance, &speed, 1, x.as_mut_ptr(), 9),
                ERROR
            );
            assert_eq!(phase(instance), "error");
            // The error state reads what it reads after any error.
            assert_eq!(fmi3GetFloat64(instance, &speed, 1, x.as_mut_ptr(), 9), OK);
            assert_eq!(
                view::readable_configuring(speed, Type3::Float64)
                    .unwrap_err()
                    .to_string(),
                "speed cannot be read: only parameters can be read in configuration mode (the \
                 FMU computes it from initialization mode on)"
            );
            assert_eq!(fmi3Reset(instance), OK);
            // Outside configuration mode, instantiated still reads nothing.
            assert_eq!(fmi3GetUInt64(instance, &vehicles, 1, &mut n, 1), ERROR);
            fmi3FreeInstance(instance);
        }
    }

    /// fmi3DoStep from `t` by 1.5 s: the status and the last successful time.
    fn step(instance: fmi3Instance, t: f64) -> (fmi3Status, f64) {
        let (mut event, mut stop, mut early, mut last) = (true, true, true, f64::NAN);
        // SAFETY: a live instance; the out-arguments are live locals.
        let status = unsafe {
            fmi3DoStep(
                instance, t, 1.5, false, &mut event, &mut stop, &mut early, &mut last,
            )
        };
        assert!(!event && !stop && !early);
        (status, last)
    }

    #[test]
    fn a_state_from_step_mode_set_in_configuration_mode_leaves_it() {
        let instance = instantiate();
        let leader = crate::variables::LEADER_SPEED_VR;
        let mut state: fmi3FMUState = null_mut();
        // SAFETY: a live instance; every pointer is to a live local.
        unsafe {
            assert_eq!(
                fmi3EnterInitializationMode(instance, false, 0.0, 0.0, false, 0.0),
                OK
            );
            assert_eq!(fmi3ExitInitializationMode(instance), OK);
            assert_eq!(step(instance, 0.0), (OK, 1.5));
            assert_eq!(fmi3GetFMUState(instance, &mut state), OK);
            assert_eq!(fmi3Reset(instance), OK);
            assert_eq!(fmi3EnterConfigurationMode(instance), OK);
            assert_eq!(fmi3SetFMUState(instance, state), OK);
            assert_eq!(phase(instance), "stepComplete");
            // Step mode: the input is settable and the FMU steps on.
            assert_eq!(fmi3SetFloat64(instance, &leader, 1, &5.0, 1), OK);
            assert_eq!(step(instance, 1.5), (OK, 3.0));
            // A state from instantiated keeps configuration mode as it is.
            assert_eq!(fmi3Reset(instance), OK);
            assert_eq!(fmi3GetFMUState(instance, &mut state), OK);
            assert_eq!(fmi3EnterConfigurationMode(instance), OK);
            assert_eq!(fmi3SetFMUState(instance, state), OK);
            assert_eq!(fmi3ExitConfigurationMode(instance), OK);
            assert_eq!(fmi3FreeFMUState(instance, &mut state), OK);
            fmi3FreeInstance(instance);
        }
    }

    #[test]
    fn a_setter_refuses_a_wrong_n_values_before_reading_values() {
        let instance = instantiate();
        let sigma = Param::Sigma.index() as u32;
        let value = 0.5;
        // SAFETY: a live instance; `values` holds one value, and the FMU must
        // not make a slice of usize::MAX values of it (in a debug build that
        // aborts the process; in any build it is undefined behaviour).
        unsafe {
            let status = fmi3SetFloat64(instance, &sigma, 1, &value, usize::MAX);
            assert_eq!(status, ERROR);
            fmi3FreeInstance(instance);
        }
    }

    #[test]
    fn serialize_writes_only_the_bytes_of_the_state() {
        let instance = instantiate();
        let mut state: fmi3FMUState = null_mut();
        let mut size = 0;
        // SAFETY: a live instance; `buffer` holds `size` bytes, and a larger
        // `size` claimed must not make a slice beyond what the state needs
        // (usize::MAX aborted a debug build).
        unsafe {
            assert_eq!(fmi3GetFMUState(instance, &mut state), OK);
            assert_eq!(fmi3SerializedFMUStateSize(instance, state, &mut size), OK);
            let mut buffer = vec![0u8; size];
            let claimed = usize::MAX;
            let status = fmi3SerializeFMUState(instance, state, buffer.as_mut_ptr(), claimed);
            assert_eq!(status, OK);
            assert_eq!(&buffer[..8], b"STOPGOfm");
            fmi3FreeInstance(instance);
        }
    }

    #[test]
    fn a_huge_n_values_is_an_error_not_a_panic() {
        let instance = instantiate();
        let speed = vehicle_vr(VehicleQuantity::Speed, 0);
        let mut x = [0.0; 4];
        // SAFETY: a live instance; the FMU must refuse the count before it
        // touches `values` (it has 100 values to give, not usize::MAX).
        unsafe {
            assert_eq!(
                fmi3EnterInitializationMode(instance, false, 0.0, 0.0, false, 0.0),
                OK
            );
            let status = fmi3GetFloat64(instance, &speed, 1, x.as_mut_ptr(), usize::MAX);
            assert_eq!(status, ERROR);
            assert_eq!(phase(instance), "error");
            fmi3FreeInstance(instance);
        }
    }
}
