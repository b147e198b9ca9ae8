//! `pipeline pull [--remote R] [--all|--exp NAME|--lock FILE]`: downloads what the selected
//! locks refer to into the local store, re-hashing every object and refusing a mismatch, so
//! that the next `pipeline run` executes nothing (`engine::ops::transfer`).

use super::push::finish;
use super::remotes::{LockSelection, required, selected_locks};
use super::{fail, load};
use crate::Global;
use crate::progress::transfer_progress;
use engine::Registry;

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
    let quiet = g.quiet;
    let mut notice = |m: &str| {
        if !quiet {
            eprintln!("note: {m}");
        }
    };
    let progress = transfer_progress(g, "pull");
    let report = match engine::ops::transfer::pull(
        &ws,
        remote.cache(),
        &locks,
        progress.as_ref(),
        &mut notice,
    ) {
        Ok(r) => r,
        Err(e) => return fail(&e),
    };
    drop(progress);
    finish(g, &report, "pulled from", "downloaded", "pipeline pull")
}
