//! Figs. 3-10 of the paper, drawn from the runs of one design at one period.

use crate::runs::{find, period_label, runaway_time, Design, RunRecord, STUDY_PERIODS};
use crate::scenarios::PaperScenario;
use armctl::sim::{Trace, TraceRow};
use armctl_report::column;
use armctl_report::compare::OFF_SCALE;
use armctl_report::plot::{Figure, Panel, Series, PALETTE};
use plotters::style::RGBColor;

const BLACK: RGBColor = RGBColor(0, 0, 0);
const GREY: RGBColor = RGBColor(120, 120, 120);

/// The runs one set of Figs. 3-10 is drawn from, and how its files and
/// titles are named.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureSet {
    /// The design.
    pub design: Design,
    /// Its control period (s).
    pub period: f64,
    /// Whether the runs use the true velocity.
    pub true_velocity: bool,
    /// Appended to each figure's file name (`fig3-1ms`); empty for the main set.
    pub suffix: String,
    /// The figures' titles end with this, and the report's heading is it.
    pub tag: String,
}

/// The files one figure set was written to.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureFiles {
    /// The set's tag (the report's heading).
    pub tag: String,
    /// The set's file-name suffix.
    pub suffix: String,
    /// The figures' names without suffix and extension (`fig3`, ...).
    pub names: Vec<String>,
}

/// The sets of the report: the printed design at `fine` (the coarsest
/// period where it stays bounded, if `fine_bounded`) and at the finest
/// period with the true velocity, then at 1 ms, the exact law with the
/// barrier at 1 ms, and the repaired design at 1 ms.
pub fn figure_sets(fine: f64, fine_bounded: bool) -> Vec<FigureSet> {
    let finest = STUDY_PERIODS[0];
    let set = |design, period, true_velocity, suffix: String, tag: String| FigureSet {
        design,
        period,
        true_velocity,
        suffix,
        tag,
    };
    vec![
        set(
            Design::Printed,
            fine,
            false,
            String::new(),
            format!(
                "printed design at {}{}",
                period_label(fine),
                if fine_bounded {
                    " (finest studied period where it stays bounded)"
                } else {
                    " (diverges at every studied period)"
                }
            ),
        ),
        set(
            Design::Printed,
            finest,
            true,
            format!("-truevel-{}", period_label(finest).replace(' ', "")),
            format!(
                "printed design at {}, true velocity (ablation)",
                period_label(finest)
            ),
        ),
        set(
            Design::Printed,
            1e-3,
            false,
            "-1ms".to_string(),
            "printed design at 1 ms".to_string(),
        ),
        set(
            Design::ExactBarrier,
            1e-3,
            false,
            "-exact-barrier-1ms".to_string(),
            "exact law + barrier at 1 ms".to_string(),
        ),
        set(
            Design::Repaired,
            1e-3,
            false,
            "-repaired".to_string(),
            "repaired design at 1 ms".to_string(),
        ),
    ]
}

/// A run as a figure draws it: its legend, its trace, and when it diverged
/// ([`RunRecord::diverged_at`], the time the report's tables give: for a
/// run stopped by the plant, the sample after the last logged one).
pub type Drawn<'a> = (&'a str, &'a Trace, Option<f64>);

/// The traces of the set's runs on `scenarios` that happened, with their legends.
pub fn traces_of<'a>(
    runs: &'a [RunRecord],
    set: &FigureSet,
    scenarios: &[PaperScenario],
) -> Vec<Drawn<'a>> {
    scenarios
        .iter()
        .filter_map(|&scenario| {
            find(runs, set.design, set.period, set.true_velocity, scenario)
                .and_then(|r| r.trace().map(|t| (scenario.label(), t, r.diverged_at())))
        })
        .collect()
}

/// Figs. 3-10 of one set, named `fig3`..`fig10` (without the set's suffix).
pub fn set_figures(runs: &[RunRecord], set: &FigureSet) -> Vec<(String, Figure)> {
    let exp1 = traces_of(runs, set, &PaperScenario::EXPERIMENT_1);
    let exp2 = traces_of(runs, set, &PaperScenario::EXPERIMENT_2);
    figures(&exp1, &exp2, &set.tag)
}

/// When a figure's second panel starts: after the transient, where the
/// steady state is shown at its own scale.
pub const STEADY_FROM: f64 = 2.0;

