//! `/`: the stage graph in the project's layered layout, each stage coloured by its state
//! (up to date, stale with the `status --why` reason, running, failed, cached), the newest
//! run's progress, and the same as a table for a browser without scripts.

use crate::html::{Site, esc, page, table};
use crate::state::{Ctx, RunSummary, UiError, liveness_text};
use engine::ops::status::{Action, StatusReport};
use engine::plan::{Plan, PlanStage};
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

/// The state of each stage of the graph (sweep members left out: their sweep's node stands
/// for them, [`sweep_rows`]): the newest run's while it goes, else what `status` says, with
/// the failures of the last run kept where the stage is not up to date.
pub fn stage_rows(plan: &Plan, status: &StatusReport, run: Option<&RunSummary>) -> Vec<StageRow> {
    plan.stages
        .iter()
        .filter(|s| s.group.is_none())
        .map(|st| stage_row(st, status, run))
        .collect()
}

/// One stage's row.
fn stage_row(st: &PlanStage, status: &StatusReport, run: Option<&RunSummary>) -> StageRow {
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
    StageRow {
        name: st.name.clone(),
        kind: st.kind.name().to_string(),
        instances: st.instances.len(),
        state: state.to_string(),
        reasons,
    }
}

/// The states of a sweep's member stages, most significant first: the sweep's node shows the
/// first one any of them is in.
const SWEEP_STATE_ORDER: [&str; 10] = [
    "failed",
    "running",
    "stopped",
    "stale",
    "queued",
    "pending",
    "restore",
    "ran",
    "cached",
    "up-to-date",
];

/// One row per declared sweep (its name, `sweep` as kind, its members as instances): the
/// most significant state of the member stages the baseline runs (a stage reads the sweep),
/// or `sweep` when the baseline runs none (its members are experiments of their own).
pub fn sweep_rows(plan: &Plan, status: &StatusReport, run: Option<&RunSummary>) -> Vec<StageRow> {
    plan.sweeps
        .iter()
        .map(|sw| {
            let group = format!("experiments.{}", sw.name);
            let members: Vec<StageRow> = plan
                .stages
                .iter()
                .filter(|s| s.group.as_deref() == Some(group.as_str()))
                .map(|st| stage_row(st, status, run))
                .collect();
            let state = SWEEP_STATE_ORDER
                .iter()
                .find(|s| members.iter().any(|m| m.state == **s))
                .copied()
                .unwrap_or("sweep");
            let mut reasons: Vec<String> = Vec::new();
            for m in members.iter().filter(|m| m.state == state) {
                for r in &m.reasons {
                    if !reasons.contains(r) {
                        reasons.push(r.clone());
                    }
                }
            }
            StageRow {
                name: sw.name.clone(),
                kind: "sweep".into(),
                instances: sw.members.len(),
                state: state.to_string(),
                reasons,
            }
        })
        .collect()
}

/// The graph page.
pub fn render(ctx: &Ctx, site: Site) -> Result<String, UiError> {
    let snap = ctx.snapshot()?;
    let (plan, status) = (&snap.plan, &snap.status);
    let run = ctx.latest_run();
    let run = run.as_deref();
    let rows = stage_rows(plan, status, run);
    let sweeps = sweep_rows(plan, status, run);
    let mut body = run_line(run);
    body.push_str(&svg(plan, &rows, &sweeps, site)?);
    let stage_rows = rows.iter().map(|r| {
        let href = site.page(&format!("stages/{}", r.name));
        table_row(r, &href, &r.name)
    });
    let sweep_rows = sweeps
        .iter()
        .map(|r| table_row(r, &site.page("experiments"), &format!("sweep:{}", r.name)));
    let table_rows: Vec<Vec<String>> = stage_rows.chain(sweep_rows).collect();
    let headers = ["stage", "kind", "instances", "state", "why"].map(String::from);
    body.push_str("<h2>Stages</h2><input class=\"filter\" data-table=\"stages\" placeholder=\"filter\" hidden>");
    body.push_str(&table("stages", &headers, &table_rows));
    Ok(page(site, "graph", &ctx.ws.pipeline_file_name(), &body))
}

/// A stage's (or sweep's) row of the table; `state_of` names it for the script.
fn table_row(r: &StageRow, href: &str, state_of: &str) -> Vec<String> {
    vec![
        format!("<a href=\"{href}\">{}</a>", esc(&r.name)),
        esc(&r.kind),
        r.instances.to_string(),
        format!(
            "<span class=\"state state-{0}\" data-state-of=\"{1}\">{0}</span>",
            r.state,
            esc(state_of)
        ),
        esc(&r.reasons.join("; ")),
    ]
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

/// The node id of sweep `name` in the drawing (a stage's name has no `.`).
fn sweep_node(name: &str) -> String {
    format!("experiments.{name}")
}

/// The stages and sweeps drawn in the layered layout, as inline SVG with one `<g>` per
/// stage (its id `node-NAME`) or sweep (`sweep-NAME`), its state as a class, for the script
/// to recolour. A stage that reads a sweep's members has an edge from the sweep.
fn svg(plan: &Plan, rows: &[StageRow], sweeps: &[StageRow], site: Site) -> Result<String, UiError> {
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
    for sw in sweeps {
        let label = format!("sweep {} ×{}", sw.name, sw.instances);
        drawing = drawing.node(sweep_node(&sw.name), label, "sweep");
    }
    for &i in &shown {
        let mut from: Vec<String> = Vec::new();
        for &d in &plan.stages[i].deps {
            let dep = &plan.stages[d];
            let source = match &dep.group {
                None => dep.name.clone(),
                // `experiments.NAME`: the sweep's node.
                Some(group) => group.clone(),
            };
            if !from.contains(&source) {
                from.push(source);
            }
        }
        for source in from {
            drawing = drawing.edge(source, plan.stages[i].name.clone());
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
            "<polyline class=\"edge\" data-from=\"{}\" data-to=\"{}\" points=\"{}\" marker-end=\"url(#arrow)\"/>",
            esc(&e.from),
            esc(&e.to),
            p.join(" ")
        );
    }
    let stage_links = rows.iter().map(|r| {
        let href = site.page(&format!("stages/{}", r.name));
        (r, format!("node-{}", r.name), "node", href)
    });
    let sweep_links = sweeps.iter().map(|r| {
        let href = site.page("experiments");
        (r, format!("sweep-{}", r.name), "node sweep", href)
    });
    let placed = layout.nodes.iter().zip(&drawing.nodes);
    for ((n, node), (row, dom_id, class, href)) in placed.zip(stage_links.chain(sweep_links)) {
        let _ = writeln!(
            s,
            "<a href=\"{href}\"><g class=\"{class} state-{state}\" id=\"{dom_id}\" data-stage=\"{name}\"><title>{label}: {state}{why}</title>\
             <rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"{w:.1}\" height=\"{h:.1}\" rx=\"6\"/>\
             <text x=\"{cx:.1}\" y=\"{cy:.1}\">{label}</text></g></a>",
            state = row.state,
            dom_id = esc(&dom_id),
            name = esc(&row.name),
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
