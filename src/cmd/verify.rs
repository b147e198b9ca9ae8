//! `pipeline verify [--rerun] [-j N] [--executor slurm ...]`.

use super::executor::ExecutorArgs;
use super::{default_jobs, fail, load_recorded as load, print_json};
use crate::Global;
use crate::progress::progress_sink;
use engine::EngineError;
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

pub fn main(g: &Global, reg: &Registry, a: Args) -> u8 {
    let (ws, plan) = match load(g, reg) {
        Ok(x) => x,
        Err(code) => return code,
    };
    let interrupt = Interrupt::default();
    let executor = match a.executor.choice(&interrupt) {
        Ok(e) => e,
        Err(m) => return fail(&EngineError::Usage(m)),
    };
    if !a.rerun && executor != ExecutorChoice::Local {
        return fail(&EngineError::Usage(
            "--executor slurm applies to `verify --rerun` (plain `verify` executes nothing)".into(),
        ));
    }
    let result = if a.rerun {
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
    };
    let report = match result {
        Ok(r) => r,
        Err(e) => return fail(&e),
    };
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
    if report.ok { 0 } else { 1 }
}