/// The traces of one quantity, one line each. A run that diverged is drawn
/// up to its divergence and marked; if even its samples that set the scale
/// (see [`scale_until`]) peak above [`OFF_SCALE`] times the median of the
/// other lines' peaks over all their samples (their blow-ups included, so
/// that a run oscillating like the others is not singled out), it does
/// not set the scale at all: it is drawn clipped
/// and its peak is in the legend ("off scale: peak abs 5.2e9 N m"), as in
/// `compare`'s overlays.
fn overlay(traces: &[Drawn], unit: &str, f: impl Fn(&TraceRow) -> f64) -> Vec<Series> {
    let mut series = lines(traces, f);
    // The largest value of a line among its samples up to `until`.
    let peak = |s: &Series, until: f64| {
        s.points
            .iter()
            .filter(|&&(x, y)| x <= until && y.is_finite())
            .fold(0.0, |m: f64, p| m.max(p.1.abs()))
    };
    let peaks: Vec<f64> = series.iter().map(|s| peak(s, f64::INFINITY)).collect();
    for (k, s) in series.iter_mut().enumerate() {
        if s.end_note.is_none() {
            continue;
        }
        let mut others: Vec<f64> = peaks
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != k)
            .map(|(_, &p)| p)
            .collect();
        others.sort_by(f64::total_cmp);
        let Some(&median) = others.get(others.len() / 2) else {
            continue;
        };
        let scale_peak = peak(s, s.range_until.unwrap_or(f64::INFINITY));
        if scale_peak > OFF_SCALE * median {
            s.range_until = Some(f64::NEG_INFINITY);
            if let Some(note) = &mut s.end_note {
                *note = format!("{note}; off scale: peak abs {scale_peak:.1e} {unit}");
            }
        }
    }
    series
}

/// One line per trace, a diverged run's marked (see [`overlay`]).
fn lines(traces: &[Drawn], f: impl Fn(&TraceRow) -> f64) -> Vec<Series> {
    traces
        .iter()
        .enumerate()
        .map(|(k, &(label, t, diverged))| {
            stopped(
                Series::line(label, column(t, &f), PALETTE[k % PALETTE.len()]),
                t,
                diverged,
            )
        })
        .collect()
}

/// A figure of two rows (one per joint): one column, two when each joint
/// has its after-the-transient panel, three when it also has the friction
/// estimate's error.
fn fig(title: String, panels: Vec<Panel>) -> Figure {
    let columns = (panels.len() / 2).clamp(1, 3);
    Figure {
        title,
        x_label: "t (s)".into(),
        panels,
        columns,
        size: ([1000, 1400, 1850][columns - 1], 800),
    }
}

/// A run that diverged at `diverged` (s): marked with that time (the
/// tables'), its samples up to [`scale_until`] setting the scale.
fn stopped(s: Series, t: &Trace, diverged: Option<f64>) -> Series {
    match diverged {
        Some(at) => s.stopped(format!("diverged at {at:.3} s"), scale_until(t)),
        None => s,
    }
}

/// Up to when a diverged run's samples set the scale: its [`runaway_time`],
/// unless that comes within the first tenth of the run (then its samples'
/// percentiles do, see [`Series::stopped`]).
fn scale_until(t: &Trace) -> Option<f64> {
    runaway_time(t).filter(|&r| r > 0.1 * t.last_time())
}

/// Whether some trace reaches past the transient far enough for its own panel.
fn reaches_steady(traces: &[Drawn]) -> bool {
    traces
        .iter()
        .any(|(_, t, _)| t.last_time() > STEADY_FROM + 0.5)
}

/// The same panel from [`STEADY_FROM`] on, at the scale of that part, when
/// the traces reach past it.
fn steady(panel: &Panel) -> Option<Panel> {
    let end = panel
        .series
        .iter()
        .flat_map(|s| s.points.last().map(|p| p.0))
        .fold(f64::NEG_INFINITY, f64::max);
    (end > STEADY_FROM + 0.5).then(|| {
        let mut p = panel.clone();
        p.title = format!("{} from t = {STEADY_FROM} s", panel.title);
        p.x_range = Some((STEADY_FROM, end));
        // At the traces' own scale: the funnel's bounds do not set it.
        let is_bound = |s: &Series| s.label == "+sigma" || s.label == "-sigma";
        let mut largest = 0.0f64;
        for s in p.series.iter().filter(|s| !is_bound(s)) {
            let until = s.range_until.unwrap_or(f64::INFINITY);
            for &(x, y) in &s.points {
                if x >= STEADY_FROM && x <= until && y.is_finite() {
                    largest = largest.max(y.abs());
                }
            }
        }
        let mut sigma = f64::INFINITY;
        for s in p.series.iter_mut().filter(|s| is_bound(s)) {
            s.range_until = Some(f64::NEG_INFINITY);
            for &(x, y) in &s.points {
                if x >= STEADY_FROM && y.is_finite() {
                    sigma = sigma.min(y.abs());
                }
            }
        }
        if sigma.is_finite() && sigma > largest * 1.05 {
            p.title = format!("{} (+-sigma >= {sigma:.3} off scale)", p.title);
        }
        p
    })
}

