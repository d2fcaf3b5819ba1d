//! The command line: clap definitions, scenario resolution and the
//! `run`, `mc`, `scenarios` and `scenario show` commands (`paper` lives in
//! [`crate::paper`]).
//!
//! Every command first turns its arguments into a validated
//! [`crate::plan::Plan`] and checks its output folder, and only then
//! simulates, so bad input never half-runs.

use crate::batch::{ArmSummary, BatchOptions, BatchOutcome, reduce, run_batch, run_units, units};
use crate::checkpoint::{Shard, read_back};
use crate::error::InputError;
use crate::figures::{curve_figures, space_time_figure, speed_over_time_figure, write_figure};
use crate::outdir::{FolderOf, check_folder, clean_temporaries, default_out};
use crate::output::{
    TrajectoryCsvWriter, curves_csv, metadata, now_utc, prepare_out_dir, runs_csv, write_atomic,
    write_metadata,
};
use crate::plan::Plan;
use crate::plot::Colouring;
use crate::presets;
use crate::scenario::{Scenario, parse_key_value, parse_seed};
use crate::simulate::{RunResult, record_streaming};
use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Set by the Ctrl-C / SIGTERM handler; batches stop starting runs.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);
/// Set by a batch while its runs are in flight: only then does the first
/// Ctrl-C or SIGTERM wait for them (they are checkpointed); in every other
/// phase it ends the command at once.
pub static IN_FLIGHT: AtomicBool = AtomicBool::new(false);

/// stopgo: stop-and-go traffic waves and the intelligent vehicles that damp
/// them (Newell's car-following model with perception noise).
#[derive(Debug, Parser)]
#[command(name = "stopgo", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// One simulation: trajectories (CSV), space-time diagram, per-run metrics.
    ///
    /// Writes trajectories.csv (time,vehicle,kind,position,speed), space_time.png/.svg
    /// coloured by speed with intelligent vehicles drawn on top, on the ring also
    /// space_time_by_kind and speed_over_time, plus runs.csv, curves.csv and
    /// metadata.json. An arm is one combination of the scenario's listed values (a
    /// kind, an MPR and any swept field, such as sigma = [0.1, 0.5]); with several
    /// arms, one set of files per arm, named by its values.
    Run(RunArgs),
    /// A Monte Carlo batch in parallel: metric curves with 95 % CI, per-run table, plots.
    ///
    /// Writes curves.csv (open road: each follower's speed std over the window; ring:
    /// cross-vehicle speed std at each step; mean, standard error and 95 % CI over runs),
    /// runs.csv (min spacing, guard activations, overlaps, stopped fraction, headline),
    /// curves.png/.svg and metadata.json, for every arm: every kind at every MPR in every
    /// combination of the swept fields (a list such as sigma = [0.1, 0.5] or a range
    /// { from, to, steps }), each with one column per swept field. Interrupted batches
    /// keep a checkpoint; --resume finishes them with bit-identical output.
    Mc(McArgs),
    /// Reproduces every experiment of docs/model.md §8 into one folder.
    ///
    /// Each figure as PNG and SVG with its CSV, and summary.md / summary.csv with the
    /// headline numbers.
    Paper(PaperArgs),
    /// Merges the shard folders of one batch (`mc --shard I/N`) into its outputs.
    ///
    /// Checks that every shard belongs to the same batch and that none is missing,
    /// unfinished or given twice, then writes exactly what `stopgo mc` writes for the
    /// whole batch: the same CSV and figure bytes, and the same metadata.json except
    /// the fields that describe the process (argv, threads, started_utc, timings).
    Merge(MergeArgs),
    /// Writes (and with --submit, submits) a Slurm array job of shards and its merge.
    ///
    /// OUT/slurm/ gets the scenario, array.sh (one `stopgo mc --shard $SLURM_ARRAY_TASK_ID/N`
    /// per task, into OUT/shards/) and merge.sh (`stopgo merge` into OUT, submitted with
    /// --dependency=afterok on the array). A failed task leaves a resumable shard; the
    /// printed resubmit command finishes it.
    Slurm(crate::slurm::SlurmArgs),
    /// Lists the embedded presets.
    Scenarios,
    /// Shows a scenario (preset or file, with overrides) as TOML to copy and edit.
    Scenario {
        /// What to do with it.
        #[command(subcommand)]
        action: ScenarioAction,
    },
}

