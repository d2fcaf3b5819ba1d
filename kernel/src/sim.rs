//! The simulation: state, the synchronous Newell step, and its observables.
//!
//! A [`Sim`] holds a fixed-capacity vehicle array and steps it by exactly one
//! time gap `tau` per call (docs/model.md §2). The host's batches and the
//! FMU's `fmi2DoStep` both call [`Sim::step`]; neither has model logic of its
//! own. Vehicles live in *slots*: slot `i` is follower `i + 1` on the open
//! road (the exogenous leader is kept apart) and vehicle `i` on the ring.

use crate::config::{
    Config, GroupAggregation, GuardMode, Params, Road, VehicleKind, check_leader_speed,
};
use crate::error::ConfigError;
use crate::guard::{is_safe_alone, resolve_exact};
use crate::math::{max, min};
use crate::metrics::Metrics;
use crate::noise::{Stream, standard_normal, stream_rng};
use crate::placement::place;
use crate::wave::FrontThresholds;
use heapless::Vec;
use rand_xoshiro::Xoshiro256PlusPlus;

/// How far below `min_spacing` a spacing must fall to count as an overlap, m.
///
/// With a guard on, a capped vehicle ends exactly `min_spacing` behind its
/// leader (where it was, or where it is, for the exact guard), up to the
/// rounding of `x + tau * ((s - l) / tau + v)`, which can be a few ulps short
/// (an ulp of a position below 4e6 m is at most 4.7e-10 m). One nanometre separates that rounding from
/// a real overlap by many orders of magnitude.
pub const OVERLAP_TOLERANCE: f64 = 1e-9;

/// A running simulation of at most `CAP` vehicles (plus the open road's leader).
///
/// All of it is plain data: `Clone` copies a complete snapshot (the FMU's
/// `fmi2GetFMUstate`), and [`Sim::encode`](Sim::encode) /
/// [`Sim::decode`](Sim::decode) turn it into bytes and back exactly.
#[derive(Clone, Debug, PartialEq)]
pub struct Sim<const CAP: usize> {
    pub(crate) params: Params,
    pub(crate) road: Road,
    pub(crate) warmup_steps: u64,
    pub(crate) kinds: Vec<VehicleKind, CAP>,
    pub(crate) position: Vec<f64, CAP>,
    pub(crate) speed: Vec<f64, CAP>,
    /// Spacings of the current state, kept in step with `position`.
    pub(crate) spacing: Vec<f64, CAP>,
    pub(crate) leader_position: f64,
    pub(crate) leader_speed: f64,
    /// Aggregate spacing of the partially connected group in the current state.
    pub(crate) group_spacing: f64,
    /// Mean spacing `s_bar` of the whole road in the current state.
    pub(crate) mean_spacing: f64,
    pub(crate) steps: u64,
    pub(crate) noise: Xoshiro256PlusPlus,
    pub(crate) metrics: Metrics<CAP>,
    /// Noise amplitude of each slot in the current state: `sigma(v)` for
    /// noisy kinds, 0 otherwise. It follows from the kinds and `sigma`, and
    /// for a `sigma` table also from the current speeds (refreshed with them).
    pub(crate) noise_scale: Vec<f64, CAP>,
    /// Slots whose desired spacing is not their own: MAV, PC*, FC* (fixed).
    pub(crate) coupled: Vec<usize, CAP>,
    /// Number of partially connected vehicles (fixed).
    pub(crate) group_size: usize,
    /// Per-step work space (not state).
    pub(crate) scratch: Scratch<CAP>,
}

/// Work space of one step: this step's normal draws, desired spacings and
/// the speeds at its start (for the braking fronts).
///
/// Its contents are overwritten before they are read in every step, so it
/// is not part of the state: it is not saved, and it never makes two
/// simulations unequal.
#[derive(Clone)]
pub(crate) struct Scratch<const CAP: usize> {
    draws: Vec<f64, CAP>,
    /// Also `decode`'s place to keep the saved spacings while it checks them.
    pub(crate) desired: Vec<f64, CAP>,
    before: Vec<f64, CAP>,
}

impl<const CAP: usize> Scratch<CAP> {
    pub(crate) const fn new() -> Self {
        Self {
            draws: Vec::new(),
            desired: Vec::new(),
            before: Vec::new(),
        }
    }

    fn reset(&mut self, vehicles: usize) {
        // vehicles <= CAP was validated, so these cannot fail.
        self.draws.clear();
        let _ = self.draws.resize(vehicles, 0.0);
        self.desired.clear();
        let _ = self.desired.resize(vehicles, 0.0);
        self.before.clear();
        let _ = self.before.resize(vehicles, 0.0);
    }
}

