//! The batch engine through the library: results keyed by run index, not by
//! thread, and deep work stealing on many workers.

use stopgo_host::batch::{
    BatchKernel, BatchOptions, BatchOutcome, checkpoint_header, curve_len, lane_groups, reduce,
    run_batch, units,
};
use stopgo_host::checkpoint::{Checkpoint, Open, Shard, count_records};
use stopgo_host::output::{curves_csv, runs_csv};
use stopgo_host::plan::{HALF_LANES, LANES, Plan, SMALL_GROUP_CAPACITY};
use stopgo_host::scenario::Scenario;
use stopgo_host::simulate::simulate;

fn plan(text: &str) -> Plan {
    Plan::new(&Scenario::from_toml(text, "test").unwrap()).unwrap()
}

fn bits(results: &[Vec<stopgo_host::simulate::RunResult>]) -> Vec<u64> {
    results
        .iter()
        .flatten()
        .flat_map(|r| {
            [
                r.min_spacing.to_bits(),
                r.guard_activations,
                r.overlaps,
                r.stopped_fraction.to_bits(),
            ]
            .into_iter()
            .chain(r.curve.iter().map(|v| v.to_bits()))
        })
        .collect()
}

/// Thousands of tiny jobs on up to 8 workers: deep rayon splitting and
/// stealing (this once overflowed a worker's stack), identical bits on every
/// thread count, and each run equal to the same run simulated alone (workers
/// reuse one `Sim` through `Sim::reset`; a run alone builds a fresh one).
#[test]
fn many_workers_and_many_runs_give_the_same_bits() {
    let p = plan(
        "road = \"ring\"\nring_length = 200\nvehicles = 8\nkinds = [\"HV\", \"MAV\", \"FCV\"]\nmpr = 0.25\nhorizon = 6\nwarmup = 0\nruns = 1500",
    );
    let reference = run_batch(&p, &BatchOptions::default()).unwrap();
    for threads in [2, 3, 8] {
        let outcome = run_batch(
            &p,
            &BatchOptions {
                threads,
                ..BatchOptions::default()
            },
        )
        .unwrap();
        assert_eq!(
            bits(&outcome.results),
            bits(&reference.results),
            "{threads} threads"
        );
        assert_eq!(reduce(&outcome.results), reduce(&reference.results));
    }
    for (arm, run) in [(0, 0), (1, 777), (2, 1499)] {
        let alone = simulate(&p, arm, run, |_| {}).unwrap();
        assert_eq!(
            bits(&[vec![alone]]),
            bits(&[vec![reference.results[arm][run as usize].clone()]])
        );
    }
}

/// The scenarios of the kernel comparison: both roads, every kind, every
/// guard mode, a sigma(v) table, an open-road leader speed, a sweep whose
/// arms' curves differ in length, and run counts that are not multiples of
/// the lane count (so that every arm has full lock-step groups and runs
/// left to the scalar kernel, and on 2 threads some groups split).
const KERNEL_CASES: [&str; 7] = [
    "road = \"ring\"\nring_length = 400\nvehicles = 16\nkinds = [\"HV\", \"MAV\", \"PCV\", \"FCAV\"]\n\
     mpr = 0.25\nhorizon = 60\nwarmup = 15\nruns = 13\nsigma = 1.5\nseed = 4",
    "road = \"ring\"\nring_length = 150\nvehicles = 20\nkind = \"MAV\"\nmpr = 0.1\nhorizon = 45\n\
     warmup = 0\nruns = 11\nsigma = 2.0\nguard = [\"exact\", \"conservative\", \"off\"]",
    "road = \"open\"\nvehicles = 14\nkinds = [\"HV\", \"AV\", \"PCAV\", \"FCV\"]\nmpr = 0.3\n\
     horizon = 60\nwarmup = 15\nruns = 9\nleader_speed = 8.0\nsigma = [[0.0, 0.5], [8.0, 2.5], [16.0, 1.0]]",
    "road = \"open\"\nvehicles = 10\nkind = \"MAV\"\nmpr = 0.2\nhorizon = 30\nwarmup = 6\nruns = 17\n\
     guard = [\"off\", \"conservative\"]\nsigma = 1.0",
    "road = \"ring\"\nring_length = 300\nvehicles = 12\nkind = \"PCV\"\nmpr = 0.25\n\
     horizon = [15, 30]\ngroup_aggregation = [\"mean\", \"min\"]\nwarmup = 0\nruns = 10\nseed = 9",
    "road = \"ring\"\nring_length = 90\nvehicles = 3\nhorizon = 30\nwarmup = 0\nruns = 21\nsigma = 5.0",
    // More vehicles than a small group holds: the large lock-step kernel.
    "road = \"ring\"\nring_length = 9000\nvehicles = 300\nkind = \"MAV\"\nmpr = 0.05\n\
     horizon = 15\nwarmup = 0\nruns = 10\nsigma = 2.0",
];

/// What a batch writes from its results: `runs.csv` and `curves.csv`.
fn outputs(plan: &Plan, results: &[Vec<stopgo_host::simulate::RunResult>]) -> (Vec<u8>, Vec<u8>) {
    (
        runs_csv(plan, results, 0),
        curves_csv(plan, &reduce(results)),
    )
}

fn batch(plan: &Plan, threads: usize, kernel: BatchKernel) -> BatchOutcome {
    run_batch(
        plan,
        &BatchOptions {
            threads,
            kernel,
            ..BatchOptions::default()
        },
    )
    .unwrap()
}