/// `stopgo scenario ...`.
#[derive(Debug, Subcommand)]
pub enum ScenarioAction {
    /// Prints the scenario as commented TOML (after validation and overrides).
    Show(ScenarioArgs),
}

/// Which scenario, and overrides of its fields.
#[derive(Debug, Args, Clone)]
pub struct ScenarioArgs {
    /// A preset name (`stopgo scenarios` lists them; `exp1`..`exp6` for short) or a TOML file.
    pub scenario: String,
    /// Overrides a scenario field, e.g. `--set mpr=0.02` or `--set kinds=[AV,MAV]`. Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_key_value)]
    pub set: Vec<(String, String)>,
    /// Master seed (overrides the scenario's `seed`), decimal or 0x hexadecimal.
    #[arg(long, value_parser = parse_seed_arg)]
    pub seed: Option<u64>,
    /// Monte Carlo runs per kind and MPR (overrides the scenario's `runs`).
    #[arg(long)]
    pub runs: Option<i64>,
}

/// `stopgo run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scenario.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Which run of the batch: the same noise and placement as run K of `stopgo mc`.
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub run_index: u64,
    /// Output folder (default out/NAME-runK).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write into a folder that holds other outputs (another scenario's),
    /// replacing them, and write the run even when its estimated output
    /// exceeds the limit (500 MB; the estimate and the limit are printed
    /// when refused).
    #[arg(long)]
    pub force: bool,
}

/// `stopgo mc`.
#[derive(Debug, Args)]
pub struct McArgs {
    /// The scenario.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output folder (default out/NAME).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
    /// Finish the interrupted batch whose checkpoint is in the output folder.
    #[arg(long)]
    pub resume: bool,
    /// Write into a folder that holds other outputs or another batch's checkpoint,
    /// replacing them.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Compute only shard I of N (0 <= I < N) of the batch's (arm, run) units, into a
    /// shard folder (default out/NAME-shard-I-of-N) for `stopgo merge`.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    pub shard: Option<Shard>,
}

/// `stopgo merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Output folder of the merged batch.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Write into a folder that holds other outputs, replacing them.
    #[arg(long)]
    pub force: bool,
    /// The shard folders (or glob patterns such as 'out/exp6-shard-*').
    #[arg(value_name = "SHARD_DIR", required = true)]
    pub shards: Vec<String>,
}

/// `I/N` with `0 <= I < N`.
pub fn parse_shard(text: &str) -> Result<Shard, String> {
    let bad = || {
        format!(
            "`{}` is invalid: allowed is I/N with whole numbers 0 <= I < N, e.g. 0/4",
            cut_echo(text)
        )
    };
    let (i, n) = text.split_once('/').ok_or_else(bad)?;
    let (index, count): (u32, u32) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if count == 0 || index >= count {
        return Err(bad());
    }
    Ok(Shard { index, count })
}

/// Echoed input, cut at about 200 characters.
fn cut_echo(text: &str) -> String {
    if text.chars().count() <= 200 {
        text.to_string()
    } else {
        format!("{}...", text.chars().take(200).collect::<String>())
    }
}

/// `stopgo paper`.
#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "out/paper")]
    pub out: PathBuf,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
    /// Finish an interrupted `paper` from the checkpoints in the output folder.
    #[arg(long)]
    pub resume: bool,
    /// Caps every experiment's runs at N, for a quick check of the whole
    /// pipeline (the summary and metadata.json record it). Default: no cap.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub max_runs: Option<u64>,
    /// Write into a folder that holds other outputs (another command's, or a
    /// paper of other --max-runs), replacing them.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
}

fn parse_seed_arg(text: &str) -> Result<u64, String> {
    parse_seed(text).ok_or_else(|| {
        format!("`{text}` is invalid: allowed is 0 to 18446744073709551615 (decimal or 0x hex)")
    })
}

