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
use serde::de::{self, DeserializeOwned, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt::{self, Write as _};
use stopgo_kernel::{GuardMode, VehicleKind};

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

/// A float in short form for messages and labels (`1e308`, not 309
/// digits): the kernel's [`Short`](stopgo_kernel::error::Short), the one
/// definition the CLI, the FMU and the kernel's own errors share.
pub fn short(v: f64) -> String {
    stopgo_kernel::error::Short(v).to_string()
}

/// Longest echo of user input in a message, characters.
pub const MAX_ECHO: usize = stopgo_kernel::error::ECHO_LIMIT;

/// `text`, cut to [`MAX_ECHO`] characters with a note of how much was cut
/// (the kernel's [`Echo`](stopgo_kernel::error::Echo)).
pub fn echo(text: &str) -> String {
    stopgo_kernel::error::Echo(text).to_string()
}

/// The value of one scenario field as its own type: what one arm sees.
pub trait ParamValue: Clone + PartialEq + fmt::Debug + Serialize + DeserializeOwned {
    /// Whether ranges and `follow` are allowed (numbers only).
    const NUMERIC: bool = false;
    /// Whether the array `v` is one value rather than a list of values
    /// (a sigma table is an array of points).
    fn is_single_array(_v: &[toml::Value]) -> bool {
        false
    }
    /// The value of a range point or a followed number (integers round to
    /// the nearest).
    fn from_number(_x: f64) -> Option<Self> {
        None
    }
    /// The value as a number, when it is one (for `follow`).
    fn as_number(&self) -> Option<f64> {
        None
    }
    /// Short text for labels, file names and CSV cells (never a comma).
    fn text(&self) -> String;
}

impl ParamValue for Real {
    const NUMERIC: bool = true;
    fn from_number(x: f64) -> Option<Self> {
        Some(Real(x))
    }
    fn as_number(&self) -> Option<f64> {
        Some(self.0)
    }
    fn text(&self) -> String {
        short(self.0)
    }
}

impl ParamValue for i64 {
    const NUMERIC: bool = true;
    fn from_number(x: f64) -> Option<Self> {
        let r = x.round();
        (r.is_finite() && r.abs() < 9.0e15).then_some(r as i64)
    }
    fn as_number(&self) -> Option<f64> {
        Some(*self as f64)
    }
    fn text(&self) -> String {
        self.to_string()
    }
}

/// The collision guard's mode (docs/model.md §2.1): `"exact"`,
/// `"conservative"` or `"off"`, or the old boolean (`true` = exact, `false`
/// = off), kept as written so that a file reads back the same.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GuardSetting {
    /// `guard = true` or `false`.
    Bool(bool),
    /// `guard = "exact"` and so on.
    Mode(GuardMode),
}

impl GuardSetting {
    /// The kernel's mode.
    pub fn mode(self) -> GuardMode {
        match self {
            GuardSetting::Bool(b) => GuardMode::from_bool(b),
            GuardSetting::Mode(m) => m,
        }
    }
}

impl Serialize for GuardSetting {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            GuardSetting::Bool(b) => s.serialize_bool(*b),
            GuardSetting::Mode(m) => s.serialize_str(m.name()),
        }
    }
}

impl<'de> Deserialize<'de> for GuardSetting {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = GuardSetting;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(GUARD_ALLOWED)
            }
            fn visit_bool<E: de::Error>(self, v: bool) -> Result<GuardSetting, E> {
                Ok(GuardSetting::Bool(v))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<GuardSetting, E> {
                GuardMode::from_name(v)
                    .map(GuardSetting::Mode)
                    .ok_or_else(|| {
                        E::custom(format!(
                            "guard `{}` is invalid: allowed is {GUARD_ALLOWED}",
                            echo(v)
                        ))
                    })
            }
        }
        d.deserialize_any(V)
    }
}

/// What `guard` accepts, for messages.
pub const GUARD_ALLOWED: &str =
    "\"exact\", \"conservative\", \"off\", true (= exact) or false (= off)";

impl ParamValue for GuardSetting {
    fn text(&self) -> String {
        match self {
            GuardSetting::Bool(b) => b.to_string(),
            GuardSetting::Mode(m) => m.name().to_string(),
        }
    }
}

impl ParamValue for KindName {
    fn text(&self) -> String {
        self.0.name().to_string()
    }
}

impl ParamValue for PlacementKind {
    fn text(&self) -> String {
        enum_text(self)
    }
}

impl ParamValue for Aggregation {
    fn text(&self) -> String {
        enum_text(self)
    }
}

fn enum_text<T: Serialize>(v: &T) -> String {
    match toml::Value::try_from(v) {
        Ok(toml::Value::String(s)) => s,
        _ => format!("{v:?}", v = toml::Value::try_from(v).ok()),
    }
}