/// The lock-step batch writes, byte for byte, the files of the scalar
/// `Sim` batch, on 1 and 2 threads, in every case (and the cases reach the
/// guards, overlaps, fallbacks and waves that the comparison is about).
#[test]
fn lock_step_batches_write_the_bytes_of_scalar_batches() {
    let large = plan(KERNEL_CASES[6]);
    assert!(large.setting(0).vehicles > SMALL_GROUP_CAPACITY);
    let (mut activations, mut overlaps, mut fallbacks, mut waves) = (0, 0, 0, 0);
    for text in KERNEL_CASES {
        let p = plan(text);
        let reference = batch(&p, 1, BatchKernel::Scalar);
        let expected = outputs(&p, &reference.results);
        for threads in [1, 2] {
            let lanes = batch(&p, threads, BatchKernel::Lanes);
            assert!(
                outputs(&p, &lanes.results) == expected,
                "{threads} thread(s), scenario:\n{text}"
            );
            assert_eq!(bits(&lanes.results), bits(&reference.results), "{text}");
        }
        for r in reference.results.iter().flatten() {
            activations += r.guard_activations;
            overlaps += r.overlaps;
            fallbacks += r.guard_fallbacks;
            waves += u64::from(r.wave_speed.is_some());
        }
    }
    assert!(activations > 0 && overlaps > 0 && fallbacks > 0 && waves > 0);
}

/// A batch resumed from a checkpoint that holds an irregular subset of the
/// runs (so that the lock-step groups of the rest start and end mid-way)
/// writes the bytes of the uninterrupted scalar batch.
#[test]
fn a_lock_step_batch_resumed_mid_group_writes_the_bytes_of_a_scalar_batch() {
    let dir = tempfile::tempdir().unwrap();
    for (case, text) in KERNEL_CASES.iter().enumerate().take(3) {
        let p = plan(text);
        let reference = batch(&p, 1, BatchKernel::Scalar);
        let path = dir.path().join(format!("case{case}.ck"));
        let header = checkpoint_header(&p, Shard::WHOLE).unwrap();
        let (mut ck, records) = Checkpoint::open(&path, &header, Open::Fresh).unwrap();
        assert!(records.is_empty());
        // Runs 2, 7, 12, ... of every arm are done: the first group of the
        // rest is runs 0, 1, 3, 4, 5, 6, 8, 9.
        let mut saved = 0;
        for run in (0..p.runs).filter(|r| r % 5 == 2) {
            for arm in 0..p.arms.len() {
                let mut r = reference.results[arm][run as usize].clone();
                r.curve.resize(curve_len(&p), f64::NAN);
                ck.append(arm as u32, run, &r).unwrap();
                saved += 1;
            }
        }
        ck.sync().unwrap();
        drop(ck);
        for threads in [1, 2] {
            let copy = dir.path().join(format!("case{case}-{threads}.ck"));
            std::fs::copy(&path, &copy).unwrap();
            let resumed = run_batch(
                &p,
                &BatchOptions {
                    threads,
                    checkpoint: Some(&copy),
                    resume: true,
                    ..BatchOptions::default()
                },
            )
            .unwrap();
            assert_eq!(resumed.resumed, saved);
            assert!(
                outputs(&p, &resumed.results) == outputs(&p, &reference.results),
                "case {case}, {threads} thread(s)"
            );
            assert_eq!(count_records(&copy), units(&p) as usize);
        }
    }
}

/// The jobs of a lock-step batch: groups of `LANES` and of `HALF_LANES`
/// runs of one arm and single runs, every pending unit exactly once; the
/// groups of each width divide evenly among the threads, the widest come
/// first, each width and the single runs ordered by first unit, and only
/// a few runs are left single.
#[test]
fn lane_groups_hold_each_pending_unit_once_within_one_arm() {
    let p = plan(&KERNEL_CASES[1].replace("runs = 11", "runs = 40"));
    let arms = p.arms.len() as u64;
    assert_eq!(arms, 3);
    let pending: Vec<usize> = (0..units(&p) as usize).filter(|u| u % 7 != 3).collect();
    let widths = [LANES, HALF_LANES];
    for threads in [1, 2, 3, 4] {
        let groups = lane_groups(&p, 0, &pending, &widths, threads);
        let mut seen: Vec<usize> = groups.iter().flatten().copied().collect();
        seen.sort_unstable();
        assert_eq!(seen, pending);
        for g in &groups {
            assert!([LANES, HALF_LANES, 1].contains(&g.len()), "{g:?}");
            assert!(g.iter().all(|&u| u as u64 % arms == g[0] as u64 % arms));
            assert!(g.windows(2).all(|w| w[0] < w[1]));
        }
        let key = |g: &Vec<usize>| (std::cmp::Reverse(g.len()), g[0]);
        assert!(groups.windows(2).all(|w| key(&w[0]) < key(&w[1])));
        let count = |width| groups.iter().filter(|g| g.len() == width).count();
        assert_eq!(count(LANES) % threads, 0, "{threads} threads");
        assert_eq!(count(HALF_LANES) % threads, 0, "{threads} threads");
        assert!(count(LANES) > 0);
        // Each arm leaves fewer than HALF_LANES runs single, plus those of
        // fewer than `threads` split groups of HALF_LANES.
        assert!(count(1) < arms as usize * HALF_LANES + threads * HALF_LANES);
    }
    // 40 runs of one arm on 2 threads: 4 groups of 8 and 2 of 4, none single.
    let one = plan(&KERNEL_CASES[5].replace("runs = 21", "runs = 40"));
    assert_eq!(one.arms.len(), 1);
    let all: Vec<usize> = (0..40).collect();
    let sizes: Vec<usize> = lane_groups(&one, 0, &all, &widths, 2)
        .iter()
        .map(Vec::len)
        .collect();
    assert_eq!(sizes, [8, 8, 8, 8, 4, 4]);
    // The scalar kernel: every run single.
    let groups = lane_groups(&p, 0, &pending, &[], 2);
    assert_eq!(groups.len(), pending.len());
}
