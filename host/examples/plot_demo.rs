//! Renders the kinds of figure the `paper` command draws, at full size, from real kernel runs,
//! and prints how long each took: a visual check of `stopgo_host::plot` and its timing.
//!
//! `cargo run --release -p stopgo-host --example plot_demo -- OUT_DIR`

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use stopgo_host::plot::{
    Colouring, LineChart, Series, SpaceTime, Track, kind_colour, line_chart, space_time,
};
use stopgo_kernel::{Config, Placement, Sim, VehicleKind};

const STEPS: usize = 2400;

/// One run's trajectories: `STEPS + 1` samples per vehicle, intelligent vehicles highlighted.
fn tracks(config: &Config<'_>, seed: u64) -> Result<Vec<Track>> {
    let mut sim = Sim::<256>::new(config, seed, 0).map_err(|e| anyhow::anyhow!("{e}"))?;
    let n = sim.vehicles();
    let mut tracks: Vec<Track> = sim
        .kinds()
        .iter()
        .map(|k| Track {
            highlighted: *k != VehicleKind::Hv,
            colour: Some(kind_colour(*k)),
            ..Track::default()
        })
        .collect();
    for step in 0..=STEPS {
        if step > 0 {
            sim.step();
        }
        for (i, track) in tracks.iter_mut().enumerate().take(n) {
            track.time.push(sim.time());
            track.position.push(sim.positions()[i]);
            track.speed.push(sim.speeds()[i]);
        }
    }
    Ok(tracks)
}

fn save(out: &Path, name: &str, figure: &stopgo_host::plot::Figure) -> Result<()> {
    std::fs::write(out.join(format!("{name}.png")), &figure.png)?;
    std::fs::write(out.join(format!("{name}.svg")), &figure.svg)?;
    println!(
        "  {name}: png {} KiB, svg {} KiB",
        figure.png.len() / 1024,
        figure.svg.len() / 1024
    );
    Ok(())
}

fn timed<T>(what: &str, f: impl FnOnce() -> Result<T>) -> Result<T> {
    let start = Instant::now();
    let value = f()?;
    println!("{what}: {:.0} ms", start.elapsed().as_secs_f64() * 1e3);
    Ok(value)
}

fn main() -> Result<()> {
    let out: PathBuf = std::env::args()
        .nth(1)
        .context("usage: plot_demo OUT_DIR")?
        .into();
    std::fs::create_dir_all(&out)?;

    // Experiment 1: open road, 100 followers, all HV, coloured by speed.
    let open = tracks(&Config::open_road(100), 1)?;
    let figure = timed("open road 100 x 2401, by speed", || {
        space_time(&SpaceTime {
            title: "Open road, 100 human-driven followers",
            tracks: &open,
            colouring: Colouring::BySpeed { max_speed: 25.0 },
            ring_length: None,
            highlight_label: "intelligent vehicle",
            fronts: &[],
            front_label: "",
        })
    })?;
    save(&out, "open_by_speed", &figure)?;

    // Experiment 5-like: ring 2.5 km, 100 vehicles, 2 % MAV, by kind.
    let mut ring = Config::ring(2500.0, 100);
    ring.fleet.kind = VehicleKind::Mav;
    ring.fleet.mpr = 0.02;
    ring.fleet.placement = Placement::Random;
    let small_ring = tracks(&ring, 2)?;
    let figure = timed("ring 2.5 km 100 x 2401, by kind", || {
        space_time(&SpaceTime {
            title: "Ring 2.5 km, 100 vehicles, 2 % MAV",
            tracks: &small_ring,
            colouring: Colouring::ByKind,
            ring_length: Some(2500.0),
            highlight_label: "intelligent vehicle",
            fronts: &[],
            front_label: "",
        })
    })?;
    save(&out, "ring_by_kind", &figure)?;

    // A readable window: all HV on the 2.5 km ring, the last 600 s, by speed.
    let all_hv = tracks(&Config::ring(2500.0, 100), 4)?;
    let window: Vec<Track> = all_hv
        .iter()
        .map(|t| {
            let from = t.time.len() - 401;
            Track {
                time: t.time[from..].to_vec(),
                position: t.position[from..].to_vec(),
                speed: t.speed[from..].to_vec(),
                highlighted: t.highlighted,
                colour: t.colour,
            }
        })
        .collect();
    let figure = timed("ring 2.5 km 100 x 401, by speed", || {
        space_time(&SpaceTime {
            title: "Ring 2.5 km, 100 human-driven vehicles, last 600 s",
            tracks: &window,
            colouring: Colouring::BySpeed { max_speed: 25.0 },
            ring_length: Some(2500.0),
            highlight_label: "intelligent vehicle",
            fronts: &[],
            front_label: "",
        })
    })?;
    save(&out, "ring_window_by_speed", &figure)?;

    // The heaviest case: ring 6 km, 200 vehicles, 10 % MAV, by speed.
    let mut big = Config::ring(6000.0, 200);
    big.fleet.kind = VehicleKind::Mav;
    big.fleet.mpr = 0.10;
    let big_ring = tracks(&big, 3)?;
    let figure = timed("ring 6 km 200 x 2401, by speed", || {
        space_time(&SpaceTime {
            title: "Ring 6 km, 200 vehicles, 10 % MAV",
            tracks: &big_ring,
            colouring: Colouring::BySpeed { max_speed: 25.0 },
            ring_length: Some(6000.0),
            highlight_label: "intelligent vehicle",
            fronts: &[],
            front_label: "",
        })
    })?;
    save(&out, "ring_by_speed", &figure)?;

    // Experiment 6-like: cross-vehicle speed spread over time, mean of 20 runs with a 95 % band.
    let mut series = Vec::new();
    for (kind, mpr) in [
        (VehicleKind::Hv, 0.0),
        (VehicleKind::Mav, 0.05),
        (VehicleKind::Av, 0.05),
    ] {
        let mut config = Config::ring(6000.0, 200);
        config.fleet.kind = kind;
        config.fleet.mpr = mpr;
        let runs = 20;
        let mut sum = vec![0.0; STEPS];
        let mut sum_sq = vec![0.0; STEPS];
        for run in 0..runs {
            let mut sim = Sim::<256>::new(&config, 7, run).map_err(|e| anyhow::anyhow!("{e}"))?;
            for k in 0..STEPS {
                sim.step();
                let s = sim.speed_spread();
                sum[k] += s;
                sum_sq[k] += s * s;
            }
        }
        let r = runs as f64;
        let mean: Vec<f64> = sum.iter().map(|s| s / r).collect();
        let half: Vec<f64> = mean
            .iter()
            .zip(&sum_sq)
            .map(|(m, q)| 1.96 * ((q / r - m * m).max(0.0) / (r - 1.0)).sqrt())
            .collect();
        series.push(Series {
            label: format!("{} {} %", kind.name(), mpr * 100.0),
            x: (1..=STEPS).map(|k| k as f64 * 1.5).collect(),
            y: mean.clone(),
            band: Some((
                mean.iter().zip(&half).map(|(m, h)| m - h).collect(),
                mean.iter().zip(&half).map(|(m, h)| m + h).collect(),
            )),
            colour: Some(kind_colour(kind)),
            ..Series::default()
        });
    }
    let figure = timed("line chart 3 x 2400 with bands", || {
        line_chart(&LineChart {
            title: "Ring 6 km, 200 vehicles: speed spread across vehicles (mean of 20 runs, 95 % CI)",
            x_label: "time (s)",
            y_label: "speed standard deviation (m/s)",
            series: &series,
            y_range: None,
        })
    })?;
    save(&out, "spread_over_time", &figure)?;
    Ok(())
}