/// The worker count: `--threads`, or every available core.
pub fn thread_count(requested: Option<u32>) -> usize {
    requested.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        |n| n as usize,
    )
}

/// The scenario named by `args` (preset or file) with every override
/// applied, validated.
pub fn load_plan(args: &ScenarioArgs) -> Result<Plan> {
    let base = match presets::load(&args.scenario) {
        Some(preset) => preset?,
        None => {
            let path = Path::new(&args.scenario);
            let text = crate::scenario::read_scenario_file(path).map_err(|e| {
                InputError::new(format!(
                    "scenario `{}` is neither a preset (`stopgo scenarios` lists them) nor a \
                     readable TOML file: {e}",
                    args.scenario
                ))
            })?;
            let mut s = Scenario::from_toml(&text, &path.display().to_string())?;
            if s.name == Scenario::default().name
                && let Some(stem) = path.file_stem().and_then(|s| s.to_str())
            {
                s.name = stem
                    .chars()
                    .map(|c| {
                        if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                            c
                        } else {
                            '_'
                        }
                    })
                    .collect();
            }
            s
        }
    };
    let mut overrides = args.set.clone();
    if let Some(seed) = args.seed {
        overrides.push(("seed".into(), format!("\"{seed}\"")));
    }
    if let Some(runs) = args.runs {
        overrides.push(("runs".into(), runs.to_string()));
    }
    let scenario = base.apply_overrides(&overrides)?;
    Plan::new(&scenario)
}

/// The command line that repeats this one with `--resume`.
fn resume_hint() -> String {
    let mut args: Vec<String> = std::env::args()
        .map(|a| {
            if a.is_empty() || a.contains(|c: char| c.is_whitespace() || "'\"$\\".contains(c)) {
                format!("'{}'", a.replace('\'', "'\\''"))
            } else {
                a
            }
        })
        .collect();
    if !args.iter().any(|a| a == "--resume") {
        args.push("--resume".into());
    }
    args.join(" ")
}

/// Parses the arguments and runs the command; `main` maps the error.
pub fn main_with_args(args: impl IntoIterator<Item = std::ffi::OsString>) -> Result<()> {
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            // Help and version go to stdout with exit 0; usage errors exit 2.
            e.exit();
        }
    };
    install_interrupt_handler();
    match cli.command {
        Command::Scenarios => cmd_scenarios(),
        Command::Scenario {
            action: ScenarioAction::Show(args),
        } => cmd_show(&args),
        Command::Run(args) => cmd_run(&args),
        Command::Mc(args) => cmd_mc(&args),
        Command::Merge(args) => crate::merge::cmd_merge(&args),
        Command::Slurm(args) => crate::slurm::cmd_slurm(&args),
        Command::Paper(args) => crate::paper::cmd_paper(&args),
    }
}

/// Ctrl-C and SIGTERM, in every phase of every command. While a batch's
/// runs are in flight, the first stops it after them (they are
/// checkpointed) and a second exits at once. In any other phase (reading
/// the scenario, checking folders, writing outputs) the first exits at
/// once: nothing is lost, since every output is written atomically and a
/// checkpoint is removed only after the outputs are written.
fn install_interrupt_handler() {
    let result = ctrlc::set_handler(|| {
        if !IN_FLIGHT.load(Ordering::SeqCst) || INTERRUPTED.swap(true, Ordering::SeqCst) {
            eprintln!("\nstopgo: interrupted");
            std::process::exit(crate::error::EXIT_INTERRUPTED);
        }
        eprintln!("\nstopping after the runs in flight (Ctrl-C again to quit now)");
    });
    if let Err(e) = result {
        eprintln!(
            "warning: cannot catch Ctrl-C ({e}); an interrupted batch still keeps its checkpoint"
        );
    }
}

fn cmd_scenarios() -> Result<()> {
    println!("Embedded scenarios (stopgo scenario show NAME prints one):\n");
    for (name, _) in presets::PRESETS {
        let s = presets::load(name).context("an embedded preset")??;
        let plan = Plan::new(&s)?;
        println!(
            "  {name:<24} {} arm(s) x {} run(s), {} steps\n      {}",
            plan.arms.len(),
            plan.runs,
            plan.steps,
            s.description
        );
    }
    Ok(())
}

