//! One run of one arm: the kernel stepped for the plan's horizon, and what
//! the host keeps of it.
//!
//! This is the only place the host drives the kernel. `stopgo run` (and
//! the single runs of `stopgo paper`) calls [`simulate`] with an observer
//! that records trajectories, through the scalar [`Sim`](stopgo_kernel::Sim);
//! a Monte Carlo batch calls [`simulate_group`], which steps [`LANES`] runs
//! of one arm together in the lock-step kernel ([`Lanes`]), whose every lane
//! is bit for bit the `Sim` of its run, and [`simulate_in`] for its single
//! runs. Both build a run's [`RunResult`] from its metric accumulators and
//! curve in one place, so `stopgo run --run-index K` is exactly run K of
//! the batch (`host/tests/batch.rs` checks the batches byte for byte
//! through their outputs).

use crate::plan::{CAPACITY, HALF_LANES, HostSim, LANES, Plan, SMALL_GROUP_CAPACITY};
use anyhow::{Context, Result};
use stopgo_kernel::{Lanes, Metrics, VehicleKind};

/// What one run contributes to a batch.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    /// Smallest spacing of any vehicle at any step, m.
    pub min_spacing: f64,
    /// Times the collision guard lowered a speed.
    pub guard_activations: u64,
    /// Vehicle-states closer than `min_spacing` (guard off only).
    pub overlaps: u64,
    /// Fraction of vehicle-steps that ended at speed exactly 0.
    pub stopped_fraction: f64,
    /// Steps in which the exact guard found no anchor on the ring and fell
    /// back to the conservative cap (docs/model.md §2.1).
    pub guard_fallbacks: u64,
    /// The run's wave speed, m/s relative to the road (negative: upstream);
    /// `None` when the run had no wave to measure (docs/model.md §7.1).
    pub wave_speed: Option<f64>,
    /// The run's metric curve. Open road: each follower's speed standard
    /// deviation over the window, followers 1..=N. Ring: the cross-vehicle
    /// speed standard deviation at steps 0..=steps.
    pub curve: Vec<f64>,
}

impl RunResult {
    /// The headline number: the last follower's speed std (open road) or
    /// the cross-vehicle std at the end of the horizon (ring).
    pub fn headline(&self) -> f64 {
        self.curve.last().copied().unwrap_or(f64::NAN)
    }

    /// The curve's average, a per-run number for paired comparisons beyond
    /// the headline: the mean speed std over all followers (open road), or
    /// the mean cross-vehicle speed std over the steps of the window
    /// `[warmup, horizon]` (ring). NaN when there is nothing to average.
    pub fn curve_mean(&self, plan: &Plan, arm: usize) -> f64 {
        let values = if plan.is_ring() {
            let first = usize::try_from(plan.setting(arm).warmup_steps).unwrap_or(usize::MAX);
            self.curve.get(first..).unwrap_or(&[])
        } else {
            &self.curve[..]
        };
        if values.is_empty() {
            f64::NAN
        } else {
            values.iter().sum::<f64>() / values.len() as f64
        }
    }
}

/// Runs `run` of `arm`, calling `observe` on the initial state and after
/// every step.
pub fn simulate<F: FnMut(&HostSim)>(
    plan: &Plan,
    arm: usize,
    run: u64,
    observe: F,
) -> Result<RunResult> {
    simulate_in(&mut None, plan, arm, run, observe)
}

/// [`simulate`] in a reusable simulation: `slot` holds a boxed `Sim` from
/// an earlier run (or `None`), which the kernel re-initialises in place
/// with [`Sim::reset`](stopgo_kernel::Sim::reset) — the same state
/// [`Sim::new`](stopgo_kernel::Sim::new) builds, without a new 80 kB
/// allocation and copy per run. A batch worker keeps one slot.
///
/// Never inlined: the first run of a slot builds its `Sim` by value, and
/// inlined into its caller that temporary would stay in the caller's
/// stack frame (once in every level of rayon's recursive splitting, which
/// batches used before their workers took jobs from one list).
#[inline(never)]
pub fn simulate_in<F: FnMut(&HostSim)>(
    slot: &mut Option<Box<HostSim>>,
    plan: &Plan,
    arm: usize,
    run: u64,
    mut observe: F,
) -> Result<RunResult> {
    let config = plan.config(arm);
    let setting = plan.setting(arm);
    let context = || format!("building run {run} of arm {arm}");
    let sim = match slot {
        Some(sim) => {
            sim.reset(&config, plan.seed, run).with_context(context)?;
            sim
        }
        None => slot.insert(Box::new(
            HostSim::new(&config, plan.seed, run).with_context(context)?,
        )),
    };
    if let Some(speed) = setting.leader_speed {
        sim.set_leader_speed(speed)
            .context("setting leader_speed")?;
    }
    observe(sim);
    if plan.is_ring() {
        let mut spread = Vec::with_capacity(setting.steps as usize + 1);
        spread.push(sim.speed_spread());
        for _ in 0..setting.steps {
            sim.step();
            observe(sim);
            spread.push(sim.speed_spread());
        }
        Ok(run_result(sim.metrics(), spread))
    } else {
        for _ in 0..setting.steps {
            sim.step();
            observe(sim);
        }
        let m = sim.metrics();
        Ok(run_result(m, follower_stds(m, setting.vehicles)))
    }
}

