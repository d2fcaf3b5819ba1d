//! Validation: a raw [`Scenario`] becomes a [`Plan`] before any work starts.
//!
//! This is the lowargs -> hiargs step of ripgrep: every field is checked
//! here, host-side rules first (types, road-specific fields, whole-step
//! horizons) and then the kernel's own [`Config::validate`] for every
//! arm of the batch, so nothing half-runs on bad input. Each failure is an
//! [`InputError`] naming the field, the value and what is allowed (and, in
//! a sweep, the arm's values); `main` turns it into exit code 2.
//!
//! **Sweeps** (docs/model.md §12). Every sweepable field of
//! [`FIELDS`] may be a list, a range or a follower
//! ([`Param`]). The batch is the Cartesian product
//! of every listed field: the listed fields other than `kind` and `mpr`
//! give the *settings*, nested in [`FIELDS`] order
//! (the first listed field varies slowest); inside each setting the kinds
//! and MPRs give the arms as they always have (every kind at every MPR, the
//! all-HV baseline once). A follower (`vehicles = { follow = "ring_length",
//! per = 30.0 }`) is computed in each setting from the field it follows. An
//! *arm* is then one setting at one kind and MPR; run `k` of every arm is
//! seeded by `(seed, k)` alone, so all arms share the noise of each run
//! index (common random numbers). A scenario without lists is a sweep of
//! one setting, and gives exactly the batch it always gave.

use crate::error::InputError;
use crate::scenario::{
    Aggregation, FIELDS, KindName, Param, ParamValue, PlacementKind, Real, RoadKind, Scenario,
    SigmaValue, echo, short,
};
use anyhow::Result;
use std::collections::HashSet;
use stopgo_kernel::{
    Config, Fleet, GroupAggregation, MAX_ANTICIPATION_DEPTH, Params, Placement, Road, Sigma,
    VehicleKind, check_leader_speed,
};

/// Vehicle capacity of the host's kernel instances.
pub const CAPACITY: usize = 2048;
/// The kernel simulation type the host runs one run at a time in
/// (`stopgo run`, the single runs of `stopgo paper`).
pub type HostSim = stopgo_kernel::Sim<CAPACITY>;
/// Runs that a Monte Carlo batch steps together in one lock-step group
/// (`stopgo_kernel::Lanes`), each bit for bit its [`HostSim`].
pub const LANES: usize = 8;
/// Runs of the narrower lock-step groups that even out a batch's end
/// (`Lanes<_, 4>`, about as fast per run as 8 lanes on baseline x86_64).
pub const HALF_LANES: usize = 4;
/// Most vehicles of an arm whose lock-step groups have this capacity
/// rather than [`CAPACITY`]: 220 kB for 8 lanes instead of 1.6 MB, which a
/// batch worker builds in a tenth of the time (building the large one took
/// 2.4 ms on a fresh worker thread, half a group's run of 200 vehicles x
/// 400 steps). The capacity changes no bit of a run.
pub const SMALL_GROUP_CAPACITY: usize = 256;
/// Most Monte Carlo runs per arm.
pub const MAX_RUNS: u64 = 1_000_000;
/// Most steps of one run (`horizon / time_gap`).
pub const MAX_STEPS: u64 = 10_000_000;
// Within the range of the kernel's guarantees (finite, meaningful states).
const _: () = assert!(MAX_STEPS <= stopgo_kernel::MAX_STEPS);
/// Largest memory, in bytes, that a batch's per-run curves may take (all
/// arms together: a batch keeps every run's curve until it reduces them).
pub const MAX_BATCH_BYTES: u64 = 4 << 30;
/// Most arms of one batch (settings x kinds x MPRs). Each arm writes its
/// rows, a curve and figure series, so a larger sweep is better split into
/// several files.
pub const MAX_ARMS: usize = 4096;

/// One arm of a batch: an intelligent kind at an MPR in one setting of the
/// swept fields. Every arm sees the same noise for the same run index
/// (common random numbers).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Arm {
    /// The intelligent kind (HV: the all-HV baseline).
    pub kind: VehicleKind,
    /// The MPR given to the kernel (0 for the baseline).
    pub mpr: f64,
    /// Number of intelligent vehicles, `round(mpr N)` or the explicit count.
    pub intelligent: usize,
    /// Index of the arm's setting in [`Plan::settings`].
    pub setting: usize,
}

impl Arm {
    /// Whether this is the all-HV baseline.
    pub fn is_baseline(&self) -> bool {
        self.kind == VehicleKind::Hv || self.intelligent == 0
    }

    /// The fraction of intelligent vehicles actually on the road.
    pub fn effective_mpr(&self, vehicles: usize) -> f64 {
        self.intelligent as f64 / vehicles as f64
    }

    /// Short label of the kind and MPR: `all-HV`, `MAV 2%` (see
    /// [`Plan::label`] for the full label of a sweep's arm).
    pub fn label(&self, vehicles: usize) -> String {
        if self.is_baseline() {
            "all-HV".into()
        } else {
            format!(
                "{} {}%",
                self.kind.name(),
                percent(self.effective_mpr(vehicles))
            )
        }
    }

    /// The kind and MPR label, safe in file names: `all-HV`, `MAV-2pct`.
    pub fn file_label(&self, vehicles: usize) -> String {
        self.label(vehicles).replace('%', "pct").replace(' ', "-")
    }
}

