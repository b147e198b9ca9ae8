//! `pipeline`: the command line of the reproducible pipeline. Parses flags, builds the
//! registry of stage kinds, dispatches to one module per subcommand and maps errors to exit
//! codes (0 ok; 1 a stage failed or verification found a difference; 2 bad usage or a bad
//! pipeline file).

mod cmd;
mod progress;

use clap::{Parser, Subcommand};
use engine::Registry;
use std::path::PathBuf;
use std::process::ExitCode;

/// Every stage kind this binary knows.
fn registry() -> Registry {
    let mut reg = Registry::new();
    engine::kinds::register(&mut reg);
    stages::register(&mut reg);
    reg
}

#[derive(Parser)]
#[command(
    name = "pipeline",
    version,
    about = "Declarative, content-addressed, seeded pipeline runner",
    propagate_version = true
)]
struct Cli {
    #[command(flatten)]
    global: Global,
    #[command(subcommand)]
    command: Command,
}

/// Flags every subcommand accepts.
#[derive(clap::Args, Clone, Debug)]
pub struct Global {
    /// The pipeline file; its directory is the workspace [default: pipeline.yaml here or in
    /// the nearest parent directory that has one].
    #[arg(short = 'f', long = "file", global = true)]
    pub file: Option<PathBuf>,
    /// Override a value: STAGE.PARAM=VALUE, params.NAME=VALUE, STAGE.matrix.AXIS=VALUES or
    /// seed=N (VALUE is YAML). A run with overrides is an experiment: it writes under
    /// experiments/NAME/, never pipeline.lock or results/.
    #[arg(long = "set", global = true, value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Work on experiment NAME (its lock and results under experiments/NAME/; with --set, the
    /// overrides it runs with; without, the ones it recorded) [default with --set: a name
    /// made from the overrides, e.g. eta=5].
    #[arg(long = "exp", global = true, value_name = "NAME")]
    pub exp: Option<String>,
    /// Machine-readable output on stdout, as JSON, for run, status, verify, dag, gc, push,
    /// pull, kinds, query, birl, learn, archive, inspect, metrics and every exp subcommand; show,
    /// init, bench-engine and worker ignore it.
    #[arg(long, global = true)]
    pub json: bool,
    /// No progress or notices (errors still go to stderr).
    #[arg(short, long, global = true)]
    pub quiet: bool,
    /// Accept sizes over the limits (trials, MCMC steps, clusters, matrix instances, BIRL
    /// steps, network tables...); without it, a size over a limit is refused at plan time
    /// with the estimated cost (README, Limits).
    #[arg(long = "allow-large", global = true)]
    pub allow_large: bool,
    /// Let file inputs name files outside the workspace (the pipeline file's directory and
    /// the places its `allow_paths:` lists); `archive` then embeds them.
    #[arg(long, global = true)]
    pub allow_outside: bool,
}

impl Global {
    /// What every plan this command builds may accept (`--allow-large`, `--allow-outside`):
    /// passed down to the engine, which keeps no global of its own.
    pub fn plan_options(&self) -> engine::plan::PlanOptions {
        engine::plan::PlanOptions {
            allow_large: self.allow_large,
            allow_outside: self.allow_outside,
        }
    }

    /// The pipeline file: `-f FILE`, else the nearest `pipeline.yaml` from the current
    /// directory upwards (like git finds its repository), else `./pipeline.yaml` (whose
    /// absence is then reported by the command).
    pub fn pipeline_file(&self) -> PathBuf {
        if let Some(f) = &self.file {
            return f.clone();
        }
        let here = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
        here.ancestors()
            .map(|d| d.join("pipeline.yaml"))
            .find(|p| p.is_file())
            .unwrap_or_else(|| here.join("pipeline.yaml"))
    }
}

