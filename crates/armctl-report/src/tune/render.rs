//! `tuning.csv`, the convergence figures and `report.md` of `armctl tune`.

use super::{has_funnel, CaseRun, Tuned};
use crate::plot::{Figure, Panel, Series, PALETTE};
use armctl::input::{number, rounded};
use armctl::scenario::tuning::{metric_value, Tuning};
use std::fmt::Write as _;

/// The cost of the tuned values over the training cases (their mean).
pub fn train_cost(t: &Tuned) -> f64 {
    mean(t.train.iter().map(|r| r.cost.total))
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// One row per evaluation: controller, evaluation, generation, every
/// controller's parameters (empty where a controller has no such key), the
/// cost, its weighted terms and its penalties.
pub fn csv(tuning: &Tuning, tuned: &[Tuned]) -> String {
    let mut keys: Vec<&str> = Vec::new();
    for t in tuned {
        for p in &t.parameters {
            if !keys.contains(&p.key.as_str()) {
                keys.push(&p.key);
            }
        }
    }
    let mut s = String::from("controller,evaluation,generation");
    for k in &keys {
        let _ = write!(s, ",{k}");
    }
    s.push_str(",cost");
    for term in &tuning.spec.objective.terms {
        let _ = write!(s, ",{}_term", term.metric);
    }
    s.push_str(",diverged_penalty,funnel_penalty,torque_penalty\n");
    for t in tuned {
        for (i, r) in t.records.iter().enumerate() {
            let _ = write!(s, "{},{i},{}", t.name, r.evaluation.generation);
            for k in &keys {
                match t.parameters.iter().position(|p| p.key == *k) {
                    Some(j) => {
                        let _ = write!(s, ",{:?}", r.values[j]);
                    }
                    None => s.push(','),
                }
            }
            let _ = write!(s, ",{:?}", r.cost.total);
            for x in &r.cost.terms {
                let _ = write!(s, ",{x:?}");
            }
            let _ = writeln!(
                s,
                ",{:?},{:?},{:?}",
                r.cost.diverged, r.cost.funnel, r.cost.torque
            );
        }
    }
    s
}

/// The best cost so far as a staircase through the evaluations `pts`
/// (x, cost): it holds its value until an evaluation improves on it, then
/// drops there (a vertical step at that x), instead of a sloped line
/// between evaluations that no evaluation supports.
pub fn best_so_far_steps(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(2 * pts.len());
    let mut best = f64::INFINITY;
    for &(x, c) in pts {
        if c < best {
            if best.is_finite() {
                out.push((x, best));
            }
            best = c;
        }
        if best.is_finite() {
            out.push((x, best));
        }
    }
    out
}

/// log10 of the cost against evaluations, with the best so far and the
/// rule's values (costs span decades: penalised runs cost 10^2 to 10^3).
pub fn convergence(t: &Tuned) -> Figure {
    let lg = |c: f64| c.max(1e-12).log10();
    let pts: Vec<(f64, f64)> = t
        .records
        .iter()
        .enumerate()
        .map(|(i, r)| ((i + 1) as f64, lg(r.cost.total)))
        .collect();
    let line = best_so_far_steps(&pts);
    let rule = pts.first().map_or(f64::NAN, |p| p.1);
    let panel = Panel::new(
        format!("{}: cost of each evaluation", t.name),
        "log10(cost)",
        vec![
            Series::points("evaluation", pts.clone(), PALETTE[0]),
            Series::line("best so far", line, PALETTE[1]),
            Series::dashed(
                "rule's values",
                vec![(1.0, rule), (pts.len().max(2) as f64, rule)],
                PALETTE[3],
            ),
        ],
    );
    Figure {
        title: format!("armctl tune: convergence of {}", t.name),
        x_label: "evaluation".into(),
        panels: vec![panel],
        columns: 1,
        size: (900, 520),
    }
}

/// The columns of the results tables.
struct Row {
    name: String,
    rule_cost: f64,
    cost: f64,
    metrics: Vec<f64>,
    completed: usize,
    total: usize,
}

const METRICS: [&str; 5] = [
    "rms",
    "max_error_after_transient",
    "torque_variation",
    "peak_torque",
    "time_outside_bound",
];

fn row(name: &str, rule: f64, runs: &[CaseRun]) -> Row {
    let done: Vec<&CaseRun> = runs
        .iter()
        .filter(|r| r.metrics.as_ref().is_some_and(|m| m.completed))
        .collect();
    Row {
        name: name.to_string(),
        rule_cost: rule,
        cost: mean(runs.iter().map(|r| r.cost.total)),
        metrics: METRICS
            .iter()
            .map(|m| {
                mean(
                    done.iter()
                        .map(|r| metric_value(r.metrics.as_ref().unwrap(), m).unwrap_or(f64::NAN)),
                )
            })
            .collect(),
        completed: done.len(),
        total: runs.len(),
    }
}

fn table(r: &mut String, rows: &[Row], rule_label: &str) {
    let _ = writeln!(
        r,
        "| controller | cost ({rule_label}) | cost (tuned) | {} | completed |",
        METRICS.join(" | ")
    );
    let _ = writeln!(r, "|---|---|---|{}---|", "---|".repeat(METRICS.len()));
    let all_done = |x: &Row| x.completed == x.total;
    // The best value of a column, NaN when several rows share it: a tie is
    // no win, so nothing is bold then (as in `armctl compare`).
    let best = |f: &dyn Fn(&Row) -> f64, only_done: bool| {
        let values: Vec<f64> = rows
            .iter()
            .filter(|x| !only_done || all_done(x))
            .map(f)
            .filter(|v| v.is_finite())
            .collect();
        let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
        if values.iter().filter(|&&v| v == lo).count() == 1 {
            lo
        } else {
            f64::NAN
        }
    };
    let cell = |v: f64, b: f64, ok: bool| {
        if !v.is_finite() {
            "-".to_string()
        } else if ok && v == b {
            format!("**{v:.3e}**")
        } else {
            format!("{v:.3e}")
        }
    };
    let b_rule = best(&|x| x.rule_cost, false);
    let b_cost = best(&|x| x.cost, false);
    let b_m: Vec<f64> = (0..METRICS.len())
        .map(|k| best(&|x: &Row| x.metrics[k], true))
        .collect();
    for x in rows {
        let _ = write!(
            r,
            "| {} | {} | {} |",
            x.name,
            cell(x.rule_cost, b_rule, true),
            cell(x.cost, b_cost, true)
        );
        for (k, v) in x.metrics.iter().enumerate() {
            let _ = write!(r, " {} |", cell(*v, b_m[k], all_done(x)));
        }
        let _ = writeln!(r, " {}/{} |", x.completed, x.total);
    }
}

fn list(items: &[String]) -> String {
    if items.is_empty() {
        "none".into()
    } else {
        items.join(", ")
    }
}

/// `report.md`.
pub fn report(tuning: &Tuning, tuned: &[Tuned], budget: usize) -> String {
    let o = &tuning.spec.objective;
    let c = &o.constraints;
    let mut r = String::new();
    let _ = writeln!(r, "# Tuning on `{}`\n", tuning.source);
    if !tuning.spec.description.is_empty() {
        let _ = writeln!(r, "{}\n", tuning.spec.description);
    }
    let dim = tuned
        .iter()
        .map(|t| format!("{} {}", t.name, t.parameters.len()))
        .collect::<Vec<_>>();
    let _ = writeln!(
        r,
        "Every controller was tuned by the same CMA-ES (docs/TUNING.md) with the same budget of {budget} evaluations, the first of them its rule's values (`armctl compare`'s gains), the same seed ({}), sigma0 = {} in unit-box coordinates, on the same objective and the same {} training case(s): {}. Parameters per controller: {}.\n",
        tuning.spec.seed,
        number(tuning.spec.sigma0),
        tuning.train.len(),
        tuning.train.iter().map(|c| format!("`{}` ({})", c.name, c.file)).collect::<Vec<_>>().join(", "),
        dim.join(", ")
    );
    let terms: Vec<String> = o
        .terms
        .iter()
        .map(|t| format!("{} x {}", number(t.weight), t.metric))
        .collect();
    let _ = writeln!(
        r,
        "Cost of one run: {} (per-joint metrics averaged over the joints), plus {} x time_outside_bound (s) for the designs with a funnel{}, plus {} x sum_i max(0, peak_torque_i / limit_i - 1) with limit {}; a run that does not complete costs {} x (2 - t_end / duration) instead. The cost of an evaluation is the mean over the training cases.\n",
        terms.join(" + "),
        number(c.funnel),
        if c.funnel_for_all { " (here: every controller)" } else { " (ftsm and the FAFTPC variants)" },
        number(c.torque),
        c.torque_limit.as_ref().map_or("none".to_string(), |l| format!("{l:?} N m")),
        number(c.diverged)
    );
    let _ = writeln!(r, "## Tuned parameters\n");
    let _ = writeln!(
        r,
        "| controller | parameter | rule | tuned | low | high | scale |"
    );
    let _ = writeln!(r, "|---|---|---|---|---|---|---|");
    for t in tuned {
        for (p, v) in t.parameters.iter().zip(&t.values) {
            let _ = writeln!(
                r,
                "| {} | `{}` | {} | {} | {} | {} | {} |",
                t.name,
                p.key,
                rounded(p.rule, 4),
                rounded(*v, 4),
                number(p.bound.low),
                number(p.bound.high),
                p.bound.scale.name()
            );
        }
    }
    let _ = writeln!(
        r,
        "\n## Training cases\n\nMean over the training cases; metrics are means over the runs that completed (docs/METRICS.md), best per column in **bold** (metrics among controllers that completed every case; a value two controllers share is bold nowhere: a tie is no win).\n"
    );
    let train_rows: Vec<Row> = tuned
        .iter()
        .map(|t| row(&t.name, t.records[0].cost.total, &t.train))
        .collect();
    table(&mut r, &train_rows, "rule");
    let test_rows: Vec<Row> = tuned
        .iter()
        .map(|t| {
            row(
                &t.name,
                mean(t.test_rule.iter().map(|x| x.cost.total)),
                &t.test,
            )
        })
        .collect();
    if !tuning.test.is_empty() {
        let _ = writeln!(
            r,
            "\n## Held-out cases\n\n{} case(s), none used in tuning: {}. Mean over the cases, as above.\n",
            tuning.test.len(),
            tuning.test.iter().map(|c| format!("`{}` ({})", c.name, c.file)).collect::<Vec<_>>().join(", ")
        );
        table(&mut r, &test_rows, "rule");
        let _ = writeln!(
            r,
            "\nCost of the tuned values per held-out case (lowest in **bold**, unless shared):\n"
        );
        let _ = writeln!(
            r,
            "| controller | {} |",
            tuning
                .test
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(" | ")
        );
        let _ = writeln!(r, "|---|{}", "---|".repeat(tuning.test.len()));
        for t in tuned {
            let _ = write!(r, "| {} |", t.name);
            for (k, run) in t.test.iter().enumerate() {
                let lo = tuned
                    .iter()
                    .map(|u| u.test[k].cost.total)
                    .fold(f64::INFINITY, f64::min);
                let tied = tuned.iter().filter(|u| u.test[k].cost.total == lo).count() > 1;
                let v = run.cost.total;
                let note = if run.status == "completed" {
                    String::new()
                } else {
                    format!(" ({})", run.status.split(": ").next().unwrap_or(""))
                };
                if v == lo && !tied {
                    let _ = write!(r, " **{v:.3e}**{note} |");
                } else {
                    let _ = write!(r, " {v:.3e}{note} |");
                }
            }
            let _ = writeln!(r);
        }
    }
    let _ = writeln!(r, "\n## Reading\n");
    let _ = writeln!(r, "{}", reading(tuning, tuned, &train_rows, &test_rows));
    r
}

fn reading(tuning: &Tuning, tuned: &[Tuned], train: &[Row], test: &[Row]) -> String {
    let mut out = Vec::new();
    let lowered: Vec<String> = train
        .iter()
        .filter(|x| x.cost < x.rule_cost)
        .map(|x| {
            format!(
                "{} ({} to {})",
                x.name,
                rounded(x.rule_cost, 3),
                rounded(x.cost, 3)
            )
        })
        .collect();
    let kept: Vec<String> = train
        .iter()
        .filter(|x| x.cost >= x.rule_cost)
        .map(|x| x.name.clone())
        .collect();
    out.push(format!(
        "On the training case(s), tuning lowered the cost of: {}. The rule's values stayed the best found for: {}.",
        list(&lowered),
        list(&kept)
    ));
    if tuning.test.is_empty() {
        out.push("There are no held-out cases: the tuned values are not tested on cases they were not tuned on.".into());
        return out.join("\n\n");
    }
    let mut ranked: Vec<&Row> = test.iter().collect();
    ranked.sort_by(|a, b| a.cost.total_cmp(&b.cost));
    out.push(format!(
        "On the {} held-out case(s), mean cost of the tuned values, lowest first: {}.",
        tuning.test.len(),
        ranked
            .iter()
            .map(|x| format!("{} ({})", x.name, rounded(x.cost, 3)))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    if let Some(r) = test
        .iter()
        .min_by(|a, b| a.rule_cost.total_cmp(&b.rule_cost))
    {
        out.push(format!(
            "With their rule's values instead, the lowest mean held-out cost is {}'s ({}).",
            r.name,
            rounded(r.rule_cost, 3)
        ));
    }
    let better: Vec<String> = test
        .iter()
        .filter(|x| x.cost < x.rule_cost)
        .map(|x| x.name.clone())
        .collect();
    let worse: Vec<String> = test
        .iter()
        .filter(|x| x.cost > x.rule_cost)
        .map(|x| x.name.clone())
        .collect();
    out.push(format!(
        "Against their rule's values on the held-out cases, the tuned values have a lower mean cost for: {}; a higher one for: {}.",
        list(&better),
        list(&worse)
    ));
    let incomplete: Vec<String> = tuned
        .iter()
        .flat_map(|t| {
            t.test
                .iter()
                .filter(|r| r.status != "completed")
                .map(move |r| {
                    format!(
                        "{} on {} ({})",
                        t.name,
                        r.case,
                        r.status.split(": ").next().unwrap_or("")
                    )
                })
        })
        .collect();
    out.push(if incomplete.is_empty() {
        "Every held-out run of the tuned values completed.".to_string()
    } else {
        format!(
            "Held-out runs of the tuned values that did not complete: {}.",
            incomplete.join(", ")
        )
    });
    if tuning.spec.objective.constraints.torque_limit.is_some() {
        let over: Vec<String> = tuned
            .iter()
            .flat_map(|t| {
                t.test
                    .iter()
                    .filter(|r| r.cost.torque > 0.0)
                    .map(move |r| format!("{} on {}", t.name, r.case))
            })
            .collect();
        out.push(format!(
            "Held-out runs of the tuned values above the torque limit: {}.",
            list(&over)
        ));
    }
    let outside: Vec<String> = tuned
        .iter()
        .filter(|t| has_funnel(&t.name))
        .flat_map(|t| {
            t.test
                .iter()
                .filter(|r| r.cost.funnel > 0.0)
                .map(move |r| format!("{} on {}", t.name, r.case))
        })
        .collect();
    if tuned.iter().any(|t| has_funnel(&t.name)) {
        out.push(format!(
            "Held-out runs of a design with a funnel that left it: {}.",
            list(&outside)
        ));
    }
    if let Some(k) = test.iter().position(|x| x.name == "faftpc-repaired") {
        if test.len() > 1 {
            let me = &test[k];
            let t = &tuned[k];
            let cases_won: Vec<String> = (0..tuning.test.len())
                .filter(|&c| {
                    let v = t.test[c].cost.total;
                    tuned
                        .iter()
                        .all(|u| u.name == t.name || v < u.test[c].cost.total)
                })
                .map(|c| tuning.test[c].name.clone())
                .collect();
            out.push(format!(
                "Tuned equally, faftpc-repaired has the lowest cost of all on {} of the {} held-out cases ({}); its mean held-out cost ranks {} of {}.",
                cases_won.len(),
                tuning.test.len(),
                list(&cases_won),
                ranked.iter().position(|x| x.name == me.name).unwrap_or(0) + 1,
                ranked.len()
            ));
            if let Some(c) = (0..tuning.test.len())
                .max_by(|&a, &b| t.test[a].cost.total.total_cmp(&t.test[b].cost.total))
            {
                let (lo, by) = tuned
                    .iter()
                    .map(|u| (u.test[c].cost.total, u.name.as_str()))
                    .fold((f64::INFINITY, ""), |a, x| if x.0 < a.0 { x } else { a });
                out.push(if by == t.name {
                    format!(
                        "Its highest held-out cost is on {} ({}, still the lowest there).",
                        tuning.test[c].name,
                        rounded(t.test[c].cost.total, 3)
                    )
                } else {
                    format!(
                        "Its highest held-out cost is on {} ({}; the lowest there: {by}, {}).",
                        tuning.test[c].name,
                        rounded(t.test[c].cost.total, 3),
                        rounded(lo, 3)
                    )
                });
            }
            if me.completed == me.total {
                let mut wins = Vec::new();
                let mut losses = Vec::new();
                for (m, name) in METRICS.iter().enumerate() {
                    let others: Vec<&Row> = test
                        .iter()
                        .filter(|x| {
                            x.name != me.name && x.completed == x.total && x.metrics[m].is_finite()
                        })
                        .collect();
                    let Some(b) = others
                        .iter()
                        .min_by(|a, b| a.metrics[m].total_cmp(&b.metrics[m]))
                    else {
                        continue;
                    };
                    if me.metrics[m] <= b.metrics[m] {
                        wins.push(name.to_string());
                    } else {
                        let best: Vec<&str> = others
                            .iter()
                            .filter(|x| x.metrics[m] == b.metrics[m])
                            .map(|x| x.name.as_str())
                            .collect();
                        losses.push(if best.len() == 1 {
                            format!("{name} (best {})", best[0])
                        } else {
                            format!("{name} (tied best {})", best.join(" and "))
                        });
                    }
                }
                out.push(format!(
                    "On the held-out means, among the controllers that completed every held-out case, faftpc-repaired is best (or tied best) on: {}; it is beaten on: {}.",
                    list(&wins),
                    list(&losses)
                ));
            } else {
                out.push(format!(
                    "faftpc-repaired completed {} of the {} held-out cases, so its metrics are not ranked.",
                    me.completed, me.total
                ));
            }
        }
    }
    out.join("\n\n")
}

#[cfg(test)]
mod tests {
    use super::best_so_far_steps;

    #[test]
    fn best_so_far_is_a_staircase_that_drops_only_at_improvements() {
        let pts = [(1.0, 3.0), (2.0, 4.0), (3.0, 1.0), (4.0, 2.0)];
        assert_eq!(
            best_so_far_steps(&pts),
            vec![(1.0, 3.0), (2.0, 3.0), (3.0, 3.0), (3.0, 1.0), (4.0, 1.0)]
        );
        // Every segment is horizontal or vertical.
        let steps = best_so_far_steps(&pts);
        assert!(steps
            .windows(2)
            .all(|w| w[0].0 == w[1].0 || w[0].1 == w[1].1));
    }
}
