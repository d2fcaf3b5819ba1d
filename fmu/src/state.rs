//! The serialized FMU state: an [`Instance`] as versioned, checksummed bytes.
//!
//! `fmi2SerializeFMUstate` writes these bytes and `fmi2DeSerializeFMUstate`
//! reads them back, in this process or another, into an identical instance.
//! The kernel's own state format ([`stopgo_kernel::state`]) carries the
//! simulation; this layer adds what only the FMU knows. Layout, all
//! little-endian:
//!
//! ```text
//! header:  magic b"STOPGOfm" 8 bytes, version u32 = FMU_STATE_VERSION,
//!          payload length u64, CRC-32 (IEEE) of the payload u32
//! payload: phase u8, start_time f64, stop_time: tag u8 (0 none, 1 some) + f64 (0 if none),
//!          time f64, leader_speed f64, leader_pending u8,
//!          parameter count u32, then per parameter in table order:
//!              type tag u8 (0 Real f64, 1 Integer i32, 2 Boolean u8, 3 String u32 length + UTF-8)
//!          simulation: tag u8 (0 none, 1 some), then u32 length + kernel state bytes
//! ```
//!
//! [`decode`] is safe on any bytes (it is what a fuzz target calls): it
//! checks the magic, the version, the length and the checksum, then the
//! meaning of every field, and answers an error naming the field: the phase
//! (never fatal), finite times in order, a leader speed the input would
//! accept, each parameter's type and code, the simulation (validated by the
//! kernel's decoder) against the parameters, and the step counter against the
//! time. Nothing is half-restored.

use crate::error::{FmuError, short};
use crate::instance::{FmuSim, Instance, Parameters, Phase, phase_from_code};
use crate::variables::{self, Param, Value};
use stopgo_kernel::state::crc32;
use stopgo_kernel::{Road, Sim, check_leader_speed};

/// Magic bytes that open every serialized FMU state.
pub const FMU_STATE_MAGIC: [u8; 8] = *b"STOPGOfm";
/// The format version this FMU writes and reads (2: checksum and time).
pub const FMU_STATE_VERSION: u32 = 2;

/// Bytes before the payload: magic, version, payload length, CRC-32.
pub const HEADER_LEN: usize = 8 + 4 + 8 + 4;

/// Serializes `instance`.
pub fn encode(instance: &Instance) -> Vec<u8> {
    let mut out = Vec::with_capacity(256);
    out.extend_from_slice(&FMU_STATE_MAGIC);
    out.extend_from_slice(&FMU_STATE_VERSION.to_le_bytes());
    out.extend_from_slice(&0u64.to_le_bytes()); // payload length, patched below
    out.extend_from_slice(&0u32.to_le_bytes()); // CRC-32, patched below
    out.push(instance.phase as u8);
    put_f64(&mut out, instance.start_time);
    out.push(u8::from(instance.stop_time.is_some()));
    put_f64(&mut out, instance.stop_time.unwrap_or(0.0));
    put_f64(&mut out, instance.time);
    put_f64(&mut out, instance.leader_speed);
    out.push(u8::from(instance.leader_pending));
    out.extend_from_slice(&(Param::ALL.len() as u32).to_le_bytes());
    for p in Param::ALL {
        match instance.parameters.get(p) {
            Value::Real(v) => {
                out.push(0);
                put_f64(&mut out, *v);
            }
            Value::Integer(v) => {
                out.push(1);
                out.extend_from_slice(&v.to_le_bytes());
            }
            Value::Boolean(v) => {
                out.push(2);
                out.push(u8::from(*v));
            }
            Value::String(s) => {
                out.push(3);
                out.extend_from_slice(&(s.len() as u32).to_le_bytes());
                out.extend_from_slice(s.as_bytes());
            }
        }
    }
    match &instance.sim {
        None => out.push(0),
        Some(sim) => {
            out.push(1);
            let len = sim.encoded_len();
            out.extend_from_slice(&(len as u32).to_le_bytes());
            let at = out.len();
            out.resize(at + len, 0);
            if sim.encode(&mut out[at..]).is_err() {
                unreachable!("the buffer was sized with encoded_len");
            }
        }
    }
    let payload_len = (out.len() - HEADER_LEN) as u64;
    out[12..20].copy_from_slice(&payload_len.to_le_bytes());
    let crc = crc32(&out[HEADER_LEN..]);
    out[20..24].copy_from_slice(&crc.to_le_bytes());
    out
}

struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

