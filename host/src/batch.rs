//! Monte Carlo batches: every (arm, run) of a plan, in parallel, keyed by
//! run index and never by thread.
//!
//! Jobs go to a rayon pool of `--threads` workers, each taking the next job
//! of one list until none is left. A job is either a full *group* of
//! [`LANES`] (or [`HALF_LANES`]) pending runs of one arm, stepped together
//! in the lock-step kernel ([`simulate_group`]), or a single run in the
//! scalar `Sim` ([`simulate_in`]): the groups of each width divide evenly
//! among the workers, and the few runs left over are single
//! ([`lane_groups`]). A partial group would cost as much as a full one, a
//! single run about one lane of a group, so the threads stay evenly loaded
//! even for a batch of a few groups. Each lane and each run is
//! seeded from (seed, run index), and each lane is bit for bit the `Sim` of
//! its run, so what a run computes does not depend on which job, thread or
//! time ran it. The worker that finishes a job appends its runs to the
//! [`checkpoint`] file, advances the progress bar and files them by (arm,
//! run), under one short lock. Reduction happens
//! afterwards, in run-index order ([`reduce`]), so the outputs are
//! bit-identical for any thread count and any completion order, and a
//! resumed batch is bit-identical to an uninterrupted one.
//!
//! Jobs are units (arm index, run index), ordered run-major (run 0 of every
//! arm, then run 1, ...), so an interrupted batch has its arms equally
//! advanced. A shard (`mc --shard I/N`) is the same batch run on one
//! contiguous block of units ([`run_units`]); `stopgo merge` reads the
//! shards' units back from disk and hands them to the same reduction and
//! writers as an unsharded batch ([`crate::merge`]).
//!
//! [`checkpoint`]: crate::checkpoint

use crate::checkpoint::{Checkpoint, Header, Identity, Open, Shard};
use crate::error::Interrupted;
use crate::plan::{CAPACITY, HALF_LANES, LANES, Plan};
use crate::simulate::{GroupSlots, RunResult, simulate_group, simulate_in};
use crate::stats::{Estimate, TwoPass, t_quantile_975};
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::ops::Range;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};
use std::time::{Duration, Instant};

/// Stack size of each worker thread, bytes.
pub const WORKER_STACK: usize = 16 << 20;

/// How to run a batch.
#[derive(Clone, Copy, Debug)]
pub struct BatchOptions<'a> {
    /// Worker threads (at least 1).
    pub threads: usize,
    /// Show a progress bar and ETA, if standard error is a terminal.
    pub progress: bool,
    /// Where to keep the checkpoint; `None` keeps none.
    pub checkpoint: Option<&'a Path>,
    /// Continue from the checkpoint instead of starting over.
    pub resume: bool,
    /// Start over whatever checkpoint is there (`--force`).
    pub force: bool,
    /// The share of the batch's units to run.
    pub shard: Shard,
    /// Set by a Ctrl-C or SIGTERM handler: stop starting runs.
    pub interrupt: Option<&'a AtomicBool>,
    /// Set by the batch while runs are in flight (and cleared after), so
    /// that a signal handler knows whether stopping is cooperative.
    pub in_flight: Option<&'a AtomicBool>,
    /// The command that finishes an interrupted batch (for the message).
    pub resume_hint: &'a str,
    /// Prefix of the progress bar.
    pub label: &'a str,
    /// The kernel the runs are stepped in.
    pub kernel: BatchKernel,
}

/// Which kernel a batch steps its runs in. Both give the same bits; the
/// scalar one is the reference that the lock-step batches are tested
/// against (`host/tests/batch.rs`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BatchKernel {
    /// The lock-step kernel, [`LANES`] runs of one arm at a time (and the
    /// scalar one for the runs that [`lane_groups`] leaves single).
    #[default]
    Lanes,
    /// The scalar `Sim`, one run at a time.
    Scalar,
}

