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

/// How many tick labels an axis gets at most (plotters' key points for
/// this hint are the ticks drawn; [`axis_ticks`] computes the same).
const TICKS: usize = 11;

/// At most this many divisions of the light grid between two labelled
/// ticks (plotters' `max_light_lines`): one light line between them.
const LIGHT_LINES: usize = 2;

/// The ticks plotters labels on the axis `lo..hi`: its key points for at
/// most 11 labels (steps of 1, 2 or 5 times a power of ten).
pub fn axis_ticks(lo: f64, hi: f64) -> Vec<f64> {
    use plotters::coord::ranged1d::Ranged;
    plotters::coord::types::RangedCoordf64::from(lo..hi).key_points(TICKS)
}

/// How one axis writes its tick labels: every label with the same number
/// of decimals, and in scientific notation (beyond 1e4 or below 1e-3 in
/// magnitude) with the same exponent, so that the labels of one axis read
/// alike and can be compared digit by digit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickFormat {
    /// Decimals of every label (of the mantissa, in scientific notation).
    pub decimals: usize,
    /// The common power of ten, in scientific notation (that of the
    /// largest tick in magnitude).
    pub exponent: Option<i32>,
}

impl TickFormat {
    /// The format of the ticks plotters draws on `lo..hi` ([`axis_ticks`]).
    pub fn for_axis(lo: f64, hi: f64) -> Self {
        Self::for_ticks(&axis_ticks(lo, hi))
    }

    /// The fewest decimals (at most 6) that write every tick to a millionth
    /// of their spacing, with the exponent of the largest one in magnitude
    /// where that is at least 1e4 or below 1e-3.
    pub fn for_ticks(ticks: &[f64]) -> Self {
        let magnitude = ticks.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let exponent = (magnitude >= 1e4 || (magnitude > 0.0 && magnitude < 1e-3))
            .then(|| magnitude.log10().floor() as i32);
        let scale = exponent.map_or(1.0, |e| 10f64.powi(e));
        let step = ticks
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .filter(|d| *d > 0.0)
            .fold(f64::INFINITY, f64::min);
        let step = if step.is_finite() {
            step
        } else if magnitude > 0.0 {
            magnitude
        } else {
            1.0
        };
        let tolerance = 1e-6 * step / scale;
        let decimals = (0..=6)
            .find(|&d| {
                let unit = 10f64.powi(d as i32);
                ticks.iter().all(|&v| {
                    let m = v / scale;
                    ((m * unit).round() / unit - m).abs() <= tolerance
                })
            })
            .unwrap_or(6);
        Self { decimals, exponent }
    }

    /// The label of `v`; never "-0".
    pub fn label(&self, v: f64) -> String {
        let decimals = self.decimals;
        let s = match self.exponent {
            Some(e) => {
                let m = v / 10f64.powi(e);
                let mantissa = format!("{m:.decimals$}");
                if mantissa
                    .trim_start_matches('-')
                    .chars()
                    .all(|c| c == '0' || c == '.')
                {
                    return "0".into();
                }
                format!("{mantissa}e{e}")
            }
            None => format!("{v:.decimals$}"),
        };
        // "-0.00" is zero.
        if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
            s[1..].to_string()
        } else {
            s
        }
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
const CAPTION_SIZE: f64 = 15.0;
const LEGEND_SIZE: f64 = 12.0;
const TICK_SIZE: f64 = 12.0;
/// Space around a panel's axes and above its caption (px).
const MARGIN: u32 = 8;
/// Height of a panel's caption line (px).
const CAPTION_H: u32 = 20;
/// Height of one row of a legend (px).
pub const LEGEND_ROW_H: u32 = 18;
/// Space under a legend's last row (px).
const LEGEND_PAD: u32 = 4;
/// A legend entry's sample (line, cross or dot) and the gap to its text (px).
pub const LEGEND_SWATCH_W: u32 = 32;
/// Space between two entries of a legend row (px).
pub const LEGEND_GAP: u32 = 20;

/// The width in pixels of `text` in the embedded sans-serif at `size` px,
/// as the renderer lays it out (the estimate [`text_width`] if the font
/// cannot measure it).
fn measured_width(text: &str, size: f64) -> u32 {
    register_font();
    ("sans-serif", size)
        .into_font()
        .box_size(text)
        .map(|(w, _)| w)
        .unwrap_or_else(|_| text_width(text, size).ceil() as u32)
}

/// A panel's legend, laid out in rows above its axes: entries left to
/// right, a new row when the next entry would pass the axes' width, so
/// that it takes only the rows its entries need and covers no data.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LegendLayout {
    /// Per entry: its left edge (px from the axes' left edge) and its row.
    pub slots: Vec<(u32, u32)>,
    /// Per entry: its width (sample and text, px).
    pub widths: Vec<u32>,
    /// The rows used (0 without entries).
    pub rows: u32,
}

