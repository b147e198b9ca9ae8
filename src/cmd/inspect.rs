//! `pipeline inspect FILE.mcap [--json]`: summarises a run archive (stages, counts, hashes,
//! input files, metrics, environment, overrides) and checks every attachment against its
//! recorded hash. Exit 0 when all match, 1 when any does not, 2 when the file is not a
//! readable run archive (the error names the record and its byte offset).

use super::print_json;
use crate::Global;
use engine::Registry;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The run archive (written by `pipeline archive`).
    #[arg(value_name = "FILE.mcap")]
    pub file: PathBuf,
}

pub fn main(g: &Global, _reg: &Registry, a: Args) -> u8 {
    let shown = a.file.display().to_string();
    let bytes = match std::fs::read(&a.file) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: cannot read {shown}: {e}");
            return 2;
        }
    };
    let report = match archive::inspect(&bytes) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {shown}: {e}");
            return 2;
        }
    };
    if g.json {
        print_json(&report);
    } else {
        // A closed pipe (`pipeline inspect x.mcap | head`) is not an error worth a panic.
        use std::io::Write;
        let _ = writeln!(std::io::stdout().lock(), "{report}");
    }
    let bad = report.mismatched_attachments();
    if bad.is_empty() {
        0
    } else {
        eprintln!(
            "error: {shown}: {} attachment{} do{} not match {} recorded hash: {}",
            bad.len(),
            if bad.len() == 1 { "" } else { "s" },
            if bad.len() == 1 { "es" } else { "" },
            if bad.len() == 1 { "its" } else { "their" },
            bad.join(", ")
        );
        1
    }
}
