//! Monte Carlo throughput, best of several interleaved rounds: the kernel's
//! own stepping against `stopgo_host::batch::run_batch` on 1 and 2 threads.
//!
//! `cargo run --release -p stopgo-host --example mc_scaling [ROUNDS]`
//!
//! The criterion benchmark (`cargo bench --bench cli_mc`) reports means,
//! which on a machine shared with other jobs mix in their bursts; taking each
//! configuration's best of interleaved rounds measures what the code can do
//! when it has the cores. Workloads as in `benches/cli_mc.rs`.

use std::time::Instant;
use stopgo_host::batch::{BatchOptions, run_batch};
use stopgo_host::plan::Plan;
use stopgo_host::scenario::Scenario;
use stopgo_host::simulate::kernel_baseline;

const WORKLOADS: [(&str, &str); 2] = [
    (
        "ring 6 km, 200 vehicles, all HV, 40 runs x 400 steps",
        "road = \"ring\"\nring_length = 6000\nvehicles = 200\nhorizon = 600\nwarmup = 0\nruns = 40",
    ),
    (
        "open road, 200 followers, all HV, 40 runs x 400 steps",
        "road = \"open\"\nvehicles = 200\nhorizon = 600\nwarmup = 150\nruns = 40",
    ),
];

/// One timed configuration: runs the whole workload once.
type Workload<'a> = Box<dyn Fn() -> f64 + 'a>;

fn host(plan: &Plan, threads: usize) -> f64 {
    let options = BatchOptions {
        threads,
        ..BatchOptions::default()
    };
    let outcome = run_batch(plan, &options).expect("batch runs");
    outcome.results[0][0].headline()
}

fn main() -> anyhow::Result<()> {
    let rounds: usize = std::env::args()
        .nth(1)
        .map_or(Ok(7), |s| s.parse())
        .map_err(|e| anyhow::anyhow!("ROUNDS: {e}"))?;
    for (name, text) in WORKLOADS {
        let plan = Plan::new(&Scenario::from_toml(text, name)?)?;
        let work = plan.vehicle_steps() as f64;
        let mut configs: Vec<(&str, Workload<'_>)> = vec![
            (
                "kernel Sim::step",
                Box::new(|| kernel_baseline(&plan, false)),
            ),
            ("host, 1 thread", Box::new(|| host(&plan, 1))),
            ("host, 2 threads", Box::new(|| host(&plan, 2))),
        ];
        if plan.is_ring() {
            configs.insert(
                1,
                (
                    "kernel Sim::step + speed_spread",
                    Box::new(|| kernel_baseline(&plan, true)),
                ),
            );
        }
        let mut best = vec![f64::INFINITY; configs.len()];
        for _ in 0..rounds {
            for (b, (_, f)) in best.iter_mut().zip(&configs) {
                let t = Instant::now();
                std::hint::black_box(f());
                *b = b.min(t.elapsed().as_secs_f64());
            }
        }
        println!("{name}: vehicle-steps per second, best of {rounds}");
        for ((label, _), t) in configs.iter().zip(&best) {
            println!("  {label:<34} {:.3e}", work / t);
        }
        let rate = |label: &str| {
            configs
                .iter()
                .zip(&best)
                .find(|((l, _), _)| *l == label)
                .map_or(f64::NAN, |(_, t)| work / t)
        };
        println!(
            "  2 threads / 1 thread = {:.2}; host 1 thread / kernel step = {:.2}",
            rate("host, 2 threads") / rate("host, 1 thread"),
            rate("host, 1 thread") / rate("kernel Sim::step")
        );
        if plan.is_ring() {
            println!(
                "  host 1 thread / (kernel step + speed_spread) = {:.2}",
                rate("host, 1 thread") / rate("kernel Sim::step + speed_spread")
            );
        }
    }
    Ok(())
}
