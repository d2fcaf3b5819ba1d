//! Metric accumulators, updated by the kernel as it steps (docs/model.md §7).
//!
//! Nothing here allocates: per-vehicle statistics live in fixed-capacity
//! arrays next to the state. The host reads them after a run (vehicle-to-
//! vehicle curves) or after every step (cross-vehicle spread over time) and
//! reduces runs into Monte Carlo estimates. The wave-speed estimator's
//! accumulators live here too; its definition is in [`wave`](crate::wave).

use crate::config::Params;
use crate::wave::{Front, FrontThresholds, NO_FRONT, braking_front, pair};
use heapless::Vec;

/// Streaming statistics of one run.
///
/// The per-vehicle speed mean and std cover the window: the states at steps
/// `warmup_steps, warmup_steps + 1, ...` (both ends included). The counters
/// cover the whole run: the minimum spacing every state from the initial
/// one; guard activations and fallbacks, overlaps, stopped vehicle-steps and
/// the wave-speed pairs every step.
#[derive(Clone, Debug, PartialEq)]
pub struct Metrics<const CAP: usize> {
    /// States recorded in the window so far.
    pub(crate) window_count: u64,
    /// Welford running mean of each vehicle's speed over the window.
    pub(crate) speed_mean: Vec<f64, CAP>,
    /// Welford running sum of squared deviations of each vehicle's speed.
    pub(crate) speed_m2: Vec<f64, CAP>,
    /// Smallest spacing of any vehicle in any state so far, m.
    pub(crate) min_spacing: f64,
    /// Times the collision guard lowered a speed.
    pub(crate) guard_activations: u64,
    /// Steps in which the exact guard found no anchor on the ring.
    pub(crate) guard_fallbacks: u64,
    /// Vehicle-states with spacing below `min_spacing` (only possible with the guard off).
    pub(crate) overlaps: u64,
    /// Vehicle-steps that ended with speed exactly 0.
    pub(crate) stopped_vehicle_steps: u64,
    /// Vehicle-steps taken.
    pub(crate) vehicle_steps: u64,
    /// Whether each slot is armed for its next braking front.
    pub(crate) front_armed: Vec<bool, CAP>,
    /// Each slot's latest braking front ([`NO_FRONT`] before the first).
    pub(crate) front: Vec<Front, CAP>,
    /// Sum of the paired fronts' position differences, m.
    pub(crate) wave_dx: f64,
    /// Sum of the paired fronts' time differences, s.
    pub(crate) wave_dt: f64,
    /// Number of paired fronts.
    pub(crate) wave_pairs: u64,
}

impl<const CAP: usize> Metrics<CAP> {
    pub(crate) const fn new() -> Self {
        Self {
            window_count: 0,
            speed_mean: Vec::new(),
            speed_m2: Vec::new(),
            min_spacing: f64::INFINITY,
            guard_activations: 0,
            guard_fallbacks: 0,
            overlaps: 0,
            stopped_vehicle_steps: 0,
            vehicle_steps: 0,
            front_armed: Vec::new(),
            front: Vec::new(),
            wave_dx: 0.0,
            wave_dt: 0.0,
            wave_pairs: 0,
        }
    }

    /// Empties the accumulators for a run starting at `speeds`, in place.
    pub(crate) fn reset(&mut self, speeds: &[f64], thresholds: &FrontThresholds) {
        let vehicles = speeds.len();
        // The caller validated vehicles <= CAP, so these cannot fail.
        self.speed_mean.clear();
        let _ = self.speed_mean.resize(vehicles, 0.0);
        self.speed_m2.clear();
        let _ = self.speed_m2.resize(vehicles, 0.0);
        self.window_count = 0;
        self.min_spacing = f64::INFINITY;
        self.guard_activations = 0;
        self.guard_fallbacks = 0;
        self.overlaps = 0;
        self.stopped_vehicle_steps = 0;
        self.vehicle_steps = 0;
        self.front_armed.clear();
        for &v in speeds {
            let _ = self.front_armed.push(thresholds.armed_at(v));
        }
        self.front.clear();
        let _ = self.front.resize(vehicles, NO_FRONT);
        self.wave_dx = 0.0;
        self.wave_dt = 0.0;
        self.wave_pairs = 0;
    }

