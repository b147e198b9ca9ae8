//! `/report`: the report as the run wrote it (the self-contained `report.html` a report
//! stage publishes) with the view's navigation bar, or a page saying there is none yet.

use crate::html::{Site, esc, page, with_nav};
use crate::state::{Ctx, UiError};
use std::path::PathBuf;

/// The newest report the baseline published: `results/STAGE/report.html` of the last stage
/// in the pipeline's order that has one.
pub fn report_file(ctx: &Ctx) -> Result<Option<PathBuf>, UiError> {
    let snap = ctx.snapshot()?;
    Ok(snap
        .plan
        .stages
        .iter()
        .rev()
        .filter(|s| s.group.is_none() && !s.is_matrix())
        .map(|s| ctx.ws.results_dir.join(&s.name).join("report.html"))
        .find(|p| p.is_file()))
}

/// The report page: the report itself with the navigation bar put first in its body (the
/// file in results/ is left as it is), or a note.
pub fn render(ctx: &Ctx, site: Site) -> Result<String, UiError> {
    if let Some(p) = report_file(ctx)? {
        let report = std::fs::read_to_string(&p)
            .map_err(|e| UiError::Io(format!("{}: {e}", p.display())))?;
        return Ok(with_nav(site, &report));
    }
    let body = format!(
        "<p>No report yet: `pipeline run` writes it (under {}/).</p>",
        esc(&ctx.ws.results_dir.display().to_string())
    );
    Ok(page(site, "report", "Report", &body))
}