fn invalid(field: &str, why: impl std::fmt::Display) -> FmuError {
    FmuError::StateFormat(format!("field {field} {why}"))
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, field: &str) -> Result<&'a [u8], FmuError> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| invalid(field, "is cut off: the payload ends before it"))?;
        let s = &self.buf[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn array<const N: usize>(&mut self, field: &str) -> Result<[u8; N], FmuError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N, field)?);
        Ok(a)
    }
    fn u8(&mut self, field: &str) -> Result<u8, FmuError> {
        Ok(self.array::<1>(field)?[0])
    }
    fn flag(&mut self, field: &str) -> Result<bool, FmuError> {
        match self.u8(field)? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(invalid(
                field,
                format_args!("= {v} is invalid: allowed is 0 or 1"),
            )),
        }
    }
    fn u32(&mut self, field: &str) -> Result<u32, FmuError> {
        Ok(u32::from_le_bytes(self.array(field)?))
    }
    fn f64(&mut self, field: &str) -> Result<f64, FmuError> {
        Ok(f64::from_le_bytes(self.array(field)?))
    }
    fn finite(&mut self, field: &str) -> Result<f64, FmuError> {
        let v = self.f64(field)?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(invalid(
                field,
                format_args!("= {} is invalid: allowed is a finite number", short(v)),
            ))
        }
    }
}

fn put_f64(out: &mut Vec<u8>, v: f64) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// Restores an instance serialized by [`encode`]. Safe on any bytes: never
/// panics, and refuses whatever [`encode`] could not have written for a
/// valid instance, naming the field.
pub fn decode(buf: &[u8]) -> Result<Instance, FmuError> {
    if buf.len() < HEADER_LEN {
        return Err(FmuError::StateFormat(format!(
            "{} bytes is shorter than the {HEADER_LEN}-byte header",
            buf.len()
        )));
    }
    let (header, payload) = buf.split_at(HEADER_LEN);
    if header[..8] != FMU_STATE_MAGIC {
        return Err(FmuError::StateFormat("bad magic bytes".to_owned()));
    }
    let word = |at: usize| {
        u32::from_le_bytes([header[at], header[at + 1], header[at + 2], header[at + 3]])
    };
    let version = word(8);
    if version != FMU_STATE_VERSION {
        return Err(FmuError::StateFormat(format!(
            "version {version} is not supported: allowed is {FMU_STATE_VERSION}"
        )));
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&header[12..20]);
    let announced = u64::from_le_bytes(len);
    if announced != payload.len() as u64 {
        return Err(FmuError::StateFormat(format!(
            "the header announces a {announced}-byte payload but {} bytes follow it",
            payload.len()
        )));
    }
    let (stored, computed) = (word(20), crc32(payload));
    if stored != computed {
        return Err(FmuError::StateFormat(format!(
            "checksum mismatch: the header holds CRC-32 {stored:08x}, the payload has \
             {computed:08x} (the bytes were changed or cut)"
        )));
    }
    decode_payload(payload)
}