/// The noise intensity: one number, or a table of `(speed m/s, sigma m/s)`
/// points interpolated linearly at each vehicle's speed (docs/model.md
/// §2.2), written `[[0.0, 0.1], [10.0, 0.25]]`.
#[derive(Clone, Debug, PartialEq)]
pub enum SigmaValue {
    /// The same sigma at every speed.
    Constant(Real),
    /// `(speed, sigma)` points.
    Table(Vec<(f64, f64)>),
}

impl SigmaValue {
    /// The `(speed, sigma)` points: one point at speed 0 for a constant.
    pub fn points(&self) -> Vec<(f64, f64)> {
        match self {
            SigmaValue::Constant(Real(s)) => vec![(0.0, *s)],
            SigmaValue::Table(t) => t.clone(),
        }
    }
}

impl Serialize for SigmaValue {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            SigmaValue::Constant(r) => r.serialize(s),
            SigmaValue::Table(t) => t
                .iter()
                .map(|&(v, sigma)| [v, sigma])
                .collect::<Vec<_>>()
                .serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for SigmaValue {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let value = toml::Value::deserialize(d)?;
        let number = |v: &toml::Value| match v {
            toml::Value::Float(x) => Some(*x),
            toml::Value::Integer(i) => Some(*i as f64),
            _ => None,
        };
        match &value {
            toml::Value::Array(points) => {
                let mut table = Vec::with_capacity(points.len());
                for p in points {
                    match p.as_array().map(|a| a.as_slice()) {
                        Some([v, s]) if number(v).is_some() && number(s).is_some() => {
                            table.push((number(v).unwrap_or(0.0), number(s).unwrap_or(0.0)));
                        }
                        _ => {
                            return Err(de::Error::custom(format!(
                                "sigma table point {} is invalid: allowed is [speed, sigma], two numbers",
                                echo(&p.to_string())
                            )));
                        }
                    }
                }
                Ok(SigmaValue::Table(table))
            }
            v => number(v)
                .map(|x| SigmaValue::Constant(Real(x)))
                .ok_or_else(|| {
                    de::Error::custom(
                        "allowed is a number, a table [[speed, sigma], ...] or a list of these",
                    )
                }),
        }
    }
}

impl ParamValue for SigmaValue {
    const NUMERIC: bool = true;
    fn is_single_array(v: &[toml::Value]) -> bool {
        // A table's first point is itself an array of numbers; a list of
        // sigmas starts with a number or with a table.
        matches!(v.first(), Some(toml::Value::Array(p))
            if p.first().is_none_or(|x| x.is_float() || x.is_integer()))
    }
    fn from_number(x: f64) -> Option<Self> {
        Some(SigmaValue::Constant(Real(x)))
    }
    fn as_number(&self) -> Option<f64> {
        match self {
            SigmaValue::Constant(r) => Some(r.0),
            SigmaValue::Table(_) => None,
        }
    }
    fn text(&self) -> String {
        match self {
            SigmaValue::Constant(r) => short(r.0),
            SigmaValue::Table(t) => t
                .iter()
                .map(|&(v, s)| format!("{}:{}", short(v), short(s)))
                .collect::<Vec<_>>()
                .join(";"),
        }
    }
}

/// `{ from = 2000.0, to = 8000.0, steps = 7 }`: `steps` evenly spaced
/// points from `from` to `to`, both included.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    /// First point.
    pub from: Real,
    /// Last point.
    pub to: Real,
    /// Number of points, at least 1 (1 only with `from == to`).
    pub steps: i64,
}

impl Range {
    /// The points, or what is wrong with the range.
    pub fn points(&self, max: usize) -> Result<Vec<f64>, String> {
        let (from, to) = (self.from.0, self.to.0);
        if !from.is_finite() || !to.is_finite() {
            return Err("from and to must be finite".into());
        }
        if self.steps < 1 {
            return Err(format!(
                "steps = {} is invalid: allowed is at least 1",
                self.steps
            ));
        }
        if self.steps as u64 > max as u64 {
            return Err(format!(
                "steps = {} is invalid: allowed is at most {max} (the arm limit)",
                self.steps
            ));
        }
        if self.steps == 1 {
            return if from == to {
                Ok(vec![from])
            } else {
                Err(format!(
                    "steps = 1 with from = {} and to = {} is invalid: allowed is from = to for \
                     one point, or steps >= 2",
                    short(from),
                    short(to)
                ))
            };
        }
        if from >= to {
            return Err(format!(
                "from = {} and to = {} are invalid: allowed is from < to (a descending or \
                 irregular sweep is a list)",
                short(from),
                short(to)
            ));
        }
        let n = self.steps - 1;
        Ok((0..=n)
            .map(|i| {
                if i == n {
                    to
                } else {
                    from + (to - from) * (i as f64 / n as f64)
                }
            })
            .collect())
    }
}

