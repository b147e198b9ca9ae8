//! The engine's top-level error, with the exit code the CLI maps it to. It lives in the store
//! phase, the first whose errors it wraps (a pipeline-file error, a store error, a failed
//! write); every phase from here up returns it.

use crate::file::PipelineError;
use crate::store::StoreError;

#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The pipeline file (or an override) is wrong: exit 2.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// Bad command-line usage (unknown target, bad selector): exit 2.
    #[error("{0}")]
    Usage(String),
    /// A declared input file cannot be read: exit 2.
    #[error("{0}")]
    Input(String),
    /// The store could not be read or written: exit 1.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// A workspace file (a lock, `results/`, an experiment's files) could not be written:
    /// exit 1.
    #[error(transparent)]
    Write(#[from] crate::base::atomic::WriteError),
    /// Anything else that stops the command: exit 1.
    #[error("{0}")]
    Failed(String),
    /// Stopped by Ctrl-C (SIGINT/SIGTERM) before it could finish: exit 130. The text says
    /// what was cleaned up (cancelled cluster jobs), if anything.
    #[error("interrupted{}", if .0.is_empty() { String::new() } else { format!(" ({})", .0) })]
    Interrupted(String),
}

impl EngineError {
    pub fn exit_code(&self) -> i32 {
        match self {
            EngineError::Pipeline(_) | EngineError::Usage(_) | EngineError::Input(_) => 2,
            EngineError::Store(_) | EngineError::Write(_) | EngineError::Failed(_) => 1,
            EngineError::Interrupted(_) => 130,
        }
    }
}
