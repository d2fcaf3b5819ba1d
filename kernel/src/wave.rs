//! The wave-speed estimator: how fast stop-and-go waves travel along the road.
//!
//! Newell's model moves every disturbance in congestion back one vehicle and
//! `s_j` metres per `tau`: below free-flow speed and above 0, `x[n](t + tau)
//! = x[n-1](t) - s_j`, so the follower's trajectory is its leader's shifted
//! by `(tau, -s_j)` and the wave speed is `-s_j / tau` relative to the road
//! ([`Params::newell_wave_speed`]: -5 m/s = -18 km/h by default). The kernel
//! measures it per run, O(N) per step and allocation-free, from *braking
//! fronts* (docs/model.md §7.1):
//!
//! 1. **Front.** A vehicle crosses a braking front when its speed falls
//!    through [`FRONT_SPEED_FRACTION`]` * u0` (12.5 m/s by default) during a
//!    step, from one state to the next. The crossing time is interpolated
//!    linearly between the two speeds, and the crossing position linearly
//!    between the two positions (the vehicle moves at its new speed during
//!    the step). The middle of `[0, u0]` is crossed by every stop-and-go wave,
//!    whose speeds run from near `u0` down to 0, and it is as far as possible
//!    from both clamps, where a follower stops copying its leader exactly.
//! 2. **Hysteresis.** After a front the vehicle is disarmed until its speed
//!    is back at [`FRONT_REARM_FRACTION`]` * u0` (15 m/s) or above; a vehicle
//!    starts armed when its initial speed is. Without it, noise around the
//!    threshold would make one passage count several times. The 2.5 m/s band
//!    is 7 standard deviations of the default one-step speed jitter
//!    `sigma * sqrt(2)`.
//! 3. **Pair.** A front of vehicle `n` is paired with the latest front of its
//!    leader `n-1` when that one is at most [`PAIR_WINDOW_STEPS`]` * tau`
//!    earlier (and strictly earlier): the wave takes `tau` per vehicle, so
//!    an older front belongs to another wave. The pair gives `dx = x[n] -
//!    x[n-1]` (on the ring across the seam, with the leader's position plus
//!    `L`) and `dt = t[n] - t[n-1]`. The open road's exogenous leader has no
//!    fronts, so follower 1 is never paired.
//! 4. **Estimate.** The wave speed is `sum(dx) / sum(dt)` over all pairs of
//!    the run (from the first step, like the other counters; a ratio of sums,
//!    so that pairs weigh by their duration, not by their noise), in m/s
//!    relative to the road, negative upstream. With fewer than
//!    [`MIN_WAVE_PAIRS`] pairs the run has no wave to measure and the
//!    estimate is `None`: in free flow nobody brakes through the threshold.
//!
//! Without noise the estimate is `-s_j / tau` up to rounding wherever every
//! vehicle copies its leader (checked in the tests); noise adds jitter to
//! each pair, which the ratio of sums averages. The host's wave-front figure
//! uses [`braking_front`], [`Front::at`] and [`pair`] so that it draws the
//! same fronts the estimate uses.

use crate::config::Params;

/// The speed threshold of a braking front, as a fraction of `u0`.
pub const FRONT_SPEED_FRACTION: f64 = 0.5;
/// The speed, as a fraction of `u0`, at which a vehicle is armed again after a front.
pub const FRONT_REARM_FRACTION: f64 = 0.6;
/// How many time gaps a leader's front may precede its follower's and still pair.
pub const PAIR_WINDOW_STEPS: f64 = 3.0;
/// Fewest front pairs for which a run reports a wave speed.
pub const MIN_WAVE_PAIRS: u64 = 20;

/// The two speeds of the front definition for some parameters, m/s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrontThresholds {
    /// A front is crossed when the speed falls below this.
    pub speed: f64,
    /// A vehicle is armed again when its speed is at least this.
    pub rearm: f64,
}

