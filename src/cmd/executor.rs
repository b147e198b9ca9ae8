//! `--executor local|slurm` and the SLURM flags that `run` and `verify --rerun` share, and the
//! Ctrl-C handler of a SLURM run (SIGINT/SIGTERM cancel the run's jobs, then it exits).

use engine::exec::executor::{ExecutorChoice, Interrupt, SlurmOptions};
use engine::file::resources::{Resources, parse_mem, parse_name, parse_time};

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Threads of this process (-j of them).
    Local,
    /// Batch jobs on the SLURM cluster whose nodes share this workspace's filesystem.
    Slurm,
}

// The doc for rustdoc only: clap takes a flattened type's doc as the command's
// `about`, which with deferred subcommands (src/main.rs) would replace the command's.
#[cfg_attr(doc, doc = "Where instances execute.")]
#[derive(clap::Args, Clone, Debug)]
pub struct ExecutorArgs {
    /// Where instances execute: `local` (threads here, see -j) or `slurm` (sbatch jobs that
    /// run `pipeline worker` on the cluster; the workspace must be on a filesystem every node
    /// shares).
    #[arg(long, value_enum, default_value_t = Kind::Local)]
    pub executor: Kind,
    /// SLURM partition for the jobs [default: the cluster's default partition].
    #[arg(long, value_name = "P", value_parser = |s: &str| parse_name("partition", s))]
    pub partition: Option<String>,
    /// SLURM account to charge.
    #[arg(long, value_name = "A", value_parser = |s: &str| parse_name("account", s))]
    pub account: Option<String>,
    /// Time limit per job: minutes, MM:SS, HH:MM:SS or D-HH:MM:SS [default: the partition's].
    #[arg(long, value_name = "T", value_parser = parse_time)]
    pub time: Option<String>,
    /// Memory per job: megabytes, or with K, M, G or T (500M, 4G) [default: the partition's].
    #[arg(long, value_name = "M", value_parser = parse_mem)]
    pub mem: Option<String>,
    /// At most N of the run's jobs queued or running at once [default: the partition's CPU
    /// count, at most 100].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub max_jobs: Option<u64>,
    /// Instances per job [default: a stage's instances spread evenly over --max-jobs jobs].
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u64).range(1..))]
    pub chunk: Option<u64>,
}

impl ExecutorArgs {
    /// The executor the flags choose, or a usage error (SLURM flags without `--executor
    /// slurm`), with the Ctrl-C handler installed.
    pub fn choice(&self, interrupt: &Interrupt) -> Result<ExecutorChoice, String> {
        let choice = self.chosen()?;
        install_interrupt_handler(interrupt);
        Ok(choice)
    }

    /// [`ExecutorArgs::choice`], with the Ctrl-C handler installed only when the run
    /// plans ([`Interrupt::arm`]): a replayed no-op starts no handler thread.
    pub fn choice_armed(&self, interrupt: &Interrupt) -> Result<ExecutorChoice, String> {
        let choice = self.chosen()?;
        interrupt.on_arm(install_interrupt_handler);
        Ok(choice)
    }

    /// The executor the flags choose, or a usage error.
    fn chosen(&self) -> Result<ExecutorChoice, String> {
        let defaults = Resources {
            partition: self.partition.clone(),
            account: self.account.clone(),
            time: self.time.clone(),
            mem: self.mem.clone(),
            chunk: self.chunk.map(|c| c as usize),
            ..Resources::default()
        };
        if self.executor == Kind::Local {
            let given = [
                ("--partition", defaults.partition.is_some()),
                ("--account", defaults.account.is_some()),
                ("--time", defaults.time.is_some()),
                ("--mem", defaults.mem.is_some()),
                ("--chunk", defaults.chunk.is_some()),
                ("--max-jobs", self.max_jobs.is_some()),
            ];
            if let Some((flag, _)) = given.iter().find(|(_, g)| *g) {
                return Err(format!(
                    "{flag} applies to SLURM jobs; add --executor slurm (the local executor takes -j)"
                ));
            }
            return Ok(ExecutorChoice::Local);
        }
        Ok(ExecutorChoice::Slurm(Box::new(SlurmOptions {
            defaults,
            max_jobs: self.max_jobs.map(|n| n as usize),
            worker_exe: None,
        })))
    }
}

/// SIGINT/SIGTERM: the process groups of running `command` stages are killed; while the run
/// holds SLURM jobs it is asked to cancel them and stop (a second signal exits at once); at
/// any other moment it exits at once, which is safe (every write is atomic; the next run
/// resumes) once the temporary directories in use (`engine::base::scratch`) are removed.
/// Installed once per process.
pub(crate) fn install_interrupt_handler(interrupt: &Interrupt) {
    static INSTALLED: std::sync::Once = std::sync::Once::new();
    let mut first = false;
    INSTALLED.call_once(|| first = true);
    if !first {
        return;
    }
    let i = interrupt.clone();
    let r = ctrlc::set_handler(move || {
        // Programs of `command` stages run in process groups of their own (so a timeout
        // can kill all of them): no child outlives the run.
        engine::base::scratch::mark_interrupted();
        engine::kinds::command::kill_running();
        if !i.is_deferring() {
            // Exiting skips destructors: remove the temporary directories in use first.
            engine::base::scratch::remove_all();
            std::process::exit(130);
        }
        if i.is_requested() {
            eprintln!(
                "interrupted again: exiting now; this run's SLURM jobs may still be queued (the next run cancels them)"
            );
            engine::base::scratch::remove_all();
            std::process::exit(130);
        }
        eprintln!("interrupted: cancelling this run's SLURM jobs (Ctrl-C again to exit at once)");
        i.request();
    });
    if let Err(e) = r {
        eprintln!(
            "note: no Ctrl-C handler ({e}); an interrupt would leave this run's SLURM jobs queued"
        );
    }
}
