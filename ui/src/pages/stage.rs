//! `/stages/NAME`: one stage's kind, state and why, params, inputs, outputs (CSV as a table,
//! SVG and PNG inline, Markdown rendered, text shown, anything large or binary as a
//! download), metrics, last duration and log tail, and for a matrix stage its items.

use crate::html::{Site, esc, number, page, table};
use crate::state::{Ctx, UiError};
use engine::plan::Plan;
use engine::record::run_record::RecordInstance;
use std::fmt::Write;
use std::path::Path;

/// Files larger than this are offered as a download only.
const INLINE_LIMIT: u64 = 2 * 1024 * 1024;
/// At most this many CSV rows are shown as a table.
const CSV_ROWS: usize = 500;
/// The last this many lines of a log are shown.
const LOG_LINES: usize = 40;
/// At most this many items of a matrix stage are listed.
const ITEMS: usize = 1000;

/// The page of stage `name`; None if the plan has no such stage.
pub fn render(ctx: &Ctx, site: Site, name: &str) -> Result<Option<String>, UiError> {
    // A stage's page is one folder down (`stages/NAME`).
    let site = match site {
        Site::Static { .. } => Site::Static { depth: 1 },
        served => served,
    };
    let snap = ctx.snapshot()?;
    let (plan, status) = (&snap.plan, &snap.status);
    let Some(si) = plan.stage_index(name) else {
        return Ok(None);
    };
    let st = &plan.stages[si];
    let record = engine::record::run_record::read_record(&ctx.ws).ok();
    let recorded: Vec<&RecordInstance> = record
        .iter()
        .flat_map(|r| r.instances.iter())
        .filter(|i| i.stage == st.name)
        .collect();
    let mut body = String::new();
    let _ = write!(body, "<p>Kind <code>{}</code>", esc(st.kind.name()));
    if let Some(s) = status.stages.iter().find(|s| s.stage == st.name) {
        let _ = write!(
            body,
            ", <span class=\"state\">{}</span>",
            esc(s.action.as_str())
        );
        for r in &s.reasons {
            let _ = write!(body, "; {}", esc(&r.text));
        }
    }
    body.push_str(".</p>\n");
    body.push_str(&params_and_inputs(plan, si));
    body.push_str(&outputs(ctx, site, plan, si));
    body.push_str(&recorded_section(&recorded, st.is_matrix()));
    let title = format!("Stage {}", st.name);
    Ok(Some(page(site, "stage", &title, &body)))
}

/// The resolved params (of the first instance for a matrix stage) and the inputs as written.
fn params_and_inputs(plan: &Plan, si: usize) -> String {
    let st = &plan.stages[si];
    let mut s = String::from("<h2>Params</h2>");
    if let Some(first) = plan.instances.get(st.instances.start) {
        if st.is_matrix() {
            s.push_str("<p>Of the first item; the items differ in their matrix point.</p>");
        }
        let text = serde_json::to_string_pretty(&first.params).unwrap_or_default();
        let _ = write!(s, "<pre>{}</pre>", esc(&text));
    }
    s.push_str("<h2>Inputs</h2>");
    let rows: Vec<Vec<String>> = st
        .inputs_written
        .iter()
        .map(|(n, from)| vec![esc(n), format!("<code>{}</code>", esc(from))])
        .collect();
    s.push_str(&table("inputs", &["input".into(), "from".into()], &rows));
    s
}

/// Each declared output, and the files published for it.
fn outputs(ctx: &Ctx, site: Site, plan: &Plan, si: usize) -> String {
    let st = &plan.stages[si];
    let mut s = String::from("<h2>Outputs</h2>");
    let dir = ctx.ws.results_dir.join(&st.name);
    for o in st.kind.outputs() {
        let _ = write!(
            s,
            "<h3>{} <small><code>{}</code></small></h3><p>{}</p>",
            esc(o.name),
            esc(o.file),
            esc(o.doc)
        );
        let path = dir.join(o.file);
        if !o.publish || st.is_matrix() {
            s.push_str("<p>Kept in the store (not published to results/).</p>");
        } else if path.is_file() {
            let rel = path
                .strip_prefix(&ctx.ws.dir)
                .unwrap_or(&path)
                .to_string_lossy()
                .into_owned();
            s.push_str(&show_file(site, &path, &rel));
        } else if o.name == engine::METRICS_OUTPUT.name {
            // Published only by a stage that records metrics.
            s.push_str("<p>No <code>metrics.json</code>: a stage that records no metrics publishes none.</p>");
        } else {
            s.push_str("<p>Not published yet: run the pipeline.</p>");
        }
    }
    s
}