#[derive(Subcommand)]
enum Command {
    /// Run the targets (default: all stages) and whatever they need.
    Run(cmd::run::Args),
    /// What would run, and (with --why) the exact reason.
    Status(cmd::status::Args),
    /// Print the stage graph.
    Dag(cmd::dag::Args),
    /// Check the store and results/ against the lock (--rerun: recompute and compare).
    Verify(cmd::verify::Args),
    /// Print an artifact (STAGE[.OUTPUT], or STAGE[k=v,...].OUTPUT for a matrix item).
    Show(cmd::show::Args),
    /// Remove store objects that no lock refers to.
    Gc(cmd::gc::Args),
    /// Upload what the lock refers to and a remote cache lacks (resumable).
    Push(cmd::push::Args),
    /// Download what the lock refers to from a remote cache into the local store.
    Pull(cmd::pull::Args),
    /// List the stage kinds with their inputs and outputs.
    Kinds(cmd::kinds::Args),
    /// Measure the engine's overhead on generated pipelines (prints a table beside the peers').
    BenchEngine(cmd::bench::Args),
    /// Write the paper's pipeline.yaml and its datasets into a directory (default: here).
    Init(cmd::init::Args),
    /// Exact inference on a Bayesian network: posterior of a variable given evidence.
    Query(cmd::query::Args),
    /// Bayesian inverse reinforcement learning on a finite MDP given as JSON files.
    Birl(cmd::birl::Args),
    /// Learn a Bayesian network (structure and parameters) from a CSV file; write BIF.
    Learn(cmd::learn::Args),
    /// Write the latest run as one MCAP run archive (pipeline, lock, inputs, events, artifacts).
    Archive(cmd::archive::Args),
    /// Summarise a run archive and check every attachment against its recorded hash.
    Inspect(cmd::inspect::Args),
    /// Experiments and sweeps: run, list, show, diff, plot, remove, promote.
    #[command(subcommand)]
    Exp(cmd::exp::Command),
    /// The metrics of the baseline (or of --exp NAME), as STAGE.METRIC.
    Metrics(cmd::metrics::Args),
    /// Run the instances of one SLURM job against the shared store (what the batch scripts
    /// of `run --executor slurm` call).
    Worker(cmd::worker::Args),
}

/// Restores the default action of SIGPIPE (Rust ignores it, which turns a closed stdout pipe,
/// as in `pipeline dag | head -1`, into a panic on the next write): the process then ends
/// quietly, as other command-line tools do. Every file write is atomic, so ending there never
/// leaves a partial artifact.
fn default_sigpipe() {
    // SAFETY: setting a signal disposition to SIG_DFL at startup, before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    default_sigpipe();
    let cli = Cli::parse();
    let reg = registry();
    let code = match cli.command {
        Command::Run(a) => cmd::run::main(&cli.global, &reg, a),
        Command::Status(a) => cmd::status::main(&cli.global, &reg, a),
        Command::Dag(a) => cmd::dag::main(&cli.global, &reg, a),
        Command::Verify(a) => cmd::verify::main(&cli.global, &reg, a),
        Command::Show(a) => cmd::show::main(&cli.global, &reg, a),
        Command::Gc(a) => cmd::gc::main(&cli.global, &reg, a),
        Command::Push(a) => cmd::push::main(&cli.global, &reg, a),
        Command::Pull(a) => cmd::pull::main(&cli.global, &reg, a),
        Command::Kinds(a) => cmd::kinds::main(&cli.global, &reg, a),
        Command::BenchEngine(a) => cmd::bench::main(&cli.global, &reg, a),
        Command::Init(a) => cmd::init::main(&cli.global, &reg, a),
        Command::Query(a) => cmd::query::main(&cli.global, &reg, a),
        Command::Birl(a) => cmd::birl::main(&cli.global, &reg, a),
        Command::Learn(a) => cmd::learn::main(&cli.global, &reg, a),
        Command::Archive(a) => cmd::archive::main(&cli.global, &reg, a),
        Command::Inspect(a) => cmd::inspect::main(&cli.global, &reg, a),
        Command::Exp(c) => cmd::exp::main(&cli.global, &reg, c),
        Command::Metrics(a) => cmd::metrics::main(&cli.global, &reg, a),
        Command::Worker(a) => cmd::worker::main(&cli.global, &reg, a),
    };
    if engine::base::scratch::interrupted() {
        // The command finished while the interrupt handler was cleaning up (a killed
        // `command` stage ends its instance at once): wait for the cleanup, end as
        // interrupted.
        engine::base::scratch::remove_all();
        return ExitCode::from(130);
    }
    ExitCode::from(code)
}
