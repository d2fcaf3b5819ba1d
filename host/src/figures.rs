//! From result tables to figures: the host's side of [`crate::plot`].
//!
//! This module decides *what* is drawn (which curves share a chart, what is
//! highlighted, the titles and axis labels, which colour each kind takes);
//! [`crate::plot`] draws it. Every figure is written as PNG and SVG side by
//! side, atomically.
//!
//! The rules every figure follows:
//! - a kind has one colour everywhere ([`crate::plot::kind_colour`]): the
//!   curve charts of `mc` and `paper`, and the intelligent vehicles of the
//!   space-time diagrams drawn by kind;
//! - titles are words (road, size, fleet), never a preset's file name;
//! - figures of one experiment share their vertical axis: the curve charts
//!   of every MPR of a batch, and the speed-over-time panels of every arm
//!   (0 to the free-flow speed), so that they can be compared at a glance.

use crate::batch::ArmSummary;
use crate::output::write_atomic;
use crate::plan::{Arm, Plan, percent};
use crate::plot::{
    Colouring, Figure, Front, LineChart, RGBColor, Series, SpaceTime, Track, kind_colour,
    line_chart, line_panels, space_time,
};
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

/// What a kind's short name stands for, for legends.
pub fn kind_words(kind: VehicleKind) -> &'static str {
    match kind {
        VehicleKind::Hv => "human-driven",
        VehicleKind::Av => "automated",
        VehicleKind::Mav => "multi-anticipation automated",
        VehicleKind::Pcv => "partially connected",
        VehicleKind::Pcav => "partially connected and automated",
        VehicleKind::Fcv => "fully connected",
        VehicleKind::Fcav => "fully connected and automated",
    }
}

/// A length in metres for a title: `2.5 km`, `800 m`.
fn length_words(metres: f64) -> String {
    if metres >= 1000.0 {
        format!("{} km", crate::plot::tick_text(metres / 1000.0))
    } else {
        format!("{} m", crate::plot::tick_text(metres))
    }
}

/// The road and its size in words: `Ring road 2.5 km, 100 vehicles` or
/// `Open road, 100 followers`.
pub fn road_words(plan: &Plan) -> String {
    if plan
        .swept
        .iter()
        .any(|k| matches!(*k, "vehicles" | "ring_length"))
    {
        // The size is swept: each chart's title names its setting.
        return if plan.is_ring() {
            "Ring road"
        } else {
            "Open road"
        }
        .into();
    }
    road_words_of(plan.road, plan.vehicles)
}

/// [`road_words`] of one road and vehicle count.
pub fn road_words_of(road: Road, vehicles: usize) -> String {
    match road {
        Road::Ring { length } => format!("Ring road {}, {vehicles} vehicles", length_words(length)),
        Road::Open { .. } => format!("Open road, {vehicles} followers"),
    }
}

/// An arm in words for legends and titles: `all human-driven` or
/// `MAV 2 % (2 vehicles)`.
pub fn arm_words(arm: &Arm, vehicles: usize) -> String {
    if arm.is_baseline() {
        "all human-driven".into()
    } else {
        let n = arm.intelligent;
        format!(
            "{} {} % ({n} vehicle{})",
            arm.kind.name(),
            percent(arm.effective_mpr(vehicles)),
            if n == 1 { "" } else { "s" }
        )
    }
}

/// The title of one run's figures: `Ring road 2.5 km, 100 vehicles, MAV 2 %
/// (2 vehicles): run 0`.
pub fn run_title(plan: &Plan, arm: usize, run: u64) -> String {
    let setting = plan.setting(arm);
    let road = if plan.is_sweep() {
        // The swept road length or vehicle count is the arm's own.
        format!(
            "{} ({})",
            road_words_of(setting.road, setting.vehicles),
            setting.label()
        )
    } else {
        road_words(plan)
    };
    format!(
        "{road}, {}: run {run}",
        arm_words(&plan.arms[arm], setting.vehicles)
    )
}

/// An arm in words with its swept values: `sigma=0.5 MAV 2 % (4 vehicles)`.
pub fn arm_label_words(plan: &Plan, arm: usize) -> String {
    let setting = plan.setting(arm);
    let words = arm_words(&plan.arms[arm], setting.vehicles);
    if setting.values.is_empty() {
        words
    } else {
        format!("{} {words}", setting.label())
    }
}