fn cmd_show(args: &ScenarioArgs) -> Result<()> {
    let plan = load_plan(args)?;
    print!("{}", crate::plan::show(&plan)?);
    Ok(())
}

/// What `run`-style outputs to draw.
#[derive(Clone, Copy, Debug)]
pub struct RunFigures {
    /// Space-time coloured by speed.
    pub by_speed: bool,
    /// Space-time with HV grey and intelligent vehicles red.
    pub by_kind: bool,
    /// Speed over time (ring).
    pub speed_over_time: bool,
    /// Space-time coloured by speed with the fitted wave fronts drawn over
    /// it, for the arms that have fronts to fit.
    pub wave_fronts: bool,
}

impl RunFigures {
    /// How many figures each arm gets (at most).
    pub fn count(self) -> u64 {
        u64::from(self.by_speed)
            + u64::from(self.by_kind)
            + u64::from(self.speed_over_time)
            + u64::from(self.wave_fronts)
    }
}

/// Runs run `run` of every arm of `plan`, writing trajectories and figures
/// named `{prefix}trajectories{suffix}.csv` and so on into `dir`. Returns
/// the results by arm and the files written.
pub fn write_run_outputs(
    plan: &Plan,
    dir: &Path,
    prefix: &str,
    run: u64,
    figures: RunFigures,
) -> Result<(Vec<Vec<RunResult>>, Vec<PathBuf>)> {
    let mut results = Vec::new();
    let mut files = Vec::new();
    for arm in 0..plan.arms.len() {
        let suffix = if plan.arms.len() == 1 {
            String::new()
        } else {
            format!("_{}", plan.file_label(arm))
        };
        let csv = dir.join(format!("{prefix}trajectories{suffix}.csv"));
        let (result, traj) = record_streaming(plan, arm, run, TrajectoryCsvWriter::create(&csv)?)?;
        files.push(csv);
        let title = crate::figures::run_title(plan, arm, run);
        if figures.by_speed {
            let fig = space_time_figure(
                plan,
                arm,
                &title,
                &traj,
                Colouring::BySpeed {
                    max_speed: plan.setting(arm).params.free_flow_speed,
                },
                &[],
                "",
            )?;
            files.extend(write_figure(
                dir,
                &format!("{prefix}space_time{suffix}"),
                &fig,
            )?);
        }
        if figures.by_kind {
            let fig = space_time_figure(plan, arm, &title, &traj, Colouring::ByKind, &[], "")?;
            files.extend(write_figure(
                dir,
                &format!("{prefix}space_time_by_kind{suffix}"),
                &fig,
            )?);
        }
        if figures.wave_fronts
            && let Some(fig) = crate::figures::wave_front_figure(plan, arm, &title, &traj)?
        {
            files.extend(write_figure(
                dir,
                &format!("{prefix}wave_fronts{suffix}"),
                &fig,
            )?);
        }
        if figures.speed_over_time {
            let fig = speed_over_time_figure(plan, arm, &title, &traj)?;
            files.extend(write_figure(
                dir,
                &format!("{prefix}speed_over_time{suffix}"),
                &fig,
            )?);
        }
        results.push(vec![result]);
    }
    Ok((results, files))
}

/// Writes a batch's tables and curve figures as `{prefix}curves.csv`,
/// `{prefix}runs.csv` and `{prefix}curves{suffix}.png/.svg`.
pub fn write_batch_outputs(
    plan: &Plan,
    dir: &Path,
    prefix: &str,
    outcome: &BatchOutcome,
) -> Result<(Vec<ArmSummary>, Vec<PathBuf>)> {
    let summaries = reduce(&outcome.results);
    let files = write_reduced_outputs(plan, dir, prefix, &summaries, |runs| {
        write_atomic(runs, &runs_csv(plan, &outcome.results, 0))
    })?;
    Ok((summaries, files))
}

