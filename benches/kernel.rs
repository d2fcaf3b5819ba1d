//! Kernel throughput: vehicle-steps per second on a 200-vehicle ring (all HV,
//! and 10 % MAV, PCAV, FCAV), and nanoseconds per standard normal draw.
//!
//! `cargo bench --bench kernel`; figures are recorded in BENCHMARKS.md.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand_core::Rng;
use std::hint::black_box;
use stopgo_kernel::noise::{Stream, standard_normal, stream_rng};
use stopgo_kernel::{Config, Placement, Sim, VehicleKind};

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

criterion_group!(benches, ring_step, normal_draw);
criterion_main!(benches);
