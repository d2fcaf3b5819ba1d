//! Figures for the `stopgo` command line: line charts of metric curves (optionally with a
//! translucent confidence band per curve) and space-time diagrams of vehicle trajectories. This is
//! the last step of the data flow: result tables come in, a [`Figure`] holding the PNG bytes and
//! the SVG text goes out, and the caller decides where to write them. Both formats come from one
//! drawing routine, generic over plotters' `DrawingBackend`, so they always show the same picture.
//!
//! Text is rendered without any system font: DejaVu Sans (Bitstream Vera licence, shipped by the
//! `dejavu` crate) is embedded in the binary and registered with plotters' `ab_glyph` text
//! backend, so a machine without fontconfig or installed fonts renders the same PNG. The SVG names
//! the family `sans-serif` and leaves glyphs to the viewer.
//!
//! Large inputs are reduced to what the pixels can show before drawing: a curve keeps, per pixel
//! column, its first, lowest, highest and last point; a trajectory is simplified to a polyline
//! that passes within 0.75 px of every sample (a lap at steady speed is one segment). In a
//! diagram coloured by speed the simplification runs only within one colour bin: the trajectory
//! is first cut where its samples change bin, so every drawn segment has the colour of the
//! samples it stands for (an average over a bend would paint a wave in its mean colour). In the
//! SVG, the thin trajectory lines of one colour are then folded into one `<path>`.
//! Measured on `stopgo paper` (release build): the speed-coloured 2.5 km ring, 100 vehicles in
//! stop-and-go over 801 states, gives a PNG of about 0.8 MB and an SVG of about 1.2 MB; the
//! 100-follower open road over 401 states, 0.23 MB and 0.55 MB.

use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow, bail, ensure};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::FontTransform;
pub use plotters::style::RGBColor;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use stopgo_kernel::VehicleKind;

/// Width in pixels of every figure, PNG and SVG alike.
pub const WIDTH: u32 = 1200;
/// Height in pixels of every figure, PNG and SVG alike.
pub const HEIGHT: u32 = 800;

/// One curve of a [`LineChart`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    /// Legend entry; an empty label leaves the curve out of the legend.
    pub label: String,
    /// Abscissae, ascending for the curve to be drawn as a function of `x`.
    pub x: Vec<f64>,
    /// Ordinates, one per `x`. A non-finite value breaks the curve.
    pub y: Vec<f64>,
    /// Optional `(lower, upper)` band around the curve, e.g. a 95 % confidence interval, drawn
    /// as a translucent area in the curve's colour. Both vectors have one value per `x`.
    pub band: Option<(Vec<f64>, Vec<f64>)>,
    /// The curve's colour, e.g. [`kind_colour`]; `None` takes the next colour of a fixed cycle.
    pub colour: Option<RGBColor>,
    /// Draw the curve dashed, so that a curve lying exactly on an earlier one leaves both
    /// visible.
    pub dashed: bool,
    /// Line width in pixels; 0 means the default of 2.
    pub width: u32,
}

/// A chart of one or more curves against a common abscissa.
#[derive(Debug, Clone, Copy)]
pub struct LineChart<'a> {
    /// Title drawn above the plot.
    pub title: &'a str,
    /// Description of the horizontal axis, with its unit.
    pub x_label: &'a str,
    /// Description of the vertical axis, with its unit.
    pub y_label: &'a str,
    /// The curves, drawn in order.
    pub series: &'a [Series],
    /// A fixed `(bottom, top)` of the vertical axis, so that the panels of one figure (or the
    /// figures of one experiment) share it; `None` fits the axis to the data.
    pub y_range: Option<(f64, f64)>,
}

/// A rendered figure: the same picture as PNG bytes and as SVG text, both [`WIDTH`] x [`HEIGHT`].
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// PNG file contents (8-bit RGB).
    pub png: Vec<u8>,
    /// SVG document.
    pub svg: String,
}

/// One vehicle's trajectory for a [`SpaceTime`] diagram: three vectors of equal length.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Track {
    /// Sample times (s), ascending.
    pub time: Vec<f64>,
    /// Unwrapped positions (m) at those times; on a ring they are wrapped for display only.
    pub position: Vec<f64>,
    /// Speeds (m/s) at those times.
    pub speed: Vec<f64>,
    /// Draw this vehicle so that it stands out (an intelligent vehicle among human drivers);
    /// the legend calls it [`SpaceTime::highlight_label`].
    pub highlighted: bool,
    /// Colour of a highlighted vehicle in [`Colouring::ByKind`], e.g. [`kind_colour`] of its
    /// kind; `None` is red.
    pub colour: Option<RGBColor>,
}

/// A straight wave front for a [`SpaceTime`] diagram, from `start` to `end`, each a
/// `(time s, unwrapped position m)` point; on a ring it is drawn wrapped like the trajectories.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Front {
    /// Where the front starts.
    pub start: (f64, f64),
    /// Where it ends.
    pub end: (f64, f64),
}

/// How the trajectories of a [`SpaceTime`] diagram are coloured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Colouring {
    /// A red-yellow-green colour map of speed from 0 (red, standing) to `max_speed` (green),
    /// with a colour bar; highlighted vehicles are drawn thicker in black on top.
    BySpeed {
        /// Speed at the green end of the map (m/s), usually the free-flow speed; faster
        /// samples take the top colour.
        max_speed: f64,
    },
    /// Human-driven vehicles in grey, highlighted vehicles thicker in their [`Track::colour`]
    /// on top.
    ByKind,
}

/// A space-time diagram: time on the horizontal axis, position on the vertical axis.
#[derive(Debug, Clone, Copy)]
pub struct SpaceTime<'a> {
    /// Title drawn above the plot.
    pub title: &'a str,
    /// One trajectory per vehicle.
    pub tracks: &'a [Track],
    /// Colour scheme.
    pub colouring: Colouring,
    /// `Some(L)` on a ring of length `L` (m): positions are shown modulo `L` and a trajectory is
    /// broken where it wraps, with no line drawn across the plot.
    pub ring_length: Option<f64>,
    /// Legend entry of the highlighted vehicles, e.g. `"MAV (multi-anticipation automated)"`.
    pub highlight_label: &'a str,
    /// Wave fronts drawn over the trajectories (dashed black lines); the legend calls them
    /// [`SpaceTime::front_label`].
    pub fronts: &'a [Front],
    /// Legend entry of the fronts, e.g. `"fitted wave front (-18 km/h)"`.
    pub front_label: &'a str,
}

/// Renders a line chart as PNG and SVG.
///
/// # Errors
/// An empty chart or series, vectors of different lengths (the message names the series), no
/// finite point to draw, or a failure inside the drawing library.
pub fn line_chart(chart: &LineChart<'_>) -> Result<Figure> {
    let plan = LinePlan::new(chart).with_context(|| format!("line chart {:?}", chart.title))?;
    render(&plan).with_context(|| format!("drawing line chart {:?}", chart.title))
}

