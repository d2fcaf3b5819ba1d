//! The batch checkpoint: an append-only file of completed runs.
//!
//! A batch appends every finished run's [`RunResult`] here as it arrives, so
//! that Ctrl-C, a kill or a crash loses at most the runs in flight;
//! `--resume` reads the file back and runs only what is missing. The results
//! are stored as raw `f64` bit patterns, so a resumed batch reduces exactly
//! the same numbers as an uninterrupted one and its outputs are
//! bit-identical. Layout, all little-endian:
//!
//! ```text
//! header   magic b"STOPGOck", version u32, fingerprint u64, jobs u64, curve_len u32
//! record   tag u32 = 0x3152_554e ("NUR1"), arm u32, run u64,
//!          min_spacing f64, guard_activations u64, overlaps u64, stopped_fraction f64,
//!          curve_len x f64, FNV-1a 64 checksum of the record's preceding bytes
//! ```
//!
//! The fingerprint hashes the normalised scenario and the stopgo build, so a
//! checkpoint is never resumed into a different batch. A record cut short by
//! a kill (or failing its checksum) ends the valid part; the file is
//! truncated there and the run is simply done again. Records are written
//! with one `write` each and the file is fsynced at most every
//! [`SYNC_INTERVAL`] and at the end.

use crate::simulate::RunResult;
use anyhow::{Context, Result, bail};
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const MAGIC: [u8; 8] = *b"STOPGOck";
const VERSION: u32 = 1;
const HEADER_LEN: usize = 8 + 4 + 8 + 8 + 4;
const RECORD_TAG: u32 = 0x3152_554e;
/// Longest time between fsyncs of the checkpoint while a batch runs.
pub const SYNC_INTERVAL: Duration = Duration::from_millis(250);

/// What identifies the batch a checkpoint belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    /// Hash of the normalised scenario and the stopgo build.
    pub fingerprint: u64,
    /// Runs in the batch (arms x runs).
    pub jobs: u64,
    /// Length of every run's curve.
    pub curve_len: u32,
}

impl Header {
    fn encode(&self) -> [u8; HEADER_LEN] {
        let mut b = [0u8; HEADER_LEN];
        b[..8].copy_from_slice(&MAGIC);
        b[8..12].copy_from_slice(&VERSION.to_le_bytes());
        b[12..20].copy_from_slice(&self.fingerprint.to_le_bytes());
        b[20..28].copy_from_slice(&self.jobs.to_le_bytes());
        b[28..32].copy_from_slice(&self.curve_len.to_le_bytes());
        b
    }

    fn record_len(&self) -> usize {
        4 + 4 + 8 + 4 * 8 + self.curve_len as usize * 8 + 8
    }
}

/// FNV-1a, 64 bits: small, dependency-free and good enough to catch torn
/// or corrupted records (this is not a cryptographic check).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// One completed run as stored.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// Arm index.
    pub arm: u32,
    /// Run index.
    pub run: u64,
    /// The run's results.
    pub result: RunResult,
}

/// Encodes one record (public for tests).
pub fn encode_record(arm: u32, run: u64, r: &RunResult) -> Vec<u8> {
    let mut b = Vec::with_capacity(4 + 4 + 8 + 32 + r.curve.len() * 8 + 8);
    b.extend_from_slice(&RECORD_TAG.to_le_bytes());
    b.extend_from_slice(&arm.to_le_bytes());
    b.extend_from_slice(&run.to_le_bytes());
    b.extend_from_slice(&r.min_spacing.to_bits().to_le_bytes());
    b.extend_from_slice(&r.guard_activations.to_le_bytes());
    b.extend_from_slice(&r.overlaps.to_le_bytes());
    b.extend_from_slice(&r.stopped_fraction.to_bits().to_le_bytes());
    for v in &r.curve {
        b.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    let sum = fnv1a(&b);
    b.extend_from_slice(&sum.to_le_bytes());
    b
}

fn decode_record(b: &[u8], curve_len: usize) -> Option<Record> {
    let u32_at = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap_or([0; 4]));
    let u64_at = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().unwrap_or([0; 8]));
    let body = b.len() - 8;
    if u32_at(0) != RECORD_TAG || fnv1a(&b[..body]) != u64_at(body) {
        return None;
    }
    let curve = (0..curve_len)
        .map(|j| f64::from_bits(u64_at(48 + 8 * j)))
        .collect();
    Some(Record {
        arm: u32_at(4),
        run: u64_at(8),
        result: RunResult {
            min_spacing: f64::from_bits(u64_at(16)),
            guard_activations: u64_at(24),
            overlaps: u64_at(32),
            stopped_fraction: f64::from_bits(u64_at(40)),
            curve,
        },
    })
}

