//! The lock-step kernel: `L` runs of one configuration advanced together.
//!
//! A Monte Carlo batch is independent runs of one configuration that differ
//! only in their run index. [`Lanes<CAP, L>`](Lanes) steps `L` of them at once
//! (its *lanes*), each with its own noise and placement streams seeded exactly
//! as [`Sim`](crate::Sim) seeds that run index, its own kinds and coupled
//! vehicles, and its own metric accumulators. Every per-vehicle quantity is
//! stored as a structure of arrays, vehicle by lane (`[[f64; L]; CAP]`), so
//! that each pass of the step is an inner loop over `L` independent lanes that
//! the compiler turns into vector instructions: the update formula and its
//! clamps, the guard's caps and candidate test, the braking-front test and
//! the metric accumulators. The normal draws come first, lane by lane: each
//! lane's `n` draws of the step from its own generator through
//! [`standard_normal`] itself, with the generator's state in registers and
//! the ziggurat's slow path (wedges and tail, about 1.5 % of draws) a
//! well-predicted branch. (Drawing a row of all lanes at once instead, with
//! the xoshiro256++ words and the fast path as lane loops, took more
//! instructions on baseline x86_64, which has no 64-bit vector rotate and no
//! vector integer-to-double conversion, and sent 11 % of the rows of 8 lanes
//! to a per-lane slow path.) What is serial runs per lane, only on the lanes
//! that need it: the exact guard's resolution (only on a lane with
//! candidates) and the details of a braking front (only for a vehicle of a
//! lane that crossed one).
//!
//! **Bit-identity.** Lane `j` is bit-identical, state by state and in every
//! metric, to `Sim::new(config, seed, runs[j])` stepped alone: both kernels
//! call the same functions for the model (`sim::unguarded_speed`,
//! `sim::desired_spacing`, the guard's tests and resolution, the sampler,
//! the front test), and every accumulation runs in the
//! same order per lane. The tests (`kernel/tests/lanes.rs`) check it for every
//! kind, both roads, every guard mode, constant and tabulated sigma, and
//! partial groups.
//!
//! A group may hold fewer runs than `L` (the last group of a batch): the
//! unused lanes repeat the group's first run, so that every lane always holds
//! a valid state, and are not readable ([`Lanes::lane`] returns `None`).
//!
//! The group is plain data with no allocation; at `CAP = 256, L = 8` it is
//! about 220 kB, so a host keeps it boxed and re-initialises it in place
//! with [`Lanes::reset`].

// The lane loops index several `[_; L]` arrays with one `j`: that is the
// form the vectoriser reads best, and it keeps each loop next to the scalar
// formula it applies.
#![allow(clippy::needless_range_loop)]

use crate::config::{Config, GuardMode, Params, Road, VehicleKind};
use crate::error::{ConfigError, Field};
use crate::guard::{is_safe_alone, resolve_exact};
use crate::math::{max, min};
use crate::metrics::Metrics;
use crate::noise::{Stream, standard_normal, stream_rng};
use crate::placement::place;
use crate::sim::{
    OVERLAP_TOLERANCE, checked_leader_speed, desired_spacing, group_spacing, mean_spacing,
    unguarded_speed,
};
use crate::wave::{Front, FrontThresholds, NO_FRONT, crosses_front, front_fraction, pair};
use rand_xoshiro::Xoshiro256PlusPlus;

/// A lock-step group of 4 runs.
pub type Lanes4<const CAP: usize> = Lanes<CAP, 4>;
/// A lock-step group of 8 runs.
pub type Lanes8<const CAP: usize> = Lanes<CAP, 8>;