/// Renders line charts stacked under one `title`, each with its own caption (its
/// [`LineChart::title`]). Give them one [`LineChart::y_range`] to share the vertical axis.
///
/// # Errors
/// No panel, or any error of [`line_chart`] for a panel.
pub fn line_panels(title: &str, panels: &[LineChart<'_>]) -> Result<Figure> {
    ensure!(!panels.is_empty(), "figure {title:?} has no panel");
    let panels = panels
        .iter()
        .map(|chart| LinePlan::new(chart).with_context(|| format!("panel {:?}", chart.title)))
        .collect::<Result<Vec<_>>>()
        .with_context(|| format!("figure {title:?}"))?;
    render(&PanelsPlan { title, panels }).with_context(|| format!("drawing figure {title:?}"))
}

/// Renders a space-time diagram as PNG and SVG.
///
/// # Errors
/// No tracks, an empty track, vectors of different lengths (the message names the track's
/// index), a non-positive `max_speed` or ring length, no finite sample, or a failure inside the
/// drawing library.
pub fn space_time(chart: &SpaceTime<'_>) -> Result<Figure> {
    let plan = SpaceTimePlan::new(chart)
        .with_context(|| format!("space-time diagram {:?}", chart.title))?;
    let mut figure =
        render(&plan).with_context(|| format!("drawing space-time diagram {:?}", chart.title))?;
    figure.svg = merge_thin_polylines(&figure.svg);
    Ok(figure)
}

/// Folds every thin polyline of the SVG (no fill, full opacity, stroke width 1) into one
/// `<path>` per colour, placed where that colour's first polyline was.
///
/// A speed-coloured diagram is tens of thousands of short polylines, one per run of samples in
/// one colour bin, and each element costs about 90 bytes of attributes; as subpaths of one path
/// they cost their coordinates only, which makes the SVG about four times smaller. What the
/// merge changes is the stacking order of the thin lines of different colours, which a
/// space-time diagram does not show: trajectories never cross (one lane, no overtaking) and
/// the pieces of one trajectory only meet at their ends. The thicker highlighted vehicles and
/// wave fronts are left as they were, on top.
fn merge_thin_polylines(svg: &str) -> String {
    const START: &str = "<polyline fill=\"none\" opacity=\"1\" stroke=\"";
    const WIDTH_ATTR: &str = "\" stroke-width=\"1\" points=\"";
    const END: &str = "\"/>";
    enum Piece<'a> {
        Text(&'a str),
        Path(usize),
    }
    let mut pieces = Vec::new();
    let mut paths: Vec<(&str, String)> = Vec::new();
    let mut rest = svg;
    while let Some(at) = rest.find(START) {
        let after = &rest[at + START.len()..];
        let parsed = after.find(WIDTH_ATTR).and_then(|w| {
            let colour = &after[..w];
            let points_from = w + WIDTH_ATTR.len();
            let end = after[points_from..].find(END)? + points_from;
            let simple = colour.len() == 7 && colour.starts_with('#');
            simple.then_some((colour, &after[points_from..end], end + END.len()))
        });
        let Some((colour, points, consumed)) = parsed else {
            // Not a thin polyline: keep it as it is.
            pieces.push(Piece::Text(&rest[..at + START.len()]));
            rest = after;
            continue;
        };
        pieces.push(Piece::Text(&rest[..at]));
        let index = match paths.iter().position(|(c, _)| *c == colour) {
            Some(i) => i,
            None => {
                paths.push((colour, String::new()));
                pieces.push(Piece::Path(paths.len() - 1));
                paths.len() - 1
            }
        };
        let d = &mut paths[index].1;
        d.push('M');
        d.push_str(points.trim_end());
        rest = &after[consumed..];
        // The element's own line break goes with it.
        rest = rest.strip_prefix('\n').unwrap_or(rest);
    }
    pieces.push(Piece::Text(rest));
    let mut out = String::with_capacity(svg.len() / 2);
    for piece in pieces {
        match piece {
            Piece::Text(text) => out.push_str(text),
            Piece::Path(i) => {
                let (colour, d) = &paths[i];
                out.push_str(&format!(
                    "<path fill=\"none\" opacity=\"1\" stroke=\"{colour}\" stroke-width=\"1\" \
                     d=\"{d}\"/>\n"
                ));
            }
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Rendering both formats from one drawing routine.

const FONT: &str = "sans-serif";
const TITLE_SIZE: u32 = 26;
const TICK_SIZE: u32 = 16;
const AXIS_DESC_SIZE: u32 = 18;
const MARGIN: u32 = 14;
const X_LABEL_AREA: u32 = 56;
const Y_LABEL_AREA: u32 = 90;

/// A validated figure that can draw itself on any backend.
trait Plan {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>;
}

fn render(plan: &impl Plan) -> Result<Figure> {
    register_font()?;
    let mut rgb = vec![0u8; WIDTH as usize * HEIGHT as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (WIDTH, HEIGHT)).into_drawing_area();
        plan.draw(&root)?;
        root.present().map_err(drawing_error)?;
    }
    let png = encode_png(&rgb)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        plan.draw(&root)?;
        root.present().map_err(drawing_error)?;
    }
    Ok(Figure { png, svg })
}

/// Registers the embedded font once per process; plotters looks text up by family name.
fn register_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
    });
    ensure!(ok, "the embedded DejaVu Sans font could not be parsed");
    Ok(())
}

fn drawing_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> anyhow::Error {
    anyhow!("plotting library: {e}")
}

fn encode_png(rgb: &[u8]) -> Result<Vec<u8>> {
    let mut png = Vec::new();
    let mut encoder = png::Encoder::new(&mut png, WIDTH, HEIGHT);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Balanced);
    let mut writer = encoder.write_header().context("PNG header")?;
    writer.write_image_data(rgb).context("PNG data")?;
    writer.finish().context("PNG end")?;
    Ok(png)
}

fn text(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// Tableau 10: distinct hues that stay distinguishable for common colour-vision deficiencies.
const PALETTE: [RGBColor; 10] = [
    RGBColor(0x4e, 0x79, 0xa7),
    RGBColor(0xf2, 0x8e, 0x2b),
    RGBColor(0xe1, 0x57, 0x59),
    RGBColor(0x76, 0xb7, 0xb2),
    RGBColor(0x59, 0xa1, 0x4f),
    RGBColor(0xed, 0xc9, 0x48),
    RGBColor(0xb0, 0x7a, 0xa1),
    RGBColor(0xff, 0x9d, 0xa7),
    RGBColor(0x9c, 0x75, 0x5f),
    RGBColor(0xba, 0xb0, 0xac),
];

/// The one colour of each vehicle kind, used by every figure (curve charts, space-time diagrams
/// by kind, `mc` plots): Okabe and Ito's palette, which stays distinguishable for the common
/// colour-vision deficiencies, with human drivers in a neutral grey.
pub fn kind_colour(kind: VehicleKind) -> RGBColor {
    match kind {
        VehicleKind::Hv => RGBColor(0x99, 0x99, 0x99),
        VehicleKind::Av => RGBColor(0x00, 0x72, 0xb2),
        VehicleKind::Mav => RGBColor(0xd5, 0x5e, 0x00),
        VehicleKind::Pcv => RGBColor(0xe6, 0x9f, 0x00),
        VehicleKind::Pcav => RGBColor(0xcc, 0x79, 0xa7),
        VehicleKind::Fcv => RGBColor(0x56, 0xb4, 0xe9),
        VehicleKind::Fcav => RGBColor(0x00, 0x9e, 0x73),
    }
}

/// An axis tick value with no more digits than it needs: `500`, `2.5`, `0.125`.
fn tick_label(value: &f64) -> String {
    tick_text(*value)
}

/// A number for a title or a tick, with at most three decimals and no trailing zeros:
/// `500`, `2.5`, `0.125`.
pub fn tick_text(value: f64) -> String {
    let text = format!("{value:.3}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    if text == "-0" {
        "0".to_string()
    } else {
        text.to_string()
    }
}

/// `(min, max)` over the finite values, or `None` when there is none.
fn finite_extent<'a>(values: impl IntoIterator<Item = &'a f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// An axis range with a little room around the data; a single value gets a unit-wide range.
fn padded(lo: f64, hi: f64, fraction: f64) -> std::ops::Range<f64> {
    let span = hi - lo;
    if span > 0.0 {
        (lo - fraction * span)..(hi + fraction * span)
    } else {
        (lo - 0.5)..(hi + 0.5)
    }
}

// ---------------------------------------------------------------------------------------------
// Line charts.

struct LinePlan<'a> {
    chart: &'a LineChart<'a>,
    x_range: std::ops::Range<f64>,
    y_range: std::ops::Range<f64>,
    legend: SeriesLabelPosition,
}

