//! Validation: a raw [`Scenario`] becomes a [`Plan`] before any work starts.
//!
//! This is the lowargs -> hiargs step of ripgrep: every field is checked
//! here, host-side rules first (types, road-specific fields, whole-step
//! horizons) and then the kernel's own [`Config::validate`] for every
//! kind and MPR of the batch, so nothing half-runs on bad input. Each
//! failure is an [`InputError`] naming the field, the value and what is
//! allowed; `main` turns it into exit code 2.

use crate::error::InputError;
use crate::scenario::{Aggregation, PlacementKind, Real, RoadKind, Scenario};
use anyhow::Result;
use stopgo_kernel::{
    Config, Fleet, GroupAggregation, MAX_ANTICIPATION_DEPTH, Params, Placement, Road, VehicleKind,
    check_leader_speed,
};

/// Vehicle capacity of the host's kernel instances.
pub const CAPACITY: usize = 2048;
/// The kernel simulation type the host runs.
pub type HostSim = stopgo_kernel::Sim<CAPACITY>;
/// Most Monte Carlo runs per kind and MPR.
pub const MAX_RUNS: u64 = 1_000_000;
/// Most steps of one run (`horizon / time_gap`).
pub const MAX_STEPS: u64 = 10_000_000;
// Within the range of the kernel's guarantees (finite, meaningful states).
const _: () = assert!(MAX_STEPS <= stopgo_kernel::MAX_STEPS);
/// Largest memory, in bytes, that a batch's per-run curves may take.
pub const MAX_BATCH_BYTES: u64 = 4 << 30;

/// One arm of a batch: an intelligent kind at an MPR. Every arm sees the
/// same noise for the same run index (common random numbers).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Arm {
    /// The intelligent kind (HV: the all-HV baseline).
    pub kind: VehicleKind,
    /// The MPR given to the kernel (0 for the baseline).
    pub mpr: f64,
    /// Number of intelligent vehicles, `round(mpr N)` or the explicit count.
    pub intelligent: usize,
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

    /// Short label for legends and file names: `all-HV`, `MAV 2%`.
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

    /// A label safe in file names: `all-HV`, `MAV-2pct`.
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

/// A validated scenario: what the kernel and the batch engine need.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The scenario, normalised (defaults filled in); recorded in metadata.
    pub scenario: Scenario,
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
    /// Kinds and MPRs of the batch, in scenario order, baseline deduplicated.
    pub arms: Vec<Arm>,
    /// Steps of each run: `horizon / time_gap`.
    pub steps: u64,
    /// First step of the metric window: `warmup / time_gap`.
    pub warmup_steps: u64,
    /// Runs per arm.
    pub runs: u64,
    /// Master seed.
    pub seed: u64,
    /// Constant leader speed, when set.
    pub leader_speed: Option<f64>,
}

