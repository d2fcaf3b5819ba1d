//! The batch checkpoint: an append-only file of completed runs, owned by
//! one process at a time.
//!
//! A batch appends every finished run's [`RunResult`] here as it arrives, so
//! that Ctrl-C, a kill or a crash loses at most the runs in flight;
//! `--resume` reads the file back and runs only what is missing. A finished
//! shard keeps the same file as its result (`shard.stopgo`), which
//! `stopgo merge` reads back. The results are stored as raw `f64` bit
//! patterns, so a resumed or merged batch reduces exactly the same numbers
//! as an uninterrupted one and its outputs are bit-identical.
//!
//! Ownership: the file is created exclusively (never truncated over another
//! process's work) and an advisory lock (`flock`, through `fs4`) is held on
//! it for the batch's life, released when the [`Checkpoint`] is dropped or
//! [`finish`](Checkpoint::finish)ed. A second writer, or a `--resume` while
//! the batch still runs, is refused naming the process recorded as the
//! holder. The header carries the batch identity ([`Identity`]: the
//! canonical scenario with its seed and runs, the stopgo build with a dirty
//! flag, the kernel capacity) in full, so a refusal names what differs.
//! Layout, all little-endian:
//!
//! ```text
//! header   magic b"STOPGOck", version u32 = 3, writer [u8; 64] (who holds the file,
//!          UTF-8, NUL-padded), identity hash u64, units u64, curve_len u32,
//!          shard index u32, shard count u32, identity length u32, identity bytes,
//!          FNV-1a 64 of the header's bytes from the identity hash on
//! record   tag u32 = 0x3152_554e ("NUR1"), arm u32, run u64,
//!          min_spacing f64, guard_activations u64, overlaps u64, stopped_fraction f64,
//!          guard_fallbacks u64, wave_speed f64 (m/s; NaN when the run had no wave),
//!          curve_len x f64, FNV-1a 64 checksum of the record's preceding bytes
//! ```
//!
//! A file without a complete header (a process killed as it created the
//! file) counts as no checkpoint. A record cut short by a kill (or failing
//! its checksum) ends the valid part; the file is truncated there and the run
//! is simply done again. Records are written with one `write` each and the
//! file is fsynced at most every [`SYNC_INTERVAL`] and at the end.

