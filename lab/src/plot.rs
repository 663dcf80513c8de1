//! Paper-style SVG plots of a simulated run: each wheel's current and speed
//! over time with the observer state, the true intervals and the detected
//! events, and the dI/dt against dV/dt quadrant of the paper's Algorithm 1.

use std::ops::Range;
use std::path::{Path, PathBuf};

use datcos_core::observer::WheelState;
use datcos_sim::closed_loop::{Run, WheelTrace};
use datcos_sim::scenario::Scenario;
use datcos_sim::world::Side;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// A plot could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Nothing to draw.
    #[error("plot: the run has no samples")]
    NoSamples,
    /// A drawing step failed.
    #[error("plot: {step}")]
    Draw {
        /// What was being drawn.
        step: &'static str,
        /// What plotters said.
        #[source]
        source: DrawingAreaErrorKind<std::io::Error>,
    },
    /// The output directory could not be made.
    #[error("creating {path}")]
    CreateDir {
        /// The directory.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A picture could not be written.
    #[error("writing {path}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
}

/// Names the step a plotters call belonged to when it fails.
trait OrFail<T> {
    fn or_fail(self, step: &'static str) -> Result<T, PlotError>;
}

impl<T> OrFail<T> for Result<T, DrawingAreaErrorKind<std::io::Error>> {
    fn or_fail(self, step: &'static str) -> Result<T, PlotError> {
        self.map_err(|source| PlotError::Draw { step, source })
    }
}

type Area<'s> = DrawingArea<SVGBackend<'s>, Shift>;
type Chart<'a, 's> = ChartContext<'a, SVGBackend<'s>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

const FONT: &str = "sans-serif";
const SIGNALS_SIZE: (u32, u32) = (1200, 900);
const QUADRANT_SIZE: (u32, u32) = (1100, 520);
const TITLE_H: u32 = 58;
const SIGNALS_LEGEND_H: u32 = 50;
const QUADRANT_LEGEND_H: u32 = 30;
/// Same left label width everywhere so the panels of a wheel align in time.
const Y_LABEL_AREA: u32 = 70;
const MARGIN_LEFT: u32 = 8;
const MARGIN_RIGHT: u32 = 24;
const BAND_H: u32 = 72;
const MAX_QUADRANT_POINTS: usize = 6000;
const EVENT_LABEL_LEVELS: usize = 4;
const LABEL_SIZE: u32 = 11;
/// Short true intervals are widened to this many pixels to stay visible.
const MIN_SHADE_PX: f64 = 3.0;

const CURRENT_COLOUR: RGBColor = RGBColor(110, 50, 160);
const SPEED_COLOUR: RGBColor = RGBColor(20, 20, 20);
const REF_COLOUR: RGBColor = RGBColor(200, 0, 110);
const GROUND_COLOUR: RGBColor = RGBColor(150, 150, 150);
const TRUTH_COLOUR: RGBColor = RGBColor(240, 200, 90);
const TRUTH_TEXT_COLOUR: RGBColor = RGBColor(150, 110, 0);
const MARKER_COLOUR: RGBColor = RGBColor(0, 110, 120);
const GRID_COLOUR: RGBColor = RGBColor(225, 225, 225);

/// Observer states in drawing order: the common `steady` first so the
/// informative states stay on top.
const STATE_DRAW_ORDER: [WheelState; 5] = [
    WheelState::Steady,
    WheelState::Braking,
    WheelState::Accelerating,
    WheelState::Adherence,
    WheelState::Slipping,
];

fn state_colour(state: WheelState) -> RGBColor {
    match state {
        WheelState::Adherence => RGBColor(44, 160, 44),
        WheelState::Slipping => RGBColor(214, 39, 40),
        WheelState::Accelerating => RGBColor(31, 119, 180),
        WheelState::Braking => RGBColor(255, 127, 14),
        WheelState::Steady => RGBColor(210, 210, 210),
    }
}

fn state_name(state: WheelState) -> &'static str {
    match state {
        WheelState::Adherence => "adherence",
        WheelState::Slipping => "slipping",
        WheelState::Accelerating => "accelerating",
        WheelState::Braking => "braking",
        WheelState::Steady => "steady",
    }
}

fn font(size: u32) -> FontDesc<'static> {
    (FONT, size).into_font()
}

fn text_style(size: u32, colour: RGBColor, pos: Pos) -> TextStyle<'static> {
    font(size).color(&colour).pos(pos)
}

/// Rough width of `text` in pixels; SVG leaves the real layout to the viewer.
fn text_width(text: &str, size: u32) -> i32 {
    (text.chars().count() as f64 * f64::from(size) * 0.5).ceil() as i32
}

