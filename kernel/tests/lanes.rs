//! The lock-step kernel's defining property: lane `j` of a `Lanes` group is
//! bit-identical, state by state and in every metric, to `Sim::new(config,
//! seed, runs[j])` stepped alone.
//!
//! Checked for every kind, both roads, every guard mode, a constant sigma and
//! a sigma(v) table, each lane count offered (4 and 8, and 1 and 3 as odd
//! widths), with full and partial groups of runs. Positions, speeds and
//! spacings are compared through `f64::to_bits` after every step, and the
//! metric accumulators in full at the end (their `Debug` form, which spells
//! every float exactly, includes the braking-front state). The scenarios are
//! chosen so that the rare paths run: the ziggurat's slow path (1.5 % of
//! draws), exact-guard resolutions and conservative caps, overlaps with the
//! guard off, braking fronts and their pairs; the test asserts that each of
//! them happened.
//!
//! Like the golden test, it uses only the kernel, so it builds for any target
//! the kernel builds for.

use stopgo_kernel::{
    Config, GuardMode, Lanes, MAX_SIGMA_POINTS, Placement, Sigma, Sim, VehicleKind,
};

const CAP: usize = 64;
const VEHICLES: usize = 40;
const STEPS: u64 = 120;
const SEED: u64 = 2026;

/// What the compared runs went through, summed over lanes.
#[derive(Default)]
struct Coverage {
    activations: u64,
    fallbacks: u64,
    overlaps: u64,
    wave_pairs: u64,
    stopped: u64,
    runs: u64,
}

fn config(kind: VehicleKind, ring: bool, guard: GuardMode, table: bool) -> Config<'static> {
    // 30 m spacing: V = 15 m/s, at the re-arm speed, so vehicles start armed
    // and a strong noise brings braking fronts and guard work within the run.
    let mut config = if ring {
        Config::ring(30.0 * VEHICLES as f64, VEHICLES)
    } else {
        let mut c = Config::open_road(VEHICLES);
        c.road = stopgo_kernel::Road::Open {
            initial_spacing: 30.0,
        };
        c
    };
    config.params.guard = guard;
    config.params.sigma = if table {
        Sigma::table(&[(0.0, 0.5), (8.0, 3.0), (16.0, 1.5)]).unwrap()
    } else {
        Sigma::constant(2.0)
    };
    config.fleet.kind = kind;
    config.fleet.mpr = if kind == VehicleKind::Hv { 0.0 } else { 0.3 };
    config.fleet.placement = Placement::Random;
    config.warmup_steps = 30;
    config
}

fn bits(values: impl Iterator<Item = f64>) -> Vec<u64> {
    values.map(f64::to_bits).collect()
}

/// Steps a group of `runs` and each run's `Sim` side by side, comparing
/// every state and, at the end, every metric.
fn check_group<const L: usize>(config: &Config<'_>, runs: &[u64], coverage: &mut Coverage) {
    check_group_led::<L>(config, runs, None, coverage);
}

/// [`check_group`] with the open road's leader set to `leader_speed` in
/// the group and in every `Sim`.
fn check_group_led<const L: usize>(
    config: &Config<'_>,
    runs: &[u64],
    leader_speed: Option<f64>,
    coverage: &mut Coverage,
) {
    let what = format!("{config:?} runs {runs:?} L={L} leader {leader_speed:?}");
    let mut lanes = Box::new(Lanes::<CAP, L>::new(config, SEED, runs).unwrap());
    let mut sims: Vec<Sim<CAP>> = runs
        .iter()
        .map(|&r| Sim::new(config, SEED, r).unwrap())
        .collect();
    if let Some(speed) = leader_speed {
        lanes.set_leader_speed(speed).unwrap();
        for sim in &mut sims {
            sim.set_leader_speed(speed).unwrap();
        }
        assert_eq!(lanes.leader_speed().to_bits(), speed.to_bits());
    }
    assert_eq!(lanes.active(), runs.len());
    for j in runs.len()..L {
        assert!(lanes.lane(j).is_none(), "unused lane {j} readable: {what}");
    }
    for step in 0..=STEPS {
        if step > 0 {
            lanes.step();
            for sim in &mut sims {
                sim.step();
            }
        }
        let spreads = lanes.speed_spreads();
        for (j, sim) in sims.iter().enumerate() {
            let lane = lanes.lane(j).unwrap();
            let at = || format!("lane {j} step {step}: {what}");
            assert_eq!(lane.run_index(), runs[j]);
            assert_eq!(lanes.steps(), sim.steps());
            assert_eq!(lane.kinds().collect::<Vec<_>>(), sim.kinds(), "{}", at());
            assert_eq!(
                bits(lane.positions()),
                bits(sim.positions().iter().copied()),
                "positions, {}",
                at()
            );
            assert_eq!(
                bits(lane.speeds()),
                bits(sim.speeds().iter().copied()),
                "speeds, {}",
                at()
            );
            assert_eq!(
                bits(lane.spacings()),
                bits(sim.spacings().iter().copied()),
                "spacings, {}",
                at()
            );
            assert_eq!(lane.speed_spread().to_bits(), sim.speed_spread().to_bits());
            assert_eq!(spreads[j].to_bits(), sim.speed_spread().to_bits());
            assert_eq!(lane.stopped_now().to_bits(), sim.stopped_now().to_bits());
            assert_eq!(
                lanes.leader_position().to_bits(),
                sim.leader_position().to_bits()
            );
        }
    }
    for (j, sim) in sims.iter().enumerate() {
        let lane = lanes.lane(j).unwrap();
        let (a, b) = (lane.metrics(), sim.metrics());
        assert_eq!(
            format!("{a:?}"),
            format!("{b:?}"),
            "metrics, lane {j}: {what}"
        );
        assert_eq!(a.guard_fallbacks(), b.guard_fallbacks());
        assert_eq!(
            a.wave_speed().map(f64::to_bits),
            b.wave_speed().map(f64::to_bits)
        );
        coverage.activations += b.guard_activations();
        coverage.fallbacks += b.guard_fallbacks();
        coverage.overlaps += b.overlaps();
        coverage.wave_pairs += b.wave_samples();
        coverage.stopped += b.stopped_vehicle_steps();
        coverage.runs += 1;
    }
}