/// `{ follow = "ring_length", per = 30.0 }`: the field takes the value of
/// another numeric field in every arm, divided by `per` or multiplied by
/// `times` (integers round to the nearest): one vehicle per 30 m of ring
/// keeps the density constant while `ring_length` is swept.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Follow {
    /// The followed field.
    pub follow: String,
    /// Divide the followed value by this.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub per: Option<Real>,
    /// Multiply the followed value by this.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub times: Option<Real>,
}

impl Follow {
    /// The follower's value for the followed value `x`.
    pub fn apply(&self, field: &str, x: f64) -> Result<f64, String> {
        match (self.per, self.times) {
            (Some(Real(p)), None) if p.is_finite() && p != 0.0 => Ok(x / p),
            (None, Some(Real(t))) if t.is_finite() => Ok(x * t),
            (Some(_), Some(_)) | (None, None) => Err(format!(
                "{field} = {{ follow = \"{}\" }} is invalid: allowed is exactly one of per or times",
                self.follow
            )),
            _ => Err(format!(
                "{field} follows {} with a factor that is invalid: allowed is a finite per != 0 or \
                 a finite times",
                self.follow
            )),
        }
    }
}

/// A sweepable field: one value, a list of values, a range or a follower.
/// The batch is the Cartesian product of every listed field (docs/model.md
/// §12); each combination is an arm.
#[derive(Clone, Debug, PartialEq)]
pub enum Param<T> {
    /// One value (every scenario before sweeps).
    One(T),
    /// `[a, b, ...]`: one arm per value.
    List(Vec<T>),
    /// `{ from, to, steps }`: one arm per point.
    Range(Range),
    /// `{ follow, per | times }`: computed from another field in each arm.
    Follow(Follow),
}

impl<T> From<T> for Param<T> {
    fn from(v: T) -> Self {
        Param::One(v)
    }
}

impl<T: ParamValue> Param<T> {
    /// The single value, when there is one.
    pub fn one(&self) -> Option<&T> {
        match self {
            Param::One(v) => Some(v),
            _ => None,
        }
    }
}

impl<T: Serialize> Serialize for Param<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Param::One(v) => v.serialize(s),
            Param::List(v) => v.serialize(s),
            Param::Range(r) => r.serialize(s),
            Param::Follow(f) => f.serialize(s),
        }
    }
}

impl<'de, T: ParamValue> Deserialize<'de> for Param<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let value = toml::Value::deserialize(d)?;
        let one = |v: toml::Value| {
            v.try_into::<T>()
                .map_err(|e| de::Error::custom(e.message().trim().to_string()))
        };
        match value {
            toml::Value::Array(items) if !T::is_single_array(&items) => {
                let mut list = Vec::with_capacity(items.len());
                for item in items {
                    list.push(one(item)?);
                }
                Ok(Param::List(list))
            }
            toml::Value::Table(t) if t.contains_key("from") || t.contains_key("follow") => {
                if !T::NUMERIC {
                    return Err(de::Error::custom(
                        "a range or follow is allowed only for numeric fields: list the values",
                    ));
                }
                let is_range = t.contains_key("from");
                let v = toml::Value::Table(t);
                let err = |e: toml::de::Error| de::Error::custom(e.message().trim().to_string());
                if is_range {
                    v.try_into::<Range>().map(Param::Range).map_err(err)
                } else {
                    v.try_into::<Follow>().map(Param::Follow).map_err(err)
                }
            }
            v => one(v).map(Param::One),
        }
    }
}

/// The sweep-related view of a [`Param`] of any value type.
pub trait AnyParam {
    /// The arms' values as `(TOML value, label text)`: one for a single
    /// value, several for a list or range; `None` for a follower.
    fn points(&self, field: &str, max: usize)
    -> Result<Option<Vec<(toml::Value, String)>>, String>;
    /// The follower's rule, if it is one.
    fn follow(&self) -> Option<&Follow>;
    /// The number in a single numeric value (what a follower reads).
    fn number(&self) -> Option<f64>;
    /// Whether the field's type takes ranges and followers.
    fn numeric(&self) -> bool;
    /// The TOML value of the follower's result `x` (integers rounded).
    fn value_of(&self, x: f64) -> Option<(toml::Value, String)>;
}

fn point<T: ParamValue>(v: &T) -> Result<(toml::Value, String), String> {
    toml::Value::try_from(v)
        .map(|t| (t, v.text()))
        .map_err(|e| e.to_string())
}

