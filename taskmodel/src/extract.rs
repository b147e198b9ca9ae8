//! Extraction of the task's transition model from an effect model (docs/modelling.md §4): for every
//! (object, primitive) the predicted effects are mapped to a slot-outcome distribution; the
//! per-slot outcomes are combined into `P[a][x][y]` over all states (any number of slots);
//! the raw estimate is made row-stochastic by normalisation or by the QP projection with the
//! task's structural zeros and declared equalities.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::outcome::{OutcomeDist, SlotOutcome};
use crate::projection::{self, EqualityGroup, ProjectionError};
use crate::task::{EqualityKind, OutcomeMapping, Task};
use crate::tensor::TransitionTensor;

/// Predicts effects of a robot action on an object: P(effect variables | action, object features).
pub trait EffectModel {
    /// Joint distribution over `effects` (variable names) given the evidence (variable, state)
    /// pairs; returns (state tuple, probability) for every combination, in a fixed order.
    fn predict(
        &self,
        evidence: &[(&str, &str)],
        effects: &[&str],
    ) -> Result<Vec<(Vec<String>, f64)>, String>;
}

/// How the raw estimate becomes row-stochastic.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Projection {
    /// Divide every row by its sum (declared equalities are not enforced, only measured).
    #[default]
    Normalize,
    /// Least-squares projection (Clarabel) onto row-stochastic matrices with the structural
    /// zeros and the declared equalities.
    Qp,
}

/// Where an outcome distribution came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutcomeSource {
    /// The effect model's prediction mapped through the operator's cases.
    Network,
    /// A fixed distribution declared in the task.
    Fixed,
}

/// The slot-outcome distribution of one primitive on one object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutcomeEntry {
    /// Index into [`Task::objects`].
    pub object: usize,
    pub object_name: String,
    pub object_label: String,
    /// Index into [`Task::primitives`].
    pub primitive: usize,
    pub primitive_name: String,
    pub source: OutcomeSource,
    /// Mass per outcome as the model gave it (sums to the model's total mass).
    pub raw: OutcomeDist,
    /// `raw` divided by its total.
    pub probabilities: OutcomeDist,
}

/// Per-slot outcomes for every non-empty object and primitive, object-major in declaration
/// order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutcomeTable {
    pub entries: Vec<OutcomeEntry>,
}

impl OutcomeTable {
    pub fn get(&self, object: usize, primitive: usize) -> Option<&OutcomeEntry> {
        self.entries
            .iter()
            .find(|e| e.object == object && e.primitive == primitive)
    }

    pub fn get_by_name(&self, object: &str, primitive: &str) -> Option<&OutcomeEntry> {
        self.entries
            .iter()
            .find(|e| e.object_name == object && e.primitive_name == primitive)
    }
}

/// One entry of the tensor named by action and states.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NamedEntry {
    pub action: String,
    pub from: String,
    pub to: String,
}

/// How far the projection moved the raw estimate, and how well the equalities hold after it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProjectionReport {
    pub method: Projection,
    /// sqrt(sum (P - P_raw)^2) over all entries.
    pub frobenius: f64,
    /// max |P - P_raw| and the first entry where it occurs.
    pub max_abs: f64,
    pub max_abs_entry: Option<NamedEntry>,
    /// Smallest and largest row sum of the raw estimate.
    pub raw_row_sum_min: f64,
    pub raw_row_sum_max: f64,
    /// Declared equalities (enforced by `qp`, only measured by `normalize`).
    pub equalities: Vec<String>,
    /// Largest spread (max - min) within any set of entries declared equal, after projection.
    pub max_equality_violation: f64,
}

/// Everything extraction produces.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Extracted {
    /// The row-stochastic model `P[a][x][y]`.
    pub tensor: TransitionTensor,
    /// The estimate before projection.
    pub raw: TransitionTensor,
    pub outcomes: OutcomeTable,
    pub report: ProjectionReport,
}

