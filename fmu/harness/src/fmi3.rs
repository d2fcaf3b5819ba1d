//! The FMI 3.0 co-simulation functions, loaded from the FMU's shared library
//! with `libloading`, and one instance behind the same safe [`Slave`]
//! interface as [`crate::fmi2`], so the same scenarios run through FMI 3.
//!
//! The per-vehicle outputs are arrays here, `vehicles` elements long:
//! element `j` is vehicle `j` on the ring and follower `j + 1` on the open
//! road. [`Slave::vehicle_reals`] and [`Slave::vehicle_integers`] read the
//! whole array in one call (with `nValues`) and return the vehicles the
//! scenario asks for in the FMI 2 numbering, so the digests can be compared
//! with FMI 2's: the open road's leader (FMI 2's element 0) is read from
//! the scalars `leader_position` and `leader_speed_now`, and its spacing,
//! speed deviation and kind are the FMI 2 description's "no value" (NaN,
//! NaN, -1), which FMI 3 has no element for.
//!
//! The types are the FMI 3.0 headers' (`fmi3PlatformTypes.h`,
//! `fmi3FunctionTypes.h`), declared here for the reason given in
//! [`crate::fmi2`].

use crate::common::{self, StateApi, StateHandle, States, Status, check};
use crate::description::{ModelDescription, VariableType};
use crate::slave::{Slave, Value};
use libloading::Library;
use std::ffi::{CStr, CString, c_char, c_void};
use std::ops::Range;
use std::path::Path;
use std::ptr::{null, null_mut};
use std::rc::Rc;

type Instance3 = common::Handle;
type ValueReference = u32;

/// `fmi3LogMessageCallback`.
type LogMessage = unsafe extern "C" fn(
    env: *mut c_void,
    status: Status,
    category: *const c_char,
    message: *const c_char,
);

/// Prints the FMU's log messages on stderr (not part of the compared output).
unsafe extern "C" fn log_message(
    _env: *mut c_void,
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
        "fmu log status {status} {}: {}",
        text(category),
        text(message)
    );
}

type Get<T> =
    unsafe extern "C" fn(Instance3, *const ValueReference, usize, *mut T, usize) -> Status;
type Set<T> =
    unsafe extern "C" fn(Instance3, *const ValueReference, usize, *const T, usize) -> Status;

/// The functions of one loaded library; `_library` keeps them valid.
struct Api {
    #[allow(clippy::type_complexity, reason = "the header's function type")]
    instantiate: unsafe extern "C" fn(
        *const c_char,
        *const c_char,
        *const c_char,
        bool,
        bool,
        bool,
        bool,
        *const ValueReference,
        usize,
        *mut c_void,
        Option<LogMessage>,
        Option<unsafe extern "C" fn()>,
    ) -> Instance3,
    free_instance: unsafe extern "C" fn(Instance3),
    enter_initialization_mode: unsafe extern "C" fn(Instance3, bool, f64, f64, bool, f64) -> Status,
    exit_initialization_mode: unsafe extern "C" fn(Instance3) -> Status,
    terminate: unsafe extern "C" fn(Instance3) -> Status,
    get_float64: Get<f64>,
    get_int32: Get<i32>,
    get_uint64: Get<u64>,
    set_float64: Set<f64>,
    set_int32: Set<i32>,
    set_uint64: Set<u64>,
    do_step: unsafe extern "C" fn(
        Instance3,
        f64,
        f64,
        bool,
        *mut bool,
        *mut bool,
        *mut bool,
        *mut f64,
    ) -> Status,
    states: StateApi,
    _library: Library,
}