impl<'a> LinePlan<'a> {
    fn new(chart: &'a LineChart<'a>) -> Result<Self> {
        ensure!(!chart.series.is_empty(), "no series to draw");
        for series in chart.series {
            let n = series.x.len();
            ensure!(n > 0, "series {:?} is empty", series.label);
            ensure!(
                series.y.len() == n,
                "series {:?} has {} x values but {} y values",
                series.label,
                n,
                series.y.len()
            );
            if let Some((lower, upper)) = &series.band {
                ensure!(
                    lower.len() == n && upper.len() == n,
                    "series {:?} has {} x values but a band of {} lower and {} upper values",
                    series.label,
                    n,
                    lower.len(),
                    upper.len()
                );
            }
        }
        let xs = chart.series.iter().flat_map(|s| s.x.iter());
        let ys = chart.series.iter().flat_map(|s| {
            let band = s
                .band
                .iter()
                .flat_map(|(lo, hi)| lo.iter().chain(hi.iter()));
            s.y.iter().chain(band)
        });
        let (Some((x0, x1)), Some((mut y0, y1))) = (finite_extent(xs), finite_extent(ys)) else {
            bail!("no finite point to draw");
        };
        // Spreads and errors are non-negative: show them from zero unless that wastes the plot.
        if y0 >= 0.0 && y0 <= 0.25 * y1 {
            y0 = 0.0;
        }
        let y_range = padded(y0, y1, 0.05);
        let y_range = if y0 == 0.0 { 0.0..y_range.end } else { y_range };
        let y_range = match chart.y_range {
            Some((bottom, top)) => {
                ensure!(
                    bottom.is_finite() && top.is_finite() && bottom < top,
                    "y_range is ({bottom}, {top}); it must be finite and increasing"
                );
                bottom..top
            }
            None => y_range,
        };
        let x_range = if x1 > x0 { x0..x1 } else { padded(x0, x1, 0.0) };
        let legend = quietest_corner(chart.series, &x_range, &y_range);
        Ok(Self {
            chart,
            x_range,
            y_range,
            legend,
        })
    }
}

/// The plot corner holding the fewest data points, where the legend hides the least.
fn quietest_corner(
    series: &[Series],
    x: &std::ops::Range<f64>,
    y: &std::ops::Range<f64>,
) -> SeriesLabelPosition {
    // (corner, x fraction range, y fraction range), in order of preference on a tie.
    let corners = [
        (SeriesLabelPosition::UpperLeft, (0.0, 0.4), (0.6, 1.0)),
        (SeriesLabelPosition::UpperRight, (0.6, 1.0), (0.6, 1.0)),
        (SeriesLabelPosition::LowerRight, (0.6, 1.0), (0.0, 0.4)),
        (SeriesLabelPosition::LowerLeft, (0.0, 0.4), (0.0, 0.4)),
    ];
    let mut counts = [0usize; 4];
    for s in series {
        let band = s.band.iter().flat_map(|(lo, hi)| lo.iter().zip(hi.iter()));
        let points = s.y.iter().map(|y| (y, y)).chain(band);
        for (&px, (lo, hi)) in s.x.iter().zip(points) {
            let fx = (px - x.start) / (x.end - x.start);
            let f_lo = (lo - y.start) / (y.end - y.start);
            let f_hi = (hi - y.start) / (y.end - y.start);
            for (count, (_, (x0, x1), (y0, y1))) in counts.iter_mut().zip(&corners) {
                if fx >= *x0 && fx <= *x1 && f_hi >= *y0 && f_lo <= *y1 {
                    *count += 1;
                }
            }
        }
    }
    let best = (0..4).min_by_key(|&i| counts[i]).unwrap_or(0);
    corners[best].0.clone()
}

/// Splits a curve at non-finite values and thins each finite stretch to at most four points per
/// pixel column (first, min, max, last), which draws the same pixels as the full curve.
fn thin_curve(x: &[f64], y: &[f64], x_range: &std::ops::Range<f64>) -> Vec<Vec<(f64, f64)>> {
    let columns = f64::from(WIDTH);
    let column = |v: f64| ((v - x_range.start) / (x_range.end - x_range.start) * columns).floor();
    // Non-finite values break the curve and do not count against the order.
    let ascending = x
        .windows(2)
        .all(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Less));
    let mut stretches = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    // The bucket of the pixel column being filled: first, min, max, last.
    let mut bucket: Option<(f64, [(f64, f64); 4])> = None;
    let flush = |bucket: &mut Option<(f64, [(f64, f64); 4])>, out: &mut Vec<(f64, f64)>| {
        if let Some((_, [first, lo, hi, last])) = bucket.take() {
            let (a, b) = if lo.0 <= hi.0 { (lo, hi) } else { (hi, lo) };
            for p in [first, a, b, last] {
                if out.last() != Some(&p) {
                    out.push(p);
                }
            }
        }
    };
    for (&px, &py) in x.iter().zip(y) {
        if !(px.is_finite() && py.is_finite()) {
            flush(&mut bucket, &mut current);
            if !current.is_empty() {
                stretches.push(std::mem::take(&mut current));
            }
            continue;
        }
        let p = (px, py);
        if !ascending || x.len() <= 2 * WIDTH as usize {
            current.push(p);
            continue;
        }
        let c = column(px);
        match &mut bucket {
            Some((col, [_, lo, hi, last])) if *col == c => {
                if py < lo.1 {
                    *lo = p;
                }
                if py > hi.1 {
                    *hi = p;
                }
                *last = p;
            }
            _ => {
                flush(&mut bucket, &mut current);
                bucket = Some((c, [p; 4]));
            }
        }
    }
    flush(&mut bucket, &mut current);
    if !current.is_empty() {
        stretches.push(current);
    }
    stretches
}

/// The band's finite stretches as closed outlines: upper edge forwards, lower edge backwards.
fn band_outlines(x: &[f64], lower: &[f64], upper: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut outlines = Vec::new();
    let mut run: Vec<(f64, f64, f64)> = Vec::new();
    let mut close = |run: &mut Vec<(f64, f64, f64)>| {
        if run.len() >= 2 {
            let mut outline: Vec<(f64, f64)> = run.iter().map(|&(x, _, hi)| (x, hi)).collect();
            outline.extend(run.iter().rev().map(|&(x, lo, _)| (x, lo)));
            outlines.push(outline);
        }
        run.clear();
    };
    for ((&x, &lo), &hi) in x.iter().zip(lower).zip(upper) {
        if x.is_finite() && lo.is_finite() && hi.is_finite() {
            run.push((x, lo, hi));
        } else {
            close(&mut run);
        }
    }
    close(&mut run);
    outlines
}

/// A white canvas with `title` on top; returns the area below the title. A title too wide for
/// the figure at [`TITLE_SIZE`] is set smaller (down to [`TICK_SIZE`]) rather than cut off.
fn titled_canvas<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> Result<DrawingArea<DB, Shift>> {
    root.fill(&WHITE).map_err(drawing_error)?;
    let room = root.dim_in_pixel().0.saturating_sub(4 * MARGIN);
    let mut size = TITLE_SIZE;
    while size > TICK_SIZE {
        let (width, _) = root
            .estimate_text_size(title, &text(size))
            .map_err(drawing_error)?;
        if width <= room {
            break;
        }
        size -= 1;
    }
    root.titled(title, text(size)).map_err(drawing_error)
}

