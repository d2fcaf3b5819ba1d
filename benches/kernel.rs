//! Kernel throughput: vehicle-steps per second on a 200-vehicle ring (all HV,
//! and 10 % MAV, PCAV, FCAV), nanoseconds per standard normal draw, and the
//! Monte Carlo workload of 100 runs x 2400 steps on the ring of 200 (all HV)
//! through the scalar `Sim` and the lock-step `Lanes` with 4 and 8 lanes,
//! side by side, with the ratio printed.
//!
//! `cargo bench --bench kernel` (only the batch: `cargo bench --bench kernel
//! -- ring200_batch`); figures are recorded in BENCHMARKS.md.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand_core::Rng;
use std::hint::black_box;
use std::time::{Duration, Instant};
use stopgo_kernel::noise::{Stream, standard_normal, stream_rng};
use stopgo_kernel::{Config, Lanes, Placement, Sim, VehicleKind};

const VEHICLES: usize = 200;

fn ring_config(kind: VehicleKind) -> Config<'static> {
    let mut config = Config::ring(6000.0, VEHICLES);
    config.fleet.kind = kind;
    config.fleet.mpr = if kind == VehicleKind::Hv { 0.0 } else { 0.1 };
    config.fleet.placement = Placement::Random;
    config
}

fn ring_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("ring200_step");
    group.throughput(Throughput::Elements(VEHICLES as u64));
    for kind in [
        VehicleKind::Hv,
        VehicleKind::Mav,
        VehicleKind::Pcav,
        VehicleKind::Fcav,
    ] {
        let config = ring_config(kind);
        let mut sim = Sim::<256>::new(&config, 1, 0).expect("valid benchmark config");
        // Into the stop-and-go regime first, so branches see realistic data.
        sim.run(500);
        group.bench_function(BenchmarkId::from_parameter(kind.name()), |b| {
            b.iter(|| {
                sim.step();
                black_box(sim.speeds()[0])
            });
        });
    }
    group.finish();
}

fn normal_draw(c: &mut Criterion) {
    let mut group = c.benchmark_group("noise");
    group.throughput(Throughput::Elements(1000));
    let mut rng = stream_rng(1, 0, Stream::Noise);
    group.bench_function("standard_normal_x1000", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for _ in 0..1000 {
                acc += standard_normal(&mut rng);
            }
            black_box(acc)
        });
    });
    group.bench_function("xoshiro256pp_u64_x1000", |b| {
        b.iter(|| {
            let mut acc = 0u64;
            for _ in 0..1000 {
                acc = acc.wrapping_add(rng.next_u64());
            }
            black_box(acc)
        });
    });
    group.finish();
}

/// The Monte Carlo workload: runs x steps on the ring of 200, all HV.
const BATCH_RUNS: u64 = 100;
const BATCH_STEPS: u64 = 2400;
const BATCH_SEED: u64 = 1;

/// The batch through one reused `Sim`, run after run; returns a checksum.
fn batch_sim(sim: &mut Sim<256>, config: &Config<'_>) -> f64 {
    let mut check = 0.0;
    for run in 0..BATCH_RUNS {
        sim.reset(config, BATCH_SEED, run)
            .expect("valid benchmark config");
        sim.run(BATCH_STEPS);
        check += sim.speeds()[0];
    }
    check
}

/// The batch through one reused `Lanes<256, L>`, `L` runs at a time (the
/// last group partial when `L` does not divide the runs); returns a checksum.
fn batch_lanes<const L: usize>(lanes: &mut Lanes<256, L>, config: &Config<'_>) -> f64 {
    let mut check = 0.0;
    let mut first = 0;
    while first < BATCH_RUNS {
        let runs: Vec<u64> = (first..BATCH_RUNS.min(first + L as u64)).collect();
        lanes
            .reset(config, BATCH_SEED, &runs)
            .expect("valid benchmark config");
        lanes.run(BATCH_STEPS);
        for j in 0..runs.len() {
            check += lanes
                .lane(j)
                .expect("active lane")
                .speeds()
                .next()
                .unwrap_or(0.0);
        }
        first += L as u64;
    }
    check
}

fn ring_batch(c: &mut Criterion) {
    let config = ring_config(VehicleKind::Hv);
    let mut sim = Box::new(Sim::<256>::new(&config, BATCH_SEED, 0).expect("valid config"));
    let mut lanes4 = Box::new(Lanes::<256, 4>::new(&config, BATCH_SEED, &[0]).expect("valid"));
    let mut lanes8 = Box::new(Lanes::<256, 8>::new(&config, BATCH_SEED, &[0]).expect("valid"));
    // The lock-step kernel computes what Sim computes, bit for bit.
    let reference = batch_sim(&mut sim, &config);
    assert_eq!(
        reference.to_bits(),
        batch_lanes(&mut lanes4, &config).to_bits()
    );
    assert_eq!(
        reference.to_bits(),
        batch_lanes(&mut lanes8, &config).to_bits()
    );

    let vehicle_steps = BATCH_RUNS * BATCH_STEPS * VEHICLES as u64;
    let mut group = c.benchmark_group("ring200_batch");
    group.throughput(Throughput::Elements(vehicle_steps));
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(8));
    group.bench_function("Sim", |b| {
        b.iter(|| black_box(batch_sim(&mut sim, &config)))
    });
    group.bench_function("Lanes4", |b| {
        b.iter(|| black_box(batch_lanes(&mut lanes4, &config)))
    });
    group.bench_function("Lanes8", |b| {
        b.iter(|| black_box(batch_lanes(&mut lanes8, &config)))
    });
    group.finish();

    // Side by side in one run: alternate the three, keep the best time of
    // each (so that load from other processes hits all alike), and print
    // vehicle-steps/s and the ratio to Sim.
    let rounds = 5;
    let mut best = [f64::INFINITY; 3];
    for _ in 0..rounds {
        let timings: [&mut dyn FnMut() -> f64; 3] = [
            &mut || batch_sim(&mut sim, &config),
            &mut || batch_lanes(&mut lanes4, &config),
            &mut || batch_lanes(&mut lanes8, &config),
        ];
        for (k, work) in timings.into_iter().enumerate() {
            let start = Instant::now();
            black_box(work());
            best[k] = best[k].min(start.elapsed().as_secs_f64());
        }
    }
    let rate = |k: usize| vehicle_steps as f64 / best[k];
    println!(
        "ring200_batch side by side (best of {rounds}, {BATCH_RUNS} runs x {BATCH_STEPS} steps, all HV): \
         Sim {:.3e} vehicle-steps/s, Lanes4 {:.3e} ({:.2}x Sim), Lanes8 {:.3e} ({:.2}x Sim)",
        rate(0),
        rate(1),
        rate(1) / rate(0),
        rate(2),
        rate(2) / rate(0),
    );
}

criterion_group!(benches, ring_step, normal_draw, ring_batch);
criterion_main!(benches);
