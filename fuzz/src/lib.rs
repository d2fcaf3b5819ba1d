//! The properties stopgo's fuzz targets check, one function per target.
//!
//! Each function takes the fuzzer's raw bytes and panics only when a property
//! fails; every other outcome (a refused input, an error) returns normally.
//! The fuzz targets in `fuzz_targets/` call these functions, and the normal
//! test suite replays every input kept under `fuzz/regressions/TARGET/`
//! through the same functions (`tests/fuzz_regressions.rs` includes this file
//! by path), so a crash the fuzzer found stays a test after it is fixed.
//!
//! No dependency beyond the three stopgo crates: the input is decoded by the
//! small [`Input`] reader below rather than by `arbitrary`, so that the root
//! package can compile this file as it is.

use stopgo_kernel::{
    Config, GroupAggregation, GuardMode, MAX_SIGMA_POINTS, Params, Placement, Road, Sigma, Sim,
    VehicleKind,
};

/// Vehicle capacity of the kernel under test: small, so that each input is
/// cheap, and large enough for every kind's neighbourhood rules.
pub const CAP: usize = 48;

/// At most this many steps per input (a validated config must stay finite
/// over them).
pub const MAX_STEPS: u64 = 200;

/// A reader over the fuzzer's bytes that never fails: past the end it
/// yields zeros, so every input decodes to something.
#[derive(Debug)]
pub struct Input<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Input<'a> {
    /// A reader over `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, at: 0 }
    }

    /// The bytes not read yet.
    pub fn rest(&self) -> &'a [u8] {
        &self.bytes[self.at.min(self.bytes.len())..]
    }

    /// One byte (0 past the end).
    pub fn u8(&mut self) -> u8 {
        let b = self.bytes.get(self.at).copied().unwrap_or(0);
        self.at += 1;
        b
    }

    /// A little-endian u16.
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }

    /// A little-endian u64.
    pub fn u64(&mut self) -> u64 {
        let mut b = [0u8; 8];
        for x in &mut b {
            *x = self.u8();
        }
        u64::from_le_bytes(b)
    }

    /// A float that is usually near `typical` and otherwise one of the
    /// values that break arithmetic (0, -0, subnormals, 1e308, inf, NaN,
    /// negatives) or arbitrary bits.
    pub fn f64_near(&mut self, typical: f64) -> f64 {
        match self.u8() % 16 {
            0..=7 => typical * (0.25 + f64::from(self.u8()) / 64.0),
            8 => 0.0,
            9 => -0.0,
            10 => f64::MIN_POSITIVE / 4.0,
            11 => 1e308,
            12 => f64::INFINITY,
            13 => f64::NAN,
            14 => -typical * f64::from(self.u8()),
            _ => f64::from_bits(self.u64()),
        }
    }
}

/// Builds the configuration the input describes, valid or not. `positions`
/// receives the explicit placement's indices (the config borrows them).
pub fn config_from<'p>(input: &mut Input<'_>, positions: &'p mut Vec<usize>) -> Config<'p> {
    let defaults = Params::default();
    let road = if input.u8() % 2 == 0 {
        Road::Open {
            initial_spacing: input.f64_near(22.0),
        }
    } else {
        Road::Ring {
            length: input.f64_near(1000.0),
        }
    };
    let vehicles = usize::from(input.u8()) % (CAP + 3);
    let params = Params {
        free_flow_speed: input.f64_near(defaults.free_flow_speed),
        jam_spacing: input.f64_near(defaults.jam_spacing),
        time_gap: input.f64_near(defaults.time_gap),
        min_spacing: input.f64_near(defaults.min_spacing),
        anticipation_depth: usize::from(input.u8() % 20),
        group_aggregation: if input.u8() % 2 == 0 {
            GroupAggregation::Mean
        } else {
            GroupAggregation::Min
        },
        // `sigma` and `guard` come from `guard_and_sigma`, read after the
        // rest of the input: they joined the input after the first crashes
        // were kept under fuzz/regressions, which keep their meaning so.
        ..defaults
    };
    let kind = VehicleKind::from_code(input.u8() % 8).unwrap_or(VehicleKind::Hv);
    let mpr = match input.u8() % 4 {
        0 => f64::from(input.u8()) / 255.0,
        1 => 0.02,
        2 => 0.5,
        _ => input.f64_near(0.1),
    };
    let placement_code = input.u8() % 4;
    if placement_code == 3 {
        let count = usize::from(input.u8() % 8);
        for _ in 0..count {
            positions.push(usize::from(input.u8()) % (CAP + 3));
        }
    }
    let placement = match placement_code {
        0 => Placement::Random,
        1 => Placement::Even,
        2 => Placement::Block,
        _ => Placement::Explicit(positions.as_slice()),
    };
    Config {
        road,
        vehicles,
        params,
        fleet: stopgo_kernel::Fleet {
            kind,
            mpr,
            placement,
        },
        warmup_steps: u64::from(input.u8()),
    }
}

