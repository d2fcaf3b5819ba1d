//! The two scenarios the harness drives through an FMU, the ring and the open
//! road, and the digests of what comes out.
//!
//! Each scenario runs its communication points once straight through, taking
//! an FMU state part way. It then replays the rest twice more: after
//! `SetFMUstate` on the same instance, and in a fresh instance from the
//! serialized bytes of that state. Both replays must give the same bits as
//! the straight run, or the scenario fails. What is printed (and compared
//! across platforms by scripts/cross.sh) is a CRC-32 of each part of the
//! output: the placement of the kinds, the trajectory before and after the
//! state was taken, the final metrics and the serialized state itself.

use crate::slave::{Slave, Value};
use std::fmt;
use std::ops::Range;

/// The FMU's default time gap, which the scenarios set explicitly: the step
/// of the kernel, so communication steps are whole multiples of it.
const TIME_GAP: f64 = 1.5;

/// Communication step lengths in time gaps, cycled: variable step sizes, as
/// a master with output intervals other than the time gap would use.
const STEP_PATTERN: [u64; 6] = [1, 1, 1, 2, 1, 3];

/// One scenario: parameters, which vehicles to read, how long, and the input.
#[derive(Debug)]
pub struct Scenario {
    /// Printed name.
    pub name: &'static str,
    /// Parameters set before initialization.
    pub parameters: Vec<(&'static str, Value)>,
    /// Vehicle numbers whose outputs are read.
    pub vehicles: Range<usize>,
    /// Communication points.
    pub points: usize,
    /// The point after which the FMU state is taken.
    pub snapshot: usize,
    /// The `leader_speed` input set before each communication step, if any.
    pub leader_speed: Option<fn(usize) -> f64>,
}

/// Kind codes of the FMU's `kind` parameter (the kernel's `VehicleKind` codes).
const MAV: i32 = 2;
const PCV: i32 = 3;

/// A dense ring of MAVs at 20 % (20 m spacing, so that waves form and the
/// guard acts).
pub fn ring() -> Scenario {
    Scenario {
        name: "ring",
        parameters: vec![
            ("road", Value::Integer(1)),
            ("vehicles", Value::Integer(60)),
            ("ring_length", Value::Real(1200.0)),
            ("kind", Value::Integer(MAV)),
            ("mpr", Value::Real(0.2)),
            ("time_gap", Value::Real(TIME_GAP)),
            ("seed_hi", Value::Integer(0)),
            ("seed_lo", Value::Integer(20_231_024)),
            ("run_index", Value::Integer(3)),
            ("warmup_steps", Value::Integer(40)),
        ],
        vehicles: 0..60,
        points: 160,
        snapshot: 90,
        leader_speed: None,
    }
}

/// The open road: 40 followers, PCVs at 25 %, behind a leader that brakes
/// hard to 3 m/s and speeds up again, set through the `leader_speed` input.
pub fn open_road() -> Scenario {
    Scenario {
        name: "open",
        parameters: vec![
            ("road", Value::Integer(0)),
            ("vehicles", Value::Integer(40)),
            ("kind", Value::Integer(PCV)),
            ("mpr", Value::Real(0.25)),
            ("time_gap", Value::Real(TIME_GAP)),
            ("seed_hi", Value::Integer(-7)),
            ("seed_lo", Value::Integer(99)),
            ("run_index", Value::Integer(1)),
            ("warmup_steps", Value::Integer(30)),
        ],
        // The leader is vehicle 0, the followers 1..=40.
        vehicles: 0..41,
        points: 140,
        snapshot: 70,
        leader_speed: Some(|point| match point {
            0..20 => 15.0,
            20..32 => 15.0 - (point - 19) as f64,
            32..60 => 3.0,
            _ => 12.0,
        }),
    }
}

/// CRC-32 of a sequence of values' bit patterns, little-endian.
#[derive(Default)]
struct Digest(crc32fast::Hasher);

impl Digest {
    fn reals(&mut self, values: &[f64]) {
        for v in values {
            // Any NaN counts as one NaN: a computed NaN's sign and payload
            // differ between x86 and ARM hardware, and the FMU documents NaN
            // only as "no value", so only NaN-ness is compared.
            let v = if v.is_nan() { f64::NAN } else { *v };
            self.0.update(&v.to_bits().to_le_bytes());
        }
    }
    fn integers(&mut self, values: &[i32]) {
        for v in values {
            self.0.update(&v.to_le_bytes());
        }
    }
    fn finish(self) -> u32 {
        self.0.finalize()
    }
}

/// What one scenario printed: digests, each over the bits of its part.
#[derive(Debug, PartialEq, Eq)]
pub struct Report {
    name: &'static str,
    vehicles: usize,
    points: usize,
    kernel_steps: u64,
    kinds: u32,
    head: u32,
    tail: u32,
    metrics: u32,
    state_bytes: usize,
    state: u32,
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} vehicles={} points={} steps={} kinds={:08x} head={:08x} tail={:08x} \
             metrics={:08x} state={}:{:08x}",
            self.name,
            self.vehicles,
            self.points,
            self.kernel_steps,
            self.kinds,
            self.head,
            self.tail,
            self.metrics,
            self.state_bytes,
            self.state
        )
    }
}

/// Kernel steps before communication point `point`: the start of its step
/// is `time = TIME_GAP * steps_before(point)`, never a running sum.
fn steps_before(point: usize) -> u64 {
    (0..point)
        .map(|i| STEP_PATTERN[i % STEP_PATTERN.len()])
        .sum()
}

