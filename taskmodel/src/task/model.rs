//! The validated task model: objects, primitives, actions, the network vocabulary, the
//! outcome rules that map network effects to slot outcomes, the declared equalities and the
//! real-world quirks, and [`Task`], which holds them with its accessors. Values of these types
//! come only out of validation (`validate.rs`), so every index in them is in range.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::outcome::{OutcomeDist, SlotOutcome};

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
    pub(super) name: String,
    pub(super) description: String,
    pub(super) source: String,
    pub(super) slots: Vec<String>,
    pub(super) objects: Vec<TaskObject>,
    pub(super) empty_object: usize,
    pub(super) invalid_state: String,
    pub(super) network: NetworkVocabulary,
    pub(super) primitives: Vec<Primitive>,
    pub(super) actions: Vec<TaskAction>,
    pub(super) outcome_rules: Vec<OutcomeRule>,
    /// `rule_of[object][primitive]` = index into `outcome_rules` (`usize::MAX` for the empty object).
    #[serde(skip)]
    pub(super) rule_of: Vec<Vec<usize>>,
    pub(super) equalities: Vec<Equality>,
    pub(super) quirks: Vec<Quirk>,
}

impl Task {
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
}
