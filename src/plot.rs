//! Line plots as PNG files (plotters' bitmap backend), for parameter sweeps. Text is drawn with
//! DejaVu Sans, embedded in the binary (`assets/DejaVuSans.ttf`, license in
//! `assets/DejaVuSans-LICENSE.txt`), so plots need no system fonts.

use std::path::Path;

use anyhow::{anyhow, Result};
use plotters::prelude::*;
use plotters::style::FontStyle;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Register the embedded font as plotters' `sans-serif` family (once per process).
fn register_font() -> Result<()> {
    static DONE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *DONE.get_or_init(|| plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(anyhow!("the embedded plot font cannot be read"))
    }
}

/// One line of a plot: its legend label (empty: no legend entry) and its (x, y) points.
#[derive(Clone, Debug, Default)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Half-heights of vertical error bars, one per point (empty: none), in y units.
    pub errors: Vec<f64>,
}

/// A line plot with markers.
#[derive(Clone, Debug, Default)]
pub struct LinePlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// A logarithmic x axis (the x values must be positive).
    pub x_log: bool,
}

/// Image size [px].
pub const SIZE: (u32, u32) = (900, 600);

/// Axis range of `values` with a margin; a single value gets a range around it.
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(hi.abs()) || span == 0.0 {
        let d = if lo == 0.0 { 1.0 } else { 0.05 * lo.abs() };
        return (lo - d, hi + d);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

impl LinePlot {
    /// Draw into a PNG file at `path` (its name must end with `.png`).
    pub fn write_png(&self, path: &Path) -> Result<()> {
        register_font()?;
        let e = |err: &dyn std::fmt::Display| anyhow!("cannot draw {}: {err}", path.display());
        // A log axis is drawn as log10 x on a linear axis with the ticks labelled by x.
        let fx = |x: f64| if self.x_log { x.log10() } else { x };
        let pts = || self.series.iter().flat_map(|s| s.points.iter().map(|p| (fx(p.0), p.1)));
        let (x0, x1) = range(pts().map(|p| p.0));
        let err = |s: &Series, k: usize| s.errors.get(k).copied().filter(|e| e.is_finite()).unwrap_or(0.0);
        let (y0, y1) = range(
            self.series
                .iter()
                .flat_map(|s| s.points.iter().enumerate().flat_map(move |(k, p)| [p.1 - err(s, k), p.1 + err(s, k)])),
        );
        let root = BitMapBackend::new(path, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(84)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|x| e(&x))?;
        let x_log = self.x_log;
        draw_mesh(
            &mut chart,
            &self.x_label,
            &self.y_label,
            &|v| if x_log { fmt_log_tick(*v) } else { fmt_tick(*v) },
            &|v| fmt_tick(*v),
        )
        .map_err(|x| e(&x))?;
        for (k, s) in self.series.iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            let mut pts: Vec<(f64, f64)> = s.points.iter().map(|p| (fx(p.0), p.1)).collect();
            pts.retain(|p| p.0.is_finite() && p.1.is_finite());
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let line = chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2))).map_err(|x| e(&x))?;
            if !s.label.is_empty() {
                line.label(s.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            }
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled()))).map_err(|x| e(&x))?;
            let bars: Vec<(f64, f64, f64)> = s
                .points
                .iter()
                .enumerate()
                .filter(|&(k, p)| err(s, k) > 0.0 && p.0.is_finite() && p.1.is_finite())
                .map(|(k, p)| (fx(p.0), p.1 - err(s, k), p.1 + err(s, k)))
                .collect();
            chart
                .draw_series(
                    bars.iter().map(|&(x, lo, hi)| {
                        ErrorBar::new_vertical(x, lo, 0.5 * (lo + hi), hi, color.stroke_width(2), 10)
                    }),
                )
                .map_err(|x| e(&x))?;
        }
        if self.series.iter().any(|s| !s.label.is_empty()) {
            draw_legend(&mut chart).map_err(|x| e(&x))?;
        }
        root.present().map_err(|x| e(&x))?;
        Ok(())
    }
}

/// A parity plot: predicted against reference values, the line y = x and ±`band` (relative)
/// lines, one marker series per model.
#[derive(Clone, Debug, Default)]
pub struct ParityPlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Relative band drawn around y = x (0.2: ±20 %).
    pub band: f64,
    pub series: Vec<Series>,
}

impl ParityPlot {
    /// Draw into a PNG file at `path`.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        register_font()?;
        let e = |err: &dyn std::fmt::Display| anyhow!("cannot draw {}: {err}", path.display());
        let all: Vec<f64> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().flat_map(|p| [p.0, p.1]))
            .filter(|v| v.is_finite())
            .collect();
        let hi = all.iter().copied().fold(0.0, f64::max) * 1.1;
        let hi = if hi > 0.0 { hi } else { 1.0 };
        let root = BitMapBackend::new(path, (800, 800)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(0.0..hi, 0.0..hi)
            .map_err(|x| e(&x))?;
        draw_mesh(&mut chart, &self.x_label, &self.y_label, &|v| fmt_tick(*v), &|v| fmt_tick(*v)).map_err(|x| e(&x))?;
        let grey = RGBColor(120, 120, 120);
        chart.draw_series(LineSeries::new(vec![(0.0, 0.0), (hi, hi)], grey.stroke_width(2))).map_err(|x| e(&x))?;
        for f in [1.0 + self.band, 1.0 - self.band] {
            // Up to the frame: y = f x leaves it at the top when f > 1.
            let end = if f > 1.0 { (hi / f, hi) } else { (hi, hi * f) };
            let line = chart
                .draw_series(LineSeries::new(vec![(0.0, 0.0), end], grey.mix(0.6).stroke_width(1)))
                .map_err(|x| e(&x))?;
            if f > 1.0 {
                line.label(format!("±{:.0} %", 100.0 * self.band))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey.mix(0.6).stroke_width(1)));
            }
        }
        for (k, s) in self.series.iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            let pts: Vec<(f64, f64)> =
                s.points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
            if k % 2 == 0 {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 6, color.filled())))
                    .map_err(|x| e(&x))?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| Circle::new((x + 10, y), 5, color.filled()));
            } else {
                chart
                    .draw_series(pts.iter().map(|&p| TriangleMarker::new(p, 7, color.filled())))
                    .map_err(|x| e(&x))?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 6, color.filled()));
            }
        }
        draw_legend(&mut chart).map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
        Ok(())
    }
}