/// Figs. 3-10 for one set of runs (Experiment 1 and 2 traces); a figure
/// whose traces are missing is left out. Errors, torques and friction have
/// two panels per joint: the whole run, and the run after the transient
/// at its own scale. A run that diverged is drawn up to its divergence,
/// marked with a cross and its time, and its blow-up does not set the scale
/// (only its samples before [`runaway_time`] do).
pub fn figures(exp1: &[Drawn], exp2: &[Drawn], tag: &str) -> Vec<(String, Figure)> {
    let mut out = Vec::new();
    let incomplete = |traces: &[Drawn]| traces.iter().any(|(_, _, diverged)| diverged.is_some());
    let label = |traces: &[Drawn]| {
        if incomplete(traces) && !tag.contains("diverges") {
            format!("{tag} (runs that diverged are drawn up to divergence)")
        } else {
            tag.to_string()
        }
    };
    let (tag_e1, tag_e2) = (label(exp1), label(exp2));
    let tag = tag_e1.as_str();
    // One row per joint: the whole run, then (if `two`) from STEADY_FROM on.
    let per_joint = |title: &str,
                     quantity: &str,
                     unit: &str,
                     traces: &[Drawn],
                     f: &dyn Fn(&TraceRow, usize) -> f64,
                     bounds: bool,
                     reference: bool,
                     two: bool| {
        let mut panels = Vec::new();
        // A second panel only where some run reaches past the transient.
        let two = two && reaches_steady(traces);
        for i in 0..2 {
            let mut s = overlay(traces, unit, |r| f(r, i));
            if bounds {
                if let Some((_, t, _)) = traces.iter().max_by_key(|(_, t, _)| t.len()) {
                    s.push(Series::dashed("+sigma", column(t, |r| r.sigma()), GREY));
                    s.push(Series::dashed("-sigma", column(t, |r| -r.sigma()), GREY));
                }
            }
            // The reference last, so that it is drawn over the traces.
            if reference {
                if let Some((_, t, _)) = traces.iter().max_by_key(|(_, t, _)| t.len()) {
                    s.push(Series::dashed(
                        format!("q_d{}", i + 1),
                        column(t, |r| r.qd(i)),
                        BLACK,
                    ));
                }
            }
            let panel = Panel::new(
                format!("joint {} {title}", i + 1),
                format!("{quantity}{} ({unit})", i + 1),
                s,
            );
            let second = if two { steady(&panel) } else { None };
            panels.push(panel);
            if let Some(second) = second {
                panels.push(second);
            }
        }
        panels
    };
    if !exp1.is_empty() {
        out.push((
            "fig3".into(),
            fig(
                format!("Fig. 3 tracking performance\n{tag}"),
                per_joint(
                    "position",
                    "q",
                    "rad",
                    exp1,
                    &|r, i| r.q(i),
                    false,
                    true,
                    false,
                ),
            ),
        ));
        out.push((
            "fig4".into(),
            fig(
                format!("Fig. 4 tracking errors\n{tag}"),
                per_joint(
                    "error e = q_d - q",
                    "e",
                    "rad",
                    exp1,
                    &|r, i| r.error(i),
                    true,
                    false,
                    true,
                ),
            ),
        ));
        out.push((
            "fig5".into(),
            fig(
                format!("Fig. 5 control input\n{tag}"),
                per_joint(
                    "torque",
                    "tau",
                    "N m",
                    exp1,
                    &|r, i| r.tau(i),
                    false,
                    false,
                    true,
                ),
            ),
        ));
        for (k, &(label, t, diverged)) in exp1.iter().enumerate() {
            let mut panels = Vec::new();
            for i in 0..2 {
                let stopped = |s: Series| stopped(s, t, diverged);
                let panel = Panel::new(
                    format!("joint {} friction", i + 1),
                    format!("F{} (N m)", i + 1),
                    // The friction last, so that it is drawn over its estimate.
                    vec![
                        stopped(Series::line(
                            "estimate F_hat",
                            column(t, |r| r.friction_est(i)),
                            PALETTE[0],
                        )),
                        stopped(Series::line(
                            "friction F",
                            column(t, |r| r.friction(i)),
                            PALETTE[1],
                        )),
                    ],
                );
                let second = steady(&panel);
                panels.push(panel);
                if let Some(second) = second {
                    // The estimate's error at its own scale: where F_hat
                    // follows F, it is drawn under F and cannot be seen.
                    let mut error = Panel::new(
                        format!("joint {} error F - F_hat from t = {STEADY_FROM} s", i + 1),
                        format!("F{0} - F_hat{0} (N m)", i + 1),
                        vec![stopped(Series::line(
                            "F - F_hat",
                            column(t, |r| r.friction(i) - r.friction_est(i)),
                            PALETTE[2],
                        ))],
                    );
                    error.x_range = second.x_range;
                    panels.push(second);
                    panels.push(error);
                }
            }
            out.push((
                format!("fig{}", 6 + k),
                fig(
                    format!("Fig. {} friction and compensation, {label}\n{tag}", 6 + k),
                    panels,
                ),
            ));
        }
    }
    if !exp2.is_empty() {
        out.push((
            "fig9".into(),
            fig(
                format!("Fig. 9 tracking errors, Experiment 2\n{tag_e2}"),
                per_joint(
                    "error e = q_d - q",
                    "e",
                    "rad",
                    exp2,
                    &|r, i| r.error(i),
                    true,
                    false,
                    true,
                ),
            ),
        ));
        out.push((
            "fig10".into(),
            fig(
                format!("Fig. 10 control input, Experiment 2\n{tag_e2}"),
                per_joint(
                    "torque",
                    "tau",
                    "N m",
                    exp2,
                    &|r, i| r.tau(i),
                    false,
                    false,
                    true,
                ),
            ),
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1 ms trace of `tau1` values (every other signal zero).
    fn trace(tau1: &[f64]) -> Trace {
        let mut t = Trace::with_capacity(2, tau1.len());
        let names = t.column_names();
        let (it, itau) = (
            names.iter().position(|c| c == "t").unwrap(),
            names.iter().position(|c| c == "tau1").unwrap(),
        );
        for (k, &tau) in tau1.iter().enumerate() {
            let mut row = vec![0.0; names.len()];
            row[it] = k as f64 * 1e-3;
            row[itau] = tau;
            t.push(&TraceRow::from_values(2, &row));
        }
        t
    }

    #[test]
    fn every_figure_gives_its_axes_the_panel_width_and_its_legends_at_most_two_rows() {
        // Three diverged runs of Experiment 1 long enough for the
        // after-the-transient panels: Figs. 3-8 with their longest legends.
        let wave: Vec<f64> = (0..3000).map(|k| 100.0 * (k as f64 * 0.05).sin()).collect();
        let t = trace(&wave);
        let runs: Vec<Drawn> = vec![
            ("q(0) = 0", &t, Some(2.999)),
            ("q(0) = 0.2", &t, Some(2.999)),
            ("q(0) = 0.5", &t, Some(2.999)),
        ];
        let figs = figures(&runs, &runs, "printed design at 10 us");
        assert_eq!(figs.len(), 8);
        for (name, f) in &figs {
            let width = f.size.0 / f.columns as u32;
            let widths = vec![width; f.panels.len()];
            for l in armctl_report::plot::figure_layouts(&f.panels, &widths) {
                // No strip beside the axes: they span the panel but for the
                // y labels and the margins.
                assert!(
                    l.axes_width + l.y_label_width + 40 >= width,
                    "{name}: axes {} of {width} px",
                    l.axes_width
                );
                assert!(l.legend.rows <= 2, "{name}: {} legend rows", l.legend.rows);
            }
        }
    }

    #[test]
    fn a_diverged_run_far_above_the_others_is_drawn_off_scale_with_the_tables_time() {
        let wave: Vec<f64> = (0..600).map(|k| 100.0 * (k as f64 * 0.05).sin()).collect();
        let mut spike = vec![10.0; 13];
        spike[12] = -5.2e9;
        let (a, b, c) = (trace(&wave), trace(&wave[..150]), trace(&spike));
        // The short run's status says 0.013 s, one sample after its last row.
        let runs: Vec<Drawn> = vec![
            ("a", &a, Some(0.609)),
            ("b", &b, Some(0.148)),
            ("c", &c, Some(0.013)),
        ];
        let s = overlay(&runs, "N m", |r| r.tau(0));
        let note = s[2].end_note.as_deref().unwrap();
        assert_eq!(note, "diverged at 0.013 s; off scale: peak abs 5.2e9 N m");
        assert_eq!(s[2].range_until, Some(f64::NEG_INFINITY));
        // The others keep their notes and set the scale.
        assert_eq!(s[0].end_note.as_deref(), Some("diverged at 0.609 s"));
        assert_eq!(s[1].end_note.as_deref(), Some("diverged at 0.148 s"));
        assert_ne!(s[1].range_until, Some(f64::NEG_INFINITY));
        // Runs of comparable size are not off scale.
        let s = overlay(&runs[..2], "N m", |r| r.tau(0));
        assert!(s
            .iter()
            .all(|x| !x.end_note.as_deref().unwrap().contains("off")));
    }
}
