//! What a simulation is: road, vehicles, model parameters and fleet mix.
//!
//! A [`Config`] is the validated input of [`Sim::new`](crate::Sim::new). The
//! host builds one from a scenario file, the FMU from its parameters; both
//! call [`Config::validate`] through `Sim::new`, so no front door can start a
//! simulation the other would refuse. Defaults are those of docs/model.md.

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

/// Largest number of `(speed, sigma)` points a [`Sigma`] table holds.
pub const MAX_SIGMA_POINTS: usize = 16;

/// How the collision guard keeps vehicles apart (see [`crate::guard`]).
///
/// In scenario files and FMU parameters the old boolean stays accepted:
/// [`from_bool`](Self::from_bool) maps `true` to `Exact` and `false` to `Off`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum GuardMode {
    /// The least intervention that keeps every new spacing at or above
    /// `l_min`, using the leader's final new speed (the default).
    #[default]
    Exact = 0,
    /// `v <= max(0, (s - l_min) / tau)`: never past the point `l_min` behind
    /// where the leader *was*; safe without the leader's new speed, but it
    /// also caps vehicles that are merely catching up.
    Conservative = 1,
    /// The literal formulas; overlaps are detected and counted.
    Off = 2,
}

impl GuardMode {
    /// All modes, in code order.
    pub const ALL: [Self; 3] = [Self::Exact, Self::Conservative, Self::Off];

    /// The mode's name in scenario files: `"exact"`, `"conservative"`, `"off"`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Exact => "exact",
            Self::Conservative => "conservative",
            Self::Off => "off",
        }
    }

    /// Parses a name, case-insensitively.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(name))
    }

    /// The mode's code (`mode as u8`), as saved states and FMU enumerations use it.
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The mode with this code.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Self::Exact),
            1 => Some(Self::Conservative),
            2 => Some(Self::Off),
            _ => None,
        }
    }

    /// The mode meant by the old boolean `guard`: `true` is `Exact`, `false` is `Off`.
    pub const fn from_bool(on: bool) -> Self {
        if on { Self::Exact } else { Self::Off }
    }
}

/// Noise intensity `sigma(v)` of the noisy kinds, m/s: a table of
/// `(speed m/s, sigma m/s)` points, linearly interpolated at the vehicle's
/// speed at `t` and held constant beyond the first and last points. One
/// point is a constant `sigma` (the paper's assumption and the default).
///
/// [`Sigma::table`] refuses only an empty or oversized table; whether the
/// points make sense (speeds finite and strictly increasing, sigmas finite
/// and `>= 0`) is checked by [`Config::validate`], so that the error names
/// the offending point the same way for every front door. Unused slots are
/// always `(0, 0)`, so the derived equality compares tables by their points.
#[derive(Clone, Copy, PartialEq)]
pub struct Sigma {
    points: [(f64, f64); MAX_SIGMA_POINTS],
    len: u8,
}

impl Sigma {
    /// A constant noise intensity (a one-point table at speed 0).
    pub const fn constant(sigma: f64) -> Self {
        let mut points = [(0.0, 0.0); MAX_SIGMA_POINTS];
        points[0] = (0.0, sigma);
        Self { points, len: 1 }
    }

    /// A table of `(speed, sigma)` points; 1 to [`MAX_SIGMA_POINTS`] of them.
    pub fn table(points: &[(f64, f64)]) -> Result<Self, ConfigError> {
        if points.is_empty() || points.len() > MAX_SIGMA_POINTS {
            return Err(ConfigError::CountOutOfRange {
                field: Field::Sigma,
                value: points.len(),
                min: 1,
                max: MAX_SIGMA_POINTS,
            });
        }
        let mut table = [(0.0, 0.0); MAX_SIGMA_POINTS];
        table[..points.len()].copy_from_slice(points);
        Ok(Self {
            points: table,
            len: points.len() as u8,
        })
    }