/// `L` runs of one configuration of at most `CAP` vehicles, stepped together.
///
/// See the [module docs](self) for the layout and the bit-identity with
/// [`Sim`](crate::Sim).
#[derive(Clone, Debug)]
pub struct Lanes<const CAP: usize, const L: usize> {
    params: Params,
    road: Road,
    warmup_steps: u64,
    vehicles: usize,
    /// Lanes that hold a run of the group (the rest repeat lane 0).
    active: usize,
    run_index: [u64; L],
    steps: u64,
    kinds: [[VehicleKind; L]; CAP],
    position: [[f64; L]; CAP],
    speed: [[f64; L]; CAP],
    spacing: [[f64; L]; CAP],
    /// `sigma(v)` of noisy kinds, 0 otherwise (as in `Sim`).
    noise_scale: [[f64; L]; CAP],
    leader_position: f64,
    leader_speed: f64,
    group_spacing: [f64; L],
    mean_spacing: [f64; L],
    /// Each lane's noise stream.
    noise: [Xoshiro256PlusPlus; L],
    /// Each lane's coupled slots (MAV, PC*, FC*), in slot order.
    coupled: [[usize; CAP]; L],
    coupled_len: [usize; L],
    /// Whether any lane has a coupled slot (else desired = own spacing).
    any_coupled: bool,
    group_size: [usize; L],
    // The metric accumulators of `Metrics`, per lane.
    window_count: u64,
    speed_mean: [[f64; L]; CAP],
    speed_m2: [[f64; L]; CAP],
    min_spacing: [f64; L],
    guard_activations: [u64; L],
    guard_fallbacks: [u64; L],
    overlaps: [u64; L],
    stopped_vehicle_steps: [u64; L],
    vehicle_steps: u64,
    front_armed: [[bool; L]; CAP],
    front: [[Front; L]; CAP],
    wave_dx: [f64; L],
    wave_dt: [f64; L],
    wave_pairs: [u64; L],
    // Work space of one step (overwritten before it is read).
    desired: [[f64; L]; CAP],
    next_speed: [[f64; L]; CAP],
    draws: [[f64; L]; CAP],
    column_spacing: [f64; CAP],
    column_speed: [f64; CAP],
}

impl<const CAP: usize, const L: usize> Lanes<CAP, L> {
    /// The capacity in vehicles.
    pub const CAPACITY: usize = CAP;
    /// The number of lanes.
    pub const LANES: usize = L;

    /// Validates `config` and builds the runs `runs` (1 to `L` run indices)
    /// of the batch with master `seed`, each as [`Sim::new`](crate::Sim::new)
    /// builds it.
    pub fn new(config: &Config<'_>, seed: u64, runs: &[u64]) -> Result<Self, ConfigError> {
        Self::check(config, runs)?;
        let mut lanes = Self::empty();
        lanes.start(config, seed, runs);
        Ok(lanes)
    }

    /// Like [`new`](Self::new), in place. On error `self` is left as it was.
    pub fn reset(
        &mut self,
        config: &Config<'_>,
        seed: u64,
        runs: &[u64],
    ) -> Result<(), ConfigError> {
        Self::check(config, runs)?;
        self.start(config, seed, runs);
        Ok(())
    }

    fn check(config: &Config<'_>, runs: &[u64]) -> Result<(), ConfigError> {
        // The step keeps one bit per lane in a u64.
        const { assert!(L >= 1 && L <= 64, "Lanes<CAP, L> needs 1 <= L <= 64") };
        config.validate(CAP)?;
        if runs.is_empty() || runs.len() > L {
            return Err(ConfigError::CountOutOfRange {
                field: Field::Runs,
                value: runs.len(),
                min: 1,
                max: L,
            });
        }
        Ok(())
    }

