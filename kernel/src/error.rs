//! Errors of the kernel: small `Copy` values that name the offending field.
//!
//! Validation happens once, before a [`Sim`](crate::Sim) exists, so a bad
//! configuration never half-runs. The host maps these to exit code 2 and the
//! FMU to `fmi2Error`; both print the [`Display`](core::fmt::Display) text,
//! which names the field (with the same key the scenario file and the FMU
//! variable use), the value and what is allowed.

use core::fmt;

/// A float in short form for messages: the shortest round-trip digits,
/// written plainly (`25`, `0.001`, `1.5`) or in exponent form (`1e308`,
/// `2e8`, `5e-324`), whichever is shorter, plain up to 6 characters. No
/// value prints longer than 24 characters (not 309 digits for `1e308`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Short(pub f64);

/// Longest echo of user input in a message, in characters.
pub const ECHO_LIMIT: usize = 200;

/// User input for a message: cut after [`ECHO_LIMIT`] characters, with a
/// note of its full length (a 100 MB source line is never echoed whole).
/// The host and the FMU echo input through this one adapter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Echo<'a>(pub &'a str);

impl fmt::Display for Echo<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0.char_indices().nth(ECHO_LIMIT) {
            None => f.write_str(self.0),
            Some((at, _)) => write!(
                f,
                "{}... ({} characters in all)",
                &self.0[..at],
                self.0.chars().count()
            ),
        }
    }
}

/// Counts the bytes a formatting would write, without storing them.
struct Count(usize);

impl fmt::Write for Count {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.0 += s.len();
        Ok(())
    }
}

impl fmt::Display for Short {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use fmt::Write as _;
        let v = self.0;
        let (mut plain, mut exponent) = (Count(0), Count(0));
        write!(plain, "{v}")?;
        write!(exponent, "{v:e}")?;
        if plain.0 <= 6 || plain.0 <= exponent.0 {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}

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
    /// First step of the metric window (the host's `warmup` in steps).
    WarmupSteps,
    /// Number of runs in one lock-step group ([`Lanes`](crate::Lanes)).
    Runs,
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
            Self::WarmupSteps => "warmup_steps",
            Self::Runs => "runs",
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
    /// A real-valued field is NaN or outside its bounds.
    OutOfBounds {
        /// The field.
        field: Field,
        /// The value given.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Whether `min` itself is excluded.
        min_excluded: bool,
        /// Largest allowed value.
        max: f64,
        /// Where the bounds come from, in words, or `""` when they are the
        /// field's own (for example `"min_spacing to MAX_EXTENT / vehicles"`).
        from: &'static str,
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
            | Self::OutOfBounds { field, .. }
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
            } => write!(
                f,
                "{field} = {} is invalid: allowed is {allowed}",
                Short(value)
            ),
            Self::OutOfBounds {
                field,
                value,
                min,
                min_excluded,
                max,
                from,
            } => {
                write!(f, "{field} = {} is invalid: allowed is ", Short(value))?;
                if min_excluded {
                    write!(f, "> {} and <= {}", Short(min), Short(max))?;
                } else {
                    write!(f, "{} to {}", Short(min), Short(max))?;
                }
                if !from.is_empty() {
                    write!(f, " ({from})")?;
                }
                Ok(())
            }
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
                "ring_length = {} is too short for {vehicles} vehicles: allowed is at least \
                 vehicles * min_spacing = {}",
                Short(length),
                Short(vehicles as f64 * min_spacing)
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
                "sigma point {index} of {points} (speed {}, sigma {}) is invalid: \
                 {problem}; allowed are 1 to {} points with finite, strictly increasing speeds \
                 and sigmas 0 to {}, with a finite slope between neighbours",
                Short(speed),
                Short(sigma),
                crate::config::MAX_SIGMA_POINTS,
                Short(crate::config::MAX_SPEED),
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

impl ConfigError {
    /// `value` within `[min, max]` (or `(min, max]` when `min.1` is true;
    /// NaN is never within), or the [`OutOfBounds`](Self::OutOfBounds) error.
    pub(crate) fn check_bounds(
        field: Field,
        value: f64,
        min: (f64, bool),
        max: f64,
        from: &'static str,
    ) -> Result<(), Self> {
        let (low, excluded) = min;
        let above = if excluded { value > low } else { value >= low };
        if above && value <= max {
            Ok(())
        } else {
            Err(Self::OutOfBounds {
                field,
                value,
                min: low,
                min_excluded: excluded,
                max,
                from,
            })
        }
    }
}

impl core::error::Error for ConfigError {}

/// Why a saved state could not be restored (or written).
#[derive(Clone, Copy, Debug, PartialEq)]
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
    /// The CRC-32 stored in the state is not the one of its bytes.
    Checksum {
        /// CRC-32 stored in the state.
        stored: u32,
        /// CRC-32 of the bytes it covers.
        computed: u32,
    },
    /// The saved parameters are not a valid configuration.
    Parameter(ConfigError),
    /// A field holds a value no simulation of these parameters can reach.
    Invalid {
        /// The field, as named in the format description of
        /// [`state`](crate::state).
        field: &'static str,
        /// What is allowed, in words.
        allowed: &'static str,
    },
}

impl StateError {
    /// The name of the field this error is about, if it is about one.
    pub fn field(&self) -> Option<&'static str> {
        match *self {
            Self::Parameter(e) => Some(e.field().name()),
            Self::Invalid { field, .. } => Some(field),
            _ => None,
        }
    }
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
            Self::Checksum { stored, computed } => write!(
                f,
                "stopgo state is corrupt: its CRC-32 is {stored:08x} but its bytes give \
                 {computed:08x}"
            ),
            Self::Parameter(e) => write!(f, "stopgo state holds an invalid parameter: {e}"),
            Self::Invalid { field, allowed } => write!(
                f,
                "stopgo state is corrupt: {field} is invalid: allowed is {allowed}"
            ),
        }
    }
}

impl core::error::Error for StateError {}
