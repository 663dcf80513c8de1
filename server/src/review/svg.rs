//! The report's plots as inline SVG (plotters): lines over time, counts
//! per bin as stacked bars, a snapshot's current and speed around its
//! event, the dI/dt-dV/dt plane.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// Plot size, px.
const SIZE: (u32, u32) = (760, 300);
const PALETTE: [RGBColor; 8] = [
    RGBColor(198, 40, 40),
    RGBColor(21, 101, 192),
    RGBColor(46, 125, 50),
    RGBColor(180, 83, 9),
    RGBColor(106, 27, 154),
    RGBColor(0, 131, 143),
    RGBColor(93, 64, 55),
    RGBColor(97, 97, 97),
];

/// One named series of (x, y) points.
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Points.
    pub points: Vec<(f64, f64)>,
}

fn range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    (lo - pad)..(hi + pad)
}

type Plot<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The grid and the axes' names.
fn mesh(chart: &mut Plot<'_, '_>, x_label: &str, y_label: &str) -> Result<(), String> {
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| e.to_string())
}

/// A series' square in the legend.
fn swatch(colour: RGBColor) -> impl Fn((i32, i32)) -> Rectangle<(i32, i32)> {
    move |(x, y)| Rectangle::new([(x, y - 4), (x + 12, y + 4)], colour.filled())
}

/// The legend of the series drawn, boxed over the plot.
fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())
}

fn draw(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    points_only: bool,
) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let xs = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
        let ys = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(xs, ys)
            .map_err(|e| e.to_string())?;
        mesh(&mut chart, x_label, y_label)?;
        for (i, s) in series.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let drawn = if points_only {
                chart.draw_series(s.points.iter().map(|p| Circle::new(*p, 2, colour.filled())))
            } else {
                chart.draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    colour.stroke_width(2),
                ))
            }
            .map_err(|e| e.to_string())?;
            drawn.label(s.name.clone()).legend(swatch(colour));
        }
        legend(&mut chart)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

/// Lines over a shared x axis.
pub fn lines(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> String {
    draw(title, x_label, y_label, series, false)
        .unwrap_or_else(|e| format!("<p>plot failed: {e}</p>"))
}

/// Points, one colour per series.
pub fn scatter(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> String {
    draw(title, x_label, y_label, series, true)
        .unwrap_or_else(|e| format!("<p>plot failed: {e}</p>"))
}

/// Counts per bin as stacked bars: `series[k].points[i].1` is series `k`'s
/// count in bin `i`, which spans `[i, i + 1) * bin_width` on the x axis.
pub fn stacked_bars(x_label: &str, y_label: &str, bin_width: f64, series: &[Series]) -> String {
    draw_bars(x_label, y_label, bin_width, series)
        .unwrap_or_else(|e| format!("<p>plot failed: {e}</p>"))
}

fn draw_bars(
    x_label: &str,
    y_label: &str,
    bin_width: f64,
    series: &[Series],
) -> Result<String, String> {
    let bins = series.iter().map(|s| s.points.len()).max().unwrap_or(0);
    let totals: Vec<f64> = (0..bins)
        .map(|i| {
            series
                .iter()
                .filter_map(|s| s.points.get(i))
                .map(|p| p.1)
                .sum()
        })
        .collect();
    let top = totals.iter().copied().fold(1.0, f64::max) * 1.1;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..(bins.max(1) as f64 * bin_width), 0.0..top)
            .map_err(|e| e.to_string())?;
        mesh(&mut chart, x_label, y_label)?;
        let mut base = vec![0.0; bins];
        for (k, s) in series.iter().enumerate() {
            let colour = PALETTE[k % PALETTE.len()];
            let bars: Vec<Rectangle<(f64, f64)>> = s
                .points
                .iter()
                .enumerate()
                .filter(|(_, p)| p.1 > 0.0)
                .map(|(i, p)| {
                    let x0 = i as f64 * bin_width;
                    let bar = Rectangle::new(
                        [
                            (x0 + bin_width * 0.08, base[i]),
                            (x0 + bin_width * 0.92, base[i] + p.1),
                        ],
                        colour.filled(),
                    );
                    base[i] += p.1;
                    bar
                })
                .collect();
            chart
                .draw_series(bars)
                .map_err(|e| e.to_string())?
                .label(s.name.clone())
                .legend(swatch(colour));
        }
        legend(&mut chart)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}
