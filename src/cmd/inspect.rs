//! `pipeline inspect FILE.mcap [--json]`: summarises a run archive (stages, counts, hashes,
//! input files, metrics, environment, overrides) and checks every attachment against its
//! recorded hash. Exit 0 when all match, 1 when any does not, 2 when the file is not a
//! readable run archive (the error names the record and its byte offset).

use super::print_json;
use crate::Global;
use crate::error::{CliError, CmdResult, Outcome};
use engine::Registry;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The run archive (written by `pipeline archive`).
    #[arg(value_name = "FILE.mcap")]
    pub file: PathBuf,
}

pub fn main(g: &Global, _reg: &Registry, a: Args) -> CmdResult {
    let shown = a.file.display().to_string();
    let bytes =
        std::fs::read(&a.file).map_err(|e| CliError::usage(format!("cannot read {shown}: {e}")))?;
    let report = archive::inspect(&bytes).map_err(|e| CliError::usage(format!("{shown}: {e}")))?;
    if g.json {
        print_json(&report);
    } else {
        // A closed pipe (`pipeline inspect x.mcap | head`) is not an error worth a panic.
        use std::io::Write;
        let _ = writeln!(std::io::stdout().lock(), "{report}");
    }
    let bad = report.mismatched_attachments();
    if bad.is_empty() {
        return Ok(Outcome::Success);
    }
    Err(CliError::failed(format!(
        "{shown}: {} attachment{} do{} not match {} recorded hash: {}",
        bad.len(),
        if bad.len() == 1 { "" } else { "s" },
        if bad.len() == 1 { "es" } else { "" },
        if bad.len() == 1 { "its" } else { "their" },
        bad.join(", ")
    )))
}