/// Runs `runs` (1 to [`LANES`] run indices) of `arm` together in the
/// lock-step kernel: one [`RunResult`] per run, in the order of `runs`,
/// each bit for bit what [`simulate`] gives for that run (the lanes are
/// bit-identical to `Sim`, and the curve and result are built as there).
///
/// Up to [`HALF_LANES`] runs go to a group of that many lanes, more to one
/// of [`LANES`]. `slots` holds the boxed groups of earlier calls, which the
/// kernel re-initialises in place with [`Lanes::reset`]: of capacity
/// [`SMALL_GROUP_CAPACITY`] for an arm of at most that many vehicles, else
/// [`CAPACITY`] (about 1.6 MB), each built once per batch worker.
pub fn simulate_group(
    slots: &mut GroupSlots,
    plan: &Plan,
    arm: usize,
    runs: &[u64],
) -> Result<Vec<RunResult>> {
    let small = plan.setting(arm).vehicles <= SMALL_GROUP_CAPACITY;
    match (small, runs.len() <= HALF_LANES) {
        (true, true) => simulate_group_in(&mut slots.small_half, plan, arm, runs),
        (true, false) => simulate_group_in(&mut slots.small, plan, arm, runs),
        (false, true) => simulate_group_in(&mut slots.large_half, plan, arm, runs),
        (false, false) => simulate_group_in(&mut slots.large, plan, arm, runs),
    }
}

/// A boxed lock-step group, built on first use.
type Slot<const CAP: usize, const L: usize> = Option<Box<Lanes<CAP, L>>>;

/// The lock-step groups that a batch worker reuses, one of each capacity
/// and width, each built on its first use.
#[derive(Debug, Default)]
pub struct GroupSlots {
    small: Slot<SMALL_GROUP_CAPACITY, LANES>,
    small_half: Slot<SMALL_GROUP_CAPACITY, HALF_LANES>,
    large: Slot<CAPACITY, LANES>,
    large_half: Slot<CAPACITY, HALF_LANES>,
}

/// [`simulate_group`] in a group of capacity `CAP` and `L` lanes. Never
/// inlined, for the same reason as [`simulate_in`].
#[inline(never)]
fn simulate_group_in<const CAP: usize, const L: usize>(
    slot: &mut Slot<CAP, L>,
    plan: &Plan,
    arm: usize,
    runs: &[u64],
) -> Result<Vec<RunResult>> {
    let config = plan.config(arm);
    let setting = plan.setting(arm);
    let context = || {
        let first = runs.first().copied().unwrap_or_default();
        format!("building run {first} of arm {arm}")
    };
    let lanes = match slot {
        Some(lanes) => {
            lanes
                .reset(&config, plan.seed, runs)
                .with_context(context)?;
            lanes
        }
        None => slot.insert(Box::new(
            Lanes::new(&config, plan.seed, runs).with_context(context)?,
        )),
    };
    if let Some(speed) = setting.leader_speed {
        lanes
            .set_leader_speed(speed)
            .context("setting leader_speed")?;
    }
    let active = lanes.active();
    // The ring's curves are the spreads recorded at every step; the open
    // road's are read from each lane's metrics at the end.
    let mut spreads: Option<Vec<Vec<f64>>> = None;
    if plan.is_ring() {
        let curves = spreads.insert(
            (0..active)
                .map(|_| Vec::with_capacity(setting.steps as usize + 1))
                .collect(),
        );
        let mut push = |values: [f64; L]| {
            for (curve, v) in curves.iter_mut().zip(values) {
                curve.push(v);
            }
        };
        push(lanes.speed_spreads());
        for _ in 0..setting.steps {
            lanes.step();
            push(lanes.speed_spreads());
        }
    } else {
        lanes.run(setting.steps);
    }
    let mut spreads = spreads.map(Vec::into_iter);
    (0..active)
        .map(|j| {
            let m = lanes.lane(j).context("a lane of the group")?.metrics();
            let curve = match spreads.as_mut().and_then(Iterator::next) {
                Some(spread) => spread,
                None => follower_stds(&m, setting.vehicles),
            };
            Ok(run_result(&m, curve))
        })
        .collect()
}

