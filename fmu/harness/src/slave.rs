//! What a scenario needs from an FMU instance, independent of the FMI
//! version: set parameters and inputs by name, initialize, step, read
//! outputs, and get, set, serialize and deserialize the FMU state.
//!
//! [`crate::fmi2`] implements it for FMI 2.0 and [`crate::fmi3`] for FMI
//! 3.0 (the per-vehicle outputs are arrays there: it overrides
//! [`Slave::vehicle_reals`] and [`Slave::vehicle_integers`]); the same
//! scenarios run through both unchanged.

use std::ops::Range;

/// A value to set, converted to the variable's declared type by the importer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// A Real (FMI 3: Float64).
    Real(f64),
    /// An Integer or enumeration value (FMI 3: Int32 or Enumeration).
    Integer(i32),
}

/// One instance of a co-simulation FMU.
pub trait Slave {
    /// A saved FMU state.
    type State: Copy;

    /// Sets the variable called `name`.
    fn set(&mut self, name: &str, value: Value) -> Result<(), String>;
    /// Sets up the experiment from `start` to `stop` and runs initialization.
    fn initialize(&mut self, start: f64, stop: f64) -> Result<(), String>;
    /// Reads Real variables by name.
    fn reals(&mut self, names: &[&str]) -> Result<Vec<f64>, String>;
    /// Reads Integer (or enumeration) variables by name.
    fn integers(&mut self, names: &[&str]) -> Result<Vec<i32>, String>;
    /// One communication step from `time` of length `step`.
    fn do_step(&mut self, time: f64, step: f64) -> Result<(), String>;
    /// Saves the FMU state.
    fn get_state(&mut self) -> Result<Self::State, String>;
    /// Restores a saved FMU state.
    fn set_state(&mut self, state: Self::State) -> Result<(), String>;
    /// The serialized bytes of a saved state.
    fn serialize(&mut self, state: Self::State) -> Result<Vec<u8>, String>;
    /// A saved state from serialized bytes.
    fn deserialize(&mut self, bytes: &[u8]) -> Result<Self::State, String>;
    /// Ends the simulation.
    fn terminate(&mut self) -> Result<(), String>;

    /// A per-vehicle Real output (`position`, `speed`, ...) of `vehicles`;
    /// FMI 2 declares one scalar `quantity[k]` per vehicle.
    fn vehicle_reals(
        &mut self,
        quantity: &str,
        vehicles: Range<usize>,
    ) -> Result<Vec<f64>, String> {
        let names: Vec<String> = vehicles.map(|k| format!("{quantity}[{k}]")).collect();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        self.reals(&names)
    }

    /// A per-vehicle Integer output (`vehicle_kind`) of `vehicles`.
    fn vehicle_integers(
        &mut self,
        quantity: &str,
        vehicles: Range<usize>,
    ) -> Result<Vec<i32>, String> {
        let names: Vec<String> = vehicles.map(|k| format!("{quantity}[{k}]")).collect();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        self.integers(&names)
    }
}
