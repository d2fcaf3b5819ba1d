//! From result tables to figures: the host's side of [`crate::plot`].
//!
//! This module decides *what* is drawn (which curves share a chart, what is
//! highlighted, the titles and axis labels); [`crate::plot`] draws it. Every
//! figure is written as PNG and SVG side by side, atomically.

use crate::batch::ArmSummary;
use crate::output::write_atomic;
use crate::plan::{Plan, percent};
use crate::plot::{Colouring, Figure, LineChart, Series, SpaceTime, Track, line_chart, space_time};
use crate::simulate::Trajectory;
use anyhow::Result;
use std::path::{Path, PathBuf};
use stopgo_kernel::{Road, VehicleKind};

/// Writes `figure` as `dir/stem.png` and `dir/stem.svg`; returns the paths.
pub fn write_figure(dir: &Path, stem: &str, figure: &Figure) -> Result<Vec<PathBuf>> {
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    write_atomic(&png, &figure.png)?;
    write_atomic(&svg, figure.svg.as_bytes())?;
    Ok(vec![png, svg])
}

fn is_intelligent(kind: Option<VehicleKind>) -> bool {
    kind.is_some_and(|k| k != VehicleKind::Hv)
}

/// The space-time diagram of one run: coloured by speed, or HV grey and
/// intelligent vehicles red.
pub fn space_time_figure(
    plan: &Plan,
    title: &str,
    traj: &Trajectory,
    colouring: Colouring,
) -> Result<Figure> {
    let tracks: Vec<Track> = traj
        .vehicles
        .iter()
        .map(|v| Track {
            time: traj.time.clone(),
            position: v.position.clone(),
            speed: v.speed.clone(),
            highlighted: is_intelligent(v.kind),
        })
        .collect();
    let ring_length = match plan.road {
        Road::Ring { length } => Some(length),
        Road::Open { .. } => None,
    };
    space_time(&SpaceTime {
        title,
        tracks: &tracks,
        colouring,
        ring_length,
    })
}

/// Speed over time of one run: the mean speed across vehicles with a band
/// from the slowest to the fastest, and the speed of the first intelligent
/// vehicle (or of vehicle 0 when all are HV).
pub fn speed_over_time_figure(title: &str, traj: &Trajectory) -> Result<Figure> {
    let followers: Vec<_> = traj.vehicles.iter().filter(|v| v.kind.is_some()).collect();
    let states = traj.time.len();
    let mut mean = Vec::with_capacity(states);
    let mut low = Vec::with_capacity(states);
    let mut high = Vec::with_capacity(states);
    for t in 0..states {
        let speeds = followers.iter().map(|v| v.speed[t]);
        mean.push(speeds.clone().sum::<f64>() / followers.len() as f64);
        low.push(speeds.clone().fold(f64::INFINITY, f64::min));
        high.push(speeds.fold(f64::NEG_INFINITY, f64::max));
    }
    let mut series = vec![Series {
        label: "mean speed (band: slowest to fastest vehicle)".into(),
        x: traj.time.clone(),
        y: mean,
        band: Some((low, high)),
    }];
    let focus = followers
        .iter()
        .find(|v| is_intelligent(v.kind))
        .or(followers.first());
    if let Some(v) = focus {
        series.push(Series {
            label: format!("vehicle {} ({})", v.index, v.kind_name()),
            x: traj.time.clone(),
            y: v.speed.clone(),
            band: None,
        });
    }
    line_chart(&LineChart {
        title,
        x_label: "time (s)",
        y_label: "speed (m/s)",
        series: &series,
    })
}

/// Metric-curve charts with 95 % confidence bands, one per MPR (each with
/// the all-HV baseline). Returns `(file stem suffix, figure)`: the suffix is
/// empty when there is one chart, `_mpr2pct` and so on otherwise.
pub fn curve_figures(
    plan: &Plan,
    title: &str,
    summaries: &[ArmSummary],
) -> Result<Vec<(String, Figure)>> {
    // One chart per setting of the swept fields and MPR, each with its
    // setting's all-HV baseline.
    let mut groups: Vec<(usize, Option<f64>)> = Vec::new();
    for a in plan.arms.iter().filter(|a| !a.is_baseline()) {
        if !groups.contains(&(a.setting, Some(a.mpr))) {
            groups.push((a.setting, Some(a.mpr)));
        }
    }
    for (i, _) in plan.settings.iter().enumerate() {
        if !groups.iter().any(|g| g.0 == i) {
            groups.push((i, None));
        }
    }
    groups.sort_by_key(|g| g.0);
    let mprs_per_setting = |i: usize| groups.iter().filter(|g| g.0 == i && g.1.is_some()).count();
    let (x_label, y_label) = if plan.is_ring() {
        ("time (s)", "cross-vehicle speed std (m/s)")
    } else {
        ("follower", "speed std over the window (m/s)")
    };
    let mut out = Vec::new();
    for &(setting_index, group) in &groups {
        let setting = &plan.settings[setting_index];
        let series: Vec<Series> = plan
            .arms
            .iter()
            .enumerate()
            .zip(summaries)
            .filter(|((_, a), _)| {
                a.setting == setting_index && (a.is_baseline() || Some(a.mpr) == group)
            })
            .map(|((arm, a), s)| {
                let x = (0..s.curve.len())
                    .map(|p| {
                        if plan.is_ring() {
                            p as f64 * setting.params.time_gap
                        } else {
                            (p + 1) as f64
                        }
                    })
                    .collect();
                let band = (plan.runs > 1).then(|| {
                    (
                        s.curve.iter().map(|e| e.ci_low).collect(),
                        s.curve.iter().map(|e| e.ci_high).collect(),
                    )
                });
                Series {
                    label: if plan.settings.len() > 1 {
                        a.label(setting.vehicles)
                    } else {
                        plan.label(arm)
                    },
                    x,
                    y: s.curve.iter().map(|e| e.mean).collect(),
                    band,
                }
            })
            .collect();
        let (mut suffix, mut full_title) = match (group, mprs_per_setting(setting_index)) {
            (Some(m), 2..) => (
                format!("_mpr{}pct", percent(m)),
                format!(
                    "{title}, MPR {} % ({} runs, 95 % CI)",
                    percent(m),
                    plan.runs
                ),
            ),
            _ => (
                String::new(),
                format!("{title} ({} runs, 95 % CI)", plan.runs),
            ),
        };
        if !setting.values.is_empty() {
            suffix = format!("_{}{suffix}", setting.file_label());
            full_title = format!("{title}, {} ({} runs, 95 % CI)", setting.label(), plan.runs);
            if let (Some(m), 2..) = (group, mprs_per_setting(setting_index)) {
                full_title = format!(
                    "{title}, {}, MPR {} % ({} runs, 95 % CI)",
                    setting.label(),
                    percent(m),
                    plan.runs
                );
            }
        }
        let figure = line_chart(&LineChart {
            title: &full_title,
            x_label,
            y_label,
            series: &series,
        })?;
        out.push((suffix, figure));
    }
    Ok(out)
}
