//! The saved-state byte format: a complete [`Sim`] as versioned, checksummed bytes.
//!
//! The FMU's `fmi2SerializeFMUstate` writes these bytes and another process's
//! `fmi2DeSerializeFMUstate` reads them back into an identical simulation; the
//! host could checkpoint with them too. Layout, all little-endian:
//!
//! ```text
//! magic  b"STOPGOst"          8 bytes
//! version u32 = STATE_VERSION, vehicles u32
//! params: free_flow_speed f64, jam_spacing f64, time_gap f64,
//!         sigma: point count u8, MAX_SIGMA_POINTS x (speed f64, sigma f64)
//!                (unused points zero),
//!         guard mode code u8, min_spacing f64, anticipation_depth u32,
//!         group_aggregation u8
//! road: tag u8 (0 open, 1 ring), initial_spacing or length f64
//! warmup_steps u64, steps u64
//! leader_position f64, leader_speed f64, group_spacing f64, mean_spacing f64
//! noise_state 32 bytes (the xoshiro256++ words)
//! metrics: window_count u64, min_spacing_seen f64, guard_activations u64,
//!          guard_fallbacks u64, overlaps u64, stopped_vehicle_steps u64,
//!          vehicle_steps u64, wave_dx f64, wave_dt f64, wave_pairs u64
//! per vehicle: vehicle_kind u8, position f64, speed f64, spacing f64,
//!              speed_mean f64, speed_m2 f64,
//!              front_armed u8, front_time f64, front_position f64
//! crc32 u32: CRC-32 (IEEE, as zlib's) of every byte before it
//! ```
//!
//! A [`StateError`] names a field as this layout does (parameters as
//! [`Field`](crate::Field) names them).
//!
//! # Validation
//! [`Sim::decode`] accepts exactly the states a simulation can reach, so a
//! decoded simulation keeps every guarantee of a fresh one (finite state,
//! no counter overflow within [`MAX_STEPS`]), and every refusal is a
//! [`StateError`] naming the field, never a panic:
//!
//! - the frame: magic, version, vehicle count within the capacity, exact
//!   length, then the CRC-32, which refuses every error of up to 32
//!   consecutive bits (every single-bit flip among them);
//! - the parameters and road, through [`Config::validate`], and every tag;
//! - time: `steps <= MAX_STEPS`, `warmup_steps <= MAX_STEPS`;
//! - the state: every speed in `[0, free_flow_speed]`, the leader's speed
//!   as [`check_leader_speed`] allows, every position (and the leader's) in
//!   `[0, extent + steps * speed * tau]` (the bound of [`MAX_STEPS`]),
//!   spacings, group and mean spacing exactly as the positions give them,
//!   a generator state that is not all zero;
//! - the metrics, consistent with time: `vehicle_steps = steps * vehicles`,
//!   `window_count = steps - warmup_steps + 1` once the window has begun
//!   (0 before), guard activations and stopped vehicle-steps at most
//!   `vehicle_steps`, overlaps at most `(steps + 1) * vehicles`, the minimum
//!   spacing seen finite and at most every current spacing, window means in
//!   `[0, free_flow_speed]` and sums of squares in `[0, window_count *
//!   free_flow_speed^2]` (both exactly 0 before the window).

use crate::config::{
    Config, Fleet, GroupAggregation, GuardMode, MAX_SIGMA_POINTS, MAX_SPEED, MAX_STEPS, Params,
    Road, Sigma, VehicleKind, check_leader_speed,
};
use crate::error::StateError;
use crate::sim::Sim;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// Magic bytes that open every saved state.
pub const STATE_MAGIC: [u8; 8] = *b"STOPGOst";
/// The format version this kernel writes and reads (2: CRC-32, full
/// validation, guard modes, sigma tables and the wave-speed accumulators;
/// version 1 had none of them and is refused).
pub const STATE_VERSION: u32 = 2;

const SIGMA_LEN: usize = 1 + MAX_SIGMA_POINTS * 16;
const HEADER_LEN: usize =
    8 + 4 + 4 + (8 * 3 + SIGMA_LEN + 1 + 8 + 4 + 1) + (1 + 8) + 16 + 32 + 32 + 80;
