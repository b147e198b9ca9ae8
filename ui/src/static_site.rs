//! `pipeline ui --static DIR`: the same pages written as files (links relative, no server),
//! with the published results they show copied under `files/`. Every file is written
//! atomically; a page a static site cannot answer (a diff of two chosen experiments) is
//! left out and the experiments page says so.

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
    put(
        "experiments.html",
        pages::experiments::render(ctx, top, &[])?.as_bytes(),
        true,
    )?;
    for m in &rows.metrics {
        let name = format!("{}.html", pages::experiments::static_plot_page(m));
        put(
            &name,
            pages::experiments::render_plot(ctx, top, m)?.as_bytes(),
            true,
        )?;
    }
    put(
        "report.html",
        pages::report::render(ctx, top)?.as_bytes(),
        true,
    )?;
    let plan = ctx.plan()?;
    for st in plan.stages.iter().filter(|s| s.group.is_none()) {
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
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let Ok(t) = e.file_type() else { continue };
            if t.is_dir() {
                todo.push(e.path());
            } else if t.is_file() {
                out.push(e.path());
            }
        }
    }
    out.sort();
    out
}