/// Current and speed per wheel with the observer state as a band and events as markers.
pub fn time_series_svg(run: &Run) -> Result<String, PlotError> {
    let frame = SignalFrame::of(run)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIGNALS_SIZE).into_drawing_area();
        root.fill(&WHITE).or_fail("filling the background")?;
        let (title, rest) = root.split_vertically(TITLE_H);
        let (body, legend) = rest.split_vertically(SIGNALS_SIZE.1 - TITLE_H - SIGNALS_LEGEND_H);
        draw_title(&title, &run.scenario, "current and speed per wheel")?;
        for (side, half) in Side::BOTH.into_iter().zip(body.split_evenly((2, 1))) {
            draw_wheel_signals(&half, run, side, &frame)?;
        }
        draw_signal_legend(&legend)?;
        root.present().or_fail("finishing the signals SVG")?;
    }
    Ok(svg)
}

/// dI/dt versus dV/dt scatter per wheel, coloured by observer state (paper Fig. 22-25).
pub fn quadrant_svg(run: &Run) -> Result<String, PlotError> {
    if run.trace.is_empty() {
        return Err(PlotError::NoSamples);
    }
    let limits = QuadrantLimits::of(&run.trace.wheels);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, QUADRANT_SIZE).into_drawing_area();
        root.fill(&WHITE).or_fail("filling the background")?;
        let (title, rest) = root.split_vertically(TITLE_H);
        let (body, legend) = rest.split_vertically(QUADRANT_SIZE.1 - TITLE_H - QUADRANT_LEGEND_H);
        draw_title(
            &title,
            &run.scenario,
            "dI/dt against dV/dt by observer state (cf. Fig. 22-25)",
        )?;
        for (side, area) in Side::BOTH.into_iter().zip(body.split_evenly((1, 2))) {
            draw_quadrant(&area, &run.trace.wheels[side.index()], side, &limits)?;
        }
        let entries = state_legend_entries();
        draw_legend_row(&legend, 6, &entries)?;
        draw_quadrant_note(&legend)?;
        root.present().or_fail("finishing the quadrant SVG")?;
    }
    Ok(svg)
}

/// Writes `<dir>/<scenario>-signals.svg` and `<dir>/<scenario>-quadrant.svg`, returns the paths.
pub fn write_plots(run: &Run, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(|source| PlotError::CreateDir {
        path: dir.to_owned(),
        source,
    })?;
    let stem = file_stem(&run.scenario.name);
    let plots = [
        ("signals", time_series_svg(run)?),
        ("quadrant", quadrant_svg(run)?),
    ];
    plots
        .into_iter()
        .map(|(what, svg)| {
            let path = dir.join(format!("{stem}-{what}.svg"));
            match std::fs::write(&path, svg) {
                Ok(()) => Ok(path),
                Err(source) => Err(PlotError::Write { path, source }),
            }
        })
        .collect()
}

/// The scenario name made safe as a file name.
fn file_stem(name: &str) -> String {
    let stem: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if stem.is_empty() {
        "run".to_owned()
    } else {
        stem
    }
}

fn draw_title(area: &Area<'_>, scenario: &Scenario, what: &str) -> Result<(), PlotError> {
    let heading = if scenario.paper.is_empty() {
        format!("{}: {what}", scenario.name)
    } else {
        format!("{} ({}): {what}", scenario.name, scenario.paper)
    };
    let left = Pos::new(HPos::Left, VPos::Top);
    let bold = font(20).style(FontStyle::Bold).color(&BLACK).pos(left);
    area.draw_text(&heading, &bold, (12, 8))
        .or_fail("drawing the title")?;
    let width = area.dim_in_pixel().0 as i32 - 24;
    let description = clip_text(&scenario.description, width, 13);
    let grey = text_style(13, RGBColor(90, 90, 90), left);
    area.draw_text(&description, &grey, (12, 34))
        .or_fail("drawing the description")
}

/// `text` cut with an ellipsis to fit about `width` pixels.
fn clip_text(text: &str, width: i32, size: u32) -> String {
    if text_width(text, size) <= width {
        return text.to_owned();
    }
    let keep = (width as f64 / (f64::from(size) * 0.5)).floor() as usize;
    let mut clipped: String = text.chars().take(keep.saturating_sub(1)).collect();
    clipped.push('…');
    clipped
}

// ---------------------------------------------------------------- signals

/// Axis ranges shared by both wheels so they compare at a glance.
struct SignalFrame {
    t_s: Vec<f64>,
    time: Range<f64>,
    current: Range<f64>,
    speed: Range<f64>,
}

