//! `/experiments`: the baseline, every experiment and every sweep member in one table
//! (state, overrides, metrics as columns; the script sorts, filters and picks), two of them
//! compared (`/experiments/diff?a=&b=`, what `exp diff` reports) and one metric across them
//! (`/experiments/plot?metric=`, drawn as bars).

use super::compare;
use crate::html::{Site, esc, number, page, table};
use crate::state::{Ctx, UiError};
use engine::ops::exp::rows::{Row, Rows};
use std::fmt::Write;

/// Metric columns shown when no sweep declares any: the baseline's first ones.
const DEFAULT_COLUMNS: usize = 8;

/// The rows, with the metric columns `asked` (default: those the sweeps declare, else the
/// baseline's first few), kept between requests while nothing they read changed.
pub fn rows(ctx: &Ctx, asked: &[String]) -> Result<Rows, UiError> {
    let kept = ctx.experiment_rows(asked, || make_rows(ctx, asked))?;
    Ok(Rows::clone(&kept))
}

/// The rows, made from the workspace (what [`rows`] keeps).
fn make_rows(ctx: &Ctx, asked: &[String]) -> Result<Rows, UiError> {
    let mut rows = engine::ops::exp::rows::every_row(&ctx.ws, ctx.reg, asked, ctx.options)?;
    if rows.metrics.is_empty() {
        let names = all_metrics(ctx);
        let first: Vec<String> = names.into_iter().take(DEFAULT_COLUMNS).collect();
        if !first.is_empty() {
            rows = engine::ops::exp::rows::every_row(&ctx.ws, ctx.reg, &first, ctx.options)?;
        }
    }
    Ok(rows)
}

/// Every STAGE.METRIC the baseline's last run recorded.
pub fn all_metrics(ctx: &Ctx) -> Vec<String> {
    engine::record::run_record::read_record(&ctx.ws)
        .map(|r| {
            engine::record::metrics::flatten(&r.stage_metrics)
                .into_keys()
                .collect()
        })
        .unwrap_or_default()
}

/// The experiments page.
pub fn render(ctx: &Ctx, site: Site, asked: &[String]) -> Result<String, UiError> {
    Ok(render_rows(site, &rows(ctx, asked)?, None))
}

/// The experiments page of `rows`; a static site's also carries `compare` (every row with
/// every metric, for the script's diff and the links to each one's diff page).
pub fn render_rows(site: Site, rows: &Rows, compare: Option<&Rows>) -> String {
    let mut headers: Vec<String> = ["pick", "experiment", "sweep", "state", "overrides"]
        .map(String::from)
        .to_vec();
    headers.extend(rows.metrics.iter().map(|m| esc(m)));
    let cells: Vec<Vec<String>> = rows.rows.iter().map(|r| row_cells(r, rows)).collect();
    let mut body = String::from(
        "<p><input class=\"filter\" data-table=\"experiments\" placeholder=\"filter rows\" hidden> \
         Click a column's header to sort by it.</p>\n",
    );
    body.push_str(&table("experiments", &headers, &cells));
    body.push_str(&forms(site, rows));
    if let Some(all) = compare {
        body.push_str(&compare::static_compare_section(site, all));
        body.push_str(&compare::embedded_rows(all));
    }
    page(site, "experiments", "Experiments", &body)
}

/// One row's cells.
fn row_cells(r: &Row, rows: &Rows) -> Vec<String> {
    let overrides: Vec<String> = r.params.iter().map(|(k, v)| format!("{k}={v}")).collect();
    let mut cells = vec![
        format!(
            "<input type=\"checkbox\" class=\"pick\" value=\"{}\" aria-label=\"pick {}\">",
            esc(&r.name),
            esc(&r.name)
        ),
        esc(&r.name),
        esc(r.sweep.as_deref().unwrap_or("")),
        esc(&r.state),
        esc(&overrides.join(" ")),
    ];
    for m in &rows.metrics {
        cells.push(
            r.metrics
                .get(m)
                .copied()
                .flatten()
                .map(number)
                .unwrap_or_default(),
        );
    }
    cells
}

/// The diff and plot forms (plain GET forms: they work without scripts); a static site has
/// no server to answer them, so it links the plots it wrote instead.
fn forms(site: Site, rows: &Rows) -> String {
    if site.is_static() {
        let mut s = String::from("<h2>Plots</h2><ul>");
        for m in &rows.metrics {
            let _ = write!(
                s,
                "<li><a href=\"{}\">{}</a></li>",
                site.page(&static_plot_page(m)),
                esc(m)
            );
        }
        s.push_str("</ul>");
        return s;
    }
    let options: String = rows
        .rows
        .iter()
        .map(|r| format!("<option>{}</option>", esc(&r.name)))
        .collect();
    let metrics: String = rows
        .metrics
        .iter()
        .map(|m| format!("<option>{}</option>", esc(m)))
        .collect();
    format!(
        "<h2>Compare two</h2><form id=\"diff-form\" action=\"/experiments/diff\" method=\"get\">\
         <select name=\"a\" id=\"diff-a\">{options}</select> \
         <select name=\"b\" id=\"diff-b\">{options}</select> <button id=\"diff-go\">diff</button></form>\
         <h2>Plot one metric</h2><form id=\"plot-form\" action=\"/experiments/plot\" method=\"get\">\
         <select name=\"metric\" id=\"plot-metric\">{metrics}</select> <button id=\"plot-go\">plot</button></form>\n"
    )
}

