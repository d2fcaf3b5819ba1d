//! `stopgo paper`: every experiment of docs/model.md §8, on the embedded
//! presets, into one folder.
//!
//! Figures are named after the experiment (`fig1_space_time.png`,
//! `fig4_curves_mpr2pct.svg`, ...), each beside the CSV it was drawn from.
//! `summary.md` and `summary.csv` hold the headline numbers: for each kind
//! and MPR, the last follower's speed std on the open road (with its
//! reduction against all HV) and the ring's cross-vehicle speed std at the
//! end of the horizon. Each batch keeps a checkpoint until the whole paper
//! is written, so `--resume` after an interruption redoes nothing.

use crate::batch::{ArmSummary, BatchOptions, run_batch};
use crate::cli::{
    PaperArgs, RunFigures, check_checkpoint, checkpoint_path, command_line_batch, thread_count,
    write_batch_outputs, write_run_outputs,
};
use crate::outdir::{FolderOf, check_folder, clean_temporaries};
use crate::output::{float, metadata, now_utc, prepare_out_dir, write_atomic, write_metadata};
use crate::plan::{Plan, percent};
use crate::scenario::PlacementKind;
use crate::simulate::RunResult;
use crate::stats::{Estimate, estimate, t_quantile_975};
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One line of the summary table.
#[derive(Clone, Debug, PartialEq)]
pub struct SummaryRow {
    /// Experiment number (1 to 6).
    pub experiment: u32,
    /// Preset name.
    pub scenario: String,
    /// `open` or `ring`.
    pub road: &'static str,
    /// Intelligent kind (HV for the baseline).
    pub kind: &'static str,
    /// MPR.
    pub mpr: f64,
    /// Intelligent vehicles on the road.
    pub intelligent: usize,
    /// Placement rule.
    pub placement: &'static str,
    /// Metric name.
    pub metric: &'static str,
    /// The estimate over runs.
    pub estimate: Estimate,
    /// `100 (1 - mean / mean_all_HV)`, when the experiment has a baseline.
    pub reduction_pct: Option<f64>,
    /// Whether the wave speed was measured for this experiment (set by
    /// [`set_wave_speeds`]); the table then has a wave-speed column.
    pub wave_measured: bool,
    /// The wave speed (m/s, negative upstream) over the runs that have a
    /// wave to measure (docs/model.md §7.1), with how many runs those are
    /// in `n`; `None` when no run had a wave.
    pub wave_speed: Option<Estimate>,
}

fn placement_name(plan: &Plan) -> &'static str {
    match plan.placement {
        PlacementKind::Random => "random",
        PlacementKind::Even => "even",
        PlacementKind::Block => "block",
        PlacementKind::Explicit => "explicit",
    }
}

/// The summary rows of one experiment.
pub fn summary_rows(experiment: u32, plan: &Plan, headlines: &[Estimate]) -> Vec<SummaryRow> {
    let baseline = plan
        .arms
        .iter()
        .position(|a| a.is_baseline())
        .map(|i| headlines[i].mean);
    plan.arms
        .iter()
        .zip(headlines)
        .map(|(a, e)| SummaryRow {
            experiment,
            scenario: plan.scenario.name.clone(),
            road: if plan.is_ring() { "ring" } else { "open" },
            kind: a.kind.name(),
            mpr: a.mpr,
            intelligent: a.intelligent,
            placement: placement_name(plan),
            metric: crate::output::headline_name(plan),
            estimate: *e,
            reduction_pct: baseline.map(|b| 100.0 * (1.0 - e.mean / b)),
            wave_measured: false,
            wave_speed: None,
        })
        .collect()
}

/// Fills the wave-speed estimates of one experiment's `rows` (one per arm,
/// in order) from the runs' wave speeds, m/s (`None`: the run had no wave
/// to measure): the mean and Student-t 95 % CI over the runs with a wave.
pub fn set_wave_speeds(rows: &mut [SummaryRow], per_arm: &[Vec<Option<f64>>]) {
    for (row, runs) in rows.iter_mut().zip(per_arm) {
        row.wave_measured = true;
        let measured: Vec<f64> = runs.iter().flatten().copied().collect();
        row.wave_speed = (!measured.is_empty()).then(|| {
            let n = measured.len();
            estimate(&measured, t_quantile_975(n.saturating_sub(1)))
        });
    }
}

/// Newell's wave speed in congestion for the default parameters,
/// `-s_j / tau` = -7.5 m / 1.5 s, in km/h.
pub const NEWELL_WAVE_KMH: f64 = -18.0;
/// The wave speed Sugiyama et al. (2008) observed on a real ring (22 cars on
/// 230 m), about -20 km/h.
pub const SUGIYAMA_WAVE_KMH: f64 = -20.0;

