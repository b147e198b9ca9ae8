//! Demonstration tables (`demos.yaml`, Table I of the paper): columns of action sets per
//! state, some demonstrations and some the paper's learned policies, validated against a
//! task. Turns demonstration columns into state-action pairs, gives the ground-truth optimal
//! action sets per state, scores policies by "greedy action in the set", and draws the
//! noisy demonstrations of the Fig. 9 protocol from those sets.
//!
//! File format (YAML, unknown fields and unknown row keys rejected):
//!
//! ```yaml
//! task: recycling             # must equal the task's name
//! source: ...                 # optional
//! notes: ...                  # optional
//! ground_truth: Demo1         # the column holding the optimal action sets
//! columns:
//!   - {name: Demo1, kind: demonstration, description: ...}
//!   - {name: Learned1, kind: learned, of: Demo1}
//! rows:                       # one per state; every column present; [] = not demonstrated
//!   - {state: "(E, Ball)", Demo1: [TcR], Learned1: [TcR], note: "optional text"}
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use serde_saphyr::{Location, Spanned};
use thiserror::Error;

use crate::task::Task;

/// A demonstration file that could not be read, parsed or validated.
#[derive(Debug, Error)]
pub enum DemoError {
    #[error("cannot read demonstration file {file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: not a valid demonstration file:\n{message}")]
    Syntax { file: String, message: String },
    #[error("{file}{}: {place}: {message}", at_line(.line))]
    Invalid {
        file: String,
        line: Option<u64>,
        /// e.g. `column Demo2, row 5 (Ball, Ball)` or `columns[1].of`.
        place: String,
        message: String,
    },
    #[error("no column `{column}` in the demonstration table; columns: {valid}")]
    UnknownColumn { column: String, valid: String },
    #[error("policy has {found} entries but the task has {expected} states")]
    PolicyLength { found: usize, expected: usize },
    #[error("noisy demonstration: `{field}` = {value}: {expected}")]
    Protocol {
        field: &'static str,
        value: String,
        expected: String,
    },
}

fn at_line(line: &Option<u64>) -> String {
    line.map(|l| format!(":{l}")).unwrap_or_default()
}