/// The page name of metric `m`'s plot in a static site.
pub fn static_plot_page(m: &str) -> String {
    let safe: String = m
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("plot-{safe}")
}

/// `exp diff A B` as a page.
pub fn render_diff(ctx: &Ctx, site: Site, a: &str, b: &str) -> Result<String, UiError> {
    let d = ctx.experiment_diff(a, b)?;
    let json = |v: &Option<serde_json::Value>| {
        v.as_ref()
            .map(|v| esc(&v.to_string()))
            .unwrap_or_else(|| "(not set)".into())
    };
    let mut body = String::from("<h2>Overrides</h2>");
    let rows: Vec<Vec<String>> = d
        .overrides
        .iter()
        .map(|c| vec![esc(&c.key), json(&c.a), json(&c.b)])
        .collect();
    body.push_str(&table(
        "diff-overrides",
        &["param".into(), esc(&d.a), esc(&d.b)],
        &rows,
    ));
    body.push_str("<h2>Stage params</h2>");
    let rows: Vec<Vec<String>> = d
        .params
        .iter()
        .map(|p| vec![esc(&p.stage), esc(&p.changes.join("; "))])
        .collect();
    body.push_str(&table(
        "diff-params",
        &["stage".into(), "changes".into()],
        &rows,
    ));
    body.push_str("<h2>Metrics that differ</h2>");
    let opt = |v: Option<f64>| v.map(number).unwrap_or_default();
    let rows: Vec<Vec<String>> = d
        .metrics
        .iter()
        .map(|m| vec![esc(&m.metric), opt(m.a), opt(m.b), opt(m.delta)])
        .collect();
    body.push_str(&table(
        "diff-metrics",
        &["metric".into(), esc(&d.a), esc(&d.b), "delta".into()],
        &rows,
    ));
    let _ = write!(
        body,
        "<h2>Artifacts</h2><p>Stages whose outputs differ: {}</p>",
        esc(&d.artifacts.stages.join(", "))
    );
    let title = format!("{} vs {}", d.a, d.b);
    Ok(page(site, "diff", &title, &body))
}

/// One metric across the experiments, as bars (grouped by sweep: the rows' order) and a table.
/// A metric of the page's own columns (what its plot form offers) is read from the page's
/// rows, kept already; another one makes rows of its own.
pub fn render_plot(ctx: &Ctx, site: Site, metric: &str) -> Result<String, UiError> {
    let shown = rows(ctx, &[])?;
    if shown.metrics.iter().any(|m| m == metric) {
        return Ok(plot_of(site, &shown, metric));
    }
    Ok(plot_of(site, &rows(ctx, &[metric.to_string()])?, metric))
}

/// The plot page of `metric` (one of the columns of `rows`).
pub fn plot_of(site: Site, rows: &Rows, metric: &str) -> String {
    let values: Vec<(String, Option<f64>)> = rows
        .rows
        .iter()
        .map(|r| (r.name.clone(), r.metrics.get(metric).copied().flatten()))
        .collect();
    let mut body = bars(&values);
    let cells: Vec<Vec<String>> = values
        .iter()
        .map(|(n, v)| vec![esc(n), v.map(number).unwrap_or_default()])
        .collect();
    body.push_str(&table(
        "plot-values",
        &["experiment".into(), esc(metric)],
        &cells,
    ));
    page(site, "plot", metric, &body)
}

/// A horizontal bar per experiment, scaled to the largest magnitude.
fn bars(values: &[(String, Option<f64>)]) -> String {
    const ROW: f64 = 18.0;
    const LABEL: f64 = 260.0;
    const WIDTH: f64 = 420.0;
    let max = values
        .iter()
        .filter_map(|(_, v)| v.map(f64::abs))
        .fold(0.0_f64, f64::max);
    let scale = if max > 0.0 { WIDTH / max } else { 0.0 };
    let h = ROW * values.len() as f64 + 10.0;
    let mut s = format!(
        "<svg id=\"plot\" viewBox=\"0 0 {:.0} {h:.0}\" width=\"{:.0}\" role=\"img\" aria-label=\"bars\">",
        LABEL + WIDTH + 80.0,
        LABEL + WIDTH + 80.0
    );
    for (i, (name, v)) in values.iter().enumerate() {
        let y = i as f64 * ROW + 5.0;
        let _ = write!(
            s,
            "<text class=\"bar-label\" x=\"{:.0}\" y=\"{:.1}\">{}</text>",
            LABEL - 6.0,
            y + 13.0,
            esc(name)
        );
        if let Some(v) = v {
            let w = v.abs() * scale;
            let _ = write!(
                s,
                "<rect class=\"bar\" x=\"{LABEL:.0}\" y=\"{y:.1}\" width=\"{w:.1}\" height=\"{:.0}\"/>\
                 <text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
                ROW - 4.0,
                LABEL + w + 4.0,
                y + 13.0,
                number(*v)
            );
        }
    }
    s.push_str("</svg>\n");
    s
}
