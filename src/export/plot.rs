//! Line plots as PNG (plotters, bitmap backend, the DejaVu Sans font embedded so no system
//! font is needed) and as SVG for inlining in HTML (the same drawing; the text is laid out with
//! the embedded font's metrics and shown in the reader's sans-serif). Used for the sawtooth
//! covariance plots, spectra and reports.
//! Must not: decide what is plotted; callers pass finished series.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

/// One line of a plot.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// A plot: title, axis labels, lines; optionally a log-scaled y axis.
#[derive(Debug, Clone)]
pub struct LinePlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub log_y: bool,
}

/// One plot of a report: its file name beside the report, its caption, the plot.
#[derive(Debug, Clone)]
pub struct Figure {
    pub file: &'static str,
    pub caption: String,
    pub plot: LinePlot,
}

/// Plot output failed.
#[derive(Debug, thiserror::Error)]
#[error("cannot write plot {file}: {message}")]
pub struct PlotError {
    pub file: String,
    pub message: String,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
];

fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

/// A tick label: decimal between 0.001 and 99 999 (at most 4 significant digits, no trailing
/// zeros), else scientific in the `1e-5` / `2.5e6` style. Plotters' own label of a log axis
/// prints every digit of the float (`0.00000000004`), which is why the report passes this one.
pub fn tick_label(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v == 0.0 { "0".into() } else { format!("{v}") };
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        let t = format!("{v:.decimals$}");
        let t = if t.contains('.') { t.trim_end_matches('0').trim_end_matches('.').to_string() } else { t };
        if t == "-0" {
            "0".into()
        } else {
            t
        }
    } else {
        let t = format!("{v:.1e}");
        let (m, e) = t.split_once('e').unwrap_or((&t, "0"));
        let m = m.trim_end_matches('0').trim_end_matches('.');
        format!("{m}e{e}")
    }
}

/// The axes' ranges of a plot: the finite points (positive ones on a log axis), padded.
fn ranges(plot: &LinePlot) -> (f64, f64, f64, f64) {
    let pts = plot
        .series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|(x, y)| x.is_finite() && y.is_finite() && (!plot.log_y || *y > 0.0));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, if plot.log_y { 1e-3 } else { 0.0 }, 1.0);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if plot.log_y {
        // Down to a power of ten: plotters labels a log axis from the first decade in range on,
        // so a range inside one decade would otherwise get a single label.
        y0 = 10f64.powf((y0 / 1.5).log10().floor());
        y1 *= 1.5;
    } else {
        let pad = ((y1 - y0) * 0.05).max(1e-300);
        y0 = if y0 >= 0.0 && y0 - pad < 0.0 { 0.0 } else { y0 - pad };
        y1 += pad;
    }
    (x0, x1, y0, y1)
}

/// Draws `plot` on any plotters backend (the PNG and the SVG are the same drawing).
fn draw<DB: DrawingBackend>(root: DrawingArea<DB, plotters::coord::Shift>, plot: &LinePlot) -> Result<(), String> {
    let (x0, x1, y0, y1) = ranges(plot);
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let ticks = |v: &f64| tick_label(*v);
    macro_rules! draw {
        ($chart:expr) => {{
            let mut chart = $chart.map_err(e)?;
            chart
                .configure_mesh()
                .x_desc(plot.x_label.as_str())
                .y_desc(plot.y_label.as_str())
                .x_label_formatter(&ticks)
                .y_label_formatter(&ticks)
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(e)?;
            for (i, s) in plot.series.iter().enumerate() {
                let color = COLORS[i % COLORS.len()];
                let points: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite() && (!plot.log_y || *y > 0.0))
                    .collect();
                chart
                    .draw_series(LineSeries::new(points, color.stroke_width(2)))
                    .map_err(e)?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()
                .map_err(e)?;
        }};
    }
    let mut builder = ChartBuilder::on(&root);
    builder.caption(plot.title.as_str(), ("sans-serif", 20)).margin(12).x_label_area_size(45).y_label_area_size(80);
    if plot.log_y {
        draw!(builder.build_cartesian_2d(x0..x1, (y0..y1).log_scale()));
    } else {
        draw!(builder.build_cartesian_2d(x0..x1, y0..y1));
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Writes `plot` as a PNG of `width`×`height` pixels, atomically.
pub fn write_png(path: &Path, plot: &LinePlot, width: u32, height: u32) -> Result<(), PlotError> {
    fonts();
    let err = |m: String| PlotError { file: path.display().to_string(), message: m };
    crate::export::atomic::with_temp(path, |tmp| -> Result<(), PlotError> {
        draw(BitMapBackend::new(tmp, (width, height)).into_drawing_area(), plot).map_err(err)
    })
    .map_err(|e: PlotError| e)
}

/// `plot` as an SVG document of `width`×`height` user units, each series thinned to at most
/// `max_points` (a line of the page needs no more than its pixels), for inlining in HTML.
pub fn svg(plot: &LinePlot, width: u32, height: u32, max_points: usize) -> Result<String, PlotError> {
    fonts();
    let mut thinned = plot.clone();
    for s in &mut thinned.series {
        if s.points.len() > max_points {
            let k = s.points.len().div_ceil(max_points.max(1));
            s.points = s.points.iter().copied().step_by(k).collect();
        }
    }
    let mut out = String::new();
    draw(SVGBackend::with_string(&mut out, (width, height)).into_drawing_area(), &thinned)
        .map_err(|message| PlotError { file: plot.title.clone(), message })?;
    Ok(out)
}

impl From<std::io::Error> for PlotError {
    fn from(e: std::io::Error) -> Self {
        PlotError { file: String::new(), message: e.to_string() }
    }
}

#[cfg(test)]
mod tests {
    use super::tick_label;

    #[test]
    fn tick_labels_are_short_on_every_decade() {
        let cases = [
            (4e-11, "4e-11"),
            (1e-3, "0.001"),
            (2.5e-4, "2.5e-4"),
            (0.05, "0.05"),
            (0.1234567, "0.1235"),
            (1.0, "1"),
            (21.84, "21.84"),
            (1500.0, "1500"),
            (2.0e6, "2e6"),
            (-0.5, "-0.5"),
            (0.0, "0"),
        ];
        for (v, want) in cases {
            assert_eq!(tick_label(v), want, "{v}");
        }
    }
}