impl BatchKernel {
    /// The widths of the lock-step groups, widest first.
    fn widths(self) -> &'static [usize] {
        match self {
            Self::Lanes => &[LANES, HALF_LANES],
            Self::Scalar => &[],
        }
    }
}

impl Default for BatchOptions<'_> {
    fn default() -> Self {
        Self {
            threads: 1,
            progress: false,
            checkpoint: None,
            resume: false,
            force: false,
            shard: Shard::WHOLE,
            interrupt: None,
            in_flight: None,
            resume_hint: "",
            label: "",
            kernel: BatchKernel::Lanes,
        }
    }
}

/// Where finished runs are filed while a batch runs.
struct Collector {
    slots: Vec<Option<RunResult>>,
    checkpoint: Option<Checkpoint>,
    failure: Option<anyhow::Error>,
}

/// A finished share of a batch: every unit of a range, in unit order.
#[derive(Debug)]
pub struct UnitsOutcome {
    /// The units run, in the batch's run-major unit order.
    pub units: Range<u64>,
    /// Their results, `results[u - units.start]` for unit `u`.
    pub results: Vec<RunResult>,
    /// Runs read back from the checkpoint rather than simulated now.
    pub resumed: usize,
    /// Wall time of the simulation phase.
    pub elapsed: Duration,
    /// The checkpoint, still locked: the caller finishes it once the
    /// outputs are written (dropping it keeps the file).
    pub checkpoint: Option<Checkpoint>,
}

/// A finished batch.
#[derive(Debug)]
pub struct BatchOutcome {
    /// Results by arm, then run index.
    pub results: Vec<Vec<RunResult>>,
    /// Runs read back from the checkpoint rather than simulated now.
    pub resumed: usize,
    /// Wall time of the simulation phase.
    pub elapsed: Duration,
    /// The checkpoint, still locked (see [`UnitsOutcome::checkpoint`]).
    pub checkpoint: Option<Checkpoint>,
}

/// The stopgo build, as recorded in checkpoints and metadata: version,
/// git revision and, for a build from a modified tree, a hash of the
/// modification (`dirty 0123abcd`).
pub fn build_id() -> String {
    let dirty = option_env!("STOPGO_GIT_DIRTY")
        .filter(|s| !s.is_empty())
        .map_or(String::new(), |d| format!(", dirty {d}"));
    format!(
        "stopgo {} ({}{dirty})",
        env!("CARGO_PKG_VERSION"),
        git_revision().unwrap_or("unknown revision")
    )
}

/// The git revision the binary was built from, when known.
pub fn git_revision() -> Option<&'static str> {
    option_env!("STOPGO_GIT_REVISION").filter(|s| !s.is_empty())
}

/// The identity of `plan`'s batch: its canonical scenario (seed and runs
/// included), this build and the kernel capacity.
pub fn batch_identity(plan: &Plan) -> Result<Identity> {
    let scenario = toml::to_string(&plan.scenario).context("serialising the scenario")?;
    Ok(Identity::new(&scenario, &build_id(), CAPACITY))
}

/// The checkpoint header of `shard` of `plan`'s batch.
pub fn checkpoint_header(plan: &Plan, shard: Shard) -> Result<Header> {
    Ok(Header {
        identity: batch_identity(plan)?,
        units: units(plan),
        curve_len: curve_len(plan) as u32,
        shard,
    })
}

/// Units of the batch: one per (arm, run).
pub fn units(plan: &Plan) -> u64 {
    plan.arms.len() as u64 * plan.runs
}

/// The (arm, run) of unit `u`: units are run-major (run 0 of every arm,
/// then run 1, ...), so any contiguous block of them, such as a shard,
/// has its arms equally advanced.
pub fn unit_of(plan: &Plan, u: u64) -> (usize, u64) {
    let arms = plan.arms.len() as u64;
    ((u % arms) as usize, u / arms)
}

