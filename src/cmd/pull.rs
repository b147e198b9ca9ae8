//! `pipeline pull [--remote R] [--all|--exp NAME|--lock FILE]`: downloads what the selected
//! locks refer to into the local store, re-hashing every object and refusing a mismatch, so
//! that the next `pipeline run` executes nothing (`engine::ops::transfer`).

use super::note_sink;
use super::push::finish;
pub use super::remotes::TransferArgs as Args;
use super::remotes::{TransferSides, transfer_sides};
use crate::Global;
use crate::error::CmdResult;
use crate::progress::transfer_progress;
use engine::Registry;

pub fn main(g: &Global, reg: &Registry, a: Args) -> CmdResult {
    let TransferSides { ws, remote, locks } = transfer_sides(g, reg, &a)?;
    let progress = transfer_progress(g, "pull");
    let report = engine::ops::transfer::pull(
        &ws,
        remote.cache(),
        &locks,
        progress.as_ref(),
        &mut note_sink(g),
    )?;
    drop(progress);
    Ok(finish(
        g,
        &report,
        "pulled from",
        "downloaded",
        "pipeline pull",
    ))
}
