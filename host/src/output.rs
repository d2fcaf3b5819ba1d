//! Result files: CSV writers that return bytes, atomic file writes, the
//! output folder check and `metadata.json`.
//!
//! Writers produce bytes and nothing else (hyperfine's `export/csv.rs`), so
//! tests snapshot them; [`write_atomic`] then puts them on disk under a
//! temporary name, fsyncs and renames, so an interrupted command never
//! leaves a half-written result. Tables are plain comma-separated values
//! with a header row and no quoting needed: pandas' `read_csv` and polars'
//! `read_csv` load them as they are. Floats use Rust's shortest
//! round-trip formatting (see [`float`]), so they parse back to the same
//! `f64` bits;
//! an undefined value (the standard error of a single run) is an empty
//! field, which both libraries read as missing.

use crate::batch::ArmSummary;
use crate::error::InputError;
use crate::plan::Plan;
use crate::simulate::{RunResult, Trajectory};
use crate::stats::Estimate;
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// A float as a CSV field: shortest round-trip text, empty for NaN.
///
/// Rust's `{:?}` form: the same shortest digits as `{}`, so the text parses
/// back to the same bits, but always with a decimal point or an exponent
/// (`2200.0`, `1e-7`). With `{}`, a column that starts with whole numbers
/// (`0`, `2200`) is inferred as integers by polars and then fails at the
/// first `1.5`.
pub fn float(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{v:?}")
    }
}

/// Header row of the trajectory table.
pub const TRAJECTORIES_HEADER: &str = "time,vehicle,kind,position,speed\n";

/// Appends one row of the trajectory table: the one format of
/// [`trajectories_csv`] and [`TrajectoryCsvWriter`].
pub fn trajectory_row(
    out: &mut String,
    time: f64,
    vehicle: usize,
    kind: &str,
    position: f64,
    speed: f64,
) {
    let _ = writeln!(out, "{time:?},{vehicle},{kind},{position:?},{speed:?}");
}

/// Trajectory table: `time,vehicle,kind,position,speed`, one row per
/// vehicle per recorded state, in time then vehicle order.
pub fn trajectories_csv(traj: &Trajectory) -> Vec<u8> {
    let mut out = String::with_capacity(48 * traj.time.len() * traj.vehicles.len() + 64);
    out.push_str(TRAJECTORIES_HEADER);
    for (t, &time) in traj.time.iter().enumerate() {
        for v in &traj.vehicles {
            trajectory_row(
                &mut out,
                time,
                v.index,
                v.kind_name(),
                v.position[t],
                v.speed[t],
            );
        }
    }
    out.into_bytes()
}

/// The trajectory table written as the run goes, state by state, instead of
/// held in memory: the same bytes as [`trajectories_csv`] of the whole
/// trajectory. Like [`write_atomic`], it writes to a temporary name in the
/// same folder and renames it over `path` in [`finish`](Self::finish); if
/// it is dropped unfinished (an error, an interrupted run), the temporary
/// file is removed and `path` is untouched.
#[derive(Debug)]
pub struct TrajectoryCsvWriter {
    path: PathBuf,
    tmp: PathBuf,
    file: Option<std::io::BufWriter<fs::File>>,
    row: String,
}

impl TrajectoryCsvWriter {
    /// Creates the temporary file and writes the header.
    pub fn create(path: &Path) -> Result<Self> {
        Self::with_header(path, TRAJECTORIES_HEADER)
    }

    /// Creates the temporary file of any table written as it goes (the
    /// merge's streamed `runs.csv` too) and writes `header`; the rows then
    /// go through [`write_text`](Self::write_text).
    pub fn with_header(path: &Path, header: &str) -> Result<Self> {
        let tmp = temporary_path(path);
        let file = fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        let mut writer = Self {
            path: path.to_path_buf(),
            tmp,
            file: Some(std::io::BufWriter::with_capacity(1 << 20, file)),
            row: String::with_capacity(256),
        };
        writer.row.push_str(header);
        writer.flush_row()?;
        Ok(writer)
    }

    /// Writes `text` (whole rows) as it is.
    pub fn write_text(&mut self, text: &str) -> Result<()> {
        self.row.push_str(text);
        self.flush_row()
    }

    fn flush_row(&mut self) -> Result<()> {
        if let Some(file) = &mut self.file {
            file.write_all(self.row.as_bytes())
                .with_context(|| format!("writing {}", self.tmp.display()))?;
        }
        self.row.clear();
        Ok(())
    }

    /// Writes the rows of one state: `(vehicle, kind, position, speed)` per
    /// vehicle, in vehicle order.
    pub fn write_state<'k>(
        &mut self,
        time: f64,
        vehicles: impl IntoIterator<Item = (usize, &'k str, f64, f64)>,
    ) -> Result<()> {
        for (vehicle, kind, position, speed) in vehicles {
            trajectory_row(&mut self.row, time, vehicle, kind, position, speed);
        }
        self.flush_row()
    }

