//! Figures for the experiment binaries: line charts written as PNG and SVG with
//! [`plotters`], text drawn with the bundled DejaVu Sans (no system font library needed).
//!
//! A [`Figure`] is a grid of [`Panel`]s; a panel holds [`Series`] of `(x, y)` points drawn
//! as lines (or as points). Axis ranges follow the data unless a panel fixes them.
//!
//! ```no_run
//! use embodied::plot::{Figure, Panel, Series};
//! let t: Vec<f64> = (0..100).map(|i| i as f64 * 0.1).collect();
//! let err = Series::line("error", t.iter().map(|&t| (t, (-t).exp())).collect());
//! Figure::new("Error over time", 1)
//!     .panel(Panel::new("", "t (s)", "error (m)").series(err))
//!     .write_png("error.png", (800, 400))
//!     .unwrap();
//! ```

use std::path::Path;
use std::sync::Once;

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

static FONT: &[u8] = include_bytes!("../fixtures/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The font is bundled and known to parse; a failure would only lose text.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// The colours of successive series (Tableau 10, as matplotlib's default cycle).
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// A polyline through the points.
    Line,
    /// A dashed polyline (e.g. ground truth or a reference).
    Dashed,
    /// Small filled circles.
    Points,
}

/// One named data series.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label (empty: no legend entry).
    pub name: String,
    /// `(x, y)` points; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// Drawing style.
    pub style: Style,
    /// Colour index into [`PALETTE`] (`None`: the series' position in its panel).
    pub colour: Option<usize>,
}

impl Series {
    /// A solid line.
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            name: name.into(),
            points,
            style: Style::Line,
            colour: None,
        }
    }

    /// A dashed line.
    pub fn dashed(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            style: Style::Dashed,
            ..Self::line(name, points)
        }
    }

    /// Points.
    pub fn points(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            style: Style::Points,
            ..Self::line(name, points)
        }
    }

    /// The same series in colour `index` of [`PALETTE`].
    pub fn colour(mut self, index: usize) -> Self {
        self.colour = Some(index);
        self
    }
}

/// One chart: title, axis labels, series, optional fixed ranges.
#[derive(Debug, Clone)]
pub struct Panel {
    title: String,
    x_label: String,
    y_label: String,
    series: Vec<Series>,
    x_range: Option<(f64, f64)>,
    y_range: Option<(f64, f64)>,
    y_limits: Option<(f64, f64)>,
    equal_aspect: bool,
}

