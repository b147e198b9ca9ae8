//! The task file as serde reads it: one struct per YAML mapping of `task.yaml` (the format is
//! described in the [`task`](super) module), with unknown fields rejected. Names and
//! distributions carry their YAML location ([`Spanned`]) so that validation can point at the
//! offending line; nothing here is checked yet.

use std::collections::BTreeMap;

use serde::Deserialize;
use serde_saphyr::Spanned;

use crate::outcome::{OutcomeDist, SlotOutcome};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct TaskFile {
    pub(super) name: String,
    #[serde(default)]
    pub(super) description: String,
    #[serde(default)]
    pub(super) source: String,
    pub(super) slots: Vec<Spanned<String>>,
    pub(super) objects: Vec<ObjectFile>,
    pub(super) invalid_state: Spanned<String>,
    pub(super) network: NetworkFile,
    pub(super) primitives: Vec<PrimitiveFile>,
    pub(super) actions: Vec<ActionFile>,
    pub(super) outcomes: Vec<OutcomeRuleFile>,
    #[serde(default)]
    pub(super) equalities: Vec<EqualityFile>,
    #[serde(default)]
    pub(super) quirks: Vec<QuirkFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ObjectFile {
    pub(super) name: Spanned<String>,
    #[serde(default)]
    pub(super) label: Option<String>,
    #[serde(default)]
    pub(super) empty: bool,
    #[serde(default)]
    pub(super) features: BTreeMap<String, Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct NetworkFile {
    pub(super) action_variable: Spanned<String>,
    pub(super) effects: Vec<Spanned<String>>,
    pub(super) states: BTreeMap<String, Vec<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PrimitiveFile {
    pub(super) name: Spanned<String>,
    pub(super) network_action: Spanned<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ActionFile {
    pub(super) name: Spanned<String>,
    pub(super) primitive: Spanned<String>,
    pub(super) slot: Spanned<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct OutcomeRuleFile {
    pub(super) primitive: Spanned<String>,
    pub(super) objects: Vec<Spanned<String>>,
    #[serde(default)]
    pub(super) cases: Option<Vec<Spanned<CaseFile>>>,
    #[serde(default)]
    pub(super) fixed: Option<Spanned<OutcomeDist>>,
    #[serde(default)]
    pub(super) note: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct CaseFile {
    #[serde(default)]
    pub(super) when: Option<BTreeMap<String, OneOrMany>>,
    #[serde(default)]
    pub(super) then: Option<SlotOutcome>,
    #[serde(default)]
    pub(super) otherwise: Option<SlotOutcome>,
}

#[derive(Deserialize)]
#[serde(untagged)]
pub(super) enum OneOrMany {
    One(String),
    Many(Vec<String>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct EqualityFile {
    pub(super) name: Spanned<String>,
    #[serde(default)]
    pub(super) note: String,
    #[serde(default)]
    pub(super) mirror: Option<BTreeMap<String, Spanned<String>>>,
    #[serde(default)]
    pub(super) entries: Option<Vec<EntryFile>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct EntryFile {
    pub(super) action: Spanned<String>,
    pub(super) from: Spanned<String>,
    pub(super) to: Spanned<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct QuirkFile {
    pub(super) name: Spanned<String>,
    #[serde(default)]
    pub(super) source: String,
    pub(super) action: Spanned<String>,
    #[serde(default)]
    pub(super) objects: Vec<Spanned<String>>,
    #[serde(default)]
    pub(super) occupied: Vec<Spanned<String>>,
    #[serde(default)]
    pub(super) empty: Vec<Spanned<String>>,
    pub(super) outcome: Spanned<OutcomeDist>,
}