impl Plan for LinePlan<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let area = titled_canvas(root, self.chart.title)?;
        self.draw_panel(&area)
    }
}

/// Several line charts stacked under one title, each with its own caption.
struct PanelsPlan<'a> {
    title: &'a str,
    panels: Vec<LinePlan<'a>>,
}

impl Plan for PanelsPlan<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let area = titled_canvas(root, self.title)?;
        let areas = area.split_evenly((self.panels.len(), 1));
        for (panel, area) in self.panels.iter().zip(&areas) {
            let inner = area
                .titled(panel.chart.title, text(AXIS_DESC_SIZE + 2))
                .map_err(drawing_error)?;
            panel.draw_panel(&inner)?;
        }
        Ok(())
    }
}

/// Default line width of a curve, in pixels.
const LINE_WIDTH: u32 = 2;

impl LinePlan<'_> {
    fn draw_panel<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<()> {
        let mut chart = ChartBuilder::on(area)
            .margin(MARGIN)
            .margin_right(2 * MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(self.x_range.clone(), self.y_range.clone())
            .map_err(drawing_error)?;
        chart
            .configure_mesh()
            .x_desc(self.chart.x_label)
            .y_desc(self.chart.y_label)
            .label_style(text(TICK_SIZE))
            .x_label_formatter(&tick_label)
            .y_label_formatter(&tick_label)
            .axis_desc_style(text(AXIS_DESC_SIZE))
            .bold_line_style(BLACK.mix(0.12))
            .light_line_style(BLACK.mix(0.04))
            .draw()
            .map_err(drawing_error)?;

        let colour =
            |i: usize, series: &Series| series.colour.unwrap_or(PALETTE[i % PALETTE.len()]);
        // Bands first, so that no band covers another series' curve.
        for (i, series) in self.chart.series.iter().enumerate() {
            let colour = colour(i, series);
            if let Some((lower, upper)) = &series.band {
                let outlines = band_outlines(&series.x, lower, upper);
                chart
                    .draw_series(
                        outlines
                            .into_iter()
                            .map(|o| Polygon::new(o, colour.mix(0.22))),
                    )
                    .map_err(drawing_error)?;
            }
        }
        let mut labelled = false;
        for (i, series) in self.chart.series.iter().enumerate() {
            let colour = colour(i, series);
            let width = if series.width == 0 {
                LINE_WIDTH
            } else {
                series.width
            };
            let style = colour.stroke_width(width);
            let dashed = series.dashed;
            for (k, stretch) in thin_curve(&series.x, &series.y, &self.x_range)
                .into_iter()
                .enumerate()
            {
                let drawn = if dashed {
                    chart.draw_series(std::iter::once(DashedPathElement::new(
                        stretch, 9, 6, style,
                    )))
                } else {
                    chart.draw_series(std::iter::once(PathElement::new(stretch, style)))
                }
                .map_err(drawing_error)?;
                if k == 0 && !series.label.is_empty() {
                    labelled = true;
                    drawn.label(series.label.as_str()).legend(move |(x, y)| {
                        let style = colour.stroke_width(width + 1);
                        let (dash, gap) = if dashed { (7, 4) } else { (24, 0) };
                        DashedPathElement::new(vec![(x, y), (x + 24, y)], dash, gap, style)
                    });
                }
            }
        }
        if labelled {
            chart
                .configure_series_labels()
                .position(self.legend.clone())
                .margin(10)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.4))
                .label_font(text(TICK_SIZE))
                .draw()
                .map_err(drawing_error)?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Space-time diagrams.

/// Number of colours the speed map is quantised into: enough to read a wave, few enough that
/// consecutive segments often share a colour and merge into one polyline.
const SPEED_BINS: usize = 20;
/// A thinned trajectory passes within this many pixels of every sample it replaces: below what
/// a 1-pixel line on a 1200-pixel figure can show.
const TOLERANCE_PX: f64 = 0.75;
const HIGHLIGHT_RED: RGBColor = RGBColor(0xd6, 0x10, 0x10);

/// Red (standing) through yellow to green (free flow), after ColorBrewer's RdYlGn.
fn speed_colour(fraction: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.00, [165.0, 0.0, 38.0]),
        (0.25, [244.0, 109.0, 67.0]),
        (0.50, [254.0, 224.0, 139.0]),
        (0.75, [166.0, 217.0, 106.0]),
        (1.00, [26.0, 152.0, 80.0]),
    ];
    let f = fraction.clamp(0.0, 1.0);
    let k = STOPS
        .iter()
        .rposition(|s| s.0 <= f)
        .unwrap_or(0)
        .min(STOPS.len() - 2);
    let ((f0, c0), (f1, c1)) = (STOPS[k], STOPS[k + 1]);
    let w = (f - f0) / (f1 - f0);
    let channel = |i: usize| (c0[i] + w * (c1[i] - c0[i])).round() as u8;
    RGBColor(channel(0), channel(1), channel(2))
}

fn speed_bin(speed: f64, max_speed: f64) -> usize {
    let f = (speed / max_speed).clamp(0.0, 1.0);
    ((f * SPEED_BINS as f64) as usize).min(SPEED_BINS - 1)
}

fn bin_colour(bin: usize) -> RGBColor {
    speed_colour((bin as f64 + 0.5) / SPEED_BINS as f64)
}

/// A point of a trajectory as displayed: time, displayed (possibly wrapped) position, and the
/// speed over the segment that ends at it.
type Sample = (f64, f64, f64);

struct SpaceTimePlan<'a> {
    chart: &'a SpaceTime<'a>,
    x_range: std::ops::Range<f64>,
    y_range: std::ops::Range<f64>,
    /// Per track, its unbroken stretches of samples.
    stretches: Vec<Vec<Vec<Sample>>>,
}

impl<'a> SpaceTimePlan<'a> {
    fn new(chart: &'a SpaceTime<'a>) -> Result<Self> {
        ensure!(!chart.tracks.is_empty(), "no tracks to draw");
        if let Colouring::BySpeed { max_speed } = chart.colouring {
            ensure!(
                max_speed.is_finite() && max_speed > 0.0,
                "max_speed is {max_speed}; it must be finite and above 0"
            );
        }
        if let Some(length) = chart.ring_length {
            ensure!(
                length.is_finite() && length > 0.0,
                "ring_length is {length} m; it must be finite and above 0"
            );
        }
        for (i, track) in chart.tracks.iter().enumerate() {
            let n = track.time.len();
            ensure!(n > 0, "track {i} is empty");
            ensure!(
                track.position.len() == n && track.speed.len() == n,
                "track {i} has {n} times but {} positions and {} speeds",
                track.position.len(),
                track.speed.len()
            );
        }
        let stretches: Vec<_> = chart
            .tracks
            .iter()
            .map(|t| track_stretches(t, chart.ring_length))
            .collect();
        let samples = || stretches.iter().flatten().flatten();
        let (Some((t0, t1)), Some((p0, p1))) = (
            finite_extent(samples().map(|s| &s.0)),
            finite_extent(samples().map(|s| &s.1)),
        ) else {
            bail!("no finite sample to draw");
        };
        let x_range = if t1 > t0 { t0..t1 } else { padded(t0, t1, 0.0) };
        let y_range = match chart.ring_length {
            Some(length) => 0.0..length,
            None => padded(p0, p1, 0.02),
        };
        Ok(Self {
            chart,
            x_range,
            y_range,
            stretches,
        })
    }
}