impl<const CAP: usize> PartialEq for Scratch<CAP> {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl<const CAP: usize> core::fmt::Debug for Scratch<CAP> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("Scratch")
    }
}

impl<const CAP: usize> Sim<CAP> {
    /// The capacity of this kernel instance, in vehicles.
    pub const CAPACITY: usize = CAP;

    /// Validates `config` and builds run `run_index` of the batch with master
    /// `seed`: placement from the run's placement stream, then the uniform
    /// initial state of docs/model.md §5.
    pub fn new(config: &Config<'_>, seed: u64, run_index: u64) -> Result<Self, ConfigError> {
        config.validate(CAP)?;
        let mut sim = Self::empty();
        sim.start(config, seed, run_index);
        Ok(sim)
    }

    /// Like [`new`](Self::new), but in place: re-initialises this simulation
    /// as run `run_index` of `config` without building a second one, so a
    /// Monte Carlo worker (or an FMU's `fmi2Reset`) reuses one allocation of
    /// a large-capacity `Sim`. On error `self` is left as it was.
    pub fn reset(
        &mut self,
        config: &Config<'_>,
        seed: u64,
        run_index: u64,
    ) -> Result<(), ConfigError> {
        config.validate(CAP)?;
        self.start(config, seed, run_index);
        Ok(())
    }

    /// A simulation of no vehicles: storage for `new`, `reset` and `decode`
    /// to fill in place, never handed out (the step needs at least one vehicle).
    pub(crate) fn empty() -> Self {
        Self {
            params: Params::default(),
            road: Road::default(),
            warmup_steps: 0,
            kinds: Vec::new(),
            position: Vec::new(),
            speed: Vec::new(),
            spacing: Vec::new(),
            leader_position: 0.0,
            leader_speed: 0.0,
            group_spacing: 0.0,
            mean_spacing: 0.0,
            steps: 0,
            noise: stream_rng(0, 0, Stream::Noise),
            metrics: Metrics::new(),
            noise_scale: Vec::new(),
            coupled: Vec::new(),
            group_size: 0,
            scratch: Scratch::new(),
        }
    }

    /// Fills `self` with the initial state of a validated configuration.
    fn start(&mut self, config: &Config<'_>, seed: u64, run_index: u64) {
        let n = config.vehicles;
        let spacing0 = config.initial_spacing();
        let speed0 = max(config.params.equilibrium_speed(spacing0), 0.0);
        self.params = config.params;
        self.road = config.road;
        self.warmup_steps = config.warmup_steps;
        // validate() checked n <= CAP, so none of these resizes can fail.
        self.kinds.clear();
        let _ = self.kinds.resize(n, VehicleKind::Hv);
        self.speed.clear();
        let _ = self.speed.resize(n, speed0);
        self.spacing.clear();
        let _ = self.spacing.resize(n, spacing0);
        self.position.clear();
        for i in 0..n {
            let _ = self.position.push((n - 1 - i) as f64 * spacing0);
        }
        let mut placement_rng = stream_rng(seed, run_index, Stream::Placement);
        place(
            &mut self.kinds,
            &config.fleet,
            config.road,
            &mut placement_rng,
        );
        self.leader_position = n as f64 * spacing0;
        self.leader_speed = speed0;
        self.group_spacing = spacing0;
        self.mean_spacing = spacing0;
        self.steps = 0;
        self.noise = stream_rng(seed, run_index, Stream::Noise);
        self.metrics
            .reset(&self.speed, &FrontThresholds::new(&self.params));
        self.derive();
        self.observe();
    }

    /// Recomputes the per-slot facts that follow from the kinds, parameters
    /// and speeds: noise amplitudes, coupled slots, the partial group's size,
    /// and the scratch space.
    pub(crate) fn derive(&mut self) {
        self.noise_scale.clear();
        self.coupled.clear();
        self.group_size = 0;
        // kinds.len() <= CAP, so the pushes cannot fail.
        for (slot, &kind) in self.kinds.iter().enumerate() {
            let scale = if kind.is_noisy() {
                self.params.sigma.at(self.speed[slot])
            } else {
                0.0
            };
            let _ = self.noise_scale.push(scale);
            if !matches!(kind, VehicleKind::Hv | VehicleKind::Av) {
                let _ = self.coupled.push(slot);
            }
            self.group_size += usize::from(kind.is_partially_connected());
        }
        self.scratch.reset(self.kinds.len());
    }

    /// Sets the open-road leader's speed for the following steps.
    pub fn set_leader_speed(&mut self, speed: f64) -> Result<(), ConfigError> {
        self.leader_speed = checked_leader_speed(self.road, speed)?;
        Ok(())
    }