impl Plan {
    /// The kernel configuration of `arm`.
    pub fn config(&self, arm: usize) -> Config<'_> {
        let a = self.arms[arm];
        let placement = match self.placement {
            PlacementKind::Random => Placement::Random,
            PlacementKind::Even => Placement::Even,
            PlacementKind::Block => Placement::Block,
            PlacementKind::Explicit => Placement::Explicit(&self.positions),
        };
        Config {
            road: self.road,
            vehicles: self.vehicles,
            params: self.params,
            fleet: Fleet {
                kind: a.kind,
                mpr: a.mpr,
                placement,
            },
            warmup_steps: self.warmup_steps,
        }
    }

    /// Whether the road is a ring.
    pub fn is_ring(&self) -> bool {
        matches!(self.road, Road::Ring { .. })
    }

    /// Simulated vehicle-steps of the whole batch (for throughput figures).
    pub fn vehicle_steps(&self) -> u64 {
        self.arms.len() as u64 * self.runs * self.steps * self.vehicles as u64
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
        Err(InputError::field(field, value, allowed))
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
            value,
            format_args!("at most {} s ({MAX_STEPS} steps)", MAX_STEPS as f64 * tau),
        ));
    }
    stopgo_kernel::whole_steps(value, tau).ok_or_else(|| {
        let below = (value / tau).floor() * tau;
        let nearest = if below < tau {
            format!("at least one step: {tau}")
        } else {
            format!("nearest: {below} or {}", below + tau)
        };
        InputError::field(
            field,
            value,
            format_args!(
                "a whole multiple of time_gap = {tau} s, so that each run is a whole number of \
                 steps ({nearest})"
            ),
        )
    })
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
            format_args!("{:?}", s.name),
            "a non-empty name of letters, digits, '-', '_' and '.'",
        ));
    }
    if s.vehicles < 1 || s.vehicles > CAPACITY as i64 {
        return Err(InputError::field(
            "vehicles",
            s.vehicles,
            format_args!("1 to {CAPACITY}"),
        ));
    }
    let vehicles = s.vehicles as usize;
    let road = match s.road {
        RoadKind::Open => {
            if let Some(Real(l)) = s.ring_length {
                return Err(InputError::new(format!(
                    "ring_length = {l} is invalid on the open road: allowed only with road = \"ring\" \
                     (the open road uses initial_spacing)"
                )));
            }
            Road::Open {
                initial_spacing: s.initial_spacing.map_or(22.0, |r| r.0),
            }
        }
        RoadKind::Ring => {
            if let Some(Real(s0)) = s.initial_spacing {
                return Err(InputError::new(format!(
                    "initial_spacing = {s0} is invalid on the ring: allowed only with road = \"open\" \
                     (the ring starts at spacing ring_length / vehicles)"
                )));
            }
            Road::Ring {
                length: s
                    .ring_length
                    .map_or(crate::scenario::DEFAULT_RING_LENGTH, |r| r.0),
            }
        }
    };

    // Kinds and MPRs: the batch's arms.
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
            for (j, k) in list.iter().enumerate() {
                if list[..j].contains(k) {
                    return Err(InputError::new(format!(
                        "kinds contains {} twice: allowed is each kind at most once",
                        k.0.name()
                    )));
                }
            }
            list.iter().map(|k| k.0).collect()
        }
        None => vec![s.kind.map_or(VehicleKind::Hv, |k| k.0)],
    };
    let mprs: Vec<f64> = match &s.mprs {
        Some(list) => {
            if list.is_empty() {
                return Err(InputError::field("mprs", "[]", "a non-empty list of MPRs"));
            }
            for (j, m) in list.iter().enumerate() {
                if !(0.0..=1.0).contains(&m.0) {
                    return Err(InputError::new(format!(
                        "mprs contains {}: allowed is 0 to 1",
                        m.0
                    )));
                }
                if list[..j].contains(m) {
                    return Err(InputError::new(format!(
                        "mprs contains {} twice: allowed is each MPR at most once",
                        m.0
                    )));
                }
            }
            list.iter().map(|m| m.0).collect()
        }
        None => {
            let mpr = s.mpr.map_or(0.0, |m| m.0);
            // Checked here as well as by the kernel: an all-HV arm never
            // passes its MPR on.
            if !(0.0..=1.0).contains(&mpr) {
                return Err(InputError::field("mpr", mpr, "0 to 1"));
            }
            vec![mpr]
        }
    };

    // Placement.
    let positions: Vec<usize> = match (s.placement, &s.positions) {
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

    if s.anticipation_depth < 1 || s.anticipation_depth > MAX_ANTICIPATION_DEPTH as i64 {
        return Err(InputError::field(
            "anticipation_depth",
            s.anticipation_depth,
            format_args!("1 to {MAX_ANTICIPATION_DEPTH}"),
        ));
    }
    let params = Params {
        free_flow_speed: s.free_flow_speed.0,
        jam_spacing: s.jam_spacing.0,
        time_gap: s.time_gap.0,
        sigma: stopgo_kernel::Sigma::constant(s.sigma.0),
        guard: stopgo_kernel::GuardMode::from_bool(s.guard),
        min_spacing: s.min_spacing.0,
        anticipation_depth: s.anticipation_depth as usize,
        group_aggregation: match s.group_aggregation {
            Aggregation::Mean => GroupAggregation::Mean,
            Aggregation::Min => GroupAggregation::Min,
        },
    };

    // Arms: every kind at every MPR; the all-HV baseline once.
    let mut arms: Vec<Arm> = Vec::new();
    for &kind in &kinds {
        for &mpr in &mprs {
            let fleet = Fleet {
                kind,
                mpr,
                placement: if s.placement == PlacementKind::Explicit {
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
            let arm = if intelligent == 0 {
                Arm {
                    kind: VehicleKind::Hv,
                    mpr: 0.0,
                    intelligent: 0,
                }
            } else {
                Arm {
                    kind,
                    // With explicit positions the kernel ignores the MPR; record
                    // the fraction actually on the road.
                    mpr: if s.placement == PlacementKind::Explicit {
                        intelligent as f64 / vehicles as f64
                    } else {
                        mpr
                    },
                    intelligent,
                }
            };
            // Two MPRs that round to the same count would simulate the same
            // arm twice under two names (and overwrite each other's files).
            if let Some(twin) = arms.iter().find(|a| {
                a.kind == arm.kind && a.intelligent == arm.intelligent && a.mpr != arm.mpr
            }) {
                return Err(InputError::new(format!(
                    "mprs contains {} and {}, which both give {} {} among {vehicles} vehicles: \
                     allowed are MPRs that give different counts (round(mpr * vehicles))",
                    twin.mpr,
                    arm.mpr,
                    arm.intelligent,
                    arm.kind.name()
                )));
            }
            if !arms.contains(&arm) {
                arms.push(arm);
            }
        }
    }

    let mut plan = Plan {
        scenario: s.clone(),
        road,
        vehicles,
        params,
        placement: s.placement,
        positions,
        arms,
        steps: 0, // set below, once time_gap is known to be valid
        warmup_steps: 0,
        runs: 1,
        seed: s.seed.0,
        leader_speed: None,
    };
    // The kernel's own validation, for every arm: its messages name the
    // scenario field (the keys are the kernel's Field names).
    for arm in 0..plan.arms.len() {
        plan.config(arm)
            .validate(CAPACITY)
            .map_err(|e| InputError::new(e.to_string()))?;
    }

    let tau = params.time_gap;
    let horizon = real_field(
        "horizon",
        s.horizon.0,
        s.horizon.0.is_finite() && s.horizon.0 > 0.0,
        "finite and > 0",
    )?;
    plan.steps = whole_steps("horizon", horizon, tau)?;
    let warmup = real_field(
        "warmup",
        s.warmup.0,
        s.warmup.0.is_finite() && s.warmup.0 >= 0.0 && s.warmup.0 <= horizon,
        &format!("finite, >= 0 and <= horizon = {horizon}"),
    )?;
    plan.warmup_steps = whole_steps("warmup", warmup, tau)?;
    if s.runs < 1 || s.runs as u64 > MAX_RUNS {
        return Err(InputError::field(
            "runs",
            s.runs,
            format_args!("1 to {MAX_RUNS}"),
        ));
    }
    plan.runs = s.runs as u64;
    // A batch keeps every run's curve until it reduces them in run order.
    let curve_len = if plan.is_ring() {
        plan.steps + 1
    } else {
        vehicles as u64
    };
    let per_run = curve_len * 8 * plan.arms.len() as u64;
    let max_runs = (MAX_BATCH_BYTES / per_run).max(1);
    if plan.runs > max_runs {
        return Err(InputError::field(
            "runs",
            plan.runs,
            format_args!(
                "at most {max_runs} for this scenario: a batch keeps each run's {curve_len}-point \
                 curve for {} kind(s) and MPR(s) in memory, at most {} GiB",
                plan.arms.len(),
                MAX_BATCH_BYTES >> 30
            ),
        ));
    }
    if let Some(Real(v)) = s.leader_speed {
        if plan.is_ring() {
            return Err(InputError::new(format!(
                "leader_speed = {v} is invalid on the ring: allowed only with road = \"open\""
            )));
        }
        check_leader_speed(v).map_err(|e| InputError::new(e.to_string()))?;
        plan.leader_speed = Some(v);
    }
    plan.scenario = normalised(s, &plan);
    Ok(plan)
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
        Road::Open { initial_spacing } => n.initial_spacing = Some(Real(initial_spacing)),
        Road::Ring { length } => n.ring_length = Some(Real(length)),
    }
    if n.kinds.is_none() && n.kind.is_none() {
        n.kind = Some(crate::scenario::KindName(VehicleKind::Hv));
    }
    if n.mprs.is_none() && n.mpr.is_none() {
        n.mpr = Some(Real(0.0));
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
}
