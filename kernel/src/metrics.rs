//! Metric accumulators, updated by the kernel as it steps (docs/model.md §7).
//!
//! Nothing here allocates: per-vehicle statistics live in fixed-capacity
//! arrays next to the state. The host reads them after a run (vehicle-to-
//! vehicle curves) or after every step (cross-vehicle spread over time) and
//! reduces runs into Monte Carlo estimates.

use heapless::Vec;

/// Streaming statistics of one run.
///
/// The per-vehicle speed mean and std cover the window: the states at steps
/// `warmup_steps, warmup_steps + 1, ...` (both ends included). The counters
/// cover the whole run: the minimum spacing every state from the initial
/// one; guard activations, overlaps and stopped vehicle-steps every step.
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
    /// Vehicle-states with spacing below `min_spacing` (only possible with the guard off).
    pub(crate) overlaps: u64,
    /// Vehicle-steps that ended with speed exactly 0.
    pub(crate) stopped_vehicle_steps: u64,
    /// Vehicle-steps taken.
    pub(crate) vehicle_steps: u64,
}

impl<const CAP: usize> Metrics<CAP> {
    pub(crate) const fn new() -> Self {
        Self {
            window_count: 0,
            speed_mean: Vec::new(),
            speed_m2: Vec::new(),
            min_spacing: f64::INFINITY,
            guard_activations: 0,
            overlaps: 0,
            stopped_vehicle_steps: 0,
            vehicle_steps: 0,
        }
    }

    /// Empties the accumulators for a run of `vehicles` vehicles, in place.
    pub(crate) fn reset(&mut self, vehicles: usize) {
        // The caller validated vehicles <= CAP, so these cannot fail.
        self.speed_mean.clear();
        let _ = self.speed_mean.resize(vehicles, 0.0);
        self.speed_m2.clear();
        let _ = self.speed_m2.resize(vehicles, 0.0);
        self.window_count = 0;
        self.min_spacing = f64::INFINITY;
        self.guard_activations = 0;
        self.overlaps = 0;
        self.stopped_vehicle_steps = 0;
        self.vehicle_steps = 0;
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
