//! The batch engine through the library: results keyed by run index, not by
//! thread, and deep work stealing on many workers.

use stopgo_host::batch::{BatchOptions, reduce, run_batch};
use stopgo_host::plan::Plan;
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