impl SignalFrame {
    fn of(run: &Run) -> Result<Self, PlotError> {
        let trace = &run.trace;
        let (Some(first), Some(last)) = (trace.t_ms.first(), trace.t_ms.last()) else {
            return Err(PlotError::NoSamples);
        };
        let dt_s = f64::from(trace.dt_s.max(1e-4));
        let t_s = trace.t_ms.iter().map(|&t| t as f64 / 1000.0).collect();
        let currents = trace.wheels.iter().flat_map(|w| w.current_a.iter());
        let speeds = trace
            .wheels
            .iter()
            .flat_map(|w| w.speed_mps.iter().chain(&w.ref_mps).chain(&w.ground_mps));
        Ok(Self {
            t_s,
            time: *first as f64 / 1000.0..*last as f64 / 1000.0 + dt_s,
            current: padded_range(currents.copied()),
            speed: padded_range(speeds.copied()),
        })
    }
}

/// Min to max of the finite values with 8 % headroom, never empty.
fn padded_range(values: impl Iterator<Item = f32>) -> Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(f64::from(v)), hi.max(f64::from(v)))
        });
    if !lo.is_finite() {
        return -1.0..1.0;
    }
    let pad = ((hi - lo) * 0.08).max(0.05);
    lo - pad..hi + pad
}

/// One detected start of an event on a wheel.
struct Marker {
    t_s: f64,
    label: &'static str,
}

/// One true interval seen by a wheel.
struct Shade {
    start_s: f64,
    end_s: f64,
    label: &'static str,
}

/// Starts of the detected events of this wheel and of the whole robot.
fn start_markers(run: &Run, side: Side) -> Vec<Marker> {
    run.detected
        .iter()
        .filter(|d| d.wheel.is_none_or(|w| w == side))
        .map(|d| Marker {
            t_s: d.start_ms as f64 / 1000.0,
            label: d.kind.name(),
        })
        .collect()
}

fn truth_shades(run: &Run, side: Side) -> Vec<Shade> {
    run.truth
        .iter()
        .filter(|i| i.wheel.is_none_or(|w| w == side))
        .map(|i| Shade {
            start_s: i.start_ms as f64 / 1000.0,
            end_s: i.end_ms as f64 / 1000.0,
            label: i.kind.name(),
        })
        .collect()
}

fn draw_wheel_signals(
    area: &Area<'_>,
    run: &Run,
    side: Side,
    frame: &SignalFrame,
) -> Result<(), PlotError> {
    let (_, height) = area.dim_in_pixel();
    let (top, rest) = area.split_vertically(height * 42 / 100);
    let (middle, band) = rest.split_vertically(rest.dim_in_pixel().1 - BAND_H);
    let wheel = &run.trace.wheels[side.index()];
    let shades = truth_shades(run, side);
    let markers = start_markers(run, side);

    let caption = format!("{} wheel", side.name());
    let mut current = signal_panel(
        &top,
        frame,
        frame.current.clone(),
        Some(&caption),
        "current (A)",
    )?;
    draw_shades(&mut current, &shades, &frame.current)?;
    draw_markers(&mut current, &markers, &frame.current)?;
    draw_line(
        &mut current,
        &frame.t_s,
        &wheel.current_a,
        CURRENT_COLOUR.stroke_width(2),
    )?;
    label_markers(&mut current, &markers, frame)?;

    let mut speed = signal_panel(&middle, frame, frame.speed.clone(), None, "speed (m/s)")?;
    draw_shades(&mut speed, &shades, &frame.speed)?;
    label_shades(&mut speed, &shades, frame)?;
    draw_markers(&mut speed, &markers, &frame.speed)?;
    draw_line(
        &mut speed,
        &frame.t_s,
        &wheel.ground_mps,
        GROUND_COLOUR.stroke_width(1),
    )?;
    draw_dashed(
        &mut speed,
        &frame.t_s,
        &wheel.ref_mps,
        REF_COLOUR.stroke_width(1),
    )?;
    draw_line(
        &mut speed,
        &frame.t_s,
        &wheel.speed_mps,
        SPEED_COLOUR.stroke_width(2),
    )?;

    draw_state_band(&band, frame, wheel)
}

fn signal_panel<'a, 's>(
    area: &'a Area<'s>,
    frame: &SignalFrame,
    y: Range<f64>,
    caption: Option<&str>,
    y_desc: &str,
) -> Result<Chart<'a, 's>, PlotError> {
    let mut builder = ChartBuilder::on(area);
    builder
        .margin_left(MARGIN_LEFT)
        .margin_right(MARGIN_RIGHT)
        .margin_top(6)
        .y_label_area_size(Y_LABEL_AREA);
    if let Some(caption) = caption {
        builder.caption(caption, font(16).style(FontStyle::Bold));
    }
    let mut chart = builder
        .build_cartesian_2d(frame.time.clone(), y)
        .or_fail("building a signal panel")?;
    chart
        .configure_mesh()
        .x_labels(12)
        .y_labels(5)
        .bold_line_style(GRID_COLOUR)
        .light_line_style(WHITE)
        .y_label_formatter(&|v| format!("{v:.1}"))
        .label_style(font(12))
        .axis_desc_style(font(13))
        .y_desc(y_desc)
        .draw()
        .or_fail("drawing a signal panel's grid")?;
    Ok(chart)
}

