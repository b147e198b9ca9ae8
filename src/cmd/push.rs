//! `pipeline push [--remote R] [--all|--exp NAME|--lock FILE]`: uploads every object and
//! run-cache entry the selected locks refer to and the remote lacks (`engine::ops::transfer`).

pub use super::remotes::TransferArgs as Args;
use super::remotes::{TransferSides, transfer_sides};
use crate::Global;
use crate::error::{CmdResult, Outcome};
use crate::progress::{human_bytes, transfer_progress};
use engine::Registry;
use engine::ops::transfer::TransferReport;
use engine::store::Store;

pub fn main(g: &Global, reg: &Registry, a: Args) -> CmdResult {
    let TransferSides { ws, remote, locks } = transfer_sides(g, reg, &a)?;
    let store = Store::open(&ws.store_dir);
    let progress = transfer_progress(g, "push");
    let report = engine::ops::transfer::push(&store, remote.cache(), &locks, progress.as_ref());
    drop(progress);
    Ok(finish(g, &report, "pushed to", "uploaded", "pipeline push"))
}

/// Prints a transfer report (or its JSON): success when everything the locks refer to is on
/// the receiving side and nothing was refused, failure otherwise. Errors go to stderr with or
/// without --json.
pub fn finish(g: &Global, r: &TransferReport, verb: &str, moved: &str, again: &str) -> Outcome {
    if g.json {
        super::print_json(r);
    } else {
        for p in &r.problems {
            eprintln!("problem: {p}");
        }
        for p in &r.refused {
            eprintln!("refused: {p}");
        }
        if !g.quiet || !r.complete {
            eprintln!(
                "{verb} {}: {} objects ({} {moved}, {} already there{}), {} run-cache entries \
                 ({} {moved}, {} already there{}), {} in {:.1} s",
                r.remote,
                r.objects.total,
                r.objects.transferred,
                r.objects.present,
                others(&r.objects),
                r.entries.total,
                r.entries.transferred,
                r.entries.present,
                others(&r.entries),
                human_bytes(r.bytes),
                r.seconds
            );
        }
    }
    match &r.unavailable {
        Some(why) if r.forbidden => eprintln!("error: the remote refused: {why}"),
        Some(why) => eprintln!(
            "error: the remote stopped answering ({why}); what was transferred is complete on \
             both sides: run `{again}` again to finish"
        ),
        None if !r.complete || !r.refused.is_empty() => {
            eprintln!("error: not everything the lock refers to was transferred (see above)")
        }
        None => {}
    }
    Outcome::of(r.complete && r.refused.is_empty())
}

fn others(c: &engine::ops::transfer::Counts) -> String {
    let mut s = String::new();
    for (n, what) in [
        (c.refused, "refused"),
        (c.missing, "missing"),
        (c.failed, "failed"),
    ] {
        if n > 0 {
            s += &format!(", {n} {what}");
        }
    }
    s
}