    /// The `(speed, sigma)` points, by increasing speed once validated.
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points[..usize::from(self.len)]
    }

    /// The value of a one-point table (a constant sigma), else `None`.
    pub fn constant_value(&self) -> Option<f64> {
        if self.len == 1 {
            Some(self.points[0].1)
        } else {
            None
        }
    }

    /// `sigma` at `speed`: linear between neighbouring points, the first or
    /// last point's value outside their range. Exact at every point: there
    /// the interpolation adds `0 * slope` to the point's own sigma.
    pub fn at(&self, speed: f64) -> f64 {
        let points = self.points();
        let (first, last) = (points[0], points[points.len() - 1]);
        // A NaN speed (only a corrupt state, which decode's checks refuse,
        // can hold one) takes the first point rather than a table index.
        if speed.is_nan() || speed <= first.0 {
            return first.1;
        }
        if speed >= last.0 {
            return last.1;
        }
        // first.0 < speed < last.0, so some segment holds it (at most 15
        // comparisons: a linear scan beats a search at this size).
        let mut i = 1;
        while points[i].0 <= speed {
            i += 1;
        }
        let (lo, hi) = (points[i - 1], points[i]);
        lo.1 + (speed - lo.0) * ((hi.1 - lo.1) / (hi.0 - lo.0))
    }

    /// Checks the points: speeds finite and strictly increasing, sigmas
    /// finite and `>= 0`, and a finite slope between neighbours (so that
    /// [`at`](Self::at) is finite at every speed: `(speed - lo) * slope`
    /// stays within the segment's sigma range); the error names the first
    /// offending point.
    fn validate(&self) -> Result<(), ConfigError> {
        let mut previous = (f64::NEG_INFINITY, 0.0);
        for (index, &(speed, sigma)) in self.points().iter().enumerate() {
            let problem = if !speed.is_finite() {
                Some("speed is not finite")
            } else if index > 0 && speed <= previous.0 {
                Some("speeds must be strictly increasing")
            } else if !(sigma.is_finite() && (0.0..=MAX_SPEED).contains(&sigma)) {
                Some("sigma must be finite, >= 0 and <= MAX_SPEED = 1000")
            } else if index > 0 && !((sigma - previous.1) / (speed - previous.0)).is_finite() {
                Some("the slope from the previous point must be finite (speeds too close)")
            } else {
                None
            };
            if let Some(problem) = problem {
                return Err(ConfigError::BadSigmaPoint {
                    index,
                    points: self.points().len(),
                    speed,
                    sigma,
                    problem,
                });
            }
            previous = (speed, sigma);
        }
        Ok(())
    }
}

impl core::fmt::Debug for Sigma {
    /// The points only, not the unused slots.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_tuple("Sigma").field(&self.points()).finish()
    }
}

impl Default for Sigma {
    fn default() -> Self {
        Self::constant(0.25)
    }
}

/// The seven vehicle kinds of docs/model.md §3.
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

/// Model parameters, the same for every vehicle (docs/model.md §2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Free-flow speed `u0`, m/s.
    pub free_flow_speed: f64,
    /// Jam spacing `s_j`, m.
    pub jam_spacing: f64,
    /// Time gap `tau`, s. It is also the step: the model is not sub-stepped.
    pub time_gap: f64,
    /// Noise intensity `sigma(v)` of the noisy kinds, m/s (default the constant 0.25).
    pub sigma: Sigma,
    /// How the collision guard acts (default [`GuardMode::Exact`]).
    pub guard: GuardMode,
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
            sigma: Sigma::default(),
            guard: GuardMode::Exact,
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
    /// the step clamps to 0 after the noise is added (docs/model.md §2).
    #[inline]
    pub fn equilibrium_speed(&self, spacing: f64) -> f64 {
        min(
            (spacing - self.jam_spacing) / self.time_gap,
            self.free_flow_speed,
        )
    }

    /// The conservative guard's speed cap for spacing `s`:
    /// `max(0, (s - l_min) / tau)`, safe even if the leader stops.
    #[inline]
    pub fn guard_speed(&self, spacing: f64) -> f64 {
        max((spacing - self.min_spacing) / self.time_gap, 0.0)
    }

    /// The exact guard's speed cap for spacing `s` behind a leader whose new
    /// speed is `leader_speed`: `max(0, (s - l_min) / tau + v_leader)`, the
    /// fastest a vehicle may go and still end `l_min` behind its leader.
    #[inline]
    pub fn exact_guard_speed(&self, spacing: f64, leader_speed: f64) -> f64 {
        max(
            (spacing - self.min_spacing) / self.time_gap + leader_speed,
            0.0,
        )
    }

    /// Newell's wave speed `-s_j / tau`, m/s: in congestion every
    /// disturbance moves back one vehicle and `s_j` metres per `tau`.
    pub fn newell_wave_speed(&self) -> f64 {
        -self.jam_spacing / self.time_gap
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

/// Where the intelligent vehicles go (docs/model.md §6).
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
    /// The docs/model.md defaults on the open road with `vehicles` followers.
    pub fn open_road(vehicles: usize) -> Self {
        Self {
            vehicles,
            ..Self::default()
        }
    }

    /// The docs/model.md defaults on a ring of `length` m with `vehicles` vehicles.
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
        // A constant keeps the message of a scalar field; its one point's
        // speed must still be finite (a NaN there sent Sigma::at past the
        // table's end: found by fuzzing decode).
        if let Some(sigma) = p.sigma.constant_value() {
            bounded(Field::Sigma, sigma, (0.0, false), MAX_SPEED, "")?;
        }
        p.sigma.validate()?;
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