/// At most about two points per pixel column: each bucket keeps its minimum
/// and maximum in time order, so spikes survive.
fn decimated(t_s: &[f64], values: &[f32], buckets: usize) -> Vec<(f64, f64)> {
    let n = t_s.len().min(values.len());
    let chunk = n.div_ceil(buckets.max(1)).max(1);
    if chunk <= 2 {
        return (0..n).map(|i| (t_s[i], f64::from(values[i]))).collect();
    }
    let mut points = Vec::with_capacity(2 * buckets + 2);
    for start in (0..n).step_by(chunk) {
        let end = (start + chunk).min(n);
        let (mut lo, mut hi) = (start, start);
        for i in start..end {
            if values[i] < values[lo] {
                lo = i;
            }
            if values[i] > values[hi] {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        points.push((t_s[a], f64::from(values[a])));
        if b != a {
            points.push((t_s[b], f64::from(values[b])));
        }
    }
    points
}

fn line_points(chart: &Chart<'_, '_>, t_s: &[f64], values: &[f32]) -> Vec<(f64, f64)> {
    let columns = chart.plotting_area().dim_in_pixel().0 as usize;
    decimated(t_s, values, columns)
}

fn draw_line(
    chart: &mut Chart<'_, '_>,
    t_s: &[f64],
    values: &[f32],
    style: ShapeStyle,
) -> Result<(), PlotError> {
    let points = line_points(chart, t_s, values);
    chart
        .draw_series(LineSeries::new(points, style))
        .or_fail("drawing a signal line")?;
    Ok(())
}

fn draw_dashed(
    chart: &mut Chart<'_, '_>,
    t_s: &[f64],
    values: &[f32],
    style: ShapeStyle,
) -> Result<(), PlotError> {
    let points = line_points(chart, t_s, values);
    chart
        .draw_series(DashedLineSeries::new(points, 7, 5, style))
        .or_fail("drawing a dashed line")?;
    Ok(())
}

fn draw_shades(
    chart: &mut Chart<'_, '_>,
    shades: &[Shade],
    y: &Range<f64>,
) -> Result<(), PlotError> {
    let fill = TRUTH_COLOUR.mix(0.4).filled();
    let width_px = f64::from(chart.plotting_area().dim_in_pixel().0.max(1));
    let x = chart.x_range();
    let min_s = MIN_SHADE_PX * (x.end - x.start) / width_px;
    chart
        .draw_series(shades.iter().map(|s| {
            let end_s = s.end_s.max(s.start_s + min_s);
            Rectangle::new([(s.start_s, y.start), (end_s, y.end)], fill)
        }))
        .or_fail("shading the true intervals")?;
    Ok(())
}

fn draw_markers(
    chart: &mut Chart<'_, '_>,
    markers: &[Marker],
    y: &Range<f64>,
) -> Result<(), PlotError> {
    let style = MARKER_COLOUR.stroke_width(1);
    chart
        .draw_series(
            markers
                .iter()
                .map(|m| PathElement::new(vec![(m.t_s, y.start), (m.t_s, y.end)], style)),
        )
        .or_fail("drawing the event markers")?;
    Ok(())
}

/// Label rows for labels at pixel columns `x` of pixel widths `widths`, in
/// time order: each takes the first row whose previous label has ended.
fn stagger(x: &[i32], widths: &[i32], rows: usize) -> Vec<usize> {
    let mut row_end = vec![i32::MIN; rows.max(1)];
    x.iter()
        .zip(widths)
        .map(|(&x, &w)| {
            let row = row_end.iter().position(|&end| end < x).unwrap_or_else(|| {
                let min = row_end.iter().copied().min().unwrap_or(i32::MIN);
                row_end.iter().position(|&end| end == min).unwrap_or(0)
            });
            row_end[row] = x + w + 6;
            row
        })
        .collect()
}

/// Where a label goes: its row, and whether it sits left of its time
/// because it would run past the right edge.
#[derive(Clone, Copy)]
struct LabelPlace {
    row: usize,
    flipped: bool,
}

impl LabelPlace {
    /// Pixel offset from the anchor and the text anchor, `dy` already per row.
    fn offset(self, dy: i32, step: i32) -> ((i32, i32), HPos) {
        let y = dy + step * self.row as i32;
        if self.flipped {
            ((-3, y), HPos::Right)
        } else {
            ((3, y), HPos::Left)
        }
    }
}

/// Places labels of font size `size` starting at times `t_s` on `chart`.
fn place_labels(
    chart: &Chart<'_, '_>,
    frame: &SignalFrame,
    t_s: &[f64],
    labels: &[&str],
) -> Vec<LabelPlace> {
    let width = chart.plotting_area().dim_in_pixel().0 as i32;
    let span = (frame.time.end - frame.time.start).max(1e-9);
    let widths: Vec<i32> = labels
        .iter()
        .map(|l| text_width(l, LABEL_SIZE) + 3)
        .collect();
    let placed: Vec<(i32, bool)> = t_s
        .iter()
        .zip(&widths)
        .map(|(t, w)| {
            let x = ((t - frame.time.start) / span * f64::from(width)) as i32;
            if x + w > width {
                (x - w, true)
            } else {
                (x, false)
            }
        })
        .collect();
    let starts: Vec<i32> = placed.iter().map(|p| p.0).collect();
    stagger(&starts, &widths, EVENT_LABEL_LEVELS)
        .into_iter()
        .zip(placed)
        .map(|(row, (_, flipped))| LabelPlace { row, flipped })
        .collect()
}

/// A light box behind a text of font `size` drawn at pixel `offset` with
/// anchor `hpos`/`vpos`, so the text stays legible over lines and points.
fn backing(
    text: &str,
    size: u32,
    offset: (i32, i32),
    hpos: HPos,
    vpos: VPos,
) -> Rectangle<(i32, i32)> {
    const PAD: i32 = 2;
    let (w, h) = (text_width(text, size), size as i32 + 1);
    let x0 = match hpos {
        HPos::Left => offset.0,
        HPos::Center => offset.0 - w / 2,
        HPos::Right => offset.0 - w,
    };
    let y0 = match vpos {
        VPos::Top => offset.1,
        VPos::Center => offset.1 - h / 2,
        VPos::Bottom => offset.1 - h,
    };
    Rectangle::new(
        [(x0 - PAD, y0 - PAD), (x0 + w + PAD, y0 + h + PAD)],
        WHITE.mix(0.8).filled(),
    )
}

fn label_markers(
    chart: &mut Chart<'_, '_>,
    markers: &[Marker],
    frame: &SignalFrame,
) -> Result<(), PlotError> {
    let t_s: Vec<f64> = markers.iter().map(|m| m.t_s).collect();
    let labels: Vec<&str> = markers.iter().map(|m| m.label).collect();
    let places = place_labels(chart, frame, &t_s, &labels);
    let top = frame.current.end;
    chart
        .draw_series(markers.iter().zip(places).map(|(m, place)| {
            let (offset, hpos) = place.offset(2, LABEL_SIZE as i32 + 2);
            let style = text_style(LABEL_SIZE, MARKER_COLOUR, Pos::new(hpos, VPos::Top));
            EmptyElement::at((m.t_s, top))
                + backing(m.label, LABEL_SIZE, offset, hpos, VPos::Top)
                + Text::new(m.label, offset, style)
        }))
        .or_fail("labelling the event markers")?;
    Ok(())
}

fn label_shades(
    chart: &mut Chart<'_, '_>,
    shades: &[Shade],
    frame: &SignalFrame,
) -> Result<(), PlotError> {
    let t_s: Vec<f64> = shades.iter().map(|s| s.start_s).collect();
    let labels: Vec<&str> = shades.iter().map(|s| s.label).collect();
    let places = place_labels(chart, frame, &t_s, &labels);
    let bottom = frame.speed.start;
    chart
        .draw_series(shades.iter().zip(places).map(|(s, place)| {
            let (offset, hpos) = place.offset(-3, -(LABEL_SIZE as i32 + 2));
            let style = font(LABEL_SIZE)
                .style(FontStyle::Italic)
                .color(&TRUTH_TEXT_COLOUR)
                .pos(Pos::new(hpos, VPos::Bottom));
            EmptyElement::at((s.start_s, bottom))
                + backing(s.label, LABEL_SIZE, offset, hpos, VPos::Bottom)
                + Text::new(s.label, offset, style)
        }))
        .or_fail("labelling the true intervals")?;
    Ok(())
}

/// A run of equal observer states, start and end in seconds.
struct StateRun {
    state: WheelState,
    start_s: f64,
    end_s: f64,
}

/// Consecutive equal states merged into one run each.
fn state_runs(states: &[WheelState], t_s: &[f64], end_s: f64) -> Vec<StateRun> {
    let mut runs: Vec<StateRun> = Vec::new();
    for (&state, &t) in states.iter().zip(t_s) {
        match runs.last_mut() {
            Some(last) if last.state == state => {}
            Some(last) => {
                last.end_s = t;
                runs.push(StateRun {
                    state,
                    start_s: t,
                    end_s,
                });
            }
            None => runs.push(StateRun {
                state,
                start_s: t,
                end_s,
            }),
        }
    }
    runs
}

fn draw_state_band(
    area: &Area<'_>,
    frame: &SignalFrame,
    wheel: &WheelTrace,
) -> Result<(), PlotError> {
    let mut chart = ChartBuilder::on(area)
        .margin_left(MARGIN_LEFT)
        .margin_right(MARGIN_RIGHT)
        .margin_top(2)
        .margin_bottom(2)
        .y_label_area_size(Y_LABEL_AREA)
        .x_label_area_size(38)
        .build_cartesian_2d(frame.time.clone(), 0.0..1.0)
        .or_fail("building the state band")?;
    chart
        .configure_mesh()
        .disable_mesh()
        .y_labels(0)
        .x_labels(12)
        .x_label_formatter(&|v| format!("{v:.1}"))
        .label_style(font(12))
        .axis_desc_style(font(13))
        .x_desc("time (s)")
        .draw()
        .or_fail("drawing the state band's axis")?;
    let runs = state_runs(&wheel.state, &frame.t_s, frame.time.end);
    chart
        .draw_series(runs.iter().map(|r| {
            Rectangle::new(
                [(r.start_s, 0.0), (r.end_s, 1.0)],
                state_colour(r.state).filled(),
            )
        }))
        .or_fail("drawing the state band")?;
    let label = text_style(12, BLACK, Pos::new(HPos::Right, VPos::Center));
    let band_h = area.dim_in_pixel().1 as i32 - 2 - 2 - 38;
    area.draw_text(
        "observer",
        &label,
        ((MARGIN_LEFT + Y_LABEL_AREA) as i32 - 6, 2 + band_h / 2),
    )
    .or_fail("labelling the state band")
}

// ---------------------------------------------------------------- legends

/// What a legend entry shows before its text.
#[derive(Clone, Copy)]
enum Swatch {
    Line(RGBColor, u32),
    Dashed(RGBColor),
    Shade(RGBColor),
    Block(RGBColor),
    Marker(RGBColor),
}

const SWATCH_W: i32 = 24;

fn draw_swatch(area: &Area<'_>, swatch: Swatch, x: i32, y: i32) -> Result<(), PlotError> {
    let result = match swatch {
        Swatch::Line(c, w) => area.draw(&PathElement::new(
            vec![(x, y), (x + SWATCH_W, y)],
            c.stroke_width(w),
        )),
        Swatch::Dashed(c) => {
            let style = c.stroke_width(1);
            area.draw(&PathElement::new(vec![(x, y), (x + 9, y)], style))
                .and_then(|()| {
                    area.draw(&PathElement::new(
                        vec![(x + 14, y), (x + SWATCH_W, y)],
                        style,
                    ))
                })
        }
        Swatch::Shade(c) => area.draw(&Rectangle::new(
            [(x, y - 7), (x + SWATCH_W, y + 7)],
            c.mix(0.35).filled(),
        )),
        Swatch::Block(c) => area.draw(&Rectangle::new(
            [(x, y - 6), (x + SWATCH_W, y + 6)],
            c.filled(),
        )),
        Swatch::Marker(c) => area.draw(&PathElement::new(
            vec![(x + SWATCH_W / 2, y - 8), (x + SWATCH_W / 2, y + 8)],
            c.stroke_width(1),
        )),
    };
    result.or_fail("drawing a legend swatch")
}

/// One row of legend entries from the left edge of the panels, at pixel row `y`.
fn draw_legend_row(area: &Area<'_>, y: i32, entries: &[(Swatch, String)]) -> Result<(), PlotError> {
    let style = text_style(13, BLACK, Pos::new(HPos::Left, VPos::Center));
    let mut x = (MARGIN_LEFT + Y_LABEL_AREA) as i32;
    for (swatch, label) in entries {
        draw_swatch(area, *swatch, x, y + 8)?;
        area.draw_text(label, &style, (x + SWATCH_W + 6, y + 8))
            .or_fail("drawing a legend label")?;
        x += SWATCH_W + 6 + text_width(label, 13) + 16;
    }
    Ok(())
}

fn state_legend_entries() -> Vec<(Swatch, String)> {
    WheelState::ALL
        .into_iter()
        .map(|s| (Swatch::Block(state_colour(s)), state_name(s).to_owned()))
        .collect()
}

fn draw_signal_legend(area: &Area<'_>) -> Result<(), PlotError> {
    let signals = [
        (Swatch::Line(CURRENT_COLOUR, 2), "filtered current"),
        (Swatch::Line(SPEED_COLOUR, 2), "filtered wheel speed"),
        (Swatch::Dashed(REF_COLOUR), "commanded reference"),
        (Swatch::Line(GROUND_COLOUR, 1), "true ground speed"),
        (
            Swatch::Shade(TRUTH_COLOUR),
            "true interval, kind in italics",
        ),
        (Swatch::Marker(MARKER_COLOUR), "detected event start"),
    ];
    let signals: Vec<(Swatch, String)> = signals
        .into_iter()
        .map(|(s, l)| (s, l.to_owned()))
        .collect();
    draw_legend_row(area, 2, &signals)?;
    let mut states = state_legend_entries();
    for (_, label) in &mut states {
        label.insert_str(0, "observer ");
    }
    draw_legend_row(area, 24, &states)
}

// ---------------------------------------------------------------- quadrant

/// Symmetric axis limits from robust percentiles, shared by both wheels.
struct QuadrantLimits {
    dv: f64,
    di: f64,
}

impl QuadrantLimits {
    fn of(wheels: &[WheelTrace; 2]) -> Self {
        let dv: Vec<f32> = wheels
            .iter()
            .flat_map(|w| w.dv_mps2.iter().copied())
            .collect();
        let di: Vec<f32> = wheels
            .iter()
            .flat_map(|w| w.di_a_per_s.iter().copied())
            .collect();
        Self {
            dv: symmetric_limit(dv),
            di: symmetric_limit(di),
        }
    }
}

/// The larger magnitude of the 1st and 99th percentile, with headroom, so
/// a few spikes do not squash the cloud.
fn symmetric_limit(mut values: Vec<f32>) -> f64 {
    values.retain(|v| v.is_finite());
    if values.is_empty() {
        return 1.0;
    }
    values.sort_by(f32::total_cmp);
    let at = |p: f64| f64::from(values[((values.len() - 1) as f64 * p).round() as usize]);
    let limit = at(0.01).abs().max(at(0.99).abs()) * 1.15;
    if limit > 1e-6 { limit } else { 1.0 }
}

fn tick_label(v: f64, limit: f64) -> String {
    if limit >= 20.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.1}")
    }
}