/// An open checkpoint file, appended to as runs complete.
#[derive(Debug)]
pub struct Checkpoint {
    file: File,
    path: PathBuf,
    last_sync: Instant,
    header: Header,
}

impl Checkpoint {
    /// Starts a new checkpoint at `path` (replacing any file there).
    pub fn create(path: &Path, header: Header) -> Result<Self> {
        let mut file = File::create(path)
            .with_context(|| format!("creating checkpoint {}", path.display()))?;
        file.write_all(&header.encode())
            .and_then(|()| file.sync_all())
            .with_context(|| format!("writing checkpoint {}", path.display()))?;
        Ok(Self {
            file,
            path: path.to_path_buf(),
            last_sync: Instant::now(),
            header,
        })
    }

    /// Opens an existing checkpoint for `header`'s batch, returns its valid
    /// records and truncates anything after them.
    pub fn resume(path: &Path, header: Header) -> Result<(Self, Vec<Record>)> {
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .with_context(|| format!("opening checkpoint {}", path.display()))?;
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes)
            .with_context(|| format!("reading checkpoint {}", path.display()))?;
        if bytes.len() < HEADER_LEN || bytes[..8] != MAGIC {
            bail!("{} is not a stopgo checkpoint", path.display());
        }
        let found = &bytes[..HEADER_LEN];
        if found != header.encode() {
            bail!(crate::error::InputError::new(format!(
                "checkpoint {} belongs to a different batch (another scenario, seed, runs or \
                 stopgo build): allowed is --resume with the same scenario and options, or \
                 remove the checkpoint to start over",
                path.display()
            )));
        }
        let len = header.record_len();
        let mut records = Vec::new();
        let mut valid = HEADER_LEN;
        while valid + len <= bytes.len() {
            match decode_record(&bytes[valid..valid + len], header.curve_len as usize) {
                Some(r) => records.push(r),
                None => break,
            }
            valid += len;
        }
        file.set_len(valid as u64)
            .and_then(|()| file.seek(SeekFrom::Start(valid as u64)).map(drop))
            .and_then(|()| file.sync_all())
            .with_context(|| format!("truncating checkpoint {}", path.display()))?;
        Ok((
            Self {
                file,
                path: path.to_path_buf(),
                last_sync: Instant::now(),
                header,
            },
            records,
        ))
    }

    /// Appends one completed run; fsyncs if the last sync is old enough.
    pub fn append(&mut self, arm: u32, run: u64, result: &RunResult) -> Result<()> {
        debug_assert_eq!(result.curve.len(), self.header.curve_len as usize);
        self.file
            .write_all(&encode_record(arm, run, result))
            .with_context(|| format!("appending to checkpoint {}", self.path.display()))?;
        if self.last_sync.elapsed() >= SYNC_INTERVAL {
            self.sync()?;
        }
        Ok(())
    }

    /// Forces everything written so far to disk.
    pub fn sync(&mut self) -> Result<()> {
        self.last_sync = Instant::now();
        self.file
            .sync_data()
            .with_context(|| format!("syncing checkpoint {}", self.path.display()))
    }

    /// The checkpoint's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(seed: f64) -> RunResult {
        RunResult {
            min_spacing: seed,
            guard_activations: 3,
            overlaps: 0,
            stopped_fraction: 0.1 * seed,
            curve: vec![seed, f64::NAN, -0.0],
        }
    }

    #[test]
    fn records_round_trip_and_torn_tails_are_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ck");
        let header = Header {
            fingerprint: 7,
            jobs: 10,
            curve_len: 3,
        };
        let mut ck = Checkpoint::create(&path, header).unwrap();
        ck.append(0, 0, &result(1.5)).unwrap();
        ck.append(1, 4, &result(2.5)).unwrap();
        ck.sync().unwrap();
        drop(ck);
        // A torn third record.
        let torn = encode_record(0, 1, &result(9.0));
        let mut f = OpenOptions::new().append(true).open(&path).unwrap();
        f.write_all(&torn[..torn.len() - 3]).unwrap();
        drop(f);
        let (_, records) = Checkpoint::resume(&path, header).unwrap();
        assert_eq!(records.len(), 2);
        assert_eq!(records[1].arm, 1);
        assert_eq!(records[1].run, 4);
        let bits: Vec<u64> = records[1]
            .result
            .curve
            .iter()
            .map(|v| v.to_bits())
            .collect();
        let want: Vec<u64> = result(2.5).curve.iter().map(|v| v.to_bits()).collect();
        assert_eq!(bits, want);
        let len = std::fs::metadata(&path).unwrap().len() as usize;
        assert_eq!(len, HEADER_LEN + 2 * header.record_len());
        // Another batch's header is refused.
        let other = Header {
            fingerprint: 8,
            ..header
        };
        assert!(Checkpoint::resume(&path, other).is_err());
    }
}