/// Splits a track into stretches of finite samples; on a ring, also where it wraps, ending one
/// stretch on the top edge and starting the next on the bottom edge at the interpolated time of
/// the crossing, so that the drawn line neither jumps across the plot nor stops short of an edge.
fn track_stretches(track: &Track, ring_length: Option<f64>) -> Vec<Vec<Sample>> {
    let mut stretches = Vec::new();
    let mut current: Vec<Sample> = Vec::new();
    let mut previous: Option<(f64, f64, f64)> = None; // time, lap, unwrapped position
    for ((&t, &x), &v) in track.time.iter().zip(&track.position).zip(&track.speed) {
        if !(t.is_finite() && x.is_finite() && v.is_finite()) {
            if !current.is_empty() {
                stretches.push(std::mem::take(&mut current));
            }
            previous = None;
            continue;
        }
        let Some(length) = ring_length else {
            current.push((t, x, v));
            continue;
        };
        let lap = (x / length).floor();
        let shown = x - lap * length;
        if let Some((t_prev, lap_prev, x_prev)) = previous {
            if lap == lap_prev + 1.0 && x > x_prev {
                let boundary = lap * length;
                let t_cross = t_prev + (boundary - x_prev) / (x - x_prev) * (t - t_prev);
                current.push((t_cross, length, v));
                stretches.push(std::mem::take(&mut current));
                current.push((t_cross, 0.0, v));
            } else if lap != lap_prev {
                // Backwards, or more than a lap in one sample: no honest line to draw.
                stretches.push(std::mem::take(&mut current));
            }
        }
        current.push((t, shown, v));
        previous = Some((t, lap, x));
    }
    if !current.is_empty() {
        stretches.push(current);
    }
    stretches.retain(|s| !s.is_empty());
    stretches
}

/// Thins a stretch (keeping its ends) so that the drawn line stays within [`TOLERANCE_PX`] of
/// every sample; returns the kept points as `(time, displayed position)`.
///
/// This is the sleeve (angular window) simplification: from the last kept point, every later
/// sample narrows the range of directions a straight segment may take to pass within the
/// tolerance of it; when a sample's own direction falls outside the range, the previous sample
/// is kept and becomes the new origin. A trajectory is straight while the speed holds, so a lap
/// at steady speed costs two points whatever its number of samples, and a wave costs a point per
/// visible bend. One pass, O(1) per sample.
fn thin_stretch(stretch: &[Sample], to_pixel: impl Fn(f64, f64) -> (f64, f64)) -> Vec<(f64, f64)> {
    let Some(&first) = stretch.first() else {
        return Vec::new();
    };
    let mut kept = vec![(first.0, first.1)];
    let mut origin = to_pixel(first.0, first.1);
    // Window of directions (radians) from the origin that pass near every sample so far.
    let (mut low, mut high) = (f64::NEG_INFINITY, f64::INFINITY);
    // The window after `p`, or `None` when the segment from the origin straight to `p` would
    // pass farther than the tolerance from an earlier sample. Samples within the tolerance of
    // the origin constrain nothing: every segment from the origin passes near them.
    let narrow = |origin: (f64, f64), p: (f64, f64), low: f64, high: f64| {
        let (dx, dy) = (p.0 - origin.0, p.1 - origin.1);
        let distance = dx.hypot(dy);
        if distance <= TOLERANCE_PX {
            return Some((low, high));
        }
        let direction = dy.atan2(dx);
        if !(low..=high).contains(&direction) {
            return None;
        }
        let spread = (TOLERANCE_PX / distance).asin();
        Some((low.max(direction - spread), high.min(direction + spread)))
    };
    let open = (f64::NEG_INFINITY, f64::INFINITY);
    for i in 1..stretch.len() {
        let sample = stretch[i];
        let p = to_pixel(sample.0, sample.1);
        if let Some(window) = narrow(origin, p, low, high) {
            (low, high) = window;
        } else {
            // No segment from the origin reaches this sample: keep the previous one.
            let previous = stretch[i - 1];
            kept.push((previous.0, previous.1));
            origin = to_pixel(previous.0, previous.1);
            (low, high) = narrow(origin, p, open.0, open.1).unwrap_or(open);
        }
    }
    if stretch.len() > 1 {
        let last = stretch[stretch.len() - 1];
        kept.push((last.0, last.1));
    }
    kept
}

/// Cuts a stretch into polylines of one speed colour each, then thins each polyline on its own.
///
/// A segment takes the colour of the speed of the sample it ends at (the speed the vehicle drove
/// it at, since `x(t + tau) = x(t) + tau v(t + tau)`). A polyline holds the consecutive segments
/// of one colour bin and starts where the previous one ends, so the lines join; thinning within
/// a bin never replaces a sample by one of another colour, so the colour follows the samples
/// exactly, and a stretch at steady speed still costs two points. Returns `(bin, points)`.
fn speed_coloured_runs(
    stretch: &[Sample],
    max_speed: f64,
    to_pixel: impl Fn(f64, f64) -> (f64, f64) + Copy,
) -> Vec<(usize, Vec<(f64, f64)>)> {
    let mut runs = Vec::new();
    let mut start = 0;
    while start + 1 < stretch.len() {
        let bin = speed_bin(stretch[start + 1].2, max_speed);
        let mut end = start + 1;
        while end + 1 < stretch.len() && speed_bin(stretch[end + 1].2, max_speed) == bin {
            end += 1;
        }
        runs.push((bin, thin_stretch(&stretch[start..=end], to_pixel)));
        start = end;
    }
    runs
}

/// Cuts a front from `start` to `end` (time, unwrapped position) into pieces that stay within
/// one lap of a ring of length `ring_length`, each shown modulo the length; on the open road
/// (`None`) it is one piece.
fn wrapped_front(front: &Front, ring_length: Option<f64>) -> Vec<[(f64, f64); 2]> {
    let (a, b) = (front.start, front.end);
    let Some(length) = ring_length else {
        return vec![[a, b]];
    };
    if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
        return Vec::new();
    }
    // Positions along the front where it crosses a multiple of the ring length.
    let (lo, hi) = (a.1.min(b.1), a.1.max(b.1));
    let mut cuts = vec![0.0, 1.0];
    if hi > lo {
        let mut k = (lo / length).floor() + 1.0;
        // At most a few laps: a front that crosses more is not one a reader can follow.
        while k * length < hi && cuts.len() < 64 {
            cuts.push((k * length - a.1) / (b.1 - a.1));
            k += 1.0;
        }
    }
    cuts.sort_by(f64::total_cmp);
    let at = |u: f64| (a.0 + u * (b.0 - a.0), a.1 + u * (b.1 - a.1));
    cuts.windows(2)
        .filter(|w| w[1] > w[0])
        .map(|w| {
            let (p, q) = (at(w[0]), at(w[1]));
            let lap = (at(0.5 * (w[0] + w[1])).1 / length).floor() * length;
            [(p.0, p.1 - lap), (q.0, q.1 - lap)]
        })
        .collect()
}