/// Every kind, road, guard mode and sigma form, for a full group, a partial
/// group and a single run.
fn check_all<const L: usize>() -> Coverage {
    let mut coverage = Coverage::default();
    let full: Vec<u64> = (0..L as u64).map(|r| 3 * r + 1).collect();
    // A partial last group: fewer runs than lanes, not starting at 0.
    let partial: Vec<u64> = (0..(L as u64).div_ceil(2)).map(|r| 100 + r).collect();
    for kind in VehicleKind::ALL {
        for ring in [true, false] {
            for guard in GuardMode::ALL {
                for table in [false, true] {
                    let config = config(kind, ring, guard, table);
                    check_group::<L>(&config, &full, &mut coverage);
                    if partial.len() < L {
                        check_group::<L>(&config, &partial, &mut coverage);
                    }
                }
            }
        }
    }
    // The last lane alone, in a group of one run.
    let config = config(VehicleKind::Mav, true, GuardMode::Exact, false);
    check_group::<L>(&config, &[L as u64 - 1], &mut coverage);
    coverage
}

fn assert_covered(c: &Coverage, lanes: usize) {
    assert!(c.runs > 0);
    assert!(
        c.activations > 0,
        "L={lanes}: no guard activation was compared"
    );
    assert!(c.overlaps > 0, "L={lanes}: no overlap was compared");
    assert!(
        c.wave_pairs > 0,
        "L={lanes}: no braking-front pair was compared"
    );
    assert!(c.stopped > 0, "L={lanes}: no stopped vehicle was compared");
}

#[test]
fn four_lanes_match_sim() {
    assert_covered(&check_all::<4>(), 4);
}

#[test]
fn eight_lanes_match_sim() {
    assert_covered(&check_all::<8>(), 8);
}

#[test]
fn odd_lane_counts_match_sim() {
    assert_covered(&check_all::<1>(), 1);
    assert_covered(&check_all::<3>(), 3);
}

/// A ring where the exact guard finds no anchor now and then: three
/// vehicles, close to `l_min`, with a strong noise, so that on some steps
/// every one of them is a candidate. The fallback counts are compared.
#[test]
fn exact_guard_fallbacks_match_sim() {
    let mut config = Config::ring(3.0 * 6.0, 3);
    config.params.sigma = Sigma::constant(5.0);
    let mut coverage = Coverage::default();
    let runs: Vec<u64> = (0..8).collect();
    check_group::<8>(&config, &runs, &mut coverage);
    check_group::<4>(&config, &runs[..3], &mut coverage);
    assert!(coverage.fallbacks > 0, "no fallback was compared");
}

/// The open road with its leader slowed to 6 m/s (and stopped): the
/// followers brake behind it, lane by lane as in `Sim`.
#[test]
fn a_leader_speed_set_on_the_group_matches_sim() {
    let mut coverage = Coverage::default();
    for kind in [VehicleKind::Hv, VehicleKind::Mav, VehicleKind::Fcv] {
        for guard in GuardMode::ALL {
            let config = config(kind, false, guard, false);
            check_group_led::<4>(&config, &[5, 6, 7], Some(6.0), &mut coverage);
            check_group_led::<8>(&config, &[9], Some(0.0), &mut coverage);
        }
    }
    assert!(coverage.stopped > 0, "no vehicle stopped behind the leader");
}

/// The leader speed is checked as `Sim` checks it, with the same errors.
#[test]
fn a_leader_speed_is_checked_as_in_sim() {
    let open = config(VehicleKind::Hv, false, GuardMode::Exact, false);
    let ring = config(VehicleKind::Hv, true, GuardMode::Exact, false);
    for (config, speed) in [(&open, -1.0), (&open, f64::NAN), (&ring, 3.0)] {
        let mut lanes = Lanes::<CAP, 4>::new(config, SEED, &[0]).unwrap();
        let mut sim = Sim::<CAP>::new(config, SEED, 0).unwrap();
        let (a, b) = (lanes.set_leader_speed(speed), sim.set_leader_speed(speed));
        assert!(a.is_err(), "{speed} accepted on {:?}", config.road);
        // Through the message: a NaN in the error is never equal to itself.
        assert_eq!(a.unwrap_err().to_string(), b.unwrap_err().to_string());
    }
}

#[test]
fn group_size_is_checked() {
    let config = Config::ring(1200.0, VEHICLES);
    let empty = Lanes::<CAP, 4>::new(&config, SEED, &[]);
    assert!(empty.is_err());
    let too_many = Lanes::<CAP, 4>::new(&config, SEED, &[0, 1, 2, 3, 4]);
    let message = too_many.unwrap_err().to_string();
    assert!(message.contains("runs"), "{message}");
    let mut big = Config::ring(30.0 * 100.0, 100);
    big.params.sigma = Sigma::constant(0.25);
    assert!(Lanes::<CAP, 4>::new(&big, SEED, &[0]).is_err());
    // Sigma tables up to the largest size are accepted.
    let points: Vec<(f64, f64)> = (0..MAX_SIGMA_POINTS).map(|i| (i as f64, 0.25)).collect();
    let mut table = config;
    table.params.sigma = Sigma::table(&points).unwrap();
    assert!(Lanes::<CAP, 4>::new(&table, SEED, &[0]).is_ok());
}
