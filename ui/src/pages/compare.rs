//! Comparing experiments without a server (`--static`): the experiments' overrides and
//! metrics embedded in the experiments page as JSON, which the script diffs for any two
//! picked; and, for a reader with scripts off, each experiment's diff against the baseline
//! written as a page of its own (`diff/NAME.html`). Both show what the rows hold: the
//! overrides and the metrics (the served view's diff, `exp diff`, also compares stage
//! params and artifacts, which need the store).

use crate::html::{Site, esc, number, page, table};
use engine::ops::exp::rows::{Row, Rows};
use serde_json::Value;
use std::collections::BTreeSet;
use std::fmt::Write;

/// The rows as a JSON block the script reads (`<script type="application/json">` is data,
/// never run; `</` is escaped so that no value can end the block).
pub fn embedded_rows(rows: &Rows) -> String {
    let json = serde_json::to_string(&rows.rows).unwrap_or_else(|_| "[]".into());
    format!(
        "<script type=\"application/json\" id=\"experiments-data\">{}</script>\n",
        json.replace("</", "<\\/")
    )
}

/// The page (under `diff/`) of experiment `name`'s diff against the baseline: `~` and the
/// hex of each byte that is not a letter, digit, `_`, `-` or `.`, so that distinct names
/// never share a file (`eta_sensitivity/eta=1` → `eta_sensitivity~2feta~3d1`).
pub fn static_diff_page(name: &str) -> String {
    let mut s = String::from("diff/");
    for b in name.bytes() {
        if b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.') {
            s.push(b as char);
        } else {
            let _ = write!(s, "~{b:02x}");
        }
    }
    s
}

/// The static experiments page's comparison: a form the script fills in and answers from
/// the embedded rows (hidden without scripts), and a link to each experiment's diff against
/// the baseline.
pub fn static_compare_section(site: Site, rows: &Rows) -> String {
    let options: String = rows
        .rows
        .iter()
        .map(|r| format!("<option>{}</option>", esc(&r.name)))
        .collect();
    let mut s = format!(
        "<h2>Compare two</h2><form id=\"diff-form\" data-static hidden>\
         <select name=\"a\" id=\"diff-a\">{options}</select> \
         <select name=\"b\" id=\"diff-b\">{options}</select> <button id=\"diff-go\">diff</button></form>\
         <div id=\"diff-result\"></div>\
         <h2>Each against the baseline</h2><ul id=\"baseline-diffs\">"
    );
    for r in rows.rows.iter().filter(|r| r.name != "baseline") {
        let _ = write!(
            s,
            "<li><a href=\"{}\">{}</a></li>",
            site.page(&static_diff_page(&r.name)),
            esc(&r.name)
        );
    }
    s.push_str("</ul>\n");
    s
}

/// The page of `b`'s diff against `a` from what the rows hold: the overrides and the
/// metrics that differ (the same tables the served diff shows first).
pub fn render_row_diff(site: Site, a: &Row, b: &Row) -> String {
    let keys: BTreeSet<&String> = a.params.keys().chain(b.params.keys()).collect();
    let shown = |v: Option<&Value>| {
        v.map(|v| esc(&v.to_string()))
            .unwrap_or_else(|| "(not set)".into())
    };
    let overrides: Vec<Vec<String>> = keys
        .into_iter()
        .filter(|k| a.params.get(*k) != b.params.get(*k))
        .map(|k| vec![esc(k), shown(a.params.get(k)), shown(b.params.get(k))])
        .collect();
    let names: BTreeSet<&String> = a.metrics.keys().chain(b.metrics.keys()).collect();
    let value = |r: &Row, m: &String| r.metrics.get(m).copied().flatten();
    // A metric only one of them recorded (a sweep member records those its sweep names)
    // is counted, not listed.
    let only_one = names
        .iter()
        .filter(|m| value(a, m).is_some() != value(b, m).is_some())
        .count();
    let metrics: Vec<Vec<String>> = names
        .into_iter()
        .filter_map(|m| match (value(a, m), value(b, m)) {
            (Some(x), Some(y)) if x != y => Some(vec![esc(m), number(x), number(y), number(y - x)]),
            _ => None,
        })
        .collect();
    let mut body = String::from("<h2>Overrides</h2>");
    body.push_str(&table(
        "diff-overrides",
        &["param".into(), esc(&a.name), esc(&b.name)],
        &overrides,
    ));
    body.push_str("<h2>Metrics that differ</h2>");
    body.push_str(&table(
        "diff-metrics",
        &["metric".into(), esc(&a.name), esc(&b.name), "delta".into()],
        &metrics,
    ));
    if only_one > 0 {
        let _ = write!(
            body,
            "<p id=\"diff-only-one\">{only_one} metrics are recorded by only one of them.</p>"
        );
    }
    body.push_str(
        "<p>Written by <code>pipeline ui --static</code>: the overrides and metrics the runs \
         recorded. <code>pipeline exp diff</code> also compares stage params and outputs.</p>",
    );
    page(site, "diff", &format!("{} vs {}", a.name, b.name), &body)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(name: &str, params: &[(&str, Value)], metrics: &[(&str, f64)]) -> Row {
        Row {
            name: name.into(),
            state: "done".into(),
            sweep: None,
            params: params
                .iter()
                .map(|(k, v)| (k.to_string(), v.clone()))
                .collect(),
            metrics: metrics
                .iter()
                .map(|(k, v)| (k.to_string(), Some(*v)))
                .collect(),
        }
    }

    #[test]
    fn a_row_diff_shows_the_changed_param_and_metric_only() {
        let a = row("baseline", &[], &[("s.x", 1.0), ("s.y", 2.0), ("s.z", 3.0)]);
        let b = row(
            "seed=11",
            &[("seed", 11.into())],
            &[("s.x", 1.0), ("s.y", 2.5)],
        );
        let html = render_row_diff(Site::Static { depth: 1 }, &a, &b);
        assert!(
            html.contains("<tr><td>seed</td><td>(not set)</td><td>11</td></tr>"),
            "{html}"
        );
        assert!(
            html.contains("<tr><td>s.y</td><td>2</td><td>2.5</td><td>0.5</td></tr>"),
            "{html}"
        );
        assert!(
            !html.contains("<td>s.x</td>"),
            "an equal metric is left out"
        );
    }

    #[test]
    fn diff_pages_of_distinct_names_are_distinct_files() {
        assert_eq!(
            static_diff_page("eta_sensitivity/eta=1"),
            "diff/eta_sensitivity~2feta~3d1"
        );
        assert_ne!(static_diff_page("a/b"), static_diff_page("a~2fb"));
        let rows = Rows {
            rows: vec![row("x</script>", &[], &[])],
            metrics: vec![],
        };
        assert!(!embedded_rows(&rows).contains("x</script>"));
    }
}