/// A scatter plot on logarithmic axes: one marker series per group, the Pareto front of all the
/// points (no point both cheaper and more accurate) as a black step line, and an optional
/// horizontal line at `tolerance`. Every value must be positive.
#[derive(Clone, Debug, Default)]
pub struct ScatterPlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub tolerance: Option<f64>,
}

/// The Pareto front of `points` for minimising both coordinates, in increasing x.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut p: Vec<(f64, f64)> = points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut front: Vec<(f64, f64)> = Vec::new();
    for q in p {
        if front.last().is_none_or(|l| q.1 < l.1) {
            front.push(q);
        }
    }
    front
}

impl ScatterPlot {
    /// Draw into a PNG file at `path`.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        register_font()?;
        let e = |err: &dyn std::fmt::Display| anyhow!("cannot draw {}: {err}", path.display());
        let lg = |p: &(f64, f64)| (p.0.log10(), p.1.log10());
        let all: Vec<(f64, f64)> = self.series.iter().flat_map(|s| s.points.iter().map(lg)).collect();
        let (x0, x1) = range(all.iter().map(|p| p.0));
        let tol = self.tolerance.map(f64::log10);
        let (y0, y1) = range(all.iter().map(|p| p.1).chain(tol));
        // Room above the points for the legend (upper right).
        let y1 = y1 + 0.8 * (y1 - y0);
        let root = BitMapBackend::new(path, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(84)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|x| e(&x))?;
        let pow = |v: &f64| fmt_tick(10f64.powf(*v));
        draw_mesh(&mut chart, &self.x_label, &self.y_label, &pow, &pow).map_err(|x| e(&x))?;
        if let Some(t) = tol {
            let red = RGBColor(200, 40, 40);
            chart
                .draw_series(LineSeries::new(vec![(x0, t), (x1, t)], red.stroke_width(1)))
                .map_err(|x| e(&x))?
                .label("tolerance")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red.stroke_width(1)));
        }
        let front = pareto_front(&all);
        let mut steps = Vec::new();
        for (k, p) in front.iter().enumerate() {
            if k > 0 {
                steps.push((p.0, front[k - 1].1));
            }
            steps.push(*p);
        }
        chart
            .draw_series(LineSeries::new(steps, BLACK.stroke_width(2)))
            .map_err(|x| e(&x))?
            .label("Pareto front")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        for (k, s) in self.series.iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            let pts: Vec<(f64, f64)> = s.points.iter().map(lg).filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 6, color.filled())))
                .map_err(|x| e(&x))?
                .label(s.label.as_str())
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, color.filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
        Ok(())
    }
}

/// The charts of this module: f64 axes on a PNG bitmap.
type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The grid, axis descriptions and tick labels of every plot here (`x_tick` formats the x ticks).
fn draw_mesh<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    x_label: &str,
    y_label: &str,
    x_tick: &dyn Fn(&f64) -> String,
    y_tick: &dyn Fn(&f64) -> String,
) -> Result<(), String> {
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .x_label_formatter(x_tick)
        .y_label_formatter(y_tick)
        .draw()
        .map_err(|e| e.to_string())
}

/// The legend box of every plot here (upper left, framed).
fn draw_legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>) -> Result<(), String> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(|e| e.to_string())
}

/// A tick label: 4 significant digits, exponent form outside [1e-3, 1e5).
fn fmt_tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let digits = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        let s = format!("{v:.digits$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        format!("{v:.2e}")
    }
}

/// Label of a tick at log10 position `e` of a logarithmic axis: 10^e to two significant digits, so
/// that the evenly spaced ticks read as preferred numbers (1, 1.6, 2.5, 4, 6.3, 10).
fn fmt_log_tick(e: f64) -> String {
    let x = 10f64.powf(e);
    if !x.is_finite() || x <= 0.0 {
        return fmt_tick(x);
    }
    let scale = 10f64.powi(x.log10().floor() as i32 - 1);
    fmt_tick((x / scale).round() * scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_read_as_preferred_numbers() {
        let labels: Vec<String> = (0..=10).map(|k| fmt_log_tick(0.2 * k as f64)).collect();
        assert_eq!(labels, ["1", "1.6", "2.5", "4", "6.3", "10", "16", "25", "40", "63", "100"]);
        assert_eq!(fmt_log_tick(-0.6), "0.25");
    }

    #[test]
    fn ticks() {
        assert_eq!(fmt_tick(0.0), "0");
        assert_eq!(fmt_tick(38.0), "38");
        assert_eq!(fmt_tick(0.125), "0.125");
        assert_eq!(fmt_tick(2.5e-6), "2.50e-6");
    }
}
