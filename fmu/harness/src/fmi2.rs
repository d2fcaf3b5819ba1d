//! The FMI 2.0 co-simulation functions, loaded from the FMU's shared library
//! with `libloading`, and one instance behind a safe [`Slave`] interface.
//! The harness's `unsafe` is here, in [`crate::fmi3`] and in
//! [`crate::common`] (library symbols and the FMU-state calls both share).
//!
//! The types are the FMI 2.0 headers' (`fmi2TypesPlatform.h`,
//! `fmi2FunctionTypes.h`), declared here rather than taken from fmi-sys, so
//! that the harness cross-compiles without bindgen or a C compiler for the
//! target.

use crate::common::{self, StateApi, StateHandle, States, Status, check};
use crate::description::{ModelDescription, VariableType};
use crate::slave::{Slave, Value};
use libloading::Library;
use std::ffi::{CStr, CString, c_char, c_int, c_uint, c_void};
use std::path::Path;
use std::ptr::null_mut;
use std::rc::Rc;

type Component = common::Handle;
type Boolean = c_int;
type ValueReference = c_uint;

const CO_SIMULATION: c_int = 1;
const TRUE: Boolean = 1;
const FALSE: Boolean = 0;

/// `fmi2CallbackLogger` as the harness defines it. The standard's type is
/// variadic; a variadic call passes the named arguments exactly as a
/// non-variadic one on every platform the FMU ships for (x86_64 System V and
/// Windows, AAPCS64, also Apple's), and this logger reads only those, so it
/// can stand in for it. stopgo's FMU passes its message as the format string
/// with no arguments ('%' doubled).
type Logger = unsafe extern "C" fn(
    env: *mut c_void,
    instance: *const c_char,
    status: Status,
    category: *const c_char,
    message: *const c_char,
);

#[repr(C)]
struct CallbackFunctions {
    logger: Option<Logger>,
    allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    component_environment: *mut c_void,
}

unsafe extern "C" {
    fn calloc(count: usize, size: usize) -> *mut c_void;
    fn free(pointer: *mut c_void);
}