fn line_of(loc: &Location) -> Option<u64> {
    match loc.line() {
        0 => None,
        l => Some(l),
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DemoFile {
    task: Spanned<String>,
    #[serde(default)]
    source: String,
    #[serde(default)]
    notes: String,
    ground_truth: Spanned<String>,
    columns: Vec<ColumnFile>,
    rows: Vec<BTreeMap<String, Spanned<CellFile>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ColumnFile {
    name: Spanned<String>,
    kind: ColumnKind,
    #[serde(default)]
    of: Option<Spanned<String>>,
    #[serde(default)]
    description: String,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum CellFile {
    Text(String),
    Actions(Vec<String>),
}

/// Whether a column is a demonstration or a policy someone learned from one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ColumnKind {
    Demonstration,
    Learned,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DemoColumn {
    pub name: String,
    pub kind: ColumnKind,
    /// For learned columns: the demonstration column it was learned from.
    pub of: Option<String>,
    pub description: String,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DemoRow {
    pub state: usize,
    pub state_name: String,
    /// Action indices per column (same order as [`DemoTable::columns`]); empty means
    /// "not demonstrated".
    pub cells: Vec<Vec<usize>>,
    pub note: String,
    pub line: Option<u64>,
}

/// A validated demonstration table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DemoTable {
    pub task: String,
    pub source: String,
    pub notes: String,
    /// Index of the column holding the optimal action sets.
    pub ground_truth: usize,
    pub columns: Vec<DemoColumn>,
    pub rows: Vec<DemoRow>,
    num_states: usize,
}

/// Action sets per state (indexed by state); `None` where the column says nothing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionSets {
    pub sets: Vec<Option<Vec<usize>>>,
}

/// One pair of a simulated demonstration with recognition errors: the demonstrator meant
/// `intended`, the learner is told `action` (equal unless a recognition error hit the pair).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct NoisyPair {
    pub state: usize,
    pub action: usize,
    pub intended: usize,
}

impl NoisyPair {
    pub fn is_error(&self) -> bool {
        self.action != self.intended
    }
}

/// How a policy fares against action sets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicyScore {
    /// States with a set whose policy action is in it.
    pub correct: usize,
    /// States with a set.
    pub total: usize,
    /// States with a set whose policy action is not in it, ascending.
    pub wrong_states: Vec<usize>,
}

impl PolicyScore {
    /// Fraction of scored states where the policy is wrong (0 when nothing is scored).
    pub fn fraction_wrong(&self) -> f64 {
        if self.total == 0 {
            0.0
        } else {
            self.wrong_states.len() as f64 / self.total as f64
        }
    }
}

impl ActionSets {
    /// Whether `action` is in the set of `state` (false where there is no set).
    pub fn contains(&self, state: usize, action: usize) -> bool {
        self.sets
            .get(state)
            .and_then(|s| s.as_ref())
            .is_some_and(|s| s.contains(&action))
    }

    /// "Policy in set" scoring: `policy[x]` is the action taken in state `x`.
    pub fn score(&self, policy: &[usize]) -> Result<PolicyScore, DemoError> {
        if policy.len() != self.sets.len() {
            return Err(DemoError::PolicyLength {
                found: policy.len(),
                expected: self.sets.len(),
            });
        }
        let mut score = PolicyScore {
            correct: 0,
            total: 0,
            wrong_states: Vec::new(),
        };
        for (x, set) in self.sets.iter().enumerate() {
            if let Some(set) = set {
                score.total += 1;
                if set.contains(&policy[x]) {
                    score.correct += 1;
                } else {
                    score.wrong_states.push(x);
                }
            }
        }
        Ok(score)
    }
}

/// How a recognition error picks the action the learner is told instead of the intended one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ErrorModel<'a> {
    /// Uniformly one of the other `n_actions - 1` actions (any primitive, any slot).
    Uniform,
    /// `weights[intended][told]`: the told action is drawn with probability proportional to
    /// its weight, the intended one excluded (its weight is ignored). For recognition
    /// errors this is a confusion matrix lifted to the task's actions: a primitive is
    /// mistaken for those the recogniser confuses it with, on the same slot. An intended
    /// action whose row has no weight off the diagonal is never replaced.
    Weighted(&'a [Vec<f64>]),
}

impl ActionSets {
    /// The Fig. 9 demonstration protocol (docs/modelling.md, Fig. 9): `passes` times, a
    /// random optimal deterministic policy (one action drawn uniformly from each state's
    /// set, states in ascending order) is demonstrated once in every state that has a set;
    /// each pair's action is then replaced, with probability `error_rate`, by one drawn
    /// uniformly from the other `n_actions - 1` actions (a recognition error). Pairs come
    /// pass by pass.
    ///
    /// Draws per pair, in this order: the set index, one uniform number for the error, and
    /// the replacement only when the error happens.
    pub fn noisy_demonstration<R: Rng + ?Sized>(
        &self,
        passes: usize,
        error_rate: f64,
        n_actions: usize,
        rng: &mut R,
    ) -> Result<Vec<NoisyPair>, DemoError> {
        self.noisy_demonstration_with(passes, error_rate, n_actions, ErrorModel::Uniform, rng)
    }

    /// [`ActionSets::noisy_demonstration`] with the replacement drawn by `model`. With
    /// [`ErrorModel::Uniform`] the draws (and so the pairs) are exactly those of
    /// `noisy_demonstration`; with [`ErrorModel::Weighted`] the replacement takes one
    /// uniform number, and an intended action that cannot be replaced takes none.
    pub fn noisy_demonstration_with<R: Rng + ?Sized>(
        &self,
        passes: usize,
        error_rate: f64,
        n_actions: usize,
        model: ErrorModel<'_>,
        rng: &mut R,
    ) -> Result<Vec<NoisyPair>, DemoError> {
        if let ErrorModel::Weighted(weights) = model {
            check_weights(weights, n_actions)?;
        }
        if !(0.0..=1.0).contains(&error_rate) {
            return Err(DemoError::Protocol {
                field: "error_rate",
                value: error_rate.to_string(),
                expected: "expected a probability in [0, 1]".into(),
            });
        }
        if error_rate > 0.0 && n_actions < 2 {
            return Err(DemoError::Protocol {
                field: "n_actions",
                value: n_actions.to_string(),
                expected: "expected at least 2 actions when errors can happen".into(),
            });
        }
        for (x, set) in self.sets.iter().enumerate() {
            if let Some(&a) = set
                .as_ref()
                .and_then(|s| s.iter().find(|&&a| a >= n_actions))
            {
                return Err(DemoError::Protocol {
                    field: "n_actions",
                    value: n_actions.to_string(),
                    expected: format!("state {x}'s set holds action {a}; expected more actions"),
                });
            }
        }
        let mut pairs = Vec::new();
        for _ in 0..passes {
            for (state, set) in self.sets.iter().enumerate() {
                let Some(set) = set.as_ref().filter(|s| !s.is_empty()) else {
                    continue;
                };
                let intended = set[rng.random_range(0..set.len())];
                let mut action = intended;
                if rng.random::<f64>() < error_rate {
                    action = match model {
                        ErrorModel::Uniform => {
                            let other = rng.random_range(0..n_actions - 1);
                            if other >= intended { other + 1 } else { other }
                        }
                        ErrorModel::Weighted(weights) => {
                            weighted_other(&weights[intended], intended, rng)
                        }
                    };
                }
                pairs.push(NoisyPair {
                    state,
                    action,
                    intended,
                });
            }
        }
        Ok(pairs)
    }
}

/// A replacement matrix is `n_actions` rows of `n_actions` finite, non-negative weights.
fn check_weights(weights: &[Vec<f64>], n_actions: usize) -> Result<(), DemoError> {
    let bad = |value: String, expected: String| DemoError::Protocol {
        field: "error_model",
        value,
        expected,
    };
    if weights.len() != n_actions {
        return Err(bad(
            format!("{} rows", weights.len()),
            format!("expected one row of replacement weights per action ({n_actions})"),
        ));
    }
    for (a, row) in weights.iter().enumerate() {
        if row.len() != n_actions {
            return Err(bad(
                format!("row {a} has {} weights", row.len()),
                format!("expected one weight per action ({n_actions})"),
            ));
        }
        if let Some(w) = row.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
            return Err(bad(
                format!("row {a} holds weight {w}"),
                "expected finite weights >= 0".into(),
            ));
        }
    }
    Ok(())
}

