//! What a simulation is: road, vehicles, model parameters and fleet mix.
//!
//! A [`Config`] is the validated input of [`Sim::new`](crate::Sim::new). The
//! host builds one from a scenario file, the FMU from its parameters; both
//! call [`Config::validate`] through `Sim::new`, so no front door can start a
//! simulation the other would refuse. Defaults are those of MODEL.md.

use crate::error::{ConfigError, Field};
use crate::math::{max, min};

/// Largest multi-anticipation depth the kernel accepts.
pub const MAX_ANTICIPATION_DEPTH: usize = 16;

/// Most steps one simulation may take: the range of the kernel's guarantees.
///
/// A validated configuration never produces a non-finite state, and its
/// positions keep sub-millimetre resolution, over the first `MAX_STEPS` steps:
///
/// - at the start every position lies in `[0, MAX_EXTENT]` (open road: the
///   leader at `vehicles * initial_spacing`; ring: below `ring_length`);
/// - a follower's speed is clamped to `[0, free_flow_speed]` and the leader's
///   to `[0, MAX_SPEED]`, so one step moves any vehicle at most
///   `MAX_SPEED * MAX_TIME_GAP = 1e4` m forward and never backward;
/// - after `k <= MAX_STEPS` steps every position lies in `[0, MAX_POSITION]`
///   with `MAX_POSITION = MAX_EXTENT + MAX_STEPS * MAX_SPEED * MAX_TIME_GAP`
///   (about 1.0e12 m, where one ulp is 2^-13 m = 0.12 mm), every spacing in
///   `[-MAX_POSITION, MAX_POSITION]`, every desired spacing (a mean of those)
///   too, so `V(s)` is finite (`time_gap >= MIN_TIME_GAP`), the noise term is
///   finite (`sigma <= MAX_SPEED`, and a ziggurat draw is below 14 in
///   magnitude), and the Welford accumulators of speeds in `[0, MAX_SPEED]`
///   are finite.
///
/// Beyond `MAX_STEPS` positions still stay finite (even 2^64 steps move a
/// vehicle less than 2e23 m), but lose resolution; the front doors stop there
/// (the host at its own, lower, step limit; the FMU refuses a step past it),
/// and a saved state with more steps is refused on decode.
pub const MAX_STEPS: u64 = 100_000_000;
/// Largest free-flow speed, leader speed and noise intensity, m/s.
pub const MAX_SPEED: f64 = 1000.0;
/// Smallest time gap `tau`, s.
pub const MIN_TIME_GAP: f64 = 1e-3;
/// Largest time gap `tau`, s.
pub const MAX_TIME_GAP: f64 = 10.0;
/// Largest initial extent of the road (open road: `vehicles *
/// initial_spacing`; ring: `ring_length`), and largest jam spacing, m.
pub const MAX_EXTENT: f64 = 1e9;
/// Bound on every position over the first [`MAX_STEPS`] steps, m.
pub const MAX_POSITION: f64 = MAX_EXTENT + MAX_STEPS as f64 * MAX_SPEED * MAX_TIME_GAP;

/// The seven vehicle kinds of MODEL.md section 3.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum VehicleKind {
    /// Human-driven: reacts to its own spacing, with perception noise.
    #[default]
    Hv = 0,
    /// Automated: own spacing, no noise.
    Av = 1,
    /// Multi-anticipation automated: mean of its own and its leaders' spacings.
    Mav = 2,
    /// Partially connected: mean spacing of the V2V group, with noise.
    Pcv = 3,
    /// Partially connected and automated.
    Pcav = 4,
    /// Fully connected: mean spacing of the whole road, with noise.
    Fcv = 5,
    /// Fully connected and automated.
    Fcav = 6,
}

impl VehicleKind {
    /// All kinds, in code order.
    pub const ALL: [Self; 7] = [
        Self::Hv,
        Self::Av,
        Self::Mav,
        Self::Pcv,
        Self::Pcav,
        Self::Fcv,
        Self::Fcav,
    ];

    /// The kind's short name (`"HV"`, `"MAV"`, ...).
    pub const fn name(self) -> &'static str {
        match self {
            Self::Hv => "HV",
            Self::Av => "AV",
            Self::Mav => "MAV",
            Self::Pcv => "PCV",
            Self::Pcav => "PCAV",
            Self::Fcv => "FCV",
            Self::Fcav => "FCAV",
        }
    }

    /// Parses a short name, case-insensitively.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|k| k.name().eq_ignore_ascii_case(name))
    }

    /// The kind with this code (`kind as u8`).
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Self::Hv),
            1 => Some(Self::Av),
            2 => Some(Self::Mav),
            3 => Some(Self::Pcv),
            4 => Some(Self::Pcav),
            5 => Some(Self::Fcv),
            6 => Some(Self::Fcav),
            _ => None,
        }
    }

    /// Whether the kind perceives with error (is not automated).
    pub const fn is_noisy(self) -> bool {
        matches!(self, Self::Hv | Self::Pcv | Self::Fcv)
    }

    /// Whether the kind belongs to the partially connected V2V group.
    pub const fn is_partially_connected(self) -> bool {
        matches!(self, Self::Pcv | Self::Pcav)
    }
}

