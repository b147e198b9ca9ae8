//! The simulated "true world": the extracted model with the task's declared quirks applied
//! (paper Sec. V: a tap on the right while the left slot is occupied leaves the ball in
//! place). The demonstrator's simulated world and the end-to-end experiment act in it, while
//! the learner keeps the extracted model.

use thiserror::Error;

use crate::extract::{OutcomeTable, successor};
use crate::outcome::OutcomeDist;
use crate::task::{Quirk, Task};
use crate::tensor::TransitionTensor;

/// A model tensor that does not belong to the task.
#[derive(Debug, Error, PartialEq)]
pub enum WorldError {
    #[error("true world: the model tensor has {found} {what}, the task `{task}` has {expected}")]
    Mismatch {
        task: String,
        what: &'static str,
        found: usize,
        expected: usize,
    },
    #[error("true world: model tensor {what} {index} is `{found}`, the task calls it `{expected}`")]
    Name {
        what: &'static str,
        index: usize,
        found: String,
        expected: String,
    },
}

/// The first declared quirk that applies to action `a` in state `x`, if any.
pub fn applicable_quirk(task: &Task, x: usize, a: usize) -> Option<&Quirk> {
    let slots = task.state_slots(x)?;
    let acting = task.actions().get(a)?.slot;
    let object = slots[acting];
    if object == task.empty_object() {
        return None;
    }
    let empty = task.empty_object();
    task.quirks().iter().find(|q| {
        q.action == a
            && (q.objects.is_empty() || q.objects.contains(&object))
            && q.occupied.iter().all(|&s| slots[s] != empty)
            && q.empty.iter().all(|&s| slots[s] == empty)
    })
}

/// The outcome distribution of action `a` on its slot in state `x` in the true world:
/// the quirk's when one applies, else the model's. `None` for the invalid state or an
/// empty slot (both self-loops).
pub fn true_outcome_distribution(
    task: &Task,
    table: &OutcomeTable,
    x: usize,
    a: usize,
) -> Option<OutcomeDist> {
    let slots = task.state_slots(x)?;
    let action = task.actions().get(a)?;
    let object = slots[action.slot];
    if object == task.empty_object() {
        return None;
    }
    if let Some(q) = applicable_quirk(task, x, a) {
        return Some(q.outcome);
    }
    table.get(object, action.primitive).map(|e| e.probabilities)
}

/// P_true: rows where a quirk applies are rebuilt from the quirk's outcome distribution; all
/// other rows are copied from the model tensor.
pub fn true_world(task: &Task, model: &TransitionTensor) -> Result<TransitionTensor, WorldError> {
    let n = task.num_states();
    check_names(task, "state", &model.states, &task.state_names())?;
    check_names(task, "action", &model.actions, &task.action_names())?;
    if model.p.len() != task.actions().len()
        || model
            .p
            .iter()
            .any(|m| m.len() != n || m.iter().any(|r| r.len() != n))
    {
        return Err(WorldError::Mismatch {
            task: task.name().to_string(),
            what: "matrix entries per action",
            found: model
                .p
                .iter()
                .map(|m| m.iter().map(Vec::len).sum::<usize>())
                .max()
                .unwrap_or(0),
            expected: n * n,
        });
    }
    let mut t = model.clone();
    for a in 0..task.actions().len() {
        for x in 0..n {
            if let Some(q) = applicable_quirk(task, x, a) {
                let row = &mut t.p[a][x];
                row.iter_mut().for_each(|v| *v = 0.0);
                for outcome in crate::outcome::SlotOutcome::ALL {
                    row[successor(task, x, a, outcome)] += q.outcome.get(outcome);
                }
            }
        }
    }
    Ok(t)
}

fn check_names(
    task: &Task,
    what: &'static str,
    found: &[String],
    expected: &[String],
) -> Result<(), WorldError> {
    if found.len() != expected.len() {
        return Err(WorldError::Mismatch {
            task: task.name().to_string(),
            what: if what == "state" { "states" } else { "actions" },
            found: found.len(),
            expected: expected.len(),
        });
    }
    for (i, (f, e)) in found.iter().zip(expected).enumerate() {
        if f != e {
            return Err(WorldError::Name {
                what,
                index: i,
                found: f.clone(),
                expected: e.clone(),
            });
        }
    }
    Ok(())
}

/// One step of the true world: draws the acted-on slot's outcome from
/// [`true_outcome_distribution`] (one uniform number) and returns the successor state.
pub fn sample_true_step<R: rand::Rng + ?Sized>(
    task: &Task,
    table: &OutcomeTable,
    x: usize,
    a: usize,
    rng: &mut R,
) -> usize {
    use rand::RngExt;
    let Some(d) = true_outcome_distribution(task, table, x, a) else {
        return x;
    };
    let u: f64 = rng.random::<f64>() * d.total();
    let mut acc = 0.0;
    let mut chosen = None;
    for outcome in crate::outcome::SlotOutcome::ALL {
        let p = d.get(outcome);
        if p > 0.0 {
            acc += p;
            chosen = Some(outcome);
            if u < acc {
                break;
            }
        }
    }
    chosen.map_or(x, |o| successor(task, x, a, o))
}