    fn empty() -> Self {
        Self {
            params: Params::default(),
            road: Road::default(),
            warmup_steps: 0,
            vehicles: 0,
            active: 0,
            run_index: [0; L],
            steps: 0,
            kinds: [[VehicleKind::Hv; L]; CAP],
            position: [[0.0; L]; CAP],
            speed: [[0.0; L]; CAP],
            spacing: [[0.0; L]; CAP],
            noise_scale: [[0.0; L]; CAP],
            leader_position: 0.0,
            leader_speed: 0.0,
            group_spacing: [0.0; L],
            mean_spacing: [0.0; L],
            noise: core::array::from_fn(|_| stream_rng(0, 0, Stream::Noise)),
            coupled: [[0; CAP]; L],
            coupled_len: [0; L],
            any_coupled: false,
            group_size: [0; L],
            window_count: 0,
            speed_mean: [[0.0; L]; CAP],
            speed_m2: [[0.0; L]; CAP],
            min_spacing: [f64::INFINITY; L],
            guard_activations: [0; L],
            guard_fallbacks: [0; L],
            overlaps: [0; L],
            stopped_vehicle_steps: [0; L],
            vehicle_steps: 0,
            front_armed: [[false; L]; CAP],
            front: [[NO_FRONT; L]; CAP],
            wave_dx: [0.0; L],
            wave_dt: [0.0; L],
            wave_pairs: [0; L],
            desired: [[0.0; L]; CAP],
            next_speed: [[0.0; L]; CAP],
            draws: [[0.0; L]; CAP],
            column_spacing: [0.0; CAP],
            column_speed: [0.0; CAP],
        }
    }

    /// Fills `self` with the initial states of a validated configuration
    /// (the same as `Sim::start`, lane by lane).
    fn start(&mut self, config: &Config<'_>, seed: u64, runs: &[u64]) {
        let n = config.vehicles;
        let spacing0 = config.initial_spacing();
        let speed0 = max(config.params.equilibrium_speed(spacing0), 0.0);
        self.params = config.params;
        self.road = config.road;
        self.warmup_steps = config.warmup_steps;
        self.vehicles = n;
        self.active = runs.len();
        let mut column = [VehicleKind::Hv; CAP];
        for j in 0..L {
            let run = runs.get(j).copied().unwrap_or(runs[0]);
            self.run_index[j] = run;
            let mut placement_rng = stream_rng(seed, run, Stream::Placement);
            place(
                &mut column[..n],
                &config.fleet,
                config.road,
                &mut placement_rng,
            );
            for i in 0..n {
                self.kinds[i][j] = column[i];
            }
            self.noise[j] = stream_rng(seed, run, Stream::Noise);
        }
        for i in 0..n {
            self.speed[i] = [speed0; L];
            self.spacing[i] = [spacing0; L];
            self.position[i] = [(n - 1 - i) as f64 * spacing0; L];
        }
        self.leader_position = n as f64 * spacing0;
        self.leader_speed = speed0;
        self.group_spacing = [spacing0; L];
        self.mean_spacing = [spacing0; L];
        self.steps = 0;
        // Metrics::reset.
        let thresholds = FrontThresholds::new(&self.params);
        self.window_count = 0;
        self.min_spacing = [f64::INFINITY; L];
        self.guard_activations = [0; L];
        self.guard_fallbacks = [0; L];
        self.overlaps = [0; L];
        self.stopped_vehicle_steps = [0; L];
        self.vehicle_steps = 0;
        for i in 0..n {
            self.speed_mean[i] = [0.0; L];
            self.speed_m2[i] = [0.0; L];
            self.front_armed[i] = [thresholds.armed_at(speed0); L];
            self.front[i] = [NO_FRONT; L];
        }
        self.wave_dx = [0.0; L];
        self.wave_dt = [0.0; L];
        self.wave_pairs = [0; L];
        self.derive();
        self.observe();
    }

    /// Noise amplitudes, coupled slots and group sizes from the kinds (as `Sim::derive`).
    fn derive(&mut self) {
        let n = self.vehicles;
        self.any_coupled = false;
        for j in 0..L {
            let mut coupled = 0;
            let mut group = 0;
            for i in 0..n {
                let kind = self.kinds[i][j];
                self.noise_scale[i][j] = if kind.is_noisy() {
                    self.params.sigma.at(self.speed[i][j])
                } else {
                    0.0
                };
                if !matches!(kind, VehicleKind::Hv | VehicleKind::Av) {
                    self.coupled[j][coupled] = i;
                    coupled += 1;
                }
                group += usize::from(kind.is_partially_connected());
            }
            self.coupled_len[j] = coupled;
            self.group_size[j] = group;
            self.any_coupled |= coupled > 0;
        }
    }

