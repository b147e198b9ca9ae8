//! `pipeline run [STAGE...] [-j N] [--force STAGE]`.

use super::{default_jobs, fail, load, print_json};
use crate::Global;
use crate::progress::progress_sink;
use engine::Registry;
use engine::run::RunOptions;

#[derive(clap::Args)]
pub struct Args {
    /// Stages to build (default: all).
    pub targets: Vec<String>,
    /// Worker threads (default: number of CPUs).
    #[arg(short, long)]
    pub jobs: Option<usize>,
    /// Execute this stage even if its result is cached (repeatable).
    #[arg(long, value_name = "STAGE")]
    pub force: Vec<String>,
}

pub fn main(g: &Global, reg: &Registry, a: Args) -> u8 {
    let (ws, plan) = match load(g, reg) {
        Ok(x) => x,
        Err(code) => return code,
    };
    let opts = RunOptions {
        targets: a.targets,
        force: a.force,
        jobs: a.jobs.unwrap_or_else(default_jobs).max(1),
    };
    let mut sink = progress_sink(g);
    let quiet = g.quiet;
    let mut notice = |m: &str| {
        if !quiet {
            eprintln!("note: {m}");
        }
    };
    let report = match engine::run::run(&ws, &plan, &opts, sink.as_mut(), &mut notice) {
        Ok(r) => r,
        Err(e) => return fail(&e),
    };
    drop(sink);
    if g.json {
        print_json(&report);
    } else if !g.quiet {
        let mut line = format!(
            "{} instance{}: {} executed, {} cached",
            report.executed + report.cached + report.failed + report.skipped,
            if report.executed + report.cached + report.failed + report.skipped == 1 {
                ""
            } else {
                "s"
            },
            report.executed,
            report.cached
        );
        if report.failed > 0 {
            line += &format!(", {} failed", report.failed);
        }
        if report.skipped > 0 {
            line += &format!(", {} skipped", report.skipped);
        }
        line += &format!(" in {:.0} ms", report.duration_ms);
        if report.lock_changed {
            line += &format!(
                "; {} updated",
                ws.lock_file
                    .file_name()
                    .map(|f| f.to_string_lossy())
                    .unwrap_or_default()
            );
        }
        match report.published.len() {
            0 => {}
            1 => line += &format!("; wrote {}", report.published[0]),
            n => line += &format!("; wrote {n} files under results/"),
        }
        eprintln!("{line}");
    }
    for f in &report.failures {
        eprintln!("error: stage {} failed: {}", f.instance, f.message);
    }
    if report.ok { 0 } else { 1 }
}