impl<T: ParamValue> AnyParam for Param<T> {
    fn points(
        &self,
        field: &str,
        max: usize,
    ) -> Result<Option<Vec<(toml::Value, String)>>, String> {
        let list: Vec<T> = match self {
            Param::One(v) => return point(v).map(|p| Some(vec![p])),
            Param::Follow(_) => return Ok(None),
            Param::List(list) => list.clone(),
            Param::Range(r) => r
                .points(max)
                .map_err(|e| format!("{field} = {{ from, to, steps }}: {e}"))?
                .into_iter()
                .filter_map(T::from_number)
                .collect(),
        };
        if list.is_empty() {
            return Err(format!(
                "{field} = [] is invalid: allowed is a non-empty list"
            ));
        }
        if list.len() > max {
            return Err(format!(
                "{field} lists {} values: allowed is at most {max} (the arm limit)",
                list.len()
            ));
        }
        let points = list.iter().map(point).collect::<Result<Vec<_>, _>>()?;
        let mut seen = std::collections::HashSet::with_capacity(points.len());
        for (_, text) in &points {
            if !seen.insert(text.as_str()) {
                return Err(format!(
                    "{field} contains {} twice: allowed is each value at most once{}",
                    echo(text),
                    if matches!(self, Param::Range(_)) {
                        " (an integer range rounds its points: use fewer steps)"
                    } else {
                        ""
                    }
                ));
            }
        }
        Ok(Some(points))
    }
    fn follow(&self) -> Option<&Follow> {
        match self {
            Param::Follow(f) => Some(f),
            _ => None,
        }
    }
    fn number(&self) -> Option<f64> {
        self.one().and_then(T::as_number)
    }
    fn numeric(&self) -> bool {
        T::NUMERIC
    }
    fn value_of(&self, x: f64) -> Option<(toml::Value, String)> {
        T::from_number(x).and_then(|v| point(&v).ok())
    }
}

/// A scenario as written in a TOML file. Every field is optional in the
/// file; the defaults are docs/model.md's (see [`FIELDS`] for each). A
/// sweepable field is a [`Param`]: one value, or a list, range or follower
/// that makes the scenario a sweep (see [`crate::plan`]).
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
    pub vehicles: Param<i64>,
    /// Ring length `L`, m (ring only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ring_length: Option<Param<Real>>,
    /// Initial spacing `s0`, m (open road only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub initial_spacing: Option<Param<Real>>,
    /// The intelligent kind.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kind: Option<Param<KindName>>,
    /// Several intelligent kinds compared in one batch (replaces `kind`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kinds: Option<Vec<KindName>>,
    /// Market penetration rate `p` in `[0, 1]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mpr: Option<Param<Real>>,
    /// Several MPRs compared in one batch (replaces `mpr`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mprs: Option<Vec<Real>>,
    /// `"random"`, `"even"`, `"block"` or `"explicit"`.
    pub placement: Param<PlacementKind>,
    /// Vehicle indices of the intelligent vehicles (placement = "explicit").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub positions: Option<Vec<i64>>,
    /// Multi-anticipation depth `k` of MAVs.
    pub anticipation_depth: Param<i64>,
    /// `"mean"` or `"min"` for the partially connected group.
    pub group_aggregation: Param<Aggregation>,
    /// Noise intensity `sigma`, m/s.
    pub sigma: Param<SigmaValue>,
    /// Free-flow speed `u0`, m/s.
    pub free_flow_speed: Param<Real>,
    /// Jam spacing `s_j`, m.
    pub jam_spacing: Param<Real>,
    /// Time gap `tau`, s (also the step).
    pub time_gap: Param<Real>,
    /// Whether the collision guard is on.
    pub guard: Param<GuardSetting>,
    /// Guard distance `l_min`, m.
    pub min_spacing: Param<Real>,
    /// Simulated time, s: a whole multiple of `time_gap`.
    pub horizon: Param<Real>,
    /// Start of the metric window, s: a whole multiple of `time_gap`.
    pub warmup: Param<Real>,
    /// Monte Carlo runs per kind and MPR.
    pub runs: i64,
    /// Master seed.
    pub seed: Seed,
    /// Constant speed of the open road's leader, m/s (default `V(s0)`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub leader_speed: Option<Param<Real>>,
}

/// Default horizon, s (the paper leaves it open: docs/model.md §8): 800 steps, enough for the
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
            vehicles: Param::One(100),
            ring_length: None,
            initial_spacing: None,
            kind: None,
            kinds: None,
            mpr: None,
            mprs: None,
            placement: Param::One(PlacementKind::Random),
            positions: None,
            anticipation_depth: Param::One(p.anticipation_depth as i64),
            group_aggregation: Param::One(Aggregation::Mean),
            sigma: Param::One(SigmaValue::Constant(Real(
                p.sigma.constant_value().unwrap_or(0.25),
            ))),
            free_flow_speed: Param::One(Real(p.free_flow_speed)),
            jam_spacing: Param::One(Real(p.jam_spacing)),
            time_gap: Param::One(Real(p.time_gap)),
            guard: Param::One(GuardSetting::Mode(p.guard)),
            min_spacing: Param::One(Real(p.min_spacing)),
            horizon: Param::One(Real(DEFAULT_HORIZON)),
            warmup: Param::One(Real(DEFAULT_WARMUP)),
            runs: 1,
            seed: Seed::default(),
            leader_speed: None,
        }
    }
}

