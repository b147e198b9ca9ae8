//! The command line's one error type and its one mapping to exit codes.
//!
//! Every subcommand returns `Result<Outcome, CliError>`: an [`Outcome`] when it ran to its
//! end and said what it found (a run whose stages failed, a verification that found a
//! difference, a transfer left incomplete: those are findings, already reported), a
//! [`CliError`] when it stopped. `main` prints the error once, as `error: MESSAGE`, and
//! ends with the code [`exit_code`] gives:
//!
//! | code | when |
//! |---|---|
//! | 0 | [`Outcome::Success`] |
//! | 1 | [`Outcome::Failure`]; [`CliError::Failed`], [`CliError::Stdout`]; an engine error of the store, a write or anything else that stops a command |
//! | 2 | [`CliError::Usage`]; an engine error of the pipeline file, of usage or of an input file; a run archive that cannot be read or restored; clap's own parse errors |
//! | 130 | [`Outcome::Interrupted`]; an interrupted engine operation; any command that ends while Ctrl-C cleans up |

use engine::EngineError;

/// How a command that ran to its end ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// It did what was asked, and everything it checked holds.
    Success,
    /// It ran, and reported what failed (stages, differences, refused transfers).
    Failure,
    /// Ctrl-C stopped it after it reported what finished.
    Interrupted,
}

impl Outcome {
    /// Success when `ok`, else failure.
    pub fn of(ok: bool) -> Outcome {
        if ok {
            Outcome::Success
        } else {
            Outcome::Failure
        }
    }
}

/// Why a command stopped.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// From the engine; its variant says the exit code (`EngineError::exit_code`).
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// From the run-archive bridge (`archive`, `run --from-archive`).
    #[error(transparent)]
    Archive(#[from] runarchive::RunArchiveError),
    /// Bad usage or bad input (a flag, a file given on the command line): exit 2.
    #[error("{0}")]
    Usage(String),
    /// The command could not do its work: exit 1.
    #[error("{0}")]
    Failed(String),
    /// Stdout could not be written (its reader is gone): exit 1, with nothing to say to
    /// anyone.
    #[error("writing stdout: {0}")]
    Stdout(std::io::Error),
}

impl CliError {
    /// A usage error (exit 2).
    pub fn usage(message: impl Into<String>) -> CliError {
        CliError::Usage(message.into())
    }

    /// A failure (exit 1).
    pub fn failed(message: impl Into<String>) -> CliError {
        CliError::Failed(message.into())
    }
}

/// The result of a subcommand.
pub type CmdResult = Result<Outcome, CliError>;

/// The process's exit code for a subcommand's result, printing the error (if any) on stderr.
pub fn exit_code(result: CmdResult) -> u8 {
    match result {
        Ok(Outcome::Success) => 0,
        Ok(Outcome::Failure) => 1,
        Ok(Outcome::Interrupted) => 130,
        Err(CliError::Stdout(_)) => 1,
        Err(e) => {
            eprintln!("error: {e}");
            match &e {
                CliError::Engine(e) => e.exit_code() as u8,
                CliError::Archive(e) => e.exit_code(),
                CliError::Usage(_) => 2,
                CliError::Failed(_) | CliError::Stdout(_) => 1,
            }
        }
    }
}