/// The files of [`write_batch_outputs`] from a batch's reduced `summaries`,
/// with `write_runs` writing the per-run table at the path it is given
/// (a merge that streams its runs has written it already). Returns the
/// files, in the order `metadata.json` lists them.
pub fn write_reduced_outputs(
    plan: &Plan,
    dir: &Path,
    prefix: &str,
    summaries: &[ArmSummary],
    write_runs: impl FnOnce(&Path) -> Result<()>,
) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let curves = dir.join(format!("{prefix}curves.csv"));
    write_atomic(&curves, &curves_csv(plan, summaries))?;
    files.push(curves);
    let runs = dir.join(format!("{prefix}runs.csv"));
    write_runs(&runs)?;
    files.push(runs);
    let title = crate::figures::batch_title(plan);
    for (suffix, fig) in curve_figures(plan, &title, summaries)? {
        files.extend(write_figure(dir, &format!("{prefix}curves{suffix}"), &fig)?);
    }
    Ok(files)
}

pub(crate) fn file_names(files: &[PathBuf]) -> Vec<String> {
    files
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect()
}

fn cmd_run(args: &RunArgs) -> Result<()> {
    let started = Instant::now();
    let started_utc = now_utc();
    let plan = load_plan(&args.scenario)?;
    let k = args.run_index;
    if k >= plan.runs {
        return Err(InputError::field(
            "--run-index",
            k,
            format_args!("0 to runs - 1 = {} (run K of the batch)", plan.runs - 1),
        )
        .into());
    }
    let ring = plan.is_ring();
    let figures = RunFigures {
        by_speed: true,
        by_kind: ring,
        speed_over_time: ring,
        wave_fronts: false,
    };
    crate::simulate::check_run_output_size(&plan, figures.count(), args.force)?;
    let dir = match &args.out {
        Some(dir) => dir.clone(),
        None => default_out("name", &format!("{}-run{k}", plan.scenario.name))?,
    };
    let dir = prepare_out_dir(&dir)?;
    clean_temporaries(&dir);
    check_folder(&dir, &folder_of(&plan, "run")?, args.force)?;
    let (results, mut files) = write_run_outputs(&plan, &dir, "", k, figures)?;
    let simulated = started.elapsed();
    let runs_path = dir.join("runs.csv");
    write_atomic(&runs_path, &runs_csv(&plan, &results, k))?;
    let curves_path = dir.join("curves.csv");
    write_atomic(&curves_path, &curves_csv(&plan, &reduce(&results)))?;
    files.extend([runs_path, curves_path]);
    let mut meta = metadata(&plan, "run")?;
    meta["run_index"] = k.into();
    meta["files"] = file_names(&files).into();
    meta["started_utc"] = started_utc.into();
    meta["timings"] = serde_json::json!({
        "simulate_and_write_seconds": simulated.as_secs_f64(),
        "wall_seconds": started.elapsed().as_secs_f64(),
    });
    write_metadata(&dir, &meta)?;
    for (arm, r) in results.iter().enumerate() {
        let r = &r[0];
        println!(
            "{:<12} {} = {:.4} m/s, min spacing {:.3} m, guard activations {}, overlaps {}, stopped {:.4}",
            plan.label(arm),
            crate::output::headline_name(&plan),
            r.headline(),
            r.min_spacing,
            r.guard_activations,
            r.overlaps,
            r.stopped_fraction
        );
    }
    println!("wrote {}", dir.display());
    Ok(())
}

/// The checkpoint file of a batch written to `dir` under `prefix`.
pub fn checkpoint_path(dir: &Path, prefix: &str) -> PathBuf {
    dir.join(format!(".{prefix}checkpoint.stopgo"))
}

/// Refuses, before any work, a checkpoint held by a running batch, and an
/// unfinished batch's checkpoint without `--resume` (the batch checks again
/// as it takes the file: this only fails early). A file without a complete
/// header counts as no checkpoint.
pub fn check_checkpoint(path: &Path, resume: bool) -> Result<()> {
    let Some(found) = read_back(path, false)? else {
        return Ok(());
    };
    if let Some(who) = found.held_by {
        return Err(InputError::new(format!(
            "checkpoint {} is held by {who}, a batch still running: allowed is waiting for it \
             to end (or stopping it, then --resume), or another --out",
            path.display()
        ))
        .into());
    }
    if !resume {
        return Err(InputError::new(format!(
            "{} holds the checkpoint of an unfinished batch: allowed is --resume to finish it, \
             or --force (or removing the checkpoint, or another --out) to start over",
            path.display()
        ))
        .into());
    }
    Ok(())
}