impl LegendLayout {
    /// Lays out entries whose texts are `text_widths` px wide in rows at
    /// most `width` px wide (an entry wider than that alone on its row).
    pub fn new(text_widths: &[u32], width: u32) -> Self {
        let widths: Vec<u32> = text_widths.iter().map(|w| LEGEND_SWATCH_W + w).collect();
        let mut slots = Vec::with_capacity(widths.len());
        let (mut x, mut row) = (0u32, 0u32);
        for &w in &widths {
            if x > 0 && x + w > width {
                row += 1;
                x = 0;
            }
            slots.push((x, row));
            x += w + LEGEND_GAP;
        }
        let rows = if widths.is_empty() { 0 } else { row + 1 };
        Self {
            slots,
            widths,
            rows,
        }
    }

    /// The height the legend reserves above the axes: its rows and a pad
    /// under the last (px; 0 without entries).
    pub fn height(&self) -> u32 {
        if self.rows == 0 {
            0
        } else {
            self.rows * LEGEND_ROW_H + LEGEND_PAD
        }
    }
}

/// Where a panel's parts go in an area `width` px wide: on top its caption
/// and legend ([`LegendLayout`], aligned with the axes), below them the
/// axes with their tick labels, over the whole width.
#[derive(Debug, Clone, PartialEq)]
pub struct PanelLayout {
    /// The axes' ranges: x, then y (padded).
    pub ranges: ((f64, f64), (f64, f64)),
    /// The format of the x and y tick labels.
    pub ticks: (TickFormat, TickFormat),
    /// Width of the y tick labels and the y axis' title (px).
    pub y_label_width: u32,
    /// Left edge of the axes, and so of the legend (px).
    pub axes_left: u32,
    /// Width of the axes, and so the legend's (px).
    pub axes_width: u32,
    /// Space right of the axes (px): the margin, or half the last x tick
    /// label if that is wider.
    pub right_margin: u32,
    /// The legend.
    pub legend: LegendLayout,
    /// Height of the caption and the legend above the axes (px).
    pub head_height: u32,
    /// Width of the panel (px).
    pub width: u32,
}

impl PanelLayout {
    /// The layout of `panel` alone in an area `width` px wide.
    pub fn new(panel: &Panel, width: u32) -> Self {
        let ranges = ranges(panel);
        let ((x0, x1), (y0, y1)) = ranges;
        let ticks = (TickFormat::for_axis(x0, x1), TickFormat::for_axis(y0, y1));
        // The y tick labels (an over-estimate of their width), the tick
        // marks and the rotated axis title.
        let y_label_width = axis_ticks(y0, y1)
            .iter()
            .map(|&v| text_width(&ticks.1.label(v), TICK_SIZE))
            .fold(0.0, f64::max) as u32
            + 34;
        // The last x tick label is centred on its tick, which may be the
        // axes' right edge: room for its right half.
        let last_x_label = axis_ticks(x0, x1)
            .last()
            .map_or(0, |&v| measured_width(&ticks.0.label(v), TICK_SIZE));
        let right_margin = MARGIN.max(last_x_label / 2 + MARGIN / 2);
        let texts: Vec<u32> = panel
            .series
            .iter()
            .map(|s| measured_width(&legend_text(s), LEGEND_SIZE))
            .collect();
        let mut layout = Self {
            ranges,
            ticks,
            y_label_width,
            axes_left: 0,
            axes_width: 0,
            right_margin,
            legend: LegendLayout::new(&texts, 0),
            head_height: 0,
            width,
        };
        layout.place(y_label_width);
        layout
    }

    /// Places the axes `y_label_width` px right of the margin, and the
    /// legend above them.
    fn place(&mut self, y_label_width: u32) {
        self.y_label_width = y_label_width;
        self.axes_left = MARGIN + y_label_width;
        self.axes_width = self
            .width
            .saturating_sub(self.axes_left + self.right_margin);
        let texts: Vec<u32> = self
            .legend
            .widths
            .iter()
            .map(|w| w - LEGEND_SWATCH_W)
            .collect();
        self.legend = LegendLayout::new(&texts, self.axes_width);
        self.head_height = MARGIN + CAPTION_H + self.legend.height();
    }
}