/// What a scenario field is: its key, whether it may be swept, its
/// documentation (with the default) and an example for `scenario show`.
#[derive(Clone, Copy, Debug)]
pub struct FieldSpec {
    /// The TOML key.
    pub key: &'static str,
    /// Whether a list, range or follower is allowed (see [`Param`]).
    pub sweep: bool,
    /// One line of documentation, with the default.
    pub doc: &'static str,
    /// What `scenario show` writes, commented out, when the field is unset.
    pub example: &'static str,
}

/// Every scenario field, in file order: this table drives `scenario show`,
/// the sweep expansion of [`crate::plan`] (which fields may be listed, in
/// which order the arms are nested) and the README's field list. Not
/// sweepable: `name` and `description`; `road` (the open road and the ring
/// write different tables: one file per road); `positions` (already a
/// list); `runs` and `seed` (every arm has the same runs and the same noise
/// for each run index: common random numbers); `kinds` and `mprs` (list
/// spellings of `kind` and `mpr`).
pub const FIELDS: &[FieldSpec] = &[
    FieldSpec {
        key: "name",
        sweep: false,
        doc: "Short name; default output folders are named after it.",
        example: "",
    },
    FieldSpec {
        key: "description",
        sweep: false,
        doc: "One line on what the scenario is for.",
        example: "",
    },
    FieldSpec {
        key: "road",
        sweep: false,
        doc: "\"open\" (leader 0 at constant speed, followers 1..=vehicles) or \"ring\" (vehicles 0..vehicles-1). Default \"open\".",
        example: "",
    },
    FieldSpec {
        key: "vehicles",
        sweep: true,
        doc: "Followers on the open road (the leader is extra), vehicles on the ring. 1 to 2048. Default 100.",
        example: "",
    },
    FieldSpec {
        key: "ring_length",
        sweep: true,
        doc: "Ring length L in m (ring only). Default 2500.0 (docs/model.md §8, experiment 5).",
        example: "2500.0",
    },
    FieldSpec {
        key: "initial_spacing",
        sweep: true,
        doc: "Initial spacing s0 in m (open road only); followers start at V(s0). Default 22.0.",
        example: "22.0",
    },
    FieldSpec {
        key: "kind",
        sweep: true,
        doc: "Intelligent kind: HV, AV, MAV, PCV, PCAV, FCV, FCAV. Default \"HV\" (all human-driven).",
        example: "\"HV\"",
    },
    FieldSpec {
        key: "kinds",
        sweep: false,
        doc: "Several kinds compared in one batch, with common random numbers; replaces kind. HV is the all-HV baseline.",
        example: "[\"HV\", \"MAV\"]",
    },
    FieldSpec {
        key: "mpr",
        sweep: true,
        doc: "Market penetration rate p in [0, 1]: round(p * vehicles) intelligent vehicles. Default 0.0.",
        example: "0.0",
    },
    FieldSpec {
        key: "mprs",
        sweep: false,
        doc: "Several MPRs compared in one batch; replaces mpr. The batch is every kind at every MPR.",
        example: "[0.01, 0.02]",
    },
    FieldSpec {
        key: "placement",
        sweep: true,
        doc: "\"random\" (redrawn each run), \"even\", \"block\" or \"explicit\" (see positions). Default \"random\".",
        example: "",
    },
    FieldSpec {
        key: "positions",
        sweep: false,
        doc: "Vehicle indices of the intelligent vehicles, for placement = \"explicit\" (mpr is then ignored).",
        example: "[50]",
    },
    FieldSpec {
        key: "anticipation_depth",
        sweep: true,
        doc: "MAV anticipation depth k: mean of own and k-1 leaders' spacings; 1 to 16. Default 2.",
        example: "",
    },
    FieldSpec {
        key: "group_aggregation",
        sweep: true,
        doc: "Partially connected group: \"mean\" spacing or cautious \"min\". Default \"mean\".",
        example: "",
    },
    FieldSpec {
        key: "sigma",
        sweep: true,
        doc: "Noise intensity of noisy kinds (HV, PCV, FCV), m/s: a number >= 0, or a table [[speed, sigma], ...] of 1 to 16 points with strictly increasing speeds, interpolated at each vehicle's speed and constant beyond the ends (docs/model.md §2.2). Default 0.25.",
        example: "",
    },
    FieldSpec {
        key: "free_flow_speed",
        sweep: true,
        doc: "Free-flow speed u0, m/s, > 0. Default 25.0.",
        example: "",
    },
    FieldSpec {
        key: "jam_spacing",
        sweep: true,
        doc: "Jam spacing s_j, m, > 0. Default 7.5.",
        example: "",
    },
    FieldSpec {
        key: "time_gap",
        sweep: true,
        doc: "Time gap tau, s, > 0; it is also the simulation step. Default 1.5.",
        example: "",
    },
    FieldSpec {
        key: "guard",
        sweep: true,
        doc: "Collision guard (docs/model.md §2.1): \"exact\" (the least cap that keeps every spacing >= min_spacing, using the leader's new speed), \"conservative\" (cap against where the leader was) or \"off\" (literal formulas, overlaps counted); true = exact, false = off. Activations and fallbacks are counted. Default \"exact\".",
        example: "",
    },
    FieldSpec {
        key: "min_spacing",
        sweep: true,
        doc: "Guard distance l_min, m, > 0; also the overlap threshold. Default 5.0.",
        example: "",
    },
    FieldSpec {
        key: "horizon",
        sweep: true,
        doc: "Simulated time in s; must be a whole multiple of time_gap (no rounding). Default 1200.0.",
        example: "",
    },
    FieldSpec {
        key: "warmup",
        sweep: true,
        doc: "Start of the per-vehicle metric window in s, a whole multiple of time_gap, <= horizon. Default 300.0.",
        example: "",
    },
    FieldSpec {
        key: "runs",
        sweep: false,
        doc: "Monte Carlo runs per kind and MPR, 1 to 1000000. Run k of every kind sees the same noise. Default 1.",
        example: "",
    },
    FieldSpec {
        key: "seed",
        sweep: false,
        doc: "Master seed, 0 to 2^64-1 (above 2^63-1 write it as a string). Default 1.",
        example: "",
    },
    FieldSpec {
        key: "leader_speed",
        sweep: true,
        doc: "Constant speed of the open road's leader, m/s, >= 0. Default V(initial_spacing).",
        example: "10.0",
    },
];

