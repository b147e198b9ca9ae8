//! `pipeline verify [--rerun] [-j N] [--executor slurm ...]`.

use super::executor::ExecutorArgs;
use super::{default_jobs, load_recorded as load, print_json};
use crate::Global;
use crate::error::{CliError, CmdResult, Outcome};
use crate::progress::progress_sink;
use engine::Registry;
use engine::exec::executor::{ExecutorChoice, Interrupt};
use engine::ops::run::RunOptions;

#[derive(clap::Args)]
pub struct Args {
    /// Recompute everything into a fresh temporary store and compare bit for bit.
    #[arg(long)]
    pub rerun: bool,
    /// Worker threads for --rerun (default: number of CPUs).
    #[arg(short, long, value_parser = super::parse_jobs)]
    pub jobs: Option<usize>,
    #[command(flatten)]
    pub executor: ExecutorArgs,
}

pub fn main(g: &Global, reg: &Registry, a: Args) -> CmdResult {
    let (ws, plan) = load(g, reg)?;
    let interrupt = Interrupt::default();
    let executor = a.executor.choice(&interrupt).map_err(CliError::Usage)?;
    if !a.rerun && executor != ExecutorChoice::Local {
        return Err(CliError::usage(
            "--executor slurm applies to `verify --rerun` (plain `verify` executes nothing)",
        ));
    }
    let report = if a.rerun {
        let mut sink = progress_sink(g);
        let opts = RunOptions {
            jobs: a.jobs.unwrap_or_else(default_jobs).max(1),
            executor,
            interrupt,
            ..Default::default()
        };
        engine::ops::verify::verify_rerun_with(&ws, &plan, &opts, sink.as_mut())
    } else {
        engine::ops::verify::verify(&ws, &plan)
    }?;
    if g.json {
        print_json(&report);
    } else {
        for (n, p) in report.problems.iter().enumerate() {
            let lead = if n == 0 && report.rerun {
                "first difference"
            } else {
                "problem"
            };
            eprintln!("{lead}: {p}");
        }
        if report.ok && !g.quiet {
            let what = if report.rerun {
                "recomputed and bit-identical to"
            } else {
                "consistent with"
            };
            eprintln!(
                "ok: {} stages ({} instances) {what} {}",
                report.stages,
                report.instances,
                ws.lock_file
                    .file_name()
                    .map(|f| f.to_string_lossy())
                    .unwrap_or_default()
            );
        }
    }
    Ok(Outcome::of(report.ok))
}
