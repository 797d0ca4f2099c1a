//! Figures: a grid of time-series panels, written as SVG and PNG.
//!
//! plotters renders both; text is laid out with an embedded DejaVu Sans
//! (no system font libraries needed), and the PNG pixel buffer is encoded
//! with the `png` crate.

use crate::{Error, OutputDir, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        for style in [
            FontStyle::Normal,
            FontStyle::Bold,
            FontStyle::Italic,
            FontStyle::Oblique,
        ] {
            // The embedded font is valid; a failure here would only lose text.
            let _ = plotters::style::register_font("sans-serif", style, FONT);
        }
    });
}

/// Line colours, in order of use.
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
];

/// One line of a panel.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// (x, y) points; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub color: RGBColor,
    /// Dashed (for bounds and references).
    pub dashed: bool,
    /// Drawn as dots, not joined (scatter plots).
    pub markers: bool,
}

impl Series {
    /// A solid line.
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Self {
            label: label.into(),
            points,
            color,
            dashed: false,
            markers: false,
        }
    }

    /// A dashed line.
    pub fn dashed(label: impl Into<String>, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Self {
            label: label.into(),
            points,
            color,
            dashed: true,
            markers: false,
        }
    }

    /// Unjoined dots.
    pub fn points(label: impl Into<String>, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Self {
            label: label.into(),
            points,
            color,
            dashed: false,
            markers: true,
        }
    }
}

/// One set of axes.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Title above the axes.
    pub title: String,
    /// y-axis label.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Optional y range; otherwise from the data.
    pub y_range: Option<(f64, f64)>,
}

impl Panel {
    /// A panel with automatic y range.
    pub fn new(title: impl Into<String>, y_label: impl Into<String>, series: Vec<Series>) -> Self {
        Self {
            title: title.into(),
            y_label: y_label.into(),
            series,
            y_range: None,
        }
    }
}

/// A figure: panels in a grid, row by row.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Caption.
    pub title: String,
    /// x-axis label of every panel.
    pub x_label: String,
    /// Panels.
    pub panels: Vec<Panel>,
    /// Columns of the grid.
    pub columns: usize,
    /// Size in pixels.
    pub size: (u32, u32),
}

/// Keeps at most about `2 * buckets` points, preserving each bucket's
/// minimum and maximum so that chattering stays visible.
pub fn decimate(points: &[(f64, f64)], buckets: usize) -> Vec<(f64, f64)> {
    let finite: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    if finite.len() <= 2 * buckets {
        return finite;
    }
    let per = finite.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets + 1);
    for chunk in finite.chunks(per) {
        let (mut imin, mut imax) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[imin].1 {
                imin = i;
            }
            if p.1 > chunk[imax].1 {
                imax = i;
            }
        }
        let (a, b) = if imin <= imax {
            (imin, imax)
        } else {
            (imax, imin)
        };
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    out
}

fn ranges(panel: &Panel) -> ((f64, f64), (f64, f64)) {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for s in &panel.series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    if !x0.is_finite() {
        (x0, x1) = (0.0, 1.0);
    }
    if !y0.is_finite() {
        (y0, y1) = (-1.0, 1.0);
    }
    if let Some(r) = panel.y_range {
        (y0, y1) = r;
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let pad = if y1 > y0 {
        0.05 * (y1 - y0)
    } else {
        0.5 * y0.abs().max(1e-3)
    };
    ((x0, x1), (y0 - pad, y1 + pad))
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    fig: &Figure,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(&fig.title, ("sans-serif", 22))
        .map_err(|e| e.to_string())?;
    let cols = fig.columns.max(1);
    let rows = fig.panels.len().div_ceil(cols).max(1);
    let areas = root.split_evenly((rows, cols));
    for (area, panel) in areas.iter().zip(&fig.panels) {
        let ((x0, x1), (y0, y1)) = ranges(panel);
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(&fig.x_label)
            .y_desc(&panel.y_label)
            .label_style(("sans-serif", 12))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| e.to_string())?;
        for s in &panel.series {
            let pts = decimate(&s.points, 1500);
            let style = ShapeStyle::from(&s.color).stroke_width(if s.dashed { 1 } else { 2 });
            let color = s.color;
            if s.markers {
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .collect();
                chart
                    .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled())))
                    .map_err(|e| e.to_string())?
                    .label(s.label.clone())
                    .legend(move |(x, y)| Circle::new((x + 8, y), 3, color.filled()));
            } else if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(pts, 6, 4, style))
                    .map_err(|e| e.to_string())?
                    .label(s.label.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color));
            } else {
                chart
                    .draw_series(LineSeries::new(pts, style))
                    .map_err(|e| e.to_string())?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
                    });
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(RGBColor(200, 200, 200))
            .label_font(("sans-serif", 12))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

