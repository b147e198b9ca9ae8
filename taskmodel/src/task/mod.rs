//! The task declaration: slots, objects and their network features, robot actions, the
//! invalid state, the operator's mapping from network effects to slot outcomes, declared
//! equalities for the QP projection, and the real-world quirks the extracted model lacks.
//! Parses and validates `task.yaml` files and enumerates the task's states.
//!
//! The module is in four parts: `file` (the YAML structs serde reads), `model` (the validated
//! types and [`Task`]), `validate` (file to model, every check with the line it points at) and
//! `states` (state enumeration: a state holds one object per slot, the first slot most
//! significant, the invalid state last; names like `(E, Ball)`).
//!
//! File format (YAML, unknown fields rejected; `datasets/recycling/task.yaml` is the
//! annotated example):
//!
//! ```yaml
//! name: recycling
//! description: ...            # optional
//! source: ...                 # optional
//! slots: [Left, Right]        # order fixes the state index
//! objects:                    # order fixes the state index; exactly one `empty: true`
//!   - {name: E, label: empty, empty: true}
//!   - {name: Ball, label: Large Ball, features: {Shape: circle, Size: big}}
//! invalid_state: INV
//! network:                    # the effect model's vocabulary, used to check everything
//!   action_variable: Action
//!   effects: [ObjVel, Contact]          # queried jointly, in this order
//!   states: {Action: [grasp, tap, touch], Shape: [circle, box], ...}
//! primitives: [{name: Grasp, network_action: grasp}, ...]
//! actions: [{name: GrL, primitive: Grasp, slot: Left}, ...]   # order fixes the action index
//! outcomes:                   # exactly one rule per (non-empty object, primitive)
//!   - primitive: Grasp
//!     objects: [Box]
//!     cases:                  # first match wins; must cover every effect combination
//!       - {when: {Contact: long}, then: removed}
//!       - {when: {ObjVel: [slow]}, then: same}     # a state or a list of states
//!       - {otherwise: invalid}
//!   - {primitive: Touch, objects: [Ball], fixed: {removed: 1.0}}   # not from the network
//! equalities:                 # optional; enforced by `projection: qp`
//!   - {name: left-right mirror, mirror: {Left: Right, Right: Left}}
//!   - name: ...
//!     entries: [{action: TpR, from: "(Box, ball)", to: "(Box, E)"}, ...]   # all equal
//! quirks:                     # optional; applied only by the simulated true world
//!   - {name: ..., action: TpR, objects: [ball], occupied: [Left], empty: [], outcome: {same: 1.0}}
//! ```
//!
//! Outcomes are `removed` (the slot becomes empty), `same` (alias `unchanged`) and `invalid`
//! (the task goes to the invalid state). Rules are checked statically: every effect
//! combination reaches a case, every case can fire, fixed distributions sum to 1, and the
//! outcomes a rule can produce define the task's structural zeros.

mod file;
mod model;
mod states;
mod validate;

use std::path::Path;

use thiserror::Error;

pub use model::{
    EffectCase, Equality, EqualityKind, NetworkVocabulary, OutcomeMapping, OutcomeRule, Primitive,
    Quirk, Task, TaskAction, TaskObject, TransitionEntry,
};

/// A task file that could not be read, parsed or validated.
#[derive(Debug, Error)]
pub enum TaskError {
    #[error("cannot read task file {file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: not a valid task file:\n{message}")]
    Syntax { file: String, message: String },
    #[error("{file}{}: `{field}`: {message}", at_line(.line))]
    Invalid {
        file: String,
        /// 1-based line in the file, when known.
        line: Option<u64>,
        /// Path of the offending field, e.g. `actions[2].slot`.
        field: String,
        message: String,
    },
}

fn at_line(line: &Option<u64>) -> String {
    match line {
        Some(l) => format!(":{l}"),
        None => String::new(),
    }
}

impl Task {
    /// Parses and validates a task declaration. `file` names the source in error messages.
    pub fn from_yaml(text: &str, file: &str) -> Result<Task, TaskError> {
        let raw: file::TaskFile = serde_saphyr::from_str(text).map_err(|e| TaskError::Syntax {
            file: file.to_string(),
            message: e.without_snippet().to_string(),
        })?;
        validate::task(raw, &validate::Ctx { file })
    }

    /// Reads, parses and validates a task file.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Task, TaskError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| TaskError::Io {
            file: file.clone(),
            source,
        })?;
        Task::from_yaml(&text, &file)
    }

    /// This task with more equality constraints for `projection: qp`, declared in the same
    /// form as the task file's `equalities:` list (YAML or JSON text of a list). `origin`
    /// names the declarations in error messages (e.g. `params.equalities`); a name that the
    /// task already uses is an error.
    pub fn with_equalities(&self, text: &str, origin: &str) -> Result<Task, TaskError> {
        let raw: Vec<file::EqualityFile> =
            serde_saphyr::from_str(text).map_err(|e| TaskError::Syntax {
                file: origin.to_string(),
                message: e.without_snippet().to_string(),
            })?;
        let ctx = validate::Ctx { file: origin };
        let extra = validate::equalities(&ctx, self, &raw, "equalities", &self.equalities)?;
        let mut task = self.clone();
        task.equalities.extend(extra);
        Ok(task)
    }
}