use crate::error::InputError;
use crate::simulate::RunResult;
use anyhow::{Context, Result, bail};
use fs4::{FileExt, TryLockError};
use std::fs::{File, OpenOptions};
use std::io::{ErrorKind, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const MAGIC: [u8; 8] = *b"STOPGOck";
const VERSION: u32 = 3;
const WRITER_LEN: usize = 64;
/// Offset of the writer field, and of the hashed part after it.
const WRITER_AT: usize = 12;
const FIXED_LEN: usize = WRITER_AT + WRITER_LEN + 8 + 8 + 4 + 4 + 4 + 4;
const RECORD_TAG: u32 = 0x3152_554e;
/// Longest time between fsyncs of the checkpoint while a batch runs.
pub const SYNC_INTERVAL: Duration = Duration::from_millis(250);

/// FNV-1a, 64 bits: small, dependency-free and good enough to catch torn
/// or corrupted records and to name a batch (this is not a cryptographic
/// check; the identity itself is stored and compared in full).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// What makes two batches the same batch: a small TOML document holding
/// the stopgo build (with its dirty flag), the kernel capacity and the
/// canonical scenario (which includes the seed and the runs). Thread
/// counts, output folders and shards are not part of it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Identity(String);

impl Identity {
    /// The identity of a batch of `scenario_toml` (the normalised scenario
    /// as TOML) built by `build` on a kernel of `capacity` vehicles.
    pub fn new(scenario_toml: &str, build: &str, capacity: usize) -> Self {
        let mut t = toml::Table::new();
        t.insert("build".into(), build.into());
        t.insert("capacity".into(), (capacity as i64).into());
        t.insert("scenario".into(), scenario_toml.into());
        Self(toml::to_string(&t).unwrap_or_default())
    }

    /// The identity's text, as stored.
    pub fn text(&self) -> &str {
        &self.0
    }

    /// Its 64-bit hash, as printed (`0123456789abcdef`).
    pub fn hash(&self) -> u64 {
        fnv1a(self.0.as_bytes())
    }

    /// The batch's scenario, as TOML.
    pub fn scenario_toml(&self) -> String {
        self.field("scenario").unwrap_or_default()
    }

    fn field(&self, key: &str) -> Option<String> {
        let t: toml::Table = self.0.parse().ok()?;
        t.get(key).and_then(|v| v.as_str()).map(str::to_string)
    }

    /// What differs from `other`, field by field (`seed = 1 here, 2 there`),
    /// at most a few fields, each value cut short.
    pub fn difference(&self, other: &Self, here: &str, there: &str) -> String {
        let flat = |id: &Self| -> Vec<(String, String)> {
            let mut out = Vec::new();
            if let Ok(t) = id.0.parse::<toml::Table>() {
                for (k, v) in &t {
                    if k == "scenario" {
                        continue;
                    }
                    out.push((k.clone(), v.to_string()));
                }
            }
            if let Ok(s) = id.scenario_toml().parse::<toml::Table>() {
                for (k, v) in &s {
                    out.push((k.clone(), v.to_string()));
                }
            }
            out
        };
        let (a, b) = (flat(self), flat(other));
        let mut keys: Vec<&String> = a.iter().chain(&b).map(|(k, _)| k).collect();
        keys.sort();
        keys.dedup();
        let get = |list: &[(String, String)], k: &str| {
            list.iter()
                .find(|(key, _)| key == k)
                .map_or_else(|| "(unset)".to_string(), |(_, v)| cut(v))
        };
        let diffs: Vec<String> = keys
            .iter()
            .filter(|k| get(&a, k) != get(&b, k))
            .map(|k| format!("{k} = {} {here}, {} {there}", get(&a, k), get(&b, k)))
            .collect();
        match diffs.len() {
            0 => "no field differs (same text expected)".into(),
            1..=4 => diffs.join("; "),
            n => format!("{} and {} more", diffs[..4].join("; "), n - 4),
        }
    }
}

/// `text` cut at about 60 characters, for messages.
fn cut(text: &str) -> String {
    const MAX: usize = 60;
    if text.chars().count() <= MAX {
        text.to_string()
    } else {
        let head: String = text.chars().take(MAX).collect();
        format!("{head}...")
    }
}

/// Which share of a batch's units a checkpoint holds: shard `index` of
/// `count` (0 of 1 for a whole batch).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This shard, `0..count`.
    pub index: u32,
    /// Shards of the batch.
    pub count: u32,
}

impl Shard {
    /// The whole batch as one shard.
    pub const WHOLE: Self = Self { index: 0, count: 1 };

    /// The units of this shard among `units`: a contiguous block of the
    /// batch's run-major unit order, the blocks as equal as they can be.
    /// Contiguous blocks keep every shard's runs in run order, so a merge
    /// reads the shards one after the other in run order.
    pub fn units(&self, units: u64) -> std::ops::Range<u64> {
        let at = |i: u32| {
            u64::try_from(u128::from(units) * u128::from(i) / u128::from(self.count))
                .unwrap_or(units)
        };
        at(self.index)..at(self.index + 1)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// What identifies the batch, and the share of it, that a checkpoint holds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Header {
    /// The batch identity.
    pub identity: Identity,
    /// Units in the whole batch (arms x runs).
    pub units: u64,
    /// Length of every run's curve.
    pub curve_len: u32,
    /// The share of the batch.
    pub shard: Shard,
}

impl Header {
    fn encode(&self, writer: &str) -> Vec<u8> {
        let id = self.identity.text().as_bytes();
        let mut b = Vec::with_capacity(FIXED_LEN + id.len() + 8);
        b.extend_from_slice(&MAGIC);
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&writer_field(writer));
        b.extend_from_slice(&self.identity.hash().to_le_bytes());
        b.extend_from_slice(&self.units.to_le_bytes());
        b.extend_from_slice(&self.curve_len.to_le_bytes());
        b.extend_from_slice(&self.shard.index.to_le_bytes());
        b.extend_from_slice(&self.shard.count.to_le_bytes());
        b.extend_from_slice(&(id.len() as u32).to_le_bytes());
        b.extend_from_slice(id);
        let sum = fnv1a(&b[WRITER_AT + WRITER_LEN..]);
        b.extend_from_slice(&sum.to_le_bytes());
        b
    }