/// Why extraction failed.
#[derive(Debug, Error, PartialEq)]
pub enum ExtractError {
    #[error("effect model failed for {primitive} on {object} (evidence {evidence}): {message}")]
    Model {
        object: String,
        primitive: String,
        evidence: String,
        message: String,
    },
    #[error("effect model output for {primitive} on {object} is unusable: {message}")]
    ModelOutput {
        object: String,
        primitive: String,
        message: String,
    },
    #[error(
        "normalize: the raw estimate of P[{action}][{state}] sums to {sum}; it cannot be normalised"
    )]
    ZeroRow {
        action: String,
        state: String,
        sum: f64,
    },
    #[error(
        "qp: the declared equalities {} cannot all hold together with rows summing to 1, non-negative entries and the task's structural zeros{}",
        .constraints.join(", "),
        .empty_row.as_ref().map(|r| format!(" (together they force every entry of {r} to 0)")).unwrap_or_default()
    )]
    Infeasible {
        /// The conflicting declarations, e.g. "`left-right mirror` (task.yaml line 95)".
        constraints: Vec<String>,
        /// A row (`P[action][state]`) they force to all zeros, when that is the reason.
        empty_row: Option<String>,
    },
    #[error(
        "normalize: the raw estimate P[{action}][{from}][{to}] = {value} is negative; use `projection: qp` or fix the estimate"
    )]
    NegativeEntry {
        action: String,
        from: String,
        to: String,
        value: f64,
    },
    #[error("qp: {0}")]
    Solver(String),
}

/// Queries the effect model for every (non-empty object, primitive) and maps the predicted
/// effects to slot outcomes through the task's rules.
pub fn slot_outcomes(task: &Task, model: &dyn EffectModel) -> Result<OutcomeTable, ExtractError> {
    let vocab = task.network();
    let effects: Vec<&str> = vocab.effects.iter().map(String::as_str).collect();
    let mut entries = Vec::new();
    for (o, object) in task.objects().iter().enumerate() {
        if object.is_empty {
            continue;
        }
        for (p, primitive) in task.primitives().iter().enumerate() {
            let rule = task
                .rule_for(o, p)
                .expect("validation guarantees a rule for every object and primitive");
            let (source, raw) = match &rule.mapping {
                OutcomeMapping::Fixed(d) => (OutcomeSource::Fixed, *d),
                OutcomeMapping::Cases(_) => {
                    let mut evidence: Vec<(&str, &str)> = vec![(
                        vocab.action_variable.as_str(),
                        primitive.network_action.as_str(),
                    )];
                    evidence.extend(
                        object
                            .features
                            .iter()
                            .map(|(v, s)| (v.as_str(), s.as_str())),
                    );
                    let fail = |message: String| ExtractError::ModelOutput {
                        object: object.name.clone(),
                        primitive: primitive.name.clone(),
                        message,
                    };
                    let joint = model.predict(&evidence, &effects).map_err(|message| {
                        ExtractError::Model {
                            object: object.name.clone(),
                            primitive: primitive.name.clone(),
                            evidence: evidence
                                .iter()
                                .map(|(v, s)| format!("{v}={s}"))
                                .collect::<Vec<_>>()
                                .join(", "),
                            message,
                        }
                    })?;
                    let mut raw = OutcomeDist::default();
                    for (tuple, prob) in &joint {
                        if tuple.len() != effects.len() {
                            return Err(fail(format!(
                                "a state tuple has {} values for the {} effects {}",
                                tuple.len(),
                                effects.len(),
                                effects.join(", ")
                            )));
                        }
                        for (var, state) in effects.iter().zip(tuple) {
                            let valid = &vocab.states[*var];
                            if !valid.contains(state) {
                                return Err(fail(format!(
                                    "`{state}` is not a declared state of {var} (declared: {})",
                                    valid.join(", ")
                                )));
                            }
                        }
                        if !(prob.is_finite() && *prob >= 0.0) {
                            return Err(fail(format!(
                                "probability {prob} for ({}) is not a non-negative number",
                                tuple.join(", ")
                            )));
                        }
                        let outcome = rule
                            .mapping
                            .classify(tuple)
                            .expect("validation guarantees the cases cover every declared tuple");
                        *raw.get_mut(outcome) += prob;
                    }
                    (OutcomeSource::Network, raw)
                }
            };
            let probabilities = raw.normalized().ok_or_else(|| ExtractError::ModelOutput {
                object: object.name.clone(),
                primitive: primitive.name.clone(),
                message: format!("total probability {} is not positive", raw.total()),
            })?;
            entries.push(OutcomeEntry {
                object: o,
                object_name: object.name.clone(),
                object_label: object.label.clone(),
                primitive: p,
                primitive_name: primitive.name.clone(),
                source,
                raw,
                probabilities,
            });
        }
    }
    Ok(OutcomeTable { entries })
}

