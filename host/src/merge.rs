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
//! Memory: the merge holds what an unsharded `mc` of the batch holds, every
//! run's curve, which validation bounds for every batch, sharded or not
//! ([`crate::plan::MAX_BATCH_BYTES`]); the records are read one shard at a
//! time. Time: one pass over the records, O(total runs).

use crate::batch::{BatchOutcome, batch_identity, build_id, curve_len, into_arms, units};
use crate::checkpoint::{Header, ReadBack, read_back};
use crate::cli::{
    MergeArgs, SHARD_FILE, batch_metadata, checkpoint_path, folder_of, print_headlines,
    write_batch_outputs,
};
use crate::error::InputError;
use crate::outdir::{check_folder, clean_temporaries};
use crate::output::{now_utc, prepare_out_dir, write_metadata};
use crate::plan::Plan;
use crate::scenario::Scenario;
use crate::simulate::RunResult;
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

/// Reads the shard folders `dirs` of one batch and files their runs by
/// unit: the batch's plan and every unit's result, in unit order.
pub fn read_batch(dirs: &[PathBuf]) -> Result<(Plan, Vec<RunResult>)> {
    if dirs.is_empty() {
        return Err(InputError::new("no shard folder given: allowed is one or more").into());
    }
    // Headers first, so that a bad set is refused before the big read.
    let mut heads = Vec::with_capacity(dirs.len());
    for d in dirs {
        let s = read_shard(d, false)?;
        heads.push(s);
    }
    let header = check_set(&heads)?;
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
    let total = units(&plan) as usize;
    let arms = plan.arms.len() as u64;
    let mut slots: Vec<Option<RunResult>> = vec![None; total];
    let mut order: Vec<&ShardIn> = heads.iter().collect();
    order.sort_by_key(|s| s.found.header.shard.index);
    for s in order {
        let range = s.found.header.shard.units(header.units);
        let found = read_shard(&s.dir, true)?;
        if found.found.header != s.found.header {
            anyhow::bail!(
                "shard folder {} changed while being merged",
                s.dir.display()
            );
        }
        let mut filed = 0u64;
        for r in found.found.records {
            let u = r.run * arms + u64::from(r.arm);
            if u64::from(r.arm) >= arms || !range.contains(&u) {
                anyhow::bail!(
                    "shard folder {} is corrupt: run {} of arm {} is outside shard {}",
                    s.dir.display(),
                    r.run,
                    r.arm,
                    s.found.header.shard
                );
            }
            let slot = &mut slots[u as usize];
            if slot.is_none() {
                // A sweep's shorter curves are padded to the longest in
                // the checkpoint records (see `batch::curve_len`).
                let mut result = r.result;
                result.curve.truncate(plan.curve_len(r.arm as usize));
                *slot = Some(result);
                filed += 1;
            }
        }
        let want = range.end - range.start;
        if filed != want {
            return Err(InputError::new(format!(
                "shard {} in {} is incomplete: {filed} of {want} runs; allowed is a finished \
                 shard (rerun it with `stopgo mc SCENARIO --shard {} --out {} --resume`)",
                s.found.header.shard,
                s.dir.display(),
                s.found.header.shard,
                s.dir.display()
            ))
            .into());
        }
    }
    Ok((plan, slots.into_iter().flatten().collect()))
}

/// Runs `stopgo merge`.
pub fn cmd_merge(args: &MergeArgs) -> Result<()> {
    let started = Instant::now();
    let started_utc = now_utc();
    let dirs = shard_dirs(&args.shards)?;
    let (plan, results) = read_batch(&dirs)?;
    let read = started.elapsed();
    let identity = batch_identity(&plan)?;
    let dir = prepare_out_dir(&args.out)?;
    clean_temporaries(&dir);
    check_folder(&dir, &folder_of(&plan, "mc")?, args.force)?;
    let write_start = Instant::now();
    let outcome = BatchOutcome {
        results: into_arms(&plan, results),
        resumed: 0,
        elapsed: read,
        checkpoint: None,
    };
    let (summaries, files) = write_batch_outputs(&plan, &dir, "", &outcome)?;
    let mut meta = batch_metadata(&plan, 1, 0, &files, &started_utc)?;
    meta["timings"] = serde_json::json!({
        "read_shards_seconds": read.as_secs_f64(),
        "write_seconds": write_start.elapsed().as_secs_f64(),
        "wall_seconds": started.elapsed().as_secs_f64(),
        "merged_shards": dirs.len(),
    });
    write_metadata(&dir, &meta)?;
    print_headlines(&plan, &summaries);
    crate::cli::print_waves(&plan, &outcome.results);
    println!(
        "merged {} shard(s) of batch {:016x}: {} runs; wrote {}",
        dirs.len(),
        identity.hash(),
        units(&plan),
        dir.display()
    );
    Ok(())
}
