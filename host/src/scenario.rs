//! Scenario files: the raw, user-facing description of a simulation or batch.
//!
//! A [`Scenario`] is what a TOML file (or an embedded preset) says, field by
//! field, with every default taken from docs/model.md. It is deliberately loose
//! (integers are `i64`, road-specific fields are optional) so that a bad
//! value reaches [`crate::plan`] and is refused there with a message that
//! names the field, the value and the allowed range, instead of failing
//! inside the TOML parser. Data flow: file or preset -> `Scenario` (this
//! module, with `--set` overrides) -> [`Plan`](crate::plan::Plan) -> batches.
//!
//! Keys are the kernel's [`Field::name`](stopgo_kernel::Field::name) keys
//! wherever one exists, so a kernel validation message names the scenario
//! field the user wrote.

use crate::error::InputError;
use anyhow::{Context, Result};
use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt::{self, Write as _};
use stopgo_kernel::VehicleKind;

/// Open road behind an exogenous leader, or a ring.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum RoadKind {
    /// Lead-vehicle problem: leader 0, followers `1..=vehicles`.
    #[default]
    Open,
    /// Ring of `ring_length` m: vehicles `0..vehicles`.
    Ring,
}

/// Where the intelligent vehicles go (docs/model.md §6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PlacementKind {
    /// Uniform without replacement, redrawn for every run (the paper's method).
    #[default]
    Random,
    /// Evenly spread.
    Even,
    /// One consecutive, centred block.
    Block,
    /// The vehicle indices listed in `positions`.
    Explicit,
}

/// How a partially connected group aggregates spacings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Aggregation {
    /// The group's mean spacing (the paper's PCV/PCAV).
    #[default]
    Mean,
    /// The group's minimum spacing (cautious variant).
    Min,
}

/// A vehicle kind written by its short name (`"MAV"`, case-insensitive).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KindName(pub VehicleKind);

impl Serialize for KindName {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.0.name())
    }
}

impl<'de> Deserialize<'de> for KindName {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        VehicleKind::from_name(&name).map(KindName).ok_or_else(|| {
            de::Error::custom(format!(
                "kind `{name}` is invalid: allowed are {}",
                kind_names()
            ))
        })
    }
}

/// `"HV, AV, MAV, PCV, PCAV, FCV, FCAV"`.
pub fn kind_names() -> String {
    VehicleKind::ALL.map(VehicleKind::name).join(", ")
}

/// A real number that may be written as a TOML integer (`horizon = 3600`).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Real(pub f64);

impl Serialize for Real {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(self.0)
    }
}

