//! One run of one arm: the kernel stepped for the plan's horizon, and what
//! the host keeps of it.
//!
//! This is the only place the host drives [`Sim`](stopgo_kernel::Sim): a
//! batch calls [`simulate`] once per (arm, run), `stopgo run` calls it with
//! an observer that records trajectories. Both go through the same code, so
//! `stopgo run --run-index K` is exactly run K of the batch.

use crate::plan::{HostSim, Plan};
use anyhow::{Context, Result};
use stopgo_kernel::VehicleKind;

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
/// inlined into rayon's recursive splitting that temporary would sit in
/// every level's stack frame.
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
    let curve = if plan.is_ring() {
        let mut spread = Vec::with_capacity(setting.steps as usize + 1);
        spread.push(sim.speed_spread());
        for _ in 0..setting.steps {
            sim.step();
            observe(sim);
            spread.push(sim.speed_spread());
        }
        spread
    } else {
        for _ in 0..setting.steps {
            sim.step();
            observe(sim);
        }
        let m = sim.metrics();
        (0..setting.vehicles)
            .map(|slot| m.speed_std(slot))
            .collect()
    };
    let m = sim.metrics();
    Ok(RunResult {
        min_spacing: m.min_spacing(),
        guard_activations: m.guard_activations(),
        overlaps: m.overlaps(),
        stopped_fraction: m.stopped_fraction(),
        curve,
    })
}

/// Every vehicle's position and speed at every step of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Time of each recorded state, s (`steps * tau`).
    pub time: Vec<f64>,
    /// One track per vehicle, in MODEL.md numbering (open road: the leader
    /// first as vehicle 0, then followers 1..=N; ring: 0..N-1).
    pub vehicles: Vec<VehicleTrack>,
}

/// One vehicle of a [`Trajectory`].
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleTrack {
    /// MODEL.md vehicle number.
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

/// Runs `run` of `arm` and records its whole trajectory.
pub fn record(plan: &Plan, arm: usize, run: u64) -> Result<(RunResult, Trajectory)> {
    let states = plan.setting(arm).steps as usize + 1;
    let open = !plan.is_ring();
    let mut traj = Trajectory {
        time: Vec::with_capacity(states),
        vehicles: Vec::new(),
    };
    let result = simulate(plan, arm, run, |sim| {
        if traj.vehicles.is_empty() {
            if open {
                traj.vehicles.push(VehicleTrack {
                    index: 0,
                    kind: None,
                    position: Vec::with_capacity(states),
                    speed: Vec::with_capacity(states),
                });
            }
            for (slot, &kind) in sim.kinds().iter().enumerate() {
                traj.vehicles.push(VehicleTrack {
                    index: slot + usize::from(open),
                    kind: Some(kind),
                    position: Vec::with_capacity(states),
                    speed: Vec::with_capacity(states),
                });
            }
        }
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
    })?;
    Ok((result, traj))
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