    /// Advances every vehicle from `t` to `t + tau`, synchronously: all
    /// desired spacings come from the state at `t` (docs/model.md §2).
    ///
    /// Draws exactly one standard normal per vehicle, in slot order, whether
    /// or not the vehicle is noisy. O(N + k N_MAV) per step for any mix.
    ///
    /// Passes: the draws (serial, through the generator), the desired
    /// spacings (own spacing, overwritten for the coupled slots), then a
    /// branch-free update over equal-length slices, which the compiler
    /// vectorises (the exact guard adds a serial pass only on
    /// steps where some vehicle needs its leader's new speed), and the
    /// braking fronts of the wave-speed estimator. A noiseless slot adds
    /// `0 * xi`, which leaves `V` bit for bit as it is (`V` is never -0), so
    /// this is docs/model.md §2's formula exactly.
    pub fn step(&mut self) {
        let p = self.params;
        let ring_length = match self.road {
            Road::Ring { length } => Some(length),
            Road::Open { .. } => None,
        };
        let ring = ring_length.is_some();
        let n = self.position.len();
        let spacing = &self.spacing[..n];
        let draws = &mut self.scratch.draws[..n];
        // On a local copy, so that the generator's state stays in registers.
        let mut noise = self.noise.clone();
        for xi in draws.iter_mut() {
            *xi = standard_normal(&mut noise);
        }
        self.noise = noise;
        let desired = &mut self.scratch.desired[..n];
        desired.copy_from_slice(spacing);
        for &slot in &self.coupled {
            desired[slot] = desired_spacing(
                &p,
                self.kinds[slot],
                slot,
                n,
                ring,
                |i| spacing[i],
                self.group_spacing,
                self.mean_spacing,
            );
        }
        let before = &mut self.scratch.before[..n];
        before.copy_from_slice(&self.speed[..n]);
        let counts = update(
            &p,
            desired,
            spacing,
            &self.noise_scale[..n],
            draws,
            &mut self.speed[..n],
            &mut self.position[..n],
            if ring { None } else { Some(self.leader_speed) },
        );
        if !ring {
            self.leader_position += p.time_gap * self.leader_speed;
        }
        self.steps += 1;
        let m = &mut self.metrics;
        m.guard_activations += counts.guard_activations;
        m.guard_fallbacks += counts.guard_fallbacks;
        m.stopped_vehicle_steps += counts.stopped;
        m.vehicle_steps += n as u64;
        m.record_fronts(
            &p,
            &self.scratch.before[..n],
            &self.speed[..n],
            &self.position[..n],
            self.steps,
            ring_length,
        );
        self.observe();
    }

    /// Steps `count` times.
    pub fn run(&mut self, count: u64) {
        for _ in 0..count {
            self.step();
        }
    }

    /// Brings spacings and group aggregates up to date with the positions,
    /// and records the new state in the metrics.
    pub(crate) fn observe(&mut self) {
        self.refresh();
        if self.params.sigma.constant_value().is_none() {
            // sigma(v) at the new speeds, for the next step's draws.
            let sigma = &self.params.sigma;
            let slots = self.kinds.iter().zip(self.speed.iter());
            for (scale, (kind, &v)) in self.noise_scale.iter_mut().zip(slots) {
                *scale = if kind.is_noisy() { sigma.at(v) } else { 0.0 };
            }
        }
        let mut min_spacing = self.metrics.min_spacing;
        let mut overlaps = 0u64;
        let overlap_below = self.params.min_spacing - OVERLAP_TOLERANCE;
        for &s in self.spacing.iter() {
            min_spacing = min(s, min_spacing);
            overlaps += u64::from(s < overlap_below);
        }
        self.metrics.min_spacing = min_spacing;
        self.metrics.overlaps += overlaps;
        if self.steps >= self.warmup_steps {
            self.metrics.record_speeds(&self.speed);
        }
    }

    /// Brings spacings and group aggregates up to date with the positions
    /// (the part of [`observe`](Self::observe) that is a function of the
    /// state; `decode` checks a saved state against it).
    pub(crate) fn refresh(&mut self) {
        let p = &self.params;
        let n = self.position.len();
        let ahead = match self.road {
            Road::Open { .. } => self.leader_position,
            Road::Ring { length } => self.position[n - 1] + length,
        };
        let x = &self.position[..n];
        let spacing = &mut self.spacing[..n];
        spacing[0] = ahead - x[0];
        for i in 1..n {
            spacing[i] = x[i - 1] - x[i];
        }
        // The group is fixed at placement; skip the pass when there is none.
        if self.group_size > 0 {
            let members = self.kinds.iter().zip(self.spacing.iter());
            let group = members.filter(|(k, _)| k.is_partially_connected());
            self.group_spacing = group_spacing(p, self.group_size, group.map(|(_, &s)| s));
        }
        self.mean_spacing = mean_spacing(self.road, self.leader_position, self.position[n - 1], n);
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated time since the start, `steps * tau`, s (a product, never a running sum).
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.params.time_gap
    }

