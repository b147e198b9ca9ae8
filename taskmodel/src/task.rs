//! The task declaration: slots, objects and their network features, robot actions, the
//! invalid state, the operator's mapping from network effects to slot outcomes, declared
//! equalities for the QP projection, and the real-world quirks the extracted model lacks.
//! Parses and validates `task.yaml` files and enumerates the task's states.
//!
//! State enumeration: a state holds one object per slot (the empty object included); with `n`
//! objects and slots `s_0 .. s_{k-1}`, state `x = sum_j i_j * n^(k-1-j)` (the first slot is
//! most significant, so for the recycling game `x = 4*i_Left + i_Right`), and the invalid
//! state comes last (`x = n^k`). State names are `(E, Ball)`; the invalid state has its own
//! name (`INV`).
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

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_saphyr::{Location, Spanned};
use thiserror::Error;

use crate::outcome::{OutcomeDist, SlotOutcome};

/// Tolerance for declared probabilities summing to 1.
const SUM_TOLERANCE: f64 = 1e-9;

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

fn line_of(loc: &Location) -> Option<u64> {
    match loc.line() {
        0 => None,
        l => Some(l),
    }
}

// ---------------------------------------------------------------------------------------
// File format (what serde reads). Names carry their YAML location for error messages.
// ---------------------------------------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskFile {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    source: String,
    slots: Vec<Spanned<String>>,
    objects: Vec<ObjectFile>,
    invalid_state: Spanned<String>,
    network: NetworkFile,
    primitives: Vec<PrimitiveFile>,
    actions: Vec<ActionFile>,
    outcomes: Vec<OutcomeRuleFile>,
    #[serde(default)]
    equalities: Vec<EqualityFile>,
    #[serde(default)]
    quirks: Vec<QuirkFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectFile {
    name: Spanned<String>,
    #[serde(default)]
    label: Option<String>,
    #[serde(default)]
    empty: bool,
    #[serde(default)]
    features: BTreeMap<String, Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NetworkFile {
    action_variable: Spanned<String>,
    effects: Vec<Spanned<String>>,
    states: BTreeMap<String, Vec<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PrimitiveFile {
    name: Spanned<String>,
    network_action: Spanned<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ActionFile {
    name: Spanned<String>,
    primitive: Spanned<String>,
    slot: Spanned<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct OutcomeRuleFile {
    primitive: Spanned<String>,
    objects: Vec<Spanned<String>>,
    #[serde(default)]
    cases: Option<Vec<Spanned<CaseFile>>>,
    #[serde(default)]
    fixed: Option<Spanned<OutcomeDist>>,
    #[serde(default)]
    note: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CaseFile {
    #[serde(default)]
    when: Option<BTreeMap<String, OneOrMany>>,
    #[serde(default)]
    then: Option<SlotOutcome>,
    #[serde(default)]
    otherwise: Option<SlotOutcome>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum OneOrMany {
    One(String),
    Many(Vec<String>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EqualityFile {
    name: Spanned<String>,
    #[serde(default)]
    note: String,
    #[serde(default)]
    mirror: Option<BTreeMap<String, Spanned<String>>>,
    #[serde(default)]
    entries: Option<Vec<EntryFile>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EntryFile {
    action: Spanned<String>,
    from: Spanned<String>,
    to: Spanned<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct QuirkFile {
    name: Spanned<String>,
    #[serde(default)]
    source: String,
    action: Spanned<String>,
    #[serde(default)]
    objects: Vec<Spanned<String>>,
    #[serde(default)]
    occupied: Vec<Spanned<String>>,
    #[serde(default)]
    empty: Vec<Spanned<String>>,
    outcome: Spanned<OutcomeDist>,
}

// ---------------------------------------------------------------------------------------
// Validated model.
// ---------------------------------------------------------------------------------------

/// An object kind that can sit in a slot. Exactly one kind per task is the empty slot.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskObject {
    /// Short name used in state names, e.g. `Ball`.
    pub name: String,
    /// Human label, e.g. `Large Ball`.
    pub label: String,
    /// True for the empty-slot marker (`E`).
    pub is_empty: bool,
    /// (network variable, state) pairs describing the object to the affordance network,
    /// sorted by variable name.
    pub features: Vec<(String, String)>,
}

/// A motor primitive and the state of the network's action variable it corresponds to.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Primitive {
    pub name: String,
    pub network_action: String,
}

/// A robot action of the task: one primitive applied to one slot.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskAction {
    pub name: String,
    /// Index into [`Task::primitives`].
    pub primitive: usize,
    /// Index into [`Task::slots`].
    pub slot: usize,
}

/// The network variables the task refers to and their states.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NetworkVocabulary {
    /// The network variable holding the motor primitive (`Action`).
    pub action_variable: String,
    /// The effect variables whose joint prediction the outcome mapping reads, in query order.
    pub effects: Vec<String>,
    /// Every referenced variable with its states.
    pub states: BTreeMap<String, Vec<String>>,
}

/// One case of an effect-based mapping: if every listed effect variable takes one of the
/// listed states, the slot outcome is `outcome`. An empty condition always applies.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EffectCase {
    /// (index into [`NetworkVocabulary::effects`], accepted states).
    pub when: Vec<(usize, Vec<String>)>,
    pub outcome: SlotOutcome,
    pub line: Option<u64>,
}

impl EffectCase {
    /// Whether the effect tuple (one state per effect variable, in query order) satisfies
    /// this case's condition.
    pub fn matches<S: AsRef<str>>(&self, tuple: &[S]) -> bool {
        self.when
            .iter()
            .all(|(var, states)| states.iter().any(|s| s == tuple[*var].as_ref()))
    }
}

/// How the operator turns a network prediction into a slot outcome distribution.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum OutcomeMapping {
    /// The outcome does not come from the network: e.g. a touched Large Ball is always
    /// removed by a human.
    Fixed(OutcomeDist),
    /// First matching case wins; the cases cover every combination of effect states.
    Cases(Vec<EffectCase>),
}

impl OutcomeMapping {
    /// The outcome of one effect tuple (cases only; `None` for fixed mappings or when no
    /// case matches, which validation rules out for tuples within the vocabulary).
    pub fn classify<S: AsRef<str>>(&self, tuple: &[S]) -> Option<SlotOutcome> {
        match self {
            OutcomeMapping::Fixed(_) => None,
            OutcomeMapping::Cases(cases) => {
                cases.iter().find(|c| c.matches(tuple)).map(|c| c.outcome)
            }
        }
    }
}

/// The mapping for one primitive applied to some objects.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OutcomeRule {
    pub primitive: usize,
    pub objects: Vec<usize>,
    pub mapping: OutcomeMapping,
    /// Outcomes this mapping can produce at all; the others are structural zeros.
    pub possible: Vec<SlotOutcome>,
    pub note: String,
    pub line: Option<u64>,
}

/// One transition-tensor entry `P[action][from][to]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub struct TransitionEntry {
    pub action: usize,
    pub from: usize,
    pub to: usize,
}

/// What a declared equality ties together.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum EqualityKind {
    /// A permutation of the slots, with the matching permutation of actions (same primitive,
    /// mapped slot): `P[a][x][y] = P[pi(a)][sigma(x)][sigma(y)]` for all a, x, y.
    Mirror {
        slot_map: Vec<usize>,
        action_map: Vec<usize>,
    },
    /// All listed entries are equal.
    Entries(Vec<TransitionEntry>),
}

/// A declared equality constraint for the QP projection.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Equality {
    pub name: String,
    pub note: String,
    pub line: Option<u64>,
    pub kind: EqualityKind,
}

