//! `stopgo merge`: a sharded batch's reduce, over units read back from disk.
//!
//! Each shard folder (`stopgo mc --shard I/N`) keeps its units' records in
//! `shard.stopgo`, the finished checkpoint, whose header carries the batch
//! identity (scenario, seed, runs, build) and the shard's I/N. The merge
//! checks that the folders make up exactly one batch, none missing,
//! unfinished or given twice, rebuilds the batch's [`Plan`] from the
//! scenario recorded in the shards, and files every record at its unit
//! (reading the shards one at a time). The same [`BatchOutcome`] as an
//! unsharded `mc` then goes through the same reduction and writers
//! ([`write_batch_outputs`]), so the outputs are the same bytes.
//!
//! Memory: up to [`MERGE_MEMORY_BYTES`] of curves (every run's, as an
//! unsharded `mc` of the batch holds them), the merge reads the records one
//! shard at a time and holds them. Above it, it streams: it indexes where
//! each unit's record lies (16 bytes a unit), then reads each arm's runs
//! back from the shards in run order, twice, into that arm's accumulators
//! ([`ArmReducer`], O(curve length)), writing their `runs.csv` rows as they
//! come. Both reduce with the same additions in the same order, so the
//! outputs are the same bytes. Time: O(total runs) either way (one pass
//! over the records held, three streamed).

use crate::batch::{
    ArmReducer, ArmSummary, BatchOutcome, batch_identity, build_id, curve_len, into_arms, unit_of,
    units,
};
use crate::checkpoint::{Header, ReadBack, RecordReader, index_records, read_back};
use crate::cli::{
    MergeArgs, SHARD_FILE, batch_metadata, checkpoint_path, folder_of, print_headlines,
    write_batch_outputs, write_reduced_outputs,
};
use crate::error::InputError;
use crate::outdir::{check_folder, clean_temporaries};
use crate::output::{
    TrajectoryCsvWriter, now_utc, prepare_out_dir, runs_csv_header, runs_csv_rows, write_metadata,
};
use crate::plan::Plan;
use crate::scenario::Scenario;
use crate::simulate::RunResult;
use crate::stats::{WaveSummary, wave_summaries, wave_summary};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The shard folders named by `args`: each argument a folder, or a glob
/// pattern (for shells that pass it through, and for quoted patterns).
pub fn shard_dirs(args: &[String]) -> Result<Vec<PathBuf>> {
    let mut dirs = Vec::new();
    for arg in args {
        let path = PathBuf::from(arg);
        if path.exists() || !arg.contains(['*', '?', '[']) {
            dirs.push(path);
            continue;
        }
        let pattern = glob::glob(arg).map_err(|e| {
            InputError::field(
                "SHARD_DIR",
                format_args!("{arg:?}"),
                format_args!("a folder or a glob pattern ({e})"),
            )
        })?;
        let before = dirs.len();
        for entry in pattern {
            let p = entry.with_context(|| format!("listing {arg}"))?;
            if p.is_dir() {
                dirs.push(p);
            }
        }
        if dirs.len() == before {
            return Err(InputError::field(
                "SHARD_DIR",
                format_args!("{arg:?}"),
                "a pattern that matches at least one shard folder",
            )
            .into());
        }
    }
    Ok(dirs)
}

/// One shard folder, read and checked.
struct ShardIn {
    dir: PathBuf,
    found: ReadBack,
}

/// Reads the finished shard in `dir`, refusing (bad input) a folder that
/// holds none, or an unfinished or running one.
fn read_shard(dir: &Path, records: bool) -> Result<ShardIn> {
    let file = dir.join(SHARD_FILE);
    let found = match read_back(&file, records)? {
        Some(found) => found,
        None => {
            let ck = checkpoint_path(dir, "");
            let why = match read_back(&ck, true)? {
                Some(open) => format!(
                    "it is unfinished (shard {}, {} of {} runs done{}): finish it with \
                     `stopgo mc SCENARIO --shard {} --out {} --resume`",
                    open.header.shard,
                    open.records.len(),
                    {
                        let r = open.header.shard.units(open.header.units);
                        r.end - r.start
                    },
                    open.held_by
                        .map_or(String::new(), |w| format!(", still being written by {w}")),
                    open.header.shard,
                    dir.display()
                ),
                None => {
                    format!("it holds no {SHARD_FILE} (not a shard folder of `stopgo mc --shard`)")
                }
            };
            return Err(InputError::new(format!(
                "shard folder {} cannot be merged: {why}",
                dir.display()
            ))
            .into());
        }
    };
    if let Some(who) = &found.held_by {
        return Err(InputError::new(format!(
            "shard folder {} is being written by {who}: allowed is merging once it has finished",
            dir.display()
        ))
        .into());
    }
    Ok(ShardIn {
        dir: dir.to_path_buf(),
        found,
    })
}

