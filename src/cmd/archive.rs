//! `pipeline archive [-o FILE.mcap] [--no-artifacts]` writes the latest run as one MCAP run
//! archive, and `pipeline run --from-archive FILE.mcap` re-executes an archive in a fresh
//! workspace and compares the outputs with the archived hashes (the reviewer's check). Both
//! are operations of the `runarchive` crate; this module parses, calls them and renders.

use super::{default_jobs, note_sink, print_json};
use crate::Global;
use crate::error::{CliError, CmdResult, Outcome};
use crate::progress::progress_sink;
use engine::Registry;
use runarchive::write::describe_overrides;
use runarchive::{ArchiveOptions, RerunOptions, RerunReport};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// Where to write the archive [default: <pipeline stem>.mcap in the workspace].
    #[arg(short = 'o', long = "output", value_name = "FILE.mcap")]
    pub output: Option<PathBuf>,
    /// Record only the artifacts' hashes, not their bytes (input files are always kept).
    #[arg(long)]
    pub no_artifacts: bool,
    /// Replace an existing file at -o (never the workspace's own files: pipeline file,
    /// locks, declared inputs, results/ and the store).
    #[arg(long)]
    pub force: bool,
}

pub fn main(g: &Global, reg: &Registry, a: Args) -> CmdResult {
    // The baseline, or with --exp (or --set) an experiment's latest run.
    let (ws, _, _) = super::view(g)?;
    let opts = ArchiveOptions {
        output: a.output.clone(),
        with_bytes: !a.no_artifacts,
        force: a.force,
        set: g.set.clone(),
        plan: g.plan_options(),
        tool_version: format!("pipeline {}", env!("CARGO_PKG_VERSION")),
        threads: default_jobs(),
    };
    let summary = runarchive::archive_workspace(&ws, reg, &opts, &mut note_sink(g))?;
    if g.json {
        print_json(&summary);
    } else if !g.quiet {
        eprintln!(
            "wrote {}: {} bytes; {} stages, {} artifacts ({}), {} input file{}",
            summary.path,
            summary.bytes,
            summary.stages,
            summary.artifacts,
            if a.no_artifacts {
                "hashes only".to_string()
            } else {
                format!("{} with bytes", summary.artifacts_with_bytes)
            },
            summary.inputs,
            if summary.inputs == 1 { "" } else { "s" }
        );
    }
    Ok(Outcome::Success)
}

/// Re-executes the pipeline archived in `file` in a fresh workspace (a temporary directory,
/// or `keep`), and compares the outputs with the archived hashes. Exit 0 when every archived
/// artifact is reproduced and nothing else is produced, 1 otherwise, 2 when the archive
/// cannot be read or restored.
pub fn run_from_archive(
    g: &Global,
    reg: &Registry,
    file: &Path,
    jobs: Option<usize>,
    keep: Option<&Path>,
    allow_commands: bool,
) -> CmdResult {
    if !g.set.is_empty() {
        return Err(CliError::usage(
            "--set cannot be combined with --from-archive: the archive's own overrides are \
             re-applied (`pipeline inspect` lists them)",
        ));
    }
    if g.file.is_some() {
        return Err(CliError::usage(
            "-f cannot be combined with --from-archive: the archive holds its own pipeline file",
        ));
    }
    if keep.is_none() {
        // An interrupt removes the temporary directory too.
        super::executor::install_interrupt_handler(&engine::exec::executor::Interrupt::default());
    }
    let opts = RerunOptions {
        jobs: jobs.unwrap_or_else(default_jobs).max(1),
        keep: keep.map(Path::to_path_buf),
        plan: g.plan_options(),
        allow_commands,
    };
    let mut sink = progress_sink(g);
    let report = runarchive::rerun(reg, file, &opts, sink.as_mut(), &mut note_sink(g))?;
    drop(sink);
    if g.json {
        print_json(&report);
    } else {
        print_rerun(g, &report);
    }
    Ok(Outcome::of(report.ok))
}

/// A re-run for people: its failures, the first differences, notes, and the verdict.
fn print_rerun(g: &Global, r: &RerunReport) {
    let quiet = g.quiet;
    for f in &r.failures {
        eprintln!("error: re-run: stage {} failed: {}", f.instance, f.message);
    }
    const SHOWN: usize = 20;
    for (n, d) in r.differences.iter().enumerate().take(SHOWN) {
        let lead = if n == 0 {
            "first difference"
        } else {
            "difference"
        };
        eprintln!("{lead}: {d}");
    }
    if r.differences.len() > SHOWN {
        eprintln!("... and {} more differences", r.differences.len() - SHOWN);
    }
    if !r.lock_matches && !quiet {
        eprintln!(
            "note: the re-run's lock differs from the archived one{}",
            r.lock_difference
                .as_ref()
                .map(|(n, a, b)| format!(" (line {n}: archived `{a}`, re-run `{b}`)"))
                .unwrap_or_default()
        );
    }
    if let Some(dir) = &r.workspace
        && !quiet
    {
        eprintln!("note: kept the restored workspace in {dir}");
        if !r.overrides.is_empty() {
            eprintln!(
                "note: the archived run used {}; give the same flags to commands there",
                describe_overrides(&r.overrides)
            );
        }
        if let Some(dir) = &r.absolute_inputs {
            eprintln!(
                "note: its pipeline file names absolute input paths; the restored copies \
                 are under {}",
                dir.display()
            );
        }
    }
    if r.ok && !quiet {
        eprintln!(
            "ok: re-executed {} ({} instances, {} executed): all {} archived \
             artifacts reproduced bit for bit",
            r.archive,
            r.executed + r.cached,
            r.executed,
            r.artifacts_compared
        );
    } else if !r.ok {
        eprintln!(
            "error: the re-run does not reproduce {}: {} difference{} in {} archived \
             artifacts{}",
            r.archive,
            r.differences.len(),
            if r.differences.len() == 1 { "" } else { "s" },
            r.artifacts_compared,
            if r.run_ok {
                String::new()
            } else {
                format!(", {} failed", r.not_completed)
            }
        );
    }
}