/// One action other than `intended`, with probability proportional to its weight (one
/// uniform number); `intended` itself when no other action has weight (no number drawn).
fn weighted_other<R: Rng + ?Sized>(row: &[f64], intended: usize, rng: &mut R) -> usize {
    let total: f64 = (0..row.len())
        .filter(|&b| b != intended)
        .map(|b| row[b])
        .sum();
    if total <= 0.0 {
        return intended;
    }
    let u = rng.random::<f64>() * total;
    let mut acc = 0.0;
    let mut last = intended;
    for (b, &w) in row.iter().enumerate() {
        if b == intended || w <= 0.0 {
            continue;
        }
        acc += w;
        last = b;
        if u < acc {
            return b;
        }
    }
    last
}

impl DemoTable {
    /// Parses and validates a demonstration table against `task`.
    pub fn from_yaml(text: &str, file: &str, task: &Task) -> Result<DemoTable, DemoError> {
        let raw: DemoFile = serde_saphyr::from_str(text).map_err(|e| DemoError::Syntax {
            file: file.to_string(),
            message: e.without_snippet().to_string(),
        })?;
        validate(raw, file, task)
    }

    pub fn from_path(path: impl AsRef<Path>, task: &Task) -> Result<DemoTable, DemoError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| DemoError::Io {
            file: file.clone(),
            source,
        })?;
        DemoTable::from_yaml(&text, &file, task)
    }

    pub fn column_index(&self, name: &str) -> Result<usize, DemoError> {
        self.columns
            .iter()
            .position(|c| c.name == name)
            .ok_or_else(|| DemoError::UnknownColumn {
                column: name.to_string(),
                valid: column_list(&self.columns),
            })
    }

    /// State-action pairs of a column: one pair per listed action, in row order.
    pub fn pairs(&self, column: &str) -> Result<Vec<(usize, usize)>, DemoError> {
        let c = self.column_index(column)?;
        Ok(self
            .rows
            .iter()
            .flat_map(|r| r.cells[c].iter().map(move |&a| (r.state, a)))
            .collect())
    }

    /// The column's action set per state.
    pub fn action_sets(&self, column: &str) -> Result<ActionSets, DemoError> {
        let c = self.column_index(column)?;
        Ok(self.sets_of(c))
    }

    /// The ground-truth optimal action sets per state (the `ground_truth` column).
    pub fn optimal_sets(&self) -> ActionSets {
        self.sets_of(self.ground_truth)
    }

    fn sets_of(&self, c: usize) -> ActionSets {
        let mut sets = vec![None; self.num_states];
        for r in &self.rows {
            if !r.cells[c].is_empty() {
                sets[r.state] = Some(r.cells[c].clone());
            }
        }
        ActionSets { sets }
    }
}

