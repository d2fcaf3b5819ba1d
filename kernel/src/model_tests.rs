//! Unit tests of the guard modes, the speed-dependent noise and the
//! wave-speed estimator (docs/model.md §2.1, §2.2 and §7.1), on states built
//! by hand and on short runs.

extern crate std;

use crate::config::{Config, GuardMode, MAX_SIGMA_POINTS, Params, Placement, Sigma, VehicleKind};
use crate::error::{ConfigError, Field};
use crate::noise::{Stream, standard_normal, stream_rng};
use crate::sim::Sim;
use crate::wave::{FrontThresholds, MIN_WAVE_PAIRS, braking_front};
use std::format;
use std::vec::Vec;

type S = Sim<256>;

/// Sets positions by hand and refreshes spacings and aggregates.
fn place_at(sim: &mut S, leader: f64, positions: &[f64]) {
    sim.leader_position = leader;
    sim.position.clear();
    sim.position.extend_from_slice(positions).unwrap();
    sim.observe();
}

fn quiet(mut config: Config<'_>) -> Config<'_> {
    config.params.sigma = Sigma::constant(0.0);
    config
}

// ---------------------------------------------------------------- guard

#[test]
fn guard_modes_have_names_codes_and_the_old_boolean() {
    for (i, mode) in GuardMode::ALL.into_iter().enumerate() {
        assert_eq!(usize::from(mode.code()), i);
        assert_eq!(GuardMode::from_code(mode.code()), Some(mode));
        assert_eq!(GuardMode::from_name(mode.name()), Some(mode));
    }
    assert_eq!(GuardMode::from_name("EXACT"), Some(GuardMode::Exact));
    assert_eq!(GuardMode::from_name("on"), None);
    assert_eq!(GuardMode::from_code(3), None);
    assert_eq!(GuardMode::from_bool(true), GuardMode::Exact);
    assert_eq!(GuardMode::from_bool(false), GuardMode::Off);
    assert_eq!(GuardMode::default(), GuardMode::Exact);
    assert_eq!(Params::default().guard, GuardMode::Exact);
}

#[test]
fn exact_guard_lets_a_vehicle_close_up_to_where_its_leader_goes() {
    // An FCAV 8 m behind follower 1 (an HV at 10 m behind the leader) wants
    // u0 from s_bar = 70 m. The conservative cap would be (8 - 5) / 1.5 = 2
    // m/s; the exact one adds follower 1's new speed V(10) = 5/3 m/s.
    let mut config = quiet(Config::open_road(3));
    config.fleet.kind = VehicleKind::Fcav;
    let indices = [2];
    config.fleet.placement = Placement::Explicit(&indices);
    let mut sim = S::new(&config, 1, 0).unwrap();
    place_at(&mut sim, 210.0, &[200.0, 192.0, 0.0]);
    sim.step();
    let p = *sim.params();
    let leader_new = p.equilibrium_speed(10.0);
    assert_eq!(sim.speeds()[0], leader_new);
    assert_eq!(sim.speeds()[1], (8.0 - 5.0) / 1.5 + leader_new);
    assert!(sim.speeds()[1] > 2.0);
    assert_eq!(sim.metrics().guard_activations(), 1);
    assert_eq!(sim.metrics().guard_fallbacks(), 0);
    // It ends l_min behind its leader (up to rounding), never closer.
    assert!((sim.spacings()[1] - 5.0).abs() < 1e-12);
    assert_eq!(sim.metrics().overlaps(), 0);
}

#[test]
fn exact_guard_resolves_a_chain_front_to_back_behind_a_stopping_leader() {
    // The leader stops; three PCAVs close behind it all want u0 (their
    // group mean spacing is 75 m, thanks to a fourth far behind). Each may
    // only go as far as its leader's final new position allows.
    let mut config = quiet(Config::open_road(4));
    config.fleet.kind = VehicleKind::Pcav;
    config.fleet.mpr = 1.0;
    let mut sim = S::new(&config, 1, 0).unwrap();
    sim.set_leader_speed(0.0).unwrap();
    place_at(&mut sim, 400.0, &[392.0, 385.0, 377.0, 100.0]);
    sim.step();
    let v = sim.speeds();
    assert_eq!(v[0], (8.0 - 5.0) / 1.5 + 0.0);
    assert_eq!(v[1], (7.0 - 5.0) / 1.5 + v[0]);
    assert_eq!(v[2], (8.0 - 5.0) / 1.5 + v[1]);
    assert_eq!(v[3], 25.0);
    assert_eq!(sim.metrics().guard_activations(), 3);
    for &s in &sim.spacings()[..3] {
        assert!((s - 5.0).abs() < 1e-9, "spacing {s}");
    }
}

/// The slow reference for the exact guard: the Jacobi iteration of `v[i] =
/// min(u[i], max(0, (s[i] - l_min) / tau + v[leader(i)]))` from `v = u`
/// until nothing changes. Speeds only fall, and with an anchor the chain
/// settles after at most N sweeps. With no anchor on the ring the model
/// prescribes the conservative cap instead (returned with `true`).
fn fixed_point(p: &Params, s: &[f64], u: &[f64], leader: Option<f64>) -> (Vec<f64>, bool) {
    let n = u.len();
    let clamp0 = |x: f64| if x > 0.0 { x } else { 0.0 };
    let lower = |a: f64, b: f64| if a < b { a } else { b };
    let no_anchor = (0..n).all(|i| u[i] > clamp0((s[i] - p.min_spacing) / p.time_gap));
    if leader.is_none() && no_anchor {
        let capped = (0..n)
            .map(|i| lower(u[i], clamp0((s[i] - p.min_spacing) / p.time_gap)))
            .collect();
        return (capped, true);
    }
    let mut v = u.to_vec();
    for _ in 0..=n + 1 {
        let next: Vec<f64> = (0..n)
            .map(|i| {
                let ahead = match (i, leader) {
                    (0, Some(l)) => l,
                    (0, None) => v[n - 1],
                    _ => v[i - 1],
                };
                lower(u[i], clamp0((s[i] - p.min_spacing) / p.time_gap + ahead))
            })
            .collect();
        if next == v {
            return (v, false);
        }
        v = next;
    }
    panic!("the fixed point did not settle in N + 2 sweeps");
}

/// The exact guard resolved once around the ring from anchor `a` (which
/// keeps its `u`), written independently of the kernel.
fn from_anchor(p: &Params, s: &[f64], u: &[f64], a: usize) -> Vec<f64> {
    let n = u.len();
    let mut v = u.to_vec();
    for k in 1..n {
        let i = (a + k) % n;
        let lead = v[(i + n - 1) % n];
        let cap = (s[i] - p.min_spacing) / p.time_gap + lead;
        let cap = if cap > 0.0 { cap } else { 0.0 };
        v[i] = if u[i] < cap { u[i] } else { cap };
    }
    v
}

/// Steps `sim` under the exact guard, checking each step bit for bit against
/// the fixed-point reference and, on the ring, against the resolution from
/// every possible anchor. The unguarded speeds `u` come from a clone stepped
/// with the guard off: same state, same draws. Returns the steps with an
/// activation and those where an activation read a lowered leader speed.
fn check_against_reference(sim: &mut S, steps: u64) -> (u64, u64) {
    let ring = matches!(sim.road(), crate::Road::Ring { .. });
    let p = *sim.params();
    let (mut active_steps, mut chained_steps) = (0, 0);
    for step in 0..steps {
        let mut off = sim.clone();
        off.params.guard = GuardMode::Off;
        off.step();
        let u = off.speeds().to_vec();
        let s = sim.spacings().to_vec();
        let leader = if ring { None } else { Some(sim.leader_speed()) };
        let (activations, fallbacks) = (
            sim.metrics().guard_activations(),
            sim.metrics().guard_fallbacks(),
        );
        sim.step();
        let (expected, fallback) = fixed_point(&p, &s, &u, leader);
        for (i, (v, e)) in sim.speeds().iter().zip(&expected).enumerate() {
            assert_eq!(v.to_bits(), e.to_bits(), "step {step} slot {i}: {v} vs {e}");
        }
        let lowered = u.iter().zip(&expected).filter(|(u, e)| e < u).count() as u64;
        assert_eq!(sim.metrics().guard_activations() - activations, lowered);
        assert_eq!(
            sim.metrics().guard_fallbacks() - fallbacks,
            u64::from(fallback)
        );
        if ring && !fallback {
            let safe = |i: usize| u[i] <= p.guard_speed(s[i]);
            for a in (0..u.len()).filter(|&a| safe(a)) {
                assert_eq!(from_anchor(&p, &s, &u, a), expected, "anchor {a}");
            }
        }
        active_steps += u64::from(lowered > 0);
        let n = u.len();
        let chained = (0..n).any(|i| {
            let lead = match (i, ring) {
                (0, false) => return false,
                (0, true) => n - 1,
                _ => i - 1,
            };
            expected[i] < u[i] && expected[lead] < u[lead]
        });
        chained_steps += u64::from(chained);
    }
    (active_steps, chained_steps)
}

#[test]
fn exact_guard_equals_the_fixed_point_whichever_anchor() {
    // Dense roads, a large sigma and many coupled vehicles, so that the guard
    // acts often and its resolution has to follow chains.
    let mut total_active = 0;
    let mut total_chained = 0;
    for kind in [
        VehicleKind::Mav,
        VehicleKind::Pcv,
        VehicleKind::Pcav,
        VehicleKind::Fcv,
        VehicleKind::Fcav,
    ] {
        for ring in [true, false] {
            let mut config = if ring {
                Config::ring(600.0, 50)
            } else {
                let mut c = Config::open_road(50);
                c.road = crate::Road::Open {
                    initial_spacing: 12.0,
                };
                c
            };
            config.fleet.kind = kind;
            config.fleet.mpr = 0.5;
            config.params.sigma = Sigma::constant(1.0);
            let mut sim = S::new(&config, 11, 0).unwrap();
            let (active, chained) = check_against_reference(&mut sim, 300);
            total_active += active;
            total_chained += chained;
            assert_eq!(sim.metrics().overlaps(), 0, "{kind:?} ring {ring}");
        }
    }
    // The comparison saw the guard act, and act along chains.
    assert!(total_active > 100, "{total_active} steps with activations");
    assert!(total_chained > 10, "{total_chained} steps with chains");
}

#[test]
fn exact_guard_matches_the_reference_on_the_paper_ring() {
    // PCV and FCV at 1 % on the 6 km ring of 200: the case that overlaps
    // about 500 times per run with the guard off.
    for kind in [VehicleKind::Pcv, VehicleKind::Fcv] {
        let mut config = Config::ring(6000.0, 200);
        config.fleet.kind = kind;
        config.fleet.mpr = 0.01;
        let mut sim = S::new(&config, 3, 0).unwrap();
        sim.run(300);
        let (active, _) = check_against_reference(&mut sim, 300);
        assert!(active > 0, "{kind:?}: the guard never acted");
    }
}

#[test]
fn no_anchor_falls_back_to_the_conservative_cap_and_counts() {
    // With s_j < l_min every HV's u = (s - s_j)/tau + noise exceeds (s -
    // l_min)/tau on a dense ring: nobody is safe alone, every step falls back.
    let mut config = Config::ring(600.0, 50);
    config.params.jam_spacing = 2.0;
    let mut exact = S::new(&config, 5, 0).unwrap();
    config.params.guard = GuardMode::Conservative;
    let mut conservative = S::new(&config, 5, 0).unwrap();
    for _ in 0..200 {
        exact.step();
        conservative.step();
        assert_eq!(exact.speeds(), conservative.speeds());
    }
    assert_eq!(exact.metrics().guard_fallbacks(), 200);
    assert_eq!(conservative.metrics().guard_fallbacks(), 0);
    assert_eq!(
        exact.metrics().guard_activations(),
        conservative.metrics().guard_activations()
    );
    assert!(exact.metrics().guard_activations() > 0);
}

#[test]
fn guard_off_overlaps_where_exact_does_not() {
    // The same PCV ring: off overlaps, exact never, with the same draws.
    let mut config = Config::ring(600.0, 50);
    config.fleet.kind = VehicleKind::Pcv;
    config.fleet.mpr = 0.1;
    let mut exact = S::new(&config, 2, 0).unwrap();
    config.params.guard = GuardMode::Off;
    let mut off = S::new(&config, 2, 0).unwrap();
    exact.run(2000);
    off.run(2000);
    assert!(off.metrics().overlaps() > 0);
    assert_eq!(off.metrics().guard_activations(), 0);
    assert_eq!(exact.metrics().overlaps(), 0);
    assert!(exact.metrics().guard_activations() > 0);
    assert!(exact.metrics().min_spacing() >= 5.0 - crate::OVERLAP_TOLERANCE);
}

// ---------------------------------------------------------------- sigma(v)

#[test]
fn sigma_table_interpolates_and_is_exact_at_its_points() {
    let points = [(0.0, 0.1), (3.7, 0.33), (10.0, 0.25), (25.0, 0.4)];
    let sigma = Sigma::table(&points).unwrap();
    assert_eq!(sigma.points(), &points);
    assert_eq!(sigma.constant_value(), None);
    for &(speed, value) in &points {
        assert_eq!(sigma.at(speed).to_bits(), value.to_bits(), "at {speed}");
    }
    // Held constant outside.
    assert_eq!(sigma.at(-1.0), 0.1);
    assert_eq!(sigma.at(30.0), 0.4);
    // Linear inside: the midpoint is the mean; a quarter of the way too.
    assert!((sigma.at(1.85) - (0.1 + 0.33) / 2.0).abs() < 1e-15);
    assert!((sigma.at(6.85) - (0.33 + 0.25) / 2.0).abs() < 1e-15);
    assert!((sigma.at(13.75) - (0.25 + 0.25 * (0.4 - 0.25))).abs() < 1e-15);
    let one = Sigma::table(&[(12.0, 0.3)]).unwrap();
    assert_eq!(one.constant_value(), Some(0.3));
    assert_eq!(one.at(0.0), 0.3);
    assert_eq!(one.at(25.0), 0.3);
    assert_eq!(Sigma::constant(0.25).constant_value(), Some(0.25));
    assert_eq!(Sigma::default(), Sigma::constant(0.25));
}

#[test]
fn sigma_tables_are_validated_naming_the_point() {
    let too_many = [(0.0, 0.1); MAX_SIGMA_POINTS + 1];
    for bad in [&[][..], &too_many[..]] {
        assert_eq!(
            Sigma::table(bad),
            Err(ConfigError::CountOutOfRange {
                field: Field::Sigma,
                value: bad.len(),
                min: 1,
                max: MAX_SIGMA_POINTS,
            })
        );
    }
    assert!(Sigma::table(&too_many[..MAX_SIGMA_POINTS]).is_ok());
    let cases: [(&[(f64, f64)], usize); 5] = [
        (&[(0.0, 0.1), (10.0, 0.2), (10.0, 0.3)], 2),
        (&[(5.0, 0.1), (1.0, 0.2)], 1),
        (&[(0.0, 0.1), (f64::NAN, 0.2)], 1),
        (&[(f64::NEG_INFINITY, 0.1), (1.0, 0.2)], 0),
        (&[(0.0, 0.1), (5.0, 0.2), (9.0, -0.5)], 2),
    ];
    for (points, index) in cases {
        let mut config = Config::open_road(10);
        config.params.sigma = Sigma::table(points).unwrap();
        let err = config.validate(16).unwrap_err();
        assert_eq!(err.field(), Field::Sigma);
        assert!(
            matches!(err, ConfigError::BadSigmaPoint { index: i, .. } if i == index),
            "{points:?}: {err:?}"
        );
        let text = format!("{err}");
        assert!(text.contains(&format!("sigma point {index}")), "{text}");
        assert!(S::new(&config, 1, 0).is_err());
    }
    let mut config = Config::open_road(10);
    config.params.sigma = Sigma::table(&[(0.0, f64::INFINITY), (1.0, 0.2)]).unwrap();
    assert!(config.validate(16).is_err());
    config.params.sigma = Sigma::table(&[(0.0, 0.0), (1.0, 0.2)]).unwrap();
    assert!(config.validate(16).is_ok());
}

#[test]
fn a_one_point_or_flat_table_is_bit_identical_to_the_scalar() {
    // The constant fast path, a one-point table at another speed, and a flat
    // two-point table (which takes the per-step interpolation path) must give
    // the same bits, on a mixed ring with noisy and noiseless vehicles.
    let tables = [
        Sigma::constant(0.4),
        Sigma::table(&[(13.0, 0.4)]).unwrap(),
        Sigma::table(&[(0.0, 0.4), (25.0, 0.4)]).unwrap(),
    ];
    let mut sims: Vec<S> = tables
        .iter()
        .map(|&sigma| {
            let mut config = Config::ring(2500.0, 100);
            config.fleet.kind = VehicleKind::Mav;
            config.fleet.mpr = 0.1;
            config.params.sigma = sigma;
            S::new(&config, 8, 2).unwrap()
        })
        .collect();
    for _ in 0..600 {
        for sim in &mut sims {
            sim.step();
        }
        for other in &sims[1..] {
            assert_eq!(other.positions(), sims[0].positions());
            assert_eq!(other.speeds(), sims[0].speeds());
        }
    }
    assert_eq!(sims[2].metrics(), sims[0].metrics());
    assert_eq!(sims[2].noise, sims[0].noise);
}

#[test]
fn the_noise_uses_sigma_at_each_vehicles_speed_at_t() {
    let sigma = Sigma::table(&[(0.0, 0.1), (10.0, 0.5), (20.0, 1.0)]).unwrap();
    let mut config = Config::open_road(3);
    config.params.sigma = sigma;
    config.params.guard = GuardMode::Off;
    config.fleet.kind = VehicleKind::Av;
    let indices = [2];
    config.fleet.placement = Placement::Explicit(&indices);
    let (seed, run) = (4, 1);
    let mut sim = S::new(&config, seed, run).unwrap();
    let before = [5.0, 15.0, 30.0];
    sim.speed.clear();
    sim.speed.extend_from_slice(&before).unwrap();
    place_at(&mut sim, 300.0, &[270.0, 240.0, 210.0]);
    sim.step();
    let mut rng = stream_rng(seed, run, Stream::Noise);
    let draws: Vec<f64> = (0..3).map(|_| standard_normal(&mut rng)).collect();
    let p = *sim.params();
    let v30 = p.equilibrium_speed(30.0);
    // Follower 1 at 5 m/s: sigma 0.3; follower 2 is an AV (noiseless);
    // follower 3 at 30 m/s: beyond the last point, sigma 1.0.
    assert!((sigma.at(5.0) - 0.3).abs() < 1e-15);
    assert_eq!(sim.speeds()[0], v30 + sigma.at(5.0) * draws[0]);
    assert_eq!(sim.speeds()[1], v30);
    assert_eq!(sim.speeds()[2], v30 + 1.0 * draws[2]);
    assert_ne!(draws[0], 0.0);
}

#[test]
fn noiseless_kinds_stay_noiseless_and_the_draws_are_shared() {
    let sigma = Sigma::table(&[(0.0, 0.1), (25.0, 2.0)]).unwrap();
    let mut config = Config::ring(2500.0, 100);
    config.fleet.kind = VehicleKind::Fcav;
    config.fleet.mpr = 1.0;
    config.params.sigma = sigma;
    let mut table = S::new(&config, 6, 0).unwrap();
    config.params.sigma = Sigma::constant(0.0);
    let mut zero = S::new(&config, 6, 0).unwrap();
    config.fleet.kind = VehicleKind::Hv;
    config.params.sigma = sigma;
    let mut noisy = S::new(&config, 6, 0).unwrap();
    for _ in 0..300 {
        table.step();
        zero.step();
        noisy.step();
        assert_eq!(table.speeds(), zero.speeds());
    }
    // One draw per vehicle per step whatever the kinds and the table.
    assert_eq!(table.noise, zero.noise);
    assert_eq!(table.noise, noisy.noise);
    assert!(noisy.speed_spread() > 0.0);
}

#[test]
fn saved_states_carry_the_table_guard_and_wave_state() {
    let mut config = Config::ring(2500.0, 100);
    config.params.sigma = Sigma::table(&[(0.0, 0.1), (10.0, 0.3), (25.0, 0.2)]).unwrap();
    config.params.guard = GuardMode::Conservative;
    config.fleet.kind = VehicleKind::Pcv;
    config.fleet.mpr = 0.05;
    let mut sim = S::new(&config, 9, 0).unwrap();
    sim.run(1500);
    assert!(sim.metrics().wave_samples() > 0);
    let mut buf = std::vec![0u8; sim.encoded_len()];
    sim.encode(&mut buf).unwrap();
    let mut restored = S::decode(&buf).unwrap();
    assert_eq!(restored, sim);
    for _ in 0..300 {
        sim.step();
        restored.step();
    }
    assert_eq!(restored, sim);
    // A table point count beyond the maximum, or a stray unused point, is refused.
    let at = 8 + 4 + 4 + 24;
    let mut bad = buf.clone();
    bad[at] = (MAX_SIGMA_POINTS + 1) as u8;
    assert!(S::decode(&bad).is_err());
    let mut bad = buf.clone();
    bad[at + 1 + 16 * 3] = 1;
    assert!(S::decode(&bad).is_err());
    let mut bad = buf;
    bad[at + 1 + 16 * MAX_SIGMA_POINTS] = 3; // guard code
    assert!(S::decode(&bad).is_err());
}

// ---------------------------------------------------------------- wave speed

#[test]
fn braking_front_definition() {
    let th = FrontThresholds::new(&Params::default());
    assert_eq!((th.speed, th.rearm), (12.5, 15.0));
    assert!(th.armed_at(15.0) && !th.armed_at(14.9));
    // Armed, 20 -> 10 crosses 12.5 three quarters of the way.
    assert_eq!(braking_front(&th, true, 20.0, 10.0), (false, Some(0.75)));
    // Disarmed: no front, and not armed again below 15 m/s.
    assert_eq!(braking_front(&th, false, 20.0, 10.0), (false, None));
    assert_eq!(braking_front(&th, false, 10.0, 14.0), (false, None));
    assert_eq!(braking_front(&th, false, 10.0, 15.0), (true, None));
    // Armed and staying above the threshold: still armed.
    assert_eq!(braking_front(&th, true, 20.0, 12.5), (true, None));
}

/// A noiseless ring of HVs with a jam placed by hand: every vehicle copies
/// its leader's trajectory shifted by `(tau, -s_j)` exactly (up to
/// rounding), so the estimate must be `-s_j / tau` to rounding.
fn noiseless_jam(jam_spacing: f64, time_gap: f64) -> (Option<f64>, u64) {
    const N: usize = 200;
    const JAM: usize = 20;
    // Outside the jam, the spacing where V = 0.7 u0 (above the re-arm speed).
    let free_flow_speed = 25.0;
    let outside = jam_spacing + 0.7 * free_flow_speed * time_gap;
    let length = JAM as f64 * jam_spacing + (N - JAM) as f64 * outside;
    let mut config = quiet(Config::ring(length, N));
    config.params.jam_spacing = jam_spacing;
    config.params.time_gap = time_gap;
    let mut sim = S::new(&config, 1, 0).unwrap();
    let mut positions = Vec::with_capacity(N);
    let mut x = length;
    for i in 0..N {
        x -= if i < JAM { jam_spacing } else { outside };
        positions.push(x);
    }
    // Speeds as if the pattern had always been there: V of each spacing
    // (so the first step changes nothing and every later one is a shift),
    // and the fronts' arming recomputed from them.
    let speeds: Vec<f64> = (0..N)
        .map(|i| {
            config
                .params
                .equilibrium_speed(if i < JAM { jam_spacing } else { outside })
        })
        .collect();
    sim.speed.clear();
    sim.speed.extend_from_slice(&speeds).unwrap();
    place_at(&mut sim, 0.0, &positions);
    sim.metrics
        .reset(&speeds, &FrontThresholds::new(&config.params));
    sim.run(1000);
    (sim.metrics().wave_speed(), sim.metrics().wave_samples())
}

#[test]
fn a_noiseless_jam_moves_at_exactly_minus_s_j_over_tau() {
    for (jam_spacing, time_gap) in [(7.5, 1.5), (10.0, 1.5), (6.0, 1.5), (7.5, 1.0), (7.5, 2.0)] {
        let (speed, samples) = noiseless_jam(jam_spacing, time_gap);
        let newell = -jam_spacing / time_gap;
        let speed = speed.unwrap_or_else(|| panic!("no wave for {jam_spacing}/{time_gap}"));
        // About one pair per step once the jam has reached each vehicle.
        assert!(samples > 900, "{samples} pairs");
        assert!(
            ((speed - newell) / newell).abs() < 1e-9,
            "s_j {jam_spacing}, tau {time_gap}: {speed} vs {newell}"
        );
    }
}

#[test]
fn free_flow_has_no_wave() {
    // 60 m apart, everyone wants more than u0: nobody brakes.
    let mut sim = S::new(&Config::ring(6000.0, 100), 1, 0).unwrap();
    sim.run(1000);
    assert_eq!(sim.metrics().wave_speed(), None);
    assert_eq!(sim.metrics().wave_samples(), 0);
    let mut config = Config::open_road(100);
    config.road = crate::Road::Open {
        initial_spacing: 60.0,
    };
    let mut sim = S::new(&config, 1, 0).unwrap();
    sim.run(1000);
    assert_eq!(sim.metrics().wave_speed(), None);
    assert!(sim.metrics().wave_samples() < MIN_WAVE_PAIRS);
}
