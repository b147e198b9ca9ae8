//! Recognised state–action pairs: the hand-over from the affordance half of the pipeline
//! (`record_demonstrations`, `import_demonstrations`) to the task half (`imitate`).
//!
//! JSON form (canonical JSON when written by a stage):
//!
//! ```json
//! {"task": "recycling",
//!  "pairs": [{"state": "(E, Ball)", "action": "TcR"},
//!            {"state": "(Box, ball)", "action": "TpL", "demonstrated": "GrL"}]}
//! ```
//!
//! * `task`: the task's name (`Task::name`); a loader checks it.
//! * `state`, `action`: names as the task spells them (`Task::parse_state`,
//!   `Task::action_index`). `action` is what the learner should use: the action the robot
//!   *recognised* (or, for imported demonstrations without effects, the demonstrated one).
//! * `demonstrated` (optional): the action the demonstrator really performed, when known, so
//!   that a consumer can show recognition errors. It never enters learning.
//!
//! Unknown fields are rejected, so a typo in a hand-written file is an error, not silence.

use engine::OutputSpec;
use serde::{Deserialize, Serialize};
use taskmodel::Task;

/// The output a demonstration stage publishes its pairs as (this JSON form).
pub const PAIRS_OUTPUT: OutputSpec = OutputSpec::published(
    "pairs",
    "pairs.json",
    "recognised state-action pairs (stages::pairs form)",
);

/// One state–action pair, by name.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NamedPair {
    pub state: String,
    pub action: String,
    /// The demonstrator's true action, when known (for showing recognition errors).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub demonstrated: Option<String>,
}

/// A set of recognised state–action pairs for one task.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateActionPairs {
    pub task: String,
    pub pairs: Vec<NamedPair>,
}

/// One pair in index form, validated against a task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IndexedPair {
    pub state: usize,
    pub action: usize,
    pub demonstrated: Option<usize>,
}

/// Why a pairs file does not fit.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PairsError {
    #[error("state-action pairs JSON, line {line}, column {column}: {message}")]
    Json {
        line: usize,
        column: usize,
        message: String,
    },
    #[error("state-action pairs are for task `{found}`, but the task is `{expected}`")]
    Task { found: String, expected: String },
    #[error("state-action pair {index}: unknown state `{state}`; expected {hint}")]
    State {
        index: usize,
        state: String,
        hint: String,
    },
    #[error(
        "state-action pair {index}: unknown {field} `{action}`; the task's actions are {valid}"
    )]
    Action {
        index: usize,
        field: &'static str,
        action: String,
        valid: String,
    },
}

impl StateActionPairs {
    /// Parses the JSON form (no task check; see [`StateActionPairs::resolve`]).
    pub fn from_json(text: &str) -> Result<StateActionPairs, PairsError> {
        serde_json::from_str(text).map_err(|e| PairsError::Json {
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })
    }

    /// Parses the JSON form and checks every name against `task`.
    pub fn load(
        text: &str,
        task: &Task,
    ) -> Result<(StateActionPairs, Vec<IndexedPair>), PairsError> {
        let pairs = StateActionPairs::from_json(text)?;
        let indexed = pairs.resolve(task)?;
        Ok((pairs, indexed))
    }

    /// Checks the task name and every state and action name; returns the pairs as indices.
    pub fn resolve(&self, task: &Task) -> Result<Vec<IndexedPair>, PairsError> {
        if self.task != task.name() {
            return Err(PairsError::Task {
                found: self.task.clone(),
                expected: task.name().to_string(),
            });
        }
        let action = |index: usize, field: &'static str, name: &str| {
            task.action_index(name).ok_or_else(|| PairsError::Action {
                index,
                field,
                action: name.to_string(),
                valid: task.action_names().join(", "),
            })
        };
        self.pairs
            .iter()
            .enumerate()
            .map(|(index, p)| {
                let state = task
                    .parse_state(&p.state)
                    .ok_or_else(|| PairsError::State {
                        index,
                        state: p.state.clone(),
                        hint: task.state_name_hint(),
                    })?;
                let recognised = action(index, "action", &p.action)?;
                let demonstrated = match &p.demonstrated {
                    Some(d) => Some(action(index, "demonstrated action", d)?),
                    None => None,
                };
                Ok(IndexedPair {
                    state,
                    action: recognised,
                    demonstrated,
                })
            })
            .collect()
    }

    /// `(state, action)` index pairs for learning (validated against `task`).
    pub fn index_pairs(&self, task: &Task) -> Result<Vec<(usize, usize)>, PairsError> {
        Ok(self
            .resolve(task)?
            .into_iter()
            .map(|p| (p.state, p.action))
            .collect())
    }

    /// Pairs whose recognised action differs from the known demonstrated one.
    pub fn recognition_errors(&self) -> usize {
        self.pairs
            .iter()
            .filter(|p| p.demonstrated.as_ref().is_some_and(|d| *d != p.action))
            .count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task() -> Task {
        Task::from_yaml(
            include_str!("../../datasets/recycling/task.yaml"),
            "task.yaml",
        )
        .unwrap()
    }

    #[test]
    fn round_trip_and_resolve() {
        let p = StateActionPairs {
            task: "recycling".into(),
            pairs: vec![
                NamedPair {
                    state: "(E, Ball)".into(),
                    action: "TcR".into(),
                    demonstrated: None,
                },
                NamedPair {
                    state: "(Box, ball)".into(),
                    action: "TpL".into(),
                    demonstrated: Some("GrL".into()),
                },
            ],
        };
        let text = serde_json::to_string(&p).unwrap();
        let t = task();
        let (back, idx) = StateActionPairs::load(&text, &t).unwrap();
        assert_eq!(back, p);
        assert_eq!(idx[0].state, t.parse_state("(E, Ball)").unwrap());
        assert_eq!(idx[0].action, t.action_index("TcR").unwrap());
        assert_eq!(idx[1].demonstrated, t.action_index("GrL"));
        assert_eq!(p.recognition_errors(), 1);
    }

    #[test]
    fn bad_names_are_reported_with_the_pair_index() {
        let t = task();
        let bad_state = r#"{"task":"recycling","pairs":[{"state":"(E, Cube)","action":"TcR"}]}"#;
        let e = StateActionPairs::load(bad_state, &t)
            .unwrap_err()
            .to_string();
        assert!(e.contains("pair 0") && e.contains("(E, Cube)"), "{e}");
        let bad_action = r#"{"task":"recycling","pairs":[{"state":"(E, Ball)","action":"Kick"}]}"#;
        let e = StateActionPairs::load(bad_action, &t)
            .unwrap_err()
            .to_string();
        assert!(e.contains("Kick") && e.contains("GrR"), "{e}");
        let bad_task = r#"{"task":"cooking","pairs":[]}"#;
        let e = StateActionPairs::load(bad_task, &t)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cooking"), "{e}");
        let unknown = r#"{"task":"recycling","pairs":[],"extra":1}"#;
        assert!(StateActionPairs::from_json(unknown).is_err());
    }
}
