//! Small SVG plotting helper over `plotters`: a figure with a title, axis labels and several
//! named series, drawn either on linear axes (time series, with optional ±3σ bands) or on
//! log-log axes (Allan deviation), to a file or as SVG text. Shared by the demos, calibration and
//! the reports.
//!
//! ```no_run
//! use mavins::report::plot::{Figure, Series};
//! let t = vec![0.0, 1.0, 2.0];
//! let fig = Figure::new("Position", "time (s)", "position (m)")
//!     .with(Series::line("estimate", t.clone(), vec![0.0, 1.1, 1.9]).with_band(vec![0.3; 3]))
//!     .with(Series::points("measured", t, vec![0.2, 0.8, 2.3]));
//! fig.write_svg(std::path::Path::new("out/position.svg")).unwrap();
//! ```

use std::path::Path;

use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum PlotError {
    #[error("figure '{0}' has no finite data to draw")]
    Empty(String),
    #[error("series '{name}': {x} x values but {y} y values")]
    Length { name: String, x: usize, y: usize },
    #[error("creating {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("drawing '{0}': {1}")]
    Draw(String, String),
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    Line,
    /// Small dots, no connecting line (measurements).
    Points,
    /// Line with a dot at every point (sparse curves such as Allan deviation).
    LinePoints,
    /// Dashed line (reference slopes, bounds).
    Dashed,
}

/// One named series; `band` is a 1-σ value per point, drawn as a shaded ±3σ band around `y`.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub band_sigma: Option<Vec<f64>>,
    pub mark: Mark,
}

impl Series {
    pub fn new(name: &str, x: Vec<f64>, y: Vec<f64>, mark: Mark) -> Self {
        Self {
            name: name.to_string(),
            x,
            y,
            band_sigma: None,
            mark,
        }
    }
    pub fn line(name: &str, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self::new(name, x, y, Mark::Line)
    }
    pub fn points(name: &str, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self::new(name, x, y, Mark::Points)
    }
    /// Shade y ± 3σ with the given 1-σ per point.
    pub fn with_band(mut self, sigma: Vec<f64>) -> Self {
        self.band_sigma = Some(sigma);
        self
    }
}

/// Axis scaling.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axes {
    Linear,
    LogLog,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub axes: Axes,
    /// Pixel size.
    pub size: (u32, u32),
}

/// ((x min, x max), (y min, y max)) of a figure.
type Ranges = ((f64, f64), (f64, f64));

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

impl Figure {
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        Self {
            title: title.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            series: Vec::new(),
            axes: Axes::Linear,
            size: (900, 560),
        }
    }

    pub fn log_log(mut self) -> Self {
        self.axes = Axes::LogLog;
        self
    }

    pub fn with(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    /// Finite (x, y) pairs of a series, with positive values only on log axes.
    fn usable(&self, s: &Series, with_band: bool) -> Vec<(f64, f64, f64)> {
        let band = s.band_sigma.as_deref();
        s.x.iter()
            .zip(&s.y)
            .enumerate()
            .map(|(i, (&x, &y))| {
                let sig = if with_band {
                    band.and_then(|b| b.get(i)).copied().unwrap_or(0.0)
                } else {
                    0.0
                };
                (x, y, sig)
            })
            .filter(|(x, y, sig)| x.is_finite() && y.is_finite() && sig.is_finite())
            .filter(|(x, y, _)| self.axes == Axes::Linear || (*x > 0.0 && *y > 0.0))
            .collect()
    }

    fn ranges(&self) -> Result<Ranges, PlotError> {
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for s in &self.series {
            if s.x.len() != s.y.len() {
                return Err(PlotError::Length {
                    name: s.name.clone(),
                    x: s.x.len(),
                    y: s.y.len(),
                });
            }
            for (x, y, sig) in self.usable(s, true) {
                x0 = x0.min(x);
                x1 = x1.max(x);
                let (lo, hi) = match self.axes {
                    Axes::Linear => (y - 3.0 * sig, y + 3.0 * sig),
                    Axes::LogLog => (y, y),
                };
                y0 = y0.min(lo);
                y1 = y1.max(hi);
            }
        }
        if !(x0.is_finite() && x1.is_finite() && y0.is_finite() && y1.is_finite()) {
            return Err(PlotError::Empty(self.title.clone()));
        }
        match self.axes {
            Axes::Linear => {
                let pad = |a: f64, b: f64| {
                    let d = (b - a).abs().max(1e-12 * a.abs().max(1.0));
                    (a - 0.05 * d, b + 0.05 * d)
                };
                let (y0, y1) = pad(y0, y1);
                let (x0, x1) = if x1 > x0 { (x0, x1) } else { pad(x0, x1) };
                Ok(((x0, x1), (y0, y1)))
            }
            Axes::LogLog => {
                let widen = |a: f64, b: f64| {
                    if b > a * 1.0001 {
                        (a / 1.3, b * 1.3)
                    } else {
                        (a / 2.0, b * 2.0)
                    }
                };
                Ok((widen(x0, x1), widen(y0, y1)))
            }
        }
    }

    /// Write the figure as an SVG file, creating the parent directory.
    pub fn write_svg(&self, path: &Path) -> Result<(), PlotError> {
        let ranges = self.ranges()?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| PlotError::Io {
                path: dir.display().to_string(),
                source,
            })?;
        }
        self.render(SVGBackend::new(path, self.size), ranges)
    }

    /// The figure as SVG text (for pages that inline their figures).
    pub fn svg_string(&self) -> Result<String, PlotError> {
        let ranges = self.ranges()?;
        let mut out = String::new();
        self.render(SVGBackend::with_string(&mut out, self.size), ranges)?;
        Ok(out)
    }

    fn render(&self, backend: SVGBackend<'_>, ranges: Ranges) -> Result<(), PlotError> {
        let root = backend.into_drawing_area();
        let draw_err =
            |e: &dyn std::fmt::Display| PlotError::Draw(self.title.clone(), e.to_string());
        root.fill(&WHITE).map_err(|e| draw_err(&e))?;
        let ((x0, x1), (y0, y1)) = ranges;
        match self.axes {
            Axes::Linear => self.draw_on(&root, x0..x1, y0..y1),
            Axes::LogLog => self.draw_on(&root, (x0..x1).log_scale(), (y0..y1).log_scale()),
        }
        .map_err(|e| PlotError::Draw(self.title.clone(), e))?;
        root.present().map_err(|e| draw_err(&e))?;
        Ok(())
    }

    /// Axes, series (with ±3σ bands on linear axes) and legend on any f64 coordinates.
    fn draw_on<X, Y>(
        &self,
        root: &DrawingArea<SVGBackend, Shift>,
        xc: X,
        yc: Y,
    ) -> Result<(), String>
    where
        X: AsRangedCoord<Value = f64>,
        Y: AsRangedCoord<Value = f64>,
        X::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
        Y::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let log = self.axes == Axes::LogLog;
        let err = |e: &dyn std::fmt::Display| e.to_string();
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(xc, yc)
            .map_err(|e| err(&e))?;
        let fmt_x = |v: &f64| {
            if log {
                format!("{v:.3}")
            } else {
                tidy(*v)
            }
        };
        let fmt_y = |v: &f64| {
            if log {
                format!("{v:.1e}")
            } else {
                tidy(*v)
            }
        };
        chart
            .configure_mesh()
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .x_label_formatter(&fmt_x)
            .y_label_formatter(&fmt_y)
            .draw()
            .map_err(|e| err(&e))?;
        for (i, s) in self.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let pts = self.usable(s, !log);
            if !log && s.band_sigma.is_some() && pts.len() > 1 {
                let mut poly: Vec<(f64, f64)> =
                    pts.iter().map(|(x, y, sg)| (*x, y + 3.0 * sg)).collect();
                poly.extend(pts.iter().rev().map(|(x, y, sg)| (*x, y - 3.0 * sg)));
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        poly,
                        color.mix(0.18).filled(),
                    )))
                    .map_err(|e| err(&e))?;
            }
            let xy: Vec<(f64, f64)> = pts.iter().map(|(x, y, _)| (*x, *y)).collect();
            draw_marked(&mut chart, s, &xy, color)?;
        }
        chart
            .configure_series_labels()
            .position(if log {
                SeriesLabelPosition::UpperMiddle
            } else {
                SeriesLabelPosition::UpperRight
            })
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
        Ok(())
    }
}