/// The layouts of a figure's panels in areas `widths` px wide: every
/// panel with the widest y labels among them and the tallest head (caption
/// and legend), so that the axes of a column start at the same x, those of
/// a row at the same y, and all are equally tall, even where one panel's
/// tick labels are wider or its legend needs a row more.
pub fn figure_layouts(panels: &[Panel], widths: &[u32]) -> Vec<PanelLayout> {
    let mut layouts: Vec<PanelLayout> = panels
        .iter()
        .zip(widths)
        .map(|(panel, &width)| PanelLayout::new(panel, width))
        .collect();
    let y_labels = layouts.iter().map(|l| l.y_label_width).max().unwrap_or(0);
    for l in &mut layouts {
        l.place(y_labels);
    }
    let tallest = layouts.iter().map(|l| l.head_height).max().unwrap_or(0);
    for l in &mut layouts {
        l.head_height = tallest;
    }
    layouts
}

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
    let widths: Vec<u32> = areas.iter().map(|a| a.dim_in_pixel().0).collect();
    let layouts = figure_layouts(&fig.panels, &widths);
    for ((area, panel), layout) in areas.iter().zip(&fig.panels).zip(&layouts) {
        draw_panel(area, panel, layout, &fig.x_label)?;
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

/// One panel ([`PanelLayout`]): the caption, the legend in rows above the
/// axes (never on the data), the axes, every line clipped to them.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    layout: &PanelLayout,
    x_label: &str,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    let ((x0, x1), (y0, y1)) = layout.ranges;
    let (head, body) = area.split_vertically(layout.head_height);
    head.draw_text(
        &panel.title,
        &("sans-serif", CAPTION_SIZE)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Top)),
        (
            (layout.axes_left + layout.axes_width / 2) as i32,
            MARGIN as i32,
        ),
    )
    .map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&body)
        .margin(MARGIN)
        .margin_top(4)
        .margin_right(layout.right_margin)
        .x_label_area_size(36)
        .y_label_area_size(layout.y_label_width)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    let (xt, yt) = layout.ticks;
    let xf = |v: &f64| xt.label(*v);
    let yf = |v: &f64| yt.label(*v);
    chart
        .configure_mesh()
        .x_labels(TICKS)
        .y_labels(TICKS)
        .x_desc(x_label)
        .y_desc(&panel.y_label)
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .label_style(("sans-serif", TICK_SIZE))
        .light_line_style(RGBColor(235, 235, 235))
        // One light line between two labelled ones: plotters' default of
        // up to ten shades a narrow panel grey (Fig. 6's at 1850 / 3 px).
        .max_light_lines(LIGHT_LINES)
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
    // The legend, in rows between the caption and the axes.
    let top = (MARGIN + CAPTION_H) as i32;
    for (s, &(x, row)) in panel.series.iter().zip(&layout.legend.slots) {
        let x = (layout.axes_left + x) as i32;
        let y = top + (row * LEGEND_ROW_H + LEGEND_ROW_H / 2) as i32;
        let color = s.color;
        if s.markers {
            head.draw(&Circle::new((x + 12, y), 3, color.filled()))
                .map_err(|e| e.to_string())?;
        } else if s.end_note.is_some() {
            head.draw(&PathElement::new(
                vec![(x, y), (x + 20, y)],
                color.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
            head.draw(&Cross::new((x + 20, y), 4, color.stroke_width(2)))
                .map_err(|e| e.to_string())?;
        } else if s.dashed {
            head.draw(&PathElement::new(vec![(x, y), (x + 6, y)], color))
                .map_err(|e| e.to_string())?;
            head.draw(&PathElement::new(vec![(x + 12, y), (x + 20, y)], color))
                .map_err(|e| e.to_string())?;
        } else {
            head.draw(&PathElement::new(
                vec![(x, y), (x + 20, y)],
                color.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
        }
        head.draw_text(
            &legend_text(s),
            &("sans-serif", LEGEND_SIZE)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Center)),
            (x + LEGEND_SWATCH_W as i32, y),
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
    let label = cell_label;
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

/// A heat map's tick at `c` on an axis of `vals`: at a cell centre (an
/// integer) its axis value as messages write numbers (1e300, not 301
/// digits), elsewhere nothing.
fn cell_label(vals: &[f64], c: f64) -> String {
    let i = c.round();
    if (c - i).abs() < 1e-6 && i >= 0.0 {
        vals.get(i as usize)
            .map(|v| armctl::input::number(*v))
            .unwrap_or_default()
    } else {
        String::new()
    }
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
    fn heat_map_cells_are_labelled_in_short_form() {
        // Was `{v}`: 1e300 in 301 digits under its cell.
        let vals = [0.5, 1e300, 1e-5, -2.0];
        let labels: Vec<String> = [0.0, 1.0, 2.0, 3.0, 1.5, 4.0, -1.0]
            .iter()
            .map(|c| cell_label(&vals, *c))
            .collect();
        assert_eq!(labels, ["0.5", "1e300", "1e-5", "-2", "", "", ""]);
    }

    #[test]
    fn tick_labels_of_an_axis_share_their_decimals_and_exponent_and_never_read_minus_zero() {
        let f = TickFormat::for_axis(-1.0, 1.0);
        assert_eq!(
            f,
            TickFormat {
                decimals: 1,
                exponent: None
            }
        );
        assert_eq!(f.label(-0.0), "0.0");
        assert_eq!(f.label(-1e-17), "0.0");
        assert_eq!(f.label(0.5), "0.5");
        // Ticks 0.01 apart: two decimals, zero included.
        let f = TickFormat::for_axis(-0.05, 0.05);
        assert_eq!(
            (f.label(0.02), f.label(0.0)),
            ("0.02".into(), "0.00".into())
        );
        assert_eq!(f.label(-0.0004), "0.00");
        // Integer ticks: no decimals, even where a tenth of the span is not
        // an integer (ticks 1 apart on a span of 8.4).
        assert_eq!(TickFormat::for_axis(-150.0, 150.0).label(50.0), "50");
        assert_eq!(TickFormat::for_axis(-4.2, 4.2).decimals, 0);
        // Ticks 0.25 apart need two decimals.
        assert_eq!(TickFormat::for_ticks(&[0.0, 0.25, 0.5]).decimals, 2);
        // Scientific notation with the largest tick's exponent on every label.
        let f = TickFormat::for_axis(0.0, 5e9);
        assert_eq!(f.exponent, Some(9));
        assert_eq!(
            (f.label(1.5e9), f.label(5e9)),
            ("1.5e9".into(), "5.0e9".into())
        );
        assert_eq!(f.label(0.0), "0");
        let f = TickFormat::for_axis(-1.05e5, 1.05e5);
        assert_eq!(
            (f.label(1e5), f.label(8e4)),
            ("1.0e5".into(), "0.8e5".into())
        );
        assert_eq!(TickFormat::for_axis(0.0, 0.0009).label(2e-4), "2e-4");
        // Neighbouring ticks differ, on narrow ranges far from zero too, and
        // every label of an axis has the same decimals.
        for (lo, hi) in [
            (-1.05e4, -5.5e3),
            (2.0, 7.2),
            (-0.38, 0.33),
            (-4.4e-4, 3.1e-4),
            (0.7, 2.4),
            (-2.6e5, 3.9e5),
        ] {
            let f = TickFormat::for_axis(lo, hi);
            let labels: Vec<String> = axis_ticks(lo, hi).iter().map(|&v| f.label(v)).collect();
            assert!(labels.len() >= 2, "{lo}..{hi}: {labels:?}");
            for w in labels.windows(2) {
                assert_ne!(w[0], w[1], "{lo}..{hi}: {labels:?}");
            }
            let decimals = |l: &str| {
                let mantissa = l.split('e').next().unwrap_or(l);
                mantissa.split('.').nth(1).map_or(0, str::len)
            };
            for l in labels.iter().filter(|l| *l != "0") {
                assert_eq!(decimals(l), f.decimals, "{lo}..{hi}: {labels:?}");
            }
        }
    }

    #[test]
    fn a_legend_takes_the_rows_its_entries_need_inside_the_axes_width() {
        // Everything fits in one row: one row, entries side by side.
        let l = LegendLayout::new(&[50, 60, 70], 600);
        assert_eq!(l.rows, 1);
        assert_eq!(l.height(), LEGEND_ROW_H + LEGEND_PAD);
        assert_eq!(l.slots[1], (50 + LEGEND_SWATCH_W + LEGEND_GAP, 0));
        // No entries: no strip.
        assert_eq!(LegendLayout::new(&[], 600).height(), 0);
        // Entries wrap only where the next would pass the width, and no two
        // overlap.
        let texts = [180, 200, 220, 40, 40, 300, 90];
        let width = 500;
        let l = LegendLayout::new(&texts, width);
        for (k, (&(x, row), &w)) in l.slots.iter().zip(&l.widths).enumerate() {
            assert!(x + w <= width, "entry {k} at {x} + {w} > {width}");
            assert!(row < l.rows);
            if k > 0 {
                let ((px, prow), pw) = (l.slots[k - 1], l.widths[k - 1]);
                if prow == row {
                    assert!(
                        px + pw + LEGEND_GAP <= x,
                        "entries {} and {k} overlap",
                        k - 1
                    );
                } else {
                    assert_eq!((x, row), (0, prow + 1));
                    assert!(px + pw + LEGEND_GAP + w > width, "entry {k} wrapped early");
                }
            }
        }
        assert_eq!(l.height(), l.rows * LEGEND_ROW_H + LEGEND_PAD);
    }

    /// A panel as Figs. 6-8 draw it: two runs that diverged, in the third
    /// of a 1850 px wide figure.
    fn friction_panel() -> Panel {
        let points: Vec<(f64, f64)> = (0..=200)
            .map(|k| (k as f64 / 100.0, (k as f64).sin()))
            .collect();
        Panel::new(
            "joint 1 friction",
            "F1 (N m)",
            vec![
                Series::line("estimate F_hat", points.clone(), PALETTE[0])
                    .stopped("diverged at 7.168 s", None),
                Series::line("friction F", points, PALETTE[1]).stopped("diverged at 7.168 s", None),
            ],
        )
    }

    #[test]
    fn the_legend_reserves_no_more_than_its_rows_and_the_axes_keep_the_panel_width() {
        let panel = friction_panel();
        let width = 1850 / 3;
        let layout = PanelLayout::new(&panel, width);
        // The axes span the panel but for the y labels and the margins: no
        // strip beside them (Figs. 6-8 lost about 40 % of their width to one).
        assert_eq!(
            layout.axes_left + layout.axes_width + layout.right_margin,
            width,
            "{layout:?}"
        );
        // Room for the right half of the last x tick label ("2.0"), not
        // more than a margin beyond it.
        let last = measured_width("2.0", TICK_SIZE);
        assert!(layout.right_margin >= last / 2 && layout.right_margin <= last / 2 + MARGIN);
        // The legend's reserved area is that of the rows its entries need:
        // at most their widths and the row gaps, plus one row's slack per
        // row, times the row height (and the pad), and it lies above the axes.
        let entries: u32 = layout.legend.widths.iter().map(|w| w + LEGEND_GAP).sum();
        let reserved = layout.axes_width * layout.legend.height();
        let bound = (entries + layout.legend.rows * layout.axes_width) * LEGEND_ROW_H
            + layout.axes_width * LEGEND_PAD;
        assert!(reserved <= bound, "{reserved} > {bound}: {layout:?}");
        assert_eq!(layout.legend.rows, 1, "{layout:?}");
        assert_eq!(
            layout.head_height,
            MARGIN + CAPTION_H + layout.legend.height()
        );
        for (&(x, _), &w) in layout.legend.slots.iter().zip(&layout.legend.widths) {
            assert!(x + w <= layout.axes_width, "{layout:?}");
        }
        // Measured text: an entry's width is that of its text as drawn.
        let text = measured_width("friction F (diverged at 7.168 s)", LEGEND_SIZE);
        assert!(text > 100 && text < 300, "{text}");
        assert_eq!(layout.legend.widths[1], LEGEND_SWATCH_W + text);
    }

    #[test]
    fn the_panels_of_a_figure_share_their_y_label_width_and_head_so_that_the_axes_line_up() {
        // Labels too wide for one row of the narrower panel: two rows there;
        // and y tick labels of different widths.
        let long =
            |k: usize| format!("q(0) = 0.{k} (diverged at 7.168 s; off scale: peak abs 5.2e9 N m)");
        let series = |n: usize, scale: f64| -> Vec<Series> {
            (0..n)
                .map(|k| Series::line(long(k), vec![(0.0, -scale), (1.0, scale)], PALETTE[k]))
                .collect()
        };
        let panels = [
            Panel::new("a", "y", series(1, 1.0)),
            Panel::new("b", "y", series(3, 1.05e5)),
        ];
        let alone: Vec<PanelLayout> = panels.iter().map(|p| PanelLayout::new(p, 700)).collect();
        assert!(alone[1].legend.rows > alone[0].legend.rows, "{alone:?}");
        assert!(alone[1].y_label_width > alone[0].y_label_width, "{alone:?}");
        let layouts = figure_layouts(&panels, &[700, 700]);
        for l in &layouts {
            assert_eq!(l.y_label_width, alone[1].y_label_width);
            assert_eq!(l.axes_left, layouts[0].axes_left);
            assert_eq!(l.head_height, MARGIN + CAPTION_H + alone[1].legend.height());
        }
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