/// The open road's curve: each follower's speed standard deviation over
/// the window.
fn follower_stds<const CAP: usize>(m: &Metrics<CAP>, vehicles: usize) -> Vec<f64> {
    (0..vehicles).map(|slot| m.speed_std(slot)).collect()
}

/// What a run keeps: its metrics' totals and its curve.
fn run_result<const CAP: usize>(m: &Metrics<CAP>, curve: Vec<f64>) -> RunResult {
    RunResult {
        min_spacing: m.min_spacing(),
        guard_activations: m.guard_activations(),
        overlaps: m.overlaps(),
        stopped_fraction: m.stopped_fraction(),
        guard_fallbacks: m.guard_fallbacks(),
        wave_speed: m.wave_speed(),
        curve,
    }
}

/// Every vehicle's position and speed at every step of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Time of each recorded state, s (`steps * tau`).
    pub time: Vec<f64>,
    /// One track per vehicle, in docs/model.md §1 numbering (open road: the leader
    /// first as vehicle 0, then followers 1..=N; ring: 0..N-1).
    pub vehicles: Vec<VehicleTrack>,
}

/// One vehicle of a [`Trajectory`].
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleTrack {
    /// docs/model.md §1 vehicle number.
    pub index: usize,
    /// The vehicle's kind; `None` for the open road's exogenous leader.
    pub kind: Option<VehicleKind>,
    /// Position at each recorded time, m (never wrapped).
    pub position: Vec<f64>,
    /// Speed at each recorded time, m/s.
    pub speed: Vec<f64>,
}

impl VehicleTrack {
    /// The kind's name for tables: `HV`, ..., or `leader`.
    pub fn kind_name(&self) -> &'static str {
        self.kind.map_or("leader", VehicleKind::name)
    }
}

/// Runs `run` of `arm` and records its whole trajectory in memory.
pub fn record(plan: &Plan, arm: usize, run: u64) -> Result<(RunResult, Trajectory)> {
    record_into(plan, arm, run, 1, None)
}

/// Most vehicle-states (one vehicle at one recorded time) that the figures'
/// copy of a streamed run holds: 2^21, about 35 MB of positions and speeds,
/// and an SVG of a few tens of MB at most.
pub const FIGURE_STATES: u64 = 1 << 21;

/// Most states per vehicle that the figures' copy holds: 4096, more than
/// three per pixel column of a [`WIDTH`](crate::plot::WIDTH)-pixel figure
/// (and more than the 2401 of the longest preset, which is drawn whole).
pub const FIGURE_STATES_PER_VEHICLE: u64 = 4096;

/// The stride of the figures' copy of a run: every `stride`-th state (and
/// the last) is kept, so that at most [`FIGURE_STATES_PER_VEHICLE`] states
/// per vehicle and about [`FIGURE_STATES`] vehicle-states in all are held.
/// 1 (every state) for every preset. A longer run is drawn from its states
/// at every `stride * tau` seconds: the speeds shown are samples of the run,
/// never averages.
pub fn figure_stride(plan: &Plan, arm: usize) -> u64 {
    let setting = plan.setting(arm);
    let vehicles = setting.vehicles as u64 + u64::from(!plan.is_ring());
    let states = setting.steps + 1;
    let per_vehicle = (FIGURE_STATES / vehicles).clamp(2, FIGURE_STATES_PER_VEHICLE);
    states.div_ceil(per_vehicle).max(1)
}

/// Runs `run` of `arm`, streaming every state into `csv` (the trajectory
/// table, byte for byte what [`trajectories_csv`](crate::output::trajectories_csv)
/// of the whole run gives) while it runs, and returns, for the figures, a
/// copy holding every [`figure_stride`]-th state: memory stays bounded
/// whatever the horizon.
pub fn record_streaming(
    plan: &Plan,
    arm: usize,
    run: u64,
    csv: crate::output::TrajectoryCsvWriter,
) -> Result<(RunResult, Trajectory)> {
    let mut csv = csv;
    let out = record_into(plan, arm, run, figure_stride(plan, arm), Some(&mut csv))?;
    csv.finish()?;
    Ok(out)
}

