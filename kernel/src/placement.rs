//! Placement of the intelligent vehicles among the human-driven ones.
//!
//! Runs once, in `Sim::new`, on the slot array (slot `i` is follower `i + 1`
//! on the open road, vehicle `i` on the ring). Random placement draws from the
//! run's placement stream, never from the noise stream, so that where the
//! intelligent vehicles go does not change the noise anyone sees.

use crate::config::{Fleet, Placement, Road, VehicleKind};
use crate::error::ConfigError;
use rand_core::Rng;

/// The smallest vehicle index that may be intelligent: follower 1 on the open
/// road (the leader has no kind), vehicle 0 on the ring.
pub const fn first_index(road: Road) -> usize {
    match road {
        Road::Open { .. } => 1,
        Road::Ring { .. } => 0,
    }
}

/// Checks explicit indices: each in range, none repeated. O(k^2) in the
/// number of indices, without allocation; it runs once per configuration.
pub fn check_explicit(indices: &[usize], road: Road, vehicles: usize) -> Result<(), ConfigError> {
    let min = first_index(road);
    let max = min + vehicles - 1;
    for (j, &index) in indices.iter().enumerate() {
        if index < min || index > max {
            return Err(ConfigError::PositionOutOfRange { index, min, max });
        }
        if indices[..j].contains(&index) {
            return Err(ConfigError::PositionRepeated { index });
        }
    }
    Ok(())
}

/// Fills `kinds` (one entry per slot, already validated config) with HVs and
/// the fleet's intelligent vehicles.
pub fn place<R: Rng>(kinds: &mut [VehicleKind], fleet: &Fleet<'_>, road: Road, rng: &mut R) {
    kinds.fill(VehicleKind::Hv);
    let n = kinds.len();
    let k = fleet.intelligent_count(n).min(n);
    let kind = fleet.kind;
    match fleet.placement {
        Placement::Random => {
            // Knuth's selection sampling (Algorithm S): slot i is taken with
            // probability (still needed) / (still available), which makes
            // every k-subset equally likely and needs no scratch memory.
            let mut needed = k as u64;
            for (i, slot) in kinds.iter_mut().enumerate() {
                if needed == 0 {
                    break;
                }
                if below(rng, (n - i) as u64) < needed {
                    *slot = kind;
                    needed -= 1;
                }
            }
        }
        Placement::Even => {
            for j in 0..k {
                kinds[(2 * j + 1) * n / (2 * k)] = kind;
            }
        }
        Placement::Block => {
            let start = (n - k) / 2;
            kinds[start..start + k].fill(kind);
        }
        Placement::Explicit(indices) => {
            let first = first_index(road);
            for &index in indices {
                kinds[index - first] = kind;
            }
        }
    }
}

/// An unbiased integer in `0..bound` (`bound > 0`) by Lemire's
/// multiply-and-reject method: integer arithmetic only, so bit-exact.
pub fn below<R: Rng>(rng: &mut R, bound: u64) -> u64 {
    let mut m = u128::from(rng.next_u64()) * u128::from(bound);
    if (m as u64) < bound {
        let threshold = bound.wrapping_neg() % bound;
        while (m as u64) < threshold {
            m = u128::from(rng.next_u64()) * u128::from(bound);
        }
    }
    (m >> 64) as u64
}