    /// Sets the open-road leader's speed for the following steps, in every
    /// lane, as [`Sim::set_leader_speed`](crate::Sim::set_leader_speed) does
    /// (the same checks and errors).
    pub fn set_leader_speed(&mut self, speed: f64) -> Result<(), ConfigError> {
        self.leader_speed = checked_leader_speed(self.road, speed)?;
        Ok(())
    }

    /// The open road's leader speed, m/s (the same in every lane).
    pub fn leader_speed(&self) -> f64 {
        self.leader_speed
    }

    /// Advances every lane by one step, exactly as [`Sim::step`](crate::Sim::step)
    /// advances its run.
    pub fn step(&mut self) {
        let p = self.params;
        let n = self.vehicles;
        let ring_length = match self.road {
            Road::Ring { length } => Some(length),
            Road::Open { .. } => None,
        };
        let ring = ring_length.is_some();
        if self.any_coupled {
            self.fill_desired(ring);
        }
        // The draws: each lane's `n` normals from its own stream, in slot
        // order, exactly as `Sim` draws them. Lane by lane, on a local copy
        // of the generator, so that its state stays in registers and the
        // ziggurat's rare slow path is a well-predicted branch of one lane
        // (a row of 8 lanes has a slow draw in 11 % of rows).
        for j in 0..L {
            let mut rng = self.noise[j].clone();
            for row in &mut self.draws[..n] {
                row[j] = standard_normal(&mut rng);
            }
            self.noise[j] = rng;
        }
        // Unguarded speeds, vehicle by vehicle, all lanes at once.
        let mut candidates = [0u64; L];
        let mut activations = [0u64; L];
        for i in 0..n {
            let xi = &self.draws[i];
            let desired = if self.any_coupled {
                &self.desired[i]
            } else {
                &self.spacing[i]
            };
            let (spacing, scale) = (&self.spacing[i], &self.noise_scale[i]);
            let next = &mut self.next_speed[i];
            match p.guard {
                GuardMode::Off => {
                    for j in 0..L {
                        next[j] = unguarded_speed(&p, desired[j], scale[j], xi[j]);
                    }
                }
                GuardMode::Conservative => {
                    for j in 0..L {
                        let u = unguarded_speed(&p, desired[j], scale[j], xi[j]);
                        let bound = p.guard_speed(spacing[j]);
                        activations[j] += u64::from(u > bound);
                        next[j] = min(u, bound);
                    }
                }
                GuardMode::Exact => {
                    for j in 0..L {
                        let u = unguarded_speed(&p, desired[j], scale[j], xi[j]);
                        candidates[j] += u64::from(!is_safe_alone(&p, spacing[j], u));
                        next[j] = u;
                    }
                }
            }
        }
        // The exact guard's serial resolution, only on lanes with candidates.
        let leader = if ring { None } else { Some(self.leader_speed) };
        for j in 0..L {
            if candidates[j] == 0 {
                continue;
            }
            for i in 0..n {
                self.column_spacing[i] = self.spacing[i][j];
                self.column_speed[i] = self.next_speed[i][j];
            }
            let resolution = resolve_exact(
                &p,
                &self.column_spacing[..n],
                &mut self.column_speed[..n],
                leader,
            );
            for i in 0..n {
                self.next_speed[i][j] = self.column_speed[i];
            }
            activations[j] += resolution.activations;
            self.guard_fallbacks[j] += u64::from(resolution.fallback);
        }
        // Move, count stops, detect the braking fronts (state at t in
        // `speed`, at t + tau in `next_speed`), then take the new speeds.
        if !ring {
            self.leader_position += p.time_gap * self.leader_speed;
        }
        self.steps += 1;
        self.vehicle_steps += n as u64;
        let thresholds = FrontThresholds::new(&p);
        let step_start = (self.steps - 1) as f64;
        let mut stopped = [0u64; L];
        let mut first = [None; L];
        for i in 0..n {
            let (before, after) = (&self.speed[i], &self.next_speed[i]);
            let position = &mut self.position[i];
            let armed = &mut self.front_armed[i];
            // Bit j set: lane j crossed a front (L <= 64 is checked below).
            let mut crossed = 0u64;
            for j in 0..L {
                let v = after[j];
                stopped[j] += u64::from(v == 0.0);
                position[j] += p.time_gap * v;
                let fires = crosses_front(&thresholds, armed[j], before[j], v);
                armed[j] = !fires & (armed[j] | (v >= thresholds.rearm));
                crossed |= u64::from(fires) << j;
            }
            if crossed != 0 {
                self.record_fronts(i, crossed, step_start, &mut first, &thresholds);
            }
            self.speed[i] = self.next_speed[i];
        }
        if let Some(length) = ring_length {
            for j in 0..L {
                let Some(crossed) = first[j] else { continue };
                let mut leader = self.front[n - 1][j];
                leader.position += length;
                if let Some((dx, dt)) = pair(leader, crossed, p.time_gap) {
                    self.wave_dx[j] += dx;
                    self.wave_dt[j] += dt;
                    self.wave_pairs[j] += 1;
                }
            }
        }
        for j in 0..L {
            self.guard_activations[j] += activations[j];
            self.stopped_vehicle_steps[j] += stopped[j];
        }
        self.observe();
    }