    fn record_len(&self) -> usize {
        4 + 4 + 8 + 6 * 8 + self.curve_len as usize * 8 + 8
    }
}

/// How a file's start parses.
enum Parsed {
    /// No complete header (an empty file, or a kill as it was created).
    Incomplete,
    /// Not a stopgo checkpoint at all, or another format version.
    Foreign(String),
    /// A header and its length in bytes.
    Header(Header, usize),
}

fn parse_header(b: &[u8]) -> Parsed {
    let n = b.len().min(MAGIC.len());
    if b[..n] != MAGIC[..n] {
        return Parsed::Foreign("it is not a stopgo checkpoint".into());
    }
    if b.len() < FIXED_LEN {
        return Parsed::Incomplete;
    }
    let u32_at = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap_or([0; 4]));
    let u64_at = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().unwrap_or([0; 8]));
    let version = u32_at(8);
    if version != VERSION {
        return Parsed::Foreign(format!(
            "it was written by a stopgo with checkpoint format {version} (this one reads {VERSION})"
        ));
    }
    let at = WRITER_AT + WRITER_LEN;
    let id_len = u32_at(at + 28) as usize;
    let end = FIXED_LEN + id_len;
    if b.len() < end + 8 {
        return Parsed::Incomplete;
    }
    if fnv1a(&b[at..end]) != u64_at(end) {
        return Parsed::Incomplete;
    }
    let identity = Identity(String::from_utf8_lossy(&b[FIXED_LEN..end]).into_owned());
    let header = Header {
        identity,
        units: u64_at(at + 8),
        curve_len: u32_at(at + 16),
        shard: Shard {
            index: u32_at(at + 20),
            count: u32_at(at + 24),
        },
    };
    Parsed::Header(header, end + 8)
}

fn writer_field(writer: &str) -> [u8; WRITER_LEN] {
    let mut field = [0u8; WRITER_LEN];
    let mut n = writer.len().min(WRITER_LEN);
    while !writer.is_char_boundary(n) {
        n -= 1;
    }
    field[..n].copy_from_slice(&writer.as_bytes()[..n]);
    field
}

/// This process, as recorded in the files it holds: `process 1234 on host`.
pub fn this_process() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty());
    match host {
        Some(h) => format!("process {} on {h}", std::process::id()),
        None => format!("process {}", std::process::id()),
    }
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
    let mut b = Vec::with_capacity(4 + 4 + 8 + 48 + r.curve.len() * 8 + 8);
    b.extend_from_slice(&RECORD_TAG.to_le_bytes());
    b.extend_from_slice(&arm.to_le_bytes());
    b.extend_from_slice(&run.to_le_bytes());
    // Every field by name, without `..`: a field added to `RunResult` does
    // not compile here until it is recorded (and decoded, and tested in
    // `every_run_result_field_is_recorded`), so shards and resumes never
    // drop one.
    let RunResult {
        min_spacing,
        guard_activations,
        overlaps,
        stopped_fraction,
        guard_fallbacks,
        wave_speed,
        curve,
    } = r;
    b.extend_from_slice(&min_spacing.to_bits().to_le_bytes());
    b.extend_from_slice(&guard_activations.to_le_bytes());
    b.extend_from_slice(&overlaps.to_le_bytes());
    b.extend_from_slice(&stopped_fraction.to_bits().to_le_bytes());
    b.extend_from_slice(&guard_fallbacks.to_le_bytes());
    let wave = wave_speed.unwrap_or(f64::NAN);
    b.extend_from_slice(&wave.to_bits().to_le_bytes());
    for v in curve {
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
        .map(|j| f64::from_bits(u64_at(64 + 8 * j)))
        .collect();
    Some(Record {
        arm: u32_at(4),
        run: u64_at(8),
        result: RunResult {
            min_spacing: f64::from_bits(u64_at(16)),
            guard_activations: u64_at(24),
            overlaps: u64_at(32),
            stopped_fraction: f64::from_bits(u64_at(40)),
            guard_fallbacks: u64_at(48),
            wave_speed: Some(f64::from_bits(u64_at(56))).filter(|v| !v.is_nan()),
            curve,
        },
    })
}

