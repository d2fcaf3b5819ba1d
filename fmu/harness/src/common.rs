//! What the FMI 2.0 and FMI 3.0 importers ([`crate::fmi2`], [`crate::fmi3`])
//! share: loading a function from the FMU's library, status checks, and the
//! FMU-state calls, whose C signatures are the same in both versions (an
//! instance and a state are `void *`; the serialized bytes are `char *` in
//! FMI 2 and `uint8_t *` in FMI 3, the same pointer in the ABI).

use libloading::Library;
use std::ffi::{c_int, c_void};
use std::path::Path;
use std::ptr::null_mut;

/// An `fmi2Component` or `fmi3Instance`, or an FMU state.
pub type Handle = *mut c_void;
/// `fmi2Status` or `fmi3Status` (a C enum: an `int`).
pub type Status = c_int;
/// `fmi2OK`, `fmi3OK`.
pub const OK: Status = 0;

/// `Ok` for `OK`, else an error naming the function and the status.
pub fn check(function: &str, status: Status) -> Result<(), String> {
    if status == OK {
        Ok(())
    } else {
        Err(format!("{function} returned status {status}"))
    }
}

/// The function `name` of `lib` (loaded from `library`).
///
/// # Safety
/// `T` is the function's C type, and the pointer is used only while `lib`
/// stays loaded.
pub unsafe fn function<T: Copy>(lib: &Library, library: &Path, name: &str) -> Result<T, String> {
    let symbol = format!("{name}\0");
    // SAFETY: by this function's contract.
    let found = unsafe { lib.get::<T>(symbol.as_bytes()) };
    found
        .map(|f| *f)
        .map_err(|e| format!("{}: no {name}: {e}", library.display()))
}

/// The six FMU-state functions of one library, and their names for messages.
pub struct StateApi {
    names: [&'static str; 6],
    get: unsafe extern "C" fn(Handle, *mut Handle) -> Status,
    set: unsafe extern "C" fn(Handle, Handle) -> Status,
    free: unsafe extern "C" fn(Handle, *mut Handle) -> Status,
    size: unsafe extern "C" fn(Handle, Handle, *mut usize) -> Status,
    serialize: unsafe extern "C" fn(Handle, Handle, *mut u8, usize) -> Status,
    deserialize: unsafe extern "C" fn(Handle, *const u8, usize, *mut Handle) -> Status,
}

impl StateApi {
    /// Loads the functions called `names`: get, set, free, serialized size,
    /// serialize, deserialize (FMI 2's or FMI 3's).
    ///
    /// # Safety
    /// The functions are used only while `lib` stays loaded.
    pub unsafe fn load(
        lib: &Library,
        library: &Path,
        names: [&'static str; 6],
    ) -> Result<Self, String> {
        // SAFETY (each): the fields' types restate the standards' C types of
        // these functions; the caller keeps `lib` loaded.
        unsafe {
            Ok(Self {
                names,
                get: function(lib, library, names[0])?,
                set: function(lib, library, names[1])?,
                free: function(lib, library, names[2])?,
                size: function(lib, library, names[3])?,
                serialize: function(lib, library, names[4])?,
                deserialize: function(lib, library, names[5])?,
            })
        }
    }
}

/// An FMU state of an instance: an index into its [`States`].
#[derive(Clone, Copy, Debug)]
pub struct StateHandle(usize);

/// The FMU states one instance made; [`States::free_all`] frees them.
#[derive(Debug, Default)]
pub struct States(Vec<Handle>);

impl States {
    fn state(&self, handle: StateHandle) -> Result<Handle, String> {
        self.0
            .get(handle.0)
            .copied()
            .ok_or_else(|| format!("no FMU state {}", handle.0))
    }

    fn keep(&mut self, state: Handle) -> StateHandle {
        self.0.push(state);
        StateHandle(self.0.len() - 1)
    }

    /// Saves the instance's state.
    ///
    /// # Safety
    /// `instance` is a live instance of the library `api` came from.
    pub unsafe fn get(&mut self, api: &StateApi, instance: Handle) -> Result<StateHandle, String> {
        let mut state: Handle = null_mut();
        // SAFETY: a live instance; a NULL slot asks the FMU for a new state.
        check(api.names[0], unsafe { (api.get)(instance, &mut state) })?;
        Ok(self.keep(state))
    }

    /// Restores a saved state.
    ///
    /// # Safety
    /// As for [`States::get`].
    pub unsafe fn set(
        &self,
        api: &StateApi,
        instance: Handle,
        handle: StateHandle,
    ) -> Result<(), String> {
        let state = self.state(handle)?;
        // SAFETY: a state this instance made and has not freed.
        check(api.names[1], unsafe { (api.set)(instance, state) })
    }

    /// The serialized bytes of a saved state.
    ///
    /// # Safety
    /// As for [`States::get`].
    pub unsafe fn serialize(
        &self,
        api: &StateApi,
        instance: Handle,
        handle: StateHandle,
    ) -> Result<Vec<u8>, String> {
        let state = self.state(handle)?;
        let mut size = 0usize;
        // SAFETY: a live state of this instance; `size` is writable.
        check(api.names[3], unsafe {
            (api.size)(instance, state, &mut size)
        })?;
        let mut bytes = vec![0u8; size];
        // SAFETY: `bytes` holds `size` writable bytes.
        check(api.names[4], unsafe {
            (api.serialize)(instance, state, bytes.as_mut_ptr(), size)
        })?;
        Ok(bytes)
    }

    /// A state from serialized bytes.
    ///
    /// # Safety
    /// As for [`States::get`].
    pub unsafe fn deserialize(
        &mut self,
        api: &StateApi,
        instance: Handle,
        bytes: &[u8],
    ) -> Result<StateHandle, String> {
        let mut state: Handle = null_mut();
        // SAFETY: `bytes` is readable for its length; a NULL slot asks for a
        // new state.
        check(api.names[5], unsafe {
            (api.deserialize)(instance, bytes.as_ptr(), bytes.len(), &mut state)
        })?;
        Ok(self.keep(state))
    }

    /// Frees every state (before the instance is freed).
    ///
    /// # Safety
    /// As for [`States::get`]; no handle is used afterwards.
    pub unsafe fn free_all(&mut self, api: &StateApi, instance: Handle) {
        for state in &mut self.0 {
            // SAFETY: each state was made by this instance and is freed once.
            let status = unsafe { (api.free)(instance, state) };
            if status != OK {
                eprintln!("{} returned status {status}", api.names[2]);
            }
        }
        self.0.clear();
    }
}