    /// The fronts of slot `i` in the lanes `crossed`, paired with the
    /// leader's latest (the body of `Metrics::record_fronts` per lane).
    #[inline(always)]
    fn record_fronts(
        &mut self,
        i: usize,
        mut crossed: u64,
        step_start: f64,
        first: &mut [Option<Front>; L],
        thresholds: &FrontThresholds,
    ) {
        let time_gap = self.params.time_gap;
        // The set bits, lowest first: each lane that crossed, in lane order.
        while crossed != 0 {
            let j = crossed.trailing_zeros() as usize;
            crossed &= crossed - 1;
            let (before, after) = (self.speed[i][j], self.next_speed[i][j]);
            let fraction = front_fraction(thresholds, before, after);
            let position = self.position[i][j];
            let front = Front::in_step(step_start, fraction, position, after, time_gap);
            if i == 0 {
                first[j] = Some(front);
            } else if let Some((dx, dt)) = pair(self.front[i - 1][j], front, time_gap) {
                self.wave_dx[j] += dx;
                self.wave_dt[j] += dt;
                self.wave_pairs[j] += 1;
            }
            self.front[i][j] = front;
        }
    }

    /// The desired spacings of this step: own spacing, overwritten for
    /// each lane's coupled slots.
    fn fill_desired(&mut self, ring: bool) {
        let n = self.vehicles;
        self.desired[..n].copy_from_slice(&self.spacing[..n]);
        for j in 0..L {
            for &slot in &self.coupled[j][..self.coupled_len[j]] {
                let spacing = &self.spacing;
                self.desired[slot][j] = desired_spacing(
                    &self.params,
                    self.kinds[slot][j],
                    slot,
                    n,
                    ring,
                    |i| spacing[i][j],
                    self.group_spacing[j],
                    self.mean_spacing[j],
                );
            }
        }
    }