/// Checks that `shards` are the whole of one batch: one identity, one
/// shard count, every index exactly once. Returns the batch's header.
fn check_set(shards: &[ShardIn]) -> Result<Header> {
    let first = &shards[0];
    let reference = &first.found.header;
    for s in &shards[1..] {
        let h = &s.found.header;
        if h.identity != reference.identity {
            return Err(InputError::new(format!(
                "shards {} and {} belong to different batches ({:016x} and {:016x}): {}; allowed \
                 are the shards of one batch",
                first.dir.display(),
                s.dir.display(),
                reference.identity.hash(),
                h.identity.hash(),
                reference
                    .identity
                    .difference(&h.identity, "in the first", "in the second")
            ))
            .into());
        }
        if h.shard.count != reference.shard.count || h.units != reference.units {
            return Err(InputError::new(format!(
                "shards {} and {} split the batch differently ({} and {}): allowed are shards \
                 of one --shard I/N split",
                first.dir.display(),
                s.dir.display(),
                reference.shard,
                h.shard
            ))
            .into());
        }
    }
    let count = reference.shard.count as usize;
    let mut seen: Vec<Option<&Path>> = vec![None; count];
    for s in shards {
        let i = s.found.header.shard.index as usize;
        if i >= count {
            return Err(InputError::new(format!(
                "shard folder {} holds shard {}, outside its batch",
                s.dir.display(),
                s.found.header.shard
            ))
            .into());
        }
        if let Some(other) = seen[i] {
            return Err(InputError::new(format!(
                "shard {} is given twice: {} and {}; allowed is each shard once",
                s.found.header.shard,
                other.display(),
                s.dir.display()
            ))
            .into());
        }
        seen[i] = Some(&s.dir);
    }
    let missing: Vec<String> = seen
        .iter()
        .enumerate()
        .filter(|(_, d)| d.is_none())
        .map(|(i, _)| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        let shown = if missing.len() > 10 {
            format!(
                "{} and {} more",
                missing[..10].join(", "),
                missing.len() - 10
            )
        } else {
            missing.join(", ")
        };
        return Err(InputError::new(format!(
            "shard(s) {shown} of batch {:016x} missing: allowed is every shard 0/{count} to \
             {}/{count} once",
            reference.identity.hash(),
            count - 1
        ))
        .into());
    }
    Ok(reference.clone())
}

/// The shards of one batch, checked as a set, and the batch's plan.
struct Batch {
    plan: Plan,
    header: Header,
    /// The shards, in shard-index order.
    shards: Vec<ShardIn>,
}

/// Reads the headers of the shard folders `dirs`, checks that they make up
/// one batch, and rebuilds its plan.
fn open_batch(dirs: &[PathBuf]) -> Result<Batch> {
    if dirs.is_empty() {
        return Err(InputError::new("no shard folder given: allowed is one or more").into());
    }
    // Headers first, so that a bad set is refused before the big read.
    let mut shards = Vec::with_capacity(dirs.len());
    for d in dirs {
        shards.push(read_shard(d, false)?);
    }
    let header = check_set(&shards)?;
    shards.sort_by_key(|s| s.found.header.shard.index);
    let scenario_toml = header.identity.scenario_toml();
    let scenario = Scenario::from_toml(&scenario_toml, "the shards' batch")
        .context("reading the scenario recorded in the shards")?;
    let plan = Plan::new(&scenario).context("validating the scenario recorded in the shards")?;
    if batch_identity(&plan)?.scenario_toml() != scenario_toml
        || units(&plan) != header.units
        || curve_len(&plan) != header.curve_len as usize
    {
        anyhow::bail!(
            "the shards' scenario does not read back the same in this stopgo ({}): merge with \
             the build that wrote them",
            build_id()
        );
    }
    Ok(Batch {
        plan,
        header,
        shards,
    })
}

/// Files the records of shard `s`, each `(arm, run, item)`, at their units
/// through `put(unit, item)` (false when the unit is filed already: a run
/// done twice by a resume), refusing a record outside the shard and a
/// shard that does not cover its units.
fn file_shard<T>(
    s: &ShardIn,
    batch: &Header,
    arms: u64,
    records: impl IntoIterator<Item = (u32, u64, T)>,
    mut put: impl FnMut(u64, T) -> bool,
) -> Result<()> {
    let shard = s.found.header.shard;
    let range = shard.units(batch.units);
    let mut filed = 0u64;
    for (arm, run, item) in records {
        let u = run
            .checked_mul(arms)
            .and_then(|u| u.checked_add(u64::from(arm)));
        match u {
            Some(u) if u64::from(arm) < arms && range.contains(&u) => {
                if put(u, item) {
                    filed += 1;
                }
            }
            _ => anyhow::bail!(
                "shard folder {} is corrupt: run {run} of arm {arm} is outside shard {shard}",
                s.dir.display()
            ),
        }
    }
    let want = range.end - range.start;
    if filed != want {
        return Err(InputError::new(format!(
            "shard {shard} in {} is incomplete: {filed} of {want} runs; allowed is a finished \
             shard (rerun it with `stopgo mc SCENARIO --shard {shard} --out {} --resume`)",
            s.dir.display(),
            s.dir.display()
        ))
        .into());
    }
    Ok(())
}