/// The successor of `x` when action `a` has `outcome` on the slot it acts on. The invalid
/// state and empty slots do not change.
pub fn successor(task: &Task, x: usize, a: usize, outcome: SlotOutcome) -> usize {
    let action = &task.actions()[a];
    let Some(slots) = task.state_slots(x) else {
        return x;
    };
    if slots[action.slot] == task.empty_object() {
        return x;
    }
    match outcome {
        SlotOutcome::Removed => task.with_slot_emptied(x, action.slot).unwrap_or(x),
        SlotOutcome::Same => x,
        SlotOutcome::Invalid => task.invalid_state(),
    }
}

/// Builds `P[a][x][y]` from per-slot outcome masses (docs/modelling.md §4 pseudo-code, any number
/// of slots). With `use_raw` the unnormalised masses are used, else the probabilities.
fn tensor_from_outcomes(task: &Task, table: &OutcomeTable, use_raw: bool) -> TransitionTensor {
    let mut t = TransitionTensor::zeros(task.state_names(), task.action_names());
    for (a, action) in task.actions().iter().enumerate() {
        for x in 0..task.num_states() {
            let object = task.state_slots(x).map(|s| s[action.slot]);
            match object {
                Some(o) if o != task.empty_object() => {
                    let entry = table
                        .get(o, action.primitive)
                        .expect("the table covers every object and primitive");
                    let d = if use_raw {
                        entry.raw
                    } else {
                        entry.probabilities
                    };
                    for outcome in SlotOutcome::ALL {
                        t.p[a][x][successor(task, x, a, outcome)] += d.get(outcome);
                    }
                }
                // Invalid state, or acting on an empty slot: a self-loop.
                _ => t.p[a][x][x] = 1.0,
            }
        }
    }
    t
}

/// The raw estimate: per-slot outcome masses as the model gave them, before any projection.
pub fn raw_tensor(task: &Task, table: &OutcomeTable) -> TransitionTensor {
    tensor_from_outcomes(task, table, true)
}

/// `allowed[a][x][y]`: whether the task's structure lets `x` reach `y` under `a` at all
/// (the outcomes the operator's mapping can produce); every other entry is a structural zero.
pub fn structural_support(task: &Task) -> Vec<Vec<Vec<bool>>> {
    let n = task.num_states();
    let mut allowed = vec![vec![vec![false; n]; n]; task.actions().len()];
    for (a, action) in task.actions().iter().enumerate() {
        for x in 0..n {
            match task.state_slots(x).map(|s| s[action.slot]) {
                Some(o) if o != task.empty_object() => {
                    let rule = task
                        .rule_for(o, action.primitive)
                        .expect("validation guarantees a rule");
                    for &outcome in &rule.possible {
                        allowed[a][x][successor(task, x, a, outcome)] = true;
                    }
                }
                _ => allowed[a][x][x] = true,
            }
        }
    }
    allowed
}

/// Maps a state through a slot permutation (`new[sigma(s)] = old[s]`); the invalid state is fixed.
fn mirror_state(task: &Task, x: usize, slot_map: &[usize]) -> usize {
    match task.state_slots(x) {
        None => x,
        Some(slots) => {
            let mut image = vec![0; slots.len()];
            for (s, &o) in slots.iter().enumerate() {
                image[slot_map[s]] = o;
            }
            task.state_from_slots(&image)
                .expect("a permutation of a valid filling is valid")
        }
    }
}

