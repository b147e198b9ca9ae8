//! `pipeline`: the command line of the reproducible pipeline. Parses flags, builds the
//! registry of stage kinds, dispatches to one module per subcommand (each calls the
//! operations below it and renders their reports) and maps the result to an exit code in one
//! place, `error::exit_code` (0 ok; 1 a stage failed or verification found a difference; 2
//! bad usage or a bad pipeline file; 130 interrupted).
//!
//! The process starts at the C `main` below, not through std's runtime (`#![no_main]`): that
//! runtime's start reads `/proc/self/maps` to place a guard page for the main thread's stack
//! (about 0.2 M instructions and 12 system calls, most of a replayed status's fixed cost
//! beside the loader), for a message on a stack overflow that is otherwise a plain SIGSEGV.
//! What else it did is done here: closed standard descriptors reopened on `/dev/null`, a
//! panic ending the process with code 101, stdout flushed at the end. Arguments still come
//! from std (glibc hands them to its `.init_array` hook). The unit tests' binary keeps the
//! test harness's own `main`.
#![cfg_attr(not(test), no_main)]

mod bench;
mod cmd;
mod error;
mod fast_args;
mod global;
mod progress;

use clap::{CommandFactory, Parser, Subcommand};
use engine::Registry;
pub use global::Global;
use global::{Executes, Nothing, Plans, Reads, Selects, Sizes, With};

/// Every stage kind this binary knows.
fn registry() -> Registry {
    let mut reg = Registry::new();
    engine::kinds::register(&mut reg);
    stages::register(&mut reg);
    reg
}

/// The clap definition of the whole command line (for completions and manual pages).
pub fn cli_command() -> clap::Command {
    Cli::command()
}

#[derive(Parser)]
#[command(
    name = "pipeline",
    version = env!("PIPELINE_VERSION_SHORT"),
    long_version = concat!(
        env!("CARGO_PKG_VERSION"),
        "\ncommit: ",
        env!("PIPELINE_COMMIT_TEXT"),
        "\nfeatures: ",
        env!("PIPELINE_FEATURES_TEXT"),
        "\nlink: ",
        env!("PIPELINE_LINK_TEXT")
    ),
    about = "Declarative, content-addressed, seeded pipeline runner",
    propagate_version = true
)]
struct Cli {
    #[command(flatten)]
    global: global::TopLevel,
    #[command(subcommand)]
    command: Command,
}