/// Reads a header's bytes from the start of `file` (as many as the
/// header says it has, or all there are when it is cut short), leaving the
/// file at the first record.
fn read_header_bytes(file: &mut File) -> std::io::Result<Vec<u8>> {
    file.seek(SeekFrom::Start(0))?;
    let mut bytes = Vec::new();
    file.take(FIXED_LEN as u64).read_to_end(&mut bytes)?;
    if bytes.len() == FIXED_LEN {
        let at = FIXED_LEN - 4;
        let id_len = u32::from_le_bytes(bytes[at..].try_into().unwrap_or([0; 4]));
        file.take(u64::from(id_len) + 8).read_to_end(&mut bytes)?;
    }
    Ok(bytes)
}

/// Decodes the valid records from `file`'s position, one at a time (so
/// that the file is never held in memory beside its records), and returns
/// them with the byte count they take.
fn read_records(file: &mut File, header: &Header) -> std::io::Result<(Vec<Record>, u64)> {
    let mut records = Vec::new();
    let valid = scan_records(file, header, |_, r| records.push(r))?;
    Ok((records, valid))
}

/// Decodes the valid records from `file`'s position one at a time, handing
/// each to `each` with its offset from that position, and returns the byte
/// count they take: the one reading of records, for [`read_records`] and
/// [`index_records`].
fn scan_records(
    file: &mut File,
    header: &Header,
    mut each: impl FnMut(u64, Record),
) -> std::io::Result<u64> {
    let mut reader = std::io::BufReader::with_capacity(1 << 20, file);
    let mut buf = vec![0u8; header.record_len()];
    let mut valid = 0u64;
    loop {
        match reader.read_exact(&mut buf) {
            Ok(()) => {}
            Err(e) if e.kind() == ErrorKind::UnexpectedEof => break,
            Err(e) => return Err(e),
        }
        match decode_record(&buf, header.curve_len as usize) {
            Some(r) => each(valid, r),
            None => break,
        }
        valid += buf.len() as u64;
    }
    Ok(valid)
}

/// Where the valid records of the checkpoint or shard file at `path` lie:
/// `each(arm, run, offset)` for every one, in file order, without keeping
/// them (a merge too big to hold its runs reads them back by offset with a
/// [`RecordReader`]). The file must still hold `header`.
pub fn index_records(
    path: &Path,
    header: &Header,
    mut each: impl FnMut(u32, u64, u64),
) -> Result<()> {
    let reading = || format!("reading {}", path.display());
    let mut file = File::open(path).with_context(reading)?;
    let start = header_at(&mut file, path, header)?;
    scan_records(&mut file, header, |at, r| each(r.arm, r.run, start + at))
        .with_context(reading)?;
    Ok(())
}

/// Reads `file`'s header, refusing one that is not `header`, and returns
/// its length (the offset of the first record).
fn header_at(file: &mut File, path: &Path, header: &Header) -> Result<u64> {
    let bytes = read_header_bytes(file).with_context(|| format!("reading {}", path.display()))?;
    match parse_header(&bytes) {
        Parsed::Header(found, len) if found == *header => Ok(len as u64),
        _ => bail!(
            "{} changed while being read: it no longer holds the header it had",
            path.display()
        ),
    }
}

/// Reads single records of a checkpoint or shard file by their offsets
/// (from [`index_records`]), buffered, so that offsets read in increasing
/// order cost one sequential read of the file.
#[derive(Debug)]
pub struct RecordReader {
    reader: std::io::BufReader<File>,
    pos: u64,
    buf: Vec<u8>,
    curve_len: usize,
    path: PathBuf,
}

impl RecordReader {
    /// Opens the file at `path`, which must still hold `header`.
    pub fn open(path: &Path, header: &Header) -> Result<Self> {
        let mut file = File::open(path).with_context(|| format!("reading {}", path.display()))?;
        let pos = header_at(&mut file, path, header)?;
        Ok(Self {
            reader: std::io::BufReader::with_capacity(1 << 16, file),
            pos,
            buf: vec![0u8; header.record_len()],
            curve_len: header.curve_len as usize,
            path: path.to_path_buf(),
        })
    }