/// Reads the shard folders `dirs` of one batch and files their runs by
/// unit: the batch's plan and every unit's result, in unit order.
pub fn read_batch(dirs: &[PathBuf]) -> Result<(Plan, Vec<RunResult>)> {
    let batch = open_batch(dirs)?;
    let results = read_all(&batch)?;
    Ok((batch.plan, results))
}

/// `result` of unit `u` with its curve cut back to its arm's length: a
/// sweep's shorter curves are padded to the longest in the checkpoint
/// records (see [`crate::batch::curve_len`]).
fn unpadded(plan: &Plan, u: u64, mut result: RunResult) -> RunResult {
    let (arm, _) = unit_of(plan, u);
    result.curve.truncate(plan.curve_len(arm));
    result
}

/// Every unit's result, read one shard at a time.
fn read_all(batch: &Batch) -> Result<Vec<RunResult>> {
    let arms = batch.plan.arms.len() as u64;
    let mut slots: Vec<Option<RunResult>> = vec![None; units(&batch.plan) as usize];
    for s in &batch.shards {
        let found = read_shard(&s.dir, true)?;
        if found.found.header != s.found.header {
            anyhow::bail!(
                "shard folder {} changed while being merged",
                s.dir.display()
            );
        }
        let records = found
            .found
            .records
            .into_iter()
            .map(|r| (r.arm, r.run, r.result));
        file_shard(s, &batch.header, arms, records, |u, result| {
            let slot = &mut slots[u as usize];
            let new = slot.is_none();
            if new {
                *slot = Some(unpadded(&batch.plan, u, result));
            }
            new
        })?;
    }
    Ok(slots.into_iter().flatten().collect())
}

/// Memory, in bytes, that `stopgo merge` gives the batch's curves (every
/// run's, `units x curve_len x 8` bytes) before it streams them instead:
/// 1 GiB. Above it, the merge holds only each unit's place in the shards
/// (16 bytes a unit) and each arm's accumulators (O(curve length)), and
/// reads every record back from the shards twice, in run order; the
/// outputs are the same bytes either way.
pub const MERGE_MEMORY_BYTES: u64 = 1 << 30;

/// Environment variable that replaces [`MERGE_MEMORY_BYTES`] (a whole
/// number of bytes; `0` always streams): for tests, and for machines with
/// less memory to spare.
pub const MERGE_MEMORY_ENV: &str = "STOPGO_MERGE_MEMORY_BYTES";

/// The merge's memory limit: [`MERGE_MEMORY_ENV`] or [`MERGE_MEMORY_BYTES`].
pub fn merge_memory_limit() -> Result<u64> {
    match std::env::var(MERGE_MEMORY_ENV) {
        Err(_) => Ok(MERGE_MEMORY_BYTES),
        Ok(text) => text.trim().parse().map_err(|_| {
            InputError::field(
                MERGE_MEMORY_ENV,
                format_args!("{:?}", text.chars().take(200).collect::<String>()),
                "a whole number of bytes, 0 or more",
            )
            .into()
        }),
    }
}

/// Bytes of every run's curve of the batch of `header`.
fn curve_bytes(header: &Header) -> u64 {
    header
        .units
        .saturating_mul(u64::from(header.curve_len))
        .saturating_mul(8)
}

/// Where every unit's record lies: (shard, byte offset in its file).
fn index_all(batch: &Batch) -> Result<Vec<(u32, u64)>> {
    let arms = batch.plan.arms.len() as u64;
    let mut index = vec![(u32::MAX, 0u64); units(&batch.plan) as usize];
    for (k, s) in batch.shards.iter().enumerate() {
        let mut found = Vec::new();
        index_records(&s.dir.join(SHARD_FILE), &s.found.header, |arm, run, at| {
            found.push((arm, run, at));
        })?;
        file_shard(s, &batch.header, arms, found, |u, at| {
            let slot = &mut index[u as usize];
            let new = slot.0 == u32::MAX;
            if new {
                *slot = (k as u32, at);
            }
            new
        })?;
    }
    Ok(index)
}