/// How a partially connected group aggregates its members' spacings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum GroupAggregation {
    /// The mean spacing of the group (the paper's PCV/PCAV).
    #[default]
    Mean = 0,
    /// The minimum spacing of the group (the cautious variant).
    Min = 1,
}

/// Model parameters, the same for every vehicle (MODEL.md section 2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Free-flow speed `u0`, m/s.
    pub free_flow_speed: f64,
    /// Jam spacing `s_j`, m.
    pub jam_spacing: f64,
    /// Time gap `tau`, s. It is also the step: the model is not sub-stepped.
    pub time_gap: f64,
    /// Noise intensity `sigma` of the noisy kinds, m/s.
    pub sigma: f64,
    /// Whether the collision guard caps speeds (on by default).
    pub guard: bool,
    /// Guard distance `l_min`, m; also the overlap threshold.
    pub min_spacing: f64,
    /// Multi-anticipation depth `k` of MAVs (1 makes a MAV an AV).
    pub anticipation_depth: usize,
    /// How a partially connected group aggregates spacings.
    pub group_aggregation: GroupAggregation,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            free_flow_speed: 25.0,
            jam_spacing: 7.5,
            time_gap: 1.5,
            sigma: 0.25,
            guard: true,
            min_spacing: 5.0,
            anticipation_depth: 2,
            group_aggregation: GroupAggregation::Mean,
        }
    }
}

impl Params {
    /// Newell's equilibrium speed-spacing relation `V(s) = min(u0, (s - s_j) / tau)`.
    ///
    /// Not clamped below: a spacing under `s_j` gives a negative value, which
    /// the step clamps to 0 after the noise is added (MODEL.md section 2).
    #[inline]
    pub fn equilibrium_speed(&self, spacing: f64) -> f64 {
        min(
            (spacing - self.jam_spacing) / self.time_gap,
            self.free_flow_speed,
        )
    }

    /// The collision guard's speed cap for spacing `s`: `max(0, (s - l_min) / tau)`.
    #[inline]
    pub fn guard_speed(&self, spacing: f64) -> f64 {
        max((spacing - self.min_spacing) / self.time_gap, 0.0)
    }
}

/// The road.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Road {
    /// Open road behind an exogenous leader; followers start `initial_spacing` apart.
    Open {
        /// Initial spacing `s0`, m (default 22).
        initial_spacing: f64,
    },
    /// Ring road of this length, m.
    Ring {
        /// Ring length `L`, m.
        length: f64,
    },
}

impl Default for Road {
    fn default() -> Self {
        Self::Open {
            initial_spacing: 22.0,
        }
    }
}

/// Where the intelligent vehicles go (MODEL.md section 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Placement<'a> {
    /// Uniform without replacement among all eligible vehicles, from the
    /// placement stream of the run (the paper's method).
    #[default]
    Random,
    /// Evenly spread: the `j`-th of `k` at slot `floor((2j + 1) N / (2k))`.
    Even,
    /// One consecutive block, centred: slots `(N - k) / 2 ..` (integer division).
    Block,
    /// These vehicle indices (followers `1..=N` on the open road, vehicles
    /// `0..N` on the ring). The MPR is then ignored.
    Explicit(&'a [usize]),
}

/// The fleet mix: one intelligent kind at a market penetration rate.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Fleet<'a> {
    /// The intelligent kind (HV means an all-HV road).
    pub kind: VehicleKind,
    /// Market penetration rate `p` in `[0, 1]`: `round(p N)` vehicles are `kind`.
    pub mpr: f64,
    /// Where they go.
    pub placement: Placement<'a>,
}

impl Fleet<'_> {
    /// Number of intelligent vehicles among `vehicles`: `round(p N)`
    /// (half away from zero), or the explicit list's length.
    pub fn intelligent_count(&self, vehicles: usize) -> usize {
        match self.placement {
            Placement::Explicit(indices) => indices.len(),
            _ => libm::round(self.mpr * vehicles as f64) as usize,
        }
    }
}

/// A complete simulation configuration.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Config<'a> {
    /// Open road or ring.
    pub road: Road,
    /// Number of simulated vehicles: followers on the open road (the leader
    /// is extra), all vehicles on the ring. Default 100.
    pub vehicles: usize,
    /// Model parameters.
    pub params: Params,
    /// Fleet mix.
    pub fleet: Fleet<'a>,
    /// First step of the metric window: per-vehicle statistics cover the
    /// states at steps `warmup_steps, warmup_steps + 1, ...`.
    pub warmup_steps: u64,
}

