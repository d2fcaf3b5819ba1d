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
    /// The variable may not be read now (FMI 3's configuration mode).
    NotReadable {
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
        /// The largest difference accepted, s.
        tolerance: f64,
    },
    /// The communication step size is zero, negative or not finite.
    StepSize {
        /// The step given, s.
        step: f64,
    },
    /// `t + h == t` in floating point: the step would not advance time.
    StepTooSmall {
        /// The current communication point.
        time: f64,
        /// The step given, s.
        step: f64,
    },
    /// The step needs more kernel steps than `max_kernel_steps` allows.
    TooManySteps {
        /// Where the step would end, s.
        end: f64,
        /// Kernel steps it would take (as a float: it may exceed any integer type).
        needed: f64,
        /// The limit, `max_kernel_steps`.
        limit: u64,
    },
    /// The step would take the run past the kernel's `MAX_STEPS`.
    BeyondMaxSteps {
        /// Where the step would end, s.
        end: f64,
        /// Kernel steps the run would then have taken.
        reached: f64,
    },
    /// The step would pass the stop time given to fmi2SetupExperiment.
    BeyondStopTime {
        /// Where the step would end, s.
        end: f64,
        /// The stop time, s.
        stop: f64,
    },
    /// A start or stop time that is not finite.
    InvalidTime {
        /// Which time.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// fmi2SetupExperiment with a stop time before the start time.
    StopBeforeStart {
        /// The start time.
        start: f64,
        /// The stop time.
        stop: f64,
    },
    /// The start time is so large that the kernel's instants cannot be told
    /// apart in floating point.
    StartTooLarge {
        /// The start time.
        start: f64,
        /// The time gap.
        tau: f64,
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
    /// An FMI 3 get or set call whose `nValues` is not the number of values
    /// its value references have.
    ValueCount {
        /// The FMI function.
        function: &'static str,
        /// `nValues` as given.
        given: usize,
        /// The number of values the value references have now.
        needed: usize,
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
            Self::NotReadable { name, reason } => write!(f, "{name} cannot be read: {reason}"),
            Self::InvalidParameter {
                name,
                value,
                allowed,
            } => write!(f, "{name} = {value} is invalid: allowed is {allowed}"),
            Self::Config(e) => write!(f, "{e}"),
            Self::CommunicationPoint {
                given,
                expected,
                tolerance,
            } => write!(
                f,
                "currentCommunicationPoint = {} is not the FMU's time {}: allowed is a \
                 difference of at most {}",
                short(*given),
                short(*expected),
                short(*tolerance)
            ),
            Self::StepSize { step } => write!(
                f,
                "communicationStepSize = {} is invalid: allowed is a finite step > 0",
                short(*step)
            ),
            Self::StepTooSmall { time, step } => write!(
                f,
                "communicationStepSize = {} is invalid at time {}: time + step == time in \
                 floating point, so the step would not advance time",
                short(*step),
                short(*time)
            ),
            Self::TooManySteps { end, needed, limit } => write!(
                f,
                "the step to time {} needs {} kernel steps: allowed is at most \
                 max_kernel_steps = {limit} per fmi2DoStep or fmi3DoStep (a parameter); take shorter \
                 communication steps or raise max_kernel_steps",
                short(*end),
                short(*needed)
            ),
            Self::BeyondMaxSteps { end, reached } => write!(
                f,
                "the step to time {} would take the run to {} kernel steps: allowed is at \
                 most MAX_STEPS = {} per run (the kernel's range of finite, resolved states)",
                short(*end),
                short(*reached),
                stopgo_kernel::MAX_STEPS
            ),
            Self::BeyondStopTime { end, stop } => write!(
                f,
                "the step would end at {}, beyond the stop time {} given to fmi2SetupExperiment \
                 or fmi3EnterInitializationMode",
                short(*end),
                short(*stop)
            ),
            Self::InvalidTime { what, value } => write!(
                f,
                "{what} = {} is invalid: allowed is a finite time",
                short(*value)
            ),
            Self::StopBeforeStart { start, stop } => write!(
                f,
                "stopTime = {} is before startTime = {}: allowed is stopTime >= startTime",
                short(*stop),
                short(*start)
            ),
            Self::StartTooLarge { start, tau } => write!(
                f,
                "startTime = {} is too large for time_gap = {}: the kernel's instants \
                 startTime + k time_gap cannot be resolved in floating point (allowed is \
                 |startTime| at most {} s: 4 * 2^-52 * |startTime| <= {:e} * time_gap)",
                short(*start),
                short(*tau),
                short(crate::instance::TIME_RESOLUTION * tau / (4.0 * f64::EPSILON)),
                crate::instance::TIME_RESOLUTION
            ),
            Self::State(e) => write!(f, "{e}"),
            Self::StateFormat(what) => write!(f, "not a valid stopgo FMU state: {what}"),
            Self::UnknownState => {
                f.write_str("the FMU state was not made by this instance or was already freed")
            }
            Self::BufferTooSmall { needed, given } => write!(
                f,
                "serialization buffer has {given} bytes: {needed} are needed \
                 (fmi2SerializedFMUstateSize, fmi3SerializedFMUStateSize)"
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
            Self::ValueCount {
                function,
                given,
                needed,
            } => write!(
                f,
                "{function}: nValues = {given} is invalid: the value references have {needed} \
                 values (an array has as many as the structural parameter vehicles)"
            ),
            Self::Unsupported { function, reason } => {
                write!(f, "{function} is not supported: {reason}")
            }
        }
    }
}

impl std::error::Error for FmuError {}

/// A float for a message, at most 24 characters (`5e-324`, not 330
/// digits): the kernel's [`Short`](stopgo_kernel::error::Short), one
/// definition for the FMU, the CLI and the kernel's own errors.
pub fn short(value: f64) -> String {
    stopgo_kernel::error::Short(value).to_string()
}

/// Longest echoed input in a message, in characters.
pub const ECHO_LIMIT: usize = stopgo_kernel::error::ECHO_LIMIT;

/// `text` for a message: cut after [`ECHO_LIMIT`] characters, saying how
/// long it was (the kernel's [`Echo`](stopgo_kernel::error::Echo)).
pub fn echo(text: &str) -> String {
    stopgo_kernel::error::Echo(text).to_string()
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_in_messages_are_short() {
        for v in [
            5e-324,
            f64::MAX,
            -f64::MAX,
            1.0 / 3.0,
            f64::NAN,
            f64::INFINITY,
            1e20,
            1e-300,
            0.1 + 0.2,
        ] {
            let s = short(v);
            assert!(s.len() <= 24, "{s}");
            if v.is_finite() {
                assert_eq!(s.parse::<f64>().unwrap().to_bits(), v.to_bits(), "{s}");
            }
        }
        assert_eq!(short(1.5), "1.5");
        assert_eq!(short(5e-324), "5e-324");
    }

    #[test]
    fn echoed_input_is_cut() {
        assert_eq!(echo("1, 2"), "1, 2");
        let long = "x".repeat(1 << 20);
        let e = echo(&long);
        assert!(e.len() < 240, "{}", e.len());
        assert!(e.ends_with("(1048576 characters in all)"), "{e}");
        // Cut on a character boundary.
        let wide = "é".repeat(300);
        assert!(echo(&wide).starts_with(&"é".repeat(200)));
    }
}