const PER_VEHICLE_LEN: usize = 1 + 5 * 8 + 1 + 2 * 8;
const CRC_LEN: usize = 4;

/// Bytes needed to save a simulation of `vehicles` vehicles.
pub const fn encoded_len(vehicles: usize) -> usize {
    HEADER_LEN + vehicles * PER_VEHICLE_LEN + CRC_LEN
}

/// The CRC-32 lookup table of the reflected IEEE polynomial, built at compile time.
const CRC_TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut bit = 0;
        while bit < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            bit += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
};

/// CRC-32 of `bytes`: the IEEE 802.3 polynomial, reflected, initial value
/// and final XOR all ones (the CRC of zlib, PNG and gzip; `crc32(b"123456789")
/// = 0xCBF43926`). Written here, with a compile-time table, because the
/// kernel takes no dependency beyond its fixed four; the FMU's own state blob
/// uses it too.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c = CRC_TABLE[((c ^ u32::from(b)) & 0xff) as usize] ^ (c >> 8);
    }
    !c
}

struct Writer<'a> {
    buf: &'a mut [u8],
    at: usize,
}

impl Writer<'_> {
    fn bytes(&mut self, b: &[u8]) {
        self.buf[self.at..self.at + b.len()].copy_from_slice(b);
        self.at += b.len();
    }
    fn u8(&mut self, v: u8) {
        self.bytes(&[v]);
    }
    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
}

struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    // The caller checked the total length first, so reads stay in bounds.
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        out.copy_from_slice(&self.buf[self.at..self.at + N]);
        self.at += N;
        out
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_bits(self.u64())
    }
}

/// `Ok` when `ok`, else the error naming `field`.
fn require(ok: bool, field: &'static str, allowed: &'static str) -> Result<(), StateError> {
    if ok {
        Ok(())
    } else {
        Err(StateError::Invalid { field, allowed })
    }
}

/// Relative slack on the position bound: rounding of up to `MAX_STEPS`
/// additions of `tau * v` (1e8 steps of 2^-53 each stay below 2e-8).
const POSITION_SLACK: f64 = 1e-6;

impl<const CAP: usize> Sim<CAP> {
    /// Bytes [`encode`](Self::encode) writes for this simulation.
    pub fn encoded_len(&self) -> usize {
        encoded_len(self.vehicles())
    }

    /// Writes the complete state into `buf`; returns the bytes written.
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, StateError> {
        let len = self.encoded_len();
        if buf.len() < len {
            return Err(StateError::BadLength {
                expected: len,
                found: buf.len(),
            });
        }
        let mut w = Writer { buf, at: 0 };
        let p = &self.params;
        w.bytes(&STATE_MAGIC);
        w.u32(STATE_VERSION);
        w.u32(self.vehicles() as u32);
        w.f64(p.free_flow_speed);
        w.f64(p.jam_spacing);
        w.f64(p.time_gap);
        let sigma = p.sigma.points();
        w.u8(sigma.len() as u8);
        for i in 0..MAX_SIGMA_POINTS {
            let (speed, value) = sigma.get(i).copied().unwrap_or((0.0, 0.0));
            w.f64(speed);
            w.f64(value);
        }
        w.u8(p.guard.code());
        w.f64(p.min_spacing);
        w.u32(p.anticipation_depth as u32);
        w.u8(p.group_aggregation as u8);
        match self.road {
            Road::Open { initial_spacing } => {
                w.u8(0);
                w.f64(initial_spacing);
            }
            Road::Ring { length } => {
                w.u8(1);
                w.f64(length);
            }
        }
        w.u64(self.warmup_steps);
        w.u64(self.steps);
        w.f64(self.leader_position);
        w.f64(self.leader_speed);
        w.f64(self.group_spacing);
        w.f64(self.mean_spacing);
        w.bytes(&self.noise.state());
        let m = &self.metrics;
        w.u64(m.window_count);
        w.f64(m.min_spacing);
        w.u64(m.guard_activations);
        w.u64(m.guard_fallbacks);
        w.u64(m.overlaps);
        w.u64(m.stopped_vehicle_steps);
        w.u64(m.vehicle_steps);
        w.f64(m.wave_dx);
        w.f64(m.wave_dt);
        w.u64(m.wave_pairs);
        for i in 0..self.vehicles() {
            w.u8(self.kinds[i] as u8);
            w.f64(self.position[i]);
            w.f64(self.speed[i]);
            w.f64(self.spacing[i]);
            w.f64(m.speed_mean[i]);
            w.f64(m.speed_m2[i]);
            w.u8(u8::from(m.front_armed[i]));
            w.f64(m.front[i].time);
            w.f64(m.front[i].position);
        }
        let crc = crc32(&w.buf[..w.at]);
        w.u32(crc);
        debug_assert_eq!(w.at, len);
        Ok(len)
    }

