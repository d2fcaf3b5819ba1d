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
    let n = plan.vehicles;
    let mut mprs: Vec<f64> = Vec::new();
    for a in plan.arms.iter().filter(|a| !a.is_baseline()) {
        if !mprs.contains(&a.mpr) {
            mprs.push(a.mpr);
        }
    }
    let groups: Vec<Option<f64>> = if mprs.is_empty() {
        vec![None]
    } else {
        mprs.iter().copied().map(Some).collect()
    };
    let (x_label, y_label) = if plan.is_ring() {
        ("time (s)", "cross-vehicle speed std (m/s)")
    } else {
        ("follower", "speed std over the window (m/s)")
    };
    let mut out = Vec::new();
    for group in &groups {
        let series: Vec<Series> = plan
            .arms
            .iter()
            .zip(summaries)
            .filter(|(a, _)| a.is_baseline() || Some(a.mpr) == *group)
            .map(|(a, s)| {
                let x = (0..s.curve.len())
                    .map(|p| {
                        if plan.is_ring() {
                            p as f64 * plan.params.time_gap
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
                    label: a.label(n),
                    x,
                    y: s.curve.iter().map(|e| e.mean).collect(),
                    band,
                }
            })
            .collect();
        let (suffix, full_title) = match (group, groups.len()) {
            (Some(m), 2..) => (
                format!("_mpr{}pct", percent(*m)),
                format!(
                    "{title}, MPR {} % ({} runs, 95 % CI)",
                    percent(*m),
                    plan.runs
                ),
            ),
            _ => (
                String::new(),
                format!("{title} ({} runs, 95 % CI)", plan.runs),
            ),
        };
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
