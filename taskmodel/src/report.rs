//! Human-facing views of the extracted model: the per-slot outcome table (Markdown and CSV,
//! object x action: removed / same / invalid, as in docs/modelling.md §4) and one transition
//! diagram per slot and object in the manner of the paper's Fig. 6, as a plain graph struct
//! (for the `figures` crate to draw) and as Graphviz DOT.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::extract::{OutcomeSource, OutcomeTable};
use crate::outcome::SlotOutcome;
use crate::task::Task;
use crate::tensor::TransitionTensor;

fn cell(p: f64) -> String {
    if p == 0.0 {
        "0".to_string()
    } else {
        format!("{p:.2}")
    }
}

/// Markdown table of per-slot outcome probabilities, one row per object and primitive, plus
/// the empty slot's self-loop.
pub fn outcome_table_markdown(task: &Task, table: &OutcomeTable) -> String {
    let mut s =
        String::from("| object | action | removed | same | invalid |\n|---|---|---|---|---|\n");
    for e in &table.entries {
        let d = e.probabilities;
        let mark = if e.source == OutcomeSource::Fixed {
            " (fixed)"
        } else {
            ""
        };
        let _ = writeln!(
            s,
            "| {} | {}{mark} | {} | {} | {} |",
            e.object_label,
            e.primitive_name,
            cell(d.removed),
            cell(d.same),
            cell(d.invalid)
        );
    }
    let empty = &task.objects()[task.empty_object()];
    let _ = writeln!(
        s,
        "| {} ({}) | any | - | 1.00 | - |",
        empty.name, empty.label
    );
    s
}

/// CSV of the same table with full-precision (shortest round-trip) numbers and the raw
/// model mass beside the normalised probabilities.
pub fn outcome_table_csv(table: &OutcomeTable) -> String {
    let mut s = String::from(
        "object,label,primitive,source,removed,same,invalid,raw_removed,raw_same,raw_invalid\n",
    );
    for e in &table.entries {
        let source = match e.source {
            OutcomeSource::Network => "network",
            OutcomeSource::Fixed => "fixed",
        };
        let (p, r) = (e.probabilities, e.raw);
        let _ = writeln!(
            s,
            "{},{},{},{source},{},{},{},{},{},{}",
            csv_field(&e.object_name),
            csv_field(&e.object_label),
            csv_field(&e.primitive_name),
            p.removed,
            p.same,
            p.invalid,
            r.removed,
            r.same,
            r.invalid
        );
    }
    s
}

fn csv_field(v: &str) -> String {
    if v.contains([',', '"', '\n']) {
        format!("\"{}\"", v.replace('"', "\"\""))
    } else {
        v.to_string()
    }
}

/// What a diagram node stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DiagramNodeKind {
    Object,
    Empty,
    Invalid,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DiagramNode {
    /// Unique within the diagram; safe as a DOT identifier when quoted.
    pub id: String,
    pub label: String,
    pub kind: DiagramNodeKind,
}

/// A weighted, labelled arc: `action` moves the slot from node `from` to node `to` with
/// `probability`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DiagramEdge {
    /// Index into [`SlotDiagram::nodes`].
    pub from: usize,
    pub to: usize,
    pub action: String,
    pub outcome: SlotOutcome,
    pub probability: f64,
    /// e.g. `GrL 0.51`.
    pub label: String,
}

/// The states of one slot holding one object: the object, the empty slot and the invalid
/// state, with one arc per action on that slot and outcome of positive probability.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SlotDiagram {
    pub slot: String,
    pub object: String,
    pub object_label: String,
    /// Always `[object, empty, invalid]`.
    pub nodes: Vec<DiagramNode>,
    pub edges: Vec<DiagramEdge>,
}

fn dot_quote(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

impl SlotDiagram {
    /// Graphviz DOT text (deterministic).
    pub fn to_dot(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "digraph {} {{",
            dot_quote(&format!("{} slot: {}", self.slot, self.object_label))
        );
        let _ = writeln!(s, "  rankdir=LR;");
        let _ = writeln!(
            s,
            "  label={};",
            dot_quote(&format!("{} slot, {}", self.slot, self.object_label))
        );
        for n in &self.nodes {
            let shape = match n.kind {
                DiagramNodeKind::Object => "ellipse",
                DiagramNodeKind::Empty => "doublecircle",
                DiagramNodeKind::Invalid => "box",
            };
            let _ = writeln!(
                s,
                "  {} [label={}, shape={shape}];",
                dot_quote(&n.id),
                dot_quote(&n.label)
            );
        }
        for e in &self.edges {
            let _ = writeln!(
                s,
                "  {} -> {} [label={}];",
                dot_quote(&self.nodes[e.from].id),
                dot_quote(&self.nodes[e.to].id),
                dot_quote(&e.label)
            );
        }
        s.push_str("}\n");
        s
    }
}

/// One diagram per slot and non-empty object, read from `tensor` in the state where that
/// slot holds the object and every other slot is empty (so the diagrams show exactly the
/// numbers the MDP uses there).
pub fn slot_diagrams(task: &Task, tensor: &TransitionTensor) -> Vec<SlotDiagram> {
    let empty = task.empty_object();
    let mut out = Vec::new();
    for (s, slot) in task.slots().iter().enumerate() {
        for (o, object) in task.objects().iter().enumerate() {
            if o == empty {
                continue;
            }
            let mut filling = vec![empty; task.slots().len()];
            filling[s] = o;
            let x = task
                .state_from_slots(&filling)
                .expect("a filling of declared objects is a state");
            let targets = [
                (x, 0, SlotOutcome::Same),
                (
                    task.with_slot_emptied(x, s)
                        .expect("x is not the invalid state"),
                    1,
                    SlotOutcome::Removed,
                ),
                (task.invalid_state(), 2, SlotOutcome::Invalid),
            ];
            let mut edges = Vec::new();
            for (a, action) in task.actions().iter().enumerate() {
                if action.slot != s {
                    continue;
                }
                // Fixed order: removed, same, invalid.
                for outcome in SlotOutcome::ALL {
                    let &(y, node, _) = targets
                        .iter()
                        .find(|t| t.2 == outcome)
                        .expect("all outcomes listed");
                    let p = tensor.p[a][x][y];
                    if p > 0.0 {
                        edges.push(DiagramEdge {
                            from: 0,
                            to: node,
                            action: action.name.clone(),
                            outcome,
                            probability: p,
                            label: format!("{} {p:.2}", action.name),
                        });
                    }
                }
            }
            out.push(SlotDiagram {
                slot: slot.clone(),
                object: object.name.clone(),
                object_label: object.label.clone(),
                nodes: vec![
                    DiagramNode {
                        id: object.name.clone(),
                        label: object.label.clone(),
                        kind: DiagramNodeKind::Object,
                    },
                    DiagramNode {
                        id: task.objects()[empty].name.clone(),
                        label: task.objects()[empty].label.clone(),
                        kind: DiagramNodeKind::Empty,
                    },
                    DiagramNode {
                        id: task.invalid_state_name().to_string(),
                        label: task.invalid_state_name().to_string(),
                        kind: DiagramNodeKind::Invalid,
                    },
                ],
                edges,
            });
        }
    }
    out
}