/// A wave-speed estimate for the summary table, in km/h.
fn wave_cell(wave: Option<&Estimate>, runs: usize) -> String {
    match wave {
        None => "no wave".into(),
        Some(e) if e.ci_low.is_nan() => format!("{:.2} ({} of {runs} runs)", 3.6 * e.mean, e.n),
        Some(e) => format!(
            "{:.2} ({:.2} to {:.2}; {} of {runs} runs)",
            3.6 * e.mean,
            3.6 * e.ci_low,
            3.6 * e.ci_high,
            e.n
        ),
    }
}

/// `summary.csv`: one row per experiment, kind and MPR.
pub fn summary_csv(rows: &[SummaryRow]) -> Vec<u8> {
    let mut out = String::from(
        "experiment,scenario,road,kind,mpr,intelligent,placement,metric,mean,std_error,\
         ci95_low,ci95_high,runs,reduction_vs_all_hv_pct\n",
    );
    for r in rows {
        let e = &r.estimate;
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.experiment,
            r.scenario,
            r.road,
            r.kind,
            float(r.mpr),
            r.intelligent,
            r.placement,
            r.metric,
            float(e.mean),
            float(e.std_error),
            float(e.ci_low),
            float(e.ci_high),
            e.n,
            r.reduction_pct.map_or(String::new(), float)
        );
    }
    out.into_bytes()
}

/// `summary.md`: the same numbers, rounded for reading.
pub fn summary_markdown(rows: &[SummaryRow], header: &str) -> String {
    let mut out = String::from(header);
    let mut last = 0;
    let mut waves = false;
    for r in rows {
        if r.experiment != last {
            waves = rows
                .iter()
                .any(|o| o.experiment == r.experiment && o.wave_measured);
            last = r.experiment;
            let what = if r.road == "ring" {
                "cross-vehicle speed std at the end of the horizon (m/s)"
            } else {
                "last follower's speed std over the window (m/s)"
            };
            let _ = write!(
                out,
                "\n## Experiment {} (`{}`): {what}\n\n",
                r.experiment, r.scenario
            );
            if waves {
                let _ = write!(
                    out,
                    "Wave speed: the speed of the stop-and-go waves relative to the road, \
                     negative upstream (docs/model.md §7.1), mean and 95 % CI over the runs \
                     that have a wave; Newell's model predicts -s_j/tau = {NEWELL_WAVE_KMH:.0} \
                     km/h, Sugiyama et al. (2008) observed about {SUGIYAMA_WAVE_KMH:.0} km/h on \
                     a real ring.\n\n\
                     | kind | MPR | intelligent | placement | runs | mean | 95 % CI | reduction vs all-HV | wave speed (km/h) |\n\
                     |---|---|---|---|---|---|---|---|---|\n"
                );
            } else {
                out.push_str(
                    "| kind | MPR | intelligent | placement | runs | mean | 95 % CI | reduction vs all-HV |\n|---|---|---|---|---|---|---|---|\n",
                );
            }
        }
        let e = &r.estimate;
        let ci = if e.ci_low.is_nan() {
            "n/a (1 run)".to_string()
        } else {
            format!("{:.4} to {:.4}", e.ci_low, e.ci_high)
        };
        let reduction = r
            .reduction_pct
            // `+ 0.0` turns a -0.0 into 0.0, so an exact tie never reads "-0.0 %".
            .map_or(String::new(), |p| format!("{:.1} %", round1(p) + 0.0));
        let wave = if waves && r.wave_measured {
            format!(" {} |", wave_cell(r.wave_speed.as_ref(), e.n))
        } else if waves {
            " not measured |".to_string()
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            "| {} | {} % | {} | {} | {} | {:.4} | {ci} | {reduction} |{wave}",
            r.kind,
            percent(r.mpr),
            r.intelligent,
            r.placement,
            e.n,
            e.mean
        );
    }
    out
}

/// Rounds to one decimal, as printed (so that -0.04 prints as 0.0, not -0.0).
fn round1(v: f64) -> f64 {
    (v * 10.0).round() / 10.0
}

fn load(name: &str, max_runs: Option<u64>) -> Result<Plan> {
    let mut scenario =
        crate::presets::load(name).with_context(|| format!("preset {name} is missing"))??;
    if let Some(cap) = max_runs {
        scenario.runs = scenario.runs.min(i64::try_from(cap).unwrap_or(i64::MAX));
    }
    Plan::new(&scenario)
}

