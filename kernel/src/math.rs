//! Compare-select minimum and maximum for the hot path.
//!
//! `f64::min`/`max` must honour NaN, which costs several instructions each;
//! no state of a validated simulation holds a NaN, so a plain compare-select
//! (one `minsd`/`maxsd` on x86_64) gives the same values. Every operand is an
//! IEEE-754 operation with one rounding, so results are identical on all
//! targets.

/// The larger of `a` and `b` (`b` when they compare equal).
#[inline(always)]
pub(crate) fn max(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// The smaller of `a` and `b` (`b` when they compare equal).
#[inline(always)]
pub(crate) fn min(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}
