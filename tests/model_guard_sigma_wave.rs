//! Run-level checks of the exact collision guard, the speed-dependent noise
//! and the wave-speed estimator (docs/model.md §2.1, §2.2 and §7.1), through
//! the kernel's public API with fixed seeds.

use stopgo_kernel::{Config, GuardMode, Placement, Road, Sim, VehicleKind};

type S = Sim<256>;

/// With the exact guard no spacing ever falls below `l_min` (beyond the
/// rounding tolerance), for every kind, on both roads, at MPRs from 1 % to
/// 100 %, on the paper's roads: the 6 km ring of 200 and the open road of
/// 200 followers at 22 m.
#[test]
fn exact_guard_never_overlaps_any_kind_road_or_mpr() {
    const STEPS: u64 = 1200;
    let mut activations = 0;
    for kind in VehicleKind::ALL
        .into_iter()
        .filter(|&k| k != VehicleKind::Hv)
    {
        for ring in [true, false] {
            for mpr in [0.01, 0.05, 0.25, 0.5, 1.0] {
                let mut config = if ring {
                    Config::ring(6000.0, 200)
                } else {
                    Config::open_road(200)
                };
                config.fleet.kind = kind;
                config.fleet.mpr = mpr;
                config.fleet.placement = Placement::Random;
                let mut sim = S::new(&config, 17, 0).unwrap();
                sim.run(STEPS);
                let m = sim.metrics();
                assert_eq!(m.overlaps(), 0, "{kind:?} ring {ring} mpr {mpr}");
                assert!(
                    m.min_spacing() >= config.params.min_spacing - stopgo_kernel::OVERLAP_TOLERANCE,
                    "{kind:?} ring {ring} mpr {mpr}: min spacing {}",
                    m.min_spacing()
                );
                activations += m.guard_activations();
            }
        }
    }
    // The guard did have work to do in these runs.
    assert!(activations > 0);
}

/// The case that motivated the exact guard: PCVs and FCVs at 1 % on the
/// 6 km ring of 200 overlap hundreds of times per run with the guard off,
/// and never with it exact, with the same noise (paired runs).
#[test]
fn pcv_and_fcv_at_one_percent_on_the_paper_ring() {
    const STEPS: u64 = 2400;
    for kind in [VehicleKind::Pcv, VehicleKind::Fcv] {
        for run in 0..3 {
            let mut config = Config::ring(6000.0, 200);
            config.fleet.kind = kind;
            config.fleet.mpr = 0.01;
            let mut exact = S::new(&config, 2023, run).unwrap();
            config.params.guard = GuardMode::Off;
            let mut off = S::new(&config, 2023, run).unwrap();
            exact.run(STEPS);
            off.run(STEPS);
            assert!(
                off.metrics().overlaps() > 0,
                "{kind:?} run {run}: off never overlapped, so this test shows nothing"
            );
            assert_eq!(exact.metrics().overlaps(), 0, "{kind:?} run {run}");
            assert!(exact.metrics().guard_activations() > 0);
            assert!(exact.metrics().min_spacing() >= 5.0 - stopgo_kernel::OVERLAP_TOLERANCE);
        }
    }
}

/// Wave speed of one run: the ring of `vehicles` at mean spacing
/// `s_j + 15 tau` (equilibrium speed 15 m/s, 0.6 u0: congested, and
/// stop-and-go after a few hundred steps), all HV.
fn hv_ring_wave(jam_spacing: f64, time_gap: f64, vehicles: usize, run: u64) -> f64 {
    let spacing = jam_spacing + 15.0 * time_gap;
    let mut config = Config::ring(spacing * vehicles as f64, vehicles);
    config.params.jam_spacing = jam_spacing;
    config.params.time_gap = time_gap;
    let mut sim = S::new(&config, 31, run).unwrap();
    sim.run(2400);
    assert!(sim.metrics().stopped_fraction() > 0.0, "no stop-and-go");
    assert!(sim.metrics().wave_samples() > 10_000);
    sim.metrics().wave_speed().expect("a wave")
}