/// `0.02` -> `"2"`, `0.125` -> `"12.5"`: a percentage with at most 3 decimals.
pub fn percent(fraction: f64) -> String {
    let s = format!("{:.3}", fraction * 100.0);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// One combination of the swept fields' values: everything a run needs
/// besides its kind and MPR.
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    /// The road.
    pub road: Road,
    /// Followers (open road) or vehicles (ring).
    pub vehicles: usize,
    /// Model parameters.
    pub params: Params,
    /// Placement rule.
    pub placement: PlacementKind,
    /// Explicit placement indices (empty otherwise).
    pub positions: Vec<usize>,
    /// Steps of each run: `horizon / time_gap`.
    pub steps: u64,
    /// First step of the metric window: `warmup / time_gap`.
    pub warmup_steps: u64,
    /// Constant leader speed, when set.
    pub leader_speed: Option<f64>,
    /// `(field, value)` of every swept field ([`Plan::swept`] order), as
    /// written in labels and CSV cells; empty without a sweep.
    pub values: Vec<(&'static str, String)>,
}

impl Setting {
    /// `sigma=0.5 placement=even` (empty without a sweep).
    pub fn label(&self) -> String {
        self.values
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// `sigma-0.5_placement-even`: the label with only ASCII letters,
    /// digits, `.`, `-` and `_`, safe in file names on every platform.
    pub fn file_label(&self) -> String {
        self.values
            .iter()
            .map(|(k, v)| format!("{k}-{}", file_safe(v)))
            .collect::<Vec<_>>()
            .join("_")
    }

    /// Length of one run's curve: followers (open road) or states (ring).
    pub fn curve_len(&self) -> usize {
        if matches!(self.road, Road::Ring { .. }) {
            self.steps as usize + 1
        } else {
            self.vehicles
        }
    }
}

fn file_safe(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '-') {
                c
            } else {
                '-'
            }
        })
        .collect()
}

/// A validated scenario: what the kernel and the batch engine need.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The scenario, normalised (defaults filled in); recorded in metadata.
    pub scenario: Scenario,
    /// The road of the first setting (the road kind is never swept).
    pub road: Road,
    /// Vehicles of the first setting; per arm: [`Plan::setting`].
    pub vehicles: usize,
    /// Model parameters of the first setting; per arm: [`Plan::setting`].
    pub params: Params,
    /// Placement rule of the first setting.
    pub placement: PlacementKind,
    /// Explicit placement indices (empty otherwise).
    pub positions: Vec<usize>,
    /// The settings of the swept fields (one without a sweep).
    pub settings: Vec<Setting>,
    /// The swept fields, outermost first: one extra column each in the
    /// tables (a follower of a swept field counts as swept).
    pub swept: Vec<&'static str>,
    /// Every arm, setting by setting, kinds and MPRs in scenario order,
    /// baseline deduplicated within a setting.
    pub arms: Vec<Arm>,
    /// Steps of each run of the first setting; per arm: [`Plan::setting`].
    pub steps: u64,
    /// First step of the metric window of the first setting.
    pub warmup_steps: u64,
    /// Runs per arm.
    pub runs: u64,
    /// Master seed.
    pub seed: u64,
    /// Constant leader speed of the first setting, when set.
    pub leader_speed: Option<f64>,
}

impl Plan {
    /// The setting of `arm`.
    pub fn setting(&self, arm: usize) -> &Setting {
        &self.settings[self.arms[arm].setting]
    }

    /// The kernel configuration of `arm`.
    pub fn config(&self, arm: usize) -> Config<'_> {
        let a = self.arms[arm];
        let s = self.setting(arm);
        let placement = match s.placement {
            PlacementKind::Random => Placement::Random,
            PlacementKind::Even => Placement::Even,
            PlacementKind::Block => Placement::Block,
            PlacementKind::Explicit => Placement::Explicit(&s.positions),
        };
        Config {
            road: s.road,
            vehicles: s.vehicles,
            params: s.params,
            fleet: Fleet {
                kind: a.kind,
                mpr: a.mpr,
                placement,
            },
            warmup_steps: s.warmup_steps,
        }
    }

    /// Whether the road is a ring.
    pub fn is_ring(&self) -> bool {
        matches!(self.road, Road::Ring { .. })
    }

    /// Whether the batch sweeps any field besides kind and MPR.
    pub fn is_sweep(&self) -> bool {
        !self.swept.is_empty()
    }

    /// The full label of `arm`: `sigma=0.5 MAV 2%`, or `MAV 2%` without a
    /// sweep.
    pub fn label(&self, arm: usize) -> String {
        let s = self.setting(arm);
        let short = self.arms[arm].label(s.vehicles);
        if s.values.is_empty() {
            short
        } else {
            format!("{} {short}", s.label())
        }
    }

    /// [`Plan::label`] safe in file names: `sigma-0.5_MAV-2pct`.
    pub fn file_label(&self, arm: usize) -> String {
        let s = self.setting(arm);
        let short = self.arms[arm].file_label(s.vehicles);
        if s.values.is_empty() {
            short
        } else {
            format!("{}_{short}", s.file_label())
        }
    }

    /// Length of one run's curve in `arm`.
    pub fn curve_len(&self, arm: usize) -> usize {
        self.setting(arm).curve_len()
    }

    /// Simulated vehicle-steps of the whole batch (for throughput figures).
    pub fn vehicle_steps(&self) -> u64 {
        self.arms
            .iter()
            .map(|a| {
                let s = &self.settings[a.setting];
                s.steps * s.vehicles as u64
            })
            .sum::<u64>()
            * self.runs
    }

    /// Validates `scenario` into a plan.
    pub fn new(scenario: &Scenario) -> Result<Self> {
        Ok(validate(scenario)?)
    }
}

fn real_field(field: &str, value: f64, ok: bool, allowed: &str) -> Result<f64, InputError> {
    if ok {
        Ok(value)
    } else {
        Err(InputError::field(field, short(value), allowed))
    }
}