/// Renders the figure as SVG text.
pub fn render_svg(fig: &Figure) -> Result<String> {
    register_font();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, fig.size).into_drawing_area();
        draw(root, fig).map_err(|message| Error::Plot {
            path: "<svg>".into(),
            message,
        })?;
    }
    Ok(out)
}

/// Renders the figure as PNG bytes.
pub fn render_png(fig: &Figure) -> Result<Vec<u8>> {
    register_font();
    let (w, h) = fig.size;
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, fig.size).into_drawing_area();
        draw(root, fig).map_err(|message| Error::Plot {
            path: "<png>".into(),
            message,
        })?;
    }
    encode_png(&buf, (w, h))
}

fn draw_heatmap<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    cells: &[(f64, f64, f64)],
    x_label: &str,
    y_label: &str,
    title: &str,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut xs: Vec<f64> = cells.iter().map(|c| c.0).collect();
    let mut ys: Vec<f64> = cells.iter().map(|c| c.1).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    ys.sort_by(f64::total_cmp);
    ys.dedup();
    let finite: Vec<f64> = cells
        .iter()
        .map(|c| c.2)
        .filter(|v| v.is_finite())
        .collect();
    let (lo, hi) = finite
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{title} (white: did not complete; range {lo:.3e} .. {hi:.3e})"),
            ("sans-serif", 16),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5..xs.len() as f64 - 0.5, -0.5..ys.len() as f64 - 0.5)
        .map_err(|e| e.to_string())?;
    // Ticks at the cell centres (integers), labelled with the axis values.
    let label = |vals: &[f64], c: f64| {
        let i = c.round();
        if (c - i).abs() < 1e-6 && i >= 0.0 {
            vals.get(i as usize)
                .map(|v| format!("{v}"))
                .unwrap_or_default()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_labels(xs.len().max(2) * 2 + 1)
        .y_labels(ys.len().max(2) * 2 + 1)
        .x_label_formatter(&|c| label(&xs, *c))
        .y_label_formatter(&|c| label(&ys, *c))
        .disable_mesh()
        .draw()
        .map_err(|e| e.to_string())?;
    let colour = |v: f64| {
        if !v.is_finite() {
            return WHITE;
        }
        let t = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
        // Blue (low) to yellow (high).
        RGBColor(
            (40.0 + 215.0 * t) as u8,
            (60.0 + 160.0 * t) as u8,
            (140.0 - 110.0 * t) as u8,
        )
    };
    chart
        .draw_series(cells.iter().map(|&(x, y, v)| {
            let i = xs.iter().position(|a| *a == x).unwrap_or(0);
            let j = ys.iter().position(|a| *a == y).unwrap_or(0);
            let (x, y) = (i as f64, j as f64);
            Rectangle::new([(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)], colour(v).filled())
        }))
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

/// Writes a heat map of (x, y, value) grid cells as `<stem>.svg` and `.png`.
pub fn write_heatmap(
    cells: &[(f64, f64, f64)],
    x_label: &str,
    y_label: &str,
    title: &str,
    out: &OutputDir,
    stem: &str,
) -> Result<()> {
    register_font();
    let size = (900, 700);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_heatmap(root, cells, x_label, y_label, title).map_err(|message| Error::Plot {
            path: stem.into(),
            message,
        })?;
    }
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        draw_heatmap(root, cells, x_label, y_label, title).map_err(|message| Error::Plot {
            path: stem.into(),
            message,
        })?;
    }
    out.write(&format!("{stem}.svg"), svg.as_bytes())?;
    out.write(&format!("{stem}.png"), &encode_png(&buf, size)?)
}

fn encode_png(buf: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>> {
    let mut png_bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png_bytes, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(|e| Error::Plot {
            path: "<png>".into(),
            message: e.to_string(),
        })?;
        writer.write_image_data(buf).map_err(|e| Error::Plot {
            path: "<png>".into(),
            message: e.to_string(),
        })?;
    }
    Ok(png_bytes)
}

/// Writes `<stem>.svg` and `<stem>.png` into `out` (a path relative to its
/// directory, which may name a subdirectory).
pub fn write_figure(fig: &Figure, out: &OutputDir, stem: &str) -> Result<()> {
    out.write(&format!("{stem}.svg"), render_svg(fig)?.as_bytes())?;
    out.write(&format!("{stem}.png"), &render_png(fig)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_extremes() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|k| (k as f64, if k == 5077 { 9.0 } else { 0.0 }))
            .collect();
        let d = decimate(&pts, 100);
        assert!(d.len() <= 201);
        assert!(d.iter().any(|p| p.1 == 9.0));
    }

    #[test]
    fn renders_svg_and_png() {
        let fig = Figure {
            title: "t".into(),
            x_label: "t (s)".into(),
            panels: vec![Panel::new(
                "p",
                "y",
                vec![Series::line("a", vec![(0.0, 0.0), (1.0, 1.0)], PALETTE[0])],
            )],
            columns: 1,
            size: (320, 240),
        };
        let svg = render_svg(&fig).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
        let png = render_png(&fig).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
}