impl Scenario {
    fn record_trajectory<S: Slave>(
        &self,
        slave: &mut S,
        digest: &mut Digest,
    ) -> Result<(), String> {
        for quantity in ["position", "speed", "spacing"] {
            digest.reals(&slave.vehicle_reals(quantity, self.vehicles.clone())?);
        }
        Ok(())
    }

    /// Steps through `points`, recording the trajectory after each step.
    fn run_points<S: Slave>(
        &self,
        slave: &mut S,
        points: Range<usize>,
        digest: &mut Digest,
    ) -> Result<(), String> {
        for point in points {
            if let Some(speed) = self.leader_speed {
                slave.set("leader_speed", Value::Real(speed(point)))?;
            }
            let start = steps_before(point);
            let length = steps_before(point + 1) - start;
            slave.do_step(TIME_GAP * start as f64, TIME_GAP * length as f64)?;
            self.record_trajectory(slave, digest)?;
        }
        Ok(())
    }

    fn metrics<S: Slave>(&self, slave: &mut S) -> Result<u32, String> {
        let mut digest = Digest::default();
        digest.reals(&slave.reals(&[
            "mean_speed",
            "speed_spread",
            "smallest_spacing",
            "stopped_now",
            "stopped_fraction",
        ])?);
        digest.reals(&slave.vehicle_reals("speed_std", self.vehicles.clone())?);
        digest.integers(&slave.integers(&["guard_activations", "overlaps", "steps"])?);
        Ok(digest.finish())
    }

    /// The rest of the run after the snapshot: (trajectory, metrics).
    fn tail<S: Slave>(&self, slave: &mut S) -> Result<(u32, u32), String> {
        let mut trajectory = Digest::default();
        self.run_points(slave, self.snapshot..self.points, &mut trajectory)?;
        Ok((trajectory.finish(), self.metrics(slave)?))
    }

    /// Runs the scenario on instances from `instantiate`; fails if a replay
    /// from a saved or deserialized state differs from the straight run.
    pub fn run<S: Slave>(
        &self,
        instantiate: impl Fn(&str) -> Result<S, String>,
    ) -> Result<Report, String> {
        let stop = TIME_GAP * steps_before(self.points) as f64;
        let mut a = instantiate(&format!("{}-a", self.name))?;
        for &(name, value) in &self.parameters {
            a.set(name, value)?;
        }
        a.initialize(0.0, stop)?;
        let mut kinds = Digest::default();
        kinds.integers(&a.vehicle_integers("vehicle_kind", self.vehicles.clone())?);
        // The trajectory from the initial state up to the snapshot.
        let mut head = Digest::default();
        self.record_trajectory(&mut a, &mut head)?;
        self.run_points(&mut a, 0..self.snapshot, &mut head)?;
        let saved = a.get_state()?;
        let bytes = a.serialize(saved)?;
        let straight = self.tail(&mut a)?;
        let kernel_steps = a.integers(&["steps"])?[0];

        a.set_state(saved)?;
        let restored = self.tail(&mut a)?;
        if restored != straight {
            return Err(format!(
                "{}: after setting the FMU state the run differs (trajectory, metrics {:08x?} against {:08x?})",
                self.name, restored, straight
            ));
        }
        a.terminate()?;

        let mut b = instantiate(&format!("{}-b", self.name))?;
        let state = b.deserialize(&bytes)?;
        if b.serialize(state)? != bytes {
            return Err(format!(
                "{}: a deserialized state serializes to other bytes",
                self.name
            ));
        }
        b.set_state(state)?;
        let deserialized = self.tail(&mut b)?;
        if deserialized != straight {
            return Err(format!(
                "{}: a fresh instance from the serialized state runs differently \
                 (trajectory, metrics {:08x?} against {:08x?})",
                self.name, deserialized, straight
            ));
        }
        b.terminate()?;

        let mut state_digest = Digest::default();
        state_digest.0.update(&bytes);
        Ok(Report {
            name: self.name,
            vehicles: self.vehicles.len(),
            points: self.points,
            kernel_steps: u64::try_from(kernel_steps)
                .map_err(|_| format!("{}: steps = {kernel_steps}", self.name))?,
            kinds: kinds.finish(),
            head: head.finish(),
            tail: straight.0,
            metrics: straight.1,
            state_bytes: bytes.len(),
            state: state_digest.finish(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_starts_are_whole_multiples() {
        assert_eq!(steps_before(0), 0);
        assert_eq!(steps_before(6), 9);
        assert_eq!(steps_before(7), 10);
        assert_eq!(steps_before(12), 18);
    }

    #[test]
    fn digest_sees_every_bit_but_not_nan_payloads() {
        let of = |values: &[f64]| {
            let mut d = Digest::default();
            d.reals(values);
            d.finish()
        };
        assert_ne!(of(&[1.0]), of(&[f64::from_bits(1.0f64.to_bits() + 1)]));
        assert_ne!(of(&[0.0]), of(&[-0.0]));
        assert_ne!(of(&[1.0, 2.0]), of(&[2.0, 1.0]));
        assert_eq!(of(&[f64::NAN]), of(&[-f64::NAN]));
        assert_eq!(
            of(&[f64::NAN]),
            of(&[f64::from_bits(0x7ff0_0000_0000_0001)])
        );
    }

    #[test]
    fn leader_profile_is_continuous_into_the_slow_phase() {
        let speed = open_road().leader_speed.unwrap();
        assert_eq!(speed(19), 15.0);
        assert_eq!(speed(20), 14.0);
        assert_eq!(speed(31), 3.0);
        assert_eq!(speed(32), 3.0);
    }
}