/// A published file shown by its type.
pub fn show_file(site: Site, path: &Path, rel: &str) -> String {
    let link = site.file(rel);
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let download = format!(
        "<p><a href=\"{link}\" download>{}</a> ({size} bytes)</p>",
        esc(rel)
    );
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if size > INLINE_LIMIT {
        return download;
    }
    let text = || std::fs::read_to_string(path).ok();
    let shown = match ext.as_str() {
        "svg" | "png" => Some(format!("<img src=\"{link}\" alt=\"{}\">", esc(rel))),
        "csv" => text().and_then(|t| csv_table(&t)),
        "md" => text().map(|t| markdown(&t, path.parent().unwrap_or(path))),
        "txt" | "json" | "yaml" | "yml" | "log" | "dot" | "tsv" => {
            text().map(|t| format!("<pre>{}</pre>", esc(&t)))
        }
        _ => None,
    };
    match shown {
        Some(html) => format!("{html}{download}"),
        None => download,
    }
}

/// A CSV file as a table (its first row the header).
fn csv_table(text: &str) -> Option<String> {
    let rows = figures::parse_csv(text).ok()?;
    let (head, rest) = rows.split_first()?;
    let headers: Vec<String> = head.iter().map(|h| esc(h)).collect();
    let body: Vec<Vec<String>> = rest
        .iter()
        .take(CSV_ROWS)
        .map(|r| r.iter().map(|c| esc(c)).collect())
        .collect();
    let mut s = table("csv", &headers, &body);
    if rest.len() > CSV_ROWS {
        let _ = write!(s, "<p>… and {} more rows.</p>", rest.len() - CSV_ROWS);
    }
    Some(s)
}

/// Markdown rendered by the report's renderer, its images (files beside it) embedded.
fn markdown(md: &str, dir: &Path) -> String {
    let assets = figures::AssetResolver::from_dir(dir);
    let doc = figures::markdown_to_html(md, "", &assets);
    let body = doc
        .split_once("<body>")
        .and_then(|(_, b)| b.rsplit_once("</body>"))
        .map(|(b, _)| b)
        .unwrap_or(&doc);
    format!("<div class=\"markdown\">{body}</div>")
}

/// What the last run recorded: metrics, duration and log of a plain stage; the items of a
/// matrix stage with their status and duration.
fn recorded_section(recorded: &[&RecordInstance], matrix: bool) -> String {
    let mut s = String::from("<h2>Last run</h2>");
    if recorded.is_empty() {
        s.push_str("<p>The last run did not record this stage.</p>");
        return s;
    }
    if matrix {
        let rows: Vec<Vec<String>> = recorded
            .iter()
            .take(ITEMS)
            .map(|i| {
                vec![
                    esc(&i.instance),
                    esc(&i.status),
                    i.duration_ms.map(number).unwrap_or_default(),
                ]
            })
            .collect();
        let _ = write!(s, "<p>{} items.</p>", recorded.len());
        let headers = ["item", "status", "ms"].map(String::from);
        s.push_str(&table("items", &headers, &rows));
        return s;
    }
    let i = recorded[0];
    let _ = write!(
        s,
        "<p>{}{}</p>",
        esc(&i.status),
        i.duration_ms
            .map(|d| format!(" in {} ms", number(d)))
            .unwrap_or_default()
    );
    if !i.metrics.is_empty() {
        let rows: Vec<Vec<String>> = i
            .metrics
            .iter()
            .map(|(k, v)| vec![esc(k), number(*v)])
            .collect();
        s.push_str(&table("metrics", &["metric".into(), "value".into()], &rows));
    }
    if let Some(log) = &i.log {
        let lines: Vec<&str> = log.lines().collect();
        let tail = &lines[lines.len().saturating_sub(LOG_LINES)..];
        let _ = write!(s, "<h3>Log</h3><pre>{}</pre>", esc(&tail.join("\n")));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_kind_of_file_is_shown_by_its_type() {
        let dir = tempfile::tempdir().unwrap();
        let put = |name: &str, bytes: &[u8]| {
            let p = dir.path().join(name);
            std::fs::write(&p, bytes).unwrap();
            show_file(Site::Served, &p, &format!("results/s/{name}"))
        };
        let csv = put("t.csv", b"a,b\n1,<2>\n");
        assert!(
            csv.contains("<table id=\"csv\"") && csv.contains("<td>&lt;2&gt;</td>"),
            "{csv}"
        );
        for img in ["f.svg", "f.png"] {
            let html = put(img, b"x");
            assert!(
                html.contains(&format!("<img src=\"/files/results/s/{img}\"")),
                "{html}"
            );
        }
        let md = put("n.md", b"# Title\n\n*x*\n");
        assert!(
            md.contains("<div class=\"markdown\">") && md.contains("<em>x</em>"),
            "{md}"
        );
        let text = put("l.txt", b"a < b");
        assert!(text.contains("<pre>a &lt; b</pre>"), "{text}");
        let binary = put("b.bin", &[0, 1, 2]);
        assert!(
            binary.starts_with("<p><a href=\"/files/results/s/b.bin\" download>"),
            "{binary}"
        );
        let big = put("big.csv", &vec![b'a'; INLINE_LIMIT as usize + 1]);
        assert!(
            big.starts_with("<p><a ") && !big.contains("<table"),
            "large: a download only"
        );
    }
}