/// A loaded FMI 3.0 co-simulation FMU: its library and its description.
pub struct Fmu {
    api: Rc<Api>,
    description: Rc<ModelDescription>,
    token: CString,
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
                // SAFETY: the symbol is an FMI 3.0 function, whose C type the
                // field's type restates; the pointer is used only while
                // `_library` (stored beside it) keeps the library loaded.
                unsafe { common::function(&lib, library, $name)? }
            };
        }
        let api = Api {
            instantiate: function!("fmi3InstantiateCoSimulation"),
            free_instance: function!("fmi3FreeInstance"),
            enter_initialization_mode: function!("fmi3EnterInitializationMode"),
            exit_initialization_mode: function!("fmi3ExitInitializationMode"),
            terminate: function!("fmi3Terminate"),
            get_float64: function!("fmi3GetFloat64"),
            get_int32: function!("fmi3GetInt32"),
            get_uint64: function!("fmi3GetUInt64"),
            set_float64: function!("fmi3SetFloat64"),
            set_int32: function!("fmi3SetInt32"),
            set_uint64: function!("fmi3SetUInt64"),
            do_step: function!("fmi3DoStep"),
            // SAFETY: as for `function!`.
            states: unsafe {
                StateApi::load(
                    &lib,
                    library,
                    [
                        "fmi3GetFMUState",
                        "fmi3SetFMUState",
                        "fmi3FreeFMUState",
                        "fmi3SerializedFMUStateSize",
                        "fmi3SerializeFMUState",
                        "fmi3DeserializeFMUState",
                    ],
                )?
            },
            _library: lib,
        };
        let token = CString::new(description.guid.clone())
            .map_err(|_| "the instantiation token contains a NUL byte".to_owned())?;
        Ok(Self {
            api: Rc::new(api),
            description: Rc::new(description),
            token,
        })
    }

    /// `fmi3InstantiateCoSimulation`, without event mode or early return.
    pub fn instantiate(&self, name: &str) -> Result<Instance, String> {
        let name_c = CString::new(name).map_err(|_| "instance name contains NUL".to_owned())?;
        // SAFETY: every string is NUL-terminated and outlives the call; no
        // intermediate variables; the logger is a 'static function.
        let instance = unsafe {
            (self.api.instantiate)(
                name_c.as_ptr(),
                self.token.as_ptr(),
                null(),
                false,
                false,
                false,
                false,
                null(),
                0,
                null_mut(),
                Some(log_message),
                None,
            )
        };
        if instance.is_null() {
            return Err(format!("fmi3InstantiateCoSimulation({name}) returned NULL"));
        }
        Ok(Instance {
            api: Rc::clone(&self.api),
            description: Rc::clone(&self.description),
            instance,
            states: States::default(),
        })
    }
}

/// One instance; freed (with its FMU states) on drop.
pub struct Instance {
    api: Rc<Api>,
    description: Rc<ModelDescription>,
    instance: Instance3,
    states: States,
}

impl Instance {
    fn references(&self, names: &[&str], declared: VariableType) -> Result<Vec<u32>, String> {
        names
            .iter()
            .map(|name| {
                let v = self.description.variable(name)?;
                if v.value_type == declared {
                    Ok(v.value_reference)
                } else {
                    Err(format!(
                        "{name} is declared {}, not {declared}",
                        v.value_type
                    ))
                }
            })
            .collect()
    }

    /// `n_values` values of the variables `vrs` through `get`.
    fn get<T: Copy + Default>(
        &self,
        function: &str,
        get: Get<T>,
        vrs: &[u32],
        n_values: usize,
    ) -> Result<Vec<T>, String> {
        let mut values = vec![T::default(); n_values];
        // SAFETY: `vrs` holds `vrs.len()` references, `values` `n_values` slots.
        let status = unsafe {
            get(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                values.as_mut_ptr(),
                n_values,
            )
        };
        check(function, status)?;
        Ok(values)
    }

    /// The open road (`road` = 0) and the array length (`vehicles`).
    fn layout(&self) -> Result<(bool, usize), String> {
        let road = self.references(&["road"], VariableType::Int32)?;
        let open = self.get("fmi3GetInt32", self.api.get_int32, &road, 1)?[0] == 0;
        let vehicles = self.references(&["vehicles"], VariableType::UInt64)?;
        let n = self.get("fmi3GetUInt64", self.api.get_uint64, &vehicles, 1)?[0];
        let n = usize::try_from(n).map_err(|_| format!("vehicles = {n}"))?;
        Ok((open, n))
    }

    /// The FMI 3 array element of FMI 2 vehicle number `k`, if any.
    fn element(open: bool, n: usize, k: usize) -> Option<usize> {
        let j = if open { k.checked_sub(1)? } else { k };
        (j < n).then_some(j)
    }
}

impl Slave for Instance {
    type State = StateHandle;

    fn set(&mut self, name: &str, value: Value) -> Result<(), String> {
        let v = self.description.variable(name)?;
        let vr = [v.value_reference];
        // SAFETY (each arm): one value reference and one value, both live for
        // the call, on a live instance.
        let status = match (v.value_type, value) {
            (VariableType::Float64, Value::Real(x)) => unsafe {
                (self.api.set_float64)(self.instance, vr.as_ptr(), 1, &x, 1)
            },
            (VariableType::Int32, Value::Integer(i)) => unsafe {
                (self.api.set_int32)(self.instance, vr.as_ptr(), 1, &i, 1)
            },
            (VariableType::UInt64, Value::Integer(i)) => {
                let u = u64::try_from(i).map_err(|_| format!("{name} = {i} is not a UInt64"))?;
                // SAFETY: as above.
                unsafe { (self.api.set_uint64)(self.instance, vr.as_ptr(), 1, &u, 1) }
            }
            (declared, given) => {
                return Err(format!("{name} is declared {declared}; given {given:?}"));
            }
        };
        check(&format!("fmi3Set* {name}"), status)
    }