/// The task's declared equalities as groups over the flattened matrix (row = a * n + x,
/// column = y). Mirror pairs where both entries are structural zeros are left out.
pub fn equality_groups(task: &Task, allowed: &[Vec<Vec<bool>>]) -> Vec<EqualityGroup> {
    let n = task.num_states();
    task.equalities()
        .iter()
        .map(|eq| {
            let sets = match &eq.kind {
                EqualityKind::Entries(entries) => vec![
                    entries
                        .iter()
                        .map(|e| (e.action * n + e.from, e.to))
                        .collect(),
                ],
                EqualityKind::Mirror {
                    slot_map,
                    action_map,
                } => {
                    // Each state's image once: the pairs below visit every (a, x, y).
                    let mirror: Vec<usize> =
                        (0..n).map(|x| mirror_state(task, x, slot_map)).collect();
                    let mut sets = Vec::new();
                    for (a, &ma) in action_map.iter().enumerate() {
                        for (x, &mx) in mirror.iter().enumerate() {
                            for (y, &my) in mirror.iter().enumerate() {
                                let (here, there) = ((a * n + x, y), (ma * n + mx, my));
                                if here < there && (allowed[a][x][y] || allowed[ma][mx][my]) {
                                    sets.push(vec![here, there]);
                                }
                            }
                        }
                    }
                    sets
                }
            };
            EqualityGroup {
                name: eq.name.clone(),
                sets,
            }
        })
        .collect()
}

fn describe_equality(task: &Task, g: usize) -> String {
    let eq = &task.equalities()[g];
    match eq.line {
        Some(l) => format!("`{}` (line {l})", eq.name),
        None => format!("`{}`", eq.name),
    }
}

/// Makes the raw estimate row-stochastic and reports how far it moved.
pub fn project(
    task: &Task,
    raw: &TransitionTensor,
    method: Projection,
) -> Result<(TransitionTensor, ProjectionReport), ExtractError> {
    Projector::new(task).project(raw, method)
}

/// What [`project`] derives from the task alone (its structural zeros, its declared
/// equalities as groups, the QP's structure), built once for every raw estimate of the
/// task: a learner that extracts again while acting projects through one. Each projection
/// is the same bits as [`project`]'s.
pub struct Projector<'t> {
    task: &'t Task,
    groups: Vec<EqualityGroup>,
    qp: projection::RowQp,
}

impl<'t> Projector<'t> {
    pub fn new(task: &'t Task) -> Self {
        let allowed = structural_support(task);
        let allowed_flat: Vec<Vec<bool>> = allowed.iter().flatten().cloned().collect();
        let groups = equality_groups(task, &allowed);
        let qp = projection::RowQp::new(allowed_flat, groups.clone());
        Projector { task, groups, qp }
    }

    /// [`project`] of `raw` on this projector's task.
    pub fn project(
        &self,
        raw: &TransitionTensor,
        method: Projection,
    ) -> Result<(TransitionTensor, ProjectionReport), ExtractError> {
        let projected = self.projected_rows(raw, method)?;
        Ok(report_projection(
            self.task,
            raw,
            projected,
            &self.groups,
            method,
        ))
    }