fn draw_quadrant(
    area: &Area<'_>,
    wheel: &WheelTrace,
    side: Side,
    limits: &QuadrantLimits,
) -> Result<(), PlotError> {
    let (dv, di) = (limits.dv, limits.di);
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{} wheel", side.name()),
            font(16).style(FontStyle::Bold),
        )
        .margin(10)
        .margin_right(20)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(-dv..dv, -di..di)
        .or_fail("building a quadrant chart")?;
    chart
        .configure_mesh()
        .bold_line_style(GRID_COLOUR)
        .light_line_style(WHITE)
        .x_labels(9)
        .y_labels(9)
        .x_label_formatter(&|v| tick_label(*v, dv))
        .y_label_formatter(&|v| tick_label(*v, di))
        .label_style(font(12))
        .axis_desc_style(font(13))
        .x_desc("dV/dt (m/s²)")
        .y_desc("dI/dt (A/s)")
        .draw()
        .or_fail("drawing a quadrant grid")?;
    draw_quadrant_points(&mut chart, wheel, limits)?;
    let axes = BLACK.stroke_width(1);
    chart
        .draw_series([
            PathElement::new(vec![(-dv, 0.0), (dv, 0.0)], axes),
            PathElement::new(vec![(0.0, -di), (0.0, di)], axes),
        ])
        .or_fail("drawing the zero axes")?;
    label_quadrants(&mut chart, limits)
}