    /// Spacings, group aggregates, `sigma(v)`, minimum spacing, overlaps and
    /// the speed window, as `Sim::observe`.
    fn observe(&mut self) {
        let n = self.vehicles;
        let p = self.params;
        let ahead = match self.road {
            Road::Open { .. } => [self.leader_position; L],
            Road::Ring { length } => {
                let mut ahead = self.position[n - 1];
                for a in ahead.iter_mut() {
                    *a += length;
                }
                ahead
            }
        };
        for j in 0..L {
            self.spacing[0][j] = ahead[j] - self.position[0][j];
        }
        for i in 1..n {
            let (front, back) = (self.position[i - 1], self.position[i]);
            for j in 0..L {
                self.spacing[i][j] = front[j] - back[j];
            }
        }
        for j in 0..L {
            if self.group_size[j] > 0 {
                let coupled = &self.coupled[j][..self.coupled_len[j]];
                let members = coupled
                    .iter()
                    .filter(|&&slot| self.kinds[slot][j].is_partially_connected())
                    .map(|&slot| self.spacing[slot][j]);
                self.group_spacing[j] = group_spacing(&p, self.group_size[j], members);
            }
            self.mean_spacing[j] =
                mean_spacing(self.road, self.leader_position, self.position[n - 1][j], n);
        }
        if p.sigma.constant_value().is_none() {
            for i in 0..n {
                for j in 0..L {
                    let kind = self.kinds[i][j];
                    let v = self.speed[i][j];
                    self.noise_scale[i][j] = if kind.is_noisy() { p.sigma.at(v) } else { 0.0 };
                }
            }
        }
        let overlap_below = p.min_spacing - OVERLAP_TOLERANCE;
        let mut min_spacing = self.min_spacing;
        let mut overlaps = [0u64; L];
        for row in &self.spacing[..n] {
            for j in 0..L {
                min_spacing[j] = min(row[j], min_spacing[j]);
                overlaps[j] += u64::from(row[j] < overlap_below);
            }
        }
        self.min_spacing = min_spacing;
        for j in 0..L {
            self.overlaps[j] += overlaps[j];
        }
        if self.steps >= self.warmup_steps {
            // Metrics::record_speeds, per lane.
            self.window_count += 1;
            let inv_count = 1.0 / self.window_count as f64;
            for i in 0..n {
                let (v, mean, m2) = (
                    &self.speed[i],
                    &mut self.speed_mean[i],
                    &mut self.speed_m2[i],
                );
                for j in 0..L {
                    let delta = v[j] - mean[j];
                    mean[j] += delta * inv_count;
                    m2[j] += delta * (v[j] - mean[j]);
                }
            }
        }
    }

    /// Steps `count` times.
    pub fn run(&mut self, count: u64) {
        for _ in 0..count {
            self.step();
        }
    }

    /// Number of lanes that hold a run of the group (the runs given to
    /// [`new`](Self::new)).
    pub fn active(&self) -> usize {
        self.active
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated time since the start, `steps * tau`, s.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.params.time_gap
    }

    /// Number of simulated vehicles per lane (followers on the open road).
    pub fn vehicles(&self) -> usize {
        self.vehicles
    }

    /// The model parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The road.
    pub fn road(&self) -> Road {
        self.road
    }

    /// The open road's leader position, m (the same in every lane).
    pub fn leader_position(&self) -> f64 {
        self.leader_position
    }

    /// Lane `lane`, or `None` when it holds no run of the group.
    pub fn lane(&self, lane: usize) -> Option<Lane<'_, CAP, L>> {
        (lane < self.active).then_some(Lane { lanes: self, lane })
    }

    /// The cross-vehicle speed spread of every lane in the current state
    /// ([`Sim::speed_spread`](crate::Sim::speed_spread) of each), computed
    /// for all lanes at once; entries of unused lanes repeat lane 0.
    pub fn speed_spreads(&self) -> [f64; L] {
        let n = self.vehicles;
        let speeds = &self.speed[..n];
        // The folds of `Iterator::sum`, one per lane, in slot order.
        let mut sum = [-0.0; L];
        for row in speeds {
            for j in 0..L {
                sum[j] += row[j];
            }
        }
        let mut mean = [0.0; L];
        for j in 0..L {
            mean[j] = sum[j] / n as f64;
        }
        let mut sum_sq = [-0.0; L];
        for row in speeds {
            for j in 0..L {
                sum_sq[j] += (row[j] - mean[j]) * (row[j] - mean[j]);
            }
        }
        let mut spread = [0.0; L];
        for j in 0..L {
            spread[j] = libm::sqrt(sum_sq[j] / n as f64);
        }
        spread
    }
}

