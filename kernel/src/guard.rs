//! The collision guard: how a step's unguarded new speeds become final ones.
//!
//! The step (in [`sim`](crate::sim)) first computes every vehicle's
//! *unguarded* new speed `u[n]` from the formula of docs/model.md §2, then
//! the guard of [`GuardMode`](crate::GuardMode) decides the final speeds
//! (docs/model.md §2.1):
//!
//! - `Exact` (the default): the least intervention that keeps every spacing
//!   at `t + tau` at or above `l_min`. With `v[n-1]` the leader's *final* new
//!   speed,
//!
//!   ```text
//!   v[n] = min(u[n], max(0, (s[n](t) - l_min) / tau + v[n-1]))
//!   ```
//!
//!   On the open road this is resolved front to back, starting from the
//!   exogenous leader's new speed. On the ring it starts at an *anchor*: the
//!   first vehicle in index order with `u[a] <= max(0, (s[a](t) - l_min) /
//!   tau)`. Such a vehicle is safe even if its leader stops, so its speed is
//!   final whatever the leader does; the vehicles `a+1, a+2, ...` are then
//!   resolved once around the ring. The same test makes the resolution cheap
//!   and exact: since `v[n-1] >= 0` and rounding is monotone, `u[n] <=
//!   max(0, g)` implies `u[n] <= max(0, g + v[n-1])` for `g = (s[n] - l_min)
//!   / tau`, so such a vehicle keeps `u[n]` bit for bit and only the others
//!   (the *candidates*) read their leader's final speed. For the same reason
//!   every anchor gives the same result. When every vehicle of the ring is a
//!   candidate there is no anchor: that step applies the conservative cap to
//!   every vehicle and counts a *fallback*.
//! - `Conservative`: `v[n] = min(u[n], max(0, (s[n](t) - l_min) / tau))`, no
//!   vehicle passes the point `l_min` behind where its leader was at `t`.
//! - `Off`: `v[n] = u[n]`; overlaps are detected and counted by the step.
//!
//! Every speed a guard lowers counts as one activation. The candidate test is
//! done inside the step's vectorised update; this module holds the serial
//! part that runs only on steps with candidates. O(N) per step, deterministic,
//! allocation-free.

use crate::config::Params;
use crate::math::min;

/// What the exact resolution did in one step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub(crate) struct Resolution {
    /// Speeds the guard lowered.
    pub(crate) activations: u64,
    /// Whether the ring had no anchor, so the conservative cap was applied.
    pub(crate) fallback: bool,
}

/// Whether a vehicle with unguarded new speed `u` and spacing `spacing` is
/// safe even if its leader stops: `u <= max(0, (s - l_min) / tau)`.
#[inline(always)]
pub(crate) fn is_safe_alone(p: &Params, spacing: f64, u: f64) -> bool {
    u <= p.guard_speed(spacing)
}

/// The exact guard's final speed of one vehicle, given its unguarded new
/// speed `u` and its leader's final new speed: `u` itself when it is safe
/// alone, else `min(u, max(0, (s - l_min) / tau + v_leader))` (the same value
/// in both cases; the test only spares the dependency on the leader).
#[inline(always)]
pub(crate) fn exact_speed(p: &Params, spacing: f64, u: f64, leader_speed: f64) -> f64 {
    if is_safe_alone(p, spacing, u) {
        u
    } else {
        min(u, p.exact_guard_speed(spacing, leader_speed))
    }
}

/// Resolves the exact guard in place: on entry `speed` holds the unguarded
/// new speeds `u`, on return the final ones. `leader_speed` is the open
/// road's exogenous leader's new speed, or `None` on the ring (where slot 0
/// follows the last slot). `spacing` is the state at `t`.
pub(crate) fn resolve_exact(
    p: &Params,
    spacing: &[f64],
    speed: &mut [f64],
    leader_speed: Option<f64>,
) -> Resolution {
    let n = speed.len();
    let spacing = &spacing[..n];
    let mut activations = 0u64;
    let (start, mut ahead) = match leader_speed {
        Some(leader) => (0, leader),
        None => match (0..n).find(|&i| is_safe_alone(p, spacing[i], speed[i])) {
            // Resolve a + 1, ..., a + n - 1 (mod n); the anchor keeps its u.
            Some(anchor) => (anchor + 1, speed[anchor]),
            None => return conservative_fallback(p, spacing, speed),
        },
    };
    let count = if leader_speed.is_some() { n } else { n - 1 };
    let mut i = if start == n { 0 } else { start };
    for _ in 0..count {
        let u = speed[i];
        let v = exact_speed(p, spacing[i], u, ahead);
        activations += u64::from(v < u);
        speed[i] = v;
        ahead = v;
        i += 1;
        if i == n {
            i = 0;
        }
    }
    Resolution {
        activations,
        fallback: false,
    }
}

/// No anchor on the ring: every vehicle needs its leader to move, so this
/// step applies the conservative cap to all of them.
fn conservative_fallback(p: &Params, spacing: &[f64], speed: &mut [f64]) -> Resolution {
    let mut activations = 0u64;
    for (v, &s) in speed.iter_mut().zip(spacing) {
        let capped = min(*v, p.guard_speed(s));
        activations += u64::from(capped < *v);
        *v = capped;
    }
    Resolution {
        activations,
        fallback: true,
    }
}