// Each subcommand's arguments are built only when it is the one parsed (`defer`): a run
// does not construct the other commands' hundreds of `Arg`s.
#[derive(Subcommand)]
#[command(defer = true)]
enum Command {
    /// Run the targets (default: all stages) and whatever they need.
    Run(With<cmd::run::Args, Executes>),
    /// What would run, and (with --why) the exact reason.
    Status(With<cmd::status::Args, Executes>),
    /// Print the stage graph.
    Dag(With<cmd::dag::Args, Reads>),
    /// Check the store and results/ against the lock (--rerun: recompute and compare).
    Verify(With<cmd::verify::Args, Executes>),
    /// Print an artifact (STAGE[.OUTPUT], or STAGE[k=v,...].OUTPUT for a matrix item).
    Show(With<cmd::show::Args, Reads>),
    /// Remove store objects that no lock refers to.
    Gc(cmd::gc::Args),
    /// Upload what the lock refers to and a remote cache lacks (resumable).
    Push(With<cmd::push::Args, Plans>),
    /// Download what the lock refers to from a remote cache into the local store.
    Pull(With<cmd::pull::Args, Plans>),
    /// List the stage kinds with their inputs and outputs.
    Kinds(cmd::kinds::Args),
    /// Measure the engine's overhead on generated pipelines (prints a table beside the peers').
    /// A developer's tool: not listed in --help.
    #[command(hide = true)]
    BenchEngine(cmd::bench::Args),
    /// Write the paper's pipeline.yaml and its datasets into a directory (default: here).
    Init(cmd::init::Args),
    /// Exact inference on a Bayesian network: posterior of a variable given evidence.
    Query(With<cmd::query::Args, Reads>),
    /// Bayesian inverse reinforcement learning on a finite MDP given as JSON files.
    Birl(With<cmd::birl::Args, Sizes>),
    /// Learn a Bayesian network (structure and parameters) from a CSV file; write BIF.
    Learn(cmd::learn::Args),
    /// Write the latest run as one MCAP run archive (pipeline, lock, inputs, events, artifacts).
    Archive(With<cmd::archive::Args, Reads>),
    #[command(flatten)]
    Eager(Eager),
    /// Export demonstrations and rollouts as a ROS 2 bag (`--ros2 OUT.mcap`).
    Export(cmd::export_ros2::Args),
    /// Experiments and sweeps: run, list, show, diff, plot, remove, promote.
    #[command(subcommand)]
    Exp(cmd::exp::Command),
    /// A read-only browser view of the workspace: the stage graph (live while a run goes),
    /// each stage's outputs, the experiments side by side, the report.
    Ui(With<cmd::ui::Args, Plans>),
    /// The metrics of the baseline (or of --exp NAME), as STAGE.METRIC.
    Metrics(With<cmd::metrics::Args, Selects>),
    /// Print the JSON Schema of the pipeline file (kinds and their params included), for
    /// editors.
    Schema(cmd::schema::Args),
    /// Print the shell completion script for SHELL.
    Completions(cmd::shell::CompletionsArgs),
    /// Print the manual page of pipeline or of one command (roff), or write them all (--dir).
    Man(cmd::shell::ManArgs),
    /// Run the instances of one SLURM job against the shared store (what the batch scripts
    /// of `run --executor slurm` call). Not for people: not listed in --help.
    #[command(hide = true)]
    Worker(cmd::worker::Args),
}

// The subcommands whose arguments are built with the command line's: `inspect`'s positional
// `file` must exist before the global `--file` is propagated (which skips a command that has
// an argument of its id), else a deferred `inspect` would have both. Flattened in place, so
// the commands are listed in the same order.
#[derive(Subcommand)]
enum Eager {
    /// Summarise any MCAP file or ROS 2 bag (a run archive: check every attachment's hash).
    Inspect(cmd::inspect::Args),
}

impl Command {
    /// The command's name and the scoped global options it offers.
    fn scope(&self) -> (&'static str, &dyn global::Applies) {
        match self {
            Command::Run(a) => ("run", &a.scope),
            Command::Status(a) => ("status", &a.scope),
            Command::Dag(a) => ("dag", &a.scope),
            Command::Verify(a) => ("verify", &a.scope),
            Command::Show(a) => ("show", &a.scope),
            Command::Push(a) => ("push", &a.scope),
            Command::Pull(a) => ("pull", &a.scope),
            Command::Query(a) => ("query", &a.scope),
            Command::Birl(a) => ("birl", &a.scope),
            Command::Archive(a) => ("archive", &a.scope),
            Command::Metrics(a) => ("metrics", &a.scope),
            Command::Ui(a) => ("ui", &a.scope),
            Command::Exp(c) => c.scope(),
            Command::Gc(_) => ("gc", &Nothing {}),
            Command::Kinds(_) => ("kinds", &Nothing {}),
            Command::BenchEngine(_) => ("bench-engine", &Nothing {}),
            Command::Init(_) => ("init", &Nothing {}),
            Command::Learn(_) => ("learn", &Nothing {}),
            Command::Eager(Eager::Inspect(_)) => ("inspect", &Nothing {}),
            Command::Export(_) => ("export", &Nothing {}),
            Command::Schema(_) => ("schema", &Nothing {}),
            Command::Completions(_) => ("completions", &Nothing {}),
            Command::Man(_) => ("man", &Nothing {}),
            Command::Worker(_) => ("worker", &Nothing {}),
        }
    }
}

