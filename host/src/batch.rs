//! Monte Carlo batches: every (arm, run) of a plan, in parallel, keyed by
//! run index and never by thread.
//!
//! Jobs go to a rayon pool of `--threads` workers; each job builds its own
//! kernel `Sim` from (seed, run index), so what a run computes does not
//! depend on which thread ran it or when. The worker that finishes a run
//! appends it to the [`checkpoint`] file, advances the progress bar and files
//! it by (arm, run), under one short lock. Reduction happens
//! afterwards, in run-index order ([`reduce`]), so the outputs are
//! bit-identical for any thread count and any completion order, and a
//! resumed batch is bit-identical to an uninterrupted one.
//!
//! Jobs are ordered run-major (run 0 of every arm, then run 1, ...), so an
//! interrupted batch has its arms equally advanced.
//!
//! [`checkpoint`]: crate::checkpoint

use crate::checkpoint::{Checkpoint, Header, fnv1a};
use crate::error::Interrupted;
use crate::plan::{CAPACITY, Plan};
use crate::simulate::{RunResult, simulate_in};
use crate::stats::{Estimate, estimate, t_quantile_975};
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use std::io::IsTerminal;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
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
    /// Set by a Ctrl-C or SIGTERM handler: stop starting runs.
    pub interrupt: Option<&'a AtomicBool>,
    /// The command that finishes an interrupted batch (for the message).
    pub resume_hint: &'a str,
    /// Prefix of the progress bar.
    pub label: &'a str,
}

impl Default for BatchOptions<'_> {
    fn default() -> Self {
        Self {
            threads: 1,
            progress: false,
            checkpoint: None,
            resume: false,
            interrupt: None,
            resume_hint: "",
            label: "",
        }
    }
}

/// Where finished runs are filed while a batch runs.
struct Collector {
    slots: Vec<Option<RunResult>>,
    checkpoint: Option<Checkpoint>,
    failure: Option<anyhow::Error>,
}

/// A finished batch.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchOutcome {
    /// Results by arm, then run index.
    pub results: Vec<Vec<RunResult>>,
    /// Runs read back from the checkpoint rather than simulated now.
    pub resumed: usize,
    /// Wall time of the simulation phase.
    pub elapsed: Duration,
}

/// The stopgo build, as recorded in checkpoints and metadata.
pub fn build_id() -> String {
    format!(
        "stopgo {} ({})",
        env!("CARGO_PKG_VERSION"),
        git_revision().unwrap_or("unknown revision")
    )
}

/// The git revision the binary was built from, when known.
pub fn git_revision() -> Option<&'static str> {
    option_env!("STOPGO_GIT_REVISION").filter(|s| !s.is_empty())
}

/// The checkpoint header of `plan`'s batch.
pub fn checkpoint_header(plan: &Plan) -> Result<Header> {
    let scenario = toml::to_string(&plan.scenario).context("serialising the scenario")?;
    let identity = format!("{scenario}\n{}\ncapacity {CAPACITY}", build_id());
    Ok(Header {
        fingerprint: fnv1a(identity.as_bytes()),
        jobs: plan.arms.len() as u64 * plan.runs,
        curve_len: curve_len(plan) as u32,
    })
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
    let start = Instant::now();
    let arms = plan.arms.len();
    let total = arms * plan.runs as usize;
    let mut slots: Vec<Option<RunResult>> = vec![None; total];
    let mut resumed = 0;
    let checkpoint = match opts.checkpoint {
        None => None,
        Some(path) => {
            let header = checkpoint_header(plan)?;
            if opts.resume && !path.exists() {
                eprintln!(
                    "note: no checkpoint at {}: running the whole batch",
                    path.display()
                );
            }
            if opts.resume && path.exists() {
                let (ck, records) = Checkpoint::resume(path, header)?;
                for r in records {
                    let (arm, run) = (r.arm as usize, r.run as usize);
                    if arm >= arms || run >= plan.runs as usize {
                        bail!(
                            "checkpoint {} is corrupt: run {run} of arm {arm} is outside the batch",
                            path.display()
                        );
                    }
                    let job = run * arms + arm;
                    if slots[job].is_none() {
                        let mut result = r.result;
                        result.curve.truncate(plan.curve_len(arm));
                        slots[job] = Some(result);
                        resumed += 1;
                    }
                }
                Some(ck)
            } else {
                Some(Checkpoint::create(path, header)?)
            }
        }
    };
    let pending: Vec<usize> = (0..total).filter(|&j| slots[j].is_none()).collect();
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
        // Work stealing nests jobs on a worker's stack; leave room for the
        // kernel's by-value `Sim` at every level.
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
    pool.install(|| {
        // Each worker (each rayon split) reuses one boxed `Sim`.
        pending.par_iter().for_each_init(
            || None,
            |sim, &job| {
                if stopping() {
                    return;
                }
                let (arm, run) = (job % arms, (job / arms) as u64);
                let result = simulate_in(sim, plan, arm, run, |_| {});
                let mut guard = collector.lock().unwrap_or_else(PoisonError::into_inner);
                let c = &mut *guard;
                let filed = result.and_then(|r| {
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
                    Ok(())
                });
                if let Err(e) = filed {
                    stop.store(true, Ordering::Relaxed);
                    c.failure.get_or_insert(e);
                }
                bar.inc(1);
            },
        );
    });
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
    if completed < total {
        return Err(Interrupted {
            completed,
            total,
            resume_hint: opts.resume_hint.to_string(),
        }
        .into());
    }
    let mut results: Vec<Vec<RunResult>> = (0..arms)
        .map(|_| Vec::with_capacity(plan.runs as usize))
        .collect();
    for (job, slot) in slots.into_iter().enumerate() {
        if let Some(r) = slot {
            results[job % arms].push(r);
        }
    }
    Ok(BatchOutcome {
        results,
        resumed,
        elapsed: start.elapsed(),
    })
}

/// One arm's Monte Carlo estimates.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmSummary {
    /// The curve, point by point (followers 1..=N, or steps 0..=steps).
    pub curve: Vec<Estimate>,
    /// The headline number (last follower's std or final spread).
    pub headline: Estimate,
}

/// Reduces each arm's runs, in run-index order, into estimates.
pub fn reduce(results: &[Vec<RunResult>]) -> Vec<ArmSummary> {
    results
        .iter()
        .map(|runs| {
            let t975 = t_quantile_975(runs.len().saturating_sub(1));
            let len = runs.first().map_or(0, |r| r.curve.len());
            let mut column = vec![0.0; runs.len()];
            let curve = (0..len)
                .map(|p| {
                    for (c, r) in column.iter_mut().zip(runs) {
                        *c = r.curve[p];
                    }
                    estimate(&column, t975)
                })
                .collect();
            let heads: Vec<f64> = runs.iter().map(RunResult::headline).collect();
            ArmSummary {
                curve,
                headline: estimate(&heads, t975),
            }
        })
        .collect()
}