/// `value / tau` as a whole number of steps, or an error naming `field`.
/// Zero is zero steps (no warm-up); any other value must be at least one
/// step, by the kernel's [`stopgo_kernel::whole_steps`].
fn whole_steps(field: &str, value: f64, tau: f64) -> Result<u64, InputError> {
    if value == 0.0 {
        return Ok(0);
    }
    if value / tau > MAX_STEPS as f64 + 0.5 {
        return Err(InputError::field(
            field,
            short(value),
            format_args!(
                "at most {} s ({MAX_STEPS} steps)",
                short(MAX_STEPS as f64 * tau)
            ),
        ));
    }
    stopgo_kernel::whole_steps(value, tau).ok_or_else(|| {
        let below = (value / tau).floor() * tau;
        let nearest = if below < tau {
            format!("at least one step: {}", short(tau))
        } else {
            format!("nearest: {} or {}", short(below), short(below + tau))
        };
        InputError::field(
            field,
            short(value),
            format_args!(
                "a whole multiple of time_gap = {} s, so that each run is a whole number of \
                 steps ({nearest})",
                short(tau)
            ),
        )
    })
}

/// One field's single value in a setting (the sweep expansion leaves one).
fn one<T: ParamValue>(p: &Param<T>, key: &str) -> Result<T, InputError> {
    p.one().cloned().ok_or_else(|| {
        InputError::new(format!(
            "{key} is still a list after the sweep expansion: allowed is one value per arm"
        ))
    })
}

/// The default of an unset field that a follower may read.
fn unset_default(key: &str) -> Option<f64> {
    match key {
        "ring_length" => Some(crate::scenario::DEFAULT_RING_LENGTH),
        "initial_spacing" => Some(22.0),
        "mpr" => Some(0.0),
        _ => None,
    }
}