    /// Restores a simulation saved by [`encode`](Self::encode), bit for bit,
    /// after checking the frame, the CRC-32 and every field (see the
    /// [module docs](crate::state)).
    pub fn decode(buf: &[u8]) -> Result<Self, StateError> {
        if buf.len() < 16 {
            return Err(StateError::BadLength {
                expected: encoded_len(0),
                found: buf.len(),
            });
        }
        let mut r = Reader { buf, at: 0 };
        if r.take::<8>() != STATE_MAGIC {
            return Err(StateError::BadMagic);
        }
        let version = r.u32();
        if version != STATE_VERSION {
            return Err(StateError::UnsupportedVersion { found: version });
        }
        let n = r.u32() as usize;
        if n > CAP {
            return Err(StateError::CapacityExceeded {
                vehicles: n,
                capacity: CAP,
            });
        }
        let expected = encoded_len(n);
        if buf.len() != expected {
            return Err(StateError::BadLength {
                expected,
                found: buf.len(),
            });
        }
        let (covered, stored) = buf.split_at(expected - CRC_LEN);
        let stored = u32::from_le_bytes([stored[0], stored[1], stored[2], stored[3]]);
        let computed = crc32(covered);
        if stored != computed {
            return Err(StateError::Checksum { stored, computed });
        }
        let free_flow_speed = r.f64();
        let jam_spacing = r.f64();
        let time_gap = r.f64();
        let sigma_len = usize::from(r.u8());
        let mut sigma_points = [(0.0, 0.0); MAX_SIGMA_POINTS];
        for point in &mut sigma_points {
            *point = (r.f64(), r.f64());
        }
        // The unused points are written as zero bits; anything else is refused.
        let sigma_range = "1 to MAX_SIGMA_POINTS = 16 points, unused points zero";
        let unused = sigma_points
            .get(sigma_len..)
            .ok_or(invalid("sigma", sigma_range))?;
        if unused
            .iter()
            .any(|p| p.0.to_bits() != 0 || p.1.to_bits() != 0)
        {
            return Err(invalid("sigma", sigma_range));
        }
        let sigma =
            Sigma::table(&sigma_points[..sigma_len]).map_err(|_| invalid("sigma", sigma_range))?;
        let params = Params {
            free_flow_speed,
            jam_spacing,
            time_gap,
            sigma,
            guard: GuardMode::from_code(r.u8())
                .ok_or(invalid("guard", "0 (exact), 1 (conservative) or 2 (off)"))?,
            min_spacing: r.f64(),
            anticipation_depth: r.u32() as usize,
            group_aggregation: match r.u8() {
                0 => GroupAggregation::Mean,
                1 => GroupAggregation::Min,
                _ => return Err(invalid("group_aggregation", "0 (mean) or 1 (min)")),
            },
        };
        let road = match (r.u8(), r.f64()) {
            (0, initial_spacing) => Road::Open { initial_spacing },
            (1, length) => Road::Ring { length },
            _ => return Err(invalid("road", "0 (open) or 1 (ring)")),
        };
        let warmup_steps = r.u64();
        let config = Config {
            road,
            vehicles: n,
            params,
            fleet: Fleet::default(),
            warmup_steps,
        };
        config.validate(CAP).map_err(StateError::Parameter)?;
        // Fill a fresh simulation in place: no second copy of a large one.
        let mut sim = Self::empty();
        sim.params = params;
        sim.road = road;
        sim.warmup_steps = warmup_steps;
        sim.steps = r.u64();
        sim.leader_position = r.f64();
        sim.leader_speed = r.f64();
        sim.group_spacing = r.f64();
        sim.mean_spacing = r.f64();
        let noise = r.take::<32>();
        // from_seed would silently replace an all-zero state by another one.
        require(
            noise != [0; 32],
            "noise_state",
            "a xoshiro256++ state not all zero",
        )?;
        sim.noise = Xoshiro256PlusPlus::from_seed(noise);
        let m = &mut sim.metrics;
        m.window_count = r.u64();
        m.min_spacing = r.f64();
        m.guard_activations = r.u64();
        m.guard_fallbacks = r.u64();
        m.overlaps = r.u64();
        m.stopped_vehicle_steps = r.u64();
        m.vehicle_steps = r.u64();
        m.wave_dx = r.f64();
        m.wave_dt = r.f64();
        m.wave_pairs = r.u64();
        for _ in 0..n {
            let kind = VehicleKind::from_code(r.u8())
                .ok_or(invalid("vehicle_kind", "a kind code 0 to 6"))?;
            // n <= CAP was checked above, so the pushes cannot fail.
            let _ = sim.kinds.push(kind);
            let _ = sim.position.push(r.f64());
            let _ = sim.speed.push(r.f64());
            let _ = sim.spacing.push(r.f64());
            let _ = sim.metrics.speed_mean.push(r.f64());
            let _ = sim.metrics.speed_m2.push(r.f64());
            let armed = match r.u8() {
                0 => false,
                1 => true,
                _ => return Err(invalid("front_armed", "0 or 1")),
            };
            let _ = sim.metrics.front_armed.push(armed);
            let time = r.f64();
            let position = r.f64();
            let _ = sim
                .metrics
                .front
                .push(crate::wave::Front { time, position });
        }
        sim.derive();
        sim.check(&config)?;
        Ok(sim)
    }