    /// Detects the braking fronts of the step that ended at step `step` and
    /// pairs each with its leader's latest (see [`wave`](crate::wave)), with
    /// the thresholds and time gap of `params`.
    /// `before` and `after` are the speeds at the step's two ends, `position`
    /// the positions after it; `ring_length` is `Some(L)` on the ring.
    ///
    /// Slots go front to back, so a leader's front of this very step is seen
    /// by its follower; on the ring slot 0 (whose leader is the last slot) is
    /// paired after the loop for the same reason.
    #[inline]
    pub(crate) fn record_fronts(
        &mut self,
        params: &Params,
        before: &[f64],
        after: &[f64],
        position: &[f64],
        step: u64,
        ring_length: Option<f64>,
    ) {
        let thresholds = &FrontThresholds::new(params);
        let time_gap = params.time_gap;
        let n = after.len();
        let (before, position) = (&before[..n], &position[..n]);
        let (armed, front) = (&mut self.front_armed[..n], &mut self.front[..n]);
        let mut first = None;
        for i in 0..n {
            let (armed_after, fraction) = braking_front(thresholds, armed[i], before[i], after[i]);
            armed[i] = armed_after;
            let Some(fraction) = fraction else { continue };
            let crossed = Front::at(step, fraction, position[i], after[i], time_gap);
            if i == 0 {
                first = Some(crossed);
            } else if let Some((dx, dt)) = pair(front[i - 1], crossed, time_gap) {
                self.wave_dx += dx;
                self.wave_dt += dt;
                self.wave_pairs += 1;
            }
            front[i] = crossed;
        }
        if let (Some(crossed), Some(length)) = (first, ring_length) {
            let mut leader = front[n - 1];
            leader.position += length;
            if let Some((dx, dt)) = pair(leader, crossed, time_gap) {
                self.wave_dx += dx;
                self.wave_dt += dt;
                self.wave_pairs += 1;
            }
        }
    }

    /// Adds one state's speeds to the window (Welford's update, with the
    /// reciprocal of the count taken once per state rather than per vehicle).
    #[inline]
    pub(crate) fn record_speeds(&mut self, speeds: &[f64]) {
        self.window_count += 1;
        let inv_count = 1.0 / self.window_count as f64;
        let n = speeds.len();
        let (mean, m2) = (&mut self.speed_mean[..n], &mut self.speed_m2[..n]);
        for i in 0..n {
            let v = speeds[i];
            let delta = v - mean[i];
            mean[i] += delta * inv_count;
            m2[i] += delta * (v - mean[i]);
        }
    }

    /// Number of states in the window so far.
    pub fn window_count(&self) -> u64 {
        self.window_count
    }

    /// Mean speed of slot `slot` over the window (NaN before the window starts).
    pub fn speed_mean(&self, slot: usize) -> f64 {
        if self.window_count == 0 {
            f64::NAN
        } else {
            self.speed_mean[slot]
        }
    }

    /// Population standard deviation of slot `slot`'s speed over the window
    /// (NaN before the window starts).
    pub fn speed_std(&self, slot: usize) -> f64 {
        if self.window_count == 0 {
            f64::NAN
        } else {
            libm::sqrt(self.speed_m2[slot] / self.window_count as f64)
        }
    }

    /// Per-slot window means (zeros before the window starts).
    pub fn speed_means(&self) -> &[f64] {
        &self.speed_mean
    }

    /// Smallest spacing seen in any state so far, m.
    pub fn min_spacing(&self) -> f64 {
        self.min_spacing
    }

    /// Times the collision guard lowered a speed.
    pub fn guard_activations(&self) -> u64 {
        self.guard_activations
    }

    /// Steps in which the exact guard found no anchor on the ring and applied
    /// the conservative cap to every vehicle (see [`guard`](crate::guard)).
    pub fn guard_fallbacks(&self) -> u64 {
        self.guard_fallbacks
    }

    /// The run's wave speed, m/s relative to the road (negative: upstream),
    /// `sum(dx) / sum(dt)` over the paired braking fronts; `None` when fewer
    /// than [`MIN_WAVE_PAIRS`](crate::wave::MIN_WAVE_PAIRS) pairs were seen
    /// (no wave to measure). See [`wave`](crate::wave).
    pub fn wave_speed(&self) -> Option<f64> {
        if self.wave_pairs >= crate::wave::MIN_WAVE_PAIRS && self.wave_dt > 0.0 {
            Some(self.wave_dx / self.wave_dt)
        } else {
            None
        }
    }

    /// Number of paired braking fronts the wave speed averages.
    pub fn wave_samples(&self) -> u64 {
        self.wave_pairs
    }

    /// Vehicle-states with spacing below `min_spacing` by more than
    /// [`OVERLAP_TOLERANCE`](crate::OVERLAP_TOLERANCE).
    pub fn overlaps(&self) -> u64 {
        self.overlaps
    }

    /// Vehicle-steps that ended at speed exactly 0.
    pub fn stopped_vehicle_steps(&self) -> u64 {
        self.stopped_vehicle_steps
    }

    /// Vehicle-steps taken.
    pub fn vehicle_steps(&self) -> u64 {
        self.vehicle_steps
    }

    /// Fraction of vehicle-steps that ended stopped (NaN before the first step).
    pub fn stopped_fraction(&self) -> f64 {
        if self.vehicle_steps == 0 {
            f64::NAN
        } else {
            self.stopped_vehicle_steps as f64 / self.vehicle_steps as f64
        }
    }
}