/// What a paper folder holds, for the output-folder check
/// ([`check_folder`]): the command, its `--max-runs` and a hash of the
/// experiments' scenarios. A paper does not replace another command's or
/// scenario's outputs, or a paper of other runs, without `--force`.
fn paper_folder(plans: &[Plan], max_runs: Option<u64>) -> Result<FolderOf> {
    let mut scenarios = String::new();
    for p in plans {
        scenarios.push_str(&toml::to_string(&p.scenario).context("scenario as TOML")?);
    }
    let mut t = toml::Table::new();
    if let Some(n) = max_runs {
        t.insert(
            "max_runs".into(),
            i64::try_from(n).unwrap_or(i64::MAX).into(),
        );
    }
    t.insert(
        "experiments".into(),
        format!("{:016x}", crate::checkpoint::fnv1a(scenarios.as_bytes())).into(),
    );
    Ok(FolderOf {
        command: "paper".into(),
        scenario_toml: toml::to_string(&t).context("paper folder as TOML")?,
    })
}

/// Runs `stopgo paper`.
pub fn cmd_paper(args: &PaperArgs) -> Result<()> {
    let started = Instant::now();
    let started_utc = now_utc();
    let plans: Vec<Plan> = crate::presets::PRESETS
        .iter()
        .map(|(name, _)| load(name, args.max_runs))
        .collect::<Result<_>>()?;
    let dir = prepare_out_dir(&args.out)?;
    clean_temporaries(&dir);
    let folder = paper_folder(&plans, args.max_runs)?;
    check_folder(&dir, &folder, args.force)?;
    let prefixes: Vec<String> = (1..=plans.len()).map(|i| format!("fig{i}_")).collect();
    for p in &prefixes {
        check_checkpoint(&checkpoint_path(&dir, p), args.resume || args.force)?;
    }
    let threads = thread_count(args.threads);
    let hint = format!(
        "stopgo paper --out {} --threads {threads} --resume",
        dir.display()
    );
    let mut rows = Vec::new();
    let mut files: Vec<PathBuf> = Vec::new();
    let mut timings = serde_json::Map::new();
    let mut experiments = Vec::new();
    // Every batch's checkpoint stays locked until the whole paper is written.
    let mut checkpoints = Vec::new();
    for (i, plan) in plans.iter().enumerate() {
        let experiment = i as u32 + 1;
        let prefix = &prefixes[i];
        let t0 = Instant::now();
        let (headlines, waves) = match experiment {
            1 | 5 => single_runs(plan, &dir, prefix, experiment, &mut files)?,
            _ => {
                let ck = checkpoint_path(&dir, prefix);
                let opts = BatchOptions {
                    force: args.force,
                    ..command_line_batch(plan, threads, &ck, args.resume, &hint)
                };
                let outcome = run_batch(plan, &opts)?;
                let (summaries, written) = write_batch_outputs(plan, &dir, prefix, &outcome)?;
                checkpoints.extend(outcome.checkpoint);
                files.extend(written);
                let waves = wave_speeds_by_arm(&outcome.results);
                (
                    summaries.iter().map(|s: &ArmSummary| s.headline).collect(),
                    waves,
                )
            }
        };
        let seconds = t0.elapsed().as_secs_f64();
        eprintln!(
            "experiment {experiment} ({}): {} arm(s) x {} run(s) in {seconds:.2} s",
            plan.scenario.name,
            plan.arms.len(),
            plan.runs
        );
        timings.insert(plan.scenario.name.clone(), seconds.into());
        let mut experiment_rows = summary_rows(experiment, plan, &headlines);
        if plan.is_ring() {
            // Newell's and Sugiyama et al.'s wave speeds are ring anchors.
            set_wave_speeds(&mut experiment_rows, &waves);
        }
        rows.extend(experiment_rows);
        experiments.push(metadata(plan, "paper")?);
    }
    let header = format!(
        "# stopgo paper: headline numbers\n\ndocs/model.md §8 on the embedded presets \
         (`stopgo scenario show NAME` prints each). Open road: the last follower's speed \
         standard deviation over the measurement window; ring: the cross-vehicle speed standard \
         deviation at the end of the horizon. Means over runs with Student-t 95 % confidence \
         intervals; the reduction is against the all-HV run of the same experiment, which \
         sees the same noise (common random numbers). Generated {started_utc} by {}.\n{}",
        crate::batch::build_id(),
        args.max_runs.map_or(String::new(), |n| format!(
            "\n**Quick check: every experiment's runs capped at {n} (`--max-runs`).**\n"
        ))
    );
    let csv = dir.join("summary.csv");
    write_atomic(&csv, &summary_csv(&rows))?;
    let md = dir.join("summary.md");
    write_atomic(&md, summary_markdown(&rows, &header).as_bytes())?;
    files.extend([csv, md]);
    let names: Vec<String> = files
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    let meta = serde_json::json!({
        "command": "paper",
        "argv": std::env::args().collect::<Vec<_>>(),
        "stopgo_version": env!("CARGO_PKG_VERSION"),
        "git_revision": crate::batch::git_revision(),
        "threads": threads,
        "max_runs": args.max_runs,
        "scenario_toml": folder.scenario_toml,
        "started_utc": started_utc,
        "timings": {
            "experiment_seconds": timings,
            "wall_seconds": started.elapsed().as_secs_f64(),
        },
        "experiments": experiments,
        "files": names,
    });
    write_metadata(&dir, &meta)?;
    for ck in checkpoints {
        ck.finish()?;
    }
    print!("{}", summary_markdown(&rows, ""));
    println!(
        "\npaper written to {} in {:.1} s",
        dir.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Each run's wave speed (m/s, `None` without a wave), by arm.
type WaveSpeeds = Vec<Vec<Option<f64>>>;

/// Each run's wave speed (m/s, `None` without a wave), by arm.
fn wave_speeds_by_arm(results: &[Vec<RunResult>]) -> WaveSpeeds {
    results
        .iter()
        .map(|runs| runs.iter().map(|r| r.wave_speed).collect())
        .collect()
}

/// Experiments 1 and 5: one run of each arm, drawn as trajectories. Returns
/// each arm's headline and its run's wave speed.
fn single_runs(
    plan: &Plan,
    dir: &Path,
    prefix: &str,
    experiment: u32,
    files: &mut Vec<PathBuf>,
) -> Result<(Vec<Estimate>, WaveSpeeds)> {
    let figures = if experiment == 1 {
        RunFigures {
            by_speed: true,
            by_kind: false,
            speed_over_time: false,
            wave_fronts: false,
        }
    } else {
        RunFigures {
            by_speed: true,
            by_kind: true,
            speed_over_time: true,
            wave_fronts: plan.is_ring(),
        }
    };
    let (results, written) = write_run_outputs(plan, dir, prefix, 0, figures)?;
    files.extend(written);
    let runs = dir.join(format!("{prefix}runs.csv"));
    write_atomic(&runs, &crate::output::runs_csv(plan, &results, 0))?;
    files.push(runs);
    let headlines = results
        .iter()
        .map(|r| estimate(&[r[0].headline()], t_quantile_975(0)))
        .collect();
    Ok((headlines, wave_speeds_by_arm(&results)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    #[test]
    fn ring_tables_carry_the_wave_speed_beside_the_anchors() {
        let plan = Plan::new(
            &Scenario::from_toml(
                "name = \"r\"\nroad = \"ring\"\nring_length = 2500\nvehicles = 100\n\
                 kinds = [\"HV\", \"MAV\"]\nmpr = 0.02\nhorizon = 15\nwarmup = 0\nruns = 3",
                "test",
            )
            .unwrap(),
        )
        .unwrap();
        let e = |mean| estimate(&[mean, mean + 0.1, mean - 0.1], t_quantile_975(2));
        let mut rows = summary_rows(5, &plan, &[e(4.0), e(2.0)]);
        let table = summary_markdown(&rows, "");
        assert!(
            !table.contains("wave speed"),
            "no column before it is measured"
        );
        // HV: three runs with waves at -5.0, -5.2 and -4.8 m/s; MAV: one of three.
        set_wave_speeds(
            &mut rows,
            &[
                vec![Some(-5.0), Some(-5.2), Some(-4.8)],
                vec![None, Some(-5.5), None],
            ],
        );
        let table = summary_markdown(&rows, "");
        assert!(
            table.contains("-18 km/h") && table.contains("-20 km/h"),
            "{table}"
        );
        assert!(
            table.contains("| -18.00 (-19.79 to -16.21; 3 of 3 runs) |"),
            "mean -5 m/s = -18 km/h, t(2) = 4.303 times 0.2/sqrt(3) m/s: {table}"
        );
        assert!(table.contains("| -19.80 (1 of 3 runs) |"), "{table}");
        set_wave_speeds(&mut rows[1..], &[vec![None, None, None]]);
        assert!(summary_markdown(&rows, "").contains("| no wave |"));
    }
}