/// Every k-th sample inside the limits, grouped by state.
fn quadrant_points(wheel: &WheelTrace, limits: &QuadrantLimits) -> [Vec<(f64, f64)>; 5] {
    let n = wheel
        .dv_mps2
        .len()
        .min(wheel.di_a_per_s.len())
        .min(wheel.state.len());
    let step = n.div_ceil(MAX_QUADRANT_POINTS).max(1);
    let mut groups: [Vec<(f64, f64)>; 5] = Default::default();
    for i in (0..n).step_by(step) {
        let (x, y) = (f64::from(wheel.dv_mps2[i]), f64::from(wheel.di_a_per_s[i]));
        if x.abs() <= limits.dv && y.abs() <= limits.di {
            groups[usize::from(wheel.state[i].code())].push((x, y));
        }
    }
    groups
}

fn draw_quadrant_points(
    chart: &mut Chart<'_, '_>,
    wheel: &WheelTrace,
    limits: &QuadrantLimits,
) -> Result<(), PlotError> {
    let groups = quadrant_points(wheel, limits);
    for state in STATE_DRAW_ORDER {
        let style = state_colour(state).mix(0.75).filled();
        let points = &groups[usize::from(state.code())];
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 1, style)))
            .or_fail("drawing the quadrant points")?;
    }
    Ok(())
}

