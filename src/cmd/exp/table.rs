//! `exp list`, `exp show` and `exp diff` for people: the rows of `engine::ops::exp::rows` as
//! an aligned table, the report of `engine::ops::exp::diff` as sections.

use super::{DiffArgs, ShowArgs, base_workspace, no_overrides};
use crate::Global;
use crate::cmd::metrics::format_value;
use crate::cmd::{print_json, write_stdout};
use crate::error::{CmdResult, Outcome};
use engine::Registry;
use engine::ops::exp::diff::DiffReport;
use engine::ops::exp::rows::Row;
use serde_json::Value;

pub fn list(g: &Global, reg: &Registry) -> CmdResult {
    no_overrides(g, "list")?;
    let ws = base_workspace(g)?;
    let rows = engine::ops::exp::rows::rows(&ws, reg, &[], &[], g.plan_options())?;
    if g.json {
        print_json(&rows.rows);
    } else {
        let _ = write_stdout(&table(&rows.rows, &[]));
    }
    Ok(Outcome::Success)
}

pub fn show(g: &Global, reg: &Registry, a: ShowArgs) -> CmdResult {
    no_overrides(g, "show")?;
    let ws = base_workspace(g)?;
    // Without names: everything, the sweep members only the baseline's run computed too
    // (as the browser view's experiments page lists them).
    let rows = if a.names.is_empty() {
        engine::ops::exp::rows::every_row(&ws, reg, &a.metrics, g.plan_options())?
    } else {
        engine::ops::exp::rows::rows(&ws, reg, &a.names, &a.metrics, g.plan_options())?
    };
    if g.json {
        print_json(&serde_json::json!({"metrics": rows.metrics, "experiments": rows.rows}));
    } else {
        let _ = write_stdout(&table(&rows.rows, &rows.metrics));
    }
    Ok(Outcome::Success)
}

/// The rows as a table: experiment, state, the sweep (when a row is a sweep member),
/// overrides, then one right-aligned column per metric.
fn table(rows: &[Row], metrics: &[String]) -> String {
    let with_sweep = rows.iter().any(|r| r.sweep.is_some());
    let mut table: Vec<Vec<String>> = Vec::new();
    let mut header = vec!["experiment".to_string(), "state".to_string()];
    if with_sweep {
        header.push("sweep".to_string());
    }
    header.push("overrides".to_string());
    let first_metric = header.len();
    header.extend(metrics.iter().cloned());
    table.push(header);
    for r in rows {
        let mut line = vec![r.name.clone(), r.state.clone()];
        if with_sweep {
            line.push(r.sweep.clone().unwrap_or_else(|| "–".to_string()));
        }
        line.push(if r.params.is_empty() {
            "–".to_string()
        } else {
            r.params
                .iter()
                .map(|(k, v)| format!("{k}={}", short_value(v)))
                .collect::<Vec<_>>()
                .join(" ")
        });
        for m in metrics {
            line.push(
                r.metrics
                    .get(m)
                    .copied()
                    .flatten()
                    .map(format_value)
                    .unwrap_or_else(|| "–".into()),
            );
        }
        table.push(line);
    }
    let widths: Vec<usize> = (0..table[0].len())
        .map(|c| {
            table
                .iter()
                .map(|r| r[c].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    for r in &table {
        let cells: Vec<String> = r
            .iter()
            .zip(&widths)
            .enumerate()
            .map(|(i, (c, w))| {
                if i >= first_metric {
                    format!("{c:>w$}")
                } else {
                    format!("{c:w$}")
                }
            })
            .collect();
        out.push_str(cells.join("  ").trim_end());
        out.push('\n');
    }
    out
}

/// A value for people: strings without quotes.
fn short_value(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

pub fn diff(g: &Global, reg: &Registry, a: DiffArgs) -> CmdResult {
    no_overrides(g, "diff")?;
    let ws = base_workspace(g)?;
    let report = engine::ops::exp::diff::diff(&ws, reg, &a.a, &a.b, a.all, g.plan_options())
        .map_err(engine::EngineError::from)?;
    if g.json {
        print_json(&report);
        return Ok(Outcome::Success);
    }
    let mut out = format!("{} → {}\n", report.a, report.b);
    params_text(&report, &mut out);
    metrics_text(&report, a.all, &mut out);
    artifacts_text(&report, &mut out);
    let _ = write_stdout(&out);
    Ok(Outcome::Success)
}

/// The overrides and params sections of a diff.
fn params_text(report: &DiffReport, out: &mut String) {
    out.push_str("overrides:\n");
    if report.overrides.is_empty() {
        out.push_str("  (the same)\n");
    }
    for c in &report.overrides {
        let show = |v: &Option<Value>| {
            v.as_ref()
                .map(short_value)
                .unwrap_or_else(|| "(not set)".into())
        };
        out.push_str(&format!("  {}: {} → {}\n", c.key, show(&c.a), show(&c.b)));
    }
    out.push_str("params:\n");
    if report.params.is_empty() {
        out.push_str("  (the same)\n");
    }
    for s in &report.params {
        out.push_str(&format!("  {}: {}\n", s.stage, s.changes.join("; ")));
    }
}

/// The metrics section of a diff: each metric on both sides, with its delta.
fn metrics_text(report: &DiffReport, all: bool, out: &mut String) {
    out.push_str(if all {
        "metrics:\n"
    } else {
        "metrics that differ:\n"
    });
    if report.metrics.is_empty() {
        out.push_str("  (none)\n");
    }
    let w = report
        .metrics
        .iter()
        .map(|m| m.metric.len())
        .max()
        .unwrap_or(0);
    for m in &report.metrics {
        let v = |x: Option<f64>| x.map(format_value).unwrap_or_else(|| "–".into());
        out.push_str(&format!(
            "  {:w$}  {} → {}{}\n",
            m.metric,
            v(m.a),
            v(m.b),
            m.delta
                .map(|d| format!("  ({}{})", if d >= 0.0 { "+" } else { "" }, format_value(d)))
                .unwrap_or_default()
        ));
    }
}

/// The artifacts section of a diff.
fn artifacts_text(report: &DiffReport, out: &mut String) {
    out.push_str("artifacts:\n");
    let art = &report.artifacts;
    match &art.first {
        None if art.stages.is_empty() => out.push_str("  (the same)\n"),
        None => out.push_str(&format!("  differ in {}\n", art.stages.join(", "))),
        Some((s, outs)) => out.push_str(&format!(
            "  first difference: {s} ({}); {} stage(s) differ: {}\n",
            outs.join(", "),
            art.stages.len(),
            art.stages.join(", ")
        )),
    }
    if !art.only_a.is_empty() {
        out.push_str(&format!(
            "  only in {}: {}\n",
            report.a,
            art.only_a.join(", ")
        ));
    }
    if !art.only_b.is_empty() {
        out.push_str(&format!(
            "  only in {}: {}\n",
            report.b,
            art.only_b.join(", ")
        ));
    }
}