/// The title of a batch's curve charts, before the MPR and run count.
pub fn batch_title(plan: &Plan) -> String {
    let what = if plan.is_ring() {
        "speed spread across vehicles over time"
    } else {
        "speed std of each follower"
    };
    format!("{}: {what}", road_words(plan))
}

/// The kind of the intelligent vehicles of a trajectory, if any.
fn intelligent_kind(traj: &Trajectory) -> Option<VehicleKind> {
    traj.vehicles
        .iter()
        .filter_map(|v| v.kind)
        .find(|&k| k != VehicleKind::Hv)
}

/// The space-time diagram of one run: coloured by speed (intelligent
/// vehicles in black on top), or HV grey and intelligent vehicles in their
/// kind's colour, with `fronts` (and their legend entry `front_label`) drawn
/// over the trajectories.
pub fn space_time_figure(
    plan: &Plan,
    title: &str,
    traj: &Trajectory,
    colouring: Colouring,
    fronts: &[Front],
    front_label: &str,
) -> Result<Figure> {
    let tracks: Vec<Track> = traj
        .vehicles
        .iter()
        .map(|v| Track {
            time: traj.time.clone(),
            position: v.position.clone(),
            speed: v.speed.clone(),
            highlighted: is_intelligent(v.kind),
            colour: v.kind.map(kind_colour),
        })
        .collect();
    let ring_length = match plan.road {
        Road::Ring { length } => Some(length),
        Road::Open { .. } => None,
    };
    let highlight_label = match (intelligent_kind(traj), colouring) {
        (Some(kind), Colouring::BySpeed { .. }) => {
            format!("{} ({}), in black", kind.name(), kind_words(kind))
        }
        (Some(kind), Colouring::ByKind) => format!("{} ({})", kind.name(), kind_words(kind)),
        (None, _) => String::new(),
    };
    space_time(&SpaceTime {
        title,
        tracks: &tracks,
        colouring,
        ring_length,
        highlight_label: &highlight_label,
        fronts,
        front_label,
    })
}

/// The close-up window of [`speed_over_time_figure`], s: 200 steps of the
/// default 1.5 s, about 5 pixels per step, where one vehicle's speed reads
/// as a line instead of the barcode it makes over the whole run.
pub const CLOSE_UP_SECONDS: f64 = 300.0;

/// Speed over time of one run, in two panels sharing the vertical axis (0 to
/// the free-flow speed, the same for every arm): the whole run, with the mean
/// speed across vehicles and a band from the slowest to the fastest; and the
/// last [`CLOSE_UP_SECONDS`], adding the speed of the first intelligent
/// vehicle (or of the first vehicle when all are HV).
///
/// Why a close-up: the one vehicle's speed changes at every 1.5 s step, by
/// about a metre per second, so over 1200 s it is 800 jumps in 1100 pixels
/// and reads as a barcode; 200 steps in the same width read as a line, and
/// the band beside it shows where the vehicle sits in the road's spread.
pub fn speed_over_time_figure(plan: &Plan, title: &str, traj: &Trajectory) -> Result<Figure> {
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
    let end = traj.time.last().copied().unwrap_or(0.0);
    let from = traj
        .time
        .iter()
        .position(|&t| t >= end - CLOSE_UP_SECONDS)
        .unwrap_or(0);
    const MEAN_COLOUR: RGBColor = RGBColor(0x33, 0x33, 0x33);
    let road = |range: std::ops::RangeFrom<usize>| Series {
        label: "mean speed (band: slowest to fastest vehicle)".into(),
        x: traj.time[range.clone()].to_vec(),
        y: mean[range.clone()].to_vec(),
        band: Some((low[range.clone()].to_vec(), high[range].to_vec())),
        colour: Some(MEAN_COLOUR),
        ..Series::default()
    };
    let mut close_up = vec![road(from..)];
    let focus = followers
        .iter()
        .find(|v| is_intelligent(v.kind))
        .or(followers.first());
    if let Some(v) = focus {
        close_up.push(Series {
            label: format!("vehicle {} ({})", v.index, v.kind_name()),
            x: traj.time[from..].to_vec(),
            y: v.speed[from..].to_vec(),
            colour: v.kind.map(kind_colour),
            ..Series::default()
        });
    }
    let whole = [road(0..)];
    let y_range = Some((0.0, plan.params.free_flow_speed));
    let close_up_title = format!(
        "the last {} s",
        crate::plot::tick_text(end - traj.time[from])
    );
    line_panels(
        title,
        &[
            LineChart {
                title: "the whole run",
                x_label: "time (s)",
                y_label: "speed (m/s)",
                series: &whole,
                y_range,
            },
            LineChart {
                title: &close_up_title,
                x_label: "time (s)",
                y_label: "speed (m/s)",
                series: &close_up,
                y_range,
            },
        ],
    )
}

