//! `pipeline ui --static DIR`: the same pages written as files (links relative, no server),
//! with the published results they show copied under `files/`. Every file is written
//! atomically. What a server would answer on demand is written ahead or left to the script:
//! each metric's plot, each experiment's diff against the baseline (`diff/NAME.html`), and
//! the experiments' overrides and metrics embedded for the script to diff any two.

use crate::html::{JS, Site};
use crate::pages;
use crate::state::{Ctx, UiError};
use engine::base::atomic::write_beside;
use std::path::Path;

/// What `--static` wrote.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct StaticReport {
    pub pages: usize,
    pub files: usize,
}

/// Writes the site into `dir` (created if missing).
pub fn write_static(ctx: &Ctx, dir: &Path) -> Result<StaticReport, UiError> {
    let mut report = StaticReport::default();
    let mut put = |rel: &str, bytes: &[u8], page: bool| -> Result<(), UiError> {
        let path = dir.join(rel);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)
                .map_err(|e| UiError::Io(format!("{}: {e}", parent.display())))?;
        }
        write_beside(&path, bytes).map_err(|e| UiError::Io(format!("{}: {e}", path.display())))?;
        if page {
            report.pages += 1;
        } else {
            report.files += 1;
        }
        Ok(())
    };
    let top = Site::Static { depth: 0 };
    put(
        "index.html",
        pages::graph::render(ctx, top)?.as_bytes(),
        true,
    )?;
    let rows = pages::experiments::rows(ctx, &[])?;
    // Every metric the baseline recorded, for the diffs (the table shows the chosen ones).
    let every = pages::experiments::all_metrics(ctx);
    let all = if every.is_empty() {
        rows.clone()
    } else {
        pages::experiments::rows(ctx, &every)?
    };
    put(
        "experiments.html",
        pages::experiments::render_rows(top, &rows, Some(&all)).as_bytes(),
        true,
    )?;
    for m in &rows.metrics {
        let name = format!("{}.html", pages::experiments::static_plot_page(m));
        put(
            &name,
            pages::experiments::plot_of(top, &rows, m).as_bytes(),
            true,
        )?;
    }
    if let Some(baseline) = all.rows.iter().find(|r| r.name == "baseline") {
        let down = Site::Static { depth: 1 };
        for r in all.rows.iter().filter(|r| r.name != "baseline") {
            let name = format!("{}.html", pages::compare::static_diff_page(&r.name));
            let html = pages::compare::render_row_diff(down, baseline, r);
            put(&name, html.as_bytes(), true)?;
        }
    }
    put(
        "report.html",
        pages::report::render(ctx, top)?.as_bytes(),
        true,
    )?;
    let snap = ctx.snapshot()?;
    for st in snap.plan.stages.iter().filter(|s| s.group.is_none()) {
        if let Some(html) = pages::stage::render(ctx, top, &st.name)? {
            put(&format!("stages/{}.html", st.name), html.as_bytes(), true)?;
        }
    }
    put("ui.js", JS.as_bytes(), false)?;
    for src in files_under(&ctx.ws.results_dir) {
        let Ok(rel) = src.strip_prefix(&ctx.ws.dir) else {
            continue;
        };
        let bytes =
            std::fs::read(&src).map_err(|e| UiError::Io(format!("{}: {e}", src.display())))?;
        put(&format!("files/{}", rel.to_string_lossy()), &bytes, false)?;
    }
    Ok(report)
}

/// The regular files under `dir`, sorted (links not followed).
fn files_under(dir: &Path) -> Vec<std::path::PathBuf> {
    crate::snapshot::entries_under(dir)
        .into_iter()
        .filter(|p| std::fs::symlink_metadata(p).is_ok_and(|m| m.is_file()))
        .collect()
}
