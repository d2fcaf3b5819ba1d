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
use stopgo_kernel::{Road, VehicleKind, wave};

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

/// Fewest braking fronts a chain needs to be drawn as a fitted wave front:
/// ten vehicles, 15 s at the default time gap, long enough to read its slope.
pub const MIN_CHAIN_FRONTS: usize = 10;

/// The braking fronts of one recorded run, found and paired exactly as the
/// kernel's wave-speed estimator does ([`stopgo_kernel::wave`], docs/model.md
/// §7.1), and chained into waves: each pair links a leader's front to its
/// follower's, and a chain of links is one wave passing down the vehicles.
#[derive(Clone, Debug, PartialEq)]
pub struct WaveFronts {
    /// Every braking front, in the order the kernel meets them.
    pub fronts: Vec<wave::Front>,
    /// Every pair `(leader front, follower front, dx, dt)`, indices into
    /// `fronts`, in the order the kernel sums them.
    pub pairs: Vec<(usize, usize, f64, f64)>,
    /// One fitted line per chain of at least [`MIN_CHAIN_FRONTS`] fronts.
    pub fitted: Vec<Front>,
}

impl WaveFronts {
    /// The run's wave speed as the kernel estimates it, m/s: `sum(dx) /
    /// sum(dt)` over the pairs, `None` below
    /// [`MIN_WAVE_PAIRS`](wave::MIN_WAVE_PAIRS) pairs.
    pub fn wave_speed(&self) -> Option<f64> {
        if (self.pairs.len() as u64) < wave::MIN_WAVE_PAIRS {
            return None;
        }
        let (dx, dt) = self
            .pairs
            .iter()
            .fold((0.0, 0.0), |(x, t), p| (x + p.2, t + p.3));
        Some(dx / dt)
    }
}

/// Finds, pairs, chains and fits the wave fronts of `traj`, a run of `plan`
/// recorded at every state (a strided copy has no fronts to find: `None`).
pub fn wave_fronts(plan: &Plan, traj: &Trajectory) -> Option<WaveFronts> {
    let params = &plan.params;
    let time_gap = params.time_gap;
    let states = traj.time.len();
    let regular = traj
        .time
        .iter()
        .enumerate()
        .all(|(k, &t)| t == k as f64 * time_gap);
    if !regular || states < 2 {
        return None;
    }
    // The kernel's slots: the followers, front to back.
    let slots: Vec<&crate::simulate::VehicleTrack> =
        traj.vehicles.iter().filter(|v| v.kind.is_some()).collect();
    let n = slots.len();
    let ring_length = match plan.road {
        Road::Ring { length } => Some(length),
        Road::Open { .. } => None,
    };
    let thresholds = wave::FrontThresholds::new(params);
    let mut armed: Vec<bool> = slots
        .iter()
        .map(|v| thresholds.armed_at(v.speed[0]))
        .collect();
    // Each slot's latest front, as an index into `fronts`.
    let mut latest: Vec<Option<usize>> = vec![None; n];
    let mut fronts = Vec::new();
    let mut pairs = Vec::new();
    let try_pair = |fronts: &[wave::Front], leader: Option<usize>, follower: usize, shift: f64| {
        let l = leader?;
        let mut seen = fronts[l];
        seen.position += shift;
        wave::pair(seen, fronts[follower], time_gap).map(|(dx, dt)| (l, follower, dx, dt))
    };
    for k in 1..states {
        let mut first = None;
        for (i, v) in slots.iter().enumerate() {
            let (armed_after, fraction) =
                wave::braking_front(&thresholds, armed[i], v.speed[k - 1], v.speed[k]);
            armed[i] = armed_after;
            let Some(fraction) = fraction else { continue };
            fronts.push(wave::Front::at(
                k as u64,
                fraction,
                v.position[k],
                v.speed[k],
                time_gap,
            ));
            let this = fronts.len() - 1;
            if i == 0 {
                first = Some(this);
            } else if let Some(p) = try_pair(&fronts, latest[i - 1], this, 0.0) {
                pairs.push(p);
            }
            latest[i] = Some(this);
        }
        if let (Some(this), Some(length)) = (first, ring_length)
            && let Some(p) = try_pair(&fronts, latest[n - 1], this, length)
        {
            pairs.push(p);
        }
    }
    let fitted = fit_chains(&fronts, &pairs);
    Some(WaveFronts {
        fronts,
        pairs,
        fitted,
    })
}

/// Chains the pairs into waves and fits each chain of at least
/// [`MIN_CHAIN_FRONTS`] fronts with a straight line: slope the chain's own
/// `sum(dx) / sum(dt)` (the estimator restricted to one wave), through the
/// centroid of its fronts, from its first front's time to its last's.
/// Positions along a chain are made continuous across the ring's seam (each
/// link adds its `dx`), so that the drawn line wraps with the trajectories.
fn fit_chains(fronts: &[wave::Front], pairs: &[(usize, usize, f64, f64)]) -> Vec<Front> {
    let mut next: Vec<Option<(usize, f64, f64)>> = vec![None; fronts.len()];
    let mut has_previous = vec![false; fronts.len()];
    for &(leader, follower, dx, dt) in pairs {
        if next[leader].is_none() && !has_previous[follower] {
            next[leader] = Some((follower, dx, dt));
            has_previous[follower] = true;
        }
    }
    let mut fitted = Vec::new();
    for start in 0..fronts.len() {
        if has_previous[start] || next[start].is_none() {
            continue;
        }
        let mut points = vec![(fronts[start].time, fronts[start].position)];
        let (mut sum_dx, mut sum_dt) = (0.0, 0.0);
        let mut at = start;
        while let Some((follower, dx, dt)) = next[at] {
            let position = points[points.len() - 1].1 + dx;
            points.push((fronts[follower].time, position));
            sum_dx += dx;
            sum_dt += dt;
            at = follower;
        }
        if points.len() < MIN_CHAIN_FRONTS {
            continue;
        }
        let slope = sum_dx / sum_dt;
        let count = points.len() as f64;
        let t_mean = points.iter().map(|p| p.0).sum::<f64>() / count;
        let x_mean = points.iter().map(|p| p.1).sum::<f64>() / count;
        let line = |t: f64| (t, x_mean + slope * (t - t_mean));
        fitted.push(Front {
            start: line(points[0].0),
            end: line(points[points.len() - 1].0),
        });
    }
    fitted
}

