//! Unit tests of the kernel: each rule of docs/model.md checked on a state built by hand.

extern crate std;

use crate::config::{Config, GroupAggregation, GuardMode, Placement, Road, Sigma, VehicleKind};
use crate::error::{ConfigError, Field, StateError};
use crate::noise::{Stream, compute_ziggurat_tables, standard_normal, stream_rng};
use crate::sim::Sim;
use crate::ziggurat_tables::{ZIG_F, ZIG_X};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::vec::Vec;

type S = Sim<64>;

/// A noiseless configuration, so a step's speeds are exactly `V(s_d)`.
fn quiet(mut config: Config<'_>) -> Config<'_> {
    config.params.sigma = Sigma::constant(0.0);
    config
}

/// Sets positions by hand and refreshes spacings and aggregates.
fn place_at(sim: &mut S, leader: f64, positions: &[f64]) {
    sim.leader_position = leader;
    sim.position.clear();
    sim.position.extend_from_slice(positions).unwrap();
    sim.observe();
}

fn expected_speed(sim: &S, desired: f64) -> f64 {
    let p = sim.params();
    p.equilibrium_speed(desired).clamp(0.0, p.free_flow_speed)
}

#[test]
fn hv_and_av_follow_their_own_spacing() {
    for kind in [VehicleKind::Hv, VehicleKind::Av] {
        let positions = [60.0, 40.0, 25.0];
        let mut config = quiet(Config::open_road(3));
        config.fleet = crate::Fleet {
            kind,
            mpr: 1.0,
            placement: Placement::Block,
        };
        let mut sim = S::new(&config, 1, 0).unwrap();
        place_at(&mut sim, 80.0, &positions);
        sim.step();
        assert_eq!(sim.speeds()[0], expected_speed(&sim, 20.0));
        assert_eq!(sim.speeds()[1], expected_speed(&sim, 20.0));
        assert_eq!(sim.speeds()[2], expected_speed(&sim, 15.0));
    }
}

#[test]
fn mav_averages_own_and_leaders_spacing() {
    let positions = [70.0, 50.0, 38.0];
    let mut config = quiet(Config::open_road(3));
    config.params.guard = GuardMode::Off;
    config.fleet.kind = VehicleKind::Mav;
    let indices = [3];
    config.fleet.placement = Placement::Explicit(&indices);
    let mut sim = S::new(&config, 1, 0).unwrap();
    assert_eq!(sim.kinds()[2], VehicleKind::Mav);
    place_at(&mut sim, 100.0, &positions);
    sim.step();
    // Follower 3 sees its own 12 m and its leader's 20 m.
    assert_eq!(sim.speeds()[2], expected_speed(&sim, (12.0 + 20.0) / 2.0));
}

#[test]
fn mav_directly_behind_the_leader_uses_its_own_spacing() {
    let mut config = quiet(Config::open_road(2));
    config.fleet.kind = VehicleKind::Mav;
    let indices = [1];
    config.fleet.placement = Placement::Explicit(&indices);
    let mut sim = S::new(&config, 1, 0).unwrap();
    place_at(&mut sim, 100.0, &[80.0, 60.0]);
    sim.step();
    assert_eq!(sim.speeds()[0], expected_speed(&sim, 20.0));
}

#[test]
fn mav_depth_three_and_depth_one() {
    let positions = [90.0, 70.0, 58.0, 50.0];
    for (depth, desired) in [(3, (8.0 + 12.0 + 20.0) / 3.0), (1, 8.0)] {
        let mut config = quiet(Config::open_road(4));
        config.fleet.kind = VehicleKind::Mav;
        config.params.anticipation_depth = depth;
        config.params.guard = GuardMode::Off;
        let indices = [4];
        config.fleet.placement = Placement::Explicit(&indices);
        let mut sim = S::new(&config, 1, 0).unwrap();
        place_at(&mut sim, 100.0, &positions);
        sim.step();
        assert_eq!(
            sim.speeds()[3],
            expected_speed(&sim, desired),
            "depth {depth}"
        );
    }
}

#[test]
fn mav_on_the_ring_wraps_to_the_last_vehicle() {
    let mut config = quiet(Config::ring(100.0, 4));
    config.fleet.kind = VehicleKind::Mav;
    let indices = [0];
    config.fleet.placement = Placement::Explicit(&indices);
    let mut sim = S::new(&config, 1, 0).unwrap();
    // Vehicle 0 follows vehicle 3 across the seam.
    place_at(&mut sim, 0.0, &[30.0, 20.0, 5.0, 0.0]);
    assert_eq!(sim.spacings(), &[70.0, 10.0, 15.0, 5.0]);
    sim.step();
    assert_eq!(sim.speeds()[0], expected_speed(&sim, (70.0 + 5.0) / 2.0));
}

#[test]
fn ring_spacing_wraps_around() {
    let config = quiet(Config::ring(1000.0, 10));
    let sim = S::new(&config, 1, 0).unwrap();
    let s = sim.spacings();
    assert_eq!(s[0], sim.positions()[9] + 1000.0 - sim.positions()[0]);
    for &spacing in s {
        assert!((spacing - 100.0).abs() < 1e-12);
    }
}

#[test]
fn partially_connected_vehicles_share_the_group_mean_or_minimum() {
    let positions = [80.0, 60.0, 45.0, 35.0];
    for (aggregation, desired) in [
        (GroupAggregation::Mean, (20.0 + 10.0) / 2.0),
        (GroupAggregation::Min, 10.0),
    ] {
        for kind in [VehicleKind::Pcv, VehicleKind::Pcav] {
            let mut config = quiet(Config::open_road(4));
            config.fleet.kind = kind;
            config.params.group_aggregation = aggregation;
            config.params.guard = GuardMode::Off;
            let indices = [1, 4];
            config.fleet.placement = Placement::Explicit(&indices);
            let mut sim = S::new(&config, 1, 0).unwrap();
            place_at(&mut sim, 100.0, &positions);
            sim.step();
            assert_eq!(sim.speeds()[0], expected_speed(&sim, desired));
            assert_eq!(sim.speeds()[3], expected_speed(&sim, desired));
            // The HVs in between keep their own spacing.
            assert_eq!(sim.speeds()[1], expected_speed(&sim, 20.0));
        }
    }
}

#[test]
fn a_partial_group_of_one_uses_its_own_spacing() {
    let mut config = quiet(Config::open_road(3));
    config.fleet.kind = VehicleKind::Pcav;
    let indices = [2];
    config.fleet.placement = Placement::Explicit(&indices);
    let mut sim = S::new(&config, 1, 0).unwrap();
    place_at(&mut sim, 100.0, &[80.0, 63.0, 40.0]);
    sim.step();
    assert_eq!(sim.speeds()[1], expected_speed(&sim, 17.0));
}

#[test]
fn fully_connected_vehicles_use_the_road_mean_spacing() {
    // Open road: s_bar = (x[0] - x[N]) / N.
    let mut config = quiet(Config::open_road(3));
    config.fleet.kind = VehicleKind::Fcav;
    config.params.guard = GuardMode::Off;
    let indices = [3];
    config.fleet.placement = Placement::Explicit(&indices);
    let mut sim = S::new(&config, 1, 0).unwrap();
    place_at(&mut sim, 100.0, &[70.0, 40.0, 34.0]);
    sim.step();
    assert_eq!(sim.speeds()[2], expected_speed(&sim, (100.0 - 34.0) / 3.0));
    // Ring: s_bar = L / N whatever the positions.
    let mut config = quiet(Config::ring(300.0, 3));
    config.fleet.kind = VehicleKind::Fcv;
    config.fleet.mpr = 1.0;
    config.params.guard = GuardMode::Off;
    let mut sim = S::new(&config, 1, 0).unwrap();
    place_at(&mut sim, 0.0, &[200.0, 150.0, 0.0]);
    sim.step();
    for &v in sim.speeds() {
        assert_eq!(v, expected_speed(&sim, 100.0));
    }
}

#[test]
fn speeds_are_clamped_to_zero_and_free_flow() {
    let config = quiet(Config::open_road(2));
    let mut sim = S::new(&config, 1, 0).unwrap();
    // 400 m of spacing asks for more than u0; 6 m asks for a negative speed.
    place_at(&mut sim, 1000.0, &[600.0, 594.0]);
    sim.step();
    assert_eq!(sim.speeds()[0], 25.0);
    assert_eq!(sim.speeds()[1], 0.0);
    assert_eq!(sim.metrics().stopped_vehicle_steps(), 1);
    assert_eq!(sim.stopped_now(), 0.5);
}

#[test]
fn noise_clamped_at_both_bounds() {
    // A huge sigma pushes speeds through both bounds; they must stay inside.
    let mut config = Config::open_road(20);
    config.params.sigma = Sigma::constant(50.0);
    config.params.guard = GuardMode::Off;
    let mut sim = S::new(&config, 3, 0).unwrap();
    for _ in 0..50 {
        sim.step();
        assert!(sim.speeds().iter().all(|&v| (0.0..=25.0).contains(&v)));
    }
    assert!(sim.speeds().iter().any(|&v| v == 0.0 || v == 25.0));
}

#[test]
fn the_guard_caps_and_counts() {
    // An FCAV close behind its leader on a long, sparse road wants s_bar
    // (large), which would drive it through its leader.
    // The conservative guard (the exact one is tested in guard_tests.rs).
    let mut config = quiet(Config::open_road(3));
    config.params.guard = GuardMode::Conservative;
    config.fleet.kind = VehicleKind::Fcav;
    let indices = [2];
    config.fleet.placement = Placement::Explicit(&indices);
    let mut sim = S::new(&config, 1, 0).unwrap();
    place_at(&mut sim, 210.0, &[200.0, 192.0, 0.0]);
    sim.step();
    // Bound: (8 - 5) / 1.5 = 2 m/s; desired from s_bar = 70 m is u0.
    assert_eq!(sim.speeds()[1], 2.0);
    assert_eq!(sim.metrics().guard_activations(), 1);
    assert!(sim.positions()[1] <= 200.0 - 5.0);
    assert_eq!(sim.metrics().overlaps(), 0);

    // The literal formulas: no cap, and the overlap is detected and counted.
    config.params.guard = GuardMode::Off;
    let mut sim = S::new(&config, 1, 0).unwrap();
    place_at(&mut sim, 210.0, &[200.0, 192.0, 0.0]);
    sim.step();
    assert_eq!(sim.speeds()[1], 25.0);
    assert_eq!(sim.metrics().guard_activations(), 0);
    assert_eq!(sim.metrics().overlaps(), 1);
    assert!(sim.metrics().min_spacing() < 0.0);
}

#[test]
fn the_guard_never_lets_a_dense_mixed_ring_overlap() {
    for kind in [VehicleKind::Mav, VehicleKind::Pcav, VehicleKind::Fcv] {
        let mut config = Config::ring(600.0, 50);
        config.fleet.kind = kind;
        config.fleet.mpr = 0.3;
        config.params.sigma = Sigma::constant(1.0);
        let mut sim = S::new(&config, 9, 0).unwrap();
        sim.run(2000);
        assert_eq!(sim.metrics().overlaps(), 0, "{kind:?}");
        assert!(sim.metrics().min_spacing() >= 5.0 - crate::OVERLAP_TOLERANCE);
    }
}

#[test]
fn the_leader_drives_at_its_set_speed_and_ring_refuses_one() {
    let config = quiet(Config::open_road(2));
    let mut sim = S::new(&config, 1, 0).unwrap();
    assert_eq!(sim.leader_speed(), expected_speed(&sim, 22.0));
    let x0 = sim.leader_position();
    sim.set_leader_speed(4.0).unwrap();
    sim.step();
    assert_eq!(sim.leader_position(), x0 + 1.5 * 4.0);
    assert!(matches!(
        sim.set_leader_speed(-1.0),
        Err(ConfigError::OutOfBounds {
            field: Field::LeaderSpeed,
            ..
        })
    ));
    assert!(sim.set_leader_speed(f64::NAN).is_err());
    assert!(sim.set_leader_speed(f64::INFINITY).is_err());
    assert!(sim.set_leader_speed(1.797e308).is_err());
    assert!(sim.set_leader_speed(crate::MAX_SPEED).is_ok());
    let mut ring = S::new(&Config::ring(1000.0, 10), 1, 0).unwrap();
    assert_eq!(
        ring.set_leader_speed(3.0),
        Err(ConfigError::OpenRoadOnly {
            field: Field::LeaderSpeed
        })
    );
}

#[test]
fn initial_state_is_uniform_at_equilibrium() {
    let sim = S::new(&Config::open_road(10), 1, 0).unwrap();
    let v0 = (22.0 - 7.5) / 1.5;
    assert!(sim.speeds().iter().all(|&v| v == v0));
    assert!(sim.spacings().iter().all(|&s| s == 22.0));
    assert_eq!(sim.leader_speed(), v0);
    assert!((v0 - 9.667).abs() < 1e-3);
}

#[test]
fn time_is_steps_times_tau() {
    let mut sim = S::new(&Config::ring(1000.0, 10), 1, 0).unwrap();
    sim.run(7);
    assert_eq!(sim.steps(), 7);
    assert_eq!(sim.time(), 7.0 * 1.5);
}

#[test]
#[rustfmt::skip]
fn validation_names_each_bad_field() {
    let base = Config::open_road(10);
    let ring = Config::ring(1000.0, 10);
    let cases: Vec<(Config<'_>, Field)> = std::vec![
        ({ let mut c = base; c.vehicles = 0; c }, Field::Vehicles),
        ({ let mut c = base; c.vehicles = 65; c }, Field::Vehicles),
        ({ let mut c = base; c.params.free_flow_speed = f64::NAN; c }, Field::FreeFlowSpeed),
        ({ let mut c = base; c.params.free_flow_speed = 0.0; c }, Field::FreeFlowSpeed),
        ({ let mut c = base; c.params.jam_spacing = -1.0; c }, Field::JamSpacing),
        ({ let mut c = base; c.params.time_gap = f64::INFINITY; c }, Field::TimeGap),
        ({ let mut c = base; c.params.time_gap = 0.0; c }, Field::TimeGap),
        ({ let mut c = base; c.params.sigma = Sigma::constant(-0.1); c }, Field::Sigma),
        ({ let mut c = base; c.params.sigma = Sigma::constant(f64::NAN); c }, Field::Sigma),
        ({ let mut c = base; c.params.min_spacing = 0.0; c }, Field::MinSpacing),
        ({ let mut c = base; c.params.free_flow_speed = 1001.0; c }, Field::FreeFlowSpeed),
        ({ let mut c = base; c.params.jam_spacing = 2e9; c }, Field::JamSpacing),
        ({ let mut c = base; c.params.time_gap = 1e308; c }, Field::TimeGap),
        ({ let mut c = base; c.params.time_gap = 2e12; c }, Field::TimeGap),
        ({ let mut c = base; c.params.time_gap = 1e-4; c }, Field::TimeGap),
        ({ let mut c = base; c.params.sigma = crate::Sigma::constant(1e308); c }, Field::Sigma),
        ({ let mut c = base; c.params.min_spacing = f64::INFINITY; c }, Field::MinSpacing),
        ({ let mut c = base; c.road = Road::Open { initial_spacing: 1e308 }; c }, Field::InitialSpacing),
        ({ let mut c = base; c.road = Road::Open { initial_spacing: 1.000001e8 }; c }, Field::InitialSpacing),
        ({ let mut c = ring; c.road = Road::Ring { length: 2e9 }; c }, Field::RingLength),
        ({ let mut c = ring; c.road = Road::Ring { length: f64::INFINITY }; c }, Field::RingLength),
        ({ let mut c = base; c.params.anticipation_depth = 0; c }, Field::AnticipationDepth),
        ({ let mut c = base; c.params.anticipation_depth = 17; c }, Field::AnticipationDepth),
        ({ let mut c = ring; c.params.anticipation_depth = 11; c }, Field::AnticipationDepth),
        ({ let mut c = base; c.road = Road::Open { initial_spacing: 4.0 }; c }, Field::InitialSpacing),
        ({ let mut c = base; c.road = Road::Open { initial_spacing: f64::NAN }; c }, Field::InitialSpacing),
        ({ let mut c = ring; c.road = Road::Ring { length: -5.0 }; c }, Field::RingLength),
        ({ let mut c = ring; c.road = Road::Ring { length: 49.0 }; c }, Field::RingLength),
        ({ let mut c = base; c.fleet.mpr = 1.5; c }, Field::Mpr),
        ({ let mut c = base; c.fleet.mpr = -0.01; c }, Field::Mpr),
        ({ let mut c = base; c.fleet.mpr = f64::NAN; c }, Field::Mpr),
        ({ let mut c = base; c.fleet.placement = Placement::Explicit(&[0]); c }, Field::Positions),
        ({ let mut c = base; c.fleet.placement = Placement::Explicit(&[11]); c }, Field::Positions),
        ({ let mut c = ring; c.fleet.placement = Placement::Explicit(&[10]); c }, Field::Positions),
        ({ let mut c = base; c.fleet.placement = Placement::Explicit(&[3, 5, 3]); c }, Field::Positions),
    ];
    for (config, field) in cases {
        let err = S::new(&config, 1, 0).unwrap_err();
        assert_eq!(err.field(), field, "{err}");
        let text = std::format!("{err}");
        assert!(text.contains(field.name()), "{text}");
        assert!(text.contains("allowed"), "{text}");
    }
    // The edges that are allowed.
    let mut c = ring;
    c.fleet.placement = Placement::Explicit(&[0, 9]);
    c.params.anticipation_depth = 10;
    assert!(S::new(&c, 1, 0).is_ok());
    let mut c = Config::ring(50.0, 10);
    c.fleet.mpr = 1.0;
    assert!(S::new(&c, 1, 0).is_ok());
    assert!(S::new(&Config::open_road(64), 1, 0).is_ok());
    let mut c = Config::open_road(10);
    c.road = Road::Open { initial_spacing: 1e8 };
    c.params.time_gap = crate::MAX_TIME_GAP;
    c.params.free_flow_speed = crate::MAX_SPEED;
    c.params.sigma = crate::Sigma::constant(crate::MAX_SPEED);
    assert!(S::new(&c, 1, 0).is_ok());
    c.params.time_gap = crate::MIN_TIME_GAP;
    assert!(S::new(&c, 1, 0).is_ok());
}

#[test]
fn error_messages_read_well() {
    let mut c = Config::open_road(10);
    c.fleet.mpr = 1.5;
    let text = std::format!("{}", S::new(&c, 1, 0).unwrap_err());
    assert_eq!(text, "mpr = 1.5 is invalid: allowed is 0 to 1");
    let c = Config::open_road(100);
    let text = std::format!("{}", S::new(&c, 1, 0).unwrap_err());
    assert_eq!(text, "vehicles = 100 is invalid: allowed is 1 to 64");
    // The issue's case: 5 vehicles 1e308 m apart would put positions at inf.
    let mut c = Config::open_road(5);
    c.road = Road::Open {
        initial_spacing: 1e308,
    };
    let text = std::format!("{}", S::new(&c, 1, 0).unwrap_err());
    assert_eq!(
        text,
        "initial_spacing = 1e308 is invalid: allowed is 5 to 2e8 \
         (min_spacing to MAX_EXTENT / vehicles)"
    );
    let mut c = Config::open_road(5);
    c.params.time_gap = 0.0;
    let text = std::format!("{}", S::new(&c, 1, 0).unwrap_err());
    assert_eq!(text, "time_gap = 0 is invalid: allowed is 0.001 to 10");
    c.params.time_gap = 1.5;
    c.params.jam_spacing = f64::NAN;
    let text = std::format!("{}", S::new(&c, 1, 0).unwrap_err());
    assert_eq!(
        text,
        "jam_spacing = NaN is invalid: allowed is > 0 and <= 1e9"
    );
}

#[test]
fn short_floats_in_messages() {
    use crate::error::Short;
    let cases = [
        (0.0, "0"),
        (1.5, "1.5"),
        (1e308, "1e308"),
        (5e-324, "5e-324"),
        (-1.797e308, "-1.797e308"),
        (0.1 + 0.2, "0.30000000000000004"),
        (123456789012345.6, "123456789012345.6"),
        (1e15, "1e15"),
        (1e9, "1e9"),
        (1000.0, "1000"),
        (25.0, "25"),
        (0.0001, "0.0001"),
        (0.00009, "9e-5"),
        (9.667, "9.667"),
        (f64::NEG_INFINITY, "-inf"),
    ];
    for (value, text) in cases {
        let shown = std::format!("{}", Short(value));
        assert_eq!(shown, text);
        assert!(shown.len() <= 24, "{shown}");
    }
}

#[test]
fn placements_put_the_right_count_where_asked() {
    let count = |sim: &S, kind| sim.kinds().iter().filter(|&&k| k == kind).count();
    let mut c = Config::open_road(50);
    c.fleet.kind = VehicleKind::Av;
    c.fleet.mpr = 0.1;
    c.fleet.placement = Placement::Even;
    let sim = S::new(&c, 1, 0).unwrap();
    let slots: Vec<usize> = (0..50)
        .filter(|&i| sim.kinds()[i] == VehicleKind::Av)
        .collect();
    assert_eq!(slots, [5, 15, 25, 35, 45]);
    c.fleet.placement = Placement::Block;
    let sim = S::new(&c, 1, 0).unwrap();
    let slots: Vec<usize> = (0..50)
        .filter(|&i| sim.kinds()[i] == VehicleKind::Av)
        .collect();
    assert_eq!(slots, [22, 23, 24, 25, 26]);
    c.fleet.placement = Placement::Random;
    let a = S::new(&c, 1, 0).unwrap();
    let b = S::new(&c, 1, 1).unwrap();
    assert_eq!(count(&a, VehicleKind::Av), 5);
    assert_eq!(count(&b, VehicleKind::Av), 5);
    assert_ne!(a.kinds(), b.kinds(), "runs redraw the placement");
    // round(p N), half away from zero, on exact half-way products (0.125 is
    // a binary fraction, so p N is exactly 2.5 and 4.5): half away from zero
    // gives 3 and 5, where round-half-to-even would give 2 and 4.
    c.fleet.mpr = 0.125;
    for (vehicles, expected) in [(20, 3), (36, 5)] {
        c.vehicles = vehicles;
        assert_eq!(c.fleet.mpr * vehicles as f64, expected as f64 - 0.5);
        assert_eq!(count(&S::new(&c, 1, 0).unwrap(), VehicleKind::Av), expected);
    }
}

#[test]
fn random_placement_is_uniform_over_slots() {
    // 4000 runs of 1 in 8: each slot is chosen 500 times in expectation, with
    // standard deviation sqrt(4000 * 1/8 * 7/8) = 20.9; allow 5 of those.
    let mut c = Config::ring(1000.0, 8);
    c.fleet.kind = VehicleKind::Av;
    c.fleet.mpr = 0.125;
    let mut hits = [0u32; 8];
    for run in 0..4000 {
        let sim = S::new(&c, 5, run).unwrap();
        for (i, &k) in sim.kinds().iter().enumerate() {
            hits[i] += u32::from(k == VehicleKind::Av);
        }
    }
    for h in hits {
        assert!((f64::from(h) - 500.0).abs() < 5.0 * 20.9, "{hits:?}");
    }
}

#[test]
fn common_random_numbers_across_kinds() {
    // Same seed and run, different kinds: every run consumes the same noise.
    let mut configs = Vec::new();
    for kind in VehicleKind::ALL {
        let mut c = Config::ring(1500.0, 60);
        c.fleet.kind = kind;
        c.fleet.mpr = 0.2;
        configs.push(c);
    }
    let mut sims: Vec<S> = configs.iter().map(|c| S::new(c, 11, 3).unwrap()).collect();
    for _ in 0..300 {
        for sim in &mut sims {
            sim.step();
        }
        for sim in &sims[1..] {
            assert_eq!(sim.noise, sims[0].noise);
        }
    }
    let mut reference = stream_rng(11, 3, Stream::Noise);
    for _ in 0..300 * 60 {
        standard_normal(&mut reference);
    }
    assert_eq!(sims[0].noise, reference, "one normal per vehicle per step");
}

#[test]
fn noise_and_placement_streams_differ() {
    let mut a = stream_rng(1, 0, Stream::Noise);
    let mut b = stream_rng(1, 0, Stream::Placement);
    let mut c = stream_rng(1, 1, Stream::Noise);
    let mut d = stream_rng(2, 0, Stream::Noise);
    let first = [a.next_u64(), b.next_u64(), c.next_u64(), d.next_u64()];
    for i in 0..4 {
        for j in 0..i {
            assert_ne!(first[i], first[j]);
        }
    }
}

/// A stepped simulation of each road, with a partial group (so the group
/// spacing is live) and the metric window open, and one before its window.
fn saved_states() -> Vec<S> {
    let mut ring = Config::ring(1200.0, 40);
    ring.fleet.kind = VehicleKind::Pcv;
    ring.fleet.mpr = 0.2;
    ring.params.group_aggregation = GroupAggregation::Min;
    ring.warmup_steps = 5;
    let mut open = Config::open_road(12);
    open.fleet.kind = VehicleKind::Mav;
    open.fleet.mpr = 0.25;
    open.params.sigma = crate::Sigma::constant(2.0);
    open.warmup_steps = 30;
    // Stop-and-go on an HV ring: braking fronts and wave pairs, in
    // conservative mode with a sigma table.
    let mut waves = Config::ring(1000.0, 40);
    waves.params.guard = crate::GuardMode::Conservative;
    waves.params.sigma = crate::Sigma::table(&[(0.0, 0.5), (10.0, 1.0), (25.0, 0.75)]).unwrap();
    let mut off = Config::ring(400.0, 30);
    off.fleet.kind = VehicleKind::Fcv;
    off.fleet.mpr = 0.5;
    off.params.guard = crate::GuardMode::Off;
    let mut states = Vec::new();
    for (config, steps) in [
        (ring, 50),
        (open, 40),
        (open, 10),
        (waves, 1500),
        (off, 200),
    ] {
        let mut sim = S::new(&config, 77, 2).unwrap();
        sim.run(steps);
        states.push(sim);
    }
    states
}

#[test]
fn the_saved_states_cover_every_field() {
    let states = saved_states();
    let waves = &states[3].metrics;
    assert!(waves.wave_pairs > 0 && waves.front_armed.iter().any(|&a| !a));
    assert!(waves.front.iter().any(|&f| f != crate::wave::NO_FRONT));
    assert!(states[3].params.sigma.constant_value().is_none());
    assert!(states[4].metrics.overlaps > 0);
    assert!(states.iter().any(|s| s.metrics.guard_activations > 0));
    assert!(states.iter().any(|s| s.metrics.stopped_vehicle_steps > 0));
    assert!(states.iter().any(|s| s.group_size > 0));
    assert!(states.iter().any(|s| s.metrics.window_count == 0));
}

fn encoded(sim: &S) -> Vec<u8> {
    let mut buf = std::vec![0u8; sim.encoded_len()];
    assert_eq!(sim.encode(&mut buf), Ok(buf.len()));
    buf
}

/// Recomputes the CRC-32 of crafted bytes, so that only the semantic
/// checks stand between them and a decoded simulation.
fn reseal(bytes: &mut [u8]) {
    let end = bytes.len() - 4;
    let crc = crate::state::crc32(&bytes[..end]);
    bytes[end..].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn crc32_is_the_ieee_crc() {
    use crate::state::crc32;
    // The standard check value of CRC-32/ISO-HDLC, and two known strings.
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    assert_eq!(crc32(b""), 0);
    assert_eq!(
        crc32(b"The quick brown fox jumps over the lazy dog"),
        0x414F_A339
    );
    // The table-driven form against the bit-at-a-time definition.
    fn bitwise(bytes: &[u8]) -> u32 {
        let mut c = !0u32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 == 1 {
                    (c >> 1) ^ 0xEDB8_8320
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let data: Vec<u8> = (0..4096).map(|_| rng.next_u64() as u8).collect();
    for len in [1, 2, 3, 7, 64, 255, 1000, 4096] {
        assert_eq!(crc32(&data[..len]), bitwise(&data[..len]), "{len}");
    }
}

#[test]
fn state_round_trips_bit_for_bit() {
    for sim in saved_states() {
        let bytes = encoded(&sim);
        let mut restored = S::decode(&bytes).unwrap();
        assert_eq!(restored, sim);
        assert_eq!(encoded(&restored), bytes);
        let mut sim = sim;
        sim.run(100);
        restored.run(100);
        assert_eq!(restored, sim);
        for (a, b) in sim.positions().iter().zip(restored.positions()) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
    }
    // Fresh simulations, before and at the start of the window, also decode.
    for warmup in [0, 3] {
        let mut c = Config::open_road(5);
        c.warmup_steps = warmup;
        let mut sim = S::new(&c, 1, 0).unwrap();
        for _ in 0..5 {
            assert_eq!(S::decode(&encoded(&sim)).unwrap(), sim);
            sim.step();
        }
    }
}

#[test]
fn every_bit_flip_and_truncation_is_refused() {
    for sim in saved_states() {
        let good = encoded(&sim);
        let len = good.len();
        assert_eq!(
            sim.encode(&mut [0u8; 10]),
            Err(StateError::BadLength {
                expected: len,
                found: 10
            })
        );
        for cut in 0..len {
            assert!(S::decode(&good[..cut]).is_err(), "cut at {cut}");
        }
        let mut longer = good.clone();
        longer.push(0);
        assert!(S::decode(&longer).is_err());
        for bit in 0..8 * len {
            let mut flipped = good.clone();
            flipped[bit / 8] ^= 1 << (bit % 8);
            let err = S::decode(&flipped).unwrap_err();
            // Past the frame (magic, version, count) only the CRC can tell.
            if bit / 8 >= 16 {
                assert!(
                    matches!(err, StateError::Checksum { .. }),
                    "bit {bit}: {err}"
                );
            }
        }
    }
}

#[test]
fn the_frame_is_checked() {
    let good = encoded(&saved_states()[1]);
    let mut bad = good.clone();
    bad[0] ^= 1;
    assert_eq!(S::decode(&bad), Err(StateError::BadMagic));
    let mut bad = good.clone();
    bad[8] = 1; // the unchecked version 1 is no longer read
    assert_eq!(
        S::decode(&bad),
        Err(StateError::UnsupportedVersion { found: 1 })
    );
    let mut bad = good.clone();
    bad[12..16].copy_from_slice(&1000u32.to_le_bytes());
    assert!(matches!(
        S::decode(&bad),
        Err(StateError::CapacityExceeded { .. })
    ));
    let mut bad = good.clone();
    bad[12..16].copy_from_slice(&11u32.to_le_bytes());
    assert!(matches!(S::decode(&bad), Err(StateError::BadLength { .. })));
    let text = std::format!("{}", S::decode(&good[..20]).unwrap_err());
    assert!(text.contains("20 bytes"), "{text}");
}

/// Crafted states with a valid CRC: each breaks one rule a reachable state
/// keeps, and is refused naming its field.
#[test]
fn crafted_states_are_refused_naming_the_field() {
    type Craft = fn(&mut S);
    #[rustfmt::skip]
    let cases: [(Craft, &str); 40] = [
        (|s| s.steps = crate::MAX_STEPS + 1, "steps"),
        (|s| s.steps = u64::MAX, "steps"),
        (|s| s.metrics.vehicle_steps = u64::MAX - 3, "vehicle_steps"),
        (|s| s.metrics.vehicle_steps += 1, "vehicle_steps"),
        (|s| s.metrics.guard_activations = u64::MAX, "guard_activations"),
        (|s| s.metrics.stopped_vehicle_steps = u64::MAX - 1, "stopped_vehicle_steps"),
        (|s| s.metrics.overlaps = u64::MAX, "overlaps"),
        (|s| s.metrics.window_count += 1, "window_count"),
        (|s| s.metrics.window_count = u64::MAX, "window_count"),
        (|s| s.warmup_steps = s.steps + u64::from(s.metrics.window_count > 0), "window_count"),
        (|s| s.metrics.min_spacing = f64::NAN, "min_spacing_seen"),
        (|s| s.metrics.min_spacing = 1e9, "min_spacing_seen"),
        (|s| s.speed[3] = f64::NAN, "speed"),
        (|s| s.speed[3] = -1.0, "speed"),
        (|s| s.speed[3] = 25.5, "speed"),
        (|s| s.position[0] = f64::INFINITY, "position"),
        (|s| s.position[4] = -1.0, "position"),
        (|s| s.position[4] = 1e300, "position"),
        (|s| s.position[4] += 1.0, "spacing"),
        (|s| s.spacing[2] += 1e-9, "spacing"),
        (|s| s.leader_position = f64::NAN, "leader_position"),
        (|s| s.leader_speed = -1.0, "leader_speed"),
        (|s| s.leader_speed = f64::INFINITY, "leader_speed"),
        (|s| s.mean_spacing += 1.0, "mean_spacing"),
        (|s| s.group_spacing = 0.5, "group_spacing"),
        (|s| s.metrics.speed_mean[1] = f64::NAN, "speed_mean/speed_m2"),
        (|s| s.metrics.speed_m2[1] = -1.0, "speed_mean/speed_m2"),
        (|s| s.params.free_flow_speed = -1.0, "free_flow_speed"),
        (|s| s.params.time_gap = 1e308, "time_gap"),
        (|s| s.warmup_steps = u64::MAX, "warmup_steps"),
        (|s| s.metrics.guard_fallbacks = u64::MAX, "guard_fallbacks"),
        (|s| s.metrics.wave_pairs = u64::MAX, "wave_pairs"),
        (|s| s.metrics.wave_dt = f64::NAN, "wave_dx/wave_dt"),
        (|s| s.metrics.front[2].time = f64::INFINITY, "front_time/front_position"),
        (|s| s.metrics.front[2].position = -1.0, "front_time/front_position"),
        (|s| s.metrics.guard_fallbacks = s.steps + 1, "guard_fallbacks"),
        (|s| { s.metrics.wave_pairs = 1; s.metrics.wave_dx = f64::INFINITY; s.metrics.wave_dt = 1.0 }, "wave_dx/wave_dt"),
        (|s| s.params.sigma = crate::Sigma::table(&[(5.0, 1.0), (1.0, 1.0)]).unwrap(), "sigma"),
        (|s| s.params.sigma = crate::Sigma::constant(1e308), "sigma"),
        (|s| s.params.sigma = crate::Sigma::table(&[(f64::NAN, 0.25)]).unwrap(), "sigma"),
    ];
    for sim in saved_states() {
        assert!(S::decode(&encoded(&sim)).is_ok());
        for (i, (craft, field)) in cases.iter().enumerate() {
            let mut bad = sim.clone();
            craft(&mut bad);
            let err = S::decode(&encoded(&bad)).unwrap_err();
            assert_eq!(err.field(), Some(*field), "case {i}: {err}");
            let text = std::format!("{err}");
            assert!(text.contains(field) && text.contains("allowed"), "{text}");
        }
    }
    // Before the window the accumulators are exactly zero.
    let mut sim = saved_states().remove(2);
    assert_eq!(sim.metrics.window_count, 0);
    sim.metrics.speed_mean[0] = 1.0;
    assert_eq!(
        S::decode(&encoded(&sim)).unwrap_err().field(),
        Some("speed_mean/speed_m2")
    );
}

/// Tags and codes that no value in memory can hold, crafted as bytes.
#[test]
fn crafted_codes_are_refused_naming_the_field() {
    let good = encoded(&saved_states()[1]);
    let len = good.len();
    // Offsets from the layout in the state module's docs.
    // params: 3 f64, the sigma table (count u8 and 16 points of 16 bytes),
    // guard u8, min_spacing f64, depth u32, aggregation u8.
    let guard = 8 + 4 + 4 + 24 + 1 + 16 * 16;
    let depth = guard + 1 + 8;
    let road = depth + 4 + 1;
    let noise = road + 9 + 16 + 32;
    let last_kind = len - 4 - 58;
    let cases: [(usize, &[u8], &str); 9] = [
        (guard, &[3], "guard"),
        (guard - 257, &[0], "sigma"),
        (guard - 257, &[17], "sigma"),
        (depth + 4, &[2], "group_aggregation"),
        (road, &[2], "road"),
        (last_kind, &[7], "vehicle_kind"),
        (last_kind, &[0xff], "vehicle_kind"),
        (last_kind + 41, &[2], "front_armed"),
        (noise, &[0; 32], "noise_state"),
    ];
    for (at, bytes, field) in cases {
        let mut bad = good.clone();
        bad[at..at + bytes.len()].copy_from_slice(bytes);
        reseal(&mut bad);
        let err = S::decode(&bad).unwrap_err();
        assert_eq!(err.field(), Some(field), "{err}");
    }
    // The anticipation depth is a parameter: on the ring at most N.
    let ring = encoded(&saved_states()[0]);
    let mut bad = ring.clone();
    bad[depth..depth + 4].copy_from_slice(&41u32.to_le_bytes());
    reseal(&mut bad);
    assert_eq!(
        S::decode(&bad).unwrap_err().field(),
        Some("anticipation_depth")
    );
}

/// A state at the edge of what decode accepts (MAX_STEPS steps taken,
/// positions near their bound, counters as high as time allows) steps on
/// without overflow and stays finite.
#[test]
fn a_state_at_the_step_bound_steps_on() {
    let mut config = Config::open_road(8);
    config.params.free_flow_speed = crate::MAX_SPEED;
    config.params.time_gap = crate::MAX_TIME_GAP;
    config.params.sigma = crate::Sigma::constant(crate::MAX_SPEED);
    config.params.guard = crate::GuardMode::Off;
    config.road = Road::Open {
        initial_spacing: crate::MAX_EXTENT / 8.0,
    };
    let mut sim = S::new(&config, 5, 0).unwrap();
    sim.run(3);
    let n = sim.vehicles() as u64;
    let shift = 0.999 * crate::MAX_STEPS as f64 * crate::MAX_SPEED * crate::MAX_TIME_GAP;
    for x in sim.position.iter_mut() {
        *x += shift;
    }
    sim.leader_position += shift;
    sim.steps = crate::MAX_STEPS;
    let m = &mut sim.metrics;
    m.vehicle_steps = crate::MAX_STEPS * n;
    m.guard_activations = m.vehicle_steps;
    m.stopped_vehicle_steps = m.vehicle_steps;
    m.overlaps = m.vehicle_steps + n;
    m.window_count = crate::MAX_STEPS + 1;
    sim.refresh();
    let mut restored = S::decode(&encoded(&sim)).unwrap();
    for _ in 0..1000 {
        restored.step();
    }
    assert!(
        restored
            .positions()
            .iter()
            .all(|x| x.is_finite() && *x > shift)
    );
    assert!(restored.metrics().speed_std(0).is_finite());
    assert_eq!(
        restored.metrics().vehicle_steps(),
        (crate::MAX_STEPS + 1000) * n
    );
}

#[test]
fn ziggurat_tables_match_their_generator() {
    let (x, f) = compute_ziggurat_tables();
    for i in 0..257 {
        assert_eq!(x[i].to_bits(), ZIG_X[i].to_bits(), "X[{i}]");
        assert_eq!(f[i].to_bits(), ZIG_F[i].to_bits(), "F[{i}]");
    }
    // Layers have equal area V. The recursion runs through 255 layers from
    // a V given to 12 significant digits, so the top layer (closed at the
    // mode by X[256] = 0) is off by about that precision, 1e-9 relative.
    for i in 1..256 {
        let area = ZIG_X[i] * (ZIG_F[i + 1] - ZIG_F[i]);
        let relative = (area - crate::noise::ZIG_V).abs() / crate::noise::ZIG_V;
        let allowed = if i == 255 { 2e-9 } else { 1e-12 };
        assert!(relative < allowed, "layer {i}: {area}");
    }
}

/// The reference xoshiro256++ of Blackman and Vigna (xoshiro256plusplus.c),
/// transcribed literally, to check the crate we use against it.
struct Reference([u64; 4]);

impl Reference {
    fn next(&mut self) -> u64 {
        let s = &mut self.0;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }
}

#[test]
fn xoshiro256plusplus_matches_the_reference() {
    let mut seed = [0u8; 32];
    for (i, word) in [1u64, 2, 3, 4].iter().enumerate() {
        seed[8 * i..8 * i + 8].copy_from_slice(&word.to_le_bytes());
    }
    let mut rng = Xoshiro256PlusPlus::from_seed(seed);
    // The first outputs of the C reference for state {1, 2, 3, 4}.
    let expected = [41943041u64, 58720359, 3588806011781223, 3591011842654386];
    for e in expected {
        assert_eq!(rng.next_u64(), e);
    }
    let mut reference = Reference([1, 2, 3, 4]);
    let mut rng = Xoshiro256PlusPlus::from_seed(seed);
    for _ in 0..100_000 {
        assert_eq!(rng.next_u64(), reference.next());
    }
}

#[test]
fn reset_equals_new_and_leaves_self_alone_on_error() {
    let mut a = Config::ring(900.0, 30);
    a.fleet.kind = VehicleKind::Pcv;
    a.fleet.mpr = 0.3;
    let mut b = Config::open_road(20);
    b.fleet.kind = VehicleKind::Mav;
    b.fleet.mpr = 0.2;
    let mut sim = S::new(&a, 4, 1).unwrap();
    sim.run(40);
    sim.reset(&b, 8, 2).unwrap();
    let fresh = S::new(&b, 8, 2).unwrap();
    assert_eq!(sim, fresh);
    sim.run(60);
    let mut fresh = fresh;
    fresh.run(60);
    assert_eq!(sim, fresh);
    let before = sim.clone();
    let mut bad = b;
    bad.params.sigma = Sigma::constant(-1.0);
    assert!(sim.reset(&bad, 8, 2).is_err());
    assert_eq!(sim, before);
}

#[test]
fn whole_steps_counts_whole_multiples_only() {
    use crate::time::{STEP_TOLERANCE, whole_steps};
    assert_eq!(whole_steps(1.5, 1.5), Some(1));
    assert_eq!(whole_steps(600.0, 1.5), Some(400));
    assert_eq!(whole_steps(100.5, 1.5), Some(67));
    assert_eq!(whole_steps(4.5 + 1e-12, 1.5), Some(3));
    // Decimal durations of many steps of a decimal tau still count.
    assert_eq!(whole_steps(1e6, 0.1), Some(10_000_000));
    assert_eq!(whole_steps(0.3, 0.1), Some(3));
    // Within the tolerance of one step, and just beyond it.
    assert_eq!(
        whole_steps(1.5 * (1.0 + 0.5 * STEP_TOLERANCE), 1.5),
        Some(1)
    );
    assert_eq!(whole_steps(1.5 * (1.0 + 3.0 * STEP_TOLERANCE), 1.5), None);
    assert_eq!(whole_steps(100.0, 1.5), None);
    assert_eq!(whole_steps(1.0, 1.5), None);
    // A run has at least one step: no tolerance scaled by a huge tau, or by
    // the duration, can make a short duration count as zero steps.
    assert_eq!(whole_steps(0.0, 1.5), None);
    assert_eq!(whole_steps(1e-10, 1.5), None);
    assert_eq!(whole_steps(15.0, 1e308), None);
    assert_eq!(whole_steps(1200.0, 2e12), None);
    assert_eq!(whole_steps(-1.5, 1.5), None);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert_eq!(whole_steps(bad, 1.5), None);
        assert_eq!(whole_steps(1.5, bad), None);
    }
    assert_eq!(whole_steps(1.5, 0.0), None);
    assert_eq!(whole_steps(1.5, -1.5), None);
    assert_eq!(whole_steps(1e300, 1e-10), None, "beyond 2^53 steps");
}

/// Property: a configuration `validate` accepts never produces a non-finite
/// state, and its positions stay within the bound documented on
/// [`crate::MAX_STEPS`]. Each field is drawn from its extreme values (zero,
/// subnormal, the bounds and just beyond, huge, infinite, NaN) and ordinary
/// ones, for 6000 configurations of every road, kind and size.
#[test]
fn every_accepted_config_stays_finite() {
    const NAN: f64 = f64::NAN;
    const INF: f64 = f64::INFINITY;
    // Each field: values within its own bounds, then values beyond them.
    let speeds: (&[f64], &[f64]) = (
        &[5e-324, 1e-3, 25.0, 999.9, 1000.0],
        &[0.0, 1000.1, 1e308, INF, NAN, -1.0],
    );
    let lengths: (&[f64], &[f64]) = (
        &[5e-324, 1e-3, 5.0, 7.5, 22.0, 1e3, 1.25e8, 2e8, 1e9],
        &[1.1e9, 1e308, INF, NAN, -5.0, 0.0],
    );
    let gaps: (&[f64], &[f64]) = (
        &[1e-3, 0.1, 1.5, 10.0],
        &[0.0, 9.99e-4, 10.01, 2e12, 1e308, INF, NAN],
    );
    let sigmas: (&[f64], &[f64]) = (
        &[-0.0, 0.0, 5e-324, 0.25, 50.0, 1000.0],
        &[1000.1, 1e308, INF, NAN, -0.1],
    );
    let table_speeds: (&[f64], &[f64]) = (
        &[
            -1e308, 0.0, 5e-324, 1e-310, 1e-3, 5.0, 12.5, 25.0, 1000.0, 1e308,
        ],
        &[INF, NAN],
    );
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5EED);
    // One field in eight takes a value beyond its bounds.
    let mut pick = |(inside, beyond): (&[f64], &[f64])| {
        let r = rng.next_u64();
        let values = if r % 8 == 0 { beyond } else { inside };
        values[((r >> 8) % values.len() as u64) as usize]
    };
    let (mut accepted, mut refused) = (0u32, 0u32);
    for case in 0..6000u64 {
        let vehicles = [1, 2, 5, 8][(case % 4) as usize];
        let mut config = if case % 2 == 0 {
            Config::open_road(vehicles)
        } else {
            Config::ring(0.0, vehicles)
        };
        config.road = match config.road {
            Road::Open { .. } => Road::Open {
                initial_spacing: pick(lengths),
            },
            Road::Ring { .. } => Road::Ring {
                length: pick(lengths),
            },
        };
        let p = &mut config.params;
        p.free_flow_speed = pick(speeds);
        p.jam_spacing = pick(lengths);
        p.time_gap = pick(gaps);
        p.sigma = if case % 4 == 3 {
            // A table of 2 to 4 points, speeds in increasing order (some
            // subnormally close, or equal: refused).
            let count = 2 + (case as usize / 4) % 3;
            let mut points = [(0.0, 0.0); 4];
            for point in points.iter_mut().take(count) {
                *point = (pick(table_speeds), pick(sigmas));
            }
            points[..count].sort_by(|a, b| a.0.total_cmp(&b.0));
            crate::Sigma::table(&points[..count]).unwrap()
        } else {
            crate::Sigma::constant(pick(sigmas))
        };
        p.min_spacing = pick(lengths);
        p.guard = crate::GuardMode::ALL[(case % 3) as usize];
        p.anticipation_depth = 1 + (case as usize / 4) % vehicles.min(3);
        p.group_aggregation = if case % 5 == 0 {
            GroupAggregation::Min
        } else {
            GroupAggregation::Mean
        };
        config.fleet.kind = VehicleKind::ALL[(case / 2 % 7) as usize];
        config.fleet.mpr = [0.0, 0.5, 1.0][(case / 14 % 3) as usize];
        config.warmup_steps = case % 7;
        let Ok(mut sim) = Sim::<8>::new(&config, case, 0) else {
            refused += 1;
            continue;
        };
        accepted += 1;
        let p = *sim.params();
        let open = matches!(sim.road(), Road::Open { .. });
        for step in 1..=150u64 {
            if open && step % 50 == 0 {
                sim.set_leader_speed(pick((&[0.0, 1e-3, crate::MAX_SPEED], &[0.0])))
                    .unwrap();
            }
            sim.step();
            // Positions only move forward, at most MAX_SPEED * tau a step,
            // from within MAX_EXTENT (rounding allowed for, 1e-9 relative).
            let bound =
                (crate::MAX_EXTENT + step as f64 * crate::MAX_SPEED * p.time_gap) * (1.0 + 1e-9);
            let leader = sim.leader_position();
            let mut values = sim.positions().iter().chain([&leader]);
            assert!(
                values.all(|&x| (0.0..=bound).contains(&x)),
                "case {case} step {step}: {config:?} {:?}",
                sim.positions()
            );
            assert!(
                sim.speeds()
                    .iter()
                    .all(|&v| (0.0..=p.free_flow_speed).contains(&v)),
                "case {case}: {config:?}"
            );
            let m = sim.metrics();
            let finite = sim.spacings().iter().all(|s| s.is_finite())
                && m.speed_mean
                    .iter()
                    .chain(&m.speed_m2)
                    .all(|s| s.is_finite())
                && sim.group_spacing.is_finite()
                && sim.mean_spacing.is_finite()
                && m.min_spacing().is_finite()
                && m.wave_dx.is_finite()
                && m.wave_dt.is_finite()
                && sim.speed_spread().is_finite();
            assert!(finite, "case {case} step {step}: {config:?}");
        }
    }
    // Enough of both sides that the property is exercised.
    assert!(
        accepted > 500 && refused > 500,
        "{accepted} accepted, {refused} refused"
    );
}

/// Standard normal upper tail `Q(x) = P(Z > x)`, through libm's erfc.
fn normal_upper_tail(x: f64) -> f64 {
    0.5 * libm::erfc(x / core::f64::consts::SQRT_2)
}

/// Kolmogorov-Smirnov statistic `sqrt(n) D` of `draws` against `cdf`.
fn ks_statistic(draws: &mut [f64], cdf: impl Fn(f64) -> f64) -> f64 {
    draws.sort_by(f64::total_cmp);
    let n = draws.len() as f64;
    let mut d: f64 = 0.0;
    for (i, &x) in draws.iter().enumerate() {
        let c = cdf(x);
        d = d.max((i + 1) as f64 / n - c).max(c - i as f64 / n);
    }
    libm::sqrt(n) * d
}

/// `tail()` against the conditional law of a standard normal beyond R,
/// `F(x) = 1 - Q(x) / Q(R)`, by Kolmogorov-Smirnov on 10^5 draws.
///
/// `sqrt(n) D` is asymptotically Kolmogorov-distributed under the null; its
/// 0.1 % critical value is 1.949, i.e. D < 0.0062 at n = 10^5. A tail that
/// skipped Marsaglia's rejection step (returning R + Exp(R)) is off the true
/// CDF by up to 0.037 (at a = 0.18), which gives sqrt(n) D = 11.7: far beyond.
/// Sampling the whole sampler cannot see this (the tail holds 2.6e-4 of the
/// mass), hence a test of `tail()` itself.
#[test]
fn tail_draws_follow_the_normal_tail() {
    const DRAWS: usize = 100_000;
    let r = crate::noise::ZIG_R;
    let mut rng = stream_rng(13, 0, Stream::Noise);
    let mut draws: Vec<f64> = (0..DRAWS).map(|_| crate::noise::tail(&mut rng)).collect();
    assert!(draws.iter().all(|&x| x > r));
    let q_r = normal_upper_tail(r);
    let tail_cdf = |x: f64| 1.0 - normal_upper_tail(x) / q_r;
    let ks = ks_statistic(&mut draws, tail_cdf);
    assert!(ks < 1.949, "KS statistic sqrt(n) D = {ks}");
    // The same test sees the tail without its rejection step.
    let mut rng = stream_rng(13, 0, Stream::Noise);
    let mut unrejected: Vec<f64> = (0..DRAWS)
        .map(|_| r - libm::log(crate::noise::unit_open_closed(rng.next_u64())) / r)
        .collect();
    let ks = ks_statistic(&mut unrejected, tail_cdf);
    assert!(ks > 1.949, "the KS test cannot tell R + Exp(R): {ks}");
}

/// The wedge (slow) path of every layer accepts with its exact probability.
///
/// For layer i, x is uniform on `[X[i+1], X[i])` (the part of the layer
/// outside its rectangle) and the height uniform on `[F[i], F[i+1])`, so the
/// acceptance probability is the area under the density in that box over
/// the box's area:
///
/// ```text
/// P_i = (sqrt(pi/2) (erf(X[i]/sqrt 2) - erf(X[i+1]/sqrt 2)) - F[i] (X[i] - X[i+1]))
///       / ((X[i] - X[i+1]) (F[i+1] - F[i]))
/// ```
///
/// (0.44 to 0.67 across layers). With m = 20,000 wedge trials per layer the
/// accepted count is binomial(m, P_i): allowed 5 standard deviations
/// `sqrt(m P_i (1 - P_i))` per layer (over 255 layers a false alarm has
/// probability 255 * 5.7e-7 = 1.5e-4; the seed is fixed anyway). The x of
/// each trial is built as the sampler builds it, from a 53-bit uniform drawn
/// among those that miss the rectangle (modulo bias below 2^-11 of a
/// probability).
#[test]
fn wedge_acceptance_matches_its_exact_probability() {
    const TRIALS: u32 = 20_000;
    let sqrt_half_pi = libm::sqrt(core::f64::consts::PI / 2.0);
    let erf_at = |x: f64| libm::erf(x / core::f64::consts::SQRT_2);
    let mut rng = stream_rng(21, 0, Stream::Noise);
    let mut worst: f64 = 0.0;
    for layer in 1..256 {
        let (outer, inner) = (ZIG_X[layer], ZIG_X[layer + 1]);
        let width = outer - inner;
        let under = sqrt_half_pi * (erf_at(outer) - erf_at(inner)) - ZIG_F[layer] * width;
        let p = under / (width * (ZIG_F[layer + 1] - ZIG_F[layer]));
        // The 53-bit uniforms k whose x = k 2^-53 X[i] miss the rectangle:
        // k >= first, found from the ratio and corrected for its rounding.
        let x_of = |k: u64| crate::noise::unit_closed_open(k << 11) * outer;
        let mut first = libm::ceil(inner / outer * (1u64 << 53) as f64) as u64;
        while first > 0 && x_of(first - 1) >= inner {
            first -= 1;
        }
        while x_of(first) < inner {
            first += 1;
        }
        let span = (1u64 << 53) - first;
        let mut accepted = 0u32;
        for _ in 0..TRIALS {
            let k = first + rng.next_u64() % span;
            let x = x_of(k);
            assert!(x >= inner && x < outer);
            accepted += u32::from(crate::noise::in_wedge(&mut rng, layer, x));
        }
        let m = f64::from(TRIALS);
        let z = (f64::from(accepted) - m * p) / libm::sqrt(m * p * (1.0 - p));
        assert!(
            z.abs() < 5.0,
            "layer {layer}: {accepted} of {TRIALS}, P = {p}, z = {z}"
        );
        worst = worst.max(z.abs());
    }
    assert!(worst > 0.0);
}

/// The fast-path share stated in the noise module's docs, from the
/// committed tables: `(1/256) * sum_i X[i+1] / X[i]`.
#[test]
fn fast_path_share_of_the_tables() {
    let share = |layers: core::ops::Range<usize>| {
        let count = layers.len() as f64;
        layers.map(|i| ZIG_X[i + 1] / ZIG_X[i]).sum::<f64>() / count
    };
    let all = share(0..256);
    assert_eq!(std::format!("{:.2}", 100.0 * all), "98.51");
    assert_eq!(std::format!("{:.2}", 100.0 * share(1..255)), "98.92");
    // The same share measured on the words the sampler reads: a draw takes
    // the fast path when x = U * X[layer] < X[layer + 1]. Binomial over
    // 10^6 words: allowed 5 standard deviations.
    let mut rng = stream_rng(3, 0, Stream::Noise);
    let words = 1_000_000u32;
    let fast = (0..words)
        .filter(|_| {
            let bits = rng.next_u64();
            let layer = (bits & 0xff) as usize;
            crate::noise::unit_closed_open(bits) * ZIG_X[layer] < ZIG_X[layer + 1]
        })
        .count() as f64;
    let n = f64::from(words);
    let sd = libm::sqrt(n * all * (1.0 - all));
    assert!((fast - n * all).abs() < 5.0 * sd, "{fast} of {n}");
}

/// A sigma table that `validate` accepts gives a finite sigma, within the
/// range of its points, at every speed: at the points, one ulp either side,
/// between them and beyond. Tables whose slope overflows (speeds closer than
/// their sigmas allow) are refused.
#[test]
fn accepted_sigma_tables_are_finite_everywhere() {
    let speeds = [
        0.0, 5e-324, 1e-310, 1e-300, 1e-3, 5.0, 12.5, 25.0, 1000.0, 1e308,
    ];
    let sigmas = [0.0, 5e-324, 0.25, 1.0, 1000.0];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x516A);
    let mut accepted = 0;
    for case in 0..3000u32 {
        let count = 2 + (case as usize % 4);
        let mut points = [(0.0f64, 0.0f64); 5];
        for point in points.iter_mut().take(count) {
            let r = rng.next_u64();
            *point = (
                speeds[(r % speeds.len() as u64) as usize],
                sigmas[((r >> 16) % sigmas.len() as u64) as usize],
            );
        }
        points[..count].sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut config = Config::open_road(4);
        config.params.sigma = crate::Sigma::table(&points[..count]).unwrap();
        if config.validate(8).is_err() {
            continue;
        }
        accepted += 1;
        let table = config.params.sigma;
        let (low, high) = points[..count]
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), p| {
                (l.min(p.1), h.max(p.1))
            });
        let mut probes = Vec::new();
        for w in points[..count].windows(2) {
            probes.push(w[0].0 + (w[1].0 - w[0].0) / 2.0);
        }
        for p in &points[..count] {
            for bits in [
                p.0.to_bits().wrapping_sub(1),
                p.0.to_bits(),
                p.0.to_bits() + 1,
            ] {
                probes.push(f64::from_bits(bits));
            }
        }
        probes.extend([0.0, 5e-324, 1e-305, 12.0, 25.0, 1000.0]);
        for v in probes.into_iter().filter(|v| v.is_finite()) {
            let sigma = table.at(v);
            // Interpolation rounds: allow one part in 1e12 of the range.
            let slack = 1e-12 * high;
            assert!(
                sigma.is_finite() && sigma >= low - slack && sigma <= high + slack,
                "{:?} at {v}: {sigma}",
                &points[..count]
            );
        }
    }
    assert!(accepted > 300, "{accepted} accepted");
    // One point is a constant, but its speed must still be finite (fuzzing
    // found a NaN there sending `at` past the table's end).
    for speed in [f64::NAN, f64::INFINITY] {
        let mut config = Config::open_road(4);
        config.params.sigma = crate::Sigma::table(&[(speed, 0.25)]).unwrap();
        assert_eq!(config.validate(8).unwrap_err().field(), Field::Sigma);
    }
    // Subnormally close speeds with different sigmas: an infinite slope.
    let mut config = Config::open_road(4);
    config.params.sigma = crate::Sigma::table(&[(0.0, 0.0), (1e-310, 1000.0)]).unwrap();
    let err = config.validate(8).unwrap_err();
    assert_eq!(err.field(), Field::Sigma);
    assert!(std::format!("{err}").contains("slope"), "{err}");
}