/// Length of the longest run's curve: followers (open road) or states
/// (ring). Every checkpoint record holds this many points; a sweep's arms
/// with shorter curves are padded with NaN there and cut back on resume.
pub fn curve_len(plan: &Plan) -> usize {
    (0..plan.arms.len())
        .map(|a| plan.curve_len(a))
        .max()
        .unwrap_or(0)
}

/// Runs every (arm, run) of `plan`.
pub fn run_batch(plan: &Plan, opts: &BatchOptions<'_>) -> Result<BatchOutcome> {
    let whole = BatchOptions {
        shard: Shard::WHOLE,
        ..*opts
    };
    let done = run_units(plan, &whole)?;
    Ok(BatchOutcome {
        results: into_arms(plan, done.results),
        resumed: done.resumed,
        elapsed: done.elapsed,
        checkpoint: done.checkpoint,
    })
}

/// Every unit of the batch, in unit order, filed by arm then run.
pub fn into_arms(plan: &Plan, results: Vec<RunResult>) -> Vec<Vec<RunResult>> {
    let arms = plan.arms.len();
    let mut by_arm: Vec<Vec<RunResult>> = (0..arms)
        .map(|_| Vec::with_capacity(plan.runs as usize))
        .collect();
    for (u, r) in results.into_iter().enumerate() {
        by_arm[u % arms].push(r);
    }
    by_arm
}