/// The streaming reduce: each arm's runs read back from the shards in run
/// order, twice (the two passes of [`ArmReducer`]), the first pass writing
/// their rows of `runs.csv` at `runs_path` as they come. Returns the arms'
/// summaries and wave speeds: the bytes of [`crate::batch::reduce`],
/// [`crate::output::runs_csv`] and [`crate::stats::wave_summaries`] of the
/// whole batch, without holding it (a wave summary keeps one arm's wave
/// speeds, one number a run, while the arm is read).
fn stream_reduce(
    batch: &Batch,
    index: &[(u32, u64)],
    runs_path: &Path,
) -> Result<(Vec<ArmSummary>, Vec<WaveSummary>)> {
    let plan = &batch.plan;
    let mut readers = batch
        .shards
        .iter()
        .map(|s| RecordReader::open(&s.dir.join(SHARD_FILE), &s.found.header))
        .collect::<Result<Vec<_>>>()?;
    let mut read = |u: u64| -> Result<RunResult> {
        let (k, at) = index[u as usize];
        let r = readers[k as usize].read_at(at)?;
        let (arm, run) = unit_of(plan, u);
        if r.arm as usize != arm || r.run != run {
            anyhow::bail!(
                "shard folder {} changed while being merged",
                batch.shards[k as usize].dir.display()
            );
        }
        Ok(unpadded(plan, u, r.result))
    };
    let arms = plan.arms.len() as u64;
    let mut csv = TrajectoryCsvWriter::with_header(runs_path, &runs_csv_header(plan))?;
    let mut rows = String::new();
    let mut summaries = Vec::with_capacity(plan.arms.len());
    let mut waves = Vec::with_capacity(plan.arms.len());
    for arm in 0..plan.arms.len() {
        let mut acc = ArmReducer::new(plan.curve_len(arm));
        let mut speeds = Vec::with_capacity(plan.runs as usize);
        for run in 0..plan.runs {
            let r = read(run * arms + arm as u64)?;
            acc.add(&r);
            speeds.push(r.wave_speed);
            rows.clear();
            runs_csv_rows(&mut rows, plan, arm, run, std::slice::from_ref(&r));
            csv.write_text(&rows)?;
        }
        acc.second_pass();
        for run in 0..plan.runs {
            acc.add_deviation(&read(run * arms + arm as u64)?);
        }
        summaries.push(acc.finish());
        let p = plan.setting(arm).params;
        waves.push(wave_summary(&speeds, p.jam_spacing, p.time_gap));
    }
    csv.finish()?;
    Ok((summaries, waves))
}

/// Runs `stopgo merge`.
pub fn cmd_merge(args: &MergeArgs) -> Result<()> {
    let started = Instant::now();
    let started_utc = now_utc();
    let limit = merge_memory_limit()?;
    let dirs = shard_dirs(&args.shards)?;
    let batch = open_batch(&dirs)?;
    let streamed = curve_bytes(&batch.header) > limit;
    let (results, index) = if streamed {
        (Vec::new(), index_all(&batch)?)
    } else {
        (read_all(&batch)?, Vec::new())
    };
    let read = started.elapsed();
    let plan = &batch.plan;
    let identity = batch_identity(plan)?;
    let dir = prepare_out_dir(&args.out)?;
    clean_temporaries(&dir);
    check_folder(&dir, &folder_of(plan, "mc")?, args.force)?;
    let write_start = Instant::now();
    let (summaries, waves, files) = if streamed {
        let (summaries, waves) = stream_reduce(&batch, &index, &dir.join("runs.csv"))?;
        let files = write_reduced_outputs(plan, &dir, "", &summaries, |_| Ok(()))?;
        (summaries, waves, files)
    } else {
        let outcome = BatchOutcome {
            results: into_arms(plan, results),
            resumed: 0,
            elapsed: read,
            checkpoint: None,
        };
        let (summaries, files) = write_batch_outputs(plan, &dir, "", &outcome)?;
        let waves = wave_summaries(plan, &outcome.results);
        (summaries, waves, files)
    };
    let mut meta = batch_metadata(plan, 1, 0, &files, &started_utc)?;
    meta["timings"] = serde_json::json!({
        "read_shards_seconds": read.as_secs_f64(),
        "write_seconds": write_start.elapsed().as_secs_f64(),
        "wall_seconds": started.elapsed().as_secs_f64(),
        "merged_shards": dirs.len(),
        "streamed": streamed,
    });
    write_metadata(&dir, &meta)?;
    print_headlines(plan, &summaries);
    crate::cli::print_wave_summaries(plan, &waves);
    println!(
        "merged {} shard(s) of batch {:016x}: {} runs{}; wrote {}",
        dirs.len(),
        identity.hash(),
        units(plan),
        if streamed {
            format!(
                " (streamed: their curves take more than {} bytes, {MERGE_MEMORY_ENV})",
                limit
            )
        } else {
            String::new()
        },
        dir.display()
    );
    Ok(())
}