/// What an output folder of `command` for `plan` holds.
pub fn folder_of(plan: &Plan, command: &str) -> Result<FolderOf> {
    Ok(FolderOf {
        command: command.to_string(),
        scenario_toml: toml::to_string(&plan.scenario).context("scenario as TOML")?,
    })
}

/// The file a finished shard keeps in its folder.
pub const SHARD_FILE: &str = "shard.stopgo";

fn cmd_mc(args: &McArgs) -> Result<()> {
    let started = Instant::now();
    let started_utc = now_utc();
    let plan = load_plan(&args.scenario)?;
    let shard = args.shard.unwrap_or(Shard::WHOLE);
    if u64::from(shard.count) > units(&plan) {
        return Err(InputError::field(
            "--shard",
            shard,
            format_args!(
                "N from 1 to {} (the batch's runs x arms, so that no shard is empty)",
                units(&plan)
            ),
        )
        .into());
    }
    let sharded = args.shard.is_some();
    let dir = match &args.out {
        Some(dir) => dir.clone(),
        None if sharded => default_out(
            "name",
            &format!(
                "{}-shard-{}-of-{}",
                plan.scenario.name, shard.index, shard.count
            ),
        )?,
        None => default_out("name", &plan.scenario.name)?,
    };
    let dir = prepare_out_dir(&dir)?;
    clean_temporaries(&dir);
    let command = if sharded {
        format!("mc --shard {shard}")
    } else {
        "mc".to_string()
    };
    check_folder(&dir, &folder_of(&plan, &command)?, args.force)?;
    let ck = checkpoint_path(&dir, "");
    let threads = thread_count(args.threads);
    let hint = resume_hint();
    let opts = BatchOptions {
        force: args.force,
        shard,
        ..command_line_batch(&plan, threads, &ck, args.resume, &hint)
    };
    if sharded {
        return shard_mc(&plan, &dir, &opts, started, &started_utc);
    }
    let outcome = run_batch(&plan, &opts)?;
    let write_start = Instant::now();
    let (summaries, files) = write_batch_outputs(&plan, &dir, "", &outcome)?;
    let mut meta = batch_metadata(&plan, threads, outcome.resumed, &files, &started_utc)?;
    let simulated = (plan.vehicle_steps() as f64)
        * (1.0 - outcome.resumed as f64 / (plan.arms.len() as f64 * plan.runs as f64));
    meta["timings"] = serde_json::json!({
        "simulate_seconds": outcome.elapsed.as_secs_f64(),
        "write_seconds": write_start.elapsed().as_secs_f64(),
        "wall_seconds": started.elapsed().as_secs_f64(),
        "vehicle_steps_simulated": simulated,
        "vehicle_steps_per_second": simulated / outcome.elapsed.as_secs_f64(),
    });
    write_metadata(&dir, &meta)?;
    if let Some(ck) = outcome.checkpoint {
        ck.finish()?;
    }
    print_headlines(&plan, &summaries);
    print_waves(&plan, &outcome.results);
    println!(
        "{} runs in {:.2} s on {threads} thread(s); wrote {}",
        plan.arms.len() as u64 * plan.runs,
        outcome.elapsed.as_secs_f64(),
        dir.display()
    );
    Ok(())
}

/// `metadata.json` of a whole batch, as `mc` and `merge` write it (the
/// caller adds `timings`). Only `argv`, `threads`, `resumed_runs`,
/// `started_utc` and `timings` describe the process rather than the batch.
pub fn batch_metadata(
    plan: &Plan,
    threads: usize,
    resumed: usize,
    files: &[PathBuf],
    started_utc: &str,
) -> Result<serde_json::Value> {
    let mut meta = metadata(plan, "mc")?;
    meta["threads"] = threads.into();
    meta["resumed_runs"] = resumed.into();
    meta["files"] = file_names(files).into();
    meta["started_utc"] = started_utc.into();
    Ok(meta)
}