impl FrontThresholds {
    /// The thresholds for `params`: [`FRONT_SPEED_FRACTION`] and
    /// [`FRONT_REARM_FRACTION`] of the free-flow speed.
    pub fn new(params: &Params) -> Self {
        Self {
            speed: FRONT_SPEED_FRACTION * params.free_flow_speed,
            rearm: FRONT_REARM_FRACTION * params.free_flow_speed,
        }
    }

    /// Whether a vehicle starting at `speed` starts armed.
    pub fn armed_at(&self, speed: f64) -> bool {
        speed >= self.rearm
    }
}

/// One vehicle over one step, from speed `before` (state at `t`) to `after`
/// (state at `t + tau`), `armed` as it was at `t`: returns whether it is
/// armed at `t + tau` and, when it crossed a front during the step, the
/// fraction of the step at which its speed passed the threshold, in `[0, 1)`.
///
/// A front needs `before >= threshold > after`; an armed vehicle's speed is
/// always at or above the threshold anyway (it fires as soon as it falls
/// below), but the test keeps the fraction finite for any input.
#[inline]
pub fn braking_front(
    thresholds: &FrontThresholds,
    armed: bool,
    before: f64,
    after: f64,
) -> (bool, Option<f64>) {
    if crosses_front(thresholds, armed, before, after) {
        (false, Some(front_fraction(thresholds, before, after)))
    } else {
        (armed || after >= thresholds.rearm, None)
    }
}

/// Whether [`braking_front`] finds a front: `armed && before >= threshold >
/// after`. Branch-free, so the lock-step kernel tests all lanes at once.
#[inline(always)]
pub(crate) fn crosses_front(
    thresholds: &FrontThresholds,
    armed: bool,
    before: f64,
    after: f64,
) -> bool {
    armed & (before >= thresholds.speed) & (after < thresholds.speed)
}

/// The fraction of the step at which a front was crossed (see [`braking_front`]).
#[inline(always)]
pub(crate) fn front_fraction(thresholds: &FrontThresholds, before: f64, after: f64) -> f64 {
    (before - thresholds.speed) / (before - after)
}

/// Where and when a vehicle crossed a front.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Front {
    /// Time of the crossing, s from the start of the run.
    pub time: f64,
    /// Position of the vehicle at the crossing, m (never wrapped).
    pub position: f64,
}

impl Front {
    /// The front crossed at `fraction` of the step that ended at step
    /// `step_after` (>= 1), where the vehicle arrived at `position_after`
    /// with speed `speed_after`: time `(step_after - 1 + fraction) * tau`,
    /// position `position_after - (1 - fraction) * tau * speed_after`.
    #[inline]
    pub fn at(
        step_after: u64,
        fraction: f64,
        position_after: f64,
        speed_after: f64,
        time_gap: f64,
    ) -> Self {
        Self::in_step(
            (step_after - 1) as f64,
            fraction,
            position_after,
            speed_after,
            time_gap,
        )
    }

    /// [`Front::at`] with the step's start `step_after - 1` already in
    /// floating point (the lock-step kernel converts it once per step, not
    /// once per front).
    #[inline(always)]
    pub(crate) fn in_step(
        step_start: f64,
        fraction: f64,
        position_after: f64,
        speed_after: f64,
        time_gap: f64,
    ) -> Self {
        Self {
            time: (step_start + fraction) * time_gap,
            position: position_after - (1.0 - fraction) * time_gap * speed_after,
        }
    }
}

/// Pairs a follower's front with its leader's latest one: `Some((dx, dt))`
/// when the leader's is strictly earlier and at most [`PAIR_WINDOW_STEPS`]
/// time gaps earlier. On the ring, pass the leader's position as seen from
/// the follower (plus `L` across the seam).
#[inline]
pub fn pair(leader: Front, follower: Front, time_gap: f64) -> Option<(f64, f64)> {
    let dt = follower.time - leader.time;
    if dt > 0.0 && dt <= PAIR_WINDOW_STEPS * time_gap {
        Some((follower.position - leader.position, dt))
    } else {
        None
    }
}

/// No front yet: its time is so early that no pair window reaches it.
pub(crate) const NO_FRONT: Front = Front {
    time: f64::NEG_INFINITY,
    position: 0.0,
};