/// A speed in m/s as km/h text for legends and tables: `-18.3 km/h`.
pub fn km_per_hour(speed: f64) -> String {
    format!("{:.1} km/h", speed * 3.6 + 0.0)
}

/// The space-time diagram of one run coloured by speed, with the fitted
/// wave fronts of [`wave_fronts`] drawn over it; `None` when the run has no
/// front to draw (free flow, or a strided copy).
pub fn wave_front_figure(plan: &Plan, title: &str, traj: &Trajectory) -> Result<Option<Figure>> {
    let Some(waves) = wave_fronts(plan, traj) else {
        return Ok(None);
    };
    if waves.fitted.is_empty() {
        return Ok(None);
    }
    let measured = waves
        .wave_speed()
        .map_or("too few fronts to measure".to_string(), km_per_hour);
    let label = format!(
        "fitted wave fronts: this run {measured}; Newell's -s_j/tau {}",
        km_per_hour(plan.params.newell_wave_speed())
    );
    space_time_figure(
        plan,
        title,
        traj,
        Colouring::BySpeed {
            max_speed: plan.params.free_flow_speed,
        },
        &waves.fitted,
        &label,
    )
    .map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::HostSim;
    use crate::simulate::record;

    fn exp5() -> Plan {
        Plan::new(&crate::presets::load("exp5").unwrap().unwrap()).unwrap()
    }

    #[test]
    fn the_figure_finds_the_fronts_the_kernel_estimate_uses() {
        let plan = exp5();
        for arm in 0..plan.arms.len() {
            let (_, traj) = record(&plan, arm, 0).unwrap();
            let waves = wave_fronts(&plan, &traj).expect("every state recorded");
            let mut slot: Option<Box<HostSim>> = None;
            crate::simulate::simulate_in(&mut slot, &plan, arm, 0, |_| {}).unwrap();
            let m = slot.as_ref().unwrap().metrics();
            assert_eq!(waves.pairs.len() as u64, m.wave_samples(), "arm {arm}");
            // The same pairs summed in the same order: the same bits.
            assert_eq!(
                waves.wave_speed().map(f64::to_bits),
                m.wave_speed().map(f64::to_bits),
                "arm {arm}"
            );
        }
        // The all-HV ring is in stop-and-go: fitted fronts run upstream near
        // Newell's -5 m/s (the test premise; the kernel's own tests bound the
        // estimate within 10 %).
        let (_, traj) = record(&plan, 0, 0).unwrap();
        let waves = wave_fronts(&plan, &traj).unwrap();
        assert!(waves.fitted.len() >= 3, "{}", waves.fitted.len());
        for f in &waves.fitted {
            let slope = (f.end.1 - f.start.1) / (f.end.0 - f.start.0);
            assert!((-7.0..=-3.0).contains(&slope), "{slope} m/s");
        }
    }

    #[test]
    fn a_chain_is_fitted_by_its_own_ratio_of_sums() {
        // Ten fronts, one vehicle apart, exactly 7.5 m upstream per 1.5 s,
        // then a second chain too short to draw.
        let mut fronts: Vec<wave::Front> = (0..10)
            .map(|k| wave::Front {
                time: 100.0 + 1.5 * f64::from(k),
                position: 1000.0 - 7.5 * f64::from(k),
            })
            .collect();
        let mut pairs: Vec<(usize, usize, f64, f64)> =
            (0..9).map(|k| (k, k + 1, -7.5, 1.5)).collect();
        fronts.extend([
            wave::Front {
                time: 300.0,
                position: 50.0,
            },
            wave::Front {
                time: 301.5,
                position: 42.5,
            },
        ]);
        pairs.push((10, 11, -7.5, 1.5));
        let fitted = fit_chains(&fronts, &pairs);
        assert_eq!(fitted.len(), 1);
        assert_eq!(fitted[0].start, (100.0, 1000.0));
        assert_eq!(fitted[0].end, (113.5, 932.5));
    }

    #[test]
    fn a_free_flow_run_has_no_wave_front_figure() {
        // A noiseless ring of automated vehicles stays at its uniform speed.
        let plan = Plan::new(
            &crate::scenario::Scenario::from_toml(
                "road = \"ring\"\nring_length = 2500\nvehicles = 50\nkind = \"AV\"\nmpr = 1.0\n\
                 horizon = 300\nwarmup = 0",
                "test",
            )
            .unwrap(),
        )
        .unwrap();
        let (_, traj) = record(&plan, 0, 0).unwrap();
        assert!(wave_fronts(&plan, &traj).unwrap().fronts.is_empty());
        assert!(wave_front_figure(&plan, "t", &traj).unwrap().is_none());
    }
}