/// Largest scenario text, bytes. Parsing holds tens of bytes per byte of
/// input, so a bound here bounds the memory of a bad input (a 100 MB
/// positions list once needed 6.6 GB).
pub const MAX_SCENARIO_BYTES: usize = 1 << 20;

/// Reads a scenario file, refusing one over [`MAX_SCENARIO_BYTES`] without
/// reading it all.
pub fn read_scenario_file(path: &std::path::Path) -> std::io::Result<String> {
    use std::io::Read as _;
    let mut text = String::new();
    std::fs::File::open(path)?
        .take(MAX_SCENARIO_BYTES as u64 + 1)
        .read_to_string(&mut text)?;
    Ok(text)
}

impl Scenario {
    /// The sweep view of the field `key`, if it is a set sweepable field.
    pub fn param(&self, key: &str) -> Option<&dyn AnyParam> {
        fn opt<T: ParamValue>(p: &Option<Param<T>>) -> Option<&dyn AnyParam> {
            p.as_ref().map(|p| p as &dyn AnyParam)
        }
        match key {
            "vehicles" => Some(&self.vehicles),
            "ring_length" => opt(&self.ring_length),
            "initial_spacing" => opt(&self.initial_spacing),
            "kind" => opt(&self.kind),
            "mpr" => opt(&self.mpr),
            "placement" => Some(&self.placement),
            "anticipation_depth" => Some(&self.anticipation_depth),
            "group_aggregation" => Some(&self.group_aggregation),
            "sigma" => Some(&self.sigma),
            "free_flow_speed" => Some(&self.free_flow_speed),
            "jam_spacing" => Some(&self.jam_spacing),
            "time_gap" => Some(&self.time_gap),
            "guard" => Some(&self.guard),
            "min_spacing" => Some(&self.min_spacing),
            "horizon" => Some(&self.horizon),
            "warmup" => Some(&self.warmup),
            "leader_speed" => opt(&self.leader_speed),
            _ => None,
        }
    }

    /// Parses TOML text; `origin` names the source in error messages.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self> {
        if text.len() > MAX_SCENARIO_BYTES {
            return Err(InputError::new(format!(
                "{origin} has more than {MAX_SCENARIO_BYTES} bytes: allowed is at most \
                 {MAX_SCENARIO_BYTES} bytes (1 MiB) for a scenario file (its longest list, \
                 positions, holds at most 2048 indices)"
            ))
            .into());
        }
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
            InputError::new(format!(
                "--set {}: {}",
                echo(&keys.join(" ")),
                describe(&e, &text)
            ))
            .into()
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
        let _ = writeln!(
            out,
            "# An arm is one combination of the listed (swept) values, kind and MPR included;"
        );
        let _ = writeln!(
            out,
            "# every arm runs `runs` times with the same noise per run index."
        );
        for spec in FIELDS {
            let key = spec.key;
            let sweep = if spec.sweep {
                " Sweepable: a list [a, b], a range { from, to, steps } or { follow = \"field\", per = x }."
            } else {
                ""
            };
            let _ = writeln!(out, "\n# {}{sweep}", spec.doc);
            match table.get(key) {
                Some(v) => {
                    let _ = writeln!(out, "{key} = {v}");
                }
                None => {
                    let _ = writeln!(out, "# {key} = {}", spec.example);
                }
            }
        }
        Ok(out)
    }
}

