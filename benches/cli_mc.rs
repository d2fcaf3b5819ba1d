//! Monte Carlo throughput of the `stopgo` host, in vehicle-steps per second,
//! on 1 and 2 threads, beside the kernel's own stepping of the same runs.
//!
//! `cargo bench --bench cli_mc`; figures are recorded in BENCHMARKS.md
//! ("CLI / Monte Carlo").
//!
//! Workloads (all HV, as `stopgo mc` runs them, results collected by run
//! index and reduced afterwards; no checkpoint, no files):
//! - `ring200`: ring 6 km, 200 vehicles, 40 runs x 400 steps; the host also
//!   computes the cross-vehicle speed std after every step (the ring metric).
//! - `open200`: open road, 200 followers, 40 runs x 400 steps; per-vehicle
//!   statistics accumulate inside the kernel.
//!
//! Baselines on one thread: `kernel_step` builds the same runs and calls only
//! `Sim::step`; `kernel_step_spread` adds `speed_spread()` after every step,
//! which is the work the host's ring batch does.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;
use stopgo_host::batch::{BatchOptions, run_batch};
use stopgo_host::plan::Plan;
use stopgo_host::scenario::Scenario;
use stopgo_host::simulate::kernel_baseline;

const RING: &str = r#"
road = "ring"
ring_length = 6000
vehicles = 200
horizon = 600
warmup = 0
runs = 40
"#;

const OPEN: &str = r#"
road = "open"
vehicles = 200
horizon = 600
warmup = 150
runs = 40
"#;

fn plan(text: &str) -> Plan {
    Plan::new(&Scenario::from_toml(text, "bench").expect("bench scenario parses"))
        .expect("bench scenario is valid")
}

fn monte_carlo(c: &mut Criterion) {
    for (name, text) in [("ring200", RING), ("open200", OPEN)] {
        let plan = plan(text);
        let mut group = c.benchmark_group(format!("mc_{name}"));
        group.throughput(Throughput::Elements(plan.vehicle_steps()));
        group.sample_size(15);
        group.measurement_time(Duration::from_secs(6));
        group.bench_function("kernel_step", |b| {
            b.iter(|| black_box(kernel_baseline(&plan, false)));
        });
        if plan.is_ring() {
            group.bench_function("kernel_step_spread", |b| {
                b.iter(|| black_box(kernel_baseline(&plan, true)));
            });
        }
        for threads in [1, 2] {
            group.bench_with_input(BenchmarkId::new("host", threads), &threads, |b, &t| {
                let options = BatchOptions {
                    threads: t,
                    ..BatchOptions::default()
                };
                b.iter(|| black_box(run_batch(&plan, &options).expect("batch runs").results));
            });
        }
        group.finish();
    }
}

criterion_group!(benches, monte_carlo);
criterion_main!(benches);
