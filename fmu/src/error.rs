//! Why an FMI call was refused.
//!
//! Every refused call returns `fmi2Error` and sends the [`Display`](std::fmt::Display) text of
//! one of these to the importer's logger; kernel errors keep the kernel's
//! wording, which names the variable, the value and what is allowed.

use std::fmt;
use stopgo_kernel::{ConfigError, StateError};

/// An error of an FMI call.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum FmuError {
    /// The call is not allowed in the instance's current state.
    IllegalCall {
        /// The FMI function.
        function: &'static str,
        /// The state the instance is in.
        phase: &'static str,
    },
    /// A pointer argument is NULL.
    NullArgument {
        /// The argument's name.
        argument: &'static str,
    },
    /// No variable has this value reference.
    UnknownValueReference {
        /// The value reference.
        vr: u32,
    },
    /// The variable is accessed with the wrong get/set function.
    WrongType {
        /// The variable.
        name: String,
        /// The variable's access type.
        declared: &'static str,
        /// The function's access type.
        used: &'static str,
    },
    /// The variable may not be set now.
    NotSettable {
        /// The variable.
        name: String,
        /// Why not.
        reason: &'static str,
    },
    /// A parameter value that no configuration allows.
    InvalidParameter {
        /// The variable.
        name: String,
        /// The value given, as text.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// The kernel refused the configuration or the leader speed.
    Config(ConfigError),
    /// The current communication point is not the FMU's time.
    CommunicationPoint {
        /// The point given.
        given: f64,
        /// The FMU's time.
        expected: f64,
    },
    /// The communication step is not a whole multiple of tau.
    StepSize {
        /// The step given, s.
        step: f64,
        /// The time gap tau, s.
        tau: f64,
    },
    /// The step would pass the stop time given to fmi2SetupExperiment.
    BeyondStopTime {
        /// Where the step would end, s.
        end: f64,
        /// The stop time, s.
        stop: f64,
    },
    /// A start time that is not finite.
    InvalidTime {
        /// Which time.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// A saved FMU state could not be read.
    State(StateError),
    /// A saved FMU state's FMU-level fields are invalid.
    StateFormat(String),
    /// The FMU state pointer was not made by this instance, or was freed.
    UnknownState,
    /// A serialization buffer is too small.
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        given: usize,
    },
    /// A debug-logging category that is not declared.
    UnknownCategory {
        /// The name given.
        name: String,
    },
    /// The function is not supported by this FMU.
    Unsupported {
        /// The FMI function.
        function: &'static str,
        /// Why.
        reason: &'static str,
    },
}

impl fmt::Display for FmuError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::IllegalCall { function, phase } => write!(
                f,
                "illegal call sequence: {function} is not allowed in state {phase}"
            ),
            Self::NullArgument { argument } => write!(f, "argument {argument} is NULL"),
            Self::UnknownValueReference { vr } => {
                write!(f, "value reference {vr} names no variable of this FMU")
            }
            Self::WrongType {
                name,
                declared,
                used,
            } => write!(
                f,
                "{name} is a {declared} variable: it cannot be accessed as {used}"
            ),
            Self::NotSettable { name, reason } => write!(f, "{name} cannot be set: {reason}"),
            Self::InvalidParameter {
                name,
                value,
                allowed,
            } => write!(f, "{name} = {value} is invalid: allowed is {allowed}"),
            Self::Config(e) => write!(f, "{e}"),
            Self::CommunicationPoint { given, expected } => write!(
                f,
                "currentCommunicationPoint = {given} is not the FMU's time {expected}"
            ),
            Self::StepSize { step, tau } => write!(
                f,
                "communicationStepSize = {step} is invalid: allowed are whole multiples of \
                 time_gap = {tau} (relative tolerance {:e})",
                crate::instance::STEP_TOLERANCE
            ),
            Self::BeyondStopTime { end, stop } => write!(
                f,
                "the step would end at {end}, beyond the stop time {stop} set in \
                 fmi2SetupExperiment"
            ),
            Self::InvalidTime { what, value } => {
                write!(f, "{what} = {value} is invalid: allowed is a finite time")
            }
            Self::State(e) => write!(f, "{e}"),
            Self::StateFormat(what) => write!(f, "not a valid stopgo FMU state: {what}"),
            Self::UnknownState => {
                f.write_str("the FMU state was not made by this instance or was already freed")
            }
            Self::BufferTooSmall { needed, given } => write!(
                f,
                "serialization buffer has {given} bytes: {needed} are needed \
                 (fmi2SerializedFMUstateSize)"
            ),
            Self::UnknownCategory { name } => write!(
                f,
                "log category '{name}' is not declared: allowed are {}",
                crate::logging::Category::ALL
                    .iter()
                    .map(|c| c.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            Self::Unsupported { function, reason } => {
                write!(f, "{function} is not supported: {reason}")
            }
        }
    }
}

impl std::error::Error for FmuError {}

impl From<ConfigError> for FmuError {
    fn from(e: ConfigError) -> Self {
        Self::Config(e)
    }
}

impl From<StateError> for FmuError {
    fn from(e: StateError) -> Self {
        Self::State(e)
    }
}
