//! The paper's reported figures (`datasets/paper/results.yaml`) as typed data, for the
//! side-by-side columns of the task stages' tables and the report, and the optional
//! `paper` input they are read from.

use engine::{InputSpec, StageContext, StageError};
use serde::{Deserialize, Serialize};

/// The optional `paper` input of a stage that shows the paper's figures beside its own,
/// `doc` saying which.
pub const fn paper_input(doc: &'static str) -> InputSpec {
    InputSpec::optional("paper", doc)
}

/// `datasets/paper/results.yaml`. Unknown fields are rejected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperResults {
    pub paper: String,
    /// The task the task-specific numbers belong to (`recycling`).
    pub task: String,
    pub recognition: RecognitionReported,
    pub outcome_table: OutcomeReference,
    pub table1: Table1Reported,
    pub fig9: Fig9Reported,
    pub speed: SpeedReported,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecognitionReported {
    pub source: String,
    pub statement: String,
    pub error_rate_min: f64,
    pub error_rate_max: f64,
}

/// Reference per-slot outcome probabilities (docs/modelling.md §4; the paper's Fig. 6 is missing).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutcomeReference {
    pub source: String,
    pub rows: Vec<OutcomeReferenceRow>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutcomeReferenceRow {
    /// Object name as the task spells it (`Box`, `ball`, `Ball`).
    pub object: String,
    /// Primitive name as the task spells it (`Grasp`, `Tap`, `Touch`).
    pub primitive: String,
    pub removed: f64,
    pub same: f64,
    pub invalid: f64,
}

impl OutcomeReference {
    pub fn get(&self, object: &str, primitive: &str) -> Option<&OutcomeReferenceRow> {
        self.rows
            .iter()
            .find(|r| r.object == object && r.primitive == primitive)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Table1Reported {
    pub source: String,
    pub exp1: String,
    pub exp2: String,
    /// States (of 15) where the paper's Learned1 is in the Demo1 set.
    pub exp1_states_optimal: usize,
    /// States (of 15) where the paper's Learned2 is the correct policy.
    pub exp2_states_matching: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fig9Reported {
    pub source: String,
    pub statement: String,
    pub trials_per_rate: usize,
    pub pairs_per_trial: usize,
    pub policies_per_trial: usize,
    /// The statement holds up to this error rate ...
    pub max_error_rate: f64,
    /// ... with this percentage of wrong actions.
    pub wrong_actions_percent: f64,
    pub prototype: Fig9Prototype,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fig9Prototype {
    pub source: String,
    pub points: Vec<Fig9Point>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fig9Point {
    pub error_rate: f64,
    pub wrong_actions_percent: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedReported {
    pub source: String,
    pub numpy_policy_walk_steps_per_s: f64,
    pub numpy_protocol_seconds: f64,
}

impl PaperResults {
    /// Parses the YAML; `origin` names the file in messages.
    /// The [`paper_input`], `None` when it is not connected.
    pub(crate) fn read_input(ctx: &StageContext<'_>) -> Result<Option<Self>, StageError> {
        if !ctx.has_input("paper") {
            return Ok(None);
        }
        let source = ctx.input_source("paper").unwrap_or("paper");
        PaperResults::from_yaml(ctx.input_text("paper")?, source)
            .map(Some)
            .map_err(|e| ctx.input_error("paper", e))
    }

    pub fn from_yaml(text: &str, origin: &str) -> Result<PaperResults, String> {
        // Without the source snippet: an error never quotes the file's lines.
        serde_saphyr::from_str(text).map_err(|e| format!("{origin}: {}", e.without_snippet()))
    }
}
