//! The embedded scenarios: the six experiments of docs/model.md §8.
//!
//! Each preset is a TOML file under `host/scenarios/`, compiled into the
//! binary, so `stopgo paper` needs nothing on disk and `stopgo scenario show
//! NAME` prints a file to copy. The paper does not state horizons or
//! warm-ups (docs/model.md §8); each file says what it chose and why.

use crate::scenario::Scenario;
use anyhow::Result;

/// `(name, TOML text)` of every preset, in experiment order.
pub const PRESETS: &[(&str, &str)] = &[
    (
        "exp1-open-trajectories",
        include_str!("../scenarios/exp1-open-trajectories.toml"),
    ),
    (
        "exp2-open-one-at-50",
        include_str!("../scenarios/exp2-open-one-at-50.toml"),
    ),
    (
        "exp3-open-one-random",
        include_str!("../scenarios/exp3-open-one-random.toml"),
    ),
    (
        "exp4-open-mpr",
        include_str!("../scenarios/exp4-open-mpr.toml"),
    ),
    (
        "exp5-ring-trajectories",
        include_str!("../scenarios/exp5-ring-trajectories.toml"),
    ),
    (
        "exp6-ring-mpr",
        include_str!("../scenarios/exp6-ring-mpr.toml"),
    ),
];

/// The preset called `name` (or `expN`, its experiment number), if any.
pub fn find(name: &str) -> Option<(&'static str, &'static str)> {
    PRESETS
        .iter()
        .copied()
        .find(|(n, _)| *n == name || n.split('-').next() == Some(name))
}

/// Parses the preset called `name`.
pub fn load(name: &str) -> Option<Result<Scenario>> {
    find(name).map(|(n, text)| Scenario::from_toml(text, &format!("preset {n}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::Plan;

    #[test]
    fn every_preset_is_valid_and_named_after_itself() {
        for (name, _) in PRESETS {
            let s = load(name).unwrap().unwrap();
            assert_eq!(&s.name, name);
            Plan::new(&s).unwrap();
        }
        assert_eq!(find("exp4").unwrap().0, "exp4-open-mpr");
        assert!(find("exp7").is_none());
    }
}