/// Prints the FMU's log messages on stderr (not part of the compared output).
unsafe extern "C" fn logger(
    _env: *mut c_void,
    instance: *const c_char,
    status: Status,
    category: *const c_char,
    message: *const c_char,
) {
    let text = |p: *const c_char| {
        if p.is_null() {
            String::from("?")
        } else {
            // SAFETY: the FMU passes NUL-terminated strings valid for the call.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    eprintln!(
        "fmu log [{}] status {status} {}: {}",
        text(instance),
        text(category),
        text(message).replace("%%", "%")
    );
}

static CALLBACKS: CallbackFunctions = CallbackFunctions {
    logger: Some(logger),
    allocate_memory: Some(calloc),
    free_memory: Some(free),
    step_finished: None,
    component_environment: null_mut(),
};

// SAFETY: the table is immutable and its one pointer field is NULL.
unsafe impl Sync for CallbackFunctions {}

/// The functions of one loaded library; `_library` keeps them valid.
struct Api {
    instantiate: unsafe extern "C" fn(
        *const c_char,
        c_int,
        *const c_char,
        *const c_char,
        *const CallbackFunctions,
        Boolean,
        Boolean,
    ) -> Component,
    free_instance: unsafe extern "C" fn(Component),
    setup_experiment: unsafe extern "C" fn(Component, Boolean, f64, f64, Boolean, f64) -> Status,
    enter_initialization_mode: unsafe extern "C" fn(Component) -> Status,
    exit_initialization_mode: unsafe extern "C" fn(Component) -> Status,
    terminate: unsafe extern "C" fn(Component) -> Status,
    get_real: unsafe extern "C" fn(Component, *const ValueReference, usize, *mut f64) -> Status,
    get_integer:
        unsafe extern "C" fn(Component, *const ValueReference, usize, *mut c_int) -> Status,
    set_real: unsafe extern "C" fn(Component, *const ValueReference, usize, *const f64) -> Status,
    set_integer:
        unsafe extern "C" fn(Component, *const ValueReference, usize, *const c_int) -> Status,
    do_step: unsafe extern "C" fn(Component, f64, f64, Boolean) -> Status,
    states: StateApi,
    _library: Library,
}

/// A loaded FMI 2.0 co-simulation FMU: its library and its description.
pub struct Fmu {
    api: Rc<Api>,
    description: Rc<ModelDescription>,
    guid: CString,
}

impl Fmu {
    /// Loads the shared library at `library`, described by `description`.
    pub fn load(library: &Path, description: ModelDescription) -> Result<Self, String> {
        // SAFETY: loading runs the library's initialisers; the FMU is a Rust
        // cdylib whose only initialisers are the standard library's.
        let lib = unsafe { Library::new(library) }
            .map_err(|e| format!("cannot load {}: {e}", library.display()))?;
        macro_rules! function {
            ($name:literal) => {
                // SAFETY: the symbol is an FMI 2.0 function, whose C type the
                // field's type restates; the pointer is used only while
                // `_library` (stored beside it) keeps the library loaded.
                unsafe { common::function(&lib, library, $name)? }
            };
        }
        let api = Api {
            instantiate: function!("fmi2Instantiate"),
            free_instance: function!("fmi2FreeInstance"),
            setup_experiment: function!("fmi2SetupExperiment"),
            enter_initialization_mode: function!("fmi2EnterInitializationMode"),
            exit_initialization_mode: function!("fmi2ExitInitializationMode"),
            terminate: function!("fmi2Terminate"),
            get_real: function!("fmi2GetReal"),
            get_integer: function!("fmi2GetInteger"),
            set_real: function!("fmi2SetReal"),
            set_integer: function!("fmi2SetInteger"),
            do_step: function!("fmi2DoStep"),
            // SAFETY: as for `function!`.
            states: unsafe {
                StateApi::load(
                    &lib,
                    library,
                    [
                        "fmi2GetFMUstate",
                        "fmi2SetFMUstate",
                        "fmi2FreeFMUstate",
                        "fmi2SerializedFMUstateSize",
                        "fmi2SerializeFMUstate",
                        "fmi2DeSerializeFMUstate",
                    ],
                )?
            },
            _library: lib,
        };
        let guid = CString::new(description.guid.clone())
            .map_err(|_| "the GUID contains a NUL byte".to_owned())?;
        Ok(Self {
            api: Rc::new(api),
            description: Rc::new(description),
            guid,
        })
    }

    /// `fmi2Instantiate` as a co-simulation slave.
    pub fn instantiate(&self, name: &str) -> Result<Instance, String> {
        let name_c = CString::new(name).map_err(|_| "instance name contains NUL".to_owned())?;
        // SAFETY: every string is NUL-terminated and outlives the call; the
        // callbacks are 'static, as the standard requires.
        let component = unsafe {
            (self.api.instantiate)(
                name_c.as_ptr(),
                CO_SIMULATION,
                self.guid.as_ptr(),
                c"file:///".as_ptr(),
                &CALLBACKS,
                FALSE,
                FALSE,
            )
        };
        if component.is_null() {
            return Err(format!("fmi2Instantiate({name}) returned NULL"));
        }
        Ok(Instance {
            api: Rc::clone(&self.api),
            description: Rc::clone(&self.description),
            component,
            states: States::default(),
        })
    }
}

/// One instance; freed (with its FMU states) on drop.
pub struct Instance {
    api: Rc<Api>,
    description: Rc<ModelDescription>,
    component: Component,
    states: States,
}

impl Instance {
    fn references(&self, names: &[&str], access: &[VariableType]) -> Result<Vec<u32>, String> {
        names
            .iter()
            .map(|name| {
                let v = self.description.variable(name)?;
                if access.contains(&v.value_type) {
                    Ok(v.value_reference)
                } else {
                    Err(format!(
                        "{name} is declared {}, not one of {access:?}",
                        v.value_type
                    ))
                }
            })
            .collect()
    }
}

impl Slave for Instance {
    type State = StateHandle;

    fn set(&mut self, name: &str, value: Value) -> Result<(), String> {
        let v = self.description.variable(name)?;
        let vr = [v.value_reference];
        // SAFETY (each arm): one value reference and one value, both live for
        // the call, on a live component.
        let status = match (v.value_type, value) {
            (VariableType::Real, Value::Real(x)) => unsafe {
                (self.api.set_real)(self.component, vr.as_ptr(), 1, &x)
            },
            (VariableType::Integer | VariableType::Enumeration, Value::Integer(i)) => unsafe {
                (self.api.set_integer)(self.component, vr.as_ptr(), 1, &i)
            },
            (declared, given) => {
                return Err(format!("{name} is declared {declared}; given {given:?}"));
            }
        };
        check(&format!("fmi2Set* {name}"), status)
    }

    fn initialize(&mut self, start: f64, stop: f64) -> Result<(), String> {
        // SAFETY: a live component.
        unsafe {
            check(
                "fmi2SetupExperiment",
                (self.api.setup_experiment)(self.component, FALSE, 0.0, start, TRUE, stop),
            )?;
            check(
                "fmi2EnterInitializationMode",
                (self.api.enter_initialization_mode)(self.component),
            )?;
            check(
                "fmi2ExitInitializationMode",
                (self.api.exit_initialization_mode)(self.component),
            )
        }
    }

    fn reals(&mut self, names: &[&str]) -> Result<Vec<f64>, String> {
        let vrs = self.references(names, &[VariableType::Real])?;
        let mut values = vec![0.0; vrs.len()];
        // SAFETY: `vrs` and `values` both hold `vrs.len()` elements.
        let status = unsafe {
            (self.api.get_real)(self.component, vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
        };
        check("fmi2GetReal", status)?;
        Ok(values)
    }

    fn integers(&mut self, names: &[&str]) -> Result<Vec<i32>, String> {
        let access = [VariableType::Integer, VariableType::Enumeration];
        let vrs = self.references(names, &access)?;
        let mut values = vec![0; vrs.len()];
        // SAFETY: `vrs` and `values` both hold `vrs.len()` elements.
        let status = unsafe {
            (self.api.get_integer)(self.component, vrs.as_ptr(), vrs.len(), values.as_mut_ptr())
        };
        check("fmi2GetInteger", status)?;
        Ok(values)
    }

    fn do_step(&mut self, time: f64, step: f64) -> Result<(), String> {
        // SAFETY: a live component.
        let status = unsafe { (self.api.do_step)(self.component, time, step, TRUE) };
        check(&format!("fmi2DoStep({time}, {step})"), status)
    }

    fn get_state(&mut self) -> Result<StateHandle, String> {
        // SAFETY: a live component of this library.
        unsafe { self.states.get(&self.api.states, self.component) }
    }

    fn set_state(&mut self, state: StateHandle) -> Result<(), String> {
        // SAFETY: as above.
        unsafe { self.states.set(&self.api.states, self.component, state) }
    }

    fn serialize(&mut self, state: StateHandle) -> Result<Vec<u8>, String> {
        // SAFETY: as above.
        unsafe {
            self.states
                .serialize(&self.api.states, self.component, state)
        }
    }

    fn deserialize(&mut self, bytes: &[u8]) -> Result<StateHandle, String> {
        // SAFETY: as above.
        unsafe {
            self.states
                .deserialize(&self.api.states, self.component, bytes)
        }
    }

    fn terminate(&mut self) -> Result<(), String> {
        // SAFETY: a live component.
        check("fmi2Terminate", unsafe {
            (self.api.terminate)(self.component)
        })
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: a live component; its states are not used after this.
        unsafe { self.states.free_all(&self.api.states, self.component) };
        // SAFETY: the component is live and not used after this.
        unsafe { (self.api.free_instance)(self.component) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn callback_table_has_the_headers_layout() {
        // fmi2CallbackFunctions: five pointer-sized fields, in this order.
        let pointer = std::mem::size_of::<*const ()>();
        assert_eq!(std::mem::size_of::<CallbackFunctions>(), 5 * pointer);
        assert_eq!(std::mem::offset_of!(CallbackFunctions, logger), 0);
        assert_eq!(
            std::mem::offset_of!(CallbackFunctions, component_environment),
            4 * pointer
        );
    }
}
