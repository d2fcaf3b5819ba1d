//! Unit tests of the kernel: each rule of MODEL.md checked on a state built by hand.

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
        Err(ConfigError::OutOfRange {
            field: Field::LeaderSpeed,
            ..
        })
    ));
    assert!(sim.set_leader_speed(f64::NAN).is_err());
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
    // round(p N), half away from zero: 0.025 * 100 = 2.5 -> 3.
    c.vehicles = 60;
    c.fleet.mpr = 0.025;
    assert_eq!(count(&S::new(&c, 1, 0).unwrap(), VehicleKind::Av), 2);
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

#[test]
fn state_round_trips_bit_for_bit() {
    let mut c = Config::ring(1200.0, 40);
    c.fleet.kind = VehicleKind::Pcv;
    c.fleet.mpr = 0.2;
    c.params.group_aggregation = GroupAggregation::Min;
    c.warmup_steps = 5;
    let mut sim = S::new(&c, 77, 2).unwrap();
    sim.run(50);
    let mut buf = [0u8; 4096];
    let len = sim.encode(&mut buf).unwrap();
    assert_eq!(len, sim.encoded_len());
    let mut restored = S::decode(&buf[..len]).unwrap();
    assert_eq!(restored, sim);
    sim.run(100);
    restored.run(100);
    assert_eq!(restored, sim);
    for (a, b) in sim.positions().iter().zip(restored.positions()) {
        assert_eq!(a.to_bits(), b.to_bits());
    }
}

#[test]
fn corrupt_states_are_refused() {
    let sim = S::new(&Config::open_road(10), 1, 0).unwrap();
    let mut buf = [0u8; 2048];
    let len = sim.encode(&mut buf).unwrap();
    let good = &buf[..len];
    assert_eq!(
        sim.encode(&mut [0u8; 10]),
        Err(StateError::BadLength {
            expected: len,
            found: 10
        })
    );
    assert!(matches!(
        S::decode(&good[..len - 1]),
        Err(StateError::BadLength { .. })
    ));
    assert!(matches!(
        S::decode(&good[..3]),
        Err(StateError::BadLength { .. })
    ));
    let mut bad = good.to_vec();
    bad[0] ^= 1;
    assert_eq!(S::decode(&bad), Err(StateError::BadMagic));
    let mut bad = good.to_vec();
    bad[8] = 9;
    assert_eq!(
        S::decode(&bad),
        Err(StateError::UnsupportedVersion { found: 9 })
    );
    let mut bad = good.to_vec();
    bad[12..16].copy_from_slice(&1000u32.to_le_bytes());
    assert!(matches!(
        S::decode(&bad),
        Err(StateError::CapacityExceeded { .. })
    ));
    let mut bad = good.to_vec();
    bad[len - 58] = 7; // the last vehicle's kind (58 bytes per vehicle)
    assert_eq!(
        S::decode(&bad),
        Err(StateError::Corrupt {
            what: "vehicle kind"
        })
    );
    let mut bad = good.to_vec();
    bad[16..24].copy_from_slice(&(-1.0f64).to_le_bytes()); // free_flow_speed
    assert_eq!(
        S::decode(&bad),
        Err(StateError::Corrupt { what: "parameters" })
    );
    // Every truncation and every single-byte flip is an error or a valid
    // state, never a panic.
    for cut in 0..len {
        assert!(S::decode(&good[..cut]).is_err());
    }
    for at in 0..len {
        let mut flipped = good.to_vec();
        flipped[at] ^= 0xff;
        let _ = S::decode(&flipped);
    }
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