fn validate(s: &Scenario) -> Result<Plan, InputError> {
    if s.name.is_empty()
        || !s
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
    {
        return Err(InputError::field(
            "name",
            format_args!("{:?}", echo(&s.name)),
            "a non-empty name of letters, digits, '-', '_' and '.'",
        ));
    }
    if s.runs < 1 || s.runs as u64 > MAX_RUNS {
        return Err(InputError::field(
            "runs",
            s.runs,
            format_args!("1 to {MAX_RUNS}"),
        ));
    }

    if s.kind.is_some() && s.kinds.is_some() {
        return Err(InputError::new(
            "kind and kinds are both set: allowed is one of them (kinds replaces kind)",
        ));
    }
    if s.mpr.is_some() && s.mprs.is_some() {
        return Err(InputError::new(
            "mpr and mprs are both set: allowed is one of them (mprs replaces mpr)",
        ));
    }

    // The sweep: listed fields become axes, followers are computed per
    // setting; kind and mpr lists go to the arms inside each setting.
    let mut axes: Vec<(&'static str, Vec<(toml::Value, String)>)> = Vec::new();
    let mut followers = Vec::new();
    let mut inner = 1usize;
    for spec in FIELDS.iter().filter(|f| f.sweep) {
        let Some(p) = s.param(spec.key) else { continue };
        if let Some(f) = p.follow() {
            let target = FIELDS
                .iter()
                .find(|t| t.key == f.follow && t.sweep)
                .and_then(|t| (t.key != spec.key).then_some(t.key));
            let leads = target.and_then(|t| s.param(t));
            let ok = target.is_some()
                && !matches!(f.follow.as_str(), "kind" | "mpr")
                && leads.is_none_or(|l| l.numeric() && l.follow().is_none());
            if !ok {
                return Err(InputError::new(format!(
                    "{} = {{ follow = \"{}\" }} is invalid: allowed is following another numeric \
                     sweepable field (not kind or mpr, not itself, not a follower)",
                    spec.key,
                    echo(&f.follow)
                )));
            }
            followers.push((spec.key, f.clone(), p, target.unwrap_or_default()));
            continue;
        }
        let points = p.points(spec.key, MAX_ARMS).map_err(InputError::new)?;
        let points = points.unwrap_or_default();
        if matches!(spec.key, "kind" | "mpr") {
            inner = inner.saturating_mul(points.len());
            if points.len() > 1 {
                axes.push((spec.key, points));
            }
        } else if points.len() > 1 {
            axes.push((spec.key, points));
        }
    }
    let kinds_listed = s.kinds.as_ref().map_or(1, |k| k.len().max(1));
    let mprs_listed = s.mprs.as_ref().map_or(1, |m| m.len().max(1));
    inner = inner
        .saturating_mul(kinds_listed)
        .saturating_mul(mprs_listed);
    let outer: Vec<usize> = axes
        .iter()
        .filter(|(k, _)| !matches!(*k, "kind" | "mpr"))
        .map(|(_, p)| p.len())
        .collect();
    let settings_count = outer.iter().fold(1usize, |a, &n| a.saturating_mul(n));
    let arm_bound = settings_count.saturating_mul(inner);
    if arm_bound > MAX_ARMS {
        let shape: Vec<String> = axes
            .iter()
            .map(|(k, p)| format!("{k} {}", p.len()))
            .chain(s.kinds.as_ref().map(|k| format!("kinds {}", k.len())))
            .chain(s.mprs.as_ref().map(|m| format!("mprs {}", m.len())))
            .collect();
        return Err(InputError::new(format!(
            "the sweep has up to {arm_bound} arms ({}): allowed is at most {MAX_ARMS} arms per \
             batch (split the sweep into several files)",
            shape.join(" x ")
        )));
    }
    let mut swept: Vec<&'static str> = axes
        .iter()
        .map(|(k, _)| *k)
        .filter(|k| !matches!(*k, "kind" | "mpr"))
        .collect();
    for (key, _, _, target) in &followers {
        if swept.contains(target) {
            swept.push(key);
        }
    }

    let base = toml::Table::try_from(s)
        .map_err(|e| InputError::new(format!("serialising the scenario: {e}")))?;
    let mut settings: Vec<Setting> = Vec::with_capacity(settings_count);
    let mut arms: Vec<Arm> = Vec::new();
    for index in 0..settings_count {
        let mut table = base.clone();
        let mut values: Vec<(&'static str, String)> = Vec::new();
        // Mixed radix, the first axis slowest.
        let mut rest = index;
        let mut digits = vec![0usize; outer.len()];
        for (d, &n) in digits.iter_mut().zip(&outer).rev() {
            *d = rest % n;
            rest /= n;
        }
        let mut d = 0;
        for (key, points) in &axes {
            match *key {
                "kind" => {
                    table.remove("kind");
                    let list = points.iter().map(|(v, _)| v.clone()).collect();
                    table.insert("kinds".into(), toml::Value::Array(list));
                }
                "mpr" => {
                    table.remove("mpr");
                    let list = points.iter().map(|(v, _)| v.clone()).collect();
                    table.insert("mprs".into(), toml::Value::Array(list));
                }
                _ => {
                    let (value, text) = &points[digits[d]];
                    d += 1;
                    table.insert((*key).to_string(), value.clone());
                    values.push((key, text.clone()));
                }
            }
        }
        for (key, follow, p, target) in &followers {
            let lead = match table.get(*target) {
                Some(toml::Value::Float(x)) => Some(*x),
                Some(toml::Value::Integer(i)) => Some(*i as f64),
                Some(_) => None,
                None => unset_default(target),
            };
            let prefix = || {
                if values.is_empty() {
                    String::new()
                } else {
                    format!("in the arm {}: ", setting_text(&values))
                }
            };
            let Some(lead) = lead else {
                return Err(InputError::new(format!(
                    "{}{key} follows {target}, which has no single number here: allowed is \
                     following a field set to a number, a list of numbers or a range",
                    prefix()
                )));
            };
            let x = follow
                .apply(key, lead)
                .map_err(|e| InputError::new(format!("{}{e}", prefix())))?;
            let (value, text) = p.value_of(x).ok_or_else(|| {
                InputError::new(format!(
                    "{}{key} = {} (following {target} = {}) is invalid: allowed is a finite value",
                    prefix(),
                    short(x),
                    short(lead)
                ))
            })?;
            table.insert((*key).to_string(), value);
            if swept.contains(key) {
                values.push((key, text));
            }
        }
        let in_arm = |e: InputError| {
            if values.is_empty() {
                e
            } else {
                InputError::new(format!("in the arm {}: {}", setting_text(&values), e.0))
            }
        };
        let concrete: Scenario = toml::Value::Table(table).try_into().map_err(|e| {
            in_arm(InputError::new(format!(
                "a swept value is invalid: {}",
                echo(e.message())
            )))
        })?;
        let (mut setting, setting_arms) =
            validate_setting(&concrete, settings.len()).map_err(in_arm)?;
        setting.values = values;
        arms.extend(setting_arms);
        settings.push(setting);
    }

    // Every file name of the batch distinct (swept values that only differ
    // in characters a file name cannot hold would overwrite each other).
    let mut plan = Plan {
        scenario: s.clone(),
        road: settings[0].road,
        vehicles: settings[0].vehicles,
        params: settings[0].params,
        placement: settings[0].placement,
        positions: settings[0].positions.clone(),
        steps: settings[0].steps,
        warmup_steps: settings[0].warmup_steps,
        leader_speed: settings[0].leader_speed,
        settings,
        swept,
        arms,
        runs: s.runs as u64,
        seed: s.seed.0,
    };
    if plan.is_sweep() {
        let mut names = HashSet::with_capacity(plan.arms.len());
        for arm in 0..plan.arms.len() {
            let name = plan.file_label(arm);
            if !names.insert(name.clone()) {
                return Err(InputError::new(format!(
                    "the arms `{}` and another share the file name `{}`: allowed are swept values \
                     that differ in letters, digits, '.' or '-'",
                    echo(&plan.label(arm)),
                    echo(&name)
                )));
            }
        }
    }
    // A batch keeps every run's curve until it reduces them in run order.
    let per_run: u64 = (0..plan.arms.len())
        .map(|a| plan.curve_len(a) as u64 * 8)
        .sum();
    let max_runs = (MAX_BATCH_BYTES / per_run.max(1)).max(1);
    if plan.runs > max_runs {
        return Err(InputError::field(
            "runs",
            plan.runs,
            format_args!(
                "at most {max_runs} for this scenario: a batch keeps each run's curve ({} \
                 points in all over {} arm(s)) in memory, at most {} GiB (MAX_BATCH_BYTES)",
                per_run / 8,
                plan.arms.len(),
                MAX_BATCH_BYTES >> 30
            ),
        ));
    }
    plan.scenario = normalised(s, &plan);
    Ok(plan)
}

fn setting_text(values: &[(&'static str, String)]) -> String {
    echo(
        &values
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect::<Vec<_>>()
            .join(", "),
    )
}

/// Validates one setting (a scenario whose only lists are `kinds` and
/// `mprs`) into its [`Setting`] and arms.
fn validate_setting(s: &Scenario, index: usize) -> Result<(Setting, Vec<Arm>), InputError> {
    let vehicles = one(&s.vehicles, "vehicles")?;
    if !(1..=CAPACITY as i64).contains(&vehicles) {
        return Err(InputError::field(
            "vehicles",
            vehicles,
            format_args!("1 to {CAPACITY}"),
        ));
    }
    let vehicles = vehicles as usize;
    let ring_length = s
        .ring_length
        .as_ref()
        .map(|p| one(p, "ring_length"))
        .transpose()?;
    let initial_spacing = s
        .initial_spacing
        .as_ref()
        .map(|p| one(p, "initial_spacing"))
        .transpose()?;
    let road = match s.road {
        RoadKind::Open => {
            if let Some(Real(l)) = ring_length {
                return Err(InputError::new(format!(
                    "ring_length = {} is invalid on the open road: allowed only with road = \"ring\" \
                     (the open road uses initial_spacing)",
                    short(l)
                )));
            }
            Road::Open {
                initial_spacing: initial_spacing.map_or(22.0, |r| r.0),
            }
        }
        RoadKind::Ring => {
            if let Some(Real(s0)) = initial_spacing {
                return Err(InputError::new(format!(
                    "initial_spacing = {} is invalid on the ring: allowed only with road = \"open\" \
                     (the ring starts at spacing ring_length / vehicles)",
                    short(s0)
                )));
            }
            Road::Ring {
                length: ring_length.map_or(crate::scenario::DEFAULT_RING_LENGTH, |r| r.0),
            }
        }
    };

    // Kinds and MPRs: the setting's arms.
    if s.kind.is_some() && s.kinds.is_some() {
        return Err(InputError::new(
            "kind and kinds are both set: allowed is one of them (kinds replaces kind)",
        ));
    }
    if s.mpr.is_some() && s.mprs.is_some() {
        return Err(InputError::new(
            "mpr and mprs are both set: allowed is one of them (mprs replaces mpr)",
        ));
    }
    let kinds: Vec<VehicleKind> = match &s.kinds {
        Some(list) => {
            if list.is_empty() {
                return Err(InputError::field(
                    "kinds",
                    "[]",
                    "a non-empty list of kinds",
                ));
            }
            let mut seen = HashSet::new();
            for k in list {
                if !seen.insert(k.0.name()) {
                    return Err(InputError::new(format!(
                        "kinds contains {} twice: allowed is each kind at most once",
                        k.0.name()
                    )));
                }
            }
            list.iter().map(|k| k.0).collect()
        }
        None => vec![
            s.kind
                .as_ref()
                .map(|k| one(k, "kind"))
                .transpose()?
                .map_or(VehicleKind::Hv, |k: KindName| k.0),
        ],
    };
    let mprs: Vec<f64> = match &s.mprs {
        Some(list) => {
            if list.is_empty() {
                return Err(InputError::field("mprs", "[]", "a non-empty list of MPRs"));
            }
            // A set of bit patterns: linear, where comparing every pair took
            // 22 s for 300,000 entries.
            let mut seen = HashSet::with_capacity(list.len());
            for m in list {
                if !(0.0..=1.0).contains(&m.0) {
                    return Err(InputError::new(format!(
                        "mprs contains {}: allowed is 0 to 1",
                        short(m.0)
                    )));
                }
                if !seen.insert((m.0 + 0.0).to_bits()) {
                    return Err(InputError::new(format!(
                        "mprs contains {} twice: allowed is each MPR at most once",
                        short(m.0)
                    )));
                }
            }
            list.iter().map(|m| m.0).collect()
        }
        None => {
            let mpr = s
                .mpr
                .as_ref()
                .map(|m| one(m, "mpr"))
                .transpose()?
                .map_or(0.0, |m| m.0);
            // Checked here as well as by the kernel: an all-HV arm never
            // passes its MPR on.
            if !(0.0..=1.0).contains(&mpr) {
                return Err(InputError::field("mpr", short(mpr), "0 to 1"));
            }
            vec![mpr]
        }
    };

    // Placement.
    let placement = one(&s.placement, "placement")?;
    let positions: Vec<usize> = match (placement, &s.positions) {
        (PlacementKind::Explicit, None) => {
            return Err(InputError::new(
                "positions is missing: placement = \"explicit\" needs a list of vehicle indices",
            ));
        }
        (PlacementKind::Explicit, Some(list)) => {
            if s.mprs.is_some() {
                return Err(InputError::new(
                    "mprs is invalid with placement = \"explicit\": allowed is one MPR (positions \
                     gives the count)",
                ));
            }
            if list.len() > vehicles {
                return Err(InputError::new(format!(
                    "positions lists {} indices: allowed is at most vehicles = {vehicles}, each \
                     vehicle at most once",
                    list.len()
                )));
            }
            let mut out = Vec::with_capacity(list.len());
            for &p in list {
                let index = usize::try_from(p).map_err(|_| {
                    InputError::new(format!(
                        "positions contains {p}: allowed are vehicle indices >= 0"
                    ))
                })?;
                out.push(index);
            }
            out
        }
        (other, Some(_)) => {
            return Err(InputError::new(format!(
                "positions is invalid with placement = \"{}\": allowed only with placement = \"explicit\"",
                serde_name(other)
            )));
        }
        (_, None) => Vec::new(),
    };

    let depth = one(&s.anticipation_depth, "anticipation_depth")?;
    if depth < 1 || depth > MAX_ANTICIPATION_DEPTH as i64 {
        return Err(InputError::field(
            "anticipation_depth",
            depth,
            format_args!("1 to {MAX_ANTICIPATION_DEPTH}"),
        ));
    }
    let params = Params {
        free_flow_speed: one(&s.free_flow_speed, "free_flow_speed")?.0,
        jam_spacing: one(&s.jam_spacing, "jam_spacing")?.0,
        time_gap: one(&s.time_gap, "time_gap")?.0,
        sigma: sigma_param(&one(&s.sigma, "sigma")?)?,
        guard: one(&s.guard, "guard")?.mode(),
        min_spacing: one(&s.min_spacing, "min_spacing")?.0,
        anticipation_depth: depth as usize,
        group_aggregation: match one(&s.group_aggregation, "group_aggregation")? {
            Aggregation::Mean => GroupAggregation::Mean,
            Aggregation::Min => GroupAggregation::Min,
        },
    };

    // Arms: every kind at every MPR; the all-HV baseline once.
    let mut arms: Vec<Arm> = Vec::new();
    let mut counts: std::collections::HashMap<(VehicleKind, usize), f64> =
        std::collections::HashMap::new();
    for &kind in &kinds {
        for &mpr in &mprs {
            let fleet = Fleet {
                kind,
                mpr,
                placement: if placement == PlacementKind::Explicit {
                    Placement::Explicit(&positions)
                } else {
                    Placement::Random
                },
            };
            let intelligent = if kind == VehicleKind::Hv {
                0
            } else {
                fleet.intelligent_count(vehicles)
            };
            // An intelligent kind at an MPR that rounds to no vehicle would
            // be an all-HV arm under another name.
            if kind != VehicleKind::Hv && intelligent == 0 && mpr > 0.0 {
                return Err(InputError::new(format!(
                    "mpr = {} gives round({} * {vehicles}) = 0 {} among {vehicles} vehicles, an \
                     empty arm: allowed is an MPR of at least 0.5 / vehicles = {} for one \
                     intelligent vehicle (or mpr = 0, or kind = \"HV\", for the all-HV baseline)",
                    short(mpr),
                    short(mpr),
                    kind.name(),
                    short(0.5 / vehicles as f64)
                )));
            }
            let arm = if intelligent == 0 {
                Arm {
                    kind: VehicleKind::Hv,
                    mpr: 0.0,
                    intelligent: 0,
                    setting: index,
                }
            } else {
                Arm {
                    kind,
                    // With explicit positions the kernel ignores the MPR; record
                    // the fraction actually on the road.
                    mpr: if placement == PlacementKind::Explicit {
                        intelligent as f64 / vehicles as f64
                    } else {
                        mpr
                    },
                    intelligent,
                    setting: index,
                }
            };
            // Two MPRs that round to the same count would simulate the same
            // arm twice under two names (and overwrite each other's files).
            match counts.get(&(arm.kind, arm.intelligent)) {
                Some(&twin) if twin != arm.mpr => {
                    return Err(InputError::new(format!(
                        "mprs contains {} and {}, which both give {} {} among {vehicles} vehicles: \
                         allowed are MPRs that give different counts (round(mpr * vehicles))",
                        short(twin),
                        short(arm.mpr),
                        arm.intelligent,
                        arm.kind.name()
                    )));
                }
                Some(_) => {}
                None => {
                    counts.insert((arm.kind, arm.intelligent), arm.mpr);
                    arms.push(arm);
                }
            }
        }
    }

    let mut setting = Setting {
        road,
        vehicles,
        params,
        placement,
        positions,
        steps: 0, // set below, once time_gap is known to be valid
        warmup_steps: 0,
        leader_speed: None,
        values: Vec::new(),
    };
    // The kernel's own validation, for every arm: its messages name the
    // scenario field (the keys are the kernel's Field names).
    let probe = Plan {
        scenario: Scenario::default(),
        road,
        vehicles,
        params,
        placement,
        positions: Vec::new(),
        settings: vec![setting.clone()],
        swept: Vec::new(),
        arms: arms.iter().map(|a| Arm { setting: 0, ..*a }).collect(),
        steps: 0,
        warmup_steps: 0,
        runs: 1,
        seed: 0,
        leader_speed: None,
    };
    for arm in 0..probe.arms.len() {
        probe
            .config(arm)
            .validate(CAPACITY)
            .map_err(|e| InputError::new(echo(&e.to_string())))?;
    }

    let tau = params.time_gap;
    let horizon = one(&s.horizon, "horizon")?.0;
    let horizon = real_field(
        "horizon",
        horizon,
        horizon.is_finite() && horizon > 0.0,
        "finite and > 0",
    )?;
    setting.steps = whole_steps("horizon", horizon, tau)?;
    let warmup = one(&s.warmup, "warmup")?.0;
    let warmup = real_field(
        "warmup",
        warmup,
        warmup.is_finite() && warmup >= 0.0 && warmup <= horizon,
        &format!("finite, >= 0 and <= horizon = {}", short(horizon)),
    )?;
    setting.warmup_steps = whole_steps("warmup", warmup, tau)?;
    if let Some(p) = &s.leader_speed {
        let Real(v) = one(p, "leader_speed")?;
        if matches!(road, Road::Ring { .. }) {
            return Err(InputError::new(format!(
                "leader_speed = {} is invalid on the ring: allowed only with road = \"open\"",
                short(v)
            )));
        }
        check_leader_speed(v).map_err(|e| InputError::new(echo(&e.to_string())))?;
        setting.leader_speed = Some(v);
    }
    Ok((setting, arms))
}

/// The kernel's noise intensity for a scenario's sigma: a constant, or a
/// table that the kernel checks point by point in `Config::validate`.
fn sigma_param(sigma: &SigmaValue) -> Result<Sigma, InputError> {
    match sigma {
        SigmaValue::Constant(Real(s)) => Ok(Sigma::constant(*s)),
        SigmaValue::Table(points) => Sigma::table(points).map_err(|e| {
            InputError::new(format!(
                "sigma = {} is invalid: {} (a table of [speed, sigma] points, at most {})",
                echo(&sigma.text()),
                echo(&e.to_string()),
                stopgo_kernel::MAX_SIGMA_POINTS
            ))
        }),
    }
}

/// Arms that `scenario show` lists one by one; more are summarised.
const SHOW_ARMS: usize = 64;

/// What `stopgo scenario show` prints: the batch's size (arms, runs and
/// total vehicle-steps) and its arms as comments, then the scenario as
/// commented TOML that reads back to the same scenario.
pub fn show(plan: &Plan) -> Result<String> {
    let runs = plan.arms.len() as u64 * plan.runs;
    let vs = plan.vehicle_steps();
    let mut out = format!(
        "# {} arm(s) x {} run(s) = {runs} runs, {vs} vehicle-steps in all ({:.3e})\n",
        plan.arms.len(),
        plan.runs,
        vs as f64
    );
    if plan.is_sweep() {
        out.push_str(&format!(
            "# swept: {} ({} setting(s), each with its kinds and MPRs)\n",
            plan.swept.join(", "),
            plan.settings.len()
        ));
    }
    if plan.arms.len() > 1 {
        for arm in 0..plan.arms.len().min(SHOW_ARMS) {
            out.push_str(&format!("#   arm {arm}: {}\n", plan.label(arm)));
        }
        if plan.arms.len() > SHOW_ARMS {
            out.push_str(&format!(
                "#   ... and {} more arm(s)\n",
                plan.arms.len() - SHOW_ARMS
            ));
        }
    }
    Ok(out + &plan.scenario.to_commented_toml()?)
}

fn serde_name(p: PlacementKind) -> &'static str {
    match p {
        PlacementKind::Random => "random",
        PlacementKind::Even => "even",
        PlacementKind::Block => "block",
        PlacementKind::Explicit => "explicit",
    }
}

/// The scenario with the defaults that apply made explicit, so that the
/// recorded scenario reads the same whoever wrote the file.
fn normalised(s: &Scenario, plan: &Plan) -> Scenario {
    let mut n = s.clone();
    match plan.road {
        Road::Open { initial_spacing } => {
            n.initial_spacing
                .get_or_insert(Param::One(Real(initial_spacing)));
        }
        Road::Ring { length } => {
            n.ring_length.get_or_insert(Param::One(Real(length)));
        }
    }
    if n.kinds.is_none() && n.kind.is_none() {
        n.kind = Some(Param::One(KindName(VehicleKind::Hv)));
    }
    if n.mprs.is_none() && n.mpr.is_none() {
        n.mpr = Some(Param::One(Real(0.0)));
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(text: &str) -> Result<Plan> {
        Plan::new(&Scenario::from_toml(text, "test")?)
    }

    #[test]
    fn defaults_match_model_md() {
        let p = plan("").unwrap();
        assert_eq!(p.vehicles, 100);
        assert_eq!(
            p.road,
            Road::Open {
                initial_spacing: 22.0
            }
        );
        assert_eq!(p.params, Params::default());
        assert_eq!(p.steps, 800);
        assert_eq!(p.warmup_steps, 200);
        assert_eq!(p.arms.len(), 1);
        assert!(p.arms[0].is_baseline());
    }

    #[test]
    fn baseline_is_deduplicated_across_mprs() {
        let p = plan("kinds = [\"HV\", \"MAV\"]\nmprs = [0.01, 0.02]\nvehicles = 200").unwrap();
        let labels: Vec<String> = p.arms.iter().map(|a| a.label(200)).collect();
        assert_eq!(labels, ["all-HV", "MAV 1%", "MAV 2%"]);
    }

    #[test]
    fn horizon_must_be_whole_steps() {
        let e = plan("horizon = 100").unwrap_err().to_string();
        assert!(
            e.contains("horizon = 100") && e.contains("99 or 100.5"),
            "{e}"
        );
        assert_eq!(plan("horizon = 100.5\nwarmup = 0").unwrap().steps, 67);
    }

    #[test]
    fn a_run_has_at_least_one_step() {
        for (text, field) in [
            ("horizon = 1e-10\nwarmup = 0", "horizon = "),
            (
                "time_gap = 1e308\nhorizon = 15\nwarmup = 0",
                "time_gap = 1e308 ",
            ),
            (
                "time_gap = 2e12\nhorizon = 1200\nwarmup = 0",
                "time_gap = 2e12 ",
            ),
            ("time_gap = 10\nhorizon = 5\nwarmup = 0", "horizon = 5 "),
            (
                "initial_spacing = 1e308\nvehicles = 5",
                "initial_spacing = 1e308 ",
            ),
            ("horizon = 1.4\nwarmup = 0", "horizon = 1.4"),
            ("horizon = 15\nwarmup = 1e-10", "warmup = "),
        ] {
            let e = plan(text).unwrap_err().to_string();
            assert!(e.starts_with(field) && e.contains("allowed"), "{text}: {e}");
        }
        let e = plan("horizon = 1e-10\nwarmup = 0").unwrap_err().to_string();
        assert!(e.contains("at least one step"), "{e}");
        assert_eq!(plan("horizon = 1.5\nwarmup = 0").unwrap().steps, 1);
    }

    #[test]
    fn kernel_errors_name_the_field() {
        let e = plan("road = \"ring\"\nring_length = 10\nvehicles = 10")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("ring_length = 10"), "{e}");
        let e = plan("sigma = -1").unwrap_err().to_string();
        assert!(e.starts_with("sigma = -1"), "{e}");
    }

    #[test]
    fn percent_formats_compactly() {
        assert_eq!(percent(0.02), "2");
        assert_eq!(percent(0.125), "12.5");
        assert_eq!(percent(0.0), "0");
    }

    #[test]
    fn a_sweep_is_the_product_with_kinds_and_mprs_innermost() {
        let p = plan(
            "sigma = [0.1, 0.5]\nplacement = [\"even\", \"block\"]\nkinds = [\"HV\", \"MAV\"]\n\
             mprs = [0.01, 0.02]\nvehicles = 200",
        )
        .unwrap();
        assert_eq!(p.swept, ["placement", "sigma"]);
        assert_eq!(p.settings.len(), 4);
        assert_eq!(p.arms.len(), 4 * 3);
        let labels: Vec<String> = (0..p.arms.len()).map(|a| p.label(a)).collect();
        assert_eq!(labels[0], "placement=even sigma=0.1 all-HV");
        assert_eq!(labels[2], "placement=even sigma=0.1 MAV 2%");
        assert_eq!(labels[3], "placement=even sigma=0.5 all-HV");
        assert_eq!(labels[11], "placement=block sigma=0.5 MAV 2%");
        assert_eq!(p.file_label(11), "placement-block_sigma-0.5_MAV-2pct");
        assert_eq!(p.setting(4).params.sigma, Sigma::constant(0.5));
        assert_eq!(p.setting(7).placement, PlacementKind::Block);
        assert_eq!(p.vehicle_steps(), 12 * 800 * 200);
    }

    #[test]
    fn kind_and_mpr_lists_are_the_kinds_and_mprs_of_each_setting() {
        let listed =
            plan("kind = [\"HV\", \"MAV\"]\nmpr = { from = 0.01, to = 0.02, steps = 2 }").unwrap();
        let spelled = plan("kinds = [\"HV\", \"MAV\"]\nmprs = [0.01, 0.02]").unwrap();
        assert_eq!(listed.arms, spelled.arms);
        assert!(!listed.is_sweep());
    }

    #[test]
    fn a_scenario_without_lists_is_one_setting_as_before() {
        let p = plan("kinds = [\"HV\", \"AV\"]\nmpr = 0.02").unwrap();
        assert_eq!(p.settings.len(), 1);
        assert!(p.swept.is_empty() && p.settings[0].values.is_empty());
        assert_eq!(p.label(1), "AV 2%");
        assert_eq!(p.file_label(1), "AV-2pct");
    }

    #[test]
    fn followers_keep_the_density_and_are_columns_when_their_lead_is_swept() {
        let p = plan(
            "road = \"ring\"\nring_length = { from = 2000.0, to = 8000.0, steps = 4 }\n\
             vehicles = { follow = \"ring_length\", per = 30.0 }\nhorizon = 15\nwarmup = 0",
        )
        .unwrap();
        assert_eq!(p.swept, ["ring_length", "vehicles"]);
        let n: Vec<usize> = p.settings.iter().map(|s| s.vehicles).collect();
        assert_eq!(n, [67, 133, 200, 267]);
        assert_eq!(p.label(2), "ring_length=6000 vehicles=200 all-HV");
        // A follower of a field that is not swept is a plain value.
        let p = plan("warmup = { follow = \"horizon\", times = 0.25 }").unwrap();
        assert!(p.swept.is_empty());
        assert_eq!(p.warmup_steps, 200);
        for (text, needle) in [
            (
                "vehicles = { follow = \"vehicles\", per = 2.0 }",
                "not itself",
            ),
            (
                "vehicles = { follow = \"kind\", per = 2.0 }",
                "not kind or mpr",
            ),
            (
                "vehicles = { follow = \"seed\", per = 2.0 }",
                "another numeric",
            ),
            ("vehicles = { follow = \"horizon\", per = 0.0 }", "per != 0"),
            (
                "vehicles = { follow = \"horizon\" }",
                "exactly one of per or times",
            ),
            (
                "warmup = { follow = \"horizon\", times = 1.0 }\nhorizon = { follow = \"warmup\", times = 1.0 }",
                "not a follower",
            ),
            (
                "vehicles = { follow = \"leader_speed\", per = 1.0 }",
                "no single number",
            ),
        ] {
            let e = plan(text).unwrap_err().to_string();
            assert!(e.contains(needle), "{text}: {e}");
        }
    }

    #[test]
    fn errors_name_the_arm() {
        let e = plan("sigma = [0.25, -1.0]").unwrap_err().to_string();
        assert!(e.starts_with("in the arm sigma = -1: sigma = -1"), "{e}");
        let e = plan(
            "road = \"ring\"\nring_length = [2500.0, 20.0]\nvehicles = 10\nhorizon = 15\nwarmup = 0",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("in the arm ring_length = 20: ring_length = 20"),
            "{e}"
        );
        let e = plan("vehicles = [100, 10]\nkind = \"MAV\"\nmpr = 0.02")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("in the arm vehicles = 10: mpr = 0.02 gives round(0.02 * 10) = 0 MAV"),
            "{e}"
        );
    }

    #[test]
    fn empty_arms_are_refused_and_explicit_zero_is_the_baseline() {
        let e = plan("kind = \"MAV\"\nmpr = 0.001").unwrap_err().to_string();
        assert!(
            e.contains("mpr = 0.001 gives round(0.001 * 100) = 0 MAV among 100 vehicles")
                && e.contains("at least 0.5 / vehicles = 0.005"),
            "{e}"
        );
        let p = plan("kind = \"MAV\"\nmpr = 0").unwrap();
        assert!(p.arms[0].is_baseline());
    }

    #[test]
    fn the_arm_and_memory_limits_are_named() {
        let e = plan("sigma = { from = 0.1, to = 1.0, steps = 100 }\nhorizon = { from = 15, to = 150, steps = 50 }")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("up to 5000 arms") && e.contains("at most 4096 arms"),
            "{e}"
        );
        let e = plan(
            "road = \"ring\"\nvehicles = 10\nring_length = 300\nhorizon = 1500000\nwarmup = 0\n\
             sigma = [0.1, 0.2, 0.3, 0.4]\nruns = 1000",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("runs = 1000 is invalid") && e.contains("MAX_BATCH_BYTES"),
            "{e}"
        );
    }

    #[test]
    fn positions_longer_than_vehicles_are_named() {
        let list: Vec<String> = (1..=12).map(|i| i.to_string()).collect();
        let e = plan(&format!(
            "vehicles = 10\nkind = \"AV\"\nplacement = \"explicit\"\npositions = [{}]",
            list.join(", ")
        ))
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("positions lists 12 indices"), "{e}");
    }

    #[test]
    fn large_mpr_lists_are_checked_in_linear_time() {
        // 200,000 distinct MPRs: a pairwise check would take seconds; the set
        // check finds the duplicate at the end.
        let mut list: Vec<String> = (0..200_000)
            .map(|i| format!("{}", i as f64 / 200_000.0))
            .collect();
        list.push("0.5".into());
        let s = Scenario {
            mprs: Some(list.iter().map(|m| Real(m.parse().unwrap())).collect()),
            ..Scenario::default()
        };
        let e = validate_setting(&s, 0).unwrap_err().to_string();
        assert_eq!(
            e,
            "mprs contains 0.5 twice: allowed is each MPR at most once"
        );
    }

    #[test]
    fn floats_in_messages_are_short() {
        let e = plan("initial_spacing = 1e308\nhorizon = 1e308")
            .unwrap_err()
            .to_string();
        assert!(e.len() < 300 && !e.contains("00000000000000000000"), "{e}");
    }
}