/// The curves of one chart: colour by kind; a curve equal, point for point,
/// to one drawn before it (a PCV alone in its V2V group drives as an HV, a
/// PCAV alone as an AV) is drawn dashed over it and says so in the legend,
/// so that no legend entry points at an invisible curve.
fn kind_series(mut series: Vec<(VehicleKind, Series)>) -> Vec<Series> {
    for i in 1..series.len() {
        let same =
            (0..i).find(|&j| series[j].1.y == series[i].1.y && series[j].1.x == series[i].1.x);
        if let Some(j) = same {
            let twin = series[j].1.label.clone();
            let s = &mut series[i].1;
            s.dashed = true;
            s.label = format!("{} (identical to {twin})", s.label);
        }
    }
    series
        .into_iter()
        .map(|(kind, mut s)| {
            s.colour = Some(kind_colour(kind));
            s
        })
        .collect()
}

/// Metric-curve charts with 95 % confidence bands, one per MPR (each with
/// the all-HV baseline), all on one vertical axis. Returns `(file stem
/// suffix, figure)`: the suffix is empty when there is one chart, `_mpr2pct`
/// and so on otherwise.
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
        ("time (s)", "speed std across vehicles (m/s)")
    } else {
        ("follower", "speed std over the measurement window (m/s)")
    };
    // One vertical axis for every chart of the batch: from 0 to the highest
    // point or band edge of any arm.
    let top = summaries
        .iter()
        .flat_map(|s| s.curve.iter())
        .flat_map(|e| [e.mean, e.ci_high])
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max);
    let y_range = (top > 0.0).then_some((0.0, 1.05 * top));
    let mut out = Vec::new();
    for &(setting_index, group) in &groups {
        let setting = &plan.settings[setting_index];
        let series: Vec<(VehicleKind, Series)> = plan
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
                let kind = if a.is_baseline() {
                    VehicleKind::Hv
                } else {
                    a.kind
                };
                let series = Series {
                    label: if plan.settings.len() > 1 {
                        arm_words(a, setting.vehicles)
                    } else {
                        arm_label_words(plan, arm)
                    },
                    x,
                    y: s.curve.iter().map(|e| e.mean).collect(),
                    band,
                    ..Series::default()
                };
                (kind, series)
            })
            .collect();
        let series = kind_series(series);
        let ci = if plan.runs > 1 { ", 95 % CI" } else { "" };
        let runs = if plan.runs == 1 { "run" } else { "runs" };
        let mpr_charts = mprs_per_setting(setting_index);
        let what = if setting.values.is_empty() {
            title.to_string()
        } else {
            format!("{title}, {}", setting.label())
        };
        let (mut suffix, full_title) = match (group, mpr_charts) {
            (Some(m), 2..) => (
                format!("_mpr{}pct", percent(m)),
                format!("{what}, MPR {} % ({} {runs}{ci})", percent(m), plan.runs),
            ),
            _ => (String::new(), format!("{what} ({} {runs}{ci})", plan.runs)),
        };
        if !setting.values.is_empty() {
            suffix = format!("_{}{suffix}", setting.file_label());
        }
        let figure = line_chart(&LineChart {
            title: &full_title,
            x_label,
            y_label,
            series: &series,
            y_range,
        })?;
        out.push((suffix, figure));
    }
    Ok(out)
}
