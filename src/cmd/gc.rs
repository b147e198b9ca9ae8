//! `pipeline gc [--dry-run]`.

use super::{fail, print_json};
use crate::Global;
use engine::{Registry, Workspace};

#[derive(clap::Args)]
pub struct Args {
    /// Only report what would be removed.
    #[arg(long)]
    pub dry_run: bool,
}

pub fn main(g: &Global, _reg: &Registry, a: Args) -> u8 {
    let ws = Workspace::for_pipeline_file(&g.pipeline_file());
    let quiet = g.quiet;
    let mut notice = |m: &str| {
        if !quiet {
            eprintln!("note: {m}");
        }
    };
    let r = match engine::ops::gc::gc(&ws, a.dry_run, &mut notice) {
        Ok(r) => r,
        Err(e) => return fail(&e),
    };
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
    0
}
