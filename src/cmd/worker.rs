//! `pipeline worker --store DIR JOBS.json`: runs the instances of one SLURM job against the
//! shared store. The batch scripts of `run --executor slurm` call it; exit 0 when every
//! instance succeeded, 1 when some failed (each left a failure record), 2 when the worker
//! could not start (it cannot see the store, or the job file is not one it reads).

use crate::Global;
use engine::Registry;
use engine::exec::worker::run_job_file;
use std::io::Write;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The workspace's store (its artifacts/ directory), as the coordinator sees it.
    #[arg(long, value_name = "DIR")]
    pub store: PathBuf,
    /// The job file the coordinator wrote under DIR/slurm/.
    #[arg(value_name = "JOBS.json")]
    pub job_file: PathBuf,
}

pub fn main(_g: &Global, reg: &Registry, a: Args) -> u8 {
    // The job's log files; a write that fails must not stop the work.
    let mut log = |failed: bool, line: &str| {
        let _ = if failed {
            writeln!(std::io::stderr(), "{line}")
        } else {
            writeln!(std::io::stdout(), "{line}")
        };
    };
    match run_job_file(reg, &a.store, &a.job_file, &mut log) {
        Ok(s) => {
            log(
                false,
                &format!("worker: {} instance(s) ran, {} failed", s.ok, s.failed),
            );
            u8::from(s.failed > 0)
        }
        Err(e) => {
            log(true, &format!("error: {e}"));
            2
        }
    }
}