impl Panel {
    /// An empty panel.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            x_range: None,
            y_range: None,
            y_limits: None,
            equal_aspect: false,
        }
    }

    /// Adds a series.
    pub fn series(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    /// Fixes the x range.
    pub fn x_range(mut self, lo: f64, hi: f64) -> Self {
        self.x_range = Some((lo, hi));
        self
    }

    /// Fixes the y range.
    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }

    /// Keeps the automatic y range within `[lo, hi]`, the values the quantity can take
    /// (a percentage: 0 to 100), so the padding never shows impossible values.
    pub fn y_limits(mut self, lo: f64, hi: f64) -> Self {
        self.y_limits = Some((lo, hi));
        self
    }

    /// Widens the data ranges so one unit is as long on both axes (trajectories seen from
    /// above).
    pub fn equal_aspect(mut self) -> Self {
        self.equal_aspect = true;
        self
    }

    /// The y range without a fixed one: the data's, padded, within [`Panel::y_limits`].
    fn auto_y_range(&self) -> (f64, f64) {
        let (lo, hi) = self.data_range(|p| p.1);
        match self.y_limits {
            Some((min, max)) if min < max => {
                let (lo, hi) = (lo.max(min), hi.min(max));
                if lo < hi { (lo, hi) } else { (min, max) }
            }
            _ => (lo, hi),
        }
    }

    fn data_range(&self, pick: impl Fn(&(f64, f64)) -> f64) -> (f64, f64) {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for s in &self.series {
            for p in &s.points {
                let v = pick(p);
                if v.is_finite() {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
        }
        if !lo.is_finite() {
            return (0.0, 1.0);
        }
        if hi - lo < 1e-12 {
            let pad = if lo.abs() > 1e-12 {
                lo.abs() * 0.1
            } else {
                1.0
            };
            return (lo - pad, hi + pad);
        }
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (mut x, mut y) = (
            self.x_range.unwrap_or_else(|| self.data_range(|p| p.0)),
            self.y_range.unwrap_or_else(|| self.auto_y_range()),
        );
        if self.equal_aspect {
            let (w, h) = area.dim_in_pixel();
            let (w, h) = (
                (w.max(1) as f64 - 80.0).max(1.0),
                (h.max(1) as f64 - 60.0).max(1.0),
            );
            let sx = (x.1 - x.0) / w;
            let sy = (y.1 - y.0) / h;
            let s = sx.max(sy);
            let (cx, cy) = (0.5 * (x.0 + x.1), 0.5 * (y.0 + y.1));
            x = (cx - 0.5 * s * w, cx + 0.5 * s * w);
            y = (cy - 0.5 * s * h, cy + 0.5 * s * h);
        }
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(x.0..x.1, y.0..y.1)
            .map_err(|e| anyhow!("plot: {e}"))?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style(("sans-serif", 13))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| anyhow!("plot: {e}"))?;
        let mut any_legend = false;
        for (i, s) in self.series.iter().enumerate() {
            let colour = PALETTE[s.colour.unwrap_or(i) % PALETTE.len()];
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            let style = ShapeStyle::from(colour).stroke_width(2);
            let anno = match s.style {
                Style::Line => chart
                    .draw_series(LineSeries::new(pts, style))
                    .map_err(|e| anyhow!("plot: {e}"))?,
                Style::Dashed => chart
                    .draw_series(DashedLineSeries::new(pts, 6, 4, style))
                    .map_err(|e| anyhow!("plot: {e}"))?,
                Style::Points => chart
                    .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, colour.filled())))
                    .map_err(|e| anyhow!("plot: {e}"))?,
            };
            if !s.name.is_empty() {
                any_legend = true;
                // The legend shows each series the way it is drawn.
                let style = s.style;
                anno.label(s.name.clone())
                    .legend(move |(x, y)| match style {
                        Style::Line => {
                            PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                                .into_dyn()
                        }
                        // A thin line: plotters' legend cannot draw a dash pattern.
                        Style::Dashed => {
                            PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(1))
                                .into_dyn()
                        }
                        Style::Points => Circle::new((x + 9, y), 3, colour.filled()).into_dyn(),
                    });
            }
        }
        if any_legend {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(200, 200, 200))
                .label_font(("sans-serif", 13))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| anyhow!("plot: {e}"))?;
        }
        Ok(())
    }
}

/// A titled grid of panels, `columns` wide.
#[derive(Debug, Clone)]
pub struct Figure {
    title: String,
    columns: usize,
    panels: Vec<Panel>,
}

impl Figure {
    /// An empty figure laid out `columns` panels wide (at least 1).
    pub fn new(title: impl Into<String>, columns: usize) -> Self {
        Self {
            title: title.into(),
            columns: columns.max(1),
            panels: Vec::new(),
        }
    }

    /// Adds a panel (left to right, then top to bottom).
    pub fn panel(mut self, p: Panel) -> Self {
        self.panels.push(p);
        self
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE).map_err(|e| anyhow!("plot: {e}"))?;
        let body = if self.title.is_empty() {
            root.clone()
        } else {
            root.titled(&self.title, ("sans-serif", 22))
                .map_err(|e| anyhow!("plot: {e}"))?
        };
        let n = self.panels.len().max(1);
        let cols = self.columns.min(n);
        let rows = n.div_ceil(cols);
        let areas = body.split_evenly((rows, cols));
        for (panel, area) in self.panels.iter().zip(areas.iter()) {
            panel.draw(area)?;
        }
        root.present().map_err(|e| anyhow!("plot: {e}"))?;
        Ok(())
    }

    /// Writes the figure as a PNG of `size` pixels.
    ///
    /// # Errors
    /// When the file cannot be written.
    pub fn write_png(&self, path: impl AsRef<Path>, size: (u32, u32)) -> Result<()> {
        register_font();
        let path = path.as_ref();
        let (w, h) = size;
        let mut rgb = vec![0u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
            self.draw(root)
                .with_context(|| format!("drawing the figure {}", path.display()))?;
        }
        image::save_buffer(path, &rgb, w, h, image::ExtendedColorType::Rgb8)
            .with_context(|| format!("writing the figure {}", path.display()))
    }

    /// Writes the figure as an SVG of `size` (nominal pixels).
    ///
    /// # Errors
    /// When the file cannot be written.
    pub fn write_svg(&self, path: impl AsRef<Path>, size: (u32, u32)) -> Result<()> {
        register_font();
        let path = path.as_ref();
        let root = SVGBackend::new(path, size).into_drawing_area();
        self.draw(root)
            .with_context(|| format!("writing the figure {}", path.display()))
    }
}