/// `text` with every run of more than 24 digits (a float that serde or the
/// TOML parser printed in full, such as 1e308's 309 digits) in short form.
pub fn shorten_numbers(text: &str) -> String {
    let mut out = String::with_capacity(text.len().min(4 * MAX_ECHO));
    let mut rest = text;
    while let Some(start) = rest.find(|c: char| c.is_ascii_digit()) {
        out.push_str(&rest[..start]);
        let tail = &rest[start..];
        let end = tail
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .unwrap_or(tail.len());
        let number = &tail[..end];
        match number.parse::<f64>() {
            Ok(v) if number.len() > 24 => out.push_str(&short(v)),
            _ => out.push_str(number),
        }
        rest = &tail[end..];
    }
    out.push_str(rest);
    out
}

/// A TOML error as `key = value is invalid: reason`, naming the field from
/// the line the error points at (the parser's own message names the type or
/// variant, not always the key).
fn describe(error: &toml::de::Error, text: &str) -> String {
    let message = shorten_numbers(error.message().trim());
    let message = message.as_str();
    let line = error.span().and_then(|span| {
        let start = text[..span.start.min(text.len())]
            .rfind('\n')
            .map_or(0, |i| i + 1);
        text[start..].lines().next()
    });
    match line.and_then(|l| l.split_once('=')) {
        Some((key, value)) if !key.trim().is_empty() && !key.contains('[') => {
            format!(
                "{} = {} is invalid: {}",
                echo(key.trim()),
                echo(value.trim()),
                echo(message)
            )
        }
        _ => echo(message),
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
        assert_eq!(s.horizon, Param::One(Real(3600.0)));
        assert_eq!(s.sigma, Param::One(SigmaValue::Constant(Real(0.0))));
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
        assert_eq!(s.mpr, Some(Param::One(Real(0.02))));
        assert_eq!(s.road, RoadKind::Ring);
        let s = s
            .apply_overrides(&[("kind".into(), "FCAV".into())])
            .unwrap();
        assert_eq!(s.kinds, None);
        assert_eq!(s.kind, Some(Param::One(KindName(VehicleKind::Fcav))));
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
        let keys: Vec<&str> = FIELDS.iter().map(|f| f.key).collect();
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
        let full = Scenario {
            ring_length: Some(Real(1.0).into()),
            initial_spacing: Some(Real(1.0).into()),
            kind: Some(KindName(VehicleKind::Hv).into()),
            kinds: Some(vec![]),
            mpr: Some(Real(0.0).into()),
            mprs: Some(vec![]),
            positions: Some(vec![]),
            leader_speed: Some(Real(1.0).into()),
            ..Scenario::default()
        };
        // The sweep view covers exactly the sweepable fields.
        for spec in FIELDS {
            assert_eq!(full.param(spec.key).is_some(), spec.sweep, "{}", spec.key);
        }
        let table = toml::Table::try_from(full).unwrap();
        let documented: Vec<&str> = FIELDS.iter().map(|f| f.key).collect();
        let mut keys: Vec<&str> = table.keys().map(String::as_str).collect();
        keys.sort_unstable();
        let mut sorted = documented.clone();
        sorted.sort_unstable();
        assert_eq!(keys, sorted);
    }

    #[test]
    fn lists_ranges_and_followers_parse_and_round_trip() {
        let text = "sigma = [0.1, 0.25]\nplacement = [\"random\", \"even\"]\n\
                    road = \"ring\"\nring_length = { from = 2000.0, to = 8000.0, steps = 7 }\n\
                    vehicles = { follow = \"ring_length\", per = 30.0 }\n\
                    anticipation_depth = { from = 1, to = 4, steps = 4 }";
        let s = Scenario::from_toml(text, "t").unwrap();
        assert_eq!(
            s.sigma,
            Param::List(vec![
                SigmaValue::Constant(Real(0.1)),
                SigmaValue::Constant(Real(0.25))
            ])
        );
        assert_eq!(
            s.placement,
            Param::List(vec![PlacementKind::Random, PlacementKind::Even])
        );
        let points = s
            .param("ring_length")
            .unwrap()
            .points("ring_length", 100)
            .unwrap()
            .unwrap();
        let texts: Vec<&str> = points.iter().map(|(_, t)| t.as_str()).collect();
        assert_eq!(
            texts,
            ["2000", "3000", "4000", "5000", "6000", "7000", "8000"]
        );
        let depth = s
            .param("anticipation_depth")
            .unwrap()
            .points("d", 100)
            .unwrap()
            .unwrap();
        assert_eq!(depth[3].0, toml::Value::Integer(4));
        assert_eq!(s.vehicles.follow().unwrap().follow, "ring_length");
        let shown = s.to_commented_toml().unwrap();
        assert_eq!(Scenario::from_toml(&shown, "t").unwrap(), s);
    }

    #[test]
    fn a_sigma_table_is_one_value_and_a_list_of_tables_is_a_sweep() {
        let s = Scenario::from_toml("sigma = [[0.0, 0.1], [10, 0.25]]", "t").unwrap();
        assert_eq!(
            s.sigma,
            Param::One(SigmaValue::Table(vec![(0.0, 0.1), (10.0, 0.25)]))
        );
        assert_eq!(s.sigma.one().unwrap().text(), "0:0.1;10:0.25");
        let s = Scenario::from_toml("sigma = [0.3, [[0.0, 0.1], [10, 0.25]]]", "t").unwrap();
        let Param::List(list) = &s.sigma else {
            panic!("{:?}", s.sigma)
        };
        assert_eq!(list.len(), 2);
        let e = Scenario::from_toml("sigma = [[0.0, 0.1, 3.0]]", "t").unwrap_err();
        assert!(format!("{e:#}").contains("[speed, sigma]"), "{e:#}");
    }

    #[test]
    fn bad_ranges_and_lists_name_the_field() {
        let err = |text: &str, key: &str| {
            let s = Scenario::from_toml(text, "t").unwrap();
            s.param(key).unwrap().points(key, 100).unwrap_err()
        };
        assert!(err("sigma = { from = 0.1, to = 1.0, steps = 0 }", "sigma").contains("steps = 0"));
        let e = err("sigma = { from = 1.0, to = 0.1, steps = 3 }", "sigma");
        assert!(
            e.contains("from = 1 and to = 0.1") && e.contains("from < to"),
            "{e}"
        );
        let e = err("sigma = { from = 0.1, to = 1.0, steps = 1 }", "sigma");
        assert!(e.contains("steps = 1"), "{e}");
        let e = err("sigma = { from = 0.1, to = 1.0, steps = 1000 }", "sigma");
        assert!(e.contains("at most 100 (the arm limit)"), "{e}");
        assert!(err("horizon = []", "horizon").contains("horizon = [] is invalid"));
        let e = err("placement = [\"even\", \"even\"]", "placement");
        assert!(e.contains("placement contains even twice"), "{e}");
        let e = err("vehicles = { from = 1, to = 2, steps = 5 }", "vehicles");
        assert!(e.contains("rounds"), "{e}");
        let e =
            Scenario::from_toml("placement = { from = 1, to = 2, steps = 2 }", "t").unwrap_err();
        assert!(
            format!("{e:#}").contains("only for numeric fields"),
            "{e:#}"
        );
        let e = Scenario::from_toml("sigma = { from = 1, to = 2, stpes = 2 }", "t").unwrap_err();
        assert!(format!("{e:#}").contains("stpes"), "{e:#}");
    }

    #[test]
    fn echoes_are_capped_and_floats_short() {
        assert_eq!(short(1e308), "1e308");
        assert_eq!(short(0.25), "0.25");
        assert_eq!(short(1e-7), "1e-7");
        let e = format!(
            "{:#}",
            Scenario::from_toml("vehicles = [5, 1e308]", "t").unwrap_err()
        );
        assert!(e.contains("floating point `1e308`") && e.len() < 300, "{e}");
        assert_eq!(shorten_numbers("a 12 b 1.5"), "a 12 b 1.5");
        let long = format!("sigma = \"{}\"", "x".repeat(5000));
        let e = format!("{:#}", Scenario::from_toml(&long, "t").unwrap_err());
        assert!(
            e.len() < 1000 && e.contains("characters in all"),
            "{}",
            e.len()
        );
        let big = "a".repeat(MAX_SCENARIO_BYTES + 1);
        let e = format!("{:#}", Scenario::from_toml(&big, "t").unwrap_err());
        assert!(e.contains("more than 1048576 bytes"), "{e}");
    }

    #[test]
    fn guard_takes_modes_and_the_old_boolean_and_sweeps() {
        let mode = |text: &str| {
            let s = Scenario::from_toml(text, "t").unwrap();
            s.guard.one().map(|g| g.mode())
        };
        assert_eq!(mode("guard = true"), Some(GuardMode::Exact));
        assert_eq!(mode("guard = false"), Some(GuardMode::Off));
        assert_eq!(
            mode("guard = \"Conservative\""),
            Some(GuardMode::Conservative)
        );
        assert_eq!(mode(""), Some(GuardMode::Exact));
        let s = Scenario::from_toml("guard = [\"exact\", \"conservative\", false]", "t").unwrap();
        let points = s
            .param("guard")
            .unwrap()
            .points("guard", 10)
            .unwrap()
            .unwrap();
        let texts: Vec<&str> = points.iter().map(|(_, t)| t.as_str()).collect();
        assert_eq!(texts, ["exact", "conservative", "false"]);
        // Written as given, so a file reads back the same.
        let shown = Scenario::from_toml("guard = true", "t")
            .unwrap()
            .to_commented_toml()
            .unwrap();
        assert!(shown.contains("\nguard = true\n"), "{shown}");
        let e = Scenario::from_toml("guard = \"sideways\"", "t").unwrap_err();
        let e = format!("{e:#}");
        assert!(
            e.contains("guard `sideways` is invalid") && e.contains("conservative"),
            "{e}"
        );
    }
}