/// [`record`] with a stride for the in-memory copy and an optional table
/// written at every state.
fn record_into(
    plan: &Plan,
    arm: usize,
    run: u64,
    stride: u64,
    mut csv: Option<&mut crate::output::TrajectoryCsvWriter>,
) -> Result<(RunResult, Trajectory)> {
    let steps = plan.setting(arm).steps;
    let kept = usize::try_from(steps / stride + 2).unwrap_or(usize::MAX);
    let open = !plan.is_ring();
    let mut traj = Trajectory {
        time: Vec::with_capacity(kept),
        vehicles: Vec::new(),
    };
    let mut state = 0u64;
    let mut failure = None;
    let result = simulate(plan, arm, run, |sim| {
        if traj.vehicles.is_empty() {
            if open {
                traj.vehicles.push(VehicleTrack {
                    index: 0,
                    kind: None,
                    position: Vec::with_capacity(kept),
                    speed: Vec::with_capacity(kept),
                });
            }
            for (slot, &kind) in sim.kinds().iter().enumerate() {
                traj.vehicles.push(VehicleTrack {
                    index: slot + usize::from(open),
                    kind: Some(kind),
                    position: Vec::with_capacity(kept),
                    speed: Vec::with_capacity(kept),
                });
            }
        }
        if let Some(csv) = csv.as_deref_mut()
            && failure.is_none()
        {
            let leader = open.then(|| (0, "leader", sim.leader_position(), sim.leader_speed()));
            let followers = sim
                .kinds()
                .iter()
                .zip(sim.positions())
                .zip(sim.speeds())
                .enumerate()
                .map(|(slot, ((kind, &x), &v))| (slot + usize::from(open), kind.name(), x, v));
            if let Err(e) = csv.write_state(sim.time(), leader.into_iter().chain(followers)) {
                failure = Some(e);
            }
        }
        let last = state == steps;
        if state % stride == 0 || last {
            traj.time.push(sim.time());
            let mut tracks = traj.vehicles.iter_mut();
            if open && let Some(leader) = tracks.next() {
                leader.position.push(sim.leader_position());
                leader.speed.push(sim.leader_speed());
            }
            for ((track, &x), &v) in tracks.zip(sim.positions()).zip(sim.speeds()) {
                track.position.push(x);
                track.speed.push(v);
            }
        }
        state += 1;
    })?;
    if let Some(e) = failure {
        return Err(e);
    }
    Ok((result, traj))
}

/// Bytes the trajectory table of `arm` takes, estimated before the run:
/// exact for the header, the times (sampled), the vehicle numbers and the
/// kinds, and [`FLOAT_FIELD_BYTES`] for each position and speed (their
/// shortest round-trip text, which depends on the values).
pub fn trajectories_estimate(plan: &Plan, arm: usize) -> u64 {
    let open = !plan.is_ring();
    let setting = plan.setting(arm);
    let states = setting.steps + 1;
    // Time: the mean length of the text of up to 64 evenly spread states.
    let samples = states.min(64);
    let time_text: u64 = (0..samples)
        .map(|i| {
            let step = if samples > 1 {
                i * (states - 1) / (samples - 1)
            } else {
                0
            };
            format!("{:?}", step as f64 * setting.params.time_gap).len() as u64
        })
        .sum::<u64>()
        .div_ceil(samples);
    let vehicles = setting.vehicles as u64 + u64::from(open);
    let numbers: u64 = (0..vehicles).map(|v| v.to_string().len() as u64).sum();
    // Kinds: "HV" for most; the intelligent ones are longer by at most two
    // characters ("FCAV"), the open road's leader is "leader".
    let kinds = 2 * setting.vehicles as u64 + if open { 6 } else { 0 };
    let per_state = vehicles * (time_text + 2 * FLOAT_FIELD_BYTES + 5) + numbers + kinds;
    crate::output::TRAJECTORIES_HEADER.len() as u64 + states * per_state
}

/// Bytes allowed for each position or speed field in
/// [`trajectories_estimate`]: a position's shortest round-trip text is 15
/// to 19 characters, a speed's up to 18 (`0.0` when stopped).
pub const FLOAT_FIELD_BYTES: u64 = 18;