/// A `size` strip of RGB bytes (row-major, 3 per pixel) with `labels` centred in equal
/// columns, white on dark grey: the captions above the panels of a side-by-side video.
///
/// # Errors
/// When the text cannot be drawn.
pub fn caption_strip(size: (u32, u32), labels: &[&str]) -> Result<Vec<u8>> {
    register_font();
    let (w, h) = size;
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&CAPTION_BACKGROUND)
            .map_err(|e| anyhow!("caption: {e}"))?;
        let style = TextStyle::from(("sans-serif", 0.7 * f64::from(h)).into_font())
            .color(&WHITE)
            .pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Center,
            ));
        for (area, label) in root
            .split_evenly((1, labels.len().max(1)))
            .iter()
            .zip(labels)
        {
            let (aw, ah) = area.dim_in_pixel();
            area.draw_text(label, &style, ((aw / 2) as i32, (ah / 2) as i32))
                .map_err(|e| anyhow!("caption {label:?}: {e}"))?;
        }
        root.present().map_err(|e| anyhow!("caption: {e}"))?;
    }
    Ok(rgb)
}

/// The background of [`caption_strip`].
pub const CAPTION_BACKGROUND: RGBColor = RGBColor(24, 24, 24);

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn writes_a_png_with_drawn_pixels() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.png");
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        Figure::new("test", 2)
            .panel(
                Panel::new("a", "t (s)", "y")
                    .series(Series::line(
                        "sin",
                        t.iter().map(|&t| (t, t.sin())).collect(),
                    ))
                    .series(Series::dashed(
                        "cos",
                        t.iter().map(|&t| (t, t.cos())).collect(),
                    )),
            )
            .panel(
                Panel::new("b", "x", "y")
                    .equal_aspect()
                    .series(Series::points("", vec![(0.0, 0.0), (1.0, 2.0)])),
            )
            .write_png(&path, (640, 300))
            .unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (640, 300));
        // A white background with lines and text drawn on it: many non-white pixels, and
        // the series' blue among them.
        let non_white = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
        assert!(non_white > 2000, "only {non_white} non-white pixels");
        assert!(img.pixels().any(|p| p.0 == [31, 119, 180]));
    }

    /// Each label is drawn inside its own column: bright pixels in every column, none in
    /// an empty one, the background elsewhere.
    #[test]
    fn caption_strip_draws_each_label_in_its_column() {
        let (w, h) = (600u32, 20u32);
        let rgb = caption_strip((w, h), &["input", "", "saccade (5.15)"]).unwrap();
        assert_eq!(rgb.len(), (w * h * 3) as usize);
        let bright_in = |x0: u32, x1: u32| {
            (0..h)
                .flat_map(|y| (x0..x1).map(move |x| ((y * w + x) * 3) as usize))
                .filter(|&i| rgb[i] > 128)
                .count()
        };
        assert!(bright_in(0, 200) > 20, "first label");
        assert_eq!(bright_in(200, 400), 0, "empty label");
        assert!(
            bright_in(400, 600) > 2 * bright_in(0, 200),
            "longer label, more ink"
        );
        assert_eq!(&rgb[..3], &[24, 24, 24]);
    }

    #[test]
    fn y_limits_keep_the_padding_within_possible_values() {
        let flat = |v: f64| Series::line("", (0..5).map(|i| (i as f64, v)).collect());
        // Every pixel valid: the padded range would reach 110 %.
        let (lo, hi) = Panel::new("", "", "%").series(flat(100.0)).auto_y_range();
        assert!(hi > 100.0 && lo < 100.0);
        let (lo, hi) = Panel::new("", "", "%")
            .series(flat(100.0))
            .y_limits(0.0, 100.0)
            .auto_y_range();
        assert!(lo < 100.0 && hi == 100.0, "{lo} {hi}");
        // Data well inside the limits keep their padded range.
        let ramp = Series::line(
            "",
            (0..=10)
                .map(|i| (i as f64, 40.0 + 2.0 * i as f64))
                .collect(),
        );
        let (lo, hi) = Panel::new("", "", "%")
            .series(ramp)
            .y_limits(0.0, 100.0)
            .auto_y_range();
        assert!(
            (lo - 39.0).abs() < 1e-9 && (hi - 61.0).abs() < 1e-9,
            "{lo} {hi}"
        );
    }
}