    /// The raw estimate's rows (row `a * n + x`) made row-stochastic.
    fn projected_rows(
        &self,
        raw: &TransitionTensor,
        method: Projection,
    ) -> Result<Vec<Vec<f64>>, ExtractError> {
        let task = self.task;
        let n = task.num_states();
        let flat: Vec<Vec<f64>> = raw.p.iter().flatten().cloned().collect();
        let row_name = |r: usize| (task.actions()[r / n].name.clone(), task.state_name(r % n));
        Ok(match method {
            Projection::Normalize => projection::normalize_rows(&flat).map_err(|e| match e {
                ProjectionError::ZeroRow { row, sum } => {
                    let (action, state) = row_name(row);
                    ExtractError::ZeroRow { action, state, sum }
                }
                ProjectionError::NegativeEntry { row, col, value } => {
                    let (action, from) = row_name(row);
                    ExtractError::NegativeEntry {
                        action,
                        from,
                        to: task.state_name(col),
                        value,
                    }
                }
                other => ExtractError::Solver(other.to_string()),
            })?,
            Projection::Qp => self.qp.project(&flat).map_err(|e| match e {
                ProjectionError::Infeasible { groups, empty_row } => ExtractError::Infeasible {
                    constraints: groups.iter().map(|&g| describe_equality(task, g)).collect(),
                    empty_row: empty_row.map(|r| {
                        let (a, s) = row_name(r);
                        format!("P[{a}][{s}]")
                    }),
                },
                other => ExtractError::Solver(other.to_string()),
            })?,
        })
    }
}

/// The projected tensor and how far the projection moved the raw estimate.
fn report_projection(
    task: &Task,
    raw: &TransitionTensor,
    projected: Vec<Vec<f64>>,
    groups: &[EqualityGroup],
    method: Projection,
) -> (TransitionTensor, ProjectionReport) {
    let n = task.num_states();
    let na = task.actions().len();
    let mut tensor = TransitionTensor::zeros(task.state_names(), task.action_names());
    for a in 0..na {
        for x in 0..n {
            tensor.p[a][x] = projected[a * n + x].clone();
        }
    }

    let mut sum_sq = 0.0;
    let mut max_abs = 0.0;
    let mut max_abs_entry = None;
    let (mut rmin, mut rmax) = (f64::INFINITY, f64::NEG_INFINITY);
    for a in 0..na {
        for x in 0..n {
            let s = raw.row_sum(a, x);
            rmin = rmin.min(s);
            rmax = rmax.max(s);
            for y in 0..n {
                let d = (tensor.p[a][x][y] - raw.p[a][x][y]).abs();
                sum_sq += d * d;
                if d > max_abs {
                    max_abs = d;
                    max_abs_entry = Some(NamedEntry {
                        action: task.actions()[a].name.clone(),
                        from: task.state_name(x),
                        to: task.state_name(y),
                    });
                }
            }
        }
    }
    let mut violation: f64 = 0.0;
    for g in groups {
        for set in &g.sets {
            let values: Vec<f64> = set.iter().map(|&(r, c)| projected[r][c]).collect();
            let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
            violation = violation.max(hi - lo);
        }
    }
    let report = ProjectionReport {
        method,
        frobenius: libm::sqrt(sum_sq),
        max_abs,
        max_abs_entry,
        raw_row_sum_min: rmin,
        raw_row_sum_max: rmax,
        equalities: task.equalities().iter().map(|e| e.name.clone()).collect(),
        max_equality_violation: violation,
    };
    (tensor, report)
}

/// Queries the effect model, builds the raw tensor and projects it.
pub fn extract(
    task: &Task,
    model: &dyn EffectModel,
    projection: Projection,
) -> Result<Extracted, ExtractError> {
    extract_with(&Projector::new(task), model, projection)
}

/// [`extract`] through a projector built for the task (the same result).
pub fn extract_with(
    projector: &Projector<'_>,
    model: &dyn EffectModel,
    projection: Projection,
) -> Result<Extracted, ExtractError> {
    let task = projector.task;
    let outcomes = slot_outcomes(task, model)?;
    let raw = raw_tensor(task, &outcomes);
    let (tensor, report) = projector.project(&raw, projection)?;
    Ok(Extracted {
        tensor,
        raw,
        outcomes,
        report,
    })
}

/// The model tensor built directly from the normalised per-slot probabilities (no projection
/// step); equal to `normalize` whenever the raw rows are proportional to them.
pub fn tensor_from_probabilities(task: &Task, table: &OutcomeTable) -> TransitionTensor {
    tensor_from_outcomes(task, table, false)
}
