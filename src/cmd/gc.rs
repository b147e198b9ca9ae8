//! `pipeline gc [--dry-run]`.

use super::{note_sink, print_json};
use crate::Global;
use crate::error::{CmdResult, Outcome};
use engine::{Registry, Workspace};

#[derive(clap::Args)]
pub struct Args {
    /// Only report what would be removed.
    #[arg(long)]
    pub dry_run: bool,
}

pub fn main(g: &Global, _reg: &Registry, a: Args) -> CmdResult {
    let ws = Workspace::for_pipeline_file(&g.pipeline_file());
    let r = engine::ops::gc::gc(&ws, a.dry_run, &mut note_sink(g))?;
    if g.json {
        print_json(&r);
    } else if !g.quiet {
        let verb = if r.dry_run { "would remove" } else { "removed" };
        eprintln!(
            "{verb} {} objects and {} run-cache entries ({:.1} KiB); kept {} objects, {} entries referenced by {}",
            r.objects_removed,
            r.runs_removed,
            r.bytes_removed as f64 / 1024.0,
            r.objects_kept,
            r.runs_kept,
            if r.locks.is_empty() {
                "no lock".to_string()
            } else {
                r.locks.join(", ")
            }
        );
    }
    Ok(Outcome::Success)
}
