//! The Monte Carlo workload of the kernel benchmark (ring of 200 on 6 km,
//! all HV, runs x steps) through one kernel, for instruction counts under
//! callgrind and quick side-by-side timings; the criterion benchmark is
//! `cargo bench --bench kernel -- ring200_batch`.
//!
//! `cargo run --release -p stopgo-kernel --example batch_throughput -- KERNEL [RUNS] [STEPS]`
//! with KERNEL one of `sim`, `lanes4`, `lanes8`. Prints vehicle-steps/s and a
//! checksum (the sum of every run's final speeds' bits, equal for all kernels).
//!
//! Instructions per vehicle-step: `valgrind --tool=callgrind
//! target/release/examples/batch_throughput lanes8 16 600`, then Ir / (16 x
//! 600 x 200).

use std::time::Instant;
use stopgo_kernel::{Config, Lanes, Sim};

const VEHICLES: usize = 200;
const SEED: u64 = 1;

fn lanes<const L: usize>(config: &Config<'_>, runs: u64, steps: u64) -> u64 {
    let mut lanes = Box::new(Lanes::<256, L>::new(config, SEED, &[0]).expect("valid config"));
    let mut check = 0u64;
    let mut first = 0;
    while first < runs {
        let group: Vec<u64> = (first..runs.min(first + L as u64)).collect();
        lanes.reset(config, SEED, &group).expect("valid config");
        lanes.run(steps);
        for j in 0..group.len() {
            let lane = lanes.lane(j).expect("active lane");
            check = lane
                .speeds()
                .fold(check, |c, v| c.wrapping_add(v.to_bits()));
        }
        first += L as u64;
    }
    check
}

fn sim(config: &Config<'_>, runs: u64, steps: u64) -> u64 {
    let mut sim = Box::new(Sim::<256>::new(config, SEED, 0).expect("valid config"));
    let mut check = 0u64;
    for run in 0..runs {
        sim.reset(config, SEED, run).expect("valid config");
        sim.run(steps);
        check = sim
            .speeds()
            .iter()
            .fold(check, |c, v| c.wrapping_add(v.to_bits()));
    }
    check
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let kernel = args.first().map_or("lanes8", String::as_str);
    let number = |k: usize, default: u64| {
        args.get(k)
            .map_or(default, |a| a.parse().expect("a number"))
    };
    let (runs, steps) = (number(1, 100), number(2, 2400));
    let config = Config::ring(6000.0, VEHICLES);
    let start = Instant::now();
    let check = match kernel {
        "sim" => sim(&config, runs, steps),
        "lanes4" => lanes::<4>(&config, runs, steps),
        "lanes8" => lanes::<8>(&config, runs, steps),
        other => panic!("unknown kernel {other:?}: sim, lanes4 or lanes8"),
    };
    let seconds = start.elapsed().as_secs_f64();
    let vehicle_steps = (runs * steps) as f64 * VEHICLES as f64;
    println!(
        "{kernel} vehicle_steps_per_s={:.4e} checksum={check:#018x}",
        vehicle_steps / seconds
    );
}