    /// Flushes, fsyncs and renames the table into place.
    pub fn finish(mut self) -> Result<()> {
        let Some(file) = self.file.take() else {
            return Ok(());
        };
        let result = (|| -> std::io::Result<()> {
            let file = file
                .into_inner()
                .map_err(std::io::IntoInnerError::into_error)?;
            file.sync_all()?;
            fs::rename(&self.tmp, &self.path)?;
            if let Ok(d) = fs::File::open(self.path.parent().unwrap_or(Path::new("."))) {
                let _ = d.sync_all();
            }
            Ok(())
        })();
        if result.is_err() {
            let _ = fs::remove_file(&self.tmp);
        }
        result.with_context(|| format!("writing {}", self.path.display()))
    }
}

impl Drop for TrajectoryCsvWriter {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// The leading columns of every per-arm table: one per swept field (see
/// [`Plan::swept`]), then the kind, the MPR and the count of intelligent
/// vehicles. Without a sweep: `kind,mpr,intelligent_vehicles`.
pub fn arm_header(plan: &Plan) -> String {
    let mut head: Vec<&str> = plan.swept.clone();
    head.extend(["kind", "mpr", "intelligent_vehicles"]);
    head.join(",")
}

fn arm_columns(plan: &Plan, arm: usize) -> String {
    let a = plan.arms[arm];
    let mut cells: Vec<String> = plan
        .setting(arm)
        .values
        .iter()
        .map(|(_, v)| v.clone())
        .collect();
    cells.extend([
        a.kind.name().to_string(),
        float(a.mpr),
        a.intelligent.to_string(),
    ]);
    cells.join(",")
}

/// Name of the curve column of `curves.csv`: the follower's speed standard
/// deviation over the window (open road) or the cross-vehicle speed
/// standard deviation at a step (ring), each averaged over runs.
pub fn curve_metric_name(plan: &Plan) -> &'static str {
    if plan.is_ring() {
        "speed_spread_mean"
    } else {
        "speed_std_mean"
    }
}

fn estimate_columns(e: &Estimate) -> String {
    format!(
        "{},{},{},{},{}",
        float(e.mean),
        float(e.std_error),
        float(e.ci_low),
        float(e.ci_high),
        e.n
    )
}

/// Metric curves, one row per arm and point. Open road:
/// `[swept...,]kind,mpr,intelligent_vehicles,vehicle,speed_std_mean,
/// std_error,ci95_low,ci95_high,runs` where `speed_std_mean` is the
/// follower's speed standard deviation over the window averaged over runs;
/// ring: `...,step,time,speed_spread_mean,...` where `speed_spread_mean` is
/// the cross-vehicle speed standard deviation at that step averaged over
/// runs. `std_error` and the CI are those of the mean.
pub fn curves_csv(plan: &Plan, summaries: &[ArmSummary]) -> Vec<u8> {
    let mut out = String::new();
    let ring = plan.is_ring();
    let _ = writeln!(
        out,
        "{},{},{},std_error,ci95_low,ci95_high,runs",
        arm_header(plan),
        if ring { "step,time" } else { "vehicle" },
        curve_metric_name(plan)
    );
    for (arm, s) in summaries.iter().enumerate() {
        let head = arm_columns(plan, arm);
        let tau = plan.setting(arm).params.time_gap;
        for (p, e) in s.curve.iter().enumerate() {
            if ring {
                let time = p as f64 * tau;
                let _ = writeln!(out, "{head},{p},{time:?},{}", estimate_columns(e));
            } else {
                let _ = writeln!(out, "{head},{},{}", p + 1, estimate_columns(e));
            }
        }
    }
    out.into_bytes()
}

/// Name of the headline column of the per-run table.
pub fn headline_name(plan: &Plan) -> &'static str {
    if plan.is_ring() {
        "final_speed_spread"
    } else {
        "last_vehicle_speed_std"
    }
}

/// Name of the per-run column that averages the metric curve.
pub fn curve_mean_name(plan: &Plan) -> &'static str {
    if plan.is_ring() {
        "mean_speed_spread"
    } else {
        "mean_vehicle_speed_std"
    }
}

/// Per-run table: `[swept...,]kind,mpr,intelligent_vehicles,run,min_spacing,
/// guard_activations,guard_fallbacks,overlaps,stopped_fraction,<headline>,
/// <curve mean>,wave_speed_kmh`, one row per arm and run (see
/// [`RunResult::headline`] and [`RunResult::curve_mean`]; the wave speed is
/// empty where the run had no wave to measure). `first_run` is the index of
/// `results[arm][0]` (non-zero for `stopgo run`).
pub fn runs_csv(plan: &Plan, results: &[Vec<RunResult>], first_run: u64) -> Vec<u8> {
    let mut out = runs_csv_header(plan);
    for (arm, runs) in results.iter().enumerate() {
        runs_csv_rows(&mut out, plan, arm, first_run, runs);
    }
    out.into_bytes()
}

/// The header row of [`runs_csv`].
pub fn runs_csv_header(plan: &Plan) -> String {
    format!(
        "{},run,min_spacing,guard_activations,guard_fallbacks,overlaps,stopped_fraction,{},{},\
         wave_speed_kmh\n",
        arm_header(plan),
        headline_name(plan),
        curve_mean_name(plan)
    )
}