    /// The record at byte `offset`.
    pub fn read_at(&mut self, offset: u64) -> Result<Record> {
        let path = &self.path;
        if offset != self.pos {
            let delta = i64::try_from(offset)
                .ok()
                .zip(i64::try_from(self.pos).ok())
                .map(|(a, b)| a - b)
                .context("record offset out of range")?;
            self.reader
                .seek_relative(delta)
                .with_context(|| format!("reading {}", path.display()))?;
        }
        self.pos = offset + self.buf.len() as u64;
        self.reader
            .read_exact(&mut self.buf)
            .with_context(|| format!("reading {}", path.display()))?;
        decode_record(&self.buf, self.curve_len).with_context(|| {
            format!(
                "{} changed while being read: its record at byte {offset} no longer reads back",
                path.display()
            )
        })
    }
}

/// How to open a checkpoint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Open {
    /// Start the batch: refuse an existing checkpoint.
    Fresh,
    /// Continue the batch whose checkpoint this is, or start it if there is
    /// none.
    Resume,
    /// Start the batch over whatever checkpoint is there (`--force`).
    Replace,
}

/// An open checkpoint file, locked by this process and appended to as runs
/// complete.
#[derive(Debug)]
pub struct Checkpoint {
    file: File,
    path: PathBuf,
    last_sync: Instant,
    header: Header,
}

/// The process recorded as holding the file, for a refusal.
fn holder(file: &mut File) -> String {
    let mut b = vec![0u8; WRITER_AT + WRITER_LEN];
    let n = file.read(&mut b).unwrap_or(0);
    if n < b.len() {
        return "another stopgo process (which has not yet recorded its id)".into();
    }
    let w = String::from_utf8_lossy(&b[WRITER_AT..])
        .trim_end_matches('\0')
        .to_string();
    if w.is_empty() {
        "another stopgo process".into()
    } else {
        w
    }
}

/// Whether `file` is still the file at `path` (not removed or replaced
/// between our open and our lock).
fn still_at(file: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = file;
        path.exists()
    }
}

/// Takes the exclusive lock, retrying for a moment: a reader
/// ([`read_back`]) holds a shared lock for microseconds to probe for a
/// holder, and must not make a writer fail.
fn try_lock_patiently(file: &File) -> std::result::Result<(), TryLockError> {
    let mut tries = 0;
    loop {
        match FileExt::try_lock(file) {
            Err(TryLockError::WouldBlock) if tries < 25 => {
                tries += 1;
                std::thread::sleep(Duration::from_millis(10));
            }
            other => return other,
        }
    }
}

/// Opens `path` (creating it exclusively if it is not there) and locks it.
/// Returns the file and whether this call created it.
fn open_locked(path: &Path) -> Result<(File, bool)> {
    loop {
        let (mut file, created) = match OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(path)
        {
            Ok(f) => (f, true),
            Err(e) if e.kind() == ErrorKind::AlreadyExists => {
                match OpenOptions::new().read(true).write(true).open(path) {
                    Ok(f) => (f, false),
                    Err(e) if e.kind() == ErrorKind::NotFound => continue,
                    Err(e) => {
                        return Err(e)
                            .with_context(|| format!("opening checkpoint {}", path.display()));
                    }
                }
            }
            Err(e) => {
                return Err(e).with_context(|| format!("creating checkpoint {}", path.display()));
            }
        };
        match try_lock_patiently(&file) {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let who = holder(&mut file);
                bail!(InputError::new(format!(
                    "checkpoint {} is held by {who}, a batch still running: allowed is waiting \
                     for it to end (or stopping it, then --resume), or another --out",
                    path.display()
                )));
            }
            Err(TryLockError::Error(e)) => {
                return Err(e).with_context(|| format!("locking checkpoint {}", path.display()));
            }
        }
        if still_at(&file, path) {
            return Ok((file, created));
        }
        // The holder finished and removed the file while we waited for the
        // lock: start again on whatever is at the path now.
    }
}

