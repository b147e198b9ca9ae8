//! `pipeline inspect FILE [--full] [--detail] [--json]`: summarises any MCAP file or ROS 2 bag.
//!
//! A run archive is read from its file without holding it, every attachment checked against
//! its recorded hash (exit 0 when all match, 1 when any does not), and summarised one line
//! per stage (kind, what happened, how long it took, outputs); `--full` lists everything
//! (hashes, input files, artifacts, metrics, environment), `--json` gives the whole report. Anything else (the project's demonstrations and
//! Fig. 7 recordings, a ROS 2 bag as one `.mcap` or as its directory with `metadata.yaml`,
//! someone else's MCAP) gets `archive::summarize_mcap`'s summary: kind, profile, writer,
//! compression, channels with topics, schemas, encodings, message counts and log-time
//! ranges; `--detail` adds every message, decoded. Exit 2 when the file is not readable (the
//! error names the record and its byte offset, or the topic and message).

use super::print_json;
use crate::Global;
use crate::error::{CliError, CmdResult, Outcome};
use engine::Registry;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// A run archive (from `pipeline archive`), any other MCAP file, or a rosbag2 directory.
    #[arg(value_name = "FILE.mcap|BAG_DIR")]
    pub file: PathBuf,
    /// Also list every message (decoded: JSON as written, CDR with its ros2msg schema).
    #[arg(long)]
    pub detail: bool,
    /// For a run archive: list the environment and every input file, artifact and metric
    /// with its hash, not one line per stage.
    #[arg(long)]
    pub full: bool,
}

/// A file or a bag directory as `(name, bytes)`: the directory's `metadata.yaml` and its
/// `.mcap` files, in name order (the metadata says which belong to the bag).
pub fn read_mcap_or_bag(path: &Path) -> Result<Vec<(String, Vec<u8>)>, String> {
    let shown = path.display();
    if !path.is_dir() {
        let bytes = std::fs::read(path).map_err(|e| format!("cannot read {shown}: {e}"))?;
        return Ok(vec![(shown.to_string(), bytes)]);
    }
    let mut names: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| format!("cannot read directory {shown}: {e}"))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|x| x == "mcap")
                || archive::is_bag_metadata(&p.to_string_lossy())
        })
        .collect();
    names.sort();
    if names.is_empty() {
        return Err(format!(
            "{shown} is a directory without {} or .mcap files",
            archive::BAG_METADATA
        ));
    }
    names
        .into_iter()
        .map(|p| {
            let bytes =
                std::fs::read(&p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
            let name = p
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into());
            Ok((name, bytes))
        })
        .collect()
}

pub fn main(g: &Global, _reg: &Registry, a: Args) -> CmdResult {
    let shown = a.file.display().to_string();
    // A run archive is read from its file without holding it (issue 29.22); anything else
    // is read into memory for its summary.
    if !a.file.is_dir() {
        match archive::RunArchiveFile::open(&a.file) {
            Ok(run) => return run_archive(g, &shown, &run.inspect(), a.full),
            Err(archive::ArchiveError::Foreign { .. }) => {}
            Err(e @ archive::ArchiveError::Io { .. }) => {
                return Err(CliError::usage(e.to_string()));
            }
            Err(e) => return Err(CliError::usage(format!("{shown}: {e}"))),
        }
    }
    let files = read_mcap_or_bag(&a.file).map_err(CliError::usage)?;
    if let [(_, bytes)] = files.as_slice() {
        match archive::inspect(bytes) {
            Ok(report) => return run_archive(g, &shown, &report, a.full),
            Err(archive::ArchiveError::Foreign { .. }) => {}
            Err(e) => return Err(CliError::usage(format!("{shown}: {e}"))),
        }
    }
    let bag: Vec<archive::BagFile> = files
        .iter()
        .map(|(name, bytes)| archive::BagFile { name, bytes })
        .collect();
    let summary = archive::summarize_mcap(&bag, a.detail)
        .map_err(|e| CliError::usage(format!("{shown}: {e}")))?;
    show(g, &summary);
    Ok(Outcome::Success)
}

fn show<T: serde::Serialize + std::fmt::Display>(g: &Global, v: &T) {
    if g.json {
        print_json(v);
    } else {
        show_text(v);
    }
}

fn show_text(v: &dyn std::fmt::Display) {
    // A closed pipe (`pipeline inspect x.mcap | head`) is not an error worth a panic.
    use std::io::Write;
    let _ = writeln!(std::io::stdout().lock(), "{v}");
}

fn run_archive(g: &Global, shown: &str, report: &archive::InspectReport, full: bool) -> CmdResult {
    if full || g.json {
        show(g, report);
    } else {
        show_text(&report.summary());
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
