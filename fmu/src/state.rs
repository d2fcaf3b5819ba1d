//! The serialized FMU state: an [`Instance`] as versioned bytes.
//!
//! `fmi2SerializeFMUstate` writes these bytes and `fmi2DeSerializeFMUstate`
//! reads them back, in this process or another, into an identical instance.
//! The kernel's own state format ([`stopgo_kernel::state`]) carries the
//! simulation; this layer adds what only the FMU knows. Layout, all
//! little-endian:
//!
//! ```text
//! magic b"STOPGOfm" 8 bytes, version u32 = FMU_STATE_VERSION, total length u64
//! phase u8, start_time f64, stop_time: tag u8 (0 none, 1 some) + f64,
//! leader_speed input: tag u8 + f64
//! parameter count u32, then per parameter in table order:
//!     type tag u8 (0 Real f64, 1 Integer i32, 2 Boolean u8, 3 String u32 length + UTF-8)
//! simulation: tag u8 (0 none, 1 some), then u32 length + kernel state bytes
//! ```
//!
//! Reading checks the magic, the version, the total length, each parameter's
//! type against the variable table, and that the simulation matches the
//! parameters, so foreign or corrupt bytes give an error, never a panic or a
//! half-restored instance.

use crate::error::FmuError;
use crate::instance::{FmuSim, Instance, Parameters, phase_from_code};
use crate::variables::{self, Param, Value};
use stopgo_kernel::Sim;

/// Magic bytes that open every serialized FMU state.
pub const FMU_STATE_MAGIC: [u8; 8] = *b"STOPGOfm";
/// The format version this FMU writes and reads.
pub const FMU_STATE_VERSION: u32 = 1;

const HEADER_LEN: usize = 8 + 4 + 8;

/// Serializes `instance`.
pub fn encode(instance: &Instance) -> Vec<u8> {
    let mut out = Vec::with_capacity(256);
    out.extend_from_slice(&FMU_STATE_MAGIC);
    out.extend_from_slice(&FMU_STATE_VERSION.to_le_bytes());
    out.extend_from_slice(&0u64.to_le_bytes()); // total length, patched below
    out.push(instance.phase as u8);
    put_f64(&mut out, instance.start_time);
    put_option(&mut out, instance.stop_time);
    put_option(&mut out, instance.leader_speed);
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
    let total = out.len() as u64;
    out[12..20].copy_from_slice(&total.to_le_bytes());
    out
}

struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], FmuError> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| FmuError::StateFormat("truncated".to_owned()))?;
        let s = &self.buf[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn array<const N: usize>(&mut self) -> Result<[u8; N], FmuError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    fn u8(&mut self) -> Result<u8, FmuError> {
        Ok(self.array::<1>()?[0])
    }
    fn u32(&mut self) -> Result<u32, FmuError> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    fn f64(&mut self) -> Result<f64, FmuError> {
        Ok(f64::from_le_bytes(self.array()?))
    }
    fn option(&mut self, what: &str) -> Result<Option<f64>, FmuError> {
        match self.u8()? {
            0 => {
                self.f64()?;
                Ok(None)
            }
            1 => Ok(Some(self.f64()?)),
            _ => Err(FmuError::StateFormat(format!("bad {what} tag"))),
        }
    }
}

fn put_f64(out: &mut Vec<u8>, v: f64) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_option(out: &mut Vec<u8>, v: Option<f64>) {
    out.push(u8::from(v.is_some()));
    put_f64(out, v.unwrap_or(0.0));
}