    /// Number of simulated vehicles (followers on the open road).
    pub fn vehicles(&self) -> usize {
        self.position.len()
    }

    /// The model parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The road.
    pub fn road(&self) -> Road {
        self.road
    }

    /// The first step of the metric window.
    pub fn warmup_steps(&self) -> u64 {
        self.warmup_steps
    }

    /// Kind of each slot.
    pub fn kinds(&self) -> &[VehicleKind] {
        &self.kinds
    }

    /// Position of each slot, m (never wrapped).
    pub fn positions(&self) -> &[f64] {
        &self.position
    }

    /// Speed of each slot, m/s.
    pub fn speeds(&self) -> &[f64] {
        &self.speed
    }

    /// Spacing of each slot in the current state, m.
    pub fn spacings(&self) -> &[f64] {
        &self.spacing
    }

    /// Position of the open road's leader, m (unused on the ring).
    pub fn leader_position(&self) -> f64 {
        self.leader_position
    }

    /// Speed of the open road's leader, m/s (unused on the ring).
    pub fn leader_speed(&self) -> f64 {
        self.leader_speed
    }

    /// Mean speed across all simulated vehicles in the current state, m/s.
    pub fn mean_speed(&self) -> f64 {
        self.speed.iter().sum::<f64>() / self.speed.len() as f64
    }

    /// Population standard deviation of speed across all simulated vehicles
    /// in the current state, m/s (two-pass, so no cancellation).
    pub fn speed_spread(&self) -> f64 {
        let mean = self.mean_speed();
        let sum_sq: f64 = self.speed.iter().map(|&v| (v - mean) * (v - mean)).sum();
        libm::sqrt(sum_sq / self.speed.len() as f64)
    }

    /// Fraction of vehicles standing still (speed exactly 0) in the current state.
    pub fn stopped_now(&self) -> f64 {
        let stopped = self.speed.iter().filter(|&&v| v == 0.0).count();
        stopped as f64 / self.speed.len() as f64
    }

    /// The metric accumulators.
    pub fn metrics(&self) -> &Metrics<CAP> {
        &self.metrics
    }
}

/// What one step's update counted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub(crate) struct StepCounts {
    /// Speeds a guard lowered.
    pub(crate) guard_activations: u64,
    /// 1 when the exact guard found no anchor on the ring, else 0.
    pub(crate) guard_fallbacks: u64,
    /// Slots that ended stopped.
    pub(crate) stopped: u64,
}

/// `speed` as the open road's exogenous leader speed, checked
/// ([`check_leader_speed`]); an error on the ring, which has no leader.
/// Shared by [`Sim::set_leader_speed`] and the lock-step kernel's.
pub(crate) fn checked_leader_speed(road: Road, speed: f64) -> Result<f64, ConfigError> {
    if let Road::Ring { .. } = road {
        return Err(ConfigError::OpenRoadOnly {
            field: crate::error::Field::LeaderSpeed,
        });
    }
    check_leader_speed(speed)?;
    Ok(speed)
}

/// The unguarded new speed of one vehicle (docs/model.md §2): `min(u0,
/// max(0, V(s_d) + sigma_n * xi))`. The model's formula, written once: the
/// scalar step and any other kernel call this.
#[inline(always)]
pub(crate) fn unguarded_speed(p: &Params, desired: f64, noise_scale: f64, draw: f64) -> f64 {
    let target = p.equilibrium_speed(desired) + noise_scale * draw;
    min(max(target, 0.0), p.free_flow_speed)
}