/// Sets the guard mode and the noise (a constant, or a table of 0 to
/// `MAX_SIGMA_POINTS + 1` points, so that refused counts are tried too) from
/// the input. `Err` when `Sigma::table` refuses the table: a validation
/// error, which satisfies every property.
pub fn guard_and_sigma(input: &mut Input<'_>, params: &mut Params) -> Result<(), ()> {
    params.guard = GuardMode::from_code(input.u8() % 3).unwrap_or_default();
    match input.u8() % 4 {
        0 => {}
        1 => params.sigma = Sigma::constant(input.f64_near(0.25)),
        _ => {
            let count = usize::from(input.u8()) % (MAX_SIGMA_POINTS + 2);
            let mut points = Vec::with_capacity(count);
            let mut speed = input.f64_near(1.0) - 1.0;
            for _ in 0..count {
                points.push((speed, input.f64_near(0.25)));
                speed += input.f64_near(5.0);
            }
            params.sigma = Sigma::table(&points).map_err(|_| ())?;
        }
    }
    Ok(())
}

/// Every position, speed and spacing of `sim` is finite.
fn assert_finite(sim: &Sim<CAP>, when: &str) {
    let finite = sim.positions().iter().all(|x| x.is_finite())
        && sim.speeds().iter().all(|x| x.is_finite())
        && sim.spacings().iter().all(|x| x.is_finite())
        && sim.leader_position().is_finite()
        && sim.leader_speed().is_finite()
        && sim.speed_spread().is_finite()
        && sim.metrics().wave_speed().is_none_or(f64::is_finite);
    assert!(
        finite,
        "non-finite state {when} (step {}) of a validated config: {:?} {:?}",
        sim.steps(),
        sim.params(),
        sim.road()
    );
}

/// The encoded bytes of `sim`.
fn encoded(sim: &Sim<CAP>) -> Vec<u8> {
    let mut buf = vec![0u8; sim.encoded_len()];
    let written = sim
        .encode(&mut buf)
        .expect("a buffer of encoded_len bytes is large enough");
    assert_eq!(
        written,
        buf.len(),
        "encode wrote other than encoded_len bytes"
    );
    buf
}

/// `sim` survives encode -> decode -> encode unchanged, and its copy steps
/// to the same bits as the original.
fn assert_round_trip(sim: &Sim<CAP>) {
    let bytes = encoded(sim);
    let back = match Sim::<CAP>::decode(&bytes) {
        Ok(back) => back,
        Err(e) => panic!("decode refused what encode wrote: {e}"),
    };
    assert_eq!(encoded(&back), bytes, "encode(decode(encode(sim))) differs");
    let (mut a, mut b) = (sim.clone(), back);
    a.step();
    b.step();
    assert_eq!(encoded(&a), encoded(&b), "a decoded copy steps differently");
}

