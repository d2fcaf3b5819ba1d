//! stopgo's side of the NumPy comparison (`benches/compare.sh`): the same ring workload as
//! `benches/numpy_newell.py` on one thread, computing the ring's metric (the cross-vehicle speed
//! spread) after every step as the NumPy side does. By default through the lock-step kernel that
//! `stopgo mc` runs, `stopgo_kernel::Lanes::<256, 8>`, 8 runs at a time (`--kernel lanes`); with
//! `--kernel sim` through the scalar `Sim::<256>`, run after run.
//!
//! `cargo run --release --example throughput -- [--runs R] [--vehicles N] [--length L]
//! [--steps S] [--mav P] [--seed SEED] [--repeat K] [--kernel lanes|sim] [--no-vehicle-metrics]`
//!
//! `--no-vehicle-metrics` keeps the metric window closed, so the kernel does exactly the work
//! the NumPy peer does (step plus cross-vehicle spread); without it the kernel also keeps the
//! per-vehicle speed accumulators that `stopgo mc` uses on the open road.
//!
//! The last line is machine-readable:
//! `stopgo vehicle_steps_per_s=<best of K> spread_end=<mean over runs at the last step>`

use std::hint::black_box;
use std::process::ExitCode;
use std::time::Instant;

use stopgo_kernel::{Config, Lanes, Placement, Sim, VehicleKind};

/// Runs the lock-step kernel steps together.
const LANES: usize = 8;

struct Workload {
    runs: u64,
    vehicles: usize,
    length: f64,
    steps: u64,
    mav: f64,
    seed: u64,
    repeat: u32,
    vehicle_metrics: bool,
    lanes: bool,
}

fn parse() -> Result<Workload, String> {
    let mut w = Workload {
        runs: 100,
        vehicles: 200,
        length: 6000.0,
        steps: 2400,
        mav: 0.0,
        seed: 1,
        repeat: 3,
        vehicle_metrics: true,
        lanes: true,
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        if flag == "--no-vehicle-metrics" {
            w.vehicle_metrics = false;
            continue;
        }
        let value = args.next().ok_or_else(|| format!("{flag} needs a value"))?;
        let bad = |e: &dyn std::fmt::Display| format!("{flag} {value}: {e}");
        match flag.as_str() {
            "--runs" => w.runs = value.parse().map_err(|e| bad(&e))?,
            "--vehicles" => w.vehicles = value.parse().map_err(|e| bad(&e))?,
            "--length" => w.length = value.parse().map_err(|e| bad(&e))?,
            "--steps" => w.steps = value.parse().map_err(|e| bad(&e))?,
            "--mav" => w.mav = value.parse().map_err(|e| bad(&e))?,
            "--seed" => w.seed = value.parse().map_err(|e| bad(&e))?,
            "--repeat" => w.repeat = value.parse::<u32>().map_err(|e| bad(&e))?.max(1),
            "--kernel" => {
                w.lanes = match value.as_str() {
                    "lanes" => true,
                    "sim" => false,
                    _ => return Err(format!("--kernel {value}: allowed are lanes and sim")),
                }
            }
            _ => return Err(format!("unknown option {flag}")),
        }
    }
    Ok(w)
}

/// All runs of the batch, in groups of [`LANES`] through one reused lock-step kernel (the last
/// group partial); returns the mean end-of-horizon spread.
fn batch_lanes(w: &Workload, config: &Config<'_>) -> Result<f64, String> {
    let mut lanes =
        Box::new(Lanes::<256, LANES>::new(config, w.seed, &[0]).map_err(|e| e.to_string())?);
    let mut spread_end = 0.0;
    let mut first = 0;
    while first < w.runs {
        let group: Vec<u64> = (first..w.runs.min(first + LANES as u64)).collect();
        lanes
            .reset(config, w.seed, &group)
            .map_err(|e| e.to_string())?;
        let mut spread = [0.0; LANES];
        for _ in 0..w.steps {
            lanes.step();
            spread = black_box(lanes.speed_spreads());
        }
        for v in &spread[..group.len()] {
            spread_end += v;
        }
        first += LANES as u64;
    }
    Ok(spread_end / w.runs as f64)
}

/// All runs of the batch, one after the other; returns the mean end-of-horizon spread.
fn batch(w: &Workload, config: &Config<'_>) -> Result<f64, String> {
    let mut spread_end = 0.0;
    for run in 0..w.runs {
        let mut sim = Sim::<256>::new(config, w.seed, run).map_err(|e| e.to_string())?;
        let mut spread = 0.0;
        for _ in 0..w.steps {
            sim.step();
            spread = black_box(sim.speed_spread());
        }
        spread_end += spread;
    }
    Ok(spread_end / w.runs as f64)
}

fn main() -> ExitCode {
    let w = match parse() {
        Ok(w) => w,
        Err(e) => {
            eprintln!("throughput: {e}");
            return ExitCode::from(2);
        }
    };
    let mut config = Config::ring(w.length, w.vehicles);
    if w.mav > 0.0 {
        config.fleet.kind = VehicleKind::Mav;
        config.fleet.mpr = w.mav;
        config.fleet.placement = Placement::Random;
    }
    if !w.vehicle_metrics {
        // The metric window never opens (the largest warmup the kernel accepts is beyond any
        // horizon here): the kernel skips its per-vehicle speed accumulators, which the ring
        // metric does not need and the NumPy peer does not keep.
        config.warmup_steps = stopgo_kernel::MAX_STEPS;
    }
    let vehicle_steps = w.runs as f64 * w.vehicles as f64 * w.steps as f64;
    let mut best = f64::INFINITY;
    let mut spread_end = 0.0;
    for _ in 0..w.repeat {
        let start = Instant::now();
        let result = if w.lanes {
            batch_lanes(&w, &config)
        } else {
            batch(&w, &config)
        };
        match result {
            Ok(spread) => spread_end = spread,
            Err(e) => {
                eprintln!("throughput: {e}");
                return ExitCode::from(2);
            }
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    let guard = config.params.guard.name();
    println!(
        "stopgo: ring {} m, {} vehicles, MAV share {}, {} runs x {} steps in {best:.3} s \
         (best of {}), guard {guard}, per-vehicle accumulators {}, kernel {}",
        w.length,
        w.vehicles,
        w.mav,
        w.runs,
        w.steps,
        w.repeat,
        if w.vehicle_metrics { "on" } else { "off" },
        if w.lanes { "Lanes<256, 8>" } else { "Sim<256>" }
    );
    println!(
        "stopgo vehicle_steps_per_s={:.4e} spread_end={spread_end:.4}",
        vehicle_steps / best
    );
    ExitCode::SUCCESS
}
