//! The saved-state byte format: a complete [`Sim`] as versioned bytes.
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
//! noise generator state 32 bytes (xoshiro256++ words)
//! metrics: window_count u64, min_spacing f64, guard_activations u64,
//!          guard_fallbacks u64, overlaps u64, stopped_vehicle_steps u64,
//!          vehicle_steps u64, wave_dx f64, wave_dt f64, wave_pairs u64
//! per vehicle: kind u8, position f64, speed f64, spacing f64,
//!              speed_mean f64, speed_m2 f64,
//!              front_armed u8, front_time f64, front_position f64
//! ```
//!
//! Decoding checks magic, version and exact length, and re-validates the
//! parameters, so corrupt bytes give a [`StateError`], never a panic.

use crate::config::{
    Config, Fleet, GroupAggregation, GuardMode, MAX_SIGMA_POINTS, Params, Road, Sigma, VehicleKind,
};
use crate::error::StateError;
use crate::sim::Sim;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// Magic bytes that open every saved state.
pub const STATE_MAGIC: [u8; 8] = *b"STOPGOst";
/// The format version this kernel writes and reads.
pub const STATE_VERSION: u32 = 2;

const SIGMA_LEN: usize = 1 + MAX_SIGMA_POINTS * 16;
const HEADER_LEN: usize =
    8 + 4 + 4 + (8 * 3 + SIGMA_LEN + 1 + 8 + 4 + 1) + (1 + 8) + 16 + 32 + 32 + 80;
const PER_VEHICLE_LEN: usize = 1 + 5 * 8 + 1 + 2 * 8;

/// Bytes needed to save a simulation of `vehicles` vehicles.
pub const fn encoded_len(vehicles: usize) -> usize {
    HEADER_LEN + vehicles * PER_VEHICLE_LEN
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
        debug_assert_eq!(w.at, len);
        Ok(len)
    }

    /// Restores a simulation saved by [`encode`](Self::encode), bit for bit.
    pub fn decode(buf: &[u8]) -> Result<Self, StateError> {
        if buf.len() < 16 {
            return Err(StateError::BadLength {
                expected: HEADER_LEN,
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
        let corrupt = |what| StateError::Corrupt { what };
        let free_flow_speed = r.f64();
        let jam_spacing = r.f64();
        let time_gap = r.f64();
        let sigma_len = usize::from(r.u8());
        let mut sigma_points = [(0.0, 0.0); MAX_SIGMA_POINTS];
        for point in &mut sigma_points {
            *point = (r.f64(), r.f64());
        }
        // The unused points are written as zero bits; anything else is corruption.
        let unused = sigma_points.get(sigma_len..).ok_or(corrupt("sigma"))?;
        if unused
            .iter()
            .any(|p| p.0.to_bits() != 0 || p.1.to_bits() != 0)
        {
            return Err(corrupt("sigma"));
        }
        let sigma = Sigma::table(&sigma_points[..sigma_len]).map_err(|_| corrupt("sigma"))?;
        let params = Params {
            free_flow_speed,
            jam_spacing,
            time_gap,
            sigma,
            guard: GuardMode::from_code(r.u8()).ok_or(corrupt("guard"))?,
            min_spacing: r.f64(),
            anticipation_depth: r.u32() as usize,
            group_aggregation: match r.u8() {
                0 => GroupAggregation::Mean,
                1 => GroupAggregation::Min,
                _ => return Err(corrupt("group_aggregation")),
            },
        };
        let road = match (r.u8(), r.f64()) {
            (0, initial_spacing) => Road::Open { initial_spacing },
            (1, length) => Road::Ring { length },
            _ => return Err(corrupt("road")),
        };
        let config = Config {
            road,
            vehicles: n,
            params,
            fleet: Fleet::default(),
            warmup_steps: 0,
        };
        config.validate(CAP).map_err(|_| corrupt("parameters"))?;
        // Fill a fresh simulation in place: no second copy of a large one.
        let mut sim = Self::empty();
        sim.params = params;
        sim.road = road;
        sim.warmup_steps = r.u64();
        sim.steps = r.u64();
        sim.leader_position = r.f64();
        sim.leader_speed = r.f64();
        sim.group_spacing = r.f64();
        sim.mean_spacing = r.f64();
        sim.noise = Xoshiro256PlusPlus::from_seed(r.take::<32>());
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
            let kind = VehicleKind::from_code(r.u8()).ok_or(corrupt("vehicle kind"))?;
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
                _ => return Err(corrupt("front_armed")),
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
        Ok(sim)
    }
}