/// Validation context: the file named in messages and the task the table is checked against.
struct Checker<'a> {
    file: &'a str,
    task: &'a Task,
}

/// The declared column names, for messages.
fn column_list(columns: &[DemoColumn]) -> String {
    columns
        .iter()
        .map(|c| c.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

fn validate(raw: DemoFile, file: &str, task: &Task) -> Result<DemoTable, DemoError> {
    let check = Checker { file, task };
    if raw.task.value != task.name() {
        return Err(check.err(
            line_of(&raw.task.referenced),
            "task".into(),
            format!(
                "the table is for task `{}` but was checked against task `{}`",
                raw.task.value,
                task.name()
            ),
        ));
    }
    let mut columns: Vec<DemoColumn> = Vec::new();
    for (i, c) in raw.columns.iter().enumerate() {
        let column = check.column(i, c, &columns)?;
        columns.push(column);
    }
    let ground_truth = columns
        .iter()
        .position(|c| c.name == raw.ground_truth.value)
        .ok_or_else(|| {
            check.err(
                line_of(&raw.ground_truth.referenced),
                "ground_truth".into(),
                format!(
                    "`{}` is not a declared column; columns: {}",
                    raw.ground_truth.value,
                    column_list(&columns)
                ),
            )
        })?;
    let mut rows: Vec<DemoRow> = Vec::new();
    for (r, row) in raw.rows.iter().enumerate() {
        let row = check.row(r + 1, row, &columns, &rows)?;
        rows.push(row);
    }
    Ok(DemoTable {
        task: raw.task.value,
        source: raw.source,
        notes: raw.notes,
        ground_truth,
        columns,
        rows,
        num_states: task.num_states(),
    })
}

impl Checker<'_> {
    fn err(&self, line: Option<u64>, place: String, message: String) -> DemoError {
        DemoError::Invalid {
            file: self.file.to_string(),
            line,
            place,
            message,
        }
    }

    /// Column `i`, checked against the columns declared before it.
    fn column(
        &self,
        i: usize,
        c: &ColumnFile,
        columns: &[DemoColumn],
    ) -> Result<DemoColumn, DemoError> {
        let line = line_of(&c.name.referenced);
        let name = c.name.value.clone();
        if ["state", "note"].contains(&name.as_str()) || name.trim().is_empty() {
            return Err(self.err(
                line,
                format!("columns[{i}].name"),
                format!("`{name}` cannot name a column (reserved or empty)"),
            ));
        }
        if columns.iter().any(|d| d.name == name) {
            return Err(self.err(
                line,
                format!("columns[{i}].name"),
                format!("column `{name}` is declared twice"),
            ));
        }
        let of = match (&c.kind, &c.of) {
            (ColumnKind::Learned, Some(of)) => {
                match columns.iter().find(|d| d.name == of.value) {
                    Some(d) if d.kind == ColumnKind::Demonstration => {}
                    _ => {
                        return Err(self.err(
                            line_of(&of.referenced),
                            format!("columns[{i}].of"),
                            format!(
                                "`{}` is not a demonstration column declared before `{name}`",
                                of.value
                            ),
                        ));
                    }
                }
                Some(of.value.clone())
            }
            (ColumnKind::Learned, None) => None,
            (ColumnKind::Demonstration, Some(of)) => {
                return Err(self.err(
                    line_of(&of.referenced),
                    format!("columns[{i}].of"),
                    "only learned columns name the demonstration they come from".into(),
                ));
            }
            (ColumnKind::Demonstration, None) => None,
        };
        Ok(DemoColumn {
            name,
            kind: c.kind,
            of,
            description: c.description.clone(),
        })
    }

    /// Row number `rownum` (1-based), checked against the columns and the rows before it.
    fn row(
        &self,
        rownum: usize,
        row: &BTreeMap<String, Spanned<CellFile>>,
        columns: &[DemoColumn],
        rows: &[DemoRow],
    ) -> Result<DemoRow, DemoError> {
        let (state, line) = self.row_state(rownum, row)?;
        let task = self.task;
        let place = |col: &str| format!("column {col}, row {rownum} {}", task.state_name(state));
        if let Some(prev) = rows.iter().position(|p| p.state == state) {
            return Err(self.err(
                line,
                format!("row {rownum}"),
                format!(
                    "state {} already has row {}",
                    task.state_name(state),
                    prev + 1
                ),
            ));
        }
        for key in row.keys() {
            if key != "state" && key != "note" && !columns.iter().any(|c| &c.name == key) {
                return Err(self.err(
                    line_of(&row[key].referenced),
                    place(key),
                    format!("unknown column `{key}`; declared: {}", column_list(columns)),
                ));
            }
        }
        let note = match row.get("note").map(|n| &n.value) {
            None => String::new(),
            Some(CellFile::Text(s)) => s.clone(),
            Some(CellFile::Actions(_)) => {
                return Err(self.err(line, format!("row {rownum}"), "`note` is text".into()));
            }
        };
        let mut cells = Vec::new();
        for c in columns {
            let cell = row.get(&c.name).ok_or_else(|| {
                self.err(
                    line,
                    place(&c.name),
                    "missing; write `[]` when the state was not demonstrated".into(),
                )
            })?;
            cells.push(self.cell_actions(cell, line, &place(&c.name))?);
        }
        Ok(DemoRow {
            state,
            state_name: task.state_name(state),
            cells,
            note,
            line,
        })
    }

    /// The state a row is about, with the line of its `state` cell.
    fn row_state(
        &self,
        rownum: usize,
        row: &BTreeMap<String, Spanned<CellFile>>,
    ) -> Result<(usize, Option<u64>), DemoError> {
        let first_line = row.values().filter_map(|v| line_of(&v.referenced)).min();
        let state_cell = row.get("state").ok_or_else(|| {
            self.err(
                first_line,
                format!("row {rownum}"),
                "the row has no `state`".into(),
            )
        })?;
        let state_text = match &state_cell.value {
            CellFile::Text(s) => s.clone(),
            CellFile::Actions(_) => {
                return Err(self.err(
                    line_of(&state_cell.referenced),
                    format!("row {rownum}"),
                    "`state` is one state name such as \"(E, Ball)\"".into(),
                ));
            }
        };
        let line = line_of(&state_cell.referenced);
        let state = self.task.parse_state(&state_text).ok_or_else(|| {
            self.err(
                line,
                format!("row {rownum}"),
                format!(
                    "unknown state `{state_text}`; expected {}",
                    self.task.state_name_hint()
                ),
            )
        })?;
        Ok((state, line))
    }

    /// The action indices of one cell (a name or a list of names), at `place`.
    fn cell_actions(
        &self,
        cell: &Spanned<CellFile>,
        row_line: Option<u64>,
        place: &str,
    ) -> Result<Vec<usize>, DemoError> {
        let cell_line = line_of(&cell.referenced).or(row_line);
        let names: Vec<String> = match &cell.value {
            CellFile::Actions(v) => v.clone(),
            CellFile::Text(s) => vec![s.clone()],
        };
        let mut ids = Vec::new();
        for n in &names {
            let a = self.task.action_index(n).ok_or_else(|| {
                self.err(
                    cell_line,
                    place.to_string(),
                    format!(
                        "unknown action `{n}`; valid: {}",
                        self.task.action_names().join(", ")
                    ),
                )
            })?;
            if ids.contains(&a) {
                return Err(self.err(
                    cell_line,
                    place.to_string(),
                    format!("action `{n}` is listed twice"),
                ));
            }
            ids.push(a);
        }
        Ok(ids)
    }
}