/// A real-world behaviour the extracted model lacks: when it applies, the acted-on slot's
/// outcome follows `outcome` instead of the affordance prediction. Only the simulated true
/// world applies quirks.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Quirk {
    pub name: String,
    pub source: String,
    pub line: Option<u64>,
    pub action: usize,
    /// Objects in the acted-on slot it applies to; empty means every non-empty object.
    pub objects: Vec<usize>,
    /// Slots that must hold an object.
    pub occupied: Vec<usize>,
    /// Slots that must be empty.
    pub empty: Vec<usize>,
    pub outcome: OutcomeDist,
}

/// A validated task declaration. Build with [`Task::from_yaml`] or [`Task::from_path`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Task {
    name: String,
    description: String,
    source: String,
    slots: Vec<String>,
    objects: Vec<TaskObject>,
    empty_object: usize,
    invalid_state: String,
    network: NetworkVocabulary,
    primitives: Vec<Primitive>,
    actions: Vec<TaskAction>,
    outcome_rules: Vec<OutcomeRule>,
    /// `rule_of[object][primitive]` = index into `outcome_rules` (`usize::MAX` for the empty object).
    #[serde(skip)]
    rule_of: Vec<Vec<usize>>,
    equalities: Vec<Equality>,
    quirks: Vec<Quirk>,
}

/// Validation context: the file name for error messages.
struct Ctx<'a> {
    file: &'a str,
}

