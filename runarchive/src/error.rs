//! What stops an archive or a re-run, with the exit code the command line maps it to.

use engine::EngineError;

#[derive(Debug, thiserror::Error)]
pub enum RunArchiveError {
    /// From the engine (its variant says the exit code).
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// Bad input: a flag, an archive that cannot be read or restored, a pipeline that no
    /// longer loads, an input outside the workspace: exit 2.
    #[error("{0}")]
    Usage(String),
    /// The work could not be done (a file that cannot be written or read back, a damaged
    /// archive, an input that changed since the run): exit 1.
    #[error("{0}")]
    Failed(String),
}

impl RunArchiveError {
    /// The exit code: 2 for bad input, 1 for a failure, the engine's own otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            RunArchiveError::Engine(e) => e.exit_code() as u8,
            RunArchiveError::Usage(_) => 2,
            RunArchiveError::Failed(_) => 1,
        }
    }
}

pub(crate) fn usage(message: impl Into<String>) -> RunArchiveError {
    RunArchiveError::Usage(message.into())
}

pub(crate) fn failed(message: impl Into<String>) -> RunArchiveError {
    RunArchiveError::Failed(message.into())
}