fn decode_payload(payload: &[u8]) -> Result<Instance, FmuError> {
    let mut r = Reader {
        buf: payload,
        at: 0,
    };
    let code = r.u8("phase")?;
    let phase = match phase_from_code(code) {
        Some(Phase::Fatal) => {
            return Err(invalid(
                "phase",
                "= fatal is invalid: a fatal instance has no state to restore",
            ));
        }
        Some(p) => p,
        None => {
            return Err(invalid(
                "phase",
                format_args!("= {code} is invalid: allowed are the codes of the FMI states"),
            ));
        }
    };
    let start_time = r.finite("start_time")?;
    let has_stop = r.flag("stop_time tag")?;
    let stop = r.f64("stop_time")?;
    let stop_time = if has_stop {
        if !(stop.is_finite() && stop >= start_time) {
            return Err(invalid(
                "stop_time",
                format_args!(
                    "= {} is invalid: allowed is finite and >= start_time = {}",
                    short(stop),
                    short(start_time)
                ),
            ));
        }
        Some(stop)
    } else {
        if stop.to_bits() != 0 {
            return Err(invalid(
                "stop_time",
                "is invalid: allowed is 0 when no stop time is set",
            ));
        }
        None
    };
    let time = r.finite("time")?;
    if time < start_time {
        return Err(invalid(
            "time",
            format_args!(
                "= {} is invalid: allowed is >= start_time = {}",
                short(time),
                short(start_time)
            ),
        ));
    }
    let leader_speed = r.f64("leader_speed")?;
    check_leader_speed(leader_speed).map_err(|_| {
        invalid(
            "leader_speed",
            format_args!(
                "= {} is invalid: allowed is finite and >= 0",
                short(leader_speed)
            ),
        )
    })?;
    let leader_pending = r.flag("leader_pending")?;
    let count = r.u32("parameter count")?;
    if count as usize != Param::ALL.len() {
        return Err(invalid(
            "parameter count",
            format_args!("= {count} is invalid: allowed is {}", Param::ALL.len()),
        ));
    }
    let mut parameters = Parameters::default();
    for p in Param::ALL {
        let var = variables::parameter(p);
        let name = var.name.as_str();
        let value = match r.u8(name)? {
            0 => Value::Real(r.f64(name)?),
            1 => Value::Integer(i32::from_le_bytes(r.array(name)?)),
            2 => Value::Boolean(r.flag(name)?),
            3 => {
                let len = r.u32(name)? as usize;
                let text = std::str::from_utf8(r.take(len, name)?)
                    .map_err(|_| invalid(name, "is not UTF-8"))?;
                if text.contains('\0') {
                    return Err(invalid(name, "contains NUL"));
                }
                Value::String(text.to_owned())
            }
            t => {
                return Err(invalid(
                    name,
                    format_args!("has type tag {t}: allowed are 0 to 3"),
                ));
            }
        };
        if value.access() != var.value_type.access() {
            return Err(invalid(
                name,
                format_args!("is not {}", var.value_type.access().name()),
            ));
        }
        parameters
            .set(p, value)
            .map_err(|e| invalid(name, format_args!("is invalid: {e}")))?;
    }
    let sim = if r.flag("simulation tag")? {
        let len = r.u32("simulation length")? as usize;
        let sim: FmuSim = Sim::decode(r.take(len, "simulation")?)
            .map_err(|e| invalid("simulation", format_args!("is invalid: {e}")))?;
        Some(Box::new(sim))
    } else {
        None
    };
    if r.at != payload.len() {
        return Err(FmuError::StateFormat(format!(
            "{} trailing bytes after the simulation",
            payload.len() - r.at
        )));
    }
    let instance = Instance {
        phase,
        parameters,
        leader_speed,
        leader_pending,
        start_time,
        stop_time,
        time,
        sim,
    };
    check_consistency(&instance)?;
    Ok(instance)
}

