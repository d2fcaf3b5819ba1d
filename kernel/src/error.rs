//! Errors of the kernel: small `Copy` values that name the offending field.
//!
//! Validation happens once, before a [`Sim`](crate::Sim) exists, so a bad
//! configuration never half-runs. The host maps these to exit code 2 and the
//! FMU to `fmi2Error`; both print the [`Display`](core::fmt::Display) text,
//! which names the field (with the same key the scenario file and the FMU
//! variable use), the value and what is allowed.

use core::fmt;

/// A configuration field, named as in scenario files and FMU variables.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Field {
    /// Number of simulated vehicles (followers on the open road).
    Vehicles,
    /// Ring length `L` in m.
    RingLength,
    /// Initial spacing `s0` of the open road in m.
    InitialSpacing,
    /// Free-flow speed `u0` in m/s.
    FreeFlowSpeed,
    /// Jam spacing `s_j` in m.
    JamSpacing,
    /// Time gap `tau` in s (also the step).
    TimeGap,
    /// Noise intensity `sigma` in m/s.
    Sigma,
    /// Collision-guard distance `l_min` in m.
    MinSpacing,
    /// Multi-anticipation depth `k`.
    AnticipationDepth,
    /// Market penetration rate `p`.
    Mpr,
    /// Explicit placement indices.
    Positions,
    /// Exogenous leader speed in m/s.
    LeaderSpeed,
}

impl Field {
    /// The key of this field in scenario files and FMU variable names.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Vehicles => "vehicles",
            Self::RingLength => "ring_length",
            Self::InitialSpacing => "initial_spacing",
            Self::FreeFlowSpeed => "free_flow_speed",
            Self::JamSpacing => "jam_spacing",
            Self::TimeGap => "time_gap",
            Self::Sigma => "sigma",
            Self::MinSpacing => "min_spacing",
            Self::AnticipationDepth => "anticipation_depth",
            Self::Mpr => "mpr",
            Self::Positions => "positions",
            Self::LeaderSpeed => "leader_speed",
        }
    }
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a configuration was refused.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum ConfigError {
    /// A real-valued field is non-finite or outside its range.
    OutOfRange {
        /// The field.
        field: Field,
        /// The value given.
        value: f64,
        /// What is allowed, in words (for example `"finite and > 0"`).
        allowed: &'static str,
    },
    /// An integer field is outside `min..=max`.
    CountOutOfRange {
        /// The field.
        field: Field,
        /// The value given.
        value: usize,
        /// Smallest allowed value.
        min: usize,
        /// Largest allowed value (for `vehicles`, the kernel's capacity).
        max: usize,
    },
    /// The ring cannot hold the vehicles at least `min_spacing` apart.
    RingTooShort {
        /// The ring length given, m.
        length: f64,
        /// Number of vehicles.
        vehicles: usize,
        /// The guard distance `l_min`, m.
        min_spacing: f64,
    },
    /// An explicit placement index names no vehicle that may be intelligent.
    PositionOutOfRange {
        /// The index given.
        index: usize,
        /// Smallest allowed index.
        min: usize,
        /// Largest allowed index.
        max: usize,
    },
    /// An explicit placement index is given twice.
    PositionRepeated {
        /// The repeated index.
        index: usize,
    },
    /// A point of a `sigma` table is invalid.
    BadSigmaPoint {
        /// Index of the point in the table, from 0.
        index: usize,
        /// Number of points in the table.
        points: usize,
        /// The point's speed, m/s.
        speed: f64,
        /// The point's sigma, m/s.
        sigma: f64,
        /// What is wrong, in words.
        problem: &'static str,
    },
    /// The field applies only to the open road.
    OpenRoadOnly {
        /// The field.
        field: Field,
    },
}

impl ConfigError {
    /// The field this error is about.
    pub const fn field(&self) -> Field {
        match *self {
            Self::OutOfRange { field, .. }
            | Self::CountOutOfRange { field, .. }
            | Self::OpenRoadOnly { field } => field,
            Self::RingTooShort { .. } => Field::RingLength,
            Self::BadSigmaPoint { .. } => Field::Sigma,
            Self::PositionOutOfRange { .. } | Self::PositionRepeated { .. } => Field::Positions,
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::OutOfRange {
                field,
                value,
                allowed,
            } => write!(f, "{field} = {value} is invalid: allowed is {allowed}"),
            Self::CountOutOfRange {
                field,
                value,
                min,
                max,
            } => write!(f, "{field} = {value} is invalid: allowed is {min} to {max}"),
            Self::RingTooShort {
                length,
                vehicles,
                min_spacing,
            } => write!(
                f,
                "ring_length = {length} is too short for {vehicles} vehicles: allowed is at least \
                 vehicles * min_spacing = {}",
                vehicles as f64 * min_spacing
            ),
            Self::PositionOutOfRange { index, min, max } => write!(
                f,
                "positions contains {index}: allowed are vehicle indices {min} to {max}"
            ),
            Self::PositionRepeated { index } => write!(
                f,
                "positions contains {index} twice: allowed is each index at most once"
            ),
            Self::BadSigmaPoint {
                index,
                points,
                speed,
                sigma,
                problem,
            } => write!(
                f,
                "sigma point {index} of {points} (speed {speed}, sigma {sigma}) is invalid: \
                 {problem}; allowed are 1 to {} points with finite, strictly increasing speeds \
                 and finite sigmas >= 0",
                crate::config::MAX_SIGMA_POINTS
            ),
            Self::OpenRoadOnly { field } => {
                write!(
                    f,
                    "{field} is invalid on the ring: allowed only on the open road"
                )
            }
        }
    }
}

impl core::error::Error for ConfigError {}

/// Why a saved state could not be restored (or written).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum StateError {
    /// The bytes do not start with the stopgo state magic.
    BadMagic,
    /// The format version is not the one this kernel writes.
    UnsupportedVersion {
        /// Version found in the bytes.
        found: u32,
    },
    /// The byte count does not match what the header announces, or the
    /// output buffer is too small.
    BadLength {
        /// Bytes expected.
        expected: usize,
        /// Bytes found or available.
        found: usize,
    },
    /// The state holds more vehicles than this kernel's capacity.
    CapacityExceeded {
        /// Vehicles in the state.
        vehicles: usize,
        /// Capacity of this kernel instance.
        capacity: usize,
    },
    /// A field decoded to a value no valid simulation can hold.
    Corrupt {
        /// Which part of the state.
        what: &'static str,
    },
}

impl fmt::Display for StateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::BadMagic => f.write_str("not a stopgo state: bad magic bytes"),
            Self::UnsupportedVersion { found } => write!(
                f,
                "stopgo state version {found} is not supported: allowed is {}",
                crate::state::STATE_VERSION
            ),
            Self::BadLength { expected, found } => {
                write!(f, "stopgo state has {found} bytes: expected {expected}")
            }
            Self::CapacityExceeded { vehicles, capacity } => write!(
                f,
                "stopgo state holds {vehicles} vehicles: allowed is at most {capacity}"
            ),
            Self::Corrupt { what } => write!(f, "stopgo state is corrupt: invalid {what}"),
        }
    }
}

impl core::error::Error for StateError {}