/// Runs the units of `opts.shard` (every unit for [`Shard::WHOLE`]).
pub fn run_units(plan: &Plan, opts: &BatchOptions<'_>) -> Result<UnitsOutcome> {
    let start = Instant::now();
    let range = opts.shard.units(units(plan));
    let first = range.start;
    let total = (range.end - range.start) as usize;
    let mut slots: Vec<Option<RunResult>> = vec![None; total];
    let mut resumed = 0;
    let checkpoint = match opts.checkpoint {
        None => None,
        Some(path) => {
            let header = checkpoint_header(plan, opts.shard)?;
            let open = match (opts.force, opts.resume) {
                (true, _) => Open::Replace,
                (false, true) => Open::Resume,
                (false, false) => Open::Fresh,
            };
            if opts.resume && !path.exists() {
                eprintln!(
                    "note: no checkpoint at {}: running from the start",
                    path.display()
                );
            }
            let (ck, records) = Checkpoint::open(path, &header, open)?;
            for r in records {
                let (arm, run) = (r.arm as usize, r.run);
                let u = run * plan.arms.len() as u64 + arm as u64;
                if arm >= plan.arms.len() || run >= plan.runs || !range.contains(&u) {
                    bail!(
                        "checkpoint {} is corrupt: run {run} of arm {arm} is outside its share \
                         of the batch",
                        path.display()
                    );
                }
                let slot = &mut slots[(u - first) as usize];
                if slot.is_none() {
                    let mut result = r.result;
                    result.curve.truncate(plan.curve_len(arm));
                    *slot = Some(result);
                    resumed += 1;
                }
            }
            Some(ck)
        }
    };
    let pending: Vec<usize> = (0..total).filter(|&j| slots[j].is_none()).collect();
    let groups = lane_groups(
        plan,
        first,
        &pending,
        opts.kernel.widths(),
        opts.threads.max(1),
    );
    let longest = curve_len(plan);

    let bar = if opts.progress && std::io::stderr().is_terminal() {
        ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} runs, ETA {eta}",
        )
        .context("progress bar template")?,
    );
    bar.set_prefix(opts.label.to_string());
    bar.set_position(resumed as u64);

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.max(1))
        // Room for the kernels built by value on a worker's stack before
        // they are boxed (a `Lanes<2048, 8>` is 1.6 MB).
        .stack_size(WORKER_STACK)
        .build()
        .context("starting the worker threads")?;
    let stop = AtomicBool::new(false);
    let stopping = || {
        stop.load(Ordering::Relaxed) || opts.interrupt.is_some_and(|f| f.load(Ordering::Relaxed))
    };
    // Workers file their own results under one lock: a run takes
    // milliseconds and filing it microseconds, so the lock is never
    // contended, and no collector thread has to be woken per run.
    let collector = Mutex::new(Collector {
        slots,
        checkpoint,
        failure: None,
    });
    if let Some(f) = opts.in_flight {
        f.store(true, Ordering::SeqCst);
    }
    // Every worker takes the next job until none is left: greedy list
    // scheduling, in the order of `lane_groups` (the groups before the
    // single runs), so that the single runs even out the end. (Rayon's
    // splitting of a job list halves it by count, which with jobs of 8
    // runs and of 1 run would leave one worker most of the work.)
    let next = AtomicUsize::new(0);
    pool.broadcast(|_| {
        // Each worker reuses one boxed kernel of each kind.
        let (mut lanes, mut sim) = (GroupSlots::default(), None);
        while !stopping() {
            let Some(group) = groups.get(next.fetch_add(1, Ordering::Relaxed)) else {
                break;
            };
            let unit = |job: usize| unit_of(plan, first + job as u64);
            let arm = unit(group[0]).0;
            let runs: Vec<u64> = group.iter().map(|&job| unit(job).1).collect();
            let results = match runs[..] {
                [run] => simulate_in(&mut sim, plan, arm, run, |_| {}).map(|r| vec![r]),
                _ => simulate_group(&mut lanes, plan, arm, &runs),
            };
            let mut guard = collector.lock().unwrap_or_else(PoisonError::into_inner);
            let c = &mut *guard;
            let filed = results.and_then(|results| {
                for ((&job, &run), r) in group.iter().zip(&runs).zip(results) {
                    if let Some(ck) = c.checkpoint.as_mut() {
                        if r.curve.len() < longest {
                            let mut padded = r.clone();
                            padded.curve.resize(longest, f64::NAN);
                            ck.append(arm as u32, run, &padded)?;
                        } else {
                            ck.append(arm as u32, run, &r)?;
                        }
                    }
                    c.slots[job] = Some(r);
                }
                Ok(())
            });
            if let Err(e) = filed {
                stop.store(true, Ordering::Relaxed);
                c.failure.get_or_insert(e);
            }
            bar.inc(group.len() as u64);
        }
    });
    if let Some(f) = opts.in_flight {
        f.store(false, Ordering::SeqCst);
    }
    bar.finish_and_clear();
    let Collector {
        slots,
        mut checkpoint,
        failure,
    } = collector
        .into_inner()
        .unwrap_or_else(PoisonError::into_inner);
    if let Some(ck) = checkpoint.as_mut() {
        ck.sync()?;
    }
    if let Some(e) = failure {
        return Err(e);
    }
    let completed = slots.iter().filter(|s| s.is_some()).count();
    // A signal that arrived as the last runs finished still stops the
    // command here, with everything checkpointed.
    if completed < total || opts.interrupt.is_some_and(|f| f.load(Ordering::SeqCst)) {
        return Err(Interrupted {
            completed,
            total,
            resume_hint: opts.resume_hint.to_string(),
        }
        .into());
    }
    Ok(UnitsOutcome {
        units: range,
        results: slots.into_iter().flatten().collect(),
        resumed,
        elapsed: start.elapsed(),
        checkpoint,
    })
}