impl Plan for SpaceTimePlan<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let area = titled_canvas(root, self.chart.title)?;
        let (main, bar) = match self.chart.colouring {
            Colouring::BySpeed { max_speed } => {
                let (main, bar) = area.split_horizontally(area.dim_in_pixel().0 as i32 - 120);
                (main, Some((bar, max_speed)))
            }
            Colouring::ByKind => (area, None),
        };
        let y_desc = if self.chart.ring_length.is_some() {
            "position on the ring (m)"
        } else {
            "position (m)"
        };
        let mut chart = ChartBuilder::on(&main)
            .margin(MARGIN)
            .margin_right(if bar.is_some() { 4 } else { 2 * MARGIN })
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(self.x_range.clone(), self.y_range.clone())
            .map_err(drawing_error)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(y_desc)
            .label_style(text(TICK_SIZE))
            .x_label_formatter(&tick_label)
            .y_label_formatter(&tick_label)
            .axis_desc_style(text(AXIS_DESC_SIZE))
            .bold_line_style(BLACK.mix(0.10))
            .light_line_style(TRANSPARENT)
            .draw()
            .map_err(drawing_error)?;

        // The plot's own affine map, in floating point so that thinning sees sub-pixel bends.
        let (columns, rows) = chart.plotting_area().get_pixel_range();
        let (x_range, y_range) = (&self.x_range, &self.y_range);
        let to_pixel = |t: f64, y: f64| {
            let fx = (t - x_range.start) / (x_range.end - x_range.start);
            let fy = (y - y_range.start) / (y_range.end - y_range.start);
            (
                f64::from(columns.start) + fx * f64::from(columns.end - columns.start),
                f64::from(rows.end) - fy * f64::from(rows.end - rows.start),
            )
        };
        let tracks = self.chart.tracks;
        let thinned = |track: usize| {
            self.stretches[track]
                .iter()
                .map(move |s| thin_stretch(s, to_pixel))
        };
        let plain: Vec<usize> = (0..tracks.len())
            .filter(|&i| !tracks[i].highlighted)
            .collect();
        let highlighted: Vec<usize> = (0..tracks.len())
            .filter(|&i| tracks[i].highlighted)
            .collect();

        // Plain vehicles first, highlighted ones on top of them.
        let by_speed = match self.chart.colouring {
            Colouring::BySpeed { max_speed } => {
                let paths: Vec<_> = plain
                    .iter()
                    .flat_map(|&i| self.stretches[i].iter())
                    .flat_map(|s| speed_coloured_runs(s, max_speed, to_pixel))
                    .map(|(bin, points)| PathElement::new(points, bin_colour(bin).stroke_width(1)))
                    .collect();
                chart.draw_series(paths).map_err(drawing_error)?;
                true
            }
            Colouring::ByKind => {
                let style = kind_colour(VehicleKind::Hv).stroke_width(1);
                let paths: Vec<_> = plain
                    .iter()
                    .flat_map(|&i| thinned(i))
                    .map(|s| PathElement::new(s, style))
                    .collect();
                let drawn = chart.draw_series(paths).map_err(drawing_error)?;
                if !highlighted.is_empty() && !plain.is_empty() {
                    drawn.label("human-driven vehicle").legend(|(x, y)| {
                        PathElement::new(
                            vec![(x, y), (x + 24, y)],
                            kind_colour(VehicleKind::Hv).stroke_width(2),
                        )
                    });
                }
                false
            }
        };
        let highlight_colour = |i: usize| {
            if by_speed {
                BLACK
            } else {
                tracks[i].colour.unwrap_or(HIGHLIGHT_RED)
            }
        };
        let mut legend = false;
        if let Some(&first) = highlighted.first() {
            let paths: Vec<_> = highlighted
                .iter()
                .flat_map(|&i| thinned(i).map(move |s| (i, s)))
                .map(|(i, s)| PathElement::new(s, highlight_colour(i).stroke_width(2)))
                .collect();
            let colour = highlight_colour(first);
            chart
                .draw_series(paths)
                .map_err(drawing_error)?
                .label(self.chart.highlight_label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3))
                });
            legend = true;
        }
        if !self.chart.fronts.is_empty() {
            let style = BLACK.stroke_width(3);
            let pieces: Vec<_> = self
                .chart
                .fronts
                .iter()
                .flat_map(|f| wrapped_front(f, self.chart.ring_length))
                .map(|piece| DashedPathElement::new(piece, 10, 6, style))
                .collect();
            let drawn = chart.draw_series(pieces).map_err(drawing_error)?;
            if !self.chart.front_label.is_empty() {
                drawn.label(self.chart.front_label).legend(move |(x, y)| {
                    DashedPathElement::new(vec![(x, y), (x + 24, y)], 7, 4, style)
                });
                legend = true;
            }
        }
        if legend {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .margin(10)
                .background_style(WHITE.mix(0.9))
                .border_style(BLACK.mix(0.4))
                .label_font(text(TICK_SIZE))
                .draw()
                .map_err(drawing_error)?;
        }

        if let Some((bar, max_speed)) = bar {
            draw_colour_bar(&bar, max_speed)?;
        }
        Ok(())
    }
}