impl Config<'_> {
    /// The MODEL.md defaults on the open road with `vehicles` followers.
    pub fn open_road(vehicles: usize) -> Self {
        Self {
            vehicles,
            ..Self::default()
        }
    }

    /// The MODEL.md defaults on a ring of `length` m with `vehicles` vehicles.
    pub fn ring(length: f64, vehicles: usize) -> Self {
        Self {
            road: Road::Ring { length },
            vehicles,
            ..Self::default()
        }
    }

    /// The uniform initial spacing: `s0` on the open road, `L / N` on the ring.
    pub fn initial_spacing(&self) -> f64 {
        match self.road {
            Road::Open { initial_spacing } => initial_spacing,
            Road::Ring { length } => length / self.vehicles as f64,
        }
    }

    /// Checks every field against what the model and a kernel of `capacity`
    /// vehicles allow. `Sim::new` calls it; front doors may call it earlier.
    pub fn validate(&self, capacity: usize) -> Result<(), ConfigError> {
        let p = &self.params;
        // The upper bounds keep every state finite over MAX_STEPS steps (see
        // the comment on MAX_STEPS).
        let bounded = ConfigError::check_bounds;
        bounded(
            Field::FreeFlowSpeed,
            p.free_flow_speed,
            (0.0, true),
            MAX_SPEED,
            "",
        )?;
        bounded(
            Field::JamSpacing,
            p.jam_spacing,
            (0.0, true),
            MAX_EXTENT,
            "",
        )?;
        bounded(
            Field::TimeGap,
            p.time_gap,
            (MIN_TIME_GAP, false),
            MAX_TIME_GAP,
            "",
        )?;
        bounded(Field::Sigma, p.sigma, (0.0, false), MAX_SPEED, "")?;
        bounded(
            Field::MinSpacing,
            p.min_spacing,
            (0.0, true),
            MAX_EXTENT,
            "",
        )?;
        if self.vehicles == 0 || self.vehicles > capacity {
            return Err(ConfigError::CountOutOfRange {
                field: Field::Vehicles,
                value: self.vehicles,
                min: 1,
                max: capacity,
            });
        }
        let max_depth = match self.road {
            // On the ring a depth beyond N would count a spacing twice.
            Road::Ring { .. } => MAX_ANTICIPATION_DEPTH.min(self.vehicles),
            Road::Open { .. } => MAX_ANTICIPATION_DEPTH,
        };
        if p.anticipation_depth == 0 || p.anticipation_depth > max_depth {
            return Err(ConfigError::CountOutOfRange {
                field: Field::AnticipationDepth,
                value: p.anticipation_depth,
                min: 1,
                max: max_depth,
            });
        }
        match self.road {
            Road::Open { initial_spacing } => {
                bounded(
                    Field::InitialSpacing,
                    initial_spacing,
                    (p.min_spacing, false),
                    MAX_EXTENT / self.vehicles as f64,
                    "min_spacing to MAX_EXTENT / vehicles",
                )?;
            }
            Road::Ring { length } => {
                bounded(Field::RingLength, length, (0.0, true), MAX_EXTENT, "")?;
                if length / (self.vehicles as f64) < p.min_spacing {
                    return Err(ConfigError::RingTooShort {
                        length,
                        vehicles: self.vehicles,
                        min_spacing: p.min_spacing,
                    });
                }
            }
        }
        if !(self.fleet.mpr >= 0.0 && self.fleet.mpr <= 1.0) {
            return Err(ConfigError::OutOfRange {
                field: Field::Mpr,
                value: self.fleet.mpr,
                allowed: "0 to 1",
            });
        }
        if self.warmup_steps > MAX_STEPS {
            return Err(ConfigError::CountOutOfRange {
                field: Field::WarmupSteps,
                value: usize::try_from(self.warmup_steps).unwrap_or(usize::MAX),
                min: 0,
                max: MAX_STEPS as usize,
            });
        }
        if let Placement::Explicit(indices) = self.fleet.placement {
            crate::placement::check_explicit(indices, self.road, self.vehicles)?;
        }
        Ok(())
    }
}

/// Checks an exogenous leader speed: not negative (leaders never move
/// backwards, which the collision guard relies on) and at most
/// [`MAX_SPEED`] (which bounds positions, see [`MAX_STEPS`]).
pub fn check_leader_speed(speed: f64) -> Result<(), ConfigError> {
    ConfigError::check_bounds(Field::LeaderSpeed, speed, (0.0, false), MAX_SPEED, "")
}