/// A tick label: up to 4 decimals, trailing zeros dropped; exponent form when tiny or huge.
fn tidy(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e6).contains(&a) {
        return format!("{v:.2e}");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// Draw one series with its mark and register its legend entry.
fn draw_marked<DB: DrawingBackend, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    s: &Series,
    xy: &[(f64, f64)],
    color: RGBColor,
) -> Result<(), String>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let line_style = color.stroke_width(2);
    let anno = match s.mark {
        Mark::Line => chart.draw_series(LineSeries::new(xy.iter().copied(), line_style)),
        Mark::Points => chart.draw_series(xy.iter().map(|p| Circle::new(*p, 2, color.filled()))),
        Mark::LinePoints => {
            chart
                .draw_series(xy.iter().map(|p| Circle::new(*p, 3, color.filled())))
                .map_err(|e| e.to_string())?;
            chart.draw_series(LineSeries::new(xy.iter().copied(), line_style))
        }
        Mark::Dashed => chart.draw_series(DashedLineSeries::new(
            xy.iter().copied(),
            6,
            4,
            color.stroke_width(1),
        )),
    }
    .map_err(|e| e.to_string())?;
    anno.label(s.name.as_str())
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("mavins-plot-{}-{name}", std::process::id()))
    }

    #[test]
    fn time_series_with_band_and_legend() {
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        let y: Vec<f64> = t.iter().map(|v| v.sin()).collect();
        let p = tmp("ts.svg");
        Figure::new("sine", "time (s)", "value (1)")
            .with(Series::line("sin", t.clone(), y.clone()).with_band(vec![0.05; 50]))
            .with(Series::points("samples", t, y))
            .write_svg(&p)
            .unwrap();
        let svg = std::fs::read_to_string(&p).unwrap();
        assert!(svg.contains("<svg") && svg.contains("sine") && svg.contains("samples"));
        assert!(
            svg.contains("<polygon") || svg.contains("<path"),
            "no band drawn"
        );
        std::fs::remove_file(&p).ok();
    }

    #[test]
    fn log_log_drops_non_positive_and_rejects_empty() {
        let p = tmp("ll.svg");
        let tau = vec![0.01, 0.1, 1.0, 10.0];
        Figure::new("adev", "tau (s)", "sigma")
            .log_log()
            .with(Series::new(
                "adev",
                tau.clone(),
                vec![1.0, 0.3, 0.1, 0.0],
                Mark::LinePoints,
            ))
            .write_svg(&p)
            .unwrap();
        assert!(std::fs::metadata(&p).unwrap().len() > 1000);
        std::fs::remove_file(&p).ok();
        let err = Figure::new("nothing", "x", "y")
            .log_log()
            .with(Series::line("neg", vec![-1.0], vec![-1.0]))
            .write_svg(&p);
        assert!(matches!(err, Err(PlotError::Empty(_))));
        let err = Figure::new("bad", "x", "y")
            .with(Series::line("l", vec![1.0, 2.0], vec![1.0]))
            .write_svg(&p);
        assert!(matches!(err, Err(PlotError::Length { .. })));
    }
}