/// The jobs of a batch: the `pending` units (indices from unit `first`)
/// as groups of runs of one arm, in run order, of each width of `widths`
/// (widest first), and single runs. Each arm's pending runs fill groups of
/// the widest width, the rest groups of the next, and so on; of each
/// width, the last `groups % threads` groups go back to the narrower
/// widths, so that every worker gets as many groups of each width, and
/// what remains are single runs, each about a lane's work, which even out
/// the end. The groups come first, widest first, then the single runs,
/// each in the order of their first unit, so that the batch's arms
/// advance together (as the run-major units do) and an interrupted batch
/// has about as many runs of each arm checkpointed. No widths: every run
/// single.
pub fn lane_groups(
    plan: &Plan,
    first: u64,
    pending: &[usize],
    widths: &[usize],
    threads: usize,
) -> Vec<Vec<usize>> {
    let arm_of = |job: usize| unit_of(plan, first + job as u64).0;
    let mut rest: Vec<Vec<usize>> = vec![Vec::new(); plan.arms.len()];
    for &job in pending {
        rest[arm_of(job)].push(job);
    }
    let mut jobs: Vec<Vec<usize>> = Vec::new();
    for &width in widths {
        let mut level: Vec<Vec<usize>> = Vec::new();
        for runs in &mut rest {
            let full = runs.len() / width * width;
            level.extend(
                runs.drain(..full)
                    .collect::<Vec<_>>()
                    .chunks(width)
                    .map(<[usize]>::to_vec),
            );
        }
        level.sort_by_key(|g| g[0]);
        let split = level.len() % threads.max(1);
        for g in level.split_off(level.len() - split) {
            let runs = &mut rest[arm_of(g[0])];
            runs.extend(g);
            runs.sort_unstable();
        }
        jobs.extend(level);
    }
    let mut singles: Vec<Vec<usize>> = rest.into_iter().flatten().map(|job| vec![job]).collect();
    singles.sort_by_key(|g| g[0]);
    jobs.extend(singles);
    jobs
}

/// One arm's Monte Carlo estimates.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmSummary {
    /// The curve, point by point (followers 1..=N, or steps 0..=steps).
    pub curve: Vec<Estimate>,
    /// The headline number (last follower's std or final spread).
    pub headline: Estimate,
}

/// Reduces each arm's runs, in run-index order, into estimates (an
/// [`ArmReducer`] per arm, fed the runs as they are held).
pub fn reduce(results: &[Vec<RunResult>]) -> Vec<ArmSummary> {
    results
        .iter()
        .map(|runs| {
            let mut arm = ArmReducer::new(runs.first().map_or(0, |r| r.curve.len()));
            for r in runs {
                arm.add(r);
            }
            arm.second_pass();
            for r in runs {
                arm.add_deviation(r);
            }
            arm.finish()
        })
        .collect()
}

/// One arm's reduce fed one run at a time: every run in run-index order
/// through [`add`](Self::add), then [`second_pass`](Self::second_pass),
/// then every run again, in the same order, through
/// [`add_deviation`](Self::add_deviation) (a [`TwoPass`] per curve point
/// and one for the headline). [`reduce`] feeds it the runs it holds;
/// `stopgo merge` of a batch too big to hold feeds it records read back
/// from the shards, in memory O(curve length) per arm, with the same bits.
#[derive(Clone, Debug)]
pub struct ArmReducer {
    points: Vec<TwoPass>,
    headline: TwoPass,
}

impl ArmReducer {
    /// An arm whose runs' curves have `curve_len` points.
    pub fn new(curve_len: usize) -> Self {
        Self {
            points: vec![TwoPass::new(); curve_len],
            headline: TwoPass::new(),
        }
    }

    /// First pass: the next run.
    pub fn add(&mut self, r: &RunResult) {
        debug_assert_eq!(r.curve.len(), self.points.len());
        for (acc, &v) in self.points.iter_mut().zip(&r.curve) {
            acc.add(v);
        }
        self.headline.add(r.headline());
    }

    /// Ends the first pass.
    pub fn second_pass(&mut self) {
        for acc in &mut self.points {
            acc.second_pass();
        }
        self.headline.second_pass();
    }

    /// Second pass: the next run, in the order of the first.
    pub fn add_deviation(&mut self, r: &RunResult) {
        for (acc, &v) in self.points.iter_mut().zip(&r.curve) {
            acc.add_deviation(v);
        }
        self.headline.add_deviation(r.headline());
    }

    /// The arm's estimates.
    pub fn finish(&self) -> ArmSummary {
        let n = self.headline.n();
        let t975 = t_quantile_975(n.saturating_sub(1));
        ArmSummary {
            curve: self.points.iter().map(|p| p.estimate(t975)).collect(),
            headline: self.headline.estimate(t975),
        }
    }
}