/// An HV ring in stop-and-go (the paper's 6 km ring of 200, and 2.5 km of
/// 100) moves its waves within 10 % of Newell's -18 km/h.
#[test]
fn hv_ring_waves_move_at_newells_speed() {
    let newell = Config::ring(1.0, 1).params.newell_wave_speed();
    assert_eq!(newell, -5.0);
    for (length, vehicles) in [(6000.0, 200), (2500.0, 100)] {
        for run in 0..3 {
            let config = Config::ring(length, vehicles);
            let mut sim = S::new(&config, 5, run).unwrap();
            sim.run(2400);
            let m = sim.metrics();
            assert!(m.stopped_fraction() > 0.0);
            let wave = m.wave_speed().expect("a stop-and-go ring has a wave");
            let km_h = wave * 3.6;
            assert!(
                (km_h - -18.0).abs() < 1.8,
                "ring {length} m / {vehicles}, run {run}: {km_h} km/h from {} pairs",
                m.wave_samples()
            );
        }
    }
}

/// Changing `s_j` or `tau` moves the estimate as `-s_j / tau` says.
///
/// At equal congestion (mean spacing `s_j + 15 tau`) the speeds obey the
/// same equations whatever `s_j` and `tau`: with `w = (s - s_j) / tau`,
/// `v[n](t + tau) = w[n] + sigma xi` and `w[n] += v[n-1] - v[n]` per step.
/// So the runs share their speed histories (up to rounding), a pair's `dt`
/// is `tau` times a shared number and its `dx` is `-s_j` times a shared
/// number plus `tau` times another, and the estimate is an affine function
/// `k (-s_j / tau) + b` with the same `k` and `b` for every parameter set.
/// Newell's law is `k = 1, b = 0`; the noiseless unit test checks it to
/// 1e-9, and noise leaves a small bias (about 1 %, from fronts running into
/// vehicles that do not yet copy their leader). The test therefore asks
/// (a) for the slope between each parameter set and the default to be 1
/// within 2 %, which would fail for any estimate not proportional to
/// `s_j / tau` (a wrong scaling moves it by tens of percent over these
/// changes), and (b) for every estimate to be within 5 % of `-s_j / tau`.
#[test]
fn wave_speed_scales_as_minus_s_j_over_tau() {
    let mean_wave = |jam_spacing: f64, time_gap: f64| {
        (0..2)
            .map(|run| hv_ring_wave(jam_spacing, time_gap, 200, run))
            .sum::<f64>()
            / 2.0
    };
    let default = (7.5, 1.5);
    let base = mean_wave(default.0, default.1);
    let base_newell = -default.0 / default.1;
    for (jam_spacing, time_gap) in [(10.0, 1.5), (6.0, 1.5), (7.5, 1.0), (7.5, 2.0)] {
        let wave = mean_wave(jam_spacing, time_gap);
        let newell = -jam_spacing / time_gap;
        let slope = (wave - base) / (newell - base_newell);
        assert!(
            (slope - 1.0).abs() < 0.02,
            "s_j {jam_spacing}, tau {time_gap}: {wave} against {newell} (default {base}): \
             slope {slope}"
        );
        assert!(
            ((wave - newell) / newell).abs() < 0.05,
            "s_j {jam_spacing}, tau {time_gap}: {wave} against {newell}"
        );
    }
}

/// In free flow nobody brakes through the front threshold: no wave.
#[test]
fn free_flow_reports_no_wave() {
    for config in [Config::ring(6000.0, 100), {
        let mut c = Config::open_road(200);
        c.road = Road::Open {
            initial_spacing: 50.0,
        };
        c
    }] {
        let mut sim = S::new(&config, 3, 0).unwrap();
        sim.run(2400);
        assert_eq!(sim.metrics().wave_speed(), None, "{config:?}");
    }
}
