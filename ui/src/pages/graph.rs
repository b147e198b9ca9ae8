//! `/`: the stage graph in the project's layered layout, each stage coloured by its state
//! (up to date, stale with the `status --why` reason, running, failed, cached), the newest
//! run's progress, and the same as a table for a browser without scripts.

use crate::html::{Site, esc, page, table};
use crate::state::{Ctx, RunSummary, UiError, liveness_text};
use engine::ops::status::{Action, StatusReport};
use engine::plan::Plan;
use engine::record::event_log::RunLiveness;
use figures::GraphDrawing;
use std::fmt::Write;

/// One stage as the graph and its table show it.
pub struct StageRow {
    pub name: String,
    pub kind: String,
    pub instances: usize,
    /// A CSS class and a word: up-to-date, stale, pending, restore, running, queued, ran,
    /// cached, failed, stopped.
    pub state: String,
    pub reasons: Vec<String>,
}

/// The state of each stage of the graph (sweep members left out: `/experiments` has them):
/// the newest run's while it goes, else what `status` says, with the failures of the last
/// run kept where the stage is not up to date.
pub fn stage_rows(plan: &Plan, status: &StatusReport, run: Option<&RunSummary>) -> Vec<StageRow> {
    let mut rows = Vec::new();
    for st in plan.stages.iter().filter(|s| s.group.is_none()) {
        let s = status.stages.iter().find(|s| s.stage == st.name);
        let (mut state, reasons) = match s {
            Some(s) => (
                match s.action {
                    Action::UpToDate => "up-to-date",
                    Action::Run => "stale",
                    Action::Pending => "pending",
                    Action::Restore => "restore",
                },
                s.reasons
                    .iter()
                    .map(|r| {
                        if r.count > 1 {
                            format!("{} ({} instances, e.g. {})", r.text, r.count, r.first)
                        } else {
                            r.text.clone()
                        }
                    })
                    .collect(),
            ),
            None => ("up-to-date", Vec::new()),
        };
        if let Some(run) = run
            && let Some(c) = run.stages.get(&st.name)
        {
            let in_run = c.state(run.liveness);
            if run.liveness == RunLiveness::Running
                || (state != "up-to-date" && matches!(in_run, "failed" | "stopped"))
            {
                state = in_run;
            }
        }
        rows.push(StageRow {
            name: st.name.clone(),
            kind: st.kind.name().to_string(),
            instances: st.instances.len(),
            state: state.to_string(),
            reasons,
        });
    }
    rows
}

/// The graph page.
pub fn render(ctx: &Ctx, site: Site) -> Result<String, UiError> {
    let (plan, status) = ctx.status()?;
    let run = ctx.latest_run();
    let rows = stage_rows(&plan, &status, run.as_ref());
    let mut body = run_line(run.as_ref());
    body.push_str(&svg(&plan, &rows, site)?);
    let table_rows: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                format!(
                    "<a href=\"{}\">{}</a>",
                    site.page(&format!("stages/{}", r.name)),
                    esc(&r.name)
                ),
                esc(&r.kind),
                r.instances.to_string(),
                format!(
                    "<span class=\"state state-{0}\" data-state-of=\"{1}\">{0}</span>",
                    r.state,
                    esc(&r.name)
                ),
                esc(&r.reasons.join("; ")),
            ]
        })
        .collect();
    let headers = ["stage", "kind", "instances", "state", "why"].map(String::from);
    body.push_str("<h2>Stages</h2><input class=\"filter\" data-table=\"stages\" placeholder=\"filter\" hidden>");
    body.push_str(&table("stages", &headers, &table_rows));
    Ok(page(site, "graph", &ctx.ws.pipeline_file_name(), &body))
}