impl Checkpoint {
    /// Opens the checkpoint at `path` for `header`'s batch, locked for as
    /// long as the returned value lives, and returns the runs it already
    /// holds (none unless `open` is [`Open::Resume`]).
    ///
    /// A file without a complete header counts as no checkpoint. With
    /// [`Open::Fresh`], an existing checkpoint is refused (bad input); with
    /// [`Open::Resume`], another batch's checkpoint is refused naming what
    /// differs; a file held by a live process is always refused, naming it.
    pub fn open(path: &Path, header: &Header, open: Open) -> Result<(Self, Vec<Record>)> {
        let (mut file, created) = open_locked(path)?;
        let reading = || format!("reading checkpoint {}", path.display());
        let bytes = if created {
            Vec::new()
        } else {
            read_header_bytes(&mut file).with_context(reading)?
        };
        let mut records = Vec::new();
        let mut keep = 0;
        match parse_header(&bytes) {
            _ if bytes.is_empty() => {}
            _ if open == Open::Replace => {}
            Parsed::Incomplete => {
                eprintln!(
                    "note: {} has no complete header (its batch was stopped as it started): \
                     starting the batch afresh",
                    path.display()
                );
            }
            Parsed::Foreign(why) => bail!(InputError::new(format!(
                "{} cannot be resumed: {why}; allowed is removing it, or --force to start over",
                path.display()
            ))),
            Parsed::Header(..) if open == Open::Fresh => bail!(InputError::new(format!(
                "{} holds the checkpoint of an unfinished batch: allowed is --resume to finish \
                 it, or --force (or removing the checkpoint, or another --out) to start over",
                path.display()
            ))),
            Parsed::Header(found, len) => {
                if found.identity != header.identity {
                    bail!(InputError::new(format!(
                        "--resume into {} with other arguments than its batch (batch {:016x}, \
                         now {:016x}): {}; allowed is --resume with the same scenario and \
                         options, or --force to start over",
                        path.display(),
                        found.identity.hash(),
                        header.identity.hash(),
                        found
                            .identity
                            .difference(&header.identity, "in the checkpoint", "now")
                    )));
                }
                if found.shard != header.shard {
                    bail!(InputError::new(format!(
                        "--resume into {} with --shard {} but it holds shard {}: allowed is \
                         --shard {} (or --force to start over)",
                        path.display(),
                        header.shard,
                        found.shard,
                        found.shard
                    )));
                }
                if found != *header {
                    bail!(
                        "checkpoint {} is corrupt: its header does not match its batch",
                        path.display()
                    );
                }
                let (r, valid) = read_records(&mut file, &found).with_context(reading)?;
                records = r;
                keep = len + valid as usize;
            }
        }
        let writer = this_process();
        let write = |file: &mut File| -> std::io::Result<()> {
            if keep == 0 {
                file.set_len(0)?;
                file.seek(SeekFrom::Start(0))?;
                file.write_all(&header.encode(&writer))?;
            } else {
                file.set_len(keep as u64)?;
                file.seek(SeekFrom::Start(WRITER_AT as u64))?;
                file.write_all(&writer_field(&writer))?;
                file.seek(SeekFrom::Start(keep as u64))?;
            }
            file.sync_all()
        };
        write(&mut file).with_context(|| format!("writing checkpoint {}", path.display()))?;
        Ok((
            Self {
                file,
                path: path.to_path_buf(),
                last_sync: Instant::now(),
                header: header.clone(),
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

    /// The batch finished and its outputs are written: removes the file,
    /// still holding its lock, so no other process can adopt it meanwhile.
    pub fn finish(self) -> Result<()> {
        std::fs::remove_file(&self.path)
            .with_context(|| format!("removing the finished checkpoint {}", self.path.display()))
    }

    /// The shard finished: renames the file to `to` (its result), still
    /// holding its lock.
    pub fn keep_as(mut self, to: &Path) -> Result<()> {
        self.sync()?;
        std::fs::rename(&self.path, to)
            .with_context(|| format!("renaming {} to {}", self.path.display(), to.display()))
    }
}

/// A checkpoint or finished shard read back without writing it: its
/// header, its valid records, and the process holding it, if any.
#[derive(Debug)]
pub struct ReadBack {
    /// The header.
    pub header: Header,
    /// The valid records, in file order.
    pub records: Vec<Record>,
    /// The process recorded as the file's holder, when it still holds it.
    pub held_by: Option<String>,
}

/// Reads the checkpoint or shard file at `path`, without changing it, with
/// its records or (`records` false) only its header. `Ok(None)`: there is
/// no file, or no complete header.
pub fn read_back(path: &Path, records: bool) -> Result<Option<ReadBack>> {
    let mut file = match File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("opening {}", path.display())),
    };
    // Probe for a holder and let go at once: the file's content is
    // append-only and checksummed, so reading needs no lock.
    let held_by = match FileExt::try_lock_shared(&file) {
        Ok(()) => {
            let _ = FileExt::unlock(&file);
            None
        }
        Err(TryLockError::WouldBlock) => Some(holder(&mut file)),
        Err(TryLockError::Error(e)) => {
            return Err(e).with_context(|| format!("locking {}", path.display()));
        }
    };
    let reading = || format!("reading {}", path.display());
    let bytes = read_header_bytes(&mut file).with_context(reading)?;
    match parse_header(&bytes) {
        _ if bytes.is_empty() => Ok(None),
        Parsed::Incomplete => Ok(None),
        Parsed::Foreign(why) => bail!(InputError::new(format!(
            "{} cannot be read: {why}",
            path.display()
        ))),
        Parsed::Header(header, _) => {
            let records = if records {
                read_records(&mut file, &header).with_context(reading)?.0
            } else {
                Vec::new()
            };
            Ok(Some(ReadBack {
                header,
                records,
                held_by,
            }))
        }
    }
}

/// Valid records in the checkpoint at `path` (0 when there is none): for
/// progress reports and tests.
pub fn count_records(path: &Path) -> usize {
    read_back(path, true)
        .ok()
        .flatten()
        .map_or(0, |r| r.records.len())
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
            guard_fallbacks: 2,
            wave_speed: (seed > 1.0).then_some(-5.25 * seed),
            curve: vec![seed, f64::NAN, -0.0],
        }
    }