/// Appends the rows of [`runs_csv`] for runs `first_run..` of `arm` (a
/// merge too big to hold its runs writes them a run at a time).
pub fn runs_csv_rows(
    out: &mut String,
    plan: &Plan,
    arm: usize,
    first_run: u64,
    runs: &[RunResult],
) {
    let head = arm_columns(plan, arm);
    for (r, res) in runs.iter().enumerate() {
        let _ = writeln!(
            out,
            "{head},{},{},{},{},{},{},{},{},{}",
            first_run + r as u64,
            float(res.min_spacing),
            res.guard_activations,
            res.guard_fallbacks,
            res.overlaps,
            float(res.stopped_fraction),
            float(res.headline()),
            float(res.curve_mean(plan, arm)),
            float(
                res.wave_speed
                    .map_or(f64::NAN, |v| v * crate::stats::KMH_PER_MS)
            )
        );
    }
}

/// The temporary name `path` is written under before it is renamed into
/// place: `.NAME.tmp-PID` in the same folder, the pattern
/// [`crate::outdir`] cleans up after a killed process.
fn temporary_path(path: &Path) -> PathBuf {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    dir.join(format!(".{name}.tmp-{}", std::process::id()))
}

/// Writes `bytes` to `path` through a temporary file in the same folder,
/// fsynced, then renamed over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let tmp = temporary_path(path);
    let result = (|| -> std::io::Result<()> {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, path)?;
        // Make the rename itself durable.
        if let Ok(d) = fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.with_context(|| format!("writing {}", path.display()))
}

/// Creates `dir` if needed and checks, before any work, that files can be
/// written in it. Failure is bad input (exit code 2).
pub fn prepare_out_dir(dir: &Path) -> Result<PathBuf> {
    let unwritable = |e: std::io::Error| {
        InputError::new(format!(
            "--out = {} is invalid: allowed is a folder that can be created and written ({e})",
            dir.display()
        ))
    };
    fs::create_dir_all(dir).map_err(unwritable)?;
    let probe = dir.join(format!(".stopgo-write-test-{}", std::process::id()));
    fs::File::create(&probe)
        .and_then(|mut f| f.write_all(b"ok"))
        .map_err(unwritable)?;
    let _ = fs::remove_file(&probe);
    Ok(dir.to_path_buf())
}

/// Seconds since the Unix epoch as an ISO 8601 UTC timestamp.
pub fn iso_utc(unix_seconds: u64) -> String {
    let days = (unix_seconds / 86_400) as i64;
    let secs = unix_seconds % 86_400;
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        secs / 3600,
        secs / 60 % 60,
        secs % 60
    )
}

/// Now, as an ISO 8601 UTC timestamp.
pub fn now_utc() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    iso_utc(secs)
}

/// The common part of every `metadata.json`: the scenario, its seed and
/// shape, and the build. Commands add their timings and file list.
pub fn metadata(plan: &Plan, command: &str) -> Result<serde_json::Value> {
    let arms: Vec<serde_json::Value> = plan
        .arms
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let mut arm = serde_json::json!({
                "label": plan.label(i),
                "kind": a.kind.name(),
                "mpr": a.mpr,
                "intelligent_vehicles": a.intelligent,
            });
            for (k, v) in &plan.setting(i).values {
                arm[*k] = v.clone().into();
            }
            arm
        })
        .collect();
    Ok(serde_json::json!({
        "command": command,
        "argv": std::env::args().collect::<Vec<_>>(),
        "stopgo_version": env!("CARGO_PKG_VERSION"),
        "git_revision": crate::batch::git_revision(),
        "scenario_name": plan.scenario.name,
        "scenario": serde_json::to_value(&plan.scenario).context("scenario as JSON")?,
        "scenario_toml": toml::to_string(&plan.scenario).context("scenario as TOML")?,
        "seed": plan.seed.to_string(),
        "runs": plan.runs,
        "steps": plan.steps,
        "warmup_steps": plan.warmup_steps,
        "time_gap": plan.params.time_gap,
        "vehicles": plan.vehicles,
        "arms": arms,
        "swept_fields": plan.swept,
        "kernel_capacity": crate::plan::CAPACITY,
    }))
}

/// Writes `value` as pretty JSON to `dir/metadata.json`.
pub fn write_metadata(dir: &Path, value: &serde_json::Value) -> Result<()> {
    let mut text = serde_json::to_string_pretty(value).context("metadata as JSON")?;
    text.push('\n');
    write_atomic(&dir.join("metadata.json"), text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iso_dates() {
        assert_eq!(iso_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(iso_utc(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(iso_utc(1_797_156_000 + 3661), "2026-12-13T11:01:01Z");
    }

    #[test]
    fn floats_round_trip() {
        for v in [0.1, 1.0 / 3.0, 1e-300, 123_456_789.123_456_79, -0.0] {
            assert_eq!(float(v).parse::<f64>().unwrap().to_bits(), v.to_bits());
        }
        assert_eq!(float(f64::NAN), "");
    }
}