/// Target `config_sim`: config -> `Sim::new` -> steps -> encode/decode.
/// Property: the config is refused with a validation error, or every state
/// it produces over [`MAX_STEPS`] steps is finite and survives the state
/// format's round trip.
pub fn config_sim(data: &[u8]) {
    let mut input = Input::new(data);
    let mut positions = Vec::new();
    let mut config = config_from(&mut input, &mut positions);
    let (seed, run_index) = (input.u64(), u64::from(input.u16()));
    let steps = u64::from(input.u8()) % (MAX_STEPS + 1);
    if guard_and_sigma(&mut input, &mut config.params).is_err() {
        return;
    }
    let Ok(mut sim) = Sim::<CAP>::new(&config, seed, run_index) else {
        return;
    };
    assert_finite(&sim, "initially");
    for _ in 0..steps {
        sim.step();
        assert_finite(&sim, "after a step");
    }
    assert_round_trip(&sim);
}

/// Target `state_decode`: kernel state bytes -> `Sim::decode`. The first
/// byte picks raw bytes (even) or a valid state of the configuration the
/// input describes with byte flips applied (odd; with bit 1 also set, the
/// CRC-32 is recomputed after the flips), so that the fuzzer also reaches
/// the field checks behind the header and the checksum. Property: decode returns an error,
/// or a state that re-encodes to a state that decodes, and both step alike.
pub fn state_decode(data: &[u8]) {
    let mut input = Input::new(data);
    let mode = input.u8();
    let bytes = if mode % 2 == 0 {
        input.rest().to_vec()
    } else {
        let mut positions = Vec::new();
        let mut config = config_from(&mut input, &mut positions);
        let seed = input.u64();
        let steps = u64::from(input.u8() % 16);
        if guard_and_sigma(&mut input, &mut config.params).is_err() {
            return;
        }
        let Ok(mut sim) = Sim::<CAP>::new(&config, seed, 0) else {
            return;
        };
        sim.run(steps);
        let mut bytes = encoded(&sim);
        let reseal = input.u8() % 4 != 0;
        flip_bytes(&mut input, &mut bytes);
        if reseal && bytes.len() >= 4 {
            // Most flips are caught by the CRC-32 alone; sealing the flipped
            // bytes with a fresh checksum lets them reach the field checks.
            let at = bytes.len() - 4;
            let crc = stopgo_kernel::state::crc32(&bytes[..at]);
            bytes[at..].copy_from_slice(&crc.to_le_bytes());
        }
        bytes
    };
    if let Ok(sim) = Sim::<CAP>::decode(&bytes) {
        assert_round_trip(&sim);
    }
}

/// Applies the input's remaining (offset, op) pairs to `bytes`: most ops
/// xor one byte; 0xfc, 0xfd and 0xfe write a NaN, an infinity or `u64::MAX`
/// (a counter on the brink of overflow) as 8 bytes there; 0xff truncates.
fn flip_bytes(input: &mut Input<'_>, bytes: &mut Vec<u8>) {
    let mut pairs = input.rest().len() / 3;
    while pairs > 0 && !bytes.is_empty() {
        pairs -= 1;
        let at = usize::from(input.u16()) % (bytes.len() + 8);
        let op = input.u8();
        let word = match op {
            0xfc => Some(f64::NAN.to_bits()),
            0xfd => Some(f64::INFINITY.to_bits()),
            0xfe => Some(u64::MAX),
            _ => None,
        };
        if op == 0xff {
            bytes.truncate(at.min(bytes.len()));
        } else if let Some(word) = word {
            for (i, b) in word.to_le_bytes().into_iter().enumerate() {
                if let Some(x) = bytes.get_mut(at + i) {
                    *x = b;
                }
            }
        } else if let Some(x) = bytes.get_mut(at) {
            *x ^= op;
        }
    }
}

