//! `pipeline push [--remote R] [--all|--exp NAME|--lock FILE]`: uploads every object and
//! run-cache entry the selected locks refer to and the remote lacks (`engine::ops::transfer`).

use super::remotes::{LockSelection, required, selected_locks};
use super::{fail, load, print_json};
use crate::Global;
use crate::progress::{human_bytes, transfer_progress};
use engine::Registry;
use engine::ops::transfer::TransferReport;
use engine::store::Store;

#[derive(clap::Args)]
pub struct Args {
    /// The remote: a URL (http(s)://, s3://, gs://, az://, file://) or a name declared under
    /// `remotes:` [default: PIPELINE_REMOTE, else the declared default].
    #[arg(long, value_name = "URL|NAME")]
    pub remote: Option<String>,
    #[command(flatten)]
    pub locks: LockSelection,
}

pub fn main(g: &Global, reg: &Registry, a: Args) -> u8 {
    let (ws, plan) = match load(g, reg) {
        Ok(x) => x,
        Err(code) => return code,
    };
    let remote = match required(&ws, &plan, a.remote.as_deref()) {
        Ok(r) => r,
        Err(e) => return fail(&e),
    };
    let locks = match selected_locks(&ws, &a.locks) {
        Ok(l) => l,
        Err(e) => return fail(&e),
    };
    let store = Store::open(&ws.store_dir);
    let progress = transfer_progress(g, "push");
    let report = engine::ops::transfer::push(&store, remote.cache(), &locks, progress.as_ref());
    drop(progress);
    finish(g, &report, "pushed to", "uploaded", "pipeline push")
}

/// Prints a transfer report (or its JSON) and returns the exit code: 0 when everything the
/// locks refer to is on the receiving side and nothing was refused, 1 otherwise. Errors go to
/// stderr with or without --json.
pub fn finish(g: &Global, r: &TransferReport, verb: &str, moved: &str, again: &str) -> u8 {
    if g.json {
        print_json(r);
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
    if r.complete && r.refused.is_empty() {
        0
    } else {
        1
    }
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