/// The checks that relate fields to each other.
fn check_consistency(inst: &Instance) -> Result<(), FmuError> {
    let initialized = matches!(inst.phase, Phase::StepComplete | Phase::Terminated);
    let Some(sim) = inst.sim.as_deref() else {
        if initialized {
            return Err(invalid(
                "simulation",
                format_args!(
                    "is missing: an instance in state {} has one",
                    inst.phase.name()
                ),
            ));
        }
        if inst.time != inst.start_time || inst.leader_pending {
            return Err(invalid(
                "time",
                "is invalid: allowed is start_time and no pending input before initialization",
            ));
        }
        return Ok(());
    };
    if inst.phase == Phase::Instantiated {
        return Err(invalid(
            "simulation",
            "is invalid: an instance in state instantiated has none",
        ));
    }
    // The simulation must be the one these parameters describe.
    let fresh = inst
        .parameters
        .build_sim()
        .map_err(|e| invalid("parameters", format_args!("are invalid: {e}")))?;
    let same = sim.params() == fresh.params()
        && sim.road() == fresh.road()
        && sim.vehicles() == fresh.vehicles()
        && sim.warmup_steps() == fresh.warmup_steps()
        && sim.kinds() == fresh.kinds();
    if !same {
        return Err(invalid(
            "simulation",
            "does not match the parameters (road, vehicles, model parameters, warm-up or kinds)",
        ));
    }
    let tau = sim.params().time_gap;
    let reached = inst.instants_reached(inst.time, tau);
    if sim.steps() as f64 != reached {
        return Err(invalid(
            "steps",
            format_args!(
                "= {} is invalid: the time {} has reached {} kernel instants",
                sim.steps(),
                short(inst.time),
                short(reached)
            ),
        ));
    }
    let before_stop = inst
        .stop_time
        .is_none_or(|stop| inst.time <= stop + inst.slack(stop, tau));
    if let (false, Some(stop)) = (before_stop, inst.stop_time) {
        return Err(invalid(
            "time",
            format_args!(
                "= {} is invalid: allowed is at most stop_time = {}",
                short(inst.time),
                short(stop)
            ),
        ));
    }
    let open = matches!(sim.road(), Road::Open { .. });
    if !open && inst.leader_pending {
        return Err(invalid(
            "leader_pending",
            "is invalid: the ring has no leader input to wait for",
        ));
    }
    if open && !inst.leader_pending && sim.leader_speed().to_bits() != inst.leader_speed.to_bits() {
        return Err(invalid(
            "leader_speed",
            format_args!(
                "= {} is not the simulation's leader speed {}",
                short(inst.leader_speed),
                short(sim.leader_speed())
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stepped(road: i32) -> Instance {
        let mut inst = Instance::new();
        inst.set(Param::Road.index() as u32, Value::Integer(road))
            .unwrap();
        inst.set(Param::Vehicles.index() as u32, Value::Integer(12))
            .unwrap();
        inst.set(Param::RingLength.index() as u32, Value::Real(300.0))
            .unwrap();
        inst.setup_experiment(2.0, Some(100.0)).unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
        inst.do_step(2.0, 15.0).unwrap();
        inst.do_step(17.0, 0.7).unwrap();
        inst
    }

    /// `bytes` with its payload patched by `edit` and the checksum
    /// recomputed, so that only the meaning of the fields is wrong.
    fn crafted(bytes: &[u8], edit: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
        let mut b = bytes.to_vec();
        edit(&mut b);
        let payload_len = (b.len() - HEADER_LEN) as u64;
        b[12..20].copy_from_slice(&payload_len.to_le_bytes());
        let crc = crc32(&b[HEADER_LEN..]);
        b[20..24].copy_from_slice(&crc.to_le_bytes());
        b
    }

    // Payload offsets of the leading fields (see the module docs).
    const PHASE: usize = HEADER_LEN;
    const START: usize = PHASE + 1;
    const STOP_TAG: usize = START + 8;
    const STOP: usize = STOP_TAG + 1;
    const TIME: usize = STOP + 8;
    const LEADER: usize = TIME + 8;
    const PENDING: usize = LEADER + 8;

    #[test]
    fn crc32_is_the_ieee_crc() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn round_trip_is_exact_and_continues_identically() {
        for road in [0, 1] {
            let mut a = stepped(road);
            let bytes = encode(&a);
            let mut b = decode(&bytes).unwrap();
            assert_eq!(a, b);
            a.do_step(17.7, 30.0).unwrap();
            b.do_step(17.7, 30.0).unwrap();
            assert_eq!(a, b);
        }
        let fresh = Instance::new();
        assert_eq!(decode(&encode(&fresh)).unwrap(), fresh);
        let mut init = Instance::new();
        init.enter_initialization_mode().unwrap();
        init.get(
            crate::variables::vehicle_vr(crate::variables::VehicleQuantity::Speed, 1),
            crate::variables::AccessType::Real,
        )
        .unwrap();
        assert_eq!(decode(&encode(&init)).unwrap(), init);
    }

    #[test]
    fn every_single_bit_flip_is_refused() {
        for road in [0, 1] {
            let bytes = encode(&stepped(road));
            for bit in 0..bytes.len() * 8 {
                let mut b = bytes.clone();
                b[bit / 8] ^= 1 << (bit % 8);
                assert!(
                    decode(&b).is_err(),
                    "road {road}: flip of bit {bit} accepted"
                );
            }
        }
    }

    #[test]
    fn cut_or_extended_bytes_are_refused() {
        let bytes = encode(&stepped(0));
        for cut in 0..bytes.len() {
            assert!(decode(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(decode(&longer).is_err());
        let e = decode(&crafted(&bytes, |b| b.push(0))).unwrap_err();
        assert!(e.to_string().contains("1 trailing bytes"), "{e}");
        let mut bad = bytes.clone();
        bad[8] = 9;
        assert!(decode(&bad).unwrap_err().to_string().contains("version 9"));
        let mut bad = bytes.clone();
        bad[HEADER_LEN + 40] ^= 4;
        assert!(
            decode(&bad)
                .unwrap_err()
                .to_string()
                .contains("checksum mismatch")
        );
    }

    fn refused(bytes: &[u8], edit: impl FnOnce(&mut Vec<u8>), field: &str) {
        let e = decode(&crafted(bytes, edit)).unwrap_err();
        let text = e.to_string();
        assert!(
            text.starts_with("not a valid stopgo FMU state: field ") && text.contains(field),
            "{field}: {text}"
        );
    }

    fn put(b: &mut [u8], at: usize, v: f64) {
        b[at..at + 8].copy_from_slice(&v.to_le_bytes());
    }

    #[test]
    fn crafted_states_are_refused_naming_the_field() {
        let bytes = encode(&stepped(0));
        refused(&bytes, |b| b[PHASE] = Phase::Fatal as u8, "phase = fatal");
        refused(&bytes, |b| b[PHASE] = 3, "phase = 3");
        refused(
            &bytes,
            |b| b[PHASE] = Phase::Instantiated as u8,
            "simulation",
        );
        for v in [f64::NAN, f64::INFINITY] {
            refused(&bytes, |b| put(b, START, v), "start_time");
            refused(&bytes, |b| put(b, TIME, v), "time");
            refused(&bytes, |b| put(b, STOP, v), "stop_time");
        }
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1.0] {
            refused(&bytes, |b| put(b, LEADER, v), "leader_speed");
        }
        // A leader speed the input accepts, but not the simulation's.
        refused(&bytes, |b| put(b, LEADER, 1.0), "leader_speed = 1");
        refused(&bytes, |b| put(b, STOP, 1.0), "stop_time = 1 is invalid");
        refused(&bytes, |b| b[STOP_TAG] = 2, "stop_time tag");
        refused(&bytes, |b| b[STOP_TAG] = 0, "stop_time");
        refused(&bytes, |b| put(b, TIME, 1.0), "time = 1 is invalid");
        // Counters consistent with time: one step more or less of time.
        refused(&bytes, |b| put(b, TIME, 17.7 + 1.5), "steps = 10");
        refused(&bytes, |b| put(b, TIME, 17.7 - 1.5), "steps = 10");
        refused(&bytes, |b| put(b, TIME, 120.0), "steps");
        refused(&bytes, |b| b[PENDING] = 2, "leader_pending");
        let ring = encode(&stepped(1));
        refused(&ring, |b| b[PENDING] = 1, "leader_pending");
    }

    #[test]
    fn an_all_zero_generator_is_refused() {
        // Where the kernel keeps its generator state: the bytes in which two
        // fresh all-HV roads of different seeds differ (everything else, the
        // placement included, is equal), up to the kernel's trailing CRC.
        let blob = |seed: i32| {
            let mut inst = Instance::new();
            inst.set(Param::SeedLo.index() as u32, Value::Integer(seed))
                .unwrap();
            inst.enter_initialization_mode().unwrap();
            inst.exit_initialization_mode().unwrap();
            let sim = inst.sim().unwrap();
            let mut b = vec![0; sim.encoded_len()];
            sim.encode(&mut b).unwrap();
            (inst, b)
        };
        let (inst, a) = blob(1);
        let mut differs = Vec::new();
        for seed in [2, 3, 4] {
            let (_, b) = blob(seed);
            differs.extend((0..a.len() - 4).filter(|&i| a[i] != b[i]));
        }
        let (first, last) = (
            *differs.iter().min().unwrap(),
            *differs.iter().max().unwrap(),
        );
        assert_eq!(last - first + 1, 32, "the generator is 32 bytes");
        let mut kernel = a.clone();
        kernel[first..=last].fill(0);
        let n = kernel.len();
        let crc = crc32(&kernel[..n - 4]);
        kernel[n - 4..].copy_from_slice(&crc.to_le_bytes());
        let bytes = encode(&inst);
        let at = bytes.len() - n;
        assert_eq!(&bytes[at..], &a[..]);
        let e = decode(&crafted(&bytes, |b| b[at..].copy_from_slice(&kernel))).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("not a valid stopgo FMU state: field simulation is invalid"),
            "{e}"
        );
        assert!(e.to_string().contains("noise"), "{e}");
    }

    #[test]
    fn parameters_are_checked_against_the_table_and_the_simulation() {
        let bytes = encode(&stepped(0));
        // The first parameter (road) is an Integer code: tag 1 + i32.
        let road = PENDING + 1 + 4;
        refused(&bytes, |b| b[road + 1] = 7, "road");
        refused(&bytes, |b| b[road] = 0, "road");
        // Vehicles (Integer) 12 -> 13: the simulation no longer matches.
        let vehicles = road + 5;
        refused(
            &bytes,
            |b| b[vehicles + 1] = 13,
            "simulation does not match",
        );
        // Vehicles 12 -> 0: the parameters build no simulation.
        refused(
            &bytes,
            |b| b[vehicles + 1] = 0,
            "parameters are invalid: vehicles = 0",
        );
        refused(&bytes, |b| b[road - 4] = 9, "parameter count");
    }
}