/// Target `scenario_show`: scenario TOML -> `--set` overrides -> validation
/// -> `scenario show` -> parse again. The input is the TOML text, then after
/// a 0xff byte one `key=value` override per line. Property: no panic, and a
/// scenario that validates prints (as `stopgo scenario show` does) a TOML
/// text that parses back to the same scenario, validates, and prints the
/// same text again.
pub fn scenario_show(data: &[u8]) {
    use stopgo_host::plan::Plan;
    use stopgo_host::scenario::{Scenario, parse_key_value};

    let (toml_part, set_part) = match data.iter().position(|&b| b == 0xff) {
        Some(at) => (&data[..at], &data[at + 1..]),
        None => (data, &[][..]),
    };
    let (Ok(text), Ok(sets)) = (
        std::str::from_utf8(toml_part),
        std::str::from_utf8(set_part),
    ) else {
        return;
    };
    let mut overrides = Vec::new();
    for line in sets.lines().filter(|l| !l.is_empty()) {
        match parse_key_value(line) {
            Ok(kv) => overrides.push(kv),
            Err(_) => return,
        }
    }
    let Ok(scenario) = Scenario::from_toml(text, "fuzz") else {
        return;
    };
    let Ok(scenario) = scenario.apply_overrides(&overrides) else {
        return;
    };
    let Ok(plan) = Plan::new(&scenario) else {
        return;
    };
    let shown = match plan.scenario.to_commented_toml() {
        Ok(shown) => shown,
        Err(e) => panic!("scenario show failed on a validated scenario: {e:#}"),
    };
    let again = match Scenario::from_toml(&shown, "scenario show") {
        Ok(again) => again,
        Err(e) => panic!("scenario show printed TOML that does not parse: {e:#}\n{shown}"),
    };
    assert_eq!(
        again, plan.scenario,
        "scenario show does not round-trip:\n{shown}"
    );
    if let Err(e) = Plan::new(&again) {
        panic!("the shown scenario no longer validates: {e:#}\n{shown}");
    }
    let twice = again.to_commented_toml().expect("printed once already");
    assert_eq!(twice, shown, "scenario show is not a fixed point");
}

/// Target `fmu_deserialize`: bytes -> the FMU's state decoder (what
/// `fmi2DeSerializeFMUstate` calls). The first byte picks raw bytes (even)
/// or the serialized state of an FMU stepped a few times with byte flips
/// applied (odd). Property: decode returns an error, or an instance that
/// serializes to bytes that decode again to an instance serializing to the
/// same bytes; a decoded instance in stepComplete takes one step of tau
/// without panicking.
pub fn fmu_deserialize(data: &[u8]) {
    use stopgo_fmu::state;
    use stopgo_fmu::{Instance, Phase};

    let mut input = Input::new(data);
    let bytes = if input.u8() % 2 == 0 {
        input.rest().to_vec()
    } else {
        let mut fmu = Instance::new();
        let steps = input.u8() % 8;
        let setup = fmu.setup_experiment(0.0, None).and_then(|()| {
            fmu.enter_initialization_mode()?;
            fmu.exit_initialization_mode()
        });
        if setup.is_err() {
            return;
        }
        let tau = fmu.sim().map_or(1.5, |s| s.params().time_gap);
        for _ in 0..steps {
            let now = fmu.time();
            if fmu.do_step(now, tau).is_err() {
                return;
            }
        }
        let mut bytes = state::encode(&fmu);
        let reseal = input.u8() % 4 != 0;
        flip_bytes(&mut input, &mut bytes);
        if reseal && bytes.len() >= state::HEADER_LEN {
            // As in `state_decode`: a fresh CRC-32 of the payload (the
            // header's last 4 bytes) lets flipped fields reach their checks.
            let crc = stopgo_kernel::state::crc32(&bytes[state::HEADER_LEN..]);
            bytes[state::HEADER_LEN - 4..state::HEADER_LEN].copy_from_slice(&crc.to_le_bytes());
        }
        bytes
    };
    let Ok(mut fmu) = state::decode(&bytes) else {
        return;
    };
    let first = state::encode(&fmu);
    let back = match state::decode(&first) {
        Ok(back) => back,
        Err(e) => panic!("the FMU refused a state it serialized itself: {e}"),
    };
    assert_eq!(state::encode(&back), first, "FMU state does not round-trip");
    if fmu.phase() == Phase::StepComplete
        && let Some(tau) = fmu.sim().map(|s| s.params().time_gap)
    {
        let now = fmu.time();
        let _ = fmu.do_step(now, tau);
    }
}
