//! The command line: clap definitions, scenario resolution and the
//! `run`, `mc`, `scenarios` and `scenario show` commands (`paper` lives in
//! [`crate::paper`]).
//!
//! Every command first turns its arguments into a validated
//! [`crate::plan::Plan`] and checks its output folder, and only then
//! simulates, so bad input never half-runs.

use crate::batch::{ArmSummary, BatchOptions, BatchOutcome, reduce, run_batch};
use crate::error::InputError;
use crate::figures::{curve_figures, space_time_figure, speed_over_time_figure, write_figure};
use crate::output::{
    curves_csv, metadata, now_utc, prepare_out_dir, runs_csv, trajectories_csv, write_atomic,
    write_metadata,
};
use crate::plan::Plan;
use crate::plot::Colouring;
use crate::presets;
use crate::scenario::{Scenario, parse_key_value, parse_seed};
use crate::simulate::{RunResult, record};
use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Set by the Ctrl-C / SIGTERM handler; batches stop starting runs.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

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
    /// metadata.json. With several kinds or MPRs, one set of files per arm.
    Run(RunArgs),
    /// A Monte Carlo batch in parallel: metric curves with 95 % CI, per-run table, plots.
    ///
    /// Writes curves.csv (open road: each follower's speed std over the window; ring:
    /// cross-vehicle speed std at each step; mean, standard error and 95 % CI over runs),
    /// runs.csv (min spacing, guard activations, overlaps, stopped fraction, headline),
    /// curves.png/.svg and metadata.json. Interrupted batches keep a checkpoint;
    /// --resume finishes them with bit-identical output.
    Mc(McArgs),
    /// Reproduces every experiment of MODEL.md section 8 into one folder.
    ///
    /// Each figure as PNG and SVG with its CSV, and summary.md / summary.csv with the
    /// headline numbers.
    Paper(PaperArgs),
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
    match cli.command {
        Command::Scenarios => cmd_scenarios(),
        Command::Scenario {
            action: ScenarioAction::Show(args),
        } => cmd_show(&args),
        Command::Run(args) => cmd_run(&args),
        Command::Mc(args) => {
            install_interrupt_handler();
            cmd_mc(&args)
        }
        Command::Paper(args) => {
            install_interrupt_handler();
            crate::paper::cmd_paper(&args)
        }
    }
}

/// Ctrl-C and SIGTERM: the first stops the batch after the runs in flight
/// (they are checkpointed); a second exits at once.
fn install_interrupt_handler() {
    let result = ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, Ordering::SeqCst) {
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
        let (result, traj) = record(plan, arm, run)?;
        let label = plan.label(arm);
        let suffix = if plan.arms.len() == 1 {
            String::new()
        } else {
            format!("_{}", plan.file_label(arm))
        };
        let csv = dir.join(format!("{prefix}trajectories{suffix}.csv"));
        write_atomic(&csv, &trajectories_csv(&traj))?;
        files.push(csv);
        let title = format!("{}: {label}, run {run}", plan.scenario.name);
        if figures.by_speed {
            let fig = space_time_figure(
                plan,
                &title,
                &traj,
                Colouring::BySpeed {
                    max_speed: plan.setting(arm).params.free_flow_speed,
                },
            )?;
            files.extend(write_figure(
                dir,
                &format!("{prefix}space_time{suffix}"),
                &fig,
            )?);
        }
        if figures.by_kind {
            let fig = space_time_figure(plan, &title, &traj, Colouring::ByKind)?;
            files.extend(write_figure(
                dir,
                &format!("{prefix}space_time_by_kind{suffix}"),
                &fig,
            )?);
        }
        if figures.speed_over_time {
            let fig = speed_over_time_figure(&title, &traj)?;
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
    let mut files = Vec::new();
    let curves = dir.join(format!("{prefix}curves.csv"));
    write_atomic(&curves, &curves_csv(plan, &summaries))?;
    files.push(curves);
    let runs = dir.join(format!("{prefix}runs.csv"));
    write_atomic(&runs, &runs_csv(plan, &outcome.results, 0))?;
    files.push(runs);
    let what = if plan.is_ring() {
        "cross-vehicle speed std over time"
    } else {
        "speed std per follower"
    };
    let title = format!("{}: {what}", plan.scenario.name);
    for (suffix, fig) in curve_figures(plan, &title, &summaries)? {
        files.extend(write_figure(dir, &format!("{prefix}curves{suffix}"), &fig)?);
    }
    Ok((summaries, files))
}

fn file_names(files: &[PathBuf]) -> Vec<String> {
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
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/{}-run{k}", plan.scenario.name)));
    let dir = prepare_out_dir(&dir)?;
    let ring = plan.is_ring();
    let (results, mut files) = write_run_outputs(
        &plan,
        &dir,
        "",
        k,
        RunFigures {
            by_speed: true,
            by_kind: ring,
            speed_over_time: ring,
        },
    )?;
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

/// Refuses to overwrite an unfinished batch's checkpoint without `--resume`.
pub fn check_checkpoint(path: &Path, resume: bool) -> Result<()> {
    if !resume && path.exists() {
        return Err(InputError::new(format!(
            "{} holds the checkpoint of an unfinished batch: allowed is --resume to finish it, \
             or removing the checkpoint (or choosing another --out) to start over",
            path.display()
        ))
        .into());
    }
    Ok(())
}

fn cmd_mc(args: &McArgs) -> Result<()> {
    let started = Instant::now();
    let started_utc = now_utc();
    let plan = load_plan(&args.scenario)?;
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/{}", plan.scenario.name)));
    let dir = prepare_out_dir(&dir)?;
    let ck = checkpoint_path(&dir, "");
    check_checkpoint(&ck, args.resume)?;
    let threads = thread_count(args.threads);
    let hint = resume_hint();
    let outcome = run_batch(
        &plan,
        &command_line_batch(&plan, threads, &ck, args.resume, &hint),
    )?;
    let write_start = Instant::now();
    let (summaries, files) = write_batch_outputs(&plan, &dir, "", &outcome)?;
    let mut meta = metadata(&plan, "mc")?;
    meta["threads"] = threads.into();
    meta["resumed_runs"] = outcome.resumed.into();
    meta["files"] = file_names(&files).into();
    meta["started_utc"] = started_utc.into();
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
    std::fs::remove_file(&ck)
        .with_context(|| format!("removing the finished checkpoint {}", ck.display()))?;
    print_headlines(&plan, &summaries);
    println!(
        "{} runs in {:.2} s on {threads} thread(s); wrote {}",
        plan.arms.len() as u64 * plan.runs,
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
        resume_hint,
        label: &plan.scenario.name,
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