    fn initialize(&mut self, start: f64, stop: f64) -> Result<(), String> {
        // SAFETY: a live instance.
        unsafe {
            check(
                "fmi3EnterInitializationMode",
                (self.api.enter_initialization_mode)(self.instance, false, 0.0, start, true, stop),
            )?;
            check(
                "fmi3ExitInitializationMode",
                (self.api.exit_initialization_mode)(self.instance),
            )
        }
    }

    fn reals(&mut self, names: &[&str]) -> Result<Vec<f64>, String> {
        let vrs = self.references(names, VariableType::Float64)?;
        self.get("fmi3GetFloat64", self.api.get_float64, &vrs, vrs.len())
    }

    fn integers(&mut self, names: &[&str]) -> Result<Vec<i32>, String> {
        let vrs = self.references(names, VariableType::Int32)?;
        self.get("fmi3GetInt32", self.api.get_int32, &vrs, vrs.len())
    }

    fn do_step(&mut self, time: f64, step: f64) -> Result<(), String> {
        let (mut event, mut terminate, mut early) = (true, true, true);
        let mut last = f64::NAN;
        // SAFETY: a live instance; the four out-arguments are writable.
        let status = unsafe {
            (self.api.do_step)(
                self.instance,
                time,
                step,
                true,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        check(&format!("fmi3DoStep({time}, {step})"), status)?;
        if event || terminate || early || last != time + step {
            return Err(format!(
                "fmi3DoStep({time}, {step}): eventHandlingNeeded = {event}, terminateSimulation \
                 = {terminate}, earlyReturn = {early}, lastSuccessfulTime = {last}"
            ));
        }
        Ok(())
    }

    fn get_state(&mut self) -> Result<StateHandle, String> {
        // SAFETY: a live instance of this library.
        unsafe { self.states.get(&self.api.states, self.instance) }
    }

    fn set_state(&mut self, state: StateHandle) -> Result<(), String> {
        // SAFETY: as above.
        unsafe { self.states.set(&self.api.states, self.instance, state) }
    }

    fn serialize(&mut self, state: StateHandle) -> Result<Vec<u8>, String> {
        // SAFETY: as above.
        unsafe {
            self.states
                .serialize(&self.api.states, self.instance, state)
        }
    }

    fn deserialize(&mut self, bytes: &[u8]) -> Result<StateHandle, String> {
        // SAFETY: as above.
        unsafe {
            self.states
                .deserialize(&self.api.states, self.instance, bytes)
        }
    }

    fn terminate(&mut self) -> Result<(), String> {
        // SAFETY: a live instance.
        check("fmi3Terminate", unsafe {
            (self.api.terminate)(self.instance)
        })
    }

    fn vehicle_reals(
        &mut self,
        quantity: &str,
        vehicles: Range<usize>,
    ) -> Result<Vec<f64>, String> {
        let (open, n) = self.layout()?;
        let vr = self.references(&[quantity], VariableType::Float64)?;
        let array = self.get("fmi3GetFloat64", self.api.get_float64, &vr, n)?;
        let leader = match quantity {
            "position" if open => self.reals(&["leader_position"])?[0],
            "speed" if open => self.reals(&["leader_speed_now"])?[0],
            _ => f64::NAN,
        };
        Ok(vehicles
            .map(|k| match Self::element(open, n, k) {
                Some(j) => array[j],
                None if open && k == 0 => leader,
                None => f64::NAN,
            })
            .collect())
    }

    fn vehicle_integers(
        &mut self,
        quantity: &str,
        vehicles: Range<usize>,
    ) -> Result<Vec<i32>, String> {
        let (open, n) = self.layout()?;
        let vr = self.references(&[quantity], VariableType::Int32)?;
        let array = self.get("fmi3GetInt32", self.api.get_int32, &vr, n)?;
        Ok(vehicles
            .map(|k| Self::element(open, n, k).map_or(-1, |j| array[j]))
            .collect())
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: a live instance; its states are not used after this.
        unsafe { self.states.free_all(&self.api.states, self.instance) };
        // SAFETY: the instance is live and not used after this.
        unsafe { (self.api.free_instance)(self.instance) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elements_follow_the_model_numbering() {
        // Open road: FMI 2 vehicle 0 is the leader (no element), k >= 1 is element k - 1.
        assert_eq!(Instance::element(true, 3, 0), None);
        assert_eq!(Instance::element(true, 3, 1), Some(0));
        assert_eq!(Instance::element(true, 3, 3), Some(2));
        assert_eq!(Instance::element(true, 3, 4), None);
        // Ring: vehicle k is element k.
        assert_eq!(Instance::element(false, 3, 0), Some(0));
        assert_eq!(Instance::element(false, 3, 3), None);
    }
}
