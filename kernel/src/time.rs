//! Time: how a duration becomes a whole number of kernel steps.
//!
//! The kernel's step is the time gap `tau` itself and is never sub-stepped
//! (docs/model.md §2.3), so every duration a front door hands the kernel (the
//! host's `horizon` and `warmup`, an FMU master's communication step) must
//! be a whole number of steps. Both front doors ask [`whole_steps`], so they
//! cannot disagree on what "whole" means.

/// Relative tolerance of "a whole multiple of `time_gap`", in steps.
///
/// A duration `d` is `n` whole steps of `tau` when `|d / tau - n|` is at most
/// `STEP_TOLERANCE + 4 * f64::EPSILON * n`: one billionth of a step, relative
/// to `tau` and never to the duration (so a huge `tau` cannot swallow a whole
/// horizon), plus the rounding that decimal durations and the division
/// `d / tau` carry, a few ulps of `n`.
pub const STEP_TOLERANCE: f64 = 1e-9;

/// Largest step count [`whole_steps`] returns: `2^53`, the last integer up to
/// which every count is exact in an `f64`.
const MAX_EXACT_STEPS: f64 = 9_007_199_254_740_992.0;

/// The number of steps of `time_gap` in `duration`: `Some(n)` when
/// `duration` is a whole multiple `n >= 1` of `time_gap` within
/// [`STEP_TOLERANCE`], `None` otherwise (also for a duration shorter than
/// one step, a non-finite or non-positive argument, or more than `2^53`
/// steps). A run has at least one step; a zero duration (no warm-up, say) is
/// the caller's to allow.
///
/// ```
/// use stopgo_kernel::whole_steps;
/// assert_eq!(whole_steps(600.0, 1.5), Some(400));
/// assert_eq!(whole_steps(100.0, 1.5), None); // 66.67 steps
/// assert_eq!(whole_steps(1e-10, 1.5), None); // not even one step
/// assert_eq!(whole_steps(15.0, 1e308), None);
/// ```
pub fn whole_steps(duration: f64, time_gap: f64) -> Option<u64> {
    if !(duration.is_finite() && time_gap.is_finite() && time_gap > 0.0) {
        return None;
    }
    let ratio = duration / time_gap;
    let steps = libm::round(ratio);
    if !(1.0..=MAX_EXACT_STEPS).contains(&steps) {
        return None;
    }
    let allowed = STEP_TOLERANCE + 4.0 * f64::EPSILON * steps;
    if libm::fabs(ratio - steps) <= allowed {
        // 1 <= steps <= 2^53 and integral, so the conversion is exact.
        Some(steps as u64)
    } else {
        None
    }
}