impl Ctx<'_> {
    fn err(
        &self,
        line: Option<u64>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> TaskError {
        TaskError::Invalid {
            file: self.file.to_string(),
            line,
            field: field.into(),
            message: message.into(),
        }
    }

    fn at<T>(
        &self,
        s: &Spanned<T>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> TaskError {
        self.err(line_of(&s.referenced), field, message)
    }
}

fn list(names: &[String]) -> String {
    names.join(", ")
}

fn find(names: &[String], wanted: &str) -> Option<usize> {
    names.iter().position(|n| n == wanted)
}

fn check_name(ctx: &Ctx, s: &Spanned<String>, field: &str) -> Result<(), TaskError> {
    let v = &s.value;
    if v.trim().is_empty() || v.trim() != v || v.contains([',', '(', ')']) {
        return Err(ctx.at(
            s,
            field,
            format!("`{v}` is not a valid name: names are non-empty, have no surrounding spaces and contain none of `,()`"),
        ));
    }
    Ok(())
}

fn check_unique(ctx: &Ctx, items: &[&Spanned<String>], field: &str) -> Result<(), TaskError> {
    for (i, a) in items.iter().enumerate() {
        if let Some(b) = items[..i].iter().find(|b| b.value == a.value) {
            return Err(ctx.at(
                a,
                format!("{field}[{i}]"),
                format!(
                    "`{}` is declared twice (first at line {})",
                    a.value,
                    b.referenced.line()
                ),
            ));
        }
    }
    Ok(())
}

fn check_dist(ctx: &Ctx, d: &Spanned<OutcomeDist>, field: &str) -> Result<(), TaskError> {
    let v = &d.value;
    for o in SlotOutcome::ALL {
        let p = v.get(o);
        if !(p.is_finite() && (0.0..=1.0).contains(&p)) {
            return Err(ctx.at(
                d,
                format!("{field}.{o}"),
                format!("{p} is not a probability in [0, 1]"),
            ));
        }
    }
    if (v.total() - 1.0).abs() > SUM_TOLERANCE {
        return Err(ctx.at(
            d,
            field,
            format!("removed + same + invalid = {} but must be 1", v.total()),
        ));
    }
    Ok(())
}

impl Task {
    /// Parses and validates a task declaration. `file` names the source in error messages.
    pub fn from_yaml(text: &str, file: &str) -> Result<Task, TaskError> {
        let raw: TaskFile = serde_saphyr::from_str(text).map_err(|e| TaskError::Syntax {
            file: file.to_string(),
            message: e.without_snippet().to_string(),
        })?;
        validate(raw, &Ctx { file })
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
        let raw: Vec<EqualityFile> =
            serde_saphyr::from_str(text).map_err(|e| TaskError::Syntax {
                file: origin.to_string(),
                message: e.without_snippet().to_string(),
            })?;
        let ctx = Ctx { file: origin };
        let extra = validate_equalities(&ctx, self, &raw, "equalities", &self.equalities)?;
        let mut task = self.clone();
        task.equalities.extend(extra);
        Ok(task)
    }

    pub fn name(&self) -> &str {
        &self.name
    }
    pub fn description(&self) -> &str {
        &self.description
    }
    pub fn source(&self) -> &str {
        &self.source
    }
    pub fn slots(&self) -> &[String] {
        &self.slots
    }
    /// Object kinds in declaration order; the order fixes the state index.
    pub fn objects(&self) -> &[TaskObject] {
        &self.objects
    }
    /// Index of the empty-slot object.
    pub fn empty_object(&self) -> usize {
        self.empty_object
    }
    pub fn network(&self) -> &NetworkVocabulary {
        &self.network
    }
    pub fn primitives(&self) -> &[Primitive] {
        &self.primitives
    }
    /// Actions in declaration order; the order fixes the action index.
    pub fn actions(&self) -> &[TaskAction] {
        &self.actions
    }
    pub fn action_names(&self) -> Vec<String> {
        self.actions.iter().map(|a| a.name.clone()).collect()
    }
    pub fn action_index(&self, name: &str) -> Option<usize> {
        self.actions.iter().position(|a| a.name == name)
    }
    pub fn object_index(&self, name: &str) -> Option<usize> {
        self.objects.iter().position(|o| o.name == name)
    }
    pub fn outcome_rules(&self) -> &[OutcomeRule] {
        &self.outcome_rules
    }
    /// The mapping rule for a non-empty object and a primitive.
    pub fn rule_for(&self, object: usize, primitive: usize) -> Option<&OutcomeRule> {
        let i = *self.rule_of.get(object)?.get(primitive)?;
        self.outcome_rules.get(i)
    }
    pub fn equalities(&self) -> &[Equality] {
        &self.equalities
    }
    pub fn quirks(&self) -> &[Quirk] {
        &self.quirks
    }

    /// Number of states: every slot filling plus the invalid state.
    pub fn num_states(&self) -> usize {
        self.objects.len().pow(self.slots.len() as u32) + 1
    }
    /// Index of the invalid state (the last one).
    pub fn invalid_state(&self) -> usize {
        self.num_states() - 1
    }
    pub fn invalid_state_name(&self) -> &str {
        &self.invalid_state
    }
    /// The object in each slot, or `None` for the invalid state or an out-of-range index.
    pub fn state_slots(&self, x: usize) -> Option<Vec<usize>> {
        if x >= self.invalid_state() {
            return None;
        }
        let n = self.objects.len();
        let mut slots = vec![0; self.slots.len()];
        let mut rest = x;
        for s in (0..self.slots.len()).rev() {
            slots[s] = rest % n;
            rest /= n;
        }
        Some(slots)
    }
    /// The state holding `objects[s]` in slot `s`; `None` if the length or an index is wrong.
    pub fn state_from_slots(&self, objects: &[usize]) -> Option<usize> {
        if objects.len() != self.slots.len() || objects.iter().any(|&o| o >= self.objects.len()) {
            return None;
        }
        Some(
            objects
                .iter()
                .fold(0, |acc, &o| acc * self.objects.len() + o),
        )
    }
    /// `(E, Ball)` style name, or the invalid state's name.
    pub fn state_name(&self, x: usize) -> String {
        match self.state_slots(x) {
            Some(slots) => {
                let names: Vec<&str> = slots
                    .iter()
                    .map(|&o| self.objects[o].name.as_str())
                    .collect();
                format!("({})", names.join(", "))
            }
            None => self.invalid_state.clone(),
        }
    }
    pub fn state_names(&self) -> Vec<String> {
        (0..self.num_states()).map(|x| self.state_name(x)).collect()
    }
    /// Parses a state name (`(E, Ball)`, spaces optional, names case-sensitive) or the
    /// invalid state's name.
    pub fn parse_state(&self, name: &str) -> Option<usize> {
        let name = name.trim();
        if name == self.invalid_state {
            return Some(self.invalid_state());
        }
        let inner = name.strip_prefix('(')?.strip_suffix(')')?;
        let objects: Option<Vec<usize>> = inner
            .split(',')
            .map(|p| self.object_index(p.trim()))
            .collect();
        self.state_from_slots(&objects?)
    }
    /// The state reached when the object in `slot` is removed (the slot becomes empty).
    pub fn with_slot_emptied(&self, x: usize, slot: usize) -> Option<usize> {
        let mut slots = self.state_slots(x)?;
        *slots.get_mut(slot)? = self.empty_object;
        self.state_from_slots(&slots)
    }
    /// A short description of the valid state names for error messages.
    pub fn state_name_hint(&self) -> String {
        let objects: Vec<String> = self.objects.iter().map(|o| o.name.clone()).collect();
        format!(
            "a tuple of {} object names from {{{}}} such as {}, or {}",
            self.slots.len(),
            list(&objects),
            self.state_name(1.min(self.invalid_state() - 1)),
            self.invalid_state
        )
    }
}

fn validate(raw: TaskFile, ctx: &Ctx) -> Result<Task, TaskError> {
    if raw.name.trim().is_empty() {
        return Err(ctx.err(None, "name", "the task needs a non-empty name"));
    }

    // Slots.
    if raw.slots.is_empty() {
        return Err(ctx.err(None, "slots", "declare at least one slot"));
    }
    for (i, s) in raw.slots.iter().enumerate() {
        check_name(ctx, s, &format!("slots[{i}]"))?;
    }
    check_unique(ctx, &raw.slots.iter().collect::<Vec<_>>(), "slots")?;
    let slots: Vec<String> = raw.slots.iter().map(|s| s.value.clone()).collect();

    // Network vocabulary.
    let states = raw.network.states.clone();
    for (var, values) in &states {
        if values.is_empty() {
            return Err(ctx.err(
                None,
                format!("network.states.{var}"),
                "a variable needs at least one state",
            ));
        }
        for (i, v) in values.iter().enumerate() {
            if values[..i].contains(v) {
                return Err(ctx.err(
                    None,
                    format!("network.states.{var}"),
                    format!("state `{v}` is listed twice"),
                ));
            }
        }
    }
    let known_vars: Vec<String> = states.keys().cloned().collect();
    let states_of = |s: &Spanned<String>, field: &str| -> Result<&Vec<String>, TaskError> {
        states.get(&s.value).ok_or_else(|| {
            ctx.at(
                s,
                field,
                format!(
                    "network variable `{}` has no states in `network.states`; declared variables: {}",
                    s.value,
                    list(&known_vars)
                ),
            )
        })
    };
    let action_states = states_of(&raw.network.action_variable, "network.action_variable")?.clone();
    if raw.network.effects.is_empty() {
        return Err(ctx.err(None, "network.effects", "list at least one effect variable"));
    }
    for (i, e) in raw.network.effects.iter().enumerate() {
        states_of(e, &format!("network.effects[{i}]"))?;
        if e.value == raw.network.action_variable.value {
            return Err(ctx.at(
                e,
                format!("network.effects[{i}]"),
                "the action variable cannot be an effect",
            ));
        }
    }
    check_unique(
        ctx,
        &raw.network.effects.iter().collect::<Vec<_>>(),
        "network.effects",
    )?;
    let effects: Vec<String> = raw
        .network
        .effects
        .iter()
        .map(|e| e.value.clone())
        .collect();

    // Objects.
    if raw.objects.len() < 2 {
        return Err(ctx.err(
            None,
            "objects",
            "declare the empty object and at least one real object",
        ));
    }
    for (i, o) in raw.objects.iter().enumerate() {
        check_name(ctx, &o.name, &format!("objects[{i}].name"))?;
        if o.name.value == raw.invalid_state.value {
            return Err(ctx.at(
                &o.name,
                format!("objects[{i}].name"),
                "an object cannot share the invalid state's name",
            ));
        }
    }
    check_unique(
        ctx,
        &raw.objects.iter().map(|o| &o.name).collect::<Vec<_>>(),
        "objects",
    )?;
    let empties: Vec<usize> = (0..raw.objects.len())
        .filter(|&i| raw.objects[i].empty)
        .collect();
    let empty_object = match empties.as_slice() {
        [e] => *e,
        [] => {
            return Err(ctx.err(
                None,
                "objects",
                "mark exactly one object `empty: true` (the empty slot)",
            ));
        }
        [_, second, ..] => {
            return Err(ctx.at(
                &raw.objects[*second].name,
                format!("objects[{second}].empty"),
                "only one object can be the empty slot",
            ));
        }
    };
    let mut objects = Vec::new();
    for (i, o) in raw.objects.iter().enumerate() {
        if o.empty && !o.features.is_empty() {
            return Err(ctx.at(
                &o.name,
                format!("objects[{i}].features"),
                "the empty slot has no features",
            ));
        }
        if !o.empty && o.features.is_empty() {
            return Err(ctx.at(
                &o.name,
                format!("objects[{i}].features"),
                "an object needs network features (e.g. `{Shape: circle, Size: big}`) to query the effect model",
            ));
        }
        let mut features = Vec::new();
        for (var, value) in &o.features {
            let field = format!("objects[{i}].features.{var}");
            let allowed = states.get(var).ok_or_else(|| {
                ctx.at(value, &field, format!("network variable `{var}` has no states in `network.states`; declared variables: {}", list(&known_vars)))
            })?;
            if *var == raw.network.action_variable.value || effects.contains(var) {
                return Err(ctx.at(
                    value,
                    &field,
                    format!("`{var}` is the action or an effect variable, not an object feature"),
                ));
            }
            if !allowed.contains(&value.value) {
                return Err(ctx.at(
                    value,
                    &field,
                    format!(
                        "`{}` is not a state of {var}; valid: {}",
                        value.value,
                        list(allowed)
                    ),
                ));
            }
            features.push((var.clone(), value.value.clone()));
        }
        objects.push(TaskObject {
            name: o.name.value.clone(),
            label: o.label.clone().unwrap_or_else(|| o.name.value.clone()),
            is_empty: o.empty,
            features,
        });
    }
    let object_names: Vec<String> = objects.iter().map(|o| o.name.clone()).collect();

    check_name(ctx, &raw.invalid_state, "invalid_state")?;

    // Primitives.
    if raw.primitives.is_empty() {
        return Err(ctx.err(None, "primitives", "declare at least one primitive"));
    }
    let mut primitives = Vec::new();
    for (i, p) in raw.primitives.iter().enumerate() {
        check_name(ctx, &p.name, &format!("primitives[{i}].name"))?;
        if !action_states.contains(&p.network_action.value) {
            return Err(ctx.at(
                &p.network_action,
                format!("primitives[{i}].network_action"),
                format!(
                    "`{}` is not a state of the action variable {}; valid: {}",
                    p.network_action.value,
                    raw.network.action_variable.value,
                    list(&action_states)
                ),
            ));
        }
        primitives.push(Primitive {
            name: p.name.value.clone(),
            network_action: p.network_action.value.clone(),
        });
    }
    check_unique(
        ctx,
        &raw.primitives.iter().map(|p| &p.name).collect::<Vec<_>>(),
        "primitives",
    )?;
    let primitive_names: Vec<String> = primitives.iter().map(|p| p.name.clone()).collect();

    // Actions.
    if raw.actions.is_empty() {
        return Err(ctx.err(None, "actions", "declare at least one action"));
    }
    let mut actions = Vec::new();
    for (i, a) in raw.actions.iter().enumerate() {
        check_name(ctx, &a.name, &format!("actions[{i}].name"))?;
        let primitive = find(&primitive_names, &a.primitive.value).ok_or_else(|| {
            ctx.at(
                &a.primitive,
                format!("actions[{i}].primitive"),
                format!(
                    "unknown primitive `{}`; declared: {}",
                    a.primitive.value,
                    list(&primitive_names)
                ),
            )
        })?;
        let slot = find(&slots, &a.slot.value).ok_or_else(|| {
            ctx.at(
                &a.slot,
                format!("actions[{i}].slot"),
                format!(
                    "unknown slot `{}`; declared: {}",
                    a.slot.value,
                    list(&slots)
                ),
            )
        })?;
        if let Some(j) = actions
            .iter()
            .position(|b: &TaskAction| b.primitive == primitive && b.slot == slot)
        {
            return Err(ctx.at(
                &a.name,
                format!("actions[{i}]"),
                format!(
                    "{} on {} is already action `{}`",
                    a.primitive.value, a.slot.value, actions[j].name
                ),
            ));
        }
        actions.push(TaskAction {
            name: a.name.value.clone(),
            primitive,
            slot,
        });
    }
    check_unique(
        ctx,
        &raw.actions.iter().map(|a| &a.name).collect::<Vec<_>>(),
        "actions",
    )?;
    let action_names: Vec<String> = actions.iter().map(|a| a.name.clone()).collect();

    // Outcome rules.
    let effect_states: Vec<Vec<String>> = effects.iter().map(|e| states[e].clone()).collect();
    let all_tuples = cartesian(&effect_states);
    let mut rule_of = vec![vec![usize::MAX; primitives.len()]; objects.len()];
    let mut rule_lines: Vec<Option<u64>> = Vec::new();
    let mut outcome_rules = Vec::new();
    for (r, rule) in raw.outcomes.iter().enumerate() {
        let field = format!("outcomes[{r}]");
        let line = line_of(&rule.primitive.referenced);
        let primitive = find(&primitive_names, &rule.primitive.value).ok_or_else(|| {
            ctx.at(
                &rule.primitive,
                format!("{field}.primitive"),
                format!(
                    "unknown primitive `{}`; declared: {}",
                    rule.primitive.value,
                    list(&primitive_names)
                ),
            )
        })?;
        if rule.objects.is_empty() {
            return Err(ctx.at(
                &rule.primitive,
                format!("{field}.objects"),
                "list the objects this rule applies to",
            ));
        }
        let mut rule_objects = Vec::new();
        for (k, o) in rule.objects.iter().enumerate() {
            let of = format!("{field}.objects[{k}]");
            let idx = find(&object_names, &o.value).ok_or_else(|| {
                ctx.at(
                    o,
                    &of,
                    format!(
                        "unknown object `{}`; declared: {}",
                        o.value,
                        list(&object_names)
                    ),
                )
            })?;
            if idx == empty_object {
                return Err(ctx.at(
                    o,
                    &of,
                    "the empty slot needs no rule: acting on an empty slot leaves it unchanged",
                ));
            }
            if rule_of[idx][primitive] != usize::MAX {
                let first = rule_lines[rule_of[idx][primitive]]
                    .map(|l| format!(" at line {l}"))
                    .unwrap_or_default();
                return Err(ctx.at(
                    o,
                    &of,
                    format!(
                        "{} on {} already has a rule (outcomes[{}]{first})",
                        rule.primitive.value, o.value, rule_of[idx][primitive]
                    ),
                ));
            }
            rule_of[idx][primitive] = outcome_rules.len();
            rule_objects.push(idx);
        }
        let (mapping, possible) = match (&rule.cases, &rule.fixed) {
            (Some(_), Some(_)) | (None, None) => {
                return Err(ctx.at(
                    &rule.primitive,
                    &field,
                    "give exactly one of `cases` (effect-based) or `fixed` (a distribution)",
                ));
            }
            (None, Some(d)) => {
                check_dist(ctx, d, &format!("{field}.fixed"))?;
                (OutcomeMapping::Fixed(d.value), d.value.support())
            }
            (Some(cases), None) => {
                validate_cases(ctx, cases, &field, line, &effects, &states, &all_tuples)?
            }
        };
        rule_lines.push(line);
        outcome_rules.push(OutcomeRule {
            primitive,
            objects: rule_objects,
            mapping,
            possible,
            note: rule.note.clone(),
            line,
        });
    }
    let mut missing = Vec::new();
    for (o, obj) in objects.iter().enumerate() {
        if o == empty_object {
            continue;
        }
        for (p, prim) in primitives.iter().enumerate() {
            if rule_of[o][p] == usize::MAX {
                missing.push(format!("{} on {}", prim.name, obj.name));
            }
        }
    }
    if !missing.is_empty() {
        return Err(ctx.err(
            None,
            "outcomes",
            format!("no outcome rule for: {}", missing.join(", ")),
        ));
    }

    let mut task = Task {
        name: raw.name.clone(),
        description: raw.description.clone(),
        source: raw.source.clone(),
        slots,
        objects,
        empty_object,
        invalid_state: raw.invalid_state.value.clone(),
        network: NetworkVocabulary {
            action_variable: raw.network.action_variable.value.clone(),
            effects,
            states,
        },
        primitives,
        actions,
        outcome_rules,
        rule_of,
        equalities: Vec::new(),
        quirks: Vec::new(),
    };

    // Equalities (need state parsing, hence the partly built task).
    task.equalities = validate_equalities(ctx, &task, &raw.equalities, "equalities", &[])?;

    // Quirks.
    let mut quirks = Vec::new();
    for (i, q) in raw.quirks.iter().enumerate() {
        let field = format!("quirks[{i}]");
        check_name_free(ctx, &q.name, &format!("{field}.name"))?;
        let action = task.action_index(&q.action.value).ok_or_else(|| {
            ctx.at(
                &q.action,
                format!("{field}.action"),
                format!(
                    "unknown action `{}`; declared: {}",
                    q.action.value,
                    list(&action_names)
                ),
            )
        })?;
        let acting_slot = task.actions[action].slot;
        let mut objs = Vec::new();
        for (k, o) in q.objects.iter().enumerate() {
            let idx = task.object_index(&o.value).ok_or_else(|| {
                ctx.at(
                    o,
                    format!("{field}.objects[{k}]"),
                    format!(
                        "unknown object `{}`; declared: {}",
                        o.value,
                        list(&object_names)
                    ),
                )
            })?;
            if idx == empty_object {
                return Err(ctx.at(
                    o,
                    format!("{field}.objects[{k}]"),
                    "acting on an empty slot is always a self-loop; quirks apply to objects",
                ));
            }
            objs.push(idx);
        }
        let slot_list = |items: &[Spanned<String>], key: &str| -> Result<Vec<usize>, TaskError> {
            let mut out = Vec::new();
            for (k, s) in items.iter().enumerate() {
                let idx = find(&task.slots, &s.value).ok_or_else(|| {
                    ctx.at(
                        s,
                        format!("{field}.{key}[{k}]"),
                        format!(
                            "unknown slot `{}`; declared: {}",
                            s.value,
                            list(&task.slots)
                        ),
                    )
                })?;
                if idx == acting_slot {
                    return Err(ctx.at(
                        s,
                        format!("{field}.{key}[{k}]"),
                        format!(
                            "`{}` is the slot the action acts on; list other slots",
                            s.value
                        ),
                    ));
                }
                out.push(idx);
            }
            Ok(out)
        };
        let occupied = slot_list(&q.occupied, "occupied")?;
        let empty = slot_list(&q.empty, "empty")?;
        if let Some(s) = occupied.iter().find(|s| empty.contains(s)) {
            return Err(ctx.at(
                &q.name,
                &field,
                format!(
                    "slot `{}` cannot be both occupied and empty",
                    task.slots[*s]
                ),
            ));
        }
        check_dist(ctx, &q.outcome, &format!("{field}.outcome"))?;
        quirks.push(Quirk {
            name: q.name.value.clone(),
            source: q.source.clone(),
            line: line_of(&q.name.referenced),
            action,
            objects: objs,
            occupied,
            empty,
            outcome: q.outcome.value,
        });
    }
    task.quirks = quirks;
    Ok(task)
}

/// Free-text names (equalities, quirks) only need to be non-empty.
fn check_name_free(ctx: &Ctx, s: &Spanned<String>, field: &str) -> Result<(), TaskError> {
    if s.value.trim().is_empty() {
        return Err(ctx.at(s, field, "give a non-empty name"));
    }
    Ok(())
}

fn cartesian(domains: &[Vec<String>]) -> Vec<Vec<String>> {
    let mut out: Vec<Vec<String>> = vec![Vec::new()];
    for d in domains {
        out = out
            .into_iter()
            .flat_map(|prefix| {
                d.iter().map(move |v| {
                    let mut t = prefix.clone();
                    t.push(v.clone());
                    t
                })
            })
            .collect();
    }
    out
}

fn validate_cases(
    ctx: &Ctx,
    cases: &[Spanned<CaseFile>],
    field: &str,
    rule_line: Option<u64>,
    effects: &[String],
    states: &BTreeMap<String, Vec<String>>,
    all_tuples: &[Vec<String>],
) -> Result<(OutcomeMapping, Vec<SlotOutcome>), TaskError> {
    if cases.is_empty() {
        return Err(ctx.err(
            rule_line,
            format!("{field}.cases"),
            "list at least one case",
        ));
    }
    let mut out = Vec::new();
    for (c, case) in cases.iter().enumerate() {
        let cf = format!("{field}.cases[{c}]");
        let line = line_of(&case.referenced).or(rule_line);
        let v = &case.value;
        let (when, outcome) = match (&v.when, v.then, v.otherwise) {
            (Some(when), Some(then), None) => (when, then),
            (None, None, Some(otherwise)) => {
                if c + 1 != cases.len() {
                    return Err(ctx.err(line, &cf, "`otherwise` must be the last case"));
                }
                out.push(EffectCase {
                    when: Vec::new(),
                    outcome: otherwise,
                    line,
                });
                continue;
            }
            _ => {
                return Err(ctx.err(line, &cf, "a case is either `{when: {Variable: state}, then: outcome}` or `{otherwise: outcome}`; outcomes are removed, same, invalid"));
            }
        };
        if when.is_empty() {
            return Err(ctx.err(
                line,
                format!("{cf}.when"),
                "give at least one effect condition, or use `otherwise`",
            ));
        }
        let mut conds = Vec::new();
        for (var, accepted) in when {
            let vi = find(effects, var).ok_or_else(|| {
                ctx.err(
                    line,
                    format!("{cf}.when.{var}"),
                    format!(
                        "`{var}` is not one of the effect variables: {}",
                        list(effects)
                    ),
                )
            })?;
            let accepted: Vec<String> = match accepted {
                OneOrMany::One(s) => vec![s.clone()],
                OneOrMany::Many(v) => v.clone(),
            };
            if accepted.is_empty() {
                return Err(ctx.err(line, format!("{cf}.when.{var}"), "list at least one state"));
            }
            for s in &accepted {
                if !states[var].contains(s) {
                    return Err(ctx.err(
                        line,
                        format!("{cf}.when.{var}"),
                        format!(
                            "`{s}` is not a state of {var}; valid: {}",
                            list(&states[var])
                        ),
                    ));
                }
            }
            conds.push((vi, accepted));
        }
        out.push(EffectCase {
            when: conds,
            outcome,
            line,
        });
    }
    // Every effect combination must reach some case, and every case must be reachable.
    let mut first_hit = vec![false; out.len()];
    for t in all_tuples {
        match out.iter().position(|c| c.matches(t)) {
            Some(i) => first_hit[i] = true,
            None => {
                let desc: Vec<String> = effects
                    .iter()
                    .zip(t)
                    .map(|(e, s)| format!("{e}={s}"))
                    .collect();
                return Err(ctx.err(
                    rule_line,
                    format!("{field}.cases"),
                    format!("no case covers the effects ({}); add a matching case or a final `otherwise`", desc.join(", ")),
                ));
            }
        }
    }
    if let Some(i) = first_hit.iter().position(|h| !h) {
        return Err(ctx.err(
            out[i].line,
            format!("{field}.cases[{i}]"),
            "this case never applies: earlier cases already cover every effect combination it matches",
        ));
    }
    let mut possible: Vec<SlotOutcome> = out.iter().map(|c| c.outcome).collect();
    possible.sort();
    possible.dedup();
    Ok((OutcomeMapping::Cases(out), possible))
}

/// Validates equality declarations against a (partly) built task. `existing` are equalities
/// already declared, whose names the new ones must not repeat.
fn validate_equalities(
    ctx: &Ctx,
    task: &Task,
    raw: &[EqualityFile],
    prefix: &str,
    existing: &[Equality],
) -> Result<Vec<Equality>, TaskError> {
    let action_names = task.action_names();
    let mut equalities = Vec::new();
    for (i, eq) in raw.iter().enumerate() {
        let field = format!("{prefix}[{i}]");
        check_name_free(ctx, &eq.name, &format!("{field}.name"))?;
        if existing
            .iter()
            .chain(equalities.iter())
            .any(|e: &Equality| e.name == eq.name.value)
        {
            return Err(ctx.at(
                &eq.name,
                format!("{field}.name"),
                format!("equality `{}` is declared twice", eq.name.value),
            ));
        }
        let kind = match (&eq.mirror, &eq.entries) {
            (Some(_), Some(_)) | (None, None) => {
                return Err(ctx.at(&eq.name, &field, "give exactly one of `mirror` (a slot permutation) or `entries` (equal tensor entries)"));
            }
            (Some(m), None) => validate_mirror(ctx, task, m, &eq.name, &field)?,
            (None, Some(entries)) => {
                if entries.len() < 2 {
                    return Err(ctx.at(
                        &eq.name,
                        format!("{field}.entries"),
                        "list at least two entries to be equal",
                    ));
                }
                let mut out = Vec::new();
                for (k, e) in entries.iter().enumerate() {
                    let ef = format!("{field}.entries[{k}]");
                    let action = task.action_index(&e.action.value).ok_or_else(|| {
                        ctx.at(
                            &e.action,
                            format!("{ef}.action"),
                            format!(
                                "unknown action `{}`; declared: {}",
                                e.action.value,
                                list(&action_names)
                            ),
                        )
                    })?;
                    let from = task.parse_state(&e.from.value).ok_or_else(|| {
                        ctx.at(
                            &e.from,
                            format!("{ef}.from"),
                            format!(
                                "unknown state `{}`; expected {}",
                                e.from.value,
                                task.state_name_hint()
                            ),
                        )
                    })?;
                    let to = task.parse_state(&e.to.value).ok_or_else(|| {
                        ctx.at(
                            &e.to,
                            format!("{ef}.to"),
                            format!(
                                "unknown state `{}`; expected {}",
                                e.to.value,
                                task.state_name_hint()
                            ),
                        )
                    })?;
                    out.push(TransitionEntry { action, from, to });
                }
                EqualityKind::Entries(out)
            }
        };
        equalities.push(Equality {
            name: eq.name.value.clone(),
            note: eq.note.clone(),
            line: line_of(&eq.name.referenced),
            kind,
        });
    }
    Ok(equalities)
}

fn validate_mirror(
    ctx: &Ctx,
    task: &Task,
    mirror: &BTreeMap<String, Spanned<String>>,
    name: &Spanned<String>,
    field: &str,
) -> Result<EqualityKind, TaskError> {
    let n = task.slots.len();
    // Slots the mirror does not list map to themselves.
    let mut slot_map: Vec<usize> = (0..n).collect();
    for (from, to) in mirror {
        let f = find(&task.slots, from).ok_or_else(|| {
            ctx.at(
                to,
                format!("{field}.mirror.{from}"),
                format!("unknown slot `{from}`; declared: {}", list(&task.slots)),
            )
        })?;
        let t = find(&task.slots, &to.value).ok_or_else(|| {
            ctx.at(
                to,
                format!("{field}.mirror.{from}"),
                format!(
                    "unknown slot `{}`; declared: {}",
                    to.value,
                    list(&task.slots)
                ),
            )
        })?;
        slot_map[f] = t;
    }
    let mut image = slot_map.clone();
    image.sort();
    if image != (0..n).collect::<Vec<_>>() {
        return Err(ctx.at(
            name,
            format!("{field}.mirror"),
            format!(
                "the mirror must map every slot ({}) to a distinct slot",
                list(&task.slots)
            ),
        ));
    }
    let mut action_map = Vec::new();
    for a in &task.actions {
        let target = task
            .actions
            .iter()
            .position(|b| b.primitive == a.primitive && b.slot == slot_map[a.slot])
            .ok_or_else(|| {
                ctx.at(
                    name,
                    format!("{field}.mirror"),
                    format!(
                        "action `{}` ({} on {}) has no mirror image: no action applies {} on {}",
                        a.name,
                        task.primitives[a.primitive].name,
                        task.slots[a.slot],
                        task.primitives[a.primitive].name,
                        task.slots[slot_map[a.slot]]
                    ),
                )
            })?;
        action_map.push(target);
    }
    Ok(EqualityKind::Mirror {
        slot_map,
        action_map,
    })
}
