//! The ablation model for undemonstrated states: a transition model with no knowledge of the
//! objects. Every primitive on every object (fixed rules included) removes it, leaves it in
//! place or ends the task with probability 1/3 each; the task's structure is kept (which slot
//! an action acts on, empty slots and the invalid state loop). Learning on it shows what the
//! affordance model contributes where no one demonstrated: with it BIRL can tell a touch from
//! a grasp on an object it was not shown; without it every action on an occupied slot looks
//! alike.

use crate::extract::{OutcomeEntry, OutcomeSource, OutcomeTable, tensor_from_probabilities};
use crate::outcome::OutcomeDist;
use crate::task::Task;
use crate::tensor::TransitionTensor;

/// The outcome table of [`uniform_outcome_model`]: 1/3 removed, same and invalid for every
/// non-empty object and primitive, object-major like `slot_outcomes`.
pub fn uniform_outcome_table(task: &Task) -> OutcomeTable {
    let third = 1.0 / 3.0;
    let uniform = OutcomeDist {
        removed: third,
        same: third,
        invalid: third,
    };
    let mut entries = Vec::new();
    for (o, object) in task.objects().iter().enumerate() {
        if object.is_empty {
            continue;
        }
        for (p, primitive) in task.primitives().iter().enumerate() {
            entries.push(OutcomeEntry {
                object: o,
                object_name: object.name.clone(),
                object_label: object.label.clone(),
                primitive: p,
                primitive_name: primitive.name.clone(),
                source: OutcomeSource::Fixed,
                raw: uniform,
                probabilities: uniform,
            });
        }
    }
    OutcomeTable { entries }
}

/// `P[a][x][y]` of the task when every action on an object has the three slot outcomes with
/// probability 1/3 each (see the module doc).
pub fn uniform_outcome_model(task: &Task) -> TransitionTensor {
    tensor_from_probabilities(task, &uniform_outcome_table(task))
}