/// Restores an instance serialized by [`encode`].
pub fn decode(buf: &[u8]) -> Result<Instance, FmuError> {
    let bad = |what: &str| FmuError::StateFormat(what.to_owned());
    if buf.len() < HEADER_LEN {
        return Err(FmuError::StateFormat(format!(
            "{} bytes is shorter than the {HEADER_LEN}-byte header",
            buf.len()
        )));
    }
    let mut r = Reader { buf, at: 0 };
    if r.array::<8>()? != FMU_STATE_MAGIC {
        return Err(bad("bad magic bytes"));
    }
    let version = r.u32()?;
    if version != FMU_STATE_VERSION {
        return Err(FmuError::StateFormat(format!(
            "version {version} is not supported: allowed is {FMU_STATE_VERSION}"
        )));
    }
    let total = u64::from_le_bytes(r.array()?);
    if total != buf.len() as u64 {
        return Err(FmuError::StateFormat(format!(
            "the header announces {total} bytes but {} were given",
            buf.len()
        )));
    }
    let phase = phase_from_code(r.u8()?).ok_or_else(|| bad("bad phase"))?;
    let start_time = r.f64()?;
    let stop_time = r.option("stop_time")?;
    let leader_speed = r.option("leader_speed")?;
    if r.u32()? as usize != Param::ALL.len() {
        return Err(bad("wrong number of parameters"));
    }
    let mut parameters = Parameters::default();
    for p in Param::ALL {
        let value = match r.u8()? {
            0 => Value::Real(r.f64()?),
            1 => Value::Integer(i32::from_le_bytes(r.array()?)),
            2 => Value::Boolean(match r.u8()? {
                0 => false,
                1 => true,
                _ => return Err(bad("bad Boolean")),
            }),
            3 => {
                let len = r.u32()? as usize;
                let text = std::str::from_utf8(r.take(len)?).map_err(|_| bad("bad UTF-8"))?;
                Value::String(text.to_owned())
            }
            _ => return Err(bad("bad parameter type tag")),
        };
        let var = variables::parameter(p);
        if value.access() != var.value_type.access() {
            return Err(FmuError::StateFormat(format!(
                "parameter {} is not {}",
                var.name,
                var.value_type.access().name()
            )));
        }
        parameters.set(p, value)?;
    }
    let sim = match r.u8()? {
        0 => None,
        1 => {
            let len = r.u32()? as usize;
            let sim: FmuSim = Sim::decode(r.take(len)?)?;
            // The simulation must be the one these parameters describe.
            let fresh = parameters.build_sim()?;
            let same = sim.params() == fresh.params()
                && sim.road() == fresh.road()
                && sim.vehicles() == fresh.vehicles()
                && sim.warmup_steps() == fresh.warmup_steps();
            if !same {
                return Err(bad("the simulation does not match the parameters"));
            }
            Some(Box::new(sim))
        }
        _ => return Err(bad("bad simulation tag")),
    };
    if r.at != buf.len() {
        return Err(bad("trailing bytes"));
    }
    if sim.is_none()
        && matches!(
            phase,
            crate::instance::Phase::StepComplete | crate::instance::Phase::Terminated
        )
    {
        return Err(bad("an initialized state without a simulation"));
    }
    Ok(Instance {
        phase,
        parameters,
        leader_speed,
        start_time,
        stop_time,
        sim,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stepped() -> Instance {
        let mut inst = Instance::new();
        inst.set(Param::Vehicles.index() as u32, Value::Integer(20))
            .unwrap();
        inst.set(
            Param::Positions.index() as u32,
            Value::String(String::new()),
        )
        .unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
        inst.do_step(0.0, 15.0).unwrap();
        inst
    }

    #[test]
    fn round_trip_is_exact_and_continues_identically() {
        let mut a = stepped();
        let bytes = encode(&a);
        let mut b = decode(&bytes).unwrap();
        assert_eq!(a, b);
        a.do_step(15.0, 30.0).unwrap();
        b.do_step(15.0, 30.0).unwrap();
        assert_eq!(a, b);
        let fresh = Instance::new();
        assert_eq!(decode(&encode(&fresh)).unwrap(), fresh);
    }

    #[test]
    fn corrupt_bytes_are_refused() {
        let bytes = encode(&stepped());
        for cut in [0, 5, 19, 20, 40, bytes.len() - 1] {
            assert!(decode(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        let mut bad = bytes.clone();
        bad[0] ^= 1;
        assert!(decode(&bad).unwrap_err().to_string().contains("magic"));
        let mut bad = bytes.clone();
        bad[8] = 9;
        assert!(decode(&bad).unwrap_err().to_string().contains("version 9"));
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(decode(&longer).is_err());
        // Flip every byte in turn: never a panic.
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0xA5;
            let _ = decode(&b);
        }
    }
}