/// `mc --shard I/N`: runs the shard's units and keeps their records as
/// `shard.stopgo` (the finished checkpoint), with a `metadata.json` that
/// names the batch and the shard.
fn shard_mc(
    plan: &Plan,
    dir: &Path,
    opts: &BatchOptions<'_>,
    started: Instant,
    started_utc: &str,
) -> Result<()> {
    let shard = opts.shard;
    let done = dir.join(SHARD_FILE);
    let identity = crate::batch::batch_identity(plan)?;
    if opts.resume
        && let Some(found) = read_back(&done, false)?
        && found.header.identity == identity
        && found.header.shard == shard
        && opts.checkpoint.is_some_and(|ck| !ck.exists())
    {
        println!(
            "shard {shard} of batch {:016x} is already complete in {}",
            identity.hash(),
            dir.display()
        );
        return Ok(());
    }
    let outcome = run_units(plan, opts)?;
    let mut meta = metadata(plan, "mc")?;
    meta["shard"] = shard.to_string().into();
    meta["batch"] = format!("{:016x}", identity.hash()).into();
    meta["units"] = serde_json::json!([outcome.units.start, outcome.units.end]);
    meta["threads"] = opts.threads.into();
    meta["resumed_runs"] = outcome.resumed.into();
    meta["files"] = vec![SHARD_FILE].into();
    meta["started_utc"] = started_utc.into();
    meta["timings"] = serde_json::json!({
        "simulate_seconds": outcome.elapsed.as_secs_f64(),
        "wall_seconds": started.elapsed().as_secs_f64(),
    });
    write_metadata(dir, &meta)?;
    if let Some(ck) = outcome.checkpoint {
        ck.keep_as(&done)?;
    }
    println!(
        "shard {shard}: {} of {} runs (units {} to {}) in {:.2} s; wrote {}",
        outcome.units.end - outcome.units.start,
        units(plan),
        outcome.units.start,
        outcome.units.end - 1,
        outcome.elapsed.as_secs_f64(),
        dir.display()
    );
    Ok(())
}

/// Options of a batch started from the command line: a progress bar on a
/// terminal, a checkpoint in the output folder, and Ctrl-C or SIGTERM
/// stopping it resumably.
pub fn command_line_batch<'a>(
    plan: &'a Plan,
    threads: usize,
    checkpoint: &'a std::path::Path,
    resume: bool,
    resume_hint: &'a str,
) -> BatchOptions<'a> {
    BatchOptions {
        threads,
        progress: true,
        checkpoint: Some(checkpoint),
        resume,
        interrupt: Some(&INTERRUPTED),
        in_flight: Some(&IN_FLIGHT),
        resume_hint,
        label: &plan.scenario.name,
        ..BatchOptions::default()
    }
}

/// Prints each arm's wave speed beside Newell's and Sugiyama's (km/h), for
/// the arms where any run had a wave to measure.
pub fn print_waves(plan: &Plan, results: &[Vec<RunResult>]) {
    print_wave_summaries(plan, &crate::stats::wave_summaries(plan, results));
}

/// [`print_waves`] of the arms' wave summaries.
pub fn print_wave_summaries(plan: &Plan, waves: &[crate::stats::WaveSummary]) {
    for (arm, w) in waves.iter().enumerate() {
        if w.runs_with_wave > 0 {
            println!("{:<12} {}", plan.label(arm), w.text());
        }
    }
}

/// Prints each arm's headline estimate.
pub fn print_headlines(plan: &Plan, summaries: &[ArmSummary]) {
    let name = crate::output::headline_name(plan);
    for (arm, s) in summaries.iter().enumerate() {
        let h = s.headline;
        println!(
            "{:<12} {name} = {:.4} m/s (95 % CI {:.4} to {:.4}, {} runs)",
            plan.label(arm),
            h.mean,
            h.ci_low,
            h.ci_high,
            h.n
        );
    }
}