/// One lane of a [`Lanes`] group: the observables and metrics of its run,
/// as [`Sim`](crate::Sim) has them.
#[derive(Clone, Copy, Debug)]
pub struct Lane<'a, const CAP: usize, const L: usize> {
    lanes: &'a Lanes<CAP, L>,
    lane: usize,
}

impl<const CAP: usize, const L: usize> Lane<'_, CAP, L> {
    /// The run index of this lane.
    pub fn run_index(&self) -> u64 {
        self.lanes.run_index[self.lane]
    }

    /// Kind of each slot.
    pub fn kinds(&self) -> impl ExactSizeIterator<Item = VehicleKind> + '_ {
        self.column(&self.lanes.kinds)
    }

    /// Position of each slot, m.
    pub fn positions(&self) -> impl ExactSizeIterator<Item = f64> + '_ {
        self.column(&self.lanes.position)
    }

    /// Speed of each slot, m/s.
    pub fn speeds(&self) -> impl ExactSizeIterator<Item = f64> + '_ {
        self.column(&self.lanes.speed)
    }

    /// Spacing of each slot in the current state, m.
    pub fn spacings(&self) -> impl ExactSizeIterator<Item = f64> + '_ {
        self.column(&self.lanes.spacing)
    }

    fn column<'b, T: Copy>(
        &self,
        rows: &'b [[T; L]; CAP],
    ) -> impl ExactSizeIterator<Item = T> + 'b {
        let lane = self.lane;
        rows[..self.lanes.vehicles].iter().map(move |row| row[lane])
    }

    /// Mean speed across the vehicles in the current state, m/s.
    pub fn mean_speed(&self) -> f64 {
        self.speeds().sum::<f64>() / self.lanes.vehicles as f64
    }

    /// Population standard deviation of speed across the vehicles (as
    /// [`Sim::speed_spread`](crate::Sim::speed_spread)).
    pub fn speed_spread(&self) -> f64 {
        let mean = self.mean_speed();
        let sum_sq: f64 = self.speeds().map(|v| (v - mean) * (v - mean)).sum();
        libm::sqrt(sum_sq / self.lanes.vehicles as f64)
    }

    /// Fraction of vehicles standing still in the current state.
    pub fn stopped_now(&self) -> f64 {
        let stopped = self.speeds().filter(|&v| v == 0.0).count();
        stopped as f64 / self.lanes.vehicles as f64
    }

    /// This lane's metric accumulators, as the run's `Sim` has them.
    pub fn metrics(&self) -> Metrics<CAP> {
        let (lanes, j) = (self.lanes, self.lane);
        let mut m = Metrics::new();
        // vehicles <= CAP, so the pushes cannot fail.
        for i in 0..lanes.vehicles {
            let _ = m.speed_mean.push(lanes.speed_mean[i][j]);
            let _ = m.speed_m2.push(lanes.speed_m2[i][j]);
            let _ = m.front_armed.push(lanes.front_armed[i][j]);
            let _ = m.front.push(lanes.front[i][j]);
        }
        m.window_count = lanes.window_count;
        m.min_spacing = lanes.min_spacing[j];
        m.guard_activations = lanes.guard_activations[j];
        m.guard_fallbacks = lanes.guard_fallbacks[j];
        m.overlaps = lanes.overlaps[j];
        m.stopped_vehicle_steps = lanes.stopped_vehicle_steps[j];
        m.vehicle_steps = lanes.vehicle_steps;
        m.wave_dx = lanes.wave_dx[j];
        m.wave_dt = lanes.wave_dt[j];
        m.wave_pairs = lanes.wave_pairs[j];
        m
    }
}