/// The speed and position update of every slot, from its desired spacing,
/// own spacing, noise amplitude and draw, under the guard of `p`.
/// `leader_speed` is the open road's exogenous leader's new speed (`None` on
/// the ring). All slices have the same length.
///
/// `off` and `conservative` are one branch-free loop each. `exact` computes
/// the unguarded speeds branch-free while counting the vehicles that are not
/// safe on their own; only when there are some does it run the serial
/// resolution of [`crate::guard`], then it moves every vehicle.
#[inline]
#[allow(clippy::too_many_arguments)]
pub(crate) fn update(
    p: &Params,
    desired: &[f64],
    spacing: &[f64],
    noise_scale: &[f64],
    draws: &[f64],
    speed: &mut [f64],
    position: &mut [f64],
    leader_speed: Option<f64>,
) -> StepCounts {
    let n = speed.len();
    let (desired, spacing) = (&desired[..n], &spacing[..n]);
    let (noise_scale, draws, position) = (&noise_scale[..n], &draws[..n], &mut position[..n]);
    let mut counts = StepCounts::default();
    match p.guard {
        GuardMode::Off => {
            for i in 0..n {
                let v = unguarded_speed(p, desired[i], noise_scale[i], draws[i]);
                counts.stopped += u64::from(v == 0.0);
                speed[i] = v;
                position[i] += p.time_gap * v;
            }
        }
        GuardMode::Conservative => {
            for i in 0..n {
                let u = unguarded_speed(p, desired[i], noise_scale[i], draws[i]);
                let bound = p.guard_speed(spacing[i]);
                counts.guard_activations += u64::from(u > bound);
                let v = min(u, bound);
                counts.stopped += u64::from(v == 0.0);
                speed[i] = v;
                position[i] += p.time_gap * v;
            }
        }
        GuardMode::Exact => {
            let mut candidates = 0u64;
            for i in 0..n {
                let u = unguarded_speed(p, desired[i], noise_scale[i], draws[i]);
                candidates += u64::from(!is_safe_alone(p, spacing[i], u));
                speed[i] = u;
            }
            if candidates > 0 {
                let resolution = resolve_exact(p, spacing, speed, leader_speed);
                counts.guard_activations = resolution.activations;
                counts.guard_fallbacks = u64::from(resolution.fallback);
            }
            for i in 0..n {
                let v = speed[i];
                counts.stopped += u64::from(v == 0.0);
                position[i] += p.time_gap * v;
            }
        }
    }
    counts
}

/// Desired spacing of the vehicle of kind `kind` in slot `slot` of `n`
/// (docs/model.md §3), with `spacing(i)` the spacing of slot `i` at `t` and
/// the step's group aggregate and mean spacing. Written once for [`Sim`] and
/// the lock-step kernel ([`crate::lanes`]), which keeps spacings per lane.
#[inline]
#[allow(clippy::too_many_arguments)]
pub(crate) fn desired_spacing(
    p: &Params,
    kind: VehicleKind,
    slot: usize,
    n: usize,
    ring: bool,
    spacing: impl Fn(usize) -> f64,
    group_spacing: f64,
    mean_spacing: f64,
) -> f64 {
    match kind {
        VehicleKind::Mav => anticipated_spacing(spacing, n, slot, p.anticipation_depth, ring),
        VehicleKind::Pcv | VehicleKind::Pcav => group_spacing,
        VehicleKind::Fcv | VehicleKind::Fcav => mean_spacing,
        VehicleKind::Hv | VehicleKind::Av => spacing(slot),
    }
}

/// The partially connected group's aggregate spacing from its members'
/// spacings in slot order (`size` of them): their mean or their minimum.
#[inline]
pub(crate) fn group_spacing(p: &Params, size: usize, members: impl Iterator<Item = f64>) -> f64 {
    let mut group_sum = 0.0;
    let mut group_min = f64::INFINITY;
    for s in members {
        group_sum += s;
        group_min = min(s, group_min);
    }
    match p.group_aggregation {
        GroupAggregation::Mean => group_sum / size as f64,
        GroupAggregation::Min => group_min,
    }
}

/// The mean spacing `s_bar` of the whole road: `L / N` on the ring, the
/// extent from the last follower to the leader over `N` on the open road.
#[inline]
pub(crate) fn mean_spacing(road: Road, leader_position: f64, last_position: f64, n: usize) -> f64 {
    match road {
        Road::Ring { length } => length / n as f64,
        Road::Open { .. } => (leader_position - last_position) / n as f64,
    }
}

/// Desired spacing of a MAV in slot `i` of `n`: the mean of its own spacing
/// and those of its `depth - 1` nearest leaders, summed front-most last so
/// that `depth = 2` is exactly `(s[n] + s[n-1]) / 2`. On the open road the
/// leader has no spacing, so slots near the front average over fewer terms.
#[inline]
fn anticipated_spacing(
    spacing: impl Fn(usize) -> f64,
    n: usize,
    i: usize,
    depth: usize,
    ring: bool,
) -> f64 {
    let terms = if ring { depth } else { depth.min(i + 1) };
    let mut sum = spacing(i);
    for j in 1..terms {
        let leader = if j <= i { i - j } else { i + n - j };
        sum += spacing(leader);
    }
    sum / terms as f64
}