    fn header(seed: u64) -> Header {
        Header {
            identity: Identity::new(&format!("seed = \"{seed}\"\nruns = 5\n"), "test build", 8),
            units: 10,
            curve_len: 3,
            shard: Shard::WHOLE,
        }
    }

    #[test]
    fn records_round_trip_and_torn_tails_are_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ck");
        let h = header(7);
        let (mut ck, none) = Checkpoint::open(&path, &h, Open::Fresh).unwrap();
        assert!(none.is_empty());
        ck.append(0, 0, &result(1.5)).unwrap();
        ck.append(1, 4, &result(2.5)).unwrap();
        ck.sync().unwrap();
        drop(ck);
        // A torn third record.
        let torn = encode_record(0, 1, &result(9.0));
        let mut f = OpenOptions::new().append(true).open(&path).unwrap();
        f.write_all(&torn[..torn.len() - 3]).unwrap();
        drop(f);
        assert_eq!(count_records(&path), 2);
        let (ck, records) = Checkpoint::open(&path, &h, Open::Resume).unwrap();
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
        drop(ck);
        let len = std::fs::metadata(&path).unwrap().len() as usize;
        let header_len = h.encode("").len();
        assert_eq!(len, header_len + 2 * h.record_len());
        // Another batch's checkpoint is refused, naming the field.
        let e = Checkpoint::open(&path, &header(8), Open::Resume).unwrap_err();
        let text = format!("{e:#}");
        assert!(
            text.contains("seed = \"7\" in the checkpoint, \"8\" now"),
            "{text}"
        );
        assert_eq!(crate::error::exit_code(&e), 2);
        // Without --resume, the unfinished checkpoint is protected.
        let e = Checkpoint::open(&path, &h, Open::Fresh).unwrap_err();
        assert!(format!("{e:#}").contains("--resume"), "{e:#}");
        // Another shard of the same batch is refused too.
        let other = Header {
            shard: Shard { index: 1, count: 2 },
            ..h.clone()
        };
        let e = Checkpoint::open(&path, &other, Open::Resume).unwrap_err();
        assert!(format!("{e:#}").contains("holds shard 0/1"), "{e:#}");
        // --force starts over.
        let (_, records) = Checkpoint::open(&path, &header(8), Open::Replace).unwrap();
        assert!(records.is_empty());
    }

    /// Every field of `RunResult` set to a value no other field has and no
    /// default gives, through a record and back: a field that a record
    /// dropped or mixed up would come back different.
    #[test]
    fn every_run_result_field_is_recorded() {
        let r = RunResult {
            min_spacing: 1.25,
            guard_activations: 7,
            overlaps: 11,
            stopped_fraction: 0.375,
            guard_fallbacks: 5,
            wave_speed: Some(-4.75),
            curve: vec![0.5, 2.5, -3.0, 1e-300],
        };
        let b = encode_record(3, 1 << 40, &r);
        assert_eq!(b.len(), header(1).record_len() + 8 * (r.curve.len() - 3));
        let back = decode_record(&b, r.curve.len()).expect("the record decodes");
        assert_eq!(
            back,
            Record {
                arm: 3,
                run: 1 << 40,
                result: r.clone()
            }
        );
        // And through a file, as a shard or a resume reads it.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ck");
        let h = Header {
            curve_len: r.curve.len() as u32,
            ..header(2)
        };
        let (mut ck, _) = Checkpoint::open(&path, &h, Open::Fresh).unwrap();
        ck.append(1, 4, &r).unwrap();
        drop(ck);
        let found = read_back(&path, true).unwrap().unwrap();
        assert_eq!(found.records[0].result, r);
        let mut offsets = Vec::new();
        index_records(&path, &h, |arm, run, at| offsets.push((arm, run, at))).unwrap();
        assert_eq!(offsets.len(), 1);
        assert_eq!((offsets[0].0, offsets[0].1), (1, 4));
        let mut reader = RecordReader::open(&path, &h).unwrap();
        assert_eq!(reader.read_at(offsets[0].2).unwrap().result, r);
    }

    #[test]
    fn a_held_checkpoint_is_refused_naming_its_holder() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ck");
        let h = header(1);
        let (ck, _) = Checkpoint::open(&path, &h, Open::Fresh).unwrap();
        for open in [Open::Fresh, Open::Resume, Open::Replace] {
            let e = Checkpoint::open(&path, &h, open).unwrap_err();
            let text = format!("{e:#}");
            assert!(
                text.contains(&format!("process {}", std::process::id())),
                "{text}"
            );
            assert_eq!(crate::error::exit_code(&e), 2);
        }
        assert!(read_back(&path, false).unwrap().unwrap().held_by.is_some());
        ck.finish().unwrap();
        assert!(!path.exists());
    }

    #[test]
    fn an_empty_or_torn_header_counts_as_no_checkpoint() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ck");
        let h = header(1);
        let full = h.encode("x");
        for cut in [0, 5, FIXED_LEN, full.len() - 1] {
            std::fs::write(&path, &full[..cut]).unwrap();
            assert!(read_back(&path, true).unwrap().is_none(), "cut {cut}");
            for open in [Open::Fresh, Open::Resume] {
                let (ck, records) = Checkpoint::open(&path, &h, open).unwrap();
                assert!(records.is_empty());
                drop(ck);
                std::fs::write(&path, &full[..cut]).unwrap();
            }
        }
        // Something else entirely is never overwritten without --force.
        std::fs::write(&path, b"not a checkpoint").unwrap();
        assert!(Checkpoint::open(&path, &h, Open::Resume).is_err());
        assert!(Checkpoint::open(&path, &h, Open::Replace).is_ok());
    }

    #[test]
    fn shards_split_units_into_contiguous_blocks() {
        for units in [1u64, 7, 10, 1000] {
            for count in 1..=units.min(5) as u32 {
                let mut next = 0;
                for index in 0..count {
                    let r = Shard { index, count }.units(units);
                    assert_eq!(r.start, next);
                    assert!(r.end > r.start, "{units} units, shard {index}/{count}");
                    next = r.end;
                }
                assert_eq!(next, units);
            }
        }
    }
}
