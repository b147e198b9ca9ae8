//! The crate's one error type: every failure names what was wrong, where (file,
//! line, field or variable) and, where it helps, what would have been valid.

use std::path::PathBuf;

/// Everything that can go wrong in this crate. Library code never panics on bad
/// input; it returns one of these.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A text input (delimited data, state declarations, BIF, evidence) could not
    /// be parsed. `origin` names the file or input, `line` is 1-based; `column` (1-based,
    /// in characters) where the error is at one token, none where it is about a whole line
    /// or block.
    #[error("{origin}, line {line}{}: {message}", column_suffix(*.column))]
    Parse {
        origin: String,
        line: usize,
        column: Option<usize>,
        message: String,
    },

    /// A variable name that is not part of the data set or network.
    #[error("unknown variable '{name}'{context}; known variables: {known}")]
    UnknownVariable {
        name: String,
        /// Where the name was used, e.g. " in skip_columns" (may be empty).
        context: String,
        known: String,
    },

    /// A state name that is not one of the variable's states.
    #[error("unknown state '{state}' for variable '{variable}'{context}; valid states: {valid}")]
    UnknownState {
        variable: String,
        state: String,
        context: String,
        valid: String,
    },

    /// A variable or state index outside its range.
    #[error("{what} index {index} is out of range (there are {len})")]
    IndexOutOfRange {
        what: &'static str,
        index: usize,
        len: usize,
    },

    /// Adding an arc, or building a graph, would create a directed cycle.
    #[error("directed cycle: {0}")]
    Cycle(String),

    /// A structurally invalid graph (self-loop, wrong node count, ...).
    #[error("invalid graph: {0}")]
    InvalidDag(String),

    /// A data set that is internally inconsistent or does not fit the request.
    #[error("invalid data: {0}")]
    InvalidData(String),

    /// A configuration value that cannot be used (names the field).
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),

    /// A network whose CPTs, variables and graph do not fit together.
    #[error("invalid network: {0}")]
    InvalidNetwork(String),

    /// The evidence has probability zero under the network, so no posterior exists.
    #[error(
        "the evidence {evidence} has probability zero under the network; no posterior is defined"
    )]
    ImpossibleEvidence { evidence: String },

    /// A computation would need a table too large to allocate.
    #[error("too large: {0}")]
    TooLarge(String),

    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    /// A JSON document could not be read or written.
    #[error("{origin}: JSON: {source}")]
    Json {
        origin: String,
        #[source]
        source: serde_json::Error,
    },
}

/// Shorthand used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Comma-separated list of names, for "valid values are ..." messages.
pub(crate) fn join_names<S: AsRef<str>>(names: &[S]) -> String {
    let mut out = String::new();
    for (i, name) in names.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str(name.as_ref());
    }
    out
}

/// ", column N" for a parse error at one token, nothing otherwise.
fn column_suffix(column: Option<usize>) -> String {
    column.map_or_else(String::new, |c| format!(", column {c}"))
}
