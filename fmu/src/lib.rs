//! # stopgo-fmu
//!
//! `stopgo.fmu`: the stopgo kernel as an FMI 2.0 co-simulation slave, so that
//! co-simulation tools can put a stopgo platoon or ring beside other models
//! (a leader trajectory from another FMU or from measured data drives the
//! platoon; every vehicle's speed and the oscillation metrics come back).
//! It is the second front door onto the kernel, beside the `stopgo` CLI:
//! parameters become a kernel [`Config`](stopgo_kernel::Config) validated by
//! [`Sim::new`](stopgo_kernel::Sim::new), and `fmi2DoStep` calls the kernel's
//! own [`Sim::step`](stopgo_kernel::Sim::step), so the same scenario, seed and
//! run index give the same bits here and in `stopgo run`.
//!
//! - [`variables`]: the one table of variables; get/set and
//!   `modelDescription.xml` both come from it.
//! - [`instance`]: one instance in safe Rust (state machine, dispatch, stepping).
//! - [`state`]: the serialized FMU state format.
//! - [`description`]: `modelDescription.xml` and the HTML documentation.
//! - [`logging`]: the declared log categories.
//! - [`ffi`]: the exported FMI 2.0 `extern "C"` functions, and the
//!   component, call wrapper and FMU-state code both FMI versions share.
//! - [`fmi3`]: the FMI 3.0 view of the same table (per-vehicle arrays whose
//!   dimension is the structural parameter `vehicles`) and its dispatch.
//! - [`ffi3`]: the exported FMI 3.0 `extern "C"` functions. `ffi` and
//!   `ffi3` hold all the crate's `unsafe` code.
//!
//! One shared library exports both versions' functions; `fmu/build.sh`
//! builds `target/fmu/stopgo.fmu` (FMI 2.0) and `target/fmu/stopgo-fmi3.fmu`
//! (FMI 3.0) around it.
#![deny(unsafe_code)]
#![deny(missing_docs)]

pub mod description;
pub mod error;
#[allow(unsafe_code, missing_docs)]
pub mod ffi;
#[allow(unsafe_code, missing_docs)]
pub mod ffi3;
pub mod fmi3;
pub mod instance;
pub mod logging;
pub mod state;
pub mod variables;

pub use description::{
    MODEL_IDENTIFIER, documentation_html, guid, instantiation_token, model_description_xml,
    model_description_xml_fmi3,
};
pub use error::FmuError;
pub use instance::{FmuSim, Instance, Phase};
pub use variables::CAPACITY;
