//! Figures: a grid of time-series panels, written as SVG and PNG.
//!
//! plotters renders both; text is laid out with an embedded DejaVu Sans
//! (no system font libraries needed), and the PNG pixel buffer is encoded
//! with the `png` crate.

use crate::{Error, OutputDir, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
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
    /// Points after this x are drawn (clipped) but do not set the automatic
    /// y range: a diverged run's blow-up must not set the scale (nor, for a
    /// series with an `end_note`, its values outside their 2nd to 98th
    /// percentiles).
    pub range_until: Option<f64>,
    /// For a run that stopped early: a cross at its last point and this
    /// note in the legend ("diverged at 0.513 s").
    pub end_note: Option<String>,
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
            range_until: None,
            end_note: None,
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
            range_until: None,
            end_note: None,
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
            range_until: None,
            end_note: None,
        }
    }
}

impl Series {
    /// Marks the series as a run that stopped early: a cross at its last
    /// point, `note` in the legend, and only the points up to `range_until`
    /// (if given) setting the automatic y range.
    pub fn stopped(mut self, note: impl Into<String>, range_until: Option<f64>) -> Self {
        self.end_note = Some(note.into());
        self.range_until = range_until;
        self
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
    /// Optional y range; otherwise from the data inside the x range.
    pub y_range: Option<(f64, f64)>,
    /// Optional x range; otherwise from the data.
    pub x_range: Option<(f64, f64)>,
}

impl Panel {
    /// A panel with automatic y range.
    pub fn new(title: impl Into<String>, y_label: impl Into<String>, series: Vec<Series>) -> Self {
        Self {
            title: title.into(),
            y_label: y_label.into(),
            series,
            y_range: None,
            x_range: None,
        }
    }
}

/// A figure: panels in a grid, row by row, under a title wrapped to the
/// figure's width (a newline in it starts a line).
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

/// Characters per pixel of the embedded sans-serif at `size` px (an
/// over-estimate of the average advance, so that estimated text fits).
fn text_width(text: &str, size: f64) -> f64 {
    0.58 * size * text.chars().count() as f64
}

/// Splits `text` into lines no wider than `width` pixels at `size` (at
/// words; a word longer than the line stays whole). Explicit newlines are kept.
pub fn wrap_text(text: &str, size: f64, width: f64) -> Vec<String> {
    let mut lines = Vec::new();
    for para in text.split('\n') {
        let mut line = String::new();
        for word in para.split(' ').filter(|w| !w.is_empty()) {
            let candidate = if line.is_empty() {
                word.to_string()
            } else {
                format!("{line} {word}")
            };
            if !line.is_empty() && text_width(&candidate, size) > width {
                lines.push(std::mem::take(&mut line));
                line = word.to_string();
            } else {
                line = candidate;
            }
        }
        lines.push(line);
    }
    lines
}

/// A tick label: as many decimals as the tick spacing needs (about a tenth
/// of the axis span), scientific notation beyond 1e4 or below 1e-3 in
/// magnitude, and never "-0".
pub fn tick_label(v: f64, lo: f64, hi: f64) -> String {
    let span = (hi - lo).abs();
    let magnitude = lo.abs().max(hi.abs());
    if span > 0.0 && v.abs() < 1e-9 * span {
        return "0".into();
    }
    let s = if magnitude >= 1e4 || (magnitude > 0.0 && magnitude < 1e-3) {
        // Enough digits that neighbouring ticks (about span/10 apart) differ.
        let step = if span > 0.0 { span / 10.0 } else { magnitude };
        let decimals = ((magnitude / step).log10().ceil()).clamp(1.0, 4.0) as usize;
        format!("{v:.decimals$e}")
    } else {
        let step = if span > 0.0 {
            span / 10.0
        } else {
            magnitude.max(1.0)
        };
        let decimals = (-step.log10().floor()).clamp(0.0, 6.0) as usize;
        format!("{v:.decimals$}")
    };
    // "-0.00" is zero.
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// The parts of the polyline `points` inside the box, cut at its edges
/// (Liang-Barsky per segment), so that nothing is drawn outside the axes.
pub fn clip_polyline(
    points: &[(f64, f64)],
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Vec<Vec<(f64, f64)>> {
    let inside = |p: (f64, f64)| p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1;
    let clip = |a: (f64, f64), b: (f64, f64)| -> Option<((f64, f64), (f64, f64))> {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (p, q) in [
            (-dx, a.0 - x0),
            (dx, x1 - a.0),
            (-dy, a.1 - y0),
            (dy, y1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        (t0 <= t1).then_some((
            (a.0 + t0 * dx, a.1 + t0 * dy),
            (a.0 + t1 * dx, a.1 + t1 * dy),
        ))
    };
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    let finite: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    if finite.len() == 1 && inside(finite[0]) {
        return vec![finite];
    }
    for w in finite.windows(2) {
        match clip(w[0], w[1]) {
            Some((a, b)) => {
                if current.last() != Some(&a) {
                    if current.len() > 1 {
                        out.push(std::mem::take(&mut current));
                    }
                    current.clear();
                    current.push(a);
                }
                current.push(b);
                if b != w[1] {
                    out.push(std::mem::take(&mut current));
                }
            }
            None => {
                if current.len() > 1 {
                    out.push(std::mem::take(&mut current));
                }
                current.clear();
            }
        }
    }
    if current.len() > 1 {
        out.push(current);
    }
    out
}

fn ranges(panel: &Panel) -> ((f64, f64), (f64, f64)) {
    let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &panel.series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
            }
        }
    }
    if let Some(r) = panel.x_range {
        (x0, x1) = r;
    }
    if !x0.is_finite() {
        (x0, x1) = (0.0, 1.0);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &panel.series {
        let until = s.range_until.unwrap_or(f64::INFINITY);
        let mut ys: Vec<f64> = s
            .points
            .iter()
            .filter(|&&(x, y)| x.is_finite() && y.is_finite() && x >= x0 && x <= x1 && x <= until)
            .map(|p| p.1)
            .collect();
        if ys.is_empty() {
            continue;
        }
        // A run that stopped early sets the scale with its 2nd to 98th
        // percentiles: its last samples before divergence do not.
        let (lo, hi) = if s.end_note.is_some() {
            ys.sort_by(f64::total_cmp);
            let n = ys.len();
            (ys[n * 2 / 100], ys[(n * 98 / 100).min(n - 1)])
        } else {
            ys.iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| {
                    (a.min(y), b.max(y))
                })
        };
        y0 = y0.min(lo);
        y1 = y1.max(hi);
    }
    if !y0.is_finite() {
        (y0, y1) = (-1.0, 1.0);
    }
    if let Some(r) = panel.y_range {
        (y0, y1) = r;
    }
    let pad = if y1 > y0 {
        0.05 * (y1 - y0)
    } else {
        0.5 * y0.abs().max(1e-3)
    };
    ((x0, x1), (y0 - pad, y1 + pad))
}

const TITLE_SIZE: f64 = 20.0;
const LEGEND_SIZE: f64 = 12.0;

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    fig: &Figure,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (w, _) = root.dim_in_pixel();
    // The title, wrapped to the figure's width.
    let lines = wrap_text(&fig.title, TITLE_SIZE, w as f64 - 40.0);
    let line_h = (TITLE_SIZE * 1.3) as u32;
    let title_h = line_h * lines.len() as u32 + 8;
    let (title_area, root) = root.split_vertically(title_h);
    for (k, line) in lines.iter().enumerate() {
        title_area
            .draw_text(
                line,
                &("sans-serif", TITLE_SIZE)
                    .into_font()
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Center, VPos::Top)),
                (w as i32 / 2, 4 + (k as u32 * line_h) as i32),
            )
            .map_err(|e| e.to_string())?;
    }
    let cols = fig.columns.max(1);
    let rows = fig.panels.len().div_ceil(cols).max(1);
    let areas = root.split_evenly((rows, cols));
    // One legend width for every panel, so that the axes line up.
    let widest = fig
        .panels
        .iter()
        .flat_map(|p| {
            p.series
                .iter()
                .map(|s| text_width(&legend_text(s), LEGEND_SIZE))
        })
        .fold(0.0, f64::max);
    for (area, panel) in areas.iter().zip(&fig.panels) {
        draw_panel(area, panel, &fig.x_label, widest)?;
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

/// One panel: the axes on the left, the legend in a strip on the right
/// (never on the data), every line clipped to the axes.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    x_label: &str,
    widest: f64,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    let ((x0, x1), (y0, y1)) = ranges(panel);
    let (aw, _) = area.dim_in_pixel();
    let labels: Vec<String> = panel.series.iter().map(legend_text).collect();
    let legend_w = if widest <= 0.0 {
        0
    } else {
        ((widest + 40.0) as u32).min(aw * 2 / 5)
    };
    let (plot_area, legend_area) = area.split_horizontally(aw - legend_w);
    let y_labels: Vec<String> = (0..=10)
        .map(|k| tick_label(y0 + (y1 - y0) * k as f64 / 10.0, y0, y1))
        .collect();
    let y_label_w = y_labels
        .iter()
        .map(|l| text_width(l, 12.0))
        .fold(0.0, f64::max) as u32
        + 34;
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(&panel.title, ("sans-serif", 15))
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(y_label_w)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    let xf = |v: &f64| tick_label(*v, x0, x1);
    let yf = |v: &f64| tick_label(*v, y0, y1);
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(&panel.y_label)
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .label_style(("sans-serif", 12))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| e.to_string())?;
    let bounds = ((x0, x1), (y0, y1));
    for s in &panel.series {
        let color = s.color;
        if s.markers {
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|&(x, y)| x >= x0 && x <= x1 && y >= y0 && y <= y1)
                .collect();
            chart
                .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled())))
                .map_err(|e| e.to_string())?;
            continue;
        }
        let pts = decimate(&s.points, 1500);
        let style = ShapeStyle::from(&s.color).stroke_width(if s.dashed { 1 } else { 2 });
        for part in clip_polyline(&pts, bounds.0, bounds.1) {
            if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(part, 6, 4, style))
                    .map_err(|e| e.to_string())?;
            } else {
                // Segment by segment: a thick polyline is drawn with mitred
                // joins, and at a sharp reversal of dense data the mitre
                // sticks out far beyond the data (a stroke above the torque
                // limit that no sample reaches).
                chart
                    .draw_series(
                        part.windows(2)
                            .map(|w| PathElement::new(vec![w[0], w[1]], style)),
                    )
                    .map_err(|e| e.to_string())?;
            }
        }
        if s.end_note.is_some() {
            if let Some(&(x, y)) = s
                .points
                .iter()
                .rev()
                .find(|(x, y)| x.is_finite() && y.is_finite())
            {
                if x >= x0 && x <= x1 {
                    let p = (x, y.clamp(y0, y1));
                    chart
                        .draw_series(std::iter::once(Cross::new(p, 6, color.stroke_width(2))))
                        .map_err(|e| e.to_string())?;
                }
            }
        }
    }
    // The legend, in its own strip.
    for (k, (s, label)) in panel.series.iter().zip(&labels).enumerate() {
        let y = 40 + k as i32 * 18;
        let color = s.color;
        if s.markers {
            legend_area
                .draw(&Circle::new((14, y), 3, color.filled()))
                .map_err(|e| e.to_string())?;
        } else if s.end_note.is_some() {
            legend_area
                .draw(&PathElement::new(
                    vec![(4, y), (24, y)],
                    color.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?;
            legend_area
                .draw(&Cross::new((24, y), 4, color.stroke_width(2)))
                .map_err(|e| e.to_string())?;
        } else if s.dashed {
            legend_area
                .draw(&PathElement::new(vec![(4, y), (10, y)], color))
                .map_err(|e| e.to_string())?;
            legend_area
                .draw(&PathElement::new(vec![(16, y), (24, y)], color))
                .map_err(|e| e.to_string())?;
        } else {
            legend_area
                .draw(&PathElement::new(
                    vec![(4, y), (24, y)],
                    color.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?;
        }
        legend_area
            .draw_text(
                label,
                &("sans-serif", LEGEND_SIZE)
                    .into_font()
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Left, VPos::Center)),
                (30, y),
            )
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// A series' legend entry: its label and, for a run that stopped, the note.
fn legend_text(s: &Series) -> String {
    match &s.end_note {
        Some(note) => format!("{} ({note})", s.label),
        None => s.label.clone(),
    }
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
    fn tick_labels_have_the_decimals_the_spacing_needs_and_no_negative_zero() {
        assert_eq!(tick_label(-0.0, -1.0, 1.0), "0");
        assert_eq!(tick_label(-1e-17, -0.05, 0.05), "0");
        assert_eq!(tick_label(0.02, -0.05, 0.05), "0.02");
        assert_eq!(tick_label(-0.0004, -0.05, 0.05), "0.00");
        assert_eq!(tick_label(50.0, -150.0, 150.0), "50");
        assert_eq!(tick_label(1.3e9, 0.0, 5e9), "1.3e9");
        // Neighbouring ticks on a narrow range far from zero differ.
        assert_ne!(
            tick_label(-1.0e4, -1.05e4, -5.5e3),
            tick_label(-1.05e4, -1.05e4, -5.5e3)
        );
        assert_eq!(tick_label(0.0025, 0.0, 0.0009), "2.5e-3");
    }

    #[test]
    fn clipping_keeps_lines_inside_the_axes() {
        // Up through the top edge and back: two pieces cut at y = 1.
        let pts = [(0.0, 0.0), (1.0, 2.0), (2.0, 0.0)];
        let parts = clip_polyline(&pts, (0.0, 2.0), (-1.0, 1.0));
        assert_eq!(parts.len(), 2);
        for part in &parts {
            for &(x, y) in part {
                assert!(
                    (0.0..=2.0).contains(&x) && (-1.0..=1.0).contains(&y),
                    "{parts:?}"
                );
            }
        }
        assert_eq!(parts[0], vec![(0.0, 0.0), (0.5, 1.0)]);
        assert_eq!(parts[1], vec![(1.5, 1.0), (2.0, 0.0)]);
        // Entirely inside: unchanged.
        assert_eq!(
            clip_polyline(&pts, (0.0, 2.0), (-5.0, 5.0)),
            vec![pts.to_vec()]
        );
    }

    #[test]
    fn long_titles_wrap_at_words() {
        let lines = wrap_text("aaaa bbbb cccc", 10.0, 60.0);
        assert_eq!(lines, vec!["aaaa bbbb", "cccc"]);
        assert_eq!(wrap_text("a\nb", 10.0, 600.0), vec!["a", "b"]);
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