/// Runs the command with the global options merged for it.
fn dispatch(g: &Global, reg: &Registry, command: Command) -> error::CmdResult {
    match command {
        Command::Run(a) => cmd::run::main(g, reg, a.args),
        Command::Status(a) => cmd::status::main(g, reg, a.args),
        Command::Dag(a) => cmd::dag::main(g, reg, a.args),
        Command::Verify(a) => cmd::verify::main(g, reg, a.args),
        Command::Show(a) => cmd::show::main(g, reg, a.args),
        Command::Gc(a) => cmd::gc::main(g, reg, a),
        Command::Push(a) => cmd::push::main(g, reg, a.args),
        Command::Pull(a) => cmd::pull::main(g, reg, a.args),
        Command::Kinds(a) => cmd::kinds::main(g, reg, a),
        Command::BenchEngine(a) => cmd::bench::main(g, reg, a),
        Command::Init(a) => cmd::init::main(g, reg, a),
        Command::Query(a) => cmd::query::main(g, reg, a.args),
        Command::Birl(a) => cmd::birl::main(g, reg, a.args),
        Command::Learn(a) => cmd::learn::main(g, reg, a),
        Command::Archive(a) => cmd::archive::main(g, reg, a.args),
        Command::Eager(Eager::Inspect(a)) => cmd::inspect::main(g, reg, a),
        Command::Export(a) => cmd::export_ros2::main(g, reg, a),
        Command::Exp(c) => cmd::exp::main(g, reg, c),
        Command::Metrics(a) => cmd::metrics::main(g, reg, a.args),
        Command::Ui(a) => cmd::ui::main(g, reg, a.args),
        Command::Schema(a) => cmd::schema::main(g, reg, a),
        Command::Completions(a) => cmd::shell::completions(g, reg, a),
        Command::Man(a) => cmd::shell::man(g, reg, a),
        Command::Worker(a) => cmd::worker::main(g, reg, a),
    }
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

#[cfg_attr(test, allow(dead_code, reason = "the test harness has its own main"))]
/// Reopens any of the standard descriptors 0–2 that is closed on `/dev/null` (std's runtime
/// did the same): else the first file the command opens would take its number, and a
/// `println!` would write into it.
fn sanitize_standard_fds() {
    let mut fds = [0, 1, 2].map(|fd| libc::pollfd {
        fd,
        events: 0,
        revents: 0,
    });
    // SAFETY: `fds` is a valid array of three pollfd for the call's duration; opening
    // /dev/null takes the lowest free descriptor, which is the closed one.
    unsafe {
        if libc::poll(fds.as_mut_ptr(), 3, 0) == -1 {
            return;
        }
        for p in fds {
            if p.revents & libc::POLLNVAL != 0
                && libc::open(c"/dev/null".as_ptr(), libc::O_RDWR) == -1
            {
                libc::abort();
            }
        }
    }
}

/// The entry point (see the module doc): the command's exit code, 101 after a panic (whose
/// message the panic hook has printed), as std's runtime gives.
#[cfg(not(test))]
#[unsafe(no_mangle)]
extern "C" fn main(_argc: libc::c_int, _argv: *const *const libc::c_char) -> libc::c_int {
    sanitize_standard_fds();
    let code = std::panic::catch_unwind(run).unwrap_or(101);
    // What std's runtime does when `main` returns (`process::exit` does it too).
    let _ = std::io::Write::flush(&mut std::io::stdout());
    libc::c_int::from(code)
}

#[cfg_attr(test, allow(dead_code, reason = "the test harness has its own main"))]
fn run() -> u8 {
    default_sigpipe();
    // The few vectors of a replayed status or no-op are parsed without clap; every other
    // one, help and errors by clap as before (`fast_args`).
    let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    let cli = fast_args::parse(&args).unwrap_or_else(|| Cli::parse_from(args));
    let reg = registry();
    let global = {
        let (name, scope) = cli.command.scope();
        cli.global.global(name, scope)
    };
    let result = global.and_then(|g| dispatch(&g, &reg, cli.command));
    let code = error::exit_code(result);
    if engine::base::scratch::interrupted() {
        // The command finished while the interrupt handler was cleaning up (a killed
        // `command` stage ends its instance at once): wait for the cleanup, end as
        // interrupted.
        engine::base::scratch::remove_all();
        return 130;
    }
    code
}