impl<'de> Deserialize<'de> for Real {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Real;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Real, E> {
                Ok(Real(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Real, E> {
                Ok(Real(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Real, E> {
                Ok(Real(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}

/// The master seed: any `u64`. TOML integers stop at `i64::MAX`, so larger
/// seeds are written as strings (`seed = "18446744073709551615"` or hex
/// `"0xffffffffffffffff"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Seed(pub u64);

impl Default for Seed {
    fn default() -> Self {
        Seed(DEFAULT_SEED)
    }
}

/// The default master seed.
pub const DEFAULT_SEED: u64 = 1;

impl Serialize for Seed {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match i64::try_from(self.0) {
            Ok(v) => s.serialize_i64(v),
            Err(_) => s.serialize_str(&self.0.to_string()),
        }
    }
}

/// Parses a seed written as a decimal or `0x` hexadecimal string.
pub fn parse_seed(text: &str) -> Option<u64> {
    let t = text.trim();
    match t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
        Some(hex) => u64::from_str_radix(hex, 16).ok(),
        None => t.parse().ok(),
    }
}

impl<'de> Deserialize<'de> for Seed {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Seed;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("an integer 0 to 18446744073709551615 (as a string above i64::MAX)")
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Seed, E> {
                u64::try_from(v).map(Seed).map_err(|_| {
                    E::custom(format!(
                        "seed = {v} is invalid: allowed is 0 to 18446744073709551615"
                    ))
                })
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Seed, E> {
                Ok(Seed(v))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Seed, E> {
                parse_seed(v).map(Seed).ok_or_else(|| {
                    E::custom(format!(
                        "seed = \"{v}\" is invalid: allowed is 0 to 18446744073709551615, \
                         decimal or 0x hexadecimal"
                    ))
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// A scenario as written in a TOML file. Every field is optional in the
/// file; the defaults are those of docs/model.md (see [`FIELD_DOCS`] for each).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Short name, used for default output folders.
    pub name: String,
    /// One line on what the scenario is for.
    pub description: String,
    /// `"open"` or `"ring"`.
    pub road: RoadKind,
    /// Followers on the open road (the leader is extra), vehicles on the ring.
    pub vehicles: i64,
    /// Ring length `L`, m (ring only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ring_length: Option<Real>,
    /// Initial spacing `s0`, m (open road only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub initial_spacing: Option<Real>,
    /// The intelligent kind.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kind: Option<KindName>,
    /// Several intelligent kinds compared in one batch (replaces `kind`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kinds: Option<Vec<KindName>>,
    /// Market penetration rate `p` in `[0, 1]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mpr: Option<Real>,
    /// Several MPRs compared in one batch (replaces `mpr`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mprs: Option<Vec<Real>>,
    /// `"random"`, `"even"`, `"block"` or `"explicit"`.
    pub placement: PlacementKind,
    /// Vehicle indices of the intelligent vehicles (placement = "explicit").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub positions: Option<Vec<i64>>,
    /// Multi-anticipation depth `k` of MAVs.
    pub anticipation_depth: i64,
    /// `"mean"` or `"min"` for the partially connected group.
    pub group_aggregation: Aggregation,
    /// Noise intensity `sigma`, m/s.
    pub sigma: Real,
    /// Free-flow speed `u0`, m/s.
    pub free_flow_speed: Real,
    /// Jam spacing `s_j`, m.
    pub jam_spacing: Real,
    /// Time gap `tau`, s (also the step).
    pub time_gap: Real,
    /// Whether the collision guard is on.
    pub guard: bool,
    /// Guard distance `l_min`, m.
    pub min_spacing: Real,
    /// Simulated time, s: a whole multiple of `time_gap`.
    pub horizon: Real,
    /// Start of the metric window, s: a whole multiple of `time_gap`.
    pub warmup: Real,
    /// Monte Carlo runs per kind and MPR.
    pub runs: i64,
    /// Master seed.
    pub seed: Seed,
    /// Constant speed of the open road's leader, m/s (default `V(s0)`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub leader_speed: Option<Real>,
}

/// Default horizon, s (the paper leaves it open, docs/model.md §8): 800 steps, enough for the
/// 100-follower platoon's speed fluctuations to become stationary after the
/// warm-up (follower `n` is stationary after `n` steps).
pub const DEFAULT_HORIZON: f64 = 1200.0;
/// Default warm-up, s: 200 steps, twice the default platoon length.
pub const DEFAULT_WARMUP: f64 = 300.0;
/// Default ring length, m (experiment 5 of docs/model.md §8).
pub const DEFAULT_RING_LENGTH: f64 = 2500.0;

impl Default for Scenario {
    fn default() -> Self {
        let p = stopgo_kernel::Params::default();
        Self {
            name: "custom".into(),
            description: String::new(),
            road: RoadKind::Open,
            vehicles: 100,
            ring_length: None,
            initial_spacing: None,
            kind: None,
            kinds: None,
            mpr: None,
            mprs: None,
            placement: PlacementKind::Random,
            positions: None,
            anticipation_depth: p.anticipation_depth as i64,
            group_aggregation: Aggregation::Mean,
            // A scalar sigma until scenarios take tables: the default is one point.
            sigma: Real(p.sigma.points()[0].1),
            free_flow_speed: Real(p.free_flow_speed),
            jam_spacing: Real(p.jam_spacing),
            time_gap: Real(p.time_gap),
            guard: p.guard != stopgo_kernel::GuardMode::Off,
            min_spacing: Real(p.min_spacing),
            horizon: Real(DEFAULT_HORIZON),
            warmup: Real(DEFAULT_WARMUP),
            runs: 1,
            seed: Seed::default(),
            leader_speed: None,
        }
    }
}

/// Each field's key and documentation (with its default), in file order.
/// `scenario show` prints these as comments; the README points here.
pub const FIELD_DOCS: &[(&str, &str)] = &[
    (
        "name",
        "Short name; default output folders are named after it.",
    ),
    ("description", "One line on what the scenario is for."),
    (
        "road",
        "\"open\" (leader 0 at constant speed, followers 1..=vehicles) or \"ring\" (vehicles 0..vehicles-1). Default \"open\".",
    ),
    (
        "vehicles",
        "Followers on the open road (the leader is extra), vehicles on the ring. 1 to 2048. Default 100.",
    ),
    (
        "ring_length",
        "Ring length L in m (ring only). Default 2500.0 (docs/model.md §8, experiment 5).",
    ),
    (
        "initial_spacing",
        "Initial spacing s0 in m (open road only); followers start at V(s0). Default 22.0.",
    ),
    (
        "kind",
        "Intelligent kind: HV, AV, MAV, PCV, PCAV, FCV, FCAV. Default \"HV\" (all human-driven).",
    ),
    (
        "kinds",
        "Several kinds compared in one batch, with common random numbers; replaces kind. HV is the all-HV baseline.",
    ),
    (
        "mpr",
        "Market penetration rate p in [0, 1]: round(p * vehicles) intelligent vehicles. Default 0.0.",
    ),
    (
        "mprs",
        "Several MPRs compared in one batch; replaces mpr. The batch is every kind at every MPR.",
    ),
    (
        "placement",
        "\"random\" (redrawn each run), \"even\", \"block\" or \"explicit\" (see positions). Default \"random\".",
    ),
    (
        "positions",
        "Vehicle indices of the intelligent vehicles, for placement = \"explicit\" (mpr is then ignored).",
    ),
    (
        "anticipation_depth",
        "MAV anticipation depth k: mean of own and k-1 leaders' spacings; 1 to 16. Default 2.",
    ),
    (
        "group_aggregation",
        "Partially connected group: \"mean\" spacing or cautious \"min\". Default \"mean\".",
    ),
    (
        "sigma",
        "Noise intensity sigma of noisy kinds (HV, PCV, FCV), m/s, >= 0. Default 0.25.",
    ),
    (
        "free_flow_speed",
        "Free-flow speed u0, m/s, > 0. Default 25.0.",
    ),
    ("jam_spacing", "Jam spacing s_j, m, > 0. Default 7.5."),
    (
        "time_gap",
        "Time gap tau, s, > 0; it is also the simulation step. Default 1.5.",
    ),
    (
        "guard",
        "Collision guard: true is the exact guard (a vehicle ends at least min_spacing behind \
         where its leader ends; activations are counted), false the literal formulas. Default true.",
    ),
    (
        "min_spacing",
        "Guard distance l_min, m, > 0; also the overlap threshold. Default 5.0.",
    ),
    (
        "horizon",
        "Simulated time in s; must be a whole multiple of time_gap (no rounding). Default 1200.0.",
    ),
    (
        "warmup",
        "Start of the per-vehicle metric window in s, a whole multiple of time_gap, <= horizon. Default 300.0.",
    ),
    (
        "runs",
        "Monte Carlo runs per kind and MPR, 1 to 1000000. Run k of every kind sees the same noise. Default 1.",
    ),
    (
        "seed",
        "Master seed, 0 to 2^64-1 (above 2^63-1 write it as a string). Default 1.",
    ),
    (
        "leader_speed",
        "Constant speed of the open road's leader, m/s, >= 0. Default V(initial_spacing).",
    ),
];

impl Scenario {
    /// Parses TOML text; `origin` names the source in error messages.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self> {
        toml::from_str(text)
            .map_err(|e| InputError::new(format!("{origin}: {}", describe(&e, text))))
            .with_context(|| format!("reading scenario {origin}"))
    }

    /// Applies `key=value` overrides (from `--set`). The value is parsed as a
    /// TOML value; bare words are taken as strings (`kind=MAV`) and bare
    /// lists as lists of strings (`kinds=[AV,MAV]`). Setting `kind` clears
    /// `kinds` and vice versa (likewise `mpr` and `mprs`): both are spellings
    /// of one setting, and the command line replaces the file's.
    pub fn apply_overrides(&self, overrides: &[(String, String)]) -> Result<Self> {
        if overrides.is_empty() {
            return Ok(self.clone());
        }
        let mut table = toml::Table::try_from(self).context("serialising the scenario")?;
        for (key, raw) in overrides {
            let value = parse_override_value(raw);
            for (a, b) in [("kind", "kinds"), ("mpr", "mprs")] {
                if key == a {
                    table.remove(b);
                } else if key == b {
                    table.remove(a);
                }
            }
            table.insert(key.clone(), value);
        }
        let text = toml::to_string(&table).context("serialising the scenario")?;
        toml::from_str(&text).map_err(|e| {
            let keys: Vec<String> = overrides.iter().map(|(k, v)| format!("{k}={v}")).collect();
            InputError::new(format!("--set {}: {}", keys.join(" "), describe(&e, &text))).into()
        })
    }

    /// The scenario as commented TOML, ready to copy and edit: every field
    /// with its documentation, fields that do not apply commented out.
    pub fn to_commented_toml(&self) -> Result<String> {
        let table = toml::Table::try_from(self).context("serialising the scenario")?;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# stopgo scenario. Every field is optional; defaults are docs/model.md's."
        );
        let _ = writeln!(out, "# Run it with: stopgo mc FILE.toml   (or stopgo run)");
        for (key, doc) in FIELD_DOCS {
            let _ = writeln!(out, "\n# {doc}");
            match table.get(*key) {
                Some(v) => {
                    let _ = writeln!(out, "{key} = {v}");
                }
                None => {
                    let example = match *key {
                        "ring_length" => "2500.0".to_string(),
                        "initial_spacing" => "22.0".to_string(),
                        "kind" => "\"HV\"".to_string(),
                        "kinds" => "[\"HV\", \"MAV\"]".to_string(),
                        "mpr" => "0.0".to_string(),
                        "mprs" => "[0.01, 0.02]".to_string(),
                        "positions" => "[50]".to_string(),
                        "leader_speed" => "10.0".to_string(),
                        _ => String::new(),
                    };
                    let _ = writeln!(out, "# {key} = {example}");
                }
            }
        }
        Ok(out)
    }
}

/// A TOML error as `key = value is invalid: reason`, naming the field from
/// the line the error points at (the parser's own message names the type or
/// variant, not always the key).
fn describe(error: &toml::de::Error, text: &str) -> String {
    let message = error.message().trim();
    let line = error.span().and_then(|span| {
        let start = text[..span.start.min(text.len())]
            .rfind('\n')
            .map_or(0, |i| i + 1);
        text[start..].lines().next()
    });
    match line.and_then(|l| l.split_once('=')) {
        Some((key, value)) if !key.trim().is_empty() && !key.contains('[') => {
            format!("{} = {} is invalid: {message}", key.trim(), value.trim())
        }
        _ => message.to_string(),
    }
}

fn parse_override_value(raw: &str) -> toml::Value {
    if let Ok(mut t) = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        && let Some(v) = t.remove("v")
    {
        return v;
    }
    let trimmed = raw.trim();
    if let Some(inner) = trimmed.strip_prefix('[').and_then(|s| s.strip_suffix(']')) {
        let items = inner
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| {
                let quoted = format!("v = {s}");
                toml::from_str::<toml::Table>(&quoted)
                    .ok()
                    .and_then(|mut t| t.remove("v"))
                    .unwrap_or_else(|| toml::Value::String(s.to_string()))
            })
            .collect();
        return toml::Value::Array(items);
    }
    toml::Value::String(trimmed.to_string())
}

/// Splits `key=value` (for `--set`).
pub fn parse_key_value(text: &str) -> Result<(String, String), String> {
    match text.split_once('=') {
        Some((k, v)) if !k.trim().is_empty() => Ok((k.trim().to_string(), v.to_string())),
        _ => Err(format!("`{text}` is not key=value")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integers_are_accepted_as_reals() {
        let s = Scenario::from_toml("horizon = 3600\nsigma = 0", "test").unwrap();
        assert_eq!(s.horizon, Real(3600.0));
        assert_eq!(s.sigma, Real(0.0));
    }

    #[test]
    fn unknown_fields_are_rejected() {
        let e = Scenario::from_toml("vehicle = 3", "t").unwrap_err();
        assert!(
            format!("{e:#}").contains("unknown field `vehicle`"),
            "{e:#}"
        );
    }

    #[test]
    fn overrides_parse_bare_words_and_lists() {
        let s = Scenario::default()
            .apply_overrides(&[
                ("kinds".into(), "[av, MAV]".into()),
                ("mpr".into(), "0.02".into()),
                ("road".into(), "ring".into()),
            ])
            .unwrap();
        assert_eq!(
            s.kinds,
            Some(vec![KindName(VehicleKind::Av), KindName(VehicleKind::Mav)])
        );
        assert_eq!(s.mpr, Some(Real(0.02)));
        assert_eq!(s.road, RoadKind::Ring);
        let s = s
            .apply_overrides(&[("kind".into(), "FCAV".into())])
            .unwrap();
        assert_eq!(s.kinds, None);
        assert_eq!(s.kind, Some(KindName(VehicleKind::Fcav)));
    }

    #[test]
    fn large_seeds_round_trip_as_strings() {
        let s = Scenario::default()
            .apply_overrides(&[("seed".into(), "18446744073709551615".into())])
            .unwrap();
        assert_eq!(s.seed, Seed(u64::MAX));
        let text = s.to_commented_toml().unwrap();
        assert_eq!(Scenario::from_toml(&text, "t").unwrap(), s);
        assert_eq!(parse_seed("0x10"), Some(16));
    }

    #[test]
    fn kernel_field_names_are_scenario_keys() {
        use stopgo_kernel::Field;
        let keys: Vec<&str> = FIELD_DOCS.iter().map(|(k, _)| *k).collect();
        for field in [
            Field::Vehicles,
            Field::RingLength,
            Field::InitialSpacing,
            Field::FreeFlowSpeed,
            Field::JamSpacing,
            Field::TimeGap,
            Field::Sigma,
            Field::MinSpacing,
            Field::AnticipationDepth,
            Field::Mpr,
            Field::Positions,
            Field::LeaderSpeed,
        ] {
            assert!(keys.contains(&field.name()), "{}", field.name());
        }
    }

    #[test]
    fn every_field_is_documented_once() {
        let table = toml::Table::try_from(Scenario {
            ring_length: Some(Real(1.0)),
            initial_spacing: Some(Real(1.0)),
            kind: Some(KindName(VehicleKind::Hv)),
            kinds: Some(vec![]),
            mpr: Some(Real(0.0)),
            mprs: Some(vec![]),
            positions: Some(vec![]),
            leader_speed: Some(Real(1.0)),
            ..Scenario::default()
        })
        .unwrap();
        let documented: Vec<&str> = FIELD_DOCS.iter().map(|(k, _)| *k).collect();
        let mut keys: Vec<&str> = table.keys().map(String::as_str).collect();
        keys.sort_unstable();
        let mut sorted = documented.clone();
        sorted.sort_unstable();
        assert_eq!(keys, sorted);
    }
}