    /// The semantic checks of [`decode`](Self::decode) on a filled-in
    /// simulation whose parameters `config` has validated.
    fn check(&mut self, config: &Config<'_>) -> Result<(), StateError> {
        let p = self.params;
        let n = self.vehicles();
        let steps = self.steps;
        require(steps <= MAX_STEPS, "steps", "at most MAX_STEPS = 1e8")?;

        // Speeds and positions: the bounds of MAX_STEPS, for these parameters.
        let speeds_ok = self
            .speed
            .iter()
            .all(|&v| v >= 0.0 && v <= p.free_flow_speed);
        require(speeds_ok, "speed", "0 to free_flow_speed")?;
        check_leader_speed(self.leader_speed).map_err(StateError::Parameter)?;
        let extent = match self.road {
            Road::Open { initial_spacing } => n as f64 * initial_spacing,
            Road::Ring { length } => length,
        };
        let travel = steps as f64 * p.time_gap;
        let slack = 1.0 + POSITION_SLACK;
        let follower_bound = (extent + travel * p.free_flow_speed) * slack;
        let leader_bound = (extent + travel * MAX_SPEED) * slack;
        let in_bound = |x: f64, bound: f64| x >= 0.0 && x <= bound;
        require(
            self.position.iter().all(|&x| in_bound(x, follower_bound)),
            "position",
            "0 to the initial extent plus steps * time_gap * free_flow_speed",
        )?;
        require(
            in_bound(self.leader_position, leader_bound),
            "leader_position",
            "0 to the initial extent plus steps * time_gap * MAX_SPEED",
        )?;

        // Spacings and aggregates are functions of the positions: recompute
        // them and compare bits. With no partial group, the group spacing
        // keeps its initial value.
        let stored_mean = self.mean_spacing;
        let stored_group = self.group_spacing;
        // The scratch space (length n since derive) keeps the saved spacings.
        self.scratch.desired[..n].copy_from_slice(&self.spacing);
        if self.group_size == 0 {
            self.group_spacing = config.initial_spacing();
        }
        self.refresh();
        let same = self.spacing.iter().zip(&self.scratch.desired[..n]);
        require(
            same.into_iter().all(|(a, b)| a.to_bits() == b.to_bits()),
            "spacing",
            "the spacings the positions give",
        )?;
        require(
            self.mean_spacing.to_bits() == stored_mean.to_bits(),
            "mean_spacing",
            "the mean spacing the positions give",
        )?;
        require(
            self.group_spacing.to_bits() == stored_group.to_bits(),
            "group_spacing",
            "the group spacing the positions give",
        )?;

        // Counters, consistent with time; none can overflow in the steps
        // left up to MAX_STEPS.
        let m = &self.metrics;
        let vehicles = n as u64;
        require(
            Some(m.vehicle_steps) == steps.checked_mul(vehicles),
            "vehicle_steps",
            "steps * vehicles",
        )?;
        require(
            m.guard_activations <= m.vehicle_steps,
            "guard_activations",
            "at most vehicle_steps",
        )?;
        require(
            m.stopped_vehicle_steps <= m.vehicle_steps,
            "stopped_vehicle_steps",
            "at most vehicle_steps",
        )?;
        require(
            m.overlaps <= m.vehicle_steps + vehicles,
            "overlaps",
            "at most (steps + 1) * vehicles",
        )?;
        let window = if steps >= self.warmup_steps {
            steps - self.warmup_steps + 1
        } else {
            0
        };
        require(
            m.window_count == window,
            "window_count",
            "steps - warmup_steps + 1 from warmup_steps on, 0 before",
        )?;
        let min_ok = m.min_spacing.is_finite() && self.spacing.iter().all(|&s| m.min_spacing <= s);
        require(
            min_ok,
            "min_spacing_seen",
            "finite and at most every current spacing",
        )?;
        let u0 = p.free_flow_speed;
        let window_ok = if m.window_count == 0 {
            let zero = |v: &f64| v.to_bits() == 0;
            m.speed_mean.iter().all(zero) && m.speed_m2.iter().all(zero)
        } else {
            // Welford's mean of speeds in [0, u0] stays there up to an ulp,
            // and its sum of squares is at most count * u0^2 / 4.
            let max_m2 = m.window_count as f64 * u0 * u0;
            let mean_ok = |v: &f64| *v >= 0.0 && *v <= u0 * (1.0 + 1e-12);
            m.speed_mean.iter().all(mean_ok) && m.speed_m2.iter().all(|&v| v >= 0.0 && v <= max_m2)
        };
        require(
            window_ok,
            "speed_mean/speed_m2",
            "exactly 0 before the window; then means 0 to free_flow_speed and sums of squares \
             0 to window_count * free_flow_speed^2",
        )?;

        // The guard's fallbacks (at most one a step) and the wave-speed
        // accumulators (at most one pair a vehicle-step; each pair's dt lies
        // in (0, PAIR_WINDOW_STEPS * tau], its |dx| within the position bound).
        require(
            m.guard_fallbacks <= steps,
            "guard_fallbacks",
            "at most one a step",
        )?;
        require(
            m.wave_pairs <= m.vehicle_steps,
            "wave_pairs",
            "at most vehicle_steps",
        )?;
        let pairs = m.wave_pairs as f64;
        let dt_max = pairs * crate::wave::PAIR_WINDOW_STEPS * p.time_gap * slack;
        let dx_max = pairs * (follower_bound + extent);
        let wave_ok = if m.wave_pairs == 0 {
            m.wave_dt.to_bits() == 0 && m.wave_dx.to_bits() == 0
        } else {
            m.wave_dt > 0.0 && m.wave_dt <= dt_max && m.wave_dx.abs() <= dx_max
        };
        require(
            wave_ok,
            "wave_dx/wave_dt",
            "exactly 0 with no pair; then dt in (0, pairs * 3 * time_gap] and |dx| within \
             the position bound",
        )?;
        let front_time_max = travel * slack;
        let fronts_ok = m.front.iter().all(|f| {
            *f == crate::wave::NO_FRONT
                || (f.time >= 0.0
                    && f.time <= front_time_max
                    && in_bound(f.position, follower_bound))
        });
        require(
            fronts_ok,
            "front_time/front_position",
            "no front yet, or a time within the run and a position within the position bound",
        )
    }
}

fn invalid(field: &'static str, allowed: &'static str) -> StateError {
    StateError::Invalid { field, allowed }
}