/// The newest run in one line (updated live by the script).
fn run_line(run: Option<&RunSummary>) -> String {
    let Some(run) = run else {
        return "<p id=\"run\">No run yet: the graph shows what a run would do.</p>\n".into();
    };
    let (done, planned) = run.progress();
    let target = match &run.experiment {
        Some(e) => format!(" (experiment {})", esc(e)),
        None => String::new(),
    };
    format!(
        "<p id=\"run\" data-run=\"{}\">Newest run: <code>pipeline {}</code>{target}, <span id=\"run-state\">{}</span>: <span id=\"run-progress\">{done}/{planned}</span> instances done.</p>\n",
        esc(&run.run),
        esc(&run.command),
        liveness_text(run.liveness),
    )
}

/// The stages drawn in the layered layout, as inline SVG with one `<g>` per stage (its id
/// `node-NAME`, its state as a class) for the script to recolour.
fn svg(plan: &Plan, rows: &[StageRow], site: Site) -> Result<String, UiError> {
    let shown: Vec<usize> = (0..plan.stages.len())
        .filter(|&i| plan.stages[i].group.is_none())
        .collect();
    let mut drawing = GraphDrawing::new("");
    for &i in &shown {
        let st = &plan.stages[i];
        let label = if st.is_matrix() {
            format!("{} ×{}", st.name, st.instances.len())
        } else {
            st.name.clone()
        };
        drawing = drawing.node(st.name.clone(), label, "stage");
    }
    for &i in &shown {
        for &d in &plan.stages[i].deps {
            if plan.stages[d].group.is_none() {
                drawing = drawing.edge(plan.stages[d].name.clone(), plan.stages[i].name.clone());
            }
        }
    }
    let layout = drawing
        .layered_layout()
        .map_err(|e| UiError::Io(format!("graph layout: {e}")))?;
    let mut s = format!(
        "<svg id=\"graph\" viewBox=\"0 0 {:.0} {:.0}\" width=\"{:.0}\" role=\"img\" aria-label=\"stage graph\">\
         <defs><marker id=\"arrow\" viewBox=\"0 0 10 10\" refX=\"10\" refY=\"5\" markerWidth=\"7\" markerHeight=\"7\" orient=\"auto\"><path d=\"M0,0L10,5L0,10z\"/></marker></defs>\n",
        layout.width, layout.height, layout.width
    );
    for e in &layout.edges {
        let ends = |id: &str| layout.nodes.iter().find(|n| n.id == id);
        let (Some(a), Some(b)) = (ends(&e.from), ends(&e.to)) else {
            continue;
        };
        // From the bottom of the source box to the top of the target box.
        let mut pts = e.points.clone();
        if let Some(first) = pts.first_mut() {
            first.1 = a.y + a.height / 2.0;
        }
        if let Some(last) = pts.last_mut() {
            last.1 = b.y - b.height / 2.0;
        }
        let p: Vec<String> = pts.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
        let _ = writeln!(
            s,
            "<polyline class=\"edge\" points=\"{}\" marker-end=\"url(#arrow)\"/>",
            p.join(" ")
        );
    }
    for ((n, row), node) in layout.nodes.iter().zip(rows).zip(&drawing.nodes) {
        let _ = writeln!(
            s,
            "<a href=\"{href}\"><g class=\"node state-{state}\" id=\"node-{id}\" data-stage=\"{id}\"><title>{id}: {state}{why}</title>\
             <rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"{w:.1}\" height=\"{h:.1}\" rx=\"6\"/>\
             <text x=\"{cx:.1}\" y=\"{cy:.1}\">{label}</text></g></a>",
            href = site.page(&format!("stages/{}", row.name)),
            state = row.state,
            id = esc(&n.id),
            why = if row.reasons.is_empty() {
                String::new()
            } else {
                format!(" ({})", esc(&row.reasons.join("; ")))
            },
            x = n.x - n.width / 2.0,
            y = n.y - n.height / 2.0,
            w = n.width,
            h = n.height,
            cx = n.x,
            cy = n.y + 4.0,
            label = esc(&node.label),
        );
    }
    s.push_str("</svg>\n");
    Ok(s)
}