/// The speed scale beside a diagram coloured by speed, aligned with the plot vertically.
fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    max_speed: f64,
) -> Result<()> {
    let mut bar = ChartBuilder::on(area)
        .margin(MARGIN)
        .margin_left(12)
        .margin_right(30)
        .x_label_area_size(X_LABEL_AREA)
        .right_y_label_area_size(40)
        .build_cartesian_2d(0.0..1.0, 0.0..max_speed)
        .map_err(drawing_error)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_formatter(&tick_label)
        .label_style(text(TICK_SIZE))
        .draw()
        .map_err(drawing_error)?;
    let width = max_speed / SPEED_BINS as f64;
    bar.draw_series((0..SPEED_BINS).map(|b| {
        let lo = b as f64 * width;
        Rectangle::new([(0.0, lo), (1.0, lo + width)], bin_colour(b).filled())
    }))
    .map_err(drawing_error)?;
    let (w, h) = area.dim_in_pixel();
    let style = text(AXIS_DESC_SIZE)
        .transform(FontTransform::Rotate90)
        .pos(Pos::new(HPos::Center, VPos::Center));
    area.draw_text(
        "speed (m/s)",
        &style,
        (w as i32 - 14, (h as i32 - X_LABEL_AREA as i32) / 2),
    )
    .map_err(drawing_error)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring_tracks(vehicles: usize, steps: usize, length: f64) -> Vec<Track> {
        (0..vehicles)
            .map(|n| {
                let time: Vec<f64> = (0..steps).map(|k| k as f64 * 1.5).collect();
                let speed: Vec<f64> = time
                    .iter()
                    .map(|t| 12.0 + 10.0 * ((t / 90.0) + n as f64 * 0.3).sin())
                    .collect();
                let mut x = length - n as f64 * length / vehicles as f64;
                let position = speed
                    .iter()
                    .map(|v| {
                        x += 1.5 * v;
                        x
                    })
                    .collect();
                Track {
                    time,
                    position,
                    speed,
                    highlighted: n % 25 == 3,
                    colour: None,
                }
            })
            .collect()
    }

    fn curves() -> Vec<Series> {
        let x: Vec<f64> = (0..200).map(f64::from).collect();
        let y: Vec<f64> = x.iter().map(|x| 0.25 * (2.0 * x).sqrt()).collect();
        let band = (
            y.iter().map(|y| y * 0.9).collect(),
            y.iter().map(|y| y * 1.1).collect(),
        );
        vec![
            Series {
                label: "all HV".into(),
                x: x.clone(),
                y: y.clone(),
                band: Some(band),
                ..Series::default()
            },
            Series {
                label: "MAV".into(),
                x,
                y: y.iter().map(|y| y * 0.5).collect(),
                ..Series::default()
            },
        ]
    }

    /// Width and height from the IHDR chunk, after checking the signature, then a full decode.
    fn png_size(png: &[u8]) -> (u32, u32) {
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
        assert_eq!(&png[12..16], b"IHDR", "first chunk must be IHDR");
        let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
        let size = (be(&png[16..20]), be(&png[20..24]));
        let mut reader = png::Decoder::new(std::io::Cursor::new(png))
            .read_info()
            .expect("decodes");
        let mut pixels = vec![0; reader.output_buffer_size().expect("buffer size")];
        let frame = reader.next_frame(&mut pixels).expect("frame decodes");
        assert_eq!((frame.width, frame.height), size);
        size
    }

    fn svg_size(svg: &str) -> (String, String) {
        let doc = roxmltree::Document::parse(svg).expect("SVG is well-formed XML");
        let root = doc.root_element();
        assert_eq!(root.tag_name().name(), "svg");
        (
            root.attribute("width").unwrap().into(),
            root.attribute("height").unwrap().into(),
        )
    }

    fn assert_figure_size(figure: &Figure) {
        assert_eq!(png_size(&figure.png), (WIDTH, HEIGHT));
        assert_eq!(
            svg_size(&figure.svg),
            (WIDTH.to_string(), HEIGHT.to_string())
        );
    }

    #[test]
    fn line_chart_gives_png_and_svg_of_the_declared_size() {
        let series = curves();
        let chart = LineChart {
            title: "std",
            x_label: "vehicle",
            y_label: "m/s",
            series: &series,
            y_range: None,
        };
        assert_figure_size(&line_chart(&chart).unwrap());
    }

    #[test]
    fn space_time_gives_png_and_svg_of_the_declared_size_for_both_colourings() {
        let tracks = ring_tracks(20, 400, 2500.0);
        for colouring in [Colouring::BySpeed { max_speed: 25.0 }, Colouring::ByKind] {
            let chart = SpaceTime {
                title: "ring",
                tracks: &tracks,
                colouring,
                ring_length: Some(2500.0),
                highlight_label: "MAV",
                fronts: &[],
                front_label: "",
            };
            assert_figure_size(&space_time(&chart).unwrap());
            let open = SpaceTime {
                ring_length: None,
                ..chart
            };
            assert_figure_size(&space_time(&open).unwrap());
        }
    }

    #[test]
    fn empty_inputs_are_errors() {
        let none = LineChart {
            title: "t",
            x_label: "x",
            y_label: "y",
            series: &[],
            y_range: None,
        };
        assert!(format!("{:#}", line_chart(&none).unwrap_err()).contains("no series"));
        let empty = [Series {
            label: "blank".into(),
            ..Series::default()
        }];
        let chart = LineChart {
            series: &empty,
            ..none
        };
        assert!(format!("{:#}", line_chart(&chart).unwrap_err()).contains("\"blank\" is empty"));
        let nan = [Series {
            label: "nan".into(),
            x: vec![f64::NAN],
            y: vec![1.0],
            ..Series::default()
        }];
        let chart = LineChart {
            series: &nan,
            ..none
        };
        assert!(format!("{:#}", line_chart(&chart).unwrap_err()).contains("no finite point"));

        let st = SpaceTime {
            title: "t",
            tracks: &[],
            colouring: Colouring::ByKind,
            ring_length: None,
            highlight_label: "",
            fronts: &[],
            front_label: "",
        };
        assert!(format!("{:#}", space_time(&st).unwrap_err()).contains("no tracks"));
        let empty_track = [Track::default()];
        let st = SpaceTime {
            tracks: &empty_track,
            ..st
        };
        assert!(format!("{:#}", space_time(&st).unwrap_err()).contains("track 0 is empty"));
    }

    #[test]
    fn mismatched_lengths_are_errors_naming_the_series_or_track() {
        let mut series = curves();
        series[1].y.pop();
        let chart = LineChart {
            title: "t",
            x_label: "x",
            y_label: "y",
            series: &series,
            y_range: None,
        };
        let message = format!("{:#}", line_chart(&chart).unwrap_err());
        assert!(
            message.contains("series \"MAV\" has 200 x values but 199 y values"),
            "{message}"
        );

        let mut series = curves();
        if let Some((lower, _)) = &mut series[0].band {
            lower.pop();
        }
        let chart = LineChart {
            series: &series,
            ..chart
        };
        let message = format!("{:#}", line_chart(&chart).unwrap_err());
        assert!(
            message.contains("series \"all HV\"") && message.contains("band"),
            "{message}"
        );

        let mut tracks = ring_tracks(3, 10, 100.0);
        tracks[2].speed.pop();
        let st = SpaceTime {
            title: "t",
            tracks: &tracks,
            colouring: Colouring::ByKind,
            ring_length: None,
            highlight_label: "",
            fronts: &[],
            front_label: "",
        };
        let message = format!("{:#}", space_time(&st).unwrap_err());
        assert!(
            message.contains("track 2 has 10 times but 10 positions and 9 speeds"),
            "{message}"
        );
    }

    #[test]
    fn bad_scales_are_errors() {
        let tracks = ring_tracks(2, 10, 100.0);
        let bad_speed = SpaceTime {
            title: "t",
            tracks: &tracks,
            colouring: Colouring::BySpeed { max_speed: 0.0 },
            ring_length: None,
            highlight_label: "",
            fronts: &[],
            front_label: "",
        };
        assert!(format!("{:#}", space_time(&bad_speed).unwrap_err()).contains("max_speed"));
        let bad_ring = SpaceTime {
            colouring: Colouring::ByKind,
            ring_length: Some(-1.0),
            ..bad_speed
        };
        assert!(format!("{:#}", space_time(&bad_ring).unwrap_err()).contains("ring_length"));
    }

    #[test]
    fn ring_tracks_break_at_the_wrap_on_both_edges() {
        let track = Track {
            time: vec![0.0, 1.0, 2.0, 3.0],
            position: vec![80.0, 90.0, 110.0, 120.0],
            speed: vec![10.0, 10.0, 20.0, 10.0],
            highlighted: false,
            colour: None,
        };
        let stretches = track_stretches(&track, Some(100.0));
        assert_eq!(stretches.len(), 2);
        assert_eq!(
            stretches[0],
            vec![(0.0, 80.0, 10.0), (1.0, 90.0, 10.0), (1.5, 100.0, 20.0)]
        );
        assert_eq!(stretches[1][0], (1.5, 0.0, 20.0));
        assert!(
            stretches
                .iter()
                .flatten()
                .all(|s| (0.0..=100.0).contains(&s.1))
        );
        // Open road: one stretch, positions untouched.
        assert_eq!(track_stretches(&track, None)[0].len(), 4);
    }

    #[test]
    fn thinning_keeps_the_ends_and_the_bends() {
        // A straight line: two points, whatever the speeds.
        let straight: Vec<Sample> = (0..100)
            .map(|k| (f64::from(k), 2.0 * f64::from(k), f64::from(k % 2)))
            .collect();
        let thinned = thin_stretch(&straight, |t, y| (t, y));
        assert_eq!(thinned, [(0.0, 0.0), (99.0, 198.0)]);

        // Up then flat (a vehicle that stops at t = 50): the corner survives, and every
        // sample lies within the tolerance of the thinned line.
        let corner: Vec<Sample> = (0..100)
            .map(|k| {
                let t = f64::from(k);
                if k <= 50 { (t, t, 1.0) } else { (t, 50.0, 0.0) }
            })
            .collect();
        let thinned = thin_stretch(&corner, |t, y| (t, y));
        assert_eq!(thinned.len(), 3, "{thinned:?}");
        assert!((50.0..=53.0).contains(&thinned[1].0), "{thinned:?}");
        assert_eq!(thinned[2], (99.0, 50.0));
        let to_segment = |p: (f64, f64), a: (f64, f64), b: (f64, f64)| {
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let u = (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
            (p.0 - a.0 - u * dx).hypot(p.1 - a.1 - u * dy)
        };
        for &(t, y, _) in &corner {
            let distance = thinned
                .windows(2)
                .map(|w| to_segment((t, y), w[0], w[1]))
                .fold(f64::INFINITY, f64::min);
            assert!(
                distance <= TOLERANCE_PX + 1e-9,
                "({t}, {y}) is {distance} px off"
            );
        }
    }

    /// A vehicle whose speed steps through known values: 0-99 s at 24 m/s, 100-199 s at 3 m/s,
    /// 200-299 s at 13 m/s, 300-399 s at 24 m/s again, sampled every second. Bins of 1.25 m/s.
    fn stepped_track() -> (Vec<Sample>, [(f64, f64, usize); 4]) {
        let phases = [
            (0.0, 100.0, 24.0),
            (100.0, 200.0, 3.0),
            (200.0, 300.0, 13.0),
            (300.0, 400.0, 24.0),
        ];
        let mut x = 0.0;
        let mut samples = vec![(0.0, 0.0, 24.0)];
        for k in 1..400 {
            let t = f64::from(k);
            let v = phases
                .iter()
                .find(|p| t > p.0 && t <= p.1)
                .map_or(24.0, |p| p.2);
            x += v;
            samples.push((t, x, v));
        }
        let bins = phases.map(|(from, to, v)| (from, to, speed_bin(v, 25.0)));
        (samples, bins)
    }

    #[test]
    fn speed_colouring_follows_the_samples_through_the_thinning() {
        let (samples, phases) = stepped_track();
        assert_eq!(
            phases.map(|p| p.2),
            [19, 2, 10, 19],
            "test premise: four distinct bins"
        );
        // A pixel per second and per 10 m: every phase is straight, so thinning keeps only ends.
        let runs = speed_coloured_runs(&samples, 25.0, |t, y| (t, y / 10.0));
        let bins: Vec<usize> = runs.iter().map(|r| r.0).collect();
        assert_eq!(bins, [19, 2, 10, 19], "{runs:?}");
        // Each polyline spans exactly its phase and joins the next one.
        for ((bin, points), (from, to, expected)) in runs.iter().zip(phases) {
            assert_eq!(*bin, expected);
            let first = points.first().unwrap().0;
            let last = points.last().unwrap().0;
            assert_eq!((first, last), (from, to.min(399.0)), "{points:?}");
            assert!(
                points.len() <= 3,
                "a straight phase thins to its ends: {points:?}"
            );
        }
        // Every sample's segment lies in a polyline of that sample's own colour.
        for pair in samples.windows(2) {
            let (t0, t1, bin) = (pair[0].0, pair[1].0, speed_bin(pair[1].2, 25.0));
            let owner = runs
                .iter()
                .find(|(_, p)| p.first().unwrap().0 <= t0 && t1 <= p.last().unwrap().0);
            assert_eq!(owner.map(|o| o.0), Some(bin), "segment {t0}-{t1}");
        }
    }

    #[test]
    fn speed_colouring_survives_into_the_svg() {
        let (samples, phases) = stepped_track();
        let track = Track {
            time: samples.iter().map(|s| s.0).collect(),
            position: samples.iter().map(|s| s.1).collect(),
            speed: samples.iter().map(|s| s.2).collect(),
            highlighted: false,
            colour: None,
        };
        let figure = space_time(&SpaceTime {
            title: "steps",
            tracks: std::slice::from_ref(&track),
            colouring: Colouring::BySpeed { max_speed: 25.0 },
            ring_length: None,
            highlight_label: "",
            fronts: &[],
            front_label: "",
        })
        .unwrap();
        let doc = roxmltree::Document::parse(&figure.svg).unwrap();
        let hex = |c: RGBColor| format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2);
        // The trajectory's thin paths: one per colour, one subpath per run of that colour.
        let colours: Vec<String> = phases.iter().map(|p| hex(bin_colour(p.2))).collect();
        let subpaths = |colour: &str| -> Vec<Vec<(f64, f64)>> {
            doc.descendants()
                .filter(|n| n.has_tag_name("path") && n.attribute("stroke") == Some(colour))
                .flat_map(|n| {
                    let d = n.attribute("d").unwrap().to_string();
                    d.split('M')
                        .filter(|s| !s.is_empty())
                        .map(|s| {
                            s.split_whitespace()
                                .map(|p| {
                                    let (x, y) = p.split_once(',').unwrap();
                                    (x.parse().unwrap(), y.parse().unwrap())
                                })
                                .collect()
                        })
                        .collect::<Vec<_>>()
                })
                .collect()
        };
        let fast = subpaths(&colours[0]);
        let slow = subpaths(&colours[1]);
        let middle = subpaths(&colours[2]);
        assert_eq!(
            (fast.len(), slow.len(), middle.len()),
            (2, 1, 1),
            "{}",
            figure.svg
        );
        // In time (pixel columns) the runs follow the phases: fast, slow, middle, fast again.
        let span = |p: &[(f64, f64)]| (p[0].0, p[p.len() - 1].0);
        let order = [
            span(&fast[0]),
            span(&slow[0]),
            span(&middle[0]),
            span(&fast[1]),
        ];
        for w in order.windows(2) {
            assert_eq!(w[0].1, w[1].0, "runs join end to start: {order:?}");
        }
        assert!(order.iter().all(|(a, b)| b > a), "{order:?}");
        // No polyline is left of those colours.
        let leftover = doc
            .descendants()
            .filter(|n| n.has_tag_name("polyline"))
            .filter(|n| {
                n.attribute("stroke")
                    .is_some_and(|c| colours.contains(&c.to_string()))
            })
            .count();
        assert_eq!(leftover, 0);
    }

    #[test]
    fn fronts_wrap_with_the_ring() {
        // From 120 m at t = 0 upstream at -5 m/s for 60 s: crosses 0 at t = 24 s.
        let front = Front {
            start: (0.0, 120.0),
            end: (60.0, -180.0),
        };
        let pieces = wrapped_front(&front, Some(1000.0));
        assert_eq!(pieces.len(), 2, "{pieces:?}");
        assert_eq!(pieces[0], [(0.0, 120.0), (24.0, 0.0)]);
        assert_eq!(pieces[1], [(24.0, 1000.0), (60.0, 820.0)]);
        // On the open road it is drawn as it is.
        assert_eq!(
            wrapped_front(&front, None),
            [[(0.0, 120.0), (60.0, -180.0)]]
        );
    }

    #[test]
    fn tick_labels_drop_needless_digits() {
        let labels: Vec<String> = [35000.0, 2.5, 0.125, -0.0, 0.0, 1e-5]
            .iter()
            .map(tick_label)
            .collect();
        assert_eq!(labels, ["35000", "2.5", "0.125", "0", "0", "0"]);
    }

    #[test]
    fn long_curves_are_thinned_to_the_pixel_columns() {
        let x: Vec<f64> = (0..100_000).map(f64::from).collect();
        let y: Vec<f64> = x.iter().map(|x| (x * 0.37).sin()).collect();
        let stretches = thin_curve(&x, &y, &(0.0..99_999.0));
        let kept: usize = stretches.iter().map(Vec::len).sum();
        assert!(kept <= 4 * (WIDTH as usize + 1), "{kept} points kept");
        let (lo, hi) = finite_extent(stretches[0].iter().map(|p| &p.1)).unwrap();
        assert!(lo < -0.999 && hi > 0.999, "extremes survive: {lo} {hi}");
    }
}