/// Bytes allowed for one figure, PNG and SVG together, in
/// [`run_output_estimate`]: 1 MB plus 32 bytes per vehicle-state drawn. On
/// `stopgo paper`, the heaviest figure, the 100-vehicle ring in stop-and-go
/// coloured by speed over 801 states (80,100 vehicle-states), is 2.0 MB
/// against an allowance of 3.6 MB; its PNG is bounded by its pixels, its
/// SVG grows with the states drawn.
pub fn figure_estimate(plan: &Plan, arm: usize) -> u64 {
    let setting = plan.setting(arm);
    let vehicles = setting.vehicles as u64 + u64::from(!plan.is_ring());
    let drawn = vehicles * ((setting.steps + 1) / figure_stride(plan, arm) + 1);
    1_000_000 + 32 * drawn
}

/// Most bytes `stopgo run` writes without `--force`: 500 MB.
pub const MAX_RUN_OUTPUT_BYTES: u64 = 500_000_000;

/// Refuses (bad input, exit 2) a `stopgo run` whose [`run_output_estimate`]
/// exceeds [`MAX_RUN_OUTPUT_BYTES`], unless `force`; the message names the
/// estimate, the limit and the ways out.
pub fn check_run_output_size(plan: &Plan, figures_per_arm: u64, force: bool) -> Result<()> {
    let estimate = run_output_estimate(plan, figures_per_arm);
    if estimate <= MAX_RUN_OUTPUT_BYTES || force {
        return Ok(());
    }
    let states = plan.steps + 1;
    let vehicles = plan.vehicles + usize::from(!plan.is_ring());
    Err(crate::error::InputError::new(format!(
        "stopgo run would write about {} ({} arm(s) x {vehicles} vehicles x {states} states of \
         trajectories, plus figures), over the limit of {}: allowed is --force to write it \
         anyway, or fewer arms (--set kinds=[...]), fewer vehicles or a shorter horizon",
        megabytes(estimate),
        plan.arms.len(),
        megabytes(MAX_RUN_OUTPUT_BYTES)
    ))
    .into())
}

/// Bytes in decimal megabytes for messages: `647 MB`.
fn megabytes(bytes: u64) -> String {
    format!("{} MB", (bytes as f64 / 1e6).round())
}

/// What `stopgo run` will write, estimated before it starts: the trajectory
/// table of every arm plus `figures_per_arm` figures each (the small tables
/// and metadata are left out).
pub fn run_output_estimate(plan: &Plan, figures_per_arm: u64) -> u64 {
    (0..plan.arms.len())
        .map(|arm| {
            trajectories_estimate(plan, arm)
                .saturating_add(figures_per_arm.saturating_mul(figure_estimate(plan, arm)))
        })
        .fold(0, u64::saturating_add)
}

/// The bare kernel stepping every run of the plan's first arm, with none of
/// the host's bookkeeping (and, with `spread`, the ring's per-step metric):
/// the baseline that the Monte Carlo benchmarks compare the host against.
/// Returns a value that depends on every run, for `black_box`.
pub fn kernel_baseline(plan: &Plan, spread: bool) -> f64 {
    let config = plan.config(0);
    let mut acc = 0.0;
    for run in 0..plan.runs {
        let Ok(sim) = HostSim::new(&config, plan.seed, run) else {
            return f64::NAN; // a validated plan cannot get here
        };
        let mut sim = Box::new(sim);
        for _ in 0..plan.steps {
            sim.step();
            if spread {
                acc += sim.speed_spread();
            }
        }
        acc += sim.speeds()[0];
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    #[test]
    fn a_strided_copy_keeps_every_kth_state_and_the_last() {
        let plan = Plan::new(
            &Scenario::from_toml(
                "road = \"ring\"\nring_length = 300\nvehicles = 10\nhorizon = 30\nwarmup = 0",
                "test",
            )
            .unwrap(),
        )
        .unwrap();
        assert_eq!(plan.steps, 20);
        let (_, full) = record(&plan, 0, 0).unwrap();
        let (_, copy) = record_into(&plan, 0, 0, 3, None).unwrap();
        let kept: Vec<usize> = (0..=20).filter(|k| k % 3 == 0 || *k == 20).collect();
        assert_eq!(kept.len(), 8);
        let pick = |v: &[f64]| kept.iter().map(|&k| v[k]).collect::<Vec<f64>>();
        assert_eq!(copy.time, pick(&full.time));
        for (c, f) in copy.vehicles.iter().zip(&full.vehicles) {
            assert_eq!((c.index, c.kind), (f.index, f.kind));
            assert_eq!(c.position, pick(&f.position));
            assert_eq!(c.speed, pick(&f.speed));
        }
    }
}