/// The observer classifies in the direction of motion, so driving backwards
/// mirrors a state into the opposite quadrant; say so beside the legend.
fn draw_quadrant_note(area: &Area<'_>) -> Result<(), PlotError> {
    let style = text_style(
        12,
        RGBColor(90, 90, 90),
        Pos::new(HPos::Right, VPos::Center),
    );
    let x = area.dim_in_pixel().0 as i32 - 12;
    area.draw_text(
        "states use dI, dV in the direction of motion; reversing mirrors them",
        &style,
        (x, 14),
    )
    .or_fail("drawing the quadrant note")
}

/// Algorithm 1's reading of each quadrant and the signs of its corner (dV, dI).
const QUADRANTS: [(WheelState, &str, f64, f64); 4] = [
    (WheelState::Slipping, "slipping (dI<0, dV>0)", 1.0, -1.0),
    (WheelState::Adherence, "adherence (dI>0, dV<0)", -1.0, 1.0),
    (
        WheelState::Accelerating,
        "accelerating (dI>0, dV>0)",
        1.0,
        1.0,
    ),
    (WheelState::Braking, "braking (dI<0, dV<0)", -1.0, -1.0),
];

fn label_quadrants(chart: &mut Chart<'_, '_>, limits: &QuadrantLimits) -> Result<(), PlotError> {
    const SIZE: u32 = 13;
    const INSET: i32 = 9;
    let boxed = QUADRANTS.iter().map(|&(state, label, sx, sy)| {
        let (tx, hpos) = if sx > 0.0 {
            (-INSET, HPos::Right)
        } else {
            (INSET, HPos::Left)
        };
        let (ty, vpos) = if sy > 0.0 {
            (INSET, VPos::Top)
        } else {
            (-INSET, VPos::Bottom)
        };
        let style = font(SIZE)
            .style(FontStyle::Bold)
            .color(&state_colour(state))
            .pos(Pos::new(hpos, vpos));
        EmptyElement::at((sx * limits.dv, sy * limits.di))
            + backing(label, SIZE, (tx, ty), hpos, vpos)
            + Text::new(label, (tx, ty), style)
    });
    chart
        .draw_series(boxed)
        .or_fail("labelling the quadrants")?;
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use datcos_sim::closed_loop::run_scenario;
    use datcos_sim::scenario::builtin;

    fn braking_run() -> Run {
        let s = builtin("braking").unwrap();
        run_scenario(&s, &s.thresholds().unwrap(), 1).unwrap()
    }

    #[test]
    fn signals_and_quadrant_render() {
        let run = braking_run();
        let signals = time_series_svg(&run).unwrap();
        assert!(signals.starts_with("<svg"));
        assert!(signals.contains("braking"));
        let quadrant = quadrant_svg(&run).unwrap();
        assert!(quadrant.starts_with("<svg"));
        assert!(quadrant.contains("braking"));
        let has_slipping_text = quadrant
            .split("<text")
            .skip(1)
            .any(|t| t.split("</text>").next().unwrap().contains("slipping"));
        assert!(has_slipping_text);
    }

    #[test]
    fn write_plots_writes_two_files() {
        let run = braking_run();
        let tmp = datcos_testkit::temp_dir("plot-test");
        // Not there yet: the plots make their directory.
        let dir = tmp.path().join("plots");
        let paths = write_plots(&run, &dir).unwrap();
        assert_eq!(paths.len(), 2);
        for path in &paths {
            assert!(std::fs::metadata(path).unwrap().len() > 0);
        }
    }

    #[test]
    fn equal_states_merge_into_runs() {
        use WheelState::{Slipping, Steady};
        let runs = state_runs(
            &[Steady, Steady, Slipping, Slipping, Steady],
            &[0.0, 0.1, 0.2, 0.3, 0.4],
            0.5,
        );
        let spans: Vec<_> = runs.iter().map(|r| (r.state, r.start_s, r.end_s)).collect();
        assert_eq!(
            spans,
            [(Steady, 0.0, 0.2), (Slipping, 0.2, 0.4), (Steady, 0.4, 0.5)]
        );
    }

    #[test]
    fn overlapping_labels_take_new_rows() {
        assert_eq!(
            stagger(&[0, 10, 200, 205], &[50, 50, 50, 50], 3),
            [0, 1, 0, 1]
        );
    }

    #[test]
    fn empty_run_is_an_error() {
        let mut run = braking_run();
        run.trace = datcos_sim::closed_loop::Trace::default();
        assert!(
            time_series_svg(&run)
                .unwrap_err()
                .to_string()
                .contains("no samples")
        );
        assert!(quadrant_svg(&run).is_err());
    }
}
